//! What every command shares: where its scenario comes from ([`Input`]), the hooks a front end
//! passes in ([`Hooks`]: progress, cancellation, live notes), what it returns ([`CommandResult`],
//! [`Outcome`]) and why it can fail ([`CommandError`]).

use std::path::{Path, PathBuf};

use crate::progress::{Cancel, NEVER, Progress, SILENT};
use crate::report::ReportError;
use crate::scenario::{self, BuiltScenario, LoadedScenario, ScenarioError};

/// The exit status of a command line whose run completed but found the grasp infeasible
/// ([`Outcome::Infeasible`]); the notes of such a run name it.
pub const EXIT_INFEASIBLE: u8 = 3;

/// The exit status of a command line whose run a Ctrl-C stopped ([`Outcome::Interrupted`]):
/// 128 + SIGINT, what a shell reports for a program the signal stopped.
pub const EXIT_INTERRUPTED: u8 = 130;

/// Where a command's scenario comes from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Source {
    /// A scenario file's path or a built-in scenario's name, as `dynshape analyze NAME` reads it.
    Named(String),
    /// Scenario text already read: its origin (a path, `built-in <name>`, `<dict>`) and TOML text.
    Text {
        /// The file, or `built-in <name>`, named in every message.
        origin: String,
        /// The TOML text.
        text: String,
    },
}

/// A command's scenario and the overrides of its fields (`--set path=value`, applied in order).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Input {
    /// The scenario.
    pub source: Source,
    /// The overrides, `path=value` (the value read as TOML).
    pub overrides: Vec<String>,
}

impl Input {
    /// The scenario's origin and TOML text.
    ///
    /// # Errors
    /// No such file or built-in, or an unreadable file.
    pub fn read(&self) -> Result<(String, String), ScenarioError> {
        match &self.source {
            Source::Named(name) => scenario::read(name),
            Source::Text { origin, text } => Ok((origin.clone(), text.clone())),
        }
    }
}

/// The scenario `(origin, text)` with `overrides`, parsed and built.
///
/// # Errors
/// Malformed TOML, a bad override, a field outside the schema or a value the model cannot take.
pub fn load_text(
    origin: &str,
    text: &str,
    overrides: &[String],
) -> Result<(LoadedScenario, BuiltScenario), ScenarioError> {
    let scenario = scenario::parse(origin, text, overrides)?;
    let built = scenario::build(&scenario).map_err(|e| ScenarioError::from_error(origin, e))?;
    let loaded =
        LoadedScenario { origin: origin.to_string(), scenario, overrides: overrides.to_vec(), text: text.to_string() };
    Ok((loaded, built))
}

/// The scenario of `input` with `extra` overrides after its own, read, parsed and built.
///
/// # Errors
/// As [`Input::read`] and [`load_text`].
pub fn load(input: &Input, extra: &[String]) -> Result<(LoadedScenario, BuiltScenario), ScenarioError> {
    let (origin, text) = input.read()?;
    let overrides: Vec<String> = input.overrides.iter().chain(extra).cloned().collect();
    load_text(&origin, &text, &overrides)
}

/// What a front end hands a command: a progress callback, a cancellation request it may set
/// from another thread (a Ctrl-C), and a sink for the lines a user should see while the command
/// runs (a front end prints them on stderr, or drops them).
#[derive(Clone, Copy)]
pub struct Hooks<'a> {
    /// Called once per unit of work (a pose, a run, a node).
    pub progress: Progress<'a>,
    /// Checked once per unit of work (the 3-D planner: between batches of poses).
    pub cancel: &'a Cancel,
    /// A line said while the command runs.
    pub note: &'a (dyn Fn(&str) + Sync),
}

impl Hooks<'static> {
    /// No progress, never cancelled, nothing said.
    pub const SILENT: Hooks<'static> = Hooks { progress: SILENT, cancel: &NEVER, note: &|_: &str| {} };
}

/// How a command's run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Everything asked for was done.
    Done,
    /// The result was made, but the grasp it describes cannot be realised (a map: no node is
    /// feasible); the notes say why.
    Infeasible,
    /// The cancellation request stopped the run. A 3-D plan asked to keep what it found
    /// (`keep_interrupted` of a plan request) reports the grasps found so far and
    /// writes a checkpoint; every other command returns nothing more.
    Interrupted,
}

/// What a command returns.
#[derive(Debug, Clone)]
pub struct CommandResult<T> {
    /// How the run ended.
    pub outcome: Outcome,
    /// The typed result (e.g. the [`crate::analysis::Analysis`]).
    pub value: T,
    /// The JSON object of `--json` (the same as written to `--out DIR`), when asked for or
    /// written; `None` otherwise and after an interruption.
    pub json: Option<serde_json::Value>,
    /// The readable summary a command line prints without `--json` (may be empty).
    pub summary: String,
    /// The figure files written.
    pub figures: Vec<String>,
    /// Lines for the user (the reasons of an infeasible grasp, what was written where), for
    /// stderr.
    pub notes: Vec<String>,
}

impl<T> CommandResult<T> {
    /// A run the cancellation request stopped: no JSON, no summary, nothing written.
    pub fn interrupted(value: T) -> Self {
        CommandResult {
            outcome: Outcome::Interrupted,
            value,
            json: None,
            summary: String::new(),
            figures: Vec::new(),
            notes: Vec::new(),
        }
    }
}

/// Why a command failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CommandError {
    /// The scenario, a field or a request is wrong: its origin, the field, what, and the fix.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The result holds a NaN or an infinity (a bug of the library; nothing is written).
    #[error(transparent)]
    Report(#[from] ReportError),
    /// A figure could not be drawn or written.
    #[cfg(feature = "figures")]
    #[error(transparent)]
    Figure(#[from] crate::figures::FigureError),
    /// A file or directory could not be read or written.
    #[error("{context}")]
    Io {
        /// What was being done, naming the file (`cannot write out/plan.json`).
        context: String,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// A request the command refuses (a flag that does not apply, a checkpoint of another
    /// search), or a computation that failed: the whole message.
    #[error("{0}")]
    Refused(String),
}

impl CommandError {
    /// The error of an I/O failure while doing `context`.
    pub fn io(context: impl Into<String>, source: std::io::Error) -> Self {
        CommandError::Io { context: context.into(), source }
    }

    /// `e`, a library error of the scenario `origin`.
    pub fn invalid(origin: &str, e: crate::Error) -> Self {
        CommandError::Scenario(ScenarioError::from_error(origin, e))
    }
}

/// Write `v` as pretty JSON into `dir/name` (creating `dir`), atomically; returns the path.
///
/// # Errors
/// The directory or the file cannot be written.
pub fn write_json(dir: &Path, name: &str, v: &serde_json::Value) -> Result<PathBuf, CommandError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| CommandError::io(format!("cannot create the output directory {}", dir.display()), e))?;
    let path = dir.join(name);
    let text = serde_json::to_string_pretty(v).map_err(ReportError::from)?;
    crate::output::write(&path, text).map_err(|e| CommandError::io(format!("cannot write {}", path.display()), e))?;
    Ok(path)
}

/// The notes of an infeasible grasp: what, which field, and the fix of every reason.
pub fn infeasible_notes(origin: &str, reasons: &[crate::analysis::Reason]) -> Vec<String> {
    let mut notes = vec![format!(
        "{origin}: the grasp is infeasible (reported with `feasible: false`, exit status {EXIT_INFEASIBLE}):"
    )];
    notes.extend(reasons.iter().map(|r| format!("  field `{}`: {}\n    fix: {}", r.field, r.message, r.fix)));
    notes
}

/// The text of an error and its causes, `outer: inner: ...`, up to the first [`ScenarioError`]:
/// its text already holds what its sources say (origin, field, message and fix). A cause whose
/// text the message already ends with (an error that prints its source, as `cannot create DIR:
/// <os error>`) is not repeated.
pub fn error_text(e: &(dyn std::error::Error + 'static)) -> String {
    let mut text = String::new();
    for (k, cause) in std::iter::successors(Some(e), |c| c.source()).enumerate() {
        let said = cause.to_string();
        if k > 0 {
            if text.ends_with(&said) {
                continue;
            }
            text.push_str(": ");
        }
        text.push_str(&said);
        if cause.is::<ScenarioError>() || matches!(cause.downcast_ref(), Some(CommandError::Scenario(_))) {
            break;
        }
    }
    text
}

/// Whether `e` or one of its causes is a result with a NaN or an infinity (a bug of the library;
/// the command line's exit status 70).
pub fn is_non_finite(e: &(dyn std::error::Error + 'static)) -> bool {
    use crate::report::NonFiniteOutput;
    std::iter::successors(Some(e), |c| c.source()).any(|c| {
        c.is::<NonFiniteOutput>()
            || matches!(c.downcast_ref(), Some(ReportError::NonFinite(_)))
            || matches!(c.downcast_ref(), Some(CommandError::Report(ReportError::NonFinite(_))))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_error_says_its_causes_once_and_a_scenario_error_ends_the_text() {
        let io = std::io::Error::from(std::io::ErrorKind::NotFound);
        let said = io.to_string();
        let e = CommandError::io("cannot write out/plan.json", io);
        assert_eq!(error_text(&e), format!("cannot write out/plan.json: {said}"));
        let e = CommandError::invalid("built-in `peg`", crate::Error::invalid("plan.top_k", "is 0", "give 1 or more"));
        assert_eq!(error_text(&e), e.to_string());
        assert!(error_text(&e).starts_with("built-in `peg`: field `plan.top_k`: is 0"), "{e}");
        assert!(!is_non_finite(&e));
    }
}

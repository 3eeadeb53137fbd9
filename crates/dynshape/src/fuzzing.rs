//! The fuzzing harness shared by the property tests (`cargo test -p dynshape --lib fuzzing::`)
//! and the long mutation fuzzer (`cargo run --release -p dynshape --features fuzzing --example
//! fuzz`): cases generated around every built-in scenario (overrides of its TOML values pushed to
//! extremes, swapped types, deleted or duplicated lines, long arrays; byte and text mutations of
//! the URDF and mesh files), the library call chain each command makes (load -> build -> analyze /
//! a tiny simulation / a tiny map / a tiny plan) run under `catch_unwind`, and the verdict's class.
//!
//! Compiled for the crate's tests and with the `fuzzing` feature only: never in the CLI.

use std::panic::{AssertUnwindSafe, catch_unwind};

use rand::{Rng, RngExt, SeedableRng, rngs::ChaCha8Rng};

use crate::analysis::analyze;
use crate::scenario::{self, BuiltScenario, LoadedScenario, builtin};

/// The library calls of one CLI command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Command {
    /// `dynshape analyze`.
    Analyze,
    /// `dynshape simulate` with [`TINY_SIMULATION`] first.
    Simulate,
    /// `dynshape map` on a 2 x 2 grid of the first contact's coordinates.
    Map,
    /// `dynshape plan` with [`TINY_PLAN`] first.
    Plan,
}

impl Command {
    /// Every command.
    pub const ALL: [Command; 4] = [Command::Analyze, Command::Simulate, Command::Map, Command::Plan];

    /// The subcommand's name.
    pub fn name(self) -> &'static str {
        match self {
            Command::Analyze => "analyze",
            Command::Simulate => "simulate",
            Command::Map => "map",
            Command::Plan => "plan",
        }
    }

    /// The overrides that keep the command's work tiny on `builtin`, applied before the case's
    /// own (so a case that mutates one of these fields keeps its value). The planner's differ in
    /// 2-D ([`TINY_PLAN`]) and 3-D ([`TINY_SPATIAL_PLAN`]).
    pub fn tiny_overrides(self, builtin: &str) -> &'static [&'static str] {
        match self {
            Command::Analyze | Command::Map => &[],
            Command::Simulate => TINY_SIMULATION,
            Command::Plan if is_spatial(builtin) => TINY_SPATIAL_PLAN,
            Command::Plan => TINY_PLAN,
        }
    }

    /// Extra CLI arguments of the reproducer (the map's grid).
    fn cli_extra(self) -> &'static str {
        match self {
            Command::Map => {
                " --x grasp.contacts.0.point.0 --x-range=-0.001:0.001:0.002 --y grasp.contacts.0.point.1 --y-range=0:0.001:0.001"
            }
            Command::Plan => " --quiet",
            _ => "",
        }
    }
}

/// The work limit of every case (about one second of one core; see [`crate::budget`]), applied
/// before the command's tiny-work overrides: a case that legitimately asks for a large job (a
/// table replaced whole, so the tiny values are lost; a grid made fine) ends as the budget's
/// clear input error instead of running for minutes and being counted as a hang.
pub const FUZZ_LIMITS: &[&str] = &["limits.max_work=1000000000"];

/// Two runs of 20 steps of 1e-5 s (`dynshape simulate` on these is a few milliseconds).
pub const TINY_SIMULATION: &[&str] = &["disturbance.runs=2", "disturbance.horizon_s=2e-4"];

/// A coarse planner grid: a few poses, contacts every centimetre.
pub const TINY_PLAN: &[&str] =
    &["plan.x_step=0.05", "plan.y_step=0.05", "plan.phi_step=1.0", "plan.contact_step=0.01", "plan.top_k=2"];

/// A small 3-D search: the nominal orientation, 50 candidates drawn from the scenario's
/// positions and contact sets (exact force closure of every set, the per-pose tables, collisions
/// and the grip of the best), one grasp reported and not refined (a built-in may refine its
/// reported grasps by default: `trifinger_peg` its five, more than the one kept here).
pub const TINY_SPATIAL_PLAN: &[&str] =
    &["plan.orientation={kind=\"fixed\"}", "plan.budget_evaluations=50", "plan.top_k=1", "plan.refine_starts=0"];

/// Whether the built-in scenario `name` is spatial (its 3-D planner takes [`TINY_SPATIAL_PLAN`]).
fn is_spatial(name: &str) -> bool {
    static SPATIAL: std::sync::OnceLock<Vec<&'static str>> = std::sync::OnceLock::new();
    SPATIAL
        .get_or_init(|| {
            builtin::names()
                .into_iter()
                .filter(|n| {
                    let text = builtin::get(n).unwrap_or("");
                    scenario::parse(n, text, &[]).is_ok_and(|s| s.dimension == crate::space::Dimension::Spatial)
                })
                .collect()
        })
        .contains(&name)
}

/// Fragments of overrides (`path=value` text) of defects known but not yet fixed: a bad verdict
/// of a case with a matching override is counted apart as known open, and the property tests do
/// not generate such cases. Empty: no such defect is known (gravity bounds, the disturbance and
/// step budgets, the plan grid budget and the seed range are all checked); the fuzzer's
/// `--known-open` adds fragments for one run.
pub const KNOWN_OPEN: &[&str] = &[];

/// The first [`KNOWN_OPEN`] fragment, or of `extra`, that one of the case's own overrides contains.
pub fn known_open_in(case: &Case, extra: &[String]) -> Option<String> {
    let mut fragments = KNOWN_OPEN.iter().copied().chain(extra.iter().map(String::as_str));
    fragments.find(|f| case.overrides.iter().any(|o| o.contains(f))).map(str::to_string)
}

/// [`known_open_in`] with [`KNOWN_OPEN`] only.
pub fn known_open(case: &Case) -> Option<String> {
    known_open_in(case, &[])
}

/// How a case ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Class {
    /// The command succeeded.
    Ok,
    /// Bad input: a clear error (the CLI's exit 2).
    InputError,
    /// A reported infeasible grasp (the CLI's exit 3).
    Infeasible,
    /// The library panicked.
    Panic,
    /// The result holds a non-finite number (NaN, infinity) where a number belongs.
    NonFinite,
    /// The round trip of the resolved scenario through TOML changed the analysis.
    RoundTrip,
    /// The case did not finish within the time limit (set by the fuzzer, not here).
    Hang,
}

impl Class {
    /// Every class, in report order.
    pub const ALL: [Class; 7] = [
        Class::Ok,
        Class::InputError,
        Class::Infeasible,
        Class::Panic,
        Class::NonFinite,
        Class::RoundTrip,
        Class::Hang,
    ];

    /// A bug: anything but ok, a clear input error or a reported infeasibility.
    pub fn is_bad(self) -> bool {
        !matches!(self, Class::Ok | Class::InputError | Class::Infeasible)
    }

    /// The name in summaries.
    pub fn name(self) -> &'static str {
        match self {
            Class::Ok => "ok",
            Class::InputError => "input_error",
            Class::Infeasible => "infeasible",
            Class::Panic => "panic",
            Class::NonFinite => "non_finite",
            Class::RoundTrip => "round_trip",
            Class::Hang => "hang",
        }
    }
}

/// The class of a case and what was seen (the error, the panic message, the non-finite field).
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    /// How the case ended.
    pub class: Class,
    /// What was seen.
    pub detail: String,
}

impl Verdict {
    fn new(class: Class, detail: impl Into<String>) -> Self {
        Verdict { class, detail: detail.into() }
    }
}

/// A text-level mutation of a built-in scenario's TOML (before the overrides).
#[derive(Debug, Clone, PartialEq)]
pub enum TextEdit {
    /// Delete line `n` (0-based).
    DeleteLine(usize),
    /// Repeat line `n` right after itself (a duplicated key or table).
    DuplicateLine(usize),
}

impl TextEdit {
    fn apply(&self, text: &str) -> String {
        let mut lines: Vec<&str> = text.lines().collect();
        match *self {
            TextEdit::DeleteLine(n) if n < lines.len() => {
                lines.remove(n);
            }
            TextEdit::DuplicateLine(n) if n < lines.len() => lines.insert(n, lines[n]),
            _ => {}
        }
        let mut out = lines.join("\n");
        out.push('\n');
        out
    }

    /// The `sed` expression of the edit (1-based lines).
    fn sed(&self) -> String {
        match *self {
            TextEdit::DeleteLine(n) => format!("{}d", n + 1),
            TextEdit::DuplicateLine(n) => format!("{}p", n + 1),
        }
    }
}

/// One fuzz case: a built-in scenario, an optional edit of its text, overrides, a command.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// The built-in scenario.
    pub builtin: &'static str,
    /// An edit of its TOML text.
    pub edit: Option<TextEdit>,
    /// `--set` overrides, applied after the command's tiny-work overrides.
    pub overrides: Vec<String>,
    /// The command.
    pub command: Command,
}

impl Case {
    /// Every override the library sees: [`FUZZ_LIMITS`], the command's tiny ones, then the case's.
    pub fn all_overrides(&self) -> Vec<String> {
        let mut v: Vec<String> =
            FUZZ_LIMITS.iter().chain(self.command.tiny_overrides(self.builtin)).map(|s| s.to_string()).collect();
        v.extend(self.overrides.iter().cloned());
        v
    }

    /// A shell command line that reproduces the case with the CLI.
    pub fn command_line(&self) -> String {
        let sets: String = self.all_overrides().iter().map(|o| format!(" --set {}", shell_quote(o))).collect();
        let cmd = self.command.name();
        let extra = self.command.cli_extra();
        match &self.edit {
            None => format!("dynshape {cmd} {}{sets}{extra}", self.builtin),
            Some(e) => format!(
                "dynshape scenarios --show {} | sed '{}' > case.toml && dynshape {cmd} case.toml{sets}{extra}",
                self.builtin,
                e.sed()
            ),
        }
    }

    /// The scenario's TOML text after the edit.
    fn text(&self) -> String {
        let text = builtin::get(self.builtin).unwrap_or("");
        match &self.edit {
            Some(e) => e.apply(text),
            None => text.to_string(),
        }
    }
}

fn shell_quote(s: &str) -> String {
    if s.chars().all(|c| c.is_ascii_alphanumeric() || "._-=+:,/".contains(c)) {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

/// The text of a panic's payload.
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "(a panic without a message)".into()
    }
}

/// Run `f`, turning a panic into [`Class::Panic`].
pub fn guarded(f: impl FnOnce() -> Verdict) -> Verdict {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(v) => v,
        Err(payload) => Verdict::new(Class::Panic, panic_message(payload.as_ref())),
    }
}

/// Load and build the case's scenario: the part every command shares.
fn load_and_build(case: &Case) -> Result<(LoadedScenario, BuiltScenario), Verdict> {
    let origin = format!("built-in `{}`", case.builtin);
    let text = case.text();
    let overrides = case.all_overrides();
    let s = scenario::parse(&origin, &text, &overrides).map_err(|e| Verdict::new(Class::InputError, e.to_string()))?;
    let loaded = LoadedScenario { origin: origin.clone(), scenario: s, overrides, text };
    let built =
        scenario::build(&loaded.scenario).map_err(|e| Verdict::new(Class::InputError, format!("{origin}: {e}")))?;
    Ok((loaded, built))
}

/// Run the case's command through the library, under `catch_unwind`. `round_trip` also checks
/// that the resolved scenario, written as TOML and read back, gives the same analysis.
pub fn run_case(case: &Case, round_trip: bool) -> Verdict {
    guarded(|| run_unguarded(case, round_trip))
}

fn run_unguarded(case: &Case, round_trip: bool) -> Verdict {
    let (loaded, built) = match load_and_build(case) {
        Ok(x) => x,
        Err(v) => return v,
    };
    match case.command {
        Command::Analyze => {
            let a = analyze(&built.model, &built.pose, &built.analysis_options());
            if let Some(bad) = non_finite(&a) {
                return Verdict::new(Class::NonFinite, bad);
            }
            if round_trip && let Some(v) = round_trip_differs(&loaded, &a) {
                return v;
            }
            if a.feasible {
                Verdict::new(Class::Ok, "")
            } else {
                Verdict::new(Class::Infeasible, a.reasons.first().map(|r| r.message.clone()).unwrap_or_default())
            }
        }
        Command::Simulate => match crate::pipeline::disturbance_scatter(&built, crate::progress::SILENT) {
            Ok(pair) => match non_finite(&pair.monte_carlo) {
                Some(bad) => Verdict::new(Class::NonFinite, bad),
                None => Verdict::new(Class::Ok, ""),
            },
            // The CLI reports a failed simulation as an error (exit 2): an unrealisable start or
            // bad settings.
            Err(e) => Verdict::new(Class::InputError, e.to_string()),
        },
        Command::Map => {
            let axis = |field: &str, range: &str| crate::sweep::SweepAxis::parse(field, range, "fuzz");
            let (x, y) = match (
                axis("grasp.contacts.0.point.0", "-0.001:0.001:0.002"),
                axis("grasp.contacts.0.point.1", "0:0.001:0.001"),
            ) {
                (Ok(x), Ok(y)) => (x, y),
                (Err(e), _) | (_, Err(e)) => return Verdict::new(Class::InputError, e.to_string()),
            };
            match crate::sweep::condition_map(
                &loaded.origin,
                &loaded.text,
                &loaded.overrides,
                &x,
                &y,
                crate::progress::SILENT,
            ) {
                Ok(nodes) => match non_finite(&nodes) {
                    Some(bad) => Verdict::new(Class::NonFinite, bad),
                    None => Verdict::new(Class::Ok, ""),
                },
                Err(e) => Verdict::new(Class::InputError, e.to_string()),
            }
        }
        Command::Plan if built.resolved.dimension == crate::space::Dimension::Spatial => {
            match crate::pipeline::plan_spatial_scenario(&built, crate::progress::SILENT) {
                Ok(p) => match non_finite(&p) {
                    Some(bad) => Verdict::new(Class::NonFinite, bad),
                    None => Verdict::new(Class::Ok, ""),
                },
                Err(e) => Verdict::new(Class::InputError, e.to_string()),
            }
        }
        Command::Plan => {
            let settings = match scenario::plan_settings(&loaded.scenario, &built.model) {
                Ok(s) => s,
                Err(e) => return Verdict::new(Class::InputError, e.to_string()),
            };
            match crate::planner::planar::plan(
                &built.model,
                &settings,
                &built.analysis_options(),
                crate::progress::SILENT,
            ) {
                Ok(p) => match non_finite(&p) {
                    Some(bad) => Verdict::new(Class::NonFinite, bad),
                    None => Verdict::new(Class::Ok, ""),
                },
                Err(e) => Verdict::new(Class::InputError, e.to_string()),
            }
        }
    }
}

/// The resolved scenario written as TOML and read back must give the same analysis (compared as
/// JSON text, so that equal NaNs compare equal).
fn round_trip_differs(loaded: &LoadedScenario, a: &crate::analysis::Analysis) -> Option<Verdict> {
    let text = match toml::to_string(&loaded.scenario) {
        Ok(t) => t,
        Err(e) => return Some(Verdict::new(Class::RoundTrip, format!("the resolved scenario is not TOML: {e}"))),
    };
    let again = match scenario::parse(&loaded.origin, &text, &[]) {
        Ok(s) => s,
        Err(e) => return Some(Verdict::new(Class::RoundTrip, format!("the written scenario does not read back: {e}"))),
    };
    // Compared as written text: a NaN field is not equal to itself.
    if toml::to_string(&again).ok().as_deref() != Some(text.as_str()) {
        return Some(Verdict::new(Class::RoundTrip, "the scenario read back differs from the one written"));
    }
    let built = match scenario::build(&again) {
        Ok(b) => b,
        Err(e) => return Some(Verdict::new(Class::RoundTrip, format!("the written scenario does not build: {e}"))),
    };
    let b = analyze(&built.model, &built.pose, &built.analysis_options());
    let (ja, jb) = (serde_json::to_string(a).ok(), serde_json::to_string(&b).ok());
    (ja != jb).then(|| Verdict::new(Class::RoundTrip, "the analysis of the scenario read back differs"))
}

/// The first non-finite number in `value`'s serialisation, by dotted path. The value is
/// serialised to a TOML tree (which keeps NaN and infinity as floats and leaves `None` out, where
/// JSON would turn both into `null`); a value TOML cannot hold is walked as JSON instead, where a
/// `null` inside an array of numbers counts as non-finite.
pub fn non_finite<T: serde::Serialize>(value: &T) -> Option<String> {
    match toml::Value::try_from(value) {
        Ok(v) => first_non_finite_toml(&v, String::new()),
        Err(_) => match serde_json::to_value(value) {
            Ok(v) => first_null_number_json(&v, String::new()),
            Err(e) => Some(format!("(not serialisable: {e})")),
        },
    }
}

fn first_non_finite_toml(v: &toml::Value, path: String) -> Option<String> {
    match v {
        toml::Value::Float(x) if !x.is_finite() => Some(format!("{path} = {x}")),
        toml::Value::Array(a) => {
            a.iter().enumerate().find_map(|(k, x)| first_non_finite_toml(x, format!("{path}.{k}")))
        }
        toml::Value::Table(t) => t.iter().find_map(|(k, x)| first_non_finite_toml(x, format!("{path}.{k}"))),
        _ => None,
    }
}

/// A JSON `null` beside numbers in one array (where a NaN was written as `null`).
pub fn first_null_number_json(v: &serde_json::Value, path: String) -> Option<String> {
    use serde_json::Value;
    match v {
        Value::Array(a) => {
            let has_number = a.iter().any(Value::is_number);
            if has_number && let Some(k) = a.iter().position(Value::is_null) {
                return Some(format!("{path}.{k} = null"));
            }
            a.iter().enumerate().find_map(|(k, x)| first_null_number_json(x, format!("{path}.{k}")))
        }
        Value::Object(o) => o.iter().find_map(|(k, x)| first_null_number_json(x, format!("{path}.{k}"))),
        _ => None,
    }
}

// ---------------------------------------------------------------------------------------------
// Generators.

/// The leaf paths of a TOML tree (`a.b.0.c`) with their values: the fields an override can set.
pub fn leaf_paths(v: &toml::Value) -> Vec<(String, toml::Value)> {
    fn walk(v: &toml::Value, path: &str, out: &mut Vec<(String, toml::Value)>) {
        let join = |k: &str| if path.is_empty() { k.to_string() } else { format!("{path}.{k}") };
        match v {
            toml::Value::Table(t) => t.iter().for_each(|(k, x)| walk(x, &join(k), out)),
            toml::Value::Array(a) if a.iter().any(|x| x.is_table() || x.is_array()) => {
                a.iter().enumerate().for_each(|(k, x)| walk(x, &join(&k.to_string()), out));
                out.push((path.to_string(), v.clone()));
            }
            _ => out.push((path.to_string(), v.clone())),
        }
    }
    let mut out = Vec::new();
    walk(v, "", &mut out);
    out
}

/// The fields of each built-in: its TOML's leaf paths, plus the tables' own paths (replacing a
/// table by a value swaps a type).
pub struct Targets {
    /// `(built-in, [(path, value)])`.
    pub fields: Vec<(&'static str, Vec<(String, toml::Value)>)>,
}

impl Targets {
    /// The targets of every built-in.
    pub fn new() -> Self {
        let fields = builtin::names()
            .into_iter()
            .map(|name| {
                let table: toml::Table = builtin::get(name).unwrap_or("").parse().unwrap_or_default();
                let root = toml::Value::Table(table);
                let mut paths = leaf_paths(&root);
                if let toml::Value::Table(t) = &root {
                    for (k, v) in t {
                        if v.is_table() {
                            paths.push((k.clone(), v.clone()));
                        }
                    }
                }
                // Fields no built-in writes, left at their defaults, are targets too.
                for (path, value) in defaulted_fields() {
                    if !paths.iter().any(|(p, _)| *p == path) {
                        paths.push((path, value));
                    }
                }
                (name, paths)
            })
            .collect();
        Targets { fields }
    }
}

/// Scenario fields with a default that the built-ins leave out, with that default.
fn defaulted_fields() -> Vec<(String, toml::Value)> {
    vec![("simulation.step_s".to_string(), toml::Value::Float(crate::simulation::dynamics::DEFAULT_STEP_S))]
}

impl Default for Targets {
    fn default() -> Self {
        Self::new()
    }
}

/// A value pushed to an extreme, of another type, or the original scaled.
pub fn mutated_value(rng: &mut impl Rng, original: &toml::Value) -> String {
    const EXTREMES: &[&str] = &[
        "0",
        "-0.0",
        "0.0",
        "1e-300",
        "-1e-300",
        "5e-324",
        "1e300",
        "-1e300",
        "1.7976931348623157e308",
        "nan",
        "-nan",
        "inf",
        "-inf",
        "\"nan\"",
        "\"NaN\"",
        "\"inf\"",
        "9223372036854775807",
        "-9223372036854775808",
        "18446744073709551615",
        "4294967296",
        "-1",
        "1",
        "2",
        "true",
        "\"\"",
        "\"abc\"",
        "[]",
        "{}",
        "[1, 2, 3]",
        "[[0.0]]",
        "{ a = 1 }",
        "1979-05-27T07:32:00Z",
    ];
    match rng.random_range(0..10) {
        0..=4 => EXTREMES[rng.random_range(0..EXTREMES.len())].to_string(),
        5 | 6 => match original {
            toml::Value::Float(x) => scaled(*x, rng),
            toml::Value::Integer(i) => {
                let choices = [i.saturating_mul(1000), i.saturating_neg(), i.saturating_add(1), i64::MAX, 0];
                choices[rng.random_range(0..choices.len())].to_string()
            }
            toml::Value::Array(a) => {
                // The array with one element scaled, dropped or repeated.
                let mut items: Vec<String> = a.iter().map(toml_text).collect();
                if items.is_empty() {
                    return "[0.0]".into();
                }
                let k = rng.random_range(0..items.len());
                match rng.random_range(0..3) {
                    0 => {
                        if let toml::Value::Float(x) = a[k] {
                            items[k] = scaled(x, rng);
                        } else {
                            items[k] = EXTREMES[rng.random_range(0..EXTREMES.len())].into();
                        }
                    }
                    1 => {
                        items.remove(k);
                    }
                    _ => items.push(items[k].clone()),
                }
                format!("[{}]", items.join(", "))
            }
            other => toml_text(other),
        },
        7 => {
            // A long array.
            let n = [3, 7, 100, 1000, 10_000][rng.random_range(0..5)];
            format!("[{}]", vec!["0.01"; n].join(", "))
        }
        8 => match original {
            // The same number as another type.
            toml::Value::Float(x) => format!("\"{x}\""),
            toml::Value::Integer(i) => format!("{i}.5"),
            toml::Value::String(_) => "1.0".into(),
            _ => "0.5".into(),
        },
        _ => match original {
            toml::Value::Float(_) | toml::Value::Integer(_) => {
                let near = [0.0, 1e-9, -1e-9, 1e-15, 0.5, -0.5, 0.1, 3.15];
                format!("{:e}", near[rng.random_range(0..near.len())])
            }
            other => toml_text(other),
        },
    }
}

/// `x` times a random factor (a sign flip, small and large scales, one ulp).
fn scaled<R: Rng + ?Sized>(x: f64, rng: &mut R) -> String {
    let factors = [-1.0, 0.5, 2.0, 10.0, 1e3, 1e6, 1e-6, 1e-12, 1e12, 1.0 + f64::EPSILON];
    let f = factors[rng.random_range(0..factors.len())];
    format!("{:e}", x * f)
}

fn toml_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => format!("{s:?}"),
        other => other.to_string(),
    }
}

/// A random case around a random built-in: 1-3 overrides of its fields (sometimes a new field,
/// sometimes a too-deep or empty path), sometimes a deleted or duplicated line.
pub fn random_case(rng: &mut impl Rng, targets: &Targets, command: Command) -> Case {
    let (name, fields) = &targets.fields[rng.random_range(0..targets.fields.len())];
    let count = rng.random_range(1..=3);
    let mut overrides = Vec::with_capacity(count);
    for _ in 0..count {
        let (path, value) = &fields[rng.random_range(0..fields.len())];
        let o = match rng.random_range(0..40) {
            0 => format!("{path}.extra_field=1"),
            1 => format!("{path}.999=1"),
            2 => format!("{path}..x=1"),
            3 => path.clone(),
            _ => format!("{path}={}", mutated_value(rng, value)),
        };
        overrides.push(o);
    }
    let lines = builtin::get(name).map_or(1, |t| t.lines().count().max(1));
    let edit = match rng.random_range(0..12) {
        0 => Some(TextEdit::DeleteLine(rng.random_range(0..lines))),
        1 => Some(TextEdit::DuplicateLine(rng.random_range(0..lines))),
        _ => None,
    };
    Case { builtin: name, edit, overrides, command }
}

/// The random stream of case `index` of a run seeded `seed`: the same case whatever the thread
/// count or the order the cases run in.
pub fn case_rng(seed: u64, index: u64) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    key[8..16].copy_from_slice(&index.to_le_bytes());
    ChaCha8Rng::from_seed(key)
}

// ---------------------------------------------------------------------------------------------
// URDF and mesh files.

/// A built-in URDF or mesh file with a mutation, parsed as the scenario builder parses it.
#[derive(Debug, Clone, PartialEq)]
pub struct AssetCase {
    /// The built-in file (see [`scenario::assets::BUILTIN_ASSETS`]).
    pub path: &'static str,
    /// The mutated bytes.
    pub bytes: Vec<u8>,
    /// What was done, for the report.
    pub mutation: String,
}

/// A random mutation of a random built-in file: numbers in the text replaced by extremes, a byte
/// range deleted or repeated, bytes flipped, the file cut short.
pub fn random_asset_case(rng: &mut impl Rng) -> AssetCase {
    let assets = scenario::assets::BUILTIN_ASSETS;
    let (path, original) = assets[rng.random_range(0..assets.len())];
    let mut bytes = original.to_vec();
    let n = bytes.len().max(1);
    let at = rng.random_range(0..n).min(bytes.len());
    let mutation = match rng.random_range(0..5) {
        0 => {
            // Replace the number that starts at or after `at` (text files).
            let start = bytes[at..].iter().position(|b| b.is_ascii_digit() || *b == b'-').map_or(at, |p| at + p);
            let end = bytes[start..]
                .iter()
                .position(|b| !(b.is_ascii_digit() || b"-+.eE".contains(b)))
                .map_or(bytes.len(), |p| start + p);
            let replacement = ["0", "-0", "1e308", "-1e308", "nan", "inf", "1e-320", "99999999999999999999", ""]
                [rng.random_range(0..9)];
            bytes.splice(start..end, replacement.bytes());
            format!("number at byte {start} replaced by `{replacement}`")
        }
        1 => {
            let len = rng.random_range(1..=64).min(bytes.len() - at);
            bytes.drain(at..at + len);
            format!("{len} bytes deleted at {at}")
        }
        2 => {
            let len = rng.random_range(1..=256).min(bytes.len() - at);
            let piece: Vec<u8> = bytes[at..at + len].to_vec();
            bytes.splice(at..at, piece);
            format!("{len} bytes repeated at {at}")
        }
        3 => {
            let flips = rng.random_range(1..=8);
            for _ in 0..flips {
                let k = rng.random_range(0..n).min(bytes.len().saturating_sub(1));
                if let Some(b) = bytes.get_mut(k) {
                    *b ^= 1 << rng.random_range(0..8);
                }
            }
            format!("{flips} bits flipped")
        }
        _ => {
            bytes.truncate(at);
            format!("cut at byte {at}")
        }
    };
    AssetCase { path, bytes, mutation }
}

/// Parse the mutated file as the scenario builder would: a URDF through
/// [`crate::hand::urdf::UrdfTree::parse`], a mesh through [`crate::object::mesh::TriMesh::from_bytes`].
pub fn run_asset_case(case: &AssetCase) -> Verdict {
    guarded(|| {
        let field = "fuzz";
        let result = if case.path.ends_with(".urdf") {
            match std::str::from_utf8(&case.bytes) {
                Ok(text) => crate::hand::urdf::UrdfTree::parse(text, case.path, field).map(|_| ()),
                Err(_) => return Verdict::new(Class::InputError, "not UTF-8"),
            }
        } else {
            match crate::object::mesh::MeshFormat::from_path(case.path) {
                Some(format) => {
                    let source = crate::object::mesh::MeshSource { field, file: case.path };
                    crate::object::mesh::TriMesh::from_bytes(&case.bytes, format, 1.0, source).map(|_| ())
                }
                None => return Verdict::new(Class::InputError, "unknown format"),
            }
        };
        match result {
            Ok(()) => Verdict::new(Class::Ok, ""),
            Err(e) => Verdict::new(Class::InputError, e.to_string()),
        }
    })
}

#[cfg(test)]
#[path = "fuzzing_tests.rs"]
mod tests;

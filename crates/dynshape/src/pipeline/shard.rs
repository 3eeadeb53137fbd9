//! `dynshape plan SCENARIO --shard I/N` and `dynshape merge SHARD...`: a search split into `N`
//! deterministic parts ([`crate::planner::part::Part`]) run anywhere (processes, machines, a Slurm
//! job array, Ray tasks), each writing a shard file; the merge checks that the shards are the `N`
//! parts of one search and gives exactly the plan of the unsharded search (the same grasps, `c`,
//! counts and refinement; only the timings differ).
//!
//! A shard file (JSON, [`ShardFile`]) holds the shard's search (planar: its counts and best
//! `top_k`; 3-D: its counts and every survivor of the criterion, see
//! [`crate::planner::spatial::shard`]) and what identifies the search: the program's version, the
//! scenario as given (origin, TOML text, overrides: the merge rebuilds it from them) and resolved
//! (every default and override), and a fingerprint of the version and the resolved scenario. The
//! merge refuses shards of another scenario, settings or version, edited shards, a shard given
//! twice and missing shards, naming the files.

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::command::{CommandError, CommandResult, Hooks, Input, Outcome, load_text, write_json};
use super::plan::{PlanBudget, PlanFlags, PlanResult};
use crate::planner::part::Part;
use crate::planner::planar::shard::{PlanarPart, merge_planar_parts, search_planar_part};
use crate::planner::spatial::checkpoint::{fingerprint, first_difference};
use crate::planner::spatial::shard::{SpatialPart, merge_spatial_parts, search_spatial_part};
use crate::report::{self, PROGRAM, PlanSummary, PlanView, Provenance};
use crate::scenario::{self, BuiltScenario, LoadedScenario};
use crate::space::Dimension;

/// The `format` field of a shard file.
pub const SHARD_FORMAT: &str = "dynshape plan shard";

/// The version of the shard format; a file of another version is refused.
pub const SHARD_FORMAT_VERSION: u32 = 1;

/// A shard's search, by planner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShardSearch {
    /// A part of the planar planner's grid.
    Planar(PlanarPart),
    /// A part of the 3-D planner's batches of poses.
    Spatial(SpatialPart),
}

/// A shard file (see the module documentation).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShardFile {
    /// Always [`SHARD_FORMAT`].
    pub format: String,
    /// [`SHARD_FORMAT_VERSION`] when written.
    pub format_version: u32,
    /// The version of the program that wrote it (the merge must run the same code).
    pub program_version: String,
    /// The scenario's name.
    pub scenario_name: String,
    /// The scenario's origin (a path, read relative to the current directory, or `built-in
    /// `name``).
    pub scenario_origin: String,
    /// The scenario's TOML text before overrides.
    pub scenario_text: String,
    /// The overrides, with those of the plan's flags, in order.
    pub overrides: Vec<String>,
    /// The resolved scenario as compact JSON text.
    pub resolved_scenario: String,
    /// FNV-1a (64 bits, hexadecimal) of the program version, a newline and `resolved_scenario`:
    /// equal for the shards of one search.
    pub search_fingerprint: String,
    /// Which shard.
    pub shard: Part,
    /// The shard's search.
    pub search: ShardSearch,
    /// FNV-1a of the file's compact JSON with this field empty: an edit is refused.
    pub content_fingerprint: String,
}

/// The fix of every refusal of a merge.
const MERGE_FIX: &str = "give every shard `dynshape plan SCENARIO --shard I/N` wrote, I = 0..N-1, for one scenario with \
                         the same --set overrides, flags and program version";

impl ShardFile {
    fn content_fingerprint_now(&self) -> String {
        let blank = ShardFile { content_fingerprint: String::new(), ..self.clone() };
        fingerprint(&serde_json::to_string(&blank).unwrap_or_default())
    }

    /// The fingerprint of a search of `resolved` (compact JSON text) by `program_version`.
    pub fn search_fingerprint_of(program_version: &str, resolved: &str) -> String {
        fingerprint(&format!("{program_version}\n{resolved}"))
    }

    /// Read a shard file from its JSON text (`name` in the messages): the format and its version
    /// first, then every field, then its fingerprints.
    ///
    /// # Errors
    /// Not JSON, not a shard file, another format version, a malformed field, an edited file.
    pub fn from_json(name: &str, text: &str) -> Result<Self, CommandError> {
        let refuse = |what: String, fix: &str| CommandError::Refused(format!("shard {name}: {what}; fix: {fix}"));
        let v: Value = serde_json::from_str(text)
            .map_err(|e| refuse(format!("not JSON: {e}"), "give a file that `dynshape plan --shard` wrote"))?;
        if v.get("format").and_then(Value::as_str) != Some(SHARD_FORMAT) {
            return Err(refuse(
                format!("not a shard file (`format` is not {SHARD_FORMAT:?})"),
                "give the files that `dynshape plan SCENARIO --shard I/N` wrote",
            ));
        }
        let version = v.get("format_version").and_then(Value::as_u64);
        if version != Some(u64::from(SHARD_FORMAT_VERSION)) {
            let shown = version.map_or_else(|| "(none)".to_string(), |n| n.to_string());
            return Err(refuse(
                format!("field `format_version`: {shown} is not this program's ({SHARD_FORMAT_VERSION})"),
                "run the shards again with this program",
            ));
        }
        let file: ShardFile = serde_path_to_error::deserialize(v)
            .map_err(|e| refuse(format!("field `{}`: {}", e.path(), e.inner()), "give the shard file unedited"))?;
        let edited = "give the shard file unedited, or run the shard again";
        if file.content_fingerprint_now() != file.content_fingerprint {
            return Err(refuse(
                "field `content_fingerprint` does not match the content: the file was edited".into(),
                edited,
            ));
        }
        if Self::search_fingerprint_of(&file.program_version, &file.resolved_scenario) != file.search_fingerprint {
            return Err(refuse(
                "field `search_fingerprint` does not match its scenario: the file was edited".into(),
                edited,
            ));
        }
        Ok(file)
    }

    /// The compact JSON text of the file.
    ///
    /// # Errors
    /// Not possible for a shard of a scenario read from TOML.
    pub fn to_json(&self) -> Result<String, CommandError> {
        Ok(serde_json::to_string(self).map_err(report::ReportError::from)?)
    }
}

/// A request of `dynshape plan SCENARIO --shard I/N`.
#[derive(Debug, Clone)]
pub struct ShardRequest {
    /// The scenario and its overrides.
    pub input: Input,
    /// The flags that set `[plan]` fields, as `dynshape plan`'s.
    pub flags: PlanFlags,
    /// The 3-D search's budget of evaluations (a budget in seconds is refused).
    pub budget: Option<PlanBudget>,
    /// Which shard.
    pub part: Part,
    /// The directory the shard file `shard-I-of-N.json` is written into (`None`: not written).
    pub out: Option<PathBuf>,
    /// Whether the shard file's JSON is wanted as the result's JSON.
    pub json: bool,
}

/// The name of shard `part`'s file: `shard-I-of-N.json`.
pub fn shard_file_name(part: Part) -> String {
    format!("shard-{}-of-{}.json", part.index, part.count)
}

/// Search shard `request.part` of the request's scenario: the result's value is the shard file,
/// written into `request.out` when given; `None` when cancelled.
///
/// # Errors
/// As [`super::plan()`], and a wall-clock budget (a shard searches its whole part).
pub fn plan_shard(request: &ShardRequest, hooks: Hooks<'_>) -> Result<CommandResult<Option<ShardFile>>, CommandError> {
    let start = Instant::now();
    let input = &request.input;
    let (origin, text) = input.read()?;
    let mut overrides = request.flags.overrides(&origin, &text, &input.overrides)?;
    if let Some(b) = request.budget {
        overrides.push(b.override_text());
    }
    let (loaded, built) = load_text(&origin, &text, &overrides)?;
    let err = |e| CommandError::invalid(&origin, e);
    let options = built.analysis_options();
    let part = request.part;
    let search = if built.resolved.dimension == Dimension::Spatial {
        let settings = scenario::spatial_plan_settings(&built).map_err(err)?;
        search_spatial_part(&built.model, &settings, &options, part, hooks.progress, hooks.cancel)
            .map_err(err)?
            .map(ShardSearch::Spatial)
    } else {
        if request.budget.is_some() {
            return Err(CommandError::Refused(
                "--budget applies to spatial scenarios; the planar planner enumerates its whole grid".into(),
            ));
        }
        let settings = scenario::plan_settings(&loaded.scenario, &built.model).map_err(err)?;
        search_planar_part(&built.model, &settings, &options, part, hooks.progress, hooks.cancel)
            .map_err(err)?
            .map(ShardSearch::Planar)
    };
    let Some(search) = search else { return Ok(CommandResult::interrupted(None)) };
    let resolved = resolved_text(&built).map_err(err)?;
    let mut file = ShardFile {
        format: SHARD_FORMAT.into(),
        format_version: SHARD_FORMAT_VERSION,
        program_version: PROGRAM.version.into(),
        scenario_name: built.resolved.name.clone(),
        scenario_origin: origin.clone(),
        scenario_text: text,
        overrides,
        search_fingerprint: ShardFile::search_fingerprint_of(PROGRAM.version, &resolved),
        resolved_scenario: resolved,
        shard: part,
        search,
        content_fingerprint: String::new(),
    };
    file.content_fingerprint = file.content_fingerprint_now();
    let mut notes = Vec::new();
    if let Some(dir) = &request.out {
        std::fs::create_dir_all(dir)
            .map_err(|e| CommandError::io(format!("cannot create the output directory {}", dir.display()), e))?;
        let path = dir.join(shard_file_name(part));
        crate::output::write(&path, file.to_json()?)
            .map_err(|e| CommandError::io(format!("cannot write {}", path.display()), e))?;
        notes.push(format!("shard {part} written to {}", path.display()));
    }
    let summary = shard_summary(&file, start.elapsed().as_secs_f64());
    let json = if request.json { Some(serde_json::to_value(&file).map_err(report::ReportError::from)?) } else { None };
    Ok(CommandResult { outcome: Outcome::Done, value: Some(file), json, summary, figures: Vec::new(), notes })
}

/// The summary of a shard: what it searched and found.
fn shard_summary(file: &ShardFile, elapsed_s: f64) -> String {
    let (what, found) = match &file.search {
        ShardSearch::Planar(p) => (
            format!("poses [{}, {}) of {}", p.pose_range[0], p.pose_range[1], p.poses),
            format!("{} ranked candidates, {} kept", p.counts.ranked, p.top.len()),
        ),
        ShardSearch::Spatial(p) => (
            format!(
                "batches [{}, {}) of {} ({} poses, {} candidates evaluated)",
                p.batch_range[0], p.batch_range[1], p.batches, p.poses_visited, p.counts.evaluated
            ),
            format!("{} survivors of the criterion", p.survivors.len()),
        ),
    };
    format!(
        "dynshape {} — shard {} of the plan of {}\n  searched {what}: {found}, in {elapsed_s:.2} s\n  search fingerprint {}\n",
        file.program_version, file.shard, file.scenario_origin, file.search_fingerprint
    )
}

/// The resolved scenario as compact JSON text.
fn resolved_text(built: &BuiltScenario) -> Result<String, crate::Error> {
    serde_json::to_string(&built.resolved).map_err(|e| {
        crate::Error::invalid("scenario", format!("cannot be written as JSON: {e}"), "report this as a bug")
    })
}

/// A request of `dynshape merge SHARD...`.
#[derive(Debug, Clone)]
pub struct MergeRequest {
    /// The shard files.
    pub shards: Vec<PathBuf>,
    /// Whether the JSON is wanted (it is made anyway when `out` is given).
    pub json: bool,
    /// Draw the best grasp and write `plan.json` into this directory, as `dynshape plan --out`.
    pub out: Option<PathBuf>,
}

/// Read the shard file `path`.
///
/// # Errors
/// An unreadable file, or as [`ShardFile::from_json`].
pub fn read_shard(path: &Path) -> Result<ShardFile, CommandError> {
    use crate::scenario::assets::{FileKind, read_file, text_of};
    let refused = |r: crate::scenario::assets::FileRefusal| {
        CommandError::Refused(format!("cannot read the shard {}: {}; fix: {}", path.display(), r.reason, r.fix))
    };
    let bytes = read_file(path, FileKind::Checkpoint).map_err(refused)?;
    let text = text_of(bytes, &format!("`{}`", path.display()), "a shard file (JSON)").map_err(refused)?;
    ShardFile::from_json(&path.display().to_string(), &text)
}

/// `dynshape merge`: the shard files of `request` merged into the plan of the whole search
/// ([`merge_shards`]).
///
/// # Errors
/// As [`read_shard`] and [`merge_shards`].
pub fn merge(request: &MergeRequest) -> Result<CommandResult<PlanResult>, CommandError> {
    let shards = request
        .shards
        .iter()
        .map(|p| Ok((p.display().to_string(), read_shard(p)?)))
        .collect::<Result<Vec<_>, CommandError>>()?;
    merge_shards(&shards, request.json, request.out.as_deref())
}

/// The plan of the whole search from its shards `(name, file)` (any order): checked to be the
/// `N` shards of one search by this program, then merged (the 3-D planner's stage 4 and either
/// planner's refinement run here, on the merged ranking, as after an unsharded search). With
/// `out`, the best grasp's figures and `plan.json` are written there.
///
/// # Errors
/// No shard; shards of another program version, scenario or settings, of another `N`, given
/// twice or missing (the files are named); a scenario that no longer builds as it did.
pub fn merge_shards(
    shards: &[(String, ShardFile)],
    json: bool,
    out: Option<&Path>,
) -> Result<CommandResult<PlanResult>, CommandError> {
    let start = Instant::now();
    let refuse = |what: String| CommandError::Refused(format!("{what}; fix: {MERGE_FIX}"));
    let Some((name0, first)) = shards.first() else {
        return Err(refuse("no shard to merge".into()));
    };
    for (name, s) in shards {
        if s.program_version != PROGRAM.version {
            return Err(refuse(format!(
                "shard {name} was written by dynshape {}, this is {} (the merge runs the same code as the shards)",
                s.program_version, PROGRAM.version
            )));
        }
        if s.search_fingerprint != first.search_fingerprint {
            let parse = |t: &str| serde_json::from_str::<Value>(t).unwrap_or(Value::Null);
            let (field, a, b) = first_difference(&parse(&first.resolved_scenario), &parse(&s.resolved_scenario), "")
                .unwrap_or_else(|| ("(the whole scenario)".into(), "one text".into(), "another".into()));
            return Err(refuse(format!(
                "shard {name} is of another search than {name0}: scenario field `{field}` is {b} there, {a} in {name0}"
            )));
        }
        if s.shard.count != first.shard.count {
            return Err(refuse(format!(
                "shard {name} is shard {} but {name0} is shard {}: the shards of one merge split the search alike",
                s.shard, first.shard
            )));
        }
    }
    let n = first.shard.count;
    let mut by_index: Vec<Option<&str>> = vec![None; usize::try_from(n).unwrap_or(usize::MAX).min(shards.len() + 1)];
    for (name, s) in shards {
        let Some(slot) = by_index.get_mut(s.shard.index as usize) else { continue };
        if let Some(other) = slot {
            return Err(refuse(format!("{other} and {name} are both shard {}", s.shard)));
        }
        *slot = Some(name);
    }
    if (shards.len() as u64) < n {
        let have: std::collections::BTreeSet<u64> = shards.iter().map(|(_, s)| s.shard.index).collect();
        let missing: Vec<String> = (0..n).filter(|i| !have.contains(i)).take(10).map(|i| format!("{i}/{n}")).collect();
        let more = if n - have.len() as u64 > 10 { ", ..." } else { "" };
        return Err(refuse(format!(
            "{} of the {n} shards of {} are missing: {}{more}",
            n - have.len() as u64,
            first.scenario_origin,
            missing.join(", ")
        )));
    }
    let origin = &first.scenario_origin;
    let (loaded, built) = load_text(origin, &first.scenario_text, &first.overrides)?;
    let err = |e| CommandError::invalid(origin, e);
    if resolved_text(&built).map_err(err)? != first.resolved_scenario {
        return Err(CommandError::Refused(format!(
            "{origin}: the scenario no longer builds as when the shards ran (a file it names changed?); fix: run the \
             shards again, or merge where they ran"
        )));
    }
    let options = built.analysis_options();
    let result = if built.resolved.dimension == Dimension::Spatial {
        let parts: Vec<SpatialPart> = shards
            .iter()
            .filter_map(|(_, s)| match &s.search {
                ShardSearch::Spatial(p) => Some(p.clone()),
                ShardSearch::Planar(_) => None,
            })
            .collect();
        let settings = scenario::spatial_plan_settings(&built).map_err(err)?;
        let geometry = if settings.collisions { Some(built.hand_collision_geometry().map_err(err)?) } else { None };
        let plan = merge_spatial_parts(&built.model, &settings, &options, geometry.as_ref(), &parts)
            .map_err(|e| refuse(format!("{origin}: {e}")))?;
        PlanResult::Spatial(Box::new(plan))
    } else {
        let parts: Vec<PlanarPart> = shards
            .iter()
            .filter_map(|(_, s)| match &s.search {
                ShardSearch::Planar(p) => Some(p.clone()),
                ShardSearch::Spatial(_) => None,
            })
            .collect();
        let settings = scenario::plan_settings(&loaded.scenario, &built.model).map_err(err)?;
        let refine_settings = scenario::refine_settings(&loaded.scenario).map_err(err)?;
        let plan = merge_planar_parts(&built.model, &settings, &refine_settings, &options, &parts)
            .map_err(|e| refuse(format!("{origin}: {e}")))?;
        PlanResult::Planar(Box::new(plan))
    };
    plan_output(&loaded, &built, result, json, out, start)
}

/// The JSON, summary and figures of a plan of `built`, as `dynshape plan` makes them.
fn plan_output(
    loaded: &LoadedScenario,
    built: &BuiltScenario,
    result: PlanResult,
    json: bool,
    out: Option<&Path>,
    start: Instant,
) -> Result<CommandResult<PlanResult>, CommandError> {
    let origin = &loaded.origin;
    let best = match &result {
        PlanResult::Planar(p) => p.best().map(|b| (&b.grasp.analyze_overrides, "best grasp")),
        PlanResult::Spatial(p) => p
            .best_overall()
            .map(|(b, refined)| (&b.analyze_overrides, if refined { "best refined grasp" } else { "best grasp" })),
        PlanResult::Interrupted => None,
    };
    let elapsed = start.elapsed().as_secs_f64();
    let mut figures = Vec::new();
    if let (Some(dir), Some((grasp, label))) = (out, best) {
        let source = (origin.as_str(), loaded.text.as_str(), loaded.overrides.as_slice());
        figures = super::draw::best_grasp(source, grasp, (&built.resolved.name, label), dir)?;
    }
    let provenance = Provenance::for_plan(loaded, built);
    let (v, view) = match &result {
        PlanResult::Planar(p) => (report::json::plan(&provenance, p, elapsed, &figures), PlanView::Planar(p)),
        PlanResult::Spatial(p) => (report::json::spatial_plan(&provenance, p, elapsed, &figures), PlanView::Spatial(p)),
        PlanResult::Interrupted => return Ok(CommandResult::interrupted(result)),
    };
    let v = v?;
    if let Some(dir) = out {
        write_json(dir, "plan.json", &v)?;
    }
    let summary = PlanSummary { origin, plan: view, elapsed_s: elapsed, figures: &figures }.to_string();
    let json = (json || out.is_some()).then_some(v);
    Ok(CommandResult { outcome: Outcome::Done, value: result, json, summary, figures, notes: Vec::new() })
}

#[cfg(test)]
#[path = "shard_tests.rs"]
mod tests;

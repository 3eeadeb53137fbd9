//! `dynshape plan-batch`: one hand planned for many objects, one plan after another: a list of
//! scenarios, or every mesh (`.obj`, `.stl`) of a folder put into a template scenario (the mesh
//! replaces `object.shape.file`). Each object's plan is written as it finishes, as
//! `OUT/<object>.json` (the JSON of `dynshape plan`), and as one line of `OUT/results.jsonl`; an
//! object whose plan fails is recorded there as a failure with its message, and the batch goes
//! on. A batch run again into the same `OUT` skips the objects already recorded (a plan whose
//! JSON file was removed is planned again), so an interrupted batch resumes where it stopped.

use std::io::Write;
use std::path::{Path, PathBuf};

use serde_json::{Value, json};

use super::command::{CommandError, CommandResult, Hooks, Input, Outcome, Source, error_text, write_json};
use super::plan::{PlanBudget, PlanFlags, PlanRequest, PlanResult, plan};

/// The objects of a batch.
#[derive(Debug, Clone)]
pub enum BatchObjects {
    /// Scenario files or built-in names; an object is named by its file's stem.
    Scenarios(Vec<String>),
    /// Every `.obj` and `.stl` file of `dir` (in name order) as the object mesh of the scenario
    /// file `template`; an object is named by its mesh's stem.
    Meshes {
        /// The template scenario file.
        template: String,
        /// The folder of meshes.
        dir: PathBuf,
    },
}

/// A request of `dynshape plan-batch`.
#[derive(Debug, Clone)]
pub struct BatchRequest {
    /// The objects.
    pub objects: BatchObjects,
    /// Overrides applied to every object's scenario.
    pub overrides: Vec<String>,
    /// The flags of `dynshape plan`.
    pub flags: PlanFlags,
    /// The 3-D search's budget.
    pub budget: Option<PlanBudget>,
    /// The output directory: `results.jsonl` and one `<object>.json` per planned object.
    pub out: PathBuf,
}

/// What a batch did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct BatchSummary {
    /// Objects planned in this run.
    pub planned: Vec<String>,
    /// Objects whose plan failed in this run.
    pub failed: Vec<String>,
    /// Objects skipped: recorded by an earlier run.
    pub skipped: Vec<String>,
}

/// The name of the results file in the output directory.
pub const RESULTS_FILE: &str = "results.jsonl";

/// One object: its name, the scenario and its extra overrides, and what the results file names
/// as its source.
struct Object {
    name: String,
    scenario: String,
    extra: Vec<String>,
    source: String,
}

fn stem(path: &Path) -> String {
    path.file_stem().map_or_else(|| path.display().to_string(), |s| s.to_string_lossy().into_owned())
}

fn objects(objects: &BatchObjects) -> Result<Vec<Object>, CommandError> {
    let list: Vec<Object> = match objects {
        BatchObjects::Scenarios(names) => names
            .iter()
            .map(|s| Object { name: stem(Path::new(s)), scenario: s.clone(), extra: Vec::new(), source: s.clone() })
            .collect(),
        BatchObjects::Meshes { template, dir } => {
            let entries = std::fs::read_dir(dir)
                .map_err(|e| CommandError::io(format!("cannot read the mesh folder {}", dir.display()), e))?;
            let mut meshes: Vec<PathBuf> = entries
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    p.is_file()
                        && p.extension().is_some_and(|x| x.eq_ignore_ascii_case("obj") || x.eq_ignore_ascii_case("stl"))
                })
                .collect();
            meshes.sort();
            if meshes.is_empty() {
                return Err(CommandError::Refused(format!(
                    "{}: no mesh (.obj or .stl file) in the folder; fix: give a folder of meshes",
                    dir.display()
                )));
            }
            let mut out = Vec::with_capacity(meshes.len());
            for m in meshes {
                let abs = std::fs::canonicalize(&m)
                    .map_err(|e| CommandError::io(format!("cannot resolve {}", m.display()), e))?;
                let file = abs.display().to_string();
                out.push(Object {
                    name: stem(&m),
                    scenario: template.clone(),
                    extra: vec![format!("object.shape.file={file:?}")],
                    source: m.display().to_string(),
                });
            }
            out
        }
    };
    let mut seen = std::collections::BTreeMap::new();
    for o in &list {
        if let Some(other) = seen.insert(o.name.clone(), o.source.clone()) {
            return Err(CommandError::Refused(format!(
                "{other} and {} are both named `{}` (their file stem); fix: give the objects distinct file names",
                o.source, o.name
            )));
        }
    }
    Ok(list)
}

/// The records of `results` (one JSON object a line) whose object is finished: failed, or
/// planned with its JSON file still in `out`; the last record of an object counts.
fn finished_records(out: &Path) -> Vec<(String, Value)> {
    let Ok(text) = std::fs::read_to_string(out.join(RESULTS_FILE)) else { return Vec::new() };
    let mut by_name: Vec<(String, Value)> = Vec::new();
    for line in text.lines() {
        // A line cut short by an interruption is not a record.
        let Ok(v) = serde_json::from_str::<Value>(line) else { continue };
        let Some(name) = v.get("object").and_then(Value::as_str).map(str::to_string) else { continue };
        let done = match v.get("status").and_then(Value::as_str) {
            Some("failed") => true,
            Some("planned") => v.get("file").and_then(Value::as_str).is_some_and(|f| out.join(f).is_file()),
            _ => false,
        };
        by_name.retain(|(n, _)| *n != name);
        if done {
            by_name.push((name, v));
        }
    }
    by_name
}

/// Plan every object of `request` not yet recorded in its output directory, writing each result
/// as it finishes (see the module documentation). The cancellation request stops the batch
/// after the current object (the outcome is then `Interrupted`; a new run resumes).
///
/// # Errors
/// The objects cannot be listed (a missing folder, no mesh, two objects of one name), or the
/// output directory cannot be written. An object's own failure is recorded, not an error.
pub fn plan_batch(request: &BatchRequest, hooks: Hooks<'_>) -> Result<CommandResult<BatchSummary>, CommandError> {
    let list = objects(&request.objects)?;
    let out = &request.out;
    std::fs::create_dir_all(out)
        .map_err(|e| CommandError::io(format!("cannot create the output directory {}", out.display()), e))?;
    let results = out.join(RESULTS_FILE);
    let kept = finished_records(out);
    let mut text = String::new();
    for (_, v) in &kept {
        text.push_str(&v.to_string());
        text.push('\n');
    }
    crate::output::write(&results, text)
        .map_err(|e| CommandError::io(format!("cannot write {}", results.display()), e))?;
    let mut file = std::fs::OpenOptions::new()
        .append(true)
        .open(&results)
        .map_err(|e| CommandError::io(format!("cannot open {}", results.display()), e))?;
    let mut summary = BatchSummary::default();
    let mut outcome = Outcome::Done;
    for o in &list {
        if kept.iter().any(|(n, _)| *n == o.name) {
            summary.skipped.push(o.name.clone());
            continue;
        }
        if hooks.cancel.is_cancelled() {
            outcome = Outcome::Interrupted;
            break;
        }
        (hooks.note)(&format!("planning {} ({})", o.name, o.source));
        let overrides: Vec<String> = request.overrides.iter().chain(&o.extra).cloned().collect();
        let plan_request = PlanRequest {
            input: Input { source: Source::Named(o.scenario.clone()), overrides },
            flags: request.flags,
            budget: request.budget,
            json: true,
            out: None,
            checkpoint: None,
            resume: None,
            keep_interrupted: false,
        };
        let record = match plan(&plan_request, hooks) {
            Ok(done) if matches!(done.value, PlanResult::Interrupted) => {
                outcome = Outcome::Interrupted;
                break;
            }
            Ok(done) => {
                let v = done.json.unwrap_or(Value::Null);
                let name = format!("{}.json", o.name);
                write_json(out, &name, &v)?;
                summary.planned.push(o.name.clone());
                // The best grasp found at all (the one `plan --out` draws): refined or not.
                let (best, refined) = match &done.value {
                    PlanResult::Planar(p) => p.best_overall().map(|(g, r)| (g.condition_number, r)),
                    PlanResult::Spatial(p) => p.best_overall().map(|(g, r)| (g.condition_number, r)),
                    PlanResult::Interrupted => None,
                }
                .unzip();
                let reported = v.get("top").and_then(Value::as_array).map_or(0, Vec::len);
                json!({ "object": o.name, "source": o.source, "status": "planned", "file": name,
                        "reported": reported, "best_condition_number": best, "best_is_refined": refined })
            }
            Err(e) => {
                summary.failed.push(o.name.clone());
                json!({ "object": o.name, "source": o.source, "status": "failed", "error": error_text(&e) })
            }
        };
        writeln!(file, "{record}")
            .and_then(|()| file.flush())
            .map_err(|e| CommandError::io(format!("cannot write {}", results.display()), e))?;
    }
    let text = format!(
        "dynshape plan-batch: {} objects: {} planned, {} failed, {} already done; results in {}\n",
        list.len(),
        summary.planned.len(),
        summary.failed.len(),
        summary.skipped.len(),
        results.display()
    );
    Ok(CommandResult { outcome, value: summary, json: None, summary: text, figures: Vec::new(), notes: Vec::new() })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lines(out: &Path) -> Vec<Value> {
        let text = std::fs::read_to_string(out.join(RESULTS_FILE)).unwrap();
        text.lines().map(|l| serde_json::from_str(l).unwrap()).collect()
    }

    #[test]
    fn a_folder_of_meshes_gives_a_result_or_a_recorded_failure_each_and_resumes() {
        let root = std::env::temp_dir().join(format!("dynshape-batch-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let template = crate::pipeline::export_scenario("trifinger_peg", &root.join("template")).unwrap();
        let meshes = root.join("meshes");
        std::fs::create_dir_all(&meshes).unwrap();
        let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/objects");
        for (from, to) in [
            ("factory_pegs/factory_round_peg_16mm_loose.obj", "peg_16mm.obj"),
            ("factory_pegs/factory_round_peg_8mm_loose.obj", "peg_8mm.obj"),
            ("factory_pegs/factory_round_peg_16mm_loose.obj", "peg_16mm_copy.obj"),
            ("ycb/004_sugar_box_textured.obj", "sugar_box.obj"),
        ] {
            std::fs::copy(data.join(from), meshes.join(to)).unwrap();
        }
        std::fs::write(meshes.join("broken.obj"), "v 0 0 0\nf 1 2 3\nthis is not a mesh\n").unwrap();
        let out = root.join("out");
        let request = BatchRequest {
            objects: BatchObjects::Meshes { template: template.scenario.display().to_string(), dir: meshes.clone() },
            // The nominal contacts of the template projected onto each mesh (within 2 cm).
            overrides: [
                "plan.budget_evaluations=500",
                "plan.refine_starts=0",
                "object.shape.contact_tolerance_m=0.02",
                "plan.contacts.spacing=0.006",
            ]
            .map(String::from)
            .to_vec(),
            flags: PlanFlags::default(),
            budget: None,
            out: out.clone(),
        };
        let first = plan_batch(&request, Hooks::SILENT).unwrap().value;
        assert_eq!(first.failed, ["broken"], "{first:?} {:?}", lines(&out));
        assert_eq!(first.planned.len(), 4, "{first:?}");
        let records = lines(&out);
        assert_eq!(records.len(), 5);
        let broken = records.iter().find(|r| r["object"] == "broken").unwrap();
        assert_eq!(broken["status"], "failed");
        assert!(broken["error"].as_str().unwrap().contains("broken.obj"), "{broken}");
        for name in &first.planned {
            let v: Value =
                serde_json::from_str(&std::fs::read_to_string(out.join(format!("{name}.json"))).unwrap()).unwrap();
            // The plan of that mesh (a plan may report no grasp: a result, not a failure).
            assert!(v["counts"].is_object() && v["top"].is_array(), "{name}");
            let file = v["scenario"]["object"]["shape"]["file"].as_str().unwrap();
            assert!(file.ends_with(&format!("{name}.obj")), "{name}: {file}");
        }

        // Run again: nothing redone. One result removed: only that one redone.
        let again = plan_batch(&request, Hooks::SILENT).unwrap().value;
        assert!(again.planned.is_empty() && again.failed.is_empty() && again.skipped.len() == 5, "{again:?}");
        std::fs::remove_file(out.join("peg_8mm.json")).unwrap();
        let third = plan_batch(&request, Hooks::SILENT).unwrap().value;
        assert_eq!((third.planned, third.failed, third.skipped.len()), (vec!["peg_8mm".to_string()], vec![], 4));
        assert_eq!(lines(&out).len(), 5, "one record per object");
        let _ = std::fs::remove_dir_all(&root);
    }
}

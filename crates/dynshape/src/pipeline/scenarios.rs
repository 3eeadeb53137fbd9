//! `dynshape scenarios`: the built-in scenarios, listed with their descriptions, one as TOML, or
//! one exported with its data files and their licences.

use std::path::{Path, PathBuf};

use super::command::CommandError;
use crate::scenario::{self, assets, builtin};

/// With `export = (name, dir)`, [`export_scenario`]'s listing of the files written; with `show`,
/// that built-in scenario's TOML text; else one line per built-in, its name and its description.
///
/// # Errors
/// No built-in of that name (the message lists them), a file that cannot be written, or a
/// built-in that does not load (a bug: the built-ins are tested).
pub fn scenarios(show: Option<&str>, export: Option<(&str, &Path)>) -> Result<String, CommandError> {
    if let Some((name, dir)) = export {
        return Ok(export_scenario(name, dir)?.to_string());
    }
    if let Some(name) = show {
        return builtin::get(name).map(str::to_string).ok_or_else(|| {
            CommandError::Refused(format!(
                "no built-in scenario `{name}`; the built-ins are: {}",
                builtin::names().join(", ")
            ))
        });
    }
    let mut text = String::new();
    for name in builtin::names() {
        let s = scenario::load(name, &[])?;
        text.push_str(&format!("{name:<22} {}\n", s.scenario.description));
    }
    Ok(text)
}

/// Writes the built-in scenario `name` into `dir` as `<name>.toml`, with the built-in files it
/// names at the same relative paths and the licence and provenance files of their directories,
/// so that `dynshape analyze <dir>/<name>.toml` runs it from disk (and a copy can be edited).
/// Creates `dir` when absent.
///
/// # Errors
/// No built-in of that name, or a file that cannot be written.
pub fn export_scenario(name: &str, dir: &Path) -> Result<Exported, CommandError> {
    let text = builtin::get(name).ok_or_else(|| {
        CommandError::Refused(format!(
            "no built-in scenario `{name}`; the built-ins are: {}",
            builtin::names().join(", ")
        ))
    })?;
    let s = scenario::load(name, &[])?.scenario;
    let named: Vec<&str> = [
        s.hand.urdf.as_deref(),
        s.hand.mjcf.as_deref(),
        match &s.object.shape {
            crate::scenario::schema::ShapeSpec::Mesh { file, .. } => Some(file.as_str()),
            _ => None,
        },
        s.disturbance.series_file.as_deref(),
    ]
    .into_iter()
    .flatten()
    .collect();
    let mut files: Vec<(PathBuf, &[u8])> = vec![(dir.join(format!("{name}.toml")), text.as_bytes())];
    files.extend(assets::builtin_files_beside(&named).into_iter().map(|(p, b)| (dir.join(p), b)));
    for (path, bytes) in &files {
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent)
                .map_err(|e| CommandError::io(format!("cannot create {}", parent.display()), e))?;
        }
        std::fs::write(path, bytes).map_err(|e| CommandError::io(format!("cannot write {}", path.display()), e))?;
    }
    Ok(Exported { scenario: files[0].0.clone(), files: files.into_iter().map(|(p, _)| p).collect() })
}

/// The files [`export_scenario`] wrote; `Display` lists them and the command that runs the copy.
#[derive(Debug, Clone, PartialEq)]
pub struct Exported {
    /// The scenario file.
    pub scenario: PathBuf,
    /// Every file written, the scenario first.
    pub files: Vec<PathBuf>,
}

impl std::fmt::Display for Exported {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for p in &self.files {
            writeln!(f, "wrote {}", p.display())?;
        }
        writeln!(f, "run it with: dynshape analyze {}", self.scenario.display())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::analyze;
    use crate::report::Provenance;
    use crate::scenario::{build, load};

    /// The analysis of a scenario source (a built-in name or a file), as JSON without what names
    /// the source.
    fn analysed(source: &str) -> serde_json::Value {
        let b = build(&load(source, &[]).unwrap().scenario).unwrap();
        serde_json::to_value(analyze(&b.model, &b.pose, &b.analysis_options())).unwrap()
    }

    fn scratch(tag: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("dynshape-scenarios-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn an_exported_built_in_runs_from_disk_to_the_same_analysis_with_its_licences() {
        let dir = scratch("export");
        for name in builtin::names() {
            let out = export_scenario(name, &dir.join(name)).unwrap();
            assert_eq!(out.scenario, dir.join(name).join(format!("{name}.toml")));
            let path = out.scenario.to_str().unwrap().to_string();
            let from_disk = load(&path, &[]).unwrap().scenario;
            assert!(!from_disk.builtin_files, "{name}: read from disk");
            assert_eq!(analysed(&path), analysed(name), "{name}");
            // Every data file comes with its directory's licence.
            for f in out.files.iter().filter(|f| f.extension().is_some_and(|e| e == "urdf" || e == "xml" || e == "obj"))
            {
                let licence = std::fs::read_dir(f.parent().unwrap())
                    .unwrap()
                    .any(|e| e.unwrap().file_name().to_string_lossy().to_uppercase().starts_with("LICENSE"));
                assert!(licence, "{name}: no licence beside {}", f.display());
            }
            assert!(out.to_string().contains("dynshape analyze"));
        }
        assert!(export_scenario("no_such", &dir).unwrap_err().to_string().contains("trifinger_peg"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_results_resolved_scenario_reruns_from_its_json_file() {
        let dir = scratch("json");
        std::fs::create_dir_all(&dir).unwrap();
        for name in builtin::names() {
            let loaded = load(name, &[]).unwrap();
            let built = build(&loaded.scenario).unwrap();
            let json = serde_json::Value::Object(Provenance::new(&loaded, &built).to_json().unwrap());
            assert_eq!(json["scenario"]["builtin_files"], serde_json::Value::Bool(true), "{name}");
            let path = dir.join(format!("{name}.json"));
            std::fs::write(&path, serde_json::to_string_pretty(&json).unwrap()).unwrap();
            let path = path.to_str().unwrap().to_string();
            assert_eq!(analysed(&path), analysed(name), "{name}");
            // The rerun resolves to the same scenario.
            let again = build(&load(&path, &[]).unwrap().scenario).unwrap();
            assert_eq!(again.resolved, built.resolved, "{name}");
        }
        let bad = dir.join("bad.json");
        std::fs::write(&bad, "[1, 2]").unwrap();
        let e = load(bad.to_str().unwrap(), &[]).unwrap_err().to_string();
        assert!(e.contains("not an object") && e.contains("bad.json"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

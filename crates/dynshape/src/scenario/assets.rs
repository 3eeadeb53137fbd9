//! The files a scenario refers to (a hand's URDF, an object's mesh, a disturbance time series).
//!
//! A scenario file's relative paths are read from the scenario file's directory; a built-in
//! scenario's from the table of files built into the library ([`BUILTIN_ASSETS`], the published
//! hands and objects under `crates/dynshape/data/`, each with its licence there). Scenarios made in
//! code read paths relative to the current directory unless they set [`Scenario::assets`].
//!
//! [`Scenario::assets`]: super::Scenario::assets

use std::path::{Path, PathBuf};

use crate::error::Error;

/// `(path, bytes)` of every file the built-in scenarios use, paths relative to
/// `crates/dynshape/data/`.
pub const BUILTIN_ASSETS: &[(&str, &[u8])] = &[
    // The TriFingerPro (BSD-3-Clause, data/hands/trifingerpro/LICENSE and MANIFEST.md).
    ("hands/trifingerpro/trifingerpro.urdf", include_bytes!("../../data/hands/trifingerpro/trifingerpro.urdf")),
    ("hands/trifingerpro/fingerpro.urdf", include_bytes!("../../data/hands/trifingerpro/fingerpro.urdf")),
    // The Allegro right hand, Drake's corrected inertias (BSD, data/hands/allegro_right/LICENSE*.TXT).
    (
        "hands/allegro_right/allegro_hand_description_right.urdf",
        include_bytes!("../../data/hands/allegro_right/allegro_hand_description_right.urdf"),
    ),
    // The LEAP hand (right), MuJoCo Menagerie's MJCF (MIT, data/hands/leap_hand_right/LICENSE
    // and MANIFEST.md); its meshes are not needed (visual, or fingertips of explicit inertia).
    ("hands/leap_hand_right/right_hand.xml", include_bytes!("../../data/hands/leap_hand_right/right_hand.xml")),
    // Factory round pegs (BSD-3-Clause, NVIDIA; objects/factory_pegs/LICENSE.txt, MANIFEST.md).
    (
        "objects/factory_pegs/factory_round_peg_16mm_loose.obj",
        include_bytes!("../../data/objects/factory_pegs/factory_round_peg_16mm_loose.obj"),
    ),
    (
        "objects/factory_pegs/factory_round_peg_8mm_loose.obj",
        include_bytes!("../../data/objects/factory_pegs/factory_round_peg_8mm_loose.obj"),
    ),
    // YCB sugar box (CC-BY-4.0, Calli et al. 2015; objects/ycb/LICENSE.txt, MANIFEST.md).
    ("objects/ycb/004_sugar_box_textured.obj", include_bytes!("../../data/objects/ycb/004_sugar_box_textured.obj")),
];

/// Where a scenario's files are read from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum AssetRoot {
    /// A directory on disk: relative paths are joined to it, absolute paths taken as they are.
    Dir(PathBuf),
    /// The library's built-in files ([`BUILTIN_ASSETS`]).
    Builtin,
}

impl Default for AssetRoot {
    /// The current directory.
    fn default() -> Self {
        AssetRoot::Dir(PathBuf::from("."))
    }
}

impl AssetRoot {
    /// The directory of a scenario file (the current directory for a bare file name).
    pub fn of_scenario_file(path: &Path) -> Self {
        match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => AssetRoot::Dir(p.to_path_buf()),
            _ => AssetRoot::default(),
        }
    }

    /// How a path given in the scenario is shown in messages: the file it resolves to.
    pub fn display(&self, path: &str) -> String {
        match self {
            AssetRoot::Dir(dir) => dir.join(path).display().to_string(),
            AssetRoot::Builtin => format!("built-in file `{path}`"),
        }
    }
}

/// The bytes of the file `path` named by the scenario field `field`. The error names the field,
/// the file it resolved to and the reason.
pub fn read_asset(root: &AssetRoot, path: &str, field: &str) -> Result<Vec<u8>, Error> {
    if path.trim().is_empty() {
        return Err(Error::invalid(field, "the file name is empty", "give the path of the file"));
    }
    match root {
        AssetRoot::Dir(dir) => std::fs::read(dir.join(path)).map_err(|e| {
            Error::invalid(
                field,
                format!("cannot read `{}`: {e}", root.display(path)),
                "give a path relative to the scenario file's directory (or an absolute path)",
            )
        }),
        AssetRoot::Builtin => builtin_asset(path).map(<[u8]>::to_vec).ok_or_else(|| {
            let names: Vec<&str> = BUILTIN_ASSETS.iter().map(|(n, _)| *n).collect();
            Error::invalid(
                field,
                format!("no built-in file `{path}`"),
                if names.is_empty() {
                    "built-in scenarios can only name built-in files, and there are none".to_string()
                } else {
                    format!("use one of: {}", names.join(", "))
                },
            )
        }),
    }
}

/// The size of the file `path` in bytes, without reading it (`None` when it cannot be found:
/// reading it then gives the error).
pub fn asset_len(root: &AssetRoot, path: &str) -> Option<u64> {
    match root {
        AssetRoot::Dir(dir) => std::fs::metadata(dir.join(path)).ok().map(|m| m.len()),
        AssetRoot::Builtin => builtin_asset(path).map(|b| b.len() as u64),
    }
}

/// The bytes of a built-in file.
pub fn builtin_asset(path: &str) -> Option<&'static [u8]> {
    BUILTIN_ASSETS.iter().find(|(n, _)| *n == path).map(|(_, b)| *b)
}

/// The parsed forms of built-in files, kept for the life of the process: a built-in file's bytes
/// never change, so parsing them again (the 16,000-triangle meshes, the Allegro URDF: a few
/// milliseconds each) gives the same value, and a process that builds many scenarios (the Python
/// binding, the fuzzer, tests) parses each once. Keyed by the file's path and a parameter's bits
/// (a mesh's scale); only successful parses are kept, and at most [`PARSED_BUILTIN_LIMIT`]
/// entries per kind (a key past that is parsed every time). Files on disk are never cached: they
/// may change between reads.
pub struct ParsedBuiltins<T> {
    entries: std::sync::Mutex<Vec<((String, u64), T)>>,
}

/// The most parsed values a [`ParsedBuiltins`] keeps.
pub const PARSED_BUILTIN_LIMIT: usize = 32;

impl<T: Clone> ParsedBuiltins<T> {
    /// An empty cache (for a `static`).
    pub const fn new() -> Self {
        ParsedBuiltins { entries: std::sync::Mutex::new(Vec::new()) }
    }

    /// The parsed value of the built-in file `path` with parameter bits `param`: a clone of the
    /// kept one, or `parse()`'s, kept if it succeeded and there is room.
    pub fn get_or_parse<E>(&self, path: &str, param: u64, parse: impl FnOnce() -> Result<T, E>) -> Result<T, E> {
        let found = self
            .entries
            .lock()
            .ok()
            .and_then(|list| list.iter().find(|((p, b), _)| p == path && *b == param).map(|(_, v)| v.clone()));
        if let Some(v) = found {
            return Ok(v);
        }
        let v = parse()?;
        if let Ok(mut list) = self.entries.lock()
            && list.len() < PARSED_BUILTIN_LIMIT
            && !list.iter().any(|((p, b), _)| p == path && *b == param)
        {
            list.push(((path.to_string(), param), v.clone()));
        }
        Ok(v)
    }
}

impl<T: Clone> Default for ParsedBuiltins<T> {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn files_are_read_relative_to_the_scenario_directory() {
        let dir = std::env::temp_dir().join(format!("dynshape-assets-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("a.txt"), b"abc").unwrap();
        let root = AssetRoot::of_scenario_file(&dir.join("scene.toml"));
        assert_eq!(read_asset(&root, "a.txt", "hand.urdf").unwrap(), b"abc");
        let e = read_asset(&root, "missing.txt", "hand.urdf").unwrap_err().to_string();
        assert!(e.contains("hand.urdf") && e.contains("missing.txt"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_bare_file_name_reads_from_the_current_directory() {
        assert_eq!(AssetRoot::of_scenario_file(Path::new("scene.toml")), AssetRoot::default());
    }

    #[test]
    fn unknown_builtin_files_are_errors_naming_the_field() {
        let e = read_asset(&AssetRoot::Builtin, "nope.urdf", "hand.urdf").unwrap_err().to_string();
        assert!(e.contains("hand.urdf") && e.contains("nope.urdf"), "{e}");
        assert!(read_asset(&AssetRoot::Builtin, " ", "object.shape.file").is_err());
    }
}

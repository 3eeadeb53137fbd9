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

/// `(path, bytes)` of the licence and provenance files of the built-in files' directories
/// ([`BUILTIN_ASSETS`]), paths relative to `crates/dynshape/data/`: `dynshape scenarios --export`
/// writes them beside the files it exports.
pub const BUILTIN_NOTICES: &[(&str, &[u8])] = &[
    ("hands/trifingerpro/LICENSE", include_bytes!("../../data/hands/trifingerpro/LICENSE")),
    ("hands/trifingerpro/MANIFEST.md", include_bytes!("../../data/hands/trifingerpro/MANIFEST.md")),
    ("hands/allegro_right/LICENSE.TXT", include_bytes!("../../data/hands/allegro_right/LICENSE.TXT")),
    ("hands/allegro_right/LICENSE.drake.TXT", include_bytes!("../../data/hands/allegro_right/LICENSE.drake.TXT")),
    ("hands/allegro_right/MANIFEST.md", include_bytes!("../../data/hands/allegro_right/MANIFEST.md")),
    ("hands/leap_hand_right/LICENSE", include_bytes!("../../data/hands/leap_hand_right/LICENSE")),
    ("hands/leap_hand_right/MANIFEST.md", include_bytes!("../../data/hands/leap_hand_right/MANIFEST.md")),
    ("hands/leap_hand_right/README.md", include_bytes!("../../data/hands/leap_hand_right/README.md")),
    ("objects/factory_pegs/LICENSE.txt", include_bytes!("../../data/objects/factory_pegs/LICENSE.txt")),
    ("objects/factory_pegs/MANIFEST.md", include_bytes!("../../data/objects/factory_pegs/MANIFEST.md")),
    (
        "objects/factory_pegs/factory-acknowledgments.txt",
        include_bytes!("../../data/objects/factory_pegs/factory-acknowledgments.txt"),
    ),
    ("objects/ycb/LICENSE.txt", include_bytes!("../../data/objects/ycb/LICENSE.txt")),
    ("objects/ycb/LICENSE.drake_sdf.TXT", include_bytes!("../../data/objects/ycb/LICENSE.drake_sdf.TXT")),
    ("objects/ycb/MANIFEST.md", include_bytes!("../../data/objects/ycb/MANIFEST.md")),
    ("objects/ycb/README.drake_models.md", include_bytes!("../../data/objects/ycb/README.drake_models.md")),
];

/// The built-in files (and their directories' licence and provenance files) a scenario naming
/// the built-in files `named` needs: every file of [`BUILTIN_ASSETS`] and [`BUILTIN_NOTICES`] in
/// the directory of a named one (a URDF may need its siblings).
pub fn builtin_files_beside(named: &[&str]) -> Vec<(&'static str, &'static [u8])> {
    let dir = |p: &str| p.rsplit_once('/').map_or(String::new(), |(d, _)| d.to_string());
    let dirs: Vec<String> = named.iter().map(|p| dir(p)).collect();
    BUILTIN_ASSETS.iter().chain(BUILTIN_NOTICES).filter(|(p, _)| dirs.contains(&dir(p))).copied().collect()
}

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

/// The kinds of files read, each with the largest size read ([`FileKind::max_bytes`]). A file is
/// read only when it is a regular file (not a directory, a device such as `/dev/zero`, a FIFO or a
/// socket), and never past its kind's limit, so that no input can make a read hang or fill the
/// memory before the checks run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum FileKind {
    /// A scenario file (TOML).
    Scenario,
    /// A hand description (URDF or MJCF).
    Urdf,
    /// An object's mesh (OBJ or STL).
    Mesh,
    /// A disturbance torque series (CSV).
    Series,
    /// A planner checkpoint (JSON).
    Checkpoint,
    /// Any other file a scenario names.
    Other,
}

/// The largest scenario file read, bytes (16 MiB).
pub const MAX_SCENARIO_FILE_BYTES: u64 = 16 << 20;
/// The largest URDF file read, bytes (64 MiB).
pub const MAX_URDF_FILE_BYTES: u64 = 64 << 20;
/// The largest mesh file read, bytes (1 GiB).
pub const MAX_MESH_FILE_BYTES: u64 = 1 << 30;
/// The largest torque-series file read, bytes (1 GiB).
pub const MAX_SERIES_FILE_BYTES: u64 = 1 << 30;
/// The largest checkpoint file read, bytes (1 GiB).
pub const MAX_CHECKPOINT_FILE_BYTES: u64 = 1 << 30;
/// The largest other file read, bytes (1 GiB).
pub const MAX_OTHER_FILE_BYTES: u64 = 1 << 30;

impl FileKind {
    /// The largest file of this kind that is read, bytes.
    pub const fn max_bytes(self) -> u64 {
        match self {
            FileKind::Scenario => MAX_SCENARIO_FILE_BYTES,
            FileKind::Urdf => MAX_URDF_FILE_BYTES,
            FileKind::Mesh => MAX_MESH_FILE_BYTES,
            FileKind::Series => MAX_SERIES_FILE_BYTES,
            FileKind::Checkpoint => MAX_CHECKPOINT_FILE_BYTES,
            FileKind::Other => MAX_OTHER_FILE_BYTES,
        }
    }

    /// What the file is, for messages.
    pub const fn what(self) -> &'static str {
        match self {
            FileKind::Scenario => "a scenario file (TOML)",
            FileKind::Urdf => "a URDF or MJCF file",
            FileKind::Mesh => "a mesh file (OBJ or STL)",
            FileKind::Series => "a torque-series file (CSV)",
            FileKind::Checkpoint => "a checkpoint file (JSON)",
            FileKind::Other => "a file",
        }
    }
}

/// Why a file was not read: what is wrong and what would fix it. Neither quotes the file's content.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FileRefusal {
    /// What is wrong (names the file).
    pub reason: String,
    /// What would fix it.
    pub fix: String,
}

impl std::fmt::Display for FileRefusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}; fix: {}", self.reason, self.fix)
    }
}

/// The bytes of the file at `path`, a file of `kind`: the one function every file a scenario or a
/// command names is read with. Refuses, before opening it, anything but a regular file (a
/// directory, a device, a FIFO, a socket: opening a FIFO or reading `/dev/urandom` would never
/// end), and reads at most [`FileKind::max_bytes`] (files whose size the system does not report,
/// such as those under `/proc`, are cut off there too).
pub fn read_file(path: &Path, kind: FileKind) -> Result<Vec<u8>, FileRefusal> {
    use std::io::Read;
    let shown = path.display();
    let limit = kind.max_bytes();
    let not_regular = |t: std::fs::FileType| {
        let what = file_type_name(t);
        FileRefusal {
            reason: format!("`{shown}` is {what}, not a regular file"),
            fix: format!("give the path of {}", kind.what()),
        }
    };
    let cannot = |e: std::io::Error| FileRefusal {
        reason: format!("cannot read `{shown}`: {e}"),
        fix: "check the path and its permissions".to_string(),
    };
    let too_large = |len: String| FileRefusal {
        reason: format!("`{shown}` is {len} bytes, past the limit of {limit} bytes for {}", kind.what()),
        fix: "give a smaller file (docs/scenario.md lists the size limits)".to_string(),
    };
    // The type is checked before opening: opening a FIFO for reading waits for a writer.
    let meta = std::fs::metadata(path).map_err(cannot)?;
    if !meta.file_type().is_file() {
        return Err(not_regular(meta.file_type()));
    }
    if meta.len() > limit {
        return Err(too_large(meta.len().to_string()));
    }
    let file = std::fs::File::open(path).map_err(cannot)?;
    // The file opened may not be the one checked (a rename in between): check it again.
    let opened = file.metadata().map_err(cannot)?;
    if !opened.file_type().is_file() {
        return Err(not_regular(opened.file_type()));
    }
    let mut bytes = Vec::with_capacity(usize::try_from(opened.len().min(limit)).unwrap_or(0));
    file.take(limit + 1).read_to_end(&mut bytes).map_err(cannot)?;
    if bytes.len() as u64 > limit {
        return Err(too_large(format!("more than {limit}")));
    }
    Ok(bytes)
}

/// What a file that is not a regular one is, for messages.
fn file_type_name(t: std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a FIFO (named pipe)";
        }
        if t.is_char_device() || t.is_block_device() {
            return "a device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if t.is_dir() { "a directory" } else { "not a regular file" }
}

/// The text of a file's bytes: UTF-8 without NUL or other control characters but tab, line feed,
/// carriage return and form feed. `shown` names the file and `what` what it should be. A binary
/// file (or a list of NUL-separated entries such as `/proc/self/environ`) is refused without
/// quoting any of it.
pub fn text_of(bytes: Vec<u8>, shown: &str, what: &str) -> Result<String, FileRefusal> {
    let refuse = |why: &str, at: usize, bytes: &[u8]| {
        let line = bytes[..at].iter().filter(|&&b| b == b'\n').count() + 1;
        FileRefusal {
            reason: format!("{shown} is not a text file ({why} on line {line})"),
            fix: format!("give {what}"),
        }
    };
    if let Some(at) = bytes.iter().position(|&b| b < 0x20 && !matches!(b, b'\t' | b'\n' | b'\r' | 0x0c) || b == 0x7f) {
        return Err(refuse("a control character", at, &bytes));
    }
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        refuse("not UTF-8", at, e.as_bytes())
    })
}

/// The bytes of the file `path` named by the scenario field `field` (read as [`FileKind::Other`]).
/// See [`read_asset_as`].
pub fn read_asset(root: &AssetRoot, path: &str, field: &str) -> Result<Vec<u8>, Error> {
    read_asset_as(root, path, field, FileKind::Other)
}

/// The bytes of the file `path` of `kind` named by the scenario field `field`, read with
/// [`read_file`]. The error names the field, the file it resolved to, the reason and the fix.
pub fn read_asset_as(root: &AssetRoot, path: &str, field: &str, kind: FileKind) -> Result<Vec<u8>, Error> {
    if path.trim().is_empty() {
        return Err(Error::invalid(field, "the file name is empty", "give the path of the file"));
    }
    match root {
        AssetRoot::Dir(dir) => read_file(&dir.join(path), kind).map_err(|r| {
            let fix = if r.fix.starts_with("check the path") {
                "give a path relative to the scenario file's directory (or an absolute path)".to_string()
            } else {
                r.fix
            };
            Error::invalid(field, r.reason, fix)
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

/// Files on disk parsed during one sweep, while a [`SweepFiles`] guard lives on this thread: a
/// map's nodes (a scenario with one or two fields changed) read the same hand and mesh files, and
/// a 40 MB mesh parsed at every node of a 21 x 21 map would take minutes. Keyed by the file's path
/// under its root, its length and modification time (a file changed between nodes is read again),
/// the parse parameter's bits and the parsed type. Outside a sweep nothing is kept: files on disk
/// may change between calls.
pub struct SweepFiles {
    _not_send: std::marker::PhantomData<*const ()>,
}

type SweepEntry =
    ((std::path::PathBuf, u64, Option<std::time::SystemTime>, u64, std::any::TypeId), Box<dyn std::any::Any>);

thread_local! {
    static SWEEP_FILES: std::cell::RefCell<Option<Vec<SweepEntry>>> = const { std::cell::RefCell::new(None) };
}

impl SweepFiles {
    /// Starts keeping parsed disk files on this thread until the guard is dropped.
    pub fn begin() -> SweepFiles {
        SWEEP_FILES.with(|c| *c.borrow_mut() = Some(Vec::new()));
        SweepFiles { _not_send: std::marker::PhantomData }
    }
}

impl Drop for SweepFiles {
    fn drop(&mut self) {
        SWEEP_FILES.with(|c| *c.borrow_mut() = None);
    }
}

/// The parsed file `path` (under `root`) with parameter bits `param`: from the current sweep's
/// files when a [`SweepFiles`] guard lives and the file is unchanged, else `parse()`'s (kept for
/// the sweep if it succeeded). Built-in files go to their own process-wide caches.
pub fn parse_disk_file<T: Clone + 'static, E>(
    root: &AssetRoot,
    path: &str,
    param: u64,
    parse: impl FnOnce() -> Result<T, E>,
) -> Result<T, E> {
    let AssetRoot::Dir(dir) = root else { return parse() };
    let active = SWEEP_FILES.with(|c| c.borrow().is_some());
    if !active {
        return parse();
    }
    let full = dir.join(path);
    let Ok(meta) = std::fs::metadata(&full) else { return parse() };
    let key = (full, meta.len(), meta.modified().ok(), param, std::any::TypeId::of::<T>());
    let found = SWEEP_FILES.with(|c| {
        c.borrow()
            .as_ref()
            .and_then(|list| list.iter().find(|(k, _)| *k == key).and_then(|(_, v)| v.downcast_ref::<T>().cloned()))
    });
    if let Some(v) = found {
        return Ok(v);
    }
    let v = parse()?;
    SWEEP_FILES.with(|c| {
        if let Some(list) = c.borrow_mut().as_mut()
            && list.len() < PARSED_BUILTIN_LIMIT
        {
            list.push((key, Box::new(v.clone())));
        }
    });
    Ok(v)
}

impl<T: Clone> Default for ParsedBuiltins<T> {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_sweep_parses_a_disk_file_once_until_it_changes() {
        let dir = std::env::temp_dir().join(format!("dynshape-sweep-files-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("m.obj"), "v 0 0 0\n").unwrap();
        let root = super::AssetRoot::Dir(dir.clone());
        let parses = std::cell::Cell::new(0);
        let parse = |param: u64| {
            super::parse_disk_file(&root, "m.obj", param, || {
                parses.set(parses.get() + 1);
                Ok::<_, ()>(parses.get())
            })
        };
        // Outside a sweep: parsed at every call.
        parse(0).unwrap();
        parse(0).unwrap();
        assert_eq!(parses.get(), 2);
        {
            let _sweep = super::SweepFiles::begin();
            assert_eq!(parse(0), Ok(3));
            assert_eq!(parse(0), Ok(3));
            // Another parameter (a scale) is another parse.
            assert_eq!(parse(1), Ok(4));
            // A changed file (its length) is read again.
            std::fs::write(dir.join("m.obj"), "v 0 0 0\nv 1 0 0\n").unwrap();
            assert_eq!(parse(0), Ok(5));
            assert_eq!(parse(0), Ok(5));
        }
        parse(0).unwrap();
        assert_eq!(parses.get(), 6);
        std::fs::remove_dir_all(&dir).unwrap();
    }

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
    fn devices_fifos_and_directories_are_refused_before_reading() {
        for (path, what) in [("/dev/zero", "a device"), ("/dev/urandom", "a device"), ("/tmp", "a directory")] {
            let e = read_file(Path::new(path), FileKind::Mesh).unwrap_err();
            assert!(e.reason.contains(path) && e.reason.contains(what), "{e}");
            assert!(e.fix.contains("a mesh file"), "{e}");
        }
        let dir = std::env::temp_dir().join(format!("dynshape-fifo-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let fifo = dir.join("pipe.urdf");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status().is_ok_and(|s| s.success());
        if made {
            // Opening a FIFO would wait for a writer: the type is checked first.
            let e = read_asset_as(&AssetRoot::Dir(dir.clone()), "pipe.urdf", "hand.urdf", FileKind::Urdf)
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("hand.urdf") && e.contains("FIFO") && e.contains("give the path of a URDF or MJCF file"),
                "{e}"
            );
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn files_are_read_up_to_their_kinds_limit() {
        let dir = std::env::temp_dir().join(format!("dynshape-large-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        // A sparse file just past the URDF limit: refused from its size, never read.
        let big = dir.join("big.urdf");
        std::fs::File::create(&big).unwrap().set_len(MAX_URDF_FILE_BYTES + 1).unwrap();
        let e = read_file(&big, FileKind::Urdf).unwrap_err();
        assert!(e.reason.contains("past the limit") && e.reason.contains("big.urdf"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
        // A file whose size is not reported (/proc) is read only up to the limit.
        let bytes = read_file(Path::new("/proc/self/status"), FileKind::Scenario).unwrap();
        assert!(!bytes.is_empty() && bytes.len() as u64 <= MAX_SCENARIO_FILE_BYTES);
    }

    #[test]
    fn binary_and_nul_separated_files_are_not_text_and_not_quoted() {
        let secret = "DYNSHAPE_TEST_SECRET=s3cr3t-0123456789abcdef";
        let bytes = format!("PATH=/usr/bin\0{secret}\0").into_bytes();
        let e = text_of(bytes, "`env`", "a CSV text file").unwrap_err();
        assert!(e.reason.contains("not a text file") && e.reason.contains("line 1"), "{e}");
        assert!(!e.to_string().contains("s3cr3t") && !e.to_string().contains("PATH"), "{e}");
        assert!(text_of(vec![b'a', 0xff], "f", "x").unwrap_err().reason.contains("not UTF-8"));
        assert_eq!(text_of(b"a\tb\r\n".to_vec(), "f", "x").unwrap(), "a\tb\r\n");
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

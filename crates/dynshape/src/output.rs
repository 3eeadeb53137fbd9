//! Atomic output files: every file the library and the CLI write (JSON results, figures, run
//! exports, the reproduction report) is first written in full to a temporary name in the same
//! directory, `<stem>.tmp-<pid>-<n>.<ext>`, and then renamed onto its final name. A run that is
//! interrupted or fails midway therefore leaves either the old file or the new one under the final
//! name, never a partial file (a temporary file may be left behind by a killed process; its name
//! says which process made it). The rename protects against interruption of the process, not
//! against a power loss (the data are not flushed to the disk first).

use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// The temporary name [`write_with`] writes `path` under before renaming it: in the same
/// directory (a rename does not cross file systems), `<stem>.tmp-<pid>-<n>.<ext>`, the extension
/// kept last so that writers which choose the format by extension (the PNG encoder) still see it.
pub fn temporary_path(path: &Path) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let pid = std::process::id();
    let stem = path.file_stem().map_or_else(|| "output".into(), |s| s.to_string_lossy().into_owned());
    let name = match path.extension() {
        Some(ext) => format!("{stem}.tmp-{pid}-{n}.{}", ext.to_string_lossy()),
        None => format!("{stem}.tmp-{pid}-{n}"),
    };
    path.with_file_name(name)
}

/// Write `path` atomically: `fill` writes the whole content to a temporary file (see
/// [`temporary_path`]), which is then renamed onto `path`. When `fill` or the rename fails, the
/// temporary file is removed and `path` is left as it was (absent, or its old content).
///
/// # Errors
/// The error of `fill`, or of creating, flushing or renaming the file.
pub fn write_with<F>(path: &Path, fill: F) -> io::Result<()>
where
    F: FnOnce(&mut dyn Write) -> io::Result<()>,
{
    persist_via(path, |tmp| {
        let file = std::fs::File::create(tmp)?;
        let mut w = io::BufWriter::new(file);
        fill(&mut w)?;
        w.flush()
    })
}

/// Write `bytes` to `path` atomically ([`write_with`]).
///
/// # Errors
/// Creating, writing or renaming the file failed.
pub fn write(path: &Path, bytes: impl AsRef<[u8]>) -> io::Result<()> {
    write_with(path, |w| w.write_all(bytes.as_ref()))
}

/// Let `make` create the file at a temporary path (for writers that take a path, such as the PNG
/// encoder), then rename it onto `path`; on failure remove whatever `make` left and keep `path`
/// as it was. `make`'s own error type is kept; a failed rename is turned into it by `rename_error`.
///
/// # Errors
/// The error of `make`, or the failed rename through `rename_error`.
pub fn persist_with<E>(
    path: &Path,
    make: impl FnOnce(&Path) -> Result<(), E>,
    rename_error: impl FnOnce(io::Error) -> E,
) -> Result<(), E> {
    let tmp = temporary_path(path);
    if let Err(e) = make(&tmp) {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    if let Err(e) = std::fs::rename(&tmp, path) {
        let _ = std::fs::remove_file(&tmp);
        return Err(rename_error(e));
    }
    Ok(())
}

fn persist_via(path: &Path, make: impl FnOnce(&Path) -> io::Result<()>) -> io::Result<()> {
    persist_with(path, make, |e| e)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("dynshape-output-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn names_in(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> =
            std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        v.sort();
        v
    }

    #[test]
    fn a_writer_failing_midway_leaves_the_old_file_and_no_temporary() {
        let dir = scratch("midway");
        let path = dir.join("result.json");
        write(&path, "old content").unwrap();
        let e = write_with(&path, |w| {
            w.write_all(b"half of the new ")?;
            Err(io::Error::other("injected failure after the first half"))
        })
        .unwrap_err();
        assert!(e.to_string().contains("injected failure"), "{e}");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "old content");
        assert_eq!(names_in(&dir), vec!["result.json".to_string()]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_failing_writer_with_no_old_file_leaves_nothing_under_the_final_name() {
        let dir = scratch("fresh");
        let path = dir.join("grasp.png");
        let r: Result<(), String> = persist_with(
            &path,
            |tmp| {
                std::fs::write(tmp, b"partial").unwrap();
                Err("encoder failed".into())
            },
            |e| e.to_string(),
        );
        assert_eq!(r.unwrap_err(), "encoder failed");
        assert!(names_in(&dir).is_empty(), "{:?}", names_in(&dir));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_successful_write_replaces_the_file_and_keeps_the_extension_on_the_temporary() {
        let dir = scratch("ok");
        let path = dir.join("scatter.png");
        write(&path, "v1").unwrap();
        let mut seen = PathBuf::new();
        persist_with(
            &path,
            |tmp| {
                seen = tmp.to_path_buf();
                std::fs::write(tmp, "v2")
            },
            |e| e,
        )
        .unwrap();
        assert_eq!(seen.extension().unwrap(), "png");
        assert_eq!(seen.parent(), path.parent());
        assert_ne!(seen, path);
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "v2");
        assert_eq!(names_in(&dir), vec!["scatter.png".to_string()]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

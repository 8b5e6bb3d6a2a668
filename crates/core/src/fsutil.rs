//! Atomic file output: every library module that writes a file goes through
//! [`write_atomic`], so nothing is ever half-written.

use std::path::{Path, PathBuf};

/// Produce `path` through a temporary sibling: the directory is created if needed, `make`
/// writes the temporary file (named with the process id, so two processes writing the same file
/// do not collide, and ending in `path`'s own name, so a figure keeps its extension and with it
/// its format), which is then renamed into place. On failure the temporary file is removed:
/// nothing is ever half-written. I/O failures of this function reach the caller as
/// `io_error(the failing path, the error)`.
///
/// # Errors
/// `make`'s error, or `io_error` of the directory or the target.
pub fn write_atomic_with<E>(
    path: &Path,
    make: impl FnOnce(&Path) -> Result<(), E>,
    io_error: impl FnOnce(PathBuf, std::io::Error) -> E,
) -> Result<(), E> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if let Err(e) = std::fs::create_dir_all(dir) {
        return Err(io_error(dir.to_path_buf(), e));
    }
    let name = path.file_name().and_then(|s| s.to_str()).unwrap_or("out");
    let tmp = dir.join(format!(".tmp-{}-{name}", std::process::id()));
    let res = make(&tmp)
        .and_then(|_| std::fs::rename(&tmp, path).map_err(|e| io_error(path.to_path_buf(), e)));
    if res.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    res
}

/// A file that could not be written: the failing path (the directory, the temporary file or
/// the target) and the I/O error. Each library error type converts it (`From`), so callers
/// write `fsutil::write_atomic(path, bytes)?`.
#[derive(Debug, thiserror::Error)]
#[error("{}: {cause}", path.display())]
pub struct WriteError {
    /// The failing path.
    pub path: PathBuf,
    /// The I/O error.
    pub cause: std::io::Error,
}

/// Write `bytes` to `path` atomically ([`write_atomic_with`]), the temporary file synced before
/// the rename.
///
/// # Errors
/// [`WriteError`] naming the failing path.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    write_atomic_buffered(path, |w| std::io::Write::write_all(w, bytes))
}

/// Write `path` atomically ([`write_atomic_with`]) through a buffered writer that `fill`
/// writes into; flushed and synced before the rename.
///
/// # Errors
/// [`WriteError`] naming the failing path.
pub fn write_atomic_buffered(
    path: &Path,
    fill: impl FnOnce(&mut std::io::BufWriter<std::fs::File>) -> std::io::Result<()>,
) -> Result<(), WriteError> {
    use std::io::Write;
    write_atomic_with(
        path,
        |tmp| {
            (|| {
                let mut w = std::io::BufWriter::new(std::fs::File::create(tmp)?);
                fill(&mut w)?;
                w.flush()?;
                w.get_ref().sync_all()
            })()
            .map_err(|cause| WriteError {
                path: tmp.to_path_buf(),
                cause,
            })
        },
        |path, cause| WriteError { path, cause },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_whole_files_and_leaves_no_temporary() {
        let dir = std::env::temp_dir().join(format!("sg-fsutil-{}", std::process::id()));
        let path = dir.join("sub").join("f.bin");
        write_atomic(&path, b"abc").unwrap();
        write_atomic(&path, b"de").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"de");
        let names: Vec<_> = std::fs::read_dir(path.parent().unwrap())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("f.bin")]);
        // A target that is a directory fails, names the target, and leaves nothing behind.
        let failed = write_atomic(&dir.join("sub"), b"x").unwrap_err();
        assert_eq!(failed.path, dir.join("sub"));
        assert!(
            failed
                .to_string()
                .starts_with(&dir.join("sub").display().to_string())
        );
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_failing_writer_leaves_nothing_and_keeps_the_old_file() {
        let dir = std::env::temp_dir().join(format!("sg-fsutil-with-{}", std::process::id()));
        let path = dir.join("fig.svg");
        write_atomic(&path, b"old").unwrap();
        let mut seen = None;
        let r: Result<(), String> = write_atomic_with(
            &path,
            |tmp| {
                seen = Some(tmp.to_path_buf());
                std::fs::write(tmp, b"half").unwrap();
                Err("drawing failed".into())
            },
            |p, e| format!("{}: {e}", p.display()),
        );
        assert_eq!(r.unwrap_err(), "drawing failed");
        // The temporary file kept the target's extension, and is gone.
        let tmp = seen.unwrap();
        assert_eq!(tmp.extension().unwrap(), "svg");
        assert!(!tmp.exists());
        assert_eq!(std::fs::read(&path).unwrap(), b"old");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

//! Atomic file output: every library module that writes a file goes through
//! [`write_atomic`], so nothing is ever half-written.

use std::path::{Path, PathBuf};

/// Write `bytes` to `path` through a temporary sibling (named with the process id, so two
/// processes writing the same file do not collide), synced, then renamed into place; the
/// directory is created if needed. On failure the temporary file is removed and the path that
/// failed is returned with the error.
///
/// # Errors
/// The failing path (the directory, the temporary file or the target) and the I/O error.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), (PathBuf, std::io::Error)> {
    use std::io::Write;
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(|e| (dir.to_path_buf(), e))?;
    let name = path.file_name().and_then(|s| s.to_str()).unwrap_or("out");
    let tmp = dir.join(format!(".tmp-{}-{name}", std::process::id()));
    let res = std::fs::File::create(&tmp)
        .and_then(|mut f| f.write_all(bytes).and_then(|_| f.sync_all()))
        .map_err(|e| (tmp.clone(), e))
        .and_then(|_| std::fs::rename(&tmp, path).map_err(|e| (path.to_path_buf(), e)));
    if res.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    res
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
        let (failed, _) = write_atomic(&dir.join("sub"), b"x").unwrap_err();
        assert_eq!(failed, dir.join("sub"));
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

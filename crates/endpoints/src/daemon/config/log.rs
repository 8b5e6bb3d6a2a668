//! The `[log]` section of the daemon's configuration: the limits of the rotated log sets
//! ([`crate::daemon::log`] writes them) and their validation.

use super::ConfigError;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Default `max_bytes`: 16 MiB (about 55 minutes of the daemon's `.tlog` at 5 kB/s).
pub const DEFAULT_MAX_BYTES: u64 = 16 << 20;
/// Default `max_files`.
pub const DEFAULT_MAX_FILES: u32 = 32;
/// Default `total_bytes`: 256 MiB per log (about 15 hours of `.tlog`).
pub const DEFAULT_TOTAL_BYTES: u64 = 256 << 20;
/// The smallest `max_bytes` (a file must hold many records).
pub const MIN_MAX_BYTES: u64 = 64 << 10;
/// The largest `max_bytes` and `total_bytes` (1 TiB: anything more is a typo).
pub const MAX_BYTES_LIMIT: u64 = 1 << 40;
/// The largest `max_files`.
pub const MAX_FILES_LIMIT: u32 = 100_000;

/// Raw `[log]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawLog {
    /// Bytes per file before it is rotated.
    pub max_bytes: Option<i64>,
    /// Files kept per log (the active one included).
    pub max_files: Option<i64>,
    /// Bytes kept per log in all its files.
    pub total_bytes: Option<i64>,
    /// The text log's active file (the journal gets everything anyway).
    pub text: Option<String>,
}

/// Size and count limits of one log's files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct LogLimits {
    /// Bytes per file.
    pub max_bytes: u64,
    /// Files kept (the active one included).
    pub max_files: u32,
    /// Bytes kept in all.
    pub total_bytes: u64,
}

impl Default for LogLimits {
    fn default() -> Self {
        Self {
            max_bytes: DEFAULT_MAX_BYTES,
            max_files: DEFAULT_MAX_FILES,
            total_bytes: DEFAULT_TOTAL_BYTES,
        }
    }
}

/// Validated `[log]`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct LogConfig {
    /// The limits (each log on its own).
    pub limits: LogLimits,
    /// The text log, if any.
    pub text: Option<PathBuf>,
}

/// Why `path` cannot be a log's active file as things stand (it is a directory, or its
/// directory is a file); a directory that does not exist yet is fine (it is created).
pub fn path_problem(path: &Path) -> Option<String> {
    if path.is_dir() {
        return Some(format!("{} is a directory", path.display()));
    }
    let mut dir = path.parent();
    while let Some(d) = dir {
        if d.as_os_str().is_empty() {
            break;
        }
        match std::fs::metadata(d) {
            Ok(m) if m.is_dir() => break,
            Ok(_) => {
                return Some(format!(
                    "{}: {} is a file, not a directory",
                    path.display(),
                    d.display()
                ));
            }
            Err(_) => dir = d.parent(),
        }
    }
    None
}

impl LogConfig {
    /// Validate `raw` (`file` names the configuration in errors).
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] naming `log.max_bytes`, `log.max_files`, `log.total_bytes` or
    /// `log.text`.
    pub fn from_raw(raw: &RawLog, file: &Path) -> Result<Self, ConfigError> {
        let bad = |field: &str, reason: String| ConfigError::Invalid {
            file: file.to_path_buf(),
            field: field.to_string(),
            reason,
        };
        let bytes = |field: &str, v: Option<i64>, default: u64| -> Result<u64, ConfigError> {
            let Some(v) = v else { return Ok(default) };
            let lo = i64::try_from(MIN_MAX_BYTES).unwrap_or(i64::MAX);
            let hi = i64::try_from(MAX_BYTES_LIMIT).unwrap_or(i64::MAX);
            if (lo..=hi).contains(&v) {
                Ok(v as u64)
            } else {
                Err(bad(
                    field,
                    format!("{v} bytes outside {MIN_MAX_BYTES}..={MAX_BYTES_LIMIT}"),
                ))
            }
        };
        let max_bytes = bytes("log.max_bytes", raw.max_bytes, DEFAULT_MAX_BYTES)?;
        let total_bytes = bytes(
            "log.total_bytes",
            raw.total_bytes,
            DEFAULT_TOTAL_BYTES.max(max_bytes),
        )?;
        if total_bytes < max_bytes {
            return Err(bad(
                "log.total_bytes",
                format!("{total_bytes} is less than log.max_bytes {max_bytes}"),
            ));
        }
        let max_files = match raw.max_files {
            None => DEFAULT_MAX_FILES,
            Some(v) if (1..=i64::from(MAX_FILES_LIMIT)).contains(&v) => v as u32,
            Some(v) => {
                return Err(bad(
                    "log.max_files",
                    format!("{v} outside 1..={MAX_FILES_LIMIT}"),
                ));
            }
        };
        let text = match raw.text.as_deref() {
            None => None,
            Some(t) if t.trim().is_empty() => return Err(bad("log.text", "empty path".into())),
            Some(t) => {
                let p = PathBuf::from(t);
                if let Some(why) = path_problem(&p) {
                    return Err(bad("log.text", why));
                }
                Some(p)
            }
        };
        Ok(Self {
            limits: LogLimits {
                max_bytes,
                max_files,
                total_bytes,
            },
            text,
        })
    }
}

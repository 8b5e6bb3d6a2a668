//! The daemon's logs on disk: the `.tlog` (`[link] tlog`) and the optional text log
//! (`[log] text`), each a set of rotated files bounded by size, count and total
//! (`[log] max_bytes`, `max_files`, `total_bytes`; [`rotate`]), written on a thread of its own
//! ([`writer`]) so a slow or failing disk never delays a guidance tick.
//!
//! A full disk (ENOSPC), a read-only or a deleted directory stops the log, never the guidance:
//! the service loop says so once (STATUSTEXT `WS LOG STOPPED: …` and the journal), the records
//! meanwhile are counted as lost, and the log resumes by itself (tried every second) when it
//! can write again (`WS LOG RESUMED`). docs/daemon.md#logs has the rules and the numbers.

pub mod rotate;
#[cfg(test)]
mod tests;
pub mod writer;

pub use writer::{LogEvent, LogHandle, LogStats};

pub use super::config::log::{
    DEFAULT_MAX_BYTES, DEFAULT_MAX_FILES, DEFAULT_TOTAL_BYTES, LogConfig, LogLimits,
    MAX_BYTES_LIMIT, MAX_FILES_LIMIT, MIN_MAX_BYTES, RawLog, path_problem,
};

/// The STATUSTEXT (severity, text) of a log's state change.
pub fn notice(e: &LogEvent) -> (shearguard_link::dialect::MavSeverity, String) {
    use shearguard_link::dialect::MavSeverity;
    let which = |log: &str| if log == "tlog" { "LOG" } else { "TEXT LOG" };
    match e {
        LogEvent::Stopped { log, short, .. } => (
            MavSeverity::MAV_SEVERITY_WARNING,
            format!("WS {} STOPPED: {short}", which(log)),
        ),
        LogEvent::Resumed { log, lost } => (
            MavSeverity::MAV_SEVERITY_NOTICE,
            format!("WS {} RESUMED, {lost} LOST", which(log)),
        ),
    }
}

/// The text log as a `tracing` writer: each event's line becomes one record.
#[derive(Debug, Clone)]
pub struct TextWriter(pub std::sync::Arc<LogHandle>);

/// One event's bytes, sent as one record when dropped.
#[derive(Debug)]
pub struct TextLine {
    log: std::sync::Arc<LogHandle>,
    buf: Vec<u8>,
}

impl std::io::Write for TextLine {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.buf.extend_from_slice(b);
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl Drop for TextLine {
    fn drop(&mut self) {
        if !self.buf.is_empty() {
            self.log.record(std::mem::take(&mut self.buf));
        }
    }
}

impl<'a> tracing_subscriber::fmt::MakeWriter<'a> for TextWriter {
    type Writer = TextLine;
    fn make_writer(&'a self) -> TextLine {
        TextLine {
            log: self.0.clone(),
            buf: Vec::with_capacity(256),
        }
    }
}

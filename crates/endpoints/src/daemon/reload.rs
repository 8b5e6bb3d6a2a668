//! Reloading the configuration on SIGHUP. The file is read, validated and everything it names
//! loaded (the policy, the SOP, the signing keys: the service's `check_files` inside `read`,
//! and [`Guidance::load`]) off the loop, on tokio's blocking pool; the loop then
//!
//! - **refuses** a file that does not pass, with its error (the field named) in the journal
//!   and `WS RELOAD REFUSED: FIELD` on STATUSTEXT, and keeps the running configuration;
//! - **refuses** a change that only a restart can make ([`restart_only_change`]: the links, the
//!   ids, signing, the `.tlog` and text-log paths, the mode, the command output and its RC
//!   source, the tick mode), naming the field;
//! - **defers** it while an escape is in progress (commanding, a warning, a hand-back being
//!   confirmed): a configuration never changes under a running escape (not the controller,
//!   not a threshold); it applies at the first once-a-second check after the escape ends. A
//!   file refused meanwhile drops the deferred one too (what is applied is never older than
//!   the last file read);
//! - else **applies** it: the new guidance (controller, SOP, detector and F-factor thresholds,
//!   advisory rates, gate, staleness limits) in place of the old, the RC conventions already
//!   read carried over, the new `[log]` limits, `WS CONFIG RELOADED` on STATUSTEXT.

use super::config::{Config, ConfigError};
use super::guidance::Guidance;
use serde::Serialize;
use std::future::Future;
use tokio::sync::mpsc;

/// A configuration loaded for a reload.
pub struct Reloaded {
    /// The validated configuration.
    pub config: Config,
    /// Its guidance, loaded (policy, SOP).
    pub guidance: Guidance,
}

impl std::fmt::Debug for Reloaded {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Reloaded")
            .field("file", &self.config.file)
            .finish_non_exhaustive()
    }
}

/// Why a reload was refused.
#[derive(Debug, Clone)]
pub struct Refused {
    /// The field named by the error, if any.
    pub field: Option<String>,
    /// The whole error.
    pub message: String,
}

impl From<&ConfigError> for Refused {
    fn from(e: &ConfigError) -> Self {
        let field = match e {
            ConfigError::Parse { message, .. } => {
                // toml names an unknown key as "unknown field `x`".
                message
                    .split("unknown field `")
                    .nth(1)
                    .and_then(|r| r.split('`').next())
                    .map(str::to_string)
            }
            _ => e.field().map(str::to_string),
        };
        Self {
            field,
            message: e.to_string(),
        }
    }
}

/// A reload as the loop receives it.
pub type Reload = Result<Box<Reloaded>, Refused>;

/// Reloads applied, refused and deferred.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct ReloadCounters {
    /// Applied.
    pub applied: u64,
    /// Refused (a bad file, or a change that needs a restart).
    pub refused: u64,
    /// Deferred until an escape ended (then applied).
    pub deferred: u64,
}

/// The STATUSTEXT of a refused reload.
pub fn refused_text(r: &Refused) -> String {
    match &r.field {
        Some(f) => format!("WS RELOAD REFUSED: {}", f.to_uppercase()),
        None => "WS RELOAD REFUSED: CONFIG UNREADABLE".into(),
    }
}

/// The first setting that differs between `old` and `new` and can change only with a restart
/// (the fields are compared through their `Debug` form: the configuration types do not all
/// implement `PartialEq`, and every one of them prints all of its values).
pub fn restart_only_change(old: &Config, new: &Config) -> Option<&'static str> {
    let same =
        |a: &dyn std::fmt::Debug, b: &dyn std::fmt::Debug| format!("{a:?}") == format!("{b:?}");
    let fields: [(&'static str, bool); 15] = [
        ("link.address", same(&old.link, &new.link)),
        ("link.system_id", old.system_id == new.system_id),
        ("link.component_id", old.component_id == new.component_id),
        ("link.target_system", old.target_system == new.target_system),
        (
            "link.target_component",
            old.target_component == new.target_component,
        ),
        ("link.signing_key_file", same(&old.signing, &new.signing)),
        ("link.tlog", old.tlog == new.tlog),
        ("link", same(&old.extra_links, &new.extra_links)),
        (
            "link.stream_rate_hz",
            old.stream_rate_hz == new.stream_rate_hz,
        ),
        ("guidance.mode", old.mode == new.mode),
        ("guidance.tick", old.tick == new.tick),
        ("command.output", same(&old.command, &new.command)),
        ("command.source", same(&old.rc_source, &new.rc_source)),
        ("command", same(&old.rc_stated, &new.rc_stated)),
        ("log.text", old.log.text == new.log.text),
    ];
    fields.into_iter().find(|(_, s)| !s).map(|(f, _)| f)
}

/// Load a configuration for a reload: `read` gives it validated (the command line's overrides
/// applied, the files it names checked), then its guidance is loaded.
///
/// # Errors
/// [`Refused`] with the error.
pub fn load(read: &(dyn Fn() -> Result<Config, ConfigError> + Send + Sync)) -> Reload {
    let cfg = read().map_err(|e| Refused::from(&e))?;
    let guidance = Guidance::load(cfg.clone()).map_err(|e| Refused::from(&e))?;
    Ok(Box::new(Reloaded {
        config: cfg,
        guidance,
    }))
}

/// On each SIGHUP, [`load`] with `read` on the blocking pool and send the result. The handler
/// is installed when this is called (inside a runtime).
pub fn on_hangup(
    read: std::sync::Arc<dyn Fn() -> Result<Config, ConfigError> + Send + Sync>,
) -> (mpsc::Receiver<Reload>, impl Future<Output = ()>) {
    use tokio::signal::unix::{SignalKind, signal};
    let (tx, rx) = mpsc::channel(4);
    let hup = signal(SignalKind::hangup()).ok();
    let task = async move {
        let Some(mut hup) = hup else {
            return std::future::pending().await;
        };
        while hup.recv().await.is_some() {
            tracing::info!("SIGHUP: reloading the configuration");
            let read = read.clone();
            let r = tokio::task::spawn_blocking(move || load(read.as_ref()))
                .await
                .unwrap_or_else(|e| {
                    Err(Refused {
                        field: None,
                        message: format!("the reload failed: {e}"),
                    })
                });
            if tx.send(r).await.is_err() {
                return;
            }
        }
    };
    (rx, task)
}

//! The daemon's command line, shared by `shearguard daemon` and the onboard binary
//! `shearguard-daemon` (this crate's `src/main.rs`). It is the binaries' edge, so its errors are
//! `anyhow` with context; everything it calls returns typed errors.

use anyhow::{Context, Result, bail};
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, Args)]
pub struct DaemonArgs {
    /// The configuration file (strict TOML; see systemd/shearguard.toml).
    #[arg(long, default_value = "/etc/shearguard/shearguard.toml")]
    pub config: PathBuf,
    /// Override `[link] address`: udpin:HOST:PORT, udpout:HOST:PORT, tcpin:HOST:PORT,
    /// tcpout:HOST:PORT or serial:PATH:BAUD.
    #[arg(long)]
    pub link: Option<String>,
    /// Override `[guidance] mode`.
    #[arg(long, value_parser = ["advisory", "command"])]
    pub mode: Option<String>,
    /// Override `[guidance] controller`: procedure, onnx:PATH or another controller spec (a
    /// guidance law, ...).
    #[arg(long)]
    pub controller: Option<String>,
    /// Override `[guidance] sop`: the distilled SOP file.
    #[arg(long)]
    pub sop: Option<String>,
    /// Override `[link] tlog`: record every frame here.
    #[arg(long)]
    pub tlog: Option<String>,
    /// Logs as JSON lines (default: plain text; RUST_LOG sets the filter, default info).
    #[arg(long)]
    pub log_json: bool,
    /// Check the configuration and open every file it names (signing keys, policy, SOP, serial
    /// device, the .tlog's directory) as a start would, then exit: 0 and OK, or 2 naming the
    /// field.
    #[arg(long)]
    pub check: bool,
}

/// Run the daemon as its command line asks: read and check the configuration (with the
/// overrides), then `--check` (load everything the configuration names and exit) or serve until
/// SIGTERM.
///
/// # Errors
/// The configuration's error naming the file and field, or the service's.
pub fn run(a: DaemonArgs) -> Result<ExitCode> {
    use crate::daemon::notify::Notifier;
    use crate::daemon::service;
    let cfg = read_config(&a)?;
    if a.check {
        service::check_files(&cfg)?;
        let g = crate::daemon::Guidance::load(cfg)?;
        println!(
            "{}: OK (link {}, {:?} mode, escape by {})",
            a.config.display(),
            g.config().link,
            g.config().mode,
            g.commander()
        );
        return Ok(ExitCode::SUCCESS);
    }
    let text = match &cfg.log.text {
        Some(p) => Some(
            crate::daemon::log::LogHandle::spawn("text", p, cfg.log.limits)
                .with_context(|| format!("starting the text log {}", p.display()))?,
        ),
        None => None,
    };
    service::init_logging_to(a.log_json, text.clone());
    let notifier = Notifier::from_env();
    let reread = Overrides::of(&a);
    let reload: std::sync::Arc<
        dyn Fn() -> Result<crate::daemon::Config, crate::daemon::ConfigError> + Send + Sync,
    > = std::sync::Arc::new(move || reread.read());
    let logs: Vec<_> = text.iter().cloned().collect();
    let stats = service::run_blocking_with(cfg, &notifier, Some(reload), logs);
    if let Some(t) = &text {
        t.close(std::time::Duration::from_secs(2));
    }
    let stats = stats?;
    match stats.end {
        Some(service::ServiceEnd::LinkClosed) => {
            bail!("the link closed (its task ended); exiting for a restart")
        }
        _ => Ok(ExitCode::SUCCESS),
    }
}

/// The configuration file and the command line's overrides of it, to read it again (SIGHUP).
#[derive(Debug, Clone)]
struct Overrides {
    config: PathBuf,
    link: Option<String>,
    tlog: Option<String>,
    mode: Option<String>,
    controller: Option<String>,
    sop: Option<String>,
}

impl Overrides {
    fn of(a: &DaemonArgs) -> Self {
        Self {
            config: a.config.clone(),
            link: a.link.clone(),
            tlog: a.tlog.clone(),
            mode: a.mode.clone(),
            controller: a.controller.clone(),
            sop: a.sop.clone(),
        }
    }

    /// Read, apply the overrides, validate.
    fn read(&self) -> Result<crate::daemon::Config, crate::daemon::ConfigError> {
        use crate::daemon::config::{Config, ConfigError, RawConfig};
        let text = std::fs::read_to_string(&self.config).map_err(|cause| ConfigError::Read {
            file: self.config.clone(),
            cause,
        })?;
        let mut raw: RawConfig = toml::from_str(&text).map_err(|e| ConfigError::Parse {
            file: self.config.clone(),
            message: e.to_string().trim_end().to_string(),
        })?;
        if let Some(l) = &self.link {
            raw.link.address.clone_from(l);
        }
        if let Some(t) = &self.tlog {
            raw.link.tlog = Some(t.clone());
        }
        if self.mode.is_some() {
            raw.guidance.mode.clone_from(&self.mode);
        }
        if self.controller.is_some() {
            raw.guidance.controller.clone_from(&self.controller);
        }
        if self.sop.is_some() {
            raw.guidance.sop.clone_from(&self.sop);
        }
        Config::from_raw(raw, &self.config)
    }
}

/// Read the configuration with the command line's overrides.
fn read_config(a: &DaemonArgs) -> Result<crate::daemon::Config> {
    Overrides::of(a).read().map_err(|e| anyhow::anyhow!("{e}"))
}

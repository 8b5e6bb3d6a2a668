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
    use crate::daemon::config::{Config, RawConfig};
    use crate::daemon::notify::Notifier;
    use crate::daemon::service;
    let text = std::fs::read_to_string(&a.config)
        .with_context(|| format!("reading {}", a.config.display()))?;
    let mut raw: RawConfig = toml::from_str(&text)
        .map_err(|e| anyhow::anyhow!("{}: {}", a.config.display(), e.to_string().trim_end()))?;
    if let Some(l) = a.link {
        raw.link.address = l;
    }
    if let Some(t) = a.tlog {
        raw.link.tlog = Some(t);
    }
    if a.mode.is_some() {
        raw.guidance.mode = a.mode;
    }
    if a.controller.is_some() {
        raw.guidance.controller = a.controller;
    }
    if a.sop.is_some() {
        raw.guidance.sop = a.sop;
    }
    let cfg = Config::from_raw(raw, &a.config)?;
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
    service::init_logging(a.log_json);
    let notifier = Notifier::from_env();
    let stats = service::run_blocking(cfg, &notifier)?;
    match stats.end {
        Some(service::ServiceEnd::LinkClosed) => {
            bail!("the link closed (its task ended); exiting for a restart")
        }
        _ => Ok(ExitCode::SUCCESS),
    }
}

//! The subcommands, one file per group; `src/main.rs` parses and dispatches. Shared here: the
//! warning argument, scenario and controller loading, atomic writes and figures (over
//! [`shearguard::fsutil`], the crate's only atomic writer), printing into a closed pipe.

pub(crate) mod alerts;
pub(crate) mod bench;
pub(crate) mod distill;
pub(crate) mod evaluate;
pub(crate) mod flight;
pub(crate) mod learn;
pub(crate) mod link;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand, ValueEnum};
use nalgebra::Vector3;
use shearguard::contract::Controller;
use shearguard::control::scripted::{ControlTable, Script, ScriptedController};
use shearguard::episode::{self, WarningMode};
use shearguard::eval::campaign::{self, CampaignInfo, CampaignSpec, Shard};
use shearguard::eval::figures;
use shearguard::fsutil::write_atomic_buffered;
use shearguard::plot;
use shearguard::scenario::{self, Scenario};
use shearguard::sim::linear_modes as modes;
use shearguard::sim::run::{self, Episode};
use shearguard::sim::{Outcome, trim};
use shearguard::wind::WindField;
use shearguard::wind::vortex_ring::Kernel;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Clone, Copy, ValueEnum)]
enum WarningArg {
    Fixed,
    Detector,
}

/// `--rta`: the run-time assurance monitor around `onnx:PATH` policies (on by default), or the
/// bare policies (`off`: `onnx:PATH` flies as `onnx-bare:PATH`, `rta:SPEC` as SPEC).
#[derive(Clone, Copy, ValueEnum, Default)]
enum RtaArg {
    #[default]
    On,
    Off,
}

impl RtaArg {
    /// `spec` as this setting flies it.
    fn apply(self, spec: &str) -> String {
        use shearguard::control::rta::RtaMode;
        let mode = match self {
            Self::On => RtaMode::On,
            Self::Off => RtaMode::Off,
        };
        shearguard::control::with_rta(spec, mode)
    }
}

impl From<WarningArg> for WarningMode {
    fn from(w: WarningArg) -> Self {
        match w {
            WarningArg::Fixed => WarningMode::Fixed,
            WarningArg::Detector => WarningMode::Detector,
        }
    }
}

/// Build a controller from its spec for a scenario.
fn build_controller(spec: &str, sc: &Scenario) -> Result<Box<dyn Controller>> {
    shearguard::control::build_for(spec, sc).with_context(|| format!("--controller {spec}"))
}

fn load_scenario(name: &str) -> Result<Scenario> {
    scenario::load(name).with_context(|| format!("loading scenario `{name}`"))
}

/// An I/O failure of [`shearguard::fsutil::write_atomic_with`] on `target`: creating the
/// directory `path`, or renaming into `target`.
fn atomic_io_error(target: &Path, path: PathBuf, e: std::io::Error) -> anyhow::Error {
    let what = if path == target {
        format!("renaming into {}", path.display())
    } else {
        format!("creating directory {}", path.display())
    };
    anyhow::Error::new(e).context(what)
}

/// A figure path must end in `.png` or `.svg`.
fn check_figure_path(path: &Path) -> Result<()> {
    match path.extension().and_then(|e| e.to_str()) {
        Some("png") | Some("svg") => Ok(()),
        _ => bail!("{}: figure must be a .png or .svg file", path.display()),
    }
}

/// Draw a figure into a temporary sibling file, then rename it into place
/// ([`shearguard::fsutil::write_atomic_with`]).
fn plot_atomic(path: &Path, draw: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    check_figure_path(path)?;
    shearguard::fsutil::write_atomic_with(path, draw, |p, e| atomic_io_error(path, p, e))
}

/// Print lines to stdout; a closed pipe (`| head`) ends the output quietly.
fn print_lines(lines: impl IntoIterator<Item = String>) -> Result<()> {
    let mut out = std::io::stdout().lock();
    for l in lines {
        if let Err(e) = writeln!(out, "{l}") {
            if e.kind() == std::io::ErrorKind::BrokenPipe {
                return Ok(());
            }
            return Err(e).context("writing to standard output");
        }
    }
    Ok(())
}

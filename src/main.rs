//! `shearguard`: the command-line interface. Thin over the library: it parses arguments,
//! calls the library, and prints or writes the results.

mod cli;

use anyhow::Result;
use clap::{Parser, Subcommand};
use cli::{alerts, bench, distill, evaluate, flight, learn, link};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "shearguard",
    version,
    about = "Windshear (micro-downburst) escape for a Boeing 737-800: 6-DOF simulation, downburst wind models, trim and modes"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// `--ort-lib`, on the subcommands that may load a policy file through ONNX Runtime (and, for
/// those with subcommands, on each of theirs).
#[derive(clap::Args)]
struct OrtLib {
    /// The ONNX Runtime 1.31 library for policy files (default: $ORT_DYLIB_PATH, else the
    /// .venv/ that `bash scripts/setup-onnxruntime.sh` fills).
    #[arg(long, global = true, value_name = "PATH")]
    ort_lib: Option<PathBuf>,
}

#[derive(Subcommand)]
enum Command {
    /// Fly a scenario through the simulator and print the outcome (and write the 10 Hz trajectory).
    Simulate {
        #[command(flatten)]
        args: flight::SimulateArgs,
        #[command(flatten)]
        ort: OrtLib,
    },
    /// Inspect scenarios.
    Scenario {
        #[command(subcommand)]
        command: flight::ScenarioCommand,
    },
    /// Wind (NED, m/s) and F-factor at a point, or a vertical cross-section of the field.
    Wind(flight::WindArgs),
    /// Trim state, residuals and linear modes of a scenario's initial condition.
    Trim(flight::TrimArgs),
    /// The Miele/Bulirsch abort-landing benchmark (2-D point-mass 727 in Miele's shear):
    /// constant-pitch laws, α holds and the optimal max-min-altitude escape, against the
    /// published values.
    Miele {
        /// Benchmark file (default: the embedded scenarios/benchmarks/miele-abort-landing.toml).
        #[arg(long)]
        file: Option<PathBuf>,
        /// JSON output.
        #[arg(long)]
        json: bool,
    },
    /// The windshear detector's warnings on suites flown passively (the approach mode flies on,
    /// no escape): the nuisance rate with its Wilson interval, the lead time from the true
    /// 1-km F reaching 0.105, the cases with no warning before ground contact — the daemon's
    /// default detector beside the paper's trigger. Writes OUT/SUITE/{alerts.csv,summary.md,summary.json}.
    Alerts(alerts::AlertsArgs),
    /// Choose the detector's settings by the stated search (docs/algorithms.md): every
    /// combination of a grid of `[detector]` values, scored on passive flights of a
    /// windshear-free training suite and hazard training draws. Writes OUT/{tune.csv,
    /// chosen.toml, summary.md}.
    AlertsTune(alerts::TuneArgs),
    /// Evaluation campaign: every controller through every case of a suite, in parallel over the
    /// cores; writes DIR/metrics.csv, DIR/summary.md, DIR/campaign.json and DIR/figures/
    /// (`evaluate merge` joins shard directories).
    Evaluate {
        #[command(flatten)]
        args: evaluate::EvaluateArgs,
        #[command(flatten)]
        ort: OrtLib,
    },
    /// The built-in simulator endpoint: the scenario flown as a fixed-wing ArduPilot-style
    /// autopilot (system 1, component 1) on MAVLink 2 links (UDP, TCP or serial, routed between
    /// as ArduPilot does); RC_CHANNELS_OVERRIDE,
    /// MANUAL_CONTROL and SET_ATTITUDE_TARGET override the controller while fresh (< 0.5 s).
    Vehicle {
        #[command(flatten)]
        args: link::VehicleArgs,
        #[command(flatten)]
        ort: OrtLib,
    },
    /// The scenario's 737-800 and its microburst as the physics of a real ArduPlane SITL
    /// (`arduplane --model JSON:127.0.0.1`): answers SITL's servo frames on UDP 9002 with
    /// the aircraft's state, so that ArduPlane flies the 737 through the burst.
    SitlPhysics(link::SitlPhysicsArgs),
    /// Policy files (`policies/*.onnx`): show, evaluate, or write a random one for tests.
    Policy {
        #[command(subcommand)]
        command: learn::PolicyCommand,
        #[command(flatten)]
        ort: OrtLib,
    },
    /// Learning-curve figures (the paper's Fig. 4: mean ± std over seeds) and AR-PPO's η
    /// trajectory from the `*.curve.csv` files of a directory of runs.
    TrainReport {
        /// Directory with ALGO-sSEED.curve.csv files.
        #[arg(long, default_value = "policies/runs")]
        runs: PathBuf,
        /// Output directory for the figures (the default is under out/, never the shipped
        /// policies/figures, which is written only when named here).
        #[arg(long, default_value = "out/train-report")]
        out: PathBuf,
        /// Moving-average window, iterations.
        #[arg(long, default_value_t = 10)]
        smooth: usize,
    },
    /// Train an escape policy with PPO on the manual reward (mr-ppo) or the meta-learned
    /// reward (ar-ppo); writes the ONNX policy, its learning curve, evaluations and checkpoints.
    Train(Box<learn::TrainArgs>),
    /// Signal conditioning and distillation tools on CSV files: wavelet denoising, (W-)MSSA,
    /// sklearn-exact CART trees, PrefixSpan.
    Signal {
        #[command(subcommand)]
        command: distill::SignalCommand,
    },
    /// Distil a policy (an ONNX file or any controller spec) into a pilot-readable SOP: teacher
    /// rollouts, W-MSSA, control modes + PrefixSpan, CART rules, closed-loop (DAgger)
    /// refinement, open- and closed-loop verification; writes the SOP and a report directory.
    Distill {
        #[command(flatten)]
        args: distill::DistillArgs,
        #[command(flatten)]
        ort: OrtLib,
    },
    /// The MAVLink advisory daemon: telemetry → windshear detector → guidance → STATUSTEXT and
    /// NAMED_VALUE_FLOAT advisories, and (command mode only) RC override / attitude targets.
    /// Runs until SIGTERM/SIGINT; sd_notify READY/WATCHDOG/STOPPING under systemd.
    Daemon {
        #[command(flatten)]
        args: shearguard::daemon::cli::DaemonArgs,
        #[command(flatten)]
        ort: OrtLib,
    },
    /// The vehicle and the daemon in one process over loopback UDP, in command mode, through
    /// approach-low-severe (a low ILS approach on the autopilot into a microburst; --scenario
    /// paper-severe for the paper's encounter): live advisories, the outcome against the same
    /// encounter without assistance, a .tlog, CSVs and a figure.
    Demo {
        #[command(flatten)]
        args: link::DemoArgs,
        #[command(flatten)]
        ort: OrtLib,
    },
    /// A recorded .tlog (pymavlink, MAVProxy, `vehicle --tlog`) through the daemon's detector
    /// and guidance, with the log's timestamps as the clock: the timeline of triggers,
    /// advisories and commands, identical at any speed.
    Replay {
        #[command(flatten)]
        args: link::ReplayArgs,
        #[command(flatten)]
        ort: OrtLib,
    },
    /// Benchmarks (speed targets live here, not in tests).
    Bench {
        #[command(subcommand)]
        command: bench::BenchCommand,
        #[command(flatten)]
        ort: OrtLib,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn run(cli: Cli) -> Result<ExitCode> {
    let ort = match &cli.command {
        Command::Simulate { ort, .. }
        | Command::Evaluate { ort, .. }
        | Command::Vehicle { ort, .. }
        | Command::Policy { ort, .. }
        | Command::Daemon { ort, .. }
        | Command::Replay { ort, .. }
        | Command::Demo { ort, .. }
        | Command::Distill { ort, .. }
        | Command::Bench { ort, .. } => ort.ort_lib.as_deref(),
        _ => None,
    };
    if let Some(p) = ort {
        shearguard::onnx_runtime::set_library_path(p);
    }
    match cli.command {
        Command::Simulate { args, .. } => flight::simulate(args),
        Command::Scenario { command } => flight::scenario_cmd(command),
        Command::Wind(a) => flight::wind_cmd(a),
        Command::Trim(a) => flight::trim_cmd(a),
        Command::Miele { file, json } => flight::miele_cmd(file.as_deref(), json),
        Command::Evaluate { args, .. } => evaluate::evaluate_cmd(args),
        Command::Alerts(a) => alerts::alerts_cmd(a),
        Command::AlertsTune(a) => alerts::tune_cmd(a),
        Command::Vehicle { args, .. } => link::vehicle_cmd(args),
        Command::SitlPhysics(a) => link::sitl_physics_cmd(a),
        Command::Policy { command, .. } => learn::policy_cmd(command),
        Command::Signal { command } => distill::signal_cmd(command),
        Command::Train(a) => learn::train(*a),
        Command::TrainReport { runs, out, smooth } => learn::train_report(&runs, &out, smooth),
        Command::Daemon { args, .. } => shearguard::daemon::cli::run(args),
        Command::Replay { args, .. } => link::replay_cmd(args),
        Command::Demo { args, .. } => link::demo_cmd(args),
        Command::Distill { args, .. } => distill::distill_cmd(args),
        Command::Bench { command, .. } => bench::run(command),
    }
}

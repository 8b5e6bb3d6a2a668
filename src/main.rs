//! `shearguard`: the command-line interface. Thin over the library: it parses arguments,
//! calls the library, and prints or writes the results.

mod cli;

use anyhow::Result;
use clap::{Parser, Subcommand};
use cli::{bench, distill, evaluate, flight, learn, link};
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
    /// The ONNX Runtime 1.31 library for policy files (default: $ORT_DYLIB_PATH, else the
    /// .venv/ that `bash scripts/setup-onnxruntime.sh` fills).
    #[arg(long, global = true, value_name = "PATH")]
    ort_lib: Option<PathBuf>,
}

#[derive(Subcommand)]
enum Command {
    /// Fly a scenario through the simulator and print the outcome (and write the 10 Hz trajectory).
    Simulate(flight::SimulateArgs),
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
    /// Evaluation campaign: every controller through every case of a suite, in parallel over the
    /// cores; writes DIR/metrics.csv, DIR/summary.md, DIR/campaign.json and DIR/figures/
    /// (`evaluate merge` joins shard directories).
    Evaluate(evaluate::EvaluateArgs),
    /// The built-in simulator endpoint: the scenario flown as a fixed-wing ArduPilot-style
    /// autopilot (system 1, component 1) on a MAVLink 2 UDP link; RC_CHANNELS_OVERRIDE,
    /// MANUAL_CONTROL and SET_ATTITUDE_TARGET override the controller while fresh (< 0.5 s).
    Vehicle(link::VehicleArgs),
    /// The scenario's 737-800 and its microburst as the physics of a real ArduPlane SITL
    /// (`arduplane --model JSON:127.0.0.1`): answers SITL's servo frames on UDP 9002 with
    /// the aircraft's state, so that ArduPlane flies the 737 through the burst.
    SitlPhysics(link::SitlPhysicsArgs),
    /// Policy files (`policies/*.onnx`): show, evaluate, or write a random one for tests.
    Policy {
        #[command(subcommand)]
        command: learn::PolicyCommand,
    },
    /// Learning-curve figures (the seed's Fig. 4: mean ± std over seeds) and AR-PPO's η
    /// trajectory from the `*.curve.csv` files of a directory of runs.
    TrainReport {
        /// Directory with ALGO-sSEED.curve.csv files.
        #[arg(long, default_value = "policies/runs")]
        runs: PathBuf,
        /// Output directory for the figures.
        #[arg(long, default_value = "policies/figures")]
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
    Distill(distill::DistillArgs),
    /// The MAVLink advisory daemon: telemetry → windshear detector → guidance → STATUSTEXT and
    /// NAMED_VALUE_FLOAT advisories, and (command mode only) RC override / attitude targets.
    /// Runs until SIGTERM/SIGINT; sd_notify READY/WATCHDOG/STOPPING under systemd.
    Daemon(shearguard::daemon::cli::DaemonArgs),
    /// The vehicle and the daemon in one process over loopback UDP through paper-severe, in
    /// command mode: live advisories, the outcome against the same encounter without
    /// assistance, a .tlog, CSVs and a figure.
    Demo(link::DemoArgs),
    /// A recorded .tlog (pymavlink, MAVProxy, `vehicle --tlog`) through the daemon's detector
    /// and guidance, with the log's timestamps as the clock: the timeline of triggers,
    /// advisories and commands, identical at any speed.
    Replay(link::ReplayArgs),
    /// Benchmarks (speed targets live here, not in tests).
    Bench {
        #[command(subcommand)]
        command: bench::BenchCommand,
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
    if let Some(p) = &cli.ort_lib {
        shearguard::onnx_runtime::set_library_path(p);
    }
    match cli.command {
        Command::Simulate(a) => flight::simulate(a),
        Command::Scenario { command } => flight::scenario_cmd(command),
        Command::Wind(a) => flight::wind_cmd(a),
        Command::Trim(a) => flight::trim_cmd(a),
        Command::Miele { file, json } => flight::miele_cmd(file.as_deref(), json),
        Command::Evaluate(a) => evaluate::evaluate_cmd(a),
        Command::Vehicle(a) => link::vehicle_cmd(a),
        Command::SitlPhysics(a) => link::sitl_physics_cmd(a),
        Command::Policy { command } => learn::policy_cmd(command),
        Command::Signal { command } => distill::signal_cmd(command),
        Command::Train(a) => learn::train(*a),
        Command::TrainReport { runs, out, smooth } => learn::train_report(&runs, &out, smooth),
        Command::Daemon(a) => shearguard::daemon::cli::run(a),
        Command::Replay(a) => link::replay_cmd(a),
        Command::Demo(a) => link::demo_cmd(a),
        Command::Distill(a) => distill::distill_cmd(a),
        Command::Bench { command } => bench::run(command),
    }
}

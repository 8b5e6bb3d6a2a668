//! `bench …`: the benchmarks (speed targets are measured here, never asserted in tests).

use super::*;

/// Run one `bench` subcommand.
pub(crate) fn run(command: BenchCommand) -> Result<ExitCode> {
    match command {
        BenchCommand::Policy {
            file,
            batch,
            iters,
            json,
        } => {
            let bytes =
                std::fs::read(&file).with_context(|| format!("reading {}", file.display()))?;
            let b = shearguard::onnx_runtime::bench(&bytes, batch, iters, 7)
                .with_context(|| format!("benchmarking {}", file.display()))?;
            if !json {
                eprintln!(
                    "bench policy ({} bytes, obs {} -> {:?} -> 4): ONNX Runtime {:.2} µs single, {:.1} µs batch {}; Rust {:.2} µs single, {:.1} µs batch; max |diff| {:.2e}",
                    b.file_bytes,
                    b.n_obs,
                    b.hidden,
                    b.ort_single_us,
                    b.ort_batch_us,
                    b.batch,
                    b.rust_single_us,
                    b.rust_batch_us,
                    b.max_abs_diff
                );
            }
            println!("{}", serde_json::to_string_pretty(&b)?);
            Ok(ExitCode::SUCCESS)
        }
        BenchCommand::Train {
            steps,
            threads,
            algo,
            activation,
            repeat,
            json,
        } => {
            let sc =
                shearguard::scenario::load("paper-nominal").context("loading paper-nominal")?;
            let alg = shearguard::learn::ppo::Algorithm::parse(&algo)
                .context("--algo: ar-ppo | mr-ppo")?;
            let acts = activation
                .split(',')
                .map(|a| {
                    shearguard::learn::nn::Activation::parse(a.trim())
                        .with_context(|| format!("--activation `{a}`: rational-tanh | libm-tanh"))
                })
                .collect::<Result<Vec<_>>>()?;
            let b = shearguard::training::bench_train_series(
                &sc,
                alg,
                steps,
                threads.max(1),
                &acts,
                repeat,
            )
            .context("training benchmark")?;
            if json {
                println!("{}", serde_json::to_string_pretty(&b)?);
            } else {
                print!("{b}");
            }
            Ok(ExitCode::SUCCESS)
        }
        BenchCommand::Replay { tlog, repeat, json } => bench_replay_cmd(&tlog, repeat, json),
        BenchCommand::Latency {
            seconds,
            flood_rate,
            seed,
            rotate,
            json,
        } => bench_latency_cmd(seconds, flood_rate, seed, rotate, json),
        BenchCommand::Routing {
            rate,
            seconds,
            broadcast_every,
            slice,
            bystander,
            json,
        } => bench_routing_cmd(
            &shearguard::bench::routing::RoutingOptions {
                rate_hz: rate,
                seconds,
                broadcast_every,
                slice_s: slice,
                bystander,
            },
            json,
        ),
        BenchCommand::Soak {
            hours,
            seed,
            fault_every,
            out,
            max_bytes,
            max_files,
            total_bytes,
            report,
            json,
        } => {
            let mut o = shearguard::bench::soak::SoakOptions::new(hours * 3600.0, &out);
            o.log = shearguard::daemon::log::LogLimits {
                max_bytes,
                max_files,
                total_bytes,
            };
            o.seed = seed;
            o.random_faults_every_s = (fault_every > 0.0).then_some(fault_every);
            let r = shearguard::bench::soak::run(&o).context("soak")?;
            if let Some(p) = &report {
                shearguard::fsutil::write_atomic(p, serde_json::to_string_pretty(&r)?.as_bytes())
                    .with_context(|| format!("writing {}", p.display()))?;
            }
            if json {
                println!("{}", serde_json::to_string_pretty(&r)?);
            } else {
                shearguard::bench::soak::print(&r)?;
            }
            Ok(ExitCode::SUCCESS)
        }
        BenchCommand::Flood {
            to,
            rate,
            seconds,
            key,
        } => {
            let r = shearguard::bench::daemon::flood(&to, rate, seconds, &key)?;
            shearguard::bench::daemon::print_flood(&r)?;
            Ok(ExitCode::SUCCESS)
        }
        BenchCommand::Distill {
            policy,
            episodes,
            jobs,
            json,
        } => {
            let b = shearguard::distill::pipeline::bench(&policy, episodes, jobs)
                .with_context(|| format!("benchmarking the distillation of `{policy}`"))?;
            if !json {
                eprintln!(
                    "bench distill ({}, {} episodes flown, {} distilled, {} samples, {} threads): distillation {:.2} s (W-MSSA + labels {:.2} s, modes + PrefixSpan {:.3} s, CART + SOP {:.2} s); rollouts {:.2} s",
                    b.teacher,
                    b.episodes,
                    b.kept,
                    b.samples,
                    b.jobs,
                    b.distill_s,
                    b.wmssa_s,
                    b.patterns_s,
                    b.cart_s,
                    b.rollouts_s
                );
            }
            println!("{}", serde_json::to_string_pretty(&b)?);
            Ok(ExitCode::SUCCESS)
        }
        BenchCommand::Campaign {
            suite,
            controllers,
            jobs,
            repeat,
            json,
        } => {
            let list: Vec<String> = controllers
                .split(',')
                .map(|c| c.trim().to_string())
                .collect();
            let b = shearguard::bench::campaign(&suite, &list, jobs, repeat)
                .with_context(|| format!("benchmarking the campaign over {suite}"))?;
            if !json {
                eprintln!(
                    "bench campaign ({}: {} cases × {} controllers = {} runs, {} threads, best of {}): {:.3} s, {:.0} runs/s ({})",
                    b.suite,
                    b.cases,
                    b.controllers.len(),
                    b.runs,
                    b.jobs,
                    b.repeat,
                    b.wall_s,
                    b.runs_per_s,
                    b.machine
                );
            }
            println!("{}", serde_json::to_string_pretty(&b)?);
            Ok(ExitCode::SUCCESS)
        }
        BenchCommand::Detector { samples, json } => {
            let b = shearguard::bench::detector(samples.max(1))
                .context("running the detector benchmark")?;
            if !json {
                eprintln!(
                    "bench detector: default {:.1} ns/sample, paper trigger {:.1} ns/sample ({} samples)",
                    b.default_ns_per_sample, b.paper_ns_per_sample, b.samples
                );
            }
            println!("{}", serde_json::to_string_pretty(&b)?);
            Ok(ExitCode::SUCCESS)
        }
        BenchCommand::Sim {
            steps,
            kernel,
            json,
        } => {
            let k = match kernel {
                KernelArg::Exact => Kernel::Exact,
                KernelArg::Ivan => Kernel::Ivan,
            };
            let b = shearguard::bench::sim(steps, k).context("running the simulator benchmark")?;
            if !json {
                eprintln!(
                    "bench sim ({}): {:.3e} RK4 steps/s ({} steps, {} episodes, {:.2} s); ring {:.3e} evals/s; Dryden {:.3e} advances/s",
                    b.kernel,
                    b.rk4_steps_per_s,
                    b.steps,
                    b.episodes,
                    b.wall_s,
                    b.ring_wind_evals_per_s,
                    b.dryden_advances_per_s
                );
            }
            println!("{}", serde_json::to_string_pretty(&b)?);
            Ok(ExitCode::SUCCESS)
        }
    }
}

#[derive(Subcommand)]
pub(crate) enum BenchCommand {
    /// Training throughput: environment steps/s including PPO updates, on all worker threads.
    Train {
        /// Environment steps.
        #[arg(long, default_value_t = 400_000)]
        steps: u64,
        /// Worker threads.
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// ar-ppo | mr-ppo.
        #[arg(long, default_value = "ar-ppo")]
        algo: String,
        /// The hidden layers' tanh: rational-tanh | libm-tanh, or a comma list run back to
        /// back (ratios to the first).
        #[arg(long, default_value = "rational-tanh")]
        activation: String,
        /// Rounds over the activations.
        #[arg(long, default_value_t = 1)]
        repeat: usize,
        /// Print JSON only.
        #[arg(long)]
        json: bool,
    },
    /// Replay throughput (messages/s) of a .tlog through the daemon's pipeline at max speed
    /// (compare with pymavlink reading the same log: tests/oracles/link_oracle.py --bench).
    Replay {
        /// The .tlog.
        #[arg(long)]
        tlog: PathBuf,
        /// Replays to time (the best is reported).
        #[arg(long, default_value_t = 5)]
        repeat: u32,
        /// Print JSON only.
        #[arg(long)]
        json: bool,
    },
    /// The daemon's telemetry-in → command-out latency on loopback (p50/p99) in a real-time
    /// closed loop with the vehicle, while a second process floods the daemon; 10 Hz deadline
    /// misses.
    Latency {
        /// Seconds of the encounter to fly (commands flow from the trigger, about 11 s).
        #[arg(long, default_value_t = 40.0)]
        seconds: f64,
        /// Flood rate, messages/s (0: none).
        #[arg(long, default_value_t = 20_000.0)]
        flood_rate: f64,
        /// Seed of the link and flood keys.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Fly twice, the daemon's `.tlog` at the default limits and then rotated every 8 KiB,
        /// and report both latencies, their ratio and the rotations.
        #[arg(long)]
        rotate: bool,
        /// Print JSON only.
        #[arg(long)]
        json: bool,
    },
    /// The latency the MAVLink router adds per forwarded frame on loopback: a sender on one
    /// udpin link of a two-link hub, a receiver on the other, paced COMMAND_LONG frames
    /// (addressed and broadcast), against the same frames sent directly (p50/p99/p99.9/max,
    /// rate, losses).
    Routing {
        /// Frames/s.
        #[arg(long, default_value_t = 20_000.0)]
        rate: f64,
        /// Seconds per path (direct and routed each; they alternate in slices).
        #[arg(long, default_value_t = 5.0)]
        seconds: f64,
        /// Every n-th frame is a broadcast (0: none).
        #[arg(long, default_value_t = 4)]
        broadcast_every: u32,
        /// Slice length, s.
        #[arg(long, default_value_t = 0.5)]
        slice: f64,
        /// Also run a second ground station on the receiver's link that must get only the
        /// broadcasts.
        #[arg(long)]
        bystander: bool,
        /// Print JSON only.
        #[arg(long)]
        json: bool,
    },
    /// The daemon as a long-running service: vehicle + daemon + ground station at accelerated
    /// time (paused-clock lockstep), encounters in turn, faults injected between the daemon
    /// and the vehicle (loss, delay, duplicates, reordering, corruption, replays, cuts,
    /// reboots); RSS, file descriptors, log bytes, warnings, command latency, recoveries.
    Soak {
        /// Simulated hours.
        #[arg(long, default_value_t = 2.0)]
        hours: f64,
        /// Seed of the faults and the proxy.
        #[arg(long, default_value_t = 23)]
        seed: u64,
        /// About one fault every this many simulated seconds (0: none).
        #[arg(long, default_value_t = 60.0)]
        fault_every: f64,
        /// Output directory (the daemon's rotated .tlog set).
        #[arg(long, default_value = "out/soak")]
        out: PathBuf,
        /// The daemon's `[log] max_bytes` (bytes per .tlog file).
        #[arg(long, default_value_t = 1 << 20)]
        max_bytes: u64,
        /// `[log] max_files`.
        #[arg(long, default_value_t = 8)]
        max_files: u32,
        /// `[log] total_bytes`.
        #[arg(long, default_value_t = 6 << 20)]
        total_bytes: u64,
        /// Write the report as JSON here too.
        #[arg(long)]
        report: Option<PathBuf>,
        /// Print JSON only.
        #[arg(long)]
        json: bool,
    },
    /// The flooder of `bench latency`: forged (wrongly signed) telemetry frames to an address.
    #[command(hide = true)]
    Flood {
        /// Destination, IP:PORT.
        #[arg(long)]
        to: String,
        /// Messages/s.
        #[arg(long)]
        rate: f64,
        /// Seconds.
        #[arg(long)]
        seconds: f64,
        /// The (wrong) signing key, 64 hex characters.
        #[arg(long)]
        key: String,
    },
    /// Distilling N episodes end to end (W-MSSA + modes + PrefixSpan + CART), the teacher's
    /// rollouts timed separately.
    Distill {
        /// Teacher: an ONNX policy file or a controller spec.
        #[arg(long, default_value = "procedure")]
        policy: String,
        /// Escapes to distil (seeded draws of paper-nominal's [randomize] ranges, flown until
        /// that many are kept).
        #[arg(long, default_value_t = 100)]
        episodes: usize,
        /// Worker threads (0: all cores).
        #[arg(long, default_value_t = 0)]
        jobs: usize,
        /// Print JSON only.
        #[arg(long)]
        json: bool,
    },
    /// Campaign throughput: every controller on every case of a suite, nothing written
    /// (the target without the optimal bound: ≥ 500 runs/s on 2 cores).
    Campaign {
        /// The suite.
        #[arg(long, default_value = "scenarios/suites/F.toml")]
        suite: String,
        /// Comma-separated controller specs.
        #[arg(long, default_value = "pid,procedure,pilot")]
        controllers: String,
        /// Worker threads (0: all cores).
        #[arg(long, default_value_t = 0)]
        jobs: usize,
        /// Repetitions (the best is reported).
        #[arg(long, default_value_t = 3)]
        repeat: u32,
        /// Print JSON only.
        #[arg(long)]
        json: bool,
    },
    /// The windshear detector's cost per observation (the default and the paper's trigger).
    Detector {
        /// Observations to feed each detector.
        #[arg(long, default_value_t = 10_000_000)]
        samples: u64,
        /// Print JSON only.
        #[arg(long)]
        json: bool,
    },
    /// RK4 steps/s with the vortex ring + Dryden on one thread, and wind evaluations/s.
    Sim {
        /// RK4 steps to take.
        #[arg(long, default_value_t = 4_000_000)]
        steps: u64,
        /// Ring kernel.
        #[arg(long, value_enum, default_value_t = KernelArg::Exact)]
        kernel: KernelArg,
        /// Print JSON only.
        #[arg(long)]
        json: bool,
    },
    /// Policy inference through ONNX Runtime and in Rust: µs per single-sample and per batch run.
    Policy {
        /// The policy file.
        file: PathBuf,
        /// Batch size.
        #[arg(long, default_value_t = 256)]
        batch: usize,
        /// Runs per repetition.
        #[arg(long, default_value_t = 2000)]
        iters: usize,
        /// Print JSON only.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum KernelArg {
    Exact,
    Ivan,
}

fn bench_replay_cmd(tlog: &Path, repeat: u32, json: bool) -> Result<ExitCode> {
    use shearguard::daemon::replay::{self, Speed};
    let mut best = f64::INFINITY;
    let mut summary = None;
    for _ in 0..repeat.max(1) {
        let cfg = super::link::replay_config(None, Some("command"))?;
        let r = replay::replay(tlog, cfg, Speed::Max, false, |_| {})?;
        best = best.min(r.summary.wall_s);
        summary = Some(r.summary);
    }
    let s = summary.expect("at least one replay");
    let rate = s.records as f64 / best.max(1e-9);
    let j = serde_json::json!({
        "tlog": tlog.display().to_string(),
        "records": s.records,
        "log_duration_s": s.duration_s,
        "ticks": s.ticks,
        "events": s.events,
        "best_wall_s": best,
        "repeat": repeat.max(1),
        "messages_per_s": rate,
    });
    if !json {
        eprintln!(
            "bench replay: {} messages ({:.1} s of log, {} ticks) in {:.4} s (best of {}): {:.0} messages/s",
            s.records,
            s.duration_s,
            s.ticks,
            best,
            repeat.max(1),
            rate
        );
    }
    println!("{}", serde_json::to_string_pretty(&j)?);
    Ok(ExitCode::SUCCESS)
}

fn bench_latency_cmd(
    seconds: f64,
    flood_rate: f64,
    seed: u64,
    rotate: bool,
    json: bool,
) -> Result<ExitCode> {
    let opts = shearguard::bench::daemon::LatencyOptions {
        seconds,
        flood_rate_hz: flood_rate,
        flooder: std::env::current_exe().context("locating this binary for the flooder")?,
        seed,
        tlog_max_bytes: None,
    };
    if rotate {
        let b = shearguard::bench::daemon::latency_rotation(&opts)
            .context("running the latency benchmark with log rotation")?;
        if !json {
            let row = |what: &str, x: &shearguard::bench::daemon::LatencyBench| {
                eprintln!(
                    "bench latency {what}: {} samples, p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs; {} deadline misses",
                    x.samples, x.p50_us, x.p99_us, x.max_us, x.service.deadline_misses
                );
            };
            row("tlog, default limits", &b.steady);
            row("tlog rotated every 8 KiB", &b.rotating);
            eprintln!(
                "rotations {} ({} files deleted; {} in the default-limits run); rotating/default: p50 {:.2}, p99 {:.2}, max {:.2}; load average {}",
                b.rotations,
                b.files_deleted,
                b.rotations_steady,
                b.ratio_p50,
                b.ratio_p99,
                b.ratio_max,
                b.load_average.map_or("?".into(), |l| format!("{l:.2}"))
            );
        }
        println!("{}", serde_json::to_string_pretty(&b)?);
        return Ok(ExitCode::SUCCESS);
    }
    let b = shearguard::bench::daemon::latency(&opts).context("running the latency benchmark")?;
    if !json {
        eprintln!(
            "bench latency: {} samples, p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs; flood {:.0} msg/s ({} sent, {} rejected by the daemon as forged); {} ticks, {} deadline misses, max tick lateness {:.0} µs, max tick compute {:.0} µs; {}",
            b.samples,
            b.p50_us,
            b.p99_us,
            b.max_us,
            b.flood.rate_hz,
            b.flood.sent,
            b.daemon_bad_signature,
            b.service.ticks,
            b.service.deadline_misses,
            b.service.max_tick_lateness_s * 1e6,
            b.service.max_tick_compute_s * 1e6,
            b.outcome
        );
    }
    println!("{}", serde_json::to_string_pretty(&b)?);
    Ok(ExitCode::SUCCESS)
}

fn bench_routing_cmd(
    opts: &shearguard::bench::routing::RoutingOptions,
    json: bool,
) -> Result<ExitCode> {
    let b = shearguard::bench::routing::routing(opts).context("running the routing benchmark")?;
    if !json {
        let p = |x: &shearguard::bench::routing::PathStats| {
            format!(
                "p50 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.0} µs, {:.0} frames/s, {} of {} lost",
                x.p50_us, x.p99_us, x.p999_us, x.max_us, x.achieved_rate_hz, x.lost, x.sent
            )
        };
        eprintln!(
            "bench routing ({:.0} frames/s, {} s per path, load {:?} -> {:?}): direct {}; routed {}; added by routing p50 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs (target p99 <= 50 µs); forward drops {}, frames back to the sender {}; {}",
            b.rate_target_hz,
            b.seconds_per_path,
            b.load_average_start,
            b.load_average_end,
            p(&b.direct),
            p(&b.routed),
            b.added_p50_us,
            b.added_p99_us,
            b.added_p999_us,
            b.hub.hub.forward_dropped,
            b.sender_got_back,
            b.machine
        );
    }
    println!("{}", serde_json::to_string_pretty(&b)?);
    Ok(ExitCode::SUCCESS)
}

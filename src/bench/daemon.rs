//! `shearguard bench latency`: the daemon's telemetry-in → command-out latency on loopback while
//! a second process floods it (`shearguard bench flood`), and whether the 10 Hz guidance
//! deadline holds.
//!
//! # Set-up
//! - The **daemon** ([`service::run_daemon`], on its own thread and tokio runtime) on
//!   `udpin:127.0.0.1:PORT` with MAVLink 2 signing required, command mode, RC override,
//!   telemetry ticks, asking for its inputs at 10 Hz.
//! - The **vehicle** (this thread): a [`VehicleCore`] flying `paper-severe` in real time on the
//!   wall clock (one physics step per 10 ms), its frames signed with the link's key; it
//!   answers the daemon's SET_MESSAGE_INTERVAL and applies its RC override — the closed loop.
//! - The **flood** (a child process, this binary's `bench flood`): MAVLink 2 frames that look
//!   like the autopilot's telemetry (system 1, component 1; NaN and huge angles among them)
//!   signed with a wrong key, at the given rate, to the daemon's port. A udpin link replies to
//!   the last sender of an *accepted* frame, so an accepted flood would steal the command
//!   stream; a forged one is what a hostile or misconfigured sender produces, and every frame
//!   costs the daemon a receive, a CRC and a SHA-256 before it is rejected and counted.
//!
//! # What is measured
//! For each 10 Hz telemetry batch of the vehicle (the step after which ATTITUDE, VFR_HUD,
//! GLOBAL_POSITION_INT and AOA_SSA are all sent): from the moment its last frame was handed to
//! the kernel to the moment the daemon's RC_CHANNELS_OVERRIDE computed from it arrives back
//! (before the next batch), on this process's monotonic clock. Commands flow from the
//! detector's trigger (about 11 s into the encounter) to the end. The daemon's own counters
//! give the deadline misses, the tick lateness and compute time, and how many flood frames it
//! rejected.
//!
//! # Log rotation
//! With [`LatencyOptions::tlog_max_bytes`] the daemon also writes its `.tlog` (every frame in
//! and out) under that per-file limit; [`latency_rotation`] runs the encounter twice in one
//! invocation, the `.tlog` at the default limits (no rotation in the run) and then at a tiny
//! limit (8 KiB, below the smallest a configuration may set, so the file rotates every second
//! or so, its oldest files deleted), and reports both latency sets, their ratio and the
//! rotations the writer made: rotation and deletion happen on the log's own writer thread,
//! never on the tick's path, and this shows it.

use crate::daemon::config::Config;
use crate::daemon::notify::Notifier;
use crate::daemon::service::{self, ServiceStats};
use crate::link::MavMessage;
use crate::link::framing::{encode_frame, parse_frames};
use crate::link::signing::{Signer, SigningKey, SigningSetup};
use crate::link::{MavlinkVersion, vehicle_header};
use crate::vehicle::{ChannelMap, VehicleCore};
use rand::{Rng, SeedableRng};
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Errors of the benchmark.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BenchError {
    /// Set-up or I/O.
    #[error("{what}: {cause}")]
    Io {
        /// What failed.
        what: String,
        /// Why.
        cause: std::io::Error,
    },
    /// The daemon.
    #[error(transparent)]
    Daemon(#[from] service::DaemonError),
    /// The configuration.
    #[error(transparent)]
    Config(#[from] crate::daemon::ConfigError),
    /// The scenario.
    #[error(transparent)]
    Scenario(#[from] crate::scenario::ScenarioError),
    /// The vehicle's controller.
    #[error(transparent)]
    Controller(#[from] crate::control::ControllerError),
    /// A bad option.
    #[error("{0}")]
    Option(String),
}

fn io_err(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> BenchError {
    let what = what.into();
    move |source| BenchError::Io {
        what,
        cause: source,
    }
}

/// Options of `bench latency`.
#[derive(Debug, Clone)]
pub struct LatencyOptions {
    /// Simulated (= wall) seconds to fly, at most the scenario's duration.
    pub seconds: f64,
    /// Flood rate, messages/s (0: no flood).
    pub flood_rate_hz: f64,
    /// The binary to spawn as the flooder (this one).
    pub flooder: PathBuf,
    /// Seed of the keys (link and flood).
    pub seed: u64,
    /// Write the `.tlog` with files of at most this many bytes (`None`: no `.tlog`). Set on
    /// the validated configuration, so it may be below the configurable minimum.
    pub tlog_max_bytes: Option<u64>,
}

/// The flooder's report (its stdout, JSON).
#[derive(Debug, Clone, Default, Serialize, serde::Deserialize)]
pub struct FloodReport {
    /// Datagrams (one message each) sent.
    pub sent: u64,
    /// Send errors (e.g. a full socket buffer).
    pub send_errors: u64,
    /// Seconds it ran.
    pub wall_s: f64,
    /// Achieved rate, messages/s.
    pub rate_hz: f64,
}

/// Result of `bench latency`.
#[derive(Debug, Clone, Serialize)]
pub struct LatencyBench {
    /// Latency samples (telemetry batch → command).
    pub samples: usize,
    /// Median latency, µs.
    pub p50_us: f64,
    /// 90th percentile, µs.
    pub p90_us: f64,
    /// 99th percentile, µs.
    pub p99_us: f64,
    /// Largest, µs.
    pub max_us: f64,
    /// Mean, µs.
    pub mean_us: f64,
    /// Batches after the trigger that got no command before the next batch.
    pub batches_without_command: u64,
    /// Flood rate asked for, messages/s.
    pub flood_target_hz: f64,
    /// What the flooder reports.
    pub flood: FloodReport,
    /// Frames the daemon's link rejected as forged (bad signature).
    pub daemon_bad_signature: u64,
    /// Frames the daemon's link accepted.
    pub daemon_frames_in: u64,
    /// Frames dropped because the daemon's input queue was full.
    pub daemon_dropped_full_queue: u64,
    /// The daemon's loop statistics (ticks, deadline misses, …).
    pub service: ServiceStats,
    /// Outcome of the flight.
    pub outcome: String,
    /// Machine.
    pub machine: String,
    /// Git revision of the build.
    pub git_revision: String,
}

fn key(seed: u64) -> SigningKey {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut k = [0u8; 32];
    rng.fill(&mut k);
    SigningKey::from_bytes(k)
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

struct Flooder(Child);

impl Drop for Flooder {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Run `bench latency` (see the module docs).
///
/// # Errors
/// [`BenchError`].
pub fn latency(opts: &LatencyOptions) -> Result<LatencyBench, BenchError> {
    let scenario = crate::scenario::load("paper-severe")?;
    if !(opts.seconds > 0.0 && opts.seconds <= scenario.duration_s) {
        return Err(BenchError::Option(format!(
            "--seconds {} must be in (0, {}]",
            opts.seconds, scenario.duration_s
        )));
    }
    if !(opts.flood_rate_hz >= 0.0 && opts.flood_rate_hz <= 200_000.0) {
        return Err(BenchError::Option(format!(
            "--flood-rate {} must be in [0, 200000]",
            opts.flood_rate_hz
        )));
    }
    let dir = std::env::temp_dir().join(format!("shearguard-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(io_err(format!("creating {}", dir.display())))?;
    let link_key = key(opts.seed);
    let key_file = dir.join("link.key");
    std::fs::write(&key_file, hex(link_key.as_bytes()))
        .map_err(io_err(format!("writing {}", key_file.display())))?;
    // A free port (the OS chooses; the daemon binds it right after).
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .map_err(io_err("choosing a port"))?
        .port();
    let detector = crate::contract::detector::DetectorConfig {
        clear_after_s: 120.0,
        ..scenario.detector
    };
    let toml = format!(
        "[link]\naddress = \"udpin:127.0.0.1:{port}\"\nsigning_key_file = {:?}\n[guidance]\nmode = \"command\"\n[command]\noutput = \"rc-override\"\nmodes = [\"MANUAL\"]\n{}",
        key_file.display().to_string(),
        crate::demo::detector_toml(&detector)
    );
    let mut cfg = Config::from_toml(&toml, Path::new("<bench>"))?;
    if let Some(max_bytes) = opts.tlog_max_bytes {
        cfg.tlog = Some(dir.join("bench.tlog"));
        cfg.log.limits = crate::daemon::log::LogLimits {
            max_bytes,
            max_files: 4,
            total_bytes: max_bytes.saturating_mul(4),
        };
    }
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let daemon = std::thread::spawn(move || {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(service::DaemonError::Runtime)?;
        let notifier = Notifier::disabled();
        rt.block_on(service::run_daemon(cfg, &notifier, async {
            let _ = stop_rx.await;
        }))
    });
    let result = drive(opts, &scenario, port, &link_key);
    let _ = stop_tx.send(());
    let stats = daemon
        .join()
        .map_err(|_| BenchError::Option("the daemon thread panicked".into()))??;
    let _ = std::fs::remove_dir_all(&dir);
    let (mut lat, misses, flood, outcome) = result?;
    lat.sort_by(f64::total_cmp);
    let link = stats.link.unwrap_or_default();
    let us = |s: f64| s * 1e6;
    Ok(LatencyBench {
        samples: lat.len(),
        p50_us: us(crate::stats::quantile(&lat, 0.5)),
        p90_us: us(crate::stats::quantile(&lat, 0.9)),
        p99_us: us(crate::stats::quantile(&lat, 0.99)),
        max_us: us(lat.last().copied().unwrap_or(f64::NAN)),
        mean_us: us(lat.iter().sum::<f64>() / lat.len().max(1) as f64),
        batches_without_command: misses,
        flood_target_hz: opts.flood_rate_hz,
        flood,
        daemon_bad_signature: link.bad_signature,
        daemon_frames_in: link.frames_in,
        daemon_dropped_full_queue: link.dropped_full_queue,
        service: stats,
        outcome,
        machine: crate::host::machine(),
        git_revision: crate::host::GIT_REVISION.into(),
    })
}

/// The smallest `.tlog` file of [`latency_rotation`]'s rotating run, bytes.
pub const ROTATION_MAX_BYTES: u64 = 8 << 10;

/// Result of [`latency_rotation`].
#[derive(Debug, Clone, Serialize)]
pub struct RotationBench {
    /// The `.tlog` at the default limits (no rotation during the run).
    pub steady: LatencyBench,
    /// The `.tlog` rotated every [`ROTATION_MAX_BYTES`].
    pub rotating: LatencyBench,
    /// Rotations in the rotating run (and in the steady one).
    pub rotations: u64,
    /// Rotations in the steady run.
    pub rotations_steady: u64,
    /// Files deleted in the rotating run.
    pub files_deleted: u64,
    /// Rotating / steady, p50.
    pub ratio_p50: f64,
    /// Rotating / steady, p99.
    pub ratio_p99: f64,
    /// Rotating / steady, max.
    pub ratio_max: f64,
    /// 1-minute load average at the end.
    pub load_average: Option<f64>,
}

/// `bench latency --rotate`: [`latency`] with the `.tlog` at the default limits, then with
/// files of [`ROTATION_MAX_BYTES`] (see the module docs).
///
/// # Errors
/// [`BenchError`].
pub fn latency_rotation(opts: &LatencyOptions) -> Result<RotationBench, BenchError> {
    let steady = latency(&LatencyOptions {
        tlog_max_bytes: Some(crate::daemon::log::LogLimits::default().max_bytes),
        ..opts.clone()
    })?;
    let rotating = latency(&LatencyOptions {
        tlog_max_bytes: Some(ROTATION_MAX_BYTES),
        ..opts.clone()
    })?;
    let tlog = |b: &LatencyBench| b.service.logs.get("tlog").copied().unwrap_or_default();
    let ratio = |a: f64, b: f64| if b > 0.0 { a / b } else { f64::NAN };
    Ok(RotationBench {
        rotations: tlog(&rotating).rotations,
        rotations_steady: tlog(&steady).rotations,
        files_deleted: tlog(&rotating).files_deleted,
        ratio_p50: ratio(rotating.p50_us, steady.p50_us),
        ratio_p99: ratio(rotating.p99_us, steady.p99_us),
        ratio_max: ratio(rotating.max_us, steady.max_us),
        steady,
        rotating,
        load_average: std::fs::read_to_string("/proc/loadavg")
            .ok()
            .and_then(|l| l.split_whitespace().next()?.parse().ok()),
    })
}

type Driven = (Vec<f64>, u64, FloodReport, String);

/// The vehicle side (and the flooder's life): latencies, batches without a command, the
/// flood report, the outcome.
fn drive(
    opts: &LatencyOptions,
    scenario: &crate::scenario::Scenario,
    port: u16,
    link_key: &SigningKey,
) -> Result<Driven, BenchError> {
    let sock = std::net::UdpSocket::bind("127.0.0.1:0").map_err(io_err("vehicle socket"))?;
    sock.connect(("127.0.0.1", port))
        .map_err(io_err("vehicle connect"))?;
    sock.set_read_timeout(Some(Duration::from_millis(1)))
        .map_err(io_err("vehicle socket"))?;
    let mut signer = Signer::new(SigningSetup::strict(link_key.clone(), 1));
    let mut core = VehicleCore::new(
        scenario,
        crate::control::build("hold")?,
        ChannelMap::default(),
    );
    let mut seq = 0u8;
    let mut send = |sock: &std::net::UdpSocket, msgs: &[MavMessage]| {
        for m in msgs {
            if let Ok(f) = encode_frame(
                MavlinkVersion::V2,
                &vehicle_header(seq),
                m,
                Some(&mut signer),
            ) {
                seq = seq.wrapping_add(1);
                let _ = sock.send(&f);
            }
        }
    };
    // Wait for the daemon (its HEARTBEAT and stream requests answer our first datagram).
    let mut buf = vec![0u8; 65_536];
    let t_wait = Instant::now();
    let mut connected = false;
    // Re-sent until the daemon (binding its port on its own thread) answers.
    let initial = core.initial_telemetry();
    while t_wait.elapsed() < Duration::from_secs(10) && !connected {
        send(&sock, &initial);
        let until = Instant::now() + Duration::from_millis(100);
        while Instant::now() < until {
            if let Ok(n) = sock.recv(&mut buf) {
                for f in parse_frames(&buf[..n]).0 {
                    connected = true;
                    let r = core.handle(&f.header, &f.message, 0.0);
                    send(&sock, &r);
                }
            }
        }
    }
    if !connected {
        return Err(BenchError::Option(
            "the daemon did not answer within 10 s".into(),
        ));
    }
    let mut flooder = if opts.flood_rate_hz > 0.0 {
        let wrong = key(opts.seed ^ 0x5eed_f100d);
        let child = Command::new(&opts.flooder)
            .args([
                "bench",
                "flood",
                "--to",
                &format!("127.0.0.1:{port}"),
                "--rate",
                &opts.flood_rate_hz.to_string(),
                "--seconds",
                &(opts.seconds + 2.0).to_string(),
                "--key",
                &hex(wrong.as_bytes()),
            ])
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(io_err(format!("starting {}", opts.flooder.display())))?;
        // Give the flood a second to reach its rate before measuring.
        std::thread::sleep(Duration::from_secs(1));
        Some(Flooder(child))
    } else {
        None
    };
    let t0 = Instant::now();
    let dt = core.dt_s();
    let mut lat = Vec::new();
    let mut misses = 0u64;
    let mut pending: Option<Instant> = None;
    let mut commanded = false;
    let batch = [30u32, 33, 74, 11020];
    while core.t_s() < opts.seconds && !core.finished() {
        // Physics at real time: step while behind the wall clock.
        while core.t_s() + 0.5 * dt < t0.elapsed().as_secs_f64() && !core.finished() {
            let m = core.step(t0.elapsed().as_secs_f64());
            let ids: Vec<u32> = m.iter().map(mavlink::Message::message_id).collect();
            send(&sock, &m);
            if batch.iter().all(|id| ids.contains(id)) {
                if pending.take().is_some() && commanded {
                    misses += 1;
                }
                pending = Some(Instant::now());
            }
        }
        // Receive until the next physics step is due.
        let next = Duration::from_secs_f64(core.t_s() + dt);
        while t0.elapsed() < next {
            let Ok(n) = sock.recv(&mut buf) else { continue };
            let now = Instant::now();
            for f in parse_frames(&buf[..n]).0 {
                if matches!(f.message, MavMessage::RC_CHANNELS_OVERRIDE(_))
                    && let Some(t) = pending.take()
                {
                    commanded = true;
                    lat.push(now.duration_since(t).as_secs_f64());
                }
                let r = core.handle(&f.header, &f.message, t0.elapsed().as_secs_f64());
                send(&sock, &r);
            }
        }
    }
    let outcome = format!("{} at {:.1} s", core.snapshot().outcome.label(), core.t_s());
    let flood = match flooder.take() {
        Some(mut f) => {
            let _ = f.0.wait();
            let mut out = String::new();
            if let Some(mut s) = f.0.stdout.take() {
                let _ = std::io::Read::read_to_string(&mut s, &mut out);
            }
            serde_json::from_str(out.trim()).unwrap_or_default()
        }
        None => FloodReport::default(),
    };
    Ok((lat, misses, flood, outcome))
}

/// `bench flood`: send `rate_hz` forged MAVLink 2 frames per second to `to` for `seconds`
/// (telemetry-shaped, system 1 component 1, signed with `key_hex`; every fifth carries NaN or
/// a huge angle). Returns the report (printed as JSON by the CLI).
///
/// # Errors
/// [`BenchError`] for a bad option or socket.
pub fn flood(
    to: &str,
    rate_hz: f64,
    seconds: f64,
    key_hex: &str,
) -> Result<FloodReport, BenchError> {
    if !(rate_hz > 0.0 && rate_hz <= 200_000.0 && seconds > 0.0 && seconds <= 600.0) {
        return Err(BenchError::Option(format!(
            "--rate {rate_hz} must be in (0, 200000] and --seconds {seconds} in (0, 600]"
        )));
    }
    let key = SigningKey::parse(key_hex.as_bytes(), Path::new("--key"))
        .map_err(|e| BenchError::Option(e.to_string()))?;
    let sock = std::net::UdpSocket::bind("127.0.0.1:0").map_err(io_err("flood socket"))?;
    sock.connect(to).map_err(io_err(format!("flood to {to}")))?;
    let mut signer = Signer::new(SigningSetup::strict(key, 2));
    use crate::link::dialect::{ATTITUDE_DATA, VFR_HUD_DATA};
    let frames: Vec<Vec<u8>> = (0..50u32)
        .map(|k| {
            let bad = k % 5 == 0;
            let m = if k % 2 == 0 {
                MavMessage::ATTITUDE(ATTITUDE_DATA {
                    time_boot_ms: k,
                    roll: if bad { f32::NAN } else { 0.1 },
                    pitch: if bad { 1e9 } else { 0.05 },
                    yaw: 0.0,
                    rollspeed: 0.0,
                    pitchspeed: 0.0,
                    yawspeed: 0.0,
                })
            } else {
                MavMessage::VFR_HUD(VFR_HUD_DATA {
                    airspeed: if bad { f32::INFINITY } else { 20.0 },
                    groundspeed: 20.0,
                    alt: 100.0,
                    climb: -30.0,
                    heading: 0,
                    throttle: 0,
                })
            };
            encode_frame(
                MavlinkVersion::V2,
                &vehicle_header(k as u8),
                &m,
                Some(&mut signer),
            )
            .expect("a system id within 255")
        })
        .collect();
    let t0 = Instant::now();
    let (mut sent, mut errors) = (0u64, 0u64);
    let per_ms = rate_hz / 1000.0;
    let mut k = 0usize;
    while t0.elapsed().as_secs_f64() < seconds {
        // Catch up with the schedule, then sleep to the next millisecond.
        let due = (t0.elapsed().as_secs_f64() * 1000.0 * per_ms) as u64;
        while sent + errors < due {
            match sock.send(&frames[k % frames.len()]) {
                Ok(_) => sent += 1,
                Err(_) => errors += 1,
            }
            k += 1;
        }
        std::thread::sleep(Duration::from_micros(500));
    }
    let wall_s = t0.elapsed().as_secs_f64();
    Ok(FloodReport {
        sent,
        send_errors: errors,
        wall_s,
        rate_hz: sent as f64 / wall_s,
    })
}

/// Print a flood report as one JSON line.
///
/// # Errors
/// Writing to stdout.
pub fn print_flood(r: &FloodReport) -> std::io::Result<()> {
    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "{}",
        serde_json::to_string(r).map_err(std::io::Error::other)?
    )
}

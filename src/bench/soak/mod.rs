//! `shearguard bench soak`: the vehicle, the daemon and a ground station in one process for a
//! long run at accelerated time, with faults injected between the daemon and the vehicle.
//!
//! # The loop
//! As in [`crate::demo`], everything runs on tokio's **paused clock** (a true lockstep: virtual
//! time advances only when every task is idle), so hours of flight take minutes. The vehicle
//! (a [`VehicleCore`] on a loopback UDP socket) flies encounter after encounter, cycling
//! through the scenarios (each encounter is a new core, so the autopilot's clock restarts:
//! a power cycle between flights). The daemon is the real [`service::run_daemon_with`] in
//! command mode (RC override, the recovery procedure) with its `.tlog` rotated under
//! `[log]`; its first link goes to the vehicle through the fault [`proxy`], its second
//! (`[[link]]`) to a ground-station socket that collects what a crew would see.
//!
//! # Faults
//! Each [`Injected`] fault is active for its duration: a link fault ([`proxy::Fault`]) is set
//! in the proxy; a **reboot** replaces the vehicle's core mid-flight (a new boot time: the
//! aircraft starts the encounter over). The report gives, per fault, the **recovery time**:
//! for a link fault, from its end to the first `ws_state` (NAMED_VALUE_FLOAT) the vehicle
//! receives that is not "degraded"; for a reboot, from the reboot to the daemon's
//! `WS COMMANDS READY: RC PARAMS READ` (no RC command may reach the vehicle in between:
//! `commands_before_rc_read`). Commands that reach the vehicle while the telemetry has been
//! silent for longer than the staleness limit (plus one period) are `stale_commands`.
//!
//! # Numbers
//! Sampled every minute of simulated time: the process's RSS and open file descriptors (the
//! whole process: vehicle, proxy, daemon and ground station), the daemon's log bytes and files
//! on disk. Warnings: an encounter whose scenario the detector warns on in-process (the same
//! thresholds) should see exactly one `WINDSHEAR ESCAPE` trigger line at the ground station;
//! none is a **missed** warning, more than one a **repeated** one, one on a scenario without a
//! warning an **unexpected** one. Command latency: wall-clock time from the vehicle's last
//! telemetry datagram to the RC override it brings back (through the proxy and the kernel),
//! outside faults.

pub mod proxy;

use crate::control;
use crate::daemon::config::Config;
use crate::daemon::log::{LogLimits, LogStats};
use crate::daemon::notify::Notifier;
use crate::daemon::service::{self, ServiceStats};
use crate::episode::{self, WarningMode};
use crate::link::{MavMessage, vehicle_header};
use crate::scenario::{self, Scenario};
use crate::vehicle::{ChannelMap, VehicleCore, parse_datagram};
use proxy::{Fault, ProxyCounters};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::Duration;
use tokio::net::UdpSocket;
use tokio::time::Instant;

/// Errors of the soak.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SoakError {
    /// A scenario cannot be loaded.
    #[error("scenario `{0}`: {1}")]
    Scenario(String, String),
    /// The daemon's configuration.
    #[error(transparent)]
    Config(#[from] crate::daemon::config::ConfigError),
    /// The daemon failed.
    #[error(transparent)]
    Daemon(#[from] service::DaemonError),
    /// A socket or the output directory.
    #[error("{0}: {1}")]
    Io(String, std::io::Error),
    /// A bad option.
    #[error("{0}")]
    BadOption(String),
}

fn io_err(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> SoakError {
    let w = what.into();
    move |e| SoakError::Io(w, e)
}

/// A fault as injected.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "kebab-case", tag = "what")]
pub enum Injected {
    /// In the proxy.
    Link {
        /// The fault.
        fault: Fault,
    },
    /// The vehicle restarts (a new boot time).
    Reboot,
}

impl Injected {
    /// A short name.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Link { fault } => fault.name(),
            Self::Reboot => "reboot",
        }
    }
}

/// A fault at a time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Scheduled {
    /// Start, simulated s from the first contact.
    pub at_s: f64,
    /// Duration, s (a reboot is instantaneous).
    pub duration_s: f64,
    /// What.
    pub what: Injected,
}

/// Options of the soak.
#[derive(Debug, Clone)]
pub struct SoakOptions {
    /// Simulated time, s.
    pub sim_s: f64,
    /// Seed (faults, proxy).
    pub seed: u64,
    /// Scenarios flown in turn.
    pub scenarios: Vec<String>,
    /// Faults at given times (tests).
    pub schedule: Vec<Scheduled>,
    /// Random faults: about one every this many simulated seconds (`None`: none).
    pub random_faults_every_s: Option<f64>,
    /// Output directory (the daemon's `.tlog` set goes here).
    pub out: PathBuf,
    /// The `.tlog`'s limits.
    pub log: LogLimits,
    /// Extra daemon TOML (appended).
    pub extra_toml: String,
    /// Reloads: at a simulated time, the daemon's configuration with this TOML appended is
    /// read, loaded and handed to the loop as a SIGHUP would (`daemon::reload`).
    pub reloads: Vec<(f64, String)>,
}

impl SoakOptions {
    /// `sim_s` of the default scenarios with random faults about every 60 s.
    pub fn new(sim_s: f64, out: &Path) -> Self {
        Self {
            sim_s,
            seed: 23,
            scenarios: DEFAULT_SCENARIOS.iter().map(|s| (*s).to_string()).collect(),
            schedule: Vec::new(),
            random_faults_every_s: Some(60.0),
            out: out.to_path_buf(),
            log: LogLimits {
                max_bytes: 1 << 20,
                max_files: 8,
                total_bytes: 6 << 20,
            },
            extra_toml: String::new(),
            reloads: Vec::new(),
        }
    }
}

/// The scenarios flown by default, in turn: a microburst approach (the detector warns) and a
/// calm one (it must not).
pub const DEFAULT_SCENARIOS: [&str; 2] = ["approach-low-severe", "calm"];

/// One sample of the process and the logs.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Sample {
    /// Simulated time, s.
    pub sim_s: f64,
    /// Wall time, s.
    pub wall_s: f64,
    /// Resident set, KiB.
    pub rss_kib: u64,
    /// Open file descriptors.
    pub fds: u64,
    /// The daemon's log bytes on disk.
    pub log_bytes: u64,
    /// Its log files.
    pub log_files: u64,
}

/// A fault and how the daemon came back from it.
#[derive(Debug, Clone, Serialize)]
pub struct FaultRecord {
    /// The fault.
    pub fault: Scheduled,
    /// Recovery time, s (see the module docs; `None`: not recovered before the run ended).
    pub recovery_s: Option<f64>,
}

/// Per fault kind.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Recovery {
    /// Faults.
    pub n: u64,
    /// Recovered.
    pub recovered: u64,
    /// Longest recovery, s.
    pub max_s: f64,
    /// Mean recovery, s.
    pub mean_s: f64,
}

/// Percentiles, µs.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Percentiles {
    /// Samples.
    pub n: u64,
    /// Median.
    pub p50_us: f64,
    /// 90th.
    pub p90_us: f64,
    /// 99th.
    pub p99_us: f64,
    /// Largest.
    pub max_us: f64,
}

impl Percentiles {
    /// Of `v` (µs).
    pub fn of(v: &mut [f64]) -> Self {
        if v.is_empty() {
            return Self::default();
        }
        v.sort_by(f64::total_cmp);
        let q = |p: f64| crate::stats::quantile(v, p);
        Self {
            n: v.len() as u64,
            p50_us: q(0.5),
            p90_us: q(0.9),
            p99_us: q(0.99),
            max_us: v[v.len() - 1],
        }
    }
}

/// What the soak measured.
#[derive(Debug, Clone, Serialize)]
pub struct SoakReport {
    /// Simulated time, s.
    pub sim_s: f64,
    /// Wall time, s.
    pub wall_s: f64,
    /// Simulated seconds per wall second.
    pub speedup: f64,
    /// Encounters flown (started).
    pub encounters: u64,
    /// Encounters completed whose scenario warns in-process.
    pub expected_warnings: u64,
    /// Of those, warned at the ground station.
    pub warnings_raised: u64,
    /// Of those, not warned.
    pub warnings_missed: u64,
    /// Of the missed, those with a fault during the encounter.
    pub warnings_missed_with_fault: u64,
    /// Trigger lines beyond the first in an encounter.
    pub warnings_repeated: u64,
    /// Trigger lines in encounters whose scenario does not warn in-process.
    pub warnings_unexpected: u64,
    /// RC overrides received by the vehicle (not releases).
    pub commands: u64,
    /// Commands received while the telemetry had been silent past the staleness limit.
    pub stale_commands: u64,
    /// Commands received after a reboot before the RC parameters were read again.
    pub commands_before_rc_read: u64,
    /// Command latency (wall clock), outside faults.
    pub latency: Percentiles,
    /// Samples of RSS, fds and log bytes.
    pub samples: Vec<Sample>,
    /// RSS at the first sample after the first 10 % of the run, KiB.
    pub rss_settled_kib: u64,
    /// RSS at the end, KiB.
    pub rss_end_kib: u64,
    /// Largest RSS, KiB.
    pub rss_max_kib: u64,
    /// File descriptors at the first and the last sample, and the most.
    pub fds_first: u64,
    /// At the end.
    pub fds_end: u64,
    /// The most.
    pub fds_max: u64,
    /// The largest log bytes on disk seen.
    pub log_bytes_max: u64,
    /// The log's limit (`total_bytes`).
    pub log_total_limit: u64,
    /// The faults and their recoveries.
    pub faults: Vec<FaultRecord>,
    /// Recoveries by kind.
    pub recovery: BTreeMap<String, Recovery>,
    /// The proxy's counters.
    pub proxy: ProxyCounters,
    /// The daemon's `.tlog` counters.
    pub tlog: Option<LogStats>,
    /// The daemon's statistics.
    pub service: ServiceStats,
    /// The reload lines the ground station heard (`WS RELOAD …`, `WS CONFIG RELOADED`), on
    /// the vehicle's clock, s.
    pub reload_lines: Vec<(f64, String)>,
    /// The first and the last RC override (not a release) the vehicle received, s.
    pub command_span_s: Option<(f64, f64)>,
    /// Machine load when it ran (1-minute load average), and the machine.
    pub load_average: Option<f64>,
    /// Machine description.
    pub machine: String,
}

/// This process's resident set, KiB (Linux `/proc`; 0 elsewhere).
pub fn rss_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|v| v.parse().ok())
        })
        .unwrap_or(0)
}

/// This process's open file descriptors (Linux `/proc`; 0 elsewhere).
pub fn open_fds() -> u64 {
    std::fs::read_dir("/proc/self/fd").map_or(0, |d| d.count() as u64)
}

/// Bytes and files under `dir` (not recursive).
pub fn dir_usage(dir: &Path) -> (u64, u64) {
    std::fs::read_dir(dir).map_or((0, 0), |d| {
        d.filter_map(Result::ok)
            .filter_map(|e| e.metadata().ok())
            .filter(std::fs::Metadata::is_file)
            .fold((0, 0), |(b, n), m| (b + m.len(), n + 1))
    })
}

fn load_average() -> Option<f64> {
    std::fs::read_to_string("/proc/loadavg")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// A random schedule: about one fault every `every_s`, kinds in turn at random, durations
/// 1–8 s (seeded).
pub fn random_schedule(sim_s: f64, every_s: f64, seed: u64) -> Vec<Scheduled> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_F417);
    let mut out = Vec::new();
    let mut t = every_s * rng.random_range(0.3..1.0);
    while t < sim_s - 20.0 {
        let what = match rng.random_range(0..9) {
            0 => Injected::Link {
                fault: Fault::Drop {
                    p: rng.random_range(0.1..0.6),
                },
            },
            1 => Injected::Link {
                fault: Fault::Delay {
                    delay_s: rng.random_range(0.05..0.4),
                },
            },
            2 => Injected::Link {
                fault: Fault::Duplicate { p: 0.5 },
            },
            3 => Injected::Link {
                fault: Fault::Reorder { p: 0.3 },
            },
            4 => Injected::Link {
                fault: Fault::Corrupt { p: 0.2 },
            },
            5 => Injected::Link {
                fault: Fault::Replay { p: 0.2, age_s: 2.0 },
            },
            6 => Injected::Link { fault: Fault::Cut },
            7 => Injected::Link {
                fault: Fault::Silence,
            },
            _ => Injected::Reboot,
        };
        let duration_s = if what == Injected::Reboot {
            0.0
        } else {
            rng.random_range(1.0..8.0)
        };
        out.push(Scheduled {
            at_s: t,
            duration_s,
            what,
        });
        t += duration_s + every_s * rng.random_range(0.5..1.5);
    }
    out
}

/// After a new boot, commands within this time are still the daemon's reaction to the old
/// boot (it sees the new one from the first frames: `daemon::sequence`), s.
pub const REBOOT_GRACE_S: f64 = 0.2;

/// What the ground station heard, on the vehicle's clock.
#[derive(Debug, Default)]
struct GcsHeard {
    datagrams: u64,
    triggers: Vec<f64>,
    trigger_ids: Vec<u16>,
    rc_ready: Vec<f64>,
    reload_lines: Vec<(f64, String)>,
}

struct Encounter {
    start_s: f64,
    end_s: f64,
    warns: bool,
    completed: bool,
}

/// Run the soak (see the module docs).
///
/// # Errors
/// [`SoakError`].
pub fn run(opts: &SoakOptions) -> Result<SoakReport, SoakError> {
    if !(opts.sim_s.is_finite() && opts.sim_s >= 10.0) {
        return Err(SoakError::BadOption(format!(
            "simulated time {} s: at least 10 s",
            opts.sim_s
        )));
    }
    if opts.scenarios.is_empty() {
        return Err(SoakError::BadOption("no scenario".into()));
    }
    std::fs::create_dir_all(&opts.out)
        .map_err(io_err(format!("creating {}", opts.out.display())))?;
    // The soak's own output: a fresh .tlog set each run.
    for e in std::fs::read_dir(&opts.out)
        .map_err(io_err(format!("reading {}", opts.out.display())))?
        .flatten()
    {
        let n = e.file_name().to_string_lossy().into_owned();
        if n.starts_with("daemon.") && n.ends_with(".tlog") {
            std::fs::remove_file(e.path())
                .map_err(io_err(format!("removing {}", e.path().display())))?;
        }
    }
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .start_paused(true)
        .build()
        .map_err(io_err("tokio runtime"))?;
    rt.block_on(soak(opts))
}

#[allow(clippy::too_many_lines)]
async fn soak(opts: &SoakOptions) -> Result<SoakReport, SoakError> {
    let mut scenarios: Vec<Scenario> = Vec::new();
    for name in &opts.scenarios {
        scenarios.push(
            scenario::load(name).map_err(|e| SoakError::Scenario(name.clone(), e.to_string()))?,
        );
    }
    // One set of detector thresholds for the daemon (the first scenario's); the in-process
    // reference of each scenario uses the same.
    let detector = scenarios[0].detector;
    for s in &mut scenarios {
        s.detector = detector;
    }
    let mut warns = Vec::new();
    for s in &scenarios {
        let mut ctl = control::build_for("procedure", s)
            .map_err(|e| SoakError::Scenario(s.name.clone(), e.to_string()))?;
        warns.push(
            episode::fly(s, ctl.as_mut(), WarningMode::Detector, None)
                .warning_s
                .is_some(),
        );
    }
    let vsock = UdpSocket::bind("127.0.0.1:0")
        .await
        .map_err(io_err("binding the vehicle's socket"))?;
    let vaddr = vsock.local_addr().map_err(io_err("vehicle socket"))?;
    let px = proxy::spawn(vaddr, opts.seed)
        .await
        .map_err(io_err("starting the proxy"))?;
    let gcs = UdpSocket::bind("127.0.0.1:0")
        .await
        .map_err(io_err("binding the ground station's socket"))?;
    let gaddr = gcs.local_addr().map_err(io_err("ground station socket"))?;
    let tlog = opts.out.join("daemon.tlog");
    let toml = format!(
        "[[link]]\naddress = \"udpout:{}\"\ntlog = {:?}\n[[link]]\naddress = \"udpout:{gaddr}\"\n\
         [log]\nmax_bytes = {}\nmax_files = {}\ntotal_bytes = {}\n{}\n{}",
        px.daemon_side,
        tlog.display().to_string(),
        opts.log.max_bytes,
        opts.log.max_files,
        opts.log.total_bytes,
        crate::demo::demo_daemon_toml("procedure", None, &scenarios[0]),
        opts.extra_toml,
    );
    let cfg = Config::from_toml(&toml, Path::new("<soak>"))?;
    let staleness_s = cfg.staleness_s;
    let notifier = Notifier::disabled();
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let (reload_tx, reload_rx) = tokio::sync::mpsc::channel(4);
    let extras = service::Extras {
        reload: (!opts.reloads.is_empty()).then_some(reload_rx),
        ..service::Extras::default()
    };
    let daemon = service::run_daemon_with(
        cfg,
        &notifier,
        async {
            let _ = stop_rx.await;
        },
        extras,
    );
    let mut reloads = opts.reloads.clone();
    reloads.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut reloads = reloads.into_iter().peekable();
    let mut schedule = opts.schedule.clone();
    if let Some(every) = opts.random_faults_every_s {
        schedule.extend(random_schedule(opts.sim_s, every, opts.seed));
    }
    schedule.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
    let wall0 = std::time::Instant::now();
    let state = px.state.clone();
    let contact_at: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
    let (done_tx, done_rx) = tokio::sync::watch::channel(false);
    // Ground station: collect the trigger lines (virtual time).
    let gcs_task = async {
        let mut buf = vec![0u8; 65_536];
        let mut counters = crate::vehicle::LinkCounters::default();
        let mut heard = GcsHeard::default();
        let mut done = done_rx;
        loop {
            let r = tokio::select! {
                r = gcs.recv_from(&mut buf) => r,
                _ = done.changed() => break,
            };
            let Ok((n, _)) = r else {
                break;
            };
            // On the vehicle's clock (from the first contact).
            let now_s = contact_at
                .get()
                .map_or(0.0, |c: &Instant| c.elapsed().as_secs_f64());
            heard.datagrams += 1;
            for (_, msg, _) in parse_datagram(&buf[..n], &mut counters) {
                if std::env::var_os("SOAK_DEBUG").is_some() {
                    eprintln!("gcs {now_s:.2} {msg:?}");
                }
                if let MavMessage::STATUSTEXT(d) = &msg {
                    let t = d.text.to_str().unwrap_or("");
                    if t.starts_with("WINDSHEAR ESCAPE") {
                        // One warning episode per STATUSTEXT id (the daemon numbers each
                        // multi-chunk line): a chunk heard again is not a second warning.
                        if d.id != 0 && heard.trigger_ids.contains(&d.id) {
                            continue;
                        }
                        heard.trigger_ids.push(d.id);
                        if heard.trigger_ids.len() > 64 {
                            heard.trigger_ids.remove(0);
                        }
                        heard.triggers.push(now_s);
                    } else if t.starts_with("WS COMMANDS READY: RC PARAMS READ") {
                        heard.rc_ready.push(now_s);
                    } else if t.starts_with("WS RELOAD") || t.starts_with("WS CONFIG RELOADED") {
                        heard.reload_lines.push((now_s, t.to_string()));
                    }
                }
            }
        }
        heard
    };
    let vehicle = async {
        let mut buf = vec![0u8; 65_536];
        let mut peer: Option<SocketAddr> = None;
        let mut seq = 0u8;
        let mut counters = crate::vehicle::LinkCounters::default();
        let t0 = Instant::now();
        let mut contact: Option<Instant> = None;
        let mut enc_k = 0usize;
        let mut core = VehicleCore::new(
            &scenarios[0],
            control::build("hold").expect("hold"),
            ChannelMap::default(),
        );
        let dt = core.dt_s();
        let mut enc_t0 = 0.0;
        let mut encounters = vec![Encounter {
            start_s: 0.0,
            end_s: f64::INFINITY,
            warns: warns[0],
            completed: false,
        }];
        let mut ticker = tokio::time::interval(Duration::from_secs_f64(dt));
        ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        let mut sched = schedule.iter().copied().peekable();
        let mut active: Vec<(usize, f64)> = Vec::new(); // (record index, end_s)
        let mut records: Vec<FaultRecord> = Vec::new();
        let mut pending_link: Vec<(usize, f64)> = Vec::new(); // recovering: (record, end_s)
        let mut replacements: Vec<(f64, Option<usize>)> = Vec::new();
        let mut command_times: Vec<f64> = Vec::new();
        let mut stale_commands = 0u64;
        let mut silent_since: Option<f64> = None;
        let mut last_send_wall: Option<std::time::Instant> = None;
        let mut latencies: Vec<f64> = Vec::new();
        let mut samples: Vec<Sample> = Vec::new();
        let mut next_sample_s = 0.0;
        let log_dir = opts.out.clone();
        macro_rules! send {
            ($msgs:expr) => {{
                let msgs: Vec<MavMessage> = $msgs;
                if let Some(to) = peer {
                    for m in &msgs {
                        let mut frame = Vec::with_capacity(300);
                        if mavlink::write_v2_msg(&mut frame, vehicle_header(seq), m).is_err() {
                            continue;
                        }
                        seq = seq.wrapping_add(1);
                        let _ = vsock.send_to(&frame, to).await;
                    }
                    if !msgs.is_empty() {
                        last_send_wall = Some(std::time::Instant::now());
                    }
                }
            }};
        }
        loop {
            let now_s = contact.map_or(0.0, |c| c.elapsed().as_secs_f64());
            if now_s >= opts.sim_s {
                break;
            }
            tokio::select! {
                biased;
                r = vsock.recv_from(&mut buf) => {
                    let Ok((n, from)) = r else { break };
                    let frames = parse_datagram(&buf[..n], &mut counters);
                    if frames.is_empty() {
                        continue;
                    }
                    if peer.is_none() {
                        peer = Some(from);
                        contact = Some(Instant::now());
                        let _ = contact_at.set(Instant::now());
                        let m = core.initial_telemetry();
                        send!(m);
                    }
                    let link_now = t0.elapsed().as_secs_f64();
                    for (h, msg, _) in frames {
                        match &msg {
                            MavMessage::RC_CHANNELS_OVERRIDE(d) if d.chan3_raw != 0 => {
                                command_times.push(now_s);
                                if silent_since.is_some_and(|s| now_s - s > staleness_s + 0.15) {
                                    stale_commands += 1;
                                }
                                if active.is_empty()
                                    && let Some(w) = last_send_wall
                                {
                                    latencies.push(w.elapsed().as_secs_f64() * 1e6);
                                }
                            }
                            MavMessage::NAMED_VALUE_FLOAT(d)
                                if d.name.to_str().unwrap_or("") == crate::daemon::advisory::names::STATE
                                    && (d.value - 1.0).abs() > 0.5 =>
                            {
                                pending_link.retain(|&(k, end)| {
                                    if now_s >= end {
                                        records[k].recovery_s = Some(now_s - end);
                                        false
                                    } else {
                                        true
                                    }
                                });
                            }
                            _ => {}
                        }
                        let replies = core.handle(&h, &msg, link_now);
                        send!(replies);
                    }
                }
                _ = ticker.tick() => {
                    let Some(c) = contact else { continue };
                    let now_s = c.elapsed().as_secs_f64();
                    // Faults starting and ending.
                    while sched.peek().is_some_and(|f| f.at_s <= now_s) {
                        let f = sched.next().expect("peeked");
                        records.push(FaultRecord { fault: f, recovery_s: None });
                        let k = records.len() - 1;
                        match f.what {
                            Injected::Reboot => {
                                core = VehicleCore::new(
                                    &scenarios[enc_k % scenarios.len()],
                                    control::build("hold").expect("hold"),
                                    ChannelMap::default(),
                                );
                                enc_t0 = now_s;
                                if let Some(e) = encounters.last_mut() {
                                    e.end_s = now_s;
                                }
                                encounters.push(Encounter {
                                    start_s: now_s,
                                    end_s: f64::INFINITY,
                                    warns: warns[enc_k % scenarios.len()],
                                    completed: false,
                                });
                                replacements.push((now_s, Some(k)));
                                let m = core.initial_telemetry();
                                send!(m);
                            }
                            Injected::Link { fault } => {
                                proxy::lock(&state).fault = Some(fault);
                                if matches!(fault, Fault::Cut | Fault::Silence) {
                                    silent_since = Some(now_s);
                                }
                                active.push((k, now_s + f.duration_s));
                            }
                        }
                    }
                    let ended: Vec<(usize, f64)> =
                        active.iter().copied().filter(|a| a.1 <= now_s).collect();
                    if !ended.is_empty() {
                        active.retain(|a| a.1 > now_s);
                        pending_link.extend(ended);
                        let next = active
                            .last()
                            .and_then(|a| match records[a.0].fault.what {
                                Injected::Link { fault } => Some(fault),
                                Injected::Reboot => None,
                            });
                        proxy::lock(&state).fault = next;
                        if !next.is_some_and(|f| matches!(f, Fault::Cut | Fault::Silence)) {
                            silent_since = None;
                        }
                    }
                    // Reloads due: read and loaded as on SIGHUP (here on the loop's thread).
                    while reloads.peek().is_some_and(|r| r.0 <= now_s) {
                        let (_, extra) = reloads.next().expect("peeked");
                        let text = format!("{toml}{extra}");
                        let r = crate::daemon::reload::load(&move || {
                            Config::from_toml(&text, Path::new("<soak reload>"))
                        });
                        let _ = reload_tx.send(r).await;
                    }
                    // The encounter.
                    if core.finished() {
                        if let Some(e) = encounters.last_mut() {
                            e.end_s = now_s;
                            e.completed = true;
                        }
                        enc_k += 1;
                        core = VehicleCore::new(
                            &scenarios[enc_k % scenarios.len()],
                            control::build("hold").expect("hold"),
                            ChannelMap::default(),
                        );
                        enc_t0 = now_s;
                        replacements.push((now_s, None));
                        encounters.push(Encounter {
                            start_s: now_s,
                            end_s: f64::INFINITY,
                            warns: warns[enc_k % scenarios.len()],
                            completed: false,
                        });
                        let m = core.initial_telemetry();
                        send!(m);
                    }
                    let target = now_s - enc_t0;
                    let mut n = 0;
                    while core.t_s() + 0.5 * dt < target && !core.finished() && n < 2000 {
                        let link_now = t0.elapsed().as_secs_f64();
                        let m = core.step(link_now);
                        send!(m);
                        n += 1;
                    }
                    if now_s >= next_sample_s {
                        next_sample_s += 60.0;
                        let (log_bytes, log_files) = dir_usage(&log_dir);
                        samples.push(Sample {
                            sim_s: now_s,
                            wall_s: wall0.elapsed().as_secs_f64(),
                            rss_kib: rss_kib(),
                            fds: open_fds(),
                            log_bytes,
                            log_files,
                        });
                    }
                }
            }
        }
        let end_s = contact.map_or(0.0, |c| c.elapsed().as_secs_f64());
        let (log_bytes, log_files) = dir_usage(&log_dir);
        samples.push(Sample {
            sim_s: end_s,
            wall_s: wall0.elapsed().as_secs_f64(),
            rss_kib: rss_kib(),
            fds: open_fds(),
            log_bytes,
            log_files,
        });
        let _ = stop_tx.send(());
        VehicleOut {
            end_s,
            encounters,
            records,
            replacements,
            command_times,
            stale_commands,
            latencies,
            samples,
        }
    };
    let (v, d, heard) = tokio::join!(
        async {
            let v = vehicle.await;
            // The daemon's last words reach the ground station, then it stops listening.
            tokio::time::sleep(Duration::from_secs(2)).await;
            let _ = done_tx.send(true);
            v
        },
        daemon,
        gcs_task
    );
    let service = d?;
    px.task.abort();
    report(opts, v, &heard, service, &px, wall0)
}

struct VehicleOut {
    end_s: f64,
    encounters: Vec<Encounter>,
    records: Vec<FaultRecord>,
    /// When the vehicle's core was replaced (a new boot time), and by which reboot fault.
    replacements: Vec<(f64, Option<usize>)>,
    command_times: Vec<f64>,
    stale_commands: u64,
    latencies: Vec<f64>,
    samples: Vec<Sample>,
}

fn report(
    opts: &SoakOptions,
    mut v: VehicleOut,
    heard: &GcsHeard,
    service: ServiceStats,
    px: &proxy::Proxy,
    wall0: std::time::Instant,
) -> Result<SoakReport, SoakError> {
    let wall_s = wall0.elapsed().as_secs_f64();
    let triggers = &heard.triggers;
    if std::env::var_os("SOAK_DEBUG").is_some() {
        eprintln!(
            "heard {} datagrams, triggers {:?}, rc ready {:?}",
            heard.datagrams, heard.triggers, heard.rc_ready
        );
        for e in &v.encounters {
            eprintln!(
                "encounter {:.1}..{:.1} warns {} completed {}",
                e.start_s, e.end_s, e.warns, e.completed
            );
        }
    }
    // After each new boot: no command until the RC parameters are read again (past the
    // detection time, REBOOT_GRACE_S); a reboot fault's recovery is that read.
    let mut before_rc = 0;
    for &(at, fault) in &v.replacements {
        let ready = heard.rc_ready.iter().copied().find(|t| *t >= at);
        let until = ready.unwrap_or(f64::INFINITY);
        before_rc += v
            .command_times
            .iter()
            .filter(|t| **t > at + REBOOT_GRACE_S && **t < until)
            .count() as u64;
        if let (Some(k), Some(r)) = (fault, ready) {
            v.records[k].recovery_s = Some(r - at);
        }
    }
    let mut expected = 0;
    let mut raised = 0;
    let mut missed = 0;
    let mut missed_fault = 0;
    let mut repeated = 0;
    let mut unexpected = 0;
    for e in &v.encounters {
        let n = triggers
            .iter()
            .filter(|t| **t >= e.start_s && **t < e.end_s)
            .count() as u64;
        if e.warns && e.completed {
            expected += 1;
            if n >= 1 {
                raised += 1;
            } else {
                missed += 1;
                let faulted = v.records.iter().any(|r| {
                    r.fault.at_s < e.end_s && r.fault.at_s + r.fault.duration_s >= e.start_s
                });
                missed_fault += u64::from(faulted);
            }
        }
        if e.warns {
            repeated += n.saturating_sub(1);
        } else {
            unexpected += n;
        }
    }
    let mut recovery: BTreeMap<String, Recovery> = BTreeMap::new();
    for r in &v.records {
        let e = recovery.entry(r.fault.what.name().to_string()).or_default();
        e.n += 1;
        if let Some(s) = r.recovery_s {
            e.recovered += 1;
            e.max_s = e.max_s.max(s);
            e.mean_s += s;
        }
    }
    for e in recovery.values_mut() {
        if e.recovered > 0 {
            e.mean_s /= e.recovered as f64;
        }
    }
    let settled_at = 0.1 * v.end_s;
    let s = &v.samples;
    let rss_settled_kib = s
        .iter()
        .find(|x| x.sim_s >= settled_at)
        .map_or(0, |x| x.rss_kib);
    let last = s.last().copied();
    Ok(SoakReport {
        sim_s: v.end_s,
        wall_s,
        speedup: v.end_s / wall_s.max(1e-9),
        encounters: v.encounters.len() as u64,
        expected_warnings: expected,
        warnings_raised: raised,
        warnings_missed: missed,
        warnings_missed_with_fault: missed_fault,
        warnings_repeated: repeated,
        warnings_unexpected: unexpected,
        commands: v.command_times.len() as u64,
        command_span_s: v
            .command_times
            .first()
            .zip(v.command_times.last())
            .map(|(a, b)| (*a, *b)),
        reload_lines: heard.reload_lines.clone(),
        stale_commands: v.stale_commands,
        commands_before_rc_read: before_rc,
        latency: Percentiles::of(&mut v.latencies),
        rss_settled_kib,
        rss_end_kib: last.map_or(0, |x| x.rss_kib),
        rss_max_kib: s.iter().map(|x| x.rss_kib).max().unwrap_or(0),
        fds_first: s.first().map_or(0, |x| x.fds),
        fds_end: last.map_or(0, |x| x.fds),
        fds_max: s.iter().map(|x| x.fds).max().unwrap_or(0),
        log_bytes_max: s.iter().map(|x| x.log_bytes).max().unwrap_or(0),
        log_total_limit: opts.log.total_bytes,
        samples: v.samples,
        faults: v.records,
        recovery,
        proxy: proxy::lock(&px.state).counters,
        tlog: service.logs.get("tlog").copied(),
        service,
        load_average: load_average(),
        machine: crate::host::machine(),
    })
}

/// Print a report for people.
///
/// # Errors
/// Writing to stdout.
pub fn print(r: &SoakReport) -> std::io::Result<()> {
    use std::io::Write;
    let mut o = std::io::stdout().lock();
    writeln!(
        o,
        "soak: {:.0} s simulated in {:.1} s wall ({:.0}x), {} encounters, load average {}",
        r.sim_s,
        r.wall_s,
        r.speedup,
        r.encounters,
        r.load_average.map_or("?".into(), |l| format!("{l:.2}"))
    )?;
    writeln!(
        o,
        "warnings: {} expected, {} raised, {} missed ({} with a fault in the encounter), {} repeated, {} unexpected",
        r.expected_warnings,
        r.warnings_raised,
        r.warnings_missed,
        r.warnings_missed_with_fault,
        r.warnings_repeated,
        r.warnings_unexpected
    )?;
    writeln!(
        o,
        "commands: {} ({} on stale data, {} before the RC parameters were read again); latency p50 {:.0} µs, p90 {:.0}, p99 {:.0}, max {:.0} (n {})",
        r.commands,
        r.stale_commands,
        r.commands_before_rc_read,
        r.latency.p50_us,
        r.latency.p90_us,
        r.latency.p99_us,
        r.latency.max_us,
        r.latency.n
    )?;
    writeln!(
        o,
        "memory: RSS {} KiB settled, {} KiB at the end, {} KiB at most; fds {} first, {} end, {} most",
        r.rss_settled_kib, r.rss_end_kib, r.rss_max_kib, r.fds_first, r.fds_end, r.fds_max
    )?;
    if let Some(t) = &r.tlog {
        writeln!(
            o,
            "tlog: {} records, {} bytes written; {} bytes in {} files on disk at the end, at most {} (limit {}); {} rotations, {} files deleted, {} dropped",
            t.records,
            t.bytes,
            t.bytes_on_disk,
            t.files_on_disk,
            r.log_bytes_max,
            r.log_total_limit,
            t.rotations,
            t.files_deleted,
            t.dropped_queue + t.dropped_down
        )?;
    }
    for (k, e) in &r.recovery {
        writeln!(
            o,
            "fault {k:<9} {:>3}x, recovered {:>3}, recovery mean {:.2} s, max {:.2} s",
            e.n, e.recovered, e.mean_s, e.max_s
        )?;
    }
    let s = &r.service;
    writeln!(
        o,
        "daemon: {} ticks, {} deadline misses, {} reboots seen; order: {} duplicates and {} late frames dropped, {} lost on the way; link: {} bad CRC, {} bad frames",
        s.ticks,
        s.deadline_misses,
        s.autopilot_reboots,
        s.order.duplicates,
        s.order.late,
        s.order.lost,
        s.link.map_or(0, |l| l.bad_crc),
        s.link.map_or(0, |l| l.bad_frame),
    )?;
    Ok(())
}

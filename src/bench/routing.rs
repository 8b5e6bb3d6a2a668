//! `shearguard bench routing`: the latency the MAVLink router ([`crate::link::hub`]) adds to a
//! forwarded frame, on loopback, against the same frames sent directly.
//!
//! # Set-up
//! - The **hub**: [`hub::open`] with two `udpin:127.0.0.1` links (ports chosen by the OS) as
//!   the vehicle and the daemon run it: system 1, component 1, one tokio current-thread runtime
//!   on its own thread, every message for us drained (and counted) as the vehicle does.
//! - The **receiver** ([`RECEIVER_SYSTEM`], a ground station on link 1): sends a HEARTBEAT to
//!   link 1 every 0.2 s (so the hub learns where system 42 is and the link keeps it as a peer),
//!   and timestamps every datagram it receives (blocking `recv_from`, [`Instant::now`] right
//!   after it returns).
//! - The **sender** ([`SENDER_SYSTEM`], a ground station on link 0): COMMAND_LONG frames
//!   (MAVLink 2) at a paced rate (slept for: a spin-wait would take a CPU from the hub);
//!   every `broadcast_every`-th one of each path broadcast (`target_system` 0), the others addressed to the
//!   receiver's system. Each carries its index (`param1`, `param2`); the sender keeps the
//!   [`Instant`] just before each `send_to` in a table, indexed by it.
//! - Optionally a **bystander** ([`BYSTANDER_SYSTEM`], a second ground station on link 1) that
//!   only counts what reaches it: the broadcasts, never the frames addressed to the receiver.
//!
//! # What is measured
//! Time runs in slices (`slice_s`) that alternate **direct** (the sender sends to the
//! receiver's socket itself: the baseline, everything but the router) and **routed** (to
//! link 0's port: the hub forwards it to link 1, which sends it to the receiver), each path
//! `seconds` in all; load drifts alike on both. Per path: arrival − send per frame, its
//! p50/p90/p99/p99.9/max, frames sent, received and lost, the achieved rate; the routing-added
//! latency is routed minus direct, per percentile. Frames of the benchmark that come back to
//! the sender (never allowed) and that reach the wrong peer are counted, as are the hub's and
//! the links' own counters (forwarded, dropped because a queue was full).
//!
//! Numbers depend on the machine and its load (the 1-minute load average before and after is
//! reported); they are never asserted in tests.

use crate::link::address::LinkAddress;
use crate::link::dialect::{
    COMMAND_LONG_DATA, HEARTBEAT_DATA, MavAutopilot, MavCmd, MavModeFlag, MavState, MavType,
};
use crate::link::framing::{encode_frame, parse_frames};
use crate::link::hub::{self, HubOptions, HubReport};
use crate::link::transport::{LinkError, LinkOptions};
use crate::link::{MavHeader, MavMessage, MavlinkVersion};
use serde::Serialize;
use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// The sender's system id (a ground station on link 0).
pub const SENDER_SYSTEM: u8 = 255;
/// The receiver's system id (a ground station on link 1; the addressed frames' target).
pub const RECEIVER_SYSTEM: u8 = 42;
/// The bystander's system id (a second ground station on link 1).
pub const BYSTANDER_SYSTEM: u8 = 43;
/// Component id of the three peers (`MAV_COMP_ID_MISSIONPLANNER`).
pub const PEER_COMPONENT: u8 = 190;
/// `param3` of the benchmark's COMMAND_LONG frames (tells them from anything else).
const MARKER: f32 = 13_013.0;
/// `param4`: warm-up frames (not measured).
const WARM_UP: f32 = 1.0;

/// Errors of the benchmark.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RoutingBenchError {
    /// A socket.
    #[error("{what}: {cause}")]
    Io {
        /// What failed.
        what: String,
        /// Why.
        cause: std::io::Error,
    },
    /// The hub.
    #[error(transparent)]
    Link(#[from] LinkError),
    /// A bad option.
    #[error("{0}")]
    Option(String),
    /// The set-up did not come up.
    #[error("{0}")]
    Setup(String),
}

fn io_err(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> RoutingBenchError {
    let what = what.into();
    move |source| RoutingBenchError::Io {
        what,
        cause: source,
    }
}

/// Options of `bench routing`.
#[derive(Debug, Clone)]
pub struct RoutingOptions {
    /// Frames per second the sender sends.
    pub rate_hz: f64,
    /// Seconds per path (direct and routed each).
    pub seconds: f64,
    /// Every n-th frame is a broadcast (0: none).
    pub broadcast_every: u32,
    /// Length of one slice, s (the paths alternate).
    pub slice_s: f64,
    /// Run the bystander.
    pub bystander: bool,
}

impl Default for RoutingOptions {
    fn default() -> Self {
        Self {
            rate_hz: 20_000.0,
            seconds: 5.0,
            broadcast_every: 4,
            slice_s: 0.5,
            bystander: false,
        }
    }
}

/// One path's numbers (latency = arrival − send, µs).
#[derive(Debug, Clone, Default, Serialize)]
pub struct PathStats {
    /// Frames sent.
    pub sent: u64,
    /// Of which broadcast.
    pub sent_broadcast: u64,
    /// Frames received (each once).
    pub received: u64,
    /// Sent and never received.
    pub lost: u64,
    /// Received more than once.
    pub duplicates: u64,
    /// Received from the wrong source (routed from the sender itself, direct from the hub).
    pub wrong_source: u64,
    /// Frames sent / seconds spent sending.
    pub achieved_rate_hz: f64,
    /// Median latency.
    pub p50_us: f64,
    /// 90th percentile.
    pub p90_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// 99.9th percentile.
    pub p999_us: f64,
    /// Largest.
    pub max_us: f64,
    /// Mean.
    pub mean_us: f64,
    /// 99th percentile of the addressed frames only.
    pub addressed_p99_us: f64,
    /// 99th percentile of the broadcast frames only.
    pub broadcast_p99_us: f64,
    /// How late the sender sent against its schedule, 99th percentile (pacing quality).
    pub send_lateness_p99_us: f64,
}

/// Result of `bench routing`.
#[derive(Debug, Clone, Serialize)]
pub struct RoutingBench {
    /// Rate asked for, frames/s.
    pub rate_target_hz: f64,
    /// Seconds per path.
    pub seconds_per_path: f64,
    /// Slice length, s.
    pub slice_s: f64,
    /// Every n-th frame broadcast.
    pub broadcast_every: u32,
    /// Sender → receiver directly (the baseline).
    pub direct: PathStats,
    /// Sender → link 0 → hub → link 1 → receiver.
    pub routed: PathStats,
    /// Routing-added latency: routed − direct, median.
    pub added_p50_us: f64,
    /// The same, 90th percentile.
    pub added_p90_us: f64,
    /// The same, 99th percentile (the target: ≤ 50 µs at 20 000 frames/s).
    pub added_p99_us: f64,
    /// The same, 99.9th percentile.
    pub added_p999_us: f64,
    /// The same, mean.
    pub added_mean_us: f64,
    /// Benchmark frames that came back to the sender (must be 0).
    pub sender_got_back: u64,
    /// The receiver's HEARTBEATs the hub forwarded to the sender (broadcasts do go there).
    pub sender_heartbeats: u64,
    /// Whether the bystander ran.
    pub bystander: bool,
    /// Addressed frames that reached the bystander (must be 0).
    pub bystander_addressed: u64,
    /// Broadcast frames that reached the bystander (all routed broadcasts, ideally).
    pub bystander_broadcast: u64,
    /// Routed broadcast frames the hub delivered to its own consumer (they are for it too).
    pub local_delivered: u64,
    /// CPU time of the hub's thread (its links and routing) while measuring, s (Linux).
    pub hub_cpu_s: Option<f64>,
    /// The same per message the hub received (warm-up, heartbeats and both paths' frames
    /// over the whole run; routed frames are nearly all of them), µs.
    pub hub_cpu_us_per_frame: Option<f64>,
    /// The hub's and its links' counters.
    pub hub: HubReport,
    /// 1-, 5-, 15-minute load averages before the run (Linux; empty elsewhere).
    pub load_average_start: Vec<f64>,
    /// And after it.
    pub load_average_end: Vec<f64>,
    /// Machine.
    pub machine: String,
    /// Git revision of the build.
    pub git_revision: String,
}

/// The load averages of /proc/loadavg (empty when not there).
pub fn load_average() -> Vec<f64> {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .map(|s| {
            s.split_whitespace()
                .take(3)
                .filter_map(|x| x.parse().ok())
                .collect()
        })
        .unwrap_or_default()
}

fn header(system: u8, sequence: u8) -> MavHeader {
    MavHeader {
        system_id: u32::from(system),
        component_id: PEER_COMPONENT,
        sequence,
    }
}

fn heartbeat_frame(system: u8, sequence: u8) -> Vec<u8> {
    let m = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_GCS,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    });
    encode_frame(MavlinkVersion::V2, &header(system, sequence), &m, None)
        .expect("a HEARTBEAT of a valid system id encodes")
}

/// The benchmark's frame number `index` (broadcast or addressed to the receiver).
fn bench_frame(index: u32, broadcast: bool, warm_up: bool, sequence: u8) -> Vec<u8> {
    let m = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: (index >> 16) as f32,
        param2: (index & 0xffff) as f32,
        param3: MARKER,
        param4: if warm_up { WARM_UP } else { 0.0 },
        param5: 0.0,
        param6: 0.0,
        param7: 0.0,
        command: MavCmd::MAV_CMD_USER_1,
        target_system: if broadcast { 0 } else { RECEIVER_SYSTEM },
        target_component: 0,
        confirmation: 0,
    });
    encode_frame(
        MavlinkVersion::V2,
        &header(SENDER_SYSTEM, sequence),
        &m,
        None,
    )
    .expect("a COMMAND_LONG of a valid system id encodes")
}

/// A benchmark frame: (index, broadcast, warm-up).
fn bench_fields(m: &MavMessage) -> Option<(u32, bool, bool)> {
    match m {
        MavMessage::COMMAND_LONG(c) if c.param3 == MARKER => Some((
            ((c.param1 as u32) << 16) | (c.param2 as u32 & 0xffff),
            c.target_system == 0,
            c.param4 == WARM_UP,
        )),
        _ => None,
    }
}

/// What a receiving peer saw.
#[derive(Debug, Default)]
struct Received {
    /// (index, arrival ns since t0, from the hub).
    arrivals: Vec<(u32, u64, bool)>,
    /// Benchmark frames: addressed and broadcast.
    addressed: u64,
    broadcast: u64,
}

/// A ground station on link 1: heartbeats to `hub` every 0.2 s, timestamps what it receives.
fn receive(
    sock: &UdpSocket,
    system: u8,
    hub_addr: SocketAddr,
    t0: Instant,
    stop: &AtomicBool,
    warm: &AtomicU64,
    capacity: usize,
) -> Received {
    let mut r = Received {
        arrivals: Vec::with_capacity(capacity),
        ..Received::default()
    };
    let mut buf = vec![0u8; 65_536];
    let mut seq = 0u8;
    let mut last_hb: Option<Instant> = None;
    while !stop.load(Ordering::Relaxed) {
        if last_hb.is_none_or(|t| t.elapsed() >= Duration::from_millis(200)) {
            let _ = sock.send_to(&heartbeat_frame(system, seq), hub_addr);
            seq = seq.wrapping_add(1);
            last_hb = Some(Instant::now());
        }
        let Ok((n, from)) = sock.recv_from(&mut buf) else {
            continue;
        };
        let at = Instant::now();
        let from_hub = from == hub_addr;
        for f in parse_frames(&buf[..n]).0 {
            let Some((index, broadcast, warm_up)) = bench_fields(&f.message) else {
                continue;
            };
            if warm_up {
                if from_hub && !broadcast {
                    warm.fetch_add(1, Ordering::Relaxed);
                }
                continue;
            }
            if broadcast {
                r.broadcast += 1;
            } else {
                r.addressed += 1;
            }
            let ns = at.saturating_duration_since(t0).as_nanos() as u64;
            r.arrivals.push((index, ns, from_hub));
        }
    }
    r
}

/// One sent frame: send time (ns since t0), lateness against the schedule (ns), routed,
/// broadcast.
#[derive(Debug, Clone, Copy)]
struct Sent {
    at_ns: u64,
    late_ns: u64,
    routed: bool,
    broadcast: bool,
}

fn udp(what: &str) -> Result<UdpSocket, RoutingBenchError> {
    let s = UdpSocket::bind("127.0.0.1:0").map_err(io_err(format!("{what} socket")))?;
    s.set_read_timeout(Some(Duration::from_millis(2)))
        .map_err(io_err(format!("{what} socket")))?;
    Ok(s)
}

fn local(s: &UdpSocket, what: &str) -> Result<SocketAddr, RoutingBenchError> {
    s.local_addr().map_err(io_err(format!("{what} address")))
}

/// The hub side: open it, hand back its links' addresses, drain its consumer until told to stop.
type HubThread = std::thread::JoinHandle<Result<(HubReport, u64, Option<f64>), RoutingBenchError>>;

/// CPU seconds (user + system) this thread has used (Linux: /proc/thread-self/stat, in
/// 100 Hz clock ticks; `None` elsewhere).
pub fn thread_cpu_s() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/stat").ok()?;
    // Fields after the command name (which may hold spaces) in parentheses.
    let rest = &s[s.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    // utime and stime are fields 14 and 15 of the line, 12 and 13 after the name.
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

fn start_hub(
    addrs: std::sync::mpsc::Sender<Vec<Option<SocketAddr>>>,
    stop: tokio::sync::oneshot::Receiver<()>,
) -> Result<HubThread, RoutingBenchError> {
    std::thread::Builder::new()
        .name("bench-hub".into())
        .spawn(move || {
            let rt = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()
                .map_err(io_err("the hub's runtime"))?;
            rt.block_on(async move {
                let any = || LinkAddress::UdpIn {
                    host: "127.0.0.1".into(),
                    port: 0,
                };
                let links = [
                    (any(), LinkOptions::default()),
                    (any(), LinkOptions::default()),
                ];
                let mut h = hub::open(
                    &links,
                    HubOptions::new(
                        crate::link::VEHICLE_SYSTEM_ID,
                        crate::link::AUTOPILOT_COMPONENT_ID,
                    ),
                )
                .await?;
                let _ = addrs.send(h.links.iter().map(|l| l.local_addr).collect());
                let cpu0 = thread_cpu_s();
                let mut local = 0u64;
                tokio::pin!(stop);
                loop {
                    tokio::select! {
                        _ = &mut stop => break,
                        m = h.incoming.recv() => match m {
                            Some(m) => {
                                if bench_fields(&m.message).is_some_and(|(_, b, w)| b && !w) {
                                    local += 1;
                                }
                            }
                            None => break,
                        },
                    }
                }
                let cpu_s = thread_cpu_s().zip(cpu0).map(|(a, b)| a - b);
                Ok((h.close().await, local, cpu_s))
            })
        })
        .map_err(io_err("starting the hub thread"))
}

/// Wait until `at`: sleep (the timer's slack makes the sender send a few frames back to back
/// when it wakes late, the rate held on average); a spin-wait would take a CPU from the hub.
fn wait_until(at: Instant) {
    let now = Instant::now();
    if now < at {
        std::thread::sleep(at - now);
    }
}

/// Run `bench routing` (see the module docs).
///
/// # Errors
/// [`RoutingBenchError`].
pub fn routing(opts: &RoutingOptions) -> Result<RoutingBench, RoutingBenchError> {
    if !(opts.rate_hz.is_finite() && opts.rate_hz > 0.0 && opts.rate_hz <= 200_000.0) {
        return Err(RoutingBenchError::Option(format!(
            "--rate {} must be in (0, 200000]",
            opts.rate_hz
        )));
    }
    if !(opts.seconds.is_finite() && opts.seconds > 0.0 && opts.seconds <= 600.0) {
        return Err(RoutingBenchError::Option(format!(
            "--seconds {} must be in (0, 600]",
            opts.seconds
        )));
    }
    if !(opts.slice_s.is_finite() && opts.slice_s >= 0.01) {
        return Err(RoutingBenchError::Option(format!(
            "slice {} s must be at least 0.01 s",
            opts.slice_s
        )));
    }
    let load_average_start = load_average();
    let (addr_tx, addr_rx) = std::sync::mpsc::channel();
    let (stop_hub_tx, stop_hub_rx) = tokio::sync::oneshot::channel();
    let hub_thread = start_hub(addr_tx, stop_hub_rx)?;
    let addrs = match addr_rx.recv_timeout(Duration::from_secs(10)) {
        Ok(a) => a,
        Err(_) => {
            return match hub_thread.join() {
                Ok(Err(e)) => Err(e),
                _ => Err(RoutingBenchError::Setup(
                    "the hub did not open within 10 s".into(),
                )),
            };
        }
    };
    let (Some(link0), Some(link1)) = (addrs[0], addrs[1]) else {
        return Err(RoutingBenchError::Setup(
            "the hub's links have no address".into(),
        ));
    };
    let result = measure(opts, link0, link1);
    let _ = stop_hub_tx.send(());
    let (hub_report, local_delivered, hub_cpu_s) = hub_thread
        .join()
        .map_err(|_| RoutingBenchError::Setup("the hub thread panicked".into()))??;
    let m = result?;
    let added = |r: f64, d: f64| r - d;
    Ok(RoutingBench {
        rate_target_hz: opts.rate_hz,
        seconds_per_path: opts.seconds,
        slice_s: opts.slice_s,
        broadcast_every: opts.broadcast_every,
        added_p50_us: added(m.routed.p50_us, m.direct.p50_us),
        added_p90_us: added(m.routed.p90_us, m.direct.p90_us),
        added_p99_us: added(m.routed.p99_us, m.direct.p99_us),
        added_p999_us: added(m.routed.p999_us, m.direct.p999_us),
        added_mean_us: added(m.routed.mean_us, m.direct.mean_us),
        direct: m.direct,
        routed: m.routed,
        sender_got_back: m.sender_got_back,
        sender_heartbeats: m.sender_heartbeats,
        bystander: opts.bystander,
        bystander_addressed: m.bystander.as_ref().map_or(0, |b| b.addressed),
        bystander_broadcast: m.bystander.as_ref().map_or(0, |b| b.broadcast),
        local_delivered,
        hub_cpu_s,
        hub_cpu_us_per_frame: hub_cpu_s.map(|c| c * 1e6 / hub_report.hub.received.max(1) as f64),
        hub: hub_report,
        load_average_start,
        load_average_end: load_average(),
        machine: crate::host::machine(),
        git_revision: crate::host::GIT_REVISION.into(),
    })
}

struct Measured {
    direct: PathStats,
    routed: PathStats,
    sender_got_back: u64,
    sender_heartbeats: u64,
    bystander: Option<Received>,
}

fn measure(
    opts: &RoutingOptions,
    link0: SocketAddr,
    link1: SocketAddr,
) -> Result<Measured, RoutingBenchError> {
    let sender = udp("sender")?;
    let receiver = udp("receiver")?;
    let receiver_addr = local(&receiver, "receiver")?;
    let bystander = if opts.bystander {
        Some(udp("bystander")?)
    } else {
        None
    };
    let per_slice = (opts.rate_hz * opts.slice_s).round().max(1.0) as u64;
    let slices = (opts.seconds / opts.slice_s - 1e-9).ceil().max(1.0) as u64;
    let total = 2 * slices * per_slice;
    if total > u64::from(u32::MAX >> 1) {
        return Err(RoutingBenchError::Option(
            "too many frames (rate × seconds)".into(),
        ));
    }
    let t0 = Instant::now();
    let stop = Arc::new(AtomicBool::new(false));
    let warm = Arc::new(AtomicU64::new(0));
    let received = std::thread::scope(|s| -> Result<_, RoutingBenchError> {
        let rx = {
            let (stop, warm, sock) = (stop.clone(), warm.clone(), &receiver);
            std::thread::Builder::new()
                .name("bench-receiver".into())
                .spawn_scoped(s, move || {
                    receive(
                        sock,
                        RECEIVER_SYSTEM,
                        link1,
                        t0,
                        &stop,
                        &warm,
                        total as usize,
                    )
                })
                .map_err(io_err("starting the receiver"))?
        };
        let by = bystander.as_ref().map(|sock| {
            let (stop, warm) = (stop.clone(), Arc::new(AtomicU64::new(0)));
            s.spawn(move || receive(sock, BYSTANDER_SYSTEM, link1, t0, &stop, &warm, 0))
        });
        let sent = send_all(
            opts,
            &sender,
            link0,
            receiver_addr,
            t0,
            &warm,
            per_slice,
            slices,
        );
        // Let the last frames arrive.
        std::thread::sleep(Duration::from_millis(100));
        stop.store(true, Ordering::Relaxed);
        let r = rx
            .join()
            .map_err(|_| RoutingBenchError::Setup("the receiver panicked".into()))?;
        let b = match by {
            Some(b) => Some(
                b.join()
                    .map_err(|_| RoutingBenchError::Setup("the bystander panicked".into()))?,
            ),
            None => None,
        };
        Ok((sent?, r, b))
    })?;
    let ((sent, spent_s), r, b) = received;
    // What reached the sender: benchmark frames never may; the receivers' heartbeats do.
    let (mut got_back, mut heartbeats) = (0u64, 0u64);
    let mut buf = vec![0u8; 65_536];
    sender
        .set_nonblocking(true)
        .map_err(io_err("sender socket"))?;
    while let Ok(n) = sender.recv(&mut buf) {
        for f in parse_frames(&buf[..n]).0 {
            if bench_fields(&f.message).is_some() {
                got_back += 1;
            } else if matches!(f.message, MavMessage::HEARTBEAT(_)) {
                heartbeats += 1;
            }
        }
    }
    let (direct, routed) = path_stats(&sent, &r.arrivals, spent_s);
    Ok(Measured {
        direct,
        routed,
        sender_got_back: got_back,
        sender_heartbeats: heartbeats,
        bystander: b,
    })
}

/// Warm up the route (until the receiver has a routed frame), then the alternating slices.
/// The table of sent frames and the seconds spent sending per path (direct, routed).
#[allow(clippy::too_many_arguments)]
fn send_all(
    opts: &RoutingOptions,
    sock: &UdpSocket,
    link0: SocketAddr,
    receiver: SocketAddr,
    t0: Instant,
    warm: &AtomicU64,
    per_slice: u64,
    slices: u64,
) -> Result<(Vec<Sent>, [f64; 2]), RoutingBenchError> {
    let send = |f: &[u8], to: SocketAddr| sock.send_to(f, to).map_err(io_err("sending"));
    let mut seq = 0u8;
    let t_warm = Instant::now();
    while warm.load(Ordering::Relaxed) == 0 {
        if t_warm.elapsed() > Duration::from_secs(10) {
            return Err(RoutingBenchError::Setup(
                "no routed frame reached the receiver within 10 s".into(),
            ));
        }
        send(&bench_frame(0, false, true, seq), link0)?;
        send(&bench_frame(0, false, true, seq), receiver)?;
        seq = seq.wrapping_add(1);
        std::thread::sleep(Duration::from_millis(10));
    }
    // The route is known; a little more warm-up at the full rate on both paths.
    let period = Duration::from_secs_f64(1.0 / opts.rate_hz);
    let mut next = Instant::now();
    let warm_n = (opts.rate_hz * 0.1).round() as u64;
    for k in 0..warm_n {
        wait_until(next);
        let to = if k % 2 == 0 { link0 } else { receiver };
        let _ = sock.send_to(&bench_frame(0, false, true, seq), to);
        seq = seq.wrapping_add(1);
        next += period;
    }
    std::thread::sleep(Duration::from_millis(20));
    let mut sent = Vec::with_capacity((2 * slices * per_slice) as usize);
    let mut spent = [0.0f64; 2];
    let mut index = 0u32;
    // Frames sent per path (every `broadcast_every`-th of each path is a broadcast).
    let mut count = [0u32; 2];
    for s in 0..2 * slices {
        let routed = s % 2 == 1;
        let to = if routed { link0 } else { receiver };
        let start = Instant::now();
        let mut next = start;
        for _ in 0..per_slice {
            let c = &mut count[usize::from(routed)];
            let broadcast = opts.broadcast_every > 0 && *c % opts.broadcast_every == 0;
            *c += 1;
            let f = bench_frame(index, broadcast, false, seq);
            seq = seq.wrapping_add(1);
            wait_until(next);
            let at = Instant::now();
            let _ = sock.send_to(&f, to);
            sent.push(Sent {
                at_ns: at.saturating_duration_since(t0).as_nanos() as u64,
                late_ns: at.saturating_duration_since(next).as_nanos() as u64,
                routed,
                broadcast,
            });
            index += 1;
            next += period;
        }
        // The slice's length (its last frame's period included).
        spent[usize::from(routed)] += (Instant::now() - start + period).as_secs_f64();
        // A moment for the slice's last frames before the other path starts.
        std::thread::sleep(Duration::from_millis(5));
    }
    Ok((sent, spent))
}

/// Direct and routed statistics from the sent table and the receiver's arrivals.
fn path_stats(
    sent: &[Sent],
    arrivals: &[(u32, u64, bool)],
    spent_s: [f64; 2],
) -> (PathStats, PathStats) {
    let mut seen = vec![false; sent.len()];
    let mut out = [PathStats::default(), PathStats::default()];
    let mut lat: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
    let mut lat_kind: [[Vec<f64>; 2]; 2] = Default::default();
    for &(i, at_ns, from_hub) in arrivals {
        let Some(s) = sent.get(i as usize) else {
            continue;
        };
        let p = usize::from(s.routed);
        if seen[i as usize] {
            out[p].duplicates += 1;
            continue;
        }
        seen[i as usize] = true;
        out[p].received += 1;
        if from_hub != s.routed {
            out[p].wrong_source += 1;
        }
        let us = at_ns.saturating_sub(s.at_ns) as f64 * 1e-3;
        lat[p].push(us);
        lat_kind[p][usize::from(s.broadcast)].push(us);
    }
    let mut late: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
    for s in sent {
        let p = usize::from(s.routed);
        out[p].sent += 1;
        out[p].sent_broadcast += u64::from(s.broadcast);
        late[p].push(s.late_ns as f64 * 1e-3);
    }
    for p in 0..2 {
        let o = &mut out[p];
        o.lost = o.sent - o.received.min(o.sent);
        o.achieved_rate_hz = o.sent as f64 / spent_s[p].max(1e-9);
        let l = &mut lat[p];
        l.sort_by(f64::total_cmp);
        o.p50_us = crate::stats::quantile(l, 0.5);
        o.p90_us = crate::stats::quantile(l, 0.9);
        o.p99_us = crate::stats::quantile(l, 0.99);
        o.p999_us = crate::stats::quantile(l, 0.999);
        o.max_us = l.last().copied().unwrap_or(f64::NAN);
        o.mean_us = l.iter().sum::<f64>() / l.len().max(1) as f64;
        for (k, v) in lat_kind[p].iter_mut().enumerate() {
            v.sort_by(f64::total_cmp);
            let q = crate::stats::quantile(v, 0.99);
            if k == 0 {
                o.addressed_p99_us = q;
            } else {
                o.broadcast_p99_us = q;
            }
        }
        late[p].sort_by(f64::total_cmp);
        o.send_lateness_p99_us = crate::stats::quantile(&late[p], 0.99);
    }
    let [d, r] = out;
    (d, r)
}

//! The built-in simulator endpoint: the simulator behaves like a fixed-wing ArduPilot-style
//! autopilot (system 1, component 1) on a MAVLink 2 link of any kind the transport offers
//! (`udpin:`, `udpout:`, `tcpin:`, `tcpout:`, `serial:`; see [`shearguard_link::transport`]),
//! optionally signed.
//!
//! - [`core`]: the pure numeric part ([`VehicleCore`]): physics, the scenario's controller,
//!   per-axis command overrides while fresh (< 0.5 s), the telemetry schedule, command replies,
//!   and which senders and values are honoured (GCS system ids, RC special values, PWM range,
//!   SET_ATTITUDE_TARGET ignore bits).
//! - [`channels`]: the RC channel map and PWM → actuator mapping; [`intervals`]: the
//!   message-interval bookkeeping.
//! - this module: the tokio loop over a [`LinkHandle`] (real time at `--speed`, or
//!   `--lockstep` as fast as possible), with SIGINT/SIGTERM shutdown and an optional `.tlog`.
//!
//! The `.tlog` is written here, not by the link, on the **simulation clock** (the start's Unix
//! time plus simulated time; after the end, the final-state stream's clock), so a lockstep run
//! replays at the pace it was flown (`shearguard replay`). Sent messages are recorded as the
//! vehicle frames them (MAVLink 2, its own sequence numbers, unsigned, link bits 3); received
//! frames as they arrived (link bits 0).
//!
//! **Several links** ([`VehicleOptions::links`], `--link` given several times) run on a
//! [`Hub`](shearguard_link::hub::Hub), which routes between them as ArduPilot does
//! ([`shearguard_link::router`]): the daemon's STATUSTEXT, NAMED_VALUE_FLOAT and HEARTBEAT reach
//! every ground station through the vehicle, and a ground station's PARAM_REQUEST_LIST to
//! component 191 reaches the daemon. Each link has **its own telemetry schedule**
//! (SET_MESSAGE_INTERVAL, REQUEST_DATA_STREAM and the `SRn_*` parameters act on the link they
//! arrive on, as ArduPilot's stream rates are per port), so a ground station slowing its
//! stream never slows the daemon's; replies go back on the link the request came from. Each
//! link sends to all its peers (`udpin`: every address heard in the last 5 s; `tcpin`: every
//! client); bad frames are counted on their link and peer and dropped. In lockstep, the
//! episode starts once a link is connected (for `udpin`/`tcpin`: when a peer has sent
//! something or connected; nobody would hear it otherwise); after the end the final state
//! keeps streaming at wall-clock rates (its time fields advancing) unless `exit_at_end`.

pub mod channels;
pub mod core;
pub mod intervals;
pub mod json_physics;
pub mod params;
pub mod services;

pub use channels::ChannelMap;
pub use core::VehicleCore;

use shearguard_link::address::LinkAddress;
use shearguard_link::hub::{self, Hub, HubOptions, HubReport};
use shearguard_link::signing::{SigningError, SigningKey, SigningSetup};
use shearguard_link::tlog::{TlogError, TlogWriter, unix_time_us_now};
use shearguard_link::transport::{self, LinkError, LinkOptions, LinkState, LinkStats};
use shearguard_link::{AUTOPILOT_COMPONENT_ID, VEHICLE_SYSTEM_ID};
use shearguard_link::{MavHeader, MavMessage, vehicle_header};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::Duration;
use tokio::time::Instant;

/// Errors of the vehicle endpoint.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum VehicleError {
    /// A link string that does not parse.
    #[error("bad --link `{link}`: {reason}")]
    BadLink {
        /// The string.
        link: String,
        /// What is wrong.
        reason: String,
    },
    /// A bad option.
    #[error("{0}")]
    BadOption(String),
    /// The link could not be opened.
    #[error(transparent)]
    Link(#[from] LinkError),
    /// The signing key could not be read.
    #[error(transparent)]
    Signing(#[from] SigningError),
    /// The runtime could not be built.
    #[error("runtime: {0}")]
    Runtime(std::io::Error),
    /// The `.tlog` could not be written.
    #[error(transparent)]
    Tlog(#[from] TlogError),
}

/// Parse a `--link` string (`udpin:HOST:PORT`, `udpout:HOST:PORT`, `tcpin:HOST:PORT`,
/// `tcpout:HOST:PORT`, `serial:PATH:BAUD`; port 0 lets the OS choose for udpin/tcpin).
///
/// # Errors
/// [`VehicleError::BadLink`].
pub fn parse_link(link: &str) -> Result<LinkAddress, VehicleError> {
    let link = if let Some(rest) = link.strip_prefix("udpin:localhost:") {
        format!("udpin:127.0.0.1:{rest}")
    } else {
        link.to_string()
    };
    LinkAddress::parse(&link).map_err(|reason| VehicleError::BadLink {
        link: link.clone(),
        reason,
    })
}

/// Signing from the command line: `--signing-key FILE --signing-link-id N
/// [--require-signing]` (outgoing frames are always signed when a key is given).
///
/// # Errors
/// [`VehicleError::Signing`] naming the key file.
pub fn signing_from_args(
    key_file: &Path,
    link_id: u8,
    require: bool,
) -> Result<SigningSetup, VehicleError> {
    Ok(SigningSetup {
        require_signed: require,
        ..SigningSetup::strict(SigningKey::load(key_file)?, link_id)
    })
}

/// How to run.
#[derive(Debug, Clone)]
pub struct VehicleOptions {
    /// The links (at least one); index = position (the `n` of the `SRn_*` parameters).
    pub links: Vec<LinkAddress>,
    /// As fast as possible instead of real time.
    pub lockstep: bool,
    /// Real-time factor (simulated seconds per wall second).
    pub speed: f64,
    /// Exit when the episode ends instead of streaming the final state.
    pub exit_at_end: bool,
    /// Record everything sent and received here.
    pub tlog: Option<PathBuf>,
    /// MAVLink 2 signing.
    pub signing: Option<SigningSetup>,
}

impl VehicleOptions {
    /// Real time on `link`, no log, no signing.
    pub fn new(link: LinkAddress) -> Self {
        Self::with_links(vec![link])
    }

    /// Real time on `links` (routed between), no log, no signing.
    pub fn with_links(links: Vec<LinkAddress>) -> Self {
        Self {
            links,
            lockstep: false,
            speed: 1.0,
            exit_at_end: false,
            tlog: None,
            signing: None,
        }
    }
}

/// Counters of a datagram parser ([`parse_datagram`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkCounters {
    /// Datagrams received (the caller counts them).
    pub datagrams: u64,
    /// Frames decoded.
    pub frames: u64,
    /// Datagrams holding no valid frame (garbage, bad CRC), dropped.
    pub bad_datagrams: u64,
    /// CRC-valid frames that did not decode (unknown enum value, …), dropped.
    pub undecodable: u64,
    /// Messages sent (the caller counts them).
    pub sent: u64,
    /// Send errors (the caller counts them).
    pub send_errors: u64,
}

/// What a finished run reports.
#[derive(Debug, Clone)]
pub struct RunSummary {
    /// Link counters (all links added up).
    pub link: LinkStats,
    /// Per link and peer.
    pub report: HubReport,
    /// Input counters.
    pub input: core::InputCounters,
    /// Simulation time reached, s.
    pub t_s: f64,
    /// Whether the episode ended.
    pub finished: bool,
}

/// Parse every frame of one datagram (v1 or v2) with the links' decoder
/// ([`shearguard_link::framing::parse_frames`]), for callers that do their own UDP.
pub fn parse_datagram(
    buf: &[u8],
    counters: &mut LinkCounters,
) -> Vec<(MavHeader, MavMessage, Vec<u8>)> {
    let (frames, c) = shearguard_link::framing::parse_frames(buf);
    counters.frames += c.frames;
    counters.undecodable += c.decode_errors;
    if c.frames + c.decode_errors == 0 {
        counters.bad_datagrams += 1;
    }
    frames
        .into_iter()
        .map(|f| (f.header, f.message, f.raw))
        .collect()
}

async fn shutdown_signal() {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{SignalKind, signal};
        match signal(SignalKind::terminate()) {
            Ok(mut term) => {
                tokio::select! {
                    _ = tokio::signal::ctrl_c() => {}
                    _ = term.recv() => {}
                }
            }
            Err(_) => {
                let _ = tokio::signal::ctrl_c().await;
            }
        }
    }
    #[cfg(not(unix))]
    {
        let _ = tokio::signal::ctrl_c().await;
    }
}

/// Output: the hub's per-link queue, and the `.tlog` on the simulation clock.
struct Output {
    tx: tokio::sync::mpsc::Sender<(usize, MavHeader, MavMessage)>,
    tlog: Option<TlogWriter<std::io::BufWriter<std::fs::File>>>,
    seq: u8,
    t_unix0_us: u64,
}

impl Output {
    fn stamp(&self, clock_s: f64) -> u64 {
        self.t_unix0_us + (clock_s.max(0.0) * 1e6) as u64
    }

    async fn send_links(
        &mut self,
        per_link: Vec<(usize, Vec<MavMessage>)>,
        clock_s: f64,
    ) -> Result<(), VehicleError> {
        for (l, m) in per_link {
            self.send(l, m, clock_s).await?;
        }
        Ok(())
    }

    async fn send(
        &mut self,
        link: usize,
        msgs: Vec<MavMessage>,
        clock_s: f64,
    ) -> Result<(), VehicleError> {
        let ts = (self.stamp(clock_s) & !3) | transport::TLOG_LINK_SENT;
        for m in msgs {
            let h = vehicle_header(self.seq);
            self.seq = self.seq.wrapping_add(1);
            if let Some(t) = &mut self.tlog {
                t.write_message(ts, h, &m)?;
            }
            // The link numbers the frames itself.
            if self.tx.send((link, h, m)).await.is_err() {
                break;
            }
        }
        Ok(())
    }

    fn received(&mut self, raw: &[u8], clock_s: f64) -> Result<(), VehicleError> {
        let ts = self.stamp(clock_s) & !3;
        if let Some(t) = &mut self.tlog {
            t.write_raw(ts, raw)?;
        }
        Ok(())
    }
}

/// A vehicle with its link open, before it runs (so a caller can learn the local address).
pub struct Vehicle {
    core: VehicleCore,
    link: Hub,
    opts: VehicleOptions,
    tlog: Option<TlogWriter<std::io::BufWriter<std::fs::File>>>,
}

impl Vehicle {
    /// Open the link (and its log).
    ///
    /// # Errors
    /// [`VehicleError`] for a bad speed or a link that cannot be opened.
    pub async fn bind(mut core: VehicleCore, opts: VehicleOptions) -> Result<Self, VehicleError> {
        if opts.links.is_empty() {
            return Err(VehicleError::BadOption(
                "at least one --link is needed".into(),
            ));
        }
        if !(opts.speed.is_finite() && opts.speed > 0.0 && opts.speed <= 1000.0) {
            return Err(VehicleError::BadOption(format!(
                "--speed {} must be in (0, 1000]",
                opts.speed
            )));
        }
        let tlog = opts.tlog.as_deref().map(TlogWriter::create).transpose()?;
        let lo = LinkOptions {
            signing: opts.signing.clone(),
            ..LinkOptions::default()
        };
        let links: Vec<_> = opts.links.iter().map(|a| (a.clone(), lo.clone())).collect();
        let link = hub::open(
            &links,
            HubOptions::new(VEHICLE_SYSTEM_ID, AUTOPILOT_COMPONENT_ID),
        )
        .await?;
        core.set_links(links.len());
        Ok(Self {
            core,
            link,
            opts,
            tlog,
        })
    }

    /// The local socket address of the first link (UDP, TCP server).
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.link.links[0].local_addr
    }

    /// The local socket address of every link.
    pub fn local_addrs(&self) -> Vec<Option<SocketAddr>> {
        self.link.links.iter().map(|l| l.local_addr).collect()
    }

    /// The links' live counters, added up.
    pub fn link_stats(&self) -> LinkStats {
        self.link.total_stats()
    }

    /// Every link's and peer's counters now.
    pub fn report(&self) -> HubReport {
        self.link.report()
    }

    /// Run until the end (with `exit_at_end`), `stop` resolves, or SIGINT/SIGTERM.
    ///
    /// # Errors
    /// [`VehicleError::Tlog`] if the log cannot be written (the link counts its own failures).
    pub async fn run_until(
        self,
        stop: impl std::future::Future<Output = ()>,
    ) -> Result<RunSummary, VehicleError> {
        let Self {
            mut core,
            mut link,
            opts,
            tlog,
        } = self;
        let t0 = Instant::now();
        let link_now = |t0: Instant| t0.elapsed().as_secs_f64();
        let speed = if opts.lockstep { 1.0 } else { opts.speed };
        let dt = core.dt_s();
        let period = Duration::from_secs_f64((dt / speed).max(1e-3));
        let mut ticker = tokio::time::interval(period);
        ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        let mut started = false;
        let mut sim_wall0 = t0;
        let mut end_wall: Option<Instant> = None;
        let mut end_t = 0.0;
        let mut out = Output {
            tx: link.outgoing_to.clone(),
            tlog,
            seq: 0,
            t_unix0_us: unix_time_us_now(),
        };
        // The clock of the log: simulated time, then the final stream's.
        let mut clock_s = 0.0;
        tokio::pin!(stop);
        let signal = shutdown_signal();
        tokio::pin!(signal);
        let mut state = link.state.clone();
        loop {
            let connected = matches!(*state.borrow(), LinkState::Connected { .. });
            if !started && (connected || !opts.lockstep) {
                started = true;
                sim_wall0 = Instant::now();
                let m = core.initial_telemetry_links();
                out.send_links(m, clock_s).await?;
            }
            if core.finished() && end_wall.is_none() {
                end_wall = Some(Instant::now());
                end_t = core.t_s();
                if opts.exit_at_end {
                    break;
                }
            }
            let lock_ready = started && opts.lockstep && !core.finished();
            tokio::select! {
                biased;
                _ = &mut signal => break,
                _ = &mut stop => break,
                m = link.incoming.recv() => {
                    let Some(m) = m else { break };
                    out.received(&m.raw, clock_s)?;
                    let replies = core.handle_on(m.link, &m.header, &m.message, link_now(t0));
                    out.send(m.link, replies, clock_s).await?;
                }
                r = state.changed(), if !started => {
                    if r.is_err() { break }
                }
                _ = tokio::task::yield_now(), if lock_ready => {
                    // One control period per turn, so received commands interleave.
                    for _ in 0..10 {
                        let m = core.step_links(link_now(t0));
                        clock_s = core.t_s();
                        out.send_links(m, clock_s).await?;
                        if core.finished() { break; }
                    }
                }
                _ = ticker.tick(), if started && !lock_ready => {
                    if let Some(e) = end_wall {
                        let t = end_t + e.elapsed().as_secs_f64() * speed;
                        clock_s = clock_s.max(t);
                        let m = core.stream_final_links(t);
                        out.send_links(m, clock_s).await?;
                    } else {
                        let target = sim_wall0.elapsed().as_secs_f64() * speed;
                        let mut n = 0;
                        while core.t_s() + 0.5 * dt < target && !core.finished() && n < 2000 {
                            let m = core.step_links(link_now(t0));
                            clock_s = core.t_s();
                            out.send_links(m, clock_s).await?;
                            n += 1;
                        }
                    }
                }
            }
        }
        if let Some(t) = &mut out.tlog {
            t.flush()?;
        }
        drop(out);
        let report = link.close().await;
        Ok(RunSummary {
            link: hub::sum(&report.links.iter().map(|l| l.stats).collect::<Vec<_>>()),
            report,
            input: core.counters,
            t_s: core.t_s(),
            finished: core.finished(),
        })
    }
}

/// One line per link and per peer: frames in and out, rejected input, drops.
pub fn describe_report(r: &HubReport) -> String {
    let mut out = String::new();
    for (i, l) in r.links.iter().enumerate() {
        let s = &l.stats;
        out.push_str(&format!(
            "link {i} {}: in {} out {} forwarded here {} rejected {} no-peer {}\n",
            l.description,
            s.frames_in,
            s.frames_out,
            s.forwarded_out,
            s.rejected(),
            s.no_peer
        ));
        for p in &l.peers {
            out.push_str(&format!(
                "  peer {} {}{}: in {} rejected {} out {} dropped {}\n",
                p.id,
                p.address,
                if p.active { "" } else { " (gone)" },
                p.frames_in,
                p.rejected,
                p.frames_out,
                p.dropped_out
            ));
        }
    }
    out.push_str(&format!(
        "routing: forwarded {}, dropped {} (queue full)",
        r.hub.forwarded, r.hub.forward_dropped
    ));
    out
}

/// Build a current-thread runtime and run the vehicle until it ends or a signal arrives.
///
/// # Errors
/// [`VehicleError`].
pub fn run_blocking(core: VehicleCore, opts: VehicleOptions) -> Result<RunSummary, VehicleError> {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(VehicleError::Runtime)?;
    rt.block_on(async move {
        let links: Vec<String> = opts.links.iter().map(ToString::to_string).collect();
        let signed = opts.signing.is_some();
        let v = Vehicle::bind(core, opts).await?;
        let described: Vec<String> = links
            .iter()
            .zip(v.local_addrs())
            .map(|(l, a)| match a {
                Some(a) => format!("{l} (local {a})"),
                None => l.clone(),
            })
            .collect();
        eprintln!(
            "vehicle: system 1 component 1 on {}{}",
            described.join(", "),
            if signed { ", signed" } else { "" }
        );
        v.run_until(std::future::pending()).await
    })
}

/// What a JSON-physics run did.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct JsonPhysicsSummary {
    /// Frames stepped.
    pub frames: u64,
    /// Frames SITL sent again (no answer for 10 s), answered again.
    pub resent: u64,
    /// SITL restarts seen (its frame counter going back).
    pub restarts: u64,
    /// Datagrams that were not servo frames (counted, dropped).
    pub bad_frames: u64,
    /// Physics time at which ArduPlane took over, s.
    pub engaged_at_s: Option<f64>,
    /// Physics time at the end, s.
    pub t_s: f64,
    /// Lowest height above the runway after ArduPlane engaged, m.
    pub min_height_m: Option<f64>,
    /// Highest α after ArduPlane engaged, rad.
    pub max_alpha_rad: Option<f64>,
    /// The aircraft's outcome at the end (the scenario's rules; `Outcome::label`: survived, stalled, crashed, diverged).
    pub outcome: String,
}

/// Serve `physics` to an ArduPilot SITL started with `--model JSON:ADDR` on the UDP socket
/// `bind` (SITL sends to port 9002), answering each servo frame to its sender, until `stop`
/// resolves or the scenario's duration is flown after ArduPlane engaged (`run_s`: physics
/// seconds, `None` for no limit). A datagram that is not a servo frame is counted and dropped.
///
/// # Errors
/// [`VehicleError::BadOption`] when the socket cannot be bound.
pub async fn run_json_physics(
    mut physics: json_physics::JsonPhysics,
    bind: std::net::SocketAddr,
    run_s: Option<f64>,
    stop: impl std::future::Future<Output = ()>,
) -> Result<JsonPhysicsSummary, VehicleError> {
    use json_physics::{FrameOutcome, ServoFrame};
    let sock = tokio::net::UdpSocket::bind(bind)
        .await
        .map_err(|e| VehicleError::BadOption(format!("JSON physics: bind {bind}: {e}")))?;
    let mut sum = JsonPhysicsSummary::default();
    let mut buf = [0u8; 256];
    tokio::pin!(stop);
    loop {
        tokio::select! {
            () = &mut stop => break,
            r = sock.recv_from(&mut buf) => {
                let Ok((n, from)) = r else { continue };
                let Ok(frame) = ServoFrame::parse(&buf[..n]) else {
                    sum.bad_frames += 1;
                    continue;
                };
                let (outcome, reply) = physics.frame(&frame);
                match outcome {
                    FrameOutcome::Stepped => sum.frames += 1,
                    FrameOutcome::Resent => sum.resent += 1,
                    FrameOutcome::Restarted => {
                        sum.restarts += 1;
                        sum.frames += 1;
                    }
                }
                let _ = sock.send_to(reply.as_bytes(), from).await;
                let snap = physics.snapshot();
                let t = snap.t_s;
                if physics.engaged_at_s.is_some() {
                    sum.min_height_m = Some(sum.min_height_m.map_or(snap.height_m, |h| h.min(snap.height_m)));
                    sum.max_alpha_rad = Some(sum.max_alpha_rad.map_or(snap.alpha_rad, |a| a.max(snap.alpha_rad)));
                }
                // The scenario's rules ended the flight (stall, ground contact): the physics
                // stops, and so does SITL's clock (it waits for answers).
                if snap.outcome.is_terminal() {
                    break;
                }
                if let (Some(limit), Some(e)) = (run_s, physics.engaged_at_s)
                    && t - e >= limit
                {
                    break;
                }
            }
        }
    }
    sum.engaged_at_s = physics.engaged_at_s;
    let end = physics.snapshot();
    sum.t_s = end.t_s;
    sum.outcome = end.outcome.label().to_string();
    Ok(sum)
}

#[cfg(test)]
mod tests;

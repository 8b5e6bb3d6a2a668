//! The built-in simulator endpoint: the simulator behaves like a fixed-wing ArduPilot-style
//! autopilot (system 1, component 1) on a MAVLink 2 UDP link.
//!
//! - [`core`]: the pure numeric part ([`VehicleCore`]): physics, the scenario's controller,
//!   per-axis command overrides while fresh (< 0.5 s), the telemetry schedule, command replies.
//! - [`channels`]: the RC channel map and PWM → actuator mapping; [`intervals`]: the
//!   message-interval bookkeeping.
//! - this module: the link string, and the tokio loop (real time at `--speed`, or `--lockstep`
//!   as fast as possible), with SIGINT/SIGTERM shutdown and an optional `.tlog`.
//!
//! UDP is done here on a `tokio::net::UdpSocket`, framing and parsing with `mavlink` on
//! buffers, rather than with mavlink's `udpin` transport, which replies only to the last sender
//! and drops undecodable input without telling (`shared/reference/mavlink.md` §0.3–0.4):
//! here every peer that sent something in the last [`PEER_TIMEOUT_S`] gets the stream, and a
//! datagram with no valid frame, or a frame that does not decode, is counted and dropped.
//!
//! In lockstep with `udpin`, the episode starts when the first datagram arrives (nobody would
//! hear it otherwise); after the end the final state keeps streaming at wall-clock rates (its
//! time fields advancing) unless `exit_at_end`.

pub mod channels;
pub mod core;
pub mod intervals;

pub use channels::ChannelMap;
pub use core::VehicleCore;

use crate::link::tlog::unix_time_us_now;
use crate::link::{MavHeader, MavMessage, TlogError, TlogWriter, vehicle_header};
use mavlink::{MAVLinkMessageRaw, MavlinkVersion, Message};
use std::fs::File;
use std::io::BufWriter;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;
use tokio::net::UdpSocket;
use tokio::time::Instant;

/// A peer that has been silent this long stops receiving the stream (udpin), s.
pub const PEER_TIMEOUT_S: f64 = 10.0;

/// Errors of the vehicle endpoint.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum VehicleError {
    /// A link string that is not `udpin:HOST:PORT` or `udpout:HOST:PORT`.
    #[error("bad --link `{link}`: {reason} (expected udpin:HOST:PORT or udpout:HOST:PORT)")]
    BadLink {
        /// The string.
        link: String,
        /// What is wrong.
        reason: String,
    },
    /// A bad option.
    #[error("{0}")]
    BadOption(String),
    /// The socket could not be set up.
    #[error("link {link}: {source}")]
    Socket {
        /// The link.
        link: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The log could not be written.
    #[error(transparent)]
    Tlog(#[from] TlogError),
}

/// The link mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkMode {
    /// Bind the address; send to whoever sends to us.
    UdpIn,
    /// Send to the address from an ephemeral port.
    UdpOut,
}

/// A parsed `--link`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LinkSpec {
    /// Mode.
    pub mode: LinkMode,
    /// Address bound (udpin) or sent to (udpout).
    pub addr: SocketAddr,
}

impl std::str::FromStr for LinkSpec {
    type Err = VehicleError;

    fn from_str(link: &str) -> Result<Self, VehicleError> {
        let bad = |reason: &str| VehicleError::BadLink {
            link: link.to_string(),
            reason: reason.to_string(),
        };
        let (scheme, rest) = link.split_once(':').ok_or_else(|| bad("no scheme"))?;
        let mode = match scheme {
            "udpin" => LinkMode::UdpIn,
            "udpout" => LinkMode::UdpOut,
            "tcpin" | "tcpout" | "serial" | "udpbcast" | "file" => {
                return Err(bad(&format!(
                    "`{scheme}` is not supported by the vehicle yet"
                )));
            }
            _ => return Err(bad(&format!("unknown scheme `{scheme}`"))),
        };
        let rest = if rest == "localhost" || rest.starts_with("localhost:") {
            rest.replacen("localhost", "127.0.0.1", 1)
        } else {
            rest.to_string()
        };
        let addr: SocketAddr = rest
            .parse()
            .map_err(|_| bad(&format!("`{rest}` is not an IP:PORT")))?;
        if mode == LinkMode::UdpOut && (addr.port() == 0 || addr.ip().is_unspecified()) {
            return Err(bad("udpout needs a concrete address and a port"));
        }
        Ok(Self { mode, addr })
    }
}

/// How to run.
#[derive(Debug, Clone)]
pub struct VehicleOptions {
    /// The link.
    pub link: LinkSpec,
    /// As fast as possible instead of real time.
    pub lockstep: bool,
    /// Real-time factor (simulated seconds per wall second).
    pub speed: f64,
    /// Exit when the episode ends instead of streaming the final state.
    pub exit_at_end: bool,
    /// Record everything sent and received here.
    pub tlog: Option<PathBuf>,
}

/// Counters of a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkCounters {
    /// Datagrams received.
    pub datagrams: u64,
    /// Frames decoded.
    pub frames: u64,
    /// Datagrams holding no valid frame (garbage, bad CRC), dropped.
    pub bad_datagrams: u64,
    /// CRC-valid frames that did not decode (unknown enum value, …), dropped.
    pub undecodable: u64,
    /// Messages sent (to each peer counted once).
    pub sent: u64,
    /// Send errors (ignored).
    pub send_errors: u64,
}

/// What a finished run reports.
#[derive(Debug, Clone, Copy)]
pub struct RunSummary {
    /// Link counters.
    pub link: LinkCounters,
    /// Input counters.
    pub input: core::InputCounters,
    /// Simulation time reached, s.
    pub t_s: f64,
    /// Whether the episode ended.
    pub finished: bool,
}

/// Parse every frame of one datagram (v1 or v2).
pub fn parse_datagram(
    buf: &[u8],
    counters: &mut LinkCounters,
) -> Vec<(MavHeader, MavMessage, Vec<u8>)> {
    let mut reader = mavlink::MavlinkReader::new(buf);
    let mut out = Vec::new();
    let mut any = false;
    while let Ok(raw) = reader.read_any_raw_message::<MavMessage>() {
        any = true;
        let (bytes, version) = match &raw {
            MAVLinkMessageRaw::V1(m) => (m.raw_bytes().to_vec(), MavlinkVersion::V1),
            MAVLinkMessageRaw::V2(m) => (m.raw_bytes().to_vec(), MavlinkVersion::V2),
        };
        match MavMessage::parse(version, raw.message_id(), raw.payload()) {
            Ok(msg) => {
                counters.frames += 1;
                let h = MavHeader {
                    system_id: raw.system_id(),
                    component_id: raw.component_id(),
                    sequence: raw.sequence(),
                };
                out.push((h, msg, bytes));
            }
            Err(_) => counters.undecodable += 1,
        }
    }
    if !any {
        counters.bad_datagrams += 1;
    }
    out
}

struct Link {
    socket: UdpSocket,
    mode: LinkMode,
    fixed: Option<SocketAddr>,
    peers: Vec<(SocketAddr, Instant)>,
    seq: u8,
    tlog: Option<TlogWriter<BufWriter<File>>>,
    counters: LinkCounters,
}

impl Link {
    async fn open(spec: &LinkSpec, tlog: Option<&PathBuf>) -> Result<Self, VehicleError> {
        let err = |source| VehicleError::Socket {
            link: format!("{:?} {}", spec.mode, spec.addr),
            source,
        };
        let bind: SocketAddr = match spec.mode {
            LinkMode::UdpIn => spec.addr,
            LinkMode::UdpOut if spec.addr.ip().is_loopback() => "127.0.0.1:0".parse().unwrap(),
            LinkMode::UdpOut => "0.0.0.0:0".parse().unwrap(),
        };
        let socket = UdpSocket::bind(bind).await.map_err(err)?;
        let tlog = tlog.map(|p| TlogWriter::create(p)).transpose()?;
        Ok(Self {
            socket,
            mode: spec.mode,
            fixed: (spec.mode == LinkMode::UdpOut).then_some(spec.addr),
            peers: Vec::new(),
            seq: 0,
            tlog,
            counters: LinkCounters::default(),
        })
    }

    fn has_peer(&self) -> bool {
        self.fixed.is_some() || !self.peers.is_empty()
    }

    async fn send(&mut self, msgs: &[MavMessage]) -> Result<(), VehicleError> {
        if msgs.is_empty() {
            return Ok(());
        }
        let now = Instant::now();
        self.peers
            .retain(|(_, seen)| now.duration_since(*seen).as_secs_f64() < PEER_TIMEOUT_S);
        let targets: Vec<SocketAddr> = match self.fixed {
            Some(a) => vec![a],
            None => self.peers.iter().map(|p| p.0).collect(),
        };
        for m in msgs {
            let header = vehicle_header(self.seq);
            self.seq = self.seq.wrapping_add(1);
            let mut buf = Vec::with_capacity(300);
            if mavlink::write_v2_msg(&mut buf, header, m).is_err() {
                self.counters.send_errors += 1;
                continue;
            }
            if let Some(t) = &mut self.tlog {
                t.write_raw(unix_time_us_now(), &buf)?;
            }
            for to in &targets {
                match self.socket.send_to(&buf, to).await {
                    Ok(_) => self.counters.sent += 1,
                    Err(_) => self.counters.send_errors += 1,
                }
            }
        }
        Ok(())
    }

    fn note_peer(&mut self, from: SocketAddr) {
        if self.mode != LinkMode::UdpIn {
            return;
        }
        let now = Instant::now();
        if let Some(p) = self.peers.iter_mut().find(|p| p.0 == from) {
            p.1 = now;
        } else if self.peers.len() < 16 {
            self.peers.push((from, now));
        }
    }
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

/// A bound vehicle, before it runs (so a caller can learn the local address).
pub struct Vehicle {
    core: VehicleCore,
    link: Link,
    opts: VehicleOptions,
}

impl Vehicle {
    /// Bind the link and open the log.
    ///
    /// # Errors
    /// [`VehicleError`] for a bad speed, a socket or a log that cannot be opened.
    pub async fn bind(core: VehicleCore, opts: VehicleOptions) -> Result<Self, VehicleError> {
        if !(opts.speed.is_finite() && opts.speed > 0.0 && opts.speed <= 1000.0) {
            return Err(VehicleError::BadOption(format!(
                "--speed {} must be in (0, 1000]",
                opts.speed
            )));
        }
        let link = Link::open(&opts.link, opts.tlog.as_ref()).await?;
        Ok(Self { core, link, opts })
    }

    /// The local socket address.
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.link.socket.local_addr()
    }

    /// Run until the end (with `exit_at_end`), `stop` resolves, or SIGINT/SIGTERM.
    ///
    /// # Errors
    /// [`VehicleError::Tlog`] if the log cannot be written.
    pub async fn run_until(
        mut self,
        stop: impl std::future::Future<Output = ()>,
    ) -> Result<RunSummary, VehicleError> {
        let Self { core, link, opts } = &mut self;
        let mut buf = vec![0u8; 65_536];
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
        tokio::pin!(stop);
        let signal = shutdown_signal();
        tokio::pin!(signal);
        loop {
            if !started && (link.has_peer() || !opts.lockstep) {
                started = true;
                sim_wall0 = Instant::now();
                let m = core.initial_telemetry();
                link.send(&m).await?;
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
                r = link.socket.recv_from(&mut buf) => {
                    let Ok((n, from)) = r else { continue };
                    link.counters.datagrams += 1;
                    let frames = parse_datagram(&buf[..n], &mut link.counters);
                    if !frames.is_empty() {
                        link.note_peer(from);
                    }
                    for (h, msg, raw) in frames {
                        if let Some(t) = &mut link.tlog {
                            t.write_raw(unix_time_us_now(), &raw)?;
                        }
                        let replies = core.handle(&h, &msg, link_now(t0));
                        link.send(&replies).await?;
                    }
                }
                _ = tokio::task::yield_now(), if lock_ready => {
                    // One control period per turn, so received commands interleave.
                    for _ in 0..10 {
                        let m = core.step(link_now(t0));
                        link.send(&m).await?;
                        if core.finished() { break; }
                    }
                }
                _ = ticker.tick(), if started && !lock_ready => {
                    if let Some(e) = end_wall {
                        let t = end_t + e.elapsed().as_secs_f64() * speed;
                        let m = core.stream_final(t);
                        link.send(&m).await?;
                    } else {
                        let target = sim_wall0.elapsed().as_secs_f64() * speed;
                        let mut n = 0;
                        while core.t_s() + 0.5 * dt < target && !core.finished() && n < 2000 {
                            let m = core.step(link_now(t0));
                            link.send(&m).await?;
                            n += 1;
                        }
                    }
                }
            }
        }
        if let Some(t) = &mut link.tlog {
            t.flush()?;
        }
        Ok(RunSummary {
            link: link.counters,
            input: core.counters,
            t_s: core.t_s(),
            finished: core.finished(),
        })
    }
}

/// Build a current-thread runtime and run the vehicle until it ends or a signal arrives.
///
/// # Errors
/// [`VehicleError`].
pub fn run_blocking(core: VehicleCore, opts: VehicleOptions) -> Result<RunSummary, VehicleError> {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|source| VehicleError::Socket {
            link: "runtime".into(),
            source,
        })?;
    rt.block_on(async move {
        let v = Vehicle::bind(core, opts).await?;
        eprintln!(
            "vehicle: system 1 component 1 on udp {}",
            v.local_addr().map(|a| a.to_string()).unwrap_or_default()
        );
        v.run_until(std::future::pending()).await
    })
}

#[cfg(test)]
mod tests;

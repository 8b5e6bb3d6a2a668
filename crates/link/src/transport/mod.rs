//! MAVLink links over UDP, TCP and serial, each run by one tokio task that owns the socket or
//! port; the caller talks to it through channels ([`LinkHandle`]).
//!
//! ```text
//! let link = transport::open(&addr, LinkOptions::default()).await?;
//! link.outgoing.send((header, message)).await?;      // framed, sequenced, signed, sent to every peer
//! while let Some(m) = link.incoming.recv().await {}  // CRC-valid, decoded, signature-checked, m.peer
//! ```
//!
//! # Peers
//! A link has **peers**, each with a [`PeerId`] (unique within the link, never reused) and its
//! own counters ([`LinkHandle::peers`], [`PeerStats`]: frames in, rejected input, frames out,
//! frames dropped for it). Every accepted message says which peer sent it
//! ([`Incoming::peer`]). Output goes to every peer unless a [`Dest`] says otherwise
//! ([`LinkHandle::route`], used by the router in [`super::hub`]).
//!
//! # Behaviour per transport
//! - `udpin:HOST:PORT` binds the address and **sends to every peer heard in the last
//!   [`UDP_PEER_TIMEOUT`] (5 s, [`LinkOptions::peer_timeout`])**: a peer is an address that has sent an accepted frame (a
//!   sender of garbage, of unsigned frames when signing is required or of bad signatures is
//!   counted as a peer but never sent to). A peer silent for 5 s is dropped (a ground station
//!   sends its HEARTBEAT at 1 Hz). At most [`MAX_UDP_PEERS`] addresses are tracked; datagrams
//!   from further addresses are dropped and counted ([`LinkCounters::peers_refused`]). Changes
//!   of the set of peers are published in [`LinkHandle::state`] (`Connected { peer }` lists
//!   them) and counted in [`LinkCounters::peer_changes`]. While nobody is there, outgoing
//!   messages are dropped and counted in [`LinkCounters::no_peer`].
//! - `udpout:HOST:PORT` sends to the fixed peer from an ephemeral port (bound on loopback when
//!   the peer is loopback) and accepts datagrams **only from that peer** (others are counted in
//!   [`LinkCounters::foreign_datagrams`] and dropped).
//! - `tcpout:HOST:PORT` connects; when the connection fails or drops it reconnects with
//!   exponential [`Backoff`] (state `Reconnecting { attempt }`), counting
//!   [`LinkCounters::reconnects`]. Messages sent while disconnected are dropped
//!   ([`LinkCounters::no_peer`]); nothing is queued across a reconnect (stale commands must not
//!   arrive late).
//! - `tcpin:HOST:PORT` serves **up to [`MAX_TCP_CLIENTS`] clients at once**, each a peer with
//!   its own reader and writer task (a slow client's queue of [`TCP_CLIENT_QUEUE`] frames fills
//!   and drops its frames, counted in its [`PeerStats::dropped_out`], without stalling the
//!   others); further clients are accepted and closed at once
//!   ([`LinkCounters::rejected_clients`]); the listener stays open (unlike rust-mavlink's
//!   tcpin, which serves one client ever). Clients after the first count as
//!   [`LinkCounters::reconnects`].
//! - `serial:PATH:BAUD` opens the port 8N1 without flow control (tokio-serial); the first open
//!   happens in [`open`] (a bad path is an error there), later losses reopen with backoff.
//!
//! # Frames
//! Input is decoded by [`FrameDecoder`] (resynchronising; datagrams are units, stream reads
//! are not; one decoder per TCP client; see [`super::framing`]). A bad frame is counted (on
//! the link and on its peer) and dropped, never fatal. MAVLink 1 and 2 are both accepted;
//! output uses [`LinkOptions::protocol`]. Outgoing sequence numbers are assigned by the link
//! per sender `(system, component)` (the `sequence` of the header given is ignored). With
//! [`LinkOptions::signing`], outgoing v2 frames are signed and input is checked
//! ([`super::signing`]). Frames forwarded from another link ([`Routed::Frame`]) keep their
//! sender's sequence; on a signing link a v2 frame is signed again with this link's key and
//! link id ([`super::framing::resign_frame`]), otherwise it goes out as it arrived.
//!
//! # Queues and shutdown
//! Accepted input is offered to [`LinkHandle::incoming`] without waiting: when the consumer
//! is [`LinkOptions::incoming_capacity`] messages behind, new ones are dropped and counted
//! ([`LinkCounters::dropped_full_queue`]); the socket is never stalled. Output waits for room
//! in [`LinkHandle::outgoing`]. The task ends when the `incoming` receiver is dropped (dropping
//! the handle does that), flushing the `.tlog`; [`LinkHandle::close`] waits for it.
//!
//! # `.tlog`
//! With [`LinkOptions::tlog`] every accepted incoming frame and every frame sent is recorded
//! with its Unix time in µs; as MAVProxy does, the low 2 bits of the timestamp say where it
//! came from: 0 = received, 3 = sent by us (docs/mavlink.md#tlog-logging-and-replay).

use super::framing::{
    DecodeCounts, DecodedFrame, EncodeError, FrameDecoder, encode_frame, resign_frame,
};
use super::signing::{Signer, SigningSetup};
use super::tlog::{TlogError, TlogWriter, unix_time_us_now};
use crate::address::LinkAddress;
use crate::{MavHeader, MavMessage};
use mavlink::MavlinkVersion;
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream, UdpSocket};
use tokio::sync::{mpsc, watch};

pub use super::framing::parse_frames;

mod peers;
mod serial;
mod sockets;
pub use peers::*;
use serial::*;
use sockets::*;
#[cfg(test)]
mod tests;

/// The tlog link bits of frames we sent (MAVProxy's convention).
pub const TLOG_LINK_SENT: u64 = 3;
/// How often the `.tlog` is flushed while the link runs.
pub const TLOG_FLUSH_PERIOD: Duration = Duration::from_secs(1);
/// A `udpin` peer that has sent no accepted frame for this long is no longer sent to.
pub const UDP_PEER_TIMEOUT: Duration = Duration::from_secs(5);
/// Addresses a `udpin` link tracks at once (expired ones are forgotten first).
pub const MAX_UDP_PEERS: usize = 32;
/// Clients a `tcpin` link serves at once.
pub const MAX_TCP_CLIENTS: usize = 16;
/// Frames queued for one `tcpin` client before its frames are dropped.
pub const TCP_CLIENT_QUEUE: usize = 256;

/// Exponential reconnect delays: `initial`, `initial·factor`, … capped at `max`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Backoff {
    /// First delay.
    pub initial: Duration,
    /// Largest delay.
    pub max: Duration,
    /// Growth per attempt (≥ 1).
    pub factor: f64,
}

impl Default for Backoff {
    /// 0.2 s, doubling, at most 5 s.
    fn default() -> Self {
        Self {
            initial: Duration::from_millis(200),
            max: Duration::from_secs(5),
            factor: 2.0,
        }
    }
}

impl Backoff {
    /// The delay before attempt `attempt` (1-based).
    pub fn delay(&self, attempt: u32) -> Duration {
        let f = self
            .factor
            .max(1.0)
            .powi(attempt.saturating_sub(1).min(64) as i32);
        let s = (self.initial.as_secs_f64() * f).min(self.max.as_secs_f64());
        Duration::from_secs_f64(s.max(0.0))
    }
}

/// Where a link's `.tlog` records go when they are not written to a file by the link itself
/// ([`LinkOptions::tlog_sink`]). Called on the link's task for every record: it must not block
/// (queue the record and return).
pub trait TlogSink: Send + Sync + std::fmt::Debug {
    /// One record: the timestamp (µs since the Unix epoch, the link bits in its low 2 bits)
    /// and the raw frame.
    fn record(&self, timestamp_us: u64, frame: &[u8]);
    /// The link asks for a flush (about once a second, and when it ends).
    fn flush(&self) {}
}

/// Options of a link.
#[derive(Debug, Clone)]
pub struct LinkOptions {
    /// MAVLink 2 signing (outgoing signed, incoming checked), if any.
    pub signing: Option<SigningSetup>,
    /// Reconnect delays (TCP client, serial).
    pub reconnect: Backoff,
    /// Protocol of outgoing frames (input accepts both).
    pub protocol: MavlinkVersion,
    /// Record every frame in and out here.
    pub tlog: Option<PathBuf>,
    /// Or hand every record to this sink (a writer off the link's task, e.g. the daemon's
    /// rotating log); used instead of `tlog` when both are set.
    pub tlog_sink: Option<Arc<dyn TlogSink>>,
    /// Depth of the incoming queue (messages).
    pub incoming_capacity: usize,
    /// Depth of the outgoing queue (messages).
    pub outgoing_capacity: usize,
    /// udpin: how long a silent peer is still sent to ([`UDP_PEER_TIMEOUT`]).
    pub peer_timeout: Duration,
}

impl Default for LinkOptions {
    fn default() -> Self {
        Self {
            signing: None,
            reconnect: Backoff::default(),
            protocol: MavlinkVersion::V2,
            tlog: None,
            tlog_sink: None,
            incoming_capacity: 4096,
            outgoing_capacity: 1024,
            peer_timeout: UDP_PEER_TIMEOUT,
        }
    }
}

/// One accepted incoming message.
#[derive(Debug, Clone)]
pub struct Incoming {
    /// Sender and sequence.
    pub header: MavHeader,
    /// The message.
    pub message: MavMessage,
    /// Whether it was signed (verified when the link has signing).
    pub signed: bool,
    /// Protocol version of the frame.
    pub version: MavlinkVersion,
    /// When the link read it, µs since the Unix epoch (the `.tlog` timestamp).
    pub received_at_us: u64,
    /// When the link read it, on the monotonic clock (for ages and latencies).
    pub received_at: std::time::Instant,
    /// The frame as received (marker to CRC, signature included).
    pub raw: Vec<u8>,
    /// The link's index (0 for a link opened alone; its position in a [`super::hub::Hub`]).
    pub link: usize,
    /// The peer that sent it.
    pub peer: PeerId,
}

/// Where a link stands.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkState {
    /// Not connected yet (udpin: nobody has sent; tcpin: no client; tcpout: connecting).
    Connecting,
    /// Connected; `peer` is the address output goes to (udpin, tcpin: the peers, comma
    /// separated) or the path.
    Connected {
        /// Peer address(es) or device path.
        peer: String,
    },
    /// Lost, waiting to reconnect (attempt 1, 2, … since the loss).
    Reconnecting {
        /// Attempt number.
        attempt: u32,
    },
    /// The link task has ended.
    Closed,
}

/// Live counters of a link (relaxed atomics; read with [`LinkCounters::snapshot`]).
#[derive(Debug, Default)]
pub struct LinkCounters {
    /// Frames delivered (accepted).
    pub frames_in: AtomicU64,
    /// Frames sent.
    pub frames_out: AtomicU64,
    /// Bad regions starting with a CRC mismatch.
    pub bad_crc: AtomicU64,
    /// Bad regions of garbage, unsupported flags or truncated frames.
    pub bad_frame: AtomicU64,
    /// Frames of unknown message ids.
    pub unknown_message: AtomicU64,
    /// CRC-valid frames that did not decode (an enum value the dialect lacks).
    pub decode_errors: AtomicU64,
    /// Unsigned frames rejected (signing required).
    pub unsigned_rejected: AtomicU64,
    /// Frames with a wrong signature.
    pub bad_signature: AtomicU64,
    /// Replayed (or too old) signed frames.
    pub replayed: AtomicU64,
    /// Out-of-range values: never touched by the link; for the consumer's converter to count
    /// into, so one place reports all input rejections.
    pub out_of_range: AtomicU64,
    /// Successful reconnections (TCP client, serial) or new clients after the first (TCP
    /// server).
    pub reconnects: AtomicU64,
    /// Send failures (socket errors, messages that cannot be framed).
    pub send_errors: AtomicU64,
    /// Incoming messages dropped because the consumer was behind.
    pub dropped_full_queue: AtomicU64,
    /// Outgoing messages dropped because nobody was connected.
    pub no_peer: AtomicU64,
    /// Changes of the set of udpin peers (one joined or timed out).
    pub peer_changes: AtomicU64,
    /// udpin datagrams dropped because [`MAX_UDP_PEERS`] addresses are already tracked.
    pub peers_refused: AtomicU64,
    /// Frames forwarded from other links and sent here.
    pub forwarded_out: AtomicU64,
    /// udpout datagrams from another address than the peer (dropped).
    pub foreign_datagrams: AtomicU64,
    /// TCP clients refused because [`MAX_TCP_CLIENTS`] were already connected.
    pub rejected_clients: AtomicU64,
    /// Socket receive errors.
    pub recv_errors: AtomicU64,
    /// `.tlog` write errors (the log stops at the first).
    pub tlog_errors: AtomicU64,
}

/// A copy of [`LinkCounters`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
#[allow(missing_docs)]
pub struct LinkStats {
    pub frames_in: u64,
    pub frames_out: u64,
    pub bad_crc: u64,
    pub bad_frame: u64,
    pub unknown_message: u64,
    pub decode_errors: u64,
    pub unsigned_rejected: u64,
    pub bad_signature: u64,
    pub replayed: u64,
    pub out_of_range: u64,
    pub reconnects: u64,
    pub send_errors: u64,
    pub dropped_full_queue: u64,
    pub no_peer: u64,
    pub peer_changes: u64,
    pub peers_refused: u64,
    pub forwarded_out: u64,
    pub foreign_datagrams: u64,
    pub rejected_clients: u64,
    pub recv_errors: u64,
    pub tlog_errors: u64,
}

impl LinkStats {
    /// Input rejected by the link (bad frames, unknown ids, decode and signing failures).
    pub fn rejected(&self) -> u64 {
        self.bad_crc
            + self.bad_frame
            + self.unknown_message
            + self.decode_errors
            + self.unsigned_rejected
            + self.bad_signature
            + self.replayed
    }
}

fn inc(a: &AtomicU64) {
    a.fetch_add(1, Ordering::Relaxed);
}

impl LinkCounters {
    /// A consistent-enough copy (each counter read once, relaxed).
    pub fn snapshot(&self) -> LinkStats {
        let g = |a: &AtomicU64| a.load(Ordering::Relaxed);
        LinkStats {
            frames_in: g(&self.frames_in),
            frames_out: g(&self.frames_out),
            bad_crc: g(&self.bad_crc),
            bad_frame: g(&self.bad_frame),
            unknown_message: g(&self.unknown_message),
            decode_errors: g(&self.decode_errors),
            unsigned_rejected: g(&self.unsigned_rejected),
            bad_signature: g(&self.bad_signature),
            replayed: g(&self.replayed),
            out_of_range: g(&self.out_of_range),
            reconnects: g(&self.reconnects),
            send_errors: g(&self.send_errors),
            dropped_full_queue: g(&self.dropped_full_queue),
            no_peer: g(&self.no_peer),
            peer_changes: g(&self.peer_changes),
            peers_refused: g(&self.peers_refused),
            forwarded_out: g(&self.forwarded_out),
            foreign_datagrams: g(&self.foreign_datagrams),
            rejected_clients: g(&self.rejected_clients),
            recv_errors: g(&self.recv_errors),
            tlog_errors: g(&self.tlog_errors),
        }
    }

    fn add_decode(&self, c: &DecodeCounts) {
        let a = |x: &AtomicU64, v: u64| {
            if v > 0 {
                x.fetch_add(v, Ordering::Relaxed);
            }
        };
        a(&self.frames_in, c.frames);
        a(&self.bad_crc, c.bad_crc);
        a(&self.bad_frame, c.bad_frame);
        a(&self.unknown_message, c.unknown_message);
        a(&self.decode_errors, c.decode_errors);
        a(&self.unsigned_rejected, c.unsigned_rejected);
        a(&self.bad_signature, c.bad_signature);
        a(&self.replayed, c.replayed);
    }
}

/// Errors of [`open`].
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LinkError {
    /// The host does not resolve.
    #[error("link {link}: cannot resolve `{host}`: {reason}")]
    Resolve {
        /// The link.
        link: String,
        /// The host.
        host: String,
        /// Why.
        reason: String,
    },
    /// Binding or opening failed.
    #[error("link {link}: {cause}")]
    Io {
        /// The link.
        link: String,
        /// Why.
        cause: std::io::Error,
    },
    /// The serial port cannot be opened.
    #[error("link {link}: {reason}")]
    Serial {
        /// The link.
        link: String,
        /// Why.
        reason: String,
    },
    /// The `.tlog` cannot be created.
    #[error(transparent)]
    Tlog(#[from] TlogError),
    /// Not inside a tokio runtime.
    #[error("link {link}: must be opened inside a tokio runtime")]
    NoRuntime {
        /// The link.
        link: String,
    },
}

/// A running link.
#[derive(Debug)]
pub struct LinkHandle {
    /// Accepted input. Dropping it ends the link.
    pub incoming: mpsc::Receiver<Incoming>,
    /// Output to every peer: `(header, message)`; the header's sequence is replaced by the
    /// link's.
    pub outgoing: mpsc::Sender<(MavHeader, MavMessage)>,
    /// Output with a destination (messages of ours, forwarded frames).
    pub route: mpsc::Sender<Routed>,
    /// The peers and their counters.
    pub peer_table: Arc<Mutex<PeerTable>>,
    /// Live counters.
    pub counters: Arc<LinkCounters>,
    /// The link state.
    pub state: watch::Receiver<LinkState>,
    /// The local address (UDP; TCP server), when there is one.
    pub local_addr: Option<SocketAddr>,
    /// What the link is, e.g. `udpin:127.0.0.1:14550`.
    pub description: String,
    /// The link task (ends after `incoming` is dropped).
    pub task: tokio::task::JoinHandle<()>,
}

impl LinkHandle {
    /// A copy of the counters.
    pub fn stats(&self) -> LinkStats {
        self.counters.snapshot()
    }

    /// A copy of the peers' counters.
    pub fn peers(&self) -> Vec<PeerStats> {
        self.peer_table
            .lock()
            .map(|t| t.snapshot())
            .unwrap_or_default()
    }

    /// End the link and wait for its task (the `.tlog` flushed); returns the final counters.
    pub async fn close(self) -> LinkStats {
        let Self {
            incoming,
            outgoing,
            counters,
            task,
            ..
        } = self;
        drop(incoming);
        drop(outgoing);
        let _ = task.await;
        counters.snapshot()
    }

    /// Wait until the state satisfies `f` (or the link closes); returns the state then.
    pub async fn wait_state(&mut self, mut f: impl FnMut(&LinkState) -> bool) -> LinkState {
        loop {
            let s = self.state.borrow_and_update().clone();
            if f(&s) || s == LinkState::Closed {
                return s;
            }
            if self.state.changed().await.is_err() {
                return self.state.borrow().clone();
            }
        }
    }
}

/// The task's shared part.
struct Core {
    index: usize,
    peer_timeout: Duration,
    counters: Arc<LinkCounters>,
    peers: Arc<Mutex<PeerTable>>,
    signer: Option<Signer>,
    decoder: FrameDecoder,
    protocol: MavlinkVersion,
    seqs: HashMap<(u32, u8), u8>,
    tlog: Option<TlogWriter<BufWriter<File>>>,
    tlog_sink: Option<Arc<dyn TlogSink>>,
    incoming: mpsc::Sender<Incoming>,
    out_rx: mpsc::Receiver<(MavHeader, MavMessage)>,
    out_open: bool,
    route_rx: mpsc::Receiver<Routed>,
    route_open: bool,
    state: watch::Sender<LinkState>,
    gone: bool,
    scratch: Vec<DecodedFrame>,
}

/// A frame ready to go, and to whom.
type Ready = Option<(Vec<u8>, Dest)>;

impl Core {
    fn set_state(&self, s: LinkState) {
        self.state.send_if_modified(|old| {
            if *old == s {
                false
            } else {
                *old = s;
                true
            }
        });
    }

    fn table(&self) -> std::sync::MutexGuard<'_, PeerTable> {
        // The table holds plain counters: a panic elsewhere cannot leave it inconsistent.
        self.peers.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn log(&mut self, timestamp_us: u64, frame: &[u8]) {
        if let Some(s) = &self.tlog_sink {
            s.record(timestamp_us, frame);
        }
        if let Some(t) = &mut self.tlog
            && t.write_raw(timestamp_us, frame).is_err()
        {
            inc(&self.counters.tlog_errors);
            self.tlog = None;
        }
    }

    fn flush(&mut self) {
        if let Some(s) = &self.tlog_sink {
            s.flush();
        }
        if let Some(t) = &mut self.tlog
            && t.flush().is_err()
        {
            inc(&self.counters.tlog_errors);
            self.tlog = None;
        }
    }

    /// Decode a unit from `peer` with the link's decoder and deliver; returns the number of
    /// frames accepted.
    fn decode(&mut self, data: &[u8], end_of_unit: bool, peer: PeerId) -> usize {
        let mut d = std::mem::take(&mut self.decoder);
        let n = self.decode_with(&mut d, data, end_of_unit, peer);
        self.decoder = d;
        n
    }

    /// Decode a unit from `peer` with `decoder` and deliver; returns the frames accepted.
    fn decode_with(
        &mut self,
        decoder: &mut FrameDecoder,
        data: &[u8],
        end_of_unit: bool,
        peer: PeerId,
    ) -> usize {
        let mut counts = DecodeCounts::default();
        let mut out = std::mem::take(&mut self.scratch);
        decoder.decode(
            data,
            end_of_unit,
            self.signer.as_mut(),
            &mut counts,
            &mut out,
        );
        self.counters.add_decode(&counts);
        let n = out.len();
        {
            let mut t = self.table();
            if let Some(e) = t.entries.get_mut(&peer) {
                e.stats.frames_in += n as u64;
                e.stats.rejected += counts.rejected();
                e.last_any = std::time::Instant::now();
                if n > 0 {
                    e.last_heard = Some(e.last_any);
                }
            }
        }
        if n > 0 {
            let now_us = unix_time_us_now();
            let now = std::time::Instant::now();
            for f in out.drain(..) {
                self.log(now_us & !3, &f.raw);
                let m = Incoming {
                    header: f.header,
                    message: f.message,
                    signed: f.signed,
                    version: f.version,
                    received_at_us: now_us,
                    received_at: now,
                    raw: f.raw,
                    link: self.index,
                    peer,
                };
                match self.incoming.try_send(m) {
                    Ok(()) => {}
                    Err(mpsc::error::TrySendError::Full(_)) => {
                        inc(&self.counters.dropped_full_queue);
                    }
                    Err(mpsc::error::TrySendError::Closed(_)) => self.gone = true,
                }
            }
        }
        self.scratch = out;
        n
    }

    /// Frame an outgoing message (sequence, signing).
    fn encode(&mut self, mut h: MavHeader, m: &MavMessage) -> Option<Vec<u8>> {
        let seq = self.seqs.entry((h.system_id, h.component_id)).or_insert(0);
        h.sequence = *seq;
        *seq = seq.wrapping_add(1);
        match encode_frame(self.protocol, &h, m, self.signer.as_mut()) {
            Ok(f) => Some(f),
            Err(EncodeError::SystemId { .. } | EncodeError::NotV1 { .. }) => {
                inc(&self.counters.send_errors);
                None
            }
        }
    }

    /// A message from [`LinkHandle::outgoing`] (`None`: that sender is gone).
    fn own(&mut self, m: Option<(MavHeader, MavMessage)>) -> Ready {
        match m {
            Some((h, msg)) => self.encode(h, &msg).map(|f| (f, Dest::All)),
            None => {
                self.out_open = false;
                None
            }
        }
    }

    /// An item from [`LinkHandle::route`] (`None`: that sender is gone).
    fn routed(&mut self, r: Option<Routed>) -> Ready {
        match r {
            Some(Routed::Message {
                header,
                message,
                to,
            }) => self.encode(header, &message).map(|f| (f, to)),
            Some(Routed::Frame { frame, to }) => {
                inc(&self.counters.forwarded_out);
                let f = match self.signer.as_mut() {
                    Some(s) => resign_frame(&frame, s),
                    None => frame.to_vec(),
                };
                Some((f, to))
            }
            None => {
                self.route_open = false;
                None
            }
        }
    }

    fn sent(&mut self, frame: &[u8]) {
        inc(&self.counters.frames_out);
        if self.tlog.is_some() || self.tlog_sink.is_some() {
            self.log(unix_time_us_now() | TLOG_LINK_SENT, frame);
        }
    }

    fn peer_sent(&self, peer: PeerId, ok: bool) {
        if let Some(e) = self.table().entries.get_mut(&peer) {
            if ok {
                e.stats.frames_out += 1;
            } else {
                e.stats.dropped_out += 1;
            }
        }
    }

    fn finish(&mut self) {
        self.flush();
        {
            let mut t = self.table();
            for e in t.entries.values_mut() {
                e.stats.active = false;
            }
        }
        self.set_state(LinkState::Closed);
    }

    /// Run `fut` while dropping output (nobody to send to); `None` if the handle went away.
    async fn drain_until<F: std::future::Future>(&mut self, fut: F) -> Option<F::Output> {
        tokio::pin!(fut);
        let closed = self.incoming.clone();
        loop {
            tokio::select! {
                _ = closed.closed() => return None,
                v = &mut fut => return Some(v),
                m = self.out_rx.recv(), if self.out_open => match m {
                    Some(_) => inc(&self.counters.no_peer),
                    None => self.out_open = false,
                },
                r = self.route_rx.recv(), if self.route_open => match r {
                    Some(_) => inc(&self.counters.no_peer),
                    None => self.route_open = false,
                },
            }
        }
    }

    /// Sleep `d` while dropping output; `false` if the handle went away.
    async fn idle(&mut self, d: Duration) -> bool {
        self.drain_until(tokio::time::sleep(d)).await.is_some()
    }

    /// The one peer (0) of a point-to-point link is at `address` now.
    fn single_peer(&self, address: String, sock: Option<SocketAddr>) {
        let mut t = self.table();
        match t.entries.get_mut(&0) {
            Some(e) => {
                e.stats.address = address;
                e.stats.active = true;
                e.sock = sock;
            }
            None => {
                t.add(address, sock, true);
            }
        }
    }

    fn single_peer_down(&self) {
        if let Some(e) = self.table().entries.get_mut(&0) {
            e.stats.active = false;
        }
    }
}

async fn resolve(link: &str, host: &str, port: u16) -> Result<SocketAddr, LinkError> {
    let target = format!("{host}:{port}");
    let mut addrs = tokio::net::lookup_host(&target)
        .await
        .map_err(|e| LinkError::Resolve {
            link: link.to_string(),
            host: host.to_string(),
            reason: e.to_string(),
        })?;
    addrs.next().ok_or_else(|| LinkError::Resolve {
        link: link.to_string(),
        host: host.to_string(),
        reason: "no address".into(),
    })
}

/// Open a link and spawn its task (see the module docs). Binding (udpin, tcpin), resolving,
/// opening the serial port and creating the `.tlog` happen here, so their errors are
/// reported at once; a TCP client connects (and reconnects) in the task.
///
/// # Errors
/// [`LinkError`] naming the link.
pub async fn open(addr: &LinkAddress, opts: LinkOptions) -> Result<LinkHandle, LinkError> {
    let (in_tx, in_rx) = mpsc::channel(opts.incoming_capacity.max(1));
    let parts = open_into(addr, opts, 0, in_tx).await?;
    Ok(parts.with_incoming(in_rx))
}

/// A link whose input goes to a shared channel (the hub's).
#[derive(Debug)]
pub(crate) struct LinkParts {
    pub outgoing: mpsc::Sender<(MavHeader, MavMessage)>,
    pub route: mpsc::Sender<Routed>,
    pub counters: Arc<LinkCounters>,
    pub peer_table: Arc<Mutex<PeerTable>>,
    pub state: watch::Receiver<LinkState>,
    pub local_addr: Option<SocketAddr>,
    pub description: String,
    pub task: tokio::task::JoinHandle<()>,
}

impl LinkParts {
    fn with_incoming(self, incoming: mpsc::Receiver<Incoming>) -> LinkHandle {
        LinkHandle {
            incoming,
            outgoing: self.outgoing,
            route: self.route,
            peer_table: self.peer_table,
            counters: self.counters,
            state: self.state,
            local_addr: self.local_addr,
            description: self.description,
            task: self.task,
        }
    }
}

/// [`open`] with input to `in_tx`, each message tagged with link `index`; the task ends when
/// `in_tx`'s receiver is dropped.
pub(crate) async fn open_into(
    addr: &LinkAddress,
    opts: LinkOptions,
    index: usize,
    in_tx: mpsc::Sender<Incoming>,
) -> Result<LinkParts, LinkError> {
    let link = addr.to_string();
    if tokio::runtime::Handle::try_current().is_err() {
        return Err(LinkError::NoRuntime { link });
    }
    let io = |source| LinkError::Io {
        link: link.clone(),
        cause: source,
    };
    let tlog = match &opts.tlog_sink {
        Some(_) => None,
        None => opts.tlog.as_deref().map(TlogWriter::create).transpose()?,
    };
    let (out_tx, out_rx) = mpsc::channel(opts.outgoing_capacity.max(1));
    let (route_tx, route_rx) = mpsc::channel(opts.outgoing_capacity.max(1));
    let (state_tx, state_rx) = watch::channel(LinkState::Connecting);
    let counters = Arc::new(LinkCounters::default());
    let peers = Arc::new(Mutex::new(PeerTable::default()));
    let core = Core {
        index,
        peer_timeout: opts.peer_timeout,
        counters: counters.clone(),
        peers: peers.clone(),
        signer: opts.signing.clone().map(Signer::new),
        decoder: FrameDecoder::new(),
        protocol: opts.protocol,
        seqs: HashMap::new(),
        tlog,
        tlog_sink: opts.tlog_sink.clone(),
        incoming: in_tx,
        out_rx,
        out_open: true,
        route_rx,
        route_open: true,
        state: state_tx,
        gone: false,
        scratch: Vec::new(),
    };
    let backoff = opts.reconnect;
    let (local_addr, task) = match addr {
        LinkAddress::UdpIn { host, port } => {
            let a = resolve(&link, host, *port).await?;
            let sock = UdpSocket::bind(a).await.map_err(io)?;
            let local = sock.local_addr().ok();
            (local, tokio::spawn(run_udp(core, sock, UdpMode::In)))
        }
        LinkAddress::UdpOut { host, port } => {
            let peer = resolve(&link, host, *port).await?;
            let bind: SocketAddr = match peer {
                SocketAddr::V4(p) if p.ip().is_loopback() => "127.0.0.1:0",
                SocketAddr::V4(_) => "0.0.0.0:0",
                SocketAddr::V6(p) if p.ip().is_loopback() => "[::1]:0",
                SocketAddr::V6(_) => "[::]:0",
            }
            .parse()
            .expect("a valid literal");
            let sock = UdpSocket::bind(bind).await.map_err(io)?;
            let local = sock.local_addr().ok();
            (local, tokio::spawn(run_udp(core, sock, UdpMode::Out(peer))))
        }
        LinkAddress::TcpIn { host, port } => {
            let a = resolve(&link, host, *port).await?;
            let l = TcpListener::bind(a).await.map_err(io)?;
            let local = l.local_addr().ok();
            (local, tokio::spawn(run_tcp_server(core, l, backoff)))
        }
        LinkAddress::TcpOut { host, port } => {
            let target = format!("{host}:{port}");
            (None, tokio::spawn(run_tcp_client(core, target, backoff)))
        }
        LinkAddress::Serial { path, baud } => {
            let port = open_serial(path, *baud).map_err(|e| LinkError::Serial {
                link: link.clone(),
                reason: e.to_string(),
            })?;
            let task = tokio::spawn(run_serial(core, port, path.clone(), *baud, backoff));
            (None, task)
        }
    };
    Ok(LinkParts {
        outgoing: out_tx,
        route: route_tx,
        counters,
        peer_table: peers,
        state: state_rx,
        local_addr,
        description: link,
        task,
    })
}

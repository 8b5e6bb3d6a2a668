//! Destinations and the peer table: who is connected on a link, their statistics, expiry.

use super::*;

/// A peer of a link: unique within the link, never reused (`udpout`, `tcpout` and serial have
/// the one peer 0).
pub type PeerId = u32;

/// Which peers of a link a frame goes to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Dest {
    /// Every peer.
    All,
    /// Every peer but this one (the one a forwarded frame came from).
    Except(PeerId),
    /// These peers only.
    Peers(Vec<PeerId>),
}

impl Dest {
    /// Whether `p` is included.
    pub fn includes(&self, p: PeerId) -> bool {
        match self {
            Dest::All => true,
            Dest::Except(x) => *x != p,
            Dest::Peers(v) => v.contains(&p),
        }
    }
}

/// Output with a destination ([`LinkHandle::route`]).
// A message is sent as it is (no box): this queue carries one per telemetry message.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum Routed {
    /// A message of ours: framed, sequenced and signed by the link.
    Message {
        /// Sender (the sequence is replaced).
        header: MavHeader,
        /// The message.
        message: MavMessage,
        /// To whom.
        to: Dest,
    },
    /// A frame forwarded from another link, as received (re-signed on a signing link).
    Frame {
        /// Marker to CRC (and signature, if it was signed).
        frame: Arc<[u8]>,
        /// To whom.
        to: Dest,
    },
}

/// Counters of one peer (a copy; [`LinkHandle::peers`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PeerStats {
    /// The peer's id on its link.
    pub id: PeerId,
    /// Its address (or the device path).
    pub address: String,
    /// Whether output goes to it now.
    pub active: bool,
    /// Frames accepted from it.
    pub frames_in: u64,
    /// Input rejected from it (bad regions, unknown ids, decode and signing failures).
    pub rejected: u64,
    /// Frames sent to it.
    pub frames_out: u64,
    /// Frames for it dropped (its TCP queue full).
    pub dropped_out: u64,
    /// Seconds since it last sent an accepted frame (`None`: never).
    pub heard_s_ago: Option<f64>,
}

#[derive(Debug, Clone)]
pub(super) struct PeerEntry {
    pub(super) stats: PeerStats,
    pub(super) sock: Option<SocketAddr>,
    pub(super) last_heard: Option<std::time::Instant>,
    /// Last datagram of any kind (for forgetting garbage-only senders).
    pub(super) last_any: std::time::Instant,
}

/// The peers of a link (shared between its task and its handle).
#[derive(Debug, Default)]
pub struct PeerTable {
    pub(super) entries: BTreeMap<PeerId, PeerEntry>,
    pub(super) next: PeerId,
}

impl PeerTable {
    pub(super) fn add(
        &mut self,
        address: String,
        sock: Option<SocketAddr>,
        active: bool,
    ) -> PeerId {
        let id = self.next;
        self.next += 1;
        self.entries.insert(
            id,
            PeerEntry {
                stats: PeerStats {
                    id,
                    address,
                    active,
                    frames_in: 0,
                    rejected: 0,
                    frames_out: 0,
                    dropped_out: 0,
                    heard_s_ago: None,
                },
                sock,
                last_heard: None,
                last_any: std::time::Instant::now(),
            },
        );
        id
    }

    pub(super) fn by_sock(&self, a: SocketAddr) -> Option<PeerId> {
        self.entries
            .iter()
            .find(|(_, e)| e.sock == Some(a))
            .map(|(id, _)| *id)
    }

    /// A copy of every peer's counters.
    pub fn snapshot(&self) -> Vec<PeerStats> {
        let now = std::time::Instant::now();
        self.entries
            .values()
            .map(|e| PeerStats {
                heard_s_ago: e.last_heard.map(|t| now.duration_since(t).as_secs_f64()),
                ..e.stats.clone()
            })
            .collect()
    }

    pub(super) fn active_list(&self) -> String {
        let v: Vec<&str> = self
            .entries
            .values()
            .filter(|e| e.stats.active)
            .map(|e| e.stats.address.as_str())
            .collect();
        v.join(", ")
    }
}

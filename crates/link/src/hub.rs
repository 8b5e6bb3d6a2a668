//! Several links at once with MAVLink routing between them: what the vehicle endpoint and the
//! daemon run on (`--link` given several times, several `[[link]]` tables).
//!
//! ```text
//!  link 0 (serial, daemon) ─┐                    ┌─> incoming: messages for us (Hub::incoming)
//!  link 1 (udpin, GCSs) ────┼─> hub task: learn ─┤
//!  link 2 (tcpin, …) ───────┘   route (router)   └─> forwarded frames ─> the other links/peers
//!  Hub::outgoing (ours, routed by target) ─┘     Hub::outgoing_to (ours, to one link)
//! ```
//!
//! The hub task takes every accepted message of every link (each tagged with its link and
//! peer), learns its sender's route, and asks the [`RouteTable`] ([`super::router`]) whether it
//! is for us (then it goes to [`Hub::incoming`]) and where to forward it (then its raw frame
//! goes to those links and peers, never back to the peer it came from; see
//! [`super::transport::Routed::Frame`] for signing). A frame rejected by a link (bad CRC,
//! signature, garbage) never reaches the hub, so a peer sending garbage disturbs nobody else:
//! it is counted on its link and its peer entry only.
//!
//! Forwarding never waits: a link whose queue is full drops the forwarded frame and the hub
//! counts it ([`HubStats::forward_dropped`]); messages for us are dropped and counted when
//! the consumer is [`HubOptions::incoming_capacity`] behind. Messages of ours wait for room
//! in the links' queues (back-pressure, as with one link).
//!
//! [`Hub::state`] summarises the links: `Connected` while any link is (the peers of each,
//! `description: peers; …`), else `Reconnecting` while any is, else `Connecting`, `Closed`
//! once all are. The hub ends when [`Hub::incoming`] is dropped ([`Hub::close`] waits for
//! the links to flush their `.tlog`s).

use super::router::{Endpoint, Forward, RouteTable};
use super::transport::{
    self, Dest, Incoming, LinkCounters, LinkError, LinkOptions, LinkState, LinkStats, PeerId,
    PeerStats, PeerTable, Routed,
};
use crate::address::LinkAddress;
use crate::{MavHeader, MavMessage};
use mavlink::Message;
use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use tokio::sync::{mpsc, watch};

/// Options of a hub.
#[derive(Debug, Clone)]
pub struct HubOptions {
    /// Our system id.
    pub system: u8,
    /// Our component ids (messages addressed to them are ours).
    pub components: Vec<u8>,
    /// Depth of [`Hub::incoming`].
    pub incoming_capacity: usize,
}

impl HubOptions {
    /// A node that is `system`/`component`.
    pub fn new(system: u8, component: u8) -> Self {
        Self {
            system,
            components: vec![component],
            incoming_capacity: 4096,
        }
    }
}

/// Live counters of the hub.
#[derive(Debug, Default)]
pub struct HubCounters {
    /// Frames handed to another link (one per destination link).
    pub forwarded: AtomicU64,
    /// Forwarded frames dropped because the destination link's queue was full.
    pub forward_dropped: AtomicU64,
    /// Messages for us dropped because the consumer was behind.
    pub local_dropped: AtomicU64,
    /// Messages received from any link.
    pub received: AtomicU64,
}

/// A copy of [`HubCounters`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
#[allow(missing_docs)]
pub struct HubStats {
    pub forwarded: u64,
    pub forward_dropped: u64,
    pub local_dropped: u64,
    pub received: u64,
}

impl HubCounters {
    /// A copy.
    pub fn snapshot(&self) -> HubStats {
        let g = |a: &AtomicU64| a.load(Ordering::Relaxed);
        HubStats {
            forwarded: g(&self.forwarded),
            forward_dropped: g(&self.forward_dropped),
            local_dropped: g(&self.local_dropped),
            received: g(&self.received),
        }
    }
}

/// One link of a hub, as the caller sees it.
#[derive(Debug, Clone)]
pub struct HubLink {
    /// What it is, e.g. `udpin:127.0.0.1:14550`.
    pub description: String,
    /// Its local address (UDP, TCP server).
    pub local_addr: Option<SocketAddr>,
    /// Its counters.
    pub counters: Arc<LinkCounters>,
    /// Its peers.
    pub peer_table: Arc<Mutex<PeerTable>>,
    /// Its state.
    pub state: watch::Receiver<LinkState>,
}

impl HubLink {
    /// A copy of its counters.
    pub fn stats(&self) -> LinkStats {
        self.counters.snapshot()
    }

    /// A copy of its peers' counters.
    pub fn peers(&self) -> Vec<PeerStats> {
        self.peer_table
            .lock()
            .map(|t| t.snapshot())
            .unwrap_or_default()
    }
}

/// Running links with routing between them.
#[derive(Debug)]
pub struct Hub {
    /// Messages for us (each says its link and peer). Dropping it ends the hub.
    pub incoming: mpsc::Receiver<Incoming>,
    /// Messages of ours, routed by their target (broadcast: every link and peer).
    pub outgoing: mpsc::Sender<(MavHeader, MavMessage)>,
    /// Messages of ours for every peer of one link (by index), e.g. that link's telemetry
    /// stream or a reply on the link a request came from.
    pub outgoing_to: mpsc::Sender<(usize, MavHeader, MavMessage)>,
    /// The links, in the order given.
    pub links: Vec<HubLink>,
    /// The summary state (see the module docs).
    pub state: watch::Receiver<LinkState>,
    /// The hub's counters.
    pub counters: Arc<HubCounters>,
    task: tokio::task::JoinHandle<()>,
    link_tasks: Vec<tokio::task::JoinHandle<()>>,
}

/// What a finished hub reports.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct HubReport {
    /// Each link's description, counters and peers.
    pub links: Vec<LinkReport>,
    /// The hub's counters.
    pub hub: HubStats,
}

/// One link in a [`HubReport`].
#[derive(Debug, Clone, serde::Serialize)]
pub struct LinkReport {
    /// What it is.
    pub description: String,
    /// Its counters.
    pub stats: LinkStats,
    /// Its peers.
    pub peers: Vec<PeerStats>,
}

impl Hub {
    /// The counters of every link (summed: [`Hub::total_stats`]).
    pub fn link_stats(&self) -> Vec<LinkStats> {
        self.links.iter().map(HubLink::stats).collect()
    }

    /// The links' counters added up.
    pub fn total_stats(&self) -> LinkStats {
        sum(&self.link_stats())
    }

    /// A report of every link and peer now.
    pub fn report(&self) -> HubReport {
        HubReport {
            links: self
                .links
                .iter()
                .map(|l| LinkReport {
                    description: l.description.clone(),
                    stats: l.stats(),
                    peers: l.peers(),
                })
                .collect(),
            hub: self.counters.snapshot(),
        }
    }

    /// End the hub and its links, wait for them (the `.tlog`s flushed); the final report.
    pub async fn close(self) -> HubReport {
        let Self {
            incoming,
            outgoing,
            outgoing_to,
            links,
            counters,
            task,
            link_tasks,
            ..
        } = self;
        drop(incoming);
        drop(outgoing);
        drop(outgoing_to);
        let _ = task.await;
        for t in link_tasks {
            let _ = t.await;
        }
        HubReport {
            links: links
                .iter()
                .map(|l| LinkReport {
                    description: l.description.clone(),
                    stats: l.stats(),
                    peers: l.peers(),
                })
                .collect(),
            hub: counters.snapshot(),
        }
    }
}

/// Counters of several links added up.
pub fn sum(v: &[LinkStats]) -> LinkStats {
    let mut t = LinkStats::default();
    for s in v {
        t.frames_in += s.frames_in;
        t.frames_out += s.frames_out;
        t.bad_crc += s.bad_crc;
        t.bad_frame += s.bad_frame;
        t.unknown_message += s.unknown_message;
        t.decode_errors += s.decode_errors;
        t.unsigned_rejected += s.unsigned_rejected;
        t.bad_signature += s.bad_signature;
        t.replayed += s.replayed;
        t.out_of_range += s.out_of_range;
        t.reconnects += s.reconnects;
        t.send_errors += s.send_errors;
        t.dropped_full_queue += s.dropped_full_queue;
        t.no_peer += s.no_peer;
        t.peer_changes += s.peer_changes;
        t.peers_refused += s.peers_refused;
        t.forwarded_out += s.forwarded_out;
        t.foreign_datagrams += s.foreign_datagrams;
        t.rejected_clients += s.rejected_clients;
        t.recv_errors += s.recv_errors;
        t.tlog_errors += s.tlog_errors;
    }
    t
}

fn summary(states: &[(String, LinkState)]) -> LinkState {
    let connected: Vec<String> = states
        .iter()
        .filter_map(|(d, s)| match s {
            LinkState::Connected { peer } => Some(if states.len() == 1 {
                peer.clone()
            } else {
                format!("{d}: {peer}")
            }),
            _ => None,
        })
        .collect();
    if !connected.is_empty() {
        return LinkState::Connected {
            peer: connected.join("; "),
        };
    }
    if let Some(a) = states
        .iter()
        .filter_map(|(_, s)| match s {
            LinkState::Reconnecting { attempt } => Some(*attempt),
            _ => None,
        })
        .max()
    {
        return LinkState::Reconnecting { attempt: a };
    }
    if states.iter().all(|(_, s)| *s == LinkState::Closed) {
        LinkState::Closed
    } else {
        LinkState::Connecting
    }
}

/// Open every link (each with its options) and start the hub. A link that cannot be opened is
/// an error naming it (the ones opened before it are closed).
///
/// # Errors
/// [`LinkError`] of the first link that fails.
pub async fn open(
    links: &[(LinkAddress, LinkOptions)],
    opts: HubOptions,
) -> Result<Hub, LinkError> {
    let cap: usize = links
        .iter()
        .map(|(_, o)| o.incoming_capacity.max(1))
        .sum::<usize>()
        .max(1);
    let (in_tx, in_rx) = mpsc::channel::<Incoming>(cap);
    let mut parts = Vec::with_capacity(links.len());
    for (i, (a, o)) in links.iter().enumerate() {
        parts.push(transport::open_into(a, o.clone(), i, in_tx.clone()).await?);
    }
    drop(in_tx);
    let (local_tx, local_rx) = mpsc::channel(opts.incoming_capacity.max(1));
    let (own_tx, own_rx) = mpsc::channel(1024);
    let (own_to_tx, own_to_rx) = mpsc::channel(1024);
    let (state_ev_tx, state_ev_rx) = mpsc::channel::<(usize, LinkState)>(64);
    let initial: Vec<(String, LinkState)> = parts
        .iter()
        .map(|p| (p.description.clone(), p.state.borrow().clone()))
        .collect();
    let (sum_tx, sum_rx) = watch::channel(summary(&initial));
    let mut hub_links = Vec::new();
    let mut routes = Vec::new();
    let mut link_tasks = Vec::new();
    for (i, p) in parts.into_iter().enumerate() {
        let mut st = p.state.clone();
        let ev = state_ev_tx.clone();
        tokio::spawn(async move {
            while st.changed().await.is_ok() {
                let s = st.borrow_and_update().clone();
                if ev.send((i, s)).await.is_err() {
                    return;
                }
            }
            let _ = ev.send((i, LinkState::Closed)).await;
        });
        hub_links.push(HubLink {
            description: p.description.clone(),
            local_addr: p.local_addr,
            counters: p.counters.clone(),
            peer_table: p.peer_table.clone(),
            state: p.state.clone(),
        });
        routes.push(p.route);
        // The links' own (unrouted) senders are not used: dropping them is harmless.
        drop(p.outgoing);
        link_tasks.push(p.task);
    }
    drop(state_ev_tx);
    let counters = Arc::new(HubCounters::default());
    let table = RouteTable::new(opts.system, &opts.components);
    let task = tokio::spawn(run(HubTask {
        table,
        routes,
        counters: counters.clone(),
        t0: std::time::Instant::now(),
        states: initial,
        summary: sum_tx,
        local: local_tx,
        links_in: in_rx,
        own: own_rx,
        own_to: own_to_rx,
        state_ev: state_ev_rx,
    }));
    Ok(Hub {
        incoming: local_rx,
        outgoing: own_tx,
        outgoing_to: own_to_tx,
        links: hub_links,
        state: sum_rx,
        counters,
        task,
        link_tasks,
    })
}

struct HubTask {
    table: RouteTable,
    routes: Vec<mpsc::Sender<Routed>>,
    counters: Arc<HubCounters>,
    t0: std::time::Instant,
    states: Vec<(String, LinkState)>,
    summary: watch::Sender<LinkState>,
    local: mpsc::Sender<Incoming>,
    links_in: mpsc::Receiver<Incoming>,
    own: mpsc::Receiver<(MavHeader, MavMessage)>,
    own_to: mpsc::Receiver<(usize, MavHeader, MavMessage)>,
    state_ev: mpsc::Receiver<(usize, LinkState)>,
}

/// Per link, the peers of `endpoints` on it.
fn by_link(endpoints: &[Endpoint]) -> BTreeMap<usize, Vec<PeerId>> {
    let mut m: BTreeMap<usize, Vec<PeerId>> = BTreeMap::new();
    for (l, p) in endpoints {
        m.entry(*l).or_default().push(*p);
    }
    m
}

/// The target of a message as its payload has it.
pub fn target_of(m: &MavMessage) -> (Option<u8>, Option<u8>) {
    (m.target_system_id(), m.target_component_id())
}

impl HubTask {
    fn forward(&self, m: &Incoming, f: &Forward) {
        let send = |link: usize, to: Dest, frame: &Arc<[u8]>| {
            let Some(tx) = self.routes.get(link) else {
                return;
            };
            match tx.try_send(Routed::Frame {
                frame: frame.clone(),
                to,
            }) {
                Ok(()) => {
                    self.counters.forwarded.fetch_add(1, Ordering::Relaxed);
                }
                Err(mpsc::error::TrySendError::Full(_)) => {
                    self.counters
                        .forward_dropped
                        .fetch_add(1, Ordering::Relaxed);
                }
                Err(mpsc::error::TrySendError::Closed(_)) => {}
            }
        };
        match f {
            Forward::None => {}
            Forward::AllExcept(except) => {
                let frame: Arc<[u8]> = Arc::from(m.raw.as_slice());
                for l in 0..self.routes.len() {
                    let to = match except {
                        Some((el, ep)) if *el == l => Dest::Except(*ep),
                        _ => Dest::All,
                    };
                    send(l, to, &frame);
                }
            }
            Forward::To(eps) => {
                let frame: Arc<[u8]> = Arc::from(m.raw.as_slice());
                for (l, peers) in by_link(eps) {
                    send(l, Dest::Peers(peers), &frame);
                }
            }
        }
    }

    async fn own(&self, h: MavHeader, m: MavMessage) {
        match self.table.outbound(target_of(&m)) {
            Forward::None => {}
            Forward::AllExcept(_) => {
                for tx in &self.routes {
                    let _ = tx
                        .send(Routed::Message {
                            header: h,
                            message: m.clone(),
                            to: Dest::All,
                        })
                        .await;
                }
            }
            Forward::To(eps) => {
                for (l, peers) in by_link(&eps) {
                    if let Some(tx) = self.routes.get(l) {
                        let _ = tx
                            .send(Routed::Message {
                                header: h,
                                message: m.clone(),
                                to: Dest::Peers(peers),
                            })
                            .await;
                    }
                }
            }
        }
    }
}

async fn run(mut t: HubTask) {
    let closed = t.local.clone();
    let mut own_open = true;
    let mut own_to_open = true;
    let mut states_open = true;
    loop {
        tokio::select! {
            _ = closed.closed() => break,
            m = t.links_in.recv() => {
                let Some(m) = m else { break };
                t.counters.received.fetch_add(1, Ordering::Relaxed);
                let from: Endpoint = (m.link, m.peer);
                let now_s = t.t0.elapsed().as_secs_f64();
                if let (Ok(sys), comp) = (u8::try_from(m.header.system_id), m.header.component_id) {
                    t.table.learn(sys, comp, from, now_s);
                }
                let d = t.table.inbound(from, target_of(&m.message));
                t.forward(&m, &d.forward);
                if d.local {
                    match t.local.try_send(m) {
                        Ok(()) => {}
                        Err(mpsc::error::TrySendError::Full(_)) => {
                            t.counters.local_dropped.fetch_add(1, Ordering::Relaxed);
                        }
                        Err(mpsc::error::TrySendError::Closed(_)) => break,
                    }
                }
            }
            o = t.own.recv(), if own_open => match o {
                Some((h, m)) => t.own(h, m).await,
                None => own_open = false,
            },
            o = t.own_to.recv(), if own_to_open => match o {
                Some((l, h, m)) => {
                    if let Some(tx) = t.routes.get(l) {
                        let _ = tx.send(Routed::Message { header: h, message: m, to: Dest::All }).await;
                    }
                }
                None => own_to_open = false,
            },
            e = t.state_ev.recv(), if states_open => match e {
                Some((i, s)) => {
                    if let Some(x) = t.states.get_mut(i) {
                        x.1 = s;
                    }
                    let s = summary(&t.states);
                    t.summary.send_if_modified(|old| {
                        if *old == s { false } else { *old = s; true }
                    });
                }
                None => {
                    // Every link's watcher has ended: the links are closed.
                    let _ = t.summary.send(LinkState::Closed);
                    states_open = false;
                }
            },
        }
    }
    // Dropping `links_in` and the route senders ends the links.
}

//! A loopback UDP proxy between the daemon and the vehicle that injects faults: it drops,
//! delays, duplicates, reorders, corrupts and replays datagrams, or cuts the link (both ways,
//! or only the telemetry to the daemon), as its [`FaultState`] says at each moment. Every
//! datagram passes through one tokio task, so on the paused clock of the soak a delay is
//! virtual time and the proxy never races the lockstep.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::collections::VecDeque;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::net::UdpSocket;
use tokio::time::Instant;

/// A fault (applied to every datagram while it is active).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum Fault {
    /// Each datagram lost with probability `p`.
    Drop {
        /// Probability.
        p: f64,
    },
    /// Each datagram held for `delay_s`.
    Delay {
        /// Delay, s.
        delay_s: f64,
    },
    /// Each datagram sent twice with probability `p`.
    Duplicate {
        /// Probability.
        p: f64,
    },
    /// Each datagram held back and sent after the next one with probability `p`.
    Reorder {
        /// Probability.
        p: f64,
    },
    /// One byte of each datagram flipped with probability `p`.
    Corrupt {
        /// Probability.
        p: f64,
    },
    /// With probability `p` a datagram from about `age_s` ago is sent again as well.
    Replay {
        /// Probability.
        p: f64,
        /// Age of the replayed datagram, s.
        age_s: f64,
    },
    /// Nothing passes, either way.
    Cut,
    /// Nothing passes from the vehicle to the daemon (the daemon's commands still reach the
    /// vehicle): the telemetry goes silent.
    Silence,
}

impl Fault {
    /// A short name.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Drop { .. } => "drop",
            Self::Delay { .. } => "delay",
            Self::Duplicate { .. } => "duplicate",
            Self::Reorder { .. } => "reorder",
            Self::Corrupt { .. } => "corrupt",
            Self::Replay { .. } => "replay",
            Self::Cut => "cut",
            Self::Silence => "silence",
        }
    }
}

/// What the proxy did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct ProxyCounters {
    /// Datagrams from the vehicle.
    pub from_vehicle: u64,
    /// Datagrams from the daemon.
    pub from_daemon: u64,
    /// Dropped (loss, cut, silence).
    pub dropped: u64,
    /// Delayed.
    pub delayed: u64,
    /// Sent twice.
    pub duplicated: u64,
    /// Held back behind the next one.
    pub reordered: u64,
    /// Corrupted.
    pub corrupted: u64,
    /// Old ones sent again.
    pub replayed: u64,
}

/// The fault in force, set by the harness.
#[derive(Debug, Default)]
pub struct FaultState {
    /// The active fault, if any.
    pub fault: Option<Fault>,
    /// Counters.
    pub counters: ProxyCounters,
}

/// A running proxy.
#[derive(Debug)]
pub struct Proxy {
    /// Where the daemon sends (its `udpout:` address).
    pub daemon_side: SocketAddr,
    /// The fault state.
    pub state: Arc<Mutex<FaultState>>,
    /// The task.
    pub task: tokio::task::JoinHandle<()>,
}

/// Lock the state (plain counters: a panic elsewhere cannot leave it inconsistent).
pub fn lock(s: &Mutex<FaultState>) -> std::sync::MutexGuard<'_, FaultState> {
    s.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Dir {
    ToVehicle,
    ToDaemon,
}

struct Pending {
    due: Instant,
    dir: Dir,
    data: Vec<u8>,
}

/// Start a proxy to the vehicle at `vehicle` (seeded by `seed`).
///
/// # Errors
/// Binding the loopback sockets.
pub async fn spawn(vehicle: SocketAddr, seed: u64) -> std::io::Result<Proxy> {
    let a = UdpSocket::bind("127.0.0.1:0").await?;
    let b = UdpSocket::bind("127.0.0.1:0").await?;
    let daemon_side = a.local_addr()?;
    let state = Arc::new(Mutex::new(FaultState::default()));
    let st = state.clone();
    let task = tokio::spawn(async move {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut daemon: Option<SocketAddr> = None;
        let mut ba = vec![0u8; 65_536];
        let mut bb = vec![0u8; 65_536];
        let mut queue: VecDeque<Pending> = VecDeque::new();
        let mut held: Option<(Dir, Vec<u8>)> = None;
        let mut history: VecDeque<(Instant, Dir, Vec<u8>)> = VecDeque::new();
        loop {
            let next_due = queue.front().map(|p| p.due);
            let (dir, data) = tokio::select! {
                r = a.recv_from(&mut ba) => {
                    let Ok((n, from)) = r else { return };
                    daemon = Some(from);
                    lock(&st).counters.from_daemon += 1;
                    (Dir::ToVehicle, ba[..n].to_vec())
                }
                r = b.recv_from(&mut bb) => {
                    let Ok((n, _)) = r else { return };
                    lock(&st).counters.from_vehicle += 1;
                    (Dir::ToDaemon, bb[..n].to_vec())
                }
                () = async {
                    match next_due {
                        Some(d) => tokio::time::sleep_until(d).await,
                        None => std::future::pending().await,
                    }
                } => {
                    let p = queue.pop_front().expect("due");
                    send(&a, &b, daemon, vehicle, p.dir, &p.data).await;
                    continue;
                }
            };
            let now = Instant::now();
            history.push_back((now, dir, data.clone()));
            while history
                .front()
                .is_some_and(|h| now.duration_since(h.0) > Duration::from_secs(10))
            {
                history.pop_front();
            }
            let fault = lock(&st).fault;
            let mut out: Vec<(Dir, Vec<u8>)> = vec![(dir, data)];
            let mut delay = None;
            match fault {
                None => {}
                Some(Fault::Drop { p }) if rng.random_bool(p.clamp(0.0, 1.0)) => out.clear(),
                Some(Fault::Cut) => out.clear(),
                Some(Fault::Silence) if dir == Dir::ToDaemon => out.clear(),
                Some(Fault::Delay { delay_s }) => {
                    delay = Some(Duration::from_secs_f64(delay_s.max(0.0)));
                }
                Some(Fault::Duplicate { p }) if rng.random_bool(p.clamp(0.0, 1.0)) => {
                    let d = out[0].clone();
                    out.push(d);
                    lock(&st).counters.duplicated += 1;
                }
                Some(Fault::Reorder { p }) => {
                    if let Some(h) = held.take() {
                        out.push(h);
                    } else if rng.random_bool(p.clamp(0.0, 1.0)) {
                        held = out.pop();
                        lock(&st).counters.reordered += 1;
                    }
                }
                Some(Fault::Corrupt { p }) if rng.random_bool(p.clamp(0.0, 1.0)) => {
                    let d = &mut out[0].1;
                    if !d.is_empty() {
                        let k = rng.random_range(0..d.len());
                        d[k] ^= 1 << rng.random_range(0..8);
                        lock(&st).counters.corrupted += 1;
                    }
                }
                Some(Fault::Replay { p, age_s }) if rng.random_bool(p.clamp(0.0, 1.0)) => {
                    let age = Duration::from_secs_f64(age_s.max(0.0));
                    if let Some(h) = history
                        .iter()
                        .find(|h| h.1 == dir && now.duration_since(h.0) <= age)
                    {
                        out.push((h.1, h.2.clone()));
                        lock(&st).counters.replayed += 1;
                    }
                }
                // A fault whose draw (or direction) left this datagram alone.
                Some(_) => {}
            }
            if !matches!(fault, Some(Fault::Reorder { .. }))
                && let Some(h) = held.take()
            {
                out.insert(0, h);
            }
            if out.is_empty() {
                lock(&st).counters.dropped += 1;
                continue;
            }
            for (d, data) in out {
                match delay {
                    Some(dt) => {
                        lock(&st).counters.delayed += 1;
                        queue.push_back(Pending {
                            due: now + dt,
                            dir: d,
                            data,
                        });
                    }
                    None if queue.is_empty() => {
                        send(&a, &b, daemon, vehicle, d, &data).await;
                    }
                    // Behind what is still delayed: keep the order.
                    None => queue.push_back(Pending {
                        due: now,
                        dir: d,
                        data,
                    }),
                }
            }
        }
    });
    Ok(Proxy {
        daemon_side,
        state,
        task,
    })
}

async fn send(
    a: &UdpSocket,
    b: &UdpSocket,
    daemon: Option<SocketAddr>,
    vehicle: SocketAddr,
    dir: Dir,
    data: &[u8],
) {
    // A loopback send that fails is the same as a lost datagram.
    match dir {
        Dir::ToVehicle => {
            let _ = b.send_to(data, vehicle).await;
        }
        Dir::ToDaemon => {
            if let Some(d) = daemon {
                let _ = a.send_to(data, d).await;
            }
        }
    }
}

//! The autopilot's frames checked for order before they reach the telemetry (pure, no I/O):
//! a link that duplicates, reorders or replays frames must not make the daemon act on old data,
//! see a reboot that did not happen, or warn twice.
//!
//! - **Time-stamped messages** (ATTITUDE, GLOBAL_POSITION_INT, RC_CHANNELS, SYSTEM_TIME: their
//!   `time_boot_ms`): a sample not newer than the newest of its kind is dropped (`duplicates`
//!   when equal, `late` when older): a reordered or replayed sample never replaces a newer
//!   one.
//! - **A reboot** moves every clock back. A sample more than [`REBOOT_BACK_S`] behind the
//!   newest is held as a reboot candidate and dropped, until [`REBOOT_CONFIRM`] such samples in
//!   a row (each at a later time than the one before — messages of the same instant count
//!   once — and no current sample between them) confirm it: the newest times are reset and the
//!   confirming sample goes through (so the stream monitor sees the clock go back and the RC
//!   conventions are read again). One replayed old frame among current ones is only ever a
//!   candidate, and dropped (`late`).
//! - **Other messages** (VFR_HUD, WIND, AOA_SSA, HEARTBEAT, …) by the MAVLink sequence number of
//!   the sender: the same number with the same content as the last frame is a duplicate
//!   (dropped); a number up to [`LATE_WINDOW`] behind the newest is late (reordered or
//!   replayed; dropped); a gap counts the frames lost.

use shearguard_link::{MavHeader, MavMessage};
use std::collections::HashMap;

/// A sample this far behind the newest (s) is a reboot candidate.
pub const REBOOT_BACK_S: f64 = 1.0;
/// Candidates in a row that confirm a reboot.
pub const REBOOT_CONFIRM: u32 = 3;
/// A sequence number up to this far behind the newest is late.
pub const LATE_WINDOW: u8 = 64;

/// What to do with a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Take it.
    Accept,
    /// The same frame again: drop.
    Duplicate,
    /// Older than what is known (reordered, replayed): drop.
    Late,
    /// Perhaps a reboot (held back until confirmed): drop.
    RebootCandidate,
    /// A reboot confirmed: take it.
    Reboot,
}

/// Counters of the input order.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct OrderCounters {
    /// Frames taken.
    pub accepted: u64,
    /// Duplicates dropped.
    pub duplicates: u64,
    /// Late (reordered, replayed) frames dropped.
    pub late: u64,
    /// Frames lost on the way (gaps in the sequence numbers).
    pub lost: u64,
    /// Reboot candidates held back.
    pub reboot_candidates: u64,
    /// Reboots confirmed.
    pub reboots: u64,
}

/// The order check (see the module docs).
#[derive(Debug, Clone, Default)]
pub struct OrderGuard {
    newest_boot_s: HashMap<u32, f64>,
    newest_any_s: Option<f64>,
    /// The reboot candidate: its latest time, s; the later instants seen; the frames held.
    candidate: Option<(f64, u32, u32)>,
    last_seq: Option<u8>,
    last_msg: Option<MavMessage>,
    /// Counters.
    pub counters: OrderCounters,
}

/// The `time_boot_ms` of the messages that carry one, s, and the message id.
pub fn boot_time_s(m: &MavMessage) -> Option<(u32, f64)> {
    let ms = match m {
        MavMessage::ATTITUDE(d) => (30, d.time_boot_ms),
        MavMessage::GLOBAL_POSITION_INT(d) => (33, d.time_boot_ms),
        MavMessage::RC_CHANNELS(d) => (65, d.time_boot_ms),
        MavMessage::SYSTEM_TIME(d) => (2, d.time_boot_ms),
        _ => return None,
    };
    Some((ms.0, f64::from(ms.1) / 1e3))
}

impl OrderGuard {
    /// A new guard.
    pub fn new() -> Self {
        Self::default()
    }

    /// Check one frame of the autopilot's.
    pub fn check(&mut self, header: &MavHeader, msg: &MavMessage) -> Verdict {
        let v = self.classify(header, msg);
        let c = &mut self.counters;
        match v {
            Verdict::Accept => c.accepted += 1,
            Verdict::Duplicate => c.duplicates += 1,
            Verdict::Late => c.late += 1,
            Verdict::RebootCandidate => c.reboot_candidates += 1,
            Verdict::Reboot => {
                c.reboots += 1;
                c.accepted += 1;
            }
        }
        v
    }

    fn classify(&mut self, header: &MavHeader, msg: &MavMessage) -> Verdict {
        let seq = header.sequence;
        let behind = self.last_seq.map(|l| l.wrapping_sub(seq));
        if let Some((id, t)) = boot_time_s(msg) {
            let newest_any = self.newest_any_s.unwrap_or(f64::NEG_INFINITY);
            if t < newest_any - REBOOT_BACK_S {
                // Only a later sample adds evidence: the messages of one instant (ATTITUDE,
                // GLOBAL_POSITION_INT, SYSTEM_TIME … of one old datagram replayed whole) are one
                // sample of the old clock, not three.
                let (confirmed, frames) = match self.candidate {
                    Some((last, n, f)) if t > last => (n + 1, f + 1),
                    Some((last, n, f)) if t == last => (n, f + 1),
                    _ => (1, 1),
                };
                if confirmed >= REBOOT_CONFIRM {
                    self.candidate = None;
                    self.newest_boot_s.clear();
                    self.newest_boot_s.insert(id, t);
                    self.newest_any_s = Some(t);
                    self.take_seq(seq, msg);
                    return Verdict::Reboot;
                }
                self.candidate = Some((t, confirmed, frames));
                return Verdict::RebootCandidate;
            }
            if let Some((_, _, n)) = self.candidate.take() {
                // A current sample after old ones: those were replays, not a reboot.
                self.counters.late += u64::from(n);
                self.counters.reboot_candidates -= u64::from(n);
            }
            match self.newest_boot_s.get(&id) {
                // The same sample again (a duplicated frame, or a resend): nothing new.
                Some(&n) if t == n => return Verdict::Duplicate,
                Some(&n) if t < n => return Verdict::Late,
                _ => {}
            }
            self.newest_boot_s.insert(id, t);
            self.newest_any_s = Some(newest_any.max(t));
            self.take_seq(seq, msg);
            return Verdict::Accept;
        }
        match behind {
            Some(0) if self.last_msg.as_ref() == Some(msg) => return Verdict::Duplicate,
            Some(b) if (1..=LATE_WINDOW).contains(&b) => return Verdict::Late,
            _ => {}
        }
        self.take_seq(seq, msg);
        Verdict::Accept
    }

    fn take_seq(&mut self, seq: u8, msg: &MavMessage) {
        if let Some(l) = self.last_seq {
            let gap = seq.wrapping_sub(l).wrapping_sub(1);
            // A jump of more than half the range is a restart of the numbering, not a loss.
            if gap < 128 {
                self.counters.lost += u64::from(gap);
            }
        }
        self.last_seq = Some(seq);
        self.last_msg = Some(msg.clone());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shearguard_link::dialect::{ATTITUDE_DATA, GLOBAL_POSITION_INT_DATA, SYSTEM_TIME_DATA};

    fn h(seq: u8) -> MavHeader {
        MavHeader {
            system_id: 1,
            component_id: 1,
            sequence: seq,
        }
    }

    /// The time-stamped messages of one instant, as one datagram carries them.
    fn instant(ms: u32) -> [MavMessage; 3] {
        [
            MavMessage::ATTITUDE(ATTITUDE_DATA {
                time_boot_ms: ms,
                ..Default::default()
            }),
            MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
                time_boot_ms: ms,
                ..Default::default()
            }),
            MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA {
                time_boot_ms: ms,
                ..Default::default()
            }),
        ]
    }

    /// A replayed old datagram holding three time-stamped messages of one instant is not a
    /// reboot (it was confirmed as one before: one replayed datagram cleared a warning); three
    /// later samples of a new clock are.
    #[test]
    fn one_old_instant_is_not_a_reboot_three_later_ones_are() {
        let mut g = OrderGuard::new();
        let mut seq = 0u8;
        let mut feed = |g: &mut OrderGuard, ms: u32| -> Vec<Verdict> {
            instant(ms)
                .iter()
                .map(|m| {
                    seq = seq.wrapping_add(1);
                    g.check(&h(seq), m)
                })
                .collect()
        };
        for k in 0..30 {
            feed(&mut g, 10_000 + 100 * k);
        }
        // 2 s old, whole: three candidates of one instant, no reboot; the current sample after
        // them shows them to be replays.
        let v = feed(&mut g, 10_900);
        assert!(v.iter().all(|v| *v == Verdict::RebootCandidate), "{v:?}");
        assert_eq!(feed(&mut g, 13_000)[0], Verdict::Accept);
        assert_eq!(g.counters.reboots, 0);
        assert_eq!(g.counters.late, 3);
        // A reboot: the clock restarts and runs on.
        let v: Vec<Verdict> = (0..3).flat_map(|k| feed(&mut g, 200 + 100 * k)).collect();
        assert!(v.contains(&Verdict::Reboot), "{v:?}");
        assert_eq!(g.counters.reboots, 1);
    }
}

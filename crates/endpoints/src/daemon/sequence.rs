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
//!   a row (each not older than the one before, no current sample between them) confirm it: the newest times are reset and the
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
    candidate: Option<(f64, u32)>,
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
                let confirmed = match self.candidate {
                    Some((last, n)) if t >= last => n + 1,
                    _ => 1,
                };
                if confirmed >= REBOOT_CONFIRM {
                    self.candidate = None;
                    self.newest_boot_s.clear();
                    self.newest_boot_s.insert(id, t);
                    self.newest_any_s = Some(t);
                    self.take_seq(seq, msg);
                    return Verdict::Reboot;
                }
                self.candidate = Some((t, confirmed));
                return Verdict::RebootCandidate;
            }
            if let Some((_, n)) = self.candidate.take() {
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

//! The autopilot's frames checked for order before they reach the telemetry (pure, no I/O):
//! a link that duplicates, reorders or replays frames must not make the daemon act on old data,
//! see a reboot that did not happen, or warn twice.
//!
//! - **Time-stamped messages** (ATTITUDE, GLOBAL_POSITION_INT, RC_CHANNELS, SYSTEM_TIME: their
//!   `time_boot_ms`): a sample not newer than the newest of its kind is dropped (`duplicates`
//!   when equal, `late` when older): a reordered or replayed sample never replaces a newer
//!   one.
//! - **A reboot** moves every clock back. A sample more than [`REBOOT_BACK_S`] behind the
//!   newest is a reboot candidate and dropped. Candidates are grouped into chains, each a
//!   clock of its own (a sample within [`REBOOT_BACK_S`] of a chain's newest joins it). A
//!   reboot is confirmed only when the old clock has **stopped arriving**: at a candidate
//!   received at least [`REBOOT_QUIET_S`] (the daemon's receive clock, monotonic) after the
//!   last sample of the old clock, whose chain has at least [`REBOOT_CONFIRM`] samples and
//!   is the longest (so frames of the old clock still replayed after a reboot never become
//!   the clock); or at any candidate once the old clock has been silent for
//!   [`REBOOT_SILENT_S`]. Then the newest times are reset and the confirming sample goes
//!   through (so the RC conventions are read again). A genuine reboot (the old clock stops,
//!   the new one continues at its stream rate) is so confirmed within [`REBOOT_QUIET_S`]
//!   plus one stream period of the old clock's last sample; frames replayed from the past
//!   while the current clock still arrives are never a reboot, however many come in a row
//!   (they are dropped as `late`).
//! - **After a reboot** a frame of the clock before it (delayed, reordered or replayed: not
//!   past the old clock's newest, and further ahead of the new clock than [`REBOOT_BACK_S`]
//!   plus what the new clock can have run since its newest sample, at most
//!   [`CLOCK_RATE_MAX`] times the receive clock) is late and dropped, never taken as newer
//!   data; the new clock coming back after a gap in the link is taken.
//! - **Other messages** (VFR_HUD, WIND, AOA_SSA, HEARTBEAT, …) by the MAVLink sequence number of
//!   the sender: the same number with the same content as the last frame is a duplicate
//!   (dropped); a number up to [`LATE_WINDOW`] behind the newest is late (reordered or
//!   replayed; dropped); a gap counts the frames lost. The 8-bit number wraps, so a frame
//!   replayed from further back can look new by its number alone: a number taken less than
//!   half a wrap period ago (256 numbers at the sender's measured rate, by receive time) is
//!   late too.

use shearguard_link::{MavHeader, MavMessage};
use std::collections::HashMap;

/// A sample this far behind the newest (s) is a reboot candidate.
pub const REBOOT_BACK_S: f64 = 1.0;
/// Candidates in a row that confirm a reboot.
pub const REBOOT_CONFIRM: u32 = 3;
/// The old clock silent this long (receive time) before its reboot is confirmed, s.
pub const REBOOT_QUIET_S: f64 = 0.3;
/// The old clock silent this long: the newest candidate is the clock, whatever its chain, s.
pub const REBOOT_SILENT_S: f64 = 2.0;
/// The autopilot's clock runs at most this many times as fast as the receive clock (a
/// simulator's speed-up).
pub const CLOCK_RATE_MAX: f64 = 50.0;
/// Chains of candidates kept at most.
const MAX_CHAINS: usize = 4;

/// Candidates of one clock: its newest time, how many, when the last came (receive time).
#[derive(Debug, Clone, Copy)]
struct Chain {
    newest_s: f64,
    n: u32,
    recv_s: f64,
}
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
#[derive(Debug, Clone)]
pub struct OrderGuard {
    newest_boot_s: HashMap<u32, f64>,
    newest_any_s: Option<f64>,
    /// When the newest sample came (receive time, s).
    newest_recv_s: f64,
    /// When the current clock was last heard (receive time, s).
    current_recv_s: f64,
    /// The candidates since the current clock was last heard, by clock.
    chains: Vec<Chain>,
    /// The newest time of the clock before the last reboot, while the new one is behind it.
    prior_clock_s: Option<f64>,
    last_seq: Option<u8>,
    last_msg: Option<MavMessage>,
    /// When each sequence number was last taken (receive time, s).
    seq_taken_s: Vec<f64>,
    /// The sender's sequence numbers per second of receive time (measured), and the
    /// numbers and seconds of the measurement under way.
    seq_hz: Option<f64>,
    seq_acc: (f64, f64),
    last_take_s: Option<f64>,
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

impl Default for OrderGuard {
    fn default() -> Self {
        Self {
            newest_boot_s: HashMap::new(),
            newest_any_s: None,
            newest_recv_s: f64::NEG_INFINITY,
            current_recv_s: f64::NEG_INFINITY,
            chains: Vec::new(),
            prior_clock_s: None,
            last_seq: None,
            last_msg: None,
            seq_taken_s: vec![f64::NEG_INFINITY; 256],
            seq_hz: None,
            seq_acc: (0.0, 0.0),
            last_take_s: None,
            counters: OrderCounters::default(),
        }
    }
}

impl OrderGuard {
    /// A new guard.
    pub fn new() -> Self {
        Self::default()
    }

    /// Check one frame of the autopilot's, received at `recv_s` (the daemon's monotonic
    /// clock, s).
    pub fn check(&mut self, header: &MavHeader, msg: &MavMessage, recv_s: f64) -> Verdict {
        let v = self.classify(header, msg, recv_s);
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

    fn classify(&mut self, header: &MavHeader, msg: &MavMessage, recv_s: f64) -> Verdict {
        let seq = header.sequence;
        if let Some((id, t)) = boot_time_s(msg) {
            return self.classify_timed(id, t, seq, msg, recv_s);
        }
        let behind = self.last_seq.map(|l| l.wrapping_sub(seq));
        match behind {
            Some(0) if self.last_msg.as_ref() == Some(msg) => return Verdict::Duplicate,
            Some(b) if (1..=LATE_WINDOW).contains(&b) => return Verdict::Late,
            _ => {}
        }
        if let Some(hz) = self.seq_hz
            && recv_s - self.seq_taken_s[usize::from(seq)] < 0.5 * 256.0 / hz
        {
            // The number came less than half a wrap ago: this frame is from the past.
            return Verdict::Late;
        }
        self.take_seq(seq, msg, recv_s);
        Verdict::Accept
    }

    /// Whether a reboot is suspected: a new clock has come [`REBOOT_CONFIRM`] times or more
    /// since the current one was last heard, not yet confirmed. No command should go out on
    /// what was known before (the aircraft may be another flight's), so the loop holds them.
    pub fn reboot_suspected(&self) -> bool {
        self.chains.iter().any(|c| c.n >= REBOOT_CONFIRM)
    }

    /// Candidates held back that turned out not to be a reboot: late frames.
    fn drop_candidates(&mut self) {
        let n: u64 = self.chains.drain(..).map(|c| u64::from(c.n)).sum();
        self.counters.late += n;
        self.counters.reboot_candidates -= n;
    }

    fn classify_timed(
        &mut self,
        id: u32,
        t: f64,
        seq: u8,
        msg: &MavMessage,
        recv_s: f64,
    ) -> Verdict {
        let Some(newest_any) = self.newest_any_s else {
            self.newest_boot_s.insert(id, t);
            self.newest_any_s = Some(t);
            self.newest_recv_s = recv_s;
            self.current_recv_s = recv_s;
            self.take_seq(seq, msg, recv_s);
            return Verdict::Accept;
        };
        if let Some(p) = self.prior_clock_s {
            if newest_any >= p {
                self.prior_clock_s = None;
            } else if t <= p
                && t > newest_any
                    + REBOOT_BACK_S
                    + CLOCK_RATE_MAX * (recv_s - self.newest_recv_s).max(0.0)
            {
                // The clock before the reboot (delayed, reordered, replayed).
                return Verdict::Late;
            }
        }
        if t < newest_any - REBOOT_BACK_S {
            let k = match self
                .chains
                .iter()
                .position(|c| (t - c.newest_s).abs() <= REBOOT_BACK_S)
            {
                Some(k) => {
                    let c = &mut self.chains[k];
                    c.n += 1;
                    c.newest_s = c.newest_s.max(t);
                    c.recv_s = recv_s;
                    k
                }
                None => {
                    if self.chains.len() >= MAX_CHAINS {
                        // The chain heard least recently goes (its candidates were late).
                        let (j, _) = self
                            .chains
                            .iter()
                            .enumerate()
                            .min_by(|a, b| a.1.recv_s.total_cmp(&b.1.recv_s))
                            .expect("chains");
                        let gone = self.chains.remove(j);
                        self.counters.late += u64::from(gone.n);
                        self.counters.reboot_candidates -= u64::from(gone.n);
                    }
                    self.chains.push(Chain {
                        newest_s: t,
                        n: 1,
                        recv_s,
                    });
                    self.chains.len() - 1
                }
            };
            let n = self.chains[k].n;
            let longest = self.chains.iter().all(|c| c.n <= n);
            let silent_s = recv_s - self.current_recv_s;
            let confirmed = (silent_s >= REBOOT_QUIET_S && longest && n >= REBOOT_CONFIRM)
                || silent_s >= REBOOT_SILENT_S;
            if confirmed {
                // The other chains were late frames; this one's were the new clock's first
                // samples, held back.
                let others: u64 = self
                    .chains
                    .iter()
                    .enumerate()
                    .filter(|(j, _)| *j != k)
                    .map(|(_, c)| u64::from(c.n))
                    .sum();
                self.counters.late += others;
                self.counters.reboot_candidates -= others;
                self.chains.clear();
                self.prior_clock_s = Some(newest_any);
                self.newest_boot_s.clear();
                self.newest_boot_s.insert(id, t);
                self.newest_any_s = Some(t);
                self.newest_recv_s = recv_s;
                self.current_recv_s = recv_s;
                // The rebooted sender numbers its frames afresh.
                self.seq_taken_s.fill(f64::NEG_INFINITY);
                self.last_seq = None;
                self.take_seq(seq, msg, recv_s);
                return Verdict::Reboot;
            }
            return Verdict::RebootCandidate;
        }
        // The current clock still arrives: what was held back were replays, not a reboot.
        self.current_recv_s = self.current_recv_s.max(recv_s);
        self.drop_candidates();
        match self.newest_boot_s.get(&id) {
            // The same sample again (a duplicated frame, or a resend): nothing new.
            Some(&n) if t == n => return Verdict::Duplicate,
            Some(&n) if t < n => return Verdict::Late,
            _ => {}
        }
        self.newest_boot_s.insert(id, t);
        if t > newest_any {
            self.newest_any_s = Some(t);
            self.newest_recv_s = recv_s;
        }
        self.take_seq(seq, msg, recv_s);
        Verdict::Accept
    }

    fn take_seq(&mut self, seq: u8, msg: &MavMessage, recv_s: f64) {
        if let Some(l) = self.last_seq {
            let gap = seq.wrapping_sub(l).wrapping_sub(1);
            // A jump of more than half the range is a restart of the numbering, not a loss.
            if gap < 128 {
                self.counters.lost += u64::from(gap);
                // The sender's rate, over about a second of steady frames (not across a gap
                // in the link).
                if let Some(lt) = self.last_take_s {
                    let dt = recv_s - lt;
                    if (0.0..0.5).contains(&dt) {
                        self.seq_acc.0 += f64::from(gap) + 1.0;
                        self.seq_acc.1 += dt;
                        if self.seq_acc.1 >= 1.0 {
                            self.seq_hz = Some(self.seq_acc.0 / self.seq_acc.1);
                            self.seq_acc = (0.0, 0.0);
                        }
                    }
                }
            }
        }
        self.last_seq = Some(seq);
        self.last_msg = Some(msg.clone());
        self.seq_taken_s[usize::from(seq)] = recv_s;
        self.last_take_s = Some(recv_s);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shearguard_link::dialect::{ATTITUDE_DATA, GLOBAL_POSITION_INT_DATA, VFR_HUD_DATA};

    fn att(t_s: f64) -> MavMessage {
        MavMessage::ATTITUDE(ATTITUDE_DATA {
            time_boot_ms: (t_s * 1e3).round() as u32,
            ..Default::default()
        })
    }

    fn gpi(t_s: f64) -> MavMessage {
        MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
            time_boot_ms: (t_s * 1e3).round() as u32,
            ..Default::default()
        })
    }

    fn hdr(seq: u8) -> MavHeader {
        MavHeader {
            system_id: 1,
            component_id: 1,
            sequence: seq,
        }
    }

    /// A stream at `hz` of the autopilot's: ATTITUDE and GLOBAL_POSITION_INT (its clock
    /// `boot0_s` at receive time 0) and a VFR_HUD, one frame each, sequence numbers in turn.
    struct Autopilot {
        seq: u8,
        boot0_s: f64,
    }

    impl Autopilot {
        fn frames(&mut self, recv_s: f64) -> Vec<(MavHeader, MavMessage)> {
            let t = self.boot0_s + recv_s;
            let hud = MavMessage::VFR_HUD(VFR_HUD_DATA {
                airspeed: recv_s as f32,
                ..Default::default()
            });
            [att(t), gpi(t), hud]
                .into_iter()
                .map(|m| {
                    self.seq = self.seq.wrapping_add(1);
                    (hdr(self.seq), m)
                })
                .collect()
        }
    }

    #[test]
    fn a_replay_burst_while_the_current_clock_arrives_is_never_a_reboot() {
        // 20 Hz for 30 s; every 0.5 s a burst of 12 frames from 2 s back, in a row and in
        // order (what the old guard confirmed as a reboot from its third frame).
        let mut g = OrderGuard::new();
        let mut ap = Autopilot {
            seq: 0,
            boot0_s: 100.0,
        };
        let mut sent: Vec<(f64, Vec<(MavHeader, MavMessage)>)> = Vec::new();
        let mut accepted_times: Vec<f64> = Vec::new();
        for k in 0..600 {
            let now = f64::from(k) * 0.05;
            let fr = ap.frames(now);
            for (h, m) in &fr {
                let v = g.check(h, m, now);
                assert!(matches!(v, Verdict::Accept), "{now}: {v:?}");
            }
            sent.push((now, fr));
            if k % 10 == 9 && now > 2.5 {
                let from = sent.iter().position(|(t, _)| *t >= now - 2.0).unwrap();
                for (_, fr) in &sent[from..from + 4] {
                    for (h, m) in fr {
                        let v = g.check(h, m, now + 0.001);
                        assert!(
                            matches!(v, Verdict::Late | Verdict::RebootCandidate),
                            "a replay taken at {now}: {v:?}"
                        );
                        if let Some((_, t)) = boot_time_s(m) {
                            accepted_times.push(t);
                        }
                    }
                }
            }
        }
        assert!(accepted_times.len() > 100);
        let c = g.counters;
        assert_eq!(c.reboots, 0, "{c:?}");
        // Every replayed frame dropped: the untimed by sequence number, the timed as late
        // once the next current sample showed them to be old.
        assert_eq!(c.late + c.reboot_candidates, 55 * 12, "{c:?}");
        assert_eq!(c.accepted, 600 * 3, "{c:?}");
        // A burst longer than the quiet interval of receive time, the current clock still
        // between its frames: still not a reboot.
        let mut g = OrderGuard::new();
        let mut ap = Autopilot {
            seq: 0,
            boot0_s: 100.0,
        };
        for k in 0..400 {
            let now = f64::from(k) * 0.05;
            for (h, m) in ap.frames(now) {
                g.check(&h, &m, now);
            }
            if now > 3.0 {
                g.check(&hdr(0), &att(100.0 + now - 2.0), now + 0.01);
                g.check(&hdr(0), &gpi(100.0 + now - 2.0), now + 0.02);
                g.check(&hdr(0), &att(100.0 + now - 1.9), now + 0.03);
            }
        }
        assert_eq!(g.counters.reboots, 0, "{:?}", g.counters);
    }

    #[test]
    fn a_genuine_reboot_is_confirmed_within_the_quiet_interval_and_old_frames_stay_out() {
        // The old clock (boot 100 s) stops at receive time 10.0; the new one (from 0.4 s)
        // comes at 20 Hz from 10.05.
        let mut g = OrderGuard::new();
        let mut ap = Autopilot {
            seq: 0,
            boot0_s: 100.0,
        };
        let mut k = 0;
        let mut now = 0.0;
        while now <= 10.0 {
            for (h, m) in ap.frames(now) {
                assert_eq!(g.check(&h, &m, now), Verdict::Accept);
            }
            k += 1;
            now = f64::from(k) * 0.05;
        }
        let last_old = now - 0.05;
        let mut new = Autopilot {
            seq: 200,
            boot0_s: 0.4 - now,
        };
        let mut confirmed_at = None;
        let mut taken_new = 0;
        while now < 14.0 {
            for (h, m) in new.frames(now) {
                match g.check(&h, &m, now) {
                    Verdict::Reboot => {
                        assert!(confirmed_at.is_none(), "one reboot");
                        confirmed_at = Some(now);
                    }
                    Verdict::Accept if boot_time_s(&m).is_some() => taken_new += 1,
                    _ => {}
                }
            }
            // A delayed and a replayed frame of the old clock after the reboot: never taken.
            if confirmed_at.is_some() && now < 12.0 {
                let v = g.check(&hdr(7), &att(100.0 + last_old - 1.5), now + 0.01);
                assert_eq!(v, Verdict::Late, "{now}");
                let v = g.check(&hdr(8), &gpi(100.0 + last_old), now + 0.02);
                assert_eq!(v, Verdict::Late, "{now}");
            }
            k += 1;
            now = f64::from(k) * 0.05;
        }
        // The link cut for 1.5 s, then the new clock again (1.5 s on): taken, though it is
        // more than REBOOT_BACK_S ahead and behind the old clock's newest.
        now += 1.5;
        for (h, m) in new.frames(now) {
            let v = g.check(&h, &m, now);
            assert_eq!(v, Verdict::Accept, "after the cut: {m:?}");
            if boot_time_s(&m).is_some() {
                taken_new += 1;
            }
        }
        taken_new -= 2;
        let at = confirmed_at.expect("the reboot confirmed");
        let after = at - last_old;
        assert!(
            (REBOOT_QUIET_S..=REBOOT_QUIET_S + 0.05 + 1e-9).contains(&after),
            "confirmed {after} s after the old clock's last sample"
        );
        assert_eq!(g.counters.reboots, 1);
        // Every new-clock sample after the confirmation is taken.
        assert_eq!(taken_new, 2 * (((14.0 - at) / 0.05).round() as i32) - 1);
    }

    #[test]
    fn a_reboot_during_a_replay_fault_is_confirmed_once_and_the_old_replays_stay_out() {
        // The proxy's replay: after some current frames, one from 2 s back. The old clock
        // stops at 10.0 while the replays of it go on (they still come from the proxy's
        // history for 2 s).
        let mut g = OrderGuard::new();
        let mut ap = Autopilot {
            seq: 0,
            boot0_s: 80.0,
        };
        let mut new = Autopilot {
            seq: 100,
            boot0_s: -10.0,
        };
        let mut history: Vec<(f64, MavHeader, MavMessage)> = Vec::new();
        let mut reboots = Vec::new();
        for k in 0..300u32 {
            let now = f64::from(k) * 0.05;
            let fr = if now <= 10.0 {
                ap.frames(now)
            } else {
                new.frames(now)
            };
            for (i, (h, m)) in fr.into_iter().enumerate() {
                if g.check(&h, &m, now) == Verdict::Reboot {
                    reboots.push(now);
                }
                history.push((now, h, m));
                if (k as usize + i).is_multiple_of(3)
                    && let Some((_, h, m)) = history.iter().find(|x| x.0 >= now - 2.0).cloned()
                {
                    let v = g.check(&h, &m, now + 0.001);
                    assert_ne!(v, Verdict::Accept, "a replay taken at {now}: {m:?}");
                    assert_ne!(v, Verdict::Reboot, "a replay as a reboot at {now}");
                }
            }
        }
        assert_eq!(reboots.len(), 1, "{reboots:?}");
        assert!(reboots[0] - 10.0 <= REBOOT_QUIET_S + 0.1, "{reboots:?}");
    }

    #[test]
    fn duplicates_and_replays_of_one_sample_are_never_taken_twice() {
        let mut g = OrderGuard::new();
        assert_eq!(g.check(&hdr(1), &att(5.0), 0.0), Verdict::Accept);
        assert_eq!(g.check(&hdr(1), &att(5.0), 0.0), Verdict::Duplicate);
        assert_eq!(g.check(&hdr(2), &att(5.1), 0.1), Verdict::Accept);
        assert_eq!(g.check(&hdr(1), &att(5.0), 0.2), Verdict::Late);
        // Untimed: the same number and content again, or one from behind.
        let hud = MavMessage::VFR_HUD(VFR_HUD_DATA::default());
        assert_eq!(g.check(&hdr(3), &hud, 0.2), Verdict::Accept);
        assert_eq!(g.check(&hdr(3), &hud, 0.2), Verdict::Duplicate);
        assert_eq!(g.check(&hdr(2), &hud, 0.2), Verdict::Late);
        // Old samples alone, with the current clock silent for less than the quiet
        // interval: candidates only.
        for k in 0..5 {
            let v = g.check(&hdr(10 + k), &att(1.0 + f64::from(k) * 0.02), 0.25);
            assert_eq!(v, Verdict::RebootCandidate);
        }
        assert_eq!(g.counters.reboots, 0);
    }
}

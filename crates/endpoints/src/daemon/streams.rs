//! Keeping the autopilot's streams at the rate asked (pure: no tokio, no I/O).
//!
//! ArduPilot's SET_MESSAGE_INTERVAL rates are per link and lost when the autopilot reboots
//! (ArduPilot `GCS_MAVLINK::set_message_interval`; the SRn_ rates then apply again); a
//! daemon that starts before the autopilot has its first requests ACKed by a booting
//! autopilot and then overwritten when the stream-rate parameters load. So the loop asks
//! again:
//! - at once when the autopilot (re)boots: its HEARTBEAT returns after [`HEARTBEAT_LOST_S`]
//!   without one, or a `time_boot_ms` (ATTITUDE, SYSTEM_TIME) goes back by more than
//!   [`BOOT_BACK_S`];
//! - when a guidance stream's rate, measured over the last [`WINDOW_S`], falls below
//!   [`LOW_FRACTION`] of the asked rate while the autopilot is heard, with a back-off
//!   ([`BACKOFF_START_S`] doubling to [`BACKOFF_MAX_S`]; reset once the rates hold).

use std::collections::{BTreeMap, VecDeque};

/// Rate window, s.
pub const WINDOW_S: f64 = 2.0;
/// A stream below this fraction of its asked rate is asked again.
pub const LOW_FRACTION: f64 = 0.7;
/// The first re-request waits this long after the last one, s.
pub const BACKOFF_START_S: f64 = 2.0;
/// The longest wait between re-requests, s.
pub const BACKOFF_MAX_S: f64 = 30.0;
/// A HEARTBEAT gap this long, then one again: a reboot (or a link back), s.
pub const HEARTBEAT_LOST_S: f64 = 5.0;
/// A `time_boot_ms` going back by more than this: a reboot, s.
pub const BOOT_BACK_S: f64 = 1.0;
/// The guidance inputs whose rates are watched (ATTITUDE, VFR_HUD, GLOBAL_POSITION_INT).
pub const WATCHED_IDS: [u32; 3] = [30, 74, 33];

/// What the monitor asks of the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// The autopilot rebooted: ask for the streams and read its parameters again.
    Rebooted,
    /// A stream is below its rate: ask for the streams again.
    RequestAgain,
}

/// The stream monitor.
#[derive(Debug, Clone)]
pub struct StreamMonitor {
    asked_hz: Option<f64>,
    arrivals: BTreeMap<u32, VecDeque<f64>>,
    last_request_s: Option<f64>,
    backoff_s: f64,
    last_heartbeat_s: Option<f64>,
    last_boot_s: Option<f64>,
    /// Re-requests because a rate fell.
    pub low_rate_requests: u64,
    /// Reboots detected.
    pub reboots: u64,
}

impl StreamMonitor {
    /// A monitor for streams asked at `asked_hz` (`None`: not asked, nothing watched).
    pub fn new(asked_hz: Option<f64>) -> Self {
        Self {
            asked_hz,
            arrivals: BTreeMap::new(),
            last_request_s: None,
            backoff_s: BACKOFF_START_S,
            last_heartbeat_s: None,
            last_boot_s: None,
            low_rate_requests: 0,
            reboots: 0,
        }
    }

    /// The streams were asked for at `now_s`.
    pub fn requested(&mut self, now_s: f64) {
        self.last_request_s = Some(now_s);
        // Rates are measured afresh from the request.
        self.arrivals.clear();
    }

    /// A message from the autopilot: its id, its `time_boot_ms` in s where it carries one,
    /// and whether it is a HEARTBEAT. Returns [`Action::Rebooted`] on a reboot.
    pub fn on_message(
        &mut self,
        id: u32,
        time_boot_s: Option<f64>,
        heartbeat: bool,
        now_s: f64,
    ) -> Option<Action> {
        let mut rebooted = false;
        if heartbeat {
            if self
                .last_heartbeat_s
                .is_some_and(|t| now_s - t >= HEARTBEAT_LOST_S)
            {
                rebooted = true;
            }
            self.last_heartbeat_s = Some(now_s);
        }
        if let Some(b) = time_boot_s.filter(|b| b.is_finite()) {
            if self.last_boot_s.is_some_and(|l| b < l - BOOT_BACK_S) {
                rebooted = true;
            }
            self.last_boot_s = Some(b);
        }
        if WATCHED_IDS.contains(&id) {
            let q = self.arrivals.entry(id).or_default();
            q.push_back(now_s);
            while q.front().is_some_and(|t| now_s - t > WINDOW_S) {
                q.pop_front();
            }
        }
        if rebooted {
            self.reboots += 1;
            self.backoff_s = BACKOFF_START_S;
            return Some(Action::Rebooted);
        }
        None
    }

    /// A reboot seen elsewhere (the order check of `sequence`, which confirms one only once
    /// the old clock has stopped): the clock starts again at `time_boot_s` (where the
    /// confirming message carries one), and the back-off restarts.
    pub fn clock_restarted(&mut self, time_boot_s: Option<f64>) {
        self.last_boot_s = time_boot_s.filter(|b| b.is_finite());
        self.reboots += 1;
        self.backoff_s = BACKOFF_START_S;
    }

    /// The measured rate of stream `id` over the window ending at `now_s`, Hz.
    pub fn rate_hz(&self, id: u32, now_s: f64) -> f64 {
        self.arrivals.get(&id).map_or(0.0, |q| {
            q.iter().filter(|t| now_s - **t <= WINDOW_S).count() as f64 / WINDOW_S
        })
    }

    /// Called about once a second: [`Action::RequestAgain`] when a watched stream is slow
    /// while the autopilot is heard and the back-off has passed.
    pub fn poll(&mut self, now_s: f64) -> Option<Action> {
        let asked = self.asked_hz?;
        let heard = self
            .last_heartbeat_s
            .is_some_and(|t| now_s - t < HEARTBEAT_LOST_S);
        let measured_for = self.last_request_s.map_or(f64::INFINITY, |t| now_s - t);
        if !heard || measured_for < WINDOW_S {
            return None;
        }
        let slow = WATCHED_IDS
            .iter()
            .any(|id| self.rate_hz(*id, now_s) < LOW_FRACTION * asked);
        if !slow {
            self.backoff_s = BACKOFF_START_S;
            return None;
        }
        if measured_for < self.backoff_s {
            return None;
        }
        self.backoff_s = (self.backoff_s * 2.0).min(BACKOFF_MAX_S);
        self.low_rate_requests += 1;
        Some(Action::RequestAgain)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Feed the three watched streams at `hz` from `t0` to `t1`, with heartbeats at 1 Hz.
    fn feed(m: &mut StreamMonitor, t0: f64, t1: f64, hz: f64, boot0: f64) -> Vec<Action> {
        let mut out = Vec::new();
        let n = ((t1 - t0) * 100.0).round() as i64;
        for k in 0..n {
            let t = t0 + k as f64 * 0.01;
            if (t * hz).fract() < 0.01 * hz + 1e-9 {
                for id in WATCHED_IDS {
                    out.extend(m.on_message(id, Some(boot0 + t), false, t));
                }
            }
            if (t.fract()) < 0.005 {
                out.extend(m.on_message(0, None, true, t));
                out.extend(m.poll(t));
            }
        }
        out
    }

    #[test]
    fn slow_streams_are_asked_again_with_backoff_and_rates_that_hold_are_left_alone() {
        let mut m = StreamMonitor::new(Some(10.0));
        m.requested(0.0);
        // At the asked rate: nothing.
        assert!(feed(&mut m, 0.0, 10.0, 10.0, 100.0).is_empty());
        // Fallen to 1 Hz (the daemon started before the autopilot): asked again, then with
        // a growing back-off (2, 4, 8, 16 s after each request).
        let mut times = Vec::new();
        let mut t = 10.0;
        while t < 60.0 {
            let acts = feed(&mut m, t, t + 1.0, 1.0, 100.0);
            if acts.contains(&Action::RequestAgain) {
                times.push(t);
                m.requested(t);
            }
            t += 1.0;
        }
        assert!(times.len() >= 3, "{times:?}");
        let gaps: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
        assert!(gaps.windows(2).all(|g| g[1] >= g[0]), "{gaps:?}");
        assert!(times[0] <= 13.0, "first re-request within 3 s: {times:?}");
    }

    #[test]
    fn a_reboot_is_detected_by_boot_time_going_back_or_heartbeat_returning() {
        let mut m = StreamMonitor::new(Some(10.0));
        assert_eq!(m.on_message(30, Some(500.0), false, 1.0), None);
        assert_eq!(
            m.on_message(30, Some(2.0), false, 1.1),
            Some(Action::Rebooted)
        );
        assert_eq!(m.on_message(0, None, true, 2.0), None);
        assert_eq!(m.on_message(0, None, true, 3.0), None);
        assert_eq!(m.on_message(0, None, true, 9.0), Some(Action::Rebooted));
        assert_eq!(m.reboots, 2);
        // Not heard: no re-request however slow.
        let mut m = StreamMonitor::new(Some(10.0));
        m.requested(0.0);
        assert_eq!(m.poll(30.0), None);
        // Not asked: nothing watched.
        let mut m = StreamMonitor::new(None);
        m.on_message(0, None, true, 5.0);
        assert_eq!(m.poll(30.0), None);
    }
}

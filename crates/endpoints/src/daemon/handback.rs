//! The confirmed hand-back of an RC override (pure: no tokio, no I/O).
//!
//! ArduPilot keeps the last RC_CHANNELS_OVERRIDE for `RC_OVERRIDE_TIME` after the last one
//! received (`RC_Channel::has_override`), so a release that is lost — a socket closed before
//! the frame left, a dropped datagram — leaves the sticks where the daemon held them. A
//! release is therefore **repeated** every [`REPEAT_S`] until the autopilot's RC_CHANNELS
//! (its RC inputs, overrides included) show the override gone, or for at most
//! [`CONFIRM_MAX_S`]:
//! - the channels watched are the mapped ones whose last override value differed from what
//!   RC_CHANNELS showed before commanding began (by more than [`TOLERANCE_US`]); the release
//!   is **confirmed** by the first RC_CHANNELS received after it in which every watched
//!   channel is away from its override value (none watched: the first RC_CHANNELS after it);
//! - an autopilot that never sent RC_CHANNELS cannot confirm: the release is sent
//!   [`UNCONFIRMABLE_REPEATS`] times, [`REPEAT_S`] apart, and reported as unconfirmed.

use super::config::RcMap;
use super::direct;
use shearguard_link::MavMessage;
use shearguard_link::convert::RcChannels;
use shearguard_link::dialect::RC_CHANNELS_OVERRIDE_DATA;

/// Seconds between two sends of a release not yet confirmed.
pub const REPEAT_S: f64 = 0.05;
/// The longest a release is repeated waiting for confirmation, s.
pub const CONFIRM_MAX_S: f64 = 2.0;
/// Sends of a release that cannot be confirmed (no RC_CHANNELS from the autopilot).
pub const UNCONFIRMABLE_REPEATS: u32 = 5;
/// PWM closer than this is the same value, µs.
pub const TOLERANCE_US: u16 = 3;

/// Where a hand-back stands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum State {
    /// Still repeating.
    Pending,
    /// RC_CHANNELS showed the override gone this long after the first release, s.
    Confirmed(f64),
    /// Repeated to the end without a confirmation (`confirmable`: RC_CHANNELS were coming).
    Unconfirmed {
        /// Whether RC_CHANNELS could have confirmed it.
        confirmable: bool,
    },
}

/// One hand-back in progress.
#[derive(Debug, Clone)]
pub struct HandBack {
    release: MavMessage,
    started_s: f64,
    last_sent_s: f64,
    sends: u32,
    watched: Vec<(u8, u16)>,
    confirmable: bool,
    state: State,
}

impl HandBack {
    /// A hand-back whose first `release` was sent at `now_s`; `last` the last override sent,
    /// `before` the RC_CHANNELS seen before commanding began, `confirmable` whether the
    /// autopilot sends RC_CHANNELS at all.
    pub fn new(
        release: MavMessage,
        last: Option<&RC_CHANNELS_OVERRIDE_DATA>,
        before: Option<&RcChannels>,
        map: &RcMap,
        confirmable: bool,
        now_s: f64,
    ) -> Self {
        let mut watched = Vec::new();
        if let Some(last) = last {
            let chans = [
                map.aileron.channel,
                map.elevator.channel,
                map.throttle.channel,
                map.rudder.channel,
            ];
            for (ch, v) in chans.iter().zip(direct::mapped_values(last, map)) {
                let Some(v) = v else { continue };
                let same_as_before = before
                    .and_then(|b| b.channel(*ch))
                    .is_some_and(|b| b.abs_diff(v) <= TOLERANCE_US);
                if !same_as_before {
                    watched.push((*ch, v));
                }
            }
        }
        Self {
            release,
            started_s: now_s,
            last_sent_s: now_s,
            sends: 1,
            watched,
            confirmable,
            state: State::Pending,
        }
    }

    /// Where it stands.
    pub fn state(&self) -> State {
        self.state
    }

    /// Releases sent so far.
    pub fn sends(&self) -> u32 {
        self.sends
    }

    /// The release to send again at `now_s`, if one is due (also ends the hand-back when its
    /// time is up).
    pub fn due(&mut self, now_s: f64) -> Option<MavMessage> {
        if self.state != State::Pending {
            return None;
        }
        let out_of_time = if self.confirmable {
            now_s - self.started_s >= CONFIRM_MAX_S
        } else {
            self.sends >= UNCONFIRMABLE_REPEATS
        };
        if out_of_time {
            self.state = State::Unconfirmed {
                confirmable: self.confirmable,
            };
            return None;
        }
        if now_s - self.last_sent_s + 1e-9 < REPEAT_S {
            return None;
        }
        self.last_sent_s = now_s;
        self.sends += 1;
        Some(self.release.clone())
    }

    /// The autopilot's RC_CHANNELS, received at `rc.received_s`; returns whether that
    /// confirmed the hand-back.
    pub fn on_rc_channels(&mut self, rc: &RcChannels) -> bool {
        if self.state != State::Pending || rc.received_s <= self.started_s {
            return false;
        }
        let gone = self.watched.iter().all(|(ch, v)| {
            rc.channel(*ch)
                .is_some_and(|now| now.abs_diff(*v) > TOLERANCE_US)
        });
        if gone {
            self.state = State::Confirmed(rc.received_s - self.started_s);
        }
        gone
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::daemon::direct::tests::{T, map, profile};

    fn rc(t: f64, v: [u16; 4]) -> RcChannels {
        let mut raw = [0u16; 18];
        raw[..4].copy_from_slice(&v);
        RcChannels {
            received_s: t,
            time_boot_s: t,
            count: 8,
            raw_us: raw,
        }
    }

    fn last(v: [u16; 4]) -> RC_CHANNELS_OVERRIDE_DATA {
        let Some(MavMessage::RC_CHANNELS_OVERRIDE(mut m)) = direct::rc_override(
            &shearguard_core::sim::actuators::Controls {
                throttle: 0.5,
                elevator_rad: 0.0,
                aileron_rad: 0.0,
                rudder_rad: 0.0,
            },
            &map(),
            &profile(),
            T,
        ) else {
            panic!()
        };
        m.chan1_raw = v[0];
        m.chan2_raw = v[1];
        m.chan3_raw = v[2];
        m.chan4_raw = v[3];
        m
    }

    #[test]
    fn repeated_until_rc_channels_show_the_override_gone() {
        let release = direct::rc_release(&map(), T);
        let before = rc(0.0, [1500, 1500, 1000, 1500]);
        let l = last([2000, 1800, 2000, 1500]);
        let mut h = HandBack::new(release, Some(&l), Some(&before), &map(), true, 10.0);
        // Still overridden (an RC_CHANNELS from before the release, then one still showing
        // the override): repeated every 50 ms.
        assert!(!h.on_rc_channels(&rc(9.99, [1500, 1500, 1000, 1500])));
        assert!(!h.on_rc_channels(&rc(10.02, [2000, 1800, 2000, 1500])));
        assert!(h.due(10.02).is_none());
        assert!(h.due(10.05).is_some());
        assert!(h.due(10.07).is_none());
        // Channel 4 was never moved by the override (1500 before and after): not watched.
        assert!(h.on_rc_channels(&rc(10.1, [1500, 1500, 1000, 1500])));
        assert!(matches!(h.state(), State::Confirmed(dt) if (dt - 0.1).abs() < 1e-9));
        assert!(h.due(10.2).is_none());
    }

    #[test]
    fn gives_up_after_the_bound_and_says_so_without_rc_channels() {
        let release = direct::rc_release(&map(), T);
        let l = last([2000, 1800, 2000, 1500]);
        let mut h = HandBack::new(release.clone(), Some(&l), None, &map(), true, 0.0);
        let mut t = 0.0;
        while t < 3.0 {
            h.due(t);
            h.on_rc_channels(&rc(t + 0.001, [2000, 1800, 2000, 1500]));
            t += 0.01;
        }
        assert_eq!(h.state(), State::Unconfirmed { confirmable: true });
        assert!(h.sends() >= 39, "{}", h.sends());
        // No RC_CHANNELS from this autopilot: five sends, then unconfirmed.
        let mut h = HandBack::new(release, Some(&l), None, &map(), false, 0.0);
        let mut n = 1;
        for k in 1..100 {
            n += usize::from(h.due(f64::from(k) * 0.01).is_some());
        }
        assert_eq!(n as u32, UNCONFIRMABLE_REPEATS);
        assert_eq!(h.state(), State::Unconfirmed { confirmable: false });
    }
}

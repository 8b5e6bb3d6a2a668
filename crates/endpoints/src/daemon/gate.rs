//! The airborne gate (pure): whether the aircraft is flying, so that a windshear warning may be
//! raised and a command sent. Nothing is raised or commanded on the ground, at boot, disarmed
//! or on the take-off roll below rotation.
//!
//! The gate is **open** when every one of these holds:
//! - the autopilot's HEARTBEAT (received within [`HEARTBEAT_FRESH_S`]) reports it armed
//!   (`MAV_MODE_FLAG_SAFETY_ARMED`);
//! - the autopilot's own landed state, where it sends one (EXTENDED_SYS_STATE, received within
//!   [`LANDED_FRESH_S`]; ArduPlane sends it when asked), is not `MAV_LANDED_STATE_ON_GROUND`;
//! - the height above home is at least `gate.min_height_m` (default 50 ft: reactive windshear
//!   warning systems are inhibited below 50 ft radio altitude, FAA TSO-C117a);
//! - the airspeed is at least `gate.min_airspeed_mps` (default 40 m/s ≈ 78 kt).
//!
//! An escape already under way is **held** through a descent below the gate height (it is
//! then most needed), but ends when the aircraft is disarmed, the autopilot says it is on the
//! ground, or the airspeed falls below the gate's (a landing roll).

use super::config::GateConfig;
use shearguard_core::contract::Observation;
use shearguard_link::convert::Telemetry;
use shearguard_link::dialect::MavLandedState;

/// A HEARTBEAT older than this does not count, s (ArduPilot sends it at 1 Hz).
pub const HEARTBEAT_FRESH_S: f64 = 3.0;
/// An EXTENDED_SYS_STATE older than this does not count, s.
pub const LANDED_FRESH_S: f64 = 3.0;

/// Why the gate is closed, as said on STATUSTEXT.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Closed {
    /// No fresh HEARTBEAT from the autopilot.
    NoHeartbeat,
    /// The autopilot is disarmed.
    Disarmed,
    /// The autopilot says it is on the ground.
    OnGround,
    /// Below the gate height.
    Low,
    /// Below the gate airspeed.
    Slow,
}

impl Closed {
    /// The reason in capitals (≤ 20 characters).
    pub fn text(self) -> &'static str {
        match self {
            Self::NoHeartbeat => "NO HEARTBEAT",
            Self::Disarmed => "DISARMED",
            Self::OnGround => "ON GROUND",
            Self::Low => "BELOW GATE HEIGHT",
            Self::Slow => "BELOW GATE AIRSPEED",
        }
    }
}

/// The gate's verdict for one tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Verdict {
    /// A warning may be raised (and commands sent): `None`, else why not.
    pub closed: Option<Closed>,
    /// An escape already under way may go on (the height rule aside).
    pub hold: bool,
}

impl Verdict {
    /// Open.
    pub fn is_open(&self) -> bool {
        self.closed.is_none()
    }
}

/// The gate at local time `now_s` from the telemetry and the observation built from it.
pub fn judge(tel: &Telemetry, obs: &Observation, now_s: f64, cfg: &GateConfig) -> Verdict {
    let hb = tel
        .heartbeat
        .filter(|h| (now_s - h.received_s).abs() <= HEARTBEAT_FRESH_S);
    let on_ground = tel.landed.is_some_and(|(s, t)| {
        (now_s - t).abs() <= LANDED_FRESH_S && s == MavLandedState::MAV_LANDED_STATE_ON_GROUND
    });
    // NaN counts as below (never opens the gate).
    let slow = obs.airspeed_mps.is_nan() || obs.airspeed_mps < cfg.min_airspeed_mps;
    let low = obs.height_m.is_nan() || obs.height_m < cfg.min_height_m;
    let fundamental = match hb {
        None => Some(Closed::NoHeartbeat),
        Some(h) if !h.armed() => Some(Closed::Disarmed),
        Some(_) if on_ground => Some(Closed::OnGround),
        Some(_) if slow => Some(Closed::Slow),
        Some(_) => None,
    };
    Verdict {
        closed: fundamental.or(low.then_some(Closed::Low)),
        hold: fundamental.is_none(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shearguard_link::GeoOrigin;
    use shearguard_link::convert::Heartbeat;
    use shearguard_link::dialect::{MavAutopilot, MavModeFlag, MavState, MavType};

    fn obs(h: f64, v: f64) -> Observation {
        Observation {
            t_s: 0.0,
            airspeed_mps: v,
            airspeed_rate_mps2: 0.0,
            compensated_airspeed_rate_mps2: 0.0,
            height_m: h,
            vertical_speed_mps: 0.0,
            pitch_rad: 0.0,
            roll_rad: 0.0,
            yaw_rad: 0.0,
            rates_body_radps: [0.0; 3],
            alpha_rad: 0.0,
            beta_rad: 0.0,
            throttle: 0.0,
            elevator_rad: 0.0,
            aileron_rad: 0.0,
            rudder_rad: 0.0,
            f_factor: 0.0,
            f_factor_1km: 0.0,
        }
    }

    fn tel(armed: bool, landed: Option<MavLandedState>) -> Telemetry {
        let mut t = Telemetry::new(GeoOrigin::new(0.0, 0.0, 0.0).unwrap());
        let mut base = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
        if armed {
            base |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
        }
        t.heartbeat = Some(Heartbeat {
            received_s: 10.0,
            mav_type: MavType::MAV_TYPE_FIXED_WING,
            autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode: base,
            custom_mode: 5,
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        });
        t.landed = landed.map(|s| (s, 10.0));
        t
    }

    #[test]
    fn closed_on_the_ground_disarmed_low_or_slow_open_in_flight() {
        let g = GateConfig::default();
        let air = MavLandedState::MAV_LANDED_STATE_IN_AIR;
        let ground = MavLandedState::MAV_LANDED_STATE_ON_GROUND;
        let v = |t: &Telemetry, h, s, now| judge(t, &obs(h, s), now, &g);
        assert!(v(&tel(true, Some(air)), 100.0, 70.0, 10.5).is_open());
        // No landed state sent: the height and airspeed decide.
        assert!(v(&tel(true, None), 100.0, 70.0, 10.5).is_open());
        assert_eq!(
            v(&tel(false, Some(air)), 100.0, 70.0, 10.5).closed,
            Some(Closed::Disarmed)
        );
        let on_runway = v(&tel(true, Some(ground)), 0.0, 0.5, 10.5);
        assert_eq!(on_runway.closed, Some(Closed::OnGround));
        assert!(!on_runway.hold);
        // The take-off roll below rotation (armed, not yet "landed" by the autopilot's
        // judgement in this case): slow.
        assert_eq!(
            v(&tel(true, None), 0.0, 35.0, 10.5).closed,
            Some(Closed::Slow)
        );
        // At boot, a settling EKF: a nose-high attitude at 7 kt is still slow.
        assert_eq!(
            v(&tel(true, None), 2.0, 3.6, 10.5).closed,
            Some(Closed::Slow)
        );
        // Low but flying: no new warning, an escape under way is held.
        let low = v(&tel(true, Some(air)), 10.0, 70.0, 10.5);
        assert_eq!(low.closed, Some(Closed::Low));
        assert!(low.hold);
        // A stale HEARTBEAT does not count; a stale landed state is ignored.
        assert_eq!(
            v(&tel(true, Some(air)), 100.0, 70.0, 20.0).closed,
            Some(Closed::NoHeartbeat)
        );
        let mut t = tel(true, Some(ground));
        t.heartbeat.as_mut().unwrap().received_s = 19.0;
        assert!(v(&t, 100.0, 70.0, 20.0).is_open());
        // NaN never opens it.
        assert!(!v(&tel(true, None), f64::NAN, 70.0, 10.5).is_open());
        assert!(!v(&tel(true, None), 100.0, f64::NAN, 10.5).is_open());
    }
}

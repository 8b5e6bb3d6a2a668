//! Direct commands (command mode only): the four [`Controls`] (SI) → RC_CHANNELS_OVERRIDE (PWM
//! from the actuator profile's limits and the channel map, clamped), or a pitch/roll target →
//! SET_ATTITUDE_TARGET. Nothing is produced from a non-finite input.
//!
//! # PWM
//! A surface deflection becomes a stick −1…1 of its travel (`max_rad` → 1, `min_rad` → −1), in
//! ArduPilot's RC sense ([`channels::rc_sense`], from ArduPlane's "Controlling Input Throw,
//! Trim and Reversal", <https://ardupilot.org/plane/docs/rc-throw-trim.html>: at
//! `RCn_REVERSED = 0` larger PWM = roll right, **pitch up**, more throttle, yaw right); the
//! stick maps piecewise-linearly onto `trim…max` (positive) and `min…trim` (negative), so
//! asymmetric travel keeps trim at zero deflection, clamped. So a pull-up (negative elevator)
//! is above trim, a push-over below; right roll and right yaw (a **negative** rudder in the
//! model) above trim. `reversed` (`RCn_REVERSED = 1`) flips a channel. Throttle maps the
//! lever 0…1 → `min…max` after clipping to the profile's throttle range (reversed: `max…min`).
//! The PWM ranges, reversal and channel roles are the autopilot's own (`RCn_*`, `RCMAP_*`:
//! [`super::conventions`]).
//!
//! # Unused channels
//! RC_CHANNELS_OVERRIDE channels 1–8: `UINT16_MAX` = leave alone, `0` = hand back to RC;
//! channels 9–18: `0` or `UINT16_MAX` = leave alone, `UINT16_MAX − 1` = hand back. A command
//! leaves every unmapped channel alone; [`rc_release`] hands the mapped ones back.
//!
//! # SET_ATTITUDE_TARGET
//! MAVLink common.xml SET_ATTITUDE_TARGET (82): `q` is "Attitude quaternion (w, x, y, z order,
//! zero-rotation is 1, 0, 0, 0)" from MAV_FRAME_LOCAL_NED to MAV_FRAME_BODY_FRD, so a nose-up
//! pitch θ about body y is `[cos θ/2, 0, sin θ/2, 0]`; `thrust` is "normalized to 0 .. 1";
//! ATTITUDE_TARGET_TYPEMASK bits 1/2/4 ignore the body roll/pitch/yaw rate, 32 THRUST_BODY_SET,
//! 64 THROTTLE_IGNORE, 128 ATTITUDE_IGNORE. ArduPlane (`GCS_MAVLINK_Plane`, SET_ATTITUDE_TARGET
//! in GUIDED) takes `q.get_euler_roll/pitch()` (positive pitch nose up) and `thrust × 100` as
//! the forced throttle %.
//! `q` = [w, x, y, z] of the 3-2-1 attitude (roll, pitch, target heading); `thrust` 0…1 (also
//! in `thrust_body[0]`, what PX4 fixed-wing reads; `THRUST_BODY_SET` is clear so ArduPilot uses
//! `thrust`); `type_mask` = `BODY_YAW_RATE_IGNORE` only: ArduPlane GUIDED uses the rate-ignore
//! bits to choose which Euler angles of `q` it applies, so roll and pitch are applied, yaw is
//! left to the autopilot's coordination, and throttle and attitude are not ignored.

use super::config::{PwmRange, RcMap};
use super::conventions::AttitudeLimits;
use crate::vehicle::channels::{self, Axis};
use shearguard_core::frames::{self, Euler};
use shearguard_core::sim::actuators::Controls;
use shearguard_core::sim::aircraft::{ActuatorProfile, SurfaceLimits};
use shearguard_link::MavMessage;
use shearguard_link::dialect::{
    AttitudeTargetTypemask, RC_CHANNELS_OVERRIDE_DATA, SET_ATTITUDE_TARGET_DATA,
};

/// Channels 1–8: leave alone.
pub const RC_IGNORE_LOW: u16 = u16::MAX;
/// Channels 1–8: hand back to RC.
pub const RC_RELEASE_LOW: u16 = 0;
/// Channels 9–18: leave alone.
pub const RC_IGNORE_HIGH: u16 = 0;
/// Channels 9–18: hand back to RC.
pub const RC_RELEASE_HIGH: u16 = u16::MAX - 1;

/// Where commands go.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Target {
    /// System id.
    pub system: u8,
    /// Component id.
    pub component: u8,
}

/// PWM of a normalised demand `n` in −1…1 (clamped) on `pwm`.
fn pwm_of_normalised(n: f64, pwm: &PwmRange) -> u16 {
    let n = if pwm.reversed { -n } else { n }.clamp(-1.0, 1.0);
    let (trim, lo, hi) = (f64::from(pwm.trim), f64::from(pwm.min), f64::from(pwm.max));
    let us = if n >= 0.0 {
        trim + n * (hi - trim)
    } else {
        trim + n * (trim - lo)
    };
    us.round().clamp(lo, hi) as u16
}

/// A surface deflection (rad) as −1…1 of its travel: positive → `max_rad`, negative →
/// `min_rad`, clamped.
fn normalised_surface(rad: f64, lim: &SurfaceLimits) -> f64 {
    if rad >= 0.0 {
        if lim.max_rad > 0.0 {
            (rad / lim.max_rad).min(1.0)
        } else {
            0.0
        }
    } else if lim.min_rad < 0.0 {
        -(rad / lim.min_rad).min(1.0)
    } else {
        0.0
    }
}

/// PWM of a deflection `rad` of the surface on `axis` (limits `lim`), in ArduPilot's RC
/// sense ([`channels::rc_sense`]: a pull-up elevator, right aileron, right rudder → above
/// trim at `reversed = false`).
pub fn surface_pwm(axis: Axis, rad: f64, lim: &SurfaceLimits, pwm: &PwmRange) -> u16 {
    pwm_of_normalised(channels::rc_sense(axis) * normalised_surface(rad, lim), pwm)
}

/// PWM of a throttle lever position (clipped to the profile range, then 0…1 → min…max).
pub fn throttle_pwm(throttle: f64, profile: &ActuatorProfile, pwm: &PwmRange) -> u16 {
    let t = throttle
        .clamp(profile.throttle_min, profile.throttle_max)
        .clamp(0.0, 1.0);
    let t = if pwm.reversed { 1.0 - t } else { t };
    let (lo, hi) = (f64::from(pwm.min), f64::from(pwm.max));
    (lo + t * (hi - lo)).round().clamp(lo, hi) as u16
}

fn set_channel(m: &mut RC_CHANNELS_OVERRIDE_DATA, channel: u8, v: u16) {
    let slot = match channel {
        1 => &mut m.chan1_raw,
        2 => &mut m.chan2_raw,
        3 => &mut m.chan3_raw,
        4 => &mut m.chan4_raw,
        5 => &mut m.chan5_raw,
        6 => &mut m.chan6_raw,
        7 => &mut m.chan7_raw,
        8 => &mut m.chan8_raw,
        9 => &mut m.chan9_raw,
        10 => &mut m.chan10_raw,
        11 => &mut m.chan11_raw,
        12 => &mut m.chan12_raw,
        13 => &mut m.chan13_raw,
        14 => &mut m.chan14_raw,
        15 => &mut m.chan15_raw,
        16 => &mut m.chan16_raw,
        17 => &mut m.chan17_raw,
        18 => &mut m.chan18_raw,
        _ => return,
    };
    *slot = v;
}

/// The value of a 1-based channel of an override.
pub fn channel(m: &RC_CHANNELS_OVERRIDE_DATA, channel: u8) -> Option<u16> {
    Some(match channel {
        1 => m.chan1_raw,
        2 => m.chan2_raw,
        3 => m.chan3_raw,
        4 => m.chan4_raw,
        5 => m.chan5_raw,
        6 => m.chan6_raw,
        7 => m.chan7_raw,
        8 => m.chan8_raw,
        9 => m.chan9_raw,
        10 => m.chan10_raw,
        11 => m.chan11_raw,
        12 => m.chan12_raw,
        13 => m.chan13_raw,
        14 => m.chan14_raw,
        15 => m.chan15_raw,
        16 => m.chan16_raw,
        17 => m.chan17_raw,
        18 => m.chan18_raw,
        _ => return None,
    })
}

/// An override that leaves every channel alone.
fn all_ignored(target: Target) -> RC_CHANNELS_OVERRIDE_DATA {
    let mut m = RC_CHANNELS_OVERRIDE_DATA {
        target_system: target.system,
        target_component: target.component,
        ..Default::default()
    };
    for ch in 1..=18 {
        set_channel(
            &mut m,
            ch,
            if ch <= 8 {
                RC_IGNORE_LOW
            } else {
                RC_IGNORE_HIGH
            },
        );
    }
    m
}

/// RC_CHANNELS_OVERRIDE for `c`, or `None` if any control is non-finite.
pub fn rc_override(
    c: &Controls,
    map: &RcMap,
    profile: &ActuatorProfile,
    target: Target,
) -> Option<MavMessage> {
    if ![c.throttle, c.elevator_rad, c.aileron_rad, c.rudder_rad]
        .iter()
        .all(|v| v.is_finite())
    {
        return None;
    }
    let mut m = all_ignored(target);
    set_channel(
        &mut m,
        map.aileron.channel,
        surface_pwm(
            Axis::Aileron,
            c.aileron_rad,
            &profile.aileron,
            &map.aileron.pwm,
        ),
    );
    set_channel(
        &mut m,
        map.elevator.channel,
        surface_pwm(
            Axis::Elevator,
            c.elevator_rad,
            &profile.elevator,
            &map.elevator.pwm,
        ),
    );
    set_channel(
        &mut m,
        map.rudder.channel,
        surface_pwm(Axis::Rudder, c.rudder_rad, &profile.rudder, &map.rudder.pwm),
    );
    set_channel(
        &mut m,
        map.throttle.channel,
        throttle_pwm(c.throttle, profile, &map.throttle.pwm),
    );
    Some(MavMessage::RC_CHANNELS_OVERRIDE(m))
}

/// An FBWA stick as −1…1 of a demanded attitude: ArduPlane `ModeFBWA::update` scales a
/// positive stick by the positive limit and a negative one by the magnitude of the negative
/// limit (`lo_rad` < 0 < `hi_rad`), clamped.
pub fn fbwa_stick(demand_rad: f64, lo_rad: f64, hi_rad: f64) -> f64 {
    if demand_rad >= 0.0 {
        (demand_rad / hi_rad).min(1.0)
    } else {
        -(demand_rad / lo_rad).min(1.0)
    }
}

/// RC_CHANNELS_OVERRIDE for FBWA: the sticks as pitch and roll *demands* (`pitch_rad` nose
/// up, `roll_rad` right wing down) scaled by the autopilot's attitude limits
/// ([`AttitudeLimits`]: a full stick demands the limit), the rudder centred (ArduPlane
/// coordinates the turn), the throttle direct. `None` for a non-finite input.
pub fn fbwa_override(
    pitch_rad: f64,
    roll_rad: f64,
    throttle: f64,
    lim: &AttitudeLimits,
    map: &RcMap,
    profile: &ActuatorProfile,
    target: Target,
) -> Option<MavMessage> {
    if ![pitch_rad, roll_rad, throttle]
        .iter()
        .all(|v| v.is_finite())
    {
        return None;
    }
    let mut m = all_ignored(target);
    // ArduPilot's RC sense: larger PWM = pitch up, roll right (at RCn_REVERSED = 0).
    let pitch = fbwa_stick(pitch_rad, lim.pitch_min_rad, lim.pitch_max_rad);
    let roll = fbwa_stick(roll_rad, -lim.roll_rad, lim.roll_rad);
    set_channel(
        &mut m,
        map.elevator.channel,
        pwm_of_normalised(pitch, &map.elevator.pwm),
    );
    set_channel(
        &mut m,
        map.aileron.channel,
        pwm_of_normalised(roll, &map.aileron.pwm),
    );
    set_channel(
        &mut m,
        map.rudder.channel,
        pwm_of_normalised(0.0, &map.rudder.pwm),
    );
    set_channel(
        &mut m,
        map.throttle.channel,
        throttle_pwm(throttle, profile, &map.throttle.pwm),
    );
    Some(MavMessage::RC_CHANNELS_OVERRIDE(m))
}

/// The mapped channels' values of an override (aileron, elevator, throttle, rudder), µs.
pub fn mapped_values(m: &RC_CHANNELS_OVERRIDE_DATA, map: &RcMap) -> [Option<u16>; 4] {
    [
        map.aileron.channel,
        map.elevator.channel,
        map.throttle.channel,
        map.rudder.channel,
    ]
    .map(|c| channel(m, c))
}

/// RC_CHANNELS_OVERRIDE handing the mapped channels back to RC (the rest left alone).
pub fn rc_release(map: &RcMap, target: Target) -> MavMessage {
    let mut m = all_ignored(target);
    for ch in [
        map.aileron.channel,
        map.elevator.channel,
        map.throttle.channel,
        map.rudder.channel,
    ] {
        set_channel(
            &mut m,
            ch,
            if ch <= 8 {
                RC_RELEASE_LOW
            } else {
                RC_RELEASE_HIGH
            },
        );
    }
    MavMessage::RC_CHANNELS_OVERRIDE(m)
}

/// The quaternion [w, x, y, z] of a 3-2-1 attitude.
pub fn attitude_quaternion(roll_rad: f64, pitch_rad: f64, yaw_rad: f64) -> [f64; 4] {
    let q = frames::ned_from_body(Euler {
        roll_rad,
        pitch_rad,
        yaw_rad,
    });
    [q.w, q.i, q.j, q.k]
}

/// The `type_mask` of [`attitude_target`].
pub fn attitude_type_mask() -> AttitudeTargetTypemask {
    AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE
}

/// SET_ATTITUDE_TARGET for a pitch/roll target at heading `yaw_rad` with `thrust` (0…1,
/// clamped), or `None` if any input is non-finite or the pitch/roll are beyond ±90°/±180°.
pub fn attitude_target(
    pitch_rad: f64,
    roll_rad: f64,
    yaw_rad: f64,
    thrust: f64,
    time_boot_ms: u32,
    target: Target,
) -> Option<MavMessage> {
    if ![pitch_rad, roll_rad, yaw_rad, thrust]
        .iter()
        .all(|v| v.is_finite())
        || pitch_rad.abs() >= std::f64::consts::FRAC_PI_2
        || roll_rad.abs() > std::f64::consts::PI
    {
        return None;
    }
    let q = attitude_quaternion(roll_rad, pitch_rad, yaw_rad);
    let thrust = thrust.clamp(0.0, 1.0) as f32;
    Some(MavMessage::SET_ATTITUDE_TARGET(SET_ATTITUDE_TARGET_DATA {
        time_boot_ms,
        q: q.map(|v| v as f32),
        body_roll_rate: 0.0,
        body_pitch_rate: 0.0,
        body_yaw_rate: 0.0,
        thrust,
        target_system: target.system,
        target_component: target.component,
        type_mask: attitude_type_mask(),
        thrust_body: [thrust, 0.0, 0.0],
    }))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::daemon::config::RcChannel;
    use shearguard_core::sim::aircraft::Aircraft;

    /// The autopilot (system 1, component 1).
    pub(crate) const T: Target = Target {
        system: 1,
        component: 1,
    };

    /// Channels 1–4, 1000/1500/2000 µs, none reversed.
    pub(crate) fn map() -> RcMap {
        let ch = |channel| RcChannel {
            channel,
            pwm: PwmRange::default(),
        };
        RcMap {
            aileron: ch(1),
            elevator: ch(2),
            throttle: ch(3),
            rudder: ch(4),
        }
    }

    /// The embedded 737-800's paper profile.
    pub(crate) fn profile() -> ActuatorProfile {
        Aircraft::b737_800("paper").unwrap().profile
    }

    fn data(m: MavMessage) -> RC_CHANNELS_OVERRIDE_DATA {
        match m {
            MavMessage::RC_CHANNELS_OVERRIDE(d) => d,
            other => panic!("{other:?}"),
        }
    }

    fn controls(t: f64, e: f64, a: f64, r: f64) -> Controls {
        Controls {
            throttle: t,
            elevator_rad: e,
            aileron_rad: a,
            rudder_rad: r,
        }
    }

    #[test]
    fn pwm_at_limits_trim_centre_and_clamped() {
        let p = profile();
        let m = map();
        let (e, a, r) = (p.elevator.max_rad, p.aileron.max_rad, p.rudder.max_rad);
        // Centre (zero deflection) and idle.
        let d = data(rc_override(&controls(p.throttle_min, 0.0, 0.0, 0.0), &m, &p, T).unwrap());
        assert_eq!((d.chan1_raw, d.chan2_raw, d.chan4_raw), (1500, 1500, 1500));
        assert_eq!(d.chan3_raw, 1100, "throttle 0.1 of 1000..2000");
        // Positive limits: aileron right above trim; elevator nose-down (push) and rudder
        // nose-left below (ArduPilot: larger PWM = pitch up, yaw right).
        let d = data(rc_override(&controls(1.0, e, a, r), &m, &p, T).unwrap());
        assert_eq!(
            (d.chan1_raw, d.chan2_raw, d.chan3_raw, d.chan4_raw),
            (2000, 1000, 2000, 1000)
        );
        // Negative limits: a full pull-up is the top of channel 2.
        let (e, a, r) = (p.elevator.min_rad, p.aileron.min_rad, p.rudder.min_rad);
        let d = data(rc_override(&controls(0.55, e, a, r), &m, &p, T).unwrap());
        assert_eq!(
            (d.chan1_raw, d.chan2_raw, d.chan3_raw, d.chan4_raw),
            (1000, 2000, 1550, 2000)
        );
        // Half travel.
        let d = data(
            rc_override(
                &controls(0.5, p.elevator.max_rad / 2.0, p.aileron.min_rad / 2.0, 0.0),
                &m,
                &p,
                T,
            )
            .unwrap(),
        );
        assert_eq!((d.chan1_raw, d.chan2_raw), (1250, 1250));
        // Clamped beyond the limits.
        let d = data(rc_override(&controls(7.0, 3.0, -3.0, 3.0), &m, &p, T).unwrap());
        assert_eq!(
            (d.chan1_raw, d.chan2_raw, d.chan3_raw, d.chan4_raw),
            (1000, 1000, 2000, 1000)
        );
        let d = data(rc_override(&controls(-7.0, -3.0, 3.0, -3.0), &m, &p, T).unwrap());
        assert_eq!(
            (d.chan1_raw, d.chan2_raw, d.chan3_raw, d.chan4_raw),
            (2000, 2000, 1100, 2000)
        );
        // Unmapped channels left alone; target set.
        assert_eq!((d.chan5_raw, d.chan8_raw), (u16::MAX, u16::MAX));
        assert_eq!((d.chan9_raw, d.chan18_raw), (0, 0));
        assert_eq!((d.target_system, d.target_component), (1, 1));
        // Asymmetric PWM and reversal.
        let mut m2 = m;
        m2.elevator = RcChannel {
            channel: 10,
            pwm: PwmRange {
                min: 1100,
                trim: 1450,
                max: 1900,
                reversed: true,
            },
        };
        // Reversed: the push-over (positive elevator) goes to the top of the channel.
        let d =
            data(rc_override(&controls(1.0, p.elevator.max_rad, 0.0, 0.0), &m2, &p, T).unwrap());
        assert_eq!(d.chan10_raw, 1900);
        assert_eq!(d.chan2_raw, u16::MAX);
        let d = data(rc_override(&controls(1.0, 0.0, 0.0, 0.0), &m2, &p, T).unwrap());
        assert_eq!(d.chan10_raw, 1450);
    }

    #[test]
    fn non_finite_gives_no_command() {
        let p = profile();
        for c in [
            controls(f64::NAN, 0.0, 0.0, 0.0),
            controls(1.0, f64::INFINITY, 0.0, 0.0),
            controls(1.0, 0.0, f64::NAN, 0.0),
            controls(1.0, 0.0, 0.0, f64::NEG_INFINITY),
        ] {
            assert!(rc_override(&c, &map(), &p, T).is_none(), "{c:?}");
        }
        assert!(attitude_target(f64::NAN, 0.0, 0.0, 1.0, 0, T).is_none());
        assert!(attitude_target(0.2, 0.0, 0.0, f64::NAN, 0, T).is_none());
        assert!(attitude_target(0.2, 0.0, f64::INFINITY, 1.0, 0, T).is_none());
        assert!(attitude_target(2.0, 0.0, 0.0, 1.0, 0, T).is_none());
    }

    #[test]
    fn release_hands_mapped_channels_back() {
        let mut m = map();
        m.rudder.channel = 12;
        let d = data(rc_release(&m, T));
        assert_eq!((d.chan1_raw, d.chan2_raw, d.chan3_raw), (0, 0, 0));
        assert_eq!(d.chan12_raw, u16::MAX - 1);
        assert_eq!((d.chan4_raw, d.chan11_raw), (u16::MAX, 0));
    }

    #[test]
    fn attitude_target_quaternion_closed_form() {
        let th = 15f64.to_radians();
        let MavMessage::SET_ATTITUDE_TARGET(d) =
            attitude_target(th, 0.0, 0.0, 1.0, 1234, T).unwrap()
        else {
            panic!()
        };
        let expect = [(th / 2.0).cos(), 0.0, (th / 2.0).sin(), 0.0];
        for (a, b) in d.q.iter().zip(expect) {
            assert!((f64::from(*a) - b).abs() < 1e-7, "{:?} vs {expect:?}", d.q);
        }
        assert_eq!(d.thrust, 1.0);
        assert_eq!(d.thrust_body, [1.0, 0.0, 0.0]);
        assert_eq!(d.time_boot_ms, 1234);
        assert_eq!(d.type_mask.bits(), 4);
        assert_eq!((d.target_system, d.target_component), (1, 1));
        // Thrust is clamped; with a heading the quaternion is q_z(ψ)·q_y(θ).
        let psi = 0.7;
        let MavMessage::SET_ATTITUDE_TARGET(d) = attitude_target(th, 0.0, psi, 1.7, 0, T).unwrap()
        else {
            panic!()
        };
        assert_eq!(d.thrust, 1.0);
        let (c, s, cp, sp) = (
            (th / 2.0).cos(),
            (th / 2.0).sin(),
            (psi / 2.0).cos(),
            (psi / 2.0).sin(),
        );
        let expect = [cp * c, -sp * s, cp * s, sp * c];
        for (a, b) in d.q.iter().zip(expect) {
            assert!((f64::from(*a) - b).abs() < 1e-7, "{:?} vs {expect:?}", d.q);
        }
    }

    /// ArduPlane SITL (PTCH_LIM_MAX_DEG 25, PTCH_LIM_MIN_DEG −20): ch2 1800 µs held gave
    /// +14.5°, 1200 µs −11.3° (measured by the reporter); the limits predict +15 / −12.
    #[test]
    fn fbwa_sticks_scale_by_the_autopilots_limits() {
        let lim = AttitudeLimits {
            pitch_max_rad: 25f64.to_radians(),
            pitch_min_rad: -20f64.to_radians(),
            roll_rad: 65f64.to_radians(),
        };
        let prof = profile();
        // ArduPlane's stock throttle channel: RC3_TRIM = RC3_MIN.
        let mut map = map();
        map.throttle.pwm.trim = map.throttle.pwm.min;
        let get = |p: f64, r: f64, thr: f64| {
            let Some(MavMessage::RC_CHANNELS_OVERRIDE(m)) =
                fbwa_override(p.to_radians(), r.to_radians(), thr, &lim, &map, &prof, T)
            else {
                panic!()
            };
            mapped_values(&m, &map)
        };
        assert_eq!(get(15.0, 0.0, 1.0)[1], Some(1800));
        assert_eq!(get(-12.0, 0.0, 1.0)[1], Some(1200));
        assert_eq!(get(0.0, 0.0, 1.0)[1], Some(1500));
        // Beyond the limit: the stick's end, never past it.
        assert_eq!(get(40.0, 0.0, 1.0)[1], Some(2000));
        // Right roll above trim; rudder centred; throttle direct (full → max).
        let v = get(0.0, 32.5, 1.0);
        assert_eq!(v[0], Some(1750));
        assert_eq!(v[3], Some(1500));
        assert_eq!(v[2], Some(2000));
        assert!(fbwa_override(f64::NAN, 0.0, 1.0, &lim, &map, &prof, T).is_none());
    }
}

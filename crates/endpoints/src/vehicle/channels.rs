//! RC channel map, ArduPilot's RC input convention, and PWM ↔ actuator mapping (pure).
//!
//! # The convention (the one place its signs are written)
//! ArduPilot's documentation, "Controlling Input Throw, Trim and Reversal" (ArduPlane docs,
//! <https://ardupilot.org/plane/docs/rc-throw-trim.html>, table "Meaning of Reversed"), for
//! `RCn_REVERSED = 0`: roll — larger PWM rolls right; **pitch — larger PWM pitches up**;
//! throttle — larger PWM is more throttle; yaw — larger PWM yaws right (`RCn_REVERSED = 1`
//! flips each). RC_CHANNELS_OVERRIDE replaces those pilot inputs. [`rc_sense`] takes this
//! crate's controls (docs/physics.md#frames-units-and-sign-conventions: positive aileron rolls right; positive elevator is trailing
//! edge down, nose down; positive rudder is trailing edge left, nose left) to that sense, and
//! both the daemon's output (`daemon::direct`) and this endpoint's input use it.
//!
//! # PWM
//! Each channel has ArduPilot's `RCn_MIN`, `RCn_TRIM`, `RCn_MAX`, `RCn_REVERSED`
//! ([`RcInput`]; ArduPilot's defaults 1100 / 1500 / 1900 / 0, `RC_Channel.cpp`). A surface
//! stick is `(pwm − trim)/(trim − min)` below trim and `(pwm − trim)/(max − trim)` above,
//! clamped to ±1 (so an asymmetric travel keeps trim at neutral); the throttle lever is
//! `(pwm − min)/(max − min)` clamped to 0…1; `REVERSED = 1` negates the stick (throttle:
//! `1 − lever`). Values outside [`PWM_ACCEPT_MIN`]–[`PWM_ACCEPT_MAX`] are refused
//! ([`ChannelValue::Refused`]), never clamped.
//!
//! Special values (MAVLink spec, RC_CHANNELS_OVERRIDE; ArduPilot treats them alike):
//! channels 1–8: `UINT16_MAX` = ignore this field, 0 = release the channel back to RC (here:
//! to the scenario's controller); channels 9–18: 0 and `UINT16_MAX` = ignore,
//! `UINT16_MAX − 1` = release.

use shearguard_core::sim::aircraft::{ActuatorProfile, SurfaceLimits};

/// One control axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Axis {
    /// Throttle lever.
    Throttle,
    /// Elevator.
    Elevator,
    /// Aileron.
    Aileron,
    /// Rudder.
    Rudder,
}

impl Axis {
    /// All axes, in the order of [`AxisValues`].
    pub const ALL: [Axis; 4] = [Axis::Throttle, Axis::Elevator, Axis::Aileron, Axis::Rudder];

    /// Index into per-axis arrays.
    pub fn index(self) -> usize {
        match self {
            Axis::Throttle => 0,
            Axis::Elevator => 1,
            Axis::Aileron => 2,
            Axis::Rudder => 3,
        }
    }
}

/// A per-axis value (throttle, elevator, aileron, rudder).
pub type AxisValues<T> = [T; 4];

/// The sign from this crate's control on `axis` to ArduPilot's RC sense at `RCn_REVERSED = 0`
/// (+1: a positive control is a larger PWM). From "Controlling Input Throw, Trim and Reversal"
/// (<https://ardupilot.org/plane/docs/rc-throw-trim.html>): larger PWM = roll right (positive
/// aileron: +1), pitch up (a pull is a **negative** elevator here: −1), more throttle (+1),
/// yaw right (nose right is a **negative** rudder here: −1).
pub const fn rc_sense(axis: Axis) -> f64 {
    match axis {
        Axis::Aileron | Axis::Throttle => 1.0,
        Axis::Elevator | Axis::Rudder => -1.0,
    }
}

/// One RC input channel's calibration: ArduPilot's `RCn_MIN`, `RCn_TRIM`, `RCn_MAX`,
/// `RCn_REVERSED`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RcInput {
    /// `RCn_MIN`, µs.
    pub min: u16,
    /// `RCn_TRIM`, µs.
    pub trim: u16,
    /// `RCn_MAX`, µs.
    pub max: u16,
    /// `RCn_REVERSED`.
    pub reversed: bool,
}

impl Default for RcInput {
    /// ArduPilot's defaults (`RC_Channel.cpp`: MIN 1100, TRIM 1500, MAX 1900, REVERSED 0).
    fn default() -> Self {
        Self {
            min: 1100,
            trim: 1500,
            max: 1900,
            reversed: false,
        }
    }
}

impl RcInput {
    /// A surface stick −1…1 in ArduPilot's sense (+1 = roll right / pitch up / yaw right).
    pub fn stick(&self, pwm: u16) -> f64 {
        let (p, t) = (f64::from(pwm), f64::from(self.trim));
        let s = if p >= t {
            let span = f64::from(self.max) - t;
            if span > 0.0 { (p - t) / span } else { 0.0 }
        } else {
            let span = t - f64::from(self.min);
            if span > 0.0 { (p - t) / span } else { 0.0 }
        }
        .clamp(-1.0, 1.0);
        if self.reversed { -s } else { s }
    }

    /// A throttle lever 0…1 (+ = more throttle).
    pub fn lever(&self, pwm: u16) -> f64 {
        let span = f64::from(self.max) - f64::from(self.min);
        let f = if span > 0.0 {
            ((f64::from(pwm) - f64::from(self.min)) / span).clamp(0.0, 1.0)
        } else {
            0.0
        };
        if self.reversed { 1.0 - f } else { f }
    }
}

/// A bad channel map.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ChannelMapError {
    /// Not `AXIS=N,...`.
    #[error(
        "channel map `{spec}`: {reason} (expected e.g. `aileron=1,elevator=2,throttle=3,rudder=4`)"
    )]
    Syntax {
        /// The spec.
        spec: String,
        /// What is wrong.
        reason: String,
    },
}

/// Lowest PWM accepted, µs.
pub const PWM_ACCEPT_MIN: u16 = 800;
/// Highest PWM accepted, µs.
pub const PWM_ACCEPT_MAX: u16 = 2200;

/// What one RC_CHANNELS_OVERRIDE field says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChannelValue {
    /// A PWM in the accepted range, µs.
    Pwm(u16),
    /// Leave the axis as it is.
    Ignore,
    /// Hand the axis back (to the scenario's controller).
    Release,
    /// A value outside the accepted range: refused (the axis is left as it is).
    Refused(u16),
}

/// Classify the value of channel `ch` (1-based).
pub fn classify(ch: u8, v: u16) -> ChannelValue {
    match (ch <= 8, v) {
        (true, u16::MAX) | (false, 0 | u16::MAX) => ChannelValue::Ignore,
        (true, 0) => ChannelValue::Release,
        (false, 65_534) => ChannelValue::Release,
        (_, v) if (PWM_ACCEPT_MIN..=PWM_ACCEPT_MAX).contains(&v) => ChannelValue::Pwm(v),
        (_, v) => ChannelValue::Refused(v),
    }
}

/// Which RC channel (1–18) drives which axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChannelMap {
    /// Channel numbers (1-based) for throttle, elevator, aileron, rudder.
    pub channels: AxisValues<u8>,
}

impl Default for ChannelMap {
    /// ArduPilot's RCMAP defaults: ch1 aileron (roll), ch2 elevator (pitch), ch3 throttle,
    /// ch4 rudder (yaw).
    fn default() -> Self {
        Self {
            channels: [3, 2, 1, 4],
        }
    }
}

impl ChannelMap {
    /// Parse `aileron=1,elevator=2,throttle=3,rudder=4` (any order; axes left out keep their
    /// default channel; channels 1–18, each used once).
    ///
    /// # Errors
    /// [`ChannelMapError`] naming the spec.
    pub fn parse(spec: &str) -> Result<Self, ChannelMapError> {
        let bad = |reason: String| ChannelMapError::Syntax {
            spec: spec.to_string(),
            reason,
        };
        let mut map = Self::default();
        for part in spec.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (name, ch) = part
                .split_once('=')
                .ok_or_else(|| bad(format!("`{part}` is not AXIS=CHANNEL")))?;
            let axis = match name.trim() {
                "throttle" => Axis::Throttle,
                "elevator" | "pitch" => Axis::Elevator,
                "aileron" | "roll" => Axis::Aileron,
                "rudder" | "yaw" => Axis::Rudder,
                other => return Err(bad(format!("unknown axis `{other}`"))),
            };
            let n: u8 = ch
                .trim()
                .parse()
                .ok()
                .filter(|n| (1..=18).contains(n))
                .ok_or_else(|| bad(format!("channel `{ch}` is not 1..18")))?;
            map.channels[axis.index()] = n;
        }
        for i in 0..4 {
            for j in i + 1..4 {
                if map.channels[i] == map.channels[j] {
                    return Err(bad(format!("channel {} used twice", map.channels[i])));
                }
            }
        }
        Ok(map)
    }

    /// The per-axis values of an RC_CHANNELS_OVERRIDE (`raw[k]` = channel k + 1).
    pub fn select(&self, raw: &[u16; 18]) -> AxisValues<ChannelValue> {
        self.channels
            .map(|ch| classify(ch, raw[usize::from(ch) - 1]))
    }
}

/// A normalised stick −1…1 (clamped) onto a surface's travel: −1 → min, 0 → 0, 1 → max.
pub fn stick_to_surface(stick: f64, limits: &SurfaceLimits) -> f64 {
    let s = stick.clamp(-1.0, 1.0);
    if s >= 0.0 {
        s * limits.max_rad.max(0.0)
    } else {
        -s * limits.min_rad.min(0.0)
    }
}

/// A 0…1 lever on the absolute scale (the one VFR_HUD `throttle` reports as lever × 100 and the
/// daemon commands in), clamped to the profile's throttle range: PWM 1000–2000 and thrust 0–1
/// are lever positions, not fractions of the profile's range.
pub fn lever_to_throttle(lever: f64, profile: &ActuatorProfile) -> f64 {
    lever.clamp(profile.throttle_min, profile.throttle_max)
}

/// The actuator command from an RC stick in ArduPilot's sense (−1…1 for the surfaces,
/// 0…1 lever for the throttle; see [`rc_sense`]).
pub fn stick_to_command(axis: Axis, stick: f64, profile: &ActuatorProfile) -> f64 {
    let s = rc_sense(axis) * stick;
    match axis {
        Axis::Throttle => lever_to_throttle(s, profile),
        Axis::Elevator => stick_to_surface(s, &profile.elevator),
        Axis::Aileron => stick_to_surface(s, &profile.aileron),
        Axis::Rudder => stick_to_surface(s, &profile.rudder),
    }
}

/// The actuator command for one axis from a PWM value on a channel calibrated as `input`.
pub fn pwm_to_command(axis: Axis, pwm: u16, input: &RcInput, profile: &ActuatorProfile) -> f64 {
    let stick = match axis {
        Axis::Throttle => input.lever(pwm),
        _ => input.stick(pwm),
    };
    stick_to_command(axis, stick, profile)
}

#[cfg(test)]
mod tests {
    use super::*;
    use shearguard_core::sim::aircraft::EngineModel;

    fn profile() -> ActuatorProfile {
        let s = |min: f64, max: f64| SurfaceLimits {
            min_rad: min,
            max_rad: max,
            rate_radps: 1.0,
        };
        ActuatorProfile {
            name: "test".into(),
            description: String::new(),
            throttle_min: 0.1,
            throttle_max: 1.0,
            engine_model: EngineModel::FirstOrderLag,
            engine_time_constant_s: 1.0,
            elevator: s(-0.4, 0.2),
            aileron: s(-0.3, 0.3),
            rudder: s(-0.5, 0.5),
            stall_alpha_rad: 0.3,
        }
    }

    #[test]
    fn default_map_is_ardupilot_rcmap() {
        let m = ChannelMap::default();
        assert_eq!(m.channels[Axis::Aileron.index()], 1);
        assert_eq!(m.channels[Axis::Elevator.index()], 2);
        assert_eq!(m.channels[Axis::Throttle.index()], 3);
        assert_eq!(m.channels[Axis::Rudder.index()], 4);
        assert_eq!(ChannelMap::parse("").unwrap(), m);
    }

    #[test]
    fn parse_and_refuse() {
        let m = ChannelMap::parse("throttle=5, aileron=9").unwrap();
        assert_eq!(m.channels, [5, 2, 9, 4]);
        assert!(ChannelMap::parse("throttle=0").is_err());
        assert!(ChannelMap::parse("throttle=19").is_err());
        assert!(ChannelMap::parse("flaps=5").is_err());
        assert!(ChannelMap::parse("throttle").is_err());
        let e = ChannelMap::parse("throttle=1").unwrap_err().to_string();
        assert!(e.contains("used twice"), "{e}");
    }

    #[test]
    fn select_follows_the_mavlink_special_values() {
        use ChannelValue::*;
        let m = ChannelMap::parse("rudder=10").unwrap();
        let mut raw = [0u16; 18];
        raw[0] = 1600; // aileron
        raw[1] = u16::MAX; // elevator: ignore
        raw[2] = 2000; // throttle
        raw[9] = u16::MAX - 1; // rudder on ch10: hand back
        assert_eq!(m.select(&raw), [Pwm(2000), Ignore, Pwm(1600), Release]);
        raw[9] = 1500;
        assert_eq!(m.select(&raw)[3], Pwm(1500));
        raw[9] = 0; // ch 9–18: 0 is ignore
        assert_eq!(m.select(&raw)[3], Ignore);
        raw[9] = u16::MAX;
        assert_eq!(m.select(&raw)[3], Ignore);
        raw[0] = 0; // ch 1–8: 0 is release
        assert_eq!(m.select(&raw)[2], Release);
        // Out of range: refused, not clamped; the edges are accepted.
        for (v, want) in [
            (799, Refused(799)),
            (800, Pwm(800)),
            (2200, Pwm(2200)),
            (2201, Refused(2201)),
            (65_534, Refused(65_534)), // special only on ch 9–18
        ] {
            assert_eq!(classify(3, v), want, "{v}");
        }
        assert_eq!(classify(12, 300), Refused(300));
    }

    #[test]
    fn pwm_maps_onto_the_profile_limits() {
        let p = profile();
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        let wide = RcInput {
            min: 1000,
            trim: 1500,
            max: 2000,
            reversed: false,
        };
        let cmd = |axis, pwm| pwm_to_command(axis, pwm, &wide, &p);
        assert!(close(cmd(Axis::Throttle, 1000), 0.1));
        assert!(close(cmd(Axis::Throttle, 2000), 1.0));
        // Absolute lever scale (VFR_HUD throttle = lever × 100), clamped to the range.
        assert!(close(cmd(Axis::Throttle, 1500), 0.5));
        assert!(close(cmd(Axis::Throttle, 1300), 0.3));
        assert!(close(cmd(Axis::Throttle, 1050), 0.1));
        assert!(close(cmd(Axis::Throttle, 900), 0.1));
        assert!(close(cmd(Axis::Throttle, 2400), 1.0));
        // Asymmetric elevator: trim is neutral, the ends reach the limits; larger PWM is
        // pitch up (ArduPilot), i.e. the negative (trailing edge up) limit.
        assert!(close(cmd(Axis::Elevator, 2000), -0.4));
        assert!(close(cmd(Axis::Elevator, 1500), 0.0));
        assert!(close(cmd(Axis::Elevator, 1000), 0.2));
        assert!(close(cmd(Axis::Elevator, 1750), -0.2));
        assert!(close(cmd(Axis::Aileron, 2000), 0.3));
        // Larger PWM is yaw right, nose right: negative rudder in this crate.
        assert!(close(cmd(Axis::Rudder, 2000), -0.5));
        assert!(close(cmd(Axis::Rudder, 1000), 0.5));
        // ArduPilot's default calibration 1100/1500/1900, and REVERSED = 1.
        let d = RcInput::default();
        assert!(close(pwm_to_command(Axis::Elevator, 1900, &d, &p), -0.4));
        assert!(close(pwm_to_command(Axis::Elevator, 1100, &d, &p), 0.2));
        assert!(close(pwm_to_command(Axis::Throttle, 1100, &d, &p), 0.1));
        assert!(close(pwm_to_command(Axis::Throttle, 1900, &d, &p), 1.0));
        let r = RcInput {
            reversed: true,
            ..d
        };
        assert!(close(pwm_to_command(Axis::Elevator, 1900, &r, &p), 0.2));
        assert!(close(pwm_to_command(Axis::Throttle, 1900, &r, &p), 0.1));
    }
}

//! RC channel map and PWM ↔ actuator mapping (pure).
//!
//! PWM 1000–2000 µs covers the actuator profile's travel: throttle 1000 → `throttle_min`,
//! 2000 → `throttle_max` (linear); a surface 1000 → its minimum, 1500 → 0 rad, 2000 → its
//! maximum (piecewise linear, so an asymmetric travel keeps 1500 at neutral). Values in
//! 800–1000 and 2000–2200 saturate at the ends; values outside [`PWM_ACCEPT_MIN`]–
//! [`PWM_ACCEPT_MAX`] are refused ([`ChannelValue::Refused`]), never clamped.
//!
//! Special values (MAVLink spec, RC_CHANNELS_OVERRIDE; ArduPilot treats them alike):
//! channels 1–8: `UINT16_MAX` = ignore this field, 0 = release the channel back to RC (here:
//! to the scenario's controller); channels 9–18: 0 and `UINT16_MAX` = ignore,
//! `UINT16_MAX − 1` = release.
//!
//! Directions (RC convention → this crate's signs, DESIGN.md): aileron PWM > 1500 rolls right
//! (positive aileron); elevator PWM > 1500 is stick forward, nose down (positive elevator,
//! trailing edge down); rudder PWM > 1500 is right pedal, nose right (negative rudder, whose
//! positive is trailing edge left).

use crate::sim::aircraft::{ActuatorProfile, SurfaceLimits};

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

/// PWM clamped to 1000–2000, as a fraction 0…1.
pub fn pwm_fraction(pwm: u16) -> f64 {
    (f64::from(pwm.clamp(1000, 2000)) - 1000.0) / 1000.0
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

/// The actuator command for one axis from a PWM value.
pub fn pwm_to_command(axis: Axis, pwm: u16, profile: &ActuatorProfile) -> f64 {
    let f = pwm_fraction(pwm);
    let stick = 2.0 * f - 1.0;
    match axis {
        Axis::Throttle => lever_to_throttle(f, profile),
        Axis::Elevator => stick_to_surface(stick, &profile.elevator),
        Axis::Aileron => stick_to_surface(stick, &profile.aileron),
        Axis::Rudder => stick_to_surface(-stick, &profile.rudder),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::aircraft::EngineModel;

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
        assert!(close(pwm_to_command(Axis::Throttle, 1000, &p), 0.1));
        assert!(close(pwm_to_command(Axis::Throttle, 2000, &p), 1.0));
        // Absolute lever scale (VFR_HUD throttle = lever × 100), clamped to the range.
        assert!(close(pwm_to_command(Axis::Throttle, 1500, &p), 0.5));
        assert!(close(pwm_to_command(Axis::Throttle, 1300, &p), 0.3));
        assert!(close(pwm_to_command(Axis::Throttle, 1050, &p), 0.1));
        assert!(close(pwm_to_command(Axis::Throttle, 900, &p), 0.1));
        assert!(close(pwm_to_command(Axis::Throttle, 2400, &p), 1.0));
        // Asymmetric elevator: 1500 is neutral, the ends reach the limits.
        assert!(close(pwm_to_command(Axis::Elevator, 1000, &p), -0.4));
        assert!(close(pwm_to_command(Axis::Elevator, 1500, &p), 0.0));
        assert!(close(pwm_to_command(Axis::Elevator, 2000, &p), 0.2));
        assert!(close(pwm_to_command(Axis::Elevator, 1250, &p), -0.2));
        assert!(close(pwm_to_command(Axis::Aileron, 2000, &p), 0.3));
        // Right pedal (high PWM) is nose right: negative rudder in this crate.
        assert!(close(pwm_to_command(Axis::Rudder, 2000, &p), -0.5));
        assert!(close(pwm_to_command(Axis::Rudder, 1000, &p), 0.5));
    }
}

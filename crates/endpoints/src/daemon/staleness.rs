//! Which telemetry samples guidance needs, and whether they are fresh: each must exist, have
//! been received at most the staleness limit before `now_s` (and not more than that after it:
//! a clock jump), and hold finite values.

use shearguard_link::convert::{
    AirData, AoaSsa, Attitude, GlobalPosition, Telemetry, WindEstimate,
};
use std::fmt;

/// A sample guidance needs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sample {
    /// ATTITUDE.
    Attitude,
    /// VFR_HUD.
    AirData,
    /// GLOBAL_POSITION_INT.
    GlobalPosition,
    /// AOA_SSA.
    AoaSsa,
    /// WIND.
    Wind,
}

impl Sample {
    /// Upper-case name for advisories.
    pub fn label(self) -> &'static str {
        match self {
            Self::Attitude => "ATTITUDE",
            Self::AirData => "AIR DATA",
            Self::GlobalPosition => "POSITION",
            Self::AoaSsa => "AOA",
            Self::Wind => "WIND",
        }
    }
}

/// Why guidance cannot run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Degradation {
    /// The local clock is not finite.
    Clock,
    /// Never received.
    Missing(Sample),
    /// Too old (or from the future).
    Stale {
        /// Which.
        sample: Sample,
        /// `now − received`, s.
        age_s: f64,
    },
    /// A non-finite value.
    NonFinite(Sample),
}

impl fmt::Display for Degradation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Clock => write!(f, "CLOCK INVALID"),
            Self::Missing(s) => write!(f, "NO {}", s.label()),
            Self::Stale { sample, age_s } => write!(f, "STALE {} {age_s:.1} S", sample.label()),
            Self::NonFinite(s) => write!(f, "INVALID {}", s.label()),
        }
    }
}

/// The fresh samples.
#[derive(Debug, Clone, Copy)]
pub struct Fresh<'a> {
    /// ATTITUDE.
    pub attitude: &'a Attitude,
    /// VFR_HUD.
    pub air: &'a AirData,
    /// GLOBAL_POSITION_INT.
    pub position: &'a GlobalPosition,
    /// AOA_SSA.
    pub aoa: &'a AoaSsa,
    /// WIND.
    pub wind: &'a WindEstimate,
}

fn fresh<T>(
    s: Option<&T>,
    which: Sample,
    now_s: f64,
    limit_s: f64,
    received: impl Fn(&T) -> f64,
    values: impl Fn(&T) -> Vec<f64>,
) -> Result<&T, Degradation> {
    let s = s.ok_or(Degradation::Missing(which))?;
    let age_s = now_s - received(s);
    // NaN ages are stale too.
    let within = age_s.abs() <= limit_s;
    if !within {
        return Err(Degradation::Stale {
            sample: which,
            age_s,
        });
    }
    if values(s).iter().all(|v| v.is_finite()) {
        Ok(s)
    } else {
        Err(Degradation::NonFinite(which))
    }
}

/// Every needed sample, if each is fresh and finite at `now_s` (s) within `limit_s` (s).
///
/// # Errors
/// The first [`Degradation`] found, in the order attitude, air data, position, α, wind.
pub fn check(tel: &Telemetry, now_s: f64, limit_s: f64) -> Result<Fresh<'_>, Degradation> {
    check_with(tel, now_s, limit_s, limit_s)
}

/// As [`check`], with its own limit `wind_limit_s` (s) for WIND, a slow estimate that
/// autopilots stream at 1–2 Hz (ArduPlane's EXTRA3 group).
///
/// # Errors
/// The first [`Degradation`] found, in the order attitude, air data, position, α, wind.
pub fn check_with(
    tel: &Telemetry,
    now_s: f64,
    limit_s: f64,
    wind_limit_s: f64,
) -> Result<Fresh<'_>, Degradation> {
    if !now_s.is_finite() {
        return Err(Degradation::Clock);
    }
    let attitude = fresh(
        tel.attitude.as_ref(),
        Sample::Attitude,
        now_s,
        limit_s,
        |a| a.received_s,
        |a| {
            vec![
                a.euler.roll_rad,
                a.euler.pitch_rad,
                a.euler.yaw_rad,
                a.omega_body_radps.x,
                a.omega_body_radps.y,
                a.omega_body_radps.z,
            ]
        },
    )?;
    let air = fresh(
        tel.air_data.as_ref(),
        Sample::AirData,
        now_s,
        limit_s,
        |a| a.received_s,
        |a| {
            vec![
                a.airspeed_eas_mps,
                a.airspeed_tas_mps,
                a.throttle,
                a.climb_rate_mps,
            ]
        },
    )?;
    let position = fresh(
        tel.global_position.as_ref(),
        Sample::GlobalPosition,
        now_s,
        limit_s,
        |p| p.received_s,
        |p| {
            vec![
                p.height_m,
                p.position_ned_m.x,
                p.position_ned_m.y,
                p.velocity_ned_mps.x,
                p.velocity_ned_mps.y,
                p.velocity_ned_mps.z,
            ]
        },
    )?;
    let aoa = fresh(
        tel.aoa_ssa.as_ref(),
        Sample::AoaSsa,
        now_s,
        limit_s,
        |a| a.received_s,
        |a| vec![a.alpha_rad, a.beta_rad],
    )?;
    let wind = fresh(
        tel.wind.as_ref(),
        Sample::Wind,
        now_s,
        wind_limit_s,
        |w| w.received_s,
        |w| vec![w.wind_ned_mps.x, w.wind_ned_mps.y, w.wind_ned_mps.z],
    )?;
    Ok(Fresh {
        attitude,
        air,
        position,
        aoa,
        wind,
    })
}

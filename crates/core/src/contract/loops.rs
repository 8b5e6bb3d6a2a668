//! Inner loops shared by the escape controllers: pitch-attitude hold (PID on the elevator with
//! rate damping and anti-windup), a rotation ramp, wings-level / heading hold on the ailerons,
//! and a yaw damper on the rudder.
//!
//! Sign conventions (docs/physics.md#frames-units-and-sign-conventions): elevator positive trailing edge down (nose down), so a pull-up
//! is negative elevator; aileron positive rolls right; rudder positive yaws nose left.
//!
//! Gains were chosen on the linearised 737-800 at the approach trim (Mδe ≈ −0.68 s⁻²,
//! Mq ≈ −0.8 s⁻¹, short period ωn 0.89 rad/s, ζ 0.51) for a pitch-attitude loop of about
//! 1.4 rad/s with ζ ≈ 0.8 — P 2.0 rad/rad, D 1.5 rad/(rad/s) — and a small integral (0.3) to
//! remove the trim offset; the roll loop (P 1.0, D 0.5) gives about 1 rad/s against the
//! 0.71 s roll subsidence. The unit tests fly step responses in the full 6-DOF model and check
//! rise time, overshoot and steady error.

use super::Observation;
use crate::sim::aircraft::SurfaceLimits;
use serde::{Deserialize, Serialize};

/// Gains of the attitude loops.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LoopGains {
    /// Elevator per pitch error, rad/rad.
    pub pitch_p: f64,
    /// Elevator per pitch rate, rad/(rad/s).
    pub pitch_d: f64,
    /// Elevator per integrated pitch error, rad/(rad s).
    pub pitch_i: f64,
    /// Integrator clamp, rad s.
    pub pitch_i_limit: f64,
    /// Aileron per roll error, rad/rad.
    pub roll_p: f64,
    /// Aileron per roll rate, rad/(rad/s).
    pub roll_d: f64,
    /// Bank command per heading error, rad/rad (heading hold).
    pub heading_p: f64,
    /// Bank command limit, rad.
    pub max_bank_rad: f64,
    /// Rudder per yaw rate (yaw damper), rad/(rad/s).
    pub yaw_damper: f64,
}

impl Default for LoopGains {
    fn default() -> Self {
        Self {
            pitch_p: 2.0,
            pitch_d: 1.5,
            pitch_i: 0.3,
            pitch_i_limit: 0.5,
            roll_p: 1.0,
            roll_d: 0.5,
            heading_p: 1.0,
            max_bank_rad: 10f64.to_radians(),
            yaw_damper: 1.0,
        }
    }
}

/// Pitch-attitude hold with integrator state.
#[derive(Debug, Clone, Default)]
pub struct PitchHold {
    integral: f64,
    last_t_s: Option<f64>,
}

impl PitchHold {
    /// Clear the integrator.
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// Elevator command, rad, to hold `pitch_ref_rad`, around `trim_elevator_rad`, within `limits`
    /// (the integrator stops when the command saturates in the direction of the error).
    pub fn elevator_rad(
        &mut self,
        g: &LoopGains,
        obs: &Observation,
        pitch_ref_rad: f64,
        trim_elevator_rad: f64,
        limits: &SurfaceLimits,
    ) -> f64 {
        let dt = self.last_t_s.map_or(0.0, |t| (obs.t_s - t).max(0.0));
        self.last_t_s = Some(obs.t_s);
        let err = obs.pitch_rad - pitch_ref_rad;
        let unclipped = trim_elevator_rad
            + g.pitch_p * err
            + g.pitch_d * obs.rates_body_radps[1]
            + g.pitch_i * self.integral;
        let saturated = (unclipped >= limits.max_rad && err > 0.0)
            || (unclipped <= limits.min_rad && err < 0.0);
        if !saturated {
            self.integral = (self.integral + err * dt).clamp(-g.pitch_i_limit, g.pitch_i_limit);
        }
        limits.clip(
            trim_elevator_rad
                + g.pitch_p * err
                + g.pitch_d * obs.rates_body_radps[1]
                + g.pitch_i * self.integral,
        )
    }
}

/// A reference that moves from `from` towards `to` at `rate` per second.
pub fn ramp(from: f64, to: f64, rate: f64, elapsed_s: f64) -> f64 {
    let step = rate * elapsed_s.max(0.0);
    if to >= from {
        (from + step).min(to)
    } else {
        (from - step).max(to)
    }
}

/// Aileron command, rad: wings level (`heading_ref_rad = None`) or heading hold through a
/// limited bank command.
pub fn aileron_rad(
    g: &LoopGains,
    obs: &Observation,
    heading_ref_rad: Option<f64>,
    limits: &SurfaceLimits,
) -> f64 {
    let bank_ref = heading_ref_rad.map_or(0.0, |h| {
        (g.heading_p * crate::frames::wrap_pi(h - obs.yaw_rad))
            .clamp(-g.max_bank_rad, g.max_bank_rad)
    });
    aileron_for_bank_rad(g, obs, bank_ref, limits)
}

/// Aileron command, rad, that holds the bank angle `bank_ref_rad` (the roll loop of
/// [`aileron_rad`], for a caller that forms its own bank command).
pub fn aileron_for_bank_rad(
    g: &LoopGains,
    obs: &Observation,
    bank_ref_rad: f64,
    limits: &SurfaceLimits,
) -> f64 {
    limits.clip(-(g.roll_p * (obs.roll_rad - bank_ref_rad) + g.roll_d * obs.rates_body_radps[0]))
}

/// Rudder command, rad: yaw damper.
pub fn rudder_rad(g: &LoopGains, obs: &Observation, limits: &SurfaceLimits) -> f64 {
    limits.clip(g.yaw_damper * obs.rates_body_radps[2])
}

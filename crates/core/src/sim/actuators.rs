//! Actuators and engines: discrete, exact per-step updates outside the RK4 stages.
//!
//! Surfaces are pure rate limiters with position limits (exact for a rate limit). The engine is
//! either the paper's first-order lag (exact exponential update) or JSBSim's FGSpoolUp law. Both
//! are updated once per physics step, before the rigid-body RK4 step, and held over it; the
//! thrust still varies inside the step with density and Mach. Holding them makes the coupled
//! integration first order in dt while a surface moves (measured: halving dt from 0.01 s changes
//! the height at 20 s through the severe encounter by about 3 cm), not RK4's fourth order.

use super::aircraft::{ActuatorProfile, Aircraft, EngineModel};
use serde::{Deserialize, Serialize};

/// The four pilot/autopilot controls, as commanded.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Controls {
    /// Throttle lever, normalised (the profile clips it to `throttle_min..throttle_max`).
    pub throttle: f64,
    /// Elevator command, rad, positive trailing edge down (a pull-up is negative).
    pub elevator_rad: f64,
    /// Aileron command, rad, positive rolls right.
    pub aileron_rad: f64,
    /// Rudder command, rad, positive trailing edge left (nose left).
    pub rudder_rad: f64,
}

/// Actuator and engine state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ActuatorState {
    /// Elevator position, rad.
    pub elevator_rad: f64,
    /// Aileron position, rad.
    pub aileron_rad: f64,
    /// Rudder position, rad.
    pub rudder_rad: f64,
    /// Throttle lever position after clipping (what the engine follows).
    pub throttle: f64,
    /// Engine state: FirstOrderLag — the engine setting (fraction of maximum thrust);
    /// JsbsimSpool — normalised N2 in [0, 1] (0 idle, 1 maximum).
    pub engine: f64,
}

#[inline]
fn rate_limit(position: f64, target: f64, max_step: f64) -> f64 {
    position + (target - position).clamp(-max_step, max_step)
}

impl ActuatorState {
    /// Steady state for constant controls (surfaces at their clipped commands, engine spooled).
    pub fn steady(profile: &ActuatorProfile, c: &Controls) -> Self {
        let throttle = c.throttle.clamp(profile.throttle_min, profile.throttle_max);
        Self {
            elevator_rad: profile.elevator.clip(c.elevator_rad),
            aileron_rad: profile.aileron.clip(c.aileron_rad),
            rudder_rad: profile.rudder.clip(c.rudder_rad),
            throttle,
            engine: throttle,
        }
    }

    /// Advance one step of `dt_s` towards the commands; `sigma` is the density ratio (spool law).
    pub fn advance(&mut self, ac: &Aircraft, c: &Controls, dt_s: f64, sigma: f64) {
        let p = &ac.profile;
        // A non-finite command (a faulty controller) holds the surface where it is.
        let hold = |cmd: f64, now: f64| if cmd.is_finite() { cmd } else { now };
        let c = &Controls {
            throttle: c.throttle,
            elevator_rad: hold(c.elevator_rad, self.elevator_rad),
            aileron_rad: hold(c.aileron_rad, self.aileron_rad),
            rudder_rad: hold(c.rudder_rad, self.rudder_rad),
        };
        self.elevator_rad = rate_limit(
            self.elevator_rad,
            p.elevator.clip(c.elevator_rad),
            p.elevator.rate_radps * dt_s,
        );
        self.aileron_rad = rate_limit(
            self.aileron_rad,
            p.aileron.clip(c.aileron_rad),
            p.aileron.rate_radps * dt_s,
        );
        self.rudder_rad = rate_limit(
            self.rudder_rad,
            p.rudder.clip(c.rudder_rad),
            p.rudder.rate_radps * dt_s,
        );
        self.throttle = if c.throttle.is_finite() {
            c.throttle.clamp(p.throttle_min, p.throttle_max)
        } else {
            self.throttle
        };
        match p.engine_model {
            EngineModel::FirstOrderLag => {
                let k = (-dt_s / p.engine_time_constant_s).exp();
                self.engine = self.throttle + (self.engine - self.throttle) * k;
            }
            EngineModel::JsbsimSpool => {
                let e = &ac.engine;
                let n_eff = (self.engine + 0.1).min(1.0);
                let one_minus = 1.0 - n_eff;
                let rate_pct_per_s = (90.0 / (e.bypass_ratio + 3.0))
                    / (1.0 + 3.0 * one_minus * one_minus * one_minus + (1.0 - sigma));
                let up = rate_pct_per_s / e.n2_idle_to_max_range_pct * dt_s;
                let down = up * e.spool_down_speed_ratio;
                self.engine += (self.throttle - self.engine).clamp(-down, up);
            }
        }
    }

    /// Total thrust, N, at density ratio `sigma` and `mach`.
    #[inline]
    pub fn thrust_n(&self, ac: &Aircraft, sigma: f64, mach: f64) -> f64 {
        self.thrust_from_max_n(ac, ac.max_thrust_n(sigma, mach))
    }

    /// Total thrust, N, given the maximum available thrust `max` (N).
    #[inline]
    pub fn thrust_from_max_n(&self, ac: &Aircraft, max: f64) -> f64 {
        match ac.profile.engine_model {
            EngineModel::FirstOrderLag => self.engine * max,
            EngineModel::JsbsimSpool => {
                let idle = ac.idle_thrust_n().min(max);
                idle + (max - idle) * self.engine * self.engine
            }
        }
    }

    /// The engine state that gives `thrust_n` in steady state, if reachable within the lever
    /// range.
    pub fn engine_for_thrust(ac: &Aircraft, thrust_n: f64, sigma: f64, mach: f64) -> Option<f64> {
        let max = ac.max_thrust_n(sigma, mach);
        let p = &ac.profile;
        let e = match p.engine_model {
            EngineModel::FirstOrderLag => thrust_n / max,
            EngineModel::JsbsimSpool => {
                let idle = ac.idle_thrust_n().min(max);
                let x = (thrust_n - idle) / (max - idle);
                if x < 0.0 {
                    return None;
                }
                x.sqrt()
            }
        };
        (e >= p.throttle_min - 1e-12 && e <= p.throttle_max + 1e-12).then_some(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn time_to_fraction(profile: &str, from: f64, fraction: f64) -> f64 {
        let ac = Aircraft::b737_800(profile).unwrap();
        let p = &ac.profile;
        let mut s = ActuatorState::steady(
            p,
            &Controls {
                throttle: from,
                elevator_rad: 0.0,
                aileron_rad: 0.0,
                rudder_rad: 0.0,
            },
        );
        let sigma = 1.0;
        let t0 = s.thrust_n(&ac, sigma, 0.0);
        let full = ActuatorState::steady(
            p,
            &Controls {
                throttle: 1.0,
                elevator_rad: 0.0,
                aileron_rad: 0.0,
                rudder_rad: 0.0,
            },
        )
        .thrust_n(&ac, sigma, 0.0);
        let cmd = Controls {
            throttle: 1.0,
            elevator_rad: 0.0,
            aileron_rad: 0.0,
            rudder_rad: 0.0,
        };
        let dt = 0.001;
        let mut t = 0.0;
        while s.thrust_n(&ac, sigma, 0.0) < t0 + fraction * (full - t0) {
            s.advance(&ac, &cmd, dt, sigma);
            t += dt;
            assert!(t < 60.0);
        }
        t
    }

    /// docs/aircraft.md#checks-against-published-facts fact 15: idle → 95 % of the increment in 4–5.5 s (published law, about
    /// 5.3 s at sea level), not instantaneous; from ~30 % thrust in 1.5–3 s.
    #[test]
    fn jsbsim_spool_meets_certification_like_response() {
        let t = time_to_fraction("published", 0.0, 0.95);
        assert!((4.0..=5.5).contains(&t), "idle->95% in {t} s");
        // ~30 % thrust: n with idle + (max-idle) n² = 0.3 max.
        let ac = Aircraft::b737_800("published").unwrap();
        let max = ac.max_thrust_n(1.0, 0.0);
        let idle = ac.idle_thrust_n();
        let n30 = ((0.3 * max - idle) / (max - idle)).sqrt();
        let t = time_to_fraction("published", n30, 0.95);
        assert!((1.5..=3.0).contains(&t), "30%->95% in {t} s");
    }

    /// The paper's first-order lag: 95 % after 3τ = 7.5 s (τ = 2.5 s), exactly.
    #[test]
    fn paper_lag_is_first_order_with_tau_2_5_s() {
        let t = time_to_fraction("paper", 0.1, 0.95);
        assert!((t - 2.5 * 20f64.ln()).abs() < 0.01, "t95 = {t}");
    }

    #[test]
    fn surfaces_respect_rate_and_position_limits() {
        let ac = Aircraft::b737_800("paper").unwrap();
        let mut s = ActuatorState::steady(
            &ac.profile,
            &Controls {
                throttle: 0.5,
                elevator_rad: 0.0,
                aileron_rad: 0.0,
                rudder_rad: 0.0,
            },
        );
        let cmd = Controls {
            throttle: 2.0,
            elevator_rad: -1.0,
            aileron_rad: 1.0,
            rudder_rad: -1.0,
        };
        let dt = 0.01;
        let mut prev = s;
        for _ in 0..300 {
            s.advance(&ac, &cmd, dt, 1.0);
            assert!((s.elevator_rad - prev.elevator_rad).abs() <= 15f64.to_radians() * dt + 1e-15);
            assert!((s.aileron_rad - prev.aileron_rad).abs() <= 20f64.to_radians() * dt + 1e-15);
            prev = s;
        }
        assert!((s.elevator_rad + 15f64.to_radians()).abs() < 1e-12);
        assert!((s.aileron_rad - 20f64.to_radians()).abs() < 1e-12);
        assert!((s.rudder_rad + 20f64.to_radians()).abs() < 1e-12);
        assert_eq!(s.throttle, 1.0);
    }
}

//! The paper's conventional baseline: from the warning, TOGA thrust, a PID pitch-attitude
//! hold towards 15° (reference ramped at 3°/s), heading hold through wings-level roll control,
//! and a yaw damper. Its weakness is structural — it holds attitude whatever the angle of attack
//! and the energy state do — not detuned gains (see [`super::loops`] for how they were chosen).

use serde::{Deserialize, Serialize};
use shearguard_core::contract::loops::{self, LoopGains, PitchHold};
use shearguard_core::contract::{ControlInput, Controller, EpisodeContext};
use shearguard_core::sim::actuators::Controls;

/// PID parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PidGains {
    /// Attitude loops.
    pub loops: LoopGains,
    /// Pitch target, rad (15°).
    pub pitch_target_rad: f64,
    /// Rotation rate of the reference, rad/s (3°/s).
    pub rotation_rate_radps: f64,
}

impl Default for PidGains {
    fn default() -> Self {
        Self {
            loops: LoopGains::default(),
            pitch_target_rad: 15f64.to_radians(),
            rotation_rate_radps: 3f64.to_radians(),
        }
    }
}

/// The PID baseline.
#[derive(Debug, Clone, Default)]
pub struct Pid {
    /// Parameters.
    pub gains: PidGains,
    hold: PitchHold,
    ctx: Option<EpisodeContext>,
    pitch_at_warning_rad: Option<f64>,
}

impl Controller for Pid {
    fn name(&self) -> String {
        format!("pid:{:.0}", self.gains.pitch_target_rad.to_degrees())
    }

    fn reset(&mut self, ctx: &EpisodeContext) {
        self.hold.reset();
        self.ctx = Some(ctx.clone());
        self.pitch_at_warning_rad = None;
    }

    fn command(&mut self, i: &ControlInput) -> Controls {
        let ctx = self.ctx.as_ref().expect("reset before command");
        let Some(since) = i.warning_since_s else {
            return ctx.trim;
        };
        let g = &self.gains;
        let theta0 = *self.pitch_at_warning_rad.get_or_insert(i.obs.pitch_rad);
        let pitch_ref = loops::ramp(
            theta0,
            g.pitch_target_rad,
            g.rotation_rate_radps,
            i.obs.t_s - since,
        );
        Controls {
            throttle: ctx.profile.throttle_max,
            elevator_rad: self.hold.elevator_rad(
                &g.loops,
                &i.obs,
                pitch_ref,
                ctx.trim.elevator_rad,
                &ctx.profile.elevator,
            ),
            aileron_rad: loops::aileron_rad(
                &g.loops,
                &i.obs,
                Some(ctx.initial_heading_rad),
                &ctx.profile.aileron,
            ),
            rudder_rad: loops::rudder_rad(&g.loops, &i.obs, &ctx.profile.rudder),
        }
    }
}

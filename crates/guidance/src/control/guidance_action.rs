//! The loops under a guidance-space policy ([`ActionSpace::Guidance`]): its four outputs are
//! references, flown by the same inner loops as the expert laws, so a learned policy and a law
//! differ only in the references they choose.
//!
//! - throttle: the output itself (its range is TOGA alone: the policy commands TOGA in the
//!   escape by its definition, as the recovery procedure does);
//! - pitch: the output is the wanted pitch attitude; the reference moves towards it at the
//!   procedure's rotation rate ([`PITCH_RATE_LIMIT_RADPS`], 2.5°/s) from the attitude at the
//!   warning, and the shared pitch hold ([`PitchHold`]) flies it about the trim elevator;
//! - bank: the roll loop holds the output ([`loops::aileron_for_bank_rad`]);
//! - rudder: the yaw damper plus the output, within the rudder's limits;
//! - with the shaker cap (`guidance:DEG:shaker`), the pitch reference is also capped, after the
//!   ramp, by the recovery procedure's pitch-limit indicator ([`PitchLimit`]: the attitude that
//!   puts α at the stick shaker on the current air path, with a 1 s lead on a rising α), as the
//!   procedure's is: the policy chooses the attitude, but never beyond the shaker. With a
//!   margin (`guidance:DEG:shaker-M`) the same indicator aims M° below the shaker, with a
//!   height schedule (`…:shaker-M@LO-HI`) M° above HI m of radio height, none below LO
//!   ([`CapMargin`]).
//! - with a speed protection (`…:speed-R[@LO-HI]`, [`SpeedFloor`]) the pitch reference is capped
//!   below the attitude in proportion to the airspeed's deficit under R × the airspeed at the
//!   warning (1 s ahead on a falling airspeed), faded in with radio height.
//!
//! With a constant pitch output θ* this is exactly `toga-pitch:θ*` ([`super::scripted`]): the
//! same ramp, the same pitch hold, wings level, the same yaw damper (tested in
//! `control::onnx_policy`'s tests, which fly a guidance file against the law).
//!
//! [`ActionSpace::Guidance`]: crate::format::obs::ActionSpace::Guidance

use super::laws::PITCH_RATE_LIMIT_RADPS;
use super::procedure::{PitchLimit, ProcedureParams};
use crate::format::obs::{ActionSpace, CapMargin, SpeedFloor};
use shearguard_core::contract::loops::{self, LoopGains, PitchHold};
use shearguard_core::contract::{EpisodeContext, Observation};
use shearguard_core::sim::actuators::Controls;

/// The state of the loops under a guidance-space policy: the rate-limited pitch reference and
/// the pitch hold's integrator.
#[derive(Debug, Clone, Default)]
pub struct GuidanceLoops {
    gains: LoopGains,
    hold: PitchHold,
    pitch_ref_rad: Option<f64>,
    last_t_s: Option<f64>,
    /// The shaker cap's indicator and its margin below the shaker (`None`: no cap).
    shaker_cap: Option<(PitchLimit, CapMargin)>,
    /// The speed protection (`None`: none) and the airspeed at the warning.
    speed_floor: Option<SpeedFloor>,
    warning_airspeed_mps: Option<f64>,
}

impl GuidanceLoops {
    /// Loops with the laws' gains ([`LoopGains::default`]).
    pub fn new() -> Self {
        Self::default()
    }

    /// The loops of the guidance space `space` (with its shaker cap if it has one; the surface
    /// space has none of these loops, and gets the uncapped ones).
    pub fn for_space(space: ActionSpace) -> Self {
        Self {
            shaker_cap: space
                .shaker_cap_margin()
                .map(|m| (PitchLimit::default(), m)),
            speed_floor: space.speed_floor(),
            ..Self::default()
        }
    }

    /// Forget the escape (a new warning starts from the attitude then); the caps are kept.
    pub fn reset(&mut self) {
        let margin = self.shaker_cap.as_ref().map(|(_, m)| *m);
        let speed = self.speed_floor;
        *self = Self::default();
        self.shaker_cap = margin.map(|m| (PitchLimit::default(), m));
        self.speed_floor = speed;
    }

    /// The pitch reference in force after the last call, rad (`None` before the first).
    pub fn pitch_reference_rad(&self) -> Option<f64> {
        self.pitch_ref_rad
    }

    /// The controls for the physical guidance action `action` ([`GUIDANCE_ACTION_FIELDS`]
    /// order) at observation `o`, in the escape that began at `warning_since_s` (the pitch
    /// reference's ramp starts then, from the attitude at the first call).
    ///
    /// [`GUIDANCE_ACTION_FIELDS`]: crate::format::obs::GUIDANCE_ACTION_FIELDS
    pub fn controls(
        &mut self,
        o: &Observation,
        action: &[f32; 4],
        ctx: &EpisodeContext,
        warning_since_s: f64,
    ) -> Controls {
        let t0 = *self.last_t_s.get_or_insert(warning_since_s.min(o.t_s));
        let dt = (o.t_s - t0).max(0.0);
        self.last_t_s = Some(o.t_s);
        let wanted = f64::from(action[1]);
        let last = *self.pitch_ref_rad.get_or_insert(o.pitch_rad);
        let step = PITCH_RATE_LIMIT_RADPS * dt;
        let mut pitch_ref = wanted.clamp(last - step, last + step);
        if let Some((limit, margin)) = self.shaker_cap.as_mut() {
            // The procedure's own parameters (1 s lead, 0.3 s filter), aimed at the shaker less
            // the space's margin at this height (0: the shaker itself, as the procedure).
            let p = ProcedureParams {
                shaker_margin_rad: margin.at_height_rad(o.height_m),
                ..ProcedureParams::default()
            };
            let cap = limit.cap_rad(&p, o, dt, ctx.stick_shaker_alpha_rad);
            pitch_ref = pitch_ref.min(cap);
        }
        let v_warn = *self.warning_airspeed_mps.get_or_insert(o.airspeed_mps);
        if let Some(cap) = self.speed_floor.and_then(|f| f.cap_rad(o, v_warn)) {
            pitch_ref = pitch_ref.min(cap);
        }
        self.pitch_ref_rad = Some(pitch_ref);
        let p = &ctx.profile;
        Controls {
            throttle: f64::from(action[0]),
            elevator_rad: self.hold.elevator_rad(
                &self.gains,
                o,
                pitch_ref,
                ctx.trim.elevator_rad,
                &p.elevator,
            ),
            aileron_rad: loops::aileron_for_bank_rad(
                &self.gains,
                o,
                f64::from(action[3]),
                &p.aileron,
            ),
            rudder_rad: p
                .rudder
                .clip(loops::rudder_rad(&self.gains, o, &p.rudder) + f64::from(action[2])),
        }
    }
}

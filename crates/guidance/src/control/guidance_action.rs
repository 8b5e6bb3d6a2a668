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

/// The name of the constant-reference law flown through a guidance space's loops.
pub const GUIDED_NAME: &str = "guided";

/// `guided:DEG[:shaker[-M[@LO-HI]]][:speed-R[@LO-HI]]`: the loops of the guidance space
/// `guidance:DEG…` with the constant references a policy of that space would output if it had
/// learned nothing — TOGA, the pitch attitude DEG (the space's centre), wings level, no rudder
/// over the yaw damper. Without a cap or a speed protection it is `toga-pitch:DEG` (the same
/// ramp, hold and yaw damper); with them it is the constant-pitch law of Miele et al. under the
/// procedure's pitch-limit indicator and the speed protection.
///
/// It is the baseline that separates what a guidance policy learned from what its loops do
/// (the network against its own loops at the centre), and a recovery function that keeps the
/// policy's protections after a hand-over.
#[derive(Debug, Clone)]
pub struct GuidedPitch {
    spec: String,
    pitch_rad: f64,
    loops: GuidanceLoops,
    ctx: Option<EpisodeContext>,
    since_s: Option<f64>,
}

impl GuidedPitch {
    /// Parse the arguments of `guided:ARGS` (those of `guidance:ARGS`, [`ActionSpace::parse`]).
    ///
    /// # Errors
    /// A sentence naming the arguments and the expected form.
    pub fn parse(args: &str) -> Result<Self, String> {
        let space = ActionSpace::parse(&format!("guidance:{args}")).map_err(|_| {
            format!(
                "`{args}`: expected DEG[:shaker[-MARGIN_DEG[@LO_M-HI_M]]][:speed-RATIO[@LO_M-HI_M]] \
                 (DEG 0..15, margin 0..5 deg, ratio 0.7..1, 0 <= LO < HI <= 3000 m), as a guidance \
                 action space"
            )
        })?;
        let ActionSpace::Guidance {
            pitch_centre_rad, ..
        } = space
        else {
            unreachable!("a guidance: spec parses to a guidance space")
        };
        Ok(Self {
            spec: format!("{GUIDED_NAME}:{args}"),
            pitch_rad: pitch_centre_rad,
            loops: GuidanceLoops::for_space(space),
            ctx: None,
            since_s: None,
        })
    }

    /// Whether the loops cap the pitch at the stick shaker (the law limits its own α).
    pub fn limits_alpha(&self) -> bool {
        self.loops.shaker_cap.is_some()
    }
}

impl shearguard_core::contract::Controller for GuidedPitch {
    fn name(&self) -> String {
        self.spec.clone()
    }

    fn pitch_reference_rad(&self) -> Option<f64> {
        self.since_s.and(self.loops.pitch_reference_rad())
    }

    fn reset(&mut self, ctx: &EpisodeContext) {
        self.ctx = Some(ctx.clone());
        self.loops.reset();
        self.since_s = None;
    }

    fn command(&mut self, i: &shearguard_core::contract::ControlInput) -> Controls {
        let ctx = self.ctx.as_ref().expect("reset before command");
        let Some(since) = i.warning_since_s else {
            self.since_s = None;
            return ctx.trim;
        };
        if self.since_s != Some(since) {
            self.loops.reset();
            self.since_s = Some(since);
        }
        let action = [
            ctx.profile.throttle_max as f32,
            self.pitch_rad as f32,
            0.0,
            0.0,
        ];
        self.loops.controls(&i.obs, &action, ctx, since)
    }
}

//! The FAA Windshear Training Aid / Boeing windshear escape technique (docs/algorithms.md#baseline-controllers): at the
//! warning, maximum thrust; wings level; rotate at a normal rate (2.5°/s) towards an initial 15°
//! pitch; while still descending, increase pitch in small increments (0.5°/s); never beyond the
//! intermittent stick shaker — the pitch target is capped at θ − α − τ·max(α̇, 0) + α_shaker, the
//! attitude at which α would sit at the shaker on the current air path (a pitch-limit indicator,
//! with a 1 s lead on a rising α), which also lowers the nose "just enough" when the shaker fires; no configuration change; no attempt to
//! regain the lost airspeed. This is what a certified windshear guidance system and a trained crew
//! fly, so it is the baseline that matters most.
//!
//! **Take-off variant** (the episode's phase is `takeoff`; FAA Windshear Training Aid, take-off
//! recovery, docs/envelope.md#take-off): maximum thrust, pitch towards 15°, then up to the stick-shaker
//! limit while the aircraft is sinking — on take-off "sinking" also counts a loss of the height
//! held at the warning (the aircraft is a few hundred feet above the ground, so every metre lost
//! matters); and the nose is not lowered towards 15° while the aircraft is losing height (the
//! climb attitude is kept, the shaker cap still applies).

use serde::{Deserialize, Serialize};
use shearguard_core::contract::loops::{self, LoopGains, PitchHold};
use shearguard_core::contract::{ControlInput, Controller, EpisodeContext};
use shearguard_core::sim::actuators::Controls;

/// Procedure parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ProcedureParams {
    /// Attitude loops.
    pub loops: LoopGains,
    /// Initial pitch target, rad (15°).
    pub initial_pitch_rad: f64,
    /// Rotation rate, rad/s ("normal rate", 2.5°/s).
    pub rotation_rate_radps: f64,
    /// Increment rate while still descending, rad/s (0.5°/s).
    pub increment_rate_radps: f64,
    /// Pitch ceiling, rad.
    pub max_pitch_rad: f64,
    /// Margin below the stick-shaker α the cap aims at, rad (0: intermittent shaker).
    pub shaker_margin_rad: f64,
    /// Lead on a rising α, s: the cap subtracts `lead × max(α̇, 0)` so that the attitude comes
    /// down before α reaches the shaker (a pitch-limit indicator with rate lead; without it the
    /// pitch loop reacts too late when the aircraft leaves the downdraft).
    pub alpha_rate_lead_s: f64,
    /// Time constant of the α-rate filter, s.
    pub alpha_rate_filter_s: f64,
}

impl Default for ProcedureParams {
    fn default() -> Self {
        Self {
            loops: LoopGains::default(),
            initial_pitch_rad: 15f64.to_radians(),
            rotation_rate_radps: 2.5f64.to_radians(),
            increment_rate_radps: 0.5f64.to_radians(),
            max_pitch_rad: 25f64.to_radians(),
            shaker_margin_rad: 0.0,
            alpha_rate_lead_s: 1.0,
            alpha_rate_filter_s: 0.3,
        }
    }
}

/// The procedure's pitch-limit indicator: the attitude that puts α at the (intermittent) stick
/// shaker, less [`ProcedureParams::shaker_margin_rad`], on the current air path, led by the
/// rising α (its rate first-order filtered over [`ProcedureParams::alpha_rate_filter_s`], the
/// lead [`ProcedureParams::alpha_rate_lead_s`]). Shared by the procedure and the guidance
/// space's shaker cap ([`super::guidance_action`]).
#[derive(Debug, Clone, Default)]
pub struct PitchLimit {
    last_alpha_rad: Option<f64>,
    alpha_rate_radps: f64,
}

impl PitchLimit {
    /// The cap after observing `o`, `dt` after the previous observation (0 at the first), with
    /// the stick shaker at `shaker_alpha_rad`, rad.
    pub fn cap_rad(
        &mut self,
        p: &ProcedureParams,
        o: &shearguard_core::contract::Observation,
        dt: f64,
        shaker_alpha_rad: f64,
    ) -> f64 {
        // α rate, first-order filtered.
        if let Some(a0) = self.last_alpha_rad
            && dt > 0.0
        {
            let k = dt / (p.alpha_rate_filter_s + dt);
            self.alpha_rate_radps += k * ((o.alpha_rad - a0) / dt - self.alpha_rate_radps);
        }
        self.last_alpha_rad = Some(o.alpha_rad);
        let lead = p.alpha_rate_lead_s * self.alpha_rate_radps.max(0.0);
        o.pitch_rad - o.alpha_rad - lead + shaker_alpha_rad - p.shaker_margin_rad
    }
}

/// The recovery procedure.
#[derive(Debug, Clone, Default)]
pub struct RecoveryProcedure {
    /// Parameters.
    pub params: ProcedureParams,
    hold: PitchHold,
    ctx: Option<EpisodeContext>,
    schedule_rad: Option<f64>,
    last_t_s: Option<f64>,
    limit: PitchLimit,
    rotated: bool,
    warning_height_m: Option<f64>,
}

impl Controller for RecoveryProcedure {
    fn name(&self) -> String {
        "procedure".into()
    }

    /// The pitch reference the procedure asks for now (after the update in `command`), rad.
    fn pitch_reference_rad(&self) -> Option<f64> {
        self.schedule_rad
    }

    fn reset(&mut self, ctx: &EpisodeContext) {
        self.hold.reset();
        self.ctx = Some(ctx.clone());
        self.schedule_rad = None;
        self.last_t_s = None;
        self.limit = PitchLimit::default();
        self.rotated = false;
        self.warning_height_m = None;
    }

    fn command(&mut self, i: &ControlInput) -> Controls {
        let ctx = self.ctx.as_ref().expect("reset before command");
        if i.warning_since_s.is_none() {
            return ctx.trim;
        }
        let p = &self.params;
        let o = &i.obs;
        let dt = self.last_t_s.map_or(0.0, |t| (o.t_s - t).max(0.0));
        self.last_t_s = Some(o.t_s);
        let mut sched = *self.schedule_rad.get_or_insert(o.pitch_rad);
        let takeoff = ctx.phase == shearguard_core::approach::Phase::Takeoff;
        let h_warn = *self.warning_height_m.get_or_insert(o.height_m);
        let sinking = o.vertical_speed_mps < 0.0 || (takeoff && o.height_m < h_warn);
        if !self.rotated {
            // Rotate towards the initial target (down as well as up), at the normal rate; on
            // take-off the nose is not lowered while sinking.
            let hold_high = takeoff && sinking && sched > p.initial_pitch_rad;
            if !hold_high {
                sched = loops::ramp(sched, p.initial_pitch_rad, p.rotation_rate_radps, dt);
            }
            self.rotated = (sched - p.initial_pitch_rad).abs() < 1e-9 || hold_high;
        } else if sinking {
            sched = (sched + p.increment_rate_radps * dt).min(p.max_pitch_rad);
        }
        sched = sched.min(self.limit.cap_rad(p, o, dt, ctx.stick_shaker_alpha_rad));
        self.schedule_rad = Some(sched);
        Controls {
            throttle: ctx.profile.throttle_max,
            elevator_rad: self.hold.elevator_rad(
                &p.loops,
                o,
                sched,
                ctx.trim.elevator_rad,
                &ctx.profile.elevator,
            ),
            aileron_rad: loops::aileron_rad(&p.loops, o, None, &ctx.profile.aileron),
            rudder_rad: loops::rudder_rad(&p.loops, o, &ctx.profile.rudder),
        }
    }
}

//! The SOP follower: flies a [`Sop`] as a pilot would.
//!
//! * Nothing before the windshear warning, and nothing during the optional **reaction delay**
//!   after it (`sop:PATH:DELAY_S`): the trim commands are held, as every controller holds them.
//! * Then the rules are read from the top and the first that holds is flown. A new rule takes
//!   over only after the current one has been flown for the **minimum dwell** (1 s), so a
//!   threshold crossed back and forth does not make the pilot chatter between two actions.
//!   When no rule holds the last one is kept; before any rule has held, thrust and attitude are
//!   held.
//! * **Discrete steps**: thrust levers go to the rule's setting at once (the engine's spool-up
//!   is the simulator's); the pitch attitude moves towards the rule's target (or in the rule's
//!   direction) at the normal rate (2.5°/s, [`PILOT_PITCH_RATE_DEGPS`]) through the
//!   pitch-attitude hold of [`super::loops`] — the same loop and rotation ramp as
//!   `toga-pitch:DEG`, so an SOP "TOGA, pitch 15°" flies exactly as `toga-pitch:15`; wings level
//!   and the yaw damper, as the other escape controllers.
//! * An SOP with `pitch_limit = "stick-shaker"` caps every rule's pitch reference by the
//!   recovery procedure's pitch-limit indicator ([`PitchLimit`]), as the procedure and a
//!   `guidance-shaker` policy are capped: never beyond the stick shaker.

use super::procedure::{PitchLimit, ProcedureParams};
use crate::format::sop::{
    self, PILOT_PITCH_RATE_DEGPS, PITCH_TARGET_RANGE_DEG, PitchDirection, Sop, Thrust,
};
use shearguard_core::contract::loops::{self, LoopGains, PitchHold};
use shearguard_core::contract::{ControlInput, Controller, EpisodeContext};
use shearguard_core::sim::actuators::Controls;
use std::sync::Arc;

/// The SOP follower's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FollowerParams {
    /// Reaction delay after the warning, s.
    pub reaction_delay_s: f64,
    /// Pitch rate towards a target or in a direction, rad/s.
    pub pitch_rate_radps: f64,
    /// Minimum time a rule is flown before another may take over, s.
    pub min_dwell_s: f64,
    /// Attitude loops.
    pub loops: LoopGains,
}

impl Default for FollowerParams {
    fn default() -> Self {
        Self {
            reaction_delay_s: 0.0,
            pitch_rate_radps: PILOT_PITCH_RATE_DEGPS.to_radians(),
            min_dwell_s: 1.0,
            loops: LoopGains::default(),
        }
    }
}

/// A pilot flying an SOP.
#[derive(Debug, Clone)]
pub struct SopFollower {
    sop: Arc<Sop>,
    /// Settings.
    pub params: FollowerParams,
    hold: PitchHold,
    ctx: Option<EpisodeContext>,
    reference_rad: Option<f64>,
    active: Option<(usize, f64)>,
    lever: Option<f64>,
    last_t_s: Option<f64>,
    /// The SOP's pitch limit's indicator (fed every step after the warning).
    limit: PitchLimit,
}

impl SopFollower {
    /// A follower of `sop` with the default settings.
    pub fn new(sop: Arc<Sop>) -> Self {
        Self::with_params(sop, FollowerParams::default())
    }

    /// A follower of `sop` with `params`.
    pub fn with_params(sop: Arc<Sop>, params: FollowerParams) -> Self {
        Self {
            sop,
            params,
            hold: PitchHold::default(),
            ctx: None,
            reference_rad: None,
            active: None,
            lever: None,
            last_t_s: None,
            limit: PitchLimit::default(),
        }
    }

    /// The SOP flown.
    pub fn sop(&self) -> &Sop {
        &self.sop
    }

    /// The rule being flown (its id), if any.
    pub fn active_rule(&self) -> Option<usize> {
        self.active.map(|(k, _)| self.sop.rules[k].id)
    }

    /// The pitch reference of the last step, rad.
    pub fn pitch_reference_rad(&self) -> Option<f64> {
        self.reference_rad
    }
}

impl Controller for SopFollower {
    fn name(&self) -> String {
        "sop".into()
    }

    fn reset(&mut self, ctx: &EpisodeContext) {
        self.ctx = Some(ctx.clone());
        self.hold.reset();
        self.reference_rad = None;
        self.active = None;
        self.lever = None;
        self.last_t_s = None;
        self.limit = PitchLimit::default();
    }

    fn command(&mut self, i: &ControlInput) -> Controls {
        let ctx = self.ctx.as_ref().expect("reset before command");
        let o = &i.obs;
        let Some(since) = i.warning_since_s else {
            return ctx.trim;
        };
        if o.t_s < since + self.params.reaction_delay_s - 1e-9 {
            return ctx.trim;
        }
        let p = &self.params;
        let dt = self.last_t_s.map_or(0.0, |t| (o.t_s - t).max(0.0));
        self.last_t_s = Some(o.t_s);
        // The rule: the first that holds, once the current one has been flown long enough.
        let candidate = self.sop.rules.iter().position(|r| r.when.holds(o));
        match (self.active, candidate) {
            (None, Some(k)) => self.active = Some((k, o.t_s)),
            (Some((cur, t0)), Some(k)) if k != cur && o.t_s - t0 >= p.min_dwell_s - 1e-9 => {
                self.active = Some((k, o.t_s));
            }
            _ => {}
        }
        let mut reference = *self.reference_rad.get_or_insert(o.pitch_rad);
        let mut lever = *self.lever.get_or_insert(o.throttle);
        if let Some((k, _)) = self.active {
            let a = &self.sop.rules[k].then;
            lever = match a.thrust {
                Thrust::Toga => ctx.profile.throttle_max,
                Thrust::Hold => lever,
                Thrust::Reduce => (a.thrust_lever_pct.unwrap_or(100.0) / 100.0)
                    .clamp(ctx.profile.throttle_min, ctx.profile.throttle_max),
            };
            let [lo, hi] = PITCH_TARGET_RANGE_DEG.map(f64::to_radians);
            reference = match (a.pitch_target_deg, a.pitch) {
                (Some(target_deg), _) => {
                    loops::ramp(reference, target_deg.to_radians(), p.pitch_rate_radps, dt)
                }
                (None, Some(PitchDirection::Up)) => (reference + p.pitch_rate_radps * dt).min(hi),
                (None, Some(PitchDirection::Down)) => (reference - p.pitch_rate_radps * dt).max(lo),
                (None, _) => reference,
            };
        }
        if let Some(sop::PitchLimit::StickShaker) = self.sop.pitch_limit {
            // The procedure's own indicator: the shaker itself, 1 s lead, 0.3 s filter.
            let cap = self.limit.cap_rad(
                &ProcedureParams::default(),
                o,
                dt,
                ctx.stick_shaker_alpha_rad,
            );
            reference = reference.min(cap);
        }
        self.lever = Some(lever);
        self.reference_rad = Some(reference);
        Controls {
            throttle: lever,
            elevator_rad: self.hold.elevator_rad(
                &p.loops,
                o,
                reference,
                ctx.trim.elevator_rad,
                &ctx.profile.elevator,
            ),
            aileron_rad: loops::aileron_rad(&p.loops, o, None, &ctx.profile.aileron),
            rudder_rad: loops::rudder_rad(&p.loops, o, &ctx.profile.rudder),
        }
    }
}

/// Parse the arguments of `sop:PATH[:DELAY_S]` (the delay is the part after the last `:` when it
/// is a number, so paths may contain colons) and load the SOP.
///
/// # Errors
/// A message naming the file or the delay.
pub fn from_args(args: &str) -> Result<SopFollower, String> {
    if args.is_empty() {
        return Err("needs a file: sop:PATH[:DELAY_S]".into());
    }
    let (path, delay) = match args.rsplit_once(':') {
        Some((p, d)) if !p.is_empty() && d.parse::<f64>().is_ok() => {
            (p, d.parse::<f64>().unwrap_or(0.0))
        }
        _ => (args, 0.0),
    };
    if !(delay.is_finite() && (0.0..=10.0).contains(&delay)) {
        return Err(format!("reaction delay {delay} s outside 0..10"));
    }
    let sop = Sop::load(path).map_err(|e| e.to_string())?;
    let params = FollowerParams {
        reaction_delay_s: delay,
        ..Default::default()
    };
    Ok(SopFollower::with_params(Arc::new(sop), params))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::format::sop::{Action, Conditions, FORMAT, Roll, Rule, Trigger};
    use shearguard_core::sim::Outcome;

    fn toga_pitch_15(limit: Option<sop::PitchLimit>) -> Sop {
        Sop {
            format: FORMAT.into(),
            title: "TOGA, pitch 15".into(),
            pitch_limit: limit,
            trigger: Trigger {
                warning: true,
                source: None,
                accuracy: None,
                when: Conditions::default(),
            },
            rules: vec![Rule {
                id: 1,
                when: Conditions::default(),
                then: Action {
                    thrust: Thrust::Toga,
                    thrust_lever_pct: None,
                    pitch_target_deg: Some(15.0),
                    pitch: None,
                    roll: Roll::WingsLevel,
                },
                stats: None,
            }],
            provenance: None,
        }
    }

    /// "TOGA, pitch 15°" held through the paper-severe burst stalls as written, and survives
    /// with the stick-shaker limit — the procedure's own indicator, as the recovery procedure
    /// and a capped guidance policy fly it.
    #[test]
    fn the_stick_shaker_limit_lowers_the_nose_where_the_written_target_stalls() {
        let sc = shearguard_core::scenario::load("paper-severe").unwrap();
        let fly = |limit| {
            let mut f = SopFollower::new(Arc::new(toga_pitch_15(limit)));
            crate::episode::fly(&sc, &mut f, crate::episode::WarningMode::Fixed, None).episode
        };
        let written = fly(None);
        let limited = fly(Some(sop::PitchLimit::StickShaker));
        assert_eq!(written.outcome, Outcome::Stalled, "{:?}", written.outcome);
        assert_eq!(limited.outcome, Outcome::Running, "{:?}", limited.outcome);
    }
}

//! The privileged teacher of the warm start and of DAgger, in the run's action space: the
//! optimal bound's control class (full thrust, wings level, a piecewise-linear pitch schedule
//! with knots every 2.5 s, found by the seeded CMA-ES of [`shearguard_guidance::optimize`])
//! planned *inside the training environment* from a state the episode reached, and the labels
//! it gives the states flown.
//!
//! - **Surface space**: the schedule is tracked by the bound's own pitch loop
//!   ([`ScheduleFollower`], knots in the bound's −5…25°), and a label is that loop's command on
//!   the observation, mapped to the canonical action.
//! - **Guidance space** ([`ActionSpace::Guidance`]): the schedule *is* the pitch reference the
//!   policy outputs. Its knots lie in the policy's own pitch range (centre ± 10°), it is flown
//!   through the environment's guidance loops (the 2.5°/s ramp and the shared pitch hold) with
//!   TOGA, no rudder over the yaw damper and wings level, and a label is the schedule's value
//!   at that instant (with TOGA, rudder 0, bank 0) in canonical units. So the teacher plans in
//!   exactly the class the student can fly, and every label is an action the student could
//!   have output; what the student lacks is the teacher's knowledge of the wind ahead.
//!
//! The plan's objective is the bound's: the minimum true height after the branch, and a crash
//! or stall scores that minus 1000 m minus 50 m per second short of the end. With an α margin
//! ([`TeacherAlpha`]) the plan is also charged [`ALPHA_CHARGE_M_PER_DEG_S`] per degree-second of
//! true α above the stick shaker less the margin: the bound flies at the stall rule's edge
//! because it knows the gust ahead, and a student that does not know it cannot follow it there
//! (a privileged teacher made imitable, in the spirit of Chen et al. 2019's note that the
//! privileged agent should be one the student can follow).

use crate::env::{Env, EnvConfig, EnvError};
use shearguard_core::contract::{ControlInput, Controller, Observation};
use shearguard_core::scenario::TrainingMixture;
use shearguard_core::sim::actuators::Controls;
use shearguard_guidance::control::optimal::{
    self, OptimalOptions, PitchSchedule, ScheduleFollower,
};
use shearguard_guidance::format::obs::ActionSpace;
use shearguard_guidance::optimize::{self, OptimizeOptions};

/// Physical controls → the canonical action (the inverse of `format::obs::to_physical` over
/// `controls_of`'s channel order: throttle, elevator, rudder, aileron), clipped to [−1, 1].
pub fn canonical_of(c: &Controls, low: &[f32; 4], high: &[f32; 4]) -> [f32; 4] {
    canonical_of_physical(
        &[
            c.throttle as f32,
            c.elevator_rad as f32,
            c.rudder_rad as f32,
            c.aileron_rad as f32,
        ],
        low,
        high,
    )
}

/// A physical action of the run's action space → the canonical action, clipped to [−1, 1]
/// (a channel whose range is one value, the guidance space's TOGA, maps to 0).
pub fn canonical_of_physical(phys: &[f32; 4], low: &[f32; 4], high: &[f32; 4]) -> [f32; 4] {
    std::array::from_fn(|i| {
        let span = high[i] - low[i];
        if span > 0.0 {
            (2.0 * (phys[i] - low[i]) / span - 1.0).clamp(-1.0, 1.0)
        } else {
            0.0
        }
    })
}

/// The charge of an α-margin teacher's plan per degree-second of true α above the stick shaker
/// less the margin, m (so 2° over for 5 s costs a plan 100 m of its score): stated, not
/// searched.
pub const ALPHA_CHARGE_M_PER_DEG_S: f64 = 10.0;

/// The teacher's α margin below the stick shaker, rad (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TeacherAlpha {
    /// The margin, rad.
    pub margin_rad: f64,
}

/// The teacher's control class in one environment configuration of one training mixture.
#[derive(Debug, Clone, Copy)]
pub struct Teacher<'a> {
    mixture: &'a TrainingMixture,
    cfg: EnvConfig,
    space: ActionSpace,
    low: [f32; 4],
    high: [f32; 4],
    knot_spacing_s: f64,
    knot_bounds_rad: [f64; 2],
    alpha: Option<TeacherAlpha>,
}

impl<'a> Teacher<'a> {
    /// The class for the environment `cfg` on `mixture` (its action space and bounds), with
    /// the bound's knot spacing; in the guidance space the knots are bounded by the policy's
    /// pitch range.
    ///
    /// # Errors
    /// The environment's (a configuration it refuses).
    pub fn new(mixture: &'a TrainingMixture, cfg: EnvConfig) -> Result<Self, EnvError> {
        let (low, high) = Env::with_mixture(mixture, cfg)?.action_bounds();
        let space = cfg.action_space;
        let bound = OptimalOptions::default();
        let knot_bounds_rad = match space {
            ActionSpace::Surfaces => bound.pitch_bounds_rad,
            ActionSpace::Guidance { .. } => [f64::from(low[1]), f64::from(high[1])],
        };
        Ok(Self {
            mixture,
            cfg,
            space,
            low,
            high,
            knot_spacing_s: bound.knot_spacing_s,
            knot_bounds_rad,
            alpha: None,
        })
    }

    /// The same class with an α margin of `margin_deg` below the stick shaker (`None`: the
    /// bound's stall rule alone).
    pub fn with_alpha_margin_deg(mut self, margin_deg: Option<f64>) -> Self {
        self.alpha = margin_deg.map(|d| TeacherAlpha {
            margin_rad: d.to_radians(),
        });
        self
    }

    /// A fresh environment of the teacher's configuration (reset it before use).
    ///
    /// # Errors
    /// The environment's.
    pub fn env(&self) -> Result<Env, EnvError> {
        Env::with_mixture(self.mixture, self.cfg)
    }

    /// The knot spacing, s.
    pub fn knot_spacing_s(&self) -> f64 {
        self.knot_spacing_s
    }

    /// The knots' bounds, rad.
    pub fn knot_bounds_rad(&self) -> [f64; 2] {
        self.knot_bounds_rad
    }

    /// A follower of `schedule` from the branch at `since_s` (the environment's context gives
    /// the trim and limits of the draw).
    pub fn follower(&self, schedule: PitchSchedule, env: &Env, since_s: f64) -> Follower {
        let kind = match self.space {
            ActionSpace::Surfaces => {
                let mut f = ScheduleFollower::new(schedule.clone());
                f.reset(env.context());
                FollowerKind::Surfaces(Box::new(f))
            }
            ActionSpace::Guidance { .. } => FollowerKind::Guidance,
        };
        Follower {
            low: self.low,
            high: self.high,
            knot_bounds_rad: self.knot_bounds_rad,
            schedule,
            since_s,
            pitch0_rad: None,
            kind,
        }
    }

    /// Plan from the state the episode `seed` reaches after the agent's canonical actions
    /// `prefix`: the schedule (knots covering `remaining_s`) that maximises the bound's score,
    /// with `evaluations` objective evaluations and the CMA-ES seeded by `opt_seed`, with that
    /// score (`None`: the optimiser refused its settings).
    pub fn plan(
        &self,
        seed: u64,
        prefix: &[[f32; 4]],
        remaining_s: f64,
        evaluations: usize,
        opt_seed: u64,
    ) -> Option<(PitchSchedule, f64)> {
        let n = (remaining_s.max(self.knot_spacing_s) / self.knot_spacing_s).ceil() as usize;
        let [lo, hi] = self.knot_bounds_rad;
        let make = |x: &[f64]| PitchSchedule {
            knot_spacing_s: self.knot_spacing_s,
            knots_rad: x.to_vec(),
        };
        let o = OptimizeOptions {
            budget: evaluations,
            seed: opt_seed,
            sigma0: 0.3,
            threads: 1,
            ..Default::default()
        };
        let r = optimize::maximize(
            |x| self.score(seed, prefix, &make(x)),
            &vec![10f64.to_radians().clamp(lo, hi); n],
            &vec![lo; n],
            &vec![hi; n],
            &o,
        )
        .ok()?;
        Some((make(&r.x), r.value))
    }

    /// The bound's score of `schedule` flown from the state after `prefix` in the episode
    /// `seed`.
    pub fn score(&self, seed: u64, prefix: &[[f32; 4]], schedule: &PitchSchedule) -> f64 {
        let Ok(mut env) = self.env() else {
            return f64::NEG_INFINITY;
        };
        if env.reset(seed).is_err() {
            return f64::NEG_INFINITY;
        }
        for a in prefix {
            env.step(a);
        }
        let since = env.policy_observation().t_s;
        let mut follower = self.follower(schedule.clone(), &env, since);
        let mut min_h = env.simulator().height_m();
        let (mut t, end) = (env.simulator().t_s, env.scenario().duration_s);
        let alpha_limit_rad = self
            .alpha
            .map(|a| env.context().stick_shaker_alpha_rad - a.margin_rad);
        let mut over_deg_s = 0.0;
        while !env.done() {
            follower.step(&mut env);
            min_h = min_h.min(env.simulator().height_m());
            let t_next = env.simulator().t_s;
            if let Some(limit) = alpha_limit_rad {
                over_deg_s +=
                    (env.observation().alpha_rad - limit).max(0.0).to_degrees() * (t_next - t);
            }
            t = t_next;
        }
        let charge = ALPHA_CHARGE_M_PER_DEG_S * over_deg_s;
        // The charge comes off the height first (the order the planner has always summed in).
        optimal::violation_score_m(min_h - charge, env.summary().success(), end - t)
    }
}

#[derive(Debug, Clone)]
enum FollowerKind {
    Surfaces(Box<ScheduleFollower>),
    Guidance,
}

/// The teacher flying (or labelling along) one schedule from a branch.
#[derive(Debug, Clone)]
pub struct Follower {
    low: [f32; 4],
    high: [f32; 4],
    knot_bounds_rad: [f64; 2],
    schedule: PitchSchedule,
    since_s: f64,
    pitch0_rad: Option<f64>,
    kind: FollowerKind,
}

/// What the follower commands at one observation: surface controls or a guidance action.
enum Command {
    Controls(Controls),
    Guidance([f32; 4]),
}

impl Follower {
    fn command(&mut self, obs: &Observation) -> Command {
        match &mut self.kind {
            FollowerKind::Surfaces(f) => Command::Controls(f.command(&ControlInput {
                obs: *obs,
                warning_since_s: Some(self.since_s),
            })),
            FollowerKind::Guidance => {
                let p0 = *self.pitch0_rad.get_or_insert(obs.pitch_rad);
                let [lo, hi] = self.knot_bounds_rad;
                let wanted = self.schedule.at(p0, obs.t_s - self.since_s).clamp(lo, hi);
                // TOGA (the range's one value), rudder 0 over the yaw damper, wings level.
                Command::Guidance([self.high[0], wanted as f32, 0.0, 0.0])
            }
        }
    }

    /// The teacher's canonical label of the state observed as `obs` (call in time order).
    pub fn label(&mut self, obs: &Observation) -> [f32; 4] {
        let (low, high) = (self.low, self.high);
        match self.command(obs) {
            Command::Controls(c) => canonical_of(&c, &low, &high),
            Command::Guidance(a) => canonical_of_physical(&a, &low, &high),
        }
    }

    /// Label the environment's current state and fly one control period on it; returns the
    /// label.
    pub fn step(&mut self, env: &mut Env) -> [f32; 4] {
        let obs = *env.policy_observation();
        let (low, high) = (self.low, self.high);
        match self.command(&obs) {
            Command::Controls(c) => {
                env.step_controls(&c);
                canonical_of(&c, &low, &high)
            }
            Command::Guidance(a) => {
                env.step_physical(&a);
                canonical_of_physical(&a, &low, &high)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shearguard_guidance::format::obs::to_physical;

    fn guidance_env(centre_deg: f64) -> (TrainingMixture, EnvConfig) {
        let sc = shearguard_core::scenario::load("paper-nominal").unwrap();
        let cfg = EnvConfig {
            action_space: ActionSpace::parse(&format!("guidance:{centre_deg}")).unwrap(),
            ..EnvConfig::default()
        };
        (TrainingMixture::single(&sc), cfg)
    }

    /// In the guidance space the teacher's plan lies in the policy's pitch range, its labels
    /// are TOGA, rudder 0 and wings level, and they are the very actions it flew: a student that
    /// outputs the labels, through the ordinary `Env::step`, flies the teacher's trajectory.
    #[test]
    fn a_guidance_teacher_labels_actions_the_student_can_output_and_flies_them() {
        let (mixture, cfg) = guidance_env(6.0);
        let mut env = Env::with_mixture(&mixture, cfg).unwrap();
        env.reset(5).unwrap();
        let teacher = Teacher::new(&mixture, cfg).unwrap();
        let [lo, hi] = teacher.knot_bounds_rad();
        assert!((lo - (-4f64).to_radians()).abs() < 1e-6 && (hi - 16f64.to_radians()).abs() < 1e-6);
        let since = env.policy_observation().t_s;
        let remaining_s = env.scenario().duration_s - since;
        let (schedule, value) = teacher.plan(5, &[], remaining_s, 40, 1).unwrap();
        assert!(value > 0.0, "the teacher survives paper-nominal: {value}");
        assert!(
            schedule
                .knots_rad
                .iter()
                .all(|k| (lo - 1e-12..=hi + 1e-12).contains(k))
        );
        let (low, high) = env.action_bounds();
        let mut follower = teacher.follower(schedule, &env, since);
        let mut labels = Vec::new();
        while !env.done() {
            labels.push(follower.step(&mut env));
        }
        assert!(env.summary().success());
        for a in &labels {
            let p = to_physical(a, &low, &high);
            assert_eq!(p[0], high[0], "TOGA");
            assert!(
                a[2].abs() < 1e-6 && a[3].abs() < 1e-6,
                "no rudder, wings level: {a:?}"
            );
            assert!((low[1]..=high[1]).contains(&p[1]));
        }
        let mut student = Env::with_mixture(&mixture, cfg).unwrap();
        student.reset(5).unwrap();
        for a in &labels {
            student.step(a);
        }
        let (t, s) = (env.simulator(), student.simulator());
        assert!(
            (t.height_m() - s.height_m()).abs() < 0.05,
            "{} vs {}",
            t.height_m(),
            s.height_m()
        );
        // The score the plan reported is the height the flight kept.
        assert!((value - env.summary().min_height_m).abs() < 0.5, "{value}");
    }

    /// The surface-space teacher keeps the bound's knot range and labels with its pitch loop's
    /// elevator (full thrust), as the bound flies it.
    #[test]
    fn a_surface_teacher_is_the_bounds_class() {
        let sc = shearguard_core::scenario::load("paper-nominal").unwrap();
        let mixture = TrainingMixture::single(&sc);
        let cfg = EnvConfig::default();
        let mut env = Env::with_mixture(&mixture, cfg).unwrap();
        env.reset(5).unwrap();
        let teacher = Teacher::new(&mixture, cfg).unwrap();
        assert_eq!(
            teacher.knot_bounds_rad(),
            OptimalOptions::default().pitch_bounds_rad
        );
        let since = env.policy_observation().t_s;
        let schedule = PitchSchedule {
            knot_spacing_s: 2.5,
            knots_rad: vec![0.15; 4],
        };
        let mut follower = teacher.follower(schedule.clone(), &env, since);
        let mut bound = ScheduleFollower::new(schedule);
        bound.reset(env.context());
        let (low, high) = env.action_bounds();
        for _ in 0..30 {
            let c = bound.command(&ControlInput {
                obs: *env.policy_observation(),
                warning_since_s: Some(since),
            });
            let label = follower.step(&mut env);
            assert_eq!(label, canonical_of(&c, &low, &high));
            assert!((label[0] - 1.0).abs() < 1e-6);
        }
    }

    /// Degree-seconds of true α above the shaker less `margin_deg` in the flight of `schedule`.
    fn alpha_over_deg_s(
        mixture: &TrainingMixture,
        cfg: EnvConfig,
        seed: u64,
        schedule: PitchSchedule,
        margin_deg: f64,
    ) -> f64 {
        let mut env = Env::with_mixture(mixture, cfg).unwrap();
        env.reset(seed).unwrap();
        let teacher = Teacher::new(mixture, cfg).unwrap();
        let since = env.policy_observation().t_s;
        let limit = env.context().stick_shaker_alpha_rad - margin_deg.to_radians();
        let mut f = teacher.follower(schedule, &env, since);
        let mut over = 0.0;
        while !env.done() {
            f.step(&mut env);
            over += (env.observation().alpha_rad - limit).max(0.0).to_degrees()
                * env.scenario().control_period_s;
        }
        over
    }

    /// An α-margin teacher plans flights that spend less time near the shaker than the
    /// bound's class does on the same draw and budget, in the strong paper-severe burst.
    #[test]
    fn an_alpha_margin_teacher_leaves_room_below_the_shaker() {
        let sc = shearguard_core::scenario::load("paper-severe").unwrap();
        let mixture = TrainingMixture::single(&sc);
        let cfg = EnvConfig {
            action_space: ActionSpace::parse("guidance:8").unwrap(),
            ..EnvConfig::default()
        };
        let mut env = Env::with_mixture(&mixture, cfg).unwrap();
        env.reset(3).unwrap();
        let remaining_s = env.scenario().duration_s - env.policy_observation().t_s;
        let plain = Teacher::new(&mixture, cfg).unwrap();
        let careful = plain.with_alpha_margin_deg(Some(3.0));
        let (a, _) = plain.plan(3, &[], remaining_s, 80, 1).unwrap();
        let (b, _) = careful.plan(3, &[], remaining_s, 80, 1).unwrap();
        let over_a = alpha_over_deg_s(&mixture, cfg, 3, a, 3.0);
        let over_b = alpha_over_deg_s(&mixture, cfg, 3, b, 3.0);
        assert!(
            over_a > 0.5,
            "the bound's class flies near the shaker: {over_a}"
        );
        assert!(over_b < 0.5 * over_a, "{over_b} vs {over_a}");
    }
}

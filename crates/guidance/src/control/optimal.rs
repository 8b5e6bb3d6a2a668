//! The optimal-control bound: the best escape possible with full knowledge of the wind (its
//! model and, for turbulent cases, the very turbulence realisation of the episode).
//!
//! Direct trajectory optimisation by single shooting: from the warning, full thrust, wings
//! level, and a piecewise-linear pitch-attitude schedule (knots every `knot_spacing_s`, the first
//! at the attitude held when the warning comes) tracked by the same pitch loop as the other
//! controllers. The knot values maximise the episode's minimum height subject to the stall rule
//! (α ≥ stall α ends the episode, and a violated episode scores its minimum height minus
//! 1000 m minus 50 m per second it fell short of the duration), found by the seeded CMA-ES of
//! [`crate::optimize`]. It is a bound over this control class with this budget — a
//! lower bound on the true optimum, validated on the Miele/Bulirsch benchmark
//! ([`shearguard_learning::eval::miele`]) where the same optimiser reaches the published optimum.
//!
//! The optimisation runs in [`Controller::reset`], because only then are the episode's seeds
//! known; results are cached per seed and warning source. The schedule is optimised with the
//! episode's own warning source (the fixed time, or the detector on the same observations, as
//! [`EpisodeContext::detector_warning`] says) and flown relative to the warning the episode
//! raises, so the optimised episode and the flown one are the same.

use crate::episode::{self, WarningMode};
use crate::optimize::{self, OptimizeOptions};
use serde::{Deserialize, Serialize};
use shearguard_core::contract::loops::{self, LoopGains, PitchHold};
use shearguard_core::contract::{ControlInput, Controller, EpisodeContext};
use shearguard_core::scenario::Scenario;
use shearguard_core::sim::Outcome;
use shearguard_core::sim::actuators::Controls;
use std::collections::BTreeMap;

/// Options of the bound.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OptimalOptions {
    /// Objective evaluations (episodes) per optimisation.
    pub evaluations: usize,
    /// Spacing of the pitch knots, s.
    pub knot_spacing_s: f64,
    /// Pitch bounds of the knots, rad.
    pub pitch_bounds_rad: [f64; 2],
    /// Threads per optimisation (campaigns already run cases in parallel).
    pub threads: usize,
}

impl Default for OptimalOptions {
    fn default() -> Self {
        Self {
            evaluations: 600,
            knot_spacing_s: 2.5,
            pitch_bounds_rad: [(-5f64).to_radians(), 25f64.to_radians()],
            threads: 1,
        }
    }
}

/// A pitch schedule relative to the warning.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PitchSchedule {
    /// Knot spacing, s (the first knot, at the warning, is the attitude then).
    pub knot_spacing_s: f64,
    /// Pitch at knots 1, 2, …, rad.
    pub knots_rad: Vec<f64>,
}

impl PitchSchedule {
    /// The reference at `elapsed_s` after the warning, starting from `pitch0_rad`.
    pub fn at(&self, pitch0_rad: f64, elapsed_s: f64) -> f64 {
        let u = (elapsed_s / self.knot_spacing_s).max(0.0);
        let k = u.floor() as usize;
        let f = u - k as f64;
        let value = |i: usize| {
            if i == 0 {
                pitch0_rad
            } else {
                self.knots_rad[(i - 1).min(self.knots_rad.len() - 1)]
            }
        };
        if k >= self.knots_rad.len() {
            value(self.knots_rad.len())
        } else {
            value(k) + f * (value(k + 1) - value(k))
        }
    }
}

/// The optimisation's result for one seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OptimalSolution {
    /// The schedule.
    pub schedule: PitchSchedule,
    /// Objective value (the minimum height when no rule was violated), m.
    pub objective_m: f64,
    /// Episodes flown.
    pub evaluations: usize,
}

/// A controller that flies a given schedule (used inside the optimisation, by the bound, and by
/// the DAgger teacher that re-plans from a state the student reached): full thrust, wings level,
/// the pitch loop tracking the schedule from the attitude at the first commanded instant.
#[derive(Debug, Clone)]
pub struct ScheduleFollower {
    schedule: PitchSchedule,
    gains: LoopGains,
    hold: PitchHold,
    ctx: Option<EpisodeContext>,
    pitch0: Option<f64>,
}

impl ScheduleFollower {
    /// A follower of `schedule` (reset it with the episode's context before commanding).
    pub fn new(schedule: PitchSchedule) -> Self {
        Self {
            schedule,
            gains: LoopGains::default(),
            hold: PitchHold::default(),
            ctx: None,
            pitch0: None,
        }
    }
}

impl Controller for ScheduleFollower {
    fn name(&self) -> String {
        "schedule".into()
    }
    fn reset(&mut self, ctx: &EpisodeContext) {
        self.hold.reset();
        self.ctx = Some(ctx.clone());
        self.pitch0 = None;
    }
    fn command(&mut self, i: &ControlInput) -> Controls {
        let ctx = self.ctx.as_ref().expect("reset before command");
        let Some(since) = i.warning_since_s else {
            return ctx.trim;
        };
        let p0 = *self.pitch0.get_or_insert(i.obs.pitch_rad);
        let reference = self.schedule.at(p0, i.obs.t_s - since);
        Controls {
            throttle: ctx.profile.throttle_max,
            elevator_rad: self.hold.elevator_rad(
                &self.gains,
                &i.obs,
                reference,
                ctx.trim.elevator_rad,
                &ctx.profile.elevator,
            ),
            aileron_rad: loops::aileron_rad(&self.gains, &i.obs, None, &ctx.profile.aileron),
            rudder_rad: loops::rudder_rad(&self.gains, &i.obs, &ctx.profile.rudder),
        }
    }
}

/// The bound's score of a flight, m: its minimum height, less 1000 m and 50 m per second
/// short of the end if it did not survive (`short_s`: the episode's duration less the time it
/// ended). Every planner of the bound's class scores with it (here, and the teacher's in
/// `learn::teacher`).
pub fn violation_score_m(min_height_m: f64, survived: bool, short_s: f64) -> f64 {
    if survived {
        min_height_m
    } else {
        min_height_m - 1000.0 - 50.0 * short_s.max(0.0)
    }
}

/// Fly a schedule and score it.
fn score(
    scenario: &Scenario,
    schedule: &PitchSchedule,
    wind_seed: Option<u64>,
    warning: WarningMode,
) -> f64 {
    let mut c = ScheduleFollower::new(schedule.clone());
    let f = episode::fly(scenario, &mut c, warning, wind_seed);
    violation_score_m(
        f.episode.metrics.min_height_m,
        f.episode.outcome == Outcome::Running,
        scenario.duration_s - f.episode.end_time_s,
    )
}

/// Optimise the schedule for `scenario` with the turbulence seed `wind_seed`.
///
/// # Panics
/// Never for valid options (the bounds and start point are built consistently).
pub fn optimise(
    scenario: &Scenario,
    opts: &OptimalOptions,
    wind_seed: Option<u64>,
    seed: u64,
) -> OptimalSolution {
    optimise_with(scenario, opts, wind_seed, seed, WarningMode::Fixed)
}

/// [`optimise`] with the episode's warning source.
///
/// # Panics
/// Never for valid options (the bounds and start point are built consistently).
pub fn optimise_with(
    scenario: &Scenario,
    opts: &OptimalOptions,
    wind_seed: Option<u64>,
    seed: u64,
    warning: WarningMode,
) -> OptimalSolution {
    let span = (scenario.duration_s - scenario.encounter.warning_time_s).max(opts.knot_spacing_s);
    let n = (span / opts.knot_spacing_s).ceil() as usize;
    let [lo, hi] = opts.pitch_bounds_rad;
    let x0 = vec![10f64.to_radians().clamp(lo, hi); n];
    let make = |x: &[f64]| PitchSchedule {
        knot_spacing_s: opts.knot_spacing_s,
        knots_rad: x.to_vec(),
    };
    let o = OptimizeOptions {
        budget: opts.evaluations,
        seed,
        sigma0: 0.3,
        threads: opts.threads,
        ..Default::default()
    };
    let r = optimize::maximize(
        |x| score(scenario, &make(x), wind_seed, warning),
        &x0,
        &vec![lo; n],
        &vec![hi; n],
        &o,
    )
    .expect("consistent bounds and start point");
    OptimalSolution {
        schedule: make(&r.x),
        objective_m: r.value,
        evaluations: r.evaluations,
    }
}

/// The optimal-bound controller for one scenario.
#[derive(Debug, Clone)]
pub struct OptimalBound {
    scenario: Scenario,
    /// Options.
    pub options: OptimalOptions,
    cache: BTreeMap<(Option<u64>, u64, bool), OptimalSolution>,
    current: Option<OptimalSolution>,
    follower: Option<ScheduleFollower>,
}

impl OptimalBound {
    /// A bound for `scenario` (the optimisation runs at the first reset for each seed).
    pub fn new(scenario: Scenario, options: OptimalOptions) -> Self {
        Self {
            scenario,
            options,
            cache: BTreeMap::new(),
            current: None,
            follower: None,
        }
    }

    /// The solution flown in the current episode.
    pub fn solution(&self) -> Option<&OptimalSolution> {
        self.current.as_ref()
    }
}

impl Controller for OptimalBound {
    fn name(&self) -> String {
        "optimal".into()
    }

    fn reset(&mut self, ctx: &EpisodeContext) {
        let key = (ctx.wind_seed, ctx.seed, ctx.detector_warning);
        let warning = if ctx.detector_warning {
            WarningMode::Detector
        } else {
            WarningMode::Fixed
        };
        let sol = self
            .cache
            .entry(key)
            .or_insert_with(|| {
                optimise_with(
                    &self.scenario,
                    &self.options,
                    ctx.wind_seed,
                    shearguard_core::wind::mix_seed(ctx.seed),
                    warning,
                )
            })
            .clone();
        self.current = Some(sol.clone());
        let mut f = ScheduleFollower::new(sol.schedule);
        f.reset(ctx);
        self.follower = Some(f);
    }

    fn command(&mut self, i: &ControlInput) -> Controls {
        self.follower
            .as_mut()
            .expect("reset before command")
            .command(i)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shearguard_core::contract::Controller;

    #[test]
    fn schedule_interpolates_from_the_warning_attitude() {
        let s = PitchSchedule {
            knot_spacing_s: 2.0,
            knots_rad: vec![0.2, 0.1],
        };
        assert!((s.at(0.0, 0.0) - 0.0).abs() < 1e-15);
        assert!((s.at(0.0, 1.0) - 0.1).abs() < 1e-15);
        assert!((s.at(0.0, 3.0) - 0.15).abs() < 1e-15);
        assert!((s.at(0.0, 10.0) - 0.1).abs() < 1e-15);
    }

    /// On the severe encounter the bound survives, never stalls, and does at least as well as
    /// the recovery procedure and every constant-pitch hold it could have flown.
    #[test]
    fn bound_beats_the_procedure_and_constant_pitch_on_paper_severe() {
        let sc = shearguard_core::scenario::load("paper-severe").unwrap();
        let mut opt = OptimalBound::new(
            sc.clone(),
            OptimalOptions {
                evaluations: 300,
                threads: 0,
                ..Default::default()
            },
        );
        let f = episode::fly(&sc, &mut opt, WarningMode::Fixed, None);
        assert_eq!(
            f.episode.outcome,
            Outcome::Running,
            "the bound must survive"
        );
        assert!(f.episode.metrics.max_alpha_rad < sc.sim.rules.stall_alpha_rad);
        let mut proc = crate::control::procedure::RecoveryProcedure::default();
        let p = episode::fly(&sc, &mut proc, WarningMode::Fixed, None);
        assert!(
            f.episode.metrics.min_height_m >= p.episode.metrics.min_height_m - 1.0,
            "bound {} vs procedure {}",
            f.episode.metrics.min_height_m,
            p.episode.metrics.min_height_m
        );
        for deg in [5.0, 10.0, 12.0] {
            let mut c = crate::control::build(&format!("toga-pitch:{deg}")).unwrap();
            let e = episode::fly(&sc, c.as_mut(), WarningMode::Fixed, None).episode;
            if e.outcome == Outcome::Running {
                assert!(
                    f.episode.metrics.min_height_m >= e.metrics.min_height_m - 1.0,
                    "{deg} deg hold beats the bound"
                );
            }
        }
        assert_eq!(opt.name(), "optimal");
    }
}

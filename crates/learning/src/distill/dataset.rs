//! The distillation dataset: the teacher (any controller built from a spec — an ONNX policy, the
//! recovery procedure, the optimal bound, …) flown through a suite's cases or randomised draws of
//! a scenario, in parallel; each episode's 10 Hz trajectory reconstructed with W-MSSA; the
//! labels (the teacher's thrust lever, its pitch target and its synergistic control mode) and the
//! flight-deck inputs of the trees.
//!
//! # Inputs (what the flight deck shows)
//! Airspeed and its trend, radio altitude, vertical speed, pitch, bank; optionally α (an AoA
//! indicator) and the F-factor. SI inside ([`Instrument::read_si`]); the SOP converts to pilot
//! units at its edge. The inputs are the **raw** instruments — what a pilot would read — while
//! the labels come from the W-MSSA reconstruction of the commands (the paper's "W-MSSA-
//! reconstructed actions serving as the expert target").
//!
//! # W-MSSA channels
//! M = 9 channels in the paper's order: airspeed (m/s), height (m), pitch, yaw (unwrapped),
//! roll (rad), then the teacher's throttle lever, elevator, rudder and aileron commands; N = 400
//! samples (0–39.9 s at 10 Hz), window L = 40, the [`WmssaConfig`] defaults (db4 level 3, soft
//! universal threshold from the finest band; vertical stacking, z-scored channels, the leading
//! components holding 95 % of the energy). An episode that ended early (a student's crash, in
//! closed-loop distillation) is reconstructed over its own length; one shorter than 2L samples
//! keeps its raw commands.
//!
//! # The pitch target
//! A pilot flies attitudes, the teacher moves the elevator. The target attributed to the teacher
//! at each instant is the **pitch reference for which the follower's own pitch-attitude hold
//! (`control::loops::PitchHold`, the loop the SOP follower flies) would command the teacher's
//! (reconstructed) elevator**, given the instruments (θ, q) at that instant: the loop inverted,
//! its integrator carried along ([`inverse_pitch_hold`]). For the recovery procedure, which flies
//! the same loop, this recovers its pitch schedule exactly (a test checks it); for any other
//! teacher it is the attitude its elevator is "asking for" in the follower's terms.
//!
//! # Relabelling the student's states (closed-loop distillation)
//! The teacher **rides along** ([`fly_cases`] with a shadow): at every control step it is given
//! the same instruments and warning as the flying SOP follower and its command is recorded but
//! not applied. For a stateless teacher (an ONNX policy) that is exactly its action at the
//! visited state. For a stateful one (the procedure's rotation schedule and α-rate filter, the
//! optimal bound's time schedule, every pitch-hold integrator) it is the action of a teacher that
//! has been watching this flight since the warning — its internal state evolves on the student's
//! trajectory, not on one it flew itself. That is the DAgger query a stateful expert can answer
//! without restoring the simulator mid-episode.

use super::DistillError;
use super::control_modes::{Mode, ModeConfig};
use super::mssa::{self, WmssaConfig};
use crate::eval::campaign;
use serde::{Deserialize, Serialize};
use shearguard_core::contract::loops::LoopGains;
use shearguard_core::contract::{ControlInput, Controller, EpisodeContext, Observation};
use shearguard_core::scenario::{self, Overrides, Scenario, ScenarioError, SuiteCase};
use shearguard_core::sim::Outcome;
use shearguard_core::sim::actuators::Controls;
use shearguard_core::sim::aircraft::SurfaceLimits;
use shearguard_guidance::control::ControllerError;
use shearguard_guidance::episode::{self, WarningMode};
use shearguard_guidance::format::sop::Instrument;

/// The W-MSSA channels, in the paper's order.
pub const CHANNELS: [&str; 9] = [
    "airspeed_mps",
    "height_m",
    "pitch_rad",
    "yaw_rad",
    "roll_rad",
    "throttle",
    "elevator_rad",
    "rudder_rad",
    "aileron_rad",
];
/// Index of the throttle channel in [`CHANNELS`].
pub const CH_THROTTLE: usize = 5;
/// Index of the elevator channel.
pub const CH_ELEVATOR: usize = 6;
/// Index of the pitch channel.
pub const CH_PITCH: usize = 2;
/// Samples per episode (40 s at 10 Hz).
pub const N_SAMPLES: usize = 400;

/// A dataset that cannot be built. Names the case, spec or file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DatasetError {
    /// A scenario or suite that cannot be loaded.
    #[error("{what}")]
    Scenario {
        /// What was being loaded.
        what: String,
        /// Cause.
        #[source]
        source: Box<ScenarioError>,
    },
    /// A controller that cannot be built.
    #[error("controller `{spec}` for case `{case_id}`")]
    Controller {
        /// The spec.
        spec: String,
        /// The case.
        case_id: String,
        /// Cause.
        #[source]
        source: Box<ControllerError>,
    },
    /// A controller panicked.
    #[error("controller `{name}` panicked on case `{case_id}`: {message}")]
    Panicked {
        /// The controller.
        name: String,
        /// The case.
        case_id: String,
        /// The panic message.
        message: String,
    },
    /// A numeric step failed.
    #[error("case `{case_id}`")]
    Numeric {
        /// The case.
        case_id: String,
        /// Cause.
        #[source]
        source: DistillError,
    },
    /// Nothing to learn from.
    #[error("{0}")]
    Empty(String),
}

/// One episode to fly: a resolved scenario and the seed for its turbulence and controller.
#[derive(Debug, Clone)]
pub struct Case {
    /// A readable id.
    pub id: String,
    /// The scenario.
    pub scenario: Scenario,
    /// Seed passed to [`episode::fly`].
    pub seed: u64,
    /// The case as the campaign names it (for its metrics rows).
    pub suite_case: SuiteCase,
}

impl Case {
    /// A single scenario as a case (no variation), flown with `seed`.
    pub fn single(id: &str, scenario: Scenario, seed: u64) -> Self {
        Self {
            suite_case: SuiteCase {
                id: id.to_string(),
                base: scenario.name.clone(),
                overrides: Overrides::default(),
                location: None,
            },
            id: id.to_string(),
            scenario,
            seed,
        }
    }
}

/// The cases of a suite (each case's seed is the campaign's [`campaign::run_seed`], so these
/// are the campaign's episodes).
///
/// # Errors
/// [`DatasetError::Scenario`] naming the suite or case.
pub fn suite_cases(suite: &str) -> Result<Vec<Case>, DatasetError> {
    let (file, path) = scenario::load_suite(suite).map_err(|e| DatasetError::Scenario {
        what: format!("suite `{suite}`"),
        source: Box::new(e),
    })?;
    file.expand()
        .into_iter()
        .map(|c| {
            let sc = scenario::load_with(c.scenario_ref(), &c.overrides).map_err(|e| {
                DatasetError::Scenario {
                    what: format!("suite {} case `{}`", path.display(), c.id),
                    source: Box::new(e),
                }
            })?;
            Ok(Case {
                seed: campaign::run_seed(&c, 0),
                id: c.id.clone(),
                scenario: sc,
                suite_case: c,
            })
        })
        .collect()
}

/// The seed of draw `i` from base seed `seed` (SplitMix64 of their combination).
pub fn draw_seed(seed: u64, i: usize) -> u64 {
    let mut z = seed ^ (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// `n` draws from the `[randomize]` ranges of `scenario_name`, draw `i` with seed
/// [`draw_seed`]`(seed, i)` (also its turbulence and controller seed).
///
/// # Errors
/// [`DatasetError::Scenario`]; [`DatasetError::Empty`] when the scenario has no ranges.
pub fn random_cases(scenario_name: &str, n: usize, seed: u64) -> Result<Vec<Case>, DatasetError> {
    let base = scenario::load(scenario_name).map_err(|e| DatasetError::Scenario {
        what: format!("scenario `{scenario_name}`"),
        source: Box::new(e),
    })?;
    if base.randomize.is_none() {
        return Err(DatasetError::Empty(format!(
            "scenario `{scenario_name}` has no [randomize] ranges to draw episodes from"
        )));
    }
    (0..n)
        .map(|i| {
            let s = draw_seed(seed, i);
            let sc = base.sample(s).map_err(|e| DatasetError::Scenario {
                what: format!("scenario `{scenario_name}` draw {i}"),
                source: Box::new(e),
            })?;
            Ok(Case::single(&format!("{}#{i}", base.name), sc, s))
        })
        .collect()
}

/// A flown episode: the instruments at every 10 Hz sample, the commands flown, and the
/// teacher's commands (the same when the teacher flew; the shadow's when it rode along).
#[derive(Debug, Clone)]
pub struct Rollout {
    /// Index of the case.
    pub case: usize,
    /// The case id.
    pub id: String,
    /// The seed.
    pub seed: u64,
    /// Name of the controller that flew.
    pub flown_by: String,
    /// When the warning came, s.
    pub warning_s: Option<f64>,
    /// Outcome (`Running` = survived).
    pub outcome: Outcome,
    /// Minimum height, m.
    pub min_height_m: f64,
    /// The controller's episode context (trim, limits).
    pub ctx: EpisodeContext,
    /// The instruments, one per sample (t < duration).
    pub obs: Vec<Observation>,
    /// The commands in force at each sample.
    pub flown: Vec<Controls>,
    /// The teacher's command at each sample.
    pub teacher: Vec<Controls>,
    /// The maximum downdraft of the case's burst, m/s.
    pub max_downdraft_mps: f64,
}

impl Rollout {
    /// Whether the episode ended without a violation.
    pub fn survived(&self) -> bool {
        self.outcome.is_survival()
    }

    /// Sample times, s.
    pub fn t_s(&self) -> Vec<f64> {
        self.obs.iter().map(|o| o.t_s).collect()
    }
}

/// Builds a controller for a case.
pub type ControllerFactory<'a> =
    &'a (dyn Fn(&Case) -> Result<Box<dyn Controller>, DatasetError> + Sync);

/// The factory of a controller spec (`control::build_for`, so scenario-aware specs such as
/// `optimal:N` work; `onnx:PATH`, `onnx-bare:PATH` and `sop:PATH` when registered).
pub fn spec_factory(
    spec: &str,
) -> impl Fn(&Case) -> Result<Box<dyn Controller>, DatasetError> + Sync + '_ {
    move |c: &Case| {
        shearguard_guidance::control::build_for(spec, &c.scenario).map_err(|e| {
            DatasetError::Controller {
                spec: spec.to_string(),
                case_id: c.id.clone(),
                source: Box::new(e),
            }
        })
    }
}

/// A controller that flies `flying` and, when given, feeds the same inputs to `shadow` and
/// records what it would have commanded.
struct Recorder {
    flying: Box<dyn Controller>,
    shadow: Option<Box<dyn Controller>>,
    log: Vec<(f64, Controls)>,
}

impl Controller for Recorder {
    fn name(&self) -> String {
        self.flying.name()
    }
    fn reset(&mut self, ctx: &EpisodeContext) {
        self.flying.reset(ctx);
        if let Some(s) = self.shadow.as_mut() {
            s.reset(ctx);
        }
        self.log.clear();
    }
    fn command(&mut self, input: &ControlInput) -> Controls {
        let shadow = self.shadow.as_mut().map(|s| s.command(input));
        let c = self.flying.command(input);
        self.log.push((input.obs.t_s, shadow.unwrap_or(c)));
        c
    }
}

fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".to_string())
}

/// The first downburst's maximum downdraft as the campaign reads it, m/s.
fn downdraft_of(c: &Case) -> f64 {
    // The campaign's metrics carry the intensity; reuse them on an empty flight-free record.
    c.scenario
        .file
        .wind
        .iter()
        .find_map(|w| match w {
            scenario::WindFile::VortexRing {
                max_downdraft_mps, ..
            }
            | scenario::WindFile::OsegueraBowles {
                max_downdraft_mps, ..
            }
            | scenario::WindFile::Vicroy {
                max_downdraft_mps, ..
            } => *max_downdraft_mps,
            _ => None,
        })
        .unwrap_or(f64::NAN)
}

/// Fly one case with `pilot` (and `shadow` riding along).
///
/// # Errors
/// A controller that cannot be built or panics.
pub fn fly_case(
    index: usize,
    case: &Case,
    pilot: ControllerFactory,
    shadow: Option<ControllerFactory>,
    warning: WarningMode,
) -> Result<Rollout, DatasetError> {
    let mut rec = Recorder {
        flying: pilot(case)?,
        shadow: shadow.map(|f| f(case)).transpose()?,
        log: Vec::new(),
    };
    let name = rec.name();
    let flight = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        episode::fly(&case.scenario, &mut rec, warning, Some(case.seed))
    }))
    .map_err(|p| DatasetError::Panicked {
        name: name.clone(),
        case_id: case.id.clone(),
        message: panic_message(p.as_ref()),
    })?;
    let mut ctx = episode::context(&case.scenario, case.seed);
    ctx.wind_seed = Some(case.seed);
    let duration = case.scenario.duration_s;
    let rows: Vec<_> = flight
        .episode
        .rows
        .iter()
        .filter(|r| r.snapshot.t_s < duration - 1e-9)
        .collect();
    let obs: Vec<Observation> = rows
        .iter()
        .map(|r| Observation::from_snapshot(&r.snapshot))
        .collect();
    let flown: Vec<Controls> = rows.iter().map(|r| r.snapshot.commands).collect();
    // The teacher's command at each sample: the log entry at that time (the last one carried
    // over for a terminal sample without a control step).
    let mut teacher = Vec::with_capacity(rows.len());
    let mut j = 0;
    let mut last = flown.first().copied().unwrap_or(ctx.trim);
    for o in &obs {
        while j < rec.log.len() && rec.log[j].0 <= o.t_s + 1e-9 {
            last = rec.log[j].1;
            j += 1;
        }
        teacher.push(last);
    }
    Ok(Rollout {
        case: index,
        id: case.id.clone(),
        seed: case.seed,
        flown_by: name,
        warning_s: flight.warning_s,
        outcome: flight.episode.outcome,
        min_height_m: flight.episode.metrics.min_height_m,
        ctx,
        obs,
        flown,
        teacher,
        max_downdraft_mps: downdraft_of(case),
    })
}

/// Fly every case on `jobs` threads (0: all cores), results in case order.
///
/// # Errors
/// The error of the lowest failing case.
pub fn fly_cases(
    cases: &[Case],
    pilot: ControllerFactory,
    shadow: Option<ControllerFactory>,
    warning: WarningMode,
    jobs: usize,
) -> Result<Vec<Rollout>, DatasetError> {
    campaign::parallel_map(
        cases.len(),
        jobs,
        &|i| fly_case(i, &cases[i], pilot, shadow, warning),
        &|| {},
    )
}

/// The raw W-MSSA channels of a rollout (`[channel][sample]`, [`CHANNELS`] order): its states
/// and the **teacher's** commands.
pub fn channels(r: &Rollout) -> Vec<Vec<f64>> {
    let mut yaw = Vec::with_capacity(r.obs.len());
    let mut prev: Option<f64> = None;
    for o in &r.obs {
        let y = match prev {
            None => o.yaw_rad,
            Some(p) => p + shearguard_core::frames::wrap_pi(o.yaw_rad - p),
        };
        yaw.push(y);
        prev = Some(y);
    }
    vec![
        r.obs.iter().map(|o| o.airspeed_mps).collect(),
        r.obs.iter().map(|o| o.height_m).collect(),
        r.obs.iter().map(|o| o.pitch_rad).collect(),
        yaw,
        r.obs.iter().map(|o| o.roll_rad).collect(),
        r.teacher.iter().map(|c| c.throttle).collect(),
        r.teacher.iter().map(|c| c.elevator_rad).collect(),
        r.teacher.iter().map(|c| c.rudder_rad).collect(),
        r.teacher.iter().map(|c| c.aileron_rad).collect(),
    ]
}

/// A rollout's W-MSSA reconstruction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Reconstruction {
    /// The raw channels.
    pub raw: Vec<Vec<f64>>,
    /// The reconstruction (the raw channels when `smoothed` is false).
    pub rec: Vec<Vec<f64>>,
    /// Components kept.
    pub components: usize,
    /// Their energy fraction.
    pub energy_fraction: f64,
    /// Whether W-MSSA was applied (episodes shorter than 2L keep their raw channels).
    pub smoothed: bool,
}

/// Reconstruct a rollout's channels with W-MSSA.
///
/// # Errors
/// A numeric failure of W-MSSA (non-finite data), naming the case.
pub fn reconstruct(r: &Rollout, cfg: &WmssaConfig) -> Result<Reconstruction, DatasetError> {
    let raw = channels(r);
    let n = raw[0].len();
    if n < 2 * cfg.mssa.window {
        return Ok(Reconstruction {
            rec: raw.clone(),
            raw,
            components: 0,
            energy_fraction: 1.0,
            smoothed: false,
        });
    }
    let m = mssa::wmssa(&raw, cfg).map_err(|source| DatasetError::Numeric {
        case_id: r.id.clone(),
        source,
    })?;
    Ok(Reconstruction {
        raw,
        rec: m.reconstruction,
        components: m.components,
        energy_fraction: m.energy_fraction,
        smoothed: true,
    })
}

/// The pitch references for which the follower's pitch-attitude hold (`loops::PitchHold` with
/// gains `g`, trim elevator `trim_elevator_rad`, limits `limits`), seeing pitch `theta_rad` and
/// pitch rate `q_radps` at times `t_s`, commands `elevator_rad` (clipped to the limits first):
/// the loop solved for its reference step by step, its integrator (anti-windup and clamp as in
/// `PitchHold`) carried along from zero at the first sample.
pub fn inverse_pitch_hold(
    g: &LoopGains,
    trim_elevator_rad: f64,
    limits: &SurfaceLimits,
    t_s: &[f64],
    theta_rad: &[f64],
    q_radps: &[f64],
    elevator_rad: &[f64],
) -> Vec<f64> {
    let mut integral = 0.0_f64;
    let mut last_t: Option<f64> = None;
    let mut out = Vec::with_capacity(t_s.len());
    for k in 0..t_s.len() {
        let dt = last_t.map_or(0.0, |t| (t_s[k] - t).max(0.0));
        last_t = Some(t_s[k]);
        let d = limits.clip(elevator_rad[k]);
        let base = trim_elevator_rad + g.pitch_d * q_radps[k];
        let at_limit = d >= limits.max_rad - 1e-12 || d <= limits.min_rad + 1e-12;
        // Inside the limits the output is base + Kp·e + Ki·(I + e·dt) (or the clamped I).
        let mut err = if at_limit {
            (d - base - g.pitch_i * integral) / g.pitch_p
        } else {
            (d - base - g.pitch_i * integral) / (g.pitch_p + g.pitch_i * dt)
        };
        if !at_limit {
            let i_new = integral + err * dt;
            if i_new.abs() > g.pitch_i_limit {
                let ic = i_new.clamp(-g.pitch_i_limit, g.pitch_i_limit);
                err = (d - base - g.pitch_i * ic) / g.pitch_p;
            }
        }
        // The integrator update exactly as PitchHold does it.
        let unclipped = base + g.pitch_p * err + g.pitch_i * integral;
        let saturated = (unclipped >= limits.max_rad && err > 0.0)
            || (unclipped <= limits.min_rad && err < 0.0);
        if !saturated {
            integral = (integral + err * dt).clamp(-g.pitch_i_limit, g.pitch_i_limit);
        }
        out.push(theta_rad[k] - err);
    }
    out
}

/// The labels of one rollout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Labels {
    /// First sample at or after the warning (`len` when none).
    pub first: usize,
    /// The teacher's pitch target from the reconstructed elevator, `lookahead_s` ahead, rad (NaN
    /// before `first`).
    pub pitch_target_rad: Vec<f64>,
    /// The instantaneous target from the raw elevator (for the figures), rad.
    pub pitch_target_raw_rad: Vec<f64>,
    /// The reconstructed throttle lever, clipped to the lever's range.
    pub throttle: Vec<f64>,
    /// The synergistic mode at each sample (from the reconstructed lever and attitude).
    pub modes: Vec<Mode>,
}

/// Label a rollout from its reconstruction. The pitch target of each sample is the teacher's
/// target `lookahead_s` later (the last one near the end of the record): the attitude the
/// teacher is heading for, which a pilot flies towards at the normal rate (0: the instantaneous
/// target).
pub fn labels(
    r: &Rollout,
    rec: &Reconstruction,
    modes: &ModeConfig,
    g: &LoopGains,
    lookahead_s: f64,
) -> Labels {
    let n = r.obs.len();
    let first = r.warning_s.map_or(n, |w| {
        r.obs.iter().position(|o| o.t_s >= w - 1e-9).unwrap_or(n)
    });
    let t: Vec<f64> = r.obs[first..].iter().map(|o| o.t_s).collect();
    let theta: Vec<f64> = r.obs[first..].iter().map(|o| o.pitch_rad).collect();
    let q: Vec<f64> = r.obs[first..]
        .iter()
        .map(|o| o.rates_body_radps[1])
        .collect();
    let lim = &r.ctx.profile.elevator;
    let trim = r.ctx.trim.elevator_rad;
    let mut target = vec![f64::NAN; first];
    target.extend(inverse_pitch_hold(
        g,
        trim,
        lim,
        &t,
        &theta,
        &q,
        &rec.rec[CH_ELEVATOR][first..],
    ));
    let mut target_raw = vec![f64::NAN; first];
    target_raw.extend(inverse_pitch_hold(
        g,
        trim,
        lim,
        &t,
        &theta,
        &q,
        &rec.raw[CH_ELEVATOR][first..],
    ));
    let dt = r.ctx.control_period_s;
    let shift = (lookahead_s.max(0.0) / dt).round() as usize;
    if shift > 0 && n > first {
        let inst = target.clone();
        for k in first..n {
            target[k] = inst[(k + shift).min(n - 1)];
        }
    }
    // The lever cannot pass its stops: the reconstruction's overshoot of a TOGA step is clipped
    // before the modes are read from it.
    let (lo, hi) = (r.ctx.profile.throttle_min, r.ctx.profile.throttle_max);
    let throttle: Vec<f64> = rec.rec[CH_THROTTLE]
        .iter()
        .map(|v| v.clamp(lo, hi))
        .collect();
    Labels {
        first,
        pitch_target_rad: target,
        pitch_target_raw_rad: target_raw,
        modes: modes.modes(&throttle, &rec.rec[CH_PITCH], dt, hi),
        throttle,
    }
}

/// The tree inputs: the six basic instruments, plus α and the F-factor when asked.
pub fn instruments(with_alpha: bool, with_f_factor: bool) -> Vec<Instrument> {
    let mut v = vec![
        Instrument::AirspeedKt,
        Instrument::AirspeedRateMps2,
        Instrument::HeightFt,
        Instrument::VerticalSpeedFpm,
        Instrument::PitchDeg,
        Instrument::RollDeg,
    ];
    if with_alpha {
        v.push(Instrument::AlphaDeg);
    }
    if with_f_factor {
        v.push(Instrument::FFactor);
    }
    v
}

/// Training samples (one per post-warning instant), columnar.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Samples {
    /// The inputs.
    pub instruments: Vec<Instrument>,
    /// Feature rows, SI, in `instruments` order.
    pub x: Vec<Vec<f64>>,
    /// The instruments of each sample.
    pub obs: Vec<Observation>,
    /// The teacher's pitch target, rad.
    pub pitch_target_rad: Vec<f64>,
    /// The teacher's reconstructed throttle lever.
    pub throttle: Vec<f64>,
    /// The teacher's mode.
    pub mode: Vec<Mode>,
    /// Index of the rollout in its batch.
    pub episode: Vec<usize>,
    /// Closed-loop iteration the sample comes from (0: the teacher's own flights).
    pub iteration: Vec<usize>,
    /// Sample time, s.
    pub t_s: Vec<f64>,
    /// Training weight.
    pub weight: Vec<f64>,
}

impl Samples {
    /// An empty set over `instruments`.
    pub fn new(instruments: Vec<Instrument>) -> Self {
        Self {
            instruments,
            ..Default::default()
        }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// No samples.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// The feature row of an observation.
    pub fn row(&self, o: &Observation) -> Vec<f64> {
        self.instruments.iter().map(|i| i.read_si(o)).collect()
    }

    /// Add the post-warning samples of a labelled rollout (those with a finite target), each
    /// with weight `1 + critical_weight` where α is within `critical_margin_rad` of the
    /// stick-shaker α (VIPER's idea: the shallow tree's capacity goes where a wrong action is
    /// costly; training only — α need not be an input), 1 elsewhere.
    pub fn push(
        &mut self,
        r: &Rollout,
        l: &Labels,
        episode: usize,
        iteration: usize,
        critical_weight: f64,
        critical_margin_rad: f64,
    ) {
        let critical_alpha = r.ctx.stick_shaker_alpha_rad - critical_margin_rad;
        for k in l.first..r.obs.len() {
            if !l.pitch_target_rad[k].is_finite() {
                continue;
            }
            self.x.push(self.row(&r.obs[k]));
            self.obs.push(r.obs[k]);
            self.pitch_target_rad.push(l.pitch_target_rad[k]);
            self.throttle.push(l.throttle[k]);
            self.mode.push(l.modes[k]);
            self.episode.push(episode);
            self.iteration.push(iteration);
            self.t_s.push(r.obs[k].t_s);
            self.weight.push(if r.obs[k].alpha_rad >= critical_alpha {
                1.0 + critical_weight
            } else {
                1.0
            });
        }
    }

    /// Append another set over the same instruments.
    pub fn extend(&mut self, o: &Samples) {
        self.x.extend(o.x.iter().cloned());
        self.obs.extend(&o.obs);
        self.pitch_target_rad.extend(&o.pitch_target_rad);
        self.throttle.extend(&o.throttle);
        self.mode.extend(&o.mode);
        self.episode.extend(&o.episode);
        self.iteration.extend(&o.iteration);
        self.t_s.extend(&o.t_s);
        self.weight.extend(&o.weight);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shearguard_core::contract::loops::PitchHold;
    use shearguard_guidance::control::procedure::RecoveryProcedure;

    /// The procedure with its pitch schedule recorded after every command.
    struct Logged {
        p: RecoveryProcedure,
        refs: Vec<(f64, Option<f64>)>,
    }
    impl Controller for Logged {
        fn name(&self) -> String {
            "logged".into()
        }
        fn reset(&mut self, ctx: &EpisodeContext) {
            self.p.reset(ctx);
            self.refs.clear();
        }
        fn command(&mut self, i: &ControlInput) -> Controls {
            let c = self.p.command(i);
            self.refs.push((i.obs.t_s, self.p.pitch_reference_rad()));
            c
        }
    }

    #[test]
    fn the_inverse_loop_recovers_the_procedures_pitch_schedule() {
        // The procedure flies the same pitch hold: inverting its elevator must give back its own
        // schedule, and flying the recovered references forward must give back the elevator.
        let sc = scenario::load("paper-severe").unwrap();
        let mut c = Logged {
            p: RecoveryProcedure::default(),
            refs: Vec::new(),
        };
        let f = episode::fly(&sc, &mut c, WarningMode::Fixed, Some(0));
        let ctx = episode::context(&sc, 0);
        let rows: Vec<_> = f
            .episode
            .rows
            .iter()
            .filter(|r| r.snapshot.t_s >= 10.0 - 1e-9 && r.snapshot.t_s < 40.0 - 1e-9)
            .collect();
        let obs: Vec<Observation> = rows
            .iter()
            .map(|r| Observation::from_snapshot(&r.snapshot))
            .collect();
        let t: Vec<f64> = obs.iter().map(|o| o.t_s).collect();
        let theta: Vec<f64> = obs.iter().map(|o| o.pitch_rad).collect();
        let q: Vec<f64> = obs.iter().map(|o| o.rates_body_radps[1]).collect();
        let e: Vec<f64> = rows
            .iter()
            .map(|r| r.snapshot.commands.elevator_rad)
            .collect();
        let g = LoopGains::default();
        let lim = &ctx.profile.elevator;
        let refs = inverse_pitch_hold(&g, ctx.trim.elevator_rad, lim, &t, &theta, &q, &e);
        let mut hold = PitchHold::default();
        let mut compared = 0;
        for k in 0..t.len() {
            let fwd = hold.elevator_rad(&g, &obs[k], refs[k], ctx.trim.elevator_rad, lim);
            assert!((fwd - e[k]).abs() < 1e-9, "t = {}: {fwd} vs {}", t[k], e[k]);
            let at_limit = e[k] >= lim.max_rad - 1e-9 || e[k] <= lim.min_rad + 1e-9;
            let sched = c
                .refs
                .iter()
                .find(|(tt, _)| (tt - t[k]).abs() < 1e-9)
                .and_then(|(_, r)| *r)
                .unwrap();
            if !at_limit {
                assert!(
                    (refs[k] - sched).abs() < 1e-9,
                    "t = {}: {} vs {} deg",
                    t[k],
                    refs[k].to_degrees(),
                    sched.to_degrees()
                );
                compared += 1;
            }
        }
        assert!(compared > 200, "{compared}");
    }

    #[test]
    fn draws_are_seeded_and_distinct() {
        let a = random_cases("paper-nominal", 3, 7).unwrap();
        let b = random_cases("paper-nominal", 3, 7).unwrap();
        assert_eq!(a.len(), 3);
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(x.seed, y.seed);
            assert_eq!(x.scenario.file, y.scenario.file);
        }
        assert_ne!(a[0].scenario.file, a[1].scenario.file);
        assert!(random_cases("calm", 1, 0).is_err());
    }
}

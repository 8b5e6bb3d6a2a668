//! The reinforcement-learning environment over the simulator and a scenario.
//!
//! One episode is one encounter drawn from the scenario's `[randomize]` ranges with an explicit
//! seed ([`Scenario::sample`]): the aircraft flies the scenario's approach mode (the paper's:
//! trim commands held; or the autopilot or a pilot, [`shearguard_core::approach`]) until the scenario's
//! warning time (the paper's 10 s), and
//! the agent flies from there to the end of the episode (40 s) at the control rate (10 Hz): 300
//! decisions. Starting at the warning keeps the policy comparable with the other controllers and
//! the optimal bound (all of which act from the warning) and with the daemon, which runs the
//! policy only once the trigger has fired.
//!
//! Terminations: crash (height ≤ the crash height), stall (α ≥ the stall α, 15°), a diverged
//! solution; truncation at the time limit. **Success** (the meta-objective's): reaching the time
//! limit with neither crash nor stall.
//!
//! Reward features φ ([`Features`]) are returned every step; the manual reward of the paper
//! (MR-PPO) and AR-PPO's learned reward are both `η·φ`.

use serde::{Deserialize, Serialize};
use shearguard_core::contract::{EpisodeContext, Observation};
use shearguard_core::scenario::{Scenario, ScenarioError, TrainingMixture};
use shearguard_core::sim::actuators::Controls;
use shearguard_core::sim::{Outcome, Simulator};
use shearguard_core::wind::WindSum;
use shearguard_core::wind::ffactor::TrailingMeanF;
use shearguard_guidance::control::guidance_action::GuidanceLoops;
use shearguard_guidance::format::history::{ObsHistory, ObsStack};
use shearguard_guidance::format::obs::{self, ActionSpace, ObsLayout, to_physical};

/// The privileged (true-state) vector's fields, in order, with their units: what
/// [`Env::write_privileged`] writes (the asymmetric critic's extra input; the policy never sees
/// it). Wind at the aircraft and its rate of change along the flight path (J·v + ∂W/∂t), NED;
/// true height above the runway; true airspeed; true α; the inertial flight-path angle; the
/// instantaneous F-factor and its trailing 1 km mean; time since the agent took over.
pub const PRIVILEGED_FIELDS: [&str; PRIVILEGED_LEN] = [
    "wind_north_mps",
    "wind_east_mps",
    "wind_down_mps",
    "wind_rate_north_mps2",
    "wind_rate_east_mps2",
    "wind_rate_down_mps2",
    "height_m",
    "airspeed_mps",
    "alpha_rad",
    "flight_path_angle_rad",
    "f_factor",
    "f_factor_1km",
    "time_since_takeover_s",
];

/// Length of the privileged vector.
pub const PRIVILEGED_LEN: usize = 13;

/// Errors of the environment.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EnvError {
    /// Unknown observation layout.
    #[error("unknown observation layout `{0}` (known: paper, instruments, operational)")]
    UnknownLayout(String),
    /// A drawn scenario could not be resolved.
    #[error("drawing an encounter from scenario `{scenario}` (seed {seed}): {cause}")]
    Draw {
        /// Scenario name.
        scenario: String,
        /// Seed.
        seed: u64,
        /// Cause.
        cause: Box<ScenarioError>,
    },
    /// An observation history whose stride is not whole control periods of a drawn scenario.
    #[error("scenario `{scenario}`: {cause}")]
    History {
        /// Scenario name.
        scenario: String,
        /// Cause.
        cause: Box<shearguard_guidance::format::policy::PolicyError>,
    },
    /// A training checkpoint that does not fit.
    #[error("checkpoint: {0}")]
    Checkpoint(String),
    /// The warning time is not inside the episode.
    #[error(
        "scenario `{scenario}`: warning time {warning_s} s must lie in [0, duration {duration_s} s)"
    )]
    Warning {
        /// Scenario name.
        scenario: String,
        /// Warning time, s.
        warning_s: f64,
        /// Duration, s.
        duration_s: f64,
    },
}

/// Environment settings that contradict each other or cannot be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SettingsError {
    /// A thrust-rule name other than `on`, `low` or `off`.
    #[error("thrust rule `{0}`: expected `on`, `low` or `off`")]
    ThrustRule(String),
    /// A guidance action space with the thrust rule on.
    #[error(
        "action space `{action_space}` needs the thrust rule off (a guidance policy commands TOGA \
         itself; the rule would be a second thrust authority)"
    )]
    GuidanceWithThrustRule {
        /// The action space (its name).
        action_space: String,
    },
}

/// Number of reward features.
pub const N_FEATURES: usize = 7;

/// Names of the reward features, in order (the manual reward's terms).
pub const FEATURE_NAMES: [&str; N_FEATURES] = [
    "alive",
    "e_V",
    "e_h",
    "e_theta",
    "e_phi",
    "e_psi",
    "violation",
];

/// Constants of the manual reward's error terms (the paper gives the weights and the targets;
/// its airspeed error form and `h_safe` are not published, so they are stated here).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ErrorForms {
    /// Safe approach speed below which airspeed is penalised, m/s (seed: 70).
    pub v_ref_mps: f64,
    /// Unit of the airspeed deficit inside the Huber loss, m/s.
    pub v_scale_mps: f64,
    /// Height below which altitude is penalised, m: 1500 ft, the top of the reactive windshear
    /// warning envelope (the paper's "critical decision height" is not given).
    pub h_safe_m: f64,
    /// Unit of the height deficit inside the Huber loss, m.
    pub h_scale_m: f64,
    /// Go-around pitch target, rad (seed: 15°).
    pub pitch_target_rad: f64,
    /// α at or above which a step is a violation, rad (seed: 15°; the profile's stall α).
    pub violation_alpha_rad: f64,
    /// The operational forms: the height error is the height lost since the
    /// warning (`h_safe` = the height at the warning) and the airspeed error is the deficit below
    /// 1.1 V_SR of the episode's aircraft, mass and configuration (the stick-shaker speed in
    /// 1 g flight, about 0.9 V_ref), instead of the absolute 457.2 m and 70 m/s. `false` (the
    /// default): the paper-protocol forms above.
    #[serde(default)]
    pub relative: bool,
    /// When set, the attitude term `e_θ` becomes the α margin term
    /// `max(0, α − (α_shaker − margin))` in degrees (the stick-shaker α less this margin, rad)
    /// instead of the distance to the 15° go-around pitch. `None` (default): the paper's e_θ.
    #[serde(default)]
    pub alpha_margin_rad: Option<f64>,
    /// The relative airspeed error's floor over V_SR (`None`: [`SHAKER_SPEED_OVER_VSR`], the
    /// stick-shaker speed in 1 g). An ablation: 1.0 leaves the speed between the shaker and the
    /// stall to the α-margin term, as the procedure's "follow the shaker" does.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_floor_over_vsr: Option<f64>,
}

impl Default for ErrorForms {
    fn default() -> Self {
        Self {
            v_ref_mps: 70.0,
            v_scale_mps: 1.0,
            h_safe_m: 457.2,
            h_scale_m: 10.0,
            pitch_target_rad: 15f64.to_radians(),
            violation_alpha_rad: 15f64.to_radians(),
            relative: false,
            alpha_margin_rad: None,
            speed_floor_over_vsr: None,
        }
    }
}

impl ErrorForms {
    /// The operational forms: relative height and speed errors and the α margin
    /// term with a 1° margin below the shaker.
    pub fn operational() -> Self {
        Self {
            relative: true,
            alpha_margin_rad: Some(1f64.to_radians()),
            ..Self::default()
        }
    }
}

/// The stick-shaker speed over V_SR used by the relative airspeed error.
pub const SHAKER_SPEED_OVER_VSR: f64 = 1.1;

/// Huber loss with δ = 1: `x²/2` for |x| ≤ 1, `|x| − 1/2` beyond.
pub fn huber(x: f64) -> f64 {
    let a = x.abs();
    if a <= 1.0 { 0.5 * a * a } else { a - 0.5 }
}

/// The reward features of one step, all ≥ 0, in the order of [`FEATURE_NAMES`]:
/// - `alive` = 1 while flying (0 on the violating step);
/// - `e_V = huber(max(0, V_ref − V)/V_scale)`, `e_h = huber(max(0, h_safe − h)/h_scale)`
///   (the paper: penalised only below V_ref and h_safe, Huber "to prevent exploding gradients");
/// - `e_θ = |θ − θ_target|`, `e_φ = |φ|`, `e_ψ = |ψ − ψ_ref|` in **degrees**.
///
/// Units: the paper's weights (λ_V 0.5, λ_h 0.3, λ_θ = λ_φ = λ_ψ = 0.1 against R_alive 1 and
/// P_violation 1000) only make sense if each term is O(1) per step at typical deviations, so
/// the airspeed deficit is in m/s, the height deficit in tens of metres and the angles in
/// degrees (with radians the attitude terms would be ~50× weaker than the paper's narrative of
/// an agent pulled towards 15° pitch implies).
/// - `violation` = 1 on a crash or α ≥ 15° (the paper's P_violation, which terminates).
pub type Features = [f64; N_FEATURES];

/// The paper's manual reward weights (its Table 1) on [`Features`]: `R = R_alive − λ_V e_V −
/// λ_h e_h − λ_θ e_θ − λ_φ e_φ − λ_ψ e_ψ − P_violation` (the paper's printed equation shows `+`
/// before the λ_h…λ_ψ terms; they are penalties, as its text says).
pub const MANUAL_WEIGHTS: [f64; N_FEATURES] = [1.0, 0.5, 0.3, 0.1, 0.1, 0.1, 1000.0];

/// Signs of the features in the reward: `R = Σ_j sign_j · w_j · φ_j` with every weight > 0.
pub const FEATURE_SIGNS: [f64; N_FEATURES] = [1.0, -1.0, -1.0, -1.0, -1.0, -1.0, -1.0];

/// `Σ_j sign_j w_j φ_j`.
pub fn reward(weights: &[f64; N_FEATURES], phi: &Features) -> f64 {
    (0..N_FEATURES)
        .map(|j| FEATURE_SIGNS[j] * weights[j] * phi[j])
        .sum()
}

/// The sparse episodic meta-objective of AR-PPO (seed Table 1: crash −100, success +50; its
/// minimum-altitude term is not published, so it is stated here):
/// `R_meta = −100·1[crash or stall] + 50·1[success] + κ·clip((h_min − h_floor)/h_scale, −1, 1)`
/// with `h_min` the episode's minimum height. Paid once, at the episode's last step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MetaObjective {
    /// On a crash or stall (seed: −100).
    pub crash: f64,
    /// On success (seed: +50).
    pub success: f64,
    /// κ, the weight of the minimum-height term.
    pub altitude_weight: f64,
    /// h_floor, m: the minimum height worth 0.
    pub altitude_floor_m: f64,
    /// h_scale, m.
    pub altitude_scale_m: f64,
    /// The minimum-height term on the height lost since the warning,
    /// `κ·clip((h_min − (h_warning − h_floor_loss))/h_scale, −1, 1)` with `altitude_floor_m` read
    /// as the loss worth 0 (so the term does not punish a low encounter for being low).
    #[serde(default)]
    pub relative: bool,
}

impl Default for MetaObjective {
    fn default() -> Self {
        Self {
            crash: -100.0,
            success: 50.0,
            altitude_weight: 50.0,
            altitude_floor_m: 300.0,
            altitude_scale_m: 200.0,
            relative: false,
        }
    }
}

impl MetaObjective {
    /// The operational objective: the paper's crash/success payments and the minimum-height term
    /// on the height lost since the warning (a 50 m loss worth 0, scale 50 m).
    pub fn operational() -> Self {
        Self {
            altitude_floor_m: 50.0,
            altitude_scale_m: 50.0,
            relative: true,
            ..Self::default()
        }
    }

    /// The objective of one finished episode whose warning came at `warning_height_m`.
    pub fn value_at(
        &self,
        failed: bool,
        success: bool,
        min_height_m: f64,
        warning_height_m: f64,
    ) -> f64 {
        let floor = if self.relative {
            warning_height_m - self.altitude_floor_m
        } else {
            self.altitude_floor_m
        };
        self.value_above(failed, success, min_height_m, floor)
    }

    /// The objective of one finished episode.
    pub fn value(&self, failed: bool, success: bool, min_height_m: f64) -> f64 {
        self.value_above(failed, success, min_height_m, self.altitude_floor_m)
    }

    /// The payments and the minimum-height term with the height worth 0 at `floor_m`.
    fn value_above(&self, failed: bool, success: bool, min_height_m: f64, floor_m: f64) -> f64 {
        let mut r = 0.0;
        if failed {
            r += self.crash;
        }
        if success {
            r += self.success;
        }
        r + self.altitude_weight
            * ((min_height_m - floor_m) / self.altitude_scale_m).clamp(-1.0, 1.0)
    }
}

/// Environment settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EnvConfig {
    /// What the policy sees.
    pub layout: ObsLayout,
    /// The observation history the policy sees stacked (`None`, the default: the latest
    /// observation only), [`shearguard_guidance::format::history`].
    #[serde(default)]
    pub history: Option<ObsHistory>,
    /// The manual reward's error terms.
    pub errors: ErrorForms,
    /// The meta-objective (reported by every episode; used by AR-PPO).
    pub meta: MetaObjective,
    /// The agent takes over at the scenario's warning time plus U(0, this) s drawn from the
    /// episode seed (rounded to the control period): a reactive detector fires later than the
    /// seed's fixed 10 s. 0 (the default): always at the warning time.
    #[serde(default)]
    pub warning_jitter_s: f64,
    /// The agent takes over when the scenario's detector fires on the policy's own
    /// observation (the sensor model's, if any), as the daemon does; if it has not fired
    /// `detector_fallback_s` after the fixed warning time, then (so that every episode trains
    /// the escape). `false` (default): the fixed time (plus the jitter).
    #[serde(default)]
    pub detector_warning: bool,
    /// See `detector_warning`, s.
    #[serde(default = "default_detector_fallback_s")]
    pub detector_fallback_s: f64,
    /// The thrust rule applied to the agent's actions (the run-time assurance the
    /// policy will fly under): no throttle below maximum while the warning is active below
    /// 1,000 ft above the runway (on the observed height). `false` (default): the raw action.
    #[serde(default)]
    pub thrust_rule: bool,
    /// The thrust rule at every height while the warning is active (the recovery procedure's
    /// "maximum thrust" for the whole escape), not only below 1,000 ft. The operational default
    /// since the first operational runs flew 40-60 % throttle above 1,000 ft and lost height to
    /// the procedure there.
    #[serde(default)]
    pub thrust_rule_all_heights: bool,
    /// Train under the monitor the policy will fly under — the run-time
    /// assurance monitor ([`shearguard_guidance::control::rta::Rta`]: its α limiter and its thrust rule; no
    /// envelope, which a run in training defines) between the agent's actions and the aircraft,
    /// fed the same sensed observations as in service. `false` (default): the raw action (and
    /// the thrust rule above, if set).
    #[serde(default)]
    pub rta_in_loop: bool,
    /// What the agent's four outputs command: the surfaces (the default) or references for the
    /// guidance laws' loops ([`ActionSpace::Guidance`]: TOGA, a pitch reference, a rudder over
    /// the yaw damper, a bank reference), flown by [`GuidanceLoops`] as the exported file's
    /// controller flies them.
    #[serde(default)]
    pub action_space: ActionSpace,
}

fn default_detector_fallback_s() -> f64 {
    6.0
}

impl Default for EnvConfig {
    fn default() -> Self {
        Self {
            layout: ObsLayout::Instruments,
            history: None,
            errors: ErrorForms::default(),
            meta: MetaObjective::default(),
            warning_jitter_s: 0.0,
            detector_warning: false,
            detector_fallback_s: default_detector_fallback_s(),
            thrust_rule: false,
            thrust_rule_all_heights: false,
            rta_in_loop: false,
            action_space: ActionSpace::Surfaces,
        }
    }
}

impl EnvConfig {
    /// The policy's input width: the layout's fields times the history's frames.
    pub fn obs_len(&self) -> usize {
        shearguard_guidance::format::history::input_len(self.layout, self.history.as_ref())
    }

    /// Set the thrust rule by its name on the command line (`train --thrust-rule`) and in the
    /// Python environments (`thrust_rule`): `on` (every height while the warning is active),
    /// `low` (below 1,000 ft above the runway only), `off`.
    ///
    /// # Errors
    /// [`SettingsError::ThrustRule`] naming the value; the settings are then unchanged.
    pub fn set_thrust_rule(&mut self, name: &str) -> Result<(), SettingsError> {
        let (on, all) = match name {
            "on" => (true, true),
            "low" => (true, false),
            "off" => (false, false),
            other => return Err(SettingsError::ThrustRule(other.to_string())),
        };
        self.thrust_rule = on;
        self.thrust_rule_all_heights = all;
        Ok(())
    }

    /// What the action space needs of the other settings: a guidance space commands TOGA itself
    /// (its throttle range is the maximum alone), so the thrust rule must be off.
    ///
    /// # Errors
    /// [`SettingsError::GuidanceWithThrustRule`].
    pub fn check_action_space(&self) -> Result<(), SettingsError> {
        match self.action_space {
            ActionSpace::Guidance { .. } if self.thrust_rule => {
                Err(SettingsError::GuidanceWithThrustRule {
                    action_space: self.action_space.name(),
                })
            }
            _ => Ok(()),
        }
    }

    /// The operational environment: `layout`, relative errors, the α margin term,
    /// the relative meta-objective, the detector's take-over and the thrust rule.
    pub fn operational(layout: ObsLayout) -> Self {
        Self {
            layout,
            history: None,
            errors: ErrorForms::operational(),
            meta: MetaObjective::operational(),
            warning_jitter_s: 0.0,
            detector_warning: true,
            detector_fallback_s: default_detector_fallback_s(),
            thrust_rule: true,
            thrust_rule_all_heights: true,
            rta_in_loop: false,
            action_space: ActionSpace::Surfaces,
        }
    }
}

/// What one step returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepResult {
    /// Reward features of the step.
    pub features: Features,
    /// Crash, stall or divergence: the episode ended with no future.
    pub terminated: bool,
    /// Time limit reached (the state has a future: bootstrap).
    pub truncated: bool,
    /// The meta-objective, on the last step of an episode.
    pub meta: Option<f64>,
    /// Outcome after the step.
    pub outcome: Outcome,
}

/// Summary of a finished episode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpisodeSummary {
    /// The seed it was drawn with.
    pub seed: u64,
    /// Outcome (running = survived to the time limit).
    pub outcome: Outcome,
    /// Minimum height, m.
    pub min_height_m: f64,
    /// Minimum airspeed, m/s.
    pub min_airspeed_mps: f64,
    /// Steps the agent flew.
    pub steps: usize,
    /// The meta-objective.
    pub meta: f64,
    /// The drawn maximum downdraft, m/s (if the scenario has a ring).
    pub max_downdraft_mps: Option<f64>,
}

impl EpisodeSummary {
    /// Survived to the time limit, or landed.
    pub fn success(&self) -> bool {
        self.outcome.is_survival()
    }
}

/// One environment: a scenario family, the current encounter and the simulator.
#[derive(Debug)]
pub struct Env {
    mixture: TrainingMixture,
    cfg: EnvConfig,
    /// Height when the agent took over, m (the relative forms' reference).
    takeover_height_m: f64,
    /// The relative airspeed error's floor for this episode, m/s.
    v_floor_mps: f64,
    scenario: Scenario,
    sim: Simulator,
    wind: WindSum,
    f_mean: TrailingMeanF,
    ctx: EpisodeContext,
    low: [f32; 4],
    high: [f32; 4],
    control_every: usize,
    n_steps_total: usize,
    step_index: usize,
    agent_steps: usize,
    seed: u64,
    last_obs: Observation,
    done: bool,
    /// The sensor model (`[sensors] model = "mavlink"`); the policy sees its
    /// observation, the reward and the termination rules the true state.
    sensor: Option<shearguard_guidance::sensor::SensorModel>,
    sensed_obs: Option<Observation>,
    sampled_step: Option<usize>,
    /// The true state at the last observation (the privileged critic's input).
    last_snap: shearguard_core::sim::Snapshot,
    /// Simulation time when the agent took over, s.
    takeover_t_s: f64,
    /// The monitor in the loop (`rta_in_loop`) and the slot its wrapped controller reads the
    /// agent's controls from.
    rta: Option<(shearguard_guidance::control::rta::Rta, GivenControls)>,
    /// The policy observation's time at the take-over, s (the monitor's warning time).
    takeover_obs_t_s: f64,
    /// The policy's observations since the take-over, stacked as its history says.
    stack: ObsStack,
    /// The loops under a guidance-space agent.
    loops: GuidanceLoops,
}

/// The slot the monitor in the loop reads the agent's controls from.
type GivenControls = std::sync::Arc<std::sync::Mutex<Controls>>;

/// The "controller" inside the monitor in the loop: it returns the agent's controls.
struct Given(GivenControls);

impl shearguard_core::contract::Controller for Given {
    fn name(&self) -> String {
        "agent".into()
    }
    fn reset(&mut self, _ctx: &EpisodeContext) {}
    fn command(&mut self, _i: &shearguard_core::contract::ControlInput) -> Controls {
        *self.0.lock().expect("one thread per environment")
    }
}

fn approach_of(
    scenario: &Scenario,
    warning_s: f64,
    seed: u64,
) -> shearguard_guidance::episode::approach::Handover {
    shearguard_guidance::episode::approach::Handover::new(
        scenario,
        shearguard_core::contract::detector::Warning::Fixed { t_s: warning_s },
        seed,
    )
}

impl Env {
    /// An environment over `base` (its `[randomize]` ranges define the encounters); reset with
    /// seed 0.
    ///
    /// # Errors
    /// [`EnvError`] if the scenario cannot be drawn or its warning lies outside the episode.
    pub fn new(base: &Scenario, cfg: EnvConfig) -> Result<Self, EnvError> {
        Self::with_mixture(&TrainingMixture::single(base), cfg)
    }

    /// An environment over a training mixture (a suite's parts, picked by weight from the
    /// episode seed, each drawn from its own ranges); reset with seed 0.
    ///
    /// # Errors
    /// As [`Env::new`], for any part.
    pub fn with_mixture(mixture: &TrainingMixture, cfg: EnvConfig) -> Result<Self, EnvError> {
        for (_, sc, _) in &mixture.parts {
            let w = sc.encounter.warning_time_s;
            if !(0.0..sc.duration_s).contains(&w) {
                return Err(EnvError::Warning {
                    scenario: sc.name.clone(),
                    warning_s: w,
                    duration_s: sc.duration_s,
                });
            }
        }
        let base = mixture.first();
        let scenario = base.clone();
        let wind = scenario.wind_field(None);
        let sim = scenario.simulator(&wind);
        let (low, high) = cfg.action_space.bounds(&scenario.aircraft.profile);
        let snap = sim.snapshot(&wind);
        let mut env = Self {
            mixture: mixture.clone(),
            cfg,
            takeover_height_m: 0.0,
            v_floor_mps: 0.0,
            ctx: shearguard_guidance::episode::context(&scenario, 0),
            scenario,
            sim,
            wind,
            f_mean: TrailingMeanF::new(1000.0),
            low,
            high,
            control_every: 1,
            n_steps_total: 0,
            step_index: 0,
            agent_steps: 0,
            seed: 0,
            last_obs: Observation::from_snapshot(&snap),
            done: false,
            sensor: None,
            sensed_obs: None,
            sampled_step: None,
            last_snap: snap,
            takeover_t_s: 0.0,
            rta: None,
            takeover_obs_t_s: 0.0,
            stack: ObsStack::new(cfg.layout, None, 1.0).expect("no history"),
            loops: GuidanceLoops::for_space(cfg.action_space),
        };
        env.reset(0)?;
        Ok(env)
    }

    /// The settings.
    pub fn config(&self) -> &EnvConfig {
        &self.cfg
    }

    /// Observation dimension.
    pub fn obs_len(&self) -> usize {
        self.cfg.obs_len()
    }

    /// The encounter being flown.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The simulator (state, metrics).
    pub fn simulator(&self) -> &Simulator {
        &self.sim
    }

    /// The last observation (instruments, SI).
    pub fn observation(&self) -> &Observation {
        &self.last_obs
    }

    /// What a controller flying this episode is told (the episode's context; `detector_warning`
    /// as the scenario resolves it — set it from the configuration to plan with the detector).
    pub fn context(&self) -> &shearguard_core::contract::EpisodeContext {
        &self.ctx
    }

    /// The axis downdraft of the first vortex ring of the draw `seed` would fly (`None`: no
    /// ring, or a draw that does not resolve — `reset` reports that one).
    pub fn draw_max_downdraft_mps(&self, seed: u64) -> Option<f64> {
        self.mixture
            .sample(seed)
            .ok()
            .and_then(|s| max_downdraft_mps(&s))
    }

    /// The true height at the take-over, m.
    pub fn takeover_height_m(&self) -> f64 {
        self.takeover_height_m
    }

    /// Physical action bounds (low, high).
    pub fn action_bounds(&self) -> ([f32; 4], [f32; 4]) {
        (self.low, self.high)
    }

    /// Draw a new encounter with `seed`, fly the approach to the warning on the trim commands,
    /// and return the first observation.
    ///
    /// # Errors
    /// [`EnvError::Draw`].
    pub fn reset(&mut self, seed: u64) -> Result<Vec<f32>, EnvError> {
        self.scenario = self.mixture.sample(seed).map_err(|e| EnvError::Draw {
            scenario: self.mixture.name.clone(),
            seed,
            cause: Box::new(e),
        })?;
        self.v_floor_mps = self
            .cfg
            .errors
            .speed_floor_over_vsr
            .unwrap_or(SHAKER_SPEED_OVER_VSR)
            * self.scenario.approach.speeds.v_sr_mps;
        self.seed = seed;
        self.stack = ObsStack::new(
            self.cfg.layout,
            self.cfg.history,
            self.scenario.control_period_s,
        )
        .map_err(|e| EnvError::History {
            scenario: self.scenario.name.clone(),
            cause: Box::new(e),
        })?;
        self.wind = self.scenario.wind_field(None);
        self.sim = self.scenario.simulator(&self.wind);
        self.ctx = shearguard_guidance::episode::context(&self.scenario, seed);
        self.f_mean = TrailingMeanF::new(1000.0);
        let dt = self.sim.config.dt_s;
        self.control_every = ((self.scenario.control_period_s / dt).round() as usize).max(1);
        self.n_steps_total = (self.scenario.duration_s / dt).round() as usize;
        let mut warn_s = self.scenario.encounter.warning_time_s;
        if self.cfg.warning_jitter_s > 0.0 {
            use rand::{Rng, SeedableRng};
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(shearguard_core::wind::mix_seed(
                seed ^ 0x5741_524E,
            ));
            let extra = rng.random_range(0.0..self.cfg.warning_jitter_s);
            let period = self.scenario.control_period_s;
            warn_s =
                (warn_s + (extra / period).round() * period).min(self.scenario.duration_s - period);
        }
        // With the detector, the fixed time plus the fallback is the latest take-over.
        let latest_s = if self.cfg.detector_warning {
            let period = self.scenario.control_period_s;
            (warn_s + self.cfg.detector_fallback_s).min(self.scenario.duration_s - period)
        } else {
            warn_s
        };
        let warn_steps = (latest_s / dt).round() as usize;
        self.step_index = 0;
        self.agent_steps = 0;
        self.done = false;
        // The approach mode until the warning (the same switch point as every other controller;
        // `trim-held`: the trim commands).
        let mut approach = approach_of(&self.scenario, warn_s, seed);
        let mut detector = self.cfg.detector_warning.then(|| {
            shearguard_core::contract::detector::WarningState::new(
                shearguard_core::contract::detector::Warning::Detector(self.scenario.detector),
            )
        });
        let mut commands = self.ctx.trim;
        self.sensor = shearguard_guidance::episode::sensor_model(
            &self.scenario,
            &self.sim.snapshot(&self.wind),
            Some(seed),
        );
        self.sensed_obs = None;
        self.sampled_step = None;
        self.rta = self.cfg.rta_in_loop.then(|| {
            let given: GivenControls = std::sync::Arc::new(std::sync::Mutex::new(self.ctx.trim));
            let height_m = if self.cfg.thrust_rule_all_heights {
                f64::INFINITY
            } else {
                shearguard_core::contract::THRUST_RULE_HEIGHT_M
            };
            let mut r = shearguard_guidance::control::rta::Rta::new(
                Box::new(Given(given.clone())),
                shearguard_guidance::control::rta::RtaMode::On,
            )
            .with_thrust_rule_height(height_m);
            shearguard_core::contract::Controller::reset(&mut r, &self.ctx);
            (r, given)
        });
        while self.step_index < warn_steps {
            self.sense_sample();
            if self.step_index.is_multiple_of(self.control_every) {
                let snap = self.observe();
                if let Some(d) = detector.as_mut()
                    && d.update(&self.policy_observation().clone()).is_some()
                {
                    break;
                }
                if self.rta.is_some() {
                    // The monitor sees the approach as it does in service (its pre-warning
                    // state is the α-hold loop's feed-forward); its output is not flown.
                    let input = shearguard_core::contract::ControlInput {
                        obs: *self.policy_observation(),
                        warning_since_s: None,
                    };
                    if let Some((r, _)) = self.rta.as_mut() {
                        shearguard_core::contract::Controller::command(r, &input);
                    }
                }
                if let Some(c) = approach.approach_command(&snap) {
                    commands = c;
                }
                if let Some(sm) = self.sensor.as_mut() {
                    sm.commanded(&commands);
                }
            }
            self.step_index += 1;
            if self.sim.step(&commands, &mut self.wind).is_terminal() {
                // An encounter that ends before the warning leaves the agent nothing to do;
                // it is reported as terminated at the first step.
                self.done = true;
                break;
            }
        }
        // From the takeover the agent flies the escape: a touch-down is a crash from here on
        // (the landing rule judges only the approach mode's landings).
        self.sim.config.rules.landing = None;
        self.observe();
        self.takeover_height_m = self.last_obs.height_m;
        self.takeover_t_s = self.last_snap.t_s;
        self.takeover_obs_t_s = self.policy_observation().t_s;
        self.loops.reset();
        // The escape's first decision: the stack starts here (as the controllers' does).
        self.push_frame();
        Ok(self.obs_vector())
    }

    fn observe(&mut self) -> shearguard_core::sim::Snapshot {
        self.sense_sample();
        let mut snap = self.sim.snapshot(&self.wind);
        snap.f_factor_1km = self.f_mean.push(snap.position_ned_m, snap.f_factor);
        self.last_obs = Observation::from_snapshot(&snap);
        self.last_snap = snap;
        if let Some(sm) = self.sensor.as_mut() {
            self.sensed_obs = Some(sm.observe(snap.t_s, &snap));
        }
        snap
    }

    /// Record the state for the sensor model if this physics step is one of its sampling
    /// instants (once per step).
    fn sense_sample(&mut self) {
        let k = self.step_index;
        if let Some(sm) = self.sensor.as_mut()
            && self.sampled_step != Some(k)
            && sm.samples_at(k)
        {
            self.sampled_step = Some(k);
            sm.sample(&self.sim.snapshot(&self.wind));
        }
    }

    /// What the policy sees: the sensor model's observation, or the true state.
    pub fn policy_observation(&self) -> &Observation {
        self.sensed_obs.as_ref().unwrap_or(&self.last_obs)
    }

    /// The current observation vector in the configured layout.
    pub fn obs_vector(&self) -> Vec<f32> {
        let mut v = vec![0.0; self.obs_len()];
        self.write_obs(&mut v);
        v
    }

    /// Write the current observation vector into `out` ([`Env::obs_len`] long: the
    /// layout's vector of the latest observation, or with a history the stack of the escape's
    /// decisions, newest first).
    pub fn write_obs(&self, out: &mut [f32]) {
        self.stack.write(out);
    }

    /// Add the latest policy observation to the stack (once per decision).
    fn push_frame(&mut self) {
        let o = *self.policy_observation();
        self.stack.push(&o, self.ctx.initial_heading_rad);
    }

    /// Write the true state the policy does not see (the privileged critic's input,
    /// [`PRIVILEGED_FIELDS`]) into `out` (`PRIVILEGED_LEN` values): the simulator's state at the
    /// last observation, never the sensor model's.
    pub fn write_privileged(&self, out: &mut [f32]) {
        let s = &self.last_snap;
        let v = [
            s.wind_ned_mps.x,
            s.wind_ned_mps.y,
            s.wind_ned_mps.z,
            s.wind_rate_ned_mps2.x,
            s.wind_rate_ned_mps2.y,
            s.wind_rate_ned_mps2.z,
            s.height_m,
            s.airspeed_mps,
            s.alpha_rad,
            s.flight_path_angle_rad,
            s.f_factor,
            s.f_factor_1km,
            s.t_s - self.takeover_t_s,
        ];
        for (o, x) in out[..PRIVILEGED_LEN].iter_mut().zip(v) {
            *o = x as f32;
        }
    }

    /// The wind field being flown (its stochastic state included).
    pub fn wind(&self) -> &WindSum {
        &self.wind
    }

    /// Features of the current state (after a step that ended with `outcome`).
    fn features(&self, outcome: Outcome) -> Features {
        let e = &self.cfg.errors;
        let o = &self.last_obs;
        // A landing (the scenario's landing rule) ends the episode intact: not a violation.
        let violation = matches!(outcome, Outcome::Crashed | Outcome::Stalled)
            || o.alpha_rad >= e.violation_alpha_rad
            || (o.height_m <= self.sim.config.rules.crash_height_m && outcome != Outcome::Landed);
        let flying = !outcome.is_terminal() && !violation;
        let (v_floor, h_safe) = if e.relative {
            (self.v_floor_mps, self.takeover_height_m)
        } else {
            (e.v_ref_mps, e.h_safe_m)
        };
        let e_theta = match e.alpha_margin_rad {
            Some(m) => (o.alpha_rad - (self.ctx.stick_shaker_alpha_rad - m))
                .max(0.0)
                .to_degrees(),
            None => (o.pitch_rad - e.pitch_target_rad).abs().to_degrees(),
        };
        [
            if flying { 1.0 } else { 0.0 },
            huber((v_floor - o.airspeed_mps).max(0.0) / e.v_scale_mps),
            huber((h_safe - o.height_m).max(0.0) / e.h_scale_m),
            e_theta,
            o.roll_rad.abs().to_degrees(),
            shearguard_core::frames::wrap_pi(o.yaw_rad - self.ctx.initial_heading_rad)
                .abs()
                .to_degrees(),
            if violation || outcome == Outcome::Diverged {
                1.0
            } else {
                0.0
            },
        ]
    }

    /// Apply a canonical action (each channel in [−1, 1], clipped) for one control period.
    pub fn step(&mut self, canonical: &[f32; 4]) -> StepResult {
        let phys = to_physical(canonical, &self.low, &self.high);
        self.step_physical(&phys)
    }

    /// Apply a physical action of the agent's action space for one control period: the
    /// surfaces, or a guidance agent's references through its loops (fed the policy's
    /// observation, as the file's controller is in service).
    pub fn step_physical(&mut self, phys: &[f32; 4]) -> StepResult {
        let c = match self.cfg.action_space {
            ActionSpace::Surfaces => obs::controls_of(phys),
            ActionSpace::Guidance { .. } => {
                let o = *self.policy_observation();
                self.loops
                    .controls(&o, phys, &self.ctx, self.takeover_obs_t_s)
            }
        };
        self.step_controls(&c)
    }

    /// Apply physical controls for one control period.
    pub fn step_controls(&mut self, c: &Controls) -> StepResult {
        let mut c = *c;
        if self.cfg.thrust_rule
            && (self.cfg.thrust_rule_all_heights
                || self.policy_observation().height_m
                    < shearguard_core::contract::THRUST_RULE_HEIGHT_M)
        {
            c.throttle = c.throttle.max(self.ctx.profile.throttle_max);
        }
        if let Some((r, given)) = self.rta.as_mut() {
            *given.lock().expect("one thread per environment") = c;
            let input = shearguard_core::contract::ControlInput {
                obs: *self.sensed_obs.as_ref().unwrap_or(&self.last_obs),
                warning_since_s: Some(self.takeover_obs_t_s),
            };
            c = shearguard_core::contract::Controller::command(r, &input);
        }
        let c = &c;
        let mut outcome = self.sim.outcome;
        if !self.done {
            if let Some(sm) = self.sensor.as_mut() {
                sm.commanded(c);
            }
            for _ in 0..self.control_every {
                if self.step_index >= self.n_steps_total {
                    break;
                }
                self.sense_sample();
                self.step_index += 1;
                outcome = self.sim.step(c, &mut self.wind);
                if outcome.is_terminal() {
                    break;
                }
            }
            self.observe();
            self.push_frame();
            self.agent_steps += 1;
        }
        let features = self.features(outcome);
        let terminated = outcome.is_terminal() || features[6] > 0.0;
        let truncated = !terminated && self.step_index >= self.n_steps_total;
        self.done = terminated || truncated;
        let meta = self.done.then(|| {
            let m = &self.sim.metrics;
            self.cfg.meta.value_at(
                terminated,
                truncated,
                m.min_height_m,
                self.takeover_height_m,
            )
        });
        StepResult {
            features,
            terminated,
            truncated,
            meta,
            outcome,
        }
    }

    /// Whether the episode is over.
    pub fn done(&self) -> bool {
        self.done
    }

    /// Summary of the current (usually finished) episode.
    pub fn summary(&self) -> EpisodeSummary {
        let m = &self.sim.metrics;
        let failed = (self.sim.outcome.is_terminal() && !self.sim.outcome.is_survival())
            || self.last_obs.alpha_rad >= self.cfg.errors.violation_alpha_rad;
        let outcome = if self.sim.outcome.is_terminal() {
            self.sim.outcome
        } else if failed {
            Outcome::Stalled
        } else {
            Outcome::Running
        };
        let success = self.done && !failed;
        EpisodeSummary {
            seed: self.seed,
            outcome,
            min_height_m: m.min_height_m,
            min_airspeed_mps: m.min_airspeed_mps,
            steps: self.agent_steps,
            meta: self
                .cfg
                .meta
                .value_at(failed, success, m.min_height_m, self.takeover_height_m),
            max_downdraft_mps: max_downdraft_mps(&self.scenario),
        }
    }
}

/// The maximum (axis) downdraft of the scenario's first vortex ring, m/s.
pub fn max_downdraft_mps(s: &Scenario) -> Option<f64> {
    s.wind.iter().find_map(|w| match w {
        shearguard_core::scenario::ResolvedWind::VortexRing {
            max_axis_downdraft_mps,
            ..
        } => Some(*max_axis_downdraft_mps),
        _ => None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn nominal() -> Scenario {
        shearguard_core::scenario::load("paper-nominal").unwrap()
    }

    #[test]
    fn manual_reward_is_the_seed_table() {
        let phi = [1.0, 2.0, 3.0, 0.1, 0.2, 0.3, 0.0];
        let r = reward(&MANUAL_WEIGHTS, &phi);
        let expect = 1.0 - 0.5 * 2.0 - 0.3 * 3.0 - 0.1 * 0.1 - 0.1 * 0.2 - 0.1 * 0.3;
        assert!((r - expect).abs() < 1e-12);
        assert_eq!(
            reward(&MANUAL_WEIGHTS, &[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]),
            -1000.0
        );
        assert_eq!(huber(0.5), 0.125);
        assert_eq!(huber(-3.0), 2.5);
    }

    #[test]
    fn meta_objective_terms() {
        let m = MetaObjective::default();
        assert_eq!(m.value(true, false, 0.0), -150.0);
        assert_eq!(m.value(false, true, 500.0), 100.0);
        assert_eq!(m.value(false, true, 400.0), 75.0);
    }

    #[test]
    fn privileged_vector_is_the_true_state_not_the_sensed_one() {
        use shearguard_core::wind::WindField;
        // An operational encounter observed through the MAVLink sensor model (100 ms latency).
        let sc = shearguard_core::scenario::load(&format!(
            "{}/scenarios/ops/approach-ring.toml",
            shearguard_core::host::SOURCE_ROOT
        ))
        .unwrap();
        let mut env = Env::new(&sc, EnvConfig::default()).unwrap();
        env.reset(7).unwrap();
        // An independent evaluation of the same (steady, deterministic) wind field.
        let wind = env.scenario().wind_field(None);
        let trim = shearguard_guidance::episode::context(env.scenario(), 7).trim;
        let mut p = [0.0f32; PRIVILEGED_LEN];
        let mut sensed_differs = false;
        let mut max_wind_mps = 0.0f64;
        for k in 0..60 {
            env.write_privileged(&mut p);
            let sim = env.simulator();
            let pos = shearguard_core::sim::eom::position(&sim.x);
            let w = wind.wind_ned_mps(&pos, sim.t_s);
            for i in 0..3 {
                assert!(
                    (f64::from(p[i]) - w[i]).abs() < 1e-4 * (1.0 + w[i].abs()),
                    "step {k} axis {i}: {} vs {}",
                    p[i],
                    w[i]
                );
            }
            max_wind_mps = max_wind_mps.max(w.norm());
            assert!((f64::from(p[6]) - sim.height_m()).abs() < 1e-3);
            assert!((f64::from(p[12]) - 0.1 * k as f64).abs() < 1e-4);
            if (f64::from(p[6]) - env.policy_observation().height_m).abs() > 1e-2 {
                sensed_differs = true;
            }
            if env.step_controls(&trim).truncated || env.done() {
                break;
            }
        }
        assert!(
            max_wind_mps > 1.0,
            "the encounter has wind ({max_wind_mps} m/s)"
        );
        assert!(sensed_differs, "the sensed height lags the true one");
    }

    #[test]
    fn episode_starts_at_the_warning_and_runs_300_steps() {
        let calm = shearguard_core::scenario::load("calm").unwrap();
        let mut env = Env::new(&calm, EnvConfig::default()).unwrap();
        let o = env.reset(3).unwrap();
        assert_eq!(o.len(), 16);
        assert!((env.observation().t_s - 10.0).abs() < 1e-9);
        // Hold the trim commands in calm air: flies to the time limit.
        let trim = shearguard_guidance::episode::context(env.scenario(), 0).trim;
        let mut n = 0;
        loop {
            let r = env.step_controls(&trim);
            n += 1;
            if r.terminated || r.truncated {
                assert!(r.meta.is_some());
                break;
            }
            assert!(r.meta.is_none());
        }
        assert_eq!(n, 300);
        assert!((env.observation().t_s - 40.0).abs() < 1e-6);
    }

    #[test]
    fn same_seed_same_episode() {
        let mut a = Env::new(&nominal(), EnvConfig::default()).unwrap();
        let mut b = Env::new(&nominal(), EnvConfig::default()).unwrap();
        let oa = a.reset(11).unwrap();
        let ob = b.reset(11).unwrap();
        assert_eq!(oa, ob);
        let oc = b.reset(12).unwrap();
        assert_ne!(oa, oc, "different seeds draw different encounters");
        b.reset(11).unwrap();
        for k in 0..50 {
            let act = [1.0, -0.2 + 0.01 * k as f32, 0.0, 0.05];
            let ra = a.step(&act);
            let rb = b.step(&act);
            assert_eq!(ra, rb);
        }
        assert_eq!(a.obs_vector(), b.obs_vector());
    }

    #[test]
    fn a_guidance_agent_at_the_centre_flies_toga_and_ramps_to_the_centre_pitch() {
        // The guidance action space: canonical 0 is TOGA, the centre pitch (8° here) reached at
        // the rotation rate from the attitude at the take-over, wings level; a full-down
        // output is the range's bottom (−2°).
        let cfg = EnvConfig {
            action_space: ActionSpace::parse("guidance:8").unwrap(),
            ..EnvConfig::default()
        };
        let mut env = Env::new(&nominal(), cfg).unwrap();
        env.reset(3).unwrap();
        let theta0 = env.policy_observation().pitch_rad;
        env.step(&[-1.0, 0.0, 0.0, 0.0]);
        assert_eq!(
            env.loops.pitch_reference_rad(),
            Some(theta0),
            "the ramp starts at θ0"
        );
        env.step(&[-1.0, 0.0, 0.0, 0.0]);
        let r = env.loops.pitch_reference_rad().unwrap();
        let rate = 2.5f64.to_radians() * 0.1;
        assert!((r - theta0 - rate * (8f64.to_radians() - theta0).signum()).abs() < 1e-9);
        for _ in 0..98 {
            env.step(&[-1.0, 0.0, 0.0, 0.0]);
        }
        let o = env.observation();
        assert_eq!(env.simulator().snapshot(env.wind()).commands.throttle, 1.0);
        assert!(
            (o.pitch_rad.to_degrees() - 8.0).abs() < 1.0,
            "{}",
            o.pitch_rad.to_degrees()
        );
        assert!(o.roll_rad.to_degrees().abs() < 1.0);
        let mut down = Env::new(&nominal(), cfg).unwrap();
        down.reset(3).unwrap();
        for _ in 0..100 {
            down.step(&[0.3, -1.0, 0.0, 0.0]);
        }
        let r = down.loops.pitch_reference_rad().unwrap().to_degrees();
        assert!((r + 2.0).abs() < 1e-5, "{r}");
        assert!(down.observation().pitch_rad < 0.0);
    }

    /// The shaker cap (`guidance:DEG:shaker`): the procedure's initial 15° held through the
    /// paper-severe burst stalls the uncapped loops, while the capped ones lower the nose when
    /// α nears the stick shaker — as the recovery procedure does with the same indicator — and
    /// the aircraft survives; the cap survives the loops' reset at a new episode. (It is an
    /// indicator, not a protection: held at 25°, the airspeed bleeds until the cap comes too
    /// late for the pitch loop, capped or not.)
    #[test]
    fn the_shaker_cap_keeps_full_nose_up_at_the_shaker() {
        let severe = shearguard_core::scenario::load("paper-severe").unwrap();
        let fly = |spec: &str| {
            let cfg = EnvConfig {
                action_space: ActionSpace::parse(spec).unwrap(),
                ..EnvConfig::default()
            };
            let mut env = Env::new(&severe, cfg).unwrap();
            env.reset(1).unwrap();
            env.reset(2).unwrap();
            let shaker = env.context().stick_shaker_alpha_rad;
            let mut max_alpha = f64::MIN;
            while !env.done() {
                env.step(&[0.0, 0.0, 0.0, 0.0]);
                max_alpha = max_alpha.max(env.observation().alpha_rad);
            }
            (env.summary(), (max_alpha - shaker).to_degrees())
        };
        let (free, free_over) = fly("guidance:15");
        let (capped, capped_over) = fly("guidance:15:shaker");
        assert!(
            !free.success() && free_over > 2.0,
            "uncapped: {free_over:.2}° over the shaker"
        );
        assert!(capped.success(), "{capped:?}");
        assert!(
            capped_over < 1.0,
            "capped: {capped_over:.2}° over the shaker"
        );
        // With a margin the same indicator aims lower, and the peak α comes down with it
        // (measured: 0.61° over the shaker at the shaker, 1.04° under it 3° below); the peak
        // is above the aim point by the pitch loop's lag behind a gust-driven α rise, which the
        // cap on the reference cannot remove. The aircraft still survives.
        let (margin, margin_over) = fly("guidance:15:shaker-3");
        assert!(margin.success(), "{margin:?}");
        assert!(
            margin_over < capped_over - 1.2 && margin_over > -3.0,
            "capped 3° below: {margin_over:.2}° over the shaker (at the shaker: {capped_over:.2}°)"
        );
        // The height schedule is wired to the radio height: faded in above the whole flight
        // (2,000–3,000 m) it is the cap at the shaker, full from 100 m it is the flat margin on
        // this encounter, which never comes below 100 m — the same flights to the bit.
        let (high, high_over) = fly("guidance:15:shaker-3@2000-3000");
        assert_eq!((high, high_over), (capped, capped_over));
        let (low, low_over) = fly("guidance:15:shaker-3@0-100");
        assert_eq!((low, low_over), (margin, margin_over));
    }

    #[test]
    fn thrust_rule_names_and_the_guidance_space_s_requirement() {
        let mut c = EnvConfig::operational(ObsLayout::Operational);
        assert!(c.thrust_rule && c.thrust_rule_all_heights);
        c.set_thrust_rule("low").unwrap();
        assert!(c.thrust_rule && !c.thrust_rule_all_heights);
        assert_eq!(
            c.set_thrust_rule("sometimes"),
            Err(SettingsError::ThrustRule("sometimes".into()))
        );
        assert!(c.thrust_rule && !c.thrust_rule_all_heights, "unchanged");
        assert_eq!(c.check_action_space(), Ok(()), "the surfaces take any rule");
        c.action_space = ActionSpace::parse("guidance:6").unwrap();
        let e = c.check_action_space().unwrap_err();
        assert!(
            e.to_string()
                .contains("`guidance` needs the thrust rule off"),
            "{e}"
        );
        c.set_thrust_rule("off").unwrap();
        assert!(!c.thrust_rule && !c.thrust_rule_all_heights);
        assert_eq!(c.check_action_space(), Ok(()));
    }

    #[test]
    fn full_nose_up_stalls_and_is_a_violation() {
        let mut env = Env::new(&nominal(), EnvConfig::default()).unwrap();
        env.reset(1).unwrap();
        let mut last = None;
        for _ in 0..300 {
            let r = env.step(&[1.0, -1.0, 0.0, 0.0]);
            if r.terminated {
                last = Some(r);
                break;
            }
        }
        let r = last.expect("a full pull stalls within the episode");
        assert_eq!(r.features[6], 1.0);
        assert_eq!(r.features[0], 0.0);
        assert!(r.meta.unwrap() < -50.0);
        assert!(!env.summary().success());
    }

    #[test]
    fn the_monitor_in_the_loop_holds_a_full_pull_below_the_stall_and_keeps_full_thrust() {
        // The same full nose-up, idle-thrust action that stalls above, flown under the monitor:
        // α stays within 0.3° of the shaker (the monitor's own bound, control::rta), the
        // episode is not a violation, and the throttle is at maximum from the take-over.
        let cfg = EnvConfig {
            rta_in_loop: true,
            thrust_rule_all_heights: true,
            ..EnvConfig::default()
        };
        // paper-nominal as written (not a draw of its training ranges), as the monitor's own
        // test flies it.
        let mut sc = nominal();
        sc.randomize = None;
        let mut env = Env::new(&sc, cfg).unwrap();
        env.reset(1).unwrap();
        let shaker = env.context().stick_shaker_alpha_rad;
        let mut max_alpha: f64 = 0.0;
        let mut last_throttle = env.last_obs.throttle;
        loop {
            let r = env.step(&[-1.0, -1.0, 0.0, 0.0]);
            max_alpha = max_alpha.max(env.simulator().snapshot(&env.wind).alpha_rad);
            assert_eq!(
                r.features[6],
                0.0,
                "no violation under the monitor: α {:.2}° h {:.0} m at {:.1} s",
                env.last_obs.alpha_rad.to_degrees(),
                env.last_obs.height_m,
                env.last_obs.t_s
            );
            // The lever only moves up (rate-limited towards the maximum).
            assert!(
                env.last_obs.throttle >= last_throttle - 1e-12,
                "thrust rule"
            );
            last_throttle = env.last_obs.throttle;
            if r.terminated || r.truncated {
                assert!(r.truncated, "flies to the time limit");
                break;
            }
        }
        assert!(
            max_alpha <= shaker + 0.3f64.to_radians(),
            "max α {:.2}° vs shaker {:.2}°",
            max_alpha.to_degrees(),
            shaker.to_degrees()
        );
        assert!(env.summary().success());
        assert!((last_throttle - env.context().profile.throttle_max).abs() < 1e-6);
    }

    #[test]
    fn warning_jitter_delays_the_start_by_a_seeded_multiple_of_the_control_period() {
        let cfg = EnvConfig {
            warning_jitter_s: 4.0,
            ..Default::default()
        };
        let mut env = Env::new(&nominal(), cfg).unwrap();
        let mut starts = Vec::new();
        for seed in 0..20 {
            env.reset(seed).unwrap();
            let t = env.observation().t_s;
            assert!((10.0..14.0 + 1e-9).contains(&t), "start {t}");
            assert!(
                ((t * 10.0).round() - t * 10.0).abs() < 1e-6,
                "on a control instant: {t}"
            );
            starts.push(t);
        }
        env.reset(3).unwrap();
        assert_eq!(env.observation().t_s, starts[3], "seeded");
        assert!(starts.iter().any(|&t| t > 12.0) && starts.iter().any(|&t| t < 12.0));
    }
}

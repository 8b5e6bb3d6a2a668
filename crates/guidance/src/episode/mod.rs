//! Flying one controller through one scenario: the warning state machine, the observation, the
//! seeded reset, and the episode record. The campaign, the CLI and the tests all go through
//! [`fly`], so a controller added later (ONNX policy, SOP follower) plugs in unchanged.

pub mod approach;
pub mod autopilot;
pub mod pilot_flown;

use crate::sensor::{SensorMode, SensorModel};
use approach::Handover;
use serde::{Deserialize, Serialize};
use shearguard_core::contract::detector::{Trigger, Warning};
use shearguard_core::contract::{Controller, EpisodeContext, Observation};
use shearguard_core::scenario::Scenario;
use shearguard_core::sim::Snapshot;
use shearguard_core::sim::run::{self, Episode, EpisodeConfig, Sampler};
use shearguard_core::wind::WindField;
use std::cell::RefCell;

/// How the windshear warning is raised.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum WarningMode {
    /// At the scenario's `warning_time_s` (the paper: 10 s).
    #[default]
    Fixed,
    /// The detector with the scenario's `[detector]` thresholds.
    Detector,
}

/// A flown episode with its warning.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Flight {
    /// The controller's name.
    pub controller: String,
    /// The episode.
    pub episode: Episode,
    /// When the warning started, s.
    pub warning_s: Option<f64>,
    /// What raised it.
    pub trigger: Option<Trigger>,
    /// When the escape ended (the detector's warning cleared) and the approach mode's
    /// go-around took over, s (`None`: latched to the end).
    pub escape_ended_s: Option<f64>,
    /// What the controller's run-time assurance monitor did (`None`: not monitored).
    pub assurance: Option<shearguard_core::contract::AssuranceCounts>,
}

/// The episode context a controller is reset with for `scenario` and `seed` (the turbulence
/// seed of [`fly`] is `Some(seed)` when given).
pub fn context(scenario: &Scenario, seed: u64) -> EpisodeContext {
    EpisodeContext {
        trim: scenario.initial.trim.controls,
        trim_pitch_rad: scenario.initial.trim.pitch_rad,
        initial_heading_rad: scenario.initial.heading_rad,
        profile: scenario.aircraft.profile.clone(),
        stick_shaker_alpha_rad: scenario.aircraft.stick_shaker_alpha_rad,
        stall_alpha_rad: scenario.sim.rules.stall_alpha_rad,
        control_period_s: scenario.control_period_s,
        seed,
        wind_seed: None,
        phase: scenario.approach.phase,
        detector_warning: false,
    }
}

/// The warning source of `mode` for `scenario`.
pub fn warning_source(scenario: &Scenario, mode: WarningMode) -> Warning {
    match mode {
        WarningMode::Fixed => Warning::Fixed {
            t_s: scenario.encounter.warning_time_s,
        },
        WarningMode::Detector => Warning::Detector(scenario.detector),
    }
}

/// The sensor model of an episode of `scenario` (`None` for true-state observations), at the
/// simulator's initial state `initial`; `seed` as in [`fly`].
pub fn sensor_model(
    scenario: &Scenario,
    initial: &Snapshot,
    seed: Option<u64>,
) -> Option<SensorModel> {
    let cfg = scenario.sensors();
    (cfg.model == SensorMode::Mavlink).then(|| {
        let dt = scenario.sim.dt_s;
        SensorModel::new(
            cfg,
            &scenario.aircraft.profile,
            scenario.initial.trim.controls.elevator_rad,
            scenario.sim.field_elevation_m,
            dt,
            ((scenario.control_period_s / dt).round() as usize).max(1),
            seed.unwrap_or(0),
            initial,
        )
    })
}

struct SensorSampler<'a>(&'a RefCell<SensorModel>);

impl Sampler for SensorSampler<'_> {
    fn wants(&self, k: usize) -> bool {
        self.0.borrow().samples_at(k)
    }
    fn sample(&mut self, s: &Snapshot) {
        self.0.borrow_mut().sample(s);
    }
}

/// Fly `controller` through `scenario`. `seed` seeds the turbulence (mixed per component) and
/// the controller; `None` keeps the scenario's own turbulence seeds and gives the controller 0.
pub fn fly(
    scenario: &Scenario,
    controller: &mut dyn Controller,
    warning: WarningMode,
    seed: Option<u64>,
) -> Flight {
    let mut wind = scenario.wind_field(seed);
    if let Some(s) = seed {
        wind.reset(s);
    }
    let mut sim = scenario.simulator(&wind);
    let mut ctx = context(scenario, seed.unwrap_or(0));
    ctx.wind_seed = seed;
    ctx.detector_warning = warning == WarningMode::Detector;
    controller.reset(&ctx);
    // The switch point: the scenario's approach mode until the warning, the controller from it.
    let mut handover = Handover::new(scenario, warning_source(scenario, warning), ctx.seed);
    let cfg = EpisodeConfig {
        duration_s: scenario.duration_s,
        control_period_s: scenario.control_period_s,
        record_period_s: scenario.control_period_s,
    };
    // With `[sensors] model = "mavlink"` the controller and the detector see the
    // sensor model's observation (what the daemon would see), else the true state.
    let sensor = sensor_model(scenario, &sim.snapshot(&wind), seed).map(RefCell::new);
    let mut seen_f: Vec<f64> = Vec::new();
    let mut sampler = sensor.as_ref().map(SensorSampler);
    let mut episode = run::run_episode_configured(
        &mut sim,
        &mut wind,
        &cfg,
        sampler.as_mut().map(|s| s as &mut dyn Sampler),
        &mut |s| {
            let obs = match &sensor {
                Some(cell) => cell.borrow_mut().observe(s.t_s, s),
                None => Observation::from_snapshot(s),
            };
            if sensor.is_some() {
                seen_f.push(obs.f_factor);
            }
            let c = handover.command_obs(s, obs, controller);
            if let Some(cell) = &sensor {
                cell.borrow_mut().commanded(&c);
            }
            (c, handover.configuration())
        },
    );
    // A touch-down within the landing rule is a landing only while the approach mode flies
    // (no warning, or after the escape): an escape that touches down has failed.
    if episode.outcome == shearguard_core::sim::Outcome::Landed && handover.escape_in_command() {
        episode.outcome = shearguard_core::sim::Outcome::Crashed;
        if let Some(last) = episode.rows.last_mut() {
            last.snapshot.outcome = episode.outcome;
        }
    }
    // The F the controller saw, per recorded row (rows are recorded at the control instants;
    // the final row, after the last decision, keeps the last one seen).
    if !seen_f.is_empty() {
        for (i, r) in episode.rows.iter_mut().enumerate() {
            r.f_factor_est = seen_f[i.min(seen_f.len() - 1)];
        }
    }
    Flight {
        controller: controller.name(),
        episode,
        warning_s: handover.warning_since_s(),
        escape_ended_s: handover.escape_ended_s(),
        trigger: handover.trigger(),
        assurance: controller.assurance(),
    }
}

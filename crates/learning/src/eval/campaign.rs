//! Evaluation campaigns: every controller flies every case of a suite, in parallel over the
//! cores, and the per-run metrics are collected in a fixed order (case, controller, seed), so
//! the output never depends on thread timing. Also the metrics CSV (write, strict read, merge of
//! shards) and the summary (survival with a Wilson score interval, heights, airspeeds).
//!
//! Controllers are built only through [`control::build_for`], so any controller the factory
//! knows (ONNX policy, SOP follower, the optimal bound) plugs in unchanged.

use serde::{Deserialize, Serialize};
use shearguard_core::scenario::{self, ResolvedWind, Scenario, ScenarioError, SuiteCase, WindFile};
use shearguard_core::sim::Outcome;
use shearguard_guidance::control::{self, ControllerError};
use shearguard_guidance::episode::{self, Flight, WarningMode};
use std::collections::HashMap;
use std::fmt::Write as _;
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

/// The 95 % two-sided normal quantile.
pub const Z_95: f64 = 1.959_963_984_540_054;

/// Run only the cases with `index % count == index_of_shard`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// This shard, `0..count`.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl Shard {
    /// Whether case `case_index` belongs to this shard.
    pub fn contains(&self, case_index: usize) -> bool {
        case_index % self.count == self.index
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl std::str::FromStr for Shard {
    type Err = String;
    /// `I/N` with `0 ≤ I < N`.
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("shard `{s}` must be I/N with 0 <= I < N (e.g. 0/4)");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }
}

/// What a campaign flies.
#[derive(Debug, Clone)]
pub struct CampaignSpec {
    /// Controller specs `NAME[:ARGS]` (see [`control::build_for`]), in output order.
    pub controllers: Vec<String>,
    /// The suite's cases (all of them: the shard selects by index into this list).
    pub cases: Vec<SuiteCase>,
    /// How the warning is raised.
    pub warning: WarningMode,
    /// Worker threads (0: all logical CPUs).
    pub jobs: usize,
    /// Only this shard of the cases.
    pub shard: Option<Shard>,
    /// Seeds flown per (case, controller), at least 1: the first is the case's own turbulence
    /// seed (0 without turbulence), the others are derived from it ([`run_seed`]).
    pub seeds_per_case: usize,
}

impl CampaignSpec {
    /// A spec with the defaults: fixed warning, all cores, no shard, one seed per case.
    pub fn new(controllers: Vec<String>, cases: Vec<SuiteCase>) -> Self {
        Self {
            controllers,
            cases,
            warning: WarningMode::Fixed,
            jobs: 0,
            shard: None,
            seeds_per_case: 1,
        }
    }

    /// The worker count actually used for `items` work items.
    pub fn effective_jobs(&self, items: usize) -> usize {
        effective_jobs(self.jobs, items)
    }
}

/// Threads for `items` items with `jobs` asked (0: all logical CPUs).
pub fn effective_jobs(jobs: usize, items: usize) -> usize {
    let j = if jobs == 0 {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    } else {
        jobs
    };
    j.min(items).max(1)
}

/// A campaign that cannot run. Names the controller spec, the case or the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CampaignError {
    /// No controllers given.
    #[error("no controllers given")]
    NoControllers,
    /// The same controller spec twice (its rows would collide).
    #[error("controller `{0}` given twice")]
    DuplicateController(String),
    /// The suite expands to no cases.
    #[error("the suite has no cases")]
    NoCases,
    /// `seeds_per_case` is 0.
    #[error("seeds per case must be at least 1")]
    NoSeeds,
    /// A case's scenario cannot be resolved.
    #[error("case `{case_id}`")]
    Scenario {
        /// The case.
        case_id: String,
        /// The cause (names the scenario file and field).
        source: Box<ScenarioError>,
    },
    /// A controller cannot be built.
    #[error("controller `{spec}` (case `{case_id}`)")]
    Controller {
        /// The spec.
        spec: String,
        /// The case it was built for.
        case_id: String,
        /// The cause.
        source: Box<ControllerError>,
    },
    /// A run panicked.
    #[error("controller `{spec}` on case `{case_id}` panicked: {message}")]
    Panicked {
        /// The spec.
        spec: String,
        /// The case.
        case_id: String,
        /// The panic message.
        message: String,
    },
}

/// The metrics of one run (one row of `metrics.csv`). Floats are stored as written to the CSV
/// (rounded to its decimals), so a run and a re-read of its CSV give the same values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunMetrics {
    /// Index of the case in the expanded suite.
    pub case_index: usize,
    /// Controller spec.
    pub controller: String,
    /// Case id.
    pub case_id: String,
    /// Base scenario.
    pub base: String,
    /// Maximum downdraft of the first burst, m/s (the case's or the base scenario's).
    pub max_downdraft_mps: f64,
    /// Radius of the first burst, m.
    pub radius_m: f64,
    /// Lateral offset of the encounter, m.
    pub lateral_offset_m: f64,
    /// Crossing side (`right`, `left`, `centre`).
    pub crossing: String,
    /// Dryden W20, kt (0: no turbulence).
    pub turbulence_w20_kt: f64,
    /// Seed of the run (turbulence and controller).
    pub seed: u64,
    /// Outcome at the end (`running` = survived to the time limit).
    pub outcome: String,
    /// Whether the outcome is `running` at the end of the episode.
    pub survived: bool,
    /// End time, s.
    pub end_time_s: f64,
    /// Minimum height, m.
    pub min_height_m: f64,
    /// Minimum true airspeed, m/s.
    pub min_airspeed_mps: f64,
    /// Maximum α, deg.
    pub max_alpha_deg: f64,
    /// Time above the stick-shaker α, s.
    pub time_above_shaker_s: f64,
    /// Peak |pitch|, deg.
    pub peak_abs_pitch_deg: f64,
    /// Peak |roll|, deg.
    pub peak_abs_roll_deg: f64,
    /// Peak |heading change|, deg.
    pub peak_abs_yaw_change_deg: f64,
    /// Maximum throttle-lever rate, 1/s (from the recorded 10 Hz positions).
    pub max_throttle_rate_per_s: f64,
    /// Maximum elevator rate, deg/s.
    pub max_elevator_rate_degps: f64,
    /// Maximum aileron rate, deg/s.
    pub max_aileron_rate_degps: f64,
    /// Maximum rudder rate, deg/s.
    pub max_rudder_rate_degps: f64,
    /// When the warning started, s (`None`: never).
    pub warning_s: Option<f64>,
    // --- issue 11 §4 / 12 §2: what the per-axis tables and the bar need ---
    /// Phase and the mode flown before the warning (`approach-trim-held`,
    /// `approach-autopilot`, `approach-pilot`, `takeoff`).
    pub phase: String,
    /// Height above the runway when the warning started, m (`None`: no warning).
    pub warning_height_m: Option<f64>,
    /// The first burst's model (`vortex-ring`, `oseguera-bowles`, `vicroy`, `none`).
    pub burst_model: String,
    /// Mass, kg.
    pub mass_kg: f64,
    /// The model perturbation other than the mass (`nominal`, or e.g. `cd1.3+thr0.85`).
    pub model_error: String,
    /// What the controller saw (`true-state`, `mavlink`).
    pub sensors: String,
    /// Run-time assurance interventions (`None`: the controller is not monitored).
    pub rta_interventions: Option<u32>,
    /// Time under the recovery function, s (`None`: not monitored).
    pub rta_recovery_time_s: Option<f64>,
    /// Lowest throttle commanded while the warning was active below 1,000 ft above the runway
    /// (`None`: never there).
    pub min_throttle_warning_low: Option<f64>,
}

/// The columns of `metrics.csv`, in order.
pub const METRICS_COLUMNS: &[&str] = &[
    "case_index",
    "controller",
    "case_id",
    "base",
    "max_downdraft_mps",
    "radius_m",
    "lateral_offset_m",
    "crossing",
    "turbulence_w20_kt",
    "seed",
    "outcome",
    "survived",
    "end_time_s",
    "min_height_m",
    "min_airspeed_mps",
    "max_alpha_deg",
    "time_above_shaker_s",
    "peak_abs_pitch_deg",
    "peak_abs_roll_deg",
    "peak_abs_yaw_change_deg",
    "max_throttle_rate_per_s",
    "max_elevator_rate_degps",
    "max_aileron_rate_degps",
    "max_rudder_rate_degps",
    "warning_s",
    "phase",
    "warning_height_m",
    "burst_model",
    "mass_kg",
    "model_error",
    "sensors",
    "rta_interventions",
    "rta_recovery_time_s",
    "min_throttle_warning_low",
];

/// Decimals of each float column (the others are integers or text).
fn decimals(column: &str) -> usize {
    match column {
        "max_downdraft_mps"
        | "max_elevator_rate_degps"
        | "max_aileron_rate_degps"
        | "max_rudder_rate_degps"
        | "min_height_m" => 3,
        "radius_m" | "lateral_offset_m" | "turbulence_w20_kt" => 1,
        "end_time_s" | "time_above_shaker_s" | "warning_s" | "rta_recovery_time_s" => 2,
        "warning_height_m" => 1,
        "mass_kg" => 0,
        "min_throttle_warning_low" => 3,
        _ => 4,
    }
}

/// `x` rounded as the CSV writes it.
fn q(x: f64, column: &str) -> f64 {
    let d = decimals(column);
    format!("{x:.d$}").parse().unwrap_or(x)
}

fn fmt(x: f64, column: &str) -> String {
    let d = decimals(column);
    format!("{x:.d$}")
}

/// The seed of the `k`-th run of a case: its turbulence seed for `k = 0` (for a case without
/// turbulence, a stable FNV-1a hash of its id, so seeded controllers such as the pilot model
/// still vary from case to case), then values derived from it.
pub fn run_seed(case: &SuiteCase, k: usize) -> u64 {
    let base = case.overrides.turbulence_seed.unwrap_or_else(|| {
        case.id.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
            (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
        })
    });
    if k == 0 {
        base
    } else {
        base ^ (k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
    }
}

/// Maximum |Δx|/Δt over consecutive samples `period` apart. Other spacings are left out: the
/// terminal sample of an episode that ended early carries the actuators of the failed step at
/// the time before it (the simulator does not advance time on a terminal step).
fn max_rate(t: &[f64], x: &[f64], period: f64) -> f64 {
    t.windows(2)
        .zip(x.windows(2))
        .filter(|(t, _)| (t[1] - t[0] - period).abs() < 1e-6)
        .map(|(t, x)| (x[1] - x[0]).abs() / (t[1] - t[0]))
        .fold(0.0, f64::max)
}

/// The first downburst's maximum downdraft and radius and the turbulence W20 (kt), read from the
/// (varied) scenario.
fn scenario_geometry(sc: &Scenario) -> (f64, f64, f64) {
    let burst = sc
        .file
        .wind
        .iter()
        .zip(&sc.wind)
        .find(|(w, _)| !matches!(w, WindFile::Dryden { .. } | WindFile::Steady { .. }));
    let (w, r) = match burst {
        Some((file, resolved)) => {
            let (file_w, r) = match file {
                WindFile::VortexRing {
                    radius_m,
                    max_downdraft_mps,
                    ..
                }
                | WindFile::OsegueraBowles {
                    radius_m,
                    max_downdraft_mps,
                    ..
                }
                | WindFile::Vicroy {
                    radius_m,
                    max_downdraft_mps,
                    ..
                } => (*max_downdraft_mps, *radius_m),
                WindFile::Dryden { .. } | WindFile::Steady { .. } => (None, 0.0),
            };
            let w = file_w.unwrap_or(match resolved {
                ResolvedWind::VortexRing {
                    max_axis_downdraft_mps,
                    ..
                } => *max_axis_downdraft_mps,
                ResolvedWind::OsegueraBowles { model } => model.max_downdraft_mps(),
                ResolvedWind::Vicroy { model } => model.max_downdraft_mps(),
                _ => 0.0,
            });
            (w, r)
        }
        None => (0.0, 0.0),
    };
    let turb = sc
        .file
        .wind
        .iter()
        .find_map(|w| match w {
            WindFile::Dryden { w20_kt, .. } => Some(*w20_kt),
            _ => None,
        })
        .unwrap_or(0.0);
    (w, r, turb)
}

/// The phase column: `takeoff`, or `approach-` and the mode flown before the warning.
pub fn phase_name(sc: &Scenario) -> String {
    match sc.approach.phase {
        shearguard_core::approach::Phase::Takeoff => "takeoff".to_string(),
        shearguard_core::approach::Phase::Approach => {
            format!("approach-{}", sc.approach.mode.as_str())
        }
    }
}

/// The first burst's model name.
pub fn burst_model_name(sc: &Scenario) -> &'static str {
    sc.file
        .wind
        .iter()
        .find_map(|w| match w {
            WindFile::VortexRing { .. } => Some("vortex-ring"),
            WindFile::OsegueraBowles { .. } => Some("oseguera-bowles"),
            WindFile::Vicroy { .. } => Some("vicroy"),
            WindFile::Dryden { .. } | WindFile::Steady { .. } => None,
        })
        .unwrap_or("none")
}

/// The outcome as the CSV writes it.
pub fn outcome_name(o: Outcome) -> &'static str {
    match o {
        Outcome::Running => "running",
        Outcome::Crashed => "crashed",
        Outcome::Stalled => "stalled",
        Outcome::Diverged => "diverged",
    }
}

impl RunMetrics {
    /// The metrics of `flight`, case `case` (index `case_index`) of the campaign, flown in
    /// `scenario` with `seed` by the controller `spec`.
    pub fn from_flight(
        case_index: usize,
        case: &SuiteCase,
        spec: &str,
        scenario: &Scenario,
        seed: u64,
        flight: &Flight,
    ) -> Self {
        let ep = &flight.episode;
        let m = &ep.metrics;
        let (w, r, turb) = scenario_geometry(scenario);
        let t: Vec<f64> = ep.rows.iter().map(|r| r.snapshot.t_s).collect();
        let act = |f: &dyn Fn(&shearguard_core::sim::Snapshot) -> f64| -> Vec<f64> {
            ep.rows.iter().map(|r| f(&r.snapshot)).collect()
        };
        let d = f64::to_degrees;
        let period = scenario.control_period_s;
        let rate =
            |f: &dyn Fn(&shearguard_core::sim::Snapshot) -> f64| max_rate(&t, &act(f), period);
        Self {
            case_index,
            controller: spec.to_string(),
            case_id: case.id.clone(),
            base: case.base.clone(),
            max_downdraft_mps: q(w, "max_downdraft_mps"),
            radius_m: q(r, "radius_m"),
            lateral_offset_m: q(scenario.encounter.lateral_offset_m, "lateral_offset_m"),
            crossing: format!("{:?}", scenario.encounter.crossing).to_lowercase(),
            turbulence_w20_kt: q(turb, "turbulence_w20_kt"),
            seed,
            outcome: outcome_name(ep.outcome).to_string(),
            survived: ep.outcome == Outcome::Running,
            end_time_s: q(ep.end_time_s, "end_time_s"),
            min_height_m: q(m.min_height_m, "min_height_m"),
            min_airspeed_mps: q(m.min_airspeed_mps, "min_airspeed_mps"),
            max_alpha_deg: q(d(m.max_alpha_rad), "max_alpha_deg"),
            time_above_shaker_s: q(m.time_above_shaker_s, "time_above_shaker_s"),
            peak_abs_pitch_deg: q(d(m.peak_abs_pitch_rad), "peak_abs_pitch_deg"),
            peak_abs_roll_deg: q(d(m.peak_abs_roll_rad), "peak_abs_roll_deg"),
            peak_abs_yaw_change_deg: q(d(m.peak_abs_yaw_change_rad), "peak_abs_yaw_change_deg"),
            max_throttle_rate_per_s: q(rate(&|s| s.actuators.throttle), "max_throttle_rate_per_s"),
            max_elevator_rate_degps: q(
                d(rate(&|s| s.actuators.elevator_rad)),
                "max_elevator_rate_degps",
            ),
            max_aileron_rate_degps: q(
                d(rate(&|s| s.actuators.aileron_rad)),
                "max_aileron_rate_degps",
            ),
            max_rudder_rate_degps: q(
                d(rate(&|s| s.actuators.rudder_rad)),
                "max_rudder_rate_degps",
            ),
            warning_s: flight.warning_s.map(|w| q(w, "warning_s")),
            phase: phase_name(scenario),
            warning_height_m: flight.warning_s.and_then(|w| {
                ep.rows
                    .iter()
                    .find(|r| r.snapshot.t_s + 1e-6 >= w)
                    .map(|r| q(r.snapshot.height_m, "warning_height_m"))
            }),
            burst_model: burst_model_name(scenario).to_string(),
            mass_kg: q(scenario.aircraft.mass_kg, "mass_kg"),
            model_error: shearguard_core::scenario::uncertainty::model_error_label(
                &scenario.file.model,
            ),
            sensors: scenario.file.sensors.model.name().to_string(),
            rta_interventions: flight.assurance.map(|a| a.interventions),
            rta_recovery_time_s: flight
                .assurance
                .map(|a| q(a.recovery_time_s, "rta_recovery_time_s")),
            min_throttle_warning_low: flight.warning_s.and_then(|w| {
                ep.rows
                    .iter()
                    .filter(|r| {
                        r.snapshot.t_s + 1e-6 >= w
                            && r.snapshot.height_m < shearguard_core::contract::THRUST_RULE_HEIGHT_M
                    })
                    .map(|r| r.snapshot.commands.throttle)
                    .min_by(f64::total_cmp)
                    .map(|x| q(x, "min_throttle_warning_low"))
            }),
        }
    }

    /// The fields as CSV text, in [`METRICS_COLUMNS`] order.
    fn fields(&self) -> Vec<String> {
        let f = |x: f64, c: &str| fmt(x, c);
        vec![
            self.case_index.to_string(),
            self.controller.clone(),
            self.case_id.clone(),
            self.base.clone(),
            f(self.max_downdraft_mps, "max_downdraft_mps"),
            f(self.radius_m, "radius_m"),
            f(self.lateral_offset_m, "lateral_offset_m"),
            self.crossing.clone(),
            f(self.turbulence_w20_kt, "turbulence_w20_kt"),
            self.seed.to_string(),
            self.outcome.clone(),
            if self.survived { "1" } else { "0" }.to_string(),
            f(self.end_time_s, "end_time_s"),
            f(self.min_height_m, "min_height_m"),
            f(self.min_airspeed_mps, "min_airspeed_mps"),
            f(self.max_alpha_deg, "max_alpha_deg"),
            f(self.time_above_shaker_s, "time_above_shaker_s"),
            f(self.peak_abs_pitch_deg, "peak_abs_pitch_deg"),
            f(self.peak_abs_roll_deg, "peak_abs_roll_deg"),
            f(self.peak_abs_yaw_change_deg, "peak_abs_yaw_change_deg"),
            f(self.max_throttle_rate_per_s, "max_throttle_rate_per_s"),
            f(self.max_elevator_rate_degps, "max_elevator_rate_degps"),
            f(self.max_aileron_rate_degps, "max_aileron_rate_degps"),
            f(self.max_rudder_rate_degps, "max_rudder_rate_degps"),
            self.warning_s
                .map(|w| f(w, "warning_s"))
                .unwrap_or_default(),
            self.phase.clone(),
            self.warning_height_m
                .map(|h| f(h, "warning_height_m"))
                .unwrap_or_default(),
            self.burst_model.clone(),
            f(self.mass_kg, "mass_kg"),
            self.model_error.clone(),
            self.sensors.clone(),
            self.rta_interventions
                .map(|n| n.to_string())
                .unwrap_or_default(),
            self.rta_recovery_time_s
                .map(|t| f(t, "rta_recovery_time_s"))
                .unwrap_or_default(),
            self.min_throttle_warning_low
                .map(|x| f(x, "min_throttle_warning_low"))
                .unwrap_or_default(),
        ]
    }
}

/// A finished campaign.
#[derive(Debug, Clone, PartialEq)]
pub struct CampaignResult {
    /// One row per run, sorted by (case index, controller index, seed index).
    pub rows: Vec<RunMetrics>,
    /// Wall time (resolving the cases and flying), s.
    pub wall_s: f64,
    /// Runs per second of wall time.
    pub runs_per_s: f64,
    /// Worker threads used.
    pub jobs: usize,
    /// Cases flown (after the shard).
    pub cases: usize,
}

/// Progress of a campaign: runs done and the total.
pub type ProgressFn<'a> = &'a (dyn Fn(usize, usize) + Sync);

/// Map `f` over `0..n` on `jobs` threads (an atomic work index; results in index order). After
/// the first error no new item is started; the error of the lowest failing index is returned,
/// which is deterministic (items are taken in order, so every lower item has been run).
pub(crate) fn parallel_map<T: Send, E: Send>(
    n: usize,
    jobs: usize,
    f: &(dyn Fn(usize) -> Result<T, E> + Sync),
    done: &(dyn Fn() + Sync),
) -> Result<Vec<T>, E> {
    let next = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    let results: Mutex<Vec<(usize, Result<T, E>)>> = Mutex::new(Vec::with_capacity(n));
    std::thread::scope(|s| {
        for _ in 0..effective_jobs(jobs, n) {
            s.spawn(|| {
                let mut local = Vec::new();
                while !stop.load(Ordering::Relaxed) {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= n {
                        break;
                    }
                    let r = f(i);
                    if r.is_err() {
                        stop.store(true, Ordering::Relaxed);
                    }
                    local.push((i, r));
                    done();
                }
                results
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .extend(local);
            });
        }
    });
    let mut all = results.into_inner().unwrap_or_else(|e| e.into_inner());
    all.sort_by_key(|(i, _)| *i);
    let mut out = Vec::with_capacity(all.len());
    for (_, r) in all {
        out.push(r?);
    }
    Ok(out)
}

fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".to_string())
}

/// Build `spec` for `sc` and fly it, catching a panic as an error naming both.
pub(crate) fn fly_one(
    spec: &str,
    case_id: &str,
    sc: &Scenario,
    warning: WarningMode,
    seed: Option<u64>,
) -> Result<Flight, CampaignError> {
    let mut c = control::build_for(spec, sc).map_err(|source| CampaignError::Controller {
        spec: spec.to_string(),
        case_id: case_id.to_string(),
        source: Box::new(source),
    })?;
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        episode::fly(sc, c.as_mut(), warning, seed)
    }))
    .map_err(|p| CampaignError::Panicked {
        spec: spec.to_string(),
        case_id: case_id.to_string(),
        message: panic_message(p.as_ref()),
    })
}

/// Check the controller list: non-empty, no duplicates.
pub fn check_controllers(controllers: &[String]) -> Result<(), CampaignError> {
    if controllers.is_empty() {
        return Err(CampaignError::NoControllers);
    }
    for (i, c) in controllers.iter().enumerate() {
        if controllers[..i].contains(c) {
            return Err(CampaignError::DuplicateController(c.clone()));
        }
    }
    Ok(())
}

/// Run a campaign, with a progress bar on stderr when `progress` (hidden when stderr is not a
/// terminal).
///
/// # Errors
/// [`CampaignError`] naming the controller spec or the case.
pub fn run(spec: &CampaignSpec, progress: bool) -> Result<CampaignResult, CampaignError> {
    if !progress {
        return run_with(spec, &|_, _| {});
    }
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} runs  {rate}  ETA {eta}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .with_key(
            "rate",
            |s: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
                let _ = write!(w, "{:.1} runs/s", s.per_sec());
            },
        )
        .progress_chars("=> "),
    );
    let res = run_with(spec, &|done, total| {
        if bar.length() != Some(total as u64) {
            bar.set_length(total as u64);
            bar.reset_eta();
        }
        bar.set_position(done as u64);
    });
    bar.finish_and_clear();
    res
}

/// As [`run`], reporting progress through `progress(done, total)` (called from the worker
/// threads; `done` = 0 once before the first run).
///
/// # Errors
/// [`CampaignError`] naming the controller spec or the case.
pub fn run_with(
    spec: &CampaignSpec,
    progress: ProgressFn,
) -> Result<CampaignResult, CampaignError> {
    let start = Instant::now();
    check_controllers(&spec.controllers)?;
    if spec.cases.is_empty() {
        return Err(CampaignError::NoCases);
    }
    if spec.seeds_per_case == 0 {
        return Err(CampaignError::NoSeeds);
    }
    let selected: Vec<(usize, &SuiteCase)> = spec
        .cases
        .iter()
        .enumerate()
        .filter(|(i, _)| spec.shard.is_none_or(|s| s.contains(*i)))
        .collect();
    let load = |case: &SuiteCase| {
        scenario::load_with(case.scenario_ref(), &case.overrides).map_err(|source| {
            CampaignError::Scenario {
                case_id: case.id.clone(),
                source: Box::new(source),
            }
        })
    };
    // Fail fast on a bad controller spec: build each for the first case before flying anything.
    if let Some((_, first)) = selected.first() {
        let sc = load(first)?;
        for c in &spec.controllers {
            control::build_for(c, &sc).map_err(|source| CampaignError::Controller {
                spec: c.clone(),
                case_id: first.id.clone(),
                source: Box::new(source),
            })?;
        }
    }
    let n_ctrl = spec.controllers.len();
    let k_seeds = spec.seeds_per_case;
    let total = selected.len() * n_ctrl * k_seeds;
    let jobs = effective_jobs(spec.jobs, total.max(selected.len()));
    let scenarios = parallel_map(selected.len(), jobs, &|i| load(selected[i].1), &|| {})?;
    progress(0, total);
    let done = AtomicUsize::new(0);
    let rows = parallel_map(
        total,
        jobs,
        &|item| {
            let (ci, rest) = (item / (n_ctrl * k_seeds), item % (n_ctrl * k_seeds));
            let (ki, k) = (rest / k_seeds, rest % k_seeds);
            let (case_index, case) = selected[ci];
            let sc = &scenarios[ci];
            let seed = run_seed(case, k);
            let c = &spec.controllers[ki];
            let flight = fly_one(c, &case.id, sc, spec.warning, Some(seed))?;
            Ok(RunMetrics::from_flight(
                case_index, case, c, sc, seed, &flight,
            ))
        },
        &|| progress(done.fetch_add(1, Ordering::Relaxed) + 1, total),
    )?;
    let wall_s = start.elapsed().as_secs_f64();
    Ok(CampaignResult {
        runs_per_s: rows.len() as f64 / wall_s.max(1e-9),
        rows,
        wall_s,
        jobs,
        cases: selected.len(),
    })
}

// ------------------------------------------------------------------------------------------------
// metrics.csv
// ------------------------------------------------------------------------------------------------

/// Write `metrics.csv` (header, then one line per row).
///
/// # Errors
/// I/O errors of the writer; `InvalidData` if a text field contains a comma, quote or newline.
pub fn write_metrics_csv<W: Write>(rows: &[RunMetrics], mut out: W) -> std::io::Result<()> {
    writeln!(out, "{}", METRICS_COLUMNS.join(","))?;
    for r in rows {
        let fields = r.fields();
        if let Some(f) = fields.iter().find(|f| f.contains([',', '"', '\n', '\r'])) {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                format!("field `{f}` contains a comma, quote or newline"),
            ));
        }
        writeln!(out, "{}", fields.join(","))?;
    }
    Ok(())
}

/// An error reading a metrics CSV or merging several. Names the file (and the line).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MetricsError {
    /// Read error.
    #[error("{path}: cannot read")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A malformed line.
    #[error("{path}:{line}: {message}")]
    Line {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The same run in two places.
    #[error(
        "{path}:{line}: duplicate run (controller `{controller}`, case `{case_id}`, seed {seed}), first at {first}"
    )]
    Duplicate {
        /// The file of the second occurrence.
        path: PathBuf,
        /// Its line.
        line: usize,
        /// Controller.
        controller: String,
        /// Case.
        case_id: String,
        /// Seed.
        seed: u64,
        /// `file:line` of the first occurrence.
        first: String,
    },
    /// A case index that names different cases in different files (different suites).
    #[error(
        "{path}:{line}: case index {case_index} is `{case_id}` here but `{other}` at {first} (different suites?)"
    )]
    CaseMismatch {
        /// The file.
        path: PathBuf,
        /// Its line.
        line: usize,
        /// The index.
        case_index: usize,
        /// The id here.
        case_id: String,
        /// The id seen first.
        other: String,
        /// Where it was seen first.
        first: String,
    },
    /// Nothing to merge.
    #[error("no metrics files to merge")]
    Empty,
}

/// Read a `metrics.csv` strictly: the exact header of [`METRICS_COLUMNS`], every field parsed,
/// `survived` consistent with `outcome`. Errors name the file and line.
///
/// # Errors
/// [`MetricsError`].
pub fn read_metrics_csv(path: &Path) -> Result<Vec<RunMetrics>, MetricsError> {
    let file = std::fs::File::open(path).map_err(|source| MetricsError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_metrics_csv(std::io::BufReader::new(file), path)
}

/// Parse a metrics CSV from `reader`; `path` is used in messages.
///
/// # Errors
/// [`MetricsError`].
pub fn parse_metrics_csv<R: BufRead>(
    reader: R,
    path: &Path,
) -> Result<Vec<RunMetrics>, MetricsError> {
    let err = |line: usize, message: String| MetricsError::Line {
        path: path.to_path_buf(),
        line,
        message,
    };
    let mut rows = Vec::new();
    let mut header_seen = false;
    for (i, l) in reader.lines().enumerate() {
        let n = i + 1;
        let l = l.map_err(|source| MetricsError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        if !header_seen {
            let want = METRICS_COLUMNS.join(",");
            if l != want {
                return Err(err(
                    n,
                    format!("header `{l}` is not the metrics header `{want}`"),
                ));
            }
            header_seen = true;
            continue;
        }
        if l.is_empty() {
            return Err(err(n, "empty line".into()));
        }
        let f: Vec<&str> = l.split(',').collect();
        if f.len() != METRICS_COLUMNS.len() {
            return Err(err(
                n,
                format!("{} fields for {} columns", f.len(), METRICS_COLUMNS.len()),
            ));
        }
        let num = |k: usize| -> Result<f64, MetricsError> {
            f[k].parse::<f64>().map_err(|_| {
                err(
                    n,
                    format!("{}: `{}` is not a number", METRICS_COLUMNS[k], f[k]),
                )
            })
        };
        let int = |k: usize| -> Result<u64, MetricsError> {
            f[k].parse::<u64>().map_err(|_| {
                err(
                    n,
                    format!(
                        "{}: `{}` is not a non-negative integer",
                        METRICS_COLUMNS[k], f[k]
                    ),
                )
            })
        };
        let opt = |k: usize| -> Result<Option<f64>, MetricsError> {
            if f[k].is_empty() {
                Ok(None)
            } else {
                num(k).map(Some)
            }
        };
        let text = |k: usize| -> Result<String, MetricsError> {
            if f[k].is_empty() {
                Err(err(n, format!("{}: empty", METRICS_COLUMNS[k])))
            } else {
                Ok(f[k].to_string())
            }
        };
        let outcome = text(10)?;
        if !["running", "crashed", "stalled", "diverged"].contains(&outcome.as_str()) {
            return Err(err(n, format!("outcome: unknown `{outcome}`")));
        }
        let survived = match f[11] {
            "1" => true,
            "0" => false,
            s => return Err(err(n, format!("survived: `{s}` is not 0 or 1"))),
        };
        if survived != (outcome == "running") {
            return Err(err(
                n,
                format!("survived = {} contradicts outcome `{outcome}`", f[11]),
            ));
        }
        let crossing = text(7)?;
        if !["right", "left", "centre"].contains(&crossing.as_str()) {
            return Err(err(n, format!("crossing: unknown `{crossing}`")));
        }
        rows.push(RunMetrics {
            case_index: usize::try_from(int(0)?)
                .map_err(|_| err(n, "case_index too large".into()))?,
            controller: text(1)?,
            case_id: text(2)?,
            base: text(3)?,
            max_downdraft_mps: num(4)?,
            radius_m: num(5)?,
            lateral_offset_m: num(6)?,
            crossing,
            turbulence_w20_kt: num(8)?,
            seed: int(9)?,
            outcome,
            survived,
            end_time_s: num(12)?,
            min_height_m: num(13)?,
            min_airspeed_mps: num(14)?,
            max_alpha_deg: num(15)?,
            time_above_shaker_s: num(16)?,
            peak_abs_pitch_deg: num(17)?,
            peak_abs_roll_deg: num(18)?,
            peak_abs_yaw_change_deg: num(19)?,
            max_throttle_rate_per_s: num(20)?,
            max_elevator_rate_degps: num(21)?,
            max_aileron_rate_degps: num(22)?,
            max_rudder_rate_degps: num(23)?,
            warning_s: opt(24)?,
            phase: text(25)?,
            warning_height_m: opt(26)?,
            burst_model: text(27)?,
            mass_kg: num(28)?,
            model_error: text(29)?,
            sensors: text(30)?,
            rta_interventions: if f[31].is_empty() {
                None
            } else {
                Some(
                    u32::try_from(int(31)?)
                        .map_err(|_| err(n, "rta_interventions too large".into()))?,
                )
            },
            rta_recovery_time_s: opt(32)?,
            min_throttle_warning_low: opt(33)?,
        });
    }
    if !header_seen {
        return Err(err(1, "empty file (no header)".into()));
    }
    Ok(rows)
}

/// Merge the rows of several metrics files (`(file, rows)` in the given order): no run twice
/// (controller, case, seed), each case index naming one case; the result is sorted by case index
/// (stable, so within a case the file order is kept) — shards merge to the unsharded order.
///
/// # Errors
/// [`MetricsError`] naming the file and line.
pub fn merge(files: &[(PathBuf, Vec<RunMetrics>)]) -> Result<Vec<RunMetrics>, MetricsError> {
    if files.is_empty() {
        return Err(MetricsError::Empty);
    }
    let mut seen: HashMap<(String, String, u64), String> = HashMap::new();
    let mut cases: HashMap<usize, (String, String)> = HashMap::new();
    let mut out = Vec::new();
    for (path, rows) in files {
        for (i, r) in rows.iter().enumerate() {
            let line = i + 2;
            let here = format!("{}:{line}", path.display());
            if let Some((id, first)) = cases.get(&r.case_index) {
                if *id != r.case_id {
                    return Err(MetricsError::CaseMismatch {
                        path: path.clone(),
                        line,
                        case_index: r.case_index,
                        case_id: r.case_id.clone(),
                        other: id.clone(),
                        first: first.clone(),
                    });
                }
            } else {
                cases.insert(r.case_index, (r.case_id.clone(), here.clone()));
            }
            let key = (r.controller.clone(), r.case_id.clone(), r.seed);
            if let Some(first) = seen.get(&key) {
                return Err(MetricsError::Duplicate {
                    path: path.clone(),
                    line,
                    controller: r.controller.clone(),
                    case_id: r.case_id.clone(),
                    seed: r.seed,
                    first: first.clone(),
                });
            }
            seen.insert(key, here);
            out.push(r.clone());
        }
    }
    out.sort_by_key(|r| r.case_index);
    Ok(out)
}

// ------------------------------------------------------------------------------------------------
// Summary
// ------------------------------------------------------------------------------------------------

/// The Wilson score interval for `k` successes in `n` trials at normal quantile `z`
/// (`[0, 1]` for `n = 0`).
pub fn wilson_interval(k: usize, n: usize, z: f64) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let n = n as f64;
    let p = k as f64 / n;
    let z2 = z * z;
    let denom = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denom;
    let half = z / denom * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    [(centre - half).max(0.0), (centre + half).min(1.0)]
}

/// One line of the summary: a controller at one intensity (or over all).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SummaryRow {
    /// Controller spec.
    pub controller: String,
    /// Maximum downdraft, m/s (`None`: all intensities).
    pub max_downdraft_mps: Option<f64>,
    /// Runs.
    pub runs: usize,
    /// Runs survived.
    pub survived: usize,
    /// Survival rate.
    pub survival_rate: f64,
    /// Its 95 % Wilson score interval.
    pub survival_ci95: [f64; 2],
    /// Mean of the minimum heights, m.
    pub min_height_mean_m: f64,
    /// Lowest minimum height, m.
    pub min_height_worst_m: f64,
    /// Lowest minimum airspeed, m/s.
    pub min_airspeed_worst_mps: f64,
    /// Runs that ended crashed, stalled, diverged.
    pub failures: [usize; 3],
}

impl SummaryRow {
    fn of(controller: &str, w: Option<f64>, rows: &[&RunMetrics]) -> Self {
        let runs = rows.len();
        let survived = rows.iter().filter(|r| r.survived).count();
        let mean = rows.iter().map(|r| r.min_height_m).sum::<f64>() / runs.max(1) as f64;
        Self {
            controller: controller.to_string(),
            max_downdraft_mps: w,
            runs,
            survived,
            survival_rate: survived as f64 / runs.max(1) as f64,
            survival_ci95: wilson_interval(survived, runs, Z_95),
            min_height_mean_m: mean,
            min_height_worst_m: rows
                .iter()
                .map(|r| r.min_height_m)
                .fold(f64::INFINITY, f64::min),
            min_airspeed_worst_mps: rows
                .iter()
                .map(|r| r.min_airspeed_mps)
                .fold(f64::INFINITY, f64::min),
            failures: ["crashed", "stalled", "diverged"]
                .map(|o| rows.iter().filter(|r| r.outcome == o).count()),
        }
    }
}

/// How a campaign was run (for the summary's provenance and `campaign.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampaignInfo {
    /// Suite name and file.
    pub suite: String,
    /// Controller specs.
    pub controllers: Vec<String>,
    /// Warning mode.
    pub warning: WarningMode,
    /// Cases flown.
    pub cases: usize,
    /// Seeds per case.
    pub seeds_per_case: usize,
    /// The shard (`I/N`), `all`, or `merged from N`.
    pub shard: String,
    /// Runs.
    pub runs: usize,
    /// Wall time, s (summed over merged shards).
    pub wall_s: f64,
    /// Runs per second of wall time.
    pub runs_per_s: f64,
    /// Worker threads.
    pub jobs: usize,
    /// Machine description(s).
    pub machine: String,
    /// Git revision(s) of the build.
    pub git_revision: String,
}

impl CampaignInfo {
    /// The info of `result` run from `spec` on this machine with this build.
    pub fn new(suite: &str, spec: &CampaignSpec, result: &CampaignResult) -> Self {
        Self {
            suite: suite.to_string(),
            controllers: spec.controllers.clone(),
            warning: spec.warning,
            cases: result.cases,
            seeds_per_case: spec.seeds_per_case,
            shard: spec
                .shard
                .map(|s| s.to_string())
                .unwrap_or_else(|| "all".into()),
            runs: result.rows.len(),
            wall_s: result.wall_s,
            runs_per_s: result.runs_per_s,
            jobs: result.jobs,
            machine: shearguard_core::host::machine(),
            git_revision: shearguard_core::host::GIT_REVISION.to_string(),
        }
    }

    /// The info of a merge of `parts` into `runs` rows: wall times summed, distinct machines
    /// and revisions listed.
    pub fn merged(parts: &[CampaignInfo], runs: usize) -> Self {
        let distinct = |f: &dyn Fn(&CampaignInfo) -> String| {
            let mut v: Vec<String> = Vec::new();
            for p in parts {
                let s = f(p);
                if !v.contains(&s) {
                    v.push(s);
                }
            }
            v.join("; ")
        };
        let wall_s: f64 = parts.iter().map(|p| p.wall_s).sum();
        let mut controllers: Vec<String> = Vec::new();
        for c in parts.iter().flat_map(|p| &p.controllers) {
            if !controllers.contains(c) {
                controllers.push(c.clone());
            }
        }
        Self {
            suite: distinct(&|p| p.suite.clone()),
            controllers,
            warning: parts.first().map(|p| p.warning).unwrap_or_default(),
            cases: parts.iter().map(|p| p.cases).sum(),
            seeds_per_case: parts.iter().map(|p| p.seeds_per_case).max().unwrap_or(1),
            shard: format!("merged from {}", parts.len()),
            runs,
            wall_s,
            runs_per_s: runs as f64 / wall_s.max(1e-9),
            jobs: parts.iter().map(|p| p.jobs).max().unwrap_or(0),
            machine: distinct(&|p| p.machine.clone()),
            git_revision: distinct(&|p| p.git_revision.clone()),
        }
    }
}

/// The campaign summary: per controller and intensity, and overall per controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Per controller (in order of first appearance) and intensity (ascending).
    pub by_intensity: Vec<SummaryRow>,
    /// One per controller, over all intensities.
    pub overall: Vec<SummaryRow>,
    /// How the campaign was run, when known.
    pub campaign: Option<CampaignInfo>,
    /// Per-axis tables (height band, phase, intensity bin, burst model, mass, model error,
    /// sensors, turbulence), each only when the runs take more than one value on that axis.
    #[serde(default)]
    pub axes: Vec<AxisTable>,
}

/// One per-axis table: per bin of the axis, per controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AxisTable {
    /// The axis (`height band`, `phase`, …).
    pub axis: String,
    /// The bins, in order.
    pub bins: Vec<String>,
    /// `(bin, row)`: the row's `max_downdraft_mps` is `None`.
    pub rows: Vec<(String, SummaryRow)>,
}

/// The height band of a run: from the height at the warning (`no warning` without one).
pub fn height_band(r: &RunMetrics) -> String {
    match r.warning_height_m {
        None => "no warning".to_string(),
        Some(h) => {
            let ft = shearguard_core::units::m_to_ft(h);
            let band = if ft < 500.0 {
                "< 500 ft"
            } else if ft < 1000.0 {
                "500-1000 ft"
            } else if ft < 1500.0 {
                "1000-1500 ft"
            } else {
                ">= 1500 ft"
            };
            band.to_string()
        }
    }
}

/// The intensity bin of a run (5 m/s wide, `[lo, hi)`).
pub fn intensity_bin(r: &RunMetrics) -> String {
    let lo = (r.max_downdraft_mps / 5.0).floor() * 5.0;
    format!("{lo:.0}-{:.0} m/s", lo + 5.0)
}

/// The mass bin of a run (4 t wide).
fn mass_bin(r: &RunMetrics) -> String {
    let lo = (r.mass_kg / 4000.0).floor() * 4.0;
    format!("{lo:.0}-{:.0} t", lo + 4.0)
}

/// The bin of a run on one axis.
pub type BinOf = fn(&RunMetrics) -> String;

/// The axes of the per-axis tables: name and the bin of a run.
pub const AXES: &[(&str, BinOf)] = &[
    ("height band (at the warning)", height_band),
    ("phase", |r| r.phase.clone()),
    ("intensity", intensity_bin),
    ("burst model", |r| r.burst_model.clone()),
    ("mass", mass_bin),
    ("model error", |r| r.model_error.clone()),
    ("sensors", |r| r.sensors.clone()),
    ("turbulence W20 (kt)", |r| {
        format!("{}", r.turbulence_w20_kt)
    }),
];

/// The per-axis tables of `rows` (axes with a single bin are left out).
pub fn axis_tables(rows: &[RunMetrics]) -> Vec<AxisTable> {
    let controllers = controllers_of(rows);
    let mut out = Vec::new();
    for (axis, bin_of) in AXES {
        let mut bins: Vec<String> = Vec::new();
        for r in rows {
            let b = bin_of(r);
            if !bins.contains(&b) {
                bins.push(b);
            }
        }
        if bins.len() < 2 {
            continue;
        }
        bins.sort_by(|a, b| {
            natural_key(a)
                .partial_cmp(&natural_key(b))
                .unwrap_or(a.cmp(b))
        });
        let mut table = Vec::new();
        for b in &bins {
            for c in &controllers {
                let at: Vec<&RunMetrics> = rows
                    .iter()
                    .filter(|r| &r.controller == c && &bin_of(r) == b)
                    .collect();
                if !at.is_empty() {
                    table.push((b.clone(), SummaryRow::of(c, None, &at)));
                }
            }
        }
        out.push(AxisTable {
            axis: (*axis).to_string(),
            bins,
            rows: table,
        });
    }
    out
}

/// Sort key of a bin label: its leading number if it has one (`< 500 ft` first), else the text.
fn natural_key(s: &str) -> (f64, String) {
    let t = s.trim_start_matches(['<', '>', '=', ' ']);
    let num: String = t
        .chars()
        .take_while(|c| c.is_ascii_digit() || *c == '.')
        .collect();
    let mut k = num.parse::<f64>().unwrap_or(f64::INFINITY);
    if s.starts_with('<') {
        k -= 0.5;
    }
    (k, s.to_string())
}

/// The controllers of `rows` in order of first appearance.
pub fn controllers_of(rows: &[RunMetrics]) -> Vec<String> {
    let mut v: Vec<String> = Vec::new();
    for r in rows {
        if !v.contains(&r.controller) {
            v.push(r.controller.clone());
        }
    }
    v
}

/// The distinct intensities (maximum downdrafts) of `rows`, ascending.
pub fn intensities_of(rows: &[RunMetrics]) -> Vec<f64> {
    let mut w: Vec<f64> = rows.iter().map(|r| r.max_downdraft_mps).collect();
    w.sort_by(f64::total_cmp);
    w.dedup();
    w
}

/// Summarise runs.
pub fn summarize(rows: &[RunMetrics]) -> Summary {
    let mut by_intensity = Vec::new();
    let mut overall = Vec::new();
    let ws = intensities_of(rows);
    for c in controllers_of(rows) {
        let mine: Vec<&RunMetrics> = rows.iter().filter(|r| r.controller == c).collect();
        for &w in &ws {
            let at: Vec<&RunMetrics> = mine
                .iter()
                .copied()
                .filter(|r| r.max_downdraft_mps == w)
                .collect();
            if !at.is_empty() {
                by_intensity.push(SummaryRow::of(&c, Some(w), &at));
            }
        }
        overall.push(SummaryRow::of(&c, None, &mine));
    }
    Summary {
        by_intensity,
        overall,
        campaign: None,
        axes: axis_tables(rows),
    }
}

impl Summary {
    /// The summary as Markdown: provenance, then one table (each controller's intensities, then
    /// its overall line in bold).
    pub fn to_markdown(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "# Campaign summary\n");
        if let Some(c) = &self.campaign {
            let _ = writeln!(
                s,
                "Suite `{}`, {} cases × {} controllers ({}) × {} seed(s) per case, shard {}, warning {}.\n",
                c.suite,
                c.cases,
                c.controllers.len(),
                c.controllers.join(", "),
                c.seeds_per_case,
                c.shard,
                format!("{:?}", c.warning).to_lowercase()
            );
            let _ = writeln!(
                s,
                "{} runs in {:.2} s wall = **{:.1} runs/s** on {} worker thread(s); machine: {}; git revision {}.\n",
                c.runs, c.wall_s, c.runs_per_s, c.jobs, c.machine, c.git_revision
            );
        }
        let _ = writeln!(
            s,
            "Survived = outcome still `running` at the end of the episode (no crash, stall or divergence); \
             CI = 95 % Wilson score interval. Heights are above the runway.\n"
        );
        let _ = writeln!(
            s,
            "| controller | max downdraft (m/s) | runs | survived | survival | 95 % CI | min height mean (m) | min height worst (m) | min airspeed worst (m/s) | crashed / stalled / diverged |"
        );
        let _ = writeln!(s, "|---|---:|---:|---:|---:|---|---:|---:|---:|---:|");
        let line = |s: &mut String, r: &SummaryRow| {
            let (c, w) = match r.max_downdraft_mps {
                Some(w) => (r.controller.clone(), format!("{w}")),
                None => (format!("**{}**", r.controller), "**all**".to_string()),
            };
            let _ = writeln!(
                s,
                "| {c} | {w} | {} | {} | {:.1} % | [{:.1}, {:.1}] % | {:.1} | {:.1} | {:.1} | {} / {} / {} |",
                r.runs,
                r.survived,
                100.0 * r.survival_rate,
                100.0 * r.survival_ci95[0],
                100.0 * r.survival_ci95[1],
                r.min_height_mean_m,
                r.min_height_worst_m,
                r.min_airspeed_worst_mps,
                r.failures[0],
                r.failures[1],
                r.failures[2]
            );
        };
        for o in &self.overall {
            for r in self
                .by_intensity
                .iter()
                .filter(|r| r.controller == o.controller)
            {
                line(&mut s, r);
            }
            line(&mut s, o);
        }
        for t in &self.axes {
            let _ = writeln!(s, "\n## By {}\n", t.axis);
            let _ = writeln!(
                s,
                "| {} | controller | runs | survived | survival | 95 % CI | min height mean (m) | min height worst (m) | crashed / stalled / diverged |",
                t.axis
            );
            let _ = writeln!(s, "|---|---|---:|---:|---:|---|---:|---:|---:|");
            for (b, r) in &t.rows {
                let _ = writeln!(
                    s,
                    "| {b} | {} | {} | {} | {:.1} % | [{:.1}, {:.1}] % | {:.1} | {:.1} | {} / {} / {} |",
                    r.controller,
                    r.runs,
                    r.survived,
                    100.0 * r.survival_rate,
                    100.0 * r.survival_ci95[0],
                    100.0 * r.survival_ci95[1],
                    r.min_height_mean_m,
                    r.min_height_worst_m,
                    r.failures[0],
                    r.failures[1],
                    r.failures[2]
                );
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_hand_computed_values() {
        // 8/10: p = 0.8, z² = 3.8415; centre (0.8 + 0.19207)/1.38415 = 0.71673,
        // half 1.95996/1.38415 · sqrt(0.016 + 0.0096037) = 0.22659 → [0.4901, 0.9433].
        let [lo, hi] = wilson_interval(8, 10, Z_95);
        assert!((lo - 0.4901).abs() < 5e-4, "{lo}");
        assert!((hi - 0.9433).abs() < 5e-4, "{hi}");
        // 0/n and n/n stay inside [0, 1] and are not degenerate.
        let [lo, hi] = wilson_interval(0, 20, Z_95);
        assert_eq!(lo, 0.0);
        assert!((hi - 0.1611).abs() < 5e-4, "{hi}");
        let [lo, hi] = wilson_interval(20, 20, Z_95);
        assert!((lo - 0.8389).abs() < 5e-4, "{lo}");
        assert!((hi - 1.0).abs() < 1e-12, "{hi}");
        assert_eq!(wilson_interval(0, 0, Z_95), [0.0, 1.0]);
    }

    #[test]
    fn shard_parses_and_selects() {
        let s: Shard = "1/3".parse().unwrap();
        assert_eq!(s, Shard { index: 1, count: 3 });
        assert!(s.contains(4) && !s.contains(3));
        for bad in ["3/3", "1", "a/2", "0/0", "-1/2"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
    }

    #[test]
    fn max_rate_uses_the_regular_samples_only() {
        let t = [0.0, 0.1, 0.2, 0.3, 0.35];
        let x = [0.0, 1.0, 1.5, 1.6, 9.0];
        assert!((max_rate(&t, &x, 0.1) - 10.0).abs() < 1e-9);
    }

    #[test]
    fn parallel_map_keeps_order_and_reports_the_first_error() {
        let v = parallel_map(100, 4, &|i| Ok::<_, usize>(i * 2), &|| {}).unwrap();
        assert_eq!(v, (0..100).map(|i| i * 2).collect::<Vec<_>>());
        let e = parallel_map(
            100,
            4,
            &|i| if i % 10 == 7 { Err(i) } else { Ok(i) },
            &|| {},
        );
        assert_eq!(e, Err(7));
    }

    fn row(controller: &str, case_index: usize, w: f64, survived: bool, h: f64) -> RunMetrics {
        RunMetrics {
            case_index,
            controller: controller.into(),
            case_id: format!("c{case_index}"),
            base: "paper-nominal".into(),
            max_downdraft_mps: w,
            radius_m: 600.0,
            lateral_offset_m: 300.0,
            crossing: "right".into(),
            turbulence_w20_kt: 0.0,
            seed: 0,
            outcome: if survived { "running" } else { "crashed" }.into(),
            survived,
            end_time_s: 40.0,
            min_height_m: h,
            min_airspeed_mps: 60.0 + h / 100.0,
            max_alpha_deg: 10.0,
            time_above_shaker_s: 0.0,
            peak_abs_pitch_deg: 10.0,
            peak_abs_roll_deg: 0.5,
            peak_abs_yaw_change_deg: 0.1,
            max_throttle_rate_per_s: 0.4,
            max_elevator_rate_degps: 15.0,
            max_aileron_rate_degps: 0.0,
            max_rudder_rate_degps: 0.0,
            warning_s: Some(10.0),
            phase: "approach-trim-held".into(),
            warning_height_m: Some(500.0),
            burst_model: "vortex-ring".into(),
            mass_kg: 64000.0,
            model_error: "nominal".into(),
            sensors: "true-state".into(),
            rta_interventions: None,
            rta_recovery_time_s: None,
            min_throttle_warning_low: None,
        }
    }

    #[test]
    fn csv_round_trips_and_merge_checks() {
        let mut rows = vec![
            row("a", 0, 8.0, true, 300.0),
            row("b", 0, 8.0, false, 0.0),
            row("a", 1, 22.0, true, 100.0),
        ];
        rows[2].warning_s = None;
        let mut buf = Vec::new();
        write_metrics_csv(&rows, &mut buf).unwrap();
        let back = parse_metrics_csv(&buf[..], Path::new("m.csv")).unwrap();
        assert_eq!(back, rows);
        let p = PathBuf::from;
        let m = merge(&[
            (p("x"), vec![rows[2].clone()]),
            (p("y"), rows[..2].to_vec()),
        ])
        .unwrap();
        assert_eq!(m, rows);
        let e = merge(&[(p("x"), rows.clone()), (p("y"), vec![rows[1].clone()])]).unwrap_err();
        assert!(e.to_string().contains("y:2: duplicate run"), "{e}");
        assert!(e.to_string().contains("x:3"), "{e}");
        let mut other = rows[0].clone();
        other.case_id = "zz".into();
        other.controller = "c".into();
        let e = merge(&[(p("x"), rows.clone()), (p("y"), vec![other])]).unwrap_err();
        assert!(e.to_string().contains("different suites"), "{e}");
        // Strictness: a bad number names the line and column.
        let text = String::from_utf8(buf).unwrap().replace("300.000", "3x0");
        let e = parse_metrics_csv(text.as_bytes(), Path::new("m.csv")).unwrap_err();
        assert!(e.to_string().starts_with("m.csv:2: min_height_m"), "{e}");
    }

    #[test]
    fn summary_groups_by_controller_and_intensity() {
        let rows = vec![
            row("a", 0, 8.0, true, 300.0),
            row("b", 0, 8.0, false, 0.0),
            row("a", 1, 8.0, true, 200.0),
            row("b", 1, 8.0, true, 50.0),
            row("a", 2, 22.0, false, 0.0),
            row("b", 2, 22.0, false, 0.0),
        ];
        let s = summarize(&rows);
        assert_eq!(s.overall.len(), 2);
        assert_eq!(s.by_intensity.len(), 4);
        let a8 = &s.by_intensity[0];
        assert_eq!(
            (a8.controller.as_str(), a8.max_downdraft_mps),
            ("a", Some(8.0))
        );
        assert_eq!((a8.runs, a8.survived), (2, 2));
        assert_eq!(a8.min_height_mean_m, 250.0);
        assert_eq!(a8.min_height_worst_m, 200.0);
        assert_eq!((s.overall[1].runs, s.overall[1].survived), (3, 1));
        let md = s.to_markdown();
        assert!(md.contains("| a | 8 | 2 | 2 | 100.0 % |"), "{md}");
        assert!(md.contains("| **b** | **all** | 3 | 1 | 33.3 % |"), "{md}");
    }
}

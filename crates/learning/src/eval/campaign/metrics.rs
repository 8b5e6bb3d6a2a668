//! One run's metrics: the row of `metrics.csv`, its columns and their decimals, the scenario geometry and names it records.

use super::*;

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
    /// Outcome at the end, [`Outcome::label`] (`survived` = to the time limit; files written
    /// before say `running`, read as `survived`).
    pub outcome: String,
    /// Whether the outcome is `survived` at the end of the episode.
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
    // --- What the per-axis tables and the bar need ---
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
    // --- What the comparison of guidance laws and policies needs (scripts/compare.py) ---
    /// Height lost after the warning: the height at the warning less the lowest height from
    /// the warning on, m (≥ 0; `None`: no warning).
    pub height_lost_after_warning_m: Option<f64>,
    /// Whether the monitor's α protection limited the elevator at any time (`None`: not
    /// monitored).
    pub rta_alpha_engaged: Option<bool>,
    /// Time with the elevator limited by the α protection, s (`None`: not monitored).
    pub rta_alpha_time_s: Option<f64>,
    /// Time with the throttle raised by the thrust rule, s (`None`: not monitored).
    pub rta_thrust_time_s: Option<f64>,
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
    "height_lost_after_warning_m",
    "rta_alpha_engaged",
    "rta_alpha_time_s",
    "rta_thrust_time_s",
];

/// Decimals of each float column (the others are integers or text).
pub(super) fn decimals(column: &str) -> usize {
    match column {
        "max_downdraft_mps"
        | "max_elevator_rate_degps"
        | "max_aileron_rate_degps"
        | "max_rudder_rate_degps"
        | "min_height_m" => 3,
        "radius_m" | "lateral_offset_m" | "turbulence_w20_kt" => 1,
        "end_time_s"
        | "time_above_shaker_s"
        | "warning_s"
        | "rta_recovery_time_s"
        | "rta_alpha_time_s"
        | "rta_thrust_time_s" => 2,
        "height_lost_after_warning_m" => 3,
        "warning_height_m" => 1,
        "mass_kg" => 0,
        "min_throttle_warning_low" => 3,
        _ => 4,
    }
}

/// `x` rounded as the CSV writes it.
pub(super) fn q(x: f64, column: &str) -> f64 {
    let d = decimals(column);
    format!("{x:.d$}").parse().unwrap_or(x)
}

pub(super) fn fmt(x: f64, column: &str) -> String {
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
pub(super) fn max_rate(t: &[f64], x: &[f64], period: f64) -> f64 {
    t.windows(2)
        .zip(x.windows(2))
        .filter(|(t, _)| (t[1] - t[0] - period).abs() < 1e-6)
        .map(|(t, x)| (x[1] - x[0]).abs() / (t[1] - t[0]))
        .fold(0.0, f64::max)
}

/// The first downburst's maximum downdraft and radius and the turbulence W20 (kt), read from the
/// (varied) scenario.
pub(super) fn scenario_geometry(sc: &Scenario) -> (f64, f64, f64) {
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

/// The outcome as the CSV writes it: [`Outcome::label`], the one name it has everywhere.
pub fn outcome_name(o: Outcome) -> &'static str {
    o.label()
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
            survived: ep.outcome.is_survival(),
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
            height_lost_after_warning_m: flight.warning_s.and_then(|w| {
                let mut after = ep.rows.iter().filter(|r| r.snapshot.t_s + 1e-6 >= w);
                let h0 = after.next()?.snapshot.height_m;
                let lowest = ep
                    .rows
                    .iter()
                    .filter(|r| r.snapshot.t_s + 1e-6 >= w)
                    .map(|r| r.snapshot.height_m)
                    .fold(h0, f64::min);
                Some(q(h0 - lowest, "height_lost_after_warning_m"))
            }),
            rta_alpha_engaged: flight.assurance.map(|a| a.alpha_limited_time_s > 0.0),
            rta_alpha_time_s: flight
                .assurance
                .map(|a| q(a.alpha_limited_time_s, "rta_alpha_time_s")),
            rta_thrust_time_s: flight
                .assurance
                .map(|a| q(a.thrust_raised_time_s, "rta_thrust_time_s")),
        }
    }

    /// The fields as CSV text, in [`METRICS_COLUMNS`] order.
    pub(super) fn fields(&self) -> Vec<String> {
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
            self.height_lost_after_warning_m
                .map(|x| f(x, "height_lost_after_warning_m"))
                .unwrap_or_default(),
            self.rta_alpha_engaged
                .map(|e| if e { "1" } else { "0" }.to_string())
                .unwrap_or_default(),
            self.rta_alpha_time_s
                .map(|t| f(t, "rta_alpha_time_s"))
                .unwrap_or_default(),
            self.rta_thrust_time_s
                .map(|t| f(t, "rta_thrust_time_s"))
                .unwrap_or_default(),
        ]
    }
}

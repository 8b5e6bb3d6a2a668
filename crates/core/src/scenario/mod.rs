//! Scenarios: `scenarios/*.toml` → a fully resolved, SI [`Scenario`] (aircraft + profile,
//! trimmed initial condition, wind components with their geometry in NED, encounter window,
//! duration, outcome rules, randomisation ranges) and suites of scenarios.
//!
//! Parsing is strict: unknown keys are errors naming the key and the file. Range errors name
//! the file and the field (`section.key`, or `wind[i].key`).
//!
//! Encounter geometry: the nominal path is the straight, trimmed approach from the initial
//! position. A downburst placed `relative` to the encounter has its axis abeam the nominal path
//! at `encounter.time_at_closest_approach_s`, offset sideways by `encounter.lateral_offset_m`.
//! `crossing = "right"` (the seed's case: "traverses the wind field from the right side") puts
//! the axis to the left of the track, so the aircraft flies through the right-hand half of the
//! burst; `"left"` mirrors it; `"centre"` puts the axis on the track.

use crate::approach::{self, ApproachMode, ApproachPlan, Phase, Runway};
use crate::contract::detector::DetectorConfig;
use crate::sim::aircraft::{Aircraft, AircraftError, B737_800_FILE};
use crate::sim::eom::EomForm;
use crate::sim::trim::{self, TrimCondition, TrimError, TrimResult, TrimUnknown};
use crate::sim::{OutcomeRules, SimConfig, Simulator};
use crate::wind::dryden::Dryden;
use crate::wind::oseguera_bowles::{AloftFade, OsegueraBowles};
use crate::wind::shear::LogProfileWind;
use crate::wind::vicroy::Vicroy;
use crate::wind::vortex_ring::{Core, Kernel, VortexRing};
use crate::wind::{WindField, WindSum};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

// Issue 11 §3: model and sensor uncertainty ([model], [sensors], their [randomize] and [grid]
// axes) live in their own submodule.
pub mod uncertainty;
pub use uncertainty::UncertaintyOverrides;

/// Scenarios shipped with the crate, embedded so the binary works from any directory:
/// `(name, TOML text)`.
pub const EMBEDDED: &[(&str, &str)] = &[
    (
        "paper-nominal",
        include_str!("../../../../scenarios/paper-nominal.toml"),
    ),
    (
        "paper-severe",
        include_str!("../../../../scenarios/paper-severe.toml"),
    ),
    ("light", include_str!("../../../../scenarios/light.toml")),
    (
        "moderate",
        include_str!("../../../../scenarios/moderate.toml"),
    ),
    ("severe", include_str!("../../../../scenarios/severe.toml")),
    (
        "paper-centred",
        include_str!("../../../../scenarios/paper-centred.toml"),
    ),
    (
        "paper-nominal-turbulence",
        include_str!("../../../../scenarios/paper-nominal-turbulence.toml"),
    ),
    (
        "paper-severe-turbulence",
        include_str!("../../../../scenarios/paper-severe-turbulence.toml"),
    ),
    (
        "oseguera-bowles",
        include_str!("../../../../scenarios/oseguera-bowles.toml"),
    ),
    ("vicroy", include_str!("../../../../scenarios/vicroy.toml")),
    (
        "schultz-two-ring",
        include_str!("../../../../scenarios/schultz-two-ring.toml"),
    ),
    ("calm", include_str!("../../../../scenarios/calm.toml")),
    (
        "approach-low-autopilot",
        include_str!("../../../../scenarios/approach-low-autopilot.toml"),
    ),
    (
        "takeoff",
        include_str!("../../../../scenarios/takeoff.toml"),
    ),
    (
        "approach-low-severe",
        include_str!("../../../../scenarios/approach-low-severe.toml"),
    ),
];

/// Suites shipped with the crate: `(name, TOML text)`.
pub const EMBEDDED_SUITES: &[(&str, &str)] =
    &[("F", include_str!("../../../../scenarios/suites/F.toml"))];

/// An error loading, validating or resolving a scenario. Always names the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ScenarioError {
    /// Not found on disk or among the embedded scenarios.
    #[error("scenario `{name}` not found (looked for {looked}; embedded: {embedded})")]
    NotFound {
        /// What was asked for.
        name: String,
        /// Paths tried.
        looked: String,
        /// Embedded names.
        embedded: String,
    },
    /// Read error.
    #[error("{path}: cannot read: {cause}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        cause: std::io::Error,
    },
    /// Malformed TOML, unknown or missing key, wrong type.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// toml's message (names the key and line).
        message: String,
    },
    /// A value out of range or inconsistent.
    #[error("{path}: field `{field}`: {reason}")]
    Field {
        /// The file.
        path: PathBuf,
        /// `section.key` or `wind[i].key`.
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// The aircraft file is bad.
    #[error("{path}: aircraft: {cause}")]
    Aircraft {
        /// The scenario file.
        path: PathBuf,
        /// The cause (names the aircraft file and field).
        cause: AircraftError,
    },
    /// The initial condition cannot be trimmed.
    #[error("{path}: initial condition cannot be trimmed: {cause}")]
    Trim {
        /// The scenario file.
        path: PathBuf,
        /// The cause.
        cause: TrimError,
    },
}

fn default_profile() -> String {
    "paper".to_string()
}
fn default_aircraft() -> String {
    B737_800_FILE.to_string()
}
fn default_true() -> bool {
    true
}
fn default_physics_hz() -> f64 {
    100.0
}
fn default_control_hz() -> f64 {
    10.0
}

/// `[initial]`: where and how the aircraft starts (trimmed, wings level).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct InitialFile {
    /// Height above the runway, m (exclusive with `encounter.warning_height_ft`; one of the two
    /// is required).
    #[serde(default)]
    pub height_m: Option<f64>,
    /// True airspeed, m/s; default with a `[runway]` or `[approach]`: the plan's speed
    /// (V_app = V_ref + 5 kt on approach, V2 + 10 kt on take-off) as TAS at the start.
    #[serde(default)]
    pub airspeed_mps: Option<f64>,
    /// Air-path angle, deg (negative descending; the approach path is −3); default with a
    /// `[runway]` or `[approach]`: minus the glideslope on approach, the steady climb with
    /// take-off thrust on take-off.
    #[serde(default)]
    pub flight_path_angle_deg: Option<f64>,
    /// Heading, deg true (0 = north = along the approach).
    #[serde(default)]
    pub heading_deg: f64,
    /// North of the threshold, m; default: on the extended approach path through the
    /// threshold (−height / tan|γ|), or with a `[runway]`/`[approach]`: on the glidepath
    /// (approach) or on the climb path from 35 ft over the departure end (take-off).
    #[serde(default)]
    pub north_m: Option<f64>,
    /// East of the runway centreline, m.
    #[serde(default)]
    pub east_m: f64,
    /// Runway elevation above MSL, m.
    #[serde(default)]
    pub field_elevation_m: f64,
    /// Stabiliser setting, units (default: the aircraft file's landing setting).
    #[serde(default)]
    pub stabilizer_units: Option<f64>,
    /// Aircraft configuration: `landing` (flaps 30, gear down: the aircraft file's base) or a
    /// `[configurations.NAME]` of the aircraft file (`takeoff`: flaps 5, gear up).
    pub configuration: String,
}

fn default_glideslope_deg() -> f64 {
    3.0
}
fn default_tch_m() -> f64 {
    approach::DEFAULT_TCH_M
}
fn default_runway_length_m() -> f64 {
    3000.0
}

/// `[runway]`: the runway and its ILS (NED about the scenario origin).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RunwayFile {
    /// Threshold (landing) or start of the take-off run (departure), north, m.
    #[serde(default)]
    pub threshold_north_m: f64,
    /// Threshold east, m.
    #[serde(default)]
    pub threshold_east_m: f64,
    /// Runway direction, deg true (default: `initial.heading_deg`).
    #[serde(default)]
    pub heading_deg: Option<f64>,
    /// ILS glideslope, deg (3).
    #[serde(default = "default_glideslope_deg")]
    pub glideslope_deg: f64,
    /// Threshold crossing height of the glidepath, m (50 ft).
    #[serde(default = "default_tch_m")]
    pub threshold_crossing_height_m: f64,
    /// Length, m (the localizer sits at the far end).
    #[serde(default = "default_runway_length_m")]
    pub length_m: f64,
}

impl Default for RunwayFile {
    fn default() -> Self {
        Self {
            threshold_north_m: 0.0,
            threshold_east_m: 0.0,
            heading_deg: None,
            glideslope_deg: default_glideslope_deg(),
            threshold_crossing_height_m: default_tch_m(),
            length_m: default_runway_length_m(),
        }
    }
}

/// `[approach]`: how the aircraft is flown before the warning.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct ApproachFile {
    /// `trim-held` (default), `autopilot` or `pilot`.
    #[serde(default)]
    pub mode: ApproachMode,
    /// `approach` (default) or `takeoff`.
    #[serde(default)]
    pub phase: Phase,
    /// Speed held, EAS, m/s (default: V_app on approach, V2 + 10 kt on take-off).
    #[serde(default)]
    pub speed_eas_mps: Option<f64>,
}

/// `[sim]`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SimFile {
    /// Physics rate, Hz (RK4).
    #[serde(default = "default_physics_hz")]
    pub physics_hz: f64,
    /// Control and recording rate, Hz.
    #[serde(default = "default_control_hz")]
    pub control_hz: f64,
    /// Equations of motion form.
    #[serde(default)]
    pub eom_form: EomForm,
}

impl Default for SimFile {
    fn default() -> Self {
        Self {
            physics_hz: default_physics_hz(),
            control_hz: default_control_hz(),
            eom_form: EomForm::Inertial,
        }
    }
}

/// `[outcome]`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OutcomeFile {
    /// Crash at or below this height, m.
    #[serde(default)]
    pub crash_height_m: f64,
    /// Stall α, deg (default: the profile's).
    #[serde(default)]
    pub stall_alpha_deg: Option<f64>,
    /// End the episode on a stall.
    #[serde(default = "default_true")]
    pub terminate_on_stall: bool,
}

impl Default for OutcomeFile {
    fn default() -> Self {
        Self {
            crash_height_m: 0.0,
            stall_alpha_deg: None,
            terminate_on_stall: true,
        }
    }
}

/// Which side of the burst the aircraft crosses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Crossing {
    /// Through the right-hand half of the burst (axis to the left of the track).
    Right,
    /// Through the left-hand half (axis to the right).
    Left,
    /// Through the centre (axis on the track).
    Centre,
}

/// `[encounter]`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct EncounterFile {
    /// Time at which the nominal path passes abeam the burst axis, s.
    pub time_at_closest_approach_s: f64,
    /// Side of the burst crossed.
    pub crossing: Crossing,
    /// Lateral distance from the nominal track to the burst axis, m (ignored for `centre`).
    #[serde(default)]
    pub lateral_offset_m: f64,
    /// Start of the encounter window shaded in figures, s.
    pub window_start_s: f64,
    /// End of the encounter window, s.
    pub window_end_s: f64,
    /// Time of the windshear warning at which escape controllers act, s (the seed: 10).
    pub warning_time_s: f64,
    /// Height above the runway threshold of the nominal path at the warning time, ft
    /// (1500 down to 200 on approach): places the start (exclusive with `initial.height_m`).
    /// The burst is placed relative to the nominal path as always; its geometry (ring radius,
    /// height and core; Oseguera–Bowles / Vicroy outflow height) is the weather's and does not
    /// follow the aircraft's height, so a lower encounter meets the same burst nearer the
    /// ground, in its outflow.
    #[serde(default)]
    pub warning_height_ft: Option<f64>,
}

/// Placement of a downburst axis.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct PlacementFile {
    /// Absolute axis north, m (with `east_m`); otherwise placed by the encounter geometry.
    #[serde(default)]
    pub north_m: Option<f64>,
    /// Absolute axis east, m.
    #[serde(default)]
    pub east_m: Option<f64>,
    /// Extra offset along the nominal track from the encounter point, m (relative placement).
    #[serde(default)]
    pub along_track_offset_m: f64,
    /// Extra offset to the right of the nominal track, m (relative placement).
    #[serde(default)]
    pub right_offset_m: f64,
}

/// One `[[wind]]` component.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum WindFile {
    /// Vortex-ring microburst with its ground image (Ivan 1986; Schultz 1990 for several).
    VortexRing {
        /// Ring radius R, m.
        radius_m: f64,
        /// Ring height Z above ground, m.
        height_m: f64,
        /// ψ-Rankine core radius, m (0: thin filament).
        core_radius_m: f64,
        /// Solve Γ so the maximum on-axis downdraft equals this, m/s (exclusive with
        /// `circulation_m2ps`).
        #[serde(default)]
        max_downdraft_mps: Option<f64>,
        /// Circulation Γ, m²/s.
        #[serde(default)]
        circulation_m2ps: Option<f64>,
        /// `exact` or `ivan`.
        #[serde(default)]
        kernel: Kernel,
        /// Include the ground image.
        #[serde(default = "default_true")]
        ground_image: bool,
        /// Axis placement.
        #[serde(default)]
        placement: PlacementFile,
    },
    /// Oseguera–Bowles (NASA TM-100632) with a smooth, divergence-free fade aloft.
    OsegueraBowles {
        /// Downdraft-column radius R, m.
        radius_m: f64,
        /// Peak horizontal outflow, m/s.
        max_outflow_mps: f64,
        /// Height of the peak outflow, m.
        outflow_height_m: f64,
        /// Scale so the maximum downdraft below the fade equals this, m/s (optional).
        #[serde(default)]
        max_downdraft_mps: Option<f64>,
        /// Fade start height, m.
        fade_start_m: f64,
        /// Fade width, m.
        fade_width_m: f64,
        /// Axis placement.
        #[serde(default)]
        placement: PlacementFile,
    },
    /// Vicroy (NASA TM-104053) with a smooth fade aloft.
    Vicroy {
        /// Radius of the peak outflow r_p, m.
        radius_m: f64,
        /// Peak horizontal outflow u_m, m/s.
        max_outflow_mps: f64,
        /// Height of the peak outflow z_m, m.
        outflow_height_m: f64,
        /// Shaping exponent α (2 in the TM's examples).
        shape_alpha: f64,
        /// Scale so the maximum downdraft below the fade equals this, m/s (optional).
        #[serde(default)]
        max_downdraft_mps: Option<f64>,
        /// Fade start height, m.
        fade_start_m: f64,
        /// Fade width, m.
        fade_width_m: f64,
        /// Axis placement.
        #[serde(default)]
        placement: PlacementFile,
    },
    /// Dryden turbulence, MIL-F-8785C low altitude.
    Dryden {
        /// Wind speed at 20 ft, kt (light 15, moderate 30, severe 45).
        w20_kt: f64,
        /// Seed of its random stream.
        seed: u64,
    },
    /// Steady mean wind with the MIL-F-8785C logarithmic shear profile.
    Steady {
        /// Wind speed at 20 ft, kt.
        w20_kt: f64,
        /// Direction the wind blows from, deg true.
        from_deg: f64,
    },
}

/// `[randomize]`: ranges for training; `[min, max]` pairs, sampled uniformly.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct RandomizeFile {
    /// Maximum downdraft of the first downburst, m/s.
    #[serde(default)]
    pub max_downdraft_mps: Option<[f64; 2]>,
    /// Radius of the first downburst, m.
    #[serde(default)]
    pub radius_m: Option<[f64; 2]>,
    /// Lateral offset, m.
    #[serde(default)]
    pub lateral_offset_m: Option<[f64; 2]>,
    /// Encounter timing, s.
    #[serde(default)]
    pub time_at_closest_approach_s: Option<[f64; 2]>,
    /// Crossing sides to draw from.
    #[serde(default)]
    pub crossing: Option<Vec<Crossing>>,
    /// Height at the warning, ft.
    #[serde(default)]
    pub warning_height_ft: Option<[f64; 2]>,
    /// Approach modes to draw from.
    #[serde(default)]
    pub approach_mode: Option<Vec<ApproachMode>>,
    /// Dryden W20, kt (0 = none; replaces the base's turbulence). Drawn after the axes above.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub turbulence_w20_kt: Option<[f64; 2]>,
    // --- issue 11 §3: model and sensor uncertainty (scenario/uncertainty.rs) ---
    /// Landing mass, kg (the airspeed keeps its multiple of V_ref).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass_kg: Option<[f64; 2]>,
    /// CG shift, positive aft, fraction of the MAC.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cg_shift_mac: Option<[f64; 2]>,
    /// Factor on CLα.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cl_alpha_scale: Option<[f64; 2]>,
    /// Factor on Cmα.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cm_alpha_scale: Option<[f64; 2]>,
    /// Factor on Cmq.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cm_q_scale: Option<[f64; 2]>,
    /// Factor on CD0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cd0_scale: Option<[f64; 2]>,
    /// Factor on the maximum thrust.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thrust_scale: Option<[f64; 2]>,
    /// Engine time constant, s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub engine_time_constant_s: Option<[f64; 2]>,
    /// Factor on the surface rate limits.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub actuator_rate_scale: Option<[f64; 2]>,
    /// Sensor models to draw from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensors: Option<Vec<crate::contract::sensing::SensorMode>>,
    /// Sensor latency, s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor_latency_s: Option<[f64; 2]>,
    /// Sensor noise scale (1 = the stated σ).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor_noise_scale: Option<[f64; 2]>,
}

/// The whole scenario file.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Name.
    pub name: String,
    /// What it is and why.
    pub description: String,
    /// Aircraft file (relative to the project root), default the embedded 737-800.
    #[serde(default = "default_aircraft")]
    pub aircraft: String,
    /// Actuator profile name.
    #[serde(default = "default_profile")]
    pub profile: String,
    /// Mass override, kg.
    #[serde(default)]
    pub mass_kg: Option<f64>,
    /// Episode length, s.
    pub duration_s: f64,
    /// Initial condition.
    pub initial: InitialFile,
    /// The runway (default with an `[approach]`: the threshold at the origin, the initial
    /// heading, 3°, TCH 50 ft, 3000 m).
    #[serde(default)]
    pub runway: Option<RunwayFile>,
    /// The flight before the warning (default: `trim-held`, the paper's).
    #[serde(default)]
    pub approach: Option<ApproachFile>,
    /// Simulation rates and form.
    #[serde(default)]
    pub sim: SimFile,
    /// Outcome rules.
    #[serde(default)]
    pub outcome: OutcomeFile,
    /// Encounter geometry.
    pub encounter: EncounterFile,
    /// Wind components (summed).
    #[serde(default)]
    pub wind: Vec<WindFile>,
    /// Randomisation ranges.
    #[serde(default)]
    pub randomize: Option<RandomizeFile>,
    /// Windshear detector thresholds (used when the warning comes from the detector); every key
    /// optional, defaults as documented in [`DetectorConfig`].
    #[serde(default)]
    pub detector: DetectorConfig,
    /// Issue 11 §3: the aircraft model's perturbation (identity by default).
    #[serde(
        default,
        skip_serializing_if = "crate::sim::uncertainty::ModelUncertainty::is_identity"
    )]
    pub model: crate::sim::uncertainty::ModelUncertainty,
    /// Issue 11 §3: what the controllers see (true state by default).
    #[serde(
        default,
        skip_serializing_if = "crate::contract::sensing::SensorConfig::is_true_state"
    )]
    pub sensors: crate::contract::sensing::SensorConfig,
}

/// A wind component resolved to SI with its NED geometry.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(tag = "type", rename_all = "kebab-case")]
#[allow(missing_docs)]
pub enum ResolvedWind {
    VortexRing {
        ring: VortexRing,
        /// Maximum downdraft on the axis, m/s, and its height, m.
        max_axis_downdraft_mps: f64,
        max_axis_downdraft_height_m: f64,
    },
    OsegueraBowles {
        model: OsegueraBowles,
    },
    Vicroy {
        model: Vicroy,
    },
    Dryden {
        w20_mps: f64,
        seed: u64,
    },
    Steady {
        model: LogProfileWind,
    },
}

/// The resolved encounter.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct Encounter {
    /// Point of the nominal path abeam the burst at the time of closest approach, NED, m.
    pub nominal_point_ned_m: [f64; 3],
    /// Burst axis position (north, east) for relative placement, m.
    pub axis_ne_m: [f64; 2],
    /// Time at closest approach, s.
    pub time_at_closest_approach_s: f64,
    /// Side crossed.
    pub crossing: Crossing,
    /// Lateral offset, m.
    pub lateral_offset_m: f64,
    /// Shaded window, s.
    pub window_s: [f64; 2],
    /// Warning time, s.
    pub warning_time_s: f64,
}

/// The resolved initial condition.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct Initial {
    /// Position, NED, m.
    pub position_ned_m: [f64; 3],
    /// Heading, rad.
    pub heading_rad: f64,
    /// The trim.
    pub trim: TrimResult,
}

/// A fully resolved scenario, SI.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Scenario {
    /// Name.
    pub name: String,
    /// Description.
    pub description: String,
    /// Where it came from (a path, or `embedded:NAME`).
    pub source: String,
    /// Aircraft file used.
    pub aircraft_file: String,
    /// The aircraft with its profile.
    pub aircraft: Aircraft,
    /// Episode length, s.
    pub duration_s: f64,
    /// Simulator configuration.
    pub sim: SimConfig,
    /// Control and record period, s.
    pub control_period_s: f64,
    /// Initial condition.
    pub initial: Initial,
    /// The flight before the warning and the runway.
    pub approach: ApproachPlan,
    /// Encounter.
    pub encounter: Encounter,
    /// Wind components.
    pub wind: Vec<ResolvedWind>,
    /// Randomisation ranges.
    pub randomize: Option<RandomizeFile>,
    /// Detector thresholds.
    pub detector: DetectorConfig,
    /// The raw file (for variations).
    pub file: ScenarioFile,
}

/// Variations applied to a raw scenario before resolution (suites and randomisation).
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct Overrides {
    /// Maximum downdraft of the first downburst, m/s.
    pub max_downdraft_mps: Option<f64>,
    /// Radius of the first downburst, m (its height scales with it, keeping Z/R).
    pub radius_m: Option<f64>,
    /// Lateral offset, m.
    pub lateral_offset_m: Option<f64>,
    /// Crossing side.
    pub crossing: Option<Crossing>,
    /// Encounter timing, s.
    pub time_at_closest_approach_s: Option<f64>,
    /// Add (or replace) Dryden turbulence with this W20, kt (0 removes it).
    pub turbulence_w20_kt: Option<f64>,
    /// Seed of the turbulence.
    pub turbulence_seed: Option<u64>,
    /// The approach mode.
    #[serde(default)]
    pub approach_mode: Option<ApproachMode>,
    /// Height at the warning, ft (replaces `initial.height_m`).
    #[serde(default)]
    pub warning_height_ft: Option<f64>,
    /// Issue 11 §3: model and sensor uncertainty.
    #[serde(default, skip_serializing_if = "UncertaintyOverrides::is_empty")]
    pub uncertainty: UncertaintyOverrides,
}

fn field_err(path: &Path, field: impl Into<String>, reason: impl Into<String>) -> ScenarioError {
    ScenarioError::Field {
        path: path.to_path_buf(),
        field: field.into(),
        reason: reason.into(),
    }
}

fn check(path: &Path, field: &str, value: f64, ok: bool, what: &str) -> Result<(), ScenarioError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(field_err(path, field, format!("{value} {what}")))
    }
}

/// The parameters the two analytic downbursts (Oseguera–Bowles, Vicroy) share, checked once.
struct BurstShape {
    radius_m: f64,
    max_outflow_mps: f64,
    outflow_height_m: f64,
    max_downdraft_mps: Option<f64>,
    fade_start_m: f64,
    fade_width_m: f64,
}

impl BurstShape {
    /// Range checks naming `wind[i].key`.
    fn check(&self, path: &Path, i: usize) -> Result<(), ScenarioError> {
        let f = |k: &str| format!("wind[{i}].{k}");
        for (key, v) in [
            ("radius_m", self.radius_m),
            ("max_outflow_mps", self.max_outflow_mps),
            ("outflow_height_m", self.outflow_height_m),
            ("fade_width_m", self.fade_width_m),
        ] {
            check(path, &f(key), v, v > 0.0, "must be positive")?;
        }
        check(
            path,
            &f("fade_start_m"),
            self.fade_start_m,
            self.fade_start_m > self.outflow_height_m,
            "must be above outflow_height_m",
        )?;
        if let Some(w) = self.max_downdraft_mps {
            check(
                path,
                &f("max_downdraft_mps"),
                w,
                w > 0.0,
                "must be positive",
            )?;
        }
        Ok(())
    }

    fn fade(&self) -> AloftFade {
        AloftFade::new(self.fade_start_m, self.fade_width_m)
    }
}

impl ScenarioFile {
    /// Parse TOML text strictly; `path` is used in messages.
    ///
    /// # Errors
    /// [`ScenarioError::Parse`] naming the key and line.
    pub fn parse(text: &str, path: &Path) -> Result<Self, ScenarioError> {
        toml::from_str(text).map_err(|e| ScenarioError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
    }

    /// Apply variations.
    pub fn apply(&mut self, o: &Overrides) {
        if let Some(m) = o.approach_mode {
            self.approach.get_or_insert_with(ApproachFile::default).mode = m;
        }
        if let Some(h) = o.warning_height_ft {
            self.encounter.warning_height_ft = Some(h);
            self.initial.height_m = None;
        }
        if let Some(c) = o.crossing {
            self.encounter.crossing = c;
        }
        if let Some(v) = o.lateral_offset_m {
            self.encounter.lateral_offset_m = v;
        }
        if let Some(v) = o.time_at_closest_approach_s {
            self.encounter.time_at_closest_approach_s = v;
        }
        if let Some(first) = self
            .wind
            .iter_mut()
            .find(|w| !matches!(w, WindFile::Dryden { .. } | WindFile::Steady { .. }))
        {
            match first {
                WindFile::VortexRing {
                    radius_m,
                    height_m,
                    core_radius_m,
                    max_downdraft_mps,
                    circulation_m2ps,
                    ..
                } => {
                    if let Some(r) = o.radius_m {
                        let k = r / *radius_m;
                        *radius_m = r;
                        *height_m *= k;
                        *core_radius_m *= k;
                        if let Some(g) = circulation_m2ps.as_mut() {
                            *g *= k;
                        }
                    }
                    if let Some(w) = o.max_downdraft_mps {
                        *max_downdraft_mps = Some(w);
                        *circulation_m2ps = None;
                    }
                }
                WindFile::OsegueraBowles {
                    radius_m,
                    max_downdraft_mps,
                    max_outflow_mps,
                    ..
                } => {
                    if let Some(r) = o.radius_m {
                        *radius_m = r;
                    }
                    if let Some(w) = o.max_downdraft_mps
                        && let Some(old) = max_downdraft_mps.replace(w)
                    {
                        *max_outflow_mps *= w / old;
                    }
                }
                WindFile::Vicroy {
                    radius_m,
                    max_downdraft_mps,
                    ..
                } => {
                    if let Some(r) = o.radius_m {
                        *radius_m = r;
                    }
                    if let Some(w) = o.max_downdraft_mps {
                        *max_downdraft_mps = Some(w);
                    }
                }
                WindFile::Dryden { .. } | WindFile::Steady { .. } => {}
            }
        }
        if let Some(w20) = o.turbulence_w20_kt {
            let seed = o.turbulence_seed.or_else(|| {
                self.wind.iter().find_map(|w| {
                    if let WindFile::Dryden { seed, .. } = w {
                        Some(*seed)
                    } else {
                        None
                    }
                })
            });
            self.wind.retain(|w| !matches!(w, WindFile::Dryden { .. }));
            if w20 > 0.0 {
                self.wind.push(WindFile::Dryden {
                    w20_kt: w20,
                    seed: seed.unwrap_or(1),
                });
            }
        } else if let Some(s) = o.turbulence_seed {
            for w in &mut self.wind {
                if let WindFile::Dryden { seed, .. } = w {
                    *seed = s;
                }
            }
        }
        o.uncertainty.apply(self);
    }
}

/// Find a scenario file: an existing path, `scenarios/NAME.toml` under the current directory,
/// or an embedded scenario. Returns the text and its source label.
///
/// # Errors
/// [`ScenarioError::NotFound`] or [`ScenarioError::Io`].
pub fn locate(name_or_path: &str) -> Result<(String, PathBuf), ScenarioError> {
    let direct = PathBuf::from(name_or_path);
    let in_dir = PathBuf::from("scenarios").join(format!("{name_or_path}.toml"));
    for p in [&direct, &in_dir] {
        if p.is_file() {
            let text = std::fs::read_to_string(p).map_err(|cause| ScenarioError::Io {
                path: p.clone(),
                cause,
            })?;
            return Ok((text, p.clone()));
        }
    }
    let stem = Path::new(name_or_path)
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or(name_or_path);
    if let Some((n, text)) = EMBEDDED
        .iter()
        .find(|(n, _)| *n == name_or_path || *n == stem)
    {
        return Ok((
            text.to_string(),
            PathBuf::from(format!("embedded:scenarios/{n}.toml")),
        ));
    }
    Err(ScenarioError::NotFound {
        name: name_or_path.to_string(),
        looked: format!("{}, {}", direct.display(), in_dir.display()),
        embedded: EMBEDDED
            .iter()
            .map(|(n, _)| *n)
            .collect::<Vec<_>>()
            .join(", "),
    })
}

/// Load and resolve a scenario by name or path.
///
/// # Errors
/// Any [`ScenarioError`].
pub fn load(name_or_path: &str) -> Result<Scenario, ScenarioError> {
    load_with(name_or_path, &Overrides::default())
}

/// Load, vary and resolve a scenario.
///
/// # Errors
/// Any [`ScenarioError`].
pub fn load_with(name_or_path: &str, overrides: &Overrides) -> Result<Scenario, ScenarioError> {
    let (text, path) = locate(name_or_path)?;
    let mut file = ScenarioFile::parse(&text, &path)?;
    file.apply(overrides);
    let sc = resolve(file, &path)?;
    if *overrides == Overrides::default() {
        check_sampleable(&sc.file, &path)?;
    }
    Ok(sc)
}

/// Every `[randomize]` range must be sampleable: the scenario resolves at each end of each
/// range and with each listed choice (checked when a scenario is loaded as itself, not for
/// every drawn or suite variation).
///
/// # Errors
/// [`ScenarioError::Field`] naming `randomize.KEY` and the end that fails.
fn check_sampleable(file: &ScenarioFile, path: &Path) -> Result<(), ScenarioError> {
    let Some(r) = &file.randomize else {
        return Ok(());
    };
    let mut trials: Vec<(&str, f64, Overrides)> = Vec::new();
    let mut push = |key: &'static str, range: &Option<[f64; 2]>, set: fn(&mut Overrides, f64)| {
        if let Some([a, b]) = *range {
            for v in [a, b] {
                let mut o = Overrides::default();
                set(&mut o, v);
                trials.push((key, v, o));
            }
        }
    };
    push("max_downdraft_mps", &r.max_downdraft_mps, |o, v| {
        o.max_downdraft_mps = Some(v)
    });
    push("radius_m", &r.radius_m, |o, v| o.radius_m = Some(v));
    push("lateral_offset_m", &r.lateral_offset_m, |o, v| {
        o.lateral_offset_m = Some(v)
    });
    push(
        "time_at_closest_approach_s",
        &r.time_at_closest_approach_s,
        |o, v| o.time_at_closest_approach_s = Some(v),
    );
    push("warning_height_ft", &r.warning_height_ft, |o, v| {
        o.warning_height_ft = Some(v)
    });
    push("turbulence_w20_kt", &r.turbulence_w20_kt, |o, v| {
        o.turbulence_w20_kt = Some(v)
    });
    for m in r.approach_mode.iter().flatten() {
        trials.push((
            "approach_mode",
            f64::NAN,
            Overrides {
                approach_mode: Some(*m),
                ..Default::default()
            },
        ));
    }
    for (key, v, o) in trials {
        let mut f = file.clone();
        f.apply(&o);
        if let Err(e) = resolve(f, path) {
            let at = if v.is_nan() {
                format!("{:?}", o.approach_mode.map(ApproachMode::as_str))
            } else {
                format!("{v}")
            };
            return Err(field_err(
                path,
                format!("randomize.{key}"),
                format!("cannot be sampled: at {at}: {e}"),
            ));
        }
    }
    Ok(())
}

/// The parsed aircraft files of [`resolve`], by the path they were read from and the profile,
/// with the text each was parsed from: a training run resolves its scenario once per episode
/// (every draw of `[randomize]`), and parsing the aircraft TOML was most of that. A hit needs the
/// same path, profile and text (the file is read every time, so an edited file is parsed again);
/// parsing is a pure function of the three, so a hit gives the very aircraft a parse would.
pub mod aircraft_cache {
    use crate::sim::aircraft::{Aircraft, AircraftError};
    use std::collections::HashMap;
    use std::path::{Path, PathBuf};
    use std::sync::Mutex;

    /// Entries kept at most (cleared when full: a process flies a few aircraft files).
    const MAX_ENTRIES: usize = 64;

    type Map = HashMap<(PathBuf, String), (String, Aircraft)>;
    static CACHE: Mutex<Option<Map>> = Mutex::new(None);

    fn lock() -> std::sync::MutexGuard<'static, Option<Map>> {
        // A panic elsewhere while holding the lock leaves a consistent map (inserts are whole).
        CACHE
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// [`Aircraft::from_toml`] of `text` (read from `path`) with `profile`, from the cache when
    /// the same text was parsed before with that path and profile.
    ///
    /// # Errors
    /// [`Aircraft::from_toml`]'s (errors are not cached).
    pub fn parse(text: &str, path: &Path, profile: &str) -> Result<Aircraft, AircraftError> {
        if BYPASS.with(std::cell::Cell::get) {
            return Aircraft::from_toml(text, path, profile);
        }
        let key = (path.to_path_buf(), profile.to_string());
        if let Some((t, ac)) = lock().as_ref().and_then(|m| m.get(&key))
            && t == text
        {
            return Ok(ac.clone());
        }
        let ac = Aircraft::from_toml(text, path, profile)?;
        let mut guard = lock();
        let m = guard.get_or_insert_with(HashMap::new);
        if m.len() >= MAX_ENTRIES {
            m.clear();
        }
        m.insert(key, (text.to_string(), ac.clone()));
        Ok(ac)
    }

    thread_local! {
        static BYPASS: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
    }

    /// Run `f` with the cache bypassed on this thread (every resolution parses afresh): the
    /// reference the cached path is checked against.
    pub fn bypassed<R>(f: impl FnOnce() -> R) -> R {
        let before = BYPASS.with(|b| b.replace(true));
        let r = f();
        BYPASS.with(|b| b.set(before));
        r
    }

    /// Forget every parsed file (the next resolution parses again).
    pub fn clear() {
        *lock() = None;
    }

    /// Number of cached files.
    pub fn len() -> usize {
        lock().as_ref().map_or(0, HashMap::len)
    }
}

fn load_aircraft(file: &ScenarioFile, path: &Path) -> Result<Aircraft, ScenarioError> {
    let wrap = |cause| ScenarioError::Aircraft {
        path: path.to_path_buf(),
        cause,
    };
    // Relative to the project root the scenario lives in, then the current directory, then
    // the embedded copy.
    let mut candidates = Vec::new();
    if let Some(root) = path.parent().and_then(Path::parent) {
        candidates.push(root.join(&file.aircraft));
    }
    candidates.push(PathBuf::from(&file.aircraft));
    let ac = if let Some(p) = candidates.iter().find(|p| p.is_file()) {
        let text = std::fs::read_to_string(p).map_err(|cause| {
            wrap(AircraftError::Io {
                path: p.clone(),
                cause,
            })
        })?;
        aircraft_cache::parse(&text, p, &file.profile).map_err(wrap)?
    } else if file.aircraft == B737_800_FILE {
        aircraft_cache::parse(
            crate::sim::aircraft::B737_800_TOML,
            Path::new(B737_800_FILE),
            &file.profile,
        )
        .map_err(wrap)?
    } else {
        return Err(field_err(
            path,
            "aircraft",
            format!("file `{}` not found", file.aircraft),
        ));
    };
    Ok(match file.mass_kg {
        Some(m) => {
            check(path, "mass_kg", m, m > 0.0, "must be positive")?;
            ac.with_mass(m)
        }
        None => ac,
    })
}

/// Resolve a parsed scenario (validate, trim, place the winds).
///
/// # Errors
/// Any [`ScenarioError`], naming the file and the field.
pub fn resolve(file: ScenarioFile, path: &Path) -> Result<Scenario, ScenarioError> {
    let loaded = load_aircraft(&file, path)?;
    let names = loaded.configuration_names().join(", ");
    let nominal_aircraft = loaded
        .with_configuration(&file.initial.configuration)
        .ok_or_else(|| {
            field_err(
                path,
                "initial.configuration",
                format!(
                    "`{}`: the aircraft file `{}` has no field `configurations.{}` (its configurations: {names})",
                    file.initial.configuration, file.aircraft, file.initial.configuration
                ),
            )
        })?;
    // Issue 11 §3: `[model]` applied to the configured aircraft; the airspeed keeps its multiple
    // of V_ref.
    let (aircraft, initial) = uncertainty::apply_model(&file, path, nominal_aircraft.clone())?;
    uncertainty::check_sensors(&file, path)?;
    check(
        path,
        "duration_s",
        file.duration_s,
        file.duration_s > 0.0 && file.duration_s <= 3600.0,
        "must be in (0, 3600] s",
    )?;
    let ini = &initial;
    for (k, v) in [
        ("initial.heading_deg", ini.heading_deg),
        ("initial.east_m", ini.east_m),
        ("initial.north_m", ini.north_m.unwrap_or(0.0)),
    ] {
        check(path, k, v, true, "must be finite")?;
    }
    check(
        path,
        "initial.field_elevation_m",
        ini.field_elevation_m,
        (-400.0..=4500.0).contains(&ini.field_elevation_m),
        "must be within -400..4500 m (the ISA troposphere model)",
    )?;
    let plan_file = file.approach.clone().unwrap_or_default();
    let has_plan = file.approach.is_some() || file.runway.is_some();
    let phase = plan_file.phase;
    let rf = file.runway.clone().unwrap_or_default();
    for (k, v) in [
        ("runway.threshold_north_m", rf.threshold_north_m),
        ("runway.threshold_east_m", rf.threshold_east_m),
        ("runway.heading_deg", rf.heading_deg.unwrap_or(0.0)),
    ] {
        check(path, k, v, true, "must be finite")?;
    }
    check(
        path,
        "runway.glideslope_deg",
        rf.glideslope_deg,
        rf.glideslope_deg >= 2.0 && rf.glideslope_deg <= 6.0,
        "must be in [2, 6] deg",
    )?;
    check(
        path,
        "runway.threshold_crossing_height_m",
        rf.threshold_crossing_height_m,
        (0.0..=40.0).contains(&rf.threshold_crossing_height_m),
        "must be in [0, 40] m",
    )?;
    check(
        path,
        "runway.length_m",
        rf.length_m,
        rf.length_m >= 500.0 && rf.length_m <= 6000.0,
        "must be in [500, 6000] m",
    )?;
    let runway = Runway {
        threshold_ne_m: [rf.threshold_north_m, rf.threshold_east_m],
        heading_rad: rf.heading_deg.unwrap_or(ini.heading_deg).to_radians(),
        glideslope_rad: rf.glideslope_deg.to_radians(),
        threshold_crossing_height_m: rf.threshold_crossing_height_m,
        length_m: rf.length_m,
    };
    if has_plan {
        let dpsi = crate::frames::wrap_pi(ini.heading_deg.to_radians() - runway.heading_rad);
        if dpsi.abs() > std::f64::consts::FRAC_PI_2 {
            return Err(field_err(
                path,
                "runway.heading_deg",
                format!(
                    "{:.1} deg: the aircraft (heading {:.1} deg) flies away from the runway direction; the runway is behind it",
                    runway.heading_rad.to_degrees(),
                    ini.heading_deg
                ),
            ));
        }
    }
    let speeds = approach::reference_speeds(&aircraft);
    let target_eas_mps = match plan_file.speed_eas_mps {
        Some(v) => {
            check(
                path,
                "approach.speed_eas_mps",
                v,
                v > speeds.v_sr_mps && v < 200.0,
                "must be above the 1-g stall speed and below 200 m/s",
            )?;
            v
        }
        None => match phase {
            Phase::Approach => speeds.v_app_mps,
            Phase::Takeoff => speeds.v_climb_mps,
        },
    };
    let approach_plan = ApproachPlan {
        mode: plan_file.mode,
        phase,
        runway,
        target_eas_mps,
        speeds,
    };
    if phase == Phase::Takeoff && ini.flight_path_angle_deg.is_some_and(|g| g < 0.0) {
        return Err(field_err(
            path,
            "initial.flight_path_angle_deg",
            "must not be negative on take-off (approach.phase = \"takeoff\")",
        ));
    }
    let warning_height_m = match (ini.height_m, file.encounter.warning_height_ft) {
        (Some(_), Some(_)) => {
            return Err(field_err(
                path,
                "encounter.warning_height_ft",
                "give either initial.height_m or encounter.warning_height_ft, not both",
            ));
        }
        (None, None) => {
            return Err(field_err(
                path,
                "initial.height_m",
                "missing: give initial.height_m or encounter.warning_height_ft",
            ));
        }
        (_, Some(ft)) => {
            check(
                path,
                "encounter.warning_height_ft",
                ft,
                (50.0..=5000.0).contains(&ft),
                "must be in [50, 5000] ft",
            )?;
            Some(crate::units::ft_to_m(ft))
        }
        (Some(_), None) => None,
    };
    let stab = ini.stabilizer_units.unwrap_or(aircraft.stabilizer.units);
    check(
        path,
        "initial.stabilizer_units",
        stab,
        stab >= aircraft.stabilizer.min_units && stab <= aircraft.stabilizer.max_units,
        "outside the stabiliser range",
    )?;
    let trim_err = |cause| ScenarioError::Trim {
        path: path.to_path_buf(),
        cause,
    };
    // Height, airspeed and path angle depend on each other when the warning height places the
    // start (the path descends or climbs to it) and the speed is an EAS: a few fixed-point
    // passes (each changes the height by a fraction of a metre).
    let tas_of = |h: f64| -> Option<f64> {
        ini.airspeed_mps.or_else(|| {
            has_plan.then(|| {
                let atm = crate::sim::atmosphere::isa(h + ini.field_elevation_m);
                target_eas_mps / atm.sigma().sqrt()
            })
        })
    };
    let mut h0 = ini.height_m.or(warning_height_m).unwrap_or(0.0);
    let mut trim = None;
    for _pass in 0..if warning_height_m.is_some() { 3 } else { 1 } {
        check(
            path,
            if warning_height_m.is_some() {
                "encounter.warning_height_ft"
            } else {
                "initial.height_m"
            },
            h0,
            h0 > 0.0,
            if warning_height_m.is_some() {
                "puts the start at or below the ground (a take-off warning this low needs an earlier warning_time_s)"
            } else {
                "must be positive (above the runway)"
            },
        )?;
        let v = tas_of(h0).ok_or_else(|| {
            field_err(
                path,
                "initial.airspeed_mps",
                "missing (needed without a [runway] or [approach])",
            )
        })?;
        check(
            path,
            "initial.airspeed_mps",
            v,
            v > 20.0 && v < 200.0,
            "must be in (20, 200) m/s",
        )?;
        let cond = |gamma_rad: f64| TrimCondition {
            airspeed_mps: v,
            flight_path_angle_rad: gamma_rad,
            height_m: h0,
            field_elevation_m: ini.field_elevation_m,
            stabilizer_units: stab,
            unknown: TrimUnknown::Elevator,
        };
        let t = match (ini.flight_path_angle_deg, phase, has_plan) {
            (Some(g), _, _) => {
                check(
                    path,
                    "initial.flight_path_angle_deg",
                    g,
                    g.abs() < 20.0,
                    "must be within ±20 deg",
                )?;
                trim::trim(&aircraft, &cond(g.to_radians())).map_err(trim_err)?
            }
            (None, Phase::Approach, true) => {
                trim::trim(&aircraft, &cond(-runway.glideslope_rad)).map_err(trim_err)?
            }
            (None, Phase::Takeoff, _) => climb_trim(&aircraft, &cond(0.0)).map_err(trim_err)?,
            (None, Phase::Approach, false) => {
                return Err(field_err(
                    path,
                    "initial.flight_path_angle_deg",
                    "missing (needed without a [runway] or [approach])",
                ));
            }
        };
        if let Some(hw) = warning_height_m {
            h0 = hw - v * t.flight_path_angle_rad.sin() * file.encounter.warning_time_s;
        }
        trim = Some(t);
    }
    let trim = trim.expect("at least one pass");
    check(
        path,
        "outcome.crash_height_m",
        file.outcome.crash_height_m,
        file.outcome.crash_height_m >= 0.0 && file.outcome.crash_height_m < h0,
        "must be in [0, initial.height_m)",
    )?;
    let s = &file.sim;
    check(
        path,
        "sim.physics_hz",
        s.physics_hz,
        s.physics_hz >= 10.0 && s.physics_hz <= 10_000.0,
        "must be in [10, 10000] Hz",
    )?;
    check(
        path,
        "sim.control_hz",
        s.control_hz,
        s.control_hz > 0.0 && s.control_hz <= s.physics_hz,
        "must be in (0, physics_hz]",
    )?;
    let ratio = s.physics_hz / s.control_hz;
    if (ratio - ratio.round()).abs() > 1e-9 {
        return Err(field_err(
            path,
            "sim.control_hz",
            format!("physics_hz / control_hz = {ratio} must be an integer"),
        ));
    }
    let gamma = trim.flight_path_angle_rad;
    let heading = ini.heading_deg.to_radians();
    let (north0, east0) = match (ini.north_m, has_plan, phase) {
        (Some(n), _, _) => (n, ini.east_m),
        (None, false, _) => {
            // Default start: on the extended approach path through the threshold, behind it
            // along the heading.
            let back_m = if gamma < -1e-6 {
                h0 / gamma.abs().tan()
            } else {
                0.0
            };
            (-back_m * heading.cos(), ini.east_m - back_m * heading.sin())
        }
        (None, true, Phase::Approach) => {
            let p = runway.point_ned_m(runway.along_at_glidepath_height_m(h0));
            (p.x, p.y + ini.east_m)
        }
        (None, true, Phase::Takeoff) => {
            let along =
                runway.length_m + (h0 - approach::TAKEOFF_SCREEN_HEIGHT_M) / gamma.max(1e-3).tan();
            let p = runway.point_ned_m(along);
            (p.x, p.y + ini.east_m)
        }
    };
    let p0 = Vector3::new(north0, east0, -h0);
    if has_plan && phase == Phase::Approach {
        check_approach_start(path, &runway, &p0, gamma, approach_plan.mode)?;
    }

    let e = &file.encounter;
    check(
        path,
        "encounter.time_at_closest_approach_s",
        e.time_at_closest_approach_s,
        e.time_at_closest_approach_s >= 0.0,
        "must be non-negative",
    )?;
    check(
        path,
        "encounter.lateral_offset_m",
        e.lateral_offset_m,
        e.lateral_offset_m >= 0.0,
        "must be non-negative (the side is `crossing`)",
    )?;
    check(
        path,
        "encounter.window_end_s",
        e.window_end_s,
        e.window_end_s >= e.window_start_s,
        "must not precede window_start_s",
    )?;
    check(
        path,
        "encounter.warning_time_s",
        e.warning_time_s,
        e.warning_time_s >= 0.0,
        "must be non-negative",
    )?;
    let track = Vector3::new(heading.cos(), heading.sin(), 0.0);
    let right = Vector3::new(-heading.sin(), heading.cos(), 0.0);
    let ground_speed = trim.airspeed_mps * gamma.cos();
    let nominal = p0
        + track * (ground_speed * e.time_at_closest_approach_s)
        + Vector3::new(
            0.0,
            0.0,
            -trim.airspeed_mps * gamma.sin() * e.time_at_closest_approach_s,
        );
    let side = match e.crossing {
        Crossing::Right => -1.0,
        Crossing::Left => 1.0,
        Crossing::Centre => 0.0,
    };
    let axis = nominal + right * (side * e.lateral_offset_m);
    let encounter = Encounter {
        nominal_point_ned_m: [nominal.x, nominal.y, nominal.z],
        axis_ne_m: [axis.x, axis.y],
        time_at_closest_approach_s: e.time_at_closest_approach_s,
        crossing: e.crossing,
        lateral_offset_m: e.lateral_offset_m,
        window_s: [e.window_start_s, e.window_end_s],
        warning_time_s: e.warning_time_s,
    };
    let place = |i: usize, pl: &PlacementFile| -> Result<(f64, f64), ScenarioError> {
        match (pl.north_m, pl.east_m) {
            (Some(n), Some(e)) if n.is_finite() && e.is_finite() => Ok((n, e)),
            (Some(_), Some(_)) => Err(field_err(
                path,
                format!("wind[{i}].placement"),
                "north_m and east_m must be finite",
            )),
            (None, None)
                if !(pl.along_track_offset_m.is_finite() && pl.right_offset_m.is_finite()) =>
            {
                Err(field_err(
                    path,
                    format!("wind[{i}].placement"),
                    "offsets must be finite",
                ))
            }
            (None, None) => {
                let p = axis + track * pl.along_track_offset_m + right * pl.right_offset_m;
                Ok((p.x, p.y))
            }
            _ => Err(field_err(
                path,
                format!("wind[{i}].placement"),
                "give both north_m and east_m, or neither",
            )),
        }
    };
    let mut wind = Vec::new();
    for (i, w) in file.wind.iter().enumerate() {
        let f = |k: &str| format!("wind[{i}].{k}");
        wind.push(match w {
            WindFile::VortexRing {
                radius_m,
                height_m,
                core_radius_m,
                max_downdraft_mps,
                circulation_m2ps,
                kernel,
                ground_image,
                placement,
            } => {
                check(
                    path,
                    &f("radius_m"),
                    *radius_m,
                    *radius_m > 0.0,
                    "must be positive",
                )?;
                check(
                    path,
                    &f("height_m"),
                    *height_m,
                    *height_m > 0.0,
                    "must be positive",
                )?;
                check(
                    path,
                    &f("core_radius_m"),
                    *core_radius_m,
                    *core_radius_m >= 0.0 && *core_radius_m < *radius_m,
                    "must be in [0, radius_m)",
                )?;
                let core = if *core_radius_m > 0.0 {
                    Core::PsiRankine {
                        radius_m: *core_radius_m,
                    }
                } else {
                    Core::None
                };
                let (n, e) = place(i, placement)?;
                let mut ring = VortexRing::new(*radius_m, *height_m, 1.0, *kernel, core)
                    .with_ground_image(*ground_image)
                    .at(n, e);
                match (max_downdraft_mps, circulation_m2ps) {
                    (Some(w), None) => {
                        check(
                            path,
                            &f("max_downdraft_mps"),
                            *w,
                            *w > 0.0,
                            "must be positive",
                        )?;
                        ring.scale_to_max_downdraft(*w).map_err(|er| {
                            field_err(path, f("max_downdraft_mps"), er.to_string())
                        })?;
                    }
                    (None, Some(g)) => {
                        check(path, &f("circulation_m2ps"), *g, true, "must be finite")?;
                        ring.circulation_m2_per_s = *g;
                    }
                    _ => {
                        return Err(field_err(
                            path,
                            f("max_downdraft_mps"),
                            "give exactly one of max_downdraft_mps and circulation_m2ps",
                        ));
                    }
                }
                let (wmax, zmax) = ring.axis_max_downdraft();
                ResolvedWind::VortexRing {
                    ring,
                    max_axis_downdraft_mps: wmax,
                    max_axis_downdraft_height_m: zmax,
                }
            }
            WindFile::OsegueraBowles {
                radius_m,
                max_outflow_mps,
                outflow_height_m,
                max_downdraft_mps,
                fade_start_m,
                fade_width_m,
                placement,
            } => {
                let shape = BurstShape {
                    radius_m: *radius_m,
                    max_outflow_mps: *max_outflow_mps,
                    outflow_height_m: *outflow_height_m,
                    max_downdraft_mps: *max_downdraft_mps,
                    fade_start_m: *fade_start_m,
                    fade_width_m: *fade_width_m,
                };
                shape.check(path, i)?;
                let (n, e) = place(i, placement)?;
                let mut model = OsegueraBowles::from_peak_outflow(
                    *max_outflow_mps,
                    *radius_m,
                    *outflow_height_m,
                )
                .with_axis(n, e)
                .with_fade(Some(shape.fade()));
                if let Some(w) = max_downdraft_mps {
                    model = model.with_max_downdraft_below_fade(*w);
                }
                ResolvedWind::OsegueraBowles { model }
            }
            WindFile::Vicroy {
                radius_m,
                max_outflow_mps,
                outflow_height_m,
                shape_alpha,
                max_downdraft_mps,
                fade_start_m,
                fade_width_m,
                placement,
            } => {
                let shape = BurstShape {
                    radius_m: *radius_m,
                    max_outflow_mps: *max_outflow_mps,
                    outflow_height_m: *outflow_height_m,
                    max_downdraft_mps: *max_downdraft_mps,
                    fade_start_m: *fade_start_m,
                    fade_width_m: *fade_width_m,
                };
                shape.check(path, i)?;
                check(
                    path,
                    &f("shape_alpha"),
                    *shape_alpha,
                    *shape_alpha >= 1.0,
                    "must be at least 1 (below 1 the field gradient is infinite on the axis)",
                )?;
                let (n, e) = place(i, placement)?;
                let mut model = Vicroy::from_peak_outflow(
                    *max_outflow_mps,
                    *radius_m,
                    *outflow_height_m,
                    *shape_alpha,
                )
                .with_axis(n, e)
                .with_fade(Some(shape.fade()));
                if let Some(w) = max_downdraft_mps {
                    model = model.with_max_downdraft_below_fade(*w);
                }
                ResolvedWind::Vicroy { model }
            }
            WindFile::Dryden { w20_kt, seed } => {
                check(
                    path,
                    &f("w20_kt"),
                    *w20_kt,
                    *w20_kt >= 0.0 && *w20_kt <= 100.0,
                    "must be in [0, 100] kt",
                )?;
                ResolvedWind::Dryden {
                    w20_mps: crate::units::kt_to_mps(*w20_kt),
                    seed: *seed,
                }
            }
            WindFile::Steady { w20_kt, from_deg } => {
                check(
                    path,
                    &f("w20_kt"),
                    *w20_kt,
                    *w20_kt >= 0.0 && *w20_kt <= 100.0,
                    "must be in [0, 100] kt",
                )?;
                check(path, &f("from_deg"), *from_deg, true, "must be finite")?;
                ResolvedWind::Steady {
                    model: LogProfileWind::category_c(*w20_kt, *from_deg),
                }
            }
        });
    }
    if let Some(r) = &file.randomize {
        let pair = |k: &str, v: &Option<[f64; 2]>, min_ok: f64| -> Result<(), ScenarioError> {
            if let Some([a, b]) = v
                && !(a.is_finite() && b.is_finite() && a <= b && *a >= min_ok)
            {
                return Err(field_err(
                    path,
                    format!("randomize.{k}"),
                    format!("[{a}, {b}] must be an ordered range with min ≥ {min_ok}"),
                ));
            }
            Ok(())
        };
        pair("max_downdraft_mps", &r.max_downdraft_mps, 0.0)?;
        pair("radius_m", &r.radius_m, 1.0)?;
        pair("lateral_offset_m", &r.lateral_offset_m, 0.0)?;
        pair(
            "time_at_closest_approach_s",
            &r.time_at_closest_approach_s,
            0.0,
        )?;
        if matches!(&r.crossing, Some(v) if v.is_empty()) {
            return Err(field_err(path, "randomize.crossing", "must not be empty"));
        }
        pair("warning_height_ft", &r.warning_height_ft, 50.0)?;
        pair("turbulence_w20_kt", &r.turbulence_w20_kt, 0.0)?;
        if matches!(&r.approach_mode, Some(v) if v.is_empty()) {
            return Err(field_err(
                path,
                "randomize.approach_mode",
                "must not be empty",
            ));
        }
        uncertainty::check_randomize(&file, r, path, &nominal_aircraft)?;
    }
    let d = &file.detector;
    for (k, v, ok) in [
        (
            "detector.airspeed_rate_below_mps2",
            d.airspeed_rate_below_mps2,
            d.airspeed_rate_below_mps2 < 0.0,
        ),
        (
            "detector.energy_trigger_height_below_m",
            d.energy_trigger_height_below_m,
            d.energy_trigger_height_below_m > 0.0,
        ),
        (
            "detector.f_mean_at_least",
            d.f_mean_at_least,
            d.f_mean_at_least > 0.0,
        ),
        (
            "detector.f_instant_at_least",
            d.f_instant_at_least,
            d.f_instant_at_least > 0.0,
        ),
        (
            "detector.f_instant_hold_s",
            d.f_instant_hold_s,
            d.f_instant_hold_s >= 0.0,
        ),
        (
            "detector.armed_below_m",
            d.armed_below_m,
            d.armed_below_m > 0.0,
        ),
        (
            "detector.clear_after_s",
            d.clear_after_s,
            d.clear_after_s >= 0.0,
        ),
    ] {
        check(
            path,
            k,
            v,
            ok,
            "is out of range (rates negative, thresholds positive, times non-negative)",
        )?;
    }
    let rules = OutcomeRules {
        crash_height_m: file.outcome.crash_height_m,
        stall_alpha_rad: file
            .outcome
            .stall_alpha_deg
            .map(f64::to_radians)
            .unwrap_or(aircraft.profile.stall_alpha_rad),
        terminate_on_stall: file.outcome.terminate_on_stall,
    };
    check(
        path,
        "outcome.stall_alpha_deg",
        rules.stall_alpha_rad.to_degrees(),
        rules.stall_alpha_rad > 0.0 && rules.stall_alpha_rad < 0.7,
        "must be in (0, 40) deg",
    )?;
    let mut sim = SimConfig::for_aircraft(&aircraft);
    sim.dt_s = 1.0 / s.physics_hz;
    sim.form = s.eom_form;
    sim.field_elevation_m = ini.field_elevation_m;
    sim.rules = rules;
    Ok(Scenario {
        name: file.name.clone(),
        description: file.description.clone(),
        source: path.display().to_string(),
        aircraft_file: file.aircraft.clone(),
        aircraft,
        duration_s: file.duration_s,
        sim,
        control_period_s: 1.0 / s.control_hz,
        initial: Initial {
            position_ned_m: [p0.x, p0.y, p0.z],
            heading_rad: heading,
            trim,
        },
        approach: approach_plan,
        encounter,
        wind,
        randomize: file.randomize.clone(),
        detector: file.detector,
        file,
    })
}

/// The steady climb with the throttle at its maximum (take-off thrust) at `cond`'s airspeed and
/// height: the path angle solved by a secant on the trim throttle (the trim reports the throttle
/// it needs even beyond the lever's range).
fn climb_trim(ac: &Aircraft, cond: &TrimCondition) -> Result<TrimResult, TrimError> {
    let max = ac.profile.throttle_max;
    let throttle_at = |g: f64| -> Result<(f64, Option<TrimResult>), TrimError> {
        let c = TrimCondition {
            flight_path_angle_rad: g,
            ..*cond
        };
        match trim::trim(ac, &c) {
            Ok(t) => Ok((t.throttle, Some(t))),
            Err(TrimError::OutOfRange {
                what: "throttle",
                value,
                ..
            }) => Ok((value, None)),
            Err(e) => Err(e),
        }
    };
    let (mut g0, mut g1) = (0.0, 0.1);
    let (mut f0, _) = throttle_at(g0)?;
    f0 -= max;
    for _ in 0..30 {
        let (f1, t1) = throttle_at(g1)?;
        let f1 = f1 - max;
        if f1.abs() < 1e-10
            && let Some(t) = t1
        {
            return Ok(t);
        }
        let g2 = if (f1 - f0).abs() > 1e-15 {
            g1 - f1 * (g1 - g0) / (f1 - f0)
        } else {
            g1
        };
        (g0, f0, g1) = (g1, f1, g2.clamp(-0.3, 0.5));
    }
    // The lever at its stop: a final trim at the converged angle just inside the range.
    let c = TrimCondition {
        flight_path_angle_rad: g1 - 1e-9,
        ..*cond
    };
    trim::trim(ac, &c)
}

/// An approach start the autopilot can fly: the glidepath must be intercepted before the
/// threshold (ILS glideslope coverage: 0.45 to 1.75 times the glideslope angle, ICAO Annex 10).
fn check_approach_start(
    path: &Path,
    runway: &Runway,
    p0: &Vector3<f64>,
    gamma_rad: f64,
    mode: ApproachMode,
) -> Result<(), ScenarioError> {
    let along = runway.along_m(p0);
    if along >= 0.0 {
        return Err(field_err(
            path,
            "initial.north_m",
            format!(
                "the start is {along:.0} m past the runway threshold: the runway is behind the aircraft"
            ),
        ));
    }
    if mode == ApproachMode::TrimHeld {
        return Ok(());
    }
    let h0 = -p0.z;
    let e0 = h0 - runway.glidepath_height_m(along);
    // Height error along the nominal path: e(x) = e0 + (x − x0)(tan γ + tan γ_gs).
    let slope = gamma_rad.tan() + runway.glideslope_rad.tan();
    let elevation = h0.atan2(runway.gpip_along_m() - along);
    let covered =
        (0.45 * runway.glideslope_rad..=1.75 * runway.glideslope_rad).contains(&elevation);
    let intercept_along = if e0.abs() < 1.0 {
        Some(along)
    } else if slope.abs() > 1e-9 {
        Some(along - e0 / slope).filter(|&x| x >= along && x < 0.0)
    } else {
        None
    };
    if !covered && intercept_along.is_none() {
        return Err(field_err(
            path,
            "initial.height_m",
            format!(
                "the glideslope is never intercepted: the start is {e0:.0} m {} the glidepath, outside the ILS coverage ({:.2} deg seen from the glidepath origin; coverage {:.2}..{:.2} deg), and the nominal path does not meet the glidepath before the threshold",
                if e0 > 0.0 { "above" } else { "below" },
                elevation.to_degrees(),
                0.45 * runway.glideslope_rad.to_degrees(),
                1.75 * runway.glideslope_rad.to_degrees()
            ),
        ));
    }
    Ok(())
}

impl Scenario {
    /// Build the wind field (components summed in file order; turbulence seeded from the file,
    /// or from `seed_override` mixed per component).
    pub fn wind_field(&self, seed_override: Option<u64>) -> WindSum {
        let comps: Vec<Box<dyn WindField>> = self
            .wind
            .iter()
            .enumerate()
            .map(|(i, w)| -> Box<dyn WindField> {
                match w {
                    ResolvedWind::VortexRing { ring, .. } => Box::new(*ring),
                    ResolvedWind::OsegueraBowles { model } => Box::new(*model),
                    ResolvedWind::Vicroy { model } => Box::new(*model),
                    ResolvedWind::Dryden { w20_mps, seed } => Box::new(Dryden::new(
                        *w20_mps,
                        seed_override
                            .map_or(*seed, |o| crate::wind::mix_seed(o.wrapping_add(i as u64))),
                    )),
                    ResolvedWind::Steady { model } => Box::new(*model),
                }
            })
            .collect();
        WindSum::new(comps)
    }

    /// A simulator at the scenario's trimmed initial condition.
    pub fn simulator(&self, wind: &dyn WindField) -> Simulator {
        let p = Vector3::from(self.initial.position_ned_m);
        Simulator::from_trim(
            self.aircraft.clone(),
            self.sim,
            &self.initial.trim,
            p,
            self.initial.heading_rad,
            wind,
        )
    }

    /// A variation of this scenario drawn from its `[randomize]` ranges with an explicit seed
    /// (the same seed gives the same scenario). Without ranges, a copy. Turbulence is re-seeded
    /// from the same draw.
    ///
    /// # Errors
    /// A resolution error of the drawn variation.
    pub fn sample(&self, seed: u64) -> Result<Scenario, ScenarioError> {
        let Some(o) = self.draw(seed) else {
            return Ok(self.clone());
        };
        let mut file = self.file.clone();
        file.apply(&o);
        resolve(file, Path::new(&self.source))
    }

    /// The variation [`Scenario::sample`] applies for `seed` (`None` without `[randomize]`).
    pub fn draw(&self, seed: u64) -> Option<Overrides> {
        let r = self.randomize.as_ref()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        fn draw(rng: &mut ChaCha8Rng, range: &Option<[f64; 2]>) -> Option<f64> {
            range.map(|[a, b]| if b > a { rng.random_range(a..=b) } else { a })
        }
        let mut o = Overrides {
            max_downdraft_mps: draw(&mut rng, &r.max_downdraft_mps),
            radius_m: draw(&mut rng, &r.radius_m),
            lateral_offset_m: draw(&mut rng, &r.lateral_offset_m),
            time_at_closest_approach_s: draw(&mut rng, &r.time_at_closest_approach_s),
            ..Default::default()
        };
        if let Some(sides) = &r.crossing {
            o.crossing = Some(sides[rng.random_range(0..sides.len())]);
        }
        o.turbulence_seed = Some(rng.random());
        // Axes added after the first ones draw after them, so older scenarios keep their draws.
        o.warning_height_ft = draw(&mut rng, &r.warning_height_ft);
        if let Some(modes) = &r.approach_mode {
            o.approach_mode = Some(modes[rng.random_range(0..modes.len())]);
        }
        o.turbulence_w20_kt = draw(&mut rng, &r.turbulence_w20_kt);
        o.uncertainty = uncertainty::draw(r, seed);
        Some(o)
    }
}

// ------------------------------------------------------------------------------------------------
// Suites
// ------------------------------------------------------------------------------------------------

/// `[grid]` of a suite: every combination is one scenario.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct GridFile {
    /// Maximum downdrafts, m/s.
    #[serde(default)]
    pub max_downdraft_mps: Vec<f64>,
    /// Ring radii, m.
    #[serde(default)]
    pub radius_m: Vec<f64>,
    /// Lateral offsets, m.
    #[serde(default)]
    pub lateral_offset_m: Vec<f64>,
    /// Crossing sides.
    #[serde(default)]
    pub crossing: Vec<Crossing>,
    /// Turbulence W20 values, kt (0 = none).
    #[serde(default)]
    pub turbulence_w20_kt: Vec<f64>,
    /// Approach modes (case id part: the mode's name).
    #[serde(default)]
    pub approach_mode: Vec<ApproachMode>,
    /// Heights at the warning, ft (case id part `hNNNft`).
    #[serde(default)]
    pub warning_height_ft: Vec<f64>,
    // --- issue 11 §3: model and sensor uncertainty (scenario/uncertainty.rs) ---
    /// Landing masses, kg.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub mass_kg: Vec<f64>,
    /// CG shifts, fraction of the MAC, aft positive.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub cg_shift_mac: Vec<f64>,
    /// Factors on CLα.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub cl_alpha_scale: Vec<f64>,
    /// Factors on Cmα.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub cm_alpha_scale: Vec<f64>,
    /// Factors on Cmq.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub cm_q_scale: Vec<f64>,
    /// Factors on CD0.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub cd0_scale: Vec<f64>,
    /// Factors on the maximum thrust.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub thrust_scale: Vec<f64>,
    /// Engine time constants, s.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub engine_time_constant_s: Vec<f64>,
    /// Factors on the surface rate limits.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub actuator_rate_scale: Vec<f64>,
    /// Sensor models.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub sensors: Vec<crate::contract::sensing::SensorMode>,
    /// Sensor latencies, s.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub sensor_latency_s: Vec<f64>,
    /// Sensor noise scales.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub sensor_noise_scale: Vec<f64>,
}

/// A suite file: a base scenario and a grid of variations, or several parts (`[[part]]`), each
/// with its own base, grid and seeds (an operational suite mixes approach and take-off bases and
/// burst models). A part's `[part.randomize]` (or its base's `[randomize]`) and `weight` make the
/// suite a training distribution too ([`TrainingMixture`]).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SuiteFile {
    /// Name.
    pub name: String,
    /// Description.
    pub description: String,
    /// Base scenario (name or path); empty when the suite has parts.
    #[serde(default)]
    pub base: String,
    /// Turbulence seeds: each turbulent grid point is run once per seed.
    #[serde(default)]
    pub seeds: Vec<u64>,
    /// The grid.
    #[serde(default)]
    pub grid: GridFile,
    /// The parts (`[[part]]`), instead of `base` and `grid`.
    #[serde(default, rename = "part", skip_serializing_if = "Vec::is_empty")]
    pub parts: Vec<SuitePart>,
    /// Where `base` was found relative to the suite file (set by [`load_suite`]).
    #[serde(skip)]
    pub base_location: Option<String>,
}

/// One part of a suite: a base scenario with its grid (evaluation) and its draw (training).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SuitePart {
    /// Short name, the first part of each of its case ids (letters, digits and `-`).
    pub name: String,
    /// Base scenario (name or path, relative to the suite file).
    pub base: String,
    /// Turbulence seeds of the grid.
    #[serde(default)]
    pub seeds: Vec<u64>,
    /// The grid (empty: the base as written, one case).
    #[serde(default)]
    pub grid: GridFile,
    /// Share of the training episodes drawn from this part (relative; default 1).
    #[serde(default = "default_weight")]
    pub weight: f64,
    /// The training draw (replaces the base's `[randomize]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub randomize: Option<RandomizeFile>,
    /// Where `base` was found relative to the suite file (set by [`load_suite`]).
    #[serde(skip)]
    pub base_location: Option<String>,
}

fn default_weight() -> f64 {
    1.0
}

impl SuitePart {
    /// The name or path to load the base scenario from.
    pub fn scenario_ref(&self) -> &str {
        self.base_location.as_deref().unwrap_or(&self.base)
    }
}

/// One member of an expanded suite.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct SuiteCase {
    /// A readable, unique identifier (`ww22_r600_off300_right_t15_s2`).
    pub id: String,
    /// The base scenario.
    pub base: String,
    /// The variation.
    pub overrides: Overrides,
    /// The base's location resolved relative to the suite file (`None`: `base` as given).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub location: Option<String>,
}

impl SuiteCase {
    /// The name or path to load the base scenario from.
    pub fn scenario_ref(&self) -> &str {
        self.location.as_deref().unwrap_or(&self.base)
    }
}

/// Load a suite by path or embedded name.
///
/// # Errors
/// [`ScenarioError`] naming the suite file and field.
pub fn load_suite(name_or_path: &str) -> Result<(SuiteFile, PathBuf), ScenarioError> {
    let p = PathBuf::from(name_or_path);
    let (text, path) = if p.is_file() {
        (
            std::fs::read_to_string(&p).map_err(|cause| ScenarioError::Io {
                path: p.clone(),
                cause,
            })?,
            p,
        )
    } else {
        let stem = p
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or(name_or_path);
        let (n, t) = EMBEDDED_SUITES
            .iter()
            .find(|(n, _)| *n == stem)
            .ok_or_else(|| ScenarioError::NotFound {
                name: name_or_path.to_string(),
                looked: p.display().to_string(),
                embedded: EMBEDDED_SUITES
                    .iter()
                    .map(|(n, _)| *n)
                    .collect::<Vec<_>>()
                    .join(", "),
            })?;
        (
            t.to_string(),
            PathBuf::from(format!("embedded:scenarios/suites/{n}.toml")),
        )
    };
    let mut suite: SuiteFile = toml::from_str(&text).map_err(|e| ScenarioError::Parse {
        path: path.clone(),
        message: e.to_string(),
    })?;
    match (suite.base.is_empty(), suite.parts.is_empty()) {
        (true, true) => {
            return Err(field_err(
                &path,
                "base",
                "missing: a suite needs `base` (with `[grid]`) or `[[part]]` entries",
            ));
        }
        (false, false) => {
            return Err(field_err(
                &path,
                "part",
                "a suite has either `base` and `[grid]` or `[[part]]` entries, not both",
            ));
        }
        _ => {}
    }
    if !suite.base.is_empty() && path.is_file() {
        suite.base_location = Some(resolve_in_suite(&path, &suite.base)?);
    }
    check_grid(&path, "grid", &suite.grid)?;
    let mut names: Vec<&str> = Vec::new();
    for (i, part) in suite.parts.iter_mut().enumerate() {
        let f = |k: &str| format!("part[{i}].{k}");
        if part.name.is_empty()
            || !part
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-')
        {
            return Err(field_err(
                &path,
                f("name"),
                format!("`{}`: use letters, digits and `-` only", part.name),
            ));
        }
        check(
            &path,
            &f("weight"),
            part.weight,
            part.weight > 0.0,
            "must be positive",
        )?;
        check_grid(&path, &f("grid"), &part.grid)?;
        if path.is_file() {
            part.base_location = Some(
                resolve_in_suite(&path, &part.base)
                    .map_err(|e| rename_field(e, "base", &f("base")))?,
            );
        }
    }
    for (i, part) in suite.parts.iter().enumerate() {
        if names.contains(&part.name.as_str()) {
            return Err(field_err(
                &path,
                format!("part[{i}].name"),
                format!("`{}` names two parts", part.name),
            ));
        }
        names.push(&part.name);
    }
    Ok((suite, path))
}

fn check_grid(path: &Path, prefix: &str, grid: &GridFile) -> Result<(), ScenarioError> {
    for (i, &h) in grid.warning_height_ft.iter().enumerate() {
        check(
            path,
            &format!("{prefix}.warning_height_ft[{i}]"),
            h,
            (50.0..=5000.0).contains(&h),
            "must be in [50, 5000] ft",
        )?;
    }
    Ok(())
}

/// A suite read as a training distribution: each part's base scenario with its draw
/// (`[part.randomize]`, else the base's own `[randomize]`), picked by weight from the episode seed.
#[derive(Debug, Clone)]
pub struct TrainingMixture {
    /// The suite's name.
    pub name: String,
    /// Where it came from.
    pub source: String,
    /// The parts: name, scenario (with its draw), weight.
    pub parts: Vec<(String, Scenario, f64)>,
}

/// Load a suite as a training distribution. A suite without parts is one part (its base with the
/// base's `[randomize]`).
///
/// # Errors
/// [`ScenarioError`] naming the suite file and `part[i].…` (a part with no draw at all, a
/// `[part.randomize]` that cannot be sampled).
pub fn load_training_mixture(name_or_path: &str) -> Result<TrainingMixture, ScenarioError> {
    let (suite, path) = load_suite(name_or_path)?;
    let mut parts = Vec::new();
    let listed: Vec<SuitePart> = if suite.parts.is_empty() {
        vec![SuitePart {
            name: suite.name.clone(),
            base: suite.base.clone(),
            seeds: Vec::new(),
            grid: GridFile::default(),
            weight: 1.0,
            randomize: None,
            base_location: suite.base_location.clone(),
        }]
    } else {
        suite.parts.clone()
    };
    for (i, p) in listed.iter().enumerate() {
        let mut sc = load(p.scenario_ref())?;
        if let Some(r) = &p.randomize {
            let mut f = sc.file.clone();
            f.randomize = Some(r.clone());
            let src = PathBuf::from(&sc.source);
            sc = resolve(f.clone(), &src)
                .and_then(|s| check_sampleable(&f, &src).map(|()| s))
                .map_err(|e| field_err(&path, format!("part[{i}].randomize"), format!("{e}")))?;
        }
        if sc.randomize.is_none() {
            return Err(field_err(
                &path,
                format!("part[{i}].randomize"),
                format!(
                    "part `{}`: neither the part nor its base `{}` has a [randomize] draw",
                    p.name, p.base
                ),
            ));
        }
        parts.push((p.name.clone(), sc, p.weight));
    }
    Ok(TrainingMixture {
        name: suite.name,
        source: path.display().to_string(),
        parts,
    })
}

impl TrainingMixture {
    /// One scenario: the only part as given.
    pub fn single(scenario: &Scenario) -> Self {
        Self {
            name: scenario.name.clone(),
            source: scenario.source.clone(),
            parts: vec![(scenario.name.clone(), scenario.clone(), 1.0)],
        }
    }

    /// The part an episode seed draws (by weight; a single part always, without using the seed,
    /// so a one-scenario mixture draws exactly what [`Scenario::sample`] does).
    pub fn pick(&self, seed: u64) -> usize {
        if self.parts.len() <= 1 {
            return 0;
        }
        let total: f64 = self.parts.iter().map(|p| p.2).sum();
        let mut rng = ChaCha8Rng::seed_from_u64(crate::wind::mix_seed(seed ^ 0x5041_5254));
        let mut x = rng.random_range(0.0..total);
        for (i, p) in self.parts.iter().enumerate() {
            if x < p.2 {
                return i;
            }
            x -= p.2;
        }
        self.parts.len() - 1
    }

    /// The encounter of episode `seed`: the picked part's draw.
    ///
    /// # Errors
    /// [`ScenarioError`] from the draw.
    pub fn sample(&self, seed: u64) -> Result<Scenario, ScenarioError> {
        self.parts[self.pick(seed)].1.sample(seed)
    }

    /// Evaluation cases drawn from the mixture: episode seeds `seeds`, each the case
    /// `draw{seed}_{part}` with the drawn variation as its overrides (so a campaign flies exactly
    /// the training draw of that seed; `evaluate --draws`).
    pub fn draw_cases(&self, seeds: impl IntoIterator<Item = u64>) -> Vec<SuiteCase> {
        seeds
            .into_iter()
            .map(|seed| {
                let (name, sc, _) = &self.parts[self.pick(seed)];
                SuiteCase {
                    id: format!("draw{seed}_{name}"),
                    base: sc.source.clone(),
                    overrides: sc.draw(seed).unwrap_or_default(),
                    location: None,
                }
            })
            .collect()
    }

    /// The first part's scenario (action bounds, warning time and other shared facts).
    pub fn first(&self) -> &Scenario {
        &self.parts[0].1
    }
}

fn rename_field(e: ScenarioError, from: &str, to: &str) -> ScenarioError {
    match e {
        ScenarioError::Field {
            path,
            field,
            reason,
        } if field == from => ScenarioError::Field {
            path,
            field: to.to_string(),
            reason,
        },
        other => other,
    }
}

/// A scenario named inside a suite file, resolved relative to that file: a path (with a `/` or
/// ending in `.toml`) relative to the suite's directory; a bare name as `NAME.toml` in the
/// suite's directory or its parent (`scenarios/` for `scenarios/suites/`), else as before (the
/// current directory's `scenarios/`, then the embedded scenarios).
///
/// # Errors
/// [`ScenarioError::Field`] naming the suite file and `base` when a path does not exist.
fn resolve_in_suite(suite_path: &Path, name: &str) -> Result<String, ScenarioError> {
    let dir = suite_path.parent().unwrap_or(Path::new("."));
    let is_path = name.ends_with(".toml") || name.contains('/') || name.contains('\\');
    if is_path {
        let p = if Path::new(name).is_absolute() {
            PathBuf::from(name)
        } else {
            dir.join(name)
        };
        return if p.is_file() {
            Ok(p.display().to_string())
        } else {
            Err(field_err(
                suite_path,
                "base",
                format!(
                    "`{name}`: no such file relative to the suite file ({})",
                    p.display()
                ),
            ))
        };
    }
    let mut candidates = vec![dir.join(format!("{name}.toml"))];
    if let Some(up) = dir.parent() {
        candidates.push(up.join(format!("{name}.toml")));
    }
    for p in candidates {
        if p.is_file() {
            return Ok(p.display().to_string());
        }
    }
    Ok(name.to_string())
}

impl SuiteFile {
    /// Expand the grid (empty axes keep the base value). Turbulent points are repeated once per
    /// seed. A zero lateral offset is only run once (the crossing side is then meaningless).
    /// A suite with parts expands each part in order, its case ids prefixed with the part's name.
    pub fn expand(&self) -> Vec<SuiteCase> {
        if self.parts.is_empty() {
            return expand_grid(
                &self.base,
                self.base_location.as_ref(),
                &self.grid,
                &self.seeds,
            );
        }
        let mut out = Vec::new();
        for p in &self.parts {
            for mut c in expand_grid(&p.base, p.base_location.as_ref(), &p.grid, &p.seeds) {
                c.id = if c.id.is_empty() {
                    p.name.clone()
                } else {
                    format!("{}_{}", p.name, c.id)
                };
                out.push(c);
            }
        }
        out
    }
}

/// The cases of one grid over `base`.
fn expand_grid(
    base: &str,
    base_location: Option<&String>,
    g: &GridFile,
    seeds: &[u64],
) -> Vec<SuiteCase> {
    {
        fn axis<T: Clone>(v: &[T]) -> Vec<Option<T>> {
            if v.is_empty() {
                vec![None]
            } else {
                v.iter().cloned().map(Some).collect()
            }
        }
        let mut out = Vec::new();
        for mode in axis(&g.approach_mode) {
            for hw in axis(&g.warning_height_ft) {
                for w in axis(&g.max_downdraft_mps) {
                    for r in axis(&g.radius_m) {
                        for off in axis(&g.lateral_offset_m) {
                            for (ci, side) in axis(&g.crossing).into_iter().enumerate() {
                                if off == Some(0.0) && ci > 0 {
                                    continue;
                                }
                                for turb in axis(&g.turbulence_w20_kt) {
                                    let seeds: Vec<Option<u64>> =
                                        if turb.unwrap_or(0.0) > 0.0 && !seeds.is_empty() {
                                            seeds.iter().copied().map(Some).collect()
                                        } else {
                                            vec![None]
                                        };
                                    for seed in seeds {
                                        let mut id = Vec::new();
                                        if let Some(m) = mode {
                                            id.push(m.as_str().to_string());
                                        }
                                        if let Some(h) = hw {
                                            id.push(format!("h{h}ft"));
                                        }
                                        if let Some(w) = w {
                                            id.push(format!("w{w}"));
                                        }
                                        if let Some(r) = r {
                                            id.push(format!("r{r}"));
                                        }
                                        if let Some(o) = off {
                                            id.push(format!("off{o}"));
                                        }
                                        if off == Some(0.0) {
                                            id.push("centre".to_string());
                                        } else if let Some(s) = side {
                                            id.push(format!("{s:?}").to_lowercase());
                                        }
                                        if let Some(t) = turb {
                                            id.push(format!("t{t}"));
                                        }
                                        if let Some(s) = seed {
                                            id.push(format!("s{s}"));
                                        }
                                        out.push(SuiteCase {
                                            id: id.join("_"),
                                            base: base.to_string(),
                                            location: base_location.cloned(),
                                            overrides: Overrides {
                                                max_downdraft_mps: w,
                                                radius_m: r,
                                                lateral_offset_m: off,
                                                crossing: if off == Some(0.0) {
                                                    Some(Crossing::Centre)
                                                } else {
                                                    side
                                                },
                                                time_at_closest_approach_s: None,
                                                turbulence_w20_kt: turb,
                                                turbulence_seed: seed,
                                                approach_mode: mode,
                                                warning_height_ft: hw,
                                                uncertainty: UncertaintyOverrides::default(),
                                            },
                                        });
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
        uncertainty::expand(g, out)
    }
}

#[cfg(test)]
mod aircraft_cache_tests {
    use super::*;

    fn json(s: &Scenario) -> String {
        serde_json::to_string(s).expect("a scenario serialises")
    }

    /// Sampled scenarios (the paper's draw and the operational mixture's parts, aircraft-model
    /// draws included) are the same, to the bit, from a fresh parse of the aircraft file and
    /// from the cache, cold and warm.
    #[test]
    fn cached_resolution_gives_bit_identical_scenarios() {
        let paper = load("paper-nominal").unwrap();
        let mix = load_training_mixture("scenarios/suites/ops-train.toml").unwrap();
        for seed in [0u64, 1, 7, 12_345, u64::MAX] {
            let fresh = aircraft_cache::bypassed(|| {
                (
                    json(&paper.sample(seed).unwrap()),
                    json(&mix.sample(seed).unwrap()),
                )
            });
            aircraft_cache::clear();
            let cold = (
                json(&paper.sample(seed).unwrap()),
                json(&mix.sample(seed).unwrap()),
            );
            let warm = (
                json(&paper.sample(seed).unwrap()),
                json(&mix.sample(seed).unwrap()),
            );
            assert_eq!(fresh, cold, "seed {seed}: cold cache");
            assert_eq!(fresh, warm, "seed {seed}: warm cache");
        }
        // The draws differ between seeds (the comparison is not between constants).
        let a = json(&paper.sample(1).unwrap());
        let b = json(&paper.sample(2).unwrap());
        assert_ne!(a, b);
    }

    /// The cache keys on the text: an edited file with the same path and profile parses anew.
    #[test]
    fn an_edited_aircraft_file_is_parsed_again() {
        let path = Path::new("cache-test/b737-800.toml");
        let text = crate::sim::aircraft::B737_800_TOML;
        let a = aircraft_cache::parse(text, path, "paper").unwrap();
        let edited = text.replacen("mass_kg = ", "mass_kg = 1", 1);
        assert_ne!(edited, text, "the file has a mass_kg key");
        let b = aircraft_cache::parse(&edited, path, "paper").unwrap();
        assert!(b.mass_kg > a.mass_kg, "{} vs {}", b.mass_kg, a.mass_kg);
        let again = aircraft_cache::parse(text, path, "paper").unwrap();
        assert_eq!(again.mass_kg.to_bits(), a.mass_kg.to_bits());
        // A bad text is an error every time (errors are not cached).
        assert!(aircraft_cache::parse("not toml = [", path, "paper").is_err());
        assert!(aircraft_cache::parse("not toml = [", path, "paper").is_err());
    }
}

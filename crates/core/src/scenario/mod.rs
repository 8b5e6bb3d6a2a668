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
//! `crossing = "right"` (the paper's case: "traverses the wind field from the right side") puts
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

// The file's TOML types (`file`), their resolution into a `Scenario` (`resolve`), suites and
// training mixtures (`suites`), the aircraft-file cache (`aircraft_cache`); model and sensor
// uncertainty ([model], [sensors], their [randomize] and [grid] axes) in `uncertainty`.
pub mod aircraft_cache;
mod file;
mod resolve;
mod suites;
pub mod uncertainty;
pub use file::*;
use resolve::check_sampleable;
pub use resolve::resolve;
pub use suites::*;
use uncertainty::UncertaintyOverrides;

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
    /// The height the approach mode orders a go-around at, ft (`approach.go_around_height_ft`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub go_around_height_ft: Option<f64>,
    /// Model and sensor uncertainty.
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

    /// A simulator at the scenario's trimmed initial condition, or, for a take-off from the
    /// runway, rolling on its gear at the start of the run (take-off thrust set, flaps 5, gear
    /// down; [`Simulator::on_runway`]).
    pub fn simulator(&self, wind: &dyn WindField) -> Simulator {
        let p = Vector3::from(self.initial.position_ned_m);
        if let Some(run) = &self.approach.takeoff_run {
            use crate::sim::{
                actuators::{ActuatorState, Controls},
                configuration, gear,
            };
            let rwy = &self.approach.runway;
            let trim = &self.initial.trim;
            let commands = Controls {
                throttle: self.aircraft.profile.throttle_max,
                elevator_rad: trim.controls.elevator_rad,
                aileron_rad: 0.0,
                rudder_rad: 0.0,
            };
            let sigma = crate::sim::atmosphere::isa(self.sim.field_elevation_m).sigma();
            let tas = run.start_eas_mps / sigma.sqrt();
            let track = rwy.track();
            // The airspeed along the runway is the start speed: the ground speed adds the
            // tailwind.
            let w = wind.wind_ned_mps(&p, 0.0);
            let ground_speed = tas + w.x * track.x + w.y * track.y;
            let blend = configuration::ConfigurationBlend::takeoff(&self.aircraft)
                .map(|b| (b, configuration::ConfigurationState::TAKEOFF_RUN));
            return Simulator::on_runway(
                self.aircraft.clone(),
                self.sim,
                gear::GroundRun {
                    gear: gear::GearModel::b737_800(self.sim.gravity_mps2),
                    runway: gear::RunwaySurface {
                        threshold_ne_m: rwy.threshold_ne_m,
                        heading_rad: rwy.heading_rad,
                        length_m: rwy.length_m,
                        half_width_m: 22.5,
                    },
                },
                [p.x, p.y],
                rwy.heading_rad,
                ground_speed,
                ActuatorState::steady(&self.aircraft.profile, &commands),
                commands,
                trim.stabilizer_units,
                blend,
                wind,
            );
        }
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

#[cfg(test)]
mod tests;

//! The scenario file's TOML types (`scenarios/*.toml`), parsed strictly, and their checks.

use super::*;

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
    /// `airborne` (default: trimmed in the air) or `runway`: a take-off from the runway, a
    /// rolling start on the centreline on the gear (`approach.phase = "takeoff"`,
    /// `configuration = "takeoff"`; docs/envelope.md#the-take-off-from-the-runway).
    #[serde(default)]
    pub start: Start,
    /// Runway start: the distance from the start of the runway, m (default 1,000 m).
    #[serde(default)]
    pub runway_start_along_m: Option<f64>,
    /// Runway start: the rolling start's airspeed, KEAS (default V_R − 10 kt).
    #[serde(default)]
    pub runway_start_speed_kt: Option<f64>,
}

/// How an episode starts.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Start {
    /// Trimmed in the air.
    #[default]
    Airborne,
    /// Rolling on the runway for a take-off.
    Runway,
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
    /// The approach mode orders a go-around when the height above the runway first falls to
    /// this, ft (docs/envelope.md#the-go-around); none by default (the go-around then only
    /// follows an escape).
    #[serde(default)]
    pub go_around_height_ft: Option<f64>,
    /// The go-around climbs to and levels off at this height above the runway, ft (default
    /// 1,500 ft).
    #[serde(default)]
    pub go_around_altitude_ft: Option<f64>,
    /// A heading-select turn: the heading change relative to the runway heading, deg, positive
    /// right, the sign giving the direction of the turn (docs/envelope.md#heading-select-turns);
    /// none by default. Needs `turn_at_s` or `turn_at_height_ft`.
    #[serde(default)]
    pub turn_heading_deg: Option<f64>,
    /// The turn starts at this episode time, s.
    #[serde(default)]
    pub turn_at_s: Option<f64>,
    /// The turn starts when the height above the runway first climbs through this, ft.
    #[serde(default)]
    pub turn_at_height_ft: Option<f64>,
    /// The turn's bank limit, deg (default 30).
    #[serde(default)]
    pub turn_bank_limit_deg: Option<f64>,
    /// A take-off from the runway: the acceleration height above the runway, ft, where the
    /// nose comes down to accelerate, climb thrust is set and the flaps retract on the speed
    /// schedule (default 1,000 ft).
    #[serde(default)]
    pub acceleration_height_ft: Option<f64>,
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
    /// Judge a ground contact on the runway by the landing rule
    /// ([`crate::sim::LandingRule::b737_800`]): a touch-down within it is `landed`, any other
    /// contact a crash. Default: on for an approach flown by an approach mode (`autopilot`,
    /// `pilot`), which flares and touches down; off otherwise (the paper's rule, every ground
    /// contact a crash). `true` needs an approach mode on an approach.
    #[serde(default)]
    pub landing: Option<bool>,
}

impl Default for OutcomeFile {
    fn default() -> Self {
        Self {
            crash_height_m: 0.0,
            stall_alpha_deg: None,
            terminate_on_stall: true,
            landing: None,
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
    /// Time of the windshear warning at which escape controllers act, s (the paper: 10).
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
    // --- Model and sensor uncertainty (scenario/uncertainty.rs) ---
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
    /// The aircraft model's perturbation (identity by default).
    #[serde(
        default,
        skip_serializing_if = "crate::sim::perturbation::ModelUncertainty::is_identity"
    )]
    pub model: crate::sim::perturbation::ModelUncertainty,
    /// What the controllers see (true state by default).
    #[serde(
        default,
        skip_serializing_if = "crate::contract::sensing::SensorConfig::is_true_state"
    )]
    pub sensors: crate::contract::sensing::SensorConfig,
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
        if let Some(h) = o.go_around_height_ft {
            self.approach
                .get_or_insert_with(ApproachFile::default)
                .go_around_height_ft = Some(h);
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

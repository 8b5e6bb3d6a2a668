//! Aircraft data: `aircraft/*.toml` (unit-suffixed keys, strict parsing) → [`Aircraft`] in SI.
//!
//! The file format is the raw, serde-facing layer ([`AircraftFile`]); [`Aircraft::from_file`]
//! validates ranges and converts degrees to radians once. Errors name the file and the field.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The aircraft file shipped with the crate (embedded so the binary works from any directory).
pub const B737_800_TOML: &str = include_str!("../../../../aircraft/b737-800.toml");
/// The name of the embedded aircraft file, as scenarios refer to it.
pub const B737_800_FILE: &str = "aircraft/b737-800.toml";

/// An error loading or validating an aircraft file. Always names the file; range errors name
/// the field as `section.key`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum AircraftError {
    /// The file could not be read.
    #[error("{path}: cannot read aircraft file: {cause}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        cause: std::io::Error,
    },
    /// The TOML is malformed, a key is unknown or missing, or a value has the wrong type.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// toml's message (it names the key and line).
        message: String,
    },
    /// A value is out of its physical range.
    #[error("{path}: field `{field}` = {value}: {reason}")]
    Range {
        /// The file.
        path: PathBuf,
        /// `section.key`.
        field: String,
        /// The offending value.
        value: f64,
        /// What the range is.
        reason: String,
    },
    /// The requested actuator profile does not exist.
    #[error("{path}: no actuator profile named `{name}` (available: {available})")]
    UnknownProfile {
        /// The file.
        path: PathBuf,
        /// The requested name.
        name: String,
        /// Comma-separated names in the file.
        available: String,
    },
}

/// `[mass]`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MassFile {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Roll inertia, kg m² (body FRD).
    pub ixx_kgm2: f64,
    /// Pitch inertia, kg m².
    pub iyy_kgm2: f64,
    /// Yaw inertia, kg m².
    pub izz_kgm2: f64,
    /// Product of inertia Ixz = ∫xz dm, kg m² (FRD).
    pub ixz_kgm2: f64,
    /// Scale the inertias in proportion to mass when a scenario overrides the mass.
    pub inertia_scales_with_mass: bool,
}

/// `[geometry]`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GeometryFile {
    /// Reference wing area S, m².
    pub wing_area_m2: f64,
    /// Reference span b, m.
    pub span_m: f64,
    /// Mean aerodynamic chord c̄, m.
    pub mean_aerodynamic_chord_m: f64,
    /// Thrust line below the CG, m (positive = below: thrust pitches the nose up).
    pub thrust_line_below_cg_m: f64,
    /// Thrust point forward of the CG, m (no moment for thrust along body x).
    pub thrust_point_forward_of_cg_m: f64,
}

/// `[aero]`: coefficients and derivatives, per rad; rate derivatives non-dimensional.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct AeroFile {
    pub cl0: f64,
    pub cl_alpha_per_rad: f64,
    pub cl_q: f64,
    pub cl_alpha_dot: f64,
    pub cl_elevator_per_rad: f64,
    pub cl_stabilizer_per_rad: f64,
    pub cd0: f64,
    pub induced_drag_k: f64,
    pub cm0: f64,
    pub cm_alpha_per_rad: f64,
    pub cm_q: f64,
    pub cm_alpha_dot: f64,
    pub cm_elevator_per_rad: f64,
    pub cm_stabilizer_per_rad: f64,
    pub alpha_dot_filter_time_constant_s: f64,
    pub cy_beta_per_rad: f64,
    pub cy_rudder_per_rad: f64,
    pub cl_beta_per_rad: f64,
    pub cl_p: f64,
    pub cl_r: f64,
    pub cl_aileron_per_rad: f64,
    pub cl_rudder_per_rad: f64,
    pub cn_beta_per_rad: f64,
    pub cn_p: f64,
    pub cn_r: f64,
    pub cn_aileron_per_rad: f64,
    pub cn_rudder_per_rad: f64,
}

/// `[stall]`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct StallFile {
    pub cl_max: f64,
    pub alpha_cl_max_deg: f64,
    pub post_stall_drop_cl: f64,
    pub post_stall_drop_width_deg: f64,
    pub post_stall_plateau_ratio: f64,
    pub post_stall_plateau_blend_deg: f64,
    pub post_stall_cm_per_rad: f64,
    pub stick_shaker_alpha_deg: f64,
}

/// `[stabilizer]`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct StabilizerFile {
    pub units: f64,
    pub deg_per_unit: f64,
    pub zero_at_units: f64,
    pub min_units: f64,
    pub max_units: f64,
}

/// `[engine]`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct EngineFile {
    pub count: u32,
    pub static_thrust_sl_per_engine_n: f64,
    pub lapse_density_exponent: f64,
    pub lapse_mach_coefficient: f64,
    pub idle_thrust_per_engine_n: f64,
    pub bypass_ratio: f64,
    pub n2_idle_to_max_range_pct: f64,
    pub spool_down_speed_ratio: f64,
}

/// The engine response law of a profile.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EngineModel {
    /// The paper's law: engine setting lags the throttle with a first-order time constant, and
    /// thrust = setting × maximum available thrust.
    FirstOrderLag,
    /// JSBSim FGSpoolUp: N2 rate 90/(BPR+3) %/s / (1 + 3(1 − n)³ + (1 − σ)), spool-down faster;
    /// thrust = idle + (max − idle)·n².
    JsbsimSpool,
}

/// `[profiles.NAME]`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct ProfileFile {
    pub description: String,
    pub throttle_min: f64,
    pub throttle_max: f64,
    pub engine_model: EngineModel,
    pub engine_time_constant_s: f64,
    pub elevator_min_deg: f64,
    pub elevator_max_deg: f64,
    pub elevator_rate_degps: f64,
    pub aileron_min_deg: f64,
    pub aileron_max_deg: f64,
    pub aileron_rate_degps: f64,
    pub rudder_min_deg: f64,
    pub rudder_max_deg: f64,
    pub rudder_rate_degps: f64,
    pub stall_alpha_deg: f64,
}

/// The whole aircraft file.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct AircraftFile {
    pub name: String,
    pub mass: MassFile,
    pub geometry: GeometryFile,
    pub aero: AeroFile,
    pub stall: StallFile,
    pub stabilizer: StabilizerFile,
    pub engine: EngineFile,
    pub profiles: BTreeMap<String, ProfileFile>,
    /// Other configurations than the base one (flaps 30, gear down), by name
    /// (`[configurations.takeoff]`): each replaces the lift, drag, pitching-moment offset and
    /// stall model of the base.
    #[serde(default)]
    pub configurations: BTreeMap<String, ConfigurationFile>,
}

/// `[configurations.NAME]`: a flap/gear configuration replacing the base's configuration-
/// dependent numbers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct ConfigurationFile {
    pub description: String,
    /// Gear down (informative; its drag is inside `cd0`).
    pub gear_down: bool,
    pub cl0: f64,
    pub cd0: f64,
    pub induced_drag_k: f64,
    pub cm0: f64,
    pub cl_max: f64,
    pub alpha_cl_max_deg: f64,
    pub stick_shaker_alpha_deg: f64,
    /// Stall α of the outcome rule in this configuration, deg (replaces the profile's).
    pub stall_alpha_deg: f64,
    /// Stabiliser setting, units.
    pub stabilizer_units: f64,
}

/// Limits of one control surface, SI.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SurfaceLimits {
    /// Minimum deflection, rad.
    pub min_rad: f64,
    /// Maximum deflection, rad.
    pub max_rad: f64,
    /// Maximum rate, rad/s.
    pub rate_radps: f64,
}

impl SurfaceLimits {
    /// Clip a command to the travel.
    #[inline]
    pub fn clip(&self, rad: f64) -> f64 {
        rad.clamp(self.min_rad, self.max_rad)
    }
}

/// An actuator and engine profile in SI.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActuatorProfile {
    /// Profile name (`paper`, `published`).
    pub name: String,
    /// What it is and where it comes from.
    pub description: String,
    /// Throttle lever minimum (normalised 0–1).
    pub throttle_min: f64,
    /// Throttle lever maximum.
    pub throttle_max: f64,
    /// Engine response law.
    pub engine_model: EngineModel,
    /// First-order engine time constant, s (FirstOrderLag only).
    pub engine_time_constant_s: f64,
    /// Elevator: positive trailing edge down (nose-down moment).
    pub elevator: SurfaceLimits,
    /// Aileron: positive rolls right.
    pub aileron: SurfaceLimits,
    /// Rudder: positive trailing edge left (nose-left moment).
    pub rudder: SurfaceLimits,
    /// The stall outcome rule: α at or above this is a stall, rad.
    pub stall_alpha_rad: f64,
}

/// The aircraft model in SI, ready for the simulator.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct Aircraft {
    pub name: String,
    /// Mass, kg.
    pub mass_kg: f64,
    /// Inertia about the CG, body FRD, kg m².
    pub ixx_kgm2: f64,
    pub iyy_kgm2: f64,
    pub izz_kgm2: f64,
    pub ixz_kgm2: f64,
    pub wing_area_m2: f64,
    pub span_m: f64,
    pub mac_m: f64,
    /// Thrust line below the CG, m.
    pub thrust_line_below_cg_m: f64,
    pub aero: AeroFile,
    /// Stall model in radians.
    pub cl_max: f64,
    pub alpha_cl_max_rad: f64,
    /// Width of the C¹ rounding below the CL peak, rad (derived: the linear lift line meets the
    /// parabola that peaks at `cl_max`).
    pub stall_rounding_width_rad: f64,
    pub post_stall_drop_cl: f64,
    pub post_stall_drop_width_rad: f64,
    pub post_stall_plateau_ratio: f64,
    pub post_stall_plateau_blend_rad: f64,
    pub post_stall_cm_per_rad: f64,
    pub stick_shaker_alpha_rad: f64,
    /// Stabiliser setting, units, and conversion to an incidence.
    pub stabilizer: StabilizerFile,
    pub engine: EngineFile,
    /// The selected profile.
    pub profile: ActuatorProfile,
    /// Scale the inertias with mass in [`Aircraft::with_mass`].
    pub inertia_scales_with_mass: bool,
    /// The configuration in force (`landing`: the base of the file).
    #[serde(default = "landing")]
    pub configuration: String,
    /// The file's other configurations.
    #[serde(default)]
    pub configurations: BTreeMap<String, ConfigurationFile>,
}

fn landing() -> String {
    LANDING.to_string()
}

/// The name of the aircraft file's base configuration (flaps 30, gear down).
pub const LANDING: &str = "landing";

/// The C¹ stall rounding width for a lift line and a peak, rad (must lie in (0, α_peak)).
pub(crate) fn rounding_width(cl0: f64, cl_alpha: f64, cl_max: f64, alpha_peak_rad: f64) -> f64 {
    2.0 * (alpha_peak_rad - (cl_max - cl0) / cl_alpha)
}

fn check_configuration(
    path: &Path,
    name: &str,
    c: &ConfigurationFile,
    cl_alpha: f64,
) -> Result<(), AircraftError> {
    let f = |k: &str| format!("configurations.{name}.{k}");
    range_check(
        path,
        &f("cd0"),
        c.cd0,
        c.cd0 > 0.0 && c.cd0 < 1.0,
        "must be in (0, 1)",
    )?;
    range_check(
        path,
        &f("induced_drag_k"),
        c.induced_drag_k,
        c.induced_drag_k >= 0.0,
        "must be non-negative",
    )?;
    range_check(
        path,
        &f("alpha_cl_max_deg"),
        c.alpha_cl_max_deg,
        c.alpha_cl_max_deg > 0.0 && c.alpha_cl_max_deg < 40.0,
        "must be in (0, 40) deg",
    )?;
    let peak = c.alpha_cl_max_deg.to_radians();
    let w = rounding_width(c.cl0, cl_alpha, c.cl_max, peak);
    range_check(
        path,
        &f("cl_max"),
        c.cl_max,
        w > 0.0 && w < peak,
        "inconsistent with cl0, aero.cl_alpha_per_rad and alpha_cl_max_deg (the C1 stall rounding would need a negative or too wide interval)",
    )?;
    range_check(
        path,
        &f("stick_shaker_alpha_deg"),
        c.stick_shaker_alpha_deg,
        c.stick_shaker_alpha_deg > 0.0 && c.stick_shaker_alpha_deg < c.alpha_cl_max_deg,
        "must be positive and below alpha_cl_max_deg",
    )?;
    range_check(
        path,
        &f("stall_alpha_deg"),
        c.stall_alpha_deg,
        c.stall_alpha_deg > c.stick_shaker_alpha_deg && c.stall_alpha_deg < 40.0,
        "must be above stick_shaker_alpha_deg and below 40 deg",
    )?;
    Ok(())
}

fn range_check(
    path: &Path,
    field: &str,
    value: f64,
    ok: bool,
    reason: &str,
) -> Result<(), AircraftError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(AircraftError::Range {
            path: path.to_path_buf(),
            field: field.to_string(),
            value,
            reason: reason.to_string(),
        })
    }
}

/// The dotted path of the first JSON null below `v` (a non-finite float of the file).
fn first_null(v: &serde_json::Value, prefix: &str) -> Option<String> {
    match v {
        serde_json::Value::Null => Some(prefix.to_string()),
        serde_json::Value::Object(m) => m.iter().find_map(|(k, x)| {
            let p = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            first_null(x, &p)
        }),
        _ => None,
    }
}

impl AircraftFile {
    /// Parse TOML text (strict). `path` is used in error messages only.
    pub fn parse(text: &str, path: &Path) -> Result<Self, AircraftError> {
        toml::from_str(text).map_err(|e| AircraftError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
    }
}

impl Aircraft {
    /// Load and validate an aircraft file from disk with the named profile.
    ///
    /// # Errors
    /// [`AircraftError`] naming the file and the field.
    pub fn load(path: &Path, profile: &str) -> Result<Self, AircraftError> {
        let text = std::fs::read_to_string(path).map_err(|cause| AircraftError::Io {
            path: path.to_path_buf(),
            cause,
        })?;
        Self::from_toml(&text, path, profile)
    }

    /// The embedded 737-800 with the named profile.
    ///
    /// # Errors
    /// Only [`AircraftError::UnknownProfile`].
    pub fn b737_800(profile: &str) -> Result<Self, AircraftError> {
        Self::from_toml(B737_800_TOML, Path::new(B737_800_FILE), profile)
    }

    /// Parse and validate TOML text. `path` is used in error messages.
    ///
    /// # Errors
    /// [`AircraftError`] naming the file and the field.
    pub fn from_toml(text: &str, path: &Path, profile: &str) -> Result<Self, AircraftError> {
        let file = AircraftFile::parse(text, path)?;
        Self::from_file(file, path, profile)
    }

    /// Validate a parsed file and convert it to SI.
    ///
    /// # Errors
    /// [`AircraftError::Range`] naming the field, or [`AircraftError::UnknownProfile`].
    pub fn from_file(f: AircraftFile, path: &Path, profile: &str) -> Result<Self, AircraftError> {
        // Every number must be finite (TOML accepts nan and inf): serialised to JSON, a
        // non-finite float becomes null, which names its key path.
        if let Ok(v) = serde_json::to_value(&f)
            && let Some(field) = first_null(&v, "")
        {
            return Err(AircraftError::Range {
                path: path.to_path_buf(),
                field,
                value: f64::NAN,
                reason: "must be a finite number".to_string(),
            });
        }
        let pos = |field: &str, v: f64| range_check(path, field, v, v > 0.0, "must be positive");
        pos("mass.mass_kg", f.mass.mass_kg)?;
        pos("mass.ixx_kgm2", f.mass.ixx_kgm2)?;
        pos("mass.iyy_kgm2", f.mass.iyy_kgm2)?;
        pos("mass.izz_kgm2", f.mass.izz_kgm2)?;
        range_check(
            path,
            "mass.ixz_kgm2",
            f.mass.ixz_kgm2,
            f.mass.ixz_kgm2 * f.mass.ixz_kgm2 < f.mass.ixx_kgm2 * f.mass.izz_kgm2,
            "must satisfy Ixz² < Ixx·Izz (positive-definite inertia)",
        )?;
        pos("geometry.wing_area_m2", f.geometry.wing_area_m2)?;
        pos("geometry.span_m", f.geometry.span_m)?;
        pos(
            "geometry.mean_aerodynamic_chord_m",
            f.geometry.mean_aerodynamic_chord_m,
        )?;
        let a = &f.aero;
        pos("aero.cl_alpha_per_rad", a.cl_alpha_per_rad)?;
        range_check(
            path,
            "aero.cd0",
            a.cd0,
            a.cd0 >= 0.0 && a.cd0 < 1.0,
            "must be in [0, 1)",
        )?;
        range_check(
            path,
            "aero.induced_drag_k",
            a.induced_drag_k,
            a.induced_drag_k >= 0.0,
            "must be non-negative",
        )?;
        range_check(
            path,
            "aero.cm_alpha_per_rad",
            a.cm_alpha_per_rad,
            a.cm_alpha_per_rad < 0.0,
            "must be negative (statically stable)",
        )?;
        pos(
            "aero.alpha_dot_filter_time_constant_s",
            a.alpha_dot_filter_time_constant_s,
        )?;
        let s = &f.stall;
        let alpha_peak = s.alpha_cl_max_deg.to_radians();
        range_check(
            path,
            "stall.alpha_cl_max_deg",
            s.alpha_cl_max_deg,
            s.alpha_cl_max_deg > 0.0 && s.alpha_cl_max_deg < 40.0,
            "must be in (0, 40) deg",
        )?;
        // Rounding width Δ such that the linear line CL0 + CLα α is tangent to the parabola
        // peaking at (alpha_peak, cl_max): cl_max = CL0 + CLα (alpha_peak − Δ/2).
        let width = 2.0 * (alpha_peak - (s.cl_max - a.cl0) / a.cl_alpha_per_rad);
        range_check(
            path,
            "stall.cl_max",
            s.cl_max,
            width > 0.0 && width < alpha_peak,
            "inconsistent with cl0, cl_alpha_per_rad and alpha_cl_max_deg (the C1 stall rounding would need a negative or too wide interval)",
        )?;
        pos(
            "stall.post_stall_drop_width_deg",
            s.post_stall_drop_width_deg,
        )?;
        pos(
            "stall.post_stall_plateau_blend_deg",
            s.post_stall_plateau_blend_deg,
        )?;
        range_check(
            path,
            "stall.post_stall_plateau_ratio",
            s.post_stall_plateau_ratio,
            s.post_stall_plateau_ratio > 0.0 && s.post_stall_plateau_ratio <= 1.0,
            "must be in (0, 1]",
        )?;
        range_check(
            path,
            "stall.stick_shaker_alpha_deg",
            s.stick_shaker_alpha_deg,
            s.stick_shaker_alpha_deg > 0.0 && s.stick_shaker_alpha_deg < s.alpha_cl_max_deg,
            "must be positive and below stall.alpha_cl_max_deg",
        )?;
        let st = &f.stabilizer;
        range_check(
            path,
            "stabilizer.units",
            st.units,
            st.units >= st.min_units && st.units <= st.max_units,
            "must lie within stabilizer.min_units..max_units",
        )?;
        let e = &f.engine;
        range_check(
            path,
            "engine.count",
            e.count as f64,
            e.count >= 1,
            "must be at least 1",
        )?;
        pos(
            "engine.static_thrust_sl_per_engine_n",
            e.static_thrust_sl_per_engine_n,
        )?;
        range_check(
            path,
            "engine.idle_thrust_per_engine_n",
            e.idle_thrust_per_engine_n,
            e.idle_thrust_per_engine_n >= 0.0
                && e.idle_thrust_per_engine_n < e.static_thrust_sl_per_engine_n,
            "must be in [0, static thrust)",
        )?;
        pos("engine.bypass_ratio", e.bypass_ratio)?;
        pos(
            "engine.n2_idle_to_max_range_pct",
            e.n2_idle_to_max_range_pct,
        )?;
        pos("engine.spool_down_speed_ratio", e.spool_down_speed_ratio)?;

        for (name, c) in &f.configurations {
            if name == LANDING {
                return Err(AircraftError::Range {
                    path: path.to_path_buf(),
                    field: format!("configurations.{name}"),
                    value: f64::NAN,
                    reason: "`landing` is the file's base configuration; name the others".into(),
                });
            }
            check_configuration(path, name, c, a.cl_alpha_per_rad)?;
            range_check(
                path,
                &format!("configurations.{name}.stabilizer_units"),
                c.stabilizer_units,
                c.stabilizer_units >= f.stabilizer.min_units
                    && c.stabilizer_units <= f.stabilizer.max_units,
                "must lie within stabilizer.min_units..max_units",
            )?;
        }
        let available = f.profiles.keys().cloned().collect::<Vec<_>>().join(", ");
        let p = f
            .profiles
            .get(profile)
            .ok_or_else(|| AircraftError::UnknownProfile {
                path: path.to_path_buf(),
                name: profile.to_string(),
                available,
            })?;
        let pf = |k: &str| format!("profiles.{profile}.{k}");
        range_check(
            path,
            &pf("throttle_min"),
            p.throttle_min,
            (0.0..1.0).contains(&p.throttle_min),
            "must be in [0, 1)",
        )?;
        range_check(
            path,
            &pf("throttle_max"),
            p.throttle_max,
            p.throttle_max > p.throttle_min && p.throttle_max <= 1.0,
            "must be in (throttle_min, 1]",
        )?;
        if p.engine_model == EngineModel::FirstOrderLag {
            pos(&pf("engine_time_constant_s"), p.engine_time_constant_s)?;
        }
        let surface =
            |name: &str, min: f64, max: f64, rate: f64| -> Result<SurfaceLimits, AircraftError> {
                range_check(
                    path,
                    &pf(&format!("{name}_min_deg")),
                    min,
                    min < 0.0 && min > -90.0,
                    "must be in (-90, 0) deg",
                )?;
                range_check(
                    path,
                    &pf(&format!("{name}_max_deg")),
                    max,
                    max > 0.0 && max < 90.0,
                    "must be in (0, 90) deg",
                )?;
                range_check(
                    path,
                    &pf(&format!("{name}_rate_degps")),
                    rate,
                    rate > 0.0,
                    "must be positive",
                )?;
                Ok(SurfaceLimits {
                    min_rad: min.to_radians(),
                    max_rad: max.to_radians(),
                    rate_radps: rate.to_radians(),
                })
            };
        let elevator = surface(
            "elevator",
            p.elevator_min_deg,
            p.elevator_max_deg,
            p.elevator_rate_degps,
        )?;
        let aileron = surface(
            "aileron",
            p.aileron_min_deg,
            p.aileron_max_deg,
            p.aileron_rate_degps,
        )?;
        let rudder = surface(
            "rudder",
            p.rudder_min_deg,
            p.rudder_max_deg,
            p.rudder_rate_degps,
        )?;
        range_check(
            path,
            &pf("stall_alpha_deg"),
            p.stall_alpha_deg,
            p.stall_alpha_deg > 0.0 && p.stall_alpha_deg < 40.0,
            "must be in (0, 40) deg",
        )?;
        let profile = ActuatorProfile {
            name: profile.to_string(),
            description: p.description.clone(),
            throttle_min: p.throttle_min,
            throttle_max: p.throttle_max,
            engine_model: p.engine_model,
            engine_time_constant_s: p.engine_time_constant_s,
            elevator,
            aileron,
            rudder,
            stall_alpha_rad: p.stall_alpha_deg.to_radians(),
        };
        Ok(Aircraft {
            name: f.name,
            mass_kg: f.mass.mass_kg,
            ixx_kgm2: f.mass.ixx_kgm2,
            iyy_kgm2: f.mass.iyy_kgm2,
            izz_kgm2: f.mass.izz_kgm2,
            ixz_kgm2: f.mass.ixz_kgm2,
            wing_area_m2: f.geometry.wing_area_m2,
            span_m: f.geometry.span_m,
            mac_m: f.geometry.mean_aerodynamic_chord_m,
            thrust_line_below_cg_m: f.geometry.thrust_line_below_cg_m,
            aero: f.aero,
            cl_max: s.cl_max,
            alpha_cl_max_rad: alpha_peak,
            stall_rounding_width_rad: width,
            post_stall_drop_cl: s.post_stall_drop_cl,
            post_stall_drop_width_rad: s.post_stall_drop_width_deg.to_radians(),
            post_stall_plateau_ratio: s.post_stall_plateau_ratio,
            post_stall_plateau_blend_rad: s.post_stall_plateau_blend_deg.to_radians(),
            post_stall_cm_per_rad: s.post_stall_cm_per_rad,
            stick_shaker_alpha_rad: s.stick_shaker_alpha_deg.to_radians(),
            stabilizer: f.stabilizer,
            engine: f.engine,
            profile,
            inertia_scales_with_mass: f.mass.inertia_scales_with_mass,
            configuration: LANDING.to_string(),
            configurations: f.configurations,
        })
    }

    /// The names of the configurations this aircraft has (`landing` first).
    pub fn configuration_names(&self) -> Vec<String> {
        std::iter::once(LANDING.to_string())
            .chain(self.configurations.keys().cloned())
            .collect()
    }

    /// The aircraft in configuration `name` (`landing`: unchanged). `None` if the file has no
    /// such configuration. The values were checked when the file was loaded.
    pub fn with_configuration(mut self, name: &str) -> Option<Self> {
        if name == LANDING {
            return Some(self);
        }
        let c = self.configurations.get(name)?.clone();
        self.aero.cl0 = c.cl0;
        self.aero.cd0 = c.cd0;
        self.aero.induced_drag_k = c.induced_drag_k;
        self.aero.cm0 = c.cm0;
        self.cl_max = c.cl_max;
        self.alpha_cl_max_rad = c.alpha_cl_max_deg.to_radians();
        self.stall_rounding_width_rad = rounding_width(
            c.cl0,
            self.aero.cl_alpha_per_rad,
            c.cl_max,
            self.alpha_cl_max_rad,
        );
        self.stick_shaker_alpha_rad = c.stick_shaker_alpha_deg.to_radians();
        self.profile.stall_alpha_rad = c.stall_alpha_deg.to_radians();
        self.stabilizer.units = c.stabilizer_units;
        self.configuration = name.to_string();
        Some(self)
    }

    /// The same aircraft at another mass; the inertias scale in proportion when the file says so.
    pub fn with_mass(mut self, mass_kg: f64) -> Self {
        if self.inertia_scales_with_mass {
            let k = mass_kg / self.mass_kg;
            self.ixx_kgm2 *= k;
            self.iyy_kgm2 *= k;
            self.izz_kgm2 *= k;
            self.ixz_kgm2 *= k;
        }
        self.mass_kg = mass_kg;
        self
    }

    /// Stabiliser incidence for a setting in units, rad (more units = more nose-up trim =
    /// more negative incidence).
    pub fn stabilizer_rad(&self, units: f64) -> f64 {
        (-(units - self.stabilizer.zero_at_units) * self.stabilizer.deg_per_unit).to_radians()
    }

    /// Maximum (full-throttle) thrust of all engines, N, at air density ratio `sigma` and `mach`.
    #[inline]
    pub fn max_thrust_n(&self, sigma: f64, mach: f64) -> f64 {
        let e = &self.engine;
        e.count as f64
            * e.static_thrust_sl_per_engine_n
            * sigma.powf(e.lapse_density_exponent)
            * (1.0 - e.lapse_mach_coefficient * mach).max(0.0)
    }

    /// As [`Aircraft::max_thrust_n`] with σ given by its logarithm (one `exp` instead of `powf`).
    #[inline]
    pub fn max_thrust_ln_sigma_n(&self, ln_sigma: f64, mach: f64) -> f64 {
        let e = &self.engine;
        e.count as f64
            * e.static_thrust_sl_per_engine_n
            * (e.lapse_density_exponent * ln_sigma).exp()
            * (1.0 - e.lapse_mach_coefficient * mach).max(0.0)
    }

    /// Idle thrust of all engines, N.
    #[inline]
    pub fn idle_thrust_n(&self) -> f64 {
        self.engine.count as f64 * self.engine.idle_thrust_per_engine_n
    }
}

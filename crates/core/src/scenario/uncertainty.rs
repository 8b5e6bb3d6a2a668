//! Model and sensor uncertainty in scenario and suite files.
//!
//! * `[model]` (a [`ModelUncertainty`]): the fixed perturbation of the aircraft a scenario flies
//!   (mass with the airspeed kept at the same multiple of V_ref, CG, scale factors, engine lag,
//!   actuator rates); applied once, by [`apply_model`], when the scenario is resolved.
//! * `[sensors]` (a [`SensorConfig`]): what the controllers see (`true-state`, the paper's
//!   idealisation and the default, or `mavlink`: the shared sensor model of `shearguard_guidance::sensor`).
//! * `[randomize]` ranges and suite `[grid]` axes for every one of them ([`draw`], [`expand`]);
//!   their values appear in the case id (`m60000_cg0.05_cd1.3_…`).
//!
//! Draws use their own seeded stream (`mix_seed(seed ^ STREAM)`), so the draws of the other
//! `[randomize]` keys, and with them every existing training draw, are unchanged.

use super::{GridFile, RandomizeFile, ScenarioError, ScenarioFile, SuiteCase, field_err};
use crate::contract::sensing::{SensorConfig, SensorMode};
use crate::sim::aircraft::Aircraft;
use crate::sim::perturbation::{self, ModelUncertainty};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The seed stream of the uncertainty draws (`"UNC1"`).
const STREAM: u64 = 0x554E_4331;

/// Uncertainty values a suite case or a draw sets (each `None` keeps the scenario's).
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq)]
#[serde(default)]
#[allow(missing_docs)]
pub struct UncertaintyOverrides {
    /// Landing mass, kg (the airspeed keeps its multiple of V_ref).
    pub mass_kg: Option<f64>,
    pub cg_shift_mac: Option<f64>,
    pub cl_alpha_scale: Option<f64>,
    pub cm_alpha_scale: Option<f64>,
    pub cm_q_scale: Option<f64>,
    pub cd0_scale: Option<f64>,
    pub thrust_scale: Option<f64>,
    pub engine_time_constant_s: Option<f64>,
    pub actuator_rate_scale: Option<f64>,
    /// The sensor model.
    pub sensors: Option<SensorMode>,
    /// Sensor latency, s (implies `sensors = "mavlink"` unless `sensors` is set).
    pub sensor_latency_s: Option<f64>,
    /// Sensor noise scale (implies `sensors = "mavlink"` unless `sensors` is set).
    pub sensor_noise_scale: Option<f64>,
}

impl UncertaintyOverrides {
    /// Nothing set.
    pub fn is_empty(&self) -> bool {
        *self == Self::default()
    }

    /// Apply to a raw scenario.
    pub fn apply(&self, file: &mut ScenarioFile) {
        let m = &mut file.model;
        let set = |dst: &mut f64, v: Option<f64>| {
            if let Some(v) = v {
                *dst = v;
            }
        };
        if self.mass_kg.is_some() {
            m.mass_kg = self.mass_kg;
        }
        set(&mut m.cg_shift_mac, self.cg_shift_mac);
        set(&mut m.cl_alpha_scale, self.cl_alpha_scale);
        set(&mut m.cm_alpha_scale, self.cm_alpha_scale);
        set(&mut m.cm_q_scale, self.cm_q_scale);
        set(&mut m.cd0_scale, self.cd0_scale);
        set(&mut m.thrust_scale, self.thrust_scale);
        if self.engine_time_constant_s.is_some() {
            m.engine_time_constant_s = self.engine_time_constant_s;
        }
        set(&mut m.actuator_rate_scale, self.actuator_rate_scale);
        let s = &mut file.sensors;
        if let Some(mode) = self.sensors {
            s.model = mode;
        }
        if self.sensors.is_none()
            && (self.sensor_latency_s.is_some() || self.sensor_noise_scale.is_some())
        {
            s.model = SensorMode::Mavlink;
        }
        set(&mut s.latency_s, self.sensor_latency_s);
        set(&mut s.noise_scale, self.sensor_noise_scale);
    }

    /// The id parts of the values set, in a fixed order.
    fn id_parts(&self) -> Vec<String> {
        let mut out = Vec::new();
        let mut push = |tag: &str, v: Option<f64>| {
            if let Some(v) = v {
                out.push(format!("{tag}{v}"));
            }
        };
        push("m", self.mass_kg);
        push("cg", self.cg_shift_mac);
        push("cla", self.cl_alpha_scale);
        push("cma", self.cm_alpha_scale);
        push("cmq", self.cm_q_scale);
        push("cd", self.cd0_scale);
        push("thr", self.thrust_scale);
        push("lag", self.engine_time_constant_s);
        push("rate", self.actuator_rate_scale);
        let sensors = self.sensors.map(|s| format!("sens-{}", s.name()));
        push("lat", self.sensor_latency_s);
        push("noise", self.sensor_noise_scale);
        if let Some(s) = sensors {
            let at = out.len()
                - usize::from(self.sensor_latency_s.is_some())
                - usize::from(self.sensor_noise_scale.is_some());
            out.insert(at, s);
        }
        out
    }
}

/// A short label of the model perturbation other than the mass (the campaign's `model_error`
/// column): `nominal`, or the perturbed terms joined by `+` (`cd1.3+thr0.85`), tags as in case ids.
pub fn model_error_label(m: &ModelUncertainty) -> String {
    let d = ModelUncertainty::default();
    let mut parts = Vec::new();
    let mut push = |tag: &str, v: f64, nominal: f64| {
        if v != nominal {
            parts.push(format!("{tag}{v}"));
        }
    };
    push("cg", m.cg_shift_mac, d.cg_shift_mac);
    push("cla", m.cl_alpha_scale, d.cl_alpha_scale);
    push("cma", m.cm_alpha_scale, d.cm_alpha_scale);
    push("cmq", m.cm_q_scale, d.cm_q_scale);
    push("cd", m.cd0_scale, d.cd0_scale);
    push("thr", m.thrust_scale, d.thrust_scale);
    if let Some(l) = m.engine_time_constant_s {
        push("lag", l, f64::NAN);
    }
    push("rate", m.actuator_rate_scale, d.actuator_rate_scale);
    if parts.is_empty() {
        "nominal".to_string()
    } else {
        parts.join("+")
    }
}

/// The aircraft with `[model]` applied, and the initial condition with the airspeed at the same
/// multiple of V_ref when `[model] mass_kg` changes the mass (V_ref = 1.23 V_SR from the stall
/// model's CLmax: `sim::perturbation::vref_eas_mps`).
///
/// # Errors
/// [`ScenarioError::Field`] naming `model.KEY`.
pub fn apply_model(
    file: &ScenarioFile,
    path: &Path,
    aircraft: Aircraft,
) -> Result<(Aircraft, super::InitialFile), ScenarioError> {
    let mut initial = file.initial.clone();
    if file.model.is_identity() {
        return Ok((aircraft, initial));
    }
    let perturbed = file
        .model
        .apply(&aircraft)
        .map_err(|e| field_err(path, format!("model.{}", e.field), format!("{e}")))?;
    if perturbed.mass_kg != aircraft.mass_kg {
        // An airspeed the file states keeps its multiple of V_ref; an airspeed derived from the
        // approach speeds (absent) follows the perturbed mass by itself.
        if let Some(v) = initial.airspeed_mps.as_mut() {
            *v *= perturbation::vref_eas_mps(&perturbed) / perturbation::vref_eas_mps(&aircraft);
        }
    }
    Ok((perturbed, initial))
}

/// Check `[sensors]`.
///
/// # Errors
/// [`ScenarioError::Field`] naming `sensors.KEY`.
pub fn check_sensors(file: &ScenarioFile, path: &Path) -> Result<(), ScenarioError> {
    file.sensors
        .validate()
        .map_err(|e| field_err(path, format!("sensors.{}", e.field), e.reason))
}

/// The `[randomize]` keys of this module with their minimum.
fn ranges(r: &RandomizeFile) -> [(&'static str, Option<[f64; 2]>, f64); 11] {
    [
        ("mass_kg", r.mass_kg, 1.0),
        ("cg_shift_mac", r.cg_shift_mac, -0.3),
        ("cl_alpha_scale", r.cl_alpha_scale, 0.0),
        ("cm_alpha_scale", r.cm_alpha_scale, 0.0),
        ("cm_q_scale", r.cm_q_scale, 0.0),
        ("cd0_scale", r.cd0_scale, 0.0),
        ("thrust_scale", r.thrust_scale, 0.0),
        ("engine_time_constant_s", r.engine_time_constant_s, 0.0),
        ("actuator_rate_scale", r.actuator_rate_scale, 0.0),
        ("sensor_latency_s", r.sensor_latency_s, 0.0),
        ("sensor_noise_scale", r.sensor_noise_scale, 0.0),
    ]
}

/// Check the `[randomize]` ranges of this module: ordered, finite, and both ends applicable
/// to the scenario (each end is applied and resolved, so a range that cannot be sampled is
/// refused here, naming the key).
///
/// # Errors
/// [`ScenarioError::Field`] naming `randomize.KEY`.
pub fn check_randomize(
    file: &ScenarioFile,
    r: &RandomizeFile,
    path: &Path,
    nominal: &Aircraft,
) -> Result<(), ScenarioError> {
    for (k, v, min_ok) in ranges(r) {
        if let Some([a, b]) = v
            && !(a.is_finite() && b.is_finite() && a <= b && a >= min_ok)
        {
            return Err(field_err(
                path,
                format!("randomize.{k}"),
                format!("[{a}, {b}] must be an ordered range with min ≥ {min_ok}"),
            ));
        }
    }
    if matches!(&r.sensors, Some(v) if v.is_empty()) {
        return Err(field_err(path, "randomize.sensors", "must not be empty"));
    }
    // Both ends of every range must give a valid model / sensor set-up.
    for end in [0usize, 1] {
        let pick = |v: Option<[f64; 2]>| v.map(|p| p[end]);
        let o = UncertaintyOverrides {
            mass_kg: pick(r.mass_kg),
            cg_shift_mac: pick(r.cg_shift_mac),
            cl_alpha_scale: pick(r.cl_alpha_scale),
            cm_alpha_scale: pick(r.cm_alpha_scale),
            cm_q_scale: pick(r.cm_q_scale),
            cd0_scale: pick(r.cd0_scale),
            thrust_scale: pick(r.thrust_scale),
            engine_time_constant_s: pick(r.engine_time_constant_s),
            actuator_rate_scale: pick(r.actuator_rate_scale),
            sensors: None,
            sensor_latency_s: pick(r.sensor_latency_s),
            sensor_noise_scale: pick(r.sensor_noise_scale),
        };
        let mut f = file.clone();
        o.apply(&mut f);
        if let Err(e) = f.model.apply(nominal) {
            return Err(field_err(
                path,
                format!("randomize.{}", e.field),
                e.to_string(),
            ));
        }
        if let Err(e) = f.sensors.validate() {
            return Err(field_err(
                path,
                format!("randomize.sensor_{}", e.field),
                e.reason,
            ));
        }
    }
    Ok(())
}

/// Draw this module's `[randomize]` keys with `seed` (its own stream).
pub fn draw(r: &RandomizeFile, seed: u64) -> UncertaintyOverrides {
    let mut rng = ChaCha8Rng::seed_from_u64(crate::wind::mix_seed(seed ^ STREAM));
    let mut d = |range: Option<[f64; 2]>| {
        range.map(|[a, b]| if b > a { rng.random_range(a..=b) } else { a })
    };
    let mut o = UncertaintyOverrides {
        mass_kg: d(r.mass_kg),
        cg_shift_mac: d(r.cg_shift_mac),
        cl_alpha_scale: d(r.cl_alpha_scale),
        cm_alpha_scale: d(r.cm_alpha_scale),
        cm_q_scale: d(r.cm_q_scale),
        cd0_scale: d(r.cd0_scale),
        thrust_scale: d(r.thrust_scale),
        engine_time_constant_s: d(r.engine_time_constant_s),
        actuator_rate_scale: d(r.actuator_rate_scale),
        sensors: None,
        sensor_latency_s: d(r.sensor_latency_s),
        sensor_noise_scale: d(r.sensor_noise_scale),
    };
    if let Some(modes) = &r.sensors {
        o.sensors = Some(modes[rng.random_range(0..modes.len())]);
    }
    o
}

/// Sets one axis's value in a combination.
type AxisSetter = fn(&mut UncertaintyOverrides, f64);

/// The grid axes of this module, crossed with the cases of the other axes (empty axes keep the
/// base value); each combination's values are appended to the case id.
pub fn expand(grid: &GridFile, cases: Vec<SuiteCase>) -> Vec<SuiteCase> {
    let axes: [(&[f64], AxisSetter); 11] = [
        (&grid.mass_kg, |o, v| o.mass_kg = Some(v)),
        (&grid.cg_shift_mac, |o, v| o.cg_shift_mac = Some(v)),
        (&grid.cl_alpha_scale, |o, v| o.cl_alpha_scale = Some(v)),
        (&grid.cm_alpha_scale, |o, v| o.cm_alpha_scale = Some(v)),
        (&grid.cm_q_scale, |o, v| o.cm_q_scale = Some(v)),
        (&grid.cd0_scale, |o, v| o.cd0_scale = Some(v)),
        (&grid.thrust_scale, |o, v| o.thrust_scale = Some(v)),
        (&grid.engine_time_constant_s, |o, v| {
            o.engine_time_constant_s = Some(v)
        }),
        (&grid.actuator_rate_scale, |o, v| {
            o.actuator_rate_scale = Some(v)
        }),
        (&grid.sensor_latency_s, |o, v| o.sensor_latency_s = Some(v)),
        (&grid.sensor_noise_scale, |o, v| {
            o.sensor_noise_scale = Some(v)
        }),
    ];
    let mut combos = vec![UncertaintyOverrides::default()];
    if !grid.sensors.is_empty() {
        combos = grid
            .sensors
            .iter()
            .map(|&s| UncertaintyOverrides {
                sensors: Some(s),
                ..Default::default()
            })
            .collect();
    }
    for (values, set) in axes {
        if values.is_empty() {
            continue;
        }
        combos = combos
            .into_iter()
            .flat_map(|c| {
                values.iter().map(move |&v| {
                    let mut c = c;
                    set(&mut c, v);
                    c
                })
            })
            .collect();
    }
    if combos.len() == 1 && combos[0] == UncertaintyOverrides::default() {
        return cases;
    }
    let mut out = Vec::with_capacity(cases.len() * combos.len());
    for case in cases {
        for c in &combos {
            let mut parts: Vec<String> = if case.id.is_empty() {
                Vec::new()
            } else {
                vec![case.id.clone()]
            };
            parts.extend(c.id_parts());
            let mut nc = case.clone();
            nc.id = parts.join("_");
            nc.overrides.uncertainty = *c;
            out.push(nc);
        }
    }
    out
}

impl super::Scenario {
    /// What the controllers see (`[sensors]`).
    pub fn sensors(&self) -> &SensorConfig {
        &self.file.sensors
    }

    /// The aircraft perturbation flown (`[model]`).
    pub fn model(&self) -> &ModelUncertainty {
        &self.file.model
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{self, Overrides};

    #[test]
    fn defaults_change_nothing() {
        let a = scenario::load("paper-nominal").unwrap();
        assert!(a.model().is_identity());
        assert_eq!(a.sensors().model, SensorMode::TrueState);
        // The serialised file does not grow keys it did not have.
        let json = serde_json::to_string(&a.file).unwrap();
        assert!(!json.contains("cd0_scale") && !json.contains("latency_s"));
    }

    #[test]
    fn mass_keeps_the_multiple_of_vref() {
        let o = Overrides {
            uncertainty: UncertaintyOverrides {
                mass_kg: Some(56_000.0),
                ..Default::default()
            },
            ..Default::default()
        };
        let a = scenario::load("paper-nominal").unwrap();
        let b = scenario::load_with("paper-nominal", &o).unwrap();
        assert_eq!(b.aircraft.mass_kg, 56_000.0);
        let want = 75.0 * (56.0f64 / 64.0).sqrt();
        assert!((b.initial.trim.airspeed_mps - want).abs() < 1e-9);
        // Trim α (CL) stays nearly the same: same multiple of V_ref, same CL.
        assert!((b.initial.trim.alpha_rad - a.initial.trim.alpha_rad).abs() < 0.2f64.to_radians());
    }

    #[test]
    fn draws_are_seeded_and_leave_other_draws_alone() {
        let base = scenario::load("paper-nominal").unwrap();
        let mut with = base.clone();
        let r = with.randomize.as_mut().unwrap();
        r.cd0_scale = Some([0.9, 1.3]);
        r.thrust_scale = Some([0.85, 1.0]);
        r.sensor_latency_s = Some([0.0, 0.2]);
        with.file.randomize = with.randomize.clone();
        let a = base.sample(7).unwrap();
        let b = with.sample(7).unwrap();
        let b2 = with.sample(7).unwrap();
        assert_eq!(a.encounter, b.encounter, "other draws unchanged");
        assert_eq!(b.file.model, b2.file.model, "same seed, same draw");
        let cd = b.file.model.cd0_scale;
        assert!((0.9..=1.3).contains(&cd) && cd != 1.0);
        assert_eq!(b.sensors().model, SensorMode::Mavlink);
        assert!((0.0..=0.2).contains(&b.sensors().latency_s));
        assert_ne!(with.sample(8).unwrap().file.model, b.file.model);
    }

    #[test]
    fn bad_ranges_name_the_key() {
        let text = scenario::EMBEDDED
            .iter()
            .find(|(n, _)| *n == "paper-nominal")
            .unwrap()
            .1
            .replace("[randomize]", "[randomize]\ncg_shift_mac = [0.0, 0.29]");
        let file = ScenarioFile::parse(&text, Path::new("x.toml")).unwrap();
        let e = scenario::resolve(file, Path::new("x.toml")).unwrap_err();
        assert!(e.to_string().contains("randomize.cg_shift_mac"), "{e}");
        let text = text.replace(
            "cg_shift_mac = [0.0, 0.29]",
            "sensor_latency_s = [0.3, 0.1]",
        );
        let file = ScenarioFile::parse(&text, Path::new("x.toml")).unwrap();
        let e = scenario::resolve(file, Path::new("x.toml")).unwrap_err();
        assert!(e.to_string().contains("randomize.sensor_latency_s"), "{e}");
        let bad = scenario::EMBEDDED
            .iter()
            .find(|(n, _)| *n == "paper-nominal")
            .unwrap()
            .1
            .to_string()
            + "\n[model]\ncd0_scale = 9.0\n";
        let file = ScenarioFile::parse(&bad, Path::new("y.toml")).unwrap();
        let e = scenario::resolve(file, Path::new("y.toml")).unwrap_err();
        assert!(e.to_string().contains("model.cd0_scale"), "{e}");
    }

    #[test]
    fn grid_axes_cross_and_name_the_case() {
        let suite = scenario::SuiteFile {
            name: "u".into(),
            description: String::new(),
            base: "paper-nominal".into(),
            base_location: None,
            parts: vec![],
            seeds: vec![],
            grid: GridFile {
                max_downdraft_mps: vec![15.0],
                cd0_scale: vec![0.9, 1.3],
                thrust_scale: vec![0.85, 1.0],
                sensors: vec![SensorMode::TrueState, SensorMode::Mavlink],
                ..Default::default()
            },
        };
        let cases = suite.expand();
        assert_eq!(cases.len(), 8);
        let ids: Vec<_> = cases.iter().map(|c| c.id.as_str()).collect();
        assert!(ids.contains(&"w15_cd1.3_thr0.85_sens-mavlink"), "{ids:?}");
        let mut u = ids.clone();
        u.sort_unstable();
        u.dedup();
        assert_eq!(u.len(), 8);
        let c = cases
            .iter()
            .find(|c| c.id == "w15_cd1.3_thr0.85_sens-mavlink")
            .unwrap();
        let sc = scenario::load_with(&c.base, &c.overrides).unwrap();
        assert_eq!(sc.file.model.cd0_scale, 1.3);
        assert!((sc.aircraft.aero.cd0 - 0.080 * 1.3).abs() < 1e-12);
        assert_eq!(sc.sensors().model, SensorMode::Mavlink);
    }
}

//! Suites (`scenarios/suites/*.toml`: cases, grids, parts) and training mixtures.

use super::*;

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
    /// Heights the approach mode orders a go-around at, ft (case id part `gaNNNft`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub go_around_height_ft: Vec<f64>,
    // --- Model and sensor uncertainty (scenario/uncertainty.rs) ---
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

/// The suite files of `scenarios/suites/` under the current directory (where the suites are
/// found by name), by name, sorted.
pub fn suites_on_disk() -> Vec<(String, PathBuf)> {
    let mut out: Vec<(String, PathBuf)> = std::fs::read_dir(Path::new("scenarios").join("suites"))
        .into_iter()
        .flatten()
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .filter_map(|p| Some((p.file_stem()?.to_str()?.to_string(), p)))
        .collect();
    out.sort();
    out
}

/// Load a suite by path, by name (`scenarios/suites/NAME.toml` under the current directory,
/// then the embedded suites), as scenarios are found ([`super::locate`]).
///
/// # Errors
/// [`ScenarioError`] naming the suite file and field; a base scenario that cannot be found is
/// an error naming `base` (or `part[i].base`).
pub fn load_suite(name_or_path: &str) -> Result<(SuiteFile, PathBuf), ScenarioError> {
    let direct = PathBuf::from(name_or_path);
    let in_dir = Path::new("scenarios")
        .join("suites")
        .join(format!("{name_or_path}.toml"));
    let on_disk = [&direct, &in_dir]
        .into_iter()
        .find(|p| p.is_file())
        .cloned();
    let p = direct;
    let (text, path) = if let Some(p) = on_disk {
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
                looked: format!("{}, {}", p.display(), in_dir.display()),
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
    if !suite.base.is_empty() {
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
        part.base_location = Some(
            resolve_in_suite(&path, &part.base).map_err(|e| rename_field(e, "base", &f("base")))?,
        );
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
    for (i, &h) in grid.go_around_height_ft.iter().enumerate() {
        check(
            path,
            &format!("{prefix}.go_around_height_ft[{i}]"),
            h,
            (10.0..=5000.0).contains(&h),
            "must be in [10, 5000] ft",
        )?;
    }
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
    if suite_path.is_file() {
        for p in candidates {
            if p.is_file() {
                return Ok(p.display().to_string());
            }
        }
    }
    if super::EMBEDDED.iter().any(|(n, _)| *n == name) {
        return Ok(name.to_string());
    }
    Err(field_err(
        suite_path,
        "base",
        format!(
            "`{name}`: no scenario of that name beside the suite file, in its parent or embedded ({})",
            super::EMBEDDED
                .iter()
                .map(|(n, _)| *n)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    ))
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
            for ga in axis(&g.go_around_height_ft) {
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
                                            if let Some(h) = ga {
                                                id.push(format!("ga{h}ft"));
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
                                                    go_around_height_ft: ga,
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
        }
        uncertainty::expand(g, out)
    }
}

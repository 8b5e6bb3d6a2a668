//! `shearguard._shearguard`: the Python extension module (PyO3, abi3 ≥ CPython 3.10).
//!
//! A thin binding over the workspace's own code — no second copy of the physics, the reward or
//! the campaign: [`RustEnv`] is one `shearguard_learning::env::Env` (the trainer's environment),
//! [`RustVecEnv`] is N of them stepped on a rayon pool with the GIL released, [`simulate`] is
//! `shearguard simulate` (the trajectory CSV's text and its JSON summary) and [`evaluate`] is
//! `shearguard evaluate` (the `metrics.csv` text). The pure-Python package (`python/shearguard/`)
//! wraps these into Gymnasium environments and pandas DataFrames.
//!
//! Errors: every Rust error arrives as `shearguard.ShearguardError` (a `ValueError`) with the
//! Rust message (file, field, argument); nothing is half-written.

use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use rayon::prelude::*;
use shearguard_core::scenario::{self, TrainingMixture};
use shearguard_core::sim::Outcome;
use shearguard_guidance::control::rta::{RtaMode, THRUST_AUTHORITY_KEY, ThrustAuthority};
use shearguard_guidance::episode::WarningMode;
use shearguard_guidance::format::obs::{
    ACTION_FIELDS, ACTION_SPACE_KEY, ActionSpace, GUIDANCE_ACTION_FIELDS, ObsLayout,
};
use shearguard_learning::env::{
    self, Env, EnvConfig, FEATURE_NAMES, MANUAL_WEIGHTS, N_FEATURES, PRIVILEGED_FIELDS,
};
use shearguard_learning::eval::campaign::{self, CampaignSpec, Shard};

pyo3::create_exception!(
    shearguard,
    ShearguardError,
    PyValueError,
    "An error reported by shearguard's Rust code (a bad file, field, argument or action), with \
     the Rust message."
);

/// A Rust error with its causes, each once.
fn message(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut src = e.source();
    while let Some(c) = src {
        let t = c.to_string();
        if !s.contains(&t) {
            s.push_str(": ");
            s.push_str(&t);
        }
        src = c.source();
    }
    s
}

fn err(context: &str, e: &dyn std::error::Error) -> PyErr {
    ShearguardError::new_err(format!("{context}: {}", message(e)))
}

fn bad(msg: String) -> PyErr {
    ShearguardError::new_err(msg)
}

/// Who commands thrust in environments of `cfg`: the thrust rule, whenever it is on, overrides
/// the throttle output in training (the trainer's exporter writes the same).
fn thrust_authority(cfg: &EnvConfig) -> ThrustAuthority {
    if cfg.thrust_rule {
        ThrustAuthority::Rule
    } else {
        ThrustAuthority::Policy
    }
}

/// What an environment is built from.
#[derive(Clone)]
struct Settings {
    mixture: TrainingMixture,
    cfg: EnvConfig,
    weights: [f64; N_FEATURES],
}

#[allow(clippy::too_many_arguments)]
fn settings(
    scenario: Option<&str>,
    suite: Option<&str>,
    protocol: &str,
    layout: &str,
    warning: &str,
    warning_jitter_s: f64,
    rta_in_loop: bool,
    weights: Option<Vec<f64>>,
    action_space: &str,
    thrust_rule: Option<&str>,
) -> PyResult<Settings> {
    let mixture = match (scenario, suite) {
        (Some(_), Some(_)) => {
            return Err(bad(
                "scenario and suite: give one of them, not both".to_string()
            ));
        }
        (None, Some(s)) => {
            scenario::load_training_mixture(s).map_err(|e| err(&format!("suite `{s}`"), &e))?
        }
        (Some(s), None) => TrainingMixture::single(
            &scenario::load(s).map_err(|e| err(&format!("scenario `{s}`"), &e))?,
        ),
        (None, None) => return Err(bad("scenario or suite: one of them is required".into())),
    };
    let layout = ObsLayout::parse(layout).map_err(|e| err("layout", &e))?;
    let mut cfg = match protocol {
        "paper" => EnvConfig {
            layout,
            ..Default::default()
        },
        "operational" => EnvConfig::operational(layout),
        other => {
            return Err(bad(format!(
                "protocol `{other}`: expected `paper` or `operational`"
            )));
        }
    };
    cfg.detector_warning = match warning {
        "fixed" => false,
        "detector" => true,
        other => {
            return Err(bad(format!(
                "warning `{other}`: expected `fixed` or `detector`"
            )));
        }
    };
    if !(warning_jitter_s.is_finite() && warning_jitter_s >= 0.0) {
        return Err(bad(format!(
            "warning_jitter_s {warning_jitter_s}: expected a finite time >= 0 s"
        )));
    }
    cfg.warning_jitter_s = warning_jitter_s;
    cfg.rta_in_loop = rta_in_loop;
    cfg.action_space = ActionSpace::parse(action_space).map_err(|e| err("action_space", &e))?;
    match thrust_rule {
        Some(t) => {
            cfg.set_thrust_rule(t).map_err(|e| err("thrust_rule", &e))?;
            cfg.check_action_space().map_err(|e| {
                err(
                    &format!("action_space `{action_space}` with thrust_rule `{t}`"),
                    &e,
                )
            })?;
        }
        // The protocol's rule, except that a guidance space flies without one: the CLI's
        // `train --action-space guidance:DEG --thrust-rule off`.
        None if cfg.action_space != ActionSpace::Surfaces => cfg
            .set_thrust_rule("off")
            .expect("a known thrust-rule name"),
        None => {}
    }
    let weights = match weights {
        None => MANUAL_WEIGHTS,
        Some(w) => {
            let arr: [f64; N_FEATURES] = w.clone().try_into().map_err(|_| {
                bad(format!(
                    "weights: expected {N_FEATURES} values ({}), got {}",
                    FEATURE_NAMES.join(", "),
                    w.len()
                ))
            })?;
            if let Some((j, x)) = arr
                .iter()
                .enumerate()
                .find(|(_, x)| !(x.is_finite() && **x >= 0.0))
            {
                return Err(bad(format!(
                    "weights[{j}] ({}) = {x}: expected a finite weight >= 0 (the sign is the feature's)",
                    FEATURE_NAMES[j]
                )));
            }
            arr
        }
    };
    // Checks every part's warning time once, here, with the file's name.
    Env::with_mixture(&mixture, cfg).map_err(|e| err("environment", &e))?;
    Ok(Settings {
        mixture,
        cfg,
        weights,
    })
}

/// `action` as four finite physical values of `space` inside `[low, high]`, or the error naming
/// the channel.
fn check_action(
    a: &[f32],
    space: ActionSpace,
    low: &[f32; 4],
    high: &[f32; 4],
    what: &str,
) -> Result<[f32; 4], String> {
    let names = space.fields();
    if a.len() != 4 {
        return Err(format!(
            "{what}: expected 4 values ({}), got {}",
            names.map(|f| f.name).join(", "),
            a.len()
        ));
    }
    let mut out = [0.0f32; 4];
    for i in 0..4 {
        let f = names[i];
        let x = a[i];
        if x.is_nan() {
            return Err(format!("{what}[{i}] ({}) is NaN", f.name));
        }
        if x < low[i] || x > high[i] {
            return Err(format!(
                "{what}[{i}] ({}) = {x} {} is outside the bounds [{}, {}]",
                f.name, f.unit, low[i], high[i]
            ));
        }
        out[i] = x;
    }
    Ok(out)
}

/// The result of one step of one environment.
#[derive(Clone, Copy)]
struct Stepped {
    reward: f64,
    terminated: bool,
    truncated: bool,
    features: [f64; N_FEATURES],
    meta: Option<f64>,
    outcome: Outcome,
}

/// One step with the physical action `a` of the environment's action space (`Env::step_physical`:
/// the surfaces as they are, a guidance action through the guidance loops).
fn step_one(e: &mut Env, weights: &[f64; N_FEATURES], a: &[f32; 4]) -> Stepped {
    let r = e.step_physical(a);
    Stepped {
        reward: env::reward(weights, &r.features),
        terminated: r.terminated,
        truncated: r.truncated,
        features: r.features,
        meta: r.meta,
        outcome: r.outcome,
    }
}

fn fields(f: &[shearguard_guidance::format::obs::ObsField]) -> Vec<(String, String)> {
    f.iter()
        .map(|f| (f.name.to_string(), f.unit.to_string()))
        .collect()
}

/// One environment: `shearguard_learning::env::Env` (the trainer's), physical actions.
///
/// Keyword arguments: `scenario` (name or path) or `suite` (path or name: its parts by weight),
/// `protocol` (`paper` | `operational`), `layout` (`paper` | `instruments` | `operational`),
/// `warning` (`fixed` | `detector`), `warning_jitter_s` (s), `rta_in_loop` (bool), `weights`
/// (7 reward weights ≥ 0, default the paper's Table 1), `action_space` (`surfaces` |
/// `guidance:PITCH_CENTRE_DEG`, as `train --action-space`), `thrust_rule` (`on` | `low` | `off`;
/// default the protocol's, off with a guidance space, which refuses `on` and `low`).
// `unsendable`: the monitor in the loop holds a boxed `Controller` (Send, not Sync), so an
// environment object belongs to the Python thread that made it; its steps still run with the
// GIL released.
#[pyclass(module = "shearguard._shearguard", unsendable)]
struct RustEnv {
    env: Option<Env>,
    weights: [f64; N_FEATURES],
    layout: ObsLayout,
    space: ActionSpace,
    thrust: ThrustAuthority,
    low: [f32; 4],
    high: [f32; 4],
    started: bool,
}

impl RustEnv {
    fn env_mut(&mut self) -> PyResult<&mut Env> {
        self.env
            .as_mut()
            .ok_or_else(|| bad("the environment is closed".into()))
    }
    fn env_ref(&self) -> PyResult<&Env> {
        self.env
            .as_ref()
            .ok_or_else(|| bad("the environment is closed".into()))
    }
}

#[pymethods]
impl RustEnv {
    #[new]
    #[pyo3(signature = (*, scenario=None, suite=None, protocol="paper", layout="instruments", warning="fixed", warning_jitter_s=0.0, rta_in_loop=false, weights=None, action_space="surfaces", thrust_rule=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        scenario: Option<&str>,
        suite: Option<&str>,
        protocol: &str,
        layout: &str,
        warning: &str,
        warning_jitter_s: f64,
        rta_in_loop: bool,
        weights: Option<Vec<f64>>,
        action_space: &str,
        thrust_rule: Option<&str>,
    ) -> PyResult<Self> {
        let s = settings(
            scenario,
            suite,
            protocol,
            layout,
            warning,
            warning_jitter_s,
            rta_in_loop,
            weights,
            action_space,
            thrust_rule,
        )?;
        let e = Env::with_mixture(&s.mixture, s.cfg).map_err(|e| err("environment", &e))?;
        let (low, high) = e.action_bounds();
        Ok(Self {
            env: Some(e),
            weights: s.weights,
            layout: s.cfg.layout,
            space: s.cfg.action_space,
            thrust: thrust_authority(&s.cfg),
            low,
            high,
            started: false,
        })
    }

    /// Draw the encounter `seed`, fly the approach to the take-over; the first observation
    /// (float32, the layout's SI units).
    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let e = self.env_mut()?;
        let obs = py
            .allow_threads(|| e.reset(seed))
            .map_err(|e| err("reset", &e))?;
        self.started = true;
        Ok(obs.into_pyarray(py))
    }

    /// One control period (0.1 s) with a physical action of the environment's action space
    /// (`action_fields`: the surfaces `[throttle, elevator_rad, rudder_rad, aileron_rad]`, or the
    /// guidance references `[throttle, pitch_reference_rad, rudder_over_yaw_damper_rad,
    /// bank_reference_rad]`): `(obs, reward, terminated, truncated, features, meta, outcome)`.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: PyReadonlyArrayDyn<'py, f32>,
    ) -> PyResult<(
        Bound<'py, PyArray1<f32>>,
        f64,
        bool,
        bool,
        Vec<f64>,
        Option<f64>,
        &'static str,
    )> {
        if action.ndim() != 1 {
            return Err(bad(format!(
                "action: expected shape (4,), got {:?}",
                action.shape()
            )));
        }
        let a = action.as_slice().map_err(|e| bad(format!("action: {e}")))?;
        let a = check_action(a, self.space, &self.low, &self.high, "action").map_err(bad)?;
        let weights = self.weights;
        let started = self.started;
        let e = self.env_mut()?;
        if !started {
            return Err(bad("step before reset(): call reset() first".into()));
        }
        if e.done() {
            return Err(bad(
                "the episode is over (terminated or truncated): call reset() first".into(),
            ));
        }
        let s = py.allow_threads(|| step_one(e, &weights, &a));
        let obs = e.obs_vector().into_pyarray(py);
        Ok((
            obs,
            s.reward,
            s.terminated,
            s.truncated,
            s.features.to_vec(),
            s.meta,
            s.outcome.label(),
        ))
    }

    /// The true state now: `(t_s, north_m, east_m, height_m, airspeed_mps, alpha_rad)`.
    fn true_state(&self) -> PyResult<(f64, f64, f64, f64, f64, f64)> {
        let e = self.env_ref()?;
        let s = e.simulator().snapshot(e.wind());
        Ok((
            s.t_s,
            s.position_ned_m.x,
            s.position_ned_m.y,
            s.height_m,
            s.airspeed_mps,
            s.alpha_rad,
        ))
    }

    /// The privileged (true) state the policy does not see, in `PRIVILEGED_FIELDS` order.
    fn privileged<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let mut v = vec![0.0f32; PRIVILEGED_FIELDS.len()];
        self.env_ref()?.write_privileged(&mut v);
        Ok(v.into_pyarray(py))
    }

    /// The current episode's summary as JSON (seed, outcome, min height m, min airspeed m/s,
    /// steps, meta-objective, drawn max downdraft m/s).
    fn summary(&self) -> PyResult<String> {
        serde_json::to_string(&self.env_ref()?.summary()).map_err(|e| bad(format!("summary: {e}")))
    }

    /// The encounter's scenario name.
    #[getter]
    fn scenario_name(&self) -> PyResult<String> {
        Ok(self.env_ref()?.scenario().name.clone())
    }

    /// Whether the episode is over.
    #[getter]
    fn done(&self) -> PyResult<bool> {
        Ok(self.env_ref()?.done())
    }

    /// Whether `close()` was called.
    #[getter]
    fn closed(&self) -> bool {
        self.env.is_none()
    }

    /// Observation fields `[(name, unit)]` (the policy file's `observation_layout`).
    #[getter]
    fn obs_fields(&self) -> Vec<(String, String)> {
        fields(self.layout.fields())
    }

    /// The layout's name.
    #[getter]
    fn layout(&self) -> &'static str {
        self.layout.name()
    }

    /// Physical action bounds (low, high), `action_fields` order.
    #[getter]
    fn action_bounds(&self) -> (Vec<f32>, Vec<f32>) {
        (self.low.to_vec(), self.high.to_vec())
    }

    /// The action space's name (`surfaces` | `guidance` | `guidance-shaker` |
    /// `guidance-shaker-M[@LO-HI]`, either with `:speed-R[@LO-HI]`: the policy file's
    /// `action_space`).
    #[getter]
    fn action_space(&self) -> String {
        self.space.name()
    }

    /// Who commands thrust in the warning (`rule`: the thrust rule overrides the throttle
    /// output; `policy`: the output is flown) — the policy file's `thrust_authority`.
    #[getter]
    fn thrust_authority(&self) -> &'static str {
        self.thrust.as_str()
    }

    /// Action fields `[(name, unit)]` of the action space (the policy file's `action_layout`).
    #[getter]
    fn action_fields(&self) -> Vec<(String, String)> {
        fields(self.space.fields())
    }

    /// Free the simulator; later calls raise.
    fn close(&mut self) {
        self.env = None;
    }
}

/// N environments stepped in Rust on a thread pool with the GIL released. Autoreset: next
/// step (Gymnasium's `AutoresetMode.NEXT_STEP`): the step after an episode ends resets that
/// environment (the action is ignored) and returns its first observation with reward 0.
#[pyclass(module = "shearguard._shearguard", unsendable)]
struct RustVecEnv {
    envs: Vec<Env>,
    /// The seed of each environment's current episode.
    seeds: Vec<u64>,
    needs_reset: Vec<bool>,
    weights: [f64; N_FEATURES],
    layout: ObsLayout,
    space: ActionSpace,
    thrust: ThrustAuthority,
    low: [f32; 4],
    high: [f32; 4],
    pool: rayon::ThreadPool,
    started: bool,
    closed: bool,
}

/// The seed of the episode after one drawn with `seed`.
fn next_seed(seed: u64) -> u64 {
    shearguard_core::wind::mix_seed(seed.wrapping_add(0x9E37_79B9_7F4A_7C15))
}

#[pymethods]
impl RustVecEnv {
    #[new]
    #[pyo3(signature = (num_envs, *, threads=0, scenario=None, suite=None, protocol="paper", layout="instruments", warning="fixed", warning_jitter_s=0.0, rta_in_loop=false, weights=None, action_space="surfaces", thrust_rule=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        num_envs: usize,
        threads: usize,
        scenario: Option<&str>,
        suite: Option<&str>,
        protocol: &str,
        layout: &str,
        warning: &str,
        warning_jitter_s: f64,
        rta_in_loop: bool,
        weights: Option<Vec<f64>>,
        action_space: &str,
        thrust_rule: Option<&str>,
    ) -> PyResult<Self> {
        if num_envs == 0 {
            return Err(bad("num_envs: expected at least 1".into()));
        }
        let s = settings(
            scenario,
            suite,
            protocol,
            layout,
            warning,
            warning_jitter_s,
            rta_in_loop,
            weights,
            action_space,
            thrust_rule,
        )?;
        let envs = (0..num_envs)
            .map(|_| Env::with_mixture(&s.mixture, s.cfg))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| err("environment", &e))?;
        let (low, high) = envs[0].action_bounds();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| bad(format!("threads: {e}")))?;
        Ok(Self {
            envs,
            seeds: vec![0; num_envs],
            needs_reset: vec![false; num_envs],
            weights: s.weights,
            layout: s.cfg.layout,
            space: s.cfg.action_space,
            thrust: thrust_authority(&s.cfg),
            low,
            high,
            pool,
            started: false,
            closed: false,
        })
    }

    /// Reset every environment, `seeds[i]` for environment i: observations (N, obs_len) float32.
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seeds: Vec<u64>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        if self.closed {
            return Err(bad("the environment is closed".into()));
        }
        let n = self.envs.len();
        if seeds.len() != n {
            return Err(bad(format!(
                "seed: expected {n} seeds (one per environment), got {}",
                seeds.len()
            )));
        }
        let l = self.layout.len();
        let mut obs = vec![0.0f32; n * l];
        let envs = &mut self.envs;
        let pool = &self.pool;
        py.allow_threads(|| {
            pool.install(|| {
                envs.par_iter_mut()
                    .zip(obs.par_chunks_mut(l))
                    .zip(seeds.par_iter())
                    .map(|((e, o), &s)| {
                        e.reset(s)?;
                        e.write_obs(o);
                        Ok(())
                    })
                    .collect::<Result<Vec<()>, env::EnvError>>()
            })
        })
        .map_err(|e| err("reset", &e))?;
        self.seeds = seeds;
        self.needs_reset = vec![false; n];
        self.started = true;
        obs.into_pyarray(py).reshape([n, l])
    }

    /// One control period for every environment with physical actions (N, 4):
    /// `(obs (N, L) f32, rewards (N,), terminated (N,), truncated (N,), features (N, 7),
    /// meta (N,) NaN where no episode ended, reset (N,) bool: this step was an autoreset)`.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArrayDyn<'py, f32>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
    )> {
        if self.closed {
            return Err(bad("the environment is closed".into()));
        }
        if !self.started {
            return Err(bad("step before reset(): call reset() first".into()));
        }
        let n = self.envs.len();
        if actions.shape() != [n, 4] {
            return Err(bad(format!(
                "actions: expected shape ({n}, 4), got {:?}",
                actions.shape()
            )));
        }
        let flat = actions
            .as_slice()
            .map_err(|e| bad(format!("actions: {e}")))?;
        // Every row is checked before any environment moves.
        let mut acts = Vec::with_capacity(n);
        for (i, row) in flat.chunks(4).enumerate() {
            acts.push(
                check_action(
                    row,
                    self.space,
                    &self.low,
                    &self.high,
                    &format!("actions[{i}]"),
                )
                .map_err(bad)?,
            );
        }
        let l = self.layout.len();
        let mut obs = vec![0.0f32; n * l];
        let weights = self.weights;
        let envs = &mut self.envs;
        let seeds = &mut self.seeds;
        let needs = &mut self.needs_reset;
        let pool = &self.pool;
        let results: Vec<(Stepped, bool)> = py
            .allow_threads(|| {
                pool.install(|| {
                    envs.par_iter_mut()
                        .zip(obs.par_chunks_mut(l))
                        .zip(acts.par_iter())
                        .zip(seeds.par_iter_mut())
                        .zip(needs.par_iter_mut())
                        .map(|((((e, o), a), seed), need)| {
                            if *need {
                                *seed = next_seed(*seed);
                                e.reset(*seed)?;
                                e.write_obs(o);
                                *need = false;
                                let s = Stepped {
                                    reward: 0.0,
                                    terminated: false,
                                    truncated: false,
                                    features: [0.0; N_FEATURES],
                                    meta: None,
                                    outcome: Outcome::Running,
                                };
                                return Ok((s, true));
                            }
                            let s = step_one(e, &weights, a);
                            e.write_obs(o);
                            *need = s.terminated || s.truncated;
                            Ok((s, false))
                        })
                        .collect::<Result<Vec<_>, env::EnvError>>()
                })
            })
            .map_err(|e| err("autoreset", &e))?;
        let rewards: Vec<f64> = results.iter().map(|(s, _)| s.reward).collect();
        let term: Vec<bool> = results.iter().map(|(s, _)| s.terminated).collect();
        let trunc: Vec<bool> = results.iter().map(|(s, _)| s.truncated).collect();
        let feats: Vec<f64> = results.iter().flat_map(|(s, _)| s.features).collect();
        let meta: Vec<f64> = results
            .iter()
            .map(|(s, _)| s.meta.unwrap_or(f64::NAN))
            .collect();
        let reset: Vec<bool> = results.iter().map(|(_, r)| *r).collect();
        Ok((
            obs.into_pyarray(py).reshape([n, l])?,
            rewards.into_pyarray(py),
            term.into_pyarray(py),
            trunc.into_pyarray(py),
            feats.into_pyarray(py).reshape([n, N_FEATURES])?,
            meta.into_pyarray(py),
            reset.into_pyarray(py),
        ))
    }

    /// Number of environments.
    #[getter]
    fn num_envs(&self) -> usize {
        self.envs.len()
    }

    /// The seed of each environment's current episode (after an autoreset, the next one of its
    /// sequence).
    #[getter]
    fn seeds(&self) -> Vec<u64> {
        self.seeds.clone()
    }

    /// Threads of the pool.
    #[getter]
    fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    /// Observation fields `[(name, unit)]`.
    #[getter]
    fn obs_fields(&self) -> Vec<(String, String)> {
        fields(self.layout.fields())
    }

    /// Physical action bounds (low, high).
    #[getter]
    fn action_bounds(&self) -> (Vec<f32>, Vec<f32>) {
        (self.low.to_vec(), self.high.to_vec())
    }

    /// The action space's name (`surfaces` | `guidance` | `guidance-shaker` |
    /// `guidance-shaker-M[@LO-HI]`, either with `:speed-R[@LO-HI]`).
    #[getter]
    fn action_space(&self) -> String {
        self.space.name()
    }

    /// Who commands thrust in the warning (`rule` | `policy`): the policy file's
    /// `thrust_authority`.
    #[getter]
    fn thrust_authority(&self) -> &'static str {
        self.thrust.as_str()
    }

    /// Action fields `[(name, unit)]` of the action space.
    #[getter]
    fn action_fields(&self) -> Vec<(String, String)> {
        fields(self.space.fields())
    }

    /// Free the simulators; later calls raise.
    fn close(&mut self) {
        self.envs.truncate(1);
        self.closed = true;
    }
}

fn warning_mode(w: &str) -> PyResult<WarningMode> {
    match w {
        "fixed" => Ok(WarningMode::Fixed),
        "detector" => Ok(WarningMode::Detector),
        o => Err(bad(format!(
            "warning `{o}`: expected `fixed` or `detector`"
        ))),
    }
}

fn rta_mode(on: bool) -> RtaMode {
    if on { RtaMode::On } else { RtaMode::Off }
}

/// `shearguard simulate`: `(trajectory CSV text, summary JSON)`, the CLI's `--out` file and
/// `--json` summary.
#[pyfunction]
#[pyo3(signature = (scenario, controller="procedure", *, warning="fixed", rta=true, seed=None))]
fn simulate(
    py: Python<'_>,
    scenario: &str,
    controller: &str,
    warning: &str,
    rta: bool,
    seed: Option<u64>,
) -> PyResult<(String, String)> {
    let warning = warning_mode(warning)?;
    let sc = scenario::load(scenario).map_err(|e| err(&format!("scenario `{scenario}`"), &e))?;
    let spec = shearguard_guidance::control::with_rta(controller, rta_mode(rta));
    // The controller error names the spec itself.
    let mut c =
        shearguard_guidance::control::build_for(&spec, &sc).map_err(|e| bad(message(&e)))?;
    let (csv, summary) = py.allow_threads(|| {
        let flight = shearguard_guidance::episode::fly(&sc, c.as_mut(), warning, seed);
        let ep = &flight.episode;
        let mut csv = Vec::new();
        shearguard_core::sim::run::write_csv(&ep.rows, &mut csv).expect("writing to memory");
        let m = &ep.metrics;
        let summary = serde_json::json!({
            "scenario": sc.name,
            "controls": spec,
            "outcome": ep.outcome,
            "end_time_s": ep.end_time_s,
            "min_height_m": m.min_height_m,
            "min_airspeed_mps": m.min_airspeed_mps,
            "max_alpha_deg": m.max_alpha_rad.to_degrees(),
            "peak_abs_pitch_deg": m.peak_abs_pitch_rad.to_degrees(),
            "peak_abs_roll_deg": m.peak_abs_roll_rad.to_degrees(),
            "peak_abs_yaw_change_deg": m.peak_abs_yaw_change_rad.to_degrees(),
            "time_above_stick_shaker_s": m.time_above_shaker_s,
            "rta": flight.assurance,
            "peak_f_factor": ep.peak_f_factor,
            "peak_f_factor_1km": ep.peak_f_factor_1km,
            "warning_s": flight.warning_s,
        });
        (csv, summary)
    });
    let csv = String::from_utf8(csv).map_err(|e| bad(format!("trajectory CSV: {e}")))?;
    Ok((csv, summary.to_string()))
}

/// `shearguard evaluate`: `(metrics.csv text, summary markdown without timing)`.
#[pyfunction]
#[pyo3(signature = (suite, controllers, *, warning="fixed", rta=true, jobs=0, shard=None, seeds_per_case=1, draws=None))]
#[allow(clippy::too_many_arguments)]
fn evaluate(
    py: Python<'_>,
    suite: &str,
    controllers: Vec<String>,
    warning: &str,
    rta: bool,
    jobs: usize,
    shard: Option<&str>,
    seeds_per_case: usize,
    draws: Option<u64>,
) -> PyResult<(String, String)> {
    let warning = warning_mode(warning)?;
    if seeds_per_case == 0 {
        return Err(bad("seeds_per_case: expected at least 1".into()));
    }
    let shard = shard
        .map(|s| s.parse::<Shard>())
        .transpose()
        .map_err(|e| bad(format!("shard: {e}")))?;
    let (file, path) =
        scenario::load_suite(suite).map_err(|e| err(&format!("suite `{suite}`"), &e))?;
    let cases = match draws {
        Some(n) => scenario::load_training_mixture(suite)
            .map_err(|e| err(&format!("suite `{suite}` as a training distribution"), &e))?
            .draw_cases((1..=n).map(|k| campaign::DRAW_SEED_BASE + k)),
        None => file.expand(),
    };
    let spec = CampaignSpec {
        controllers: controllers
            .iter()
            .map(|c| shearguard_guidance::control::with_rta(c, rta_mode(rta)))
            .collect(),
        cases,
        warning,
        jobs,
        shard,
        seeds_per_case,
    };
    campaign::check_controllers(&spec.controllers).map_err(|e| err("controllers", &e))?;
    let result = py
        .allow_threads(|| campaign::run(&spec, false))
        .map_err(|e| err(&format!("suite {}", path.display()), &e))?;
    let mut csv = Vec::new();
    campaign::write_metrics_csv(&result.rows, &mut csv).expect("writing to memory");
    let md = campaign::summarize(&result.rows).to_markdown();
    let csv = String::from_utf8(csv).map_err(|e| bad(format!("metrics CSV: {e}")))?;
    Ok((csv, md))
}

/// `shearguard evaluate merge` on metrics CSV texts: `parts` is `[(label, csv text)]` (the label
/// names the part in errors, as a file name would): `(merged metrics.csv text, summary markdown)`.
#[pyfunction]
fn merge_metrics(parts: Vec<(String, String)>) -> PyResult<(String, String)> {
    let mut files = Vec::with_capacity(parts.len());
    for (label, text) in &parts {
        let path = std::path::PathBuf::from(label);
        let rows = campaign::parse_metrics_csv(std::io::Cursor::new(text.as_bytes()), &path)
            .map_err(|e| err("merge", &e))?;
        files.push((path, rows));
    }
    let rows = campaign::merge(&files).map_err(|e| err("merge", &e))?;
    let mut csv = Vec::new();
    campaign::write_metrics_csv(&rows, &mut csv).expect("writing to memory");
    let md = campaign::summarize(&rows).to_markdown();
    let csv = String::from_utf8(csv).map_err(|e| bad(format!("metrics CSV: {e}")))?;
    Ok((csv, md))
}

/// A dense layer from `(weight rows [n_out][n_in], bias [n_out])` (torch's `Linear` order).
fn dense(
    what: &str,
    (rows, bias): (Vec<Vec<f32>>, Vec<f32>),
) -> PyResult<shearguard_guidance::format::policy::Dense> {
    let n_out = rows.len();
    let n_in = rows.first().map_or(0, Vec::len);
    if n_out == 0 || n_in == 0 || rows.iter().any(|r| r.len() != n_in) {
        return Err(bad(format!(
            "{what}: expected a non-empty rectangular weight matrix [n_out][n_in]"
        )));
    }
    Ok(shearguard_guidance::format::policy::Dense {
        n_in,
        n_out,
        weight: rows.into_iter().flatten().collect(),
        bias,
    })
}

/// The action space of an exported policy: `spec` (`surfaces` | `guidance:DEG`) with the bounds
/// `given` checked against it, or (no `spec`) the space the bounds `given` are (the surfaces' when
/// none are given), under the 737's actuator profile `profile`. Returns the space and its bounds.
fn export_space(
    spec: Option<&str>,
    given: Option<([f32; 4], [f32; 4])>,
    profile: &str,
) -> PyResult<(ActionSpace, [f32; 4], [f32; 4])> {
    let ac = shearguard_core::sim::aircraft::Aircraft::b737_800(profile)
        .map_err(|e| err("profile", &e))?;
    let p = &ac.profile;
    let space = match (spec, given) {
        (Some(spec), _) => ActionSpace::parse(spec).map_err(|e| err("action_space", &e))?,
        (None, None) => ActionSpace::Surfaces,
        (None, Some((lo, hi))) => ActionSpace::of_bounds(&lo, &hi, p).ok_or_else(|| {
            let (slo, shi) = ActionSpace::Surfaces.bounds(p);
            bad(format!(
                "action bounds low {lo:?} high {hi:?}: not a known action space under actuator \
                 profile `{profile}` (the surfaces' low {slo:?} high {shi:?}, or a guidance \
                 space's: throttle [{max}, {max}], pitch reference CENTRE ± 10° with CENTRE \
                 0..15°, rudder over the yaw damper ± 5°, bank ± 15°); pass action_space to \
                 name the space, profile for another actuator profile",
                max = p.throttle_max
            ))
        })?,
    };
    let (low, high) = given.unwrap_or_else(|| space.bounds(p));
    shearguard_guidance::control::onnx_policy::check_bounds(space, &low, &high, p).map_err(
        |e| {
            err(
                &format!("action bounds of action_space `{}`", space.name()),
                &e,
            )
        },
    )?;
    Ok((space, low, high))
}

/// Write a tanh-MLP actor as a shearguard policy file (the layouts, bounds and metadata the
/// daemon and campaigns read; `format::onnx`). `output_space="physical"`: the output layer
/// gives physical actions clipped to `[action_low, action_high]` (Stable-Baselines3's Box
/// convention), rescaled here into the file's canonical `[-1, 1]` output (a channel fixed at
/// one value, a guidance policy's TOGA throttle, gets a zero row: its output is the value);
/// `"canonical"`: the output is already canonical. Observation normalisation
/// `(obs - mean) / sqrt(var + 1e-8)`, clipped to ±10, inside the graph (mean 0 and var 1 - 1e-8
/// for none). The action space: `action_space` (`surfaces` | `guidance:DEG`) or the one the
/// bounds are (`export_space`); a guidance file gets the trainer's metadata
/// (`action_space = guidance`, its `action_order`, `thrust_authority = policy`).
#[pyfunction]
#[pyo3(signature = (path, *, layout, hidden, output, obs_mean, obs_var, action_low=None, action_high=None, output_space="physical", metadata=None, action_space=None, profile="paper", thrust_authority=None))]
#[allow(clippy::too_many_arguments)]
fn export_policy(
    path: &str,
    layout: &str,
    hidden: Vec<(Vec<Vec<f32>>, Vec<f32>)>,
    output: (Vec<Vec<f32>>, Vec<f32>),
    obs_mean: Vec<f32>,
    obs_var: Vec<f32>,
    action_low: Option<[f32; 4]>,
    action_high: Option<[f32; 4]>,
    output_space: &str,
    metadata: Option<std::collections::BTreeMap<String, String>>,
    action_space: Option<&str>,
    profile: &str,
    thrust_authority: Option<&str>,
) -> PyResult<()> {
    let layout = ObsLayout::parse(layout).map_err(|e| err("layout", &e))?;
    if obs_mean.len() != layout.len() || obs_var.len() != layout.len() {
        return Err(bad(format!(
            "obs_mean/obs_var: expected {} values each (layout `{}`), got {} and {}",
            layout.len(),
            layout.name(),
            obs_mean.len(),
            obs_var.len()
        )));
    }
    let given = match (action_low, action_high) {
        (Some(l), Some(h)) => Some((l, h)),
        (None, None) => None,
        _ => {
            return Err(bad(
                "action_low and action_high: give both or neither".into()
            ));
        }
    };
    let (space, action_low, action_high) = export_space(action_space, given, profile)?;
    let hidden = hidden
        .into_iter()
        .enumerate()
        .map(|(i, l)| dense(&format!("hidden[{i}]"), l))
        .collect::<PyResult<Vec<_>>>()?;
    let mut out = dense("output", output)?;
    if out.n_out != 4 {
        return Err(bad(format!(
            "output: expected 4 actions, got {}",
            out.n_out
        )));
    }
    match output_space {
        "canonical" => {}
        "physical" => {
            for i in 0..4 {
                let half = (action_high[i] - action_low[i]) * 0.5;
                let mid = (action_high[i] + action_low[i]) * 0.5;
                let row = &mut out.weight[i * out.n_in..(i + 1) * out.n_in];
                if half == 0.0 {
                    // One value (checked by `export_space`): the file's output is its mid-point
                    // whatever the network gives, as the Box clip makes it in training.
                    row.fill(0.0);
                    out.bias[i] = 0.0;
                    continue;
                }
                if half.is_nan() || half < 0.0 {
                    return Err(bad(format!("action bounds [{i}]: low must be below high")));
                }
                for w in row {
                    *w /= half;
                }
                out.bias[i] = (out.bias[i] - mid) / half;
            }
        }
        o => {
            return Err(bad(format!(
                "output_space `{o}`: expected `physical` or `canonical`"
            )));
        }
    }
    let mut meta = metadata.unwrap_or_default();
    meta.entry("algorithm".into())
        .or_insert_with(|| "external".into());
    if let Some(v) = meta.get(ACTION_SPACE_KEY)
        && *v != space.name()
    {
        return Err(bad(format!(
            "metadata `{ACTION_SPACE_KEY}` = `{v}`: the action bounds are the `{}` space's",
            space.name()
        )));
    }
    meta.insert(
        "action_order".into(),
        space.fields().map(|f| f.name).join(","),
    );
    // Who commands thrust: the argument, or the metadata's value (both: they must agree); a
    // guidance file's TOGA output is flown (trained with the thrust rule off), so it is
    // `policy` when neither says, and `rule` is refused for it.
    let given = match (thrust_authority, meta.get(THRUST_AUTHORITY_KEY)) {
        (Some(a), Some(m)) if a != m => {
            return Err(bad(format!(
                "thrust_authority `{a}` and metadata `{THRUST_AUTHORITY_KEY}` = `{m}` disagree"
            )));
        }
        (Some(a), _) => Some(a.to_string()),
        (None, m) => m.cloned(),
    };
    let given = given
        .map(|v| {
            ThrustAuthority::parse(&v).ok_or_else(|| {
                bad(format!(
                    "thrust_authority: metadata `{THRUST_AUTHORITY_KEY}` is `{v}`; expected \
                     `policy` or `rule`"
                ))
            })
        })
        .transpose()?;
    let authority = match (space, given) {
        (ActionSpace::Surfaces, a) => a,
        (_, None | Some(ThrustAuthority::Policy)) => Some(ThrustAuthority::Policy),
        (_, Some(ThrustAuthority::Rule)) => {
            return Err(bad(format!(
                "metadata `{THRUST_AUTHORITY_KEY}` = `rule`: a guidance policy commands TOGA \
                 itself (`{}`)",
                ThrustAuthority::Policy.as_str()
            )));
        }
    };
    if let Some(a) = authority {
        meta.insert(THRUST_AUTHORITY_KEY.into(), a.as_str().into());
    }
    if space != ActionSpace::Surfaces {
        meta.insert(ACTION_SPACE_KEY.into(), space.name());
    }
    let net = shearguard_guidance::format::policy::PolicyNet {
        layout: layout.name().to_string(),
        obs_names: layout.fields().iter().map(|f| f.name.to_string()).collect(),
        obs_units: layout.fields().iter().map(|f| f.unit.to_string()).collect(),
        obs_mean,
        obs_var,
        hidden,
        output: out,
        action_low,
        action_high,
        metadata: meta,
    };
    net.validate().map_err(|e| err("policy", &e))?;
    shearguard_guidance::format::onnx::write_onnx(&net, std::path::Path::new(path))
        .map_err(|e| err(path, &e))
}

/// A policy file's action space and fields: `(name, [(field, unit)], low, high)`, as the
/// controllers that fly it read them.
#[pyfunction]
#[allow(clippy::type_complexity)]
fn policy_action_space(
    path: &str,
) -> PyResult<(String, Vec<(String, String)>, Vec<f32>, Vec<f32>)> {
    let net = shearguard_guidance::format::onnx::read_onnx(std::path::Path::new(path))
        .map_err(|e| err(path, &e))?;
    let space = net
        .action_space()
        .map_err(|e| bad(format!("{path}: {e}")))?;
    Ok((
        space.name().to_string(),
        fields(space.fields()),
        net.action_low.to_vec(),
        net.action_high.to_vec(),
    ))
}

/// The policy file's actions in Rust (`format::onnx` read back, the graph's arithmetic) for
/// observations (N, L): physical actions (N, 4).
#[pyfunction]
fn policy_actions<'py>(
    py: Python<'py>,
    path: &str,
    obs: numpy::PyReadonlyArray2<'py, f32>,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let net = shearguard_guidance::format::onnx::read_onnx(std::path::Path::new(path))
        .map_err(|e| err(path, &e))?;
    let [n, l] = [obs.shape()[0], obs.shape()[1]];
    if l != net.n_obs() {
        return Err(bad(format!(
            "obs: expected (N, {}) for layout `{}`, got (N, {l})",
            net.n_obs(),
            net.layout
        )));
    }
    let flat = obs.as_slice().map_err(|e| bad(format!("obs: {e}")))?;
    let acts: Vec<f32> = net.forward_batch(flat, n).into_iter().flatten().collect();
    acts.into_pyarray(py).reshape([n, 4])
}

/// The reward of features `phi` under `weights`: `Σ sign_j w_j φ_j` (the trainer's).
#[pyfunction]
fn reward(weights: [f64; N_FEATURES], phi: [f64; N_FEATURES]) -> f64 {
    env::reward(&weights, &phi)
}

#[pymodule]
fn _shearguard(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("ShearguardError", m.py().get_type::<ShearguardError>())?;
    m.add_class::<RustEnv>()?;
    m.add_class::<RustVecEnv>()?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(reward, m)?)?;
    m.add_function(wrap_pyfunction!(merge_metrics, m)?)?;
    m.add_function(wrap_pyfunction!(export_policy, m)?)?;
    m.add_function(wrap_pyfunction!(policy_actions, m)?)?;
    m.add_function(wrap_pyfunction!(policy_action_space, m)?)?;
    m.add("FEATURE_NAMES", FEATURE_NAMES.to_vec())?;
    m.add("MANUAL_WEIGHTS", MANUAL_WEIGHTS.to_vec())?;
    m.add("PRIVILEGED_FIELDS", PRIVILEGED_FIELDS.to_vec())?;
    m.add("ACTION_FIELDS", fields(&ACTION_FIELDS))?;
    m.add("GUIDANCE_ACTION_FIELDS", fields(&GUIDANCE_ACTION_FIELDS))?;
    m.add(
        "LAYOUTS",
        ObsLayout::ALL
            .iter()
            .map(|l| (l.name(), fields(l.fields())))
            .collect::<Vec<_>>(),
    )?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    // Where the repository this module was built from lies: relative scenario and suite paths
    // that do not exist from the working directory are looked up there (python/shearguard).
    m.add("SOURCE_ROOT", concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))?;
    Ok(())
}

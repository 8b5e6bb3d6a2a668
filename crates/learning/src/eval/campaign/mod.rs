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

mod csv;
mod metrics;
mod summary;
pub use csv::*;
pub use metrics::*;
pub use summary::*;
#[cfg(test)]
mod tests;

/// The episode seeds of `evaluate --draws N` are this plus 1..=N (disjoint from the training
/// evaluations' 0xE7A1_0000 + k and from any seed a trainer's ChaCha8 stream is likely to hit);
/// shared by the CLI and the Python binding so both fly the same draws.
pub const DRAW_SEED_BASE: u64 = 0x0EA1_0000;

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
    /// No case of that id in the suite.
    #[error(
        "suite `{suite}` has no case `{case_id}` (its grid cases are listed by `scenario suite`; a draw of `evaluate --draws` is `draw<SEED>_<PART>`, as its metrics.csv names it)"
    )]
    UnknownCase {
        /// The suite as given.
        suite: String,
        /// The id asked for.
        case_id: String,
    },
    /// The suite cannot be read.
    #[error("suite `{suite}`")]
    Suite {
        /// The suite as given.
        suite: String,
        /// The cause (names the file and field).
        source: Box<ScenarioError>,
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
pub fn parallel_map<T: Send, E: Send>(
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

/// The case `case_id` of the suite `suite` (a name or path) as a campaign flies it: one of its
/// grid cases, or a draw `draw<SEED>_<PART>` of it read as a training distribution (the ids that
/// `evaluate --draws` writes), with the scenario it resolves to. Fly it with the campaign's seed,
/// [`run_seed`]`(&case, 0)`, to repeat that campaign's run.
///
/// # Errors
/// [`CampaignError::Suite`] (the suite cannot be read), [`CampaignError::UnknownCase`],
/// [`CampaignError::Scenario`] (the case's scenario cannot be resolved).
pub fn find_case(suite: &str, case_id: &str) -> Result<(SuiteCase, Scenario), CampaignError> {
    let suite_err = |e: ScenarioError| CampaignError::Suite {
        suite: suite.to_string(),
        source: Box::new(e),
    };
    let draw_seed = case_id
        .strip_prefix("draw")
        .and_then(|r| r.split_once('_'))
        .and_then(|(seed, _)| seed.parse::<u64>().ok());
    let case = match draw_seed {
        Some(seed) => scenario::load_training_mixture(suite)
            .map_err(suite_err)?
            .draw_cases([seed])
            .into_iter()
            .find(|c| c.id == case_id),
        None => scenario::load_suite(suite)
            .map_err(suite_err)?
            .0
            .expand()
            .into_iter()
            .find(|c| c.id == case_id),
    }
    .ok_or_else(|| CampaignError::UnknownCase {
        suite: suite.to_string(),
        case_id: case_id.to_string(),
    })?;
    let sc = scenario::load_with(case.scenario_ref(), &case.overrides).map_err(|source| {
        CampaignError::Scenario {
            case_id: case.id.clone(),
            source: Box::new(source),
        }
    })?;
    Ok((case, sc))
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

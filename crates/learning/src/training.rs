//! `shearguard train`: a training run with its files — learning-curve CSV, resumable checkpoints,
//! periodic greedy evaluations (the training distribution and a zero-shot scenario), and the
//! exported policy. The learning itself is [`crate::learn::ppo`] (pure); this module owns the
//! I/O around it.

use crate::learn::export;
use crate::learn::ppo::{IterationLog, TrainConfig, Trainer, TrainerState};
use serde::{Deserialize, Serialize};
use shearguard_core::fsutil::write_atomic;
use shearguard_core::scenario::{Scenario, TrainingMixture};
use shearguard_guidance::format::onnx;
use shearguard_guidance::format::policy::PolicyError;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Errors of a training run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TrainError {
    /// Environment.
    #[error(transparent)]
    Env(#[from] crate::env::EnvError),
    /// Export.
    #[error(transparent)]
    Policy(#[from] PolicyError),
    /// The run-time assurance envelope of the final policy.
    #[error(transparent)]
    Envelope(#[from] export::EnvelopeStampError),
    /// A file.
    #[error("{path}: {cause}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Cause.
        cause: std::io::Error,
    },
    /// A demonstrations file that cannot be read or was made for another run (never
    /// overwritten).
    #[error("demonstrations {path}: {reason}")]
    Demonstrations {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A checkpoint that cannot be read or does not fit.
    #[error("checkpoint {path}: {reason}")]
    Checkpoint {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

/// One periodic evaluation of the greedy policy.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalPoint {
    /// Iteration.
    pub iteration: u64,
    /// Environment steps.
    pub global_step: u64,
    /// Wall time since the run started (this process; resumed runs add the checkpoint's), s.
    pub wall_s: f64,
    /// Survival over the training-distribution draws.
    pub train_survival: f64,
    /// Mean minimum height over them, m.
    #[serde(with = "crate::learn::ppo::nan_null")]
    pub train_mean_min_height_m: f64,
    /// The zero-shot scenario (as written): survived?
    pub zero_shot_survived: bool,
    /// Its minimum height, m.
    #[serde(with = "crate::learn::ppo::nan_null")]
    pub zero_shot_min_height_m: f64,
}

/// What to do around the learning.
#[derive(Debug, Clone)]
pub struct RunFiles {
    /// Scenario name (recorded in the policy).
    pub scenario_name: String,
    /// The exported policy.
    pub out: PathBuf,
    /// Learning curve CSV (default: next to the policy, `NAME.curve.csv`).
    pub curve: PathBuf,
    /// Evaluations CSV (`NAME.eval.csv`).
    pub evals: PathBuf,
    /// Checkpoint file (`NAME.ckpt.json`), written every `checkpoint_every` iterations and at
    /// the end; a run resumes from it when it exists and `resume` is set.
    pub checkpoint: PathBuf,
    /// Iterations between checkpoints.
    pub checkpoint_every: u64,
    /// Resume from the checkpoint if present.
    pub resume: bool,
    /// Zero-shot scenario evaluated every `eval_every` iterations (e.g. paper-severe).
    pub zero_shot: Option<Scenario>,
    /// Iterations between evaluations (0: only at the end).
    pub eval_every: u64,
    /// Training-distribution draws per evaluation.
    pub eval_episodes: usize,
    /// Training-distribution draws the final policy flies for its run-time assurance envelope
    /// ([`export::stamp_envelope`]; default [`export::ENVELOPE_EPISODES`]).
    pub envelope_episodes: usize,
    /// The warm start's demonstrations (`NAME.demos.json`): read when the file exists and was
    /// made for this mixture, environment and warm start, else flown and written.
    pub demonstrations: PathBuf,
    /// The warm start's report (`NAME.bc.json`): the demonstrations' size and the teacher's
    /// survival, the regression's error per epoch.
    pub warm_start_report: PathBuf,
}

impl RunFiles {
    /// Defaults derived from the policy path.
    pub fn for_policy(out: &Path, scenario_name: &str) -> Self {
        let stem = out.with_extension("");
        let with = |ext: &str| PathBuf::from(format!("{}.{ext}", stem.display()));
        Self {
            scenario_name: scenario_name.to_string(),
            out: out.to_path_buf(),
            curve: with("curve.csv"),
            evals: with("eval.csv"),
            checkpoint: with("ckpt.json"),
            checkpoint_every: 10,
            resume: true,
            zero_shot: None,
            eval_every: 10,
            eval_episodes: 16,
            envelope_episodes: export::ENVELOPE_EPISODES,
            demonstrations: with("demos.json"),
            warm_start_report: with("bc.json"),
        }
    }
}

/// The result of a run.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// Learning curve.
    pub log: Vec<IterationLog>,
    /// Evaluations.
    pub evals: Vec<EvalPoint>,
    /// Wall time of this process, s.
    pub wall_s: f64,
    /// Whether it resumed from a checkpoint.
    pub resumed: bool,
    /// The warm start of a fresh run that has one.
    pub warm_start: Option<WarmStartReport>,
}

/// What the behaviour-cloning warm start did (written as `NAME.bc.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WarmStartReport {
    /// The settings.
    pub settings: crate::learn::bc::WarmStart,
    /// Teacher episodes flown.
    pub episodes: usize,
    /// Of which the teacher survived.
    pub survived: usize,
    /// Mean height the teacher lost from the take-over, m.
    pub mean_height_loss_m: f64,
    /// Demonstration rows.
    pub rows: usize,
    /// Whether the demonstrations were read from the file rather than flown.
    pub from_file: bool,
    /// Wall time to obtain the demonstrations, s.
    pub demonstrations_wall_s: f64,
    /// Mean squared error of the canonical action, before and after each epoch.
    pub mse_per_epoch: Vec<f64>,
    /// The DAgger iterations after the fit (empty without DAgger).
    #[serde(default)]
    pub dagger: Vec<crate::learn::dagger::DaggerIteration>,
    /// Wall time of the DAgger iterations, s.
    #[serde(default)]
    pub dagger_wall_s: f64,
}

/// The demonstrations file: the data and what it was made for.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct DemonstrationsFile {
    format: String,
    mixture: String,
    env: crate::env::EnvConfig,
    draws: usize,
    teacher_evaluations: usize,
    /// The teacher's α margin (absent in files made before it existed: none).
    #[serde(default)]
    teacher_alpha_margin_deg: Option<f64>,
    data: crate::learn::bc::Demonstrations,
}

const DEMONSTRATIONS_FORMAT: &str = "shearguard-demonstrations/1";

/// The warm start of a fresh run: demonstrations (from `files.demonstrations` if it fits),
/// the regression, the actor and normaliser set.
fn warm_start(
    t: &mut Trainer,
    mixture: &TrainingMixture,
    ws: crate::learn::bc::WarmStart,
    files: &RunFiles,
) -> Result<WarmStartReport, TrainError> {
    use crate::learn::bc;
    let cfg = t.learner.cfg.clone();
    let start = Instant::now();
    let path = &files.demonstrations;
    let bad = |reason: String| TrainError::Demonstrations {
        path: path.clone(),
        reason,
    };
    // An existing file is used if it was made for this run, else refused (never overwritten).
    let cached = match std::fs::read_to_string(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
        Err(source) => {
            return Err(TrainError::Io {
                path: path.clone(),
                cause: source,
            });
        }
        Ok(text) => {
            let f: DemonstrationsFile = serde_json::from_str(&text)
                .map_err(|e| bad(format!("not a demonstrations file: {e}")))?;
            if f.format != DEMONSTRATIONS_FORMAT {
                return Err(bad(format!(
                    "format `{}`, expected `{DEMONSTRATIONS_FORMAT}`",
                    f.format
                )));
            }
            let mut differ = Vec::new();
            if f.mixture != mixture.name {
                differ.push(format!(
                    "mixture `{}` (this run: `{}`)",
                    f.mixture, mixture.name
                ));
            }
            if f.env != cfg.env {
                differ.push("the environment configuration".to_string());
            }
            if f.draws != ws.draws || f.teacher_evaluations != ws.teacher_evaluations {
                differ.push(format!(
                    "bc:{}:{} (this run: bc:{}:{})",
                    f.draws, f.teacher_evaluations, ws.draws, ws.teacher_evaluations
                ));
            }
            if f.teacher_alpha_margin_deg != ws.teacher_alpha_margin_deg {
                differ.push(format!(
                    "the teacher's α margin {:?}° (this run: {:?}°)",
                    f.teacher_alpha_margin_deg, ws.teacher_alpha_margin_deg
                ));
            }
            if !differ.is_empty() {
                return Err(bad(format!(
                    "made for another run ({}); remove it or pass another --demonstrations",
                    differ.join(", ")
                )));
            }
            Some(f)
        }
    };
    let from_file = cached.is_some();
    let data = match cached {
        Some(f) => f.data,
        None => {
            let data = bc::demonstrations(mixture, cfg.env, &ws, cfg.ppo.threads)?;
            let file = DemonstrationsFile {
                format: DEMONSTRATIONS_FORMAT.into(),
                mixture: mixture.name.clone(),
                env: cfg.env,
                draws: ws.draws,
                teacher_evaluations: ws.teacher_evaluations,
                teacher_alpha_margin_deg: ws.teacher_alpha_margin_deg,
                data,
            };
            let json = serde_json::to_vec(&file).map_err(|e| bad(e.to_string()))?;
            write_atomic(path, &json)?;
            file.data
        }
    };
    let demonstrations_wall_s = start.elapsed().as_secs_f64();
    let shape = crate::learn::nn::MlpShape::new(&t.learner.agent.actor_sizes)
        .with_activation(t.learner.agent.activation);
    let mut mlp = t.learner.agent.actor[..shape.n_params()].to_vec();
    let mut rms = crate::learn::ppo::RunningMeanStd::new(data.n_obs);
    rms.update(&data.obs);
    let fit = bc::fit(
        &shape,
        &mut mlp,
        &|x, out| rms.normalize(x, out),
        &data,
        &ws,
        cfg.seed,
    );
    // DAgger: the student (the fitted actor) flies, the bound re-planned from its states labels
    // them, the aggregate is fitted again.
    let dagger_start = Instant::now();
    let mut dagger = Vec::new();
    let mut data = data;
    if let Some(dg) = ws.dagger {
        use crate::learn::dagger;
        for it in 0..dg.iterations {
            let before = data.len();
            let student = dagger::Student {
                shape: &shape,
                params: &mlp,
                rms: &rms,
            };
            let mut rep = dagger::iterate(
                mixture,
                cfg.env,
                &student,
                &dg,
                ws.teacher_alpha_margin_deg,
                it,
                cfg.ppo.threads,
                &mut data,
            )?;
            rms.update(&data.obs[before * data.n_obs..]);
            let refit = bc::fit(
                &shape,
                &mut mlp,
                &|x, out| rms.normalize(x, out),
                &data,
                &ws,
                cfg.seed.wrapping_add(1 + it as u64),
            );
            rep.mse_after = refit.mse_per_epoch.last().copied().unwrap_or(f64::NAN);
            dagger.push(rep);
        }
    }
    let dagger_wall_s = dagger_start.elapsed().as_secs_f64();
    t.warm_start(&mlp, rms);
    let report = WarmStartReport {
        dagger,
        dagger_wall_s,
        settings: ws,
        episodes: data.episodes,
        survived: data.survived,
        mean_height_loss_m: data.mean_height_loss_m,
        rows: data.len(),
        from_file,
        demonstrations_wall_s,
        mse_per_epoch: fit.mse_per_epoch,
    };
    let json = serde_json::to_vec_pretty(&report).map_err(|e| TrainError::Checkpoint {
        path: files.warm_start_report.clone(),
        reason: e.to_string(),
    })?;
    write_atomic(&files.warm_start_report, &json)?;
    Ok(report)
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> TrainError + '_ {
    move |source| TrainError::Io {
        path: path.to_path_buf(),
        cause: source,
    }
}

impl From<shearguard_core::fsutil::WriteError> for TrainError {
    fn from(e: shearguard_core::fsutil::WriteError) -> Self {
        TrainError::Io {
            path: e.path,
            cause: e.cause,
        }
    }
}

/// The learning curve as CSV (one row per iteration; η by feature name).
pub fn curve_csv(log: &[IterationLog]) -> String {
    let mut s = String::from(
        "iteration,global_step,episodes,episodes_now,mean_manual_return,mean_meta,survival,mean_min_height_m,",
    );
    s += &crate::env::FEATURE_NAMES
        .iter()
        .map(|n| format!("eta_{n}"))
        .collect::<Vec<_>>()
        .join(",");
    s += ",meta_grad_norm,meta_grad_cos,policy_loss,value_loss,approx_kl,clip_fraction,explained_variance,action_std,learning_rate\n";
    for l in log {
        s += &format!(
            "{},{},{},{},{},{},{},{},",
            l.iteration,
            l.global_step,
            l.episodes,
            l.episodes_now,
            l.mean_manual_return,
            l.mean_meta,
            l.survival,
            l.mean_min_height_m
        );
        s += &l
            .eta
            .iter()
            .map(|v| format!("{v}"))
            .collect::<Vec<_>>()
            .join(",");
        s += &format!(
            ",{},{},{},{},{},{},{},{},{}\n",
            l.meta_grad_norm,
            l.meta_grad_cos,
            l.policy_loss,
            l.value_loss,
            l.approx_kl,
            l.clip_fraction,
            l.explained_variance,
            l.action_std,
            l.learning_rate
        );
    }
    s
}

fn evals_csv(e: &[EvalPoint]) -> String {
    let mut s = String::from(
        "iteration,global_step,wall_s,train_survival,train_mean_min_height_m,zero_shot_survived,zero_shot_min_height_m\n",
    );
    for p in e {
        s += &format!(
            "{},{},{:.2},{},{},{},{}\n",
            p.iteration,
            p.global_step,
            p.wall_s,
            p.train_survival,
            p.train_mean_min_height_m,
            p.zero_shot_survived,
            p.zero_shot_min_height_m
        );
    }
    s
}

/// Checkpoint file contents.
#[derive(Debug, Serialize, Deserialize)]
struct Checkpoint {
    format: String,
    scenario: String,
    wall_s: f64,
    evals: Vec<EvalPoint>,
    state: TrainerState,
}

const CHECKPOINT_FORMAT: &str = "shearguard-train-checkpoint-2";

/// The policy network of the trainer's current agent.
pub fn current_policy(
    t: &Trainer,
    scenario: &Scenario,
    name: &str,
) -> shearguard_guidance::format::policy::PolicyNet {
    let (lo, hi) = t
        .learner
        .cfg
        .env
        .action_space
        .bounds(&scenario.aircraft.profile);
    let extra = vec![
        ("iterations", t.learner.iteration.to_string()),
        ("global_step", t.learner.global_step.to_string()),
        (
            "eta",
            serde_json::to_string(&t.learner.log.last().map(|l| l.eta)).expect("eta serialises"),
        ),
    ];
    // No envelope here: the run's file gets the one derived from the states the final policy
    // reaches on training draws (`export::stamp_envelope`, in `run_mixture`). The rollouts'
    // min/max took in every stall's last state and every exploration excursion (roll ±π,
    // 15–144 m/s on `ar-ppo-ops`) and checked almost nothing.
    let meta = export::metadata(&t.learner.cfg, name, &extra);
    let env = &t.learner.cfg.env;
    export::policy_net(&t.learner.agent, env.layout, env.history, lo, hi, meta)
}

/// Evaluate the greedy policy: `n` training draws (fixed seeds 1..=n, disjoint from the
/// training seeds' stream) and the zero-shot scenario as written.
///
/// # Errors
/// Environment errors.
pub fn evaluate(
    t: &Trainer,
    mixture: &TrainingMixture,
    files: &RunFiles,
    wall_s: f64,
) -> Result<EvalPoint, TrainError> {
    let net = current_policy(t, mixture.first(), &files.scenario_name);
    // The operational runs are evaluated in their own environment (the detector's take-over,
    // the thrust rule); the paper-protocol ones as they always were (the fixed warning, no
    // jitter), so their shipped evaluation files reproduce.
    let run_env = t.learner.cfg.env;
    let env_cfg = if run_env.detector_warning || run_env.thrust_rule || run_env.errors.relative {
        run_env
    } else {
        crate::env::EnvConfig {
            layout: run_env.layout,
            history: run_env.history,
            ..Default::default()
        }
    };
    let n = files.eval_episodes.max(1);
    let seeds: Vec<u64> = (1..=n as u64).map(|s| 0xE7A1_0000 + s).collect();
    let results: Vec<_> = std::thread::scope(|sc| {
        let hs: Vec<_> = seeds
            .chunks(n.div_ceil(t.learner.cfg.ppo.threads.max(1)))
            .map(|ch| {
                let net = &net;
                sc.spawn(move || {
                    ch.iter()
                        .map(|&s| export::evaluate_net_in(net, mixture, env_cfg, s))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        hs.into_iter()
            .flat_map(|h| h.join().expect("evaluation thread"))
            .collect()
    });
    let mut surv = 0.0;
    let mut h = 0.0;
    for r in results {
        let r = r?;
        surv += f64::from(u8::from(r.success()));
        h += r.min_height_m;
    }
    let (zs, zh) = match &files.zero_shot {
        Some(z) => {
            let r = export::evaluate_net_with(&net, z, env_cfg, 0, false)?;
            (r.success(), r.min_height_m)
        }
        None => (false, f64::NAN),
    };
    Ok(EvalPoint {
        iteration: t.learner.iteration,
        global_step: t.learner.global_step,
        wall_s,
        train_survival: surv / n as f64,
        train_mean_min_height_m: h / n as f64,
        zero_shot_survived: zs,
        zero_shot_min_height_m: zh,
    })
}

/// Run (or resume) a training run to completion, writing the curve, evaluations, checkpoints
/// and the policy. `progress` is called after every iteration and evaluation.
///
/// # Errors
/// [`TrainError`] naming the file.
pub fn run(
    scenario: &Scenario,
    cfg: TrainConfig,
    files: &RunFiles,
    progress: &mut dyn FnMut(&Trainer, &IterationLog, Option<&EvalPoint>),
) -> Result<RunResult, TrainError> {
    run_mixture(&TrainingMixture::single(scenario), cfg, files, progress)
}

/// [`run`] on a training mixture (`train --suite`: a suite's parts with their draws).
///
/// # Errors
/// [`TrainError`] naming the file.
pub fn run_mixture(
    mixture: &TrainingMixture,
    cfg: TrainConfig,
    files: &RunFiles,
    progress: &mut dyn FnMut(&Trainer, &IterationLog, Option<&EvalPoint>),
) -> Result<RunResult, TrainError> {
    let start = Instant::now();
    let (mut t, mut evals, wall0, resumed) = if files.resume && files.checkpoint.exists() {
        let text = std::fs::read_to_string(&files.checkpoint).map_err(io_err(&files.checkpoint))?;
        let ck: Checkpoint = serde_json::from_str(&text).map_err(|e| TrainError::Checkpoint {
            path: files.checkpoint.clone(),
            reason: e.to_string(),
        })?;
        if ck.format != CHECKPOINT_FORMAT {
            return Err(TrainError::Checkpoint {
                path: files.checkpoint.clone(),
                reason: format!("format `{}`, expected `{CHECKPOINT_FORMAT}`", ck.format),
            });
        }
        if ck.state.learner.cfg != cfg {
            return Err(TrainError::Checkpoint {
                path: files.checkpoint.clone(),
                reason: "it belongs to a run with another configuration (algorithm, seed, steps, activation or hyperparameters; a checkpoint without an activation is libm-tanh); remove it or use --no-resume".into(),
            });
        }
        (
            Trainer::restore_mixture(mixture, ck.state)?,
            ck.evals,
            ck.wall_s,
            true,
        )
    } else {
        (Trainer::with_mixture(mixture, cfg)?, Vec::new(), 0.0, false)
    };
    let warm = match t.learner.cfg.warm_start {
        Some(ws) if !resumed => Some(warm_start(&mut t, mixture, ws, files)?),
        _ => None,
    };
    let save = |t: &Trainer, evals: &[EvalPoint], wall: f64| -> Result<(), TrainError> {
        let ck = Checkpoint {
            format: CHECKPOINT_FORMAT.into(),
            scenario: files.scenario_name.clone(),
            wall_s: wall,
            evals: evals.to_vec(),
            state: t.state(),
        };
        let json = serde_json::to_vec(&ck).map_err(|e| TrainError::Checkpoint {
            path: files.checkpoint.clone(),
            reason: e.to_string(),
        })?;
        write_atomic(&files.checkpoint, &json)?;
        write_atomic(&files.curve, curve_csv(&t.learner.log).as_bytes())?;
        Ok(write_atomic(&files.evals, evals_csv(evals).as_bytes())?)
    };
    while !t.finished() {
        let log = t.iterate();
        let wall = wall0 + start.elapsed().as_secs_f64();
        let mut ev = None;
        if (files.eval_every > 0 && t.learner.iteration % files.eval_every == 0) || t.finished() {
            let e = evaluate(&t, mixture, files, wall)?;
            evals.push(e);
            ev = evals.last().cloned();
        }
        progress(&t, &log, ev.as_ref());
        if t.learner.iteration % files.checkpoint_every.max(1) == 0 || t.finished() {
            save(&t, &evals, wall)?;
        }
    }
    let mut net = current_policy(&t, mixture.first(), &files.scenario_name);
    export::stamp_envelope(
        &mut net,
        mixture,
        t.learner.cfg.env,
        &export::envelope_seeds(t.learner.cfg.seed, files.envelope_episodes.max(1)),
        &shearguard_guidance::control::rta::EnvelopeRule::default(),
        t.learner.cfg.ppo.threads,
    )?;
    let bytes = onnx::to_onnx_bytes(&net)?;
    write_atomic(&files.out, &bytes)?;
    Ok(RunResult {
        log: t.learner.log.clone(),
        evals,
        wall_s: start.elapsed().as_secs_f64(),
        resumed,
        warm_start: warm,
    })
}

/// One learning curve read back from its CSV.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    /// Algorithm (from the file name `ALGO-sSEED.curve.csv`).
    pub algorithm: String,
    /// Seed.
    pub seed: u64,
    /// Environment steps per row.
    pub steps: Vec<f64>,
    /// Mean manual-reward return per row.
    pub manual_return: Vec<f64>,
    /// Mean meta-objective per row.
    pub meta: Vec<f64>,
    /// Survival per row.
    pub survival: Vec<f64>,
    /// η per row.
    pub eta: Vec<[f64; crate::env::N_FEATURES]>,
}

/// Read a learning-curve CSV written by [`run`] (columns by name).
///
/// # Errors
/// [`TrainError::Checkpoint`] naming the file, line and column.
pub fn read_curve(path: &Path) -> Result<Curve, TrainError> {
    let bad = |reason: String| TrainError::Checkpoint {
        path: path.to_path_buf(),
        reason,
    };
    let text = std::fs::read_to_string(path).map_err(io_err(path))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .ok_or_else(|| bad("empty file".into()))?
        .split(',')
        .collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .ok_or_else(|| bad(format!("no column `{name}`")))
    };
    let (c_step, c_ret, c_meta, c_surv) = (
        col("global_step")?,
        col("mean_manual_return")?,
        col("mean_meta")?,
        col("survival")?,
    );
    let c_eta: Vec<usize> = crate::env::FEATURE_NAMES
        .iter()
        .map(|n| col(&format!("eta_{n}")))
        .collect::<Result<_, _>>()?;
    let stem = path
        .file_name()
        .and_then(|s| s.to_str())
        .and_then(|s| s.strip_suffix(".curve.csv"))
        .ok_or_else(|| bad("the name must be ALGO-sSEED.curve.csv".into()))?;
    let (algorithm, seed) = stem
        .rsplit_once("-s")
        .and_then(|(a, s)| s.parse::<u64>().ok().map(|s| (a.to_string(), s)))
        .ok_or_else(|| bad("the name must be ALGO-sSEED.curve.csv".into()))?;
    let mut c = Curve {
        algorithm,
        seed,
        steps: vec![],
        manual_return: vec![],
        meta: vec![],
        survival: vec![],
        eta: vec![],
    };
    for (k, line) in lines.enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        let num = |i: usize| -> Result<f64, TrainError> {
            let s = f
                .get(i)
                .ok_or_else(|| bad(format!("line {}: too few fields", k + 2)))?;
            s.parse::<f64>().map_err(|_| {
                bad(format!(
                    "line {}, column `{}`: `{s}` is not a number",
                    k + 2,
                    header[i]
                ))
            })
        };
        c.steps.push(num(c_step)?);
        c.manual_return.push(num(c_ret)?);
        c.meta.push(num(c_meta)?);
        c.survival.push(num(c_surv)?);
        let mut e = [0.0; crate::env::N_FEATURES];
        for (j, &ci) in c_eta.iter().enumerate() {
            e[j] = num(ci)?;
        }
        c.eta.push(e);
    }
    Ok(c)
}

/// Trailing moving average over `w` rows, skipping non-finite values.
pub fn smooth(x: &[f64], w: usize) -> Vec<f64> {
    (0..x.len())
        .map(|i| {
            let lo = (i + 1).saturating_sub(w.max(1));
            let v: Vec<f64> = x[lo..=i]
                .iter()
                .copied()
                .filter(|v| v.is_finite())
                .collect();
            if v.is_empty() {
                f64::NAN
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            }
        })
        .collect()
}

/// Mean and (population) std across runs at each row index (rows up to the shortest run).
pub fn mean_std(runs: &[Vec<f64>]) -> (Vec<f64>, Vec<f64>) {
    let n = runs.iter().map(Vec::len).min().unwrap_or(0);
    let k = runs.len().max(1) as f64;
    let mut m = vec![0.0; n];
    let mut s = vec![0.0; n];
    for i in 0..n {
        let mu = runs.iter().map(|r| r[i]).sum::<f64>() / k;
        m[i] = mu;
        s[i] = (runs.iter().map(|r| (r[i] - mu).powi(2)).sum::<f64>() / k).sqrt();
    }
    (m, s)
}

/// The paper's Fig. 4 analogue — mean ± std over seeds of the (smoothed) manual-reward return,
/// meta-objective and survival against environment steps, both algorithms — and AR-PPO's η
/// trajectory (η_j/η0_j, mean over seeds), from the curve CSVs in `dir`. Writes
/// `learning-curves.{png,svg}` and `eta.{png,svg}` into `out`; returns the curves read.
///
/// # Errors
/// Reading or drawing.
pub fn learning_figures(
    dir: &Path,
    out: &Path,
    smooth_rows: usize,
) -> Result<Vec<Curve>, TrainError> {
    use crate::plot::{XyPanel, XySeries, xy_chart};
    let mut curves = Vec::new();
    let rd = std::fs::read_dir(dir).map_err(io_err(dir))?;
    let mut paths: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.to_str().is_some_and(|s| s.ends_with(".curve.csv")))
        .collect();
    paths.sort();
    for p in &paths {
        curves.push(read_curve(p)?);
    }
    if curves.is_empty() {
        return Err(TrainError::Checkpoint {
            path: dir.to_path_buf(),
            reason: "no *.curve.csv files".into(),
        });
    }
    std::fs::create_dir_all(out).map_err(io_err(out))?;
    let algos: Vec<String> = {
        let mut a: Vec<String> = curves.iter().map(|c| c.algorithm.clone()).collect();
        a.sort();
        a.dedup();
        a
    };
    let panel = |label: &str, pick: &dyn Fn(&Curve) -> &Vec<f64>| -> XyPanel {
        let mut series = Vec::new();
        for (ai, a) in algos.iter().enumerate() {
            let runs: Vec<&Curve> = curves.iter().filter(|c| &c.algorithm == a).collect();
            let sm: Vec<Vec<f64>> = runs.iter().map(|c| smooth(pick(c), smooth_rows)).collect();
            let (m, s) = mean_std(&sm);
            let x: Vec<f64> = runs[0].steps[..m.len()].iter().map(|v| v / 1e6).collect();
            let every = (m.len() / 25).max(1);
            let iv = (0..m.len())
                .map(|i| {
                    if i % every == 0 {
                        [m[i] - s[i], m[i] + s[i]]
                    } else {
                        [f64::NAN, f64::NAN]
                    }
                })
                .collect();
            series.push(XySeries {
                label: format!("{} (mean ± std, {} seeds)", a, runs.len()),
                x,
                y: m,
                color: ai,
                y_interval: Some(iv),
                ..Default::default()
            });
        }
        XyPanel {
            y_label: label.to_string(),
            series,
            legend: crate::plot::LegendPosition::LowerRight,
            ..Default::default()
        }
    };
    let panels = vec![
        panel("episode return (manual reward)", &|c| &c.manual_return),
        panel("meta-objective J", &|c| &c.meta),
        panel("survival (training episodes)", &|c| &c.survival),
    ];
    let perr = |e: crate::plot::PlotError| TrainError::Checkpoint {
        path: out.to_path_buf(),
        reason: e.to_string(),
    };
    for ext in ["png", "svg"] {
        xy_chart(
            &out.join(format!("learning-curves.{ext}")),
            "Learning curves on the 15 m/s training distribution (cf. the paper's Fig. 4)",
            "environment steps (millions)",
            &panels,
            None,
        )
        .map_err(perr)?;
    }
    if let Some(a) = algos.iter().find(|a| a.as_str() == "ar-ppo") {
        let runs: Vec<&Curve> = curves.iter().filter(|c| &c.algorithm == a).collect();
        let mut series = Vec::new();
        for j in 1..crate::env::N_FEATURES {
            let rel: Vec<Vec<f64>> = runs
                .iter()
                .map(|c| {
                    c.eta
                        .iter()
                        .map(|e| e[j] / crate::env::MANUAL_WEIGHTS[j])
                        .collect()
                })
                .collect();
            let (m, _) = mean_std(&rel);
            series.push(XySeries {
                label: crate::env::FEATURE_NAMES[j].to_string(),
                x: runs[0].steps[..m.len()].iter().map(|v| v / 1e6).collect(),
                y: m,
                color: j,
                ..Default::default()
            });
        }
        let p = XyPanel {
            y_label: "η / η0 (mean over seeds)".into(),
            series,
            legend: crate::plot::LegendPosition::UpperLeft,
            ..Default::default()
        };
        for ext in ["png", "svg"] {
            xy_chart(
                &out.join(format!("eta.{ext}")),
                "AR-PPO: learned reward weights relative to the manual ones",
                "environment steps (millions)",
                std::slice::from_ref(&p),
                None,
            )
            .map_err(perr)?;
        }
    }
    Ok(curves)
}

/// Training throughput.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TrainBench {
    /// Environment steps taken.
    pub steps: u64,
    /// Worker threads.
    pub threads: usize,
    /// Wall time, s.
    pub wall_s: f64,
    /// Process CPU time (user + system, all threads) over the run, s (10 ms resolution; `NaN`
    /// where `/proc/self/stat` cannot be read).
    #[serde(with = "crate::learn::ppo::nan_null")]
    pub cpu_s: f64,
    /// Environment steps per second, rollouts and PPO updates included.
    pub steps_per_s: f64,
    /// Of the wall time, the share spent in the first iteration's setup is excluded: steps/s
    /// over iterations 2… only.
    pub steady_steps_per_s: f64,
    /// Environment steps per CPU-second (less sensitive than steps/s to other jobs on the
    /// machine, as long as they leave the threads a core each now and then).
    #[serde(with = "crate::learn::ppo::nan_null")]
    pub steps_per_cpu_s: f64,
    /// Algorithm.
    pub algorithm: String,
    /// The hidden layers' tanh.
    pub activation: String,
}

/// This process's CPU time (user + system, every thread, exited ones included) from
/// `/proc/self/stat`, s; `None` off Linux.
fn process_cpu_s() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the parenthesised command name; utime and stime are fields 14 and 15.
    let rest = &s[s.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    // USER_HZ is 100 on every Linux architecture Rust targets.
    Some(ticks / 100.0)
}

/// Measure training throughput: `steps` environment steps of `algorithm` with the default
/// hyperparameters (and the tanh `activation`) on `scenario`, `threads` workers.
///
/// # Errors
/// Environment errors.
pub fn bench_train(
    scenario: &Scenario,
    algorithm: crate::learn::ppo::Algorithm,
    steps: u64,
    threads: usize,
    activation: crate::learn::nn::Activation,
) -> Result<TrainBench, TrainError> {
    use crate::learn::ppo::{MetaConfig, PpoConfig};
    let cfg = TrainConfig {
        algorithm,
        env: crate::env::EnvConfig::default(),
        ppo: PpoConfig {
            threads,
            activation,
            ..Default::default()
        },
        meta: MetaConfig::default(),
        seed: 1,
        total_steps: steps,
        warm_start: None,
        curriculum: None,
        reward_weights: None,
    };
    let cpu0 = process_cpu_s();
    let start = Instant::now();
    let mut t = Trainer::new(scenario, cfg)?;
    t.iterate();
    let after_first = Instant::now();
    let first_steps = t.learner.global_step;
    while !t.finished() {
        t.iterate();
    }
    let wall = start.elapsed().as_secs_f64();
    let steady = after_first.elapsed().as_secs_f64();
    let cpu_s = match (cpu0, process_cpu_s()) {
        (Some(a), Some(b)) => b - a,
        _ => f64::NAN,
    };
    Ok(TrainBench {
        steps: t.learner.global_step,
        threads,
        wall_s: wall,
        cpu_s,
        steps_per_s: t.learner.global_step as f64 / wall,
        steady_steps_per_s: (t.learner.global_step - first_steps) as f64 / steady.max(1e-9),
        steps_per_cpu_s: t.learner.global_step as f64 / cpu_s,
        algorithm: algorithm.name().into(),
        activation: activation.name().into(),
    })
}

/// Several training benchmarks run back to back, the activations alternating in each round,
/// and the speed-ups of each activation over the first one, round by round (on a shared
/// machine the ratio of neighbouring runs is steadier than either rate).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TrainBenchSeries {
    /// Every run, in the order run.
    pub runs: Vec<TrainBench>,
    /// Per activation after the first: (name, steps/s ratios to the first one's run in the
    /// same round, steps/CPU-s ratios).
    pub ratios: Vec<(String, Vec<f64>, Vec<f64>)>,
    /// Machine description.
    pub machine: String,
    /// Git revision of the build.
    pub git_revision: String,
}

/// `rounds` rounds of [`bench_train`] over `activations` (in that order in each round).
///
/// # Errors
/// Environment errors.
pub fn bench_train_series(
    scenario: &Scenario,
    algorithm: crate::learn::ppo::Algorithm,
    steps: u64,
    threads: usize,
    activations: &[crate::learn::nn::Activation],
    rounds: usize,
) -> Result<TrainBenchSeries, TrainError> {
    let mut runs = Vec::new();
    for _ in 0..rounds.max(1) {
        for &a in activations {
            runs.push(bench_train(scenario, algorithm, steps, threads, a)?);
        }
    }
    let k = activations.len();
    let ratios = (1..k)
        .map(|j| {
            let per: Vec<(f64, f64)> = runs
                .chunks(k)
                .map(|r| {
                    (
                        r[j].steps_per_s / r[0].steps_per_s,
                        r[j].steps_per_cpu_s / r[0].steps_per_cpu_s,
                    )
                })
                .collect();
            (
                activations[j].name().to_string(),
                per.iter().map(|p| p.0).collect(),
                per.iter().map(|p| p.1).collect(),
            )
        })
        .collect();
    Ok(TrainBenchSeries {
        runs,
        ratios,
        machine: shearguard_core::host::machine(),
        git_revision: shearguard_core::host::GIT_REVISION.into(),
    })
}

impl std::fmt::Display for TrainBenchSeries {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "{} ({})", self.machine, self.git_revision)?;
        for b in &self.runs {
            writeln!(
                f,
                "{} {}: {} environment steps in {:.2} s ({:.2} CPU-s) on {} threads: {:.0} steps/s ({:.0} after the first iteration; {:.0} per CPU-s), PPO updates included",
                b.algorithm,
                b.activation,
                b.steps,
                b.wall_s,
                b.cpu_s,
                b.threads,
                b.steps_per_s,
                b.steady_steps_per_s,
                b.steps_per_cpu_s
            )?;
        }
        let base = self
            .runs
            .first()
            .map(|b| b.activation.as_str())
            .unwrap_or("");
        for (name, r, rc) in &self.ratios {
            let span = |v: &[f64]| {
                let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                let mut s = v.to_vec();
                s.sort_by(f64::total_cmp);
                (s[s.len() / 2], lo, hi)
            };
            let (m, lo, hi) = span(r);
            let (mc, loc, hic) = span(rc);
            writeln!(
                f,
                "{name} / {base}: steps/s ×{m:.2} (median of {}; {lo:.2}–{hi:.2}), steps/CPU-s ×{mc:.2} ({loc:.2}–{hic:.2})",
                r.len()
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::bc::WarmStart;
    use crate::learn::ppo::{Algorithm, MetaConfig, PpoConfig};

    fn cfg(draws: usize) -> TrainConfig {
        TrainConfig {
            algorithm: Algorithm::MrPpo,
            env: crate::env::EnvConfig::default(),
            ppo: PpoConfig {
                num_envs: 2,
                num_steps: 20,
                minibatch: 20,
                epochs: 1,
                ..Default::default()
            },
            meta: MetaConfig::default(),
            seed: 3,
            total_steps: 40,
            warm_start: Some(WarmStart {
                draws,
                teacher_evaluations: 12,
                epochs: 2,
                critic_warmup_iterations: 1,
                ..WarmStart::default()
            }),
            curriculum: None,
            reward_weights: None,
        }
    }

    /// A scratch directory `TAG-PID`, the paper-nominal mixture and run files for a fresh,
    /// tiny run there (one evaluation episode, two envelope episodes).
    fn tiny_run(tag: &str) -> (std::path::PathBuf, TrainingMixture, RunFiles) {
        let dir = std::env::temp_dir().join(format!("{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let sc = shearguard_core::scenario::load("paper-nominal").unwrap();
        let mut files = RunFiles::for_policy(&dir.join("p.onnx"), "paper-nominal");
        files.resume = false;
        files.eval_episodes = 1;
        files.envelope_episodes = 2;
        (dir, TrainingMixture::single(&sc), files)
    }

    #[test]
    fn demonstrations_are_reused_when_they_fit_and_never_overwritten_when_they_do_not() {
        let (dir, mixture, files) = tiny_run("sg-demos");
        let mut quiet = |_: &Trainer, _: &IterationLog, _: Option<&EvalPoint>| {};
        // Flown and written.
        let a = run_mixture(&mixture, cfg(1), &files, &mut quiet).unwrap();
        let wa = a.warm_start.expect("a warm start");
        assert!(!wa.from_file && files.demonstrations.exists() && files.warm_start_report.exists());
        // Read back, same network.
        let b = run_mixture(&mixture, cfg(1), &files, &mut quiet).unwrap();
        assert!(b.warm_start.expect("a warm start").from_file);
        assert_eq!(
            a.log.last().unwrap().policy_loss,
            b.log.last().unwrap().policy_loss
        );
        // Made for another run: refused, the file untouched.
        let before = std::fs::read(&files.demonstrations).unwrap();
        let e = run_mixture(&mixture, cfg(2), &files, &mut quiet).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("demos.json") && msg.contains("bc:1:12"),
            "{msg}"
        );
        assert_eq!(std::fs::read(&files.demonstrations).unwrap(), before);
        // Not a demonstrations file: refused, untouched.
        std::fs::write(&files.demonstrations, b"{\"x\": 1}").unwrap();
        let e = run_mixture(&mixture, cfg(1), &files, &mut quiet).unwrap_err();
        assert!(e.to_string().contains("not a demonstrations file"), "{e}");
        assert_eq!(std::fs::read(&files.demonstrations).unwrap(), b"{\"x\": 1}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A guidance-space run takes a warm start: the teacher plans in the policy's class, the
    /// rows are its references, and the regression fits them.
    #[test]
    fn a_guidance_space_run_warm_starts_from_the_teacher_in_its_class() {
        let (dir, mixture, files) = tiny_run("sg-gdemos");
        let mut c = cfg(2);
        c.env.action_space =
            shearguard_guidance::format::obs::ActionSpace::parse("guidance:6").unwrap();
        let mut quiet = |_: &Trainer, _: &IterationLog, _: Option<&EvalPoint>| {};
        let r = run_mixture(&mixture, c, &files, &mut quiet).unwrap();
        let w = r.warm_start.expect("a warm start");
        assert_eq!(w.episodes, 2);
        assert!(w.survived >= 1 && w.rows > 0, "{w:?}");
        let (first, last) = (w.mse_per_epoch[0], *w.mse_per_epoch.last().unwrap());
        assert!(last < first, "the fit reduces the error: {first} -> {last}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

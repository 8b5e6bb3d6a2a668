//! The distillation pipeline behind `shearguard distill` and `shearguard bench distill`:
//!
//! 1. **Dataset** ([`super::dataset`]): the teacher — any controller spec, an ONNX policy
//!    file included — flies the training cases (a suite's cases, or `--episodes N` seeded draws
//!    of a scenario's `[randomize]` ranges) in parallel; its successful escapes are kept.
//! 2. **W-MSSA** per episode over the nine channels, then the labels: the teacher's pitch
//!    target (its reconstructed elevator seen through the follower's pitch loop), its
//!    reconstructed thrust lever and its synergistic mode ([`super::control_modes`]).
//! 3. **Modes and patterns**: the post-warning mode sequences, run-length encoded, mined with
//!    PrefixSpan (support as a fraction of the episodes, confidence of A → B, closed flag).
//! 4. **Rules**: a CART regression tree of the pitch target (or, with
//!    [`RulesFrom::Modes`], a Gini classification tree of the modes) over the flight-deck
//!    instruments, depth ≤ 4 and ≤ 8 leaves, a minimum leaf size; each leaf becomes a rule —
//!    thresholds rounded to pilot precision (once per tree node, so the rules still partition
//!    the instruments), the pitch target rounded to 0.5°, the thrust setting the leaf's
//!    majority thrust mode; sibling rules that end up with the same action are merged. A Gini
//!    classification tree of the modes is always fitted and reported; a depth-2 tree separating
//!    the seconds before the warning from those after it gives the trigger's description.
//! 5. **Closed-loop distillation** (DAgger/VIPER): the SOP follower flies the training cases
//!    with the teacher riding along; its visited states, relabelled by the teacher (W-MSSA over
//!    the student's states and the teacher's shadow commands), are added to the data, the tree
//!    is refitted, `k` times. Every iterate (0 = behavioural cloning) is scored by its own
//!    closed-loop flights on the training cases — survival, then mean minimum height — and the
//!    best is kept (the first on a tie).
//! 6. **Verification**: open-loop fidelity on the teacher's states and on the SOP's own states;
//!    closed loop on the evaluation suite and the zero-shot paper cases next to the teacher and
//!    the baselines, through the campaign's metrics and summary.
//!
//! Everything is deterministic for a given seed: the same configuration gives the same
//! `sop.toml`, byte for byte (parallel work is collected in input order).

use super::DistillError;
use super::cart::{Tree, TreeParams};
use super::control_modes::{self as modes, MinedPattern, Mode, ModeConfig, PitchMode, ThrustMode};
use super::dataset::{
    self, Case, ControllerFactory, DatasetError, Labels, Reconstruction, Rollout, Samples,
};
use super::mssa::WmssaConfig;
use crate::eval::campaign::{self, RunMetrics, Summary};
use serde::{Deserialize, Serialize};
use shearguard_core::contract::loops::LoopGains;
use shearguard_core::contract::{ControlInput, Controller};
use shearguard_core::scenario;
use shearguard_guidance::control::sop::SopFollower;
use shearguard_guidance::episode::{self, WarningMode};
use shearguard_guidance::format::sop::{
    Action, ClosedLoopRow, Conditions, FORMAT, Instrument, Interval, OpenLoop,
    PITCH_TARGET_RANGE_DEG, PitchLimit, Provenance, Roll, Rule, RuleStats, Sop, Thrust, Trigger,
    round_to,
};
use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

mod bench;
mod config;
mod files;
mod outcome;
mod rules;
pub use bench::*;
pub use config::*;
pub use outcome::*;
pub use rules::*;
#[cfg(test)]
mod tests;

/// The training cases of a configuration and their description.
///
/// # Errors
/// The suite or scenario cannot be loaded.
pub fn training_cases(cfg: &DistillConfig) -> Result<(Vec<Case>, String), PipelineError> {
    if cfg.episodes > 0 {
        let c = dataset::random_cases(&cfg.scenario, cfg.episodes, cfg.seed)?;
        Ok((
            c,
            format!(
                "{} seeded draws (seed {}) of the [randomize] ranges of `{}`",
                cfg.episodes, cfg.seed, cfg.scenario
            ),
        ))
    } else {
        let c = dataset::suite_cases(&cfg.suite)?;
        let n = c.len();
        Ok((c, format!("the {n} cases of suite `{}`", cfg.suite)))
    }
}

/// A labelled batch: rollouts with their reconstructions and labels.
struct Batch {
    rollouts: Vec<Rollout>,
    recs: Vec<Reconstruction>,
    labels: Vec<Labels>,
}

fn label_batch(rollouts: Vec<Rollout>, cfg: &DistillConfig) -> Result<Batch, PipelineError> {
    let g = LoopGains::default();
    let done = campaign::parallel_map(
        rollouts.len(),
        cfg.jobs,
        &|i| {
            let rec = dataset::reconstruct(&rollouts[i], &cfg.wmssa)?;
            let l = dataset::labels(&rollouts[i], &rec, &cfg.modes, &g, cfg.target_lookahead_s);
            Ok::<_, DatasetError>((rec, l))
        },
        &|| {},
    )?;
    let (recs, labels) = done.into_iter().unzip();
    Ok(Batch {
        rollouts,
        recs,
        labels,
    })
}

fn samples_of(
    b: &Batch,
    instruments: &[Instrument],
    iteration: usize,
    cfg: &DistillConfig,
) -> Samples {
    let mut s = Samples::new(instruments.to_vec());
    for (i, (r, l)) in b.rollouts.iter().zip(&b.labels).enumerate() {
        s.push(
            r,
            l,
            i,
            iteration,
            cfg.critical_weight,
            cfg.critical_margin_deg.to_radians(),
        );
    }
    s
}

/// Closed-loop score: survival fraction and mean minimum height.
fn score(rollouts: &[Rollout]) -> (f64, f64) {
    let n = rollouts.len().max(1) as f64;
    (
        rollouts.iter().filter(|r| r.survived()).count() as f64 / n,
        rollouts.iter().map(|r| r.min_height_m).sum::<f64>() / n,
    )
}

fn make_sop(rules: Vec<Rule>, trigger: &Conditions, trigger_acc: f64, title: &str) -> Sop {
    Sop {
        format: FORMAT.into(),
        title: title.into(),
        pitch_limit: None,
        trigger: Trigger {
            warning: true,
            source: Some(format!(
                "distilled: depth-2 CART separating the 5 s before the warning from the 2 s after it (accuracy {:.2})",
                trigger_acc
            )),
            accuracy: Some(round_to(trigger_acc, 0.0001)),
            when: *trigger,
        },
        rules,
        provenance: None,
    }
}

/// The SOP's pitch limit: the stick shaker when the teacher is a policy file whose loops cap its
/// pitch there (a `guidance-shaker` file), so that the SOP is flown as its teacher was; none
/// otherwise.
///
/// # Errors
/// The policy file's metadata cannot be read.
fn teacher_pitch_limit(t: &Teacher) -> Result<Option<PitchLimit>, PipelineError> {
    use shearguard_guidance::format::obs::ActionSpace;
    let Some(file) = t.file.as_ref().filter(|_| t.spec.starts_with("onnx")) else {
        return Ok(None);
    };
    let meta = shearguard_guidance::format::onnx::read_metadata_file(file)
        .map_err(|e| PipelineError::Config(format!("teacher {}: {e}", file.display())))?;
    Ok(ActionSpace::of_metadata(&meta, 0.0, 0.0)
        .ok()
        .and_then(ActionSpace::shaker_cap_margin)
        .map(|_| PitchLimit::StickShaker))
}

/// The teacher's name for titles (file stem of a policy, or the spec).
fn teacher_label(t: &Teacher) -> String {
    t.file
        .as_ref()
        .and_then(|f| f.file_stem())
        .and_then(|s| s.to_str())
        .map(str::to_string)
        .unwrap_or_else(|| t.spec.clone())
}

/// Run the pipeline.
///
/// # Errors
/// [`PipelineError`] naming the case, spec, file or setting.
pub fn distill(cfg: &DistillConfig) -> Result<DistillOutcome, PipelineError> {
    cfg.check()?;
    let t_total = Instant::now();
    let mut tm = Timings::default();
    let (cases, description) = training_cases(cfg)?;
    if cases.is_empty() {
        return Err(PipelineError::Config("no training cases".into()));
    }
    let teacher = dataset::spec_factory(&cfg.teacher.spec);
    // 1. The teacher's flights.
    let t0 = Instant::now();
    let flown = dataset::fly_cases(&cases, &teacher, None, cfg.warning, cfg.jobs)?;
    tm.teacher_rollouts_s = t0.elapsed().as_secs_f64();
    let n_flown = flown.len();
    let kept: Vec<Rollout> = flown.into_iter().filter(|r| r.survived()).collect();
    if kept.is_empty() {
        return Err(DatasetError::Empty(format!(
            "the teacher `{}` survived none of the {n_flown} training episodes",
            cfg.teacher.spec
        ))
        .into());
    }
    let throttle_max = kept[0].ctx.profile.throttle_max;
    // 2. W-MSSA and labels.
    let t0 = Instant::now();
    let batch0 = label_batch(kept, cfg)?;
    tm.wmssa_s = t0.elapsed().as_secs_f64();
    let instruments = dataset::instruments(cfg.with_alpha, cfg.with_f_factor);
    let samples0 = samples_of(&batch0, &instruments, 0, cfg);
    if samples0.is_empty() {
        return Err(DatasetError::Empty("no post-warning samples".into()).into());
    }
    // 3. Modes and patterns.
    let t0 = Instant::now();
    let db: Vec<Vec<Mode>> = batch0
        .labels
        .iter()
        .map(|l| modes::rle(&l.modes[l.first..]))
        .collect();
    let patterns = modes::mine(&db, cfg.min_support, cfg.max_pattern_len);
    tm.patterns_s = t0.elapsed().as_secs_f64();
    // 4. Trigger and the first tree.
    let t0 = Instant::now();
    let (trigger_tree, trigger_acc, trigger_when, _) = trigger_of(&batch0)?;
    tm.cart_s += t0.elapsed().as_secs_f64();
    let pitch_limit = teacher_pitch_limit(&cfg.teacher)?;
    let title = format!("Windshear escape ({})", teacher_label(&cfg.teacher));
    let title: String = title.chars().take(45).collect();
    // 5. Closed-loop iterations.
    let mut agg = samples0.clone();
    let mut iterates = Vec::new();
    let mut fitted: Vec<(Tree, Tree, Sop, RulePaths)> = Vec::new();
    for k in 0..=cfg.dagger_iters {
        let t0 = Instant::now();
        let (rules_tree, mode_tree, rules) = fit(&agg, cfg, throttle_max)?;
        let (rules, paths): (Vec<Rule>, RulePaths) = rules.into_iter().unzip();
        let mut sop = make_sop(rules, &trigger_when, trigger_acc, &title);
        sop.pitch_limit = pitch_limit;
        sop.validate("<distilled>")?;
        tm.cart_s += t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        let arc = Arc::new(sop.clone());
        let student = move |_: &Case| -> Result<Box<dyn Controller>, DatasetError> {
            Ok(Box::new(SopFollower::new(arc.clone())))
        };
        let rollouts = dataset::fly_cases(&cases, &student, Some(&teacher), cfg.warning, cfg.jobs)?;
        tm.dagger_rollouts_s += t0.elapsed().as_secs_f64();
        let (survival, h) = score(&rollouts);
        let t0 = Instant::now();
        let b = label_batch(rollouts, cfg)?;
        let own = samples_of(&b, &instruments, k + 1, cfg);
        tm.dagger_relabel_s += t0.elapsed().as_secs_f64();
        iterates.push(IterateSummary {
            iteration: k,
            samples: agg.len(),
            rules: sop.rules.len(),
            tree_depth: rules_tree.depth(),
            tree_leaves: rules_tree.n_leaves(),
            survival,
            min_height_mean_m: h,
            own_states: fidelity(&sop, &own),
        });
        if k < cfg.dagger_iters {
            agg.extend(&own);
        }
        fitted.push((rules_tree, mode_tree, sop, paths));
    }
    let selected = (0..iterates.len())
        .max_by(|&a, &b| {
            let (x, y) = (&iterates[a], &iterates[b]);
            x.survival
                .total_cmp(&y.survival)
                .then(x.min_height_mean_m.total_cmp(&y.min_height_mean_m))
                .then(b.cmp(&a))
        })
        .unwrap_or(0);
    let (rules_tree, mode_tree, mut sop, rule_paths) = fitted.swap_remove(selected);
    // 6. Fidelity.
    let teacher_states = fidelity(&sop, &samples0);
    let mode_accuracy = samples0
        .x
        .iter()
        .zip(&samples0.mode)
        .filter(|(row, m)| mode_tree.predict_class(row) == m.index())
        .count() as f64
        / samples0.len() as f64;
    let sop_states = iterates[selected].own_states;
    // Dataset facts.
    let post: Vec<&shearguard_core::contract::Observation> = samples0.obs.iter().collect();
    let frac = |f: &dyn Fn(&shearguard_core::contract::Observation) -> bool| {
        post.iter().filter(|o| f(o)).count() as f64 / post.len().max(1) as f64
    };
    let at_warning: Vec<&shearguard_core::contract::Observation> = batch0
        .rollouts
        .iter()
        .zip(&batch0.labels)
        .filter_map(|(r, l)| r.obs.get(l.first))
        .collect();
    let ds = DatasetSummary {
        description: description.clone(),
        episodes: n_flown,
        kept: batch0.rollouts.len(),
        samples: samples0.len(),
        mean_components: batch0.recs.iter().map(|r| r.components as f64).sum::<f64>()
            / batch0.recs.len() as f64,
        mean_energy_fraction: batch0.recs.iter().map(|r| r.energy_fraction).sum::<f64>()
            / batch0.recs.len() as f64,
        min_height_m: batch0
            .rollouts
            .iter()
            .map(|r| r.min_height_m)
            .fold(f64::INFINITY, f64::min),
        paper_trigger_fraction: frac(&|o| o.airspeed_rate_mps2 < -2.0 && o.height_m < 300.0),
        decel_2_fraction: frac(&|o| o.airspeed_rate_mps2 < -2.0),
        warning_airspeed_rate_median_mps2: super::dwt::median(
            &at_warning
                .iter()
                .map(|o| o.airspeed_rate_mps2)
                .collect::<Vec<_>>(),
        ),
        warning_height_median_m: super::dwt::median(
            &at_warning.iter().map(|o| o.height_m).collect::<Vec<_>>(),
        ),
    };
    // 7. Closed loop.
    let t0 = Instant::now();
    let closed_loop = if cfg.evaluate {
        evaluate(cfg, &sop)?
    } else {
        Vec::new()
    };
    tm.evaluation_s = t0.elapsed().as_secs_f64();
    // Provenance.
    let mut cl_rows = Vec::new();
    for g in &closed_loop {
        for r in &g.summary.overall {
            cl_rows.push(ClosedLoopRow {
                controller: r.controller.clone(),
                suite: g.name.clone(),
                runs: r.runs,
                survival: round_to(r.survival_rate, 0.0001),
                min_height_mean_m: round_to(r.min_height_mean_m, 0.1),
                min_height_worst_m: round_to(r.min_height_worst_m, 0.1),
            });
        }
    }
    let w = &cfg.wmssa;
    sop.provenance = Some(Provenance {
        source: "distilled".into(),
        generator: Some(format!(
            "shearguard {} distill",
            env!("CARGO_PKG_VERSION")
        )),
        git_revision: Some(shearguard_core::host::GIT_REVISION.into()),
        policy: Some(
            cfg.teacher
                .file
                .as_ref()
                .map(|f| f.display().to_string())
                .unwrap_or_else(|| cfg.teacher.spec.clone()),
        ),
        policy_sha256: cfg.teacher.sha256()?,
        teacher: Some(cfg.teacher.spec.clone()),
        dataset: Some(format!(
            "{description}, warning {}; {} of {n_flown} escapes kept; post-warning 10 Hz samples",
            format!("{:?}", cfg.warning).to_lowercase(),
            ds.kept
        )),
        episodes: Some(n_flown),
        episodes_kept: Some(ds.kept),
        samples: Some(iterates[selected].samples),
        features: Some(instruments.iter().map(|i| i.si_name().to_string()).collect()),
        rules_from: Some(match cfg.rules_from {
            RulesFrom::PitchTarget => "CART regression tree (squared error) of the teacher's pitch target; thrust = leaf majority thrust mode".into(),
            RulesFrom::Modes => "CART classification tree (Gini) of the synergistic modes; pitch = leaf mean pitch target".into(),
        }),
        tree_depth: Some(rules_tree.depth()),
        tree_leaves: Some(rules_tree.n_leaves()),
        wmssa: Some(format!(
            "db4 level {} soft {:?} threshold; MSSA M = 9, N = 400, L = {}, {:?}, standardize = {}",
            w.denoise.level, w.denoise.rule, w.mssa.window, w.mssa.components, w.mssa.standardize
        )),
        modes: Some(cfg.modes.describe()),
        dagger_iterations: Some(cfg.dagger_iters),
        dagger_selected: Some(selected),
        open_loop: Some(OpenLoop {
            teacher_states_pitch_mae_deg: round_to(teacher_states.pitch_mae_deg, 0.001),
            teacher_states_thrust_agreement: round_to(teacher_states.thrust_agreement, 0.0001),
            teacher_states_mode_accuracy: round_to(mode_accuracy, 0.0001),
            sop_states_pitch_mae_deg: round_to(sop_states.pitch_mae_deg, 0.001),
            sop_states_thrust_agreement: round_to(sop_states.thrust_agreement, 0.0001),
        }),
        closed_loop: cl_rows,
    });
    sop.validate("<distilled>")?;
    let fig10 = fig10_of(&batch0, &sop);
    tm.total_s = t_total.elapsed().as_secs_f64();
    Ok(DistillOutcome {
        config: cfg.clone(),
        sop,
        instruments,
        rules_tree,
        rule_paths,
        mode_tree,
        trigger_tree,
        trigger_accuracy: trigger_acc,
        iterates,
        selected,
        patterns,
        teacher_states,
        mode_accuracy,
        sop_states,
        closed_loop,
        dataset: ds,
        fig10,
        timings: tm,
    })
}

/// Replay `sop`'s follower on a teacher rollout's instruments (open loop): its commands and the
/// rule target at each sample.
fn replay(sop: &Sop, r: &Rollout) -> (Vec<shearguard_core::sim::actuators::Controls>, Vec<f64>) {
    let mut f = SopFollower::new(Arc::new(sop.clone()));
    f.reset(&r.ctx);
    let mut cmds = Vec::new();
    let mut targets = Vec::new();
    for o in &r.obs {
        let since = r.warning_s.filter(|w| o.t_s >= w - 1e-9);
        cmds.push(f.command(&ControlInput {
            obs: *o,
            warning_since_s: since,
        }));
        targets.push(
            since
                .and_then(|_| sop.rule_at(o))
                .and_then(|r| r.then.pitch_target_deg)
                .unwrap_or(f64::NAN),
        );
    }
    (cmds, targets)
}

/// The Fig. 10 data: the kept teacher episode with the strongest burst.
fn fig10_of(b: &Batch, sop: &Sop) -> Option<Fig10> {
    let i = (0..b.rollouts.len()).max_by(|&x, &y| {
        b.rollouts[x]
            .max_downdraft_mps
            .total_cmp(&b.rollouts[y].max_downdraft_mps)
            .then(y.cmp(&x))
    })?;
    let (r, rec, l) = (&b.rollouts[i], &b.recs[i], &b.labels[i]);
    let (cmds, targets) = replay(sop, r);
    let d = f64::to_degrees;
    let ch = |k: usize, scale: &dyn Fn(f64) -> f64| -> (Vec<f64>, Vec<f64>) {
        (
            rec.raw[k].iter().map(|&v| scale(v)).collect(),
            rec.rec[k].iter().map(|&v| scale(v)).collect(),
        )
    };
    let id = |v: f64| v;
    let mut panels = Vec::new();
    let (a, bb) = ch(dataset::CH_THROTTLE, &id);
    panels.push((
        "throttle lever (-)".to_string(),
        a,
        bb,
        cmds.iter().map(|c| c.throttle).collect(),
    ));
    let (a, bb) = ch(dataset::CH_ELEVATOR, &d);
    panels.push((
        "elevator (deg)".to_string(),
        a,
        bb,
        cmds.iter().map(|c| d(c.elevator_rad)).collect(),
    ));
    panels.push((
        "pitch target (deg)".to_string(),
        l.pitch_target_raw_rad.iter().map(|&v| d(v)).collect(),
        l.pitch_target_rad.iter().map(|&v| d(v)).collect(),
        targets,
    ));
    let (a, bb) = ch(8, &d);
    panels.push((
        "aileron (deg)".to_string(),
        a,
        bb,
        cmds.iter().map(|c| d(c.aileron_rad)).collect(),
    ));
    let (a, bb) = ch(7, &d);
    panels.push((
        "rudder (deg)".to_string(),
        a,
        bb,
        cmds.iter().map(|c| d(c.rudder_rad)).collect(),
    ));
    Some(Fig10 {
        case_id: r.id.clone(),
        t_s: r.t_s(),
        warning_s: r.warning_s,
        panels,
    })
}

/// The evaluation cases: the suite's, then each zero-shot scenario as one case (seed 0).
///
/// # Errors
/// A suite or scenario that cannot be loaded.
pub fn evaluation_groups(cfg: &DistillConfig) -> Result<Vec<(String, Vec<Case>)>, PipelineError> {
    let mut groups = vec![(
        format!("suite {}", cfg.suite),
        dataset::suite_cases(&cfg.suite)?,
    )];
    for name in &cfg.zero_shot {
        let sc = scenario::load(name).map_err(|e| DatasetError::Scenario {
            what: format!("zero-shot scenario `{name}`"),
            source: Box::new(e),
        })?;
        groups.push((name.clone(), vec![Case::single(name, sc, 0)]));
    }
    Ok(groups)
}

/// Fly the teacher, the SOP and the baselines over the evaluation groups.
fn evaluate(cfg: &DistillConfig, sop: &Sop) -> Result<Vec<ClosedLoopGroup>, PipelineError> {
    let arc = Arc::new(sop.clone());
    let sop_factory = move |_: &Case| -> Result<Box<dyn Controller>, DatasetError> {
        Ok(Box::new(SopFollower::new(arc.clone())))
    };
    let teacher_label = format!("teacher {}", cfg.teacher.spec);
    let teacher = dataset::spec_factory(&cfg.teacher.spec);
    let base: Vec<_> = cfg
        .baselines
        .iter()
        .filter(|b| **b != cfg.teacher.spec)
        .map(|b| (b.clone(), dataset::spec_factory(b)))
        .collect();
    let mut ctrls: Vec<(String, ControllerFactory)> = vec![
        (teacher_label, &teacher as ControllerFactory),
        ("sop".to_string(), &sop_factory as ControllerFactory),
    ];
    for (name, f) in &base {
        ctrls.push((name.clone(), f as ControllerFactory));
    }
    let mut out = Vec::new();
    for (name, cases) in evaluation_groups(cfg)? {
        let n_c = ctrls.len();
        let rows = campaign::parallel_map(
            cases.len() * n_c,
            cfg.jobs,
            &|item| {
                let (ci, ki) = (item / n_c, item % n_c);
                let case = &cases[ci];
                let flight = flight_of(case, ctrls[ki].1, cfg.warning)?;
                Ok::<_, PipelineError>(RunMetrics::from_flight(
                    ci,
                    &case.suite_case,
                    &ctrls[ki].0,
                    &case.scenario,
                    case.seed,
                    &flight,
                ))
            },
            &|| {},
        )?;
        let summary = campaign::summarize(&rows);
        out.push(ClosedLoopGroup {
            name,
            cases: cases.len(),
            rows,
            summary,
        });
    }
    Ok(out)
}

fn flight_of(
    case: &Case,
    f: ControllerFactory,
    warning: WarningMode,
) -> Result<episode::Flight, DatasetError> {
    let mut c = f(case)?;
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        episode::fly(&case.scenario, c.as_mut(), warning, Some(case.seed))
    }))
    .map_err(|_| DatasetError::Panicked {
        name: c.name(),
        case_id: case.id.clone(),
        message: "panic while flying".into(),
    })
}

//! The distillation pipeline behind `shearguard distill` and `shearguard bench distill`:
//!
//! 1. **Dataset** ([`super::dataset`]): the teacher — any controller spec, an ONNX policy
//!    file included — flies the training cases (a suite's cases, or `--episodes N` seeded draws
//!    of a scenario's `[randomize]` ranges) in parallel; its successful escapes are kept.
//! 2. **W-MSSA** per episode over the nine channels, then the labels: the teacher's pitch
//!    target (its reconstructed elevator seen through the follower's pitch loop), its
//!    reconstructed thrust lever and its synergistic mode ([`super::modes`]).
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
use super::dataset::{
    self, Case, ControllerFactory, DatasetError, Labels, Reconstruction, Rollout, Samples,
};
use super::modes::{self, MinedPattern, Mode, ModeConfig, PitchMode, ThrustMode};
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
    PITCH_TARGET_RANGE_DEG, Provenance, Roll, Rule, RuleStats, Sop, Thrust, Trigger, round_to,
};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// What the SOP's rules are read from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum RulesFrom {
    /// A regression tree of the teacher's pitch target (default): each leaf flies its mean
    /// target, with the leaf's majority thrust setting.
    #[default]
    PitchTarget,
    /// A classification tree of the synergistic modes (the paper's Fig. 11): each leaf's mode
    /// gives the thrust setting, and the leaf's mean pitch target the attitude.
    Modes,
}

/// The teacher: a controller spec, and the policy file behind it if any.
///
/// A policy file is flown as the spec says: `onnx:PATH` is the policy under the run-time
/// assurance monitor (what the daemon and every campaign fly), `onnx-bare:PATH` the bare
/// policy (what `onnx:PATH` meant before the monitor existed, so the paper-protocol SOP is
/// reproduced with it), `rta:SPEC` SPEC under the monitor. The spec is recorded in the SOP's
/// provenance (`teacher`), so the file says which one it was distilled from.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Teacher {
    /// The spec given to `control::build_for`.
    pub spec: String,
    /// The policy file (for its SHA-256 in the provenance).
    pub file: Option<PathBuf>,
}

/// The controller prefixes whose argument is a file: `onnx:` (monitored), `onnx-bare:`
/// (bare), `sop:` (`sop:PATH[:DELAY_S]`).
pub const FILE_PREFIXES: [&str; 3] = ["onnx:", "onnx-bare:", "sop:"];

impl Teacher {
    /// `--policy`: a path ending in `.onnx` becomes `onnx:PATH` (monitored, as everywhere);
    /// `onnx:PATH`, `onnx-bare:PATH`, `sop:PATH` and any of them under `rta:` keep their file;
    /// anything else is a controller spec.
    pub fn parse(arg: &str) -> Self {
        if arg.ends_with(".onnx") && !arg.contains(':') {
            return Self {
                spec: format!("onnx:{arg}"),
                file: Some(PathBuf::from(arg)),
            };
        }
        let mut inner = arg;
        while let Some(rest) = inner.strip_prefix("rta:") {
            inner = rest;
        }
        let file = FILE_PREFIXES
            .iter()
            .find_map(|p| inner.strip_prefix(p))
            .map(|rest| {
                // `sop:PATH:DELAY`: the file is before the delay.
                match rest.rsplit_once(':') {
                    Some((p, d)) if d.parse::<f64>().is_ok() => PathBuf::from(p),
                    _ => PathBuf::from(rest),
                }
            });
        Self {
            spec: arg.to_string(),
            file,
        }
    }

    /// Whether a policy file flies under the run-time assurance monitor (`onnx:` or `rta:`),
    /// `Some(false)` for `onnx-bare:`, `None` when the teacher is not a policy file.
    pub fn monitored(&self) -> Option<bool> {
        let s = self.spec.as_str();
        if s.starts_with("rta:") {
            Some(true)
        } else if s.starts_with("onnx-bare:") {
            Some(false)
        } else if s.starts_with("onnx:") {
            Some(true)
        } else {
            None
        }
    }

    /// SHA-256 (hex) of the policy file, if there is one.
    ///
    /// # Errors
    /// The file cannot be read.
    pub fn sha256(&self) -> Result<Option<String>, PipelineError> {
        let Some(f) = &self.file else {
            return Ok(None);
        };
        let bytes = std::fs::read(f).map_err(|source| PipelineError::Io {
            path: f.clone(),
            source,
        })?;
        Ok(Some(sha256_hex(&bytes)))
    }
}

/// SHA-256 of `bytes` as 64 lowercase hexadecimal digits.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    let h = sha2::Sha256::digest(bytes);
    h.iter().map(|b| format!("{b:02x}")).collect()
}

/// Pipeline settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DistillConfig {
    /// The teacher.
    pub teacher: Teacher,
    /// Evaluation suite (name or path); also the training cases when `episodes` is 0.
    pub suite: String,
    /// Training draws of `scenario`'s `[randomize]` ranges (0: train on the suite's cases).
    pub episodes: usize,
    /// Scenario for the draws.
    pub scenario: String,
    /// Seed of the draws.
    pub seed: u64,
    /// How the warning is raised.
    pub warning: WarningMode,
    /// Closed-loop (DAgger) iterations.
    pub dagger_iters: usize,
    /// α as an input (an AoA indicator).
    pub with_alpha: bool,
    /// The F-factor as an input.
    pub with_f_factor: bool,
    /// Where the rules come from.
    pub rules_from: RulesFrom,
    /// The pitch target label is the teacher's target this far ahead, s.
    pub target_lookahead_s: f64,
    /// Extra training weight of the samples near the stick shaker (0: uniform weights).
    pub critical_weight: f64,
    /// "Near": α within this of the stick-shaker α, deg.
    pub critical_margin_deg: f64,
    /// Tree depth limit (≤ 4).
    pub max_depth: usize,
    /// Tree leaf limit (≤ 8).
    pub max_leaves: usize,
    /// Minimum leaf size as a fraction of the samples.
    pub min_leaf_fraction: f64,
    /// W-MSSA.
    pub wmssa: WmssaConfig,
    /// Mode discretisation.
    pub modes: ModeConfig,
    /// PrefixSpan minimum support, fraction of episodes.
    pub min_support: f64,
    /// PrefixSpan longest pattern.
    pub max_pattern_len: usize,
    /// Baseline controllers for the closed-loop comparison (besides the teacher and the SOP).
    pub baselines: Vec<String>,
    /// Single scenarios flown zero-shot besides the suite.
    pub zero_shot: Vec<String>,
    /// Run the closed-loop comparison.
    pub evaluate: bool,
    /// Worker threads (0: all cores).
    pub jobs: usize,
}

impl DistillConfig {
    /// Defaults for `teacher` and `suite`.
    pub fn new(teacher: Teacher, suite: &str) -> Self {
        Self {
            teacher,
            suite: suite.to_string(),
            episodes: 0,
            scenario: "paper-nominal".into(),
            seed: 0,
            warning: WarningMode::Fixed,
            dagger_iters: 3,
            with_alpha: false,
            with_f_factor: false,
            rules_from: RulesFrom::PitchTarget,
            target_lookahead_s: 0.0,
            critical_weight: 4.0,
            critical_margin_deg: 2.0,
            max_depth: 4,
            max_leaves: 8,
            min_leaf_fraction: 0.02,
            wmssa: WmssaConfig::default(),
            modes: ModeConfig::default(),
            min_support: 0.3,
            max_pattern_len: 6,
            baselines: vec!["procedure".into(), "optimal:100".into()],
            zero_shot: vec!["paper-nominal".into(), "paper-severe".into()],
            evaluate: true,
            jobs: 0,
        }
    }

    fn check(&self) -> Result<(), PipelineError> {
        let bad = |s: String| Err(PipelineError::Config(s));
        if !(1..=4).contains(&self.max_depth) {
            return bad(format!("tree depth {} outside 1..4", self.max_depth));
        }
        if !(2..=8).contains(&self.max_leaves) {
            return bad(format!("tree leaves {} outside 2..8", self.max_leaves));
        }
        if !(self.min_leaf_fraction > 0.0 && self.min_leaf_fraction < 0.5) {
            return bad(format!(
                "minimum leaf fraction {} outside (0, 0.5)",
                self.min_leaf_fraction
            ));
        }
        if !(self.min_support > 0.0 && self.min_support <= 1.0) {
            return bad(format!(
                "minimum support {} outside (0, 1]",
                self.min_support
            ));
        }
        if !(self.critical_weight.is_finite() && self.critical_weight >= 0.0) {
            return bad(format!(
                "critical weight {} must be ≥ 0",
                self.critical_weight
            ));
        }
        if !(self.target_lookahead_s.is_finite() && (0.0..=10.0).contains(&self.target_lookahead_s))
        {
            return bad(format!(
                "target lookahead {} s outside 0..10",
                self.target_lookahead_s
            ));
        }
        if self.dagger_iters > 20 {
            return bad(format!(
                "{} DAgger iterations (at most 20)",
                self.dagger_iters
            ));
        }
        Ok(())
    }
}

/// A pipeline failure.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PipelineError {
    /// Flying or labelling.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// A numeric step.
    #[error(transparent)]
    Distill(#[from] DistillError),
    /// A bad setting.
    #[error("{0}")]
    Config(String),
    /// A file.
    #[error("{}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Cause.
        #[source]
        source: std::io::Error,
    },
    /// A figure.
    #[error(transparent)]
    Plot(#[from] crate::plot::PlotError),
    /// The SOP built is invalid (a bug, or settings that give overlong text).
    #[error(transparent)]
    Sop(#[from] shearguard_guidance::format::sop::SopError),
}

/// Agreement of an SOP with the teacher on a set of states.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Fidelity {
    /// States compared.
    pub samples: usize,
    /// Mean |SOP target − teacher target|, deg.
    pub pitch_mae_deg: f64,
    /// RMS of the same, deg.
    pub pitch_rmse_deg: f64,
    /// Fraction of states where the SOP's thrust setting is the teacher's thrust mode.
    pub thrust_agreement: f64,
    /// Fraction of states where some rule holds.
    pub coverage: f64,
}

/// One closed-loop iterate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IterateSummary {
    /// 0 = behavioural cloning on the teacher's states.
    pub iteration: usize,
    /// Training samples.
    pub samples: usize,
    /// Rules.
    pub rules: usize,
    /// Tree depth and leaves.
    pub tree_depth: usize,
    /// Leaves.
    pub tree_leaves: usize,
    /// Survival on the training cases, closed loop.
    pub survival: f64,
    /// Mean minimum height there, m.
    pub min_height_mean_m: f64,
    /// Fidelity on its own states.
    pub own_states: Fidelity,
}

/// A closed-loop comparison over one group of cases.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClosedLoopGroup {
    /// Suite or scenario name.
    pub name: String,
    /// Cases.
    pub cases: usize,
    /// Per-run metrics (the campaign's rows).
    pub rows: Vec<RunMetrics>,
    /// The campaign summary.
    pub summary: Summary,
}

/// Wall times, s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Timings {
    /// Teacher rollouts.
    pub teacher_rollouts_s: f64,
    /// W-MSSA and labels of the teacher's episodes.
    pub wmssa_s: f64,
    /// Mode sequences and PrefixSpan.
    pub patterns_s: f64,
    /// Trees (rules, modes, trigger) and SOP construction, all iterates.
    pub cart_s: f64,
    /// Student rollouts with the teacher riding along, all iterates.
    pub dagger_rollouts_s: f64,
    /// W-MSSA and labels of the student's episodes.
    pub dagger_relabel_s: f64,
    /// Closed-loop comparison.
    pub evaluation_s: f64,
    /// Everything.
    pub total_s: f64,
}

/// One Fig. 10 panel: `(channel label with unit, raw teacher, W-MSSA, distilled)`.
pub type Fig10Panel = (String, Vec<f64>, Vec<f64>, Vec<f64>);

/// The data of the Fig. 10 analogue (one teacher episode).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fig10 {
    /// The case.
    pub case_id: String,
    /// Times, s.
    pub t_s: Vec<f64>,
    /// Warning time, s.
    pub warning_s: Option<f64>,
    /// `(channel label with unit, raw teacher, W-MSSA, distilled)` per panel.
    pub panels: Vec<Fig10Panel>,
}

/// Dataset facts for the report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct DatasetSummary {
    /// In words.
    pub description: String,
    /// Episodes flown.
    pub episodes: usize,
    /// Successful escapes kept.
    pub kept: usize,
    /// Post-warning samples from them.
    pub samples: usize,
    /// Mean number of W-MSSA components kept.
    pub mean_components: f64,
    /// Mean energy fraction.
    pub mean_energy_fraction: f64,
    /// Lowest height in the kept episodes, m.
    pub min_height_m: f64,
    /// Post-warning samples with airspeed trend < −2 m/s² and height < 300 m (the paper's
    /// root trigger), fraction.
    pub paper_trigger_fraction: f64,
    /// Post-warning samples with airspeed trend < −2 m/s², fraction.
    pub decel_2_fraction: f64,
    /// Median airspeed trend at the warning, m/s².
    pub warning_airspeed_rate_median_mps2: f64,
    /// Median height at the warning, m.
    pub warning_height_median_m: f64,
}

/// Everything the pipeline produced.
#[derive(Debug, Clone)]
pub struct DistillOutcome {
    /// The configuration.
    pub config: DistillConfig,
    /// The SOP.
    pub sop: Sop,
    /// The tree inputs.
    pub instruments: Vec<Instrument>,
    /// The rules tree of the selected iterate.
    pub rules_tree: Tree,
    /// Each rule's path in that tree, thresholds in pilot units (after rounding and merging).
    pub rule_paths: RulePaths,
    /// The mode tree of the selected iterate.
    pub mode_tree: Tree,
    /// The trigger tree.
    pub trigger_tree: Tree,
    /// Its accuracy.
    pub trigger_accuracy: f64,
    /// Iterates.
    pub iterates: Vec<IterateSummary>,
    /// The selected iterate.
    pub selected: usize,
    /// Mined patterns.
    pub patterns: Vec<MinedPattern>,
    /// Fidelity on the teacher's states.
    pub teacher_states: Fidelity,
    /// Mode-tree accuracy on the teacher's states.
    pub mode_accuracy: f64,
    /// Fidelity on the SOP's own states.
    pub sop_states: Fidelity,
    /// Closed loop.
    pub closed_loop: Vec<ClosedLoopGroup>,
    /// Dataset facts.
    pub dataset: DatasetSummary,
    /// Fig. 10 data.
    pub fig10: Option<Fig10>,
    /// Timings.
    pub timings: Timings,
}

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

fn tree_params(cfg: &DistillConfig, n: usize) -> TreeParams {
    let leaf = ((cfg.min_leaf_fraction * n as f64).ceil() as usize).max(1);
    TreeParams {
        max_depth: cfg.max_depth,
        min_samples_split: 2 * leaf,
        min_samples_leaf: leaf,
        max_leaf_nodes: Some(cfg.max_leaves),
    }
}

/// A rule's root-to-leaf path: `(instrument, x ≤ threshold branch, threshold in pilot units)`.
pub type RulePath = Vec<(Instrument, bool, f64)>;
/// The paths of all rules.
pub type RulePaths = Vec<RulePath>;

/// The SOP rules of a fitted tree (see the module documentation), each with its path.
pub fn rules_of_tree(
    tree: &Tree,
    rules_from: RulesFrom,
    samples: &Samples,
    throttle_max: f64,
) -> Vec<(Rule, RulePath)> {
    // Leaf membership.
    let mut members: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for (k, row) in samples.x.iter().enumerate() {
        members.entry(tree.leaf_of(row)).or_default().push(k);
    }
    struct Proto {
        path: Vec<(Instrument, bool, f64)>,
        members: Vec<usize>,
        action: Action,
    }
    let protos: Vec<Proto> = tree
        .leaf_paths()
        .into_iter()
        .map(|(leaf, path)| {
            let m = members.get(&leaf).cloned().unwrap_or_default();
            let path: Vec<(Instrument, bool, f64)> = path
                .into_iter()
                .map(|(f, le, thr)| {
                    let inst = samples.instruments[f];
                    (inst, le, inst.round(inst.from_si(thr)))
                })
                .collect();
            let class = match rules_from {
                RulesFrom::Modes => Some(Mode::from_index(argmax(&tree.nodes[leaf].value))),
                RulesFrom::PitchTarget => None,
            };
            let action = action_of(samples, &m, class, throttle_max);
            Proto {
                path,
                members: m,
                action,
            }
        })
        .collect();
    // Merge sibling leaves whose actions became equal, bottom-up, until none.
    let mut items: Vec<(RulePath, Action, Vec<usize>)> = protos
        .into_iter()
        .map(|p| (p.path, p.action, p.members))
        .collect();
    merge_siblings(&mut items);
    let protos: Vec<Proto> = items
        .into_iter()
        .map(|(path, action, members)| Proto {
            path,
            members,
            action,
        })
        .collect();
    let total = samples.len().max(1) as f64;
    let mut rules = Vec::new();
    for p in protos {
        let mut when = Conditions::default();
        for &(inst, le, thr) in &p.path {
            let slot = when.slot_mut(inst);
            let mut iv = slot.unwrap_or(Interval::default());
            iv.restrict(le, thr);
            *slot = Some(iv);
        }
        if when.is_unsatisfiable() {
            // Rounding closed this leaf's interval: its sibling covers the space.
            continue;
        }
        let m = &p.members;
        let w = m.len() as f64;
        let targets: Vec<f64> = m
            .iter()
            .map(|&k| samples.pitch_target_rad[k].to_degrees())
            .collect();
        let mean = targets.iter().sum::<f64>() / w.max(1.0);
        let std = (targets.iter().map(|t| (t - mean).powi(2)).sum::<f64>() / w.max(1.0)).sqrt();
        let thrust_mode = thrust_mode_of(p.action.thrust);
        let purity = m
            .iter()
            .filter(|&&k| samples.mode[k].thrust == thrust_mode)
            .count() as f64
            / w.max(1.0);
        let (mode, mode_purity) = majority_mode(samples, m);
        rules.push((
            Rule {
                id: rules.len() + 1,
                when,
                then: p.action,
                stats: Some(RuleStats {
                    samples: w,
                    share: round_to(w / total, 0.0001),
                    target_std_deg: Some(round_to(std, 0.01)),
                    thrust_purity: Some(round_to(purity, 0.0001)),
                    mode: Some(mode.name()),
                    mode_purity: Some(round_to(mode_purity, 0.0001)),
                }),
            },
            p.path.clone(),
        ));
    }
    rules
}

/// A leaf for [`merge_siblings`]: its path `(feature, x ≤ threshold branch, threshold)`, its
/// label and its members.
type LeafItem<F, A> = (Vec<(F, bool, f64)>, A, Vec<usize>);

/// Merge pairs of sibling leaves (paths equal but for the last branch) that carry the same
/// label, until none is left: their parent becomes the leaf, with the members of both.
fn merge_siblings<F: PartialEq + Copy, A: PartialEq + Copy>(items: &mut Vec<LeafItem<F, A>>) {
    loop {
        let mut found = None;
        'outer: for a in 0..items.len() {
            for b in a + 1..items.len() {
                let (pa, pb) = (&items[a].0, &items[b].0);
                if pa.len() == pb.len()
                    && !pa.is_empty()
                    && pa[..pa.len() - 1] == pb[..pb.len() - 1]
                    && pa[pa.len() - 1].0 == pb[pb.len() - 1].0
                    && pa[pa.len() - 1].2 == pb[pb.len() - 1].2
                    && items[a].1 == items[b].1
                {
                    found = Some((a, b));
                    break 'outer;
                }
            }
        }
        let Some((a, b)) = found else { return };
        let (_, _, mb) = items.remove(b);
        let it = &mut items[a];
        it.0.pop();
        it.2.extend(mb);
        it.2.sort_unstable();
    }
}

fn argmax(v: &[f64]) -> usize {
    let mut best = 0;
    for (i, &x) in v.iter().enumerate() {
        if x > v[best] {
            best = i;
        }
    }
    best
}

fn thrust_mode_of(t: Thrust) -> ThrustMode {
    match t {
        Thrust::Toga => ThrustMode::Toga,
        Thrust::Hold => ThrustMode::Hold,
        Thrust::Reduce => ThrustMode::Reduce,
    }
}

fn majority_mode(samples: &Samples, m: &[usize]) -> (Mode, f64) {
    let mut counts = [0usize; Mode::COUNT];
    for &k in m {
        counts[samples.mode[k].index()] += 1;
    }
    let best = (0..Mode::COUNT)
        .max_by(|&a, &b| counts[a].cmp(&counts[b]).then(b.cmp(&a)))
        .unwrap_or(0);
    (
        Mode::from_index(best),
        counts[best] as f64 / m.len().max(1) as f64,
    )
}

/// The action of a leaf: the mean pitch target (rounded to 0.5°, within the SOP's range) and
/// the thrust of `class` or else the leaf's majority thrust mode; a reduced lever at the mean
/// reconstructed lever of the leaf's `REDUCE` samples, rounded to 5 %.
fn action_of(samples: &Samples, m: &[usize], class: Option<Mode>, throttle_max: f64) -> Action {
    let w = m.len().max(1) as f64;
    let mean_deg = m
        .iter()
        .map(|&k| samples.pitch_target_rad[k].to_degrees())
        .sum::<f64>()
        / w;
    let target = round_to(
        mean_deg.clamp(PITCH_TARGET_RANGE_DEG[0], PITCH_TARGET_RANGE_DEG[1]),
        0.5,
    );
    let thrust_mode = class.map(|c| c.thrust).unwrap_or_else(|| {
        let count = |t: ThrustMode| m.iter().filter(|&&k| samples.mode[k].thrust == t).count();
        [ThrustMode::Toga, ThrustMode::Hold, ThrustMode::Reduce]
            .into_iter()
            .max_by_key(|&t| count(t))
            .unwrap_or(ThrustMode::Toga)
    });
    let (thrust, lever) = match thrust_mode {
        ThrustMode::Toga => (Thrust::Toga, None),
        ThrustMode::Hold => (Thrust::Hold, None),
        ThrustMode::Reduce => {
            let red: Vec<f64> = m
                .iter()
                .filter(|&&k| samples.mode[k].thrust == ThrustMode::Reduce)
                .map(|&k| samples.throttle[k])
                .collect();
            let lever = if red.is_empty() {
                throttle_max
            } else {
                red.iter().sum::<f64>() / red.len() as f64
            };
            (
                Thrust::Reduce,
                Some(round_to((100.0 * lever).clamp(10.0, 100.0), 5.0)),
            )
        }
    };
    Action {
        thrust,
        thrust_lever_pct: lever,
        pitch_target_deg: Some(target),
        pitch: None,
        roll: Roll::WingsLevel,
    }
}

/// The rules tree, the mode tree and the rules with their paths.
type Fitted = (Tree, Tree, Vec<(Rule, RulePath)>);

/// Fit the rules and mode trees on `samples` and build the SOP's rules.
fn fit(samples: &Samples, cfg: &DistillConfig, throttle_max: f64) -> Result<Fitted, PipelineError> {
    let p = tree_params(cfg, samples.len());
    let modes: Vec<usize> = samples.mode.iter().map(|m| m.index()).collect();
    let w = Some(samples.weight.as_slice());
    let mode_tree = Tree::fit_classifier(&samples.x, &modes, w, &p)?;
    let rules_tree = match cfg.rules_from {
        RulesFrom::PitchTarget => {
            Tree::fit_regressor(&samples.x, &samples.pitch_target_rad, w, &p)?
        }
        RulesFrom::Modes => mode_tree.clone(),
    };
    let rules = rules_of_tree(&rules_tree, cfg.rules_from, samples, throttle_max);
    Ok((rules_tree, mode_tree, rules))
}

/// Agreement of `sop` with the teacher's labels on `samples`.
pub fn fidelity(sop: &Sop, samples: &Samples) -> Fidelity {
    let mut n = 0usize;
    let (mut abs, mut sq, mut thrust_ok, mut covered) = (0.0, 0.0, 0usize, 0usize);
    for k in 0..samples.len() {
        n += 1;
        let Some(r) = sop.rule_at(&samples.obs[k]) else {
            continue;
        };
        covered += 1;
        if let Some(t) = r.then.pitch_target_deg {
            let e = t - samples.pitch_target_rad[k].to_degrees();
            abs += e.abs();
            sq += e * e;
        }
        if thrust_mode_of(r.then.thrust) == samples.mode[k].thrust {
            thrust_ok += 1;
        }
    }
    let c = covered.max(1) as f64;
    Fidelity {
        samples: n,
        pitch_mae_deg: abs / c,
        pitch_rmse_deg: (sq / c).sqrt(),
        thrust_agreement: thrust_ok as f64 / n.max(1) as f64,
        coverage: covered as f64 / n.max(1) as f64,
    }
}

/// The trigger description: a depth-2 Gini tree separating the 5 s before the warning from
/// the 2 s after it (the escape has barely changed the state yet) over the airspeed trend,
/// height, vertical speed and F-factor; the escape leaf with the most samples gives the
/// conditions, when the tree separates the two with at least 75 % accuracy.
fn trigger_of(b: &Batch) -> Result<(Tree, f64, Conditions, Vec<Instrument>), PipelineError> {
    let inst = vec![
        Instrument::AirspeedRateMps2,
        Instrument::HeightFt,
        Instrument::VerticalSpeedFpm,
        Instrument::FFactor,
    ];
    let mut x = Vec::new();
    let mut y = Vec::new();
    for r in &b.rollouts {
        let Some(w) = r.warning_s else { continue };
        for o in &r.obs {
            if o.t_s >= w - 5.0 - 1e-9 && o.t_s < w + 2.0 - 1e-9 {
                x.push(inst.iter().map(|i| i.read_si(o)).collect::<Vec<f64>>());
                y.push(usize::from(o.t_s >= w - 1e-9));
            }
        }
    }
    if x.is_empty() || y.iter().all(|&v| v == y[0]) {
        return Err(PipelineError::Config(
            "no samples around the warning to describe the trigger".into(),
        ));
    }
    let leaf = ((0.05 * x.len() as f64).ceil() as usize).max(1);
    let p = TreeParams {
        max_depth: 2,
        min_samples_split: 2 * leaf,
        min_samples_leaf: leaf,
        max_leaf_nodes: Some(4),
    };
    let t = Tree::fit_classifier(&x, &y, None, &p)?;
    let correct = x
        .iter()
        .zip(&y)
        .filter(|(row, y)| t.predict_class(row) == **y)
        .count();
    let acc = correct as f64 / x.len() as f64;
    let mut when = Conditions::default();
    if acc >= 0.75 {
        // Leaves with their class and escape samples; same-class siblings merged.
        let mut members: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
        for (k, row) in x.iter().enumerate() {
            if y[k] == 1 {
                members.entry(t.leaf_of(row)).or_default().push(k);
            }
        }
        let mut items: Vec<LeafItem<usize, usize>> = t
            .leaf_paths()
            .into_iter()
            .map(|(l, path)| {
                let class = argmax(&t.nodes[l].value);
                (path, class, members.get(&l).cloned().unwrap_or_default())
            })
            .collect();
        merge_siblings(&mut items);
        let best = items
            .into_iter()
            .filter(|(_, class, _)| *class == 1)
            .max_by_key(|(_, _, m)| m.len());
        if let Some((path, _, _)) = best {
            for (f, le, thr) in path {
                let i = inst[f];
                let slot = when.slot_mut(i);
                let mut iv = slot.unwrap_or_default();
                iv.restrict(le, i.round(i.from_si(thr)));
                *slot = Some(iv);
            }
            if when.is_unsatisfiable() {
                when = Conditions::default();
            }
        }
    }
    Ok((t, acc, when, inst))
}

/// Closed-loop score: survival fraction and mean minimum height.
fn score(rollouts: &[Rollout]) -> (f64, f64) {
    let n = rollouts.len().max(1) as f64;
    (
        rollouts.iter().filter(|r| r.survived()).count() as f64 / n,
        rollouts.iter().map(|r| r.min_height_m).sum::<f64>() / n,
    )
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn make_sop(rules: Vec<Rule>, trigger: &Conditions, trigger_acc: f64, title: &str) -> Sop {
    Sop {
        format: FORMAT.into(),
        title: title.into(),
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
        let sop = make_sop(rules, &trigger_when, trigger_acc, &title);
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
        warning_airspeed_rate_median_mps2: median(
            at_warning.iter().map(|o| o.airspeed_rate_mps2).collect(),
        ),
        warning_height_median_m: median(at_warning.iter().map(|o| o.height_m).collect()),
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

// ------------------------------------------------------------------------------------------------
// Report
// ------------------------------------------------------------------------------------------------

impl DistillOutcome {
    /// The names of the tree inputs in pilot units (for `export_text`).
    pub fn pilot_feature_names(&self) -> Vec<String> {
        self.instruments
            .iter()
            .map(|i| i.key().to_string())
            .collect()
    }

    /// The trees as text (`export_text`, SI thresholds; the SOP has them in pilot units).
    pub fn trees_text(&self) -> String {
        let names: Vec<&str> = self.instruments.iter().map(|i| i.si_name()).collect();
        let classes = Mode::class_names();
        let cls: Vec<&str> = classes.iter().map(String::as_str).collect();
        let tnames = [
            "airspeed_rate_mps2",
            "height_m",
            "vertical_speed_mps",
            "f_factor",
        ];
        let mut s = String::new();
        let _ = writeln!(
            s,
            "# Rules tree ({:?}; pitch target in rad)\n{}",
            self.config.rules_from,
            if self.rules_tree.is_classifier() {
                self.rules_tree.export_text(&names, Some(&cls), 3)
            } else {
                self.rules_tree.export_text(&names, None, 4)
            }
        );
        let _ = writeln!(
            s,
            "# Mode tree (Gini)\n{}",
            self.mode_tree.export_text(&names, Some(&cls), 3)
        );
        let _ = writeln!(
            s,
            "# Trigger tree (0 = approach, 1 = escape; accuracy {:.3})\n{}",
            self.trigger_accuracy,
            self.trigger_tree
                .export_text(&tnames, Some(&["approach", "escape"]), 3)
        );
        s
    }

    /// The paper comparison: what our data say about the paper's root trigger and vortex-core
    /// rule.
    pub fn paper_comparison(&self) -> String {
        let d = &self.dataset;
        let mut s = String::new();
        let _ = writeln!(s, "## The paper's rules against these data\n");
        let _ = writeln!(
            s,
            "**Root trigger** (paper: airspeed rate < −2 m/s² and altitude < 300 m). In the kept \
             escapes the lowest height is {:.0} m ({:.0} ft); {:.2} % of the post-warning samples \
             have V̇ < −2 m/s² and {:.2} % have V̇ < −2 m/s² below 300 m. At the warning the \
             median airspeed trend is {:+.2} m/s² and the median height {:.0} m.",
            d.min_height_m,
            shearguard_core::units::m_to_ft(d.min_height_m),
            100.0 * d.decel_2_fraction,
            100.0 * d.paper_trigger_fraction,
            d.warning_airspeed_rate_median_mps2,
            d.warning_height_median_m
        );
        let trig = &self.sop.trigger.when;
        if trig.is_empty() {
            let _ = writeln!(
                s,
                "No instrument condition separates the seconds before the warning from those after \
                 it well enough (trigger tree accuracy {:.1} %): the trigger that comes out is the \
                 warning itself.\n",
                100.0 * self.trigger_accuracy
            );
        } else {
            let _ = writeln!(
                s,
                "What comes out instead: the escape starts with {} (trigger tree accuracy {:.1} %).\n",
                trig.prose(),
                100.0 * self.trigger_accuracy
            );
        }
        let _ = writeln!(
            s,
            "**Vortex-core rule** (paper: if V ≤ V_ref + 5 m/s and θ ≥ 13°, relax the pitch to \
             trade altitude for airspeed)."
        );
        let relax: Vec<&Rule> = self
            .sop
            .rules
            .iter()
            .filter(|r| {
                let target = r.then.pitch_target_deg.unwrap_or(f64::NAN);
                let lower = r.when.get(Instrument::PitchDeg).and_then(|iv| iv.above);
                lower.is_some_and(|lo| target <= lo)
                    || r.stats
                        .as_ref()
                        .and_then(|st| st.mode.as_deref())
                        .is_some_and(|m| m.ends_with("/DOWN"))
            })
            .collect();
        if relax.is_empty() {
            let _ = writeln!(
                s,
                "No rule lowers the nose: no rule's target lies below its own pitch range and no \
                 leaf's majority mode is a pitch-down. The rules that come out are:\n"
            );
        } else {
            let _ = writeln!(
                s,
                "Rules that lower the nose (a target at or below the lower edge of their pitch \
                 range, or a leaf whose majority mode is a pitch-down):\n"
            );
            for r in &relax {
                let _ = writeln!(s, "- R{}: if {} → {}", r.id, r.when.prose(), r.then.text());
            }
            let _ = writeln!(s, "\nAll rules:\n");
        }
        for r in &self.sop.rules {
            let _ = writeln!(s, "- R{}: if {} → {}", r.id, r.when.prose(), r.then.text());
        }
        let down = self.mode_leaves(|m| m.pitch == PitchMode::Down);
        let _ = writeln!(
            s,
            "\nIn the mode tree (Gini over the synergistic modes, same limits; same-class sibling \
             leaves merged) the pitch-down leaves are:\n"
        );
        if down.is_empty() {
            let _ = writeln!(
                s,
                "- none: no region of the instruments where the teacher's majority mode lowers the nose."
            );
        }
        for (when, mode, n, purity) in &down {
            let _ = writeln!(
                s,
                "- if {} → {mode} ({n} samples, {:.0} % of them in that mode)",
                when.prose(),
                100.0 * purity
            );
        }
        s
    }

    /// The mode tree's leaves whose class satisfies `keep`, as pilot-unit conditions (same-class
    /// siblings merged): `(conditions, mode name, samples, class fraction)`.
    pub fn mode_leaves(
        &self,
        keep: impl Fn(Mode) -> bool,
    ) -> Vec<(Conditions, String, usize, f64)> {
        let t = &self.mode_tree;
        let mut items: Vec<LeafItem<usize, usize>> = t
            .leaf_paths()
            .into_iter()
            .map(|(l, path)| (path, argmax(&t.nodes[l].value), vec![l]))
            .collect();
        merge_siblings(&mut items);
        let mut out = Vec::new();
        for (path, class, leaves) in items {
            if class >= Mode::COUNT || !keep(Mode::from_index(class)) {
                continue;
            }
            let mut when = Conditions::default();
            for (f, le, thr) in path {
                let i = self.instruments[f];
                let slot = when.slot_mut(i);
                let mut iv = slot.unwrap_or_default();
                iv.restrict(le, i.round(i.from_si(thr)));
                *slot = Some(iv);
            }
            let n: usize = leaves.iter().map(|&l| t.nodes[l].n_samples).sum();
            let w: f64 = leaves.iter().map(|&l| t.nodes[l].weighted_n).sum();
            let in_class: f64 = leaves
                .iter()
                .map(|&l| t.nodes[l].weighted_n * t.nodes[l].value[class])
                .sum();
            out.push((
                when,
                Mode::from_index(class).name(),
                n,
                in_class / w.max(1e-12),
            ));
        }
        out
    }

    /// The closed-loop tables as Markdown.
    pub fn closed_loop_markdown(&self) -> String {
        let mut s = String::new();
        for g in &self.closed_loop {
            let _ = writeln!(s, "### {} ({} case(s))\n", g.name, g.cases);
            let md = g.summary.to_markdown();
            // Drop the summary's own title.
            let body = md.split_once('\n').map(|x| x.1).unwrap_or(&md);
            let _ = writeln!(s, "{}", body.trim_start());
        }
        // The issue's bar: survival within 5 points of the teacher on the suite.
        if let Some(g) = self.closed_loop.first() {
            let teacher = g
                .summary
                .overall
                .iter()
                .find(|r| r.controller.starts_with("teacher "));
            let sop = g.summary.overall.iter().find(|r| r.controller == "sop");
            if let (Some(t), Some(p)) = (teacher, sop) {
                let diff = 100.0 * (p.survival_rate - t.survival_rate);
                let _ = writeln!(
                    s,
                    "SOP survival − teacher survival on {}: **{diff:+.1} percentage points** ({}; the issue's bar is within 5).\n",
                    g.name,
                    if diff.abs() <= 5.0 || diff > 0.0 {
                        "met"
                    } else {
                        "NOT met"
                    }
                );
            }
        }
        s
    }

    /// The full report (Markdown).
    pub fn report_markdown(&self) -> String {
        let c = &self.config;
        let d = &self.dataset;
        let mut s = String::new();
        let _ = writeln!(s, "# Distillation report: {}\n", self.sop.title);
        let _ = writeln!(
            s,
            "Teacher `{}`; data: {}; {} episodes flown, {} escapes kept, {} post-warning samples; \
             warning {}; inputs {}; rules from {:?}; depth ≤ {}, ≤ {} leaves, minimum leaf {:.1} % \
             of the samples; {} DAgger iteration(s).\n",
            c.teacher.spec,
            d.description,
            d.episodes,
            d.kept,
            d.samples,
            format!("{:?}", c.warning).to_lowercase(),
            self.instruments
                .iter()
                .map(|i| i.key())
                .collect::<Vec<_>>()
                .join(", "),
            c.rules_from,
            c.max_depth,
            c.max_leaves,
            100.0 * c.min_leaf_fraction,
            c.dagger_iters
        );
        let _ = writeln!(
            s,
            "W-MSSA: mean {:.1} components kept, mean energy fraction {:.3}.\n",
            d.mean_components, d.mean_energy_fraction
        );
        let _ = writeln!(s, "## The SOP\n");
        let _ = writeln!(s, "Trigger: {}\n", self.sop.trigger_text());
        let _ = writeln!(
            s,
            "| rule | if | then | share | target σ | thrust purity | leaf mode |"
        );
        let _ = writeln!(s, "|---|---|---|---:|---:|---:|---|");
        for r in &self.sop.rules {
            let st = r.stats.clone().unwrap_or(RuleStats {
                samples: 0.0,
                share: 0.0,
                target_std_deg: None,
                thrust_purity: None,
                mode: None,
                mode_purity: None,
            });
            let _ = writeln!(
                s,
                "| R{} | {} | {} | {:.1} % | {:.2}° | {:.1} % | {} ({:.0} %) |",
                r.id,
                r.when.prose(),
                r.then.text(),
                100.0 * st.share,
                st.target_std_deg.unwrap_or(f64::NAN),
                100.0 * st.thrust_purity.unwrap_or(f64::NAN),
                st.mode.unwrap_or_default(),
                100.0 * st.mode_purity.unwrap_or(f64::NAN)
            );
        }
        let _ = writeln!(
            s,
            "\nRules tree: depth {}, {} leaves → {} rules after rounding and merging.\n",
            self.rules_tree.depth(),
            self.rules_tree.n_leaves(),
            self.sop.rules.len()
        );
        let _ = writeln!(s, "## Open-loop fidelity\n");
        let _ = writeln!(
            s,
            "| states | samples | pitch target MAE | RMSE | thrust agreement | rule coverage |"
        );
        let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|");
        for (name, f) in [
            ("teacher's", &self.teacher_states),
            ("SOP's own (teacher riding along)", &self.sop_states),
        ] {
            let _ = writeln!(
                s,
                "| {name} | {} | {:.2}° | {:.2}° | {:.1} % | {:.1} % |",
                f.samples,
                f.pitch_mae_deg,
                f.pitch_rmse_deg,
                100.0 * f.thrust_agreement,
                100.0 * f.coverage
            );
        }
        let _ = writeln!(
            s,
            "\nMode tree (Gini, same limits) accuracy on the teacher's states: {:.1} %.\n",
            100.0 * self.mode_accuracy
        );
        let _ = writeln!(s, "## Closed-loop distillation (DAgger)\n");
        let _ = writeln!(
            s,
            "| iterate | samples | rules | depth | leaves | survival (training cases) | min height mean | own-state pitch MAE | own-state thrust agreement |"
        );
        let _ = writeln!(s, "|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
        for it in &self.iterates {
            let _ = writeln!(
                s,
                "| {}{} | {} | {} | {} | {} | {:.1} % | {:.1} m | {:.2}° | {:.1} % |",
                it.iteration,
                if it.iteration == self.selected {
                    " (selected)"
                } else {
                    ""
                },
                it.samples,
                it.rules,
                it.tree_depth,
                it.tree_leaves,
                100.0 * it.survival,
                it.min_height_mean_m,
                it.own_states.pitch_mae_deg,
                100.0 * it.own_states.thrust_agreement
            );
        }
        if !self.closed_loop.is_empty() {
            let _ = writeln!(s, "\n## Closed loop\n");
            let _ = writeln!(s, "{}", self.closed_loop_markdown());
        }
        let _ = writeln!(s, "{}", self.paper_comparison());
        let _ = writeln!(s, "## Control-mode patterns (PrefixSpan)\n");
        let _ = writeln!(
            s,
            "Post-warning mode sequences of the {} kept escapes, run-length encoded; minimum support \
             {:.0} % of the episodes, at most {} modes; {} patterns ({} closed). Modes: {}.\n",
            d.kept,
            100.0 * c.min_support,
            c.max_pattern_len,
            self.patterns.len(),
            self.patterns.iter().filter(|p| p.closed).count(),
            c.modes.describe()
        );
        let _ = writeln!(
            s,
            "| closed pattern | support | confidence of the last step |"
        );
        let _ = writeln!(s, "|---|---:|---:|");
        for p in self.patterns.iter().filter(|p| p.closed).take(15) {
            let _ = writeln!(
                s,
                "| {} | {:.0} % | {:.2} |",
                p.modes.join(" → "),
                100.0 * p.support_fraction,
                p.confidence
            );
        }
        let t = &self.timings;
        let _ = writeln!(s, "\n## Timings\n");
        let _ = writeln!(
            s,
            "Teacher rollouts {:.2} s; W-MSSA + labels {:.2} s; patterns {:.3} s; trees {:.2} s; \
             student rollouts {:.2} s; relabelling {:.2} s; closed-loop comparison {:.2} s; total \
             {:.2} s (machine: {}).\n",
            t.teacher_rollouts_s,
            t.wmssa_s,
            t.patterns_s,
            t.cart_s,
            t.dagger_rollouts_s,
            t.dagger_relabel_s,
            t.evaluation_s,
            t.total_s,
            shearguard_core::host::machine()
        );
        let _ = writeln!(s, "## Trees\n\n```\n{}```", self.trees_text());
        s
    }

    /// A JSON summary of the numbers.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "teacher": self.config.teacher,
            "dataset": self.dataset,
            "selected_iterate": self.selected,
            "iterates": self.iterates,
            "teacher_states": self.teacher_states,
            "sop_states": self.sop_states,
            "mode_accuracy": self.mode_accuracy,
            "trigger_accuracy": self.trigger_accuracy,
            "rules_tree": { "depth": self.rules_tree.depth(), "leaves": self.rules_tree.n_leaves() },
            "closed_loop": self.closed_loop.iter().map(|g| serde_json::json!({
                "name": g.name, "cases": g.cases, "overall": g.summary.overall,
                "by_intensity": g.summary.by_intensity,
            })).collect::<Vec<_>>(),
            "patterns": self.patterns,
            "timings_s": self.timings,
            "machine": shearguard_core::host::machine(),
            "git_revision": shearguard_core::host::GIT_REVISION,
        })
    }
}

/// Write `bytes` to `path` atomically ([`shearguard_core::fsutil::write_atomic`]).
///
/// # Errors
/// [`PipelineError::Io`] naming the file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), PipelineError> {
    shearguard_core::fsutil::write_atomic(path, bytes)
        .map_err(|(path, source)| PipelineError::Io { path, source })
}

// ------------------------------------------------------------------------------------------------
// Benchmark
// ------------------------------------------------------------------------------------------------

/// Result of `bench distill`.
#[derive(Debug, Clone, Serialize)]
pub struct DistillBench {
    /// Teacher.
    pub teacher: String,
    /// Episodes flown (seeded draws of paper-nominal, until enough escapes were kept).
    pub episodes: usize,
    /// Escapes kept and distilled.
    pub kept: usize,
    /// Samples.
    pub samples: usize,
    /// Teacher rollouts, s (timed separately).
    pub rollouts_s: f64,
    /// W-MSSA and labels, s.
    pub wmssa_s: f64,
    /// Modes and PrefixSpan, s.
    pub patterns_s: f64,
    /// CART (rules, modes and trigger trees) and the SOP, s.
    pub cart_s: f64,
    /// W-MSSA + modes + PrefixSpan + CART, s (the distillation proper).
    pub distill_s: f64,
    /// Worker threads.
    pub jobs: usize,
    /// Rules.
    pub rules: usize,
    /// Machine.
    pub machine: String,
    /// Git revision.
    pub git_revision: String,
}

/// Distil `episodes` successful escapes of `teacher` on seeded draws of paper-nominal, end to end
/// without the closed-loop parts: the rollouts are timed separately from W-MSSA + modes +
/// PrefixSpan + CART.
///
/// # Errors
/// As [`distill`].
pub fn bench(teacher: &str, episodes: usize, jobs: usize) -> Result<DistillBench, PipelineError> {
    let mut cfg = DistillConfig::new(Teacher::parse(teacher), "F");
    cfg.jobs = jobs;
    let f = dataset::spec_factory(&cfg.teacher.spec);
    // Fly draws until `episodes` escapes are kept (at most 4 × `episodes` draws), so that
    // exactly that many episodes are distilled.
    let t0 = Instant::now();
    let mut kept: Vec<Rollout> = Vec::new();
    let mut flown_n = 0;
    while kept.len() < episodes && flown_n < 4 * episodes.max(1) {
        let want = (episodes - kept.len()).max(1);
        cfg.episodes = flown_n + want;
        let (cases, _) = training_cases(&cfg)?;
        let flown = dataset::fly_cases(&cases[flown_n..], &f, None, cfg.warning, jobs)?;
        flown_n += want;
        kept.extend(flown.into_iter().filter(|r| r.survived()));
    }
    kept.truncate(episodes);
    let rollouts_s = t0.elapsed().as_secs_f64();
    if kept.is_empty() {
        return Err(DatasetError::Empty("the teacher survived no episode".into()).into());
    }
    let throttle_max = kept[0].ctx.profile.throttle_max;
    let t1 = Instant::now();
    let b = label_batch(kept, &cfg)?;
    let instruments = dataset::instruments(false, false);
    let samples = samples_of(&b, &instruments, 0, &cfg);
    let wmssa_s = t1.elapsed().as_secs_f64();
    let t2 = Instant::now();
    let db: Vec<Vec<Mode>> = b
        .labels
        .iter()
        .map(|l| modes::rle(&l.modes[l.first..]))
        .collect();
    let patterns = modes::mine(&db, cfg.min_support, cfg.max_pattern_len);
    std::hint::black_box(&patterns);
    let patterns_s = t2.elapsed().as_secs_f64();
    let t3 = Instant::now();
    let (_, acc, when, _) = trigger_of(&b)?;
    let (_, _, rules) = fit(&samples, &cfg, throttle_max)?;
    let sop = make_sop(
        rules.into_iter().map(|r| r.0).collect(),
        &when,
        acc,
        "bench",
    );
    let cart_s = t3.elapsed().as_secs_f64();
    Ok(DistillBench {
        teacher: teacher.into(),
        episodes: flown_n,
        kept: b.rollouts.len(),
        samples: samples.len(),
        rollouts_s,
        wmssa_s,
        patterns_s,
        cart_s,
        distill_s: wmssa_s + patterns_s + cart_s,
        jobs: campaign::effective_jobs(jobs, episodes),
        rules: sop.rules.len(),
        machine: shearguard_core::host::machine(),
        git_revision: shearguard_core::host::GIT_REVISION.into(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::distill::modes::PitchMode;
    use shearguard_core::contract::Observation;

    fn obs(pitch_deg: f64, airspeed_mps: f64) -> Observation {
        Observation {
            t_s: 12.0,
            airspeed_mps,
            airspeed_rate_mps2: 0.0,
            height_m: 450.0,
            vertical_speed_mps: 0.0,
            pitch_rad: pitch_deg.to_radians(),
            roll_rad: 0.0,
            yaw_rad: 0.0,
            rates_body_radps: [0.0; 3],
            alpha_rad: 0.1,
            beta_rad: 0.0,
            throttle: 1.0,
            elevator_rad: 0.0,
            aileron_rad: 0.0,
            rudder_rad: 0.0,
            f_factor: 0.1,
            f_factor_1km: 0.1,
        }
    }

    /// Samples on a pitch grid with the target `target(pitch_deg)` (deg) and thrust `TOGA`.
    fn samples(target: impl Fn(f64) -> f64) -> Samples {
        let mut s = Samples::new(vec![Instrument::PitchDeg, Instrument::AirspeedKt]);
        for k in 0..200 {
            let p = 0.1 * k as f64;
            let o = obs(p, 70.0 + (k % 3) as f64);
            s.x.push(s.row(&o));
            s.obs.push(o);
            s.pitch_target_rad.push(target(p).to_radians());
            s.throttle.push(1.0);
            s.mode.push(Mode {
                thrust: ThrustMode::Toga,
                pitch: PitchMode::Hold,
            });
            s.episode.push(0);
            s.iteration.push(0);
            s.t_s.push(0.1 * k as f64);
            s.weight.push(1.0);
        }
        s
    }

    fn tree(s: &Samples) -> Tree {
        let p = TreeParams {
            max_depth: 4,
            min_samples_split: 2,
            min_samples_leaf: 1,
            max_leaf_nodes: Some(8),
        };
        Tree::fit_regressor(&s.x, &s.pitch_target_rad, None, &p).unwrap()
    }

    #[test]
    fn a_step_becomes_two_rules_in_pilot_units() {
        // 15° up to 10.03° of pitch, 5° beyond: one split, midway between the grid's 10.0 and
        // 10.1 (10.05°), rounded to the pilot's 0.5° → 10°.
        let s = samples(|p| if p <= 10.03 { 15.0 } else { 5.0 });
        let t = tree(&s);
        assert_eq!(t.n_leaves(), 2);
        let rules = rules_of_tree(&t, RulesFrom::PitchTarget, &s, 1.0);
        assert_eq!(rules.len(), 2);
        let (r1, p1) = &rules[0];
        assert_eq!(
            r1.when.get(Instrument::PitchDeg),
            Some(Interval {
                above: None,
                at_most: Some(10.0)
            })
        );
        assert_eq!(p1, &vec![(Instrument::PitchDeg, true, 10.0)]);
        assert_eq!(r1.then.pitch_target_deg, Some(15.0));
        assert_eq!(r1.then.thrust, Thrust::Toga);
        let st = r1.stats.as_ref().unwrap();
        assert_eq!(st.samples, 101.0);
        assert_eq!(st.thrust_purity, Some(1.0));
        assert_eq!(st.mode.as_deref(), Some("TOGA/HOLD"));
        assert_eq!(rules[1].0.then.pitch_target_deg, Some(5.0));
        assert_eq!(
            rules[1].0.when.get(Instrument::PitchDeg).unwrap().above,
            Some(10.0)
        );
        // The SOP built from them agrees with the labels exactly.
        let sop = make_sop(
            rules.into_iter().map(|r| r.0).collect(),
            &Conditions::default(),
            1.0,
            "test",
        );
        sop.validate("test").unwrap();
        let f = fidelity(&sop, &s);
        assert_eq!(f.samples, 200);
        assert!(f.pitch_mae_deg < 1e-9, "{}", f.pitch_mae_deg);
        assert_eq!((f.thrust_agreement, f.coverage), (1.0, 1.0));
    }

    #[test]
    fn leaves_with_equal_rounded_actions_merge() {
        // 15.1° and 14.9° both round to 15°: the leaves (two, or more where the variance of a
        // constant leaf is not exactly zero in floating point and sklearn's best-first growth
        // splits it at no gain) become one unconditional rule.
        let s = samples(|p| if p <= 10.03 { 15.1 } else { 14.9 });
        let t = tree(&s);
        assert!(t.n_leaves() >= 2);
        let rules = rules_of_tree(&t, RulesFrom::PitchTarget, &s, 1.0);
        assert_eq!(rules.len(), 1);
        assert!(rules[0].0.when.is_empty());
        assert!(rules[0].1.is_empty());
        assert_eq!(rules[0].0.then.pitch_target_deg, Some(15.0));
        assert_eq!(rules[0].0.stats.as_ref().unwrap().samples, 200.0);
    }

    #[test]
    fn teacher_specs_and_hashes() {
        let t = Teacher::parse("policies/ar-ppo.onnx");
        assert_eq!(t.spec, "onnx:policies/ar-ppo.onnx");
        assert_eq!(t.file, Some(PathBuf::from("policies/ar-ppo.onnx")));
        assert_eq!(t.monitored(), Some(true));
        let t = Teacher::parse("onnx:policies/ar-ppo.onnx");
        assert_eq!(t.file, Some(PathBuf::from("policies/ar-ppo.onnx")));
        assert_eq!(t.monitored(), Some(true));
        let t = Teacher::parse("onnx-bare:policies/ar-ppo.onnx");
        assert_eq!(t.spec, "onnx-bare:policies/ar-ppo.onnx");
        assert_eq!(t.file, Some(PathBuf::from("policies/ar-ppo.onnx")));
        assert_eq!(t.monitored(), Some(false));
        let t = Teacher::parse("rta:onnx-bare:p/x.onnx");
        assert_eq!(t.file, Some(PathBuf::from("p/x.onnx")));
        assert_eq!(t.monitored(), Some(true));
        let t = Teacher::parse("sop:a/b.toml:1.5");
        assert_eq!(t.monitored(), None);
        assert_eq!(t.file, Some(PathBuf::from("a/b.toml")));
        let t = Teacher::parse("optimal:100");
        assert_eq!((t.spec.as_str(), t.file), ("optimal:100", None));
        // FIPS 180-2 test vector.
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }

    #[test]
    fn bad_settings_are_refused() {
        let mut c = DistillConfig::new(Teacher::parse("procedure"), "F");
        c.max_leaves = 9;
        assert!(c.check().unwrap_err().to_string().contains("leaves"));
        c.max_leaves = 8;
        c.max_depth = 5;
        assert!(c.check().unwrap_err().to_string().contains("depth"));
    }
}

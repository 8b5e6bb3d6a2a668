//! What a distillation run returns: fidelity, the DAgger iterations, closed-loop groups, timings, the Fig. 10 panels, the dataset summary.

use super::*;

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

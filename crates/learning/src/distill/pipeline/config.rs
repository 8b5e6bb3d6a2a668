//! What a distillation run is told: the teacher, where the rules come from, the configuration, the errors.

use super::*;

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

    pub(super) fn check(&self) -> Result<(), PipelineError> {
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

impl From<shearguard_core::fsutil::WriteError> for PipelineError {
    fn from(e: shearguard_core::fsutil::WriteError) -> Self {
        PipelineError::Io {
            path: e.path,
            source: e.cause,
        }
    }
}

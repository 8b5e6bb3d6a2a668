//! The numeric core of policy distillation: W-MSSA signal conditioning (db4 wavelet
//! denoising with PyWavelets semantics, then multichannel SSA), sklearn-exact CART trees, and
//! PrefixSpan over control-mode sequences.
//!
//! - [`dwt`]: db4 DWT/IDWT, `wavedec`/`waverec` in PyWavelets' `'symmetric'` mode, soft
//!   thresholding (universal or level-dependent) — docs/algorithms.md#wavelet-denoising.
//! - [`mssa`]: multichannel SSA on the vertically stacked (ML × K) block trajectory matrix, the
//!   component rules (fixed r, energy fraction, Gavish–Donoho) and W-MSSA (§4.2).
//! - [`cart`]: decision trees that reproduce scikit-learn 1.9's `DecisionTreeClassifier` (Gini)
//!   and `DecisionTreeRegressor` (MSE) split for split, including `random_state=0`'s feature
//!   order, plus `export_text` (§3.4).
//! - [`prefixspan`]: PrefixSpan with support = number of sequences, closed-pattern filter, an
//!   optional gap constraint and confidence (§5).
//! - [`signal_io`]: the trajectory-CSV side of `shearguard signal` (parsing from text, writing to
//!   a writer; the binary owns the files).
//!
//! These five modules are pure numeric code: no file system, no threads, no randomness without
//! an explicit seed.

pub mod cart;
pub mod control_modes;
pub mod dataset;
pub mod dwt;
pub mod figures;
pub mod mssa;
pub mod pipeline;
pub mod prefixspan;
pub mod report;
pub mod signal_io;

/// The SOP file (`shearguard-sop/1`) lives in [`shearguard_guidance::format`], below its writer (this module)
/// and its readers (the SOP follower, the daemon).
use std::path::PathBuf;

/// Errors of the distillation core. Every variant names what was wrong and where.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DistillError {
    /// A signal or dataset is shorter than the method needs.
    #[error("{what}: length {len} is too short (need at least {need})")]
    TooShort {
        /// What was too short (e.g. `"denoise input"`, `"MSSA channel 2"`).
        what: String,
        /// Its length.
        len: usize,
        /// The minimum.
        need: usize,
    },
    /// Channels (or rows) of different lengths where equal lengths are required.
    #[error("{what}: entry {index} has length {len}, expected {expected}")]
    Ragged {
        /// What was ragged (`"MSSA channels"`, `"tree rows"`, …).
        what: String,
        /// The offending entry (channel or row index).
        index: usize,
        /// Its length.
        len: usize,
        /// The length of the first entry.
        expected: usize,
    },
    /// A NaN or infinity in the input.
    #[error("{what}: non-finite value at channel/row {channel}, index {index}")]
    NonFinite {
        /// What held it.
        what: String,
        /// Channel (or row) index.
        channel: usize,
        /// Sample (or feature) index.
        index: usize,
    },
    /// No data at all (no channels, no rows, or only zero weights).
    #[error("{what}: empty dataset")]
    EmptyDataset {
        /// What was empty.
        what: String,
    },
    /// A configuration value out of its range.
    #[error("invalid {name}: {reason}")]
    InvalidConfig {
        /// The parameter (`"window"`, `"max_depth"`, …).
        name: String,
        /// Why.
        reason: String,
    },
    /// A malformed table (CSV) input.
    #[error("{}:{line}: {}{reason}", file.display(), column.as_ref().map(|c| format!("column `{c}`: ")).unwrap_or_default())]
    Csv {
        /// The file (as given by the caller; `-` for standard input).
        file: PathBuf,
        /// 1-based line number (1 = header).
        line: usize,
        /// The column concerned, if one.
        column: Option<String>,
        /// What was wrong.
        reason: String,
    },
    /// An I/O error while reading or writing a table.
    #[error("{}: {cause}", file.display())]
    Io {
        /// The file.
        file: PathBuf,
        /// The underlying error.
        cause: std::io::Error,
    },
}

/// Check that every value of `channels` is finite.
pub(crate) fn check_finite(what: &str, channels: &[Vec<f64>]) -> Result<(), DistillError> {
    for (c, ch) in channels.iter().enumerate() {
        if let Some(i) = ch.iter().position(|v| !v.is_finite()) {
            return Err(DistillError::NonFinite {
                what: what.to_string(),
                channel: c,
                index: i,
            });
        }
    }
    Ok(())
}

/// The deterministic test-noise generator of docs/algorithms.md#distillation-pipeline:
/// `s ← (1103515245·s + 12345) mod 2^31`, `u = s/2^31 − 0.5`, the first value after the first
/// update. Used by tests and benchmarks so that Rust and Python fixtures agree bit for bit.
#[derive(Debug, Clone)]
pub struct Lcg {
    state: u64,
}

impl Lcg {
    /// A generator with seed `s0` (the reference uses 12345).
    pub fn new(seed: u64) -> Self {
        Self {
            state: seed % (1 << 31),
        }
    }

    /// The next value in [−0.5, 0.5).
    pub fn next_u(&mut self) -> f64 {
        self.state = (1_103_515_245 * self.state + 12_345) % (1 << 31);
        self.state as f64 / 2_147_483_648.0 - 0.5
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lcg_matches_the_reference_noise() {
        // docs/algorithms.md#wavelet-denoising: noisy[0] = sin(0) + 0.5 cos(0) + 0.3 u_0 = 0.5465462145395577.
        let mut g = Lcg::new(12345);
        let u0 = g.next_u();
        assert!(
            (0.5 + 0.3 * u0 - 0.5465462145395577).abs() < 1e-15,
            "u0 = {u0}"
        );
    }

    #[test]
    fn csv_error_names_file_line_and_column() {
        let e = DistillError::Csv {
            file: "run.csv".into(),
            line: 7,
            column: Some("throttle".into()),
            reason: "`abc` is not a number".into(),
        };
        assert_eq!(
            e.to_string(),
            "run.csv:7: column `throttle`: `abc` is not a number"
        );
    }
}

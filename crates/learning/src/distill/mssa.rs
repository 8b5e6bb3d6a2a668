//! Multichannel singular spectrum analysis (MSSA) and W-MSSA (wavelet denoising, then MSSA),
//! docs/algorithms.md#mssa.
//!
//! # Stacking: vertical
//! The M channels' L×K Hankel matrices (`X^(p)[i,j] = x_p[i+j]`, K = N − L + 1) are stacked
//! **vertically** into the (ML)×K block trajectory matrix `X = [X^(1); …; X^(M)]`. This is the
//! climate-literature M-SSA (Broomhead–King, Ghil, Groth; pymssa's V-MSSA), whose lag-covariance
//! is the (ML)×(ML) matrix `X Xᵀ`, and it is the natural reading of the paper's "M = 9 channels,
//! window L = 40": each eigenvector is a joint space-time pattern of length ML, so a component
//! may have a different shape and phase in every channel (throttle and elevator respond to a
//! shear with different lags), while the rank bound is ML (360) rather than L (40). For a fixed
//! L the horizontal stacking (L × MK) gives a different decomposition; with the reference's
//! sinusoid test the vertical one recovers the clean signal better (RMSE 0.0169 vs 0.0381).
//!
//! # Decomposition
//! `S = X Xᵀ` is diagonalised with nalgebra's `SymmetricEigen`; eigenvalues are sorted
//! descending, `s_i = √λ_i`, and each eigenvector's sign is fixed so that its largest-|·|
//! component (the first on ties) is positive (reconstructions do not depend on signs, but the
//! vectors become reproducible). A group I is reconstructed as `X_I = U_I U_Iᵀ X`, then each
//! channel's block is averaged along its anti-diagonals (`min(n+1, L, K, N−n)` terms).
//!
//! # Standardisation
//! With `standardize` (the default), each channel is centred and divided by its standard
//! deviation (ddof 0) before embedding, and the reconstruction is scaled back and the mean
//! added: the channels have different units (throttle fraction, degrees, m/s), and without it
//! the channel with the largest numbers would own the leading components. A constant channel is
//! only centred. With `standardize = false` the raw values are embedded (no centring), which is
//! what the reference table uses.
//!
//! # Choosing r
//! The default keeps the smallest r whose eigenvalues hold 95 % of the total energy
//! (Σ_{i<r} λ_i ≥ 0.95·Σλ): a scale-free rule that keeps the dominant oscillatory pairs of
//! standardised control signals and drops the flat noise floor. [`ComponentRule::Fixed`] and the
//! Gavish–Donoho hard threshold (pymssa's optional rule, `s ≥ 2.858·median(s)`) are available.

use super::dwt::{self, DenoiseConfig};
use super::{DistillError, check_finite};
use nalgebra::{DMatrix, SymmetricEigen};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// How many leading components form the reconstruction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "rule")]
pub enum ComponentRule {
    /// Exactly the leading `r` components (1 ≤ r ≤ rank).
    Fixed {
        /// Number of components.
        r: usize,
    },
    /// The smallest r whose eigenvalues sum to at least `fraction` of the total, 0 < fraction ≤ 1.
    Energy {
        /// Energy fraction.
        fraction: f64,
    },
    /// Gavish–Donoho hard threshold for unknown noise: keep `s_i ≥ 2.858·median(s)` (median over
    /// the rank = min(ML, K) singular values). May keep 0 components (pure noise).
    GavishDonoho,
}

/// The Gavish–Donoho coefficient ω(β ≈ 1) for unknown noise level.
pub const GAVISH_DONOHO_OMEGA: f64 = 2.858;

/// MSSA settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MssaConfig {
    /// Window L in samples (default 40 = 4 s at 10 Hz); 2 ≤ L ≤ N − 1.
    pub window: usize,
    /// Component rule (default: 95 % energy).
    pub components: ComponentRule,
    /// Z-score each channel before embedding and undo it after (default true).
    pub standardize: bool,
}

impl Default for MssaConfig {
    fn default() -> Self {
        Self {
            window: 40,
            components: ComponentRule::Energy { fraction: 0.95 },
            standardize: true,
        }
    }
}

/// The result of [`mssa`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Mssa {
    /// All rank = min(ML, K) singular values, descending (of the standardised trajectory matrix
    /// when `standardize`).
    pub singular_values: Vec<f64>,
    /// The number r of leading components reconstructed.
    pub components: usize,
    /// Σ_{i<r} λ_i / Σ λ_i (1 when the total is 0).
    pub energy_fraction: f64,
    /// The reconstruction, `[channel][sample]`, in the input's units.
    pub reconstruction: Vec<Vec<f64>>,
}

/// A full MSSA decomposition of a set of channels (for grouping, elementary reconstructions and
/// w-correlations).
#[derive(Debug, Clone)]
pub struct Decomposition {
    /// Number of channels M.
    pub channels: usize,
    /// Samples per channel N.
    pub samples: usize,
    /// Window L.
    pub window: usize,
    /// Per-channel offset removed before embedding (0 without standardisation).
    pub mean: Vec<f64>,
    /// Per-channel scale divided out before embedding (1 without standardisation).
    pub scale: Vec<f64>,
    /// Eigenvalues of X Xᵀ, descending, clamped at 0; length ML.
    pub eigenvalues: Vec<f64>,
    /// Singular values √λ for the first rank = min(ML, K) eigenvalues.
    pub singular_values: Vec<f64>,
    /// Eigenvectors (columns, ML × ML), sorted and sign-fixed.
    u: DMatrix<f64>,
    /// The (standardised) block trajectory matrix, ML × K.
    x: DMatrix<f64>,
}

fn validate(channels: &[Vec<f64>], window: usize) -> Result<(usize, usize), DistillError> {
    let Some(first) = channels.first() else {
        return Err(DistillError::EmptyDataset {
            what: "MSSA input (no channels)".into(),
        });
    };
    let n = first.len();
    for (i, c) in channels.iter().enumerate() {
        if c.len() != n {
            return Err(DistillError::Ragged {
                what: "MSSA channels".into(),
                index: i,
                len: c.len(),
                expected: n,
            });
        }
    }
    check_finite("MSSA input", channels)?;
    if n < 3 {
        return Err(DistillError::TooShort {
            what: "MSSA channels".into(),
            len: n,
            need: 3,
        });
    }
    if window < 2 || window > n - 1 {
        return Err(DistillError::InvalidConfig {
            name: "window".into(),
            reason: format!(
                "L = {window} must satisfy 2 ≤ L ≤ N − 1 = {} for {n} samples",
                n - 1
            ),
        });
    }
    Ok((channels.len(), n))
}

impl Decomposition {
    /// Embed, standardise (optionally) and diagonalise.
    ///
    /// # Errors
    /// No channels, ragged or non-finite channels, fewer than 3 samples, or a window outside
    /// 2 ≤ L ≤ N − 1.
    pub fn new(
        channels: &[Vec<f64>],
        window: usize,
        standardize: bool,
    ) -> Result<Self, DistillError> {
        let (m, n) = validate(channels, window)?;
        let l = window;
        let k = n - l + 1;
        let (mut mean, mut scale) = (vec![0.0; m], vec![1.0; m]);
        if standardize {
            for (p, c) in channels.iter().enumerate() {
                let mu = c.iter().sum::<f64>() / n as f64;
                let var = c.iter().map(|v| (v - mu).powi(2)).sum::<f64>() / n as f64;
                mean[p] = mu;
                if var.sqrt() > 0.0 {
                    scale[p] = var.sqrt();
                }
            }
        }
        let x = DMatrix::from_fn(m * l, k, |row, j| {
            let (p, i) = (row / l, row % l);
            (channels[p][i + j] - mean[p]) / scale[p]
        });
        let s = &x * x.transpose();
        let eig = SymmetricEigen::new(s);
        let mut order: Vec<usize> = (0..m * l).collect();
        order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
        let mut u = DMatrix::zeros(m * l, m * l);
        let mut eigenvalues = Vec::with_capacity(m * l);
        for (dst, &src) in order.iter().enumerate() {
            let mut col = eig.eigenvectors.column(src).into_owned();
            let mut imax = 0;
            for i in 1..col.len() {
                if col[i].abs() > col[imax].abs() {
                    imax = i;
                }
            }
            if col[imax] < 0.0 {
                col.neg_mut();
            }
            u.set_column(dst, &col);
            eigenvalues.push(eig.eigenvalues[src].max(0.0));
        }
        let rank = (m * l).min(k);
        let singular_values = eigenvalues[..rank].iter().map(|v| v.sqrt()).collect();
        Ok(Self {
            channels: m,
            samples: n,
            window: l,
            mean,
            scale,
            eigenvalues,
            singular_values,
            u,
            x,
        })
    }

    /// min(ML, K): the number of non-trivial components.
    pub fn rank(&self) -> usize {
        self.singular_values.len()
    }

    /// Eigenvector `i` (length ML, channel-major blocks of L), sign-fixed.
    pub fn eigenvector(&self, i: usize) -> Vec<f64> {
        self.u.column(i).iter().copied().collect()
    }

    /// The number of leading components `rule` keeps.
    ///
    /// # Errors
    /// A fixed r outside 1..=rank or an energy fraction outside (0, 1].
    pub fn choose(&self, rule: &ComponentRule) -> Result<usize, DistillError> {
        let rank = self.rank();
        match *rule {
            ComponentRule::Fixed { r } => {
                if r == 0 || r > rank {
                    return Err(DistillError::InvalidConfig {
                        name: "components".into(),
                        reason: format!("r = {r} must be in 1..={rank} (the rank min(ML, K))"),
                    });
                }
                Ok(r)
            }
            ComponentRule::Energy { fraction } => {
                if !(fraction > 0.0 && fraction <= 1.0) {
                    return Err(DistillError::InvalidConfig {
                        name: "energy fraction".into(),
                        reason: format!("{fraction} is not in (0, 1]"),
                    });
                }
                let total: f64 = self.eigenvalues.iter().sum();
                if total <= 0.0 {
                    return Ok(0);
                }
                let mut acc = 0.0;
                for (i, l) in self.eigenvalues[..rank].iter().enumerate() {
                    acc += l;
                    if acc >= fraction * total {
                        return Ok(i + 1);
                    }
                }
                Ok(rank)
            }
            ComponentRule::GavishDonoho => {
                let med = dwt::median(&self.singular_values);
                Ok(self
                    .singular_values
                    .iter()
                    .filter(|&&s| s >= GAVISH_DONOHO_OMEGA * med)
                    .count())
            }
        }
    }

    /// Σ_{i<r} λ_i / Σ λ_i (1 when the total is 0).
    pub fn energy_fraction(&self, r: usize) -> f64 {
        let total: f64 = self.eigenvalues.iter().sum();
        if total <= 0.0 {
            1.0
        } else {
            self.eigenvalues[..r].iter().sum::<f64>() / total
        }
    }

    /// The reconstruction of the components `indices` (any subset of 0..ML), `[channel][sample]`,
    /// scaled back to the input's units but **without** the channel means: the sum over all
    /// components plus [`Decomposition::mean`] is the input.
    ///
    /// # Panics
    /// If an index is ≥ ML.
    pub fn reconstruct(&self, indices: &[usize]) -> Vec<Vec<f64>> {
        let (m, l, n) = (self.channels, self.window, self.samples);
        let k = n - l + 1;
        let mut out = vec![vec![0.0; n]; m];
        if indices.is_empty() {
            return out;
        }
        let ui = DMatrix::from_fn(m * l, indices.len(), |r, c| self.u[(r, indices[c])]);
        let w = ui.transpose() * &self.x; // |I| × K
        let y = ui * w; // ML × K
        for (p, o) in out.iter_mut().enumerate() {
            for j in 0..k {
                for i in 0..l {
                    o[i + j] += y[(p * l + i, j)];
                }
            }
            for (t, v) in o.iter_mut().enumerate() {
                let count = (t + 1).min(l).min(k).min(n - t);
                *v = *v / count as f64 * self.scale[p];
            }
        }
        out
    }
}

/// MSSA of `channels` (`[channel][sample]`, equal lengths) with `cfg`: the reconstruction of the
/// leading components chosen by `cfg.components`, plus the channel means.
///
/// # Errors
/// See [`Decomposition::new`] and [`Decomposition::choose`].
pub fn mssa(channels: &[Vec<f64>], cfg: &MssaConfig) -> Result<Mssa, DistillError> {
    let d = Decomposition::new(channels, cfg.window, cfg.standardize)?;
    let r = d.choose(&cfg.components)?;
    let idx: Vec<usize> = (0..r).collect();
    let mut reconstruction = d.reconstruct(&idx);
    for (o, mu) in reconstruction.iter_mut().zip(&d.mean) {
        for v in o.iter_mut() {
            *v += mu;
        }
    }
    Ok(Mssa {
        energy_fraction: d.energy_fraction(r),
        singular_values: d.singular_values,
        components: r,
        reconstruction,
    })
}

/// Reconstructions of several component groups (each a list of component indices) of one
/// decomposition, `[group][channel][sample]`, without the channel means (see
/// [`Decomposition::reconstruct`]). With `groups = [[0], [1], …, [ML−1]]` these are the
/// elementary reconstructions, which sum (plus the means) to the input.
///
/// # Errors
/// See [`Decomposition::new`]; an index ≥ ML is an [`DistillError::InvalidConfig`].
pub fn reconstruct_groups(
    channels: &[Vec<f64>],
    window: usize,
    standardize: bool,
    groups: &[Vec<usize>],
) -> Result<Vec<Vec<Vec<f64>>>, DistillError> {
    let d = Decomposition::new(channels, window, standardize)?;
    let ml = d.channels * d.window;
    if let Some(bad) = groups.iter().flatten().find(|&&i| i >= ml) {
        return Err(DistillError::InvalidConfig {
            name: "groups".into(),
            reason: format!("component {bad} does not exist (ML = {ml})"),
        });
    }
    Ok(groups.iter().map(|g| d.reconstruct(g)).collect())
}

/// The w-correlation of two reconstructed series of length N for window L (pymssa
/// `hankel_weighted_correlation`): `⟨a,b⟩_w/(‖a‖_w‖b‖_w)` with `w_n = min(n+1, L, K, N−n)`.
/// 0 when either series is identically zero.
///
/// # Panics
/// If the lengths differ or the window is not in 1..=N.
pub fn w_correlation(a: &[f64], b: &[f64], window: usize) -> f64 {
    assert_eq!(a.len(), b.len(), "w_correlation: lengths differ");
    let n = a.len();
    assert!(window >= 1 && window <= n, "w_correlation: bad window");
    let k = n - window + 1;
    let (mut ab, mut aa, mut bb) = (0.0, 0.0, 0.0);
    for t in 0..n {
        let w = (t + 1).min(window).min(k).min(n - t) as f64;
        ab += w * a[t] * b[t];
        aa += w * a[t] * a[t];
        bb += w * b[t] * b[t];
    }
    if aa == 0.0 || bb == 0.0 {
        0.0
    } else {
        ab / (aa.sqrt() * bb.sqrt())
    }
}

/// W-MSSA settings: wavelet denoising of each channel, then MSSA.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WmssaConfig {
    /// Per-channel wavelet denoising.
    pub denoise: DenoiseConfig,
    /// MSSA on the denoised channels.
    pub mssa: MssaConfig,
}

/// W-MSSA: [`dwt::denoise`] every channel with `cfg.denoise`, then [`mssa`] with `cfg.mssa`.
///
/// # Errors
/// Those of [`dwt::denoise`] (naming the channel) and [`mssa`].
pub fn wmssa(channels: &[Vec<f64>], cfg: &WmssaConfig) -> Result<Mssa, DistillError> {
    let mut den = Vec::with_capacity(channels.len());
    for (p, c) in channels.iter().enumerate() {
        let d = dwt::denoise(c, &cfg.denoise).map_err(|e| match e {
            DistillError::NonFinite { index, .. } => DistillError::NonFinite {
                what: "W-MSSA input".into(),
                channel: p,
                index,
            },
            DistillError::TooShort { len, need, .. } => DistillError::TooShort {
                what: format!("W-MSSA channel {p}"),
                len,
                need,
            },
            other => other,
        })?;
        den.push(d.signal);
    }
    mssa(&den, &cfg.mssa)
}

/// Timings of [`benchmark`] (seconds per run, best of the repetitions, one thread).
#[derive(Debug, Clone, Serialize)]
pub struct MssaBench {
    /// Channels M.
    pub channels: usize,
    /// Samples N.
    pub samples: usize,
    /// Window L.
    pub window: usize,
    /// Repetitions.
    pub reps: usize,
    /// Embedding and X Xᵀ.
    pub covariance_s: f64,
    /// `SymmetricEigen` of the ML×ML matrix, sorting and sign fixing.
    pub eigen_s: f64,
    /// Reconstruction of the 95 %-energy components (diagonal averaging included).
    pub reconstruct_s: f64,
    /// One whole [`mssa`] call with the default configuration.
    pub mssa_s: f64,
    /// Components kept by the default rule on the benchmark signal.
    pub components: usize,
}

/// Time MSSA on the reference's test signal shape (M channels of two shared sinusoids plus LCG
/// noise, seed 12345) with the default configuration and window `window`: the best of `reps`
/// runs of each stage. For `shearguard bench` (speed targets live there, not in tests).
///
/// # Errors
/// If the sizes are invalid for MSSA.
pub fn benchmark(
    channels: usize,
    samples: usize,
    window: usize,
    reps: usize,
) -> Result<MssaBench, DistillError> {
    let data = reference_signal(channels, samples, 0.5);
    let cfg = MssaConfig {
        window,
        ..MssaConfig::default()
    };
    let reps = reps.max(1);
    let (mut cov, mut eig, mut rec, mut total) = (f64::MAX, f64::MAX, f64::MAX, f64::MAX);
    let mut components = 0;
    for _ in 0..reps {
        let t0 = Instant::now();
        let d = Decomposition::new(&data, window, true)?;
        let t_dec = t0.elapsed().as_secs_f64();
        // Split the decomposition time: redo the covariance alone.
        let t1 = Instant::now();
        let s = &d.x * d.x.transpose();
        std::hint::black_box(&s);
        let t_cov = t1.elapsed().as_secs_f64();
        let r = d.choose(&cfg.components)?;
        let idx: Vec<usize> = (0..r).collect();
        let t2 = Instant::now();
        std::hint::black_box(d.reconstruct(&idx));
        let t_rec = t2.elapsed().as_secs_f64();
        let t3 = Instant::now();
        let out = mssa(&data, &cfg)?;
        let t_all = t3.elapsed().as_secs_f64();
        components = out.components;
        cov = cov.min(t_cov);
        eig = eig.min(t_dec - t_cov);
        rec = rec.min(t_rec);
        total = total.min(t_all);
    }
    Ok(MssaBench {
        channels,
        samples,
        window,
        reps,
        covariance_s: cov,
        eigen_s: eig.max(0.0),
        reconstruct_s: rec,
        mssa_s: total,
        components,
    })
}

/// The reference MSSA test signal (docs/algorithms.md#mssa): `t_n = 0.1n`,
/// `clean_p = (1+0.1p)·sin(2π·0.25t + 0.3p) + (0.5−0.03p)·sin(2π·0.5t + 0.7p)`, plus
/// `noise·u` from one LCG stream (seed 12345) in channel-major order (`noise = 0` for the clean
/// signal).
pub fn reference_signal(channels: usize, samples: usize, noise: f64) -> Vec<Vec<f64>> {
    let mut g = super::Lcg::new(12345);
    let tau = std::f64::consts::TAU;
    (0..channels)
        .map(|p| {
            let pf = p as f64;
            (0..samples)
                .map(|i| {
                    let t = 0.1 * i as f64;
                    let clean = (1.0 + 0.1 * pf) * (tau * 0.25 * t + 0.3 * pf).sin()
                        + (0.5 - 0.03 * pf) * (tau * 0.5 * t + 0.7 * pf).sin();
                    if noise != 0.0 {
                        clean + noise * g.next_u()
                    } else {
                        clean
                    }
                })
                .collect()
        })
        .collect()
}

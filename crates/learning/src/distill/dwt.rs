//! db4 discrete wavelet transform with the exact semantics of PyWavelets' `pywt.dwt`, `idwt`,
//! `wavedec`, `waverec` (mode `'symmetric'`, pywt's default) and `pywt.threshold(mode='soft')`,
//! and VisuShrink wavelet denoising (docs/algorithms.md#wavelet-denoising).
//!
//! Conventions (verified against pywt to ≤ 1e-15):
//! - half-sample symmetric extension `… x1 x0 | x0 x1 … x_{N−1} | x_{N−1} x_{N−2} …`;
//! - forward: `cA[o] = Σ_j dec_lo[j]·x̃(2o+1−j)`, `o = 0 … ⌊(N+F−1)/2⌋−1` (same with `dec_hi`);
//! - inverse: `y[n] = Σ_k cA[k]·rec_lo[n+F−2−2k] + cD[k]·rec_hi[n+F−2−2k]`, length `2·len−F+2`;
//! - `waverec` drops the approximation's last sample when it is one longer than the detail band
//!   (so an odd-length input comes back one sample longer, like pywt).

use super::DistillError;
use serde::{Deserialize, Serialize};

/// pywt `Wavelet('db4').dec_lo`.
pub const DB4_DEC_LO: [f64; 8] = [
    -0.010597401785069032,
    0.0328830116668852,
    0.030841381835560764,
    -0.18703481171909309,
    -0.027983769416859854,
    0.6308807679298589,
    0.7148465705529157,
    0.2303778133088965,
];

/// Filter length F.
const F: usize = DB4_DEC_LO.len();

/// pywt `Wavelet('db4').dec_hi`: `dec_hi[j] = (−1)^{j+1}·dec_lo[F−1−j]`.
pub const DB4_DEC_HI: [f64; 8] = {
    let mut h = [0.0; F];
    let mut j = 0;
    while j < F {
        let v = DB4_DEC_LO[F - 1 - j];
        h[j] = if j % 2 == 0 { -v } else { v };
        j += 1;
    }
    h
};

/// Index into the half-sample symmetric extension of a length-`n` signal.
fn sym(k: isize, n: usize) -> usize {
    let n2 = 2 * n as isize;
    let mut m = k.rem_euclid(n2);
    if m >= n as isize {
        m = n2 - 1 - m;
    }
    m as usize
}

/// Length of one DWT band for a length-`n` input: `⌊(n+F−1)/2⌋` (pywt `dwt_coeff_len`).
pub fn coeff_len(n: usize) -> usize {
    (n + F - 1) / 2
}

/// pywt `dwt_max_level(n, 8)`: the deepest useful level (`⌊log2(n/(F−1))⌋`, 0 if `n < F−1`).
pub fn max_level(n: usize) -> usize {
    // floor(log2(n / (F−1))): the largest l with n ≥ (F−1)·2^l.
    let mut l = 0;
    while n >= (F - 1) << (l + 1) {
        l += 1;
    }
    if n < F - 1 { 0 } else { l }
}

/// Single-level db4 DWT (`pywt.dwt(x, 'db4', mode='symmetric')`): `(cA, cD)`. An empty input
/// gives empty bands.
pub fn dwt(x: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let n = x.len();
    if n == 0 {
        return (Vec::new(), Vec::new());
    }
    let len = coeff_len(n);
    let mut ca = Vec::with_capacity(len);
    let mut cd = Vec::with_capacity(len);
    for o in 0..len {
        let (mut a, mut d) = (0.0, 0.0);
        let top = 2 * o + 1; // x̃ index of tap j = 0; taps run down to top − (F − 1)
        if top >= F - 1 && top < n {
            // Interior: no extension needed (same summation order as the boundary path).
            for j in 0..F {
                let v = x[top - j];
                a += DB4_DEC_LO[j] * v;
                d += DB4_DEC_HI[j] * v;
            }
        } else {
            for j in 0..F {
                let v = x[sym(top as isize - j as isize, n)];
                a += DB4_DEC_LO[j] * v;
                d += DB4_DEC_HI[j] * v;
            }
        }
        ca.push(a);
        cd.push(d);
    }
    (ca, cd)
}

/// Single-level db4 inverse DWT (`pywt.idwt(ca, cd, 'db4', mode='symmetric')`), output length
/// `2·len(ca) − F + 2` (empty if that is not positive).
///
/// # Panics
/// If `ca` and `cd` differ in length (pywt raises a `ValueError`).
pub fn idwt(ca: &[f64], cd: &[f64]) -> Vec<f64> {
    assert_eq!(
        ca.len(),
        cd.len(),
        "idwt: approximation and detail bands differ in length"
    );
    let len = ca.len();
    let out_len = (2 * len + 2).saturating_sub(F);
    let mut y = Vec::with_capacity(out_len);
    for n in 0..out_len {
        // Filter index i = n + F − 2 − 2k ∈ [0, F)  ⇔  k ∈ [(n−1)/2, (n+F−2)/2].
        let top = (n + F - 2) / 2;
        let bottom = (n + 1).div_ceil(2).saturating_sub(1); // ⌈(n−1)/2⌉ for n ≥ 1, 0 for n = 0
        let mut s = 0.0;
        for k in bottom..=top.min(len - 1) {
            let i = n + F - 2 - 2 * k;
            if i < F {
                // rec_lo[i] = dec_lo[F−1−i], rec_hi[i] = dec_hi[F−1−i].
                s += ca[k] * DB4_DEC_LO[F - 1 - i] + cd[k] * DB4_DEC_HI[F - 1 - i];
            }
        }
        y.push(s);
    }
    y
}

/// Multilevel decomposition (`pywt.wavedec(x, 'db4', mode='symmetric', level=level)`):
/// `[cA_level, cD_level, …, cD1]`, coarsest first. Like pywt it proceeds (pywt only warns) when
/// `level` exceeds [`max_level`]; `level = 0` gives `[x]`.
pub fn wavedec(x: &[f64], level: usize) -> Vec<Vec<f64>> {
    let mut details = Vec::with_capacity(level);
    let mut a = x.to_vec();
    for _ in 0..level {
        let (ca, cd) = dwt(&a);
        details.push(cd);
        a = ca;
    }
    let mut out = Vec::with_capacity(level + 1);
    out.push(a);
    out.extend(details.into_iter().rev());
    out
}

/// Multilevel reconstruction (`pywt.waverec(coeffs, 'db4', mode='symmetric')`). For an odd
/// original length the result is one sample longer than the signal (truncate it, as pywt users
/// do).
///
/// # Panics
/// If `coeffs` is empty or the band lengths are inconsistent (pywt raises a `ValueError`).
pub fn waverec(coeffs: &[Vec<f64>]) -> Vec<f64> {
    assert!(!coeffs.is_empty(), "waverec: no coefficients");
    let mut a = coeffs[0].clone();
    for d in &coeffs[1..] {
        if a.len() == d.len() + 1 {
            a.pop();
        }
        assert_eq!(a.len(), d.len(), "waverec: coefficient shapes do not match");
        a = idwt(&a, d);
    }
    a
}

/// `pywt.threshold(c, λ, mode='soft')`: `sign(c)·max(|c| − λ, 0)`.
pub fn soft_threshold(c: f64, lambda: f64) -> f64 {
    let m = c.abs() - lambda;
    if m > 0.0 { m * c.signum() } else { 0.0 }
}

/// How the noise level and threshold are chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ThresholdRule {
    /// VisuShrink, the classic reading of the paper's "soft universal threshold": σ =
    /// median(|cD1|)/0.6745 from the finest band only, λ = σ·√(2 ln N), the same λ on every
    /// detail band.
    #[default]
    Universal,
    /// σ_j = median(|cD_j|)/0.6745 and λ_j = σ_j·√(2 ln N) per detail band (for coloured noise).
    LevelDependent,
}

/// Wavelet denoising settings. The default (level 3, universal threshold) is the paper's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DenoiseConfig {
    /// Decomposition level (default 3). At 10 Hz the level-3 approximation band is about
    /// 0–0.625 Hz; faster content is shrunk (docs/algorithms.md#wavelet-denoising caveat).
    pub level: usize,
    /// Threshold rule (default universal).
    pub rule: ThresholdRule,
}

impl Default for DenoiseConfig {
    fn default() -> Self {
        Self {
            level: 3,
            rule: ThresholdRule::Universal,
        }
    }
}

/// The result of [`denoise`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Denoised {
    /// The denoised signal, truncated to the input length.
    pub signal: Vec<f64>,
    /// Noise estimate σ per detail band, coarsest first (`cD_level … cD1`); all equal for the
    /// universal rule.
    pub sigma: Vec<f64>,
    /// Threshold λ per detail band, coarsest first.
    pub lambda: Vec<f64>,
}

/// The median as numpy computes it (mean of the two middle values for an even count; NaN for
/// an empty slice, as numpy's `median` of an empty array). The one median of the workspace.
pub fn median(v: &[f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n % 2 == 1 {
        s[n / 2]
    } else {
        // numpy: mean of the two middle elements, computed as (a + b) / 2.
        (s[n / 2 - 1] + s[n / 2]) / 2.0
    }
}

/// The MAD noise estimate of one band: `median(|c|)/0.6745`.
fn mad_sigma(band: &[f64]) -> f64 {
    let abs: Vec<f64> = band.iter().map(|c| c.abs()).collect();
    median(&abs) / 0.6745
}

/// Wavelet-denoise one signal: `wavedec` (db4, symmetric, `cfg.level`), soft-threshold the
/// detail bands (the approximation is kept), `waverec`, truncate to the input length.
///
/// # Errors
/// [`DistillError::InvalidConfig`] for level 0, [`DistillError::TooShort`] for fewer than 2
/// samples, [`DistillError::NonFinite`] for NaN/∞ input.
pub fn denoise(x: &[f64], cfg: &DenoiseConfig) -> Result<Denoised, DistillError> {
    if cfg.level == 0 {
        return Err(DistillError::InvalidConfig {
            name: "level".into(),
            reason: "the decomposition level must be at least 1".into(),
        });
    }
    if cfg.level > 32 {
        return Err(DistillError::InvalidConfig {
            name: "level".into(),
            reason: format!("{} is not a sensible decomposition level (≤ 32)", cfg.level),
        });
    }
    if x.len() < 2 {
        return Err(DistillError::TooShort {
            what: "denoise input".into(),
            len: x.len(),
            need: 2,
        });
    }
    if let Some(i) = x.iter().position(|v| !v.is_finite()) {
        return Err(DistillError::NonFinite {
            what: "denoise input".into(),
            channel: 0,
            index: i,
        });
    }
    let n = x.len();
    let mut coeffs = wavedec(x, cfg.level);
    let factor = (2.0 * (n as f64).ln()).sqrt();
    let bands = coeffs.len() - 1;
    let (sigma, lambda): (Vec<f64>, Vec<f64>) = match cfg.rule {
        ThresholdRule::Universal => {
            let s = mad_sigma(&coeffs[bands]);
            (vec![s; bands], vec![s * factor; bands])
        }
        ThresholdRule::LevelDependent => coeffs[1..]
            .iter()
            .map(|b| {
                let s = mad_sigma(b);
                (s, s * factor)
            })
            .unzip(),
    };
    for (band, &l) in coeffs[1..].iter_mut().zip(&lambda) {
        for c in band.iter_mut() {
            *c = soft_threshold(*c, l);
        }
    }
    let mut signal = waverec(&coeffs);
    signal.truncate(n);
    Ok(Denoised {
        signal,
        sigma,
        lambda,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn filters_are_pywt_db4() {
        // pywt 1.9.0 `Wavelet('db4').dec_hi`, printed with repr() (docs/algorithms.md#distillation-pipeline rounds these
        // to 16 digits, 1 ulp off in three entries).
        let hi = [
            -0.2303778133088965,
            0.7148465705529157,
            -0.6308807679298589,
            -0.027983769416859854,
            0.18703481171909309,
            0.030841381835560764,
            -0.0328830116668852,
            -0.010597401785069032,
        ];
        assert_eq!(DB4_DEC_HI, hi);
        // Orthonormal: Σh² = 1, Σh = √2.
        let s2: f64 = DB4_DEC_LO.iter().map(|h| h * h).sum();
        let s: f64 = DB4_DEC_LO.iter().sum();
        assert!((s2 - 1.0).abs() < 1e-14 && (s - 2f64.sqrt()).abs() < 1e-14);
    }

    #[test]
    fn symmetric_extension_indices() {
        // x̃ for n = 3: … x1 x0 | x0 x1 x2 | x2 x1 x0 | x0 …
        let got: Vec<usize> = (-4..8).map(|k| sym(k, 3)).collect();
        assert_eq!(got, vec![2, 2, 1, 0, 0, 1, 2, 2, 1, 0, 0, 1]);
    }

    #[test]
    fn band_lengths_and_max_level() {
        let x = vec![1.0; 400];
        let lens: Vec<usize> = wavedec(&x, 3).iter().map(Vec::len).collect();
        assert_eq!(lens, vec![56, 56, 105, 203]);
        let lens: Vec<usize> = wavedec(&x[..37], 3).iter().map(Vec::len).collect();
        assert_eq!(lens, vec![10, 10, 14, 22]);
        assert_eq!(max_level(400), 5);
        assert_eq!(max_level(37), 2);
        assert_eq!(max_level(6), 0);
        assert_eq!(max_level(7), 0);
        assert_eq!(max_level(14), 1);
    }

    #[test]
    fn soft_threshold_is_pywt() {
        assert_eq!(soft_threshold(1.5, 0.5), 1.0);
        assert_eq!(soft_threshold(-1.5, 0.5), -1.0);
        assert_eq!(soft_threshold(0.3, 0.5), 0.0);
        assert_eq!(soft_threshold(-0.5, 0.5), 0.0);
    }

    #[test]
    fn median_like_numpy() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
        assert!(median(&[]).is_nan());
    }
}

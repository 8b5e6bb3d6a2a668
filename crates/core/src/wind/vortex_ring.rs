//! Vortex-ring microburst (Ivan 1986; Schultz 1990): one axisymmetric ring vortex plus its
//! mirror image in the ground plane, with the exact (elliptic-integral) or Ivan's rational kernel
//! and an optional divergence-free "ψ-Rankine" core; and a Schultz-type sum of several rings.
//!
//! Reference: docs/physics.md#vortex-ring-microburst.
//!
//! # Conventions
//! - Cylindrical coordinates about the ring axis: `r` ≥ 0 is the horizontal distance from the
//!   axis (m), `z` the height above ground (m, positive up). `u` is the radial wind (m/s,
//!   positive outward), `w` the vertical wind (m/s, positive **up**).
//! - NED output: for an aircraft at north/east offset `(ΔN, ΔE)` from the axis and height
//!   `z = -position.z`, the wind is `(u·ΔN/r, u·ΔE/r, -w)`, so a downdraft has a positive down
//!   component.
//! - Circulation `Γ > 0` (m²/s) is the microburst sense: flow **down** on the axis and
//!   **outward** beneath the ring (vorticity along `-e_θ`).
//!
//! # Model
//! One ring of radius `R` at height `Z` has Lamb's Stokes stream function
//! `ψ = -(Γ/2π)·S·F(λ)`, with `r1`/`r2` the distances (in the meridian plane) to the nearest and
//! farthest point of the ring, `S = r1 + r2`, `λ = (r2 − r1)/S` and `F = K(λ) − E(λ)` (complete
//! elliptic integrals of modulus `λ`) or Ivan's `F_I = 0.788 λ²/(0.25 + 0.75√(1 − λ²))`. The
//! velocity is `u = −(1/r)∂ψ/∂z`, `w = +(1/r)∂ψ/∂r`, so the field is solenoidal by construction.
//! The ground is made impermeable by the image ring (`−Z`, `−Γ`), so `w(r, 0) = 0` exactly.
//!
//! Every velocity is computed by one generic chain-rule code path (docs/physics.md#stream-function) from `r1e`,
//! `r2` and `F(λ)`, `F′(λ)` (and `F″` for the analytic Jacobian). The core option B replaces `r1`
//! by `r1e = R_c·exp((r1²/R_c² − 1)/2)` inside `r1 < R_c`, which keeps the field exactly
//! solenoidal inside the core and unchanged outside it. Within `r < 10⁻³·R` of the axis the closed
//! forms cancel catastrophically, so the axis series (through `r²` in `w` and `r³` in `u`) is
//! used there instead.

use std::f64::consts::{FRAC_PI_2, PI};

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use super::WindField;

/// Ivan's constant in `F_I(λ) = 0.788 λ²/(0.25 + 0.75√(1 − λ²))`, dimensionless.
pub const IVAN_COEFFICIENT: f64 = 0.788;

/// Ratio of Ivan's on-axis velocity to the exact one, `4·0.788/π ≈ 1.003312`, dimensionless.
/// It is exact on the axis (and through the `r²`/`r³` terms of the axis series).
pub const IVAN_AXIS_FACTOR: f64 = 4.0 * IVAN_COEFFICIENT / PI;

/// Below `r < AXIS_SERIES_FRACTION·R` (m) the axis series replaces the closed form.
pub const AXIS_SERIES_FRACTION: f64 = 1e-3;

/// A thin filament is treated as "hit" when the distance to it is below this fraction of `R`;
/// the ring then contributes nothing (its velocity is unbounded there).
const FILAMENT_FRACTION: f64 = 1e-12;

/// AGM stops once `c_n ≤ AGM_TOL·a_n`; the neglected error is then `≲ AGM_TOL²/4` relative.
const AGM_TOL: f64 = 1.5e-8;

/// Hard cap on AGM iterations (never reached for valid input; convergence is quadratic).
const AGM_MAX_ITER: usize = 40;

const FRAC_1_2PI: f64 = 0.5 / PI;

// ------------------------------------------------------------------------------------------------
// Complete elliptic integrals
// ------------------------------------------------------------------------------------------------

/// AGM core: returns `(K, K − E)` for parameter `m = k²` and complementary modulus
/// `kc = √(1 − m)` (both supplied so callers can pass an accurately computed `kc`).
///
/// `K = π/(2·AGM(1, kc))`, `K − E = K·Σ_{n≥0} 2^{n−1} c_n²` with `c_0² = m`. The first step uses
/// `c_1 = (1 − kc)/2 = m/(2(1 + kc))`, which avoids cancellation for small `m`, so `K − E` keeps
/// full relative accuracy as `m → 0`.
#[inline(always)]
fn agm_k_kme(m: f64, kc: f64) -> (f64, f64) {
    let mut c = 0.5 * m / (1.0 + kc);
    let mut a = 0.5 * (1.0 + kc);
    let mut b = kc.sqrt();
    let mut weight = 1.0;
    let mut sum = 0.5 * m + c * c;
    let mut iter = 0;
    while c.abs() > AGM_TOL * a && iter < AGM_MAX_ITER {
        c = 0.5 * (a - b);
        let a_next = 0.5 * (a + b);
        b = (a * b).sqrt();
        a = a_next;
        weight *= 2.0;
        sum += weight * c * c;
        iter += 1;
    }
    let k = FRAC_PI_2 / a;
    (k, k * sum)
}

/// Complete elliptic integrals of the first and second kind, `(K(m), E(m))`, dimensionless.
///
/// Convention: **parameter** `m = k²` (as in Abramowitz & Stegun and `scipy.special.ellipk`),
/// `K(m) = ∫₀^{π/2} (1 − m sin²θ)^{−1/2} dθ`, `E(m) = ∫₀^{π/2} (1 − m sin²θ)^{1/2} dθ`.
/// Valid for `m < 1` (negative `m` included); `m = 1` gives `(∞, 1)`, `m > 1` or NaN gives NaN.
/// Computed by the arithmetic–geometric mean; relative accuracy about 1e-15.
pub fn elliptic_ke(m: f64) -> (f64, f64) {
    if m.is_nan() || m > 1.0 {
        return (f64::NAN, f64::NAN);
    }
    if m == 1.0 {
        return (f64::INFINITY, 1.0);
    }
    let (k, kme) = agm_k_kme(m, (1.0 - m).sqrt());
    (k, k - kme)
}

/// Complete elliptic integral of the first kind `K(m)`, parameter `m = k²` (see [`elliptic_ke`]).
pub fn elliptic_k(m: f64) -> f64 {
    elliptic_ke(m).0
}

/// Complete elliptic integral of the second kind `E(m)`, parameter `m = k²` (see
/// [`elliptic_ke`]).
pub fn elliptic_e(m: f64) -> f64 {
    elliptic_ke(m).1
}

// ------------------------------------------------------------------------------------------------
// Configuration types
// ------------------------------------------------------------------------------------------------

/// Which function stands for `K(λ) − E(λ)` in the ring's stream function.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Kernel {
    /// Exact `K(λ) − E(λ)` (AGM); equals the Biot–Savart field of the filament.
    #[default]
    Exact,
    /// Ivan's rational fit `F_I(λ) = 0.788 λ²/(0.25 + 0.75√(1 − λ²))`: cheaper; about 0.3 % high
    /// away from the filament (×1.003312 on the axis), within 1 % beyond 0.2·R from it.
    Ivan,
}

/// Treatment of the filament singularity.
///
/// Serialised internally tagged, e.g. `{"type": "none"}` or
/// `{"type": "psi_rankine", "radius_m": 250.0}`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Core {
    /// Thin filament: velocity unbounded as the filament is approached (∝ 1/r1 for the exact
    /// kernel, ∝ r1^{−1/2} for Ivan's). Exactly at the filament the ring contributes zero.
    #[default]
    None,
    /// Option B of docs/physics.md#core-model, "ψ-Rankine": inside `r1 < radius_m` the stream function uses
    /// `r1e = R_c·exp((r1²/R_c² − 1)/2)` instead of `r1`. Unchanged outside the core, exactly
    /// solenoidal, continuous velocity (gradient kinks at `r1 = R_c`); solid-body-like rotation
    /// inside in the locally 2-D limit. Requires `0 < radius_m < R`.
    PsiRankine {
        /// Core radius `R_c`, m.
        radius_m: f64,
    },
}

impl Core {
    /// Core radius, m (0 for the thin filament).
    #[inline]
    pub fn radius_m(&self) -> f64 {
        match *self {
            Core::None => 0.0,
            Core::PsiRankine { radius_m } => radius_m,
        }
    }
}

/// Why a [`VortexRing`]'s parameters are unusable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VortexRingError {
    /// The ring radius must be finite and > 0 (m).
    #[error("ring radius must be finite and > 0 m, got {0}")]
    Radius(f64),
    /// The ring height must be finite and > 0 m above ground.
    #[error("ring height must be finite and > 0 m, got {0}")]
    Height(f64),
    /// The circulation must be finite (m²/s).
    #[error("circulation must be finite, got {0}")]
    Circulation(f64),
    /// The core radius must satisfy 0 < R_c < R (m).
    #[error("core radius must satisfy 0 < R_c < R = {ring_radius_m} m, got {core_radius_m}")]
    CoreRadius {
        /// Offending core radius, m.
        core_radius_m: f64,
        /// Ring radius, m.
        ring_radius_m: f64,
    },
    /// The axis position must be finite (m).
    #[error("axis position must be finite, got ({0}, {1})")]
    Axis(f64, f64),
    /// The target downdraft must be finite and > 0 (m/s).
    #[error("target maximum downdraft must be finite and > 0 m/s, got {0}")]
    Target(f64),
}

fn default_true() -> bool {
    true
}

/// One vortex-ring microburst: a horizontal ring vortex (plus, by default, its ground image),
/// steady in time. Implements [`WindField`] in NED.
///
/// Fields are plain data (deserialisable from scenario files); call
/// [`validate`](VortexRing::validate) after deserialising.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VortexRing {
    /// North coordinate of the ring axis, NED, m (from the runway origin).
    #[serde(default)]
    pub axis_north_m: f64,
    /// East coordinate of the ring axis, NED, m.
    #[serde(default)]
    pub axis_east_m: f64,
    /// Ring radius `R` (horizontal distance from the axis to the filament), m, > 0.
    pub ring_radius_m: f64,
    /// Ring height `Z` above ground, m, > 0.
    pub ring_height_m: f64,
    /// Circulation `Γ`, m²/s; positive = microburst sense (downflow on the axis).
    pub circulation_m2_per_s: f64,
    /// Stream-function kernel (default exact).
    #[serde(default)]
    pub kernel: Kernel,
    /// Core treatment (default thin filament).
    #[serde(default)]
    pub core: Core,
    /// Whether the ground-image ring (`−Z`, `−Γ`) is included, making `w = 0` on `z = 0`
    /// (default true).
    #[serde(default = "default_true")]
    pub ground_image: bool,
}

/// Cylindrical velocity and its derivatives, summed over the ring and its image.
///
/// `a = u/r` (1/s), `w` (m/s, up); with `JAC`: `b = (∂a/∂r)/r` (1/(m·s)), `a_z = ∂a/∂z`
/// (1/(m·s)), `c = (∂w/∂r)/r` (1/(m·s)), `w_z = ∂w/∂z` (1/s). These forms stay regular on the
/// axis.
#[derive(Debug, Clone, Copy, Default)]
struct Cyl {
    a: f64,
    w: f64,
    b: f64,
    a_z: f64,
    c: f64,
    w_z: f64,
}

/// First and second derivatives of a ring's stream function ψ(r, z), m³/s per m^k.
#[derive(Debug, Clone, Copy, Default)]
struct PsiDerivs {
    r: f64,
    z: f64,
    rr: f64,
    rz: f64,
    zz: f64,
}

/// `(F, F′, F″)` of the exact kernel `F = K(λ) − E(λ)`, given `m = λ²`, `kc = √(1 − λ²)` and
/// `mc = 1 − λ²` (computed without cancellation by the caller).
///
/// `F′ = λE/(1 − λ²)`, `F″ = (2E − K)/(1 − λ²) + 2λ²E/(1 − λ²)²` (from `dE/dλ = (E − K)/λ`).
#[inline(always)]
fn kernel_exact<const SECOND: bool>(lam: f64, m: f64, kc: f64, mc: f64) -> (f64, f64, f64) {
    let (k, kme) = agm_k_kme(m, kc);
    let e = k - kme;
    let imc = 1.0 / mc;
    let fp = lam * e * imc;
    let fpp = if SECOND {
        (2.0 * e - k) * imc + 2.0 * m * e * imc * imc
    } else {
        0.0
    };
    (kme, fp, fpp)
}

/// `(F, F′, F″)` of Ivan's kernel, `q = √(1 − λ²)`, `D = 0.25 + 0.75q`:
/// `F = 0.788λ²/D`, `F′ = 0.788[2λ/D + 0.75λ³/(qD²)]`,
/// `F″ = 0.788[2/D + 1.5λ²/(qD²) + 0.75(3λ²/(qD²) + λ⁴/(q³D²) + 1.5λ⁴/(q²D³))]`.
#[inline(always)]
fn kernel_ivan<const SECOND: bool>(lam: f64, m: f64, q: f64) -> (f64, f64, f64) {
    let id = 1.0 / (0.25 + 0.75 * q);
    let iq = 1.0 / q;
    let id2 = id * id;
    let f = IVAN_COEFFICIENT * m * id;
    let m_iq_id2 = m * iq * id2;
    let fp = IVAN_COEFFICIENT * (2.0 * lam * id + 0.75 * lam * m_iq_id2);
    let fpp = if SECOND {
        IVAN_COEFFICIENT
            * (2.0 * id
                + 1.5 * m_iq_id2
                + 0.75 * (3.0 * m_iq_id2 + m * m_iq_id2 * iq * iq + 1.5 * m * m_iq_id2 * iq * id))
    } else {
        0.0
    };
    (f, fp, fpp)
}

/// Derivatives of ψ for one ring (radius `radius`, height `height` — negative for the image —,
/// circulation `gamma`) at `(r, h)`, by the generic chain rule of docs/physics.md#stream-function:
/// `ψ_x = −(Γ/2π)[S_x F + S F′ λ_x]`, with `S = r1e + r2`, `λ = (r2 − r1e)/S`.
///
/// `rc` is the core radius (0 = thin). Cancellation-free forms are used:
/// `λ = (4rR + r1² − r1e²)/S²`, `1 − λ² = 4 r1e r2/S²`,
/// `λ_x = 2(r1e ∂r2/∂x − r2 ∂r1e/∂x)/S²` with the z-part written as `ζ g1 (δ1 − 4rR)/r2`.
#[inline(always)]
fn ring_psi<const JAC: bool>(
    r: f64,
    h: f64,
    radius: f64,
    height: f64,
    gamma: f64,
    kernel: Kernel,
    rc: f64,
) -> PsiDerivs {
    let zeta = h - height;
    let xm = r - radius;
    let xp = r + radius;
    let z2 = zeta * zeta;
    let r1s = xm * xm + z2;
    let r2s = xp * xp + z2;
    let r2 = r2s.sqrt();
    let rc2 = rc * rc;

    // r1e and its radial-derivative factors: ∂r1e/∂x_i = g1·X_i, ∂²r1e/∂x_i∂x_j = a1·X_i·X_j
    // + g1·δ_ij, with X = (r − R, z − Z); d1 = r1e/g1 − r1², de = r1² − r1e².
    let (r1e, g1, a1, d1, de);
    if r1s < rc2 {
        let irc2 = 1.0 / rc2;
        r1e = rc * (0.5 * (r1s * irc2 - 1.0)).exp();
        g1 = r1e * irc2;
        a1 = g1 * irc2;
        d1 = rc2 - r1s;
        de = r1s - r1e * r1e;
    } else {
        let r1 = r1s.sqrt();
        if r1 <= FILAMENT_FRACTION * radius {
            return PsiDerivs::default();
        }
        r1e = r1;
        g1 = 1.0 / r1;
        a1 = -g1 * g1 * g1;
        d1 = 0.0;
        de = 0.0;
    }

    let ir2 = 1.0 / r2;
    let s = r1e + r2;
    let is = 1.0 / s;
    let is2 = is * is;
    let four_rr = 4.0 * r * radius;
    let lam = (four_rr + de) * is2;
    let m = lam * lam;
    let mc = 4.0 * r1e * r2 * is2;
    let kc = mc.sqrt();

    let r1e_r = g1 * xm;
    let r1e_z = g1 * zeta;
    let r2_r = xp * ir2;
    let r2_z = zeta * ir2;
    let s_r = r1e_r + r2_r;
    let s_z = r1e_z + r2_z;
    let n_r = r1e * r2_r - r2 * r1e_r;
    let n_z = zeta * g1 * (d1 - four_rr) * ir2;
    let lam_r = 2.0 * n_r * is2;
    let lam_z = 2.0 * n_z * is2;

    let (f, fp, fpp) = match kernel {
        Kernel::Exact => kernel_exact::<JAC>(lam, m, kc, mc),
        Kernel::Ivan => kernel_ivan::<JAC>(lam, m, kc),
    };

    let cpsi = -gamma * FRAC_1_2PI;
    let s_fp = s * fp;
    let mut out = PsiDerivs {
        r: cpsi * (s_r * f + s_fp * lam_r),
        z: cpsi * (s_z * f + s_fp * lam_z),
        ..PsiDerivs::default()
    };
    if JAC {
        let ir2_3 = ir2 * ir2 * ir2;
        let r2_rr = z2 * ir2_3;
        let r2_zz = xp * xp * ir2_3;
        let r2_rz = -xp * zeta * ir2_3;
        let r1e_rr = a1 * xm * xm + g1;
        let r1e_zz = a1 * z2 + g1;
        let r1e_rz = a1 * xm * zeta;
        let s_rr = r1e_rr + r2_rr;
        let s_zz = r1e_zz + r2_zz;
        let s_rz = r1e_rz + r2_rz;
        let n_rr = r1e * r2_rr - r2 * r1e_rr;
        let n_zz = r1e * r2_zz - r2 * r1e_zz;
        let n_rz = r1e_z * r2_r + r1e * r2_rz - r2_z * r1e_r - r2 * r1e_rz;
        let lam_rr = 2.0 * (n_rr * is2 - lam_r * s_r * is);
        let lam_zz = 2.0 * (n_zz * is2 - lam_z * s_z * is);
        let lam_rz = 2.0 * (n_rz * is2 - lam_r * s_z * is);
        let s_fpp = s * fpp;
        out.rr = cpsi * (s_rr * f + 2.0 * s_r * lam_r * fp + s_fpp * lam_r * lam_r + s_fp * lam_rr);
        out.zz = cpsi * (s_zz * f + 2.0 * s_z * lam_z * fp + s_fpp * lam_z * lam_z + s_fp * lam_zz);
        out.rz = cpsi
            * (s_rz * f + (s_r * lam_z + s_z * lam_r) * fp + s_fpp * lam_r * lam_z + s_fp * lam_rz);
    }
    out
}

/// Axis series of one ring (no image): adds `a, w, b, a_z, c, w_z` (see [`Cyl`]) to `acc`.
///
/// With `w0(ζ) = −f·ΓR²/(2d³)`, `d² = R² + ζ²` (`f` = 1 exact, [`IVAN_AXIS_FACTOR`] Ivan):
/// `w = w0 − r²w0″/4`, `u = −r w0′/2 + r³ w0‴/16` (potential flow about the axis).
#[inline(always)]
fn ring_axis_series<const JAC: bool>(
    acc: &mut Cyl,
    r2: f64,
    h: f64,
    radius: f64,
    height: f64,
    c0: f64,
) {
    let zeta = h - height;
    let z2 = zeta * zeta;
    let rr = radius * radius;
    let id2 = 1.0 / (rr + z2);
    let id = id2.sqrt();
    let id3 = id * id2;
    let id5 = id3 * id2;
    let id7 = id5 * id2;
    let id9 = id7 * id2;
    let w0 = -c0 * id3;
    let w1 = 3.0 * c0 * zeta * id5;
    let w2 = 3.0 * c0 * id7 * (rr - 4.0 * z2);
    let w3 = 15.0 * c0 * zeta * id9 * (4.0 * z2 - 3.0 * rr);
    acc.a += -0.5 * w1 + r2 * w3 / 16.0;
    acc.w += w0 - 0.25 * r2 * w2;
    if JAC {
        let w4 = 45.0 * c0 * id9 * id2 * (-8.0 * z2 * z2 + 12.0 * rr * z2 - rr * rr);
        acc.b += 0.125 * w3;
        acc.a_z += -0.5 * w2 + r2 * w4 / 16.0;
        acc.c += -0.5 * w2 + r2 * w4 / 16.0;
        acc.w_z += w1 - 0.25 * r2 * w3;
    }
}

impl VortexRing {
    /// A ring on an axis through the NED origin, ground image on.
    ///
    /// `ring_radius_m` = R (m, > 0), `ring_height_m` = Z above ground (m, > 0),
    /// `circulation_m2_per_s` = Γ (m²/s, > 0 for a microburst).
    ///
    /// # Panics
    /// If the parameters fail [`validate`](VortexRing::validate).
    pub fn new(
        ring_radius_m: f64,
        ring_height_m: f64,
        circulation_m2_per_s: f64,
        kernel: Kernel,
        core: Core,
    ) -> Self {
        let ring = Self {
            axis_north_m: 0.0,
            axis_east_m: 0.0,
            ring_radius_m,
            ring_height_m,
            circulation_m2_per_s,
            kernel,
            core,
            ground_image: true,
        };
        if let Err(e) = ring.validate() {
            panic!("invalid vortex ring: {e}");
        }
        ring
    }

    /// A ring whose maximum on-axis downdraft (ring + image if on, found numerically over height)
    /// equals `target_mps` (m/s, > 0, positive down). Γ follows from linearity in Γ.
    ///
    /// # Panics
    /// If `target_mps` is not finite and > 0, or the geometry fails
    /// [`validate`](VortexRing::validate).
    pub fn with_max_downdraft(
        target_mps: f64,
        ring_radius_m: f64,
        ring_height_m: f64,
        kernel: Kernel,
        core: Core,
    ) -> Self {
        let mut ring = Self::new(ring_radius_m, ring_height_m, 1.0, kernel, core);
        if let Err(e) = ring.scale_to_max_downdraft(target_mps) {
            panic!("invalid vortex ring: {e}");
        }
        ring
    }

    /// The reference burst of docs/physics.md#scaling-and-the-reference-burst: R = 1000 m, Z = 600 m, Γ = 5×10⁴ m²/s, exact kernel,
    /// ψ-Rankine core R_c = 250 m, image on, axis at the origin (max downdraft 18.97 m/s at
    /// 711 m AGL, peak near-ground outflow ≈ 20.7 m/s).
    pub fn reference_burst() -> Self {
        Self::new(
            1000.0,
            600.0,
            5.0e4,
            Kernel::Exact,
            Core::PsiRankine { radius_m: 250.0 },
        )
    }

    /// The same ring with its axis moved to `(north_m, east_m)`, NED, m.
    #[must_use]
    pub fn at(mut self, north_m: f64, east_m: f64) -> Self {
        self.axis_north_m = north_m;
        self.axis_east_m = east_m;
        self
    }

    /// The same ring with the ground image switched on or off.
    #[must_use]
    pub fn with_ground_image(mut self, on: bool) -> Self {
        self.ground_image = on;
        self
    }

    /// Checks `R > 0`, `Z > 0`, finite Γ and axis, and `0 < R_c < R` for the ψ-Rankine core.
    pub fn validate(&self) -> Result<(), VortexRingError> {
        let rr = self.ring_radius_m;
        if !(rr.is_finite() && rr > 0.0) {
            return Err(VortexRingError::Radius(rr));
        }
        if !(self.ring_height_m.is_finite() && self.ring_height_m > 0.0) {
            return Err(VortexRingError::Height(self.ring_height_m));
        }
        if !self.circulation_m2_per_s.is_finite() {
            return Err(VortexRingError::Circulation(self.circulation_m2_per_s));
        }
        if !(self.axis_north_m.is_finite() && self.axis_east_m.is_finite()) {
            return Err(VortexRingError::Axis(self.axis_north_m, self.axis_east_m));
        }
        if let Core::PsiRankine { radius_m } = self.core
            && !(radius_m.is_finite() && radius_m > 0.0 && radius_m < rr)
        {
            return Err(VortexRingError::CoreRadius {
                core_radius_m: radius_m,
                ring_radius_m: rr,
            });
        }
        Ok(())
    }

    /// Rescales Γ so that the maximum on-axis downdraft equals `target_mps` (m/s, > 0).
    pub fn scale_to_max_downdraft(&mut self, target_mps: f64) -> Result<(), VortexRingError> {
        if !(target_mps.is_finite() && target_mps > 0.0) {
            return Err(VortexRingError::Target(target_mps));
        }
        self.validate()?;
        let mut unit = *self;
        unit.circulation_m2_per_s = 1.0;
        let (d1, _) = unit.axis_max_downdraft();
        self.circulation_m2_per_s = target_mps / d1;
        Ok(())
    }

    /// Maximum downdraft on the axis and where it is: `(downdraft_mps, height_m)`, with the
    /// downdraft positive down (m/s) and the height above ground (m).
    ///
    /// Found numerically over `0 < z < 3Z + R` (a 256-point scan, then golden-section search to
    /// ~1e-9·(3Z + R)) as the maximum of `−w(0, z)`; the result includes the image if it is on,
    /// and the kernel's on-axis factor (the core does not touch the axis since `R_c < R`).
    /// Meaningful for Γ > 0.
    pub fn axis_max_downdraft(&self) -> (f64, f64) {
        let top = 3.0 * self.ring_height_m + self.ring_radius_m;
        let down = |z: f64| -self.velocity_cyl_mps(0.0, z).1;
        const N: usize = 256;
        let dz = top / N as f64;
        let mut best = 1;
        let mut best_v = f64::NEG_INFINITY;
        for i in 1..N {
            let v = down(i as f64 * dz);
            if v > best_v {
                best_v = v;
                best = i;
            }
        }
        let mut lo = (best - 1) as f64 * dz;
        let mut hi = (best + 1) as f64 * dz;
        let g = 0.5 * (5f64.sqrt() - 1.0);
        let mut x1 = hi - g * (hi - lo);
        let mut x2 = lo + g * (hi - lo);
        let mut f1 = down(x1);
        let mut f2 = down(x2);
        while hi - lo > 1e-9 * top {
            if f1 < f2 {
                lo = x1;
                x1 = x2;
                f1 = f2;
                x2 = lo + g * (hi - lo);
                f2 = down(x2);
            } else {
                hi = x2;
                x2 = x1;
                f2 = f1;
                x1 = hi - g * (hi - lo);
                f1 = down(x1);
            }
        }
        let z = 0.5 * (lo + hi);
        (down(z), z)
    }

    /// Radial and vertical wind `(u, w)` in m/s at horizontal distance `r_m` ≥ 0 from the axis
    /// and height `h_m` above ground: `u` positive outward, `w` positive up (ring + image).
    pub fn velocity_cyl_mps(&self, r_m: f64, h_m: f64) -> (f64, f64) {
        let c = self.cyl::<false>(r_m.abs(), h_m);
        (c.a * r_m.abs(), c.w)
    }

    /// Sum of the ring and image contributions in the regular cylindrical form [`Cyl`].
    #[inline(always)]
    fn cyl<const JAC: bool>(&self, r: f64, h: f64) -> Cyl {
        let radius = self.ring_radius_m;
        let height = self.ring_height_m;
        let gamma = self.circulation_m2_per_s;
        let rc = self.core.radius_m();
        let mut acc = Cyl::default();
        // Axis series near the axis, unless the point is inside the core (only possible when
        // R_c > (1 − 10⁻³)R; the image core never reaches the axis region since R_c < R).
        let zeta = h - height;
        let in_core = (radius - r) * (radius - r) + zeta * zeta < rc * rc;
        if r < AXIS_SERIES_FRACTION * radius && !in_core {
            let f = match self.kernel {
                Kernel::Exact => 1.0,
                Kernel::Ivan => IVAN_AXIS_FACTOR,
            };
            let c0 = 0.5 * f * gamma * radius * radius;
            let r2 = r * r;
            ring_axis_series::<JAC>(&mut acc, r2, h, radius, height, c0);
            if self.ground_image {
                ring_axis_series::<JAC>(&mut acc, r2, h, radius, -height, -c0);
            }
            return acc;
        }
        let mut p = ring_psi::<JAC>(r, h, radius, height, gamma, self.kernel, rc);
        if self.ground_image {
            let q = ring_psi::<JAC>(r, h, radius, -height, -gamma, self.kernel, rc);
            p.r += q.r;
            p.z += q.z;
            if JAC {
                p.rr += q.rr;
                p.rz += q.rz;
                p.zz += q.zz;
            }
        }
        let ir = 1.0 / r;
        let ir2 = ir * ir;
        acc.a = -p.z * ir2;
        acc.w = p.r * ir;
        if JAC {
            acc.b = (2.0 * p.z * ir - p.rz) * ir2 * ir;
            acc.a_z = -p.zz * ir2;
            acc.c = (p.rr - p.r * ir) * ir2;
            acc.w_z = p.rz * ir;
        }
        acc
    }

    /// NED offset from the axis and height: `(ΔN, ΔE, r, h)`, m.
    #[inline(always)]
    fn local(&self, p: &Vector3<f64>) -> (f64, f64, f64, f64) {
        let dn = p.x - self.axis_north_m;
        let de = p.y - self.axis_east_m;
        (dn, de, (dn * dn + de * de).sqrt(), -p.z)
    }

    /// Wind, NED, m/s (see [`WindField::wind_ned_mps`]); inherent so callers avoid dispatch.
    #[inline]
    pub fn wind_ned(&self, position_ned_m: &Vector3<f64>) -> Vector3<f64> {
        let (dn, de, r, h) = self.local(position_ned_m);
        let c = self.cyl::<false>(r, h);
        Vector3::new(c.a * dn, c.a * de, -c.w)
    }

    /// Analytic spatial Jacobian `J[(i, j)] = ∂W_i/∂x_j`, NED, 1/s (second derivatives of ψ; the
    /// axis series near the axis). Across the ψ-Rankine core edge it is discontinuous.
    #[inline]
    pub fn jacobian_ned(&self, position_ned_m: &Vector3<f64>) -> Matrix3<f64> {
        let (dn, de, r, h) = self.local(position_ned_m);
        let c = self.cyl::<true>(r, h);
        Matrix3::new(
            c.a + dn * dn * c.b,
            dn * de * c.b,
            -dn * c.a_z,
            de * dn * c.b,
            c.a + de * de * c.b,
            -de * c.a_z,
            -c.c * dn,
            -c.c * de,
            c.w_z,
        )
    }
}

impl WindField for VortexRing {
    #[inline]
    fn wind_ned_mps(&self, position_ned_m: &Vector3<f64>, _t_s: f64) -> Vector3<f64> {
        self.wind_ned(position_ned_m)
    }

    #[inline]
    fn wind_jacobian_ned_per_s(&self, position_ned_m: &Vector3<f64>, _t_s: f64) -> Matrix3<f64> {
        self.jacobian_ned(position_ned_m)
    }
}

/// A Schultz-type multiple-ring microburst: the superposition of several [`VortexRing`]s, each
/// with its own axis position, kernel, core and ground image. Steady; NED, m/s.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MultiRing {
    /// The rings, summed.
    pub rings: Vec<VortexRing>,
}

impl MultiRing {
    /// A sum of the given rings.
    pub fn new(rings: Vec<VortexRing>) -> Self {
        Self { rings }
    }

    /// Appends a ring to the sum.
    pub fn push(&mut self, ring: VortexRing) {
        self.rings.push(ring);
    }

    /// Validates every ring (see [`VortexRing::validate`]).
    pub fn validate(&self) -> Result<(), VortexRingError> {
        self.rings.iter().try_for_each(VortexRing::validate)
    }
}

impl WindField for MultiRing {
    fn wind_ned_mps(&self, position_ned_m: &Vector3<f64>, _t_s: f64) -> Vector3<f64> {
        let mut w = Vector3::zeros();
        for ring in &self.rings {
            w += ring.wind_ned(position_ned_m);
        }
        w
    }

    fn wind_jacobian_ned_per_s(&self, position_ned_m: &Vector3<f64>, _t_s: f64) -> Matrix3<f64> {
        let mut j = Matrix3::zeros();
        for ring in &self.rings {
            j += ring.jacobian_ned(position_ned_m);
        }
        j
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const R: f64 = 1000.0;
    const Z: f64 = 600.0;
    const G: f64 = 5.0e4;
    const RC: f64 = 250.0;

    fn ring(kernel: Kernel, core: Core) -> VortexRing {
        VortexRing::new(R, Z, G, kernel, core)
    }

    fn core_b() -> Core {
        Core::PsiRankine { radius_m: RC }
    }

    /// Position NED for cylindrical (r, h) at azimuth `az` (rad) about the axis of `ring`.
    fn ned(ring: &VortexRing, r: f64, h: f64, az: f64) -> Vector3<f64> {
        Vector3::new(
            ring.axis_north_m + r * az.cos(),
            ring.axis_east_m + r * az.sin(),
            -h,
        )
    }

    /// Independent reference: Biot–Savart of a thin ring filament (centre `(n0, e0)`, radius
    /// `rad`, height `zr`, circulation `gam`, microburst sense) by the periodic trapezoidal rule
    /// over the ring angle (spectrally accurate for a smooth periodic integrand). Returns NED.
    fn biot_savart_ring(
        p: &Vector3<f64>,
        n0: f64,
        e0: f64,
        rad: f64,
        zr: f64,
        gam: f64,
        n: usize,
    ) -> Vector3<f64> {
        // Right-handed ENU frame (x = E, y = N, z = up).
        let x = [p.y - e0, p.x - n0, -p.z];
        let mut v = [0.0; 3];
        let dth = 2.0 * PI / n as f64;
        for i in 0..n {
            let th = i as f64 * dth;
            let (s, c) = th.sin_cos();
            let pp = [rad * c, rad * s, zr];
            // Microburst sense: line element along −e_θ.
            let t = [rad * s, -rad * c, 0.0];
            let d = [x[0] - pp[0], x[1] - pp[1], x[2] - pp[2]];
            let dd = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            let inv3 = 1.0 / (dd * dd * dd);
            v[0] += (t[1] * d[2] - t[2] * d[1]) * inv3;
            v[1] += (t[2] * d[0] - t[0] * d[2]) * inv3;
            v[2] += (t[0] * d[1] - t[1] * d[0]) * inv3;
        }
        let k = gam / (4.0 * PI) * dth;
        // ENU → NED.
        Vector3::new(v[1] * k, v[0] * k, -v[2] * k)
    }

    fn biot_savart_with_image(p: &Vector3<f64>, ring: &VortexRing, n: usize) -> Vector3<f64> {
        let (n0, e0, rad, z, g) = (
            ring.axis_north_m,
            ring.axis_east_m,
            ring.ring_radius_m,
            ring.ring_height_m,
            ring.circulation_m2_per_s,
        );
        let mut v = biot_savart_ring(p, n0, e0, rad, z, g, n);
        if ring.ground_image {
            v += biot_savart_ring(p, n0, e0, rad, -z, -g, n);
        }
        v
    }

    fn assert_close(got: f64, want: f64, tol: f64, what: &str) {
        assert!(
            (got - want).abs() <= tol,
            "{what}: got {got:.8}, want {want:.8} (tol {tol:e})"
        );
    }

    /// Trapezoidal quadrature of K and E over a full period (spectrally accurate).
    fn ke_quadrature(m: f64) -> (f64, f64) {
        let n = 4000;
        let (mut k, mut e) = (0.0, 0.0);
        for i in 0..n {
            let th = 2.0 * PI * (i as f64 + 0.5) / n as f64;
            let s = th.sin();
            let q = 1.0 - m * s * s;
            k += 1.0 / q.sqrt();
            e += q.sqrt();
        }
        (k * FRAC_PI_2 / n as f64, e * FRAC_PI_2 / n as f64)
    }

    #[test]
    fn elliptic_integrals_against_references() {
        // Literal values (parameter convention, as scipy.special.ellipk/ellipe).
        let table = [
            (0.0, FRAC_PI_2, FRAC_PI_2),
            (0.5, 1.854_074_677_301_372, 1.350_643_881_047_675_5),
            (0.9, 2.578_092_113_348_173, 1.104_774_732_704_073_2),
        ];
        for (m, k, e) in table {
            let (kk, ee) = elliptic_ke(m);
            assert!((kk - k).abs() < 2e-15 * k, "K({m}) = {kk}, want {k}");
            assert!((ee - e).abs() < 2e-15 * e, "E({m}) = {ee}, want {e}");
        }
        // Quadrature and the Legendre relation E K' + E' K − K K' = π/2.
        for &m in &[
            -3.0, -0.5, 1e-12, 1e-6, 0.01, 0.1, 0.3, 0.5, 0.7, 0.9, 0.95, 0.99,
        ] {
            let (k, e) = elliptic_ke(m);
            let (kq, eq) = ke_quadrature(m);
            assert!(
                (k - kq).abs() < 1e-13 * kq,
                "K({m}): {k} vs quadrature {kq}"
            );
            assert!(
                (e - eq).abs() < 1e-13 * eq,
                "E({m}): {e} vs quadrature {eq}"
            );
            if (0.0..1.0).contains(&m) {
                let (k1, e1) = elliptic_ke(1.0 - m);
                let legendre = e * k1 + e1 * k - k * k1;
                assert!(
                    (legendre - FRAC_PI_2).abs() < 4e-15,
                    "Legendre at m={m}: {legendre}"
                );
            }
        }
        // K − E at tiny parameter keeps relative accuracy: K − E ≈ (π/4) m (1 + 3m/8).
        let m = 1e-10;
        let (_, kme) = agm_k_kme(m, (1.0 - m).sqrt());
        assert!((kme / (PI / 4.0 * m * (1.0 + 0.375 * m)) - 1.0).abs() < 1e-14);
        // Near m = 1: K ~ ln(4/kc), E → 1.
        let (k, e) = elliptic_ke(1.0 - 1e-12);
        let kc = (1.0 - (1.0 - 1e-12f64)).sqrt();
        assert!((k - (4.0 / kc).ln()).abs() < 1e-9, "K near 1: {k}");
        assert!((e - 1.0).abs() < 1e-10, "E near 1: {e}");
        assert_eq!(elliptic_ke(1.0), (f64::INFINITY, 1.0));
        assert!(elliptic_k(1.5).is_nan() && elliptic_e(f64::NAN).is_nan());
        assert_eq!(elliptic_k(0.5), elliptic_ke(0.5).0);
        assert_eq!(elliptic_e(0.5), elliptic_ke(0.5).1);
    }

    #[test]
    fn exact_thin_matches_biot_savart_quadrature() {
        let n = 8192;
        let mut worst = 0.0f64;
        let rings = [
            ring(Kernel::Exact, Core::None),
            ring(Kernel::Exact, Core::None).at(-2500.0, 700.0),
            VortexRing::new(600.0, 250.0, -3.0e4, Kernel::Exact, Core::None).at(300.0, -450.0),
            ring(Kernel::Exact, Core::None)
                .at(120.0, 80.0)
                .with_ground_image(false),
        ];
        for rg in &rings {
            let rad = rg.ring_radius_m;
            let zr = rg.ring_height_m;
            for i in 0..=24 {
                let r = rad * 3.2 * i as f64 / 24.0;
                for j in 0..=16 {
                    let h = zr * 2.5 * j as f64 / 16.0;
                    // Stay ≥ 0.1 R from the filament so the reference quadrature is converged.
                    if ((r - rad).powi(2) + (h - zr).powi(2)).sqrt() < 0.1 * rad {
                        continue;
                    }
                    let az = 0.37 + 0.9 * (i * 17 + j) as f64;
                    let p = ned(rg, r, h, az);
                    let want = biot_savart_with_image(&p, rg, n);
                    let got = rg.wind_ned_mps(&p, 0.0);
                    let d = (got - want).amax();
                    worst = worst.max(d);
                    assert!(
                        d <= 1e-7,
                        "ring {rg:?} r={r} h={h}: got {got:?}, Biot–Savart {want:?}"
                    );
                }
            }
        }
        // The reference itself is converged: doubling n changes nothing at a near point.
        let rg = &rings[0];
        let p = ned(rg, 1100.0, 520.0, 0.3);
        let d = (biot_savart_with_image(&p, rg, n) - biot_savart_with_image(&p, rg, 2 * n)).amax();
        assert!(d < 1e-10, "quadrature not converged: {d}");
        assert!(worst < 1e-7, "worst Biot–Savart difference {worst}");
    }

    /// docs/physics.md#scaling-and-the-reference-burst: (r, z, u exact, w exact, u Ivan, w Ivan).
    const TABLE: [(f64, f64, f64, f64, f64, f64); 10] = [
        (0.0, 300.0, 0.0, -11.70200, 0.0, -11.74076),
        (0.0, 710.0, 0.0, -18.96804, 0.0, -19.03088),
        (500.0, 100.0, 11.51488, -5.02340, 11.55287, -5.03983),
        (800.0, 300.0, 23.13987, -16.35152, 23.19559, -16.38485),
        (1000.0, 30.0, 20.55066, -0.43114, 20.61320, -0.43211),
        (1000.0, 0.0, 20.47925, 0.0, 20.54178, 0.0),
        (1500.0, 100.0, 9.51163, 1.47624, 9.54102, 1.48037),
        (2000.0, 300.0, 2.74846, 1.38734, 2.75741, 1.39171),
        (700.0, 900.0, -11.27911, -21.31897, -11.30981, -21.37949),
        (3000.0, 150.0, 0.59691, 0.09482, 0.59889, 0.09513),
    ];

    #[test]
    fn worked_table_exact_and_ivan_thin_and_core_b() {
        for core in [Core::None, core_b()] {
            let ex = ring(Kernel::Exact, core);
            let iv = ring(Kernel::Ivan, core);
            for &(r, z, ue, we, ui, wi) in &TABLE {
                let (u, w) = ex.velocity_cyl_mps(r, z);
                assert_close(u, ue, 1e-4, &format!("exact u({r},{z}) {core:?}"));
                assert_close(w, we, 1e-4, &format!("exact w({r},{z}) {core:?}"));
                let (u, w) = iv.velocity_cyl_mps(r, z);
                assert_close(u, ui, 1e-4, &format!("Ivan u({r},{z}) {core:?}"));
                assert_close(w, wi, 1e-4, &format!("Ivan w({r},{z}) {core:?}"));
            }
        }
        // Inside-core rows: thin values (parenthesised in the table) and core B.
        let (u, w) = ring(Kernel::Exact, Core::None).velocity_cyl_mps(1000.0, 450.0);
        assert_close(u, 55.80774, 1e-4, "thin exact u(1000,450)");
        assert_close(w, -8.16019, 1e-4, "thin exact w(1000,450)");
        let (u, w) = ring(Kernel::Ivan, Core::None).velocity_cyl_mps(1000.0, 450.0);
        assert_close(u, 55.23132, 1e-4, "thin Ivan u(1000,450)");
        assert_close(w, -8.10703, 1e-4, "thin Ivan w(1000,450)");
        let b = ring(Kernel::Exact, core_b());
        let (u, w) = b.velocity_cyl_mps(1000.0, 450.0);
        assert_close(u, 22.14688, 1e-4, "core B u(1000,450)");
        assert_close(w, -7.39432, 1e-4, "core B w(1000,450)");
        // Exactly at the filament centre: the core-B value.
        let (u, w) = b.velocity_cyl_mps(1000.0, 600.0);
        assert_close(u, 3.21014, 1e-4, "core B u(1000,600)");
        assert_close(w, -8.67035, 1e-4, "core B w(1000,600)");
        // Ivan with core B is finite and close to exact core B at the centre (a few %).
        let (ui, wi) = ring(Kernel::Ivan, core_b()).velocity_cyl_mps(1000.0, 600.0);
        assert!(ui.is_finite() && wi.is_finite() && (wi - w).abs() < 0.05 * w.abs());
        // Thin ring exactly on its filament: finite (the ring itself contributes zero).
        let v =
            ring(Kernel::Exact, Core::None).wind_ned_mps(&Vector3::new(1000.0, 0.0, -600.0), 0.0);
        assert!(v.iter().all(|x| x.is_finite()));
        let v =
            ring(Kernel::Ivan, Core::None).wind_ned_mps(&Vector3::new(0.0, 1000.0, -600.0), 0.0);
        assert!(v.iter().all(|x| x.is_finite()));
    }

    #[test]
    fn core_b_profile_across_core_and_reference_facts() {
        // docs/physics.md#core-model, along r = R, option B (and thin outside the core).
        let b = ring(Kernel::Exact, core_b());
        let t = ring(Kernel::Exact, Core::None);
        for (z, ub, ut) in [
            (200.0, 24.02, 24.02),
            (300.0, 29.83, 29.83),
            (400.0, 28.52, 42.64),
            (450.0, 22.15, 55.81),
            (500.0, 15.80, 82.33),
            (550.0, 9.49, 162.0),
        ] {
            assert_close(b.velocity_cyl_mps(1000.0, z).0, ub, 0.006, "core B profile");
            assert_close(t.velocity_cyl_mps(1000.0, z).0, ut, 0.06, "thin profile");
        }
        // Continuity of the velocity across the core edge.
        for th in [0.0, 1.0, 2.0, 3.0, 4.0, 5.0] {
            let (rr, zz) = (1000.0 + RC * f64::cos(th), 600.0 + RC * f64::sin(th));
            let inner = b.velocity_cyl_mps(rr - 1e-7 * th.cos(), zz - 1e-7 * th.sin());
            let outer = b.velocity_cyl_mps(rr + 1e-7 * th.cos(), zz + 1e-7 * th.sin());
            assert!((inner.0 - outer.0).abs() < 1e-6 && (inner.1 - outer.1).abs() < 1e-6);
        }
        // §1.5: u(R, 0) = 20.48, u(R, 30) = 20.55; §1.8 peak near-ground outflow 20.69 at 30 m,
        // r ≈ 955 m.
        assert_close(b.velocity_cyl_mps(1000.0, 0.0).0, 20.48, 0.005, "u(R,0)");
        assert_close(b.velocity_cyl_mps(1000.0, 30.0).0, 20.55, 0.005, "u(R,30)");
        let (mut best_u, mut best_r) = (0.0, 0.0);
        for i in 0..=2000 {
            let r = 800.0 + 0.2 * i as f64;
            let u = b.velocity_cyl_mps(r, 30.0).0;
            if u > best_u {
                (best_u, best_r) = (u, r);
            }
        }
        assert_close(best_u, 20.69, 0.005, "peak outflow at 30 m");
        assert_close(best_r, 955.0, 3.0, "r of peak outflow at 30 m");
    }

    #[test]
    fn ned_example() {
        let p = Vector3::new(-600.0, -800.0, -100.0);
        let ex = ring(Kernel::Exact, Core::None).wind_ned_mps(&p, 0.0);
        let want = Vector3::new(-12.77528, -17.03370, 1.44780);
        assert!((ex - want).amax() < 1e-4, "exact NED {ex:?}");
        let iv = ring(Kernel::Ivan, Core::None).wind_ned_mps(&p, 0.0);
        let want = Vector3::new(-12.81271, -17.08361, 1.45089);
        assert!((iv - want).amax() < 1e-4, "Ivan NED {iv:?}");
        // Core B changes nothing there; neither does moving the axis and the aircraft together.
        let b = ring(Kernel::Exact, core_b()).at(3000.0, -1200.0);
        let moved = b.wind_ned_mps(&(p + Vector3::new(3000.0, -1200.0, 0.0)), 7.0);
        assert!((moved - ex).amax() < 1e-9);
    }

    #[test]
    fn on_axis_three_halves_law_and_ivan_factor() {
        for core in [Core::None, core_b()] {
            let ex = ring(Kernel::Exact, core).with_ground_image(false);
            let iv = ring(Kernel::Ivan, core).with_ground_image(false);
            for dz in [-500.0, 0.0, 100.0, 500.0, 1000.0, 3000.0] {
                let z = Z + dz;
                let want = -G * R * R / (2.0 * (R * R + dz * dz).powf(1.5));
                let (u, w) = ex.velocity_cyl_mps(0.0, z);
                assert_eq!(u, 0.0);
                assert!(
                    (w / want - 1.0).abs() < 1e-13,
                    "exact axis w at dz={dz}: {w} vs {want}"
                );
                let (_, wi) = iv.velocity_cyl_mps(0.0, z);
                assert!(
                    (wi / w - 1.003312).abs() < 1e-6,
                    "Ivan/exact on axis at dz={dz}: {}",
                    wi / w
                );
                assert!((wi / w - 4.0 * 0.788 / PI).abs() < 1e-13);
                // Just off the axis (general path) the ratio still holds to O((r/R)^4).
                let r = 2e-3 * R;
                let (ue, we) = ex.velocity_cyl_mps(r, z);
                let (ui, wi) = iv.velocity_cyl_mps(r, z);
                assert!((wi / we - IVAN_AXIS_FACTOR).abs() < 1e-9);
                if dz != 0.0 {
                    assert!((ui / ue - IVAN_AXIS_FACTOR).abs() < 1e-7);
                    // u ≈ −(3/4) Γ R² dz r / d⁵ near the axis.
                    let want_u = -0.75 * G * R * R * dz * r / (R * R + dz * dz).powf(2.5);
                    assert!((ue / want_u - 1.0).abs() < 1e-4);
                }
            }
        }
        // With the image: w_axis = −(ΓR²/2)[(R²+(z−Z)²)^−3/2 − (R²+(z+Z)²)^−3/2].
        let ex = ring(Kernel::Exact, Core::None);
        for z in [10.0, 300.0, 711.0, 2500.0] {
            let want = -0.5
                * G
                * R
                * R
                * ((R * R + (z - Z).powi(2)).powf(-1.5) - (R * R + (z + Z).powi(2)).powf(-1.5));
            assert!((ex.velocity_cyl_mps(0.0, z).1 / want - 1.0).abs() < 1e-13);
        }
    }

    #[test]
    fn ground_is_impermeable() {
        for kernel in [Kernel::Exact, Kernel::Ivan] {
            for core in [Core::None, core_b(), Core::PsiRankine { radius_m: 700.0 }] {
                let rg = VortexRing::new(R, Z, G, kernel, core).at(150.0, -40.0);
                for i in 0..=400 {
                    let r = 10.0 * i as f64 + 1e-4 * (i % 3) as f64;
                    let p = ned(&rg, r, 0.0, 0.1 * i as f64);
                    let w = rg.wind_ned_mps(&p, 0.0);
                    assert!(
                        w.z.abs() < 1e-12 * (1.0 + w.xy().norm()),
                        "{kernel:?} {core:?} r={r}: {w:?}"
                    );
                }
            }
        }
    }

    /// Central-difference divergence of the NED field, 1/s.
    fn divergence(f: &dyn WindField, p: &Vector3<f64>, h: f64) -> f64 {
        (0..3)
            .map(|i| {
                let mut d = Vector3::zeros();
                d[i] = h;
                (f.wind_ned_mps(&(p + d), 0.0)[i] - f.wind_ned_mps(&(p - d), 0.0)[i]) / (2.0 * h)
            })
            .sum()
    }

    fn divergence_points(rg: &VortexRing) -> Vec<Vector3<f64>> {
        let mut pts = Vec::new();
        for &(r, h) in &[
            (0.0, 300.0),
            (0.3, 500.0),
            (5.0, 650.0),
            (500.0, 100.0),
            (800.0, 300.0),
            (1000.0, 30.0),
            (1500.0, 100.0),
            (700.0, 900.0),
            (3000.0, 150.0),
            // Inside the core (R_c = 250 m) and near its centre / edge.
            (1000.0, 450.0),
            (1000.0, 600.0),
            (1100.0, 640.0),
            (900.0, 520.0),
            (1240.0, 600.0),
            (1000.0, 355.0),
            (1180.0, 770.0),
        ] {
            pts.push(ned(rg, r, h, 0.7 + 0.001 * r));
        }
        pts
    }

    #[test]
    fn divergence_free_thin_and_core_b() {
        for kernel in [Kernel::Exact, Kernel::Ivan] {
            for core in [Core::None, core_b()] {
                let rg = ring(kernel, core).at(-350.0, 220.0);
                for p in divergence_points(&rg) {
                    let (dn, de, h) = (p.x - rg.axis_north_m, p.y - rg.axis_east_m, -p.z);
                    let r1 = ((dn.hypot(de) - R).powi(2) + (h - Z).powi(2)).sqrt();
                    if core == Core::None && r1 < 200.0 {
                        continue; // thin: the filament itself; FD too coarse near it
                    }
                    let div = divergence(&rg, &p, 0.05);
                    assert!(
                        div.abs() < 1e-6,
                        "{kernel:?} {core:?} at {p:?}: div = {div:e}"
                    );
                    // Also via the analytic Jacobian's trace.
                    let tr = rg.wind_jacobian_ned_per_s(&p, 0.0).trace();
                    assert!(
                        tr.abs() < 1e-12,
                        "{kernel:?} {core:?} at {p:?}: tr J = {tr:e}"
                    );
                }
            }
        }
        // §1.9 continuity example at (800, 300): ∂u/∂r = 0.055443, u/r = 0.028925, ∂w/∂z = −0.084368.
        let rg = ring(Kernel::Exact, Core::None);
        let j = rg.wind_jacobian_ned_per_s(&Vector3::new(800.0, 0.0, -300.0), 0.0);
        assert_close(j[(0, 0)], 0.055443, 2e-6, "du/dr");
        assert_close(j[(1, 1)], 0.028925, 2e-6, "u/r");
        assert_close(j[(2, 2)], -0.084368, 2e-6, "dW_D/dD = dw/dz");
    }

    #[test]
    fn ivan_within_stated_percentage_of_exact() {
        let ex = ring(Kernel::Exact, Core::None);
        let iv = ring(Kernel::Ivan, Core::None);
        let (mut worst_far, mut worst_mid) = (0.0f64, 0.0f64);
        for i in 0..=60 {
            let r = 50.0 * i as f64;
            for j in 0..=40 {
                let z = 30.0 * j as f64;
                let dist = ((r - R).powi(2) + (z - Z).powi(2)).sqrt();
                if dist < 0.2 * R {
                    continue;
                }
                let p = Vector3::new(r, 0.0, -z);
                let e = ex.wind_ned_mps(&p, 0.0);
                let a = iv.wind_ned_mps(&p, 0.0);
                let rel = (a - e).norm() / e.norm();
                if dist >= 0.4 * R {
                    worst_far = worst_far.max(rel);
                } else {
                    worst_mid = worst_mid.max(rel);
                }
            }
        }
        assert!(worst_far < 0.004, "beyond 0.4R: {worst_far}");
        assert!(worst_mid < 0.01, "0.2R..0.4R: {worst_mid}");
    }

    #[test]
    fn design_table_and_max_downdraft_solver() {
        // docs/physics.md#scaling-and-the-reference-burst: Z/R → (max axis downdraft × Γ/R, at z/R).
        for (zr, dmax, at) in [
            (0.3, 0.2354, 0.554),
            (0.4, 0.2947, 0.595),
            (0.5, 0.3423, 0.648),
            (0.6, 0.3794, 0.711),
            (0.8, 0.4286, 0.861),
            (1.0, 0.4562, 1.034),
        ] {
            let rg = VortexRing::new(1.0, zr, 1.0, Kernel::Exact, Core::None);
            let (d, z) = rg.axis_max_downdraft();
            assert_close(d, dmax, 6e-5, &format!("max downdraft Z/R={zr}"));
            assert_close(z, at, 6e-4, &format!("height of max Z/R={zr}"));
            // It is a maximum of the closed-form axis profile.
            for dz in [-1e-3, 1e-3] {
                assert!(-rg.velocity_cyl_mps(0.0, z + dz).1 < d);
            }
        }
        // Max ground outflow for Z/R = 0.6: 0.4124 Γ/R at r = 0.954 R.
        let rg = VortexRing::new(1.0, 0.6, 1.0, Kernel::Exact, Core::None);
        let (mut bu, mut br) = (0.0, 0.0);
        for i in 0..=4000 {
            let r = 0.8 + 0.3 * i as f64 / 4000.0;
            let u = rg.velocity_cyl_mps(r, 0.0).0;
            if u > bu {
                (bu, br) = (u, r);
            }
        }
        assert_close(bu, 0.4124, 6e-5, "max ground outflow");
        assert_close(br, 0.954, 6e-4, "r of max ground outflow");

        // Reference burst: 18.97 m/s at z ≈ 711 m ⇒ Γ ≈ 5.0e4.
        let (d, z) = ring(Kernel::Exact, core_b()).axis_max_downdraft();
        assert_close(d, 18.97, 0.005, "reference max downdraft");
        assert_close(z, 711.0, 1.0, "reference max-downdraft height");
        let solved = VortexRing::with_max_downdraft(18.97, R, Z, Kernel::Exact, core_b());
        assert!(
            (solved.circulation_m2_per_s / 5.0e4 - 1.0).abs() < 0.005,
            "{solved:?}"
        );
        let (d2, _) = solved.axis_max_downdraft();
        assert!((d2 - 18.97).abs() < 1e-9);
        // Ivan needs 1/1.003312 of the circulation for the same downdraft.
        let iv = VortexRing::with_max_downdraft(18.97, R, Z, Kernel::Ivan, Core::None);
        assert!(
            (solved.circulation_m2_per_s / iv.circulation_m2_per_s - IVAN_AXIS_FACTOR).abs() < 1e-8
        );
        // §1.8: Γ = 4.0e4 → 15.2 m/s, 5.8e4 → 22 m/s.
        assert_close(
            VortexRing::new(R, Z, 4.0e4, Kernel::Exact, Core::None)
                .axis_max_downdraft()
                .0,
            15.2,
            0.05,
            "4e4",
        );
        assert_close(
            VortexRing::new(R, Z, 5.8e4, Kernel::Exact, Core::None)
                .axis_max_downdraft()
                .0,
            22.0,
            0.05,
            "5.8e4",
        );
        // Image off: the maximum is at the ring plane, Γ/(2R).
        let (d, z) = ring(Kernel::Exact, Core::None)
            .with_ground_image(false)
            .axis_max_downdraft();
        assert_close(d, G / (2.0 * R), 1e-9, "single-ring max");
        assert_close(z, Z, 1e-3, "single-ring max height");
        // Invalid targets / parameters.
        let mut r = ring(Kernel::Exact, Core::None);
        assert_eq!(
            r.scale_to_max_downdraft(-1.0),
            Err(VortexRingError::Target(-1.0))
        );
        assert!(
            VortexRing {
                core: Core::PsiRankine { radius_m: 1000.0 },
                ..r
            }
            .validate()
            .is_err()
        );
        assert!(
            VortexRing {
                ring_height_m: 0.0,
                ..r
            }
            .validate()
            .is_err()
        );
        assert!(
            VortexRing {
                ring_radius_m: f64::NAN,
                ..r
            }
            .validate()
            .is_err()
        );
        assert!(VortexRing::reference_burst().validate().is_ok());
    }

    #[test]
    fn axis_series_is_continuous_with_closed_form() {
        for kernel in [Kernel::Exact, Kernel::Ivan] {
            for core in [Core::None, core_b()] {
                let rg = ring(kernel, core);
                let rs = AXIS_SERIES_FRACTION * R;
                for z in [0.0, 50.0, 300.0, 600.0, 710.0, 1200.0, 4000.0] {
                    let (ui, wi) = rg.velocity_cyl_mps(rs * (1.0 - 1e-9), z);
                    let (uo, wo) = rg.velocity_cyl_mps(rs * (1.0 + 1e-9), z);
                    assert!(
                        (ui - uo).abs() < 1e-10 && (wi - wo).abs() < 1e-10,
                        "{kernel:?} z={z}: ({ui},{wi}) vs ({uo},{wo})"
                    );
                    let ji = rg.jacobian_ned(&Vector3::new(rs * (1.0 - 1e-9), 0.0, -z));
                    let jo = rg.jacobian_ned(&Vector3::new(rs * (1.0 + 1e-9), 0.0, -z));
                    assert!(
                        (ji - jo).amax() < 1e-9,
                        "{kernel:?} z={z}: J jump {:e}",
                        (ji - jo).amax()
                    );
                }
            }
        }
    }

    #[test]
    fn analytic_jacobian_matches_finite_differences() {
        for kernel in [Kernel::Exact, Kernel::Ivan] {
            for core in [Core::None, core_b()] {
                let rg = ring(kernel, core).at(40.0, -75.0);
                let mut pts = divergence_points(&rg);
                pts.push(ned(&rg, 0.5, 200.0, 2.0));
                pts.push(ned(&rg, 0.0, 800.0, 0.0));
                pts.push(ned(&rg, 2.0, 800.0, 0.4));
                pts.push(ned(&rg, 2500.0, 0.0, -1.0));
                for p in pts {
                    let (dn, de, h) = (p.x - rg.axis_north_m, p.y - rg.axis_east_m, -p.z);
                    let r1 = ((dn.hypot(de) - R).powi(2) + (h - Z).powi(2)).sqrt();
                    if core == Core::None && r1 < 200.0 {
                        continue;
                    }
                    if core != Core::None && (r1 - RC).abs() < 1.0 {
                        continue; // Jacobian kink at the core edge
                    }
                    let ja = rg.wind_jacobian_ned_per_s(&p, 0.0);
                    let mut jf = Matrix3::zeros();
                    let hs = 0.01;
                    for ax in 0..3 {
                        let mut d = Vector3::zeros();
                        d[ax] = hs;
                        let c = (rg.wind_ned(&(p + d)) - rg.wind_ned(&(p - d))) / (2.0 * hs);
                        jf.set_column(ax, &c);
                    }
                    let scale = ja.amax().max(1e-3);
                    assert!(
                        (ja - jf).amax() < 1e-7 * scale.max(1.0),
                        "{kernel:?} {core:?} at {p:?}:\n{ja}\nvs FD\n{jf}"
                    );
                }
            }
        }
    }

    #[test]
    fn multi_ring_is_sum_of_rings() {
        let a = ring(Kernel::Exact, core_b()).at(-1500.0, 200.0);
        let b = VortexRing::new(700.0, 400.0, -2.0e4, Kernel::Ivan, Core::None)
            .at(900.0, -300.0)
            .with_ground_image(false);
        let mut m = MultiRing::new(vec![a]);
        m.push(b);
        assert!(m.validate().is_ok());
        for i in 0..50 {
            let p = Vector3::new(
                -3000.0 + 130.0 * i as f64,
                -400.0 + 17.0 * i as f64,
                -(20.0 + 15.0 * i as f64),
            );
            let sum = a.wind_ned_mps(&p, 1.0) + b.wind_ned_mps(&p, 1.0);
            assert!((m.wind_ned_mps(&p, 1.0) - sum).amax() < 1e-12);
            let jsum = a.wind_jacobian_ned_per_s(&p, 1.0) + b.wind_jacobian_ned_per_s(&p, 1.0);
            assert!((m.wind_jacobian_ned_per_s(&p, 1.0) - jsum).amax() < 1e-14);
        }
        assert_eq!(
            MultiRing::default().wind_ned_mps(&Vector3::new(1.0, 2.0, -3.0), 0.0),
            Vector3::zeros()
        );
    }

    #[test]
    fn serde_names_and_round_trip() {
        assert_eq!(serde_json::to_string(&Kernel::Exact).unwrap(), "\"exact\"");
        assert_eq!(serde_json::to_string(&Kernel::Ivan).unwrap(), "\"ivan\"");
        assert_eq!(
            serde_json::to_string(&Core::None).unwrap(),
            r#"{"type":"none"}"#
        );
        assert_eq!(
            serde_json::to_string(&Core::PsiRankine { radius_m: 250.0 }).unwrap(),
            r#"{"type":"psi_rankine","radius_m":250.0}"#
        );
        let rg = VortexRing::reference_burst().at(-3000.0, 10.0);
        let back: VortexRing = serde_json::from_str(&serde_json::to_string(&rg).unwrap()).unwrap();
        assert_eq!(back, rg);
        // Defaults: axis at origin, exact kernel, thin core, image on.
        let minimal: VortexRing = serde_json::from_str(
            r#"{"ring_radius_m":1000,"ring_height_m":600,"circulation_m2_per_s":5e4}"#,
        )
        .unwrap();
        assert_eq!(minimal, VortexRing::new(R, Z, G, Kernel::Exact, Core::None));
        let m = MultiRing::new(vec![rg, minimal]);
        let back: MultiRing = serde_json::from_str(&serde_json::to_string(&m).unwrap()).unwrap();
        assert_eq!(back, m);
    }

    /// Timing (release): `cargo test --release --lib wind::vortex_ring::tests::timing -- --ignored
    /// --nocapture`. Prints ns per `wind_ned_mps` (ring + image) for both kernels; no assertion.
    #[test]
    #[ignore]
    fn timing() {
        use std::hint::black_box;
        use std::time::Instant;
        let pts: Vec<Vector3<f64>> = (0..1024)
            .map(|i| {
                let x = -4000.0 + 8.0 * i as f64;
                Vector3::new(x, 30.0 * (i % 7) as f64, -(300.0 - 0.05 * x).max(5.0))
            })
            .collect();
        for kernel in [Kernel::Exact, Kernel::Ivan] {
            for core in [Core::None, core_b()] {
                let rg = ring(kernel, core);
                let field: &dyn WindField = &rg;
                let reps = 4000;
                let mut acc = Vector3::zeros();
                let t0 = Instant::now();
                for _ in 0..reps {
                    for p in &pts {
                        acc += field.wind_ned_mps(black_box(p), 0.0);
                    }
                }
                let ns = t0.elapsed().as_secs_f64() * 1e9 / (reps * pts.len()) as f64;
                let mut jacc = Matrix3::zeros();
                let t0 = Instant::now();
                for _ in 0..reps / 4 {
                    for p in &pts {
                        jacc += field.wind_jacobian_ned_per_s(black_box(p), 0.0);
                    }
                }
                let nsj = t0.elapsed().as_secs_f64() * 1e9 / (reps / 4 * pts.len()) as f64;
                black_box((acc, jacc));
                println!("{kernel:?} {core:?}: wind {ns:.1} ns/eval, jacobian {nsj:.1} ns/eval");
            }
        }
    }
}

//! Oseguera–Bowles (1988) analytic, axisymmetric downburst, with a divergence-free smooth fade
//! aloft.
//!
//! Source: R. M. Oseguera and R. L. Bowles, "A simple, analytic 3-dimensional downburst model
//! based on boundary layer stagnation flow", NASA TM-100632, 1988 (equations as transcribed by
//! two independent public codes; see docs/physics.md#oseguera-bowles-downburst). In cylindrical
//! coordinates about the burst axis, with `h` the height above ground (m, up), `u` the radial
//! wind (m/s, positive outward) and `w` the vertical wind (m/s, positive up):
//!
//! ```text
//! u(r,h) = (λR²/(2r)) [1 − e^{−(r/R)²}] [e^{−h/z*} − e^{−h/ε}]
//! w(r,h) = −λ e^{−(r/R)²} [z*(1 − e^{−h/z*}) − ε(1 − e^{−h/ε})]
//! ```
//!
//! Both follow from one Stokes stream function `ψ = −λ G(r) H(h)` with
//! `G(r) = (R²/2)(1 − e^{−r²/R²})`, `H(h) = z*(1 − e^{−h/z*}) − ε(1 − e^{−h/ε})`,
//! `u = −(1/r)∂ψ/∂h`, `w = (1/r)∂ψ/∂r`, so `∇·V = 0` identically.
//!
//! # Smooth fade aloft (project construction, not in the TM)
//!
//! The raw model's downdraft never decays with height: on the axis it grows monotonically to
//! `λ(z* − ε)` and stays there (the column "falls forever"). The project forbids hard cut-offs,
//! so the vertical factor of the **stream function** is multiplied by a C^∞ taper,
//! `H_f(h) = H(h)·T(h)`, where `T = 1` below [`AloftFade::start_m`] and falls smoothly to `0`
//! over [`AloftFade::width_m`] (see [`AloftFade::taper`]). Both `u` and `w` are then derived
//! from the same modified stream function,
//!
//! ```text
//! u = λ G(r) H_f'(h) / r,   w = −λ e^{−(r/R)²} H_f(h),   H_f' = H'T + H T',
//! ```
//!
//! so continuity holds exactly everywhere, the field below the fade start is bit-for-bit the
//! raw model, and above the fade end the air is calm. The price of exact continuity is the
//! `H T'` term: inside the fade layer the column is fed by a radial **inflow** (negative `u`,
//! "convergence aloft", which is what feeds a real downburst below its parent cloud). Its size
//! is roughly `λ·0.32R·(z* − ε)·2/width` (≈ 13 m/s for a 20 m/s, R = 1 km burst faded over
//! 1 km); widen the fade to weaken it.
//!
//! Below ground (`h < 0`) the height is clamped to `0`, where `u = w = 0`: the field is zero and
//! continuous there. On the axis the `1/r` factor is a removable singularity: the model works
//! with `u/r = (λ/2)·a(s)·H_f'` with `a(s) = (1 − e^{−s})/s`, `s = r²/R²`, evaluated with a
//! series near `s = 0`.

use nalgebra::{Matrix3, Vector3};

use super::WindField;

/// Default height above ground at which the aloft fade starts, m.
pub const DEFAULT_FADE_START_M: f64 = 1000.0;
/// Default thickness of the aloft fade layer, m (the field is calm above start + width).
pub const DEFAULT_FADE_WIDTH_M: f64 = 1000.0;
/// The ratio `z*/ε` that Oseguera and Bowles derived from TASS simulations (dimensionless).
pub const TASS_Z_STAR_OVER_EPSILON: f64 = 12.5;

/// A C^∞ vertical taper from 1 (below `start_m`) to 0 (above `start_m + width_m`), applied to
/// the vertical factor of an axisymmetric stream function so that the faded field stays
/// divergence-free (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AloftFade {
    /// Height above ground where the fade starts, m. Below it the field is unchanged.
    pub start_m: f64,
    /// Thickness of the fade layer, m (> 0). Above `start_m + width_m` the field is zero.
    pub width_m: f64,
}

impl Default for AloftFade {
    /// Fade from [`DEFAULT_FADE_START_M`] over [`DEFAULT_FADE_WIDTH_M`].
    fn default() -> Self {
        Self {
            start_m: DEFAULT_FADE_START_M,
            width_m: DEFAULT_FADE_WIDTH_M,
        }
    }
}

impl AloftFade {
    /// A fade starting at `start_m` (m AGL, ≥ 0) over a layer `width_m` thick (m, > 0).
    ///
    /// # Panics
    /// If `start_m` is negative or not finite, or `width_m` is not finite and positive.
    pub fn new(start_m: f64, width_m: f64) -> Self {
        assert!(
            start_m.is_finite() && start_m >= 0.0,
            "fade start must be finite and >= 0 m"
        );
        assert!(
            width_m.is_finite() && width_m > 0.0,
            "fade width must be finite and > 0 m"
        );
        Self { start_m, width_m }
    }

    /// Height above ground where the field has fully faded, m.
    pub fn end_m(&self) -> f64 {
        self.start_m + self.width_m
    }

    /// The taper and its first two height derivatives at height `h_m` (m AGL):
    /// `(T, dT/dh [1/m], d²T/dh² [1/m²])`, with `T = 1 − S((h − start)/width)` and `S` the C^∞
    /// smooth step of [`smooth_step`].
    #[inline]
    pub fn taper(&self, h_m: f64) -> (f64, f64, f64) {
        let x = (h_m - self.start_m) / self.width_m;
        let (s, ds, d2s) = smooth_step(x);
        (
            1.0 - s,
            -ds / self.width_m,
            -d2s / (self.width_m * self.width_m),
        )
    }
}

/// The C^∞ smooth step `S(x) = f(x)/(f(x) + f(1 − x))`, `f(x) = e^{−1/x}` (0 for x ≤ 0), and
/// its first two derivatives `(S, S', S'')`. `S = 0` for `x ≤ 0`, `S = 1` for `x ≥ 1`, and every
/// derivative vanishes at both ends, so a field tapered with it has no jump or kink anywhere.
///
/// Evaluated as a logistic function of `φ = 1/x − 1/(1 − x)`; within 1e-3 of either end the
/// exact values differ from 0/1 by less than e^{−999}, so the ends return exactly 0/1.
#[inline]
pub fn smooth_step(x: f64) -> (f64, f64, f64) {
    if x <= 1e-3 {
        return (0.0, 0.0, 0.0);
    }
    if x >= 1.0 - 1e-3 {
        return (1.0, 0.0, 0.0);
    }
    let y = 1.0 - x;
    let phi = 1.0 / x - 1.0 / y;
    // S = 1/(1 + e^φ), S(1 − S) = e^{−|φ|}/(1 + e^{−|φ|})², stable for either sign of φ.
    let e = (-phi.abs()).exp();
    let s = if phi >= 0.0 {
        e / (1.0 + e)
    } else {
        1.0 / (1.0 + e)
    };
    let s1ms = e / ((1.0 + e) * (1.0 + e));
    let rho = 1.0 / (x * x) + 1.0 / (y * y);
    let drho = -2.0 / (x * x * x) + 2.0 / (y * y * y);
    let ds = s1ms * rho;
    let d2s = ds * (1.0 - 2.0 * s) * rho + s1ms * drho;
    (s, ds, d2s)
}

/// Applies an optional fade to a vertical stream-function factor given as `(H, H', H'')`
/// at height `h_m`, returning `(H·T, (H·T)', (H·T)'')`.
#[inline]
pub(crate) fn apply_fade(
    fade: Option<&AloftFade>,
    h_m: f64,
    v: (f64, f64, f64),
) -> (f64, f64, f64) {
    match fade {
        None => v,
        Some(f) => {
            if h_m <= f.start_m {
                return v;
            }
            let (t, dt, d2t) = f.taper(h_m);
            let (h, dh, d2h) = v;
            (h * t, dh * t + h * dt, d2h * t + 2.0 * dh * dt + h * d2t)
        }
    }
}

/// Terms of an axisymmetric field `ψ = −λ G(r) H(h)` at one point: `g = u/r` (1/s),
/// `g_r/r` (1/(m² s)), `∂g/∂h` (1/(m s)), `w_r/r` (1/(m s)), `∂w/∂h` (1/s).
#[derive(Debug, Clone, Copy)]
pub(crate) struct AxisymmetricTerms {
    pub g: f64,
    pub g_r_over_r: f64,
    pub g_h: f64,
    pub w_r_over_r: f64,
    pub w_h: f64,
}

/// NED wind `(g·Δn, g·Δe, −w)` of an axisymmetric field.
#[inline]
pub(crate) fn axisymmetric_wind(dn: f64, de: f64, g: f64, w: f64) -> Vector3<f64> {
    Vector3::new(g * dn, g * de, -w)
}

/// NED Jacobian `∂W_i/∂x_j` of an axisymmetric field from its [`AxisymmetricTerms`]
/// (`∂/∂D = −∂/∂h`).
#[inline]
pub(crate) fn axisymmetric_jacobian(dn: f64, de: f64, t: &AxisymmetricTerms) -> Matrix3<f64> {
    let gr = t.g_r_over_r;
    Matrix3::new(
        t.g + dn * dn * gr,
        dn * de * gr,
        -dn * t.g_h,
        dn * de * gr,
        t.g + de * de * gr,
        -de * t.g_h,
        -t.w_r_over_r * dn,
        -t.w_r_over_r * de,
        t.w_h,
    )
}

/// Root of `e^{−x²}(2x² + 1) = 1` (x > 0): the radius of peak outflow over the column radius,
/// `r_peak/R` (dimensionless, = 1.120906…; the TM's 1.1212 is a rounding). Solved by Newton's
/// method.
pub fn peak_radius_ratio() -> f64 {
    let mut x: f64 = 1.12;
    for _ in 0..60 {
        let e = (-x * x).exp();
        let f = e * (2.0 * x * x + 1.0) - 1.0;
        let df = -4.0 * x * x * x * e;
        let step = f / df;
        x -= step;
        if step.abs() < 1e-16 {
            break;
        }
    }
    x
}

/// Height of peak outflow over `z*`, `z_m/z* = ln k/(k − 1)` with `k = z*/ε`
/// (dimensionless; 0.219628… for k = 12.5), from `d/dh (e^{−h/z*} − e^{−h/ε}) = 0`.
pub fn peak_height_ratio(z_star_over_epsilon: f64) -> f64 {
    let k = z_star_over_epsilon;
    k.ln() / (k - 1.0)
}

/// Peak outflow over `λR`, `u_max/(λR)` (dimensionless; 0.235674… for k = 12.5): the
/// vertical-shape maximum `k^{−1/(k−1)}(1 − 1/k)` times the radial factor
/// `(1 − e^{−x²})/(2x)` at `x =` [`peak_radius_ratio`].
pub fn peak_outflow_coefficient(z_star_over_epsilon: f64) -> f64 {
    let k = z_star_over_epsilon;
    let vertical = k.powf(-1.0 / (k - 1.0)) * (1.0 - 1.0 / k);
    let x = peak_radius_ratio();
    let radial = -(-x * x).exp_m1() / (2.0 * x);
    vertical * radial
}

/// `a(s) = (1 − e^{−s})/s` and `a'(s)`, with series near `s = 0` (removable singularity).
#[inline]
fn radial_a(s: f64) -> (f64, f64) {
    if s < 0.1 {
        // a(s) = Σ (−s)^n/(n+1)!, a'(s) = Σ_{n≥1} (−1)^n n s^{n−1}/(n+1)!; 12 terms: error
        // below 1e-17 for s < 0.1.
        let mut a = 0.0;
        let mut da = 0.0;
        let mut term = 1.0; // (−s)^n/(n+1)!
        let mut dterm = 1.0; // (−1)^n s^{n−1}/(n+1)! without the factor n (n ≥ 1)
        for n in 0..12 {
            let nf = n as f64;
            a += term;
            if n >= 1 {
                da += nf * dterm;
            }
            // advance to n + 1
            dterm = if n == 0 {
                -1.0 / 2.0
            } else {
                dterm * (-s) / (nf + 2.0)
            };
            term *= -s / (nf + 2.0);
        }
        (a, da)
    } else {
        let one_m_e = -(-s).exp_m1();
        let a = one_m_e / s;
        let da = ((-s).exp() * (1.0 + s) - 1.0) / (s * s);
        (a, da)
    }
}

/// The Oseguera–Bowles downburst (axisymmetric, steady), with an optional smooth fade aloft.
///
/// Positions are NED metres (origin on the runway threshold, `h = −D`); the burst axis is the
/// vertical line through (`axis_north_m`, `axis_east_m`). See the module docs for the equations
/// and the fade.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct OsegueraBowles {
    /// North coordinate of the burst axis, m (NED, from the runway threshold).
    pub axis_north_m: f64,
    /// East coordinate of the burst axis, m (NED, from the runway threshold).
    pub axis_east_m: f64,
    /// Radius `R` of the downdraft column, m.
    pub radius_m: f64,
    /// Characteristic height `z*` of the outflow (out of the boundary layer), m.
    pub z_star_m: f64,
    /// Characteristic height `ε` of the boundary layer, m.
    pub epsilon_m: f64,
    /// Scale factor `λ`, 1/s (positive for a downburst).
    pub lambda_per_s: f64,
    /// The divergence-free fade aloft; `None` gives the raw TM model (no decay aloft).
    pub fade: Option<AloftFade>,
}

impl OsegueraBowles {
    /// A burst on the axis through the NED origin with column radius `radius_m` (m), heights
    /// `z_star_m` and `epsilon_m` (m) and scale `lambda_per_s` (1/s), with the default
    /// [`AloftFade`].
    ///
    /// # Panics
    /// If a length is not finite and positive, or `z_star_m <= epsilon_m`.
    pub fn new(radius_m: f64, z_star_m: f64, epsilon_m: f64, lambda_per_s: f64) -> Self {
        assert!(
            radius_m.is_finite() && radius_m > 0.0,
            "R must be finite and > 0 m"
        );
        assert!(
            epsilon_m.is_finite() && epsilon_m > 0.0,
            "ε must be finite and > 0 m"
        );
        assert!(
            z_star_m.is_finite() && z_star_m > epsilon_m,
            "z* must be finite and > ε"
        );
        assert!(lambda_per_s.is_finite(), "λ must be finite");
        Self {
            axis_north_m: 0.0,
            axis_east_m: 0.0,
            radius_m,
            z_star_m,
            epsilon_m,
            lambda_per_s,
            fade: Some(AloftFade::default()),
        }
    }

    /// The TM's parameterization: peak outflow `u_max_mps` (m/s, horizontal, at `r = 1.1209R`,
    /// `h = z_m`), column radius `radius_m` (m) and height of peak outflow `z_m_m` (m), with
    /// `z*/ε = 12.5`: `z* = z_m/0.219628…`, `ε = z*/12.5`, `λ = u_max/(0.235674… R)` (constants
    /// from [`peak_height_ratio`] and [`peak_outflow_coefficient`], not rounded).
    pub fn from_peak_outflow(u_max_mps: f64, radius_m: f64, z_m_m: f64) -> Self {
        let k = TASS_Z_STAR_OVER_EPSILON;
        let z_star = z_m_m / peak_height_ratio(k);
        let eps = z_star / k;
        let lambda = u_max_mps / (peak_outflow_coefficient(k) * radius_m);
        Self::new(radius_m, z_star, eps, lambda)
    }

    /// The same burst with its axis moved to (`north_m`, `east_m`), NED m.
    pub fn with_axis(mut self, north_m: f64, east_m: f64) -> Self {
        self.axis_north_m = north_m;
        self.axis_east_m = east_m;
        self
    }

    /// The same burst with a different fade aloft (`None`: the raw model).
    pub fn with_fade(mut self, fade: Option<AloftFade>) -> Self {
        self.fade = fade;
        self
    }

    /// The same burst with `λ` rescaled so that the strongest downdraft in the un-faded region
    /// (`h ≤ fade start`; on the axis at the fade start) is `w_max_mps` (m/s, positive number
    /// for a downdraft). Without a fade the target is the supremum `λ(z* − ε)`.
    pub fn with_max_downdraft_below_fade(mut self, w_max_mps: f64) -> Self {
        self.lambda_per_s = w_max_mps / self.vertical_raw(self.unfaded_top_m()).0;
        self
    }

    /// Strongest downdraft in the un-faded region, m/s (positive number; on the axis at the fade
    /// start, or the supremum `λ(z* − ε)` without a fade).
    pub fn max_downdraft_below_fade_mps(&self) -> f64 {
        self.lambda_per_s * self.vertical_raw(self.unfaded_top_m()).0
    }

    /// Strongest downdraft anywhere (on the axis, including the fade layer), m/s (positive
    /// number for a downdraft). Found by dense sampling and golden-section refinement.
    pub fn max_downdraft_mps(&self) -> f64 {
        match self.fade {
            None => self.max_downdraft_below_fade_mps(),
            Some(f) => {
                let down = |h: f64| self.vertical(h).0 * self.lambda_per_s;
                max_on_interval(down, f.start_m, f.end_m())
            }
        }
    }

    /// Peak horizontal outflow of the un-faded model, `0.235674…·λR` for `z*/ε = 12.5`, m/s.
    /// (Valid for the faded model when the fade starts well above [`Self::peak_outflow_height_m`].)
    pub fn peak_outflow_mps(&self) -> f64 {
        let k = self.z_star_m / self.epsilon_m;
        peak_outflow_coefficient(k) * self.lambda_per_s * self.radius_m
    }

    /// Radius of peak outflow, `1.120906·R`, m.
    pub fn peak_outflow_radius_m(&self) -> f64 {
        peak_radius_ratio() * self.radius_m
    }

    /// Height of peak outflow, `z* ln k/(k − 1)` with `k = z*/ε`, m AGL.
    pub fn peak_outflow_height_m(&self) -> f64 {
        self.z_star_m * peak_height_ratio(self.z_star_m / self.epsilon_m)
    }

    /// Radial and vertical wind `(u, w)` at radius `r_m` (m, ≥ 0) and height `h_m` (m AGL):
    /// `u` outward and `w` up, m/s.
    pub fn radial_vertical_mps(&self, r_m: f64, h_m: f64) -> (f64, f64) {
        let r = r_m.abs();
        let s = (r / self.radius_m).powi(2);
        let (hf, dhf, _) = self.vertical(h_m.max(0.0));
        let (a, _) = radial_a(s);
        let g = 0.5 * self.lambda_per_s * a * dhf;
        (g * r, -self.lambda_per_s * (-s).exp() * hf)
    }

    fn unfaded_top_m(&self) -> f64 {
        self.fade.map_or(f64::INFINITY, |f| f.start_m)
    }

    /// Raw vertical factor `(H, H', H'')` at `h ≥ 0`.
    #[inline]
    fn vertical_raw(&self, h: f64) -> (f64, f64, f64) {
        let (zs, eps) = (self.z_star_m, self.epsilon_m);
        let a = (-h / zs).exp();
        let b = (-h / eps).exp();
        let hh = -zs * (-h / zs).exp_m1() + eps * (-h / eps).exp_m1();
        (hh, a - b, -a / zs + b / eps)
    }

    /// Faded vertical factor `(H_f, H_f', H_f'')` at `h ≥ 0`.
    #[inline]
    fn vertical(&self, h: f64) -> (f64, f64, f64) {
        apply_fade(self.fade.as_ref(), h, self.vertical_raw(h))
    }

    fn offsets(&self, p: &Vector3<f64>) -> (f64, f64, f64) {
        (p.x - self.axis_north_m, p.y - self.axis_east_m, -p.z)
    }
}

/// Maximum of a smooth unimodal-ish function on `[a, b]`: dense sampling, then golden section
/// around the best sample.
pub(crate) fn max_on_interval(f: impl Fn(f64) -> f64, a: f64, b: f64) -> f64 {
    const N: usize = 400;
    let step = (b - a) / N as f64;
    let mut best_i = 0;
    let mut best = f64::NEG_INFINITY;
    for i in 0..=N {
        let v = f(a + step * i as f64);
        if v > best {
            best = v;
            best_i = i;
        }
    }
    let mut lo = (a + step * (best_i as f64 - 1.0)).max(a);
    let mut hi = (a + step * (best_i as f64 + 1.0)).min(b);
    let gr = 0.5 * (5f64.sqrt() - 1.0);
    let mut c = hi - gr * (hi - lo);
    let mut d = lo + gr * (hi - lo);
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..80 {
        if fc > fd {
            hi = d;
            d = c;
            fd = fc;
            c = hi - gr * (hi - lo);
            fc = f(c);
        } else {
            lo = c;
            c = d;
            fc = fd;
            d = lo + gr * (hi - lo);
            fd = f(d);
        }
    }
    best.max(fc).max(fd)
}

impl WindField for OsegueraBowles {
    /// NED wind, m/s: `(u·Δn/r, u·Δe/r, −w)`; zero below ground.
    fn wind_ned_mps(&self, position_ned_m: &Vector3<f64>, _t_s: f64) -> Vector3<f64> {
        let (dn, de, h) = self.offsets(position_ned_m);
        if h <= 0.0 {
            return Vector3::zeros();
        }
        let s = (dn * dn + de * de) / (self.radius_m * self.radius_m);
        let (hf, dhf, _) = self.vertical(h);
        let (a, _) = radial_a(s);
        let g = 0.5 * self.lambda_per_s * a * dhf;
        let w = -self.lambda_per_s * (-s).exp() * hf;
        axisymmetric_wind(dn, de, g, w)
    }

    /// Analytic Jacobian, 1/s (zero below ground, where the field is identically zero).
    fn wind_jacobian_ned_per_s(&self, position_ned_m: &Vector3<f64>, _t_s: f64) -> Matrix3<f64> {
        let (dn, de, h) = self.offsets(position_ned_m);
        if h <= 0.0 {
            return Matrix3::zeros();
        }
        let r2 = self.radius_m * self.radius_m;
        let s = (dn * dn + de * de) / r2;
        let (hf, dhf, d2hf) = self.vertical(h);
        let (a, da) = radial_a(s);
        let e = (-s).exp();
        let lam = self.lambda_per_s;
        let terms = AxisymmetricTerms {
            g: 0.5 * lam * a * dhf,
            g_r_over_r: lam * da * dhf / r2,
            g_h: 0.5 * lam * a * d2hf,
            w_r_over_r: 2.0 * lam * e * hf / r2,
            w_h: -lam * e * dhf,
        };
        axisymmetric_jacobian(dn, de, &terms)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Central-difference Jacobian with step `hstep` (independent of the analytic one).
    pub(crate) fn fd_jacobian(f: &dyn WindField, p: &Vector3<f64>, hstep: f64) -> Matrix3<f64> {
        let mut j = Matrix3::zeros();
        for axis in 0..3 {
            let mut dp = Vector3::zeros();
            dp[axis] = hstep;
            let d =
                (f.wind_ned_mps(&(p + dp), 0.0) - f.wind_ned_mps(&(p - dp), 0.0)) / (2.0 * hstep);
            j.set_column(axis, &d);
        }
        j
    }

    /// Central-difference divergence, 1/s.
    pub(crate) fn fd_divergence(f: &dyn WindField, p: &Vector3<f64>, hstep: f64) -> f64 {
        fd_jacobian(f, p, hstep).trace()
    }

    /// Samples `f` along `origin + s·dir`, `s ∈ [0, length]` in steps of `step` (m), and returns
    /// the largest first difference and the largest second difference (m/s) of the wind.
    pub(crate) fn line_smoothness(
        f: &dyn WindField,
        origin: Vector3<f64>,
        dir: Vector3<f64>,
        length: f64,
        step: f64,
    ) -> (f64, f64) {
        let n = (length / step).round() as usize;
        let mut prev = f.wind_ned_mps(&origin, 0.0);
        let mut prev_d: Option<Vector3<f64>> = None;
        let (mut max_d, mut max_dd) = (0.0f64, 0.0f64);
        for i in 1..=n {
            let v = f.wind_ned_mps(&(origin + dir * (step * i as f64)), 0.0);
            let d = v - prev;
            max_d = max_d.max(d.amax());
            if let Some(pd) = prev_d {
                max_dd = max_dd.max((d - pd).amax());
            }
            prev = v;
            prev_d = Some(d);
        }
        (max_d, max_dd)
    }

    /// §2.1 example burst with the parameters the reference table was computed with.
    fn table_burst() -> OsegueraBowles {
        OsegueraBowles::new(1000.0, 273.19, 21.855, 0.084854).with_fade(None)
    }

    fn ned(dn: f64, de: f64, h: f64) -> Vector3<f64> {
        Vector3::new(dn, de, -h)
    }

    #[test]
    fn constants_match_reference() {
        // §2.1 / §7 fact 9: 1.120906, 0.235674, 0.21963.
        let x = peak_radius_ratio();
        assert!((x - 1.120906).abs() < 5e-7, "{x}");
        // Independent check of the defining equation.
        assert!(((-x * x).exp() * (2.0 * x * x + 1.0) - 1.0).abs() < 1e-15);
        assert!((peak_outflow_coefficient(12.5) - 0.235674).abs() < 5e-7);
        assert!((peak_height_ratio(12.5) - 0.21963).abs() < 5e-6);
        assert!((peak_height_ratio(12.5) - 12.5f64.ln() / 11.5).abs() < 1e-15);
    }

    #[test]
    fn from_peak_outflow_parameters_and_peak() {
        // §2.1 example: u_max = 20, R = 1000, z_m = 60 → z* = 273.19, ε = 21.855,
        // λ = 20/(0.235674·1000) = 0.0848628 (the table's 0.084854 used the rounded 0.2357).
        let b = OsegueraBowles::from_peak_outflow(20.0, 1000.0, 60.0).with_fade(None);
        assert!((b.z_star_m - 273.19).abs() < 5e-3);
        assert!((b.epsilon_m - 21.855).abs() < 5e-4);
        assert!((b.lambda_per_s * 235.674 / 20.0 - 1.0).abs() < 3e-6);
        // Peak at (1.120906 R, z_m) equals u_max, and it is a maximum in r and h.
        let (r0, h0) = (b.peak_outflow_radius_m(), b.peak_outflow_height_m());
        assert!((h0 - 60.0).abs() < 1e-9);
        let (u0, _) = b.radial_vertical_mps(r0, h0);
        assert!((u0 - 20.0).abs() < 1e-9, "{u0}");
        for (dr, dh) in [(5.0, 0.0), (-5.0, 0.0), (0.0, 1.0), (0.0, -1.0)] {
            assert!(b.radial_vertical_mps(r0 + dr, h0 + dh).0 < u0);
        }
        assert!((b.peak_outflow_mps() - 20.0).abs() < 1e-9);
    }

    #[test]
    fn reference_table() {
        // §2.1 worked values (r, z) → (u, w), m/s.
        let table = [
            (0.0, 50.0, 0.0, -2.2108),
            (0.0, 300.0, 0.0, -13.5959),
            (0.0, 1000.0, 0.0, -20.7303),
            (1121.2, 60.0, 19.998, -0.8067),
            (500.0, 100.0, 12.8228, -4.1045),
            (1500.0, 30.0, 16.2593, -0.1082),
            (2000.0, 100.0, 14.2269, -0.0965),
        ];
        let b = table_burst();
        for (r, z, u, w) in table {
            // Put the point off-axis in a generic direction and go through the NED interface.
            let (dn, de) = (-0.6 * r, -0.8 * r);
            let wind = b.wind_ned_mps(&ned(dn, de, z), 0.0);
            let (uu, ww) = b.radial_vertical_mps(r, z);
            assert!(
                (uu - u).abs() < 1e-3 && (ww - w).abs() < 1e-3,
                "({r},{z}): {uu} {ww}"
            );
            assert!((wind.x - u * -0.6).abs() < 1e-3 && (wind.y - u * -0.8).abs() < 1e-3);
            assert!((wind.z + w).abs() < 1e-3);
        }
        // The axis value at 1000 m is also reproduced with the default fade (fade starts there).
        let faded = OsegueraBowles::new(1000.0, 273.19, 21.855, 0.084854);
        assert!((faded.radial_vertical_mps(0.0, 1000.0).1 + 20.7303).abs() < 1e-3);
    }

    #[test]
    fn ground_and_axis() {
        let b = OsegueraBowles::from_peak_outflow(20.0, 1000.0, 60.0);
        for r in [0.0, 1.0, 300.0, 1120.0, 5000.0] {
            let v = b.wind_ned_mps(&ned(r, 0.0, 0.0), 0.0);
            assert_eq!(v, Vector3::zeros());
            // Below ground: zero, finite.
            assert_eq!(b.wind_ned_mps(&ned(r, 0.0, -50.0), 0.0), Vector3::zeros());
        }
        // On and next to the axis: no NaN, horizontal wind → 0 linearly.
        let on = b.wind_ned_mps(&ned(0.0, 0.0, 200.0), 0.0);
        assert!(on.iter().all(|c| c.is_finite()) && on.x == 0.0 && on.y == 0.0);
        let near = b.wind_ned_mps(&ned(1e-9, 0.0, 200.0), 0.0);
        let near2 = b.wind_ned_mps(&ned(1e-3, 0.0, 200.0), 0.0);
        assert!((near2.x / 1e-3 - near.x / 1e-9).abs() < 1e-9 * (near.x / 1e-9).abs());
    }

    #[test]
    fn divergence_free_including_fade_layer_and_jacobian_matches_fd() {
        let b = OsegueraBowles::from_peak_outflow(20.0, 1000.0, 60.0).with_axis(300.0, -200.0);
        let pts = [
            (800.0, 300.0, 50.0),
            (1200.0, -400.0, 10.0),
            (300.0, -200.0, 400.0),
            (300.5, -199.0, 150.0),
            (-900.0, 700.0, 1100.0),
            (1000.0, 0.0, 1500.0),
            (500.0, 500.0, 1950.0),
            (2500.0, 0.0, 80.0),
        ];
        for (n, e, h) in pts {
            let p = ned(n, e, h);
            let div = fd_divergence(&b, &p, 0.05);
            assert!(div.abs() < 1e-6, "div {div} at {p:?}");
            let ja = b.wind_jacobian_ned_per_s(&p, 0.0);
            let jf = fd_jacobian(&b, &p, 0.05);
            assert!((ja - jf).amax() < 1e-6, "{ja} vs {jf}");
            assert!(ja.trace().abs() < 1e-12);
        }
    }

    #[test]
    fn fade_is_smooth_and_leaves_low_field_unchanged() {
        let raw = OsegueraBowles::from_peak_outflow(20.0, 1000.0, 60.0).with_fade(None);
        let faded = raw.with_fade(Some(AloftFade::default()));
        for r in [0.0, 400.0, 1000.0, 2000.0] {
            for h in [0.0, 10.0, 60.0, 300.0, 999.0, 1000.0] {
                let p = ned(r, 0.0, h);
                assert_eq!(
                    faded.wind_ned_mps(&p, 0.0),
                    raw.wind_ned_mps(&p, 0.0),
                    "changed below fade"
                );
            }
            let (max_jump, max_kink) = line_smoothness(
                &faded,
                ned(r, 0.0, 0.0),
                Vector3::new(0.0, 0.0, -1.0),
                3000.0,
                0.1,
            );
            // A jump of size J would show up as a first difference ≥ J and a second difference
            // ≥ J; the smooth field gives ≤ |∂W/∂h|·0.1 m and ≤ |∂²W/∂h²|·(0.1 m)².
            println!("r={r}: max first diff {max_jump:.3e}, max second diff {max_kink:.3e}");
            assert!(max_jump < 0.15, "jump {max_jump} at r={r}");
            assert!(max_kink < 1e-3, "kink {max_kink} at r={r}");
            // Inside the fade layer the gradients are gentle: look closer there.
            let (j2, k2) = line_smoothness(
                &faded,
                ned(r, 0.0, 900.0),
                Vector3::new(0.0, 0.0, -1.0),
                1200.0,
                0.1,
            );
            assert!(j2 < 0.01 && k2 < 1e-5, "fade layer at r={r}: {j2} {k2}");
            // Calm above the fade.
            assert_eq!(
                faded.wind_ned_mps(&ned(r, 0.0, 2000.0), 0.0),
                Vector3::zeros()
            );
        }
        // The fade really weakens the column aloft (raw keeps −20.7 m/s at 1.5 km on the axis).
        let w_raw = raw.radial_vertical_mps(0.0, 1500.0).1;
        let w_f = faded.radial_vertical_mps(0.0, 1500.0).1;
        assert!(w_raw < -20.0 && w_f > 0.6 * w_raw && w_f < 0.4 * w_raw);
    }

    #[test]
    fn smooth_step_properties() {
        let (s, d, _) = smooth_step(0.5);
        assert!((s - 0.5).abs() < 1e-15 && d > 0.0);
        for i in 0..1000 {
            let x = -0.1 + 1.2 * i as f64 / 999.0;
            let (s, ds, d2s) = smooth_step(x);
            let (sm, _, _) = smooth_step(1.0 - x);
            assert!((s + sm - 1.0).abs() < 1e-14, "symmetry at {x}");
            assert!((0.0..=1.0).contains(&s) && ds >= 0.0 && d2s.is_finite());
            // Derivatives against central differences.
            let h = 1e-5;
            if x > 0.01 && x < 0.99 {
                let fd = (smooth_step(x + h).0 - smooth_step(x - h).0) / (2.0 * h);
                let fd2 = (smooth_step(x + h).1 - smooth_step(x - h).1) / (2.0 * h);
                assert!((fd - ds).abs() < 1e-7 * (1.0 + ds), "S' at {x}");
                assert!((fd2 - d2s).abs() < 1e-5 * (1.0 + d2s.abs()), "S'' at {x}");
            }
        }
    }

    #[test]
    fn lambda_from_target_downdraft() {
        let b = OsegueraBowles::from_peak_outflow(20.0, 1000.0, 60.0)
            .with_max_downdraft_below_fade(15.0);
        assert!((b.max_downdraft_below_fade_mps() - 15.0).abs() < 1e-12);
        // Independent: the axis value at the fade start.
        assert!((b.radial_vertical_mps(0.0, 1000.0).1 + 15.0).abs() < 1e-12);
        // Dense scan below the fade never exceeds it.
        let worst = (0..=1000)
            .flat_map(|i| [0.0, 300.0].map(|r| -b.radial_vertical_mps(r, i as f64).1))
            .fold(f64::NEG_INFINITY, f64::max);
        assert!((worst - 15.0).abs() < 1e-12);
        // The global maximum (inside the fade layer) is a little larger, and found correctly.
        let global = b.max_downdraft_mps();
        let scan = (0..=20000)
            .map(|i| -b.radial_vertical_mps(0.0, 1000.0 + 0.05 * i as f64).1)
            .fold(f64::NEG_INFINITY, f64::max);
        assert!(
            global >= 15.0 && (global - scan).abs() < 1e-6,
            "{global} {scan}"
        );
    }
}

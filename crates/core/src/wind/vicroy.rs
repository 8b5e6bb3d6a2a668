//! Vicroy (1991) analytic, axisymmetric microburst, with the same divergence-free smooth fade
//! aloft as [`super::oseguera_bowles`].
//!
//! Source: D. D. Vicroy, "A simple, analytical, axisymmetric microburst model for downdraft
//! estimation", NASA TM-104053, 1991 (journal version *J. Aircraft* 29(6), 1992); equations as
//! implemented in public code, see docs/physics.md#vicroy-downburst. With `h` the height above
//! ground (m, up), `u` radial (m/s, outward), `w` vertical (m/s, up), `q = (r/r_p)^{2α}`:
//!
//! ```text
//! u = (λ r/2) e^{(2 − q)/(2α)} [e^{c1 h/z_m} − e^{c2 h/z_m}]
//! w = −λ H(h) (1 − q/2) e^{(2 − q)/(2α)},
//! H(h) = (z_m/c1)(e^{c1 h/z_m} − 1) − (z_m/c2)(e^{c2 h/z_m} − 1)
//! c1 = −0.15, c2 = −3.2175, λ = 2u_m / (r_p (e^{c1} − e^{c2}) e^{1/(2α)})
//! ```
//!
//! so that `u(r_p, z_m) = u_m`. Both components come from the Stokes stream function
//! `ψ = −λ G(r) H(h)` with `G = (r²/2) e^{(2 − q)/(2α)}` (`u = −(1/r)∂ψ/∂h`, `w = (1/r)∂ψ/∂r`), so
//! the field is exactly divergence-free. Radially it decays like `e^{−q/(2α)}`, super-
//! exponentially, so no radial cut-off is needed or applied; there is **no** hard cut-off
//! anywhere (the 2.5 r_p / 2.5 z_m cut-off of a public FlightGear script is a known bug, a jump
//! of up to 17.8 m/s).
//!
//! Aloft the raw downdraft grows monotonically to `λ·6.356 z_m·e^{1/α}`; as in
//! [`super::oseguera_bowles`], the stream function's vertical factor is multiplied by the C^∞
//! taper of an [`AloftFade`] and `u`, `w` are derived from the faded stream function, so the
//! field below the fade start is unchanged, continuity holds exactly, and inside the fade layer
//! the column is fed by a radial inflow. Below ground the height is clamped to 0, where
//! `u = w = 0`. The shaping exponent must satisfy `α ≥ 1` (for `α < 1` the field is not
//! differentiable on the axis).

use nalgebra::{Matrix3, Vector3};

use super::WindField;
use super::oseguera_bowles::{
    AloftFade, AxisymmetricTerms, apply_fade, axisymmetric_jacobian, axisymmetric_wind,
    max_on_interval,
};

/// Vicroy's vertical shaping constant `c1` (dimensionless).
pub const C1: f64 = -0.15;
/// Vicroy's vertical shaping constant `c2` (dimensionless).
pub const C2: f64 = -3.2175;
/// The shaping exponent `α` used by Vicroy's implementations (dimensionless).
pub const DEFAULT_ALPHA: f64 = 2.0;

/// Height of the maximum of the vertical shape `e^{c1 ζ} − e^{c2 ζ}`, over `z_m`:
/// `ln(c1/c2)/(c2 − c1)` (dimensionless, = 0.99942).
pub fn vertical_peak_ratio() -> f64 {
    (C1 / C2).ln() / (C2 - C1)
}

/// Radius over `r_p` where `w` changes sign (downdraft inside, weak updraft ring outside):
/// `2^{1/(2α)}` (dimensionless, 1.1892 for α = 2).
pub fn updraft_ring_ratio(alpha: f64) -> f64 {
    2f64.powf(1.0 / (2.0 * alpha))
}

/// The Vicroy microburst (axisymmetric, steady), with an optional smooth fade aloft.
///
/// Positions are NED metres (origin on the runway threshold, `h = −D`); the burst axis is the
/// vertical line through (`axis_north_m`, `axis_east_m`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Vicroy {
    /// North coordinate of the burst axis, m (NED, from the runway threshold).
    pub axis_north_m: f64,
    /// East coordinate of the burst axis, m (NED, from the runway threshold).
    pub axis_east_m: f64,
    /// Radius `r_p` of the maximum horizontal wind, m.
    pub r_p_m: f64,
    /// Height `z_m` of the maximum horizontal wind (scale of the vertical shape), m AGL.
    pub z_m_m: f64,
    /// Shaping exponent `α` (dimensionless, ≥ 1).
    pub alpha: f64,
    /// Scale factor `λ`, 1/s (positive for a downburst).
    pub lambda_per_s: f64,
    /// The divergence-free fade aloft; `None` gives the raw model (no decay aloft).
    pub fade: Option<AloftFade>,
}

impl Vicroy {
    /// A burst on the axis through the NED origin whose horizontal wind at (`r_p_m`, `z_m_m`) is
    /// `u_m_mps` (m/s, outward), with shaping exponent `alpha` and the default [`AloftFade`].
    ///
    /// # Panics
    /// If `r_p_m` or `z_m_m` is not finite and positive, or `alpha < 1`.
    pub fn from_peak_outflow(u_m_mps: f64, r_p_m: f64, z_m_m: f64, alpha: f64) -> Self {
        assert!(
            r_p_m.is_finite() && r_p_m > 0.0,
            "r_p must be finite and > 0 m"
        );
        assert!(
            z_m_m.is_finite() && z_m_m > 0.0,
            "z_m must be finite and > 0 m"
        );
        assert!(
            alpha.is_finite() && alpha >= 1.0,
            "α must be finite and >= 1"
        );
        assert!(u_m_mps.is_finite(), "u_m must be finite");
        let lambda = 2.0 * u_m_mps / (r_p_m * (C1.exp() - C2.exp()) * (1.0 / (2.0 * alpha)).exp());
        Self {
            axis_north_m: 0.0,
            axis_east_m: 0.0,
            r_p_m,
            z_m_m,
            alpha,
            lambda_per_s: lambda,
            fade: Some(AloftFade::default()),
        }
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
    /// (on the axis at the fade start; without a fade, the supremum aloft) is `w_max_mps`
    /// (m/s, positive number for a downdraft).
    pub fn with_max_downdraft_below_fade(mut self, w_max_mps: f64) -> Self {
        let unit = Self {
            lambda_per_s: 1.0,
            ..self
        }
        .max_downdraft_below_fade_mps();
        self.lambda_per_s = w_max_mps / unit;
        self
    }

    /// Strongest downdraft in the un-faded region, m/s (positive number): `λ H(h_f) e^{1/α}` on
    /// the axis at the fade start `h_f`, or the supremum `λ z_m(1/|c1| − 1/|c2|) e^{1/α}`.
    pub fn max_downdraft_below_fade_mps(&self) -> f64 {
        let top = self.fade.map_or(f64::INFINITY, |f| f.start_m);
        let h = if top.is_finite() {
            self.vertical_raw(top).0
        } else {
            self.z_m_m * (1.0 / C2 - 1.0 / C1)
        };
        self.lambda_per_s * h * (1.0 / self.alpha).exp()
    }

    /// Strongest downdraft anywhere (on the axis, including the fade layer), m/s (positive
    /// number for a downdraft).
    pub fn max_downdraft_mps(&self) -> f64 {
        match self.fade {
            None => self.max_downdraft_below_fade_mps(),
            Some(f) => max_on_interval(
                |h| -self.radial_vertical_mps(0.0, h).1,
                f.start_m,
                f.end_m(),
            ),
        }
    }

    /// Radial and vertical wind `(u, w)` at radius `r_m` (m) and height `h_m` (m AGL): `u`
    /// outward and `w` up, m/s.
    pub fn radial_vertical_mps(&self, r_m: f64, h_m: f64) -> (f64, f64) {
        let r = r_m.abs();
        let s = (r / self.r_p_m).powi(2);
        let (q, _) = self.radial_powers(s);
        let e = ((2.0 - q) / (2.0 * self.alpha)).exp();
        let (hf, dhf, _) = self.vertical(h_m.max(0.0));
        (
            0.5 * self.lambda_per_s * r * e * dhf,
            -self.lambda_per_s * hf * (1.0 - 0.5 * q) * e,
        )
    }

    /// `(q, s^{α−1})` for `s = (r/r_p)²`, `q = s^α` (fast path for the common α = 2).
    #[inline]
    fn radial_powers(&self, s: f64) -> (f64, f64) {
        if self.alpha == 2.0 {
            (s * s, s)
        } else {
            let sm1 = s.powf(self.alpha - 1.0);
            (sm1 * s, sm1)
        }
    }

    /// Raw vertical factor `(H, H', H'')` at `h ≥ 0`.
    #[inline]
    fn vertical_raw(&self, h: f64) -> (f64, f64, f64) {
        let zm = self.z_m_m;
        let (x1, x2) = (C1 * h / zm, C2 * h / zm);
        let (e1, e2) = (x1.exp(), x2.exp());
        let hh = (zm / C1) * x1.exp_m1() - (zm / C2) * x2.exp_m1();
        (hh, e1 - e2, (C1 * e1 - C2 * e2) / zm)
    }

    #[inline]
    fn vertical(&self, h: f64) -> (f64, f64, f64) {
        apply_fade(self.fade.as_ref(), h, self.vertical_raw(h))
    }

    fn offsets(&self, p: &Vector3<f64>) -> (f64, f64, f64) {
        (p.x - self.axis_north_m, p.y - self.axis_east_m, -p.z)
    }
}

impl WindField for Vicroy {
    /// NED wind, m/s: `(u·Δn/r, u·Δe/r, −w)`; zero below ground.
    fn wind_ned_mps(&self, position_ned_m: &Vector3<f64>, _t_s: f64) -> Vector3<f64> {
        let (dn, de, h) = self.offsets(position_ned_m);
        if h <= 0.0 {
            return Vector3::zeros();
        }
        let s = (dn * dn + de * de) / (self.r_p_m * self.r_p_m);
        let (q, _) = self.radial_powers(s);
        let e = ((2.0 - q) / (2.0 * self.alpha)).exp();
        let (hf, dhf, _) = self.vertical(h);
        let g = 0.5 * self.lambda_per_s * e * dhf;
        let w = -self.lambda_per_s * hf * (1.0 - 0.5 * q) * e;
        axisymmetric_wind(dn, de, g, w)
    }

    /// Analytic Jacobian, 1/s (zero below ground, where the field is identically zero).
    fn wind_jacobian_ned_per_s(&self, position_ned_m: &Vector3<f64>, _t_s: f64) -> Matrix3<f64> {
        let (dn, de, h) = self.offsets(position_ned_m);
        if h <= 0.0 {
            return Matrix3::zeros();
        }
        let rp2 = self.r_p_m * self.r_p_m;
        let s = (dn * dn + de * de) / rp2;
        // q/r² = s^{α−1}/r_p², finite on the axis for α ≥ 1.
        let (q, s_am1) = self.radial_powers(s);
        let q_over_r2 = s_am1 / rp2;
        let e = ((2.0 - q) / (2.0 * self.alpha)).exp();
        let (hf, dhf, d2hf) = self.vertical(h);
        let lam = self.lambda_per_s;
        let terms = AxisymmetricTerms {
            g: 0.5 * lam * e * dhf,
            g_r_over_r: -0.5 * lam * e * q_over_r2 * dhf,
            g_h: 0.5 * lam * e * d2hf,
            w_r_over_r: lam * hf * e * q_over_r2 * (1.0 + self.alpha - 0.5 * q),
            w_h: -lam * (1.0 - 0.5 * q) * e * dhf,
        };
        axisymmetric_jacobian(dn, de, &terms)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wind::oseguera_bowles::tests::{fd_divergence, fd_jacobian, line_smoothness};

    fn ned(dn: f64, de: f64, h: f64) -> Vector3<f64> {
        Vector3::new(dn, de, -h)
    }

    fn example() -> Vicroy {
        Vicroy::from_peak_outflow(20.0, 1000.0, 60.0, 2.0)
    }

    #[test]
    fn constants_and_characteristic_points() {
        // §2.2 / §7 fact 10.
        assert_eq!(C1, -0.15);
        assert_eq!(C2, -3.2175);
        assert!((vertical_peak_ratio() - 0.99942).abs() < 5e-6);
        assert!((C1.exp() - C2.exp() - 0.820653).abs() < 5e-7);
        assert!((updraft_ring_ratio(2.0) - 1.1892).abs() < 5e-5);
        let b = example();
        assert!((b.lambda_per_s - 3.79601e-2).abs() < 5e-8);
        // u(r_p, z_m) = u_m.
        assert!((b.radial_vertical_mps(1000.0, 60.0).0 - 20.0).abs() < 1e-12);
        // Vertical peak at 0.99942 z_m, radial peak at r_p (local maximum checks).
        let hp = vertical_peak_ratio() * 60.0;
        let u0 = b.radial_vertical_mps(1000.0, hp).0;
        for (dr, dh) in [(2.0, 0.0), (-2.0, 0.0), (0.0, 0.5), (0.0, -0.5)] {
            assert!(b.radial_vertical_mps(1000.0 + dr, hp + dh).0 < u0);
        }
        // w = 0 at r = 1.1892 r_p (at any height), downdraft inside, updraft outside.
        let r0 = updraft_ring_ratio(2.0) * 1000.0;
        for h in [30.0, 100.0, 400.0] {
            assert!(b.radial_vertical_mps(r0, h).1.abs() < 1e-12);
            assert!(b.radial_vertical_mps(r0 - 10.0, h).1 < 0.0);
            assert!(b.radial_vertical_mps(r0 + 10.0, h).1 > 0.0);
        }
    }

    #[test]
    fn reference_table() {
        // §2.2 worked values (u_m = 20, r_p = 1000, z_m = 60, α = 2): (r, z) → (u, w), m/s.
        let table = [
            (1000.0, 60.0, 20.0, -0.9216),
            (0.0, 60.0, 0.0, -2.3667),
            (0.0, 300.0, 0.0, -12.0418),
            (500.0, 100.0, 11.9243, -4.1735),
            (1300.0, 100.0, 15.4203, 0.9172),
            (2000.0, 100.0, 0.8874, 0.5610),
        ];
        let b = example().with_axis(100.0, 50.0);
        for (r, z, u, w) in table {
            let (un, ue) = (0.8, -0.6);
            let wind = b.wind_ned_mps(&ned(100.0 + un * r, 50.0 + ue * r, z), 0.0);
            assert!(
                (wind.x - u * un).abs() < 1e-3 && (wind.y - u * ue).abs() < 1e-3,
                "({r},{z}) {wind}"
            );
            assert!((wind.z + w).abs() < 1e-3, "({r},{z}) {wind}");
        }
    }

    #[test]
    fn divergence_free_and_jacobian_matches_fd() {
        let b = example().with_axis(-300.0, 200.0);
        let pts = [
            (700.0, 200.0, 60.0),
            (-300.0, 200.0, 250.0),
            (-299.7, 200.2, 20.0),
            (-1500.0, 900.0, 100.0),
            (600.0, 1200.0, 1200.0),
            (-300.0, 1200.0, 1700.0),
            (1800.0, 200.0, 5.0),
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
        // α = 1 (Gaussian envelope) is also smooth on the axis.
        let g = Vicroy::from_peak_outflow(15.0, 800.0, 80.0, 1.0);
        for p in [
            ned(0.0, 0.0, 100.0),
            ned(1.0, -2.0, 50.0),
            ned(900.0, 100.0, 1300.0),
        ] {
            assert!((g.wind_jacobian_ned_per_s(&p, 0.0) - fd_jacobian(&g, &p, 0.05)).amax() < 1e-6);
            assert!(fd_divergence(&g, &p, 0.05).abs() < 1e-6);
        }
    }

    #[test]
    fn no_cutoffs_anywhere() {
        let b = example();
        // Radially far beyond 2.5 r_p at several heights, and vertically far beyond 2.5 z_m on
        // and off the axis: continuous, no kink (see the OB test for the bounds' meaning).
        for h in [20.0, 60.0, 150.0, 300.0] {
            let (d, dd) = line_smoothness(
                &b,
                ned(0.0, 0.0, h),
                Vector3::new(1.0, 0.0, 0.0),
                6000.0,
                0.5,
            );
            assert!(d < 0.05 && dd < 1e-3, "radial at h={h}: {d} {dd}");
        }
        for r in [0.0, 500.0, 1189.2, 2500.0, 3000.0] {
            let (d, dd) = line_smoothness(
                &b,
                ned(r, 0.0, 0.0),
                Vector3::new(0.0, 0.0, -1.0),
                3000.0,
                0.1,
            );
            assert!(d < 0.15 && dd < 1e-3, "vertical at r={r}: {d} {dd}");
        }
        // Where the FlightGear script cuts to zero (2.5 z_m = 150 m here, on the axis) the
        // field is continuous and still a real downdraft.
        let (_, w_below) = b.radial_vertical_mps(0.0, 149.99);
        let (_, w_above) = b.radial_vertical_mps(0.0, 150.01);
        assert!(w_below < -5.0 && (w_below - w_above).abs() < 0.01);
        // Field below the fade start unchanged, calm above the fade end.
        let raw = b.with_fade(None);
        for (r, h) in [(0.0, 999.0), (1000.0, 60.0), (3000.0, 500.0)] {
            assert_eq!(
                b.wind_ned_mps(&ned(r, 0.0, h), 0.0),
                raw.wind_ned_mps(&ned(r, 0.0, h), 0.0)
            );
        }
        assert_eq!(
            b.wind_ned_mps(&ned(300.0, 0.0, 2000.0), 0.0),
            Vector3::zeros()
        );
        // Ground and below: zero.
        assert_eq!(b.wind_ned_mps(&ned(800.0, 0.0, 0.0), 0.0), Vector3::zeros());
        assert_eq!(
            b.wind_ned_mps(&ned(800.0, 0.0, -3.0), 0.0),
            Vector3::zeros()
        );
    }

    #[test]
    fn lambda_from_target_downdraft() {
        let b = example().with_max_downdraft_below_fade(12.0);
        assert!((b.radial_vertical_mps(0.0, 1000.0).1 + 12.0).abs() < 1e-12);
        let worst = (0..=1000)
            .flat_map(|i| [0.0, 200.0, 1500.0].map(|r| -b.radial_vertical_mps(r, i as f64).1))
            .fold(f64::NEG_INFINITY, f64::max);
        assert!((worst - 12.0).abs() < 1e-12);
        let raw = example()
            .with_fade(None)
            .with_max_downdraft_below_fade(12.0);
        // Supremum λ·6.356 z_m·e^{1/α}: approached at great height.
        assert!((raw.radial_vertical_mps(0.0, 1e5).1 + 12.0).abs() < 1e-9);
        assert!((raw.lambda_per_s * 6.356 * 60.0 * 0.5f64.exp() - 12.0).abs() < 1e-3);
        assert!(b.max_downdraft_mps() >= 12.0);
    }
}

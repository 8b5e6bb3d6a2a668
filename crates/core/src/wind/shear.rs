//! Steady mean wind with the MIL-F-8785C logarithmic shear profile.
//!
//! ```text
//! U(h) = W20 · ln(h/z0) / ln(h20/z0),   h20 = 20 ft = 6.096 m
//! ```
//!
//! with `W20` the wind speed at 20 ft AGL and `z0` the surface roughness length: 0.15 ft
//! (0.04572 m) for Category C (terminal: approach, landing, take-off) flight phases and 2 ft
//! otherwise (MIL-F-8785C §3.7.2.3, as implemented by MathWorks' "Wind Shear Model" block;
//! docs/physics.md#mean-wind-shear-profile).
//!
//! Near the ground the height is clipped, `h → max(h, z0)`, so the speed is exactly 0 at and
//! below `h = z0` (4.6 cm for Category C), including below ground, and finite everywhere. The
//! profile is continuous (a kink at `z0`, far below any aircraft reference point). It has no
//! cut-off aloft: it keeps growing slowly (×2.1 of W20 at 3 km for Category C).
//!
//! **Direction convention:** the direction is the meteorological one, the direction the wind
//! blows **from**, clockwise from true north (config in degrees, stored in radians). A wind from
//! 270° (westerly) blows toward the east: `wind_ned = U(h)·(−cos ψ_from, −sin ψ_from, 0)`.
//! The wind is horizontal (no vertical component).

use nalgebra::{Matrix3, Vector3};

use super::WindField;
use crate::units::{M_PER_FT, deg_to_rad, kt_to_mps};

/// Reference height of `W20`, 20 ft, in m.
pub const REFERENCE_HEIGHT_M: f64 = 20.0 * M_PER_FT;
/// Roughness length for Category C (terminal) flight phases, 0.15 ft, in m.
pub const Z0_CATEGORY_C_M: f64 = 0.15 * M_PER_FT;
/// Roughness length for other flight phases, 2 ft, in m.
pub const Z0_OTHER_M: f64 = 2.0 * M_PER_FT;

/// A steady horizontal mean wind with the MIL-F-8785C logarithmic profile (see module docs).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LogProfileWind {
    /// Wind speed at 20 ft AGL, m/s (≥ 0).
    pub w20_mps: f64,
    /// Direction the wind blows **from**, rad, clockwise from north (meteorological).
    pub from_direction_rad: f64,
    /// Roughness length `z0`, m (> 0, below the 20 ft reference height).
    pub z0_m: f64,
}

impl LogProfileWind {
    /// A profile with `w20_mps` (m/s at 20 ft AGL) blowing from `from_direction_rad` (rad,
    /// clockwise from north) with roughness length `z0_m` (m).
    ///
    /// # Panics
    /// If `z0_m` is not in `(0, 20 ft)` or `w20_mps` / the direction is not finite.
    pub fn new(w20_mps: f64, from_direction_rad: f64, z0_m: f64) -> Self {
        assert!(
            z0_m > 0.0 && z0_m < REFERENCE_HEIGHT_M,
            "z0 must be in (0, 20 ft)"
        );
        assert!(
            w20_mps.is_finite() && from_direction_rad.is_finite(),
            "W20 and direction must be finite"
        );
        Self {
            w20_mps,
            from_direction_rad,
            z0_m,
        }
    }

    /// Category C (terminal, `z0 = 0.15 ft`) profile from the standard's units: `w20_kt` (kt at
    /// 20 ft AGL) blowing from `from_direction_deg` (deg, clockwise from north). Converted to SI
    /// here.
    pub fn category_c(w20_kt: f64, from_direction_deg: f64) -> Self {
        Self::new(
            kt_to_mps(w20_kt),
            deg_to_rad(from_direction_deg),
            Z0_CATEGORY_C_M,
        )
    }

    /// `U(h)/W20 = ln(max(h, z0)/z0)/ln(20 ft/z0)` at `h_m` (m AGL), dimensionless.
    pub fn ratio_to_w20(&self, h_m: f64) -> f64 {
        (h_m.max(self.z0_m) / self.z0_m).ln() / (REFERENCE_HEIGHT_M / self.z0_m).ln()
    }

    /// Wind speed `U(h)` at `h_m` (m AGL), m/s.
    pub fn speed_mps(&self, h_m: f64) -> f64 {
        self.w20_mps * self.ratio_to_w20(h_m)
    }

    /// Unit vector (NED) of the direction the wind blows **toward**.
    pub fn toward_unit_ned(&self) -> Vector3<f64> {
        let (s, c) = self.from_direction_rad.sin_cos();
        Vector3::new(-c, -s, 0.0)
    }
}

impl WindField for LogProfileWind {
    /// NED wind, m/s: horizontal, `U(h)` toward `from_direction + 180°`, with `h = −D`.
    fn wind_ned_mps(&self, position_ned_m: &Vector3<f64>, _t_s: f64) -> Vector3<f64> {
        self.toward_unit_ned() * self.speed_mps(-position_ned_m.z)
    }

    /// Analytic Jacobian, 1/s: only `∂W/∂D = −(dU/dh)·toward`, `dU/dh = W20/(h ln(h20/z0))`
    /// above `z0`, zero at and below it.
    fn wind_jacobian_ned_per_s(&self, position_ned_m: &Vector3<f64>, _t_s: f64) -> Matrix3<f64> {
        let h = -position_ned_m.z;
        let mut j = Matrix3::zeros();
        if h > self.z0_m {
            let du_dh = self.w20_mps / (h * (REFERENCE_HEIGHT_M / self.z0_m).ln());
            j.set_column(2, &(self.toward_unit_ned() * -du_dh));
        }
        j
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::units::ft_to_m;

    #[test]
    fn standard_ratios() {
        // §3.4: 1.3289 at 100 ft, 1.5535 at 300 ft, 1.7995 at 1000 ft (Category C).
        let w = LogProfileWind::category_c(30.0, 270.0);
        for (h_ft, ratio) in [
            (100.0, 1.3289),
            (300.0, 1.5535),
            (1000.0, 1.7995),
            (20.0, 1.0),
        ] {
            let r = w.ratio_to_w20(ft_to_m(h_ft));
            assert!((r - ratio).abs() < 5e-5, "{h_ft} ft: {r}");
            assert!((w.speed_mps(ft_to_m(h_ft)) - ratio * 30.0 * 1852.0 / 3600.0).abs() < 1e-3);
        }
    }

    #[test]
    fn direction_is_from() {
        // A 20-kt westerly (from 270°) at 20 ft blows toward the east.
        let w = LogProfileWind::category_c(20.0, 270.0);
        let v = w.wind_ned_mps(&Vector3::new(0.0, 0.0, -REFERENCE_HEIGHT_M), 0.0);
        assert!(v.x.abs() < 1e-12 && (v.y - 20.0 * 1852.0 / 3600.0).abs() < 1e-12 && v.z == 0.0);
        // From the north (0°): blows south, a headwind for an aircraft flying north.
        let n = LogProfileWind::category_c(10.0, 0.0);
        let v = n.wind_ned_mps(&Vector3::new(0.0, 0.0, -100.0), 0.0);
        assert!(v.x < 0.0 && v.y.abs() < 1e-12);
    }

    #[test]
    fn zero_at_and_below_ground_finite_everywhere() {
        let w = LogProfileWind::category_c(30.0, 45.0);
        for h in [-100.0, -1e-9, 0.0, 0.01, Z0_CATEGORY_C_M] {
            assert_eq!(
                w.wind_ned_mps(&Vector3::new(0.0, 0.0, -h), 0.0),
                Vector3::zeros()
            );
        }
        for h in [0.05, 1.0, 1e4, 1e9] {
            assert!(
                w.wind_ned_mps(&Vector3::new(0.0, 0.0, -h), 0.0)
                    .iter()
                    .all(|c| c.is_finite())
            );
        }
        // Continuous through z0.
        let just_above = w.speed_mps(Z0_CATEGORY_C_M * (1.0 + 1e-9));
        assert!(just_above < 1e-8);
    }

    #[test]
    fn jacobian_matches_fd() {
        let w = LogProfileWind::category_c(25.0, 200.0);
        for h in [2.0, 30.0, 300.0] {
            let p = Vector3::new(10.0, -5.0, -h);
            let dz = 1e-4;
            let fd = (w.wind_ned_mps(&(p + Vector3::new(0.0, 0.0, dz)), 0.0)
                - w.wind_ned_mps(&(p - Vector3::new(0.0, 0.0, dz)), 0.0))
                / (2.0 * dz);
            let j = w.wind_jacobian_ned_per_s(&p, 0.0);
            assert!((j.column(2) - fd).amax() < 1e-6);
            assert_eq!(j.column(0).amax(), 0.0);
            assert_eq!(j.column(1).amax(), 0.0);
        }
    }
}

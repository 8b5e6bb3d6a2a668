//! SI conversion constants and helpers. Non-SI units exist only at the edges
//! (files, MAVLink, pilot text) and are always suffixed (`_kt`, `_ft`, `_deg`, `_fpm`).

/// Metres per foot (exact, international foot).
pub const M_PER_FT: f64 = 0.3048;
/// Metres per second per knot (exact: 1852 m / 3600 s).
pub const MPS_PER_KT: f64 = 1852.0 / 3600.0;
/// Metres per second per foot per minute.
pub const MPS_PER_FPM: f64 = M_PER_FT / 60.0;
/// Newtons per pound-force (exact).
pub const N_PER_LBF: f64 = 4.448_221_615_260_5;
/// Kilograms per pound (exact).
pub const KG_PER_LB: f64 = 0.453_592_37;
/// Standard gravity, m/s² (exact, ISO 80000-3).
pub const G0_MPS2: f64 = 9.806_65;

/// Degrees to radians.
#[inline]
pub fn deg_to_rad(deg: f64) -> f64 {
    deg.to_radians()
}
/// Radians to degrees.
#[inline]
pub fn rad_to_deg(rad: f64) -> f64 {
    rad.to_degrees()
}
/// Knots to metres per second.
#[inline]
pub fn kt_to_mps(kt: f64) -> f64 {
    kt * MPS_PER_KT
}
/// Metres per second to knots.
#[inline]
pub fn mps_to_kt(mps: f64) -> f64 {
    mps / MPS_PER_KT
}
/// Feet to metres.
#[inline]
pub fn ft_to_m(ft: f64) -> f64 {
    ft * M_PER_FT
}
/// Metres to feet.
#[inline]
pub fn m_to_ft(m: f64) -> f64 {
    m / M_PER_FT
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn round_trips() {
        assert!((kt_to_mps(mps_to_kt(75.0)) - 75.0).abs() < 1e-12);
        assert!((ft_to_m(1000.0) - 304.8).abs() < 1e-12);
        assert!((kt_to_mps(1.0) - 0.514_444_444).abs() < 1e-9);
    }
}

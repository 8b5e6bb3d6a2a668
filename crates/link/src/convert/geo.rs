//! Geodetic positions: the WGS-84 origin of the local NED frame and angle wrapping at the edge.

use super::*;

/// The geodetic position of the simulator's NED origin (the runway threshold).
///
/// NED ↔ latitude/longitude uses the local tangent plane at the origin with the WGS-84 meridian
/// radius M and prime-vertical radius N at the origin's latitude (and altitude):
/// φ = φ₀ + x_N / (M + h₀), λ = λ₀ + y_E / ((N + h₀) cos φ₀), altitude = h₀ − z_D. Over the
/// few kilometres of an approach this differs from the exact geodesic by millimetres, less
/// than the 1e-7° (≈ 1.1 cm) quantisation of GLOBAL_POSITION_INT, and it is exactly invertible.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GeoOrigin {
    /// Latitude, deg, positive north (|φ| ≤ 85°).
    pub lat_deg: f64,
    /// Longitude, deg, positive east (−180 … 180).
    pub lon_deg: f64,
    /// Altitude above mean sea level, m (−500 … 9000); it should equal the simulator's
    /// `field_elevation_m`, so that EAS, pressure and altitude agree with the simulated ISA.
    pub alt_amsl_m: f64,
}

/// A geodetic position.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Geodetic {
    /// Latitude, deg.
    pub lat_deg: f64,
    /// Longitude, deg, wrapped to [−180, 180).
    pub lon_deg: f64,
    /// Altitude above mean sea level, m.
    pub alt_amsl_m: f64,
}

impl GeoOrigin {
    /// A checked origin.
    ///
    /// # Errors
    /// [`ConvertError::OutOfRange`] for a non-finite value, |lat| > 85°, |lon| > 180° or an
    /// altitude outside −500 … 9000 m.
    pub fn new(lat_deg: f64, lon_deg: f64, alt_amsl_m: f64) -> Result<Self, ConvertError> {
        Ok(Self {
            lat_deg: in_range("origin.lat_deg", lat_deg, -85.0, 85.0)?,
            lon_deg: in_range("origin.lon_deg", lon_deg, -180.0, 180.0)?,
            alt_amsl_m: in_range("origin.alt_amsl_m", alt_amsl_m, -500.0, 9000.0)?,
        })
    }

    /// (M + h₀, (N + h₀) cos φ₀): metres per radian of latitude and of longitude.
    fn metres_per_rad(&self) -> (f64, f64) {
        let e2 = WGS84_F * (2.0 - WGS84_F);
        let phi = self.lat_deg.to_radians();
        let s2 = phi.sin().powi(2);
        let w = (1.0 - e2 * s2).sqrt();
        let n = WGS84_A_M / w;
        let m = WGS84_A_M * (1.0 - e2) / (w * w * w);
        (m + self.alt_amsl_m, (n + self.alt_amsl_m) * phi.cos())
    }

    /// The geodetic position of a NED point, m.
    pub fn geodetic_of(&self, position_ned_m: &Vector3<f64>) -> Geodetic {
        let (m_lat, m_lon) = self.metres_per_rad();
        let lat_deg = self.lat_deg + (position_ned_m.x / m_lat).to_degrees();
        let lon_deg = wrap_deg_180(self.lon_deg + (position_ned_m.y / m_lon).to_degrees());
        Geodetic {
            lat_deg,
            lon_deg,
            alt_amsl_m: self.alt_amsl_m - position_ned_m.z,
        }
    }

    /// The NED point (m) of a geodetic position (the inverse of [`GeoOrigin::geodetic_of`]).
    pub fn ned_of(&self, lat_deg: f64, lon_deg: f64, alt_amsl_m: f64) -> Vector3<f64> {
        let (m_lat, m_lon) = self.metres_per_rad();
        Vector3::new(
            (lat_deg - self.lat_deg).to_radians() * m_lat,
            wrap_deg_180(lon_deg - self.lon_deg).to_radians() * m_lon,
            self.alt_amsl_m - alt_amsl_m,
        )
    }
}

pub(super) fn wrap_deg_180(deg: f64) -> f64 {
    (deg + 180.0).rem_euclid(360.0) - 180.0
}

/// An angle wrapped to [0, 2π), rad.
pub fn wrap_2pi(rad: f64) -> f64 {
    let w = rad.rem_euclid(TAU);
    if w >= TAU { 0.0 } else { w }
}

//! Frames and rotations.
//!
//! World frame: flat-earth NED with its origin on the runway threshold, x (north) along the
//! approach, z down. Body frame: FRD (x forward, y right wing, z down). Rotations are named
//! `a_from_b`, so `v_ned = ned_from_body * v_body`. A flat, non-rotating Earth is adequate for the
//! 1–2 minute, low-altitude encounters this crate simulates (Coriolis ≈ 1e-2 m/s² at 75 m/s).

use nalgebra::{UnitQuaternion, Vector3};

/// Euler angles (3-2-1 sequence: yaw ψ, then pitch θ, then roll φ), radians.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Euler {
    /// Roll φ, rad, positive right wing down.
    pub roll_rad: f64,
    /// Pitch θ, rad, positive nose up.
    pub pitch_rad: f64,
    /// Yaw ψ, rad, positive clockwise from north seen from above.
    pub yaw_rad: f64,
}

/// The attitude quaternion `ned_from_body` for the given 3-2-1 Euler angles.
pub fn ned_from_body(euler: Euler) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(euler.roll_rad, euler.pitch_rad, euler.yaw_rad)
}

/// 3-2-1 Euler angles of a `ned_from_body` attitude.
pub fn euler_of(ned_from_body: &UnitQuaternion<f64>) -> Euler {
    let (roll_rad, pitch_rad, yaw_rad) = ned_from_body.euler_angles();
    Euler {
        roll_rad,
        pitch_rad,
        yaw_rad,
    }
}

/// Height above ground level (m) of a NED position over flat terrain at the origin's elevation.
#[inline]
pub fn height_agl_m(position_ned_m: &Vector3<f64>) -> f64 {
    -position_ned_m.z
}

/// Wrap an angle to (−π, π].
pub fn wrap_pi(a: f64) -> f64 {
    let w = (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    if w <= -std::f64::consts::PI {
        w + std::f64::consts::TAU
    } else {
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn euler_round_trip_and_convention() {
        let e = Euler {
            roll_rad: 0.3,
            pitch_rad: -0.2,
            yaw_rad: 1.1,
        };
        let q = ned_from_body(e);
        let e2 = euler_of(&q);
        assert!((e.roll_rad - e2.roll_rad).abs() < 1e-12);
        assert!((e.pitch_rad - e2.pitch_rad).abs() < 1e-12);
        assert!((e.yaw_rad - e2.yaw_rad).abs() < 1e-12);
        // Nose up 10°, heading north: the body x axis points north and up (negative down).
        let q = ned_from_body(Euler {
            roll_rad: 0.0,
            pitch_rad: 10f64.to_radians(),
            yaw_rad: 0.0,
        });
        let x_ned = q * Vector3::x();
        assert!((x_ned.z + 10f64.to_radians().sin()).abs() < 1e-12);
        // Heading east (ψ = 90°): body x points east.
        let q = ned_from_body(Euler {
            roll_rad: 0.0,
            pitch_rad: 0.0,
            yaw_rad: std::f64::consts::FRAC_PI_2,
        });
        assert!(((q * Vector3::x()).y - 1.0).abs() < 1e-12);
        // Right roll: the right wing (body y) points down.
        let q = ned_from_body(Euler {
            roll_rad: 0.5,
            pitch_rad: 0.0,
            yaw_rad: 0.0,
        });
        assert!((q * Vector3::y()).z > 0.0);
    }
}

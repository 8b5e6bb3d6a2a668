//! The landing gear on the runway for a take-off from the ground: three spring–damper struts
//! (the two main gears and the nose gear) with rolling and side friction, after the design of
//! JSBSim's `FGLGear` (Berndt, "JSBSim: An Open Source Flight Dynamics Model in C++", AIAA
//! 2004-4923; the JSBSim reference manual's `<contact type="BOGEY">`: a strut is a spring of
//! `spring_coeff` and a damper of `damping_coeff` along the ground normal, the wheel a rolling
//! friction coefficient along its heading and a side friction across it).
//!
//! # The geometry (Boeing, *737 Airplane Characteristics for Airport Planning*, D6-58325-6,
//! the 737-800's general dimensions)
//! - wheelbase 15.60 m (51 ft 2 in), main-gear track 5.72 m (18 ft 9 in);
//! - the main gear [`MAIN_AFT_OF_CG_M`] aft of the CG at 25 % MAC: an ESTIMATE from a nose-gear
//!   share of 8 % of the weight (the planning document's nose-gear loads are 6–12 % over the
//!   CG range), so the nose gear is 15.60 − 1.25 = 14.35 m ahead of the CG;
//! - the CG [`CG_HEIGHT_STATIC_M`] above the runway on the compressed struts at 79 t: an
//!   ESTIMATE (the planning document's door-sill and nacelle clearances put the fuselage
//!   centre line about 3 m up; the wing-mounted CG is a little below it); the fuselage is
//!   level on the ground (pitch 0).
//!
//! # The struts (ESTIMATES, sized at the 79,016 kg MTOW)
//! Each strut compresses [`STATIC_COMPRESSION_M`] under its static share of the MTOW weight;
//! its damping is 0.6 of critical for the sprung mass it carries (heave about 6 rad/s, well
//! inside the 100 Hz RK4's stability). The normal force `N = k δ + c δ̇` is never negative (a
//! wheel does not pull the aircraft down). Rolling friction μ_r = 0.02 along the wheel's
//! heading (FGLGear's default `rolling_friction`, unbraked), side friction μ_s = 0.5 across it
//! (FGLGear's `dynamic_friction`) through the smooth saturation `tanh(v_side / 0.5 m/s)` (a
//! linear cornering slope at small slip, not FGLGear's slip-angle law). No brakes, no nose-wheel
//! steering (the rudder and the tyres' side force keep the heading), no ground effect on the
//! aerodynamics, no tail-strike contact: stated, not modelled.
//!
//! The gear is active only while the aircraft is on its take-off run: the simulator switches
//! it off for good once the aircraft has lifted off ([`Simulator`](super::Simulator)), and any
//! later ground contact is judged by the outcome rules as before.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// The 737-800's wheelbase, m (D6-58325-6: 51 ft 2 in).
pub const WHEELBASE_M: f64 = 15.60;
/// The main-gear track, m (D6-58325-6: 18 ft 9 in).
pub const MAIN_TRACK_M: f64 = 5.72;
/// The main gear aft of the CG at 25 % MAC, m (ESTIMATE: 8 % of the weight on the nose gear).
pub const MAIN_AFT_OF_CG_M: f64 = 1.25;
/// The CG above the runway on the statically compressed struts, m (ESTIMATE).
pub const CG_HEIGHT_STATIC_M: f64 = 2.8;
/// Static strut compression at the MTOW, m (ESTIMATE).
pub const STATIC_COMPRESSION_M: f64 = 0.25;
/// The MTOW the struts are sized at, kg (737-800, D6-58325-6: 174,200 lb).
pub const SIZING_MASS_KG: f64 = 79_016.0;
/// Rolling friction coefficient (FGLGear's default, unbraked).
pub const ROLLING_FRICTION: f64 = 0.02;
/// Side friction coefficient (FGLGear's `dynamic_friction` default).
pub const SIDE_FRICTION: f64 = 0.5;
/// The side slip speed over which the side friction saturates, m/s.
pub const SIDE_SLIP_SCALE_MPS: f64 = 0.5;
/// Damping as a fraction of critical.
pub const DAMPING_RATIO: f64 = 0.6;

/// One strut: its wheel's contact point with the strut extended, body FRD about the CG, and its
/// spring and damper.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Strut {
    /// Contact point with the strut extended, body FRD, m.
    pub point_body_m: [f64; 3],
    /// Spring, N/m.
    pub spring_npm: f64,
    /// Damper, N s/m.
    pub damper_nspm: f64,
}

/// The gear: the two main struts and the nose strut.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GearModel {
    /// Left main, right main, nose.
    pub struts: [Strut; 3],
    /// Rolling friction coefficient.
    pub rolling_friction: f64,
    /// Side friction coefficient.
    pub side_friction: f64,
}

/// What the gear does at one state.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct GearForces {
    /// Force, body FRD, N.
    pub force_body_n: Vector3<f64>,
    /// Moment about the CG, body FRD, N m.
    pub moment_body_nm: Vector3<f64>,
    /// The summed normal force, N.
    pub normal_n: f64,
    /// Wheels on the ground.
    pub wheels_on_ground: usize,
    /// The nose wheel on the ground.
    pub nose_on_ground: bool,
}

impl GearModel {
    /// The 737-800's gear (module docs).
    pub fn b737_800(gravity_mps2: f64) -> Self {
        let w = SIZING_MASS_KG * gravity_mps2;
        let nose_share = MAIN_AFT_OF_CG_M / WHEELBASE_M;
        let z = CG_HEIGHT_STATIC_M + STATIC_COMPRESSION_M;
        let strut = |x: f64, y: f64, share: f64| {
            let load = share * w;
            let k = load / STATIC_COMPRESSION_M;
            let m = load / gravity_mps2;
            Strut {
                point_body_m: [x, y, z],
                spring_npm: k,
                damper_nspm: 2.0 * DAMPING_RATIO * (k * m).sqrt(),
            }
        };
        let main = (1.0 - nose_share) / 2.0;
        Self {
            struts: [
                strut(-MAIN_AFT_OF_CG_M, -MAIN_TRACK_M / 2.0, main),
                strut(-MAIN_AFT_OF_CG_M, MAIN_TRACK_M / 2.0, main),
                strut(WHEELBASE_M - MAIN_AFT_OF_CG_M, 0.0, nose_share),
            ],
            rolling_friction: ROLLING_FRICTION,
            side_friction: SIDE_FRICTION,
        }
    }

    /// The forces of the struts whose wheels are below the runway surface (down = 0), for the
    /// CG at `position_ned_m` moving at `velocity_ned_mps` over the ground, rotating at
    /// `omega_body_radps`, with the rotation `ned_from_body`.
    pub fn forces(
        &self,
        position_ned_m: &Vector3<f64>,
        velocity_ned_mps: &Vector3<f64>,
        omega_body_radps: &Vector3<f64>,
        ned_from_body: &Matrix3<f64>,
    ) -> GearForces {
        let mut out = GearForces::default();
        // The wheels roll along the fuselage's heading projected on the runway.
        let fwd = ned_from_body.column(0);
        let h = fwd.x.hypot(fwd.y).max(1e-9);
        let (fx, fy) = (fwd.x / h, fwd.y / h);
        let along = Vector3::new(fx, fy, 0.0);
        let side = Vector3::new(-fy, fx, 0.0);
        let body_from_ned = ned_from_body.transpose();
        for (i, s) in self.struts.iter().enumerate() {
            let r = Vector3::from(s.point_body_m);
            let p = position_ned_m + ned_from_body * r;
            let depth = p.z;
            if depth <= 0.0 {
                continue;
            }
            let v = velocity_ned_mps + ned_from_body * omega_body_radps.cross(&r);
            let normal = (s.spring_npm * depth + s.damper_nspm * v.z).max(0.0);
            if normal <= 0.0 {
                continue;
            }
            let v_along = v.dot(&along);
            let v_side = v.dot(&side);
            let f_ned = Vector3::new(0.0, 0.0, -normal)
                - along * (self.rolling_friction * normal * (v_along / 0.05).tanh())
                - side * (self.side_friction * normal * (v_side / SIDE_SLIP_SCALE_MPS).tanh());
            let f_body = body_from_ned * f_ned;
            out.force_body_n += f_body;
            out.moment_body_nm += r.cross(&f_body);
            out.normal_n += normal;
            out.wheels_on_ground += 1;
            out.nose_on_ground |= i == 2;
        }
        out
    }
}

/// A wheel this high above the runway after the take-off run means the aircraft has lifted
/// off for good: the gear is switched off, m (10 ft).
pub const LIFTOFF_CLEARANCE_M: f64 = 3.0;

/// The paved surface the take-off run must stay on (a wheel on the ground outside it is a
/// runway excursion: a crash).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RunwaySurface {
    /// Start of the take-off run (the threshold), north and east, m.
    pub threshold_ne_m: [f64; 2],
    /// Runway direction, rad true.
    pub heading_rad: f64,
    /// Runway length, m.
    pub length_m: f64,
    /// Half the paved width, m.
    pub half_width_m: f64,
}

impl RunwaySurface {
    /// Whether the ground point `p_ned_m` is on the paved surface.
    pub fn contains(&self, p_ned_m: &Vector3<f64>) -> bool {
        let (s, c) = self.heading_rad.sin_cos();
        let dn = p_ned_m.x - self.threshold_ne_m[0];
        let de = p_ned_m.y - self.threshold_ne_m[1];
        let along = dn * c + de * s;
        let cross = -dn * s + de * c;
        (0.0..=self.length_m).contains(&along) && cross.abs() <= self.half_width_m
    }
}

/// The take-off run: the gear and the runway it rolls on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GroundRun {
    /// The gear.
    pub gear: GearModel,
    /// The runway.
    pub runway: RunwaySurface,
}

/// Where the wheels are relative to the runway.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelHeights {
    /// The lowest wheel's height above the runway with its strut extended, m.
    pub lowest_m: f64,
    /// Whether a wheel on the ground (below the surface) is off the paved runway.
    pub off_runway: bool,
}

impl GroundRun {
    /// The wheels at the CG position `position_ned_m` and the rotation `ned_from_body`.
    pub fn wheels(
        &self,
        position_ned_m: &Vector3<f64>,
        ned_from_body: &Matrix3<f64>,
    ) -> WheelHeights {
        let mut out = WheelHeights {
            lowest_m: f64::INFINITY,
            off_runway: false,
        };
        for s in &self.gear.struts {
            let p = position_ned_m + ned_from_body * Vector3::from(s.point_body_m);
            out.lowest_m = out.lowest_m.min(-p.z);
            out.off_runway |= p.z > 0.0 && !self.runway.contains(&p);
        }
        out
    }
}

/// The main wheels' height above the runway with the struts extended, for the CG at `height_m`
/// and the pitch `pitch_rad`, wings level, m (what a radio altimeter at the main gear reads;
/// the autopilot's lift-off test).
pub fn main_wheel_height_m(height_m: f64, pitch_rad: f64) -> f64 {
    let (x, z) = (-MAIN_AFT_OF_CG_M, CG_HEIGHT_STATIC_M + STATIC_COMPRESSION_M);
    // Down component of the body point (x, 0, z) at pitch θ: −x sin θ + z cos θ.
    height_m - (-x * pitch_rad.sin() + z * pitch_rad.cos())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    /// At rest at the static height, level, the struts carry the MTOW weight, 8 % on the nose,
    /// and the moment about the CG is nil (the nose share balances the main gear's arm).
    #[test]
    fn static_loads_carry_the_weight_with_the_stated_nose_share() {
        let g = 9.80665;
        let m = GearModel::b737_800(g);
        let p = Vector3::new(0.0, 0.0, -CG_HEIGHT_STATIC_M);
        let f = m.forces(
            &p,
            &Vector3::zeros(),
            &Vector3::zeros(),
            &Matrix3::identity(),
        );
        let w = SIZING_MASS_KG * g;
        assert!((f.normal_n - w).abs() < 1e-6 * w, "{} vs {w}", f.normal_n);
        assert_eq!(f.wheels_on_ground, 3);
        assert!(f.nose_on_ground);
        assert!(f.moment_body_nm.norm() < 1e-6 * w, "{:?}", f.moment_body_nm);
        let nose = m.struts[2].spring_npm * STATIC_COMPRESSION_M;
        assert!((nose / w - MAIN_AFT_OF_CG_M / WHEELBASE_M).abs() < 1e-12);
        assert!(((nose / w) - 0.080).abs() < 0.001);
        // The wheelbase and the track are the planning document's.
        let [l, r, n] = m.struts;
        assert!((n.point_body_m[0] - l.point_body_m[0] - 15.60).abs() < 1e-12);
        assert!((r.point_body_m[1] - l.point_body_m[1] - 5.72).abs() < 1e-12);
        // Rolling forward at 40 m/s: the rolling friction is μ_r N backwards, no side force.
        let f = m.forces(
            &p,
            &Vector3::new(40.0, 0.0, 0.0),
            &Vector3::zeros(),
            &Matrix3::identity(),
        );
        assert!((f.force_body_n.x + ROLLING_FRICTION * w).abs() < 1e-6 * w);
        assert!(f.force_body_n.y.abs() < 1e-9);
        // Airborne: nothing.
        let f = m.forces(
            &Vector3::new(0.0, 0.0, -10.0),
            &Vector3::zeros(),
            &Vector3::zeros(),
            &Matrix3::identity(),
        );
        assert_eq!(f, GearForces::default());
    }
}

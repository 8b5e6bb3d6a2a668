//! Trim: steady, straight, wings-level flight at a given true airspeed and flight-path angle
//! in still air. Newton's method with a central-difference Jacobian on the body-axis
//! accelerations (u̇, ẇ, q̇); unknowns α, throttle, and the elevator (or the stabiliser with the
//! elevator at zero, as a crew trims).

use super::actuators::{ActuatorState, Controls};
use super::aircraft::Aircraft;
use super::atmosphere;
use super::eom::{self, DerivContext, EomForm, ForceSwitches, MassProperties, StateArray};
use crate::frames::{self, Euler};
use crate::wind::Calm;
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// What the trim solves for besides α and throttle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TrimUnknown {
    /// The elevator, stabiliser fixed at the aircraft's setting.
    Elevator,
    /// The stabiliser, elevator at zero.
    Stabilizer,
}

/// The flight condition to trim at.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrimCondition {
    /// True airspeed, m/s.
    pub airspeed_mps: f64,
    /// Air-relative flight-path angle, rad (negative descending).
    pub flight_path_angle_rad: f64,
    /// Height above the runway, m.
    pub height_m: f64,
    /// Runway elevation above MSL, m.
    pub field_elevation_m: f64,
    /// Stabiliser setting when the elevator is solved, units.
    pub stabilizer_units: f64,
    /// What is solved besides α and throttle.
    pub unknown: TrimUnknown,
}

/// A trim solution.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrimResult {
    /// True airspeed, m/s.
    pub airspeed_mps: f64,
    /// Equivalent airspeed, m/s.
    pub eas_mps: f64,
    /// Calibrated airspeed, m/s.
    pub cas_mps: f64,
    /// Flight-path angle, rad.
    pub flight_path_angle_rad: f64,
    /// Angle of attack, rad.
    pub alpha_rad: f64,
    /// Pitch attitude, rad.
    pub pitch_rad: f64,
    /// Elevator, rad.
    pub elevator_rad: f64,
    /// Stabiliser setting, units.
    pub stabilizer_units: f64,
    /// Throttle lever.
    pub throttle: f64,
    /// Total thrust, N.
    pub thrust_n: f64,
    /// Lift coefficient.
    pub cl: f64,
    /// Drag coefficient.
    pub cd: f64,
    /// Lift-to-drag ratio.
    pub lift_to_drag: f64,
    /// Residual body accelerations (u̇, ẇ in m/s², q̇ in rad/s²) at the solution.
    pub residuals: [f64; 3],
    /// Newton iterations used.
    pub iterations: usize,
    /// Actuator state in trim.
    pub actuators: ActuatorState,
    /// The commands that hold the trim.
    pub controls: Controls,
}

/// A trim that could not be found.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum TrimError {
    /// Newton did not converge.
    #[error(
        "trim did not converge after {iterations} iterations (residual {residual:.3e}) at V = {airspeed_mps:.2} m/s, gamma = {flight_path_angle_deg:.2} deg"
    )]
    NoConvergence {
        /// Iterations.
        iterations: usize,
        /// Residual norm.
        residual: f64,
        /// Condition.
        airspeed_mps: f64,
        /// Condition.
        flight_path_angle_deg: f64,
    },
    /// The solution needs a control beyond its limits.
    #[error(
        "trim needs {what} = {value:.4} outside its range {min:.4}..{max:.4} (V = {airspeed_mps:.2} m/s, gamma = {flight_path_angle_deg:.2} deg)"
    )]
    OutOfRange {
        /// Which control.
        what: &'static str,
        /// Value needed.
        value: f64,
        /// Range.
        min: f64,
        /// Range.
        max: f64,
        /// Condition.
        airspeed_mps: f64,
        /// Condition.
        flight_path_angle_deg: f64,
    },
}

struct Eval {
    residual: Vector3<f64>,
    thrust_n: f64,
    cl: f64,
    cd: f64,
}

fn state_for(cond: &TrimCondition, alpha: f64) -> StateArray {
    let q = frames::ned_from_body(Euler {
        roll_rad: 0.0,
        pitch_rad: alpha + cond.flight_path_angle_rad,
        yaw_rad: 0.0,
    });
    let v = Vector3::new(alpha.cos(), 0.0, alpha.sin()) * cond.airspeed_mps;
    eom::pack(
        &Vector3::new(0.0, 0.0, -cond.height_m),
        &v,
        &q,
        &Vector3::zeros(),
        alpha,
    )
}

fn evaluate(ac: &Aircraft, mass: &MassProperties, cond: &TrimCondition, z: &Vector3<f64>) -> Eval {
    let (alpha, throttle, control) = (z[0], z[1], z[2]);
    let (elevator, stab_units) = match cond.unknown {
        TrimUnknown::Elevator => (control, cond.stabilizer_units),
        TrimUnknown::Stabilizer => (0.0, control),
    };
    // Steady engine: the engine state equals the lever (both laws), unclipped during the search.
    let actuators = ActuatorState {
        elevator_rad: elevator,
        aileron_rad: 0.0,
        rudder_rad: 0.0,
        throttle,
        engine: throttle,
    };
    let ctx = DerivContext {
        aircraft: ac,
        mass,
        actuators: &actuators,
        stabilizer_rad: ac.stabilizer_rad(stab_units),
        field_elevation_m: cond.field_elevation_m,
        gravity_mps2: crate::units::G0_MPS2,
        form: EomForm::Inertial,
        forces: ForceSwitches::default(),
        gear: None,
    };
    let x = state_for(cond, alpha);
    let (dx, aux) = eom::derivative(&ctx, &Calm, 0.0, &x);
    Eval {
        residual: Vector3::new(dx[3], dx[5], dx[11]),
        thrust_n: aux.thrust_n,
        cl: aux.coefficients.cl,
        cd: aux.coefficients.cd,
    }
}

/// Solve the trim.
///
/// # Errors
/// [`TrimError::NoConvergence`], or [`TrimError::OutOfRange`] when the throttle, elevator or
/// stabiliser needed lies outside the aircraft's limits.
pub fn trim(ac: &Aircraft, cond: &TrimCondition) -> Result<TrimResult, TrimError> {
    let mass = MassProperties::of(ac);
    let mut z = Vector3::new(
        0.1,
        0.4,
        match cond.unknown {
            TrimUnknown::Elevator => 0.0,
            TrimUnknown::Stabilizer => cond.stabilizer_units,
        },
    );
    // Scale of each unknown for the finite-difference steps and the residual weights.
    let steps = Vector3::new(1e-6, 1e-6, 1e-6);
    let mut iterations = 0;
    let mut r = evaluate(ac, &mass, cond, &z).residual;
    while iterations < 50 {
        if r.norm() < 1e-12 {
            break;
        }
        let mut j = Matrix3::zeros();
        for k in 0..3 {
            let mut zp = z;
            let mut zm = z;
            zp[k] += steps[k];
            zm[k] -= steps[k];
            let d = (evaluate(ac, &mass, cond, &zp).residual
                - evaluate(ac, &mass, cond, &zm).residual)
                / (2.0 * steps[k]);
            j.set_column(k, &d);
        }
        let Some(dz) = j.lu().solve(&(-r)) else { break };
        // Damped step: never move α by more than 0.1 rad at once.
        let scale = (0.1 / dz[0].abs().max(1e-300)).min(1.0);
        z += dz * scale;
        r = evaluate(ac, &mass, cond, &z).residual;
        iterations += 1;
    }
    let res = r.norm();
    if !res.is_finite() || res > 1e-8 {
        return Err(TrimError::NoConvergence {
            iterations,
            residual: res,
            airspeed_mps: cond.airspeed_mps,
            flight_path_angle_deg: cond.flight_path_angle_rad.to_degrees(),
        });
    }
    let e = evaluate(ac, &mass, cond, &z);
    let p = &ac.profile;
    let out_of_range = |what, value: f64, min: f64, max: f64| TrimError::OutOfRange {
        what,
        value,
        min,
        max,
        airspeed_mps: cond.airspeed_mps,
        flight_path_angle_deg: cond.flight_path_angle_rad.to_degrees(),
    };
    if z[1] < p.throttle_min || z[1] > p.throttle_max {
        return Err(out_of_range(
            "throttle",
            z[1],
            p.throttle_min,
            p.throttle_max,
        ));
    }
    let (elevator, stab) = match cond.unknown {
        TrimUnknown::Elevator => (z[2], cond.stabilizer_units),
        TrimUnknown::Stabilizer => (0.0, z[2]),
    };
    if elevator < p.elevator.min_rad || elevator > p.elevator.max_rad {
        return Err(out_of_range(
            "elevator_rad",
            elevator,
            p.elevator.min_rad,
            p.elevator.max_rad,
        ));
    }
    if stab < ac.stabilizer.min_units || stab > ac.stabilizer.max_units {
        return Err(out_of_range(
            "stabilizer_units",
            stab,
            ac.stabilizer.min_units,
            ac.stabilizer.max_units,
        ));
    }
    let atm = atmosphere::isa(cond.field_elevation_m + cond.height_m);
    let controls = Controls {
        throttle: z[1],
        elevator_rad: elevator,
        aileron_rad: 0.0,
        rudder_rad: 0.0,
    };
    Ok(TrimResult {
        airspeed_mps: cond.airspeed_mps,
        eas_mps: atmosphere::eas_from_tas_mps(cond.airspeed_mps, &atm),
        cas_mps: atmosphere::cas_from_tas_mps(cond.airspeed_mps, &atm),
        flight_path_angle_rad: cond.flight_path_angle_rad,
        alpha_rad: z[0],
        pitch_rad: z[0] + cond.flight_path_angle_rad,
        elevator_rad: elevator,
        stabilizer_units: stab,
        throttle: z[1],
        thrust_n: e.thrust_n,
        cl: e.cl,
        cd: e.cd,
        lift_to_drag: e.cl / e.cd,
        residuals: [e.residual[0], e.residual[1], e.residual[2]],
        iterations,
        actuators: ActuatorState {
            elevator_rad: elevator,
            aileron_rad: 0.0,
            rudder_rad: 0.0,
            throttle: z[1],
            engine: z[1],
        },
        controls,
    })
}

/// The trim state vector (inertial form, still air) at the origin, heading north.
pub fn trim_state(result: &TrimResult, height_m: f64) -> StateArray {
    let q = frames::ned_from_body(Euler {
        roll_rad: 0.0,
        pitch_rad: result.pitch_rad,
        yaw_rad: 0.0,
    });
    let v = Vector3::new(result.alpha_rad.cos(), 0.0, result.alpha_rad.sin()) * result.airspeed_mps;
    eom::pack(
        &Vector3::new(0.0, 0.0, -height_m),
        &v,
        &q,
        &Vector3::zeros(),
        result.alpha_rad,
    )
}

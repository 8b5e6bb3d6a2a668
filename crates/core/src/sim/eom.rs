//! 6-DOF rigid-body equations of motion over a flat, non-rotating Earth, with wind.
//!
//! State vector (all explicit, no hidden history):
//!
//! | index | quantity | frame, unit |
//! |---|---|---|
//! | 0..3 | position | NED, m |
//! | 3..6 | velocity (inertial form: over the ground; air-relative form: relative to the air mass) | body FRD, m/s |
//! | 6..10 | attitude quaternion `ned_from_body` (w, x, y, z) | – |
//! | 10..13 | angular velocity ω = (p, q, r) | body, rad/s |
//! | 13 | first-order-filtered α for the α̇ derivatives | rad |
//!
//! Two equivalent forms of the translational equations are implemented:
//!
//! * [`EomForm::AirRelative`] — the paper's body-axis equations for the velocity relative to
//!   the air mass V: `V̇ = F/m + g_B − ω × (V + W_B) − Ẇ_B`, where `W_B` is the wind in body
//!   axes and `Ẇ_B = d(W_B)/dt = C_BN·Ẇ_N − ω × W_B`, with `Ẇ_N = J·ṗ + ∂W/∂t` the total rate of
//!   the wind along the flight path (J the wind's spatial Jacobian); the navigation equation is
//!   `ṗ = C_NB·V + W_N`. It needs the wind gradient at every RK4 stage.
//! * [`EomForm::Inertial`] (default) — integrates the velocity over the ground `v_B`:
//!   `v̇_B = F/m + g_B − ω × v_B`, `ṗ = C_NB·v_B`, with the wind entering only through air data
//!   (`V = v_B − W_B`), as JSBSim does. It needs one wind evaluation per stage. Substituting
//!   `V = v_B − W_B` into the paper's form gives exactly this one; a test integrates both on a
//!   downburst and compares.
//!
//! Rotational equations with the full inertia tensor including Ixz: `ω̇ = I⁻¹(M − ω × Iω)`
//! (the paper's Γ = IxIz − Ixz² expansion). Attitude: `q̇ = ½ q ⊗ (0, ω)`.

use super::actuators::ActuatorState;
use super::aero::{self, AirData, Coefficients, SurfacePositions};
use super::aircraft::Aircraft;
use super::atmosphere::{self, Atmosphere};
use crate::wind::WindField;
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

use serde::{Deserialize, Serialize};

/// Length of the state vector.
pub const N_STATE: usize = 14;
/// The integrated state.
pub type StateArray = [f64; N_STATE];

/// Which form of the translational equations is integrated (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EomForm {
    /// Velocity over the ground; wind only through air data. One wind evaluation per stage.
    #[default]
    Inertial,
    /// The paper's air-relative form with the wind-rate term Ẇ (needs the wind gradient).
    AirRelative,
}

/// Switches for test configurations (ballistic flight, unpowered glide).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ForceSwitches {
    /// Include aerodynamic forces and moments.
    pub aero: bool,
    /// Include thrust.
    pub thrust: bool,
}

impl Default for ForceSwitches {
    fn default() -> Self {
        Self {
            aero: true,
            thrust: true,
        }
    }
}

/// Inverse inertia and inertia, body FRD, precomputed.
#[derive(Debug, Clone, Copy)]
pub struct MassProperties {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Inertia tensor, kg m².
    pub inertia_kgm2: Matrix3<f64>,
    /// Its inverse.
    pub inertia_inv: Matrix3<f64>,
}

impl MassProperties {
    /// From the aircraft (Ixz enters with a minus sign off the diagonal, FRD).
    pub fn of(ac: &Aircraft) -> Self {
        let i = Matrix3::new(
            ac.ixx_kgm2,
            0.0,
            -ac.ixz_kgm2, //
            0.0,
            ac.iyy_kgm2,
            0.0, //
            -ac.ixz_kgm2,
            0.0,
            ac.izz_kgm2,
        );
        let inv = i
            .try_inverse()
            .expect("validated positive-definite inertia");
        Self {
            mass_kg: ac.mass_kg,
            inertia_kgm2: i,
            inertia_inv: inv,
        }
    }
}

/// Everything the derivative needs besides the state and the wind.
#[derive(Debug, Clone, Copy)]
pub struct DerivContext<'a> {
    /// Aircraft data.
    pub aircraft: &'a Aircraft,
    /// Mass properties.
    pub mass: &'a MassProperties,
    /// Actuator and engine state (held over the step).
    pub actuators: &'a ActuatorState,
    /// Stabiliser incidence, rad.
    pub stabilizer_rad: f64,
    /// Runway (terrain) elevation above MSL, m, for the atmosphere.
    pub field_elevation_m: f64,
    /// Gravity, m/s².
    pub gravity_mps2: f64,
    /// Translational equation form.
    pub form: EomForm,
    /// Force switches.
    pub forces: ForceSwitches,
    /// The landing gear on the runway (a take-off run; `None` in the air).
    pub gear: Option<&'a super::gear::GearModel>,
}

/// Intermediate quantities of one derivative evaluation (for recording and checks).
#[derive(Debug, Clone, Copy, Default)]
pub struct Aux {
    /// Wind at the point, NED, m/s.
    pub wind_ned_mps: Vector3<f64>,
    /// Air-relative velocity, body, m/s.
    pub air_velocity_body_mps: Vector3<f64>,
    /// Ground velocity, NED, m/s.
    pub velocity_ned_mps: Vector3<f64>,
    /// Air data.
    pub air: AirData,
    /// Filtered-α rate used by the α̇ derivatives, rad/s.
    pub alpha_dot_radps: f64,
    /// Aerodynamic coefficients.
    pub coefficients: Coefficients,
    /// Aerodynamic force, body, N.
    pub aero_force_body_n: Vector3<f64>,
    /// Thrust, N (along body x).
    pub thrust_n: f64,
    /// Total external non-gravitational force, body, N (specific force × mass).
    pub force_body_n: Vector3<f64>,
    /// Total moment about the CG, body, N m.
    pub moment_body_nm: Vector3<f64>,
    /// The gear's share of the force and moment (zero without a gear on the runway).
    pub gear: super::gear::GearForces,
}

/// The unit attitude quaternion of a state (normalised; RK4 stages are slightly off unit).
#[inline]
pub fn attitude(x: &StateArray) -> UnitQuaternion<f64> {
    UnitQuaternion::new_normalize(Quaternion::new(x[6], x[7], x[8], x[9]))
}

/// Position, NED, m.
#[inline]
pub fn position(x: &StateArray) -> Vector3<f64> {
    Vector3::new(x[0], x[1], x[2])
}

/// Integrated velocity, body, m/s (ground-relative or air-relative depending on the form).
#[inline]
pub fn velocity(x: &StateArray) -> Vector3<f64> {
    Vector3::new(x[3], x[4], x[5])
}

/// Angular velocity, body, rad/s.
#[inline]
pub fn omega(x: &StateArray) -> Vector3<f64> {
    Vector3::new(x[10], x[11], x[12])
}

/// Assemble a state array.
pub fn pack(
    position_ned_m: &Vector3<f64>,
    velocity_body_mps: &Vector3<f64>,
    ned_from_body: &UnitQuaternion<f64>,
    omega_body_radps: &Vector3<f64>,
    alpha_filtered_rad: f64,
) -> StateArray {
    let q = ned_from_body.quaternion();
    [
        position_ned_m.x,
        position_ned_m.y,
        position_ned_m.z,
        velocity_body_mps.x,
        velocity_body_mps.y,
        velocity_body_mps.z,
        q.w,
        q.i,
        q.j,
        q.k,
        omega_body_radps.x,
        omega_body_radps.y,
        omega_body_radps.z,
        alpha_filtered_rad,
    ]
}

/// The atmosphere at a state's position.
#[inline]
pub fn atmosphere_at(ctx: &DerivContext, x: &StateArray) -> Atmosphere {
    atmosphere::isa(ctx.field_elevation_m - x[2])
}

/// State derivative and intermediate quantities at `(t_s, x)`.
#[inline]
pub fn derivative(
    ctx: &DerivContext,
    wind: &dyn WindField,
    t_s: f64,
    x: &StateArray,
) -> (StateArray, Aux) {
    let ac = ctx.aircraft;
    let p_ned = position(x);
    let v_int = velocity(x);
    let w = omega(x);
    // One rotation matrix per evaluation (cheaper than three quaternion rotations).
    let ned_from_body = attitude(x).to_rotation_matrix().into_inner();
    let body_from_ned = ned_from_body.transpose();
    let wind_ned = wind.wind_ned_mps(&p_ned, t_s);
    let wind_body = body_from_ned * wind_ned;
    let (v_air_b, v_ned) = match ctx.form {
        EomForm::Inertial => (v_int - wind_body, ned_from_body * v_int),
        EomForm::AirRelative => (v_int, ned_from_body * v_int + wind_ned),
    };
    let atm = atmosphere_at(ctx, x);
    let air = aero::air_data(&v_air_b, &atm);
    let tau = ac.aero.alpha_dot_filter_time_constant_s;
    let alpha_dot = (air.alpha_rad - x[13]) / tau;
    let surfaces = SurfacePositions {
        elevator_rad: ctx.actuators.elevator_rad,
        aileron_rad: ctx.actuators.aileron_rad,
        rudder_rad: ctx.actuators.rudder_rad,
        stabilizer_rad: ctx.stabilizer_rad,
    };
    let mut aux = Aux {
        wind_ned_mps: wind_ned,
        air_velocity_body_mps: v_air_b,
        velocity_ned_mps: v_ned,
        air,
        alpha_dot_radps: alpha_dot,
        ..Default::default()
    };
    let mut force = Vector3::zeros();
    let mut moment = Vector3::zeros();
    if ctx.forces.aero {
        let c = aero::coefficients(ac, &air, &w, alpha_dot, &surfaces);
        let (f, m) = aero::forces_moments(ac, &air, &c);
        aux.coefficients = c;
        aux.aero_force_body_n = f;
        force += f;
        moment += m;
    }
    if ctx.forces.thrust {
        let t = ctx
            .actuators
            .thrust_from_max_n(ac, ac.max_thrust_ln_sigma_n(air.ln_sigma, air.mach));
        aux.thrust_n = t;
        force.x += t;
        moment.y += t * ac.thrust_line_below_cg_m;
    }
    if let Some(gear) = ctx.gear {
        let g = gear.forces(&p_ned, &v_ned, &w, &ned_from_body);
        force += g.force_body_n;
        moment += g.moment_body_nm;
        aux.gear = g;
    }
    aux.force_body_n = force;
    aux.moment_body_nm = moment;

    let g_body = body_from_ned.column(2) * ctx.gravity_mps2;
    let accel = force / ctx.mass.mass_kg + g_body;
    let v_dot = match ctx.form {
        EomForm::Inertial => accel - w.cross(&v_int),
        EomForm::AirRelative => {
            // The paper's form: V̇ = F/m + g − ω×(V + W_B) − Ẇ_B, Ẇ_B = C_BN Ẇ_N − ω×W_B.
            let wind_rate_ned = wind.wind_rate_along_path_ned_mps2(&p_ned, &v_ned, t_s);
            let wind_rate_body = body_from_ned * wind_rate_ned - w.cross(&wind_body);
            accel - w.cross(&(v_int + wind_body)) - wind_rate_body
        }
    };
    let iw = ctx.mass.inertia_kgm2 * w;
    let w_dot = ctx.mass.inertia_inv * (moment - w.cross(&iw));
    let (qw, qx, qy, qz) = (x[6], x[7], x[8], x[9]);
    let (pr, qr, rr) = (w.x, w.y, w.z);
    let dx = [
        v_ned.x,
        v_ned.y,
        v_ned.z,
        v_dot.x,
        v_dot.y,
        v_dot.z,
        -0.5 * (qx * pr + qy * qr + qz * rr),
        0.5 * (qw * pr + qy * rr - qz * qr),
        0.5 * (qw * qr + qz * pr - qx * rr),
        0.5 * (qw * rr + qx * qr - qy * pr),
        w_dot.x,
        w_dot.y,
        w_dot.z,
        alpha_dot,
    ];
    (dx, aux)
}

/// One classical RK4 step of length `dt_s`. Returns the new state and the first stage's
/// intermediate quantities (those of the state at the start of the step).
#[inline]
pub fn rk4_step(
    ctx: &DerivContext,
    wind: &dyn WindField,
    t_s: f64,
    x: &StateArray,
    dt_s: f64,
) -> (StateArray, Aux) {
    let (k1, aux) = derivative(ctx, wind, t_s, x);
    let mut tmp = [0.0; N_STATE];
    for i in 0..N_STATE {
        tmp[i] = x[i] + 0.5 * dt_s * k1[i];
    }
    let (k2, _) = derivative(ctx, wind, t_s + 0.5 * dt_s, &tmp);
    for i in 0..N_STATE {
        tmp[i] = x[i] + 0.5 * dt_s * k2[i];
    }
    let (k3, _) = derivative(ctx, wind, t_s + 0.5 * dt_s, &tmp);
    for i in 0..N_STATE {
        tmp[i] = x[i] + dt_s * k3[i];
    }
    let (k4, _) = derivative(ctx, wind, t_s + dt_s, &tmp);
    let mut out = [0.0; N_STATE];
    for i in 0..N_STATE {
        out[i] = x[i] + dt_s / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    (out, aux)
}

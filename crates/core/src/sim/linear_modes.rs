//! Numerical linearisation about a trim point and the classic modes (phugoid, short period,
//! Dutch roll, roll subsidence, spiral).
//!
//! The full nonlinear derivative is differentiated by central differences in Euler-angle
//! coordinates x = (u, v, w, p, q, r, φ, θ, ψ, h, α_f); the longitudinal block (u, w, q, θ, α_f)
//! and the lateral block (v, p, r, φ) are decoupled in straight symmetric flight, and their
//! eigenvalues are classified by magnitude and type.

use super::actuators::ActuatorState;
use super::aircraft::Aircraft;
use super::eom::{self, DerivContext, EomForm, ForceSwitches, MassProperties};
use super::trim::TrimResult;
use crate::frames::{self, Euler};
use crate::wind::Calm;
use nalgebra::{Complex, DMatrix, Vector3};
use serde::{Deserialize, Serialize};

/// One linear mode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Mode {
    /// Real part of the eigenvalue, 1/s.
    pub eigenvalue_re: f64,
    /// Imaginary part (≥ 0; the conjugate is implied), rad/s.
    pub eigenvalue_im: f64,
    /// Undamped natural frequency |λ|, rad/s.
    pub natural_frequency_radps: f64,
    /// Damping ratio −Re λ / |λ|.
    pub damping_ratio: f64,
    /// Damped period 2π/Im λ, s (oscillatory modes only).
    pub period_s: Option<f64>,
    /// Time constant −1/λ, s (real modes only; negative for a divergent mode).
    pub time_constant_s: Option<f64>,
}

impl Mode {
    fn from(l: Complex<f64>) -> Self {
        let wn = l.norm();
        let osc = l.im.abs() > 1e-9;
        Self {
            eigenvalue_re: l.re,
            eigenvalue_im: l.im.abs(),
            natural_frequency_radps: wn,
            damping_ratio: if wn > 0.0 { -l.re / wn } else { 0.0 },
            period_s: osc.then(|| std::f64::consts::TAU / l.im.abs()),
            time_constant_s: (!osc && l.re != 0.0).then(|| -1.0 / l.re),
        }
    }
}

/// The classic modes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Modes {
    /// Short period.
    pub short_period: Mode,
    /// Phugoid.
    pub phugoid: Mode,
    /// Dutch roll.
    pub dutch_roll: Mode,
    /// Roll subsidence.
    pub roll_subsidence: Mode,
    /// Spiral.
    pub spiral: Mode,
    /// Remaining longitudinal eigenvalue(s) (the α̇-filter pole), (re, im).
    pub other_longitudinal: Vec<(f64, f64)>,
    /// Longitudinal system matrix, rows/cols (u, w, q, θ, α_f).
    pub a_longitudinal: Vec<Vec<f64>>,
    /// Lateral system matrix, rows/cols (v, p, r, φ).
    pub a_lateral: Vec<Vec<f64>>,
}

/// Modes could not be classified.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum ModesError {
    /// The eigenvalues do not have the classic structure.
    #[error("cannot classify the {block} modes: eigenvalues {eigenvalues}")]
    Unclassifiable {
        /// Which block.
        block: &'static str,
        /// The eigenvalues found.
        eigenvalues: String,
    },
}

const N_LIN: usize = 11;

fn f_lin(
    ac: &Aircraft,
    mass: &MassProperties,
    act: &ActuatorState,
    stab_rad: f64,
    field_m: f64,
    x: &[f64; N_LIN],
) -> [f64; N_LIN] {
    let q = frames::ned_from_body(Euler {
        roll_rad: x[6],
        pitch_rad: x[7],
        yaw_rad: x[8],
    });
    let state = eom::pack(
        &Vector3::new(0.0, 0.0, -x[9]),
        &Vector3::new(x[0], x[1], x[2]),
        &q,
        &Vector3::new(x[3], x[4], x[5]),
        x[10],
    );
    let ctx = DerivContext {
        aircraft: ac,
        mass,
        actuators: act,
        stabilizer_rad: stab_rad,
        field_elevation_m: field_m,
        gravity_mps2: crate::units::G0_MPS2,
        form: EomForm::Inertial,
        forces: ForceSwitches::default(),
        gear: None,
    };
    let (dx, _) = eom::derivative(&ctx, &Calm, 0.0, &state);
    let (phi, theta) = (x[6], x[7]);
    let (p, qr, r) = (x[3], x[4], x[5]);
    let phi_dot = p + theta.tan() * (qr * phi.sin() + r * phi.cos());
    let theta_dot = qr * phi.cos() - r * phi.sin();
    let psi_dot = (qr * phi.sin() + r * phi.cos()) / theta.cos();
    [
        dx[3], dx[4], dx[5], dx[10], dx[11], dx[12], phi_dot, theta_dot, psi_dot, -dx[2], dx[13],
    ]
}

/// Linearise about a trim (still air) and classify the modes.
///
/// # Errors
/// [`ModesError::Unclassifiable`] if a block does not show the classic eigenvalue structure.
pub fn modes(
    ac: &Aircraft,
    trim: &TrimResult,
    height_m: f64,
    field_elevation_m: f64,
) -> Result<Modes, ModesError> {
    let mass = MassProperties::of(ac);
    let stab_rad = ac.stabilizer_rad(trim.stabilizer_units);
    let x0 = [
        trim.airspeed_mps * trim.alpha_rad.cos(),
        0.0,
        trim.airspeed_mps * trim.alpha_rad.sin(),
        0.0,
        0.0,
        0.0,
        0.0,
        trim.pitch_rad,
        0.0,
        height_m,
        trim.alpha_rad,
    ];
    let steps = [
        1e-4, 1e-4, 1e-4, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6, 1e-3, 1e-6,
    ];
    let mut a = DMatrix::<f64>::zeros(N_LIN, N_LIN);
    for j in 0..N_LIN {
        let mut xp = x0;
        let mut xm = x0;
        xp[j] += steps[j];
        xm[j] -= steps[j];
        let fp = f_lin(ac, &mass, &trim.actuators, stab_rad, field_elevation_m, &xp);
        let fm = f_lin(ac, &mass, &trim.actuators, stab_rad, field_elevation_m, &xm);
        for i in 0..N_LIN {
            a[(i, j)] = (fp[i] - fm[i]) / (2.0 * steps[j]);
        }
    }
    let lon_idx = [0usize, 2, 4, 7, 10];
    let lat_idx = [1usize, 3, 5, 6];
    let sub = |idx: &[usize]| DMatrix::from_fn(idx.len(), idx.len(), |i, j| a[(idx[i], idx[j])]);
    let a_lon = sub(&lon_idx);
    let a_lat = sub(&lat_idx);
    let fmt = |v: &[Complex<f64>]| {
        v.iter()
            .map(|c| format!("{:.4}{:+.4}i", c.re, c.im))
            .collect::<Vec<_>>()
            .join(", ")
    };

    let lon: Vec<Complex<f64>> = a_lon
        .clone()
        .complex_eigenvalues()
        .iter()
        .copied()
        .collect();
    let mut pairs: Vec<Complex<f64>> = lon.iter().copied().filter(|c| c.im > 1e-9).collect();
    pairs.sort_by(|x, y| y.norm().total_cmp(&x.norm()));
    if pairs.len() != 2 {
        return Err(ModesError::Unclassifiable {
            block: "longitudinal",
            eigenvalues: fmt(&lon),
        });
    }
    let other_longitudinal = lon
        .iter()
        .filter(|c| c.im.abs() <= 1e-9)
        .map(|c| (c.re, c.im))
        .collect();

    let lat: Vec<Complex<f64>> = a_lat
        .clone()
        .complex_eigenvalues()
        .iter()
        .copied()
        .collect();
    let dutch: Vec<Complex<f64>> = lat.iter().copied().filter(|c| c.im > 1e-9).collect();
    let mut reals: Vec<Complex<f64>> = lat.iter().copied().filter(|c| c.im.abs() <= 1e-9).collect();
    if dutch.len() != 1 || reals.len() != 2 {
        return Err(ModesError::Unclassifiable {
            block: "lateral",
            eigenvalues: fmt(&lat),
        });
    }
    reals.sort_by(|x, y| x.re.total_cmp(&y.re));
    let rows = |m: &DMatrix<f64>| {
        (0..m.nrows())
            .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
            .collect()
    };
    Ok(Modes {
        short_period: Mode::from(pairs[0]),
        phugoid: Mode::from(pairs[1]),
        dutch_roll: Mode::from(dutch[0]),
        roll_subsidence: Mode::from(reals[0]),
        spiral: Mode::from(reals[1]),
        other_longitudinal,
        a_longitudinal: rows(&a_lon),
        a_lateral: rows(&a_lat),
    })
}

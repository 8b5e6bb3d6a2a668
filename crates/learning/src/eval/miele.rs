//! The Miele/Bulirsch abort-landing benchmark: a 2-D point-mass Boeing 727 in Miele's windshear.
//!
//! Source: docs/algorithms.md#miele-guidance-benchmark (Miele, Wang, Tzeng & Melvin, JOTA 55(2), 1987;
//! Bulirsch, Montrone & Pesch, JOTA 70, 1991; the constants as Betts and ICLOCS2
//! `WindshearGoAround` use them). The parameters live in `scenarios/benchmarks/miele-abort-landing.toml`
//! (its own strict format, not the 6-DOF scenario format; an embedded copy is
//! [`MieleBenchmark::embedded`]).
//!
//! # Units
//! The model is defined in US units and is computed in them: ft, s, lbf, slug, rad. Results also
//! carry SI-suffixed copies (`min_altitude_m`).
//!
//! # Model
//! Wind (k the intensity, h* = 1000 ft):
//! ```text
//! W_x = k A(x),   W_h = k (h/h*) B(x)
//! A = −50 + a x³ + b x⁴ (0 ≤ x ≤ 500);  (x − 2300)/40 (500 < x ≤ 4100);
//!     50 − a u³ − b u⁴ (4100 < x ≤ 4600, u = 4600 − x);  50 (x > 4600)
//! B = d x³ + e x⁴ (0 ≤ x ≤ 500);  −51 exp(−c (x − 2300)⁴) (500 < x ≤ 4100);
//!     d u³ + e u⁴ (4100 < x ≤ 4600);  0 (x > 4600)
//! ```
//! and, for x < 0, the values at x = 0 (A = −50, B = 0, zero slope). The piecewise breakpoints
//! and the amplitudes 50, 1/40 and 51 are the model's shape and are fixed here; `k`, `h*` and
//! `a…e` come from the file.
//!
//! Equations of motion (V airspeed, γ air-relative path inclination, α angle of attack,
//! δ thrust inclination):
//! ```text
//! ẋ = V cos γ + W_x                 ḣ = V sin γ + W_h
//! V̇ = T/m cos(α+δ) − D/m − g sin γ − (Ẇ_x cos γ + Ẇ_h sin γ)
//! V γ̇ = T/m sin(α+δ) + L/m − g cos γ + (Ẇ_x sin γ − Ẇ_h cos γ)
//! ```
//! with `T = β(t)(A0 + A1 V + A2 V²)`, `β = min(1, β0 + β̇ t)`, `D, L = ½ρV²S C_D, C_L`,
//! `C_D = B0 + B1 α + B2 α²`, `C_L = C0 + C1 α (+ C2 (α − α*)² for α > α*)`, `m = W/g`.
//! The wind rates are the **analytic** total derivatives along the path:
//! `Ẇ_x = k A'(x) ẋ`, `Ẇ_h = k (h/h*) B'(x) ẋ + k B(x)/h* · ḣ` (not the 1-s forward difference
//! of ICLOCS' simulation file).
//!
//! Integration: classical RK4 with the file's fixed step (adjusted down to divide the duration
//! exactly); the minimum altitude is taken over the step end points (and t = 0). Nothing stops
//! at the ground: the reference holds of α reach negative minimum altitudes, so the integration
//! continues below h = 0.
//!
//! # Angle-of-attack laws ([`AlphaLaw`])
//! * [`AlphaLaw::Schedule`]: piecewise-linear α knots. Before flying, the knots are made
//!   feasible in time order: each knot is moved to within `α̇_max Δt` of the previous (feasible)
//!   knot, then clipped to `α ≤ α_max`. Between knots α is linear, so the rate limit holds
//!   everywhere; RK4 stages evaluate α(t) exactly.
//! * [`AlphaLaw::Hold`]: α driven from α0 to a target at the rate limit (clipped to α_max),
//!   then held. This is what reproduces the reference holds: α = α0 → −49.8 ft, α = α_max
//!   (reached after (α_max − α0)/α̇_max = 3.28 s) → −175.7 ft; an instant jump to α_max would
//!   give −141.2 ft.
//! * [`AlphaLaw::ConstantPitch`]: θ = α + γ held at θ_target by a rate-limited tracker, see
//!   [`AlphaLaw::ConstantPitch`]; it reproduces the reference table (10/12/15/17/20° →
//!   317.6/366.8/404.92/372.79/291.71 ft against 317.6/366.8/404.9/372.8/291.6).
//!
//! # The optimal max–min altitude
//! [`optimal_abort`] maximizes the minimum altitude over an α schedule with `intervals` equal
//! intervals (default 40, 1 s each; the reference used 80). The decision variables are the
//! normalised rates `r_i ∈ [−1, 1]` of the intervals: `α_0 = α0` (the initial state) and
//! `α_{i+1} = min(α_max, α_i + r_i α̇_max Δt)`, so every point of the box is a feasible schedule.
//! The optimizer is the seeded CMA-ES of [`super::optimize`] from `r = 0` (hold α0) with
//! σ0 = 0.3 of the box; no local polish is needed. Inside the search the flights use a 0.05 s
//! RK4 step (`search_step_s`; the knots fall on step boundaries, and the optimum re-flown at
//! 0.01 s differs by < 0.01 ft); the reported optimum is re-flown with the file's step.
//!
//! The reference terminal condition γ(40 s) = 0.12969 rad is by default a soft penalty,
//! objective `min h − 1000 ft/rad · |γ(40 s) − γ_f|` ([`TerminalCondition`]); the optimum meets
//! it to ~1e-4 rad at no visible cost, since the minimum occurs well before 40 s. With the
//! default options (20 000 evaluations, seed 1) the optimum is 499.9 ft in ~3 s on 2 cores;
//! 60 000 evaluations give 501.7 ft (reference 502.2 ft).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use shearguard_core::units::ft_to_m;
use shearguard_guidance::optimize::{OptimizeOptions, maximize};

/// The benchmark file shipped with the crate.
pub const MIELE_TOML: &str =
    include_str!("../../../../scenarios/benchmarks/miele-abort-landing.toml");
/// The name of the embedded benchmark file.
pub const MIELE_FILE: &str = "scenarios/benchmarks/miele-abort-landing.toml";

/// An error loading or validating a benchmark file; always names the file, range errors name
/// the field as `section.key`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MieleError {
    /// The file could not be read.
    #[error("{path}: cannot read Miele benchmark file: {cause}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        cause: std::io::Error,
    },
    /// The TOML is malformed, a key is unknown or missing, or a value has the wrong type.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// toml's message (it names the key and line).
        message: String,
    },
    /// A value is out of its range.
    #[error("{path}: field `{field}` = {value}: {reason}")]
    Range {
        /// The file.
        path: PathBuf,
        /// `section.key`.
        field: String,
        /// The offending value.
        value: f64,
        /// What the range is.
        reason: String,
    },
}

/// `[shear]`: Miele's windshear (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MieleShear {
    /// Intensity k (1 = ΔW_x of 100 ft/s).
    pub k: f64,
    /// Reference height h*, ft.
    pub h_star_ft: f64,
    /// A-polynomial cubic coefficient, ft/s per ft³.
    pub a: f64,
    /// A-polynomial quartic coefficient, ft/s per ft⁴.
    pub b: f64,
    /// Downdraft Gaussian-quartic coefficient c, ft⁻⁴.
    pub c: f64,
    /// B-polynomial cubic coefficient.
    pub d: f64,
    /// B-polynomial quartic coefficient.
    pub e: f64,
}

/// `[airplane]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AirplaneSection {
    /// Weight mg, lbf.
    pub weight_lbf: f64,
    /// Gravity g, ft/s².
    pub g_ftps2: f64,
    /// Wing area S, ft².
    pub wing_area_ft2: f64,
    /// Air density ρ, slug/ft³.
    pub rho_slugpft3: f64,
    /// Thrust inclination δ to the zero-α line, deg.
    pub thrust_inclination_deg: f64,
}

/// `[thrust]`: `T = β(t)(a0 + a1 V + a2 V²)`, `β = min(1, beta0 + beta_rate t)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThrustSection {
    /// lbf.
    pub a0_lbf: f64,
    /// lbf per ft/s.
    pub a1_lbf_s_per_ft: f64,
    /// lbf per (ft/s)².
    pub a2_lbf_s2_per_ft2: f64,
    /// Power setting at t = 0.
    pub beta0: f64,
    /// Power-setting ramp rate, 1/s.
    pub beta_rate_per_s: f64,
}

/// `[aero]`: `C_D = cd0 + cd1 α + cd2 α²`, `C_L = cl0 + cl1 α (+ cl2 (α − α*)² above α*)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct AeroSection {
    pub cd0: f64,
    pub cd1: f64,
    pub cd2: f64,
    pub cl0: f64,
    pub cl1: f64,
    pub cl2: f64,
    /// α*, deg.
    pub alpha_star_deg: f64,
}

/// `[limits]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitsSection {
    /// α_max, rad.
    pub alpha_max_rad: f64,
    /// |α̇|_max, deg/s.
    pub alpha_rate_max_degps: f64,
}

/// `[initial]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSection {
    /// Horizontal distance, ft.
    pub x_ft: f64,
    /// Altitude, ft.
    pub h_ft: f64,
    /// Airspeed, ft/s.
    pub v_ftps: f64,
    /// Air-relative path inclination, rad.
    pub gamma_rad: f64,
    /// Angle of attack, rad.
    pub alpha_rad: f64,
}

/// `[simulation]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationSection {
    /// Duration, s.
    pub duration_s: f64,
    /// RK4 step, s.
    pub step_s: f64,
}

/// `[terminal]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TerminalSection {
    /// The reference terminal path inclination γ(t_f), rad.
    pub gamma_rad: f64,
}

/// `[reference]`: the published results (docs/algorithms.md#miele-guidance-benchmark), ft.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceSection {
    /// Optimal max–min altitude, ft.
    pub optimal_min_altitude_ft: f64,
    /// Hold α = α0, ft.
    pub alpha0_hold_min_altitude_ft: f64,
    /// Hold α = α_max, ft.
    pub alpha_max_hold_min_altitude_ft: f64,
    /// Constant-pitch targets, deg.
    pub constant_pitch_deg: Vec<f64>,
    /// Their minimum altitudes, ft (same length).
    pub constant_pitch_min_altitude_ft: Vec<f64>,
}

/// The raw, serde-facing file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct MieleFile {
    pub shear: MieleShear,
    pub airplane: AirplaneSection,
    pub thrust: ThrustSection,
    pub aero: AeroSection,
    pub limits: LimitsSection,
    pub initial: InitialSection,
    pub simulation: SimulationSection,
    pub terminal: TerminalSection,
    pub reference: ReferenceSection,
}

/// The validated benchmark (ft, s, slug, rad).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MieleBenchmark {
    /// Where it was loaded from (for messages and reports).
    pub file: String,
    /// The windshear.
    pub shear: MieleShear,
    /// Thrust law.
    pub thrust: ThrustSection,
    /// Aerodynamic coefficients (α* in degrees as in the file; see `alpha_star_rad`).
    pub aero: AeroSection,
    /// α*, rad.
    pub alpha_star_rad: f64,
    /// Mass, slug.
    pub mass_slug: f64,
    /// g, ft/s².
    pub g_ftps2: f64,
    /// S, ft².
    pub wing_area_ft2: f64,
    /// ρ, slug/ft³.
    pub rho_slugpft3: f64,
    /// δ, rad.
    pub thrust_inclination_rad: f64,
    /// α_max, rad.
    pub alpha_max_rad: f64,
    /// |α̇|_max, rad/s.
    pub alpha_rate_max_radps: f64,
    /// Initial state.
    pub initial: MieleState,
    /// Initial α, rad.
    pub alpha0_rad: f64,
    /// Duration, s.
    pub duration_s: f64,
    /// Number of RK4 steps (`duration / step`, rounded up).
    pub steps: usize,
    /// Reference terminal γ, rad.
    pub terminal_gamma_rad: f64,
    /// Published results.
    pub reference: ReferenceSection,
}

/// The point-mass state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MieleState {
    /// Horizontal distance, ft.
    pub x_ft: f64,
    /// Altitude, ft.
    pub h_ft: f64,
    /// Airspeed, ft/s.
    pub v_ftps: f64,
    /// Air-relative path inclination, rad.
    pub gamma_rad: f64,
}

impl MieleState {
    fn axpy(&self, k: f64, d: &MieleState) -> MieleState {
        MieleState {
            x_ft: self.x_ft + k * d.x_ft,
            h_ft: self.h_ft + k * d.h_ft,
            v_ftps: self.v_ftps + k * d.v_ftps,
            gamma_rad: self.gamma_rad + k * d.gamma_rad,
        }
    }
}

/// The wind and its partial derivatives at a point (ft/s and 1/s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MieleWind {
    /// Horizontal wind W_x (positive = tailwind, along +x), ft/s.
    pub wx_ftps: f64,
    /// Vertical wind W_h (positive = up), ft/s.
    pub wh_ftps: f64,
    /// ∂W_x/∂x, 1/s.
    pub dwx_dx: f64,
    /// ∂W_h/∂x, 1/s.
    pub dwh_dx: f64,
    /// ∂W_h/∂h, 1/s.
    pub dwh_dh: f64,
}

/// Breakpoints of Miele's shear, ft.
const X1: f64 = 500.0;
const X_MID: f64 = 2300.0;
const X2: f64 = 4100.0;
const X3: f64 = 4600.0;

impl MieleShear {
    /// `(A(x), dA/dx)`, ft/s and 1/s (k = 1 shape).
    pub fn a_shape(&self, x: f64) -> (f64, f64) {
        let (a, b) = (self.a, self.b);
        if x <= 0.0 {
            (-50.0, 0.0)
        } else if x <= X1 {
            (
                -50.0 + a * x.powi(3) + b * x.powi(4),
                3.0 * a * x * x + 4.0 * b * x.powi(3),
            )
        } else if x <= X2 {
            ((x - X_MID) / 40.0, 1.0 / 40.0)
        } else if x <= X3 {
            let u = X3 - x;
            (
                50.0 - a * u.powi(3) - b * u.powi(4),
                3.0 * a * u * u + 4.0 * b * u.powi(3),
            )
        } else {
            (50.0, 0.0)
        }
    }

    /// `(B(x), dB/dx)`, ft/s and 1/s (k = 1 shape).
    pub fn b_shape(&self, x: f64) -> (f64, f64) {
        let (c, d, e) = (self.c, self.d, self.e);
        if x <= 0.0 {
            (0.0, 0.0)
        } else if x <= X1 {
            (
                d * x.powi(3) + e * x.powi(4),
                3.0 * d * x * x + 4.0 * e * x.powi(3),
            )
        } else if x <= X2 {
            let s = x - X_MID;
            let bv = -51.0 * (-c * s.powi(4)).exp();
            (bv, bv * (-4.0 * c * s.powi(3)))
        } else if x <= X3 {
            let u = X3 - x;
            (
                d * u.powi(3) + e * u.powi(4),
                -(3.0 * d * u * u + 4.0 * e * u.powi(3)),
            )
        } else {
            (0.0, 0.0)
        }
    }

    /// The wind and its partials at `(x_ft, h_ft)`.
    pub fn wind(&self, x_ft: f64, h_ft: f64) -> MieleWind {
        let (a, da) = self.a_shape(x_ft);
        let (b, db) = self.b_shape(x_ft);
        let hr = h_ft / self.h_star_ft;
        MieleWind {
            wx_ftps: self.k * a,
            wh_ftps: self.k * hr * b,
            dwx_dx: self.k * da,
            dwh_dx: self.k * hr * db,
            dwh_dh: self.k * b / self.h_star_ft,
        }
    }
}

/// A piecewise-linear α schedule: knots `(t_s[i], alpha_rad[i])`, held constant outside.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AlphaSchedule {
    /// Knot times, s, strictly increasing.
    pub t_s: Vec<f64>,
    /// Knot values, rad.
    pub alpha_rad: Vec<f64>,
}

impl AlphaSchedule {
    /// Knots equally spaced over `[0, duration_s]` (`values.len() ≥ 2`).
    ///
    /// # Panics
    /// With fewer than two values or a non-positive duration.
    pub fn uniform(duration_s: f64, values: Vec<f64>) -> Self {
        assert!(values.len() >= 2 && duration_s > 0.0, "need ≥ 2 knots");
        let n = values.len() - 1;
        let t_s = (0..=n).map(|i| duration_s * i as f64 / n as f64).collect();
        Self {
            t_s,
            alpha_rad: values,
        }
    }

    /// α at `t_s` (linear between knots, constant outside).
    pub fn at(&self, t_s: f64) -> f64 {
        let t = &self.t_s;
        let a = &self.alpha_rad;
        if t_s <= t[0] {
            return a[0];
        }
        let last = t.len() - 1;
        if t_s >= t[last] {
            return a[last];
        }
        // First knot strictly after t_s.
        let j = t.partition_point(|&tk| tk <= t_s);
        let (t0, t1) = (t[j - 1], t[j]);
        a[j - 1] + (a[j] - a[j - 1]) * (t_s - t0) / (t1 - t0)
    }

    /// The feasible schedule: in time order each knot moved to within `rate · Δt` of the
    /// previous (already feasible) knot, then clipped to `≤ alpha_max`.
    pub fn limited(&self, alpha_max_rad: f64, rate_max_radps: f64) -> Self {
        let mut out = self.alpha_rad.clone();
        out[0] = out[0].min(alpha_max_rad);
        for i in 1..out.len() {
            let step = rate_max_radps * (self.t_s[i] - self.t_s[i - 1]);
            out[i] = out[i]
                .clamp(out[i - 1] - step, out[i - 1] + step)
                .min(alpha_max_rad);
        }
        Self {
            t_s: self.t_s.clone(),
            alpha_rad: out,
        }
    }

    fn validate(&self) -> bool {
        self.t_s.len() >= 2
            && self.t_s.len() == self.alpha_rad.len()
            && self.t_s.windows(2).all(|w| w[1] > w[0])
            && self
                .t_s
                .iter()
                .chain(&self.alpha_rad)
                .all(|v| v.is_finite())
    }
}

/// How α is chosen along the flight.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum AlphaLaw {
    /// α driven from α0 toward this value at the rate limit, clipped to α_max, then held (the
    /// same discrete tracker as [`AlphaLaw::ConstantPitch`] with a constant command).
    Hold {
        /// rad.
        alpha_rad: f64,
    },
    /// A piecewise-linear schedule, made feasible by [`AlphaSchedule::limited`] first.
    Schedule(AlphaSchedule),
    /// Constant pitch θ = α + γ = `theta_rad` (γ the air-relative path inclination, as in
    /// Miele's theta guidance). A discrete controller at the start of each RK4 step `k`:
    /// `α_cmd = θ − γ_k`, `α_{k+1} = min(α_max, α_k + clamp(α_cmd − α_k, ±α̇_max Δt))`, from
    /// `α_0 = α0`; within the step α ramps linearly from `α_k` to `α_{k+1}` (so α stays
    /// continuous and the rate limit holds exactly). The pitch is therefore reached after the
    /// rate-limited transition from α0 and then held whenever `θ − γ ≤ α_max`.
    ConstantPitch {
        /// rad.
        theta_rad: f64,
    },
}

/// One trajectory sample (at t = 0 and each step end).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MieleSample {
    /// s.
    pub t_s: f64,
    /// State.
    pub state: MieleState,
    /// α at this time, rad.
    pub alpha_rad: f64,
    /// W_x, ft/s.
    pub wx_ftps: f64,
    /// W_h, ft/s.
    pub wh_ftps: f64,
}

/// The outcome of one flight.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MieleRun {
    /// Minimum altitude over the flight, ft (negative = below ground; the integration goes on).
    pub min_altitude_ft: f64,
    /// The same, m.
    pub min_altitude_m: f64,
    /// When it occurred, s.
    pub t_min_s: f64,
    /// Minimum airspeed, ft/s.
    pub min_airspeed_ftps: f64,
    /// Maximum α flown, rad.
    pub max_alpha_rad: f64,
    /// The final state (γ(t_f) included).
    pub final_state: MieleState,
    /// The trajectory, if recorded.
    pub trajectory: Vec<MieleSample>,
}

fn range(path: &Path, field: &str, value: f64, ok: bool, reason: &str) -> Result<(), MieleError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(MieleError::Range {
            path: path.to_path_buf(),
            field: field.to_string(),
            value,
            reason: reason.to_string(),
        })
    }
}

impl MieleFile {
    /// Parse TOML text (strict). `path` is used in error messages only.
    ///
    /// # Errors
    /// [`MieleError::Parse`] naming the file (toml's message names the key and line).
    pub fn parse(text: &str, path: &Path) -> Result<Self, MieleError> {
        toml::from_str(text).map_err(|e| MieleError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
    }
}

impl MieleBenchmark {
    /// The embedded `scenarios/benchmarks/miele-abort-landing.toml`.
    ///
    /// # Panics
    /// Never for the shipped file (a test checks it).
    pub fn embedded() -> Self {
        Self::from_toml(MIELE_TOML, Path::new(MIELE_FILE)).expect("embedded Miele benchmark")
    }

    /// Load and validate a benchmark file.
    ///
    /// # Errors
    /// [`MieleError`] naming the file and the field.
    pub fn load(path: &Path) -> Result<Self, MieleError> {
        let text = std::fs::read_to_string(path).map_err(|source| MieleError::Io {
            path: path.to_path_buf(),
            cause: source,
        })?;
        Self::from_toml(&text, path)
    }

    /// Parse and validate TOML text; `path` names it in errors.
    ///
    /// # Errors
    /// [`MieleError`] naming the file and the field.
    pub fn from_toml(text: &str, path: &Path) -> Result<Self, MieleError> {
        Self::from_file(MieleFile::parse(text, path)?, path)
    }

    /// Validate a parsed file.
    ///
    /// # Errors
    /// [`MieleError::Range`] naming the field.
    pub fn from_file(f: MieleFile, path: &Path) -> Result<Self, MieleError> {
        let p = path;
        let s = &f.shear;
        range(p, "shear.k", s.k, s.k >= 0.0, "must be ≥ 0")?;
        range(p, "shear.h_star_ft", s.h_star_ft, s.h_star_ft > 0.0, "> 0")?;
        for (name, v) in [("a", s.a), ("b", s.b), ("d", s.d), ("e", s.e)] {
            range(p, &format!("shear.{name}"), v, true, "must be finite")?;
        }
        range(p, "shear.c", s.c, s.c >= 0.0, "must be ≥ 0")?;
        let a = &f.airplane;
        range(
            p,
            "airplane.weight_lbf",
            a.weight_lbf,
            a.weight_lbf > 0.0,
            "> 0",
        )?;
        range(p, "airplane.g_ftps2", a.g_ftps2, a.g_ftps2 > 0.0, "> 0")?;
        range(
            p,
            "airplane.wing_area_ft2",
            a.wing_area_ft2,
            a.wing_area_ft2 > 0.0,
            "> 0",
        )?;
        range(
            p,
            "airplane.rho_slugpft3",
            a.rho_slugpft3,
            a.rho_slugpft3 > 0.0,
            "> 0",
        )?;
        let delta = a.thrust_inclination_deg;
        range(
            p,
            "airplane.thrust_inclination_deg",
            delta,
            delta.abs() < 90.0,
            "in (−90, 90)",
        )?;
        let t = &f.thrust;
        range(p, "thrust.a0_lbf", t.a0_lbf, t.a0_lbf > 0.0, "> 0")?;
        range(
            p,
            "thrust.a1_lbf_s_per_ft",
            t.a1_lbf_s_per_ft,
            true,
            "finite",
        )?;
        range(
            p,
            "thrust.a2_lbf_s2_per_ft2",
            t.a2_lbf_s2_per_ft2,
            true,
            "finite",
        )?;
        let b0 = t.beta0;
        range(
            p,
            "thrust.beta0",
            b0,
            (0.0..=1.0).contains(&b0),
            "in [0, 1]",
        )?;
        let br = t.beta_rate_per_s;
        range(p, "thrust.beta_rate_per_s", br, br >= 0.0, "must be ≥ 0")?;
        let ae = &f.aero;
        for (name, v) in [
            ("cd0", ae.cd0),
            ("cd1", ae.cd1),
            ("cd2", ae.cd2),
            ("cl0", ae.cl0),
            ("cl1", ae.cl1),
            ("cl2", ae.cl2),
        ] {
            range(p, &format!("aero.{name}"), v, true, "must be finite")?;
        }
        let astar = ae.alpha_star_deg;
        range(
            p,
            "aero.alpha_star_deg",
            astar,
            astar > 0.0 && astar < 90.0,
            "in (0, 90)",
        )?;
        let l = &f.limits;
        let amax = l.alpha_max_rad;
        let half_pi = std::f64::consts::FRAC_PI_2;
        range(
            p,
            "limits.alpha_max_rad",
            amax,
            amax > 0.0 && amax < half_pi,
            "in (0, π/2)",
        )?;
        let rate = l.alpha_rate_max_degps;
        range(p, "limits.alpha_rate_max_degps", rate, rate > 0.0, "> 0")?;
        let i = &f.initial;
        range(p, "initial.x_ft", i.x_ft, true, "must be finite")?;
        range(p, "initial.h_ft", i.h_ft, true, "must be finite")?;
        range(p, "initial.v_ftps", i.v_ftps, i.v_ftps > 0.0, "> 0")?;
        let g0 = i.gamma_rad;
        range(
            p,
            "initial.gamma_rad",
            g0,
            g0.abs() < half_pi,
            "in (−π/2, π/2)",
        )?;
        let a0 = i.alpha_rad;
        range(
            p,
            "initial.alpha_rad",
            a0,
            a0 <= amax,
            "must be ≤ limits.alpha_max_rad",
        )?;
        let sim = &f.simulation;
        let dur = sim.duration_s;
        range(p, "simulation.duration_s", dur, dur > 0.0, "> 0")?;
        let step = sim.step_s;
        range(
            p,
            "simulation.step_s",
            step,
            step > 0.0 && step <= dur,
            "in (0, duration_s]",
        )?;
        let gf = f.terminal.gamma_rad;
        range(
            p,
            "terminal.gamma_rad",
            gf,
            gf.abs() < half_pi,
            "in (−π/2, π/2)",
        )?;
        let r = &f.reference;
        for (name, v) in [
            ("optimal_min_altitude_ft", r.optimal_min_altitude_ft),
            ("alpha0_hold_min_altitude_ft", r.alpha0_hold_min_altitude_ft),
            (
                "alpha_max_hold_min_altitude_ft",
                r.alpha_max_hold_min_altitude_ft,
            ),
        ] {
            range(p, &format!("reference.{name}"), v, true, "must be finite")?;
        }
        let n_ref = r.constant_pitch_min_altitude_ft.len();
        range(
            p,
            "reference.constant_pitch_min_altitude_ft",
            n_ref as f64,
            n_ref == r.constant_pitch_deg.len(),
            "must have as many entries as reference.constant_pitch_deg",
        )?;
        for (k, v) in r
            .constant_pitch_deg
            .iter()
            .chain(&r.constant_pitch_min_altitude_ft)
            .enumerate()
        {
            range(
                p,
                "reference.constant_pitch_*",
                *v,
                true,
                &format!("entry {k} must be finite"),
            )?;
        }
        let steps = ((dur / step) - 1e-9).ceil().max(1.0) as usize;
        Ok(Self {
            file: path.display().to_string(),
            shear: f.shear,
            thrust: f.thrust,
            aero: f.aero,
            alpha_star_rad: astar.to_radians(),
            mass_slug: a.weight_lbf / a.g_ftps2,
            g_ftps2: a.g_ftps2,
            wing_area_ft2: a.wing_area_ft2,
            rho_slugpft3: a.rho_slugpft3,
            thrust_inclination_rad: delta.to_radians(),
            alpha_max_rad: amax,
            alpha_rate_max_radps: rate.to_radians(),
            initial: MieleState {
                x_ft: i.x_ft,
                h_ft: i.h_ft,
                v_ftps: i.v_ftps,
                gamma_rad: i.gamma_rad,
            },
            alpha0_rad: a0,
            duration_s: dur,
            steps,
            terminal_gamma_rad: gf,
            reference: f.reference,
        })
    }

    /// The RK4 step, s.
    pub fn step_s(&self) -> f64 {
        self.duration_s / self.steps as f64
    }

    /// Thrust, lbf, at `t_s` and airspeed `v_ftps`.
    pub fn thrust_lbf(&self, t_s: f64, v_ftps: f64) -> f64 {
        let th = &self.thrust;
        let beta = (th.beta0 + th.beta_rate_per_s * t_s).min(1.0);
        beta * (th.a0_lbf + th.a1_lbf_s_per_ft * v_ftps + th.a2_lbf_s2_per_ft2 * v_ftps * v_ftps)
    }

    /// Drag coefficient at α (rad).
    pub fn cd(&self, alpha_rad: f64) -> f64 {
        let a = &self.aero;
        a.cd0 + a.cd1 * alpha_rad + a.cd2 * alpha_rad * alpha_rad
    }

    /// Lift coefficient at α (rad).
    pub fn cl(&self, alpha_rad: f64) -> f64 {
        let a = &self.aero;
        let lin = a.cl0 + a.cl1 * alpha_rad;
        if alpha_rad > self.alpha_star_rad {
            lin + a.cl2 * (alpha_rad - self.alpha_star_rad).powi(2)
        } else {
            lin
        }
    }

    /// The state derivative at time `t_s`, state `s` and α (rad), with the analytic wind rates.
    pub fn derivatives(&self, t_s: f64, s: &MieleState, alpha_rad: f64) -> MieleState {
        let w = self.shear.wind(s.x_ft, s.h_ft);
        let (sg, cg) = s.gamma_rad.sin_cos();
        let v = s.v_ftps;
        let x_dot = v * cg + w.wx_ftps;
        let h_dot = v * sg + w.wh_ftps;
        let wx_dot = w.dwx_dx * x_dot;
        let wh_dot = w.dwh_dx * x_dot + w.dwh_dh * h_dot;
        let q_s = 0.5 * self.rho_slugpft3 * v * v * self.wing_area_ft2;
        let m = self.mass_slug;
        let t_m = self.thrust_lbf(t_s, v) / m;
        let d_m = q_s * self.cd(alpha_rad) / m;
        let l_m = q_s * self.cl(alpha_rad) / m;
        let (sa, ca) = (alpha_rad + self.thrust_inclination_rad).sin_cos();
        let g = self.g_ftps2;
        MieleState {
            x_ft: x_dot,
            h_ft: h_dot,
            v_ftps: t_m * ca - d_m - g * sg - (wx_dot * cg + wh_dot * sg),
            gamma_rad: (t_m * sa + l_m - g * cg + (wx_dot * sg - wh_dot * cg)) / v,
        }
    }

    fn rk4(&self, t: f64, dt: f64, s: &MieleState, a0: f64, a_mid: f64, a1: f64) -> MieleState {
        let k1 = self.derivatives(t, s, a0);
        let k2 = self.derivatives(t + 0.5 * dt, &s.axpy(0.5 * dt, &k1), a_mid);
        let k3 = self.derivatives(t + 0.5 * dt, &s.axpy(0.5 * dt, &k2), a_mid);
        let k4 = self.derivatives(t + dt, &s.axpy(dt, &k3), a1);
        MieleState {
            x_ft: s.x_ft + dt / 6.0 * (k1.x_ft + 2.0 * (k2.x_ft + k3.x_ft) + k4.x_ft),
            h_ft: s.h_ft + dt / 6.0 * (k1.h_ft + 2.0 * (k2.h_ft + k3.h_ft) + k4.h_ft),
            v_ftps: s.v_ftps + dt / 6.0 * (k1.v_ftps + 2.0 * (k2.v_ftps + k3.v_ftps) + k4.v_ftps),
            gamma_rad: s.gamma_rad
                + dt / 6.0 * (k1.gamma_rad + 2.0 * (k2.gamma_rad + k3.gamma_rad) + k4.gamma_rad),
        }
    }

    /// Fly the benchmark from its initial state with `law`; `record` keeps the trajectory.
    ///
    /// # Panics
    /// If a schedule has fewer than two knots, unequal lengths, non-increasing times or
    /// non-finite values.
    pub fn simulate(&self, law: &AlphaLaw, record: bool) -> MieleRun {
        self.simulate_with_steps(law, record, self.steps)
    }

    /// [`simulate`](Self::simulate) with `steps` RK4 steps over the duration instead of the
    /// file's.
    ///
    /// # Panics
    /// As [`simulate`](Self::simulate), or if `steps == 0`.
    pub fn simulate_with_steps(&self, law: &AlphaLaw, record: bool, steps: usize) -> MieleRun {
        assert!(steps > 0, "need at least one step");
        let schedule = match law {
            AlphaLaw::Schedule(s) => {
                assert!(s.validate(), "invalid α schedule");
                Some(s.limited(self.alpha_max_rad, self.alpha_rate_max_radps))
            }
            _ => None,
        };
        let dt = self.duration_s / steps as f64;
        let mut s = self.initial;
        let mut alpha = match &schedule {
            Some(sch) => sch.at(0.0),
            None => self.alpha0_rad,
        };
        let mut run = MieleRun {
            min_altitude_ft: s.h_ft,
            min_altitude_m: 0.0,
            t_min_s: 0.0,
            min_airspeed_ftps: s.v_ftps,
            max_alpha_rad: alpha,
            final_state: s,
            trajectory: Vec::new(),
        };
        let sample = |t: f64, s: &MieleState, alpha: f64| {
            let w = self.shear.wind(s.x_ft, s.h_ft);
            MieleSample {
                t_s: t,
                state: *s,
                alpha_rad: alpha,
                wx_ftps: w.wx_ftps,
                wh_ftps: w.wh_ftps,
            }
        };
        if record {
            run.trajectory.reserve(steps + 1);
            run.trajectory.push(sample(0.0, &s, alpha));
        }
        let rate_step = self.alpha_rate_max_radps * dt;
        // The rate-limited tracker of Hold and ConstantPitch: (α at the step start, mid, end).
        let track = |alpha: f64, cmd: f64| {
            let next = (alpha + (cmd - alpha).clamp(-rate_step, rate_step)).min(self.alpha_max_rad);
            (alpha, 0.5 * (alpha + next), next)
        };
        for k in 0..steps {
            let t = k as f64 * dt;
            let (a0, a_mid, a1) = match (law, &schedule) {
                (_, Some(sch)) => (sch.at(t), sch.at(t + 0.5 * dt), sch.at(t + dt)),
                (AlphaLaw::Schedule(_), None) => unreachable!("schedule is prepared above"),
                (AlphaLaw::Hold { alpha_rad }, None) => track(alpha, *alpha_rad),
                (AlphaLaw::ConstantPitch { theta_rad }, None) => {
                    track(alpha, theta_rad - s.gamma_rad)
                }
            };
            s = self.rk4(t, dt, &s, a0, a_mid, a1);
            alpha = a1;
            let t1 = (k + 1) as f64 * dt;
            if s.h_ft < run.min_altitude_ft {
                run.min_altitude_ft = s.h_ft;
                run.t_min_s = t1;
            }
            run.min_airspeed_ftps = run.min_airspeed_ftps.min(s.v_ftps);
            run.max_alpha_rad = run.max_alpha_rad.max(a_mid).max(a1);
            if record {
                run.trajectory.push(sample(t1, &s, alpha));
            }
        }
        run.min_altitude_m = ft_to_m(run.min_altitude_ft);
        run.final_state = s;
        run
    }

    /// The α schedule of normalised interval rates `rates` (each in `[−1, 1]`) from α0:
    /// `α_{i+1} = min(α_max, α_i + r_i α̇_max Δt)` on `rates.len()` equal intervals.
    pub fn schedule_from_rates(&self, rates: &[f64]) -> AlphaSchedule {
        let n = rates.len().max(1);
        let dt = self.duration_s / n as f64;
        let mut values = Vec::with_capacity(n + 1);
        let mut a = self.alpha0_rad;
        values.push(a);
        for r in rates {
            a = (a + r.clamp(-1.0, 1.0) * self.alpha_rate_max_radps * dt).min(self.alpha_max_rad);
            values.push(a);
        }
        if rates.is_empty() {
            values.push(a);
        }
        AlphaSchedule::uniform(self.duration_s, values)
    }
}

/// The terminal-condition treatment of the optimal abort.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TerminalCondition {
    /// No terminal condition: maximize the minimum altitude only.
    Free,
    /// Maximize `min h − weight |γ(t_f) − γ_f|` with γ_f the file's terminal γ.
    SoftPenalty {
        /// ft per rad.
        weight_ft_per_rad: f64,
    },
}

/// Options of [`optimal_abort`] and [`run_benchmark`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MieleOptions {
    /// Equal α intervals over the flight.
    pub intervals: usize,
    /// Terminal condition.
    pub terminal: TerminalCondition,
    /// RK4 step of the objective evaluations inside the optimizer, s (the optimum found is then
    /// re-flown with the file's step, and that is what is reported).
    pub search_step_s: f64,
    /// The optimizer (budget, seed, σ0, threads…).
    pub optimizer: OptimizeOptions,
}

impl Default for MieleOptions {
    fn default() -> Self {
        Self {
            intervals: 40,
            search_step_s: 0.05,
            terminal: TerminalCondition::SoftPenalty {
                weight_ft_per_rad: 1000.0,
            },
            optimizer: OptimizeOptions {
                budget: 20_000,
                seed: 1,
                sigma0: 0.3,
                ..OptimizeOptions::default()
            },
        }
    }
}

/// The optimal abort found by [`optimal_abort`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MieleOptimum {
    /// Minimum altitude of the optimal schedule, ft.
    pub min_altitude_ft: f64,
    /// The same, m.
    pub min_altitude_m: f64,
    /// The published optimum, ft.
    pub reference_ft: f64,
    /// When the minimum occurs, s.
    pub t_min_s: f64,
    /// γ(t_f), rad.
    pub final_gamma_rad: f64,
    /// The reference terminal γ, rad.
    pub terminal_gamma_rad: f64,
    /// The objective value (min altitude less any terminal penalty), ft.
    pub objective_ft: f64,
    /// The feasible schedule (knot times s, α rad).
    pub schedule: AlphaSchedule,
    /// The schedule's α in degrees (for reading).
    pub alpha_deg: Vec<f64>,
    /// Objective evaluations used.
    pub evaluations: usize,
    /// Options used.
    pub options: MieleOptions,
}

/// Maximize the minimum altitude over α schedules (see the module docs).
///
/// # Panics
/// If `opts.intervals == 0` or the optimizer options are invalid.
pub fn optimal_abort(b: &MieleBenchmark, opts: &MieleOptions) -> MieleOptimum {
    assert!(opts.intervals > 0, "need at least one interval");
    assert!(
        opts.search_step_s > 0.0 && opts.search_step_s <= b.duration_s,
        "search step out of range"
    );
    let n = opts.intervals;
    let search_steps = ((b.duration_s / opts.search_step_s) - 1e-9).ceil().max(1.0) as usize;
    let objective = |rates: &[f64]| -> f64 {
        let law = AlphaLaw::Schedule(b.schedule_from_rates(rates));
        let run = b.simulate_with_steps(&law, false, search_steps);
        objective_of(b, &run, opts.terminal)
    };
    let res = maximize(
        objective,
        &vec![0.0; n],
        &vec![-1.0; n],
        &vec![1.0; n],
        &opts.optimizer,
    )
    .expect("valid optimizer options");
    let schedule = b.schedule_from_rates(&res.x);
    let run = b.simulate(&AlphaLaw::Schedule(schedule.clone()), false);
    MieleOptimum {
        min_altitude_ft: run.min_altitude_ft,
        min_altitude_m: run.min_altitude_m,
        reference_ft: b.reference.optimal_min_altitude_ft,
        t_min_s: run.t_min_s,
        final_gamma_rad: run.final_state.gamma_rad,
        terminal_gamma_rad: b.terminal_gamma_rad,
        objective_ft: objective_of(b, &run, opts.terminal),
        alpha_deg: schedule.alpha_rad.iter().map(|a| a.to_degrees()).collect(),
        schedule,
        evaluations: res.evaluations,
        options: opts.clone(),
    }
}

fn objective_of(b: &MieleBenchmark, run: &MieleRun, terminal: TerminalCondition) -> f64 {
    match terminal {
        TerminalCondition::Free => run.min_altitude_ft,
        TerminalCondition::SoftPenalty { weight_ft_per_rad } => {
            run.min_altitude_ft
                - weight_ft_per_rad * (run.final_state.gamma_rad - b.terminal_gamma_rad).abs()
        }
    }
}

/// One simple policy's result next to the published value.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PolicyResult {
    /// What was flown.
    pub law: AlphaLaw,
    /// Minimum altitude, ft.
    pub min_altitude_ft: f64,
    /// The same, m.
    pub min_altitude_m: f64,
    /// When, s.
    pub t_min_s: f64,
    /// Published value, ft, if any.
    pub reference_ft: Option<f64>,
}

/// The whole benchmark: the constant-pitch table, the holds, the optimum.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MieleReport {
    /// The benchmark file.
    pub file: String,
    /// Constant pitch 10/12/15/17/20° (the file's reference list).
    pub constant_pitch: Vec<PolicyResult>,
    /// Hold α = α0.
    pub alpha0_hold: PolicyResult,
    /// Hold α = α_max.
    pub alpha_max_hold: PolicyResult,
    /// The optimal abort.
    pub optimum: MieleOptimum,
}

/// Fly one law and pair it with a reference value.
pub fn fly_policy(b: &MieleBenchmark, law: AlphaLaw, reference_ft: Option<f64>) -> PolicyResult {
    let run = b.simulate(&law, false);
    PolicyResult {
        law,
        min_altitude_ft: run.min_altitude_ft,
        min_altitude_m: run.min_altitude_m,
        t_min_s: run.t_min_s,
        reference_ft,
    }
}

/// Run the whole benchmark (see [`MieleReport`]).
pub fn run_benchmark(b: &MieleBenchmark, opts: &MieleOptions) -> MieleReport {
    let r = &b.reference;
    let constant_pitch = r
        .constant_pitch_deg
        .iter()
        .zip(&r.constant_pitch_min_altitude_ft)
        .map(|(&deg, &h)| {
            let law = AlphaLaw::ConstantPitch {
                theta_rad: deg.to_radians(),
            };
            fly_policy(b, law, Some(h))
        })
        .collect();
    MieleReport {
        file: b.file.clone(),
        constant_pitch,
        alpha0_hold: fly_policy(
            b,
            AlphaLaw::Hold {
                alpha_rad: b.alpha0_rad,
            },
            Some(r.alpha0_hold_min_altitude_ft),
        ),
        alpha_max_hold: fly_policy(
            b,
            AlphaLaw::Hold {
                alpha_rad: b.alpha_max_rad,
            },
            Some(r.alpha_max_hold_min_altitude_ft),
        ),
        optimum: optimal_abort(b, opts),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bench() -> MieleBenchmark {
        MieleBenchmark::embedded()
    }

    fn pitch(deg: f64) -> AlphaLaw {
        AlphaLaw::ConstantPitch {
            theta_rad: deg.to_radians(),
        }
    }

    #[test]
    fn shear_spot_values() {
        let s = bench().shear;
        let close = |a: f64, b: f64, tol: f64| (a - b).abs() < tol;
        assert!(close(s.a_shape(0.0).0, -50.0, 1e-12));
        assert!(close(s.a_shape(2300.0).0, 0.0, 1e-12));
        assert!(close(s.a_shape(4600.0).0, 50.0, 1e-12));
        assert!(close(s.b_shape(2300.0).0, -51.0, 1e-12));
        assert!(
            close(s.b_shape(500.0).0, -6.1105, 1e-4),
            "{}",
            s.b_shape(500.0).0
        );
        assert!(
            close(s.b_shape(1300.0).0, -41.667, 1e-3),
            "{}",
            s.b_shape(1300.0).0
        );
        // The pieces join: A continuous with slope 1/40 at 500 and 4100.
        assert!(close(s.a_shape(500.0).0, s.a_shape(500.0 + 1e-9).0, 1e-6));
        assert!(close(s.a_shape(500.0).1, 1.0 / 40.0, 1e-12));
        assert!(close(s.a_shape(4100.0 + 1e-9).1, 1.0 / 40.0, 1e-9));
        // Beyond the shear: calm tail wind of 50 ft/s, no downdraft.
        assert_eq!(s.a_shape(6000.0), (50.0, 0.0));
        assert_eq!(s.b_shape(6000.0), (0.0, 0.0));
        assert_eq!(s.a_shape(-10.0), (-50.0, 0.0));
    }

    #[test]
    fn shear_derivatives_match_central_differences() {
        let s = bench().shear;
        let eps = 1e-3;
        let mut x = 3.0;
        while x < 5000.0 {
            // Skip the breakpoints, where one-sided slopes may differ (B at 500 and 4100).
            if [0.0, X1, X2, X3].iter().all(|b| (x - b).abs() > 1.0) {
                let fd_a = (s.a_shape(x + eps).0 - s.a_shape(x - eps).0) / (2.0 * eps);
                let fd_b = (s.b_shape(x + eps).0 - s.b_shape(x - eps).0) / (2.0 * eps);
                assert!((s.a_shape(x).1 - fd_a).abs() < 1e-8, "dA/dx at {x}");
                assert!((s.b_shape(x).1 - fd_b).abs() < 1e-8, "dB/dx at {x}");
            }
            x += 37.0;
        }
        // The wind partials, h included.
        let (x, h) = (1700.0, 430.0);
        let w = s.wind(x, h);
        let fd_dh = (s.wind(x, h + eps).wh_ftps - s.wind(x, h - eps).wh_ftps) / (2.0 * eps);
        let fd_dx = (s.wind(x + eps, h).wh_ftps - s.wind(x - eps, h).wh_ftps) / (2.0 * eps);
        assert!((w.dwh_dh - fd_dh).abs() < 1e-9);
        assert!((w.dwh_dx - fd_dx).abs() < 1e-9);
    }

    #[test]
    fn wind_rates_along_the_path_are_the_total_derivatives() {
        // Ẇ from the analytic chain rule equals the time difference of W along the flown path.
        let b = bench();
        let run = b.simulate(&pitch(15.0), true);
        let dt = b.step_s();
        for k in (200..3800).step_by(250) {
            let (prev, cur, next) = (
                &run.trajectory[k - 1],
                &run.trajectory[k],
                &run.trajectory[k + 1],
            );
            let d = b.derivatives(cur.t_s, &cur.state, cur.alpha_rad);
            let w = b.shear.wind(cur.state.x_ft, cur.state.h_ft);
            let wx_dot = w.dwx_dx * d.x_ft;
            let wh_dot = w.dwh_dx * d.x_ft + w.dwh_dh * d.h_ft;
            let fd_x = (next.wx_ftps - prev.wx_ftps) / (2.0 * dt);
            let fd_h = (next.wh_ftps - prev.wh_ftps) / (2.0 * dt);
            assert!(
                (wx_dot - fd_x).abs() < 2e-3,
                "Ẇx at {}: {wx_dot} vs {fd_x}",
                cur.t_s
            );
            assert!(
                (wh_dot - fd_h).abs() < 2e-3,
                "Ẇh at {}: {wh_dot} vs {fd_h}",
                cur.t_s
            );
        }
    }

    /// Constant pitch 15°: the reference is 404.9 ft; we get 404.92. Tolerance ±0.5 ft: the
    /// step-start controller is first order in the step (404.79 at 0.02 s, 404.97 at 0.005 s),
    /// the reference is rounded to 0.1 ft, and 0.5 ft is still tight enough to catch any change
    /// of the model or the law (a 1 % change of thrust moves it by several feet).
    #[test]
    fn constant_pitch_15_deg_reproduces_404_9_ft() {
        let b = bench();
        let r = b.simulate(&pitch(15.0), false);
        assert!(
            (r.min_altitude_ft - 404.9).abs() < 0.5,
            "{}",
            r.min_altitude_ft
        );
        assert!((r.min_altitude_m - ft_to_m(r.min_altitude_ft)).abs() < 1e-12);
        assert!(r.max_alpha_rad <= b.alpha_max_rad + 1e-15);
    }

    /// The other constant pitches (reference 317.6 / 366.8 / 372.8 / 291.6 ft): within ±1 ft
    /// (we are within 0.12 ft), 15° the best of them.
    #[test]
    fn other_constant_pitches_match_the_table() {
        let b = bench();
        let r = &b.reference;
        let mut best = (f64::NEG_INFINITY, 0.0);
        for (&deg, &h_ref) in r
            .constant_pitch_deg
            .iter()
            .zip(&r.constant_pitch_min_altitude_ft)
        {
            let h = b.simulate(&pitch(deg), false).min_altitude_ft;
            assert!((h - h_ref).abs() < 1.0, "{deg}°: {h} vs {h_ref}");
            if h > best.0 {
                best = (h, deg);
            }
        }
        assert_eq!(best.1, 15.0);
    }

    /// Holding α0 (−49.8 ft) and α_max reached from α0 at the rate limit (−175.7 ft): both
    /// below ground, integrated on through it. Within ±0.5 ft (we are within 0.03 ft).
    #[test]
    fn alpha_holds_hit_the_ground() {
        let b = bench();
        let h0 = b.simulate(
            &AlphaLaw::Hold {
                alpha_rad: b.alpha0_rad,
            },
            false,
        );
        assert!(
            (h0.min_altitude_ft + 49.8).abs() < 0.5,
            "{}",
            h0.min_altitude_ft
        );
        let hmax = b.simulate(
            &AlphaLaw::Hold {
                alpha_rad: b.alpha_max_rad,
            },
            true,
        );
        assert!(
            (hmax.min_altitude_ft + 175.7).abs() < 0.5,
            "{}",
            hmax.min_altitude_ft
        );
        // The ramp from α0 takes (α_max − α0)/α̇_max = 3.28 s.
        let at_2s = hmax.trajectory[200].alpha_rad;
        assert!((at_2s - (b.alpha0_rad + 2.0 * b.alpha_rate_max_radps)).abs() < 1e-12);
        assert_eq!(hmax.trajectory[400].alpha_rad, b.alpha_max_rad);
    }

    #[test]
    fn schedules_are_made_feasible() {
        let b = bench();
        let sch = AlphaSchedule::uniform(40.0, vec![0.1, 0.5, -0.4, 0.2, 0.2]);
        let l = sch.limited(b.alpha_max_rad, b.alpha_rate_max_radps);
        let step = b.alpha_rate_max_radps * 10.0;
        for w in l.alpha_rad.windows(2) {
            assert!((w[1] - w[0]).abs() <= step + 1e-15);
        }
        assert!(l.alpha_rad.iter().all(|&a| a <= b.alpha_max_rad));
        assert_eq!(l.alpha_rad[1], b.alpha_max_rad);
        assert!((l.alpha_rad[2] - (b.alpha_max_rad - step)).abs() < 1e-15);
        assert!((sch.at(5.0) - 0.3).abs() < 1e-12);
        assert_eq!(sch.at(-1.0), 0.1);
        assert_eq!(sch.at(50.0), 0.2);
        // Rates of ±1 map onto the rate limit and α_max.
        let r = b.schedule_from_rates(&[1.0, 1.0, -1.0, 0.0]);
        assert_eq!(r.alpha_rad[0], b.alpha0_rad);
        assert_eq!(r.alpha_rad[1], b.alpha_max_rad);
        assert!((r.alpha_rad[3] - (b.alpha_max_rad - step)).abs() < 1e-15);
    }

    #[test]
    fn file_loads_strictly_and_errors_name_file_and_field() {
        let disk = MieleBenchmark::load(
            &Path::new(shearguard_core::host::SOURCE_ROOT)
                .join("scenarios/benchmarks/miele-abort-landing.toml"),
        )
        .unwrap();
        let emb = bench();
        assert_eq!(disk.shear, emb.shear);
        assert_eq!(disk.steps, 4000);
        assert!((emb.mass_slug - 150_000.0 / 32.172).abs() < 1e-9);

        let p = Path::new("bench.toml");
        let unknown = MIELE_TOML.replace("[shear]\n", "[shear]\nkk = 2.0\n");
        let e = MieleBenchmark::from_toml(&unknown, p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("bench.toml") && e.contains("kk"), "{e}");
        let missing = MIELE_TOML.replace("h_star_ft = 1000.0\n", "");
        let e = MieleBenchmark::from_toml(&missing, p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("bench.toml") && e.contains("h_star_ft"), "{e}");
        let bad = MIELE_TOML.replace("v_ftps = 239.7", "v_ftps = -1.0");
        let e = MieleBenchmark::from_toml(&bad, p).unwrap_err().to_string();
        assert!(
            e.contains("bench.toml") && e.contains("initial.v_ftps"),
            "{e}"
        );
        let bad = MIELE_TOML.replace("alpha_rad = 0.1283", "alpha_rad = 0.5");
        let e = MieleBenchmark::from_toml(&bad, p).unwrap_err().to_string();
        assert!(e.contains("initial.alpha_rad"), "{e}");
        let e = MieleBenchmark::load(Path::new("no/such/miele.toml")).unwrap_err();
        assert!(matches!(e, MieleError::Io { .. }));
        assert!(e.to_string().contains("no/such/miele.toml"));
    }

    /// The optimal abort: ≥ 492.2 ft (within 2 % of the reference 502.2 ft) with the default
    /// options (40 intervals, the soft terminal condition, 20 000 evaluations, seed 1), which
    /// give 499.9 ft with γ(40 s) = 0.1297 rad in about 3 s of wall time on 2 cores (release).
    #[test]
    fn optimum_within_two_percent_of_502_2_ft() {
        let b = bench();
        let t0 = std::time::Instant::now();
        let o = optimal_abort(&b, &MieleOptions::default());
        let wall = t0.elapsed().as_secs_f64();
        eprintln!(
            "Miele optimum {:.2} ft ({:.2} m) at {:.2} s, γf {:.5} rad, {} evaluations, {wall:.2} s",
            o.min_altitude_ft, o.min_altitude_m, o.t_min_s, o.final_gamma_rad, o.evaluations
        );
        assert!(o.min_altitude_ft >= 0.98 * 502.2, "{}", o.min_altitude_ft);
        // Better than the best simple law, and not better than a bound it cannot beat by much.
        assert!(o.min_altitude_ft > 404.9 && o.min_altitude_ft < 510.0);
        assert!((o.final_gamma_rad - b.terminal_gamma_rad).abs() < 0.005);
        assert!(o.evaluations <= 20_000);
        // The schedule is feasible as it stands.
        let a = &o.schedule.alpha_rad;
        assert_eq!(a[0], b.alpha0_rad);
        let dt = b.duration_s / 40.0;
        for w in a.windows(2) {
            assert!((w[1] - w[0]).abs() <= b.alpha_rate_max_radps * dt + 1e-12);
        }
        assert!(a.iter().all(|&v| v <= b.alpha_max_rad));
    }

    #[test]
    fn optimum_is_deterministic_and_the_report_serializes() {
        let b = bench();
        let opts = MieleOptions {
            intervals: 10,
            optimizer: OptimizeOptions {
                budget: 300,
                seed: 5,
                ..MieleOptions::default().optimizer
            },
            ..MieleOptions::default()
        };
        let one = run_benchmark(&b, &opts);
        let two = run_benchmark(&b, &opts);
        assert_eq!(one, two);
        assert_eq!(one.constant_pitch.len(), 5);
        assert_eq!(one.optimum.schedule.alpha_rad.len(), 11);
        let json = serde_json::to_string(&one).unwrap();
        assert!(json.contains("\"constant_pitch\"") && json.contains("min_altitude_m"));
        assert!(
            json.contains("\"constant_pitch\":[{\"law\":{\"constant_pitch\""),
            "{json}"
        );
    }
}

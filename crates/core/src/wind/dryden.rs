//! Dryden turbulence, MIL-F-8785C low-altitude model, with exact (Van Loan) discretization.
//!
//! # Model
//! Frozen turbulence (Taylor): the spatial Dryden spectra are sampled at the true airspeed `V`,
//! so each channel is a shaping filter with time constant `τ = L/V` driven by unit-intensity
//! white noise (docs/physics.md#dryden-turbulence):
//!
//! ```text
//! H_u(s) = σ_u √(2τ_u) / (1 + τ_u s)
//! H_v(s) = σ_v √τ_v (1 + √3 τ_v s) / (1 + τ_v s)²        (H_w the same with τ_w, σ_w)
//! R_u(ξ) = σ_u² e^{−ξ/L_u},   R_w(ξ) = σ_w² (1 − ξ/(2L_w)) e^{−ξ/L_w}
//! ```
//!
//! Scales at height `h` **above ground level** (not above sea level: JSBSim passes the ASL
//! altitude, a known bug; this module's only height input is `h = −D` of the NED position,
//! whose origin is on the runway threshold, so the field elevation plays no part), in feet as
//! in the standard, `h` clipped below at 10 ft:
//!
//! - `h ≤ 1000 ft`: `L_w = h`, `L_u = L_v = h/(0.177 + 0.000823h)^1.2`, `σ_w = 0.1·W20`,
//!   `σ_u = σ_v = σ_w/(0.177 + 0.000823h)^0.4`. (MIL-F-8785C scale lengths: MIL-HDBK-1797
//!   writes `2L_v`, `2L_w` in its spectra; never mix the two conventions.)
//! - `1000 < h < 2000 ft`: `L` linear from 1000 ft to 1750 ft.
//! - `h ≥ 2000 ft`: `L = 1750 ft`.
//! - **Assumption:** above 1000 ft all three σ stay at the 1000-ft value `0.1·W20`; the
//!   probability-of-exceedance table of MIL-F-8785C Fig. 7 (which gives σ above 2000 ft) is not
//!   implemented. The project flies below ~1500 ft, where this matters little.
//!
//! `W20` is the wind speed at 20 ft; presets [`TurbulenceIntensity`]: light 15 kt, moderate
//! 30 kt, severe 45 kt.
//!
//! # Axes
//! Low-altitude turbulence is defined in axes tied to the horizontal: `u` along the horizontal
//! direction of the aircraft's air velocity (or of the mean wind), `v` horizontal and 90° to
//! the right of it, `w` vertical, positive **down** (so `(u, v, w)` is right-handed and the NED
//! wind is `u·û + v·v̂ + w·D̂`). See [`DrydenAxes`].
//!
//! # Discretization
//! Each channel is written in normalized time `t/τ`, where it depends on the step only through
//! `θ = V·T/L` and its output is `σ` times a unit-variance process:
//!
//! - `u`: `x' = −x + √2 n`, output `σ_u x`; exact step `x ← e^{−θ}x + √(1 − e^{−2θ}) ν`.
//! - `v`, `w`: `y'' + 2y' + y = n`, state `(y, y')`, `A = [[0, 1], [−1, −2]]`, `B = (0, 1)ᵀ`,
//!   output `σ(y + √3 y')`; stationary covariance `P = I/4`, output variance `σ²`.
//!
//! The exact discretization is `Φ = e^{Aθ}`, `Q_d = ∫₀^θ e^{As}BBᵀe^{Aᵀs} ds` (Van Loan). For
//! these matrices both have closed forms ([`second_order_step`]), which are what
//! [`Dryden::advance`] evaluates every step (a few exponentials, no cache misses, no binning
//! error); [`van_loan`] computes the same quantities from the matrix exponential of
//! `[[−A, BBᵀ], [0, Aᵀ]]θ` and the tests check that the two agree. Because the normalized
//! state's stationary law (`P`) does not depend on `θ`, changing `V` or `h` never causes a
//! transient, and `σ(h)` simply scales the output. The state is initialized from `P` (no
//! start-up transient). The last `(h, V, T)` and their step matrices are cached, so repeated
//! steps at fixed conditions skip even the closed forms.
//!
//! # Sampling and the [`WindField`] contract
//! [`Dryden::advance`] (once per physics step, at the start of the step) first sets the held
//! sample from the current state and the current `σ(h)` and axes, then propagates the state
//! over the step. [`WindField::wind_ned_mps`] returns that sample at every position and time
//! until the next `advance` (zero before the first). Its Jacobian and time derivative are zero
//! by definition: the turbulence's rate of change is **not** modelled in `Ẇ` (the held sample
//! is piecewise constant; a white-noise-driven process has no meaningful derivative at the
//! step scale). Randomness: a ChaCha8 generator seeded explicitly, so the same seed gives the
//! identical sequence for the same sequence of [`WindStepContext`]s.

use nalgebra::{DMatrix, Matrix2, Vector2, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::{WindField, WindStepContext};
use crate::units::{M_PER_FT, kt_to_mps};

const SQRT3: f64 = 1.732_050_807_568_877_2;

/// Turbulence intensity presets of MIL-F-8785C (wind speed at 20 ft, `W20`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum TurbulenceIntensity {
    /// `W20` = 15 kt.
    Light,
    /// `W20` = 30 kt.
    Moderate,
    /// `W20` = 45 kt.
    Severe,
}

impl TurbulenceIntensity {
    /// `W20` of the preset, kt.
    pub fn w20_kt(self) -> f64 {
        match self {
            Self::Light => 15.0,
            Self::Moderate => 30.0,
            Self::Severe => 45.0,
        }
    }

    /// `W20` of the preset, m/s.
    pub fn w20_mps(self) -> f64 {
        kt_to_mps(self.w20_kt())
    }
}

/// Standard deviations and scale lengths of the three turbulence components at one height.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrydenScales {
    /// σ of the longitudinal (along-air-velocity) component `u`, m/s.
    pub sigma_u_mps: f64,
    /// σ of the lateral component `v`, m/s.
    pub sigma_v_mps: f64,
    /// σ of the vertical component `w`, m/s.
    pub sigma_w_mps: f64,
    /// Scale length `L_u`, m (MIL-F-8785C convention).
    pub l_u_m: f64,
    /// Scale length `L_v` (= `L_u`), m (MIL-F-8785C convention).
    pub l_v_m: f64,
    /// Scale length `L_w`, m (MIL-F-8785C convention).
    pub l_w_m: f64,
}

/// MIL-F-8785C low-altitude σ and L at height `h_agl_m` (m above ground; clipped below at
/// 10 ft) for a wind at 20 ft of `w20_mps` (m/s). See the module docs for the formulas, the
/// 1000–2000 ft blend and the constant-σ assumption above 1000 ft.
pub fn dryden_scales(h_agl_m: f64, w20_mps: f64) -> DrydenScales {
    let h_ft = (h_agl_m / M_PER_FT).max(10.0);
    let sigma_w = 0.1 * w20_mps.abs();
    if h_ft <= 1000.0 {
        let x = 0.177 + 0.000_823 * h_ft;
        let x_m04 = (-0.4 * x.ln()).exp(); // x^−0.4
        let l_u_m = h_ft * x_m04 * x_m04 * x_m04 * M_PER_FT; // h/x^1.2
        let sigma_u = sigma_w * x_m04;
        DrydenScales {
            sigma_u_mps: sigma_u,
            sigma_v_mps: sigma_u,
            sigma_w_mps: sigma_w,
            l_u_m,
            l_v_m: l_u_m,
            l_w_m: h_ft * M_PER_FT,
        }
    } else {
        let l_ft = if h_ft < 2000.0 {
            1000.0 + 0.75 * (h_ft - 1000.0)
        } else {
            1750.0
        };
        let l = l_ft * M_PER_FT;
        DrydenScales {
            sigma_u_mps: sigma_w,
            sigma_v_mps: sigma_w,
            sigma_w_mps: sigma_w,
            l_u_m: l,
            l_v_m: l,
            l_w_m: l,
        }
    }
}

/// Exact one-step transition of the normalized first-order (`u`) filter for `θ = V·T/L`
/// (dimensionless): `x ← phi·x + noise_sd·ν`, `ν ~ N(0, 1)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FirstOrderStep {
    /// `e^{−θ}`.
    pub phi: f64,
    /// `√(1 − e^{−2θ})`.
    pub noise_sd: f64,
}

/// The exact step of the normalized `u` filter (unit stationary variance) for `theta = V·T/L`.
pub fn first_order_step(theta: f64) -> FirstOrderStep {
    let em1 = (-theta.max(0.0)).exp_m1();
    first_order_from_em1(em1)
}

/// [`first_order_step`] from `em1 = e^{−θ} − 1` (shared with the second-order step).
#[inline]
fn first_order_from_em1(em1: f64) -> FirstOrderStep {
    // 1 − e^{−2θ} = −em1 (2 + em1), without cancellation.
    FirstOrderStep {
        phi: 1.0 + em1,
        noise_sd: (-em1 * (2.0 + em1)).sqrt(),
    }
}

/// Exact one-step transition of the normalized second-order (`v`, `w`) filter
/// `y'' + 2y' + y = n` for `θ = V·T/L`: `x ← phi·x + chol_q·ν`, `ν ~ N(0, I₂)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SecondOrderStep {
    /// `Φ = e^{Aθ} = e^{−θ}[[1 + θ, θ], [−θ, 1 − θ]]`.
    pub phi: Matrix2<f64>,
    /// `Q_d = ∫₀^θ e^{As}BBᵀe^{Aᵀs} ds = P − ΦPΦᵀ`, `P = I/4`.
    pub q: Matrix2<f64>,
    /// Lower Cholesky factor of `q`.
    pub chol_q: Matrix2<f64>,
}

/// Normalized second-order Dryden state matrix `A = [[0, 1], [−1, −2]]` (time in units of τ).
pub fn second_order_a() -> Matrix2<f64> {
    Matrix2::new(0.0, 1.0, -1.0, -2.0)
}

/// Output row of the normalized second-order filter: `y_out = σ (x₁ + √3 x₂)`.
pub fn second_order_output() -> Vector2<f64> {
    Vector2::new(1.0, SQRT3)
}

/// Number of Taylor terms of `Q11` for θ < 0.1 (truncation error < 1e-17 relative).
const Q11_TERMS: usize = 13;

/// `c_n = (−2)^n/(n! (n + 3))`: `Q11 = ∫₀^θ s² e^{−2s} ds = θ³ Σ c_n θ^n`.
const Q11_SERIES: [f64; Q11_TERMS] = {
    let mut c = [0.0; Q11_TERMS];
    let mut a = 1.0; // (−2)^n/n!
    let mut n = 0;
    while n < Q11_TERMS {
        c[n] = a / (n as f64 + 3.0);
        a *= -2.0 / (n as f64 + 1.0);
        n += 1;
    }
    c
};

/// The exact step of the normalized second-order filter for `theta = V·T/L`, closed form:
/// `Q11 = 1/4 − e^{−2θ}(1/4 + θ/2 + θ²/2)` (Taylor series for θ < 0.1, where the difference
/// cancels), `Q12 = θ²e^{−2θ}/2`, `Q22 = (1 − e^{−2θ})/4 + e^{−2θ}θ(1 − θ)/2`.
pub fn second_order_step(theta: f64) -> SecondOrderStep {
    let t = theta.max(0.0);
    second_order_from_em1(t, (-t).exp_m1())
}

/// [`second_order_step`] from `t = θ ≥ 0` and `em1 = e^{−θ} − 1`.
#[inline]
fn second_order_from_em1(t: f64, em1: f64) -> SecondOrderStep {
    let e1 = 1.0 + em1;
    let e2 = e1 * e1;
    let one_m_e2 = -em1 * (2.0 + em1);
    let phi = Matrix2::new(e1 * (1.0 + t), e1 * t, -e1 * t, e1 * (1.0 - t));
    let q11 = if t < 0.1 {
        let mut sum = 0.0;
        for c in Q11_SERIES.iter().rev() {
            sum = sum * t + c;
        }
        t * t * t * sum
    } else {
        0.25 - e2 * (0.25 + 0.5 * t + 0.5 * t * t)
    };
    let q12 = 0.5 * t * t * e2;
    let q22 = 0.25 * one_m_e2 + 0.5 * e2 * t * (1.0 - t);
    let q = Matrix2::new(q11, q12, q12, q22);
    let l11 = q11.max(0.0).sqrt();
    let l21 = if l11 > 0.0 { q12 / l11 } else { 0.0 };
    let l22 = (q22 - l21 * l21).max(0.0).sqrt();
    SecondOrderStep {
        phi,
        q,
        chol_q: Matrix2::new(l11, 0.0, l21, l22),
    }
}

/// Van Loan's exact discretization of `x' = A x + B n` (`E[n nᵀ] = δ(t)·I`) over a step `dt`:
/// returns `(Φ, Q_d)` with `Φ = e^{A dt}` and `Q_d = ∫₀^dt e^{As}BBᵀe^{Aᵀs} ds`, from
/// `M = exp([[−A, BBᵀ], [0, Aᵀ]]·dt)`: `Φ = M₂₂ᵀ`, `Q_d = Φ M₁₂` (symmetrized). `a` is n×n,
/// `bbt = BBᵀ` n×n; `a` in 1/(time unit), `dt` in the same time unit.
///
/// # Panics
/// If `a` and `bbt` are not square matrices of the same size.
pub fn van_loan(a: &DMatrix<f64>, bbt: &DMatrix<f64>, dt: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = a.nrows();
    assert!(
        a.is_square() && bbt.nrows() == n && bbt.ncols() == n,
        "A and BBᵀ must be n×n"
    );
    let mut m = DMatrix::zeros(2 * n, 2 * n);
    m.view_mut((0, 0), (n, n)).copy_from(&(-a * dt));
    m.view_mut((0, n), (n, n)).copy_from(&(bbt * dt));
    m.view_mut((n, n), (n, n)).copy_from(&(a.transpose() * dt));
    let e = m.exp();
    let phi = e.view((n, n), (n, n)).transpose();
    let q = &phi * e.view((0, n), (n, n));
    let q = (&q + q.transpose()) * 0.5;
    (phi, q)
}

/// How the turbulence axes are oriented in the horizontal.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum DrydenAxes {
    /// `u` along the horizontal air velocity, estimated as the context's ground velocity minus
    /// this constant mean wind (north, east; m/s). Use the mean wind of the scenario's steady
    /// component, or zeros to align with the ground track. Below 0.1 m/s of horizontal air
    /// speed the previous direction is kept (north initially).
    AirVelocity {
        /// Mean wind to subtract from the ground velocity, (north, east), m/s.
        mean_wind_ne_mps: [f64; 2],
    },
    /// `u` along a fixed horizontal heading (rad, clockwise from north). To align with a mean
    /// wind blowing **from** `ψ`, use [`DrydenAxes::along_mean_wind_from`].
    FixedHeading {
        /// Heading of the `u` axis, rad, clockwise from north.
        u_heading_rad: f64,
    },
}

impl DrydenAxes {
    /// Axes with `u` along the travel direction of a mean wind blowing **from**
    /// `from_direction_rad` (rad, clockwise from north).
    pub fn along_mean_wind_from(from_direction_rad: f64) -> Self {
        Self::FixedHeading {
            u_heading_rad: from_direction_rad + std::f64::consts::PI,
        }
    }
}

impl Default for DrydenAxes {
    /// `u` along the ground track (air velocity with no mean wind).
    fn default() -> Self {
        Self::AirVelocity {
            mean_wind_ne_mps: [0.0, 0.0],
        }
    }
}

/// Configuration of a [`Dryden`] field.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DrydenConfig {
    /// Intensity parameter `W20` (wind speed at 20 ft AGL), m/s; `σ_w = 0.1·W20` at low level.
    pub w20_mps: f64,
    /// Orientation of the `u`, `v` axes.
    pub axes: DrydenAxes,
    /// Seed of the ChaCha8 generator (used by [`Dryden::from_config`]; [`WindField::reset`]
    /// re-seeds).
    pub seed: u64,
}

impl DrydenConfig {
    /// A configuration from a preset intensity, default axes, and `seed`.
    pub fn preset(intensity: TurbulenceIntensity, seed: u64) -> Self {
        Self {
            w20_mps: intensity.w20_mps(),
            axes: DrydenAxes::default(),
            seed,
        }
    }

    /// A configuration from `W20` in the standard's unit (kt, converted here), default axes,
    /// and `seed`.
    pub fn from_w20_kt(w20_kt: f64, seed: u64) -> Self {
        Self {
            w20_mps: kt_to_mps(w20_kt),
            axes: DrydenAxes::default(),
            seed,
        }
    }
}

/// Cached step matrices for one `(h, V, T)`.
#[derive(Debug, Clone, Copy)]
struct StepCache {
    h_m: f64,
    v_mps: f64,
    dt_s: f64,
    scales: DrydenScales,
    u: FirstOrderStep,
    v: SecondOrderStep,
    w: SecondOrderStep,
}

/// Dryden turbulence (MIL-F-8785C, low altitude) as a stochastic [`WindField`]; see the module
/// docs for the model, axes, discretization and sampling contract.
#[derive(Debug, Clone)]
pub struct Dryden {
    config: DrydenConfig,
    rng: ChaCha8Rng,
    /// Normalized `u` state (unit variance).
    x_u: f64,
    /// Normalized `v` state `(y, y')`, covariance `I/4`.
    x_v: Vector2<f64>,
    /// Normalized `w` state `(y, y')`, covariance `I/4`.
    x_w: Vector2<f64>,
    /// (cos, sin) of the current `u`-axis heading.
    heading_cs: (f64, f64),
    /// Last sample in turbulence axes `(u, v, w)`, m/s.
    sample_uvw_mps: Vector3<f64>,
    /// Last sample in NED, m/s (held over the step).
    sample_ned_mps: Vector3<f64>,
    cache: Option<StepCache>,
}

impl Dryden {
    /// A turbulence field of intensity `w20_mps` (m/s, wind speed at 20 ft) with the default
    /// axes (`u` along the ground track), seeded with `seed`. See [`Dryden::from_config`].
    pub fn new(w20_mps: f64, seed: u64) -> Self {
        Self::from_config(DrydenConfig {
            w20_mps,
            axes: DrydenAxes::default(),
            seed,
        })
    }

    /// A turbulence field with the given configuration, seeded with `config.seed`, its state
    /// drawn from the stationary distribution; the held sample is zero until the first
    /// [`advance`](WindField::advance).
    pub fn from_config(config: DrydenConfig) -> Self {
        let mut d = Self {
            config,
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            x_u: 0.0,
            x_v: Vector2::zeros(),
            x_w: Vector2::zeros(),
            heading_cs: (1.0, 0.0),
            sample_uvw_mps: Vector3::zeros(),
            sample_ned_mps: Vector3::zeros(),
            cache: None,
        };
        d.reset(config.seed);
        d
    }

    /// The configuration.
    pub fn config(&self) -> &DrydenConfig {
        &self.config
    }

    /// Stationary σ and L this field uses at `h_agl_m` (m above ground).
    pub fn scales_at(&self, h_agl_m: f64) -> DrydenScales {
        dryden_scales(h_agl_m, self.config.w20_mps)
    }

    /// The held sample in turbulence axes `(u, v, w)` (m/s; `u` along the axes' heading, `v`
    /// to its right, `w` down), as set by the last [`advance`](WindField::advance).
    pub fn sample_uvw_mps(&self) -> Vector3<f64> {
        self.sample_uvw_mps
    }

    fn initial_heading(&self) -> (f64, f64) {
        match self.config.axes {
            DrydenAxes::AirVelocity { .. } => (1.0, 0.0),
            DrydenAxes::FixedHeading { u_heading_rad } => {
                let (s, c) = u_heading_rad.sin_cos();
                (c, s)
            }
        }
    }

    #[inline]
    fn normal(&mut self) -> f64 {
        StandardNormal.sample(&mut self.rng)
    }

    #[inline]
    fn step_matrices(&mut self, h_m: f64, v_mps: f64, dt_s: f64) -> StepCache {
        if let Some(c) = self.cache
            && c.h_m == h_m
            && c.v_mps == v_mps
            && c.dt_s == dt_s
        {
            return c;
        }
        let scales = dryden_scales(h_m, self.config.w20_mps);
        let dist = v_mps * dt_s;
        let theta_u = (dist / scales.l_u_m).max(0.0);
        let theta_w = (dist / scales.l_w_m).max(0.0);
        // One transcendental per θ, shared by the u and v channels (L_v = L_u).
        let em1_u = (-theta_u).exp_m1();
        let em1_w = (-theta_w).exp_m1();
        let c = StepCache {
            h_m,
            v_mps,
            dt_s,
            scales,
            u: first_order_from_em1(em1_u),
            v: second_order_from_em1(theta_u, em1_u),
            w: second_order_from_em1(theta_w, em1_w),
        };
        self.cache = Some(c);
        c
    }
}

impl WindField for Dryden {
    /// The held turbulence sample, NED, m/s (the same at every position; zero before the first
    /// `advance`).
    fn wind_ned_mps(&self, _position_ned_m: &Vector3<f64>, _t_s: f64) -> Vector3<f64> {
        self.sample_ned_mps
    }

    /// Zero by definition (the held sample does not vary in space).
    fn wind_jacobian_ned_per_s(&self, _p: &Vector3<f64>, _t: f64) -> nalgebra::Matrix3<f64> {
        nalgebra::Matrix3::zeros()
    }

    /// Sets the held sample from the current state at the context's height (AGL), airspeed and
    /// axes, then propagates the state exactly over `ctx.dt_s`.
    fn advance(&mut self, ctx: &WindStepContext) {
        let h = (-ctx.position_ned_m.z).max(0.0);
        let v = ctx.airspeed_mps.max(0.0);
        let dt = ctx.dt_s.max(0.0);
        let c = self.step_matrices(h, v, dt);

        if let DrydenAxes::AirVelocity { mean_wind_ne_mps } = self.config.axes {
            let ax = ctx.velocity_ned_mps.x - mean_wind_ne_mps[0];
            let ay = ctx.velocity_ned_mps.y - mean_wind_ne_mps[1];
            let n2 = ax * ax + ay * ay;
            if n2 > 1e-2 {
                let inv = 1.0 / n2.sqrt();
                self.heading_cs = (ax * inv, ay * inv);
            }
        }
        let out = second_order_output();
        let su = c.scales.sigma_u_mps * self.x_u;
        let sv = c.scales.sigma_v_mps * out.dot(&self.x_v);
        let sw = c.scales.sigma_w_mps * out.dot(&self.x_w);
        let (co, si) = self.heading_cs;
        self.sample_uvw_mps = Vector3::new(su, sv, sw);
        self.sample_ned_mps = Vector3::new(su * co - sv * si, su * si + sv * co, sw);

        let n0 = self.normal();
        let nv = Vector2::new(self.normal(), self.normal());
        let nw = Vector2::new(self.normal(), self.normal());
        self.x_u = c.u.phi * self.x_u + c.u.noise_sd * n0;
        self.x_v = c.v.phi * self.x_v + c.v.chol_q * nv;
        self.x_w = c.w.phi * self.x_w + c.w.chol_q * nw;
    }

    /// Re-seeds the generator with `seed`, redraws the state from the stationary distribution,
    /// zeroes the held sample and returns the axes to their initial heading.
    fn reset(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self.x_u = self.normal();
        self.x_v = Vector2::new(self.normal(), self.normal()) * 0.5;
        self.x_w = Vector2::new(self.normal(), self.normal()) * 0.5;
        self.heading_cs = self.initial_heading();
        self.sample_uvw_mps = Vector3::zeros();
        self.sample_ned_mps = Vector3::zeros();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::units::{ft_to_m, m_to_ft};

    fn ctx(h_m: f64, v_mps: f64, dt_s: f64) -> WindStepContext {
        WindStepContext {
            t_s: 0.0,
            dt_s,
            position_ned_m: Vector3::new(0.0, 0.0, -h_m),
            velocity_ned_mps: Vector3::new(v_mps, 0.0, 0.0),
            airspeed_mps: v_mps,
        }
    }

    /// Fixed axes (u north, v east, w down) so NED components are the channels.
    fn field(seed: u64) -> Dryden {
        Dryden::from_config(DrydenConfig {
            w20_mps: TurbulenceIntensity::Moderate.w20_mps(),
            axes: DrydenAxes::FixedHeading { u_heading_rad: 0.0 },
            seed,
        })
    }

    #[test]
    fn scales_match_mil_f_8785c() {
        // §7 fact 11 and the §3.1 table (W20 = 30 kt, σ_w = 5.063 ft/s).
        let w20 = kt_to_mps(30.0);
        let s = dryden_scales(ft_to_m(100.0), w20);
        assert!((m_to_ft(s.l_u_m) - 505.17).abs() < 5e-3);
        assert!((m_to_ft(s.l_v_m) - 505.17).abs() < 5e-3);
        assert!((m_to_ft(s.l_w_m) - 100.0).abs() < 1e-9);
        assert!((s.sigma_u_mps / s.sigma_w_mps - 1.7158).abs() < 5e-5);
        assert!((m_to_ft(s.sigma_w_mps) - 5.063).abs() < 5e-4);
        let s = dryden_scales(ft_to_m(1000.0), w20);
        assert!(
            (m_to_ft(s.l_u_m) - 1000.0).abs() < 1e-6 && (m_to_ft(s.l_w_m) - 1000.0).abs() < 1e-9
        );
        assert!((s.sigma_u_mps / s.sigma_w_mps - 1.0).abs() < 1e-12);
        for (h, lu, ratio) in [
            (10.0, 75.64, 1.9630),
            (20.0, 143.59, 1.9291),
            (50.0, 310.79, 1.8386),
            (200.0, 725.79, 1.5367),
            (300.0, 840.24, 1.4096),
            (500.0, 944.66, 1.2362),
        ] {
            let s = dryden_scales(ft_to_m(h), w20);
            assert!((m_to_ft(s.l_u_m) - lu).abs() < 5e-3, "{h} ft");
            assert!(
                (s.sigma_u_mps / s.sigma_w_mps - ratio).abs() < 5e-5,
                "{h} ft"
            );
        }
        // 10 ft clip, blend, constant above 2000 ft, continuity at 1000 and 2000 ft.
        assert_eq!(dryden_scales(0.0, w20), dryden_scales(ft_to_m(10.0), w20));
        assert_eq!(dryden_scales(-5.0, w20), dryden_scales(ft_to_m(10.0), w20));
        assert!((m_to_ft(dryden_scales(ft_to_m(1500.0), w20).l_w_m) - 1375.0).abs() < 1e-9);
        assert!((m_to_ft(dryden_scales(ft_to_m(5000.0), w20).l_u_m) - 1750.0).abs() < 1e-9);
        for h_ft in [1000.0, 2000.0] {
            let a = dryden_scales(ft_to_m(h_ft - 1e-6), w20);
            let b = dryden_scales(ft_to_m(h_ft + 1e-6), w20);
            assert!(
                (a.l_u_m - b.l_u_m).abs() < 1e-5 && (a.sigma_u_mps - b.sigma_u_mps).abs() < 1e-9
            );
        }
        assert!((TurbulenceIntensity::Severe.w20_mps() - kt_to_mps(45.0)).abs() < 1e-12);
        assert!((TurbulenceIntensity::Light.w20_kt() - 15.0).abs() < 1e-12);
    }

    #[test]
    fn u_channel_phi_reference() {
        // §7 fact 12: Φ_u = 0.994540 for V = 230 ft/s, T = 0.02 s, L_u = 840.24 ft (h = 300 ft).
        let l_u_ft = m_to_ft(dryden_scales(ft_to_m(300.0), 1.0).l_u_m);
        let step = first_order_step(230.0 * 0.02 / l_u_ft);
        assert!((step.phi - 0.994540).abs() < 5e-7, "{}", step.phi);
        assert!((step.phi * step.phi + step.noise_sd * step.noise_sd - 1.0).abs() < 1e-15);
    }

    #[test]
    fn closed_form_equals_van_loan() {
        // Normalized system, and the physical system of §3.2 (τ in seconds) as an independent
        // reference that shares no code with the closed form.
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -1.0, -2.0]);
        let bbt = DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 0.0, 1.0]);
        for theta in [1e-4, 1e-3, 0.0123, 0.0999, 0.1001, 0.5, 2.0, 7.0] {
            let cf = second_order_step(theta);
            let (phi, q) = van_loan(&a, &bbt, theta);
            for i in 0..2 {
                for j in 0..2 {
                    assert!((cf.phi[(i, j)] - phi[(i, j)]).abs() < 1e-14, "Φ θ={theta}");
                    let err = (cf.q[(i, j)] - q[(i, j)]).abs();
                    assert!(
                        err < 1e-14 + 1e-12 * q[(i, j)].abs(),
                        "Q θ={theta}: {err:e}"
                    );
                }
            }
            assert!((cf.chol_q * cf.chol_q.transpose() - cf.q).amax() < 1e-16);
            // First-order channel: Van Loan of x' = −x + √2 n.
            let (p1, q1) = van_loan(
                &DMatrix::from_element(1, 1, -1.0),
                &DMatrix::from_element(1, 1, 2.0),
                theta,
            );
            let f = first_order_step(theta);
            assert!((p1[(0, 0)] - f.phi).abs() < 1e-15);
            assert!((q1[(0, 0)] - f.noise_sd * f.noise_sd).abs() < 1e-14);
        }
        // Small-θ series against the hand expansion of ∫₀^θ s²(1 − 2s + 2s² − 4s³/3) ds
        // = θ³/3 − θ⁴/2 + 2θ⁵/5 − 2θ⁶/9 (next term ≈ 0.095 θ⁷).
        let t: f64 = 1e-3;
        let q11 = second_order_step(t).q[(0, 0)];
        let taylor = t.powi(3) / 3.0 - t.powi(4) / 2.0 + 0.4 * t.powi(5) - 2.0 / 9.0 * t.powi(6);
        assert!(
            (q11 - taylor).abs() < 0.2 * t.powi(7),
            "{q11:e} vs {taylor:e}"
        );
        // The series and the closed form agree where they switch (θ = 0.1).
        let below = second_order_step(0.1 - 1e-15).q[(0, 0)];
        let above = second_order_step(0.1).q[(0, 0)];
        assert!((below - above).abs() < 1e-16, "{below:e} {above:e}");
    }

    /// Solves the discrete Lyapunov equation `P = Φ P Φᵀ + Q` by vectorization.
    fn discrete_lyapunov(phi: &DMatrix<f64>, q: &DMatrix<f64>) -> DMatrix<f64> {
        let n = phi.nrows();
        let k = phi.kronecker(phi);
        let lhs = DMatrix::identity(n * n, n * n) - k;
        let vec_q = DMatrix::from_column_slice(n * n, 1, q.as_slice());
        let vec_p = lhs.lu().solve(&vec_q).expect("solvable");
        DMatrix::from_column_slice(n, n, vec_p.as_slice())
    }

    #[test]
    fn discrete_stationary_variance_is_sigma_squared() {
        // Physical w filter at h = 100 ft, V = 70 m/s, T = 0.01 s: A = [[0,1],[−1/τ²,−2/τ]],
        // B = (0, 1), output (K/τ²)(x₁ + √3τx₂), K = σ√τ. Discretized with Van Loan in seconds.
        let s = dryden_scales(ft_to_m(100.0), kt_to_mps(30.0));
        for (l, sigma) in [(s.l_w_m, s.sigma_w_mps), (s.l_v_m, s.sigma_v_mps)] {
            for (v, dt) in [(70.0, 0.01), (70.0, 0.1), (5.0, 0.02)] {
                let tau: f64 = l / v;
                let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -1.0 / (tau * tau), -2.0 / tau]);
                let bbt = DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 0.0, 1.0]);
                let (phi, q) = van_loan(&a, &bbt, dt);
                let p = discrete_lyapunov(&phi, &q);
                let k = sigma * tau.sqrt() / (tau * tau);
                let c = DMatrix::from_row_slice(1, 2, &[k, k * SQRT3 * tau]);
                let var = (&c * &p * c.transpose())[(0, 0)];
                assert!(
                    (var / (sigma * sigma) - 1.0).abs() < 1e-9,
                    "physical: {var}"
                );
                // The normalized closed form used by the field: C P Cᵀ = 1 and P = I/4.
                let cf = second_order_step(v * dt / l);
                let pn = discrete_lyapunov(
                    &DMatrix::from_column_slice(2, 2, cf.phi.as_slice()),
                    &DMatrix::from_column_slice(2, 2, cf.q.as_slice()),
                );
                let o = second_order_output();
                let varn = o[0] * o[0] * pn[(0, 0)]
                    + 2.0 * o[0] * o[1] * pn[(0, 1)]
                    + o[1] * o[1] * pn[(1, 1)];
                assert!((varn - 1.0).abs() < 1e-10, "normalized: {varn}");
                assert!((pn[(0, 0)] - 0.25).abs() < 1e-10 && pn[(0, 1)].abs() < 1e-10);
            }
        }
    }

    /// Sample variance and lag autocovariances (known zero mean) of a series, normalized by σ².
    fn normalized_autocov(x: &[f64], sigma: f64, lags: &[usize]) -> (f64, Vec<f64>) {
        let n = x.len();
        let var = x.iter().map(|v| v * v).sum::<f64>() / n as f64 / (sigma * sigma);
        let ac = lags
            .iter()
            .map(|&k| {
                (0..n - k).map(|i| x[i] * x[i + k]).sum::<f64>() / (n - k) as f64 / (sigma * sigma)
            })
            .collect();
        (var, ac)
    }

    /// Bartlett's large-N standard deviations of the normalized variance estimate and of the
    /// lag-k autocovariance estimates, from the theoretical autocorrelation `rho` (per sample).
    fn sampling_sd(
        rho: &dyn Fn(i64) -> f64,
        n: usize,
        lags: &[usize],
        m_max: i64,
    ) -> (f64, Vec<f64>) {
        let s2: f64 = (-m_max..=m_max).map(|m| rho(m).powi(2)).sum();
        let sd_var = (2.0 * s2 / n as f64).sqrt();
        let sd_ac = lags
            .iter()
            .map(|&k| {
                let k = k as i64;
                let s: f64 = (-m_max..=m_max)
                    .map(|m| rho(m).powi(2) + rho(m + k) * rho(m - k))
                    .sum();
                (s / n as f64).sqrt()
            })
            .collect();
        (sd_var, sd_ac)
    }

    #[test]
    fn long_run_variance_and_autocorrelation() {
        // h = 100 ft, V = 70 m/s, T = 0.05 s, 1e6 steps. Exact discretization is exact for any
        // T, so a coarse step gives more independent samples per run.
        let (h, v, dt, n) = (ft_to_m(100.0), 70.0, 0.05, 1_000_000usize);
        let mut d = field(42);
        let s = d.scales_at(h);
        let c = ctx(h, v, dt);
        let (mut us, mut vs, mut ws) = (
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
        );
        for _ in 0..n {
            d.advance(&c);
            let x = d.wind_ned_mps(&Vector3::zeros(), 0.0);
            us.push(x.x);
            vs.push(x.y);
            ws.push(x.z);
        }
        let xi = v * dt; // separation per lag, m
        let mut checked = 0;
        for (series, sigma, l, first) in [
            (&us, s.sigma_u_mps, s.l_u_m, true),
            (&vs, s.sigma_v_mps, s.l_v_m, false),
            (&ws, s.sigma_w_mps, s.l_w_m, false),
        ] {
            let theta = xi / l;
            let rho = move |m: i64| {
                let z = (m.abs() as f64) * theta;
                if first {
                    (-z).exp()
                } else {
                    (1.0 - 0.5 * z) * (-z).exp()
                }
            };
            // Lags at ξ/L ≈ 0.5, 1, 2, 3.
            let lags: Vec<usize> = [0.5, 1.0, 2.0, 3.0]
                .iter()
                .map(|r| ((r / theta).round() as usize).max(1))
                .collect();
            let (var, ac) = normalized_autocov(series, sigma, &lags);
            let m_max = (60.0 / theta) as i64;
            let (sd_var, sd_ac) = sampling_sd(&rho, n, &lags, m_max);
            assert!(
                (var - 1.0).abs() < 5.0 * sd_var,
                "variance {var} ± {sd_var} (L = {l})"
            );
            for (i, &k) in lags.iter().enumerate() {
                let expect = rho(k as i64);
                assert!(
                    (ac[i] - expect).abs() < 5.0 * sd_ac[i],
                    "lag {k}: {} vs {expect} ± {}",
                    ac[i],
                    sd_ac[i]
                );
                checked += 1;
            }
            println!(
                "L = {l:.2} m, θ = {theta:.4}: var/σ² = {var:.4} (sd {sd_var:.4}), ac = {ac:?}"
            );
        }
        assert_eq!(checked, 12);
        // Low-altitude branch (AGL): σ_u/σ_w of the samples ≈ 1.7158 at 100 ft.
        let su = (us.iter().map(|x| x * x).sum::<f64>() / n as f64).sqrt();
        let sw = (ws.iter().map(|x| x * x).sum::<f64>() / n as f64).sqrt();
        assert!((su / sw / 1.7158 - 1.0).abs() < 0.05, "{}", su / sw);
    }

    #[test]
    fn seeding_is_reproducible() {
        let run = |d: &mut Dryden| -> Vec<Vector3<f64>> {
            (0..2000)
                .map(|i| {
                    let h = 300.0 - 0.04 * i as f64;
                    d.advance(&ctx(h, 72.0 + 0.001 * i as f64, 0.01));
                    d.wind_ned_mps(&Vector3::zeros(), 0.0)
                })
                .collect()
        };
        let a = run(&mut field(7));
        let b = run(&mut field(7));
        assert_eq!(a, b);
        let c = run(&mut field(8));
        assert!(a.iter().zip(&c).all(|(x, y)| x != y));
        // reset(seed) restarts the identical sequence.
        let mut d = field(123);
        let _ = run(&mut d);
        d.reset(7);
        assert_eq!(run(&mut d), a);
        // Before the first advance the held sample is zero.
        assert_eq!(
            field(1).wind_ned_mps(&Vector3::zeros(), 0.0),
            Vector3::zeros()
        );
    }

    #[test]
    fn uses_height_above_ground() {
        // The field's σ, L come from h = −D of the NED position (above the runway threshold):
        // at 100 ft AGL the low-altitude branch applies whatever the airport elevation.
        let mut d = field(3);
        d.advance(&ctx(ft_to_m(100.0), 70.0, 0.01));
        let c = d.cache.expect("cached");
        assert_eq!(
            c.scales,
            dryden_scales(ft_to_m(100.0), TurbulenceIntensity::Moderate.w20_mps())
        );
        assert!((c.scales.sigma_u_mps / c.scales.sigma_w_mps - 1.7158).abs() < 5e-5);
    }

    #[test]
    fn axes_follow_air_velocity_and_zero_speed_is_safe() {
        let mut d = Dryden::from_config(DrydenConfig {
            w20_mps: 15.0,
            axes: DrydenAxes::AirVelocity {
                mean_wind_ne_mps: [0.0, -10.0],
            },
            seed: 5,
        });
        // Ground velocity (0, 60) with a mean wind (0, −10): air velocity (0, 70), heading east.
        let mut c = ctx(100.0, 70.0, 0.01);
        c.velocity_ned_mps = Vector3::new(0.0, 60.0, 0.0);
        d.advance(&c);
        let uvw = d.sample_uvw_mps();
        let ned = d.wind_ned_mps(&Vector3::zeros(), 0.0);
        assert!((ned.y - uvw.x).abs() < 1e-12 && (ned.x + uvw.y).abs() < 1e-12 && ned.z == uvw.z);
        // Zero airspeed and zero step: finite, state frozen.
        for _ in 0..3 {
            d.advance(&ctx(0.0, 0.0, 0.0));
            assert!(
                d.wind_ned_mps(&Vector3::zeros(), 0.0)
                    .iter()
                    .all(|x| x.is_finite())
            );
        }
        assert_eq!(
            d.wind_jacobian_ned_per_s(&Vector3::zeros(), 0.0),
            nalgebra::Matrix3::zeros()
        );
        assert_eq!(
            d.wind_rate_along_path_ned_mps2(&Vector3::zeros(), &c.velocity_ned_mps, 0.0),
            Vector3::zeros()
        );
    }

    /// Cost of `advance` on a descending approach (h and V change every step).
    /// `cargo test --release --lib wind::dryden::tests::bench_advance -- --ignored --nocapture`
    #[test]
    #[ignore = "timing benchmark"]
    fn bench_advance() {
        let mut d = field(1);
        let n = 10_000_000;
        let mut acc = Vector3::zeros();
        let t0 = std::time::Instant::now();
        for i in 0..n {
            let h = 450.0 - 4e-5 * i as f64;
            d.advance(&ctx(h, 75.0 - 1e-6 * i as f64, 0.01));
            acc += d.wind_ned_mps(&Vector3::zeros(), 0.0);
        }
        let varying = t0.elapsed().as_secs_f64() / n as f64 * 1e9;
        let c = ctx(100.0, 75.0, 0.01);
        let t0 = std::time::Instant::now();
        for _ in 0..n {
            d.advance(&c);
            acc += d.wind_ned_mps(&Vector3::zeros(), 0.0);
        }
        let fixed = t0.elapsed().as_secs_f64() / n as f64 * 1e9;
        println!(
            "advance: {varying:.1} ns (h, V varying), {fixed:.1} ns (fixed, cached) [{}]",
            acc.norm()
        );
    }
}

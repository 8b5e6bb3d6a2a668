//! Wind fields: the [`WindField`] trait, the downburst models, turbulence, steady wind with a
//! shear profile, sums of fields, and the F-factor hazard index.
//!
//! Conventions: every field returns the **air-mass velocity relative to the ground in NED**
//! (`wind_ned_mps`: north, east, down components; a downdraft has a positive down component).
//! Positions are NED metres with the origin on the runway threshold, so the height above ground
//! over flat terrain is `-position_ned_m.z`. Time is simulation time in seconds.
//!
//! Stochastic components (Dryden turbulence) hold their state explicitly: the simulator calls
//! [`WindField::advance`] once per physics step (outside the RK4 stages), and the field is held
//! constant over the step. Deterministic fields ignore `advance`.

use nalgebra::{Matrix3, Vector3};

pub mod dryden;
pub mod ffactor;
pub mod oseguera_bowles;
pub mod shear;
pub mod vicroy;
pub mod vortex_ring;

/// What a stochastic wind component needs to advance one physics step.
#[derive(Debug, Clone, Copy)]
pub struct WindStepContext {
    /// Simulation time at the start of the step, s.
    pub t_s: f64,
    /// Step length, s.
    pub dt_s: f64,
    /// Aircraft position, NED, m.
    pub position_ned_m: Vector3<f64>,
    /// Aircraft velocity relative to the ground, NED, m/s.
    pub velocity_ned_mps: Vector3<f64>,
    /// True airspeed, m/s (the frozen-turbulence transport speed).
    pub airspeed_mps: f64,
}

/// A wind field in the NED world frame.
///
/// Implementations must be pure functions of `(position, time)` apart from the explicit
/// stochastic state advanced by [`advance`](WindField::advance) and re-seeded by
/// [`reset`](WindField::reset).
pub trait WindField: Send + Sync + std::fmt::Debug {
    /// Wind (air-mass velocity over the ground), NED, m/s, at `position_ned_m` and `t_s`.
    fn wind_ned_mps(&self, position_ned_m: &Vector3<f64>, t_s: f64) -> Vector3<f64>;

    /// Spatial Jacobian `J[(i, j)] = ∂W_i/∂x_j`, NED, 1/s.
    ///
    /// The default is a central difference with a 0.5 m step, accurate to O(h²) for fields that
    /// vary over tens of metres or more; analytic fields may override it.
    fn wind_jacobian_ned_per_s(&self, position_ned_m: &Vector3<f64>, t_s: f64) -> Matrix3<f64> {
        const H_M: f64 = 0.5;
        let mut j = Matrix3::zeros();
        for axis in 0..3 {
            let mut dp = Vector3::zeros();
            dp[axis] = H_M;
            let plus = self.wind_ned_mps(&(position_ned_m + dp), t_s);
            let minus = self.wind_ned_mps(&(position_ned_m - dp), t_s);
            j.set_column(axis, &((plus - minus) / (2.0 * H_M)));
        }
        j
    }

    /// Local time derivative `∂W/∂t` at a fixed point, NED, m/s². Default: zero (steady field).
    fn wind_time_derivative_ned_mps2(
        &self,
        _position_ned_m: &Vector3<f64>,
        _t_s: f64,
    ) -> Vector3<f64> {
        Vector3::zeros()
    }

    /// Total rate of change of the wind seen by a point moving with ground velocity
    /// `velocity_ned_mps`: `Ẇ = J·v + ∂W/∂t`, NED, m/s² (the paper's wind-rate term before it is
    /// transformed to body axes).
    fn wind_rate_along_path_ned_mps2(
        &self,
        position_ned_m: &Vector3<f64>,
        velocity_ned_mps: &Vector3<f64>,
        t_s: f64,
    ) -> Vector3<f64> {
        self.wind_jacobian_ned_per_s(position_ned_m, t_s) * velocity_ned_mps
            + self.wind_time_derivative_ned_mps2(position_ned_m, t_s)
    }

    /// Advance stochastic state by one physics step. Deterministic fields do nothing.
    fn advance(&mut self, _ctx: &WindStepContext) {}

    /// Re-seed and reset stochastic state. Deterministic fields do nothing.
    fn reset(&mut self, _seed: u64) {}
}

/// No wind.
#[derive(Debug, Clone, Copy, Default)]
pub struct Calm;

impl WindField for Calm {
    fn wind_ned_mps(&self, _p: &Vector3<f64>, _t: f64) -> Vector3<f64> {
        Vector3::zeros()
    }
    fn wind_jacobian_ned_per_s(&self, _p: &Vector3<f64>, _t: f64) -> Matrix3<f64> {
        Matrix3::zeros()
    }
}

/// A uniform, steady wind (the same vector everywhere, at every time).
#[derive(Debug, Clone, Copy)]
pub struct UniformWind {
    /// Wind, NED, m/s.
    pub wind_ned_mps: Vector3<f64>,
}

impl WindField for UniformWind {
    fn wind_ned_mps(&self, _p: &Vector3<f64>, _t: f64) -> Vector3<f64> {
        self.wind_ned_mps
    }
    fn wind_jacobian_ned_per_s(&self, _p: &Vector3<f64>, _t: f64) -> Matrix3<f64> {
        Matrix3::zeros()
    }
}

/// The sum of several wind fields (superposition). Each stochastic component keeps its own
/// state; [`reset`](WindField::reset) gives component `i` the seed `seed + i` mixed by SplitMix64,
/// so components never share a random stream.
#[derive(Debug, Default)]
pub struct WindSum {
    /// The components, summed in order.
    pub components: Vec<Box<dyn WindField>>,
}

impl WindSum {
    /// A sum of the given components.
    pub fn new(components: Vec<Box<dyn WindField>>) -> Self {
        Self { components }
    }
}

/// SplitMix64 finaliser: decorrelates nearby seeds.
pub fn mix_seed(seed: u64) -> u64 {
    let mut z = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl WindField for WindSum {
    fn wind_ned_mps(&self, p: &Vector3<f64>, t: f64) -> Vector3<f64> {
        let mut w = Vector3::zeros();
        for c in &self.components {
            w += c.wind_ned_mps(p, t);
        }
        w
    }
    fn wind_jacobian_ned_per_s(&self, p: &Vector3<f64>, t: f64) -> Matrix3<f64> {
        let mut j = Matrix3::zeros();
        for c in &self.components {
            j += c.wind_jacobian_ned_per_s(p, t);
        }
        j
    }
    fn wind_time_derivative_ned_mps2(&self, p: &Vector3<f64>, t: f64) -> Vector3<f64> {
        let mut d = Vector3::zeros();
        for c in &self.components {
            d += c.wind_time_derivative_ned_mps2(p, t);
        }
        d
    }
    fn advance(&mut self, ctx: &WindStepContext) {
        for c in &mut self.components {
            c.advance(ctx);
        }
    }
    fn reset(&mut self, seed: u64) {
        for (i, c) in self.components.iter_mut().enumerate() {
            c.reset(mix_seed(seed.wrapping_add(i as u64)));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sum_is_sum_of_parts_and_rate_is_jacobian_times_velocity() {
        let a = UniformWind {
            wind_ned_mps: Vector3::new(1.0, 2.0, 3.0),
        };
        let b = UniformWind {
            wind_ned_mps: Vector3::new(-0.5, 0.0, 1.0),
        };
        let s = WindSum::new(vec![Box::new(a), Box::new(b)]);
        let p = Vector3::new(10.0, -3.0, -100.0);
        assert_eq!(s.wind_ned_mps(&p, 0.0), Vector3::new(0.5, 2.0, 4.0));
        assert_eq!(
            s.wind_rate_along_path_ned_mps2(&p, &Vector3::new(70.0, 0.0, 3.0), 0.0),
            Vector3::zeros()
        );
    }
}

//! What a windshear system computes from its telemetry: the estimator shared by the advisory
//! daemon (`daemon::guidance`, on the MAVLink messages it receives) and the sensor model (on the
//! same messages, encoded from the simulator). Pure and deterministic.
//!
//! * Airspeed = VFR_HUD TAS; its rate a first-order-filtered (τ = [`RATE_FILTER_S`]) difference
//!   of successive samples ([`RateEstimator`]).
//! * Height = GLOBAL_POSITION_INT relative altitude; vertical speed = −v_D of its velocity;
//!   attitude and rates = ATTITUDE; α, β = AOA_SSA; throttle = the VFR_HUD lever.
//! * Surface positions are not streamed: the last commanded surfaces passed through the
//!   actuator model of the profile (position limits, then the rate limit over the time since the
//!   previous tick), starting from, and returning to after a release, the trim
//!   ([`SurfaceEstimate`]).
//! * Wind, as a reactive windshear system computes it from air data and inertial data: the
//!   air-relative velocity `v_air = R_nb · V (cos α cos β, sin β, sin α cos β)` (TAS, attitude,
//!   vanes) and the inertial velocity over the ground `v_g` give `W = v_g − v_air`
//!   ([`air_data_wind_ned_mps`]); `W_x = W·x̂` along the horizontal air velocity, and
//!   `W_h = −W_D = ḣ_inertial − V_air,up` (inertial against air-mass vertical speed).
//! * F-factor `F = Ẇx/g − W_h/V`: `Ẇx` the same filtered difference of `W_x` (i.e. the
//!   along-path inertial acceleration minus the airspeed rate), and its trailing 1-km mean over
//!   the GLOBAL_POSITION_INT track. Lags: the 0.3 s filter plus half a sample period (0.05 s at
//!   10 Hz) of differencing, plus whatever latency the telemetry has.
//! * The compensated energy-loss term of the detector, `−Ẇx`: the same filtered wind rate,
//!   i.e. the airspeed rate less the inertial acceleration along the horizontal air path
//!   (GLOBAL_POSITION_INT's velocity differenced): zero in a manoeuvre in a steady wind.

use nalgebra::Vector3;
use shearguard_core::contract::Observation;
use shearguard_core::frames;
use shearguard_core::sim::actuators::Controls;
use shearguard_core::sim::aircraft::{ActuatorProfile, SurfaceLimits};
use shearguard_core::units::G0_MPS2;
use shearguard_core::wind::ffactor::{self, TrailingMeanF};
use shearguard_link::convert::{AirData, AoaSsa, Attitude, GlobalPosition};

/// Time constant of the airspeed-rate and wind-rate filters, s.
pub const RATE_FILTER_S: f64 = 0.3;
/// A gap between samples longer than this resets a rate estimate, s.
pub const RATE_MAX_GAP_S: f64 = 1.0;

/// A first-order-filtered derivative of a sampled signal, fed on new samples only.
#[derive(Debug, Clone, Default)]
pub struct RateEstimator {
    last: Option<(f64, f64)>,
    rate: Option<f64>,
}

impl RateEstimator {
    /// Feed a sample at time `t_s` (ignored unless newer than the last).
    pub fn push(&mut self, t_s: f64, v: f64) {
        match self.last {
            Some((t0, _)) if t_s <= t0 => return,
            Some((t0, v0)) if t_s - t0 <= RATE_MAX_GAP_S => {
                let dt = t_s - t0;
                let raw = (v - v0) / dt;
                let k = dt / (RATE_FILTER_S + dt);
                // The filter starts from a zero rate: a first difference over a short or
                // quantised interval is not a rate (it raised a 1-km-mean F warning at start-up).
                let r = self.rate.unwrap_or(0.0);
                let r = r + k * (raw - r);
                self.rate = Some(r);
            }
            _ => self.rate = None,
        }
        self.last = Some((t_s, v));
    }

    /// The rate (0 before two samples).
    pub fn rate(&self) -> f64 {
        self.rate.unwrap_or(0.0)
    }

    /// Forget everything.
    pub fn reset(&mut self) {
        *self = Self::default();
    }
}

/// The estimated surface positions (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceEstimate {
    /// The estimated positions (throttle unused).
    pub position: Controls,
    /// The last commanded (or advised) surfaces.
    pub target: Controls,
    t_s: Option<f64>,
}

impl SurfaceEstimate {
    /// At trim: the trim elevator, zero aileron and rudder, targets the same.
    pub fn trim(trim_elevator_rad: f64) -> Self {
        let trim = Controls {
            throttle: 0.0,
            elevator_rad: trim_elevator_rad,
            aileron_rad: 0.0,
            rudder_rad: 0.0,
        };
        Self {
            position: trim,
            target: trim,
            t_s: None,
        }
    }

    /// Advance to `now_s` towards the target through the profile's limits.
    pub fn advance(&mut self, now_s: f64, p: &ActuatorProfile) {
        let dt = self.t_s.map_or(0.0, |t| (now_s - t).clamp(0.0, 1.0));
        self.t_s = Some(now_s);
        let step = |pos: f64, target: f64, lim: &SurfaceLimits| {
            let target = if target.is_finite() {
                lim.clip(target)
            } else {
                pos
            };
            let max = lim.rate_radps * dt;
            pos + (target - pos).clamp(-max, max)
        };
        self.position.elevator_rad = step(
            self.position.elevator_rad,
            self.target.elevator_rad,
            &p.elevator,
        );
        self.position.aileron_rad = step(
            self.position.aileron_rad,
            self.target.aileron_rad,
            &p.aileron,
        );
        self.position.rudder_rad =
            step(self.position.rudder_rad, self.target.rudder_rad, &p.rudder);
    }
}

/// The air velocity, NED, m/s, from TAS, attitude and the vanes.
pub fn air_velocity_ned_mps(
    airspeed_tas_mps: f64,
    euler: frames::Euler,
    alpha_rad: f64,
    beta_rad: f64,
) -> Vector3<f64> {
    let (sa, ca) = alpha_rad.sin_cos();
    let (sb, cb) = beta_rad.sin_cos();
    let body = Vector3::new(ca * cb, sb, sa * cb) * airspeed_tas_mps;
    frames::ned_from_body(euler) * body
}

/// The wind from air data and inertial data: `W = v_ground − v_air`, NED, m/s.
pub fn air_data_wind_ned_mps(
    velocity_ned_mps: &Vector3<f64>,
    airspeed_tas_mps: f64,
    euler: frames::Euler,
    alpha_rad: f64,
    beta_rad: f64,
) -> Vector3<f64> {
    velocity_ned_mps - air_velocity_ned_mps(airspeed_tas_mps, euler, alpha_rad, beta_rad)
}

/// The samples one estimate needs (each the latest of its message).
#[derive(Debug, Clone, Copy)]
pub struct Samples<'a> {
    /// ATTITUDE.
    pub attitude: &'a Attitude,
    /// VFR_HUD.
    pub air: &'a AirData,
    /// GLOBAL_POSITION_INT.
    pub position: &'a GlobalPosition,
    /// AOA_SSA.
    pub aoa: &'a AoaSsa,
}

/// The estimator (see the module documentation).
#[derive(Debug, Clone)]
pub struct Estimator {
    /// The surface-position estimate.
    pub surfaces: SurfaceEstimate,
    trim_elevator_rad: f64,
    airspeed_rate: RateEstimator,
    wind_rate: RateEstimator,
    trail: TrailingMeanF,
    last_position_s: Option<f64>,
    wind_ned_mps: Vector3<f64>,
}

impl Estimator {
    /// A fresh estimator, surfaces at trim.
    pub fn new(trim_elevator_rad: f64) -> Self {
        Self {
            surfaces: SurfaceEstimate::trim(trim_elevator_rad),
            trim_elevator_rad,
            airspeed_rate: RateEstimator::default(),
            wind_rate: RateEstimator::default(),
            trail: TrailingMeanF::new(ffactor::F_AVERAGING_LENGTH_M),
            last_position_s: None,
            wind_ned_mps: Vector3::zeros(),
        }
    }

    /// The surfaces were commanded (or advised) `c`.
    pub fn commanded(&mut self, c: &Controls) {
        self.surfaces.target = *c;
    }

    /// Nobody commands any more: the estimate relaxes to trim.
    pub fn release(&mut self) {
        self.surfaces.target = SurfaceEstimate::trim(self.trim_elevator_rad).target;
    }

    /// Telemetry was lost: the rate estimates start again.
    pub fn reset_rates(&mut self) {
        self.airspeed_rate.reset();
        self.wind_rate.reset();
    }

    /// On the ground: the rates and the trailing 1-km mean start again (nothing measured while
    /// not flying counts once airborne).
    pub fn reset_hazard(&mut self) {
        self.reset_rates();
        self.trail = TrailingMeanF::new(ffactor::F_AVERAGING_LENGTH_M);
    }

    /// The last air-data wind estimate, NED, m/s.
    pub fn wind_ned_mps(&self) -> Vector3<f64> {
        self.wind_ned_mps
    }

    /// The observation at local time `now_s` (updates the rate estimators and the 1-km mean;
    /// `None` when a derived value is non-finite). Call [`SurfaceEstimate::advance`] on
    /// [`surfaces`](Self::surfaces) first.
    pub fn observe(&mut self, f: &Samples<'_>, now_s: f64) -> Option<Observation> {
        let air = f.air;
        self.airspeed_rate
            .push(air.received_s, air.airspeed_tas_mps);
        let v_ground = f.position.velocity_ned_mps;
        let a = f.attitude;
        let v_air = air_velocity_ned_mps(
            air.airspeed_tas_mps,
            a.euler,
            f.aoa.alpha_rad,
            f.aoa.beta_rad,
        );
        let w = v_ground - v_air;
        self.wind_ned_mps = w;
        let n = v_air.x.hypot(v_air.y);
        let x_hat = if n > 1e-6 {
            Vector3::new(v_air.x / n, v_air.y / n, 0.0)
        } else {
            Vector3::zeros()
        };
        self.wind_rate
            .push(f.position.received_s.max(air.received_s), w.dot(&x_hat));
        let v = air.airspeed_tas_mps.max(ffactor::MIN_AIRSPEED_MPS);
        let f_inst = self.wind_rate.rate() / G0_MPS2 - (-w.z) / v;
        if self.last_position_s != Some(f.position.received_s) {
            self.last_position_s = Some(f.position.received_s);
            self.trail.push(f.position.position_ned_m, f_inst);
        }
        let obs = Observation {
            t_s: now_s,
            airspeed_mps: air.airspeed_tas_mps,
            airspeed_rate_mps2: self.airspeed_rate.rate(),
            compensated_airspeed_rate_mps2: -self.wind_rate.rate(),
            height_m: f.position.height_m,
            vertical_speed_mps: -v_ground.z,
            pitch_rad: a.euler.pitch_rad,
            roll_rad: a.euler.roll_rad,
            yaw_rad: a.euler.yaw_rad,
            rates_body_radps: [
                a.omega_body_radps.x,
                a.omega_body_radps.y,
                a.omega_body_radps.z,
            ],
            alpha_rad: f.aoa.alpha_rad,
            beta_rad: f.aoa.beta_rad,
            throttle: air.throttle,
            elevator_rad: self.surfaces.position.elevator_rad,
            aileron_rad: self.surfaces.position.aileron_rad,
            rudder_rad: self.surfaces.position.rudder_rad,
            f_factor: f_inst,
            f_factor_1km: self.trail.mean_over_length(),
        };
        let finite = [
            obs.airspeed_rate_mps2,
            obs.compensated_airspeed_rate_mps2,
            obs.f_factor,
            obs.f_factor_1km,
            obs.vertical_speed_mps,
        ]
        .iter()
        .all(|x| x.is_finite());
        finite.then_some(obs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// In still air the air velocity is the inertial one, so the estimated wind is zero; with
    /// a uniform wind it is that wind, whatever the attitude (α, β consistent with it).
    #[test]
    fn air_data_wind_recovers_a_known_wind() {
        let euler = frames::Euler {
            roll_rad: 0.1,
            pitch_rad: 0.07,
            yaw_rad: 0.4,
        };
        let (alpha, beta, v) = (0.12, -0.02, 72.0);
        let v_air = air_velocity_ned_mps(v, euler, alpha, beta);
        assert!((v_air.norm() - v).abs() < 1e-12);
        let wind = Vector3::new(-8.0, 3.0, 6.0);
        let w = air_data_wind_ned_mps(&(v_air + wind), v, euler, alpha, beta);
        assert!((w - wind).norm() < 1e-12, "{w:?}");
    }

    #[test]
    fn rate_estimator_settles_on_a_ramp() {
        let mut r = RateEstimator::default();
        for k in 0..100 {
            let t = 0.1 * k as f64;
            r.push(t, 2.0 * t);
        }
        assert!((r.rate() - 2.0).abs() < 1e-9);
        r.push(20.0, 0.0); // a gap resets
        assert_eq!(r.rate(), 0.0);
    }

    /// The four messages of one 10 Hz instant: air velocity `tas` along pitch `theta` (α = 0,
    /// heading north, wings level), ground velocity `v_ground`, height `h`.
    fn estimate_at(
        est: &mut Estimator,
        t: f64,
        tas: f64,
        theta: f64,
        v_ground: Vector3<f64>,
        h: f64,
    ) -> Observation {
        let euler = frames::Euler {
            roll_rad: 0.0,
            pitch_rad: theta,
            yaw_rad: 0.0,
        };
        let attitude = Attitude {
            received_s: t,
            time_boot_s: t,
            euler,
            omega_body_radps: Vector3::zeros(),
        };
        let air = AirData {
            received_s: t,
            airspeed_eas_mps: tas,
            airspeed_tas_mps: tas,
            groundspeed_mps: v_ground.x.hypot(v_ground.y),
            heading_rad: 0.0,
            throttle: 0.5,
            alt_amsl_m: h,
            climb_rate_mps: -v_ground.z,
        };
        let position = GlobalPosition {
            received_s: t,
            time_boot_s: t,
            lat_deg: 0.0,
            lon_deg: 0.0,
            alt_amsl_m: h,
            height_m: h,
            position_ned_m: Vector3::new(v_ground.x * t, 0.0, -h),
            velocity_ned_mps: v_ground,
            heading_rad: Some(0.0),
        };
        let aoa = AoaSsa {
            received_s: t,
            time_s: t,
            alpha_rad: 0.0,
            beta_rad: 0.0,
        };
        est.observe(
            &Samples {
                attitude: &attitude,
                air: &air,
                position: &position,
                aoa: &aoa,
            },
            t,
        )
        .unwrap()
    }

    /// A steady pull-up in still air: airspeed falls at 3 m/s² while the path steepens (the
    /// ground velocity is the air velocity), so the airspeed rate settles at −3 m/s² and the
    /// compensated term stays at zero: the paper's trigger would fire, the compensated one
    /// cannot.
    #[test]
    fn steady_pull_up_in_calm_air_gives_zero_compensated_shear() {
        let mut est = Estimator::new(0.0);
        let mut last = None;
        for k in 0..60 {
            let t = 0.1 * k as f64;
            let tas = 75.0 - 3.0 * t;
            let theta = (0.02 * t).min(0.25);
            let v = air_velocity_ned_mps(
                tas,
                frames::Euler {
                    roll_rad: 0.0,
                    pitch_rad: theta,
                    yaw_rad: 0.0,
                },
                0.0,
                0.0,
            );
            let o = estimate_at(&mut est, t, tas, theta, v, 200.0);
            assert!(o.compensated_airspeed_rate_mps2.abs() < 1e-9, "{o:?}");
            assert!(o.f_factor.abs() < 1e-9, "{o:?}");
            last = Some(o);
        }
        let o = last.unwrap();
        assert!(
            (o.airspeed_rate_mps2 + 3.0).abs() < 1e-6,
            "{}",
            o.airspeed_rate_mps2
        );
    }

    /// A pure horizontal wind ramp in level flight: a tailwind growing at 1.5 m/s² with the
    /// airspeed held (the ground speed grows with the wind). `Ẇx` settles at 1.5 m/s², so
    /// F = Ẇx/g and the compensated term is −Ẇx.
    #[test]
    fn horizontal_wind_ramp_gives_f_equal_to_the_wind_rate_over_g() {
        let mut est = Estimator::new(0.0);
        let k_mps2 = 1.5;
        let mut last = None;
        for k in 0..60 {
            let t = 0.1 * k as f64;
            let v = Vector3::new(70.0 + k_mps2 * t, 0.0, 0.0);
            last = Some(estimate_at(&mut est, t, 70.0, 0.0, v, 200.0));
        }
        let o = last.unwrap();
        assert!(
            (o.compensated_airspeed_rate_mps2 + k_mps2).abs() < 1e-6,
            "{o:?}"
        );
        assert!(
            (o.f_factor - k_mps2 / G0_MPS2).abs() < 1e-7,
            "{}",
            o.f_factor
        );
        assert!(o.airspeed_rate_mps2.abs() < 1e-12);
    }
}

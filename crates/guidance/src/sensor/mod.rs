//! The sensor model: what the advisory daemon sees over MAVLink, for every controller
//! (campaign, training environment) — one implementation, so no controller is judged on
//! cleaner data than it will get. Pure and seeded.
//!
//! A [`SensorModel`] takes the simulator's true state at 10 Hz (the control rate), delayed by
//! the latency (to the physics step), adds white Gaussian noise of the stated σ ([`NOISE`] ×
//! `noise_scale`) to the sensed quantities, encodes the messages the daemon reads — ATTITUDE,
//! VFR_HUD, GLOBAL_POSITION_INT, AOA_SSA — with the vehicle endpoint's own encoder
//! (`link::convert`, so every field has MAVLink's type and scale: f32 radians and m/s, degE7,
//! mm, cm/s, whole-percent throttle, f32 degrees), decodes them as the daemon does
//! (`link::convert::Telemetry`), and runs the daemon's estimator ([`estimate::Estimator`]):
//! the airspeed rate differenced and filtered, the surface positions estimated from the
//! commands, the wind and the F-factor from air data and inertial data.
//!
//! [`WindEkf`] is the autopilot's WIND message as an EKF gives it (the vehicle endpoint sends
//! it): the air-data wind, lagged (first order, [`SensorConfig::wind_lag_s`]) and without a
//! vertical component (ArduPilot's EKF3 carries north and east wind states only).
//!
//! With `model = "true-state"` (the default, the paper's idealisation) nothing here runs: the
//! controllers see the simulator's state and the true-wind F-factor.

pub mod estimate;

use estimate::{Estimator, Samples};
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use shearguard_core::contract::Observation;
use shearguard_core::sim::Snapshot;
use shearguard_core::sim::actuators::Controls;
use shearguard_core::sim::aircraft::ActuatorProfile;
use shearguard_link::convert::{
    EncoderConfig, GeoOrigin, Telemetry, TelemetryEncoder, TelemetryKind,
};
use std::collections::VecDeque;

pub use shearguard_core::contract::sensing::{
    DEFAULT_WIND_LAG_S, MAX_LATENCY_S, SensorConfig, SensorConfigError, SensorMode,
};

/// The noise of one sensed input at `noise_scale = 1` (white, Gaussian, per 10 Hz sample). These
/// are stated assumptions for a transport's air-data/inertial/GNSS suite, not a fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseSigmas {
    /// Airspeed (EAS), m/s.
    pub airspeed_mps: f64,
    /// Roll and pitch, rad.
    pub roll_pitch_rad: f64,
    /// Heading, rad.
    pub yaw_rad: f64,
    /// Body rates, rad/s.
    pub rate_radps: f64,
    /// α and β vanes, rad.
    pub vane_rad: f64,
    /// Horizontal ground velocity, per component, m/s.
    pub velocity_horizontal_mps: f64,
    /// Vertical ground velocity, m/s.
    pub velocity_vertical_mps: f64,
    /// Height, m.
    pub height_m: f64,
    /// Horizontal position, per component, m.
    pub position_m: f64,
}

/// The σ at `noise_scale = 1` (see the README's table for the reasoning).
pub const NOISE: NoiseSigmas = NoiseSigmas {
    airspeed_mps: 0.3,
    roll_pitch_rad: 0.05 * std::f64::consts::PI / 180.0,
    yaw_rad: 0.1 * std::f64::consts::PI / 180.0,
    rate_radps: 0.05 * std::f64::consts::PI / 180.0,
    vane_rad: 0.1 * std::f64::consts::PI / 180.0,
    velocity_horizontal_mps: 0.05,
    velocity_vertical_mps: 0.1,
    height_m: 0.5,
    position_m: 0.5,
};

/// The messages the daemon reads (and the sensor model encodes).
pub const DAEMON_MESSAGES: [TelemetryKind; 4] = [
    TelemetryKind::Attitude,
    TelemetryKind::GlobalPositionInt,
    TelemetryKind::VfrHud,
    TelemetryKind::AoaSsa,
];

/// The geographic origin of the encoded positions (the vehicle endpoint's: Denver, at the field
/// elevation).
pub fn origin(field_elevation_m: f64) -> GeoOrigin {
    GeoOrigin::new(39.85, -104.67, field_elevation_m)
        .or_else(|_| GeoOrigin::new(39.85, -104.67, 0.0))
        .expect("a valid origin")
}

fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    StandardNormal.sample(rng)
}

/// The snapshot with the sensed quantities perturbed by `scale × NOISE` (the truth fields —
/// wind, F-factor — are left; nothing downstream of the sensor model reads them).
pub fn noisy(s: &Snapshot, scale: f64, rng: &mut ChaCha8Rng) -> Snapshot {
    if scale == 0.0 {
        return *s;
    }
    let n = NOISE;
    let mut o = *s;
    let mut g = |sigma: f64| scale * sigma * gauss(rng);
    let eas0 = shearguard_link::convert::eas_from_qbar_mps(s.qbar_pa);
    let eas = (eas0 + g(n.airspeed_mps)).max(0.0);
    o.qbar_pa = 0.5 * shearguard_core::sim::atmosphere::RHO0_KGPM3 * eas * eas;
    // TAS/EAS = 1/√σ at this height: the TAS the air-data computer derives.
    if eas0 > 0.0 {
        o.airspeed_mps = s.airspeed_mps * eas / eas0;
    }
    o.euler.roll_rad += g(n.roll_pitch_rad);
    o.euler.pitch_rad += g(n.roll_pitch_rad);
    o.euler.yaw_rad += g(n.yaw_rad);
    o.omega_body_radps += Vector3::new(g(n.rate_radps), g(n.rate_radps), g(n.rate_radps));
    o.alpha_rad += g(n.vane_rad);
    o.beta_rad += g(n.vane_rad);
    o.velocity_ned_mps += Vector3::new(
        g(n.velocity_horizontal_mps),
        g(n.velocity_horizontal_mps),
        g(n.velocity_vertical_mps),
    );
    o.vertical_speed_mps = -o.velocity_ned_mps.z;
    o.height_m += g(n.height_m);
    o.position_ned_m += Vector3::new(g(n.position_m), g(n.position_m), 0.0);
    o.position_ned_m.z = -o.height_m;
    o
}

/// The sensor model of one episode (see the module documentation).
#[derive(Debug, Clone)]
pub struct SensorModel {
    cfg: SensorConfig,
    profile: ActuatorProfile,
    lag_steps: usize,
    control_every: usize,
    queue: VecDeque<Snapshot>,
    rng: ChaCha8Rng,
    encoder: TelemetryEncoder,
    telemetry: Telemetry,
    estimator: Estimator,
    last: Option<Observation>,
    wind: WindEkf,
}

impl SensorModel {
    /// A sensor model for an episode whose physics step is `dt_s` and whose controller runs
    /// every `control_every` steps, starting in the state `initial` (also the state assumed
    /// before t = 0, when the latency reaches back before the start). `episode_seed` is mixed
    /// with the configuration's seed.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        cfg: &SensorConfig,
        profile: &ActuatorProfile,
        trim_elevator_rad: f64,
        field_elevation_m: f64,
        dt_s: f64,
        control_every: usize,
        episode_seed: u64,
        initial: &Snapshot,
    ) -> Self {
        let lag_steps = (cfg.latency_s / dt_s).round() as usize;
        let control_every = control_every.max(1);
        let prefill = lag_steps.div_ceil(control_every);
        let o = origin(field_elevation_m);
        let mut queue = VecDeque::with_capacity(prefill + 2);
        // Before t = 0 the aircraft was in the trimmed initial state (its clock is not moved
        // back: message times start at the boot offset).
        for _ in 0..prefill {
            queue.push_back(*initial);
        }
        Self {
            cfg: *cfg,
            profile: profile.clone(),
            lag_steps,
            control_every,
            queue,
            rng: ChaCha8Rng::seed_from_u64(shearguard_core::wind::mix_seed(
                episode_seed ^ cfg.seed.rotate_left(17) ^ 0x5345_4E53,
            )),
            encoder: TelemetryEncoder::new(EncoderConfig::new(o)),
            telemetry: Telemetry::new(o),
            estimator: Estimator::new(trim_elevator_rad),
            last: None,
            wind: WindEkf::new(cfg.wind_lag_s),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &SensorConfig {
        &self.cfg
    }

    /// The latency in physics steps.
    pub fn lag_steps(&self) -> usize {
        self.lag_steps
    }

    /// Whether physics step `k` is a sampling instant (`latency` before a control instant).
    /// Call [`sample`](Self::sample) there, before [`observe`](Self::observe) when both fall on
    /// the same step.
    pub fn samples_at(&self, k: usize) -> bool {
        (k + self.lag_steps).is_multiple_of(self.control_every)
    }

    /// Record the true state at a sampling instant.
    pub fn sample(&mut self, s: &Snapshot) {
        self.queue.push_back(*s);
    }

    /// The observation at a control instant, local time `now_s`: the oldest recorded sample,
    /// noisy, through MAVLink and the daemon's estimator. `truth` is used only if no sample
    /// was ever recorded or an estimate is non-finite at the very first instant.
    pub fn observe(&mut self, now_s: f64, truth: &Snapshot) -> Observation {
        let s = self.queue.pop_front().unwrap_or(*truth);
        let n = noisy(&s, self.cfg.noise_scale, &mut self.rng);
        for m in self.encoder.encode(&n, &DAEMON_MESSAGES) {
            self.telemetry.update(&m, now_s);
        }
        self.estimator.surfaces.advance(now_s, &self.profile);
        let t = &self.telemetry;
        let obs = match (&t.attitude, &t.air_data, &t.global_position, &t.aoa_ssa) {
            (Some(attitude), Some(air), Some(position), Some(aoa)) => self.estimator.observe(
                &Samples {
                    attitude,
                    air,
                    position,
                    aoa,
                },
                now_s,
            ),
            _ => None,
        };
        if obs.is_some() {
            self.wind.update_with(self.estimator.wind_ned_mps(), now_s);
        }
        let obs = obs
            .or(self.last)
            .unwrap_or_else(|| Observation::from_snapshot(truth));
        self.last = Some(obs);
        obs
    }

    /// The controller commanded `c` (the surface estimate moves towards it).
    pub fn commanded(&mut self, c: &Controls) {
        self.estimator.commanded(c);
    }

    /// The EKF-like wind estimate, NED, m/s (vertical 0).
    pub fn wind_estimate_ned_mps(&self) -> Vector3<f64> {
        self.wind.wind_ned_mps()
    }

    /// The air-data wind of the last observation, NED, m/s.
    pub fn air_data_wind_ned_mps(&self) -> Vector3<f64> {
        self.estimator.wind_ned_mps()
    }
}

/// An autopilot's WIND estimate, EKF-like: the air-data wind `v_g − v_air` (from the sensed
/// TAS, attitude and vanes), through a first-order lag of `tau_s`, horizontal only (ArduPilot's
/// EKF3 has north and east wind states; its WIND message's `speed_z` is 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindEkf {
    tau_s: f64,
    state: Option<(f64, Vector3<f64>)>,
}

impl WindEkf {
    /// A fresh estimate with time constant `tau_s`.
    pub fn new(tau_s: f64) -> Self {
        Self { tau_s, state: None }
    }

    /// Feed a (possibly noisy) snapshot at time `t_s`: its air-data wind from its TAS,
    /// attitude, vanes and ground velocity.
    pub fn update(&mut self, s: &Snapshot, t_s: f64) {
        let w = estimate::air_data_wind_ned_mps(
            &s.velocity_ned_mps,
            s.airspeed_mps,
            s.euler,
            s.alpha_rad,
            s.beta_rad,
        );
        self.update_with(w, t_s);
    }

    /// Feed an air-data wind measurement, NED, m/s, at time `t_s` (its vertical is dropped).
    pub fn update_with(&mut self, mut w: Vector3<f64>, t_s: f64) {
        w.z = 0.0;
        if !w.iter().all(|c| c.is_finite()) || !t_s.is_finite() {
            return;
        }
        self.state = Some(match self.state {
            Some((t0, est)) if t_s > t0 => {
                let k = 1.0 - (-(t_s - t0) / self.tau_s).exp();
                (t_s, est + k * (w - est))
            }
            Some(old) => old,
            None => (t_s, w),
        });
    }

    /// The estimate, NED, m/s (zero before the first update).
    pub fn wind_ned_mps(&self) -> Vector3<f64> {
        self.state.map_or_else(Vector3::zeros, |s| s.1)
    }

    /// The snapshot as the WIND message should describe it: its wind replaced by the estimate.
    pub fn apply(&self, s: &Snapshot) -> Snapshot {
        let mut o = *s;
        o.wind_ned_mps = self.wind_ned_mps();
        o
    }
}

//! The contract every decision layer shares: what a controller sees ([`Observation`]), what it
//! is told before an episode ([`EpisodeContext`]), what it is given each step ([`ControlInput`])
//! and what it returns (the four [`Controls`]), the [`Controller`] trait, and the windshear
//! warning ([`detector`]: a fixed time or the detector on the instruments).
//!
//! The controllers, the environment, the episode runner, the campaign and the daemon all meet
//! here; this module depends only on `sim`, `wind` (the F-factor threshold) and `units`, so a
//! change above it never reaches it (see `ARCHITECTURE.md`).

pub mod detector;
pub mod loops;
pub mod sensing;

use crate::sim::Snapshot;
use crate::sim::actuators::Controls;
use crate::sim::aircraft::ActuatorProfile;
use serde::{Deserialize, Serialize};

/// Tolerance on comparisons of simulation time with scheduled times, s.
pub const TIME_TOLERANCE_S: f64 = 1e-6;

/// What a controller sees: the instruments an air-data/inertial system and the engine and
/// surface position sensors provide, SI.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    /// Time, s.
    pub t_s: f64,
    /// True airspeed, m/s.
    pub airspeed_mps: f64,
    /// Its rate, m/s².
    pub airspeed_rate_mps2: f64,
    /// The airspeed rate less the inertial acceleration along the horizontal air path, m/s²:
    /// `−Ẇx`, the airspeed the air mass takes away (negative: a loss to a growing tailwind).
    /// Zero in any manoeuvre in a steady wind: a pull-up trades airspeed at this term's zero.
    /// From the true wind with true-state observations, from air data and inertial data
    /// (`Ẇx` of the F-factor) with the sensor model.
    #[serde(default)]
    pub compensated_airspeed_rate_mps2: f64,
    /// Height above the runway (radio altitude), m.
    pub height_m: f64,
    /// Vertical speed, m/s, positive up.
    pub vertical_speed_mps: f64,
    /// Pitch, rad.
    pub pitch_rad: f64,
    /// Roll, rad.
    pub roll_rad: f64,
    /// Heading (yaw), rad.
    pub yaw_rad: f64,
    /// Body rates p, q, r, rad/s.
    pub rates_body_radps: [f64; 3],
    /// Angle of attack, rad (vane).
    pub alpha_rad: f64,
    /// Sideslip, rad.
    pub beta_rad: f64,
    /// Throttle lever position.
    pub throttle: f64,
    /// Elevator position, rad.
    pub elevator_rad: f64,
    /// Aileron position, rad.
    pub aileron_rad: f64,
    /// Rudder position, rad.
    pub rudder_rad: f64,
    /// Instantaneous F-factor: from the true wind with true-state observations, as a reactive
    /// windshear system computes it (air data and inertial data) with the sensor model.
    pub f_factor: f64,
    /// Trailing 1-km mean F-factor.
    pub f_factor_1km: f64,
}

impl Observation {
    /// The instruments of a simulator snapshot.
    pub fn from_snapshot(s: &Snapshot) -> Self {
        Self {
            t_s: s.t_s,
            airspeed_mps: s.airspeed_mps,
            airspeed_rate_mps2: s.airspeed_rate_mps2,
            compensated_airspeed_rate_mps2: compensated_airspeed_rate_mps2(s),
            height_m: s.height_m,
            vertical_speed_mps: s.vertical_speed_mps,
            pitch_rad: s.euler.pitch_rad,
            roll_rad: s.euler.roll_rad,
            yaw_rad: s.euler.yaw_rad,
            rates_body_radps: [
                s.omega_body_radps.x,
                s.omega_body_radps.y,
                s.omega_body_radps.z,
            ],
            alpha_rad: s.alpha_rad,
            beta_rad: s.beta_rad,
            throttle: s.actuators.throttle,
            elevator_rad: s.actuators.elevator_rad,
            aileron_rad: s.actuators.aileron_rad,
            rudder_rad: s.actuators.rudder_rad,
            f_factor: s.f_factor,
            f_factor_1km: s.f_factor_1km,
        }
    }
}

/// `−Ẇx` of a snapshot: the true wind's rate along the path projected on the horizontal air
/// velocity, negated, m/s² (0 when the air velocity has no horizontal part).
pub fn compensated_airspeed_rate_mps2(s: &Snapshot) -> f64 {
    let air = s.velocity_ned_mps - s.wind_ned_mps;
    let h = air.x.hypot(air.y);
    if h < 1e-6 {
        return 0.0;
    }
    -(s.wind_rate_ned_mps2.x * air.x + s.wind_rate_ned_mps2.y * air.y) / h
}

/// What a controller knows about the episode before it starts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeContext {
    /// Commands that hold the trimmed approach.
    pub trim: Controls,
    /// Pitch at trim, rad.
    pub trim_pitch_rad: f64,
    /// Heading at the start, rad.
    pub initial_heading_rad: f64,
    /// Actuator limits.
    pub profile: ActuatorProfile,
    /// Stick-shaker α, rad.
    pub stick_shaker_alpha_rad: f64,
    /// Stall α of the outcome rule, rad.
    pub stall_alpha_rad: f64,
    /// Control period, s.
    pub control_period_s: f64,
    /// Seed for anything random in the controller.
    pub seed: u64,
    /// The seed the episode's turbulence was drawn with (`None`: the scenario's own seeds).
    pub wind_seed: Option<u64>,
    /// Approach or take-off (the recovery procedure has a take-off variant).
    #[serde(default)]
    pub phase: crate::approach::Phase,
    /// Whether the episode's warning comes from the detector (else at the scenario's fixed
    /// time): what a controller that plans ahead (the optimal bound) must plan with.
    #[serde(default)]
    pub detector_warning: bool,
}

/// One control decision's input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlInput {
    /// The instruments.
    pub obs: Observation,
    /// Time at which the windshear warning started, s, if it has.
    pub warning_since_s: Option<f64>,
}

/// A controller: observation → the four controls, called at the control rate (10 Hz).
///
/// Before the warning a controller should hold the approach (the trim commands); escape
/// controllers act from `warning_since_s`. Commands may exceed the actuator limits: the
/// actuators clip and rate-limit them (but well-behaved controllers respect them).
pub trait Controller: Send {
    /// A short name for tables and legends.
    fn name(&self) -> String;
    /// Prepare for a new episode (clear integrators, draw random parameters from the seed).
    fn reset(&mut self, ctx: &EpisodeContext);
    /// The commands for this control step.
    fn command(&mut self, input: &ControlInput) -> Controls;
    /// What a run-time assurance monitor around the controller did in this episode (`None`:
    /// the controller is not monitored).
    fn assurance(&self) -> Option<AssuranceCounts> {
        None
    }
    /// The pitch attitude the controller is flying toward after its last command, rad (`None`:
    /// it commands the surfaces without one, or it has not been asked since the warning). An
    /// autopilot that flies attitudes itself (ArduPlane's FBWA, SET_ATTITUDE_TARGET) is given
    /// this, so that it flies the controller's escape and not another one.
    fn pitch_reference_rad(&self) -> Option<f64> {
        None
    }
}

/// The height below which the warning's thrust rule applies (1,000 ft above the
/// runway), m.
pub const THRUST_RULE_HEIGHT_M: f64 = 304.8;

/// What a run-time assurance monitor did during one episode: the columns of a campaign's
/// `metrics.csv`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct AssuranceCounts {
    /// Interventions: hand-overs to the recovery function, entries into the α protection and
    /// into the thrust rule.
    pub interventions: u32,
    /// Time under the recovery function, s.
    pub recovery_time_s: f64,
    /// Time with the elevator limited by the α protection, s.
    pub alpha_limited_time_s: f64,
    /// Time with the throttle raised by the thrust rule, s.
    pub thrust_raised_time_s: f64,
}

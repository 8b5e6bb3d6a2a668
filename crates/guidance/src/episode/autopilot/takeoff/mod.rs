//! The take-off from the runway (docs/envelope.md#the-take-off-from-the-runway): the roll,
//! the rotation, the lift-off, gear up, and at the acceleration height the acceleration with
//! the flap retraction on the speed schedule and climb thrust.
//!
//! # The sequence (Boeing 737 FCTM, take-off and initial climb; the flap retraction schedule)
//! 1. **Roll**: take-off thrust, the elevator at its trim (neutral), wings level on the runway
//!    heading (ailerons), the yaw damper on the rudder; the gear carries the aircraft
//!    (`shearguard_core::sim::gear`).
//! 2. **Rotate** at V_R: a pitch-rate command, as a pilot's smooth pull: the rate
//!    [`ROTATION_RATE_RADPS`] (2.5°/s, the FCTM's "2 to 3 degrees per second"), tapering as the
//!    attitude nears [`INITIAL_PITCH_RAD`] (15°: `q_c = min(2.5°/s, (15° − θ)/`
//!    [`ROTATION_TAPER_S`]`)`), flown by a PI on the pitch-rate error straight to the elevator
//!    (`δe = δe_trim + K_q (q − q_c) + K_qi ∫(q − q_c)`, the integral frozen while the elevator
//!    is at a stop): while the nose wheel is on the runway the integral pulls the column aft
//!    until the elevator's moment about the main gear lifts the nose, then the rate loop holds
//!    the rotation rate. Lift-off follows when the lift carries the weight.
//! 3. **Initial climb**: once the rotation reaches 15°, speed on pitch at V2 + 15 kt around
//!    15° (slow lowers the nose), 5–20°, at the AFDS pitch rate; positive rate (the vertical
//!    speed above 1 m/s for 1 s with the main wheels clear) → gear up, up
//!    `go_around::GEAR_TRANSIT_S` later.
//! 4. **Acceleration height**: the thrust levers to climb thrust ([`CLIMB_LEVER_FRACTION`] of
//!    the take-off lever, an ESTIMATE: the 737's CLB N1 is a few per cent below the take-off
//!    N1); the speed command rises at [`ACCELERATION_MPS2`] to the flaps-up manoeuvre speed
//!    (speed on pitch: the nose comes down to accelerate); flaps 5 → 1 at the flaps-5
//!    manoeuvre speed, 1 → up at the flaps-1 manoeuvre speed, at the go-around's flap rate
//!    (`go_around::FLAP_RATE_PER_S` of the 25° flaps 30 → 5 travel, the same degrees per
//!    second).
//! 5. **Climb**: flaps up, climb thrust, speed on pitch at the flaps-up manoeuvre speed, on the
//!    runway heading.

use super::Autopilot;
use super::go_around::{FLAP_RATE_PER_S, GEAR_TRANSIT_S};
use shearguard_core::approach::TakeoffRun;
use shearguard_core::contract::Observation;
use shearguard_core::contract::loops;
use shearguard_core::sim::Snapshot;
use shearguard_core::sim::actuators::Controls;
use shearguard_core::sim::configuration::{
    ConfigurationState, FLAPS_1_FRACTION, FLAPS_UP_FRACTION,
};
use shearguard_core::sim::gear;

/// The rotation rate, rad/s (2.5°/s: Boeing 737 FCTM, "rotate at 2 to 3 degrees per second").
pub const ROTATION_RATE_RADPS: f64 = 2.5 * std::f64::consts::PI / 180.0;
/// The initial pitch attitude after rotation, rad (15°: FCTM, all engines).
pub const INITIAL_PITCH_RAD: f64 = 15.0 * std::f64::consts::PI / 180.0;
/// The rotation rate command tapers over this time to the initial pitch, s.
pub const ROTATION_TAPER_S: f64 = 2.0;
/// The rotation's elevator per pitch-rate error, rad/(rad/s) (module docs).
pub const ROTATION_RATE_GAIN_S: f64 = 4.0;
/// The rotation's elevator per integrated pitch-rate error, rad/rad.
pub const ROTATION_RATE_I: f64 = 2.0;
/// Climb thrust as a fraction of the take-off lever (an ESTIMATE).
pub const CLIMB_LEVER_FRACTION: f64 = 0.9;
/// The rate the speed command rises at after the acceleration height, m/s² (about 1.5 kt/s, an
/// ESTIMATE that leaves about half the excess thrust to the climb).
pub const ACCELERATION_MPS2: f64 = 0.75;
/// The main wheels this high (struts extended) count as off the ground for the autopilot, m.
pub const WHEELS_CLEAR_M: f64 = 0.3;
/// The flap travel between flaps 5 and up, `flap_fraction` per second (the go-around's
/// degrees per second: 25° per unit there, 5° per unit here).
pub const TAKEOFF_FLAP_RATE_PER_S: f64 = FLAP_RATE_PER_S * 25.0 / 5.0;

/// Where the take-off is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Stage {
    /// Rolling on the runway below V_R.
    Roll,
    /// Rotating to the initial pitch attitude (on the runway, then in the air).
    Rotate,
    /// Speed on pitch at V2 + 15 kt; gear up at positive rate.
    InitialClimb,
    /// Above the acceleration height: climb thrust, accelerating, flaps retracting.
    Accelerate,
    /// Flaps up: the climb at the flaps-up manoeuvre speed.
    Climb,
}

/// The take-off's state.
#[derive(Debug, Clone, PartialEq)]
pub struct Takeoff {
    /// The plan.
    pub run: TakeoffRun,
    /// The stage now.
    pub stage: Stage,
    /// The flaps and gear commanded.
    pub configuration: ConfigurationState,
    /// When the rotation started, s.
    pub rotation_s: Option<f64>,
    /// When the main wheels first left the ground, s.
    pub lift_off_s: Option<f64>,
    /// When the gear was selected up, s.
    pub gear_selected_s: Option<f64>,
    flap_target: f64,
    positive_for_s: f64,
    speed_cmd_mps: f64,
    speed_integral: f64,
    rate_integral: f64,
    last_t_s: Option<f64>,
}

impl Takeoff {
    /// The take-off of `run`, on the runway, flaps 5, gear down.
    pub fn new(run: TakeoffRun) -> Self {
        Self {
            run,
            stage: Stage::Roll,
            configuration: ConfigurationState::TAKEOFF_RUN,
            rotation_s: None,
            lift_off_s: None,
            gear_selected_s: None,
            flap_target: 1.0,
            positive_for_s: 0.0,
            speed_cmd_mps: run.initial_climb_eas_mps,
            speed_integral: 0.0,
            rate_integral: 0.0,
            last_t_s: None,
        }
    }

    /// The speed command now, EAS, m/s.
    pub fn speed_command_mps(&self) -> f64 {
        self.speed_cmd_mps
    }
}

impl Autopilot {
    /// The take-off in progress, if the scenario starts on the runway.
    pub fn takeoff(&self) -> Option<&Takeoff> {
        self.takeoff.as_ref()
    }

    /// The take-off's commands at this instant.
    pub(super) fn takeoff_command(&mut self, s: &Snapshot) -> Controls {
        let g = self.gains;
        let eas = self.eas_mps(s);
        let obs = Observation::from_snapshot(s);
        let p = self.profile.clone();
        let (pitch_now, lever_now) = (self.pitch_cmd_rad, self.lever);
        let Some(to) = self.takeoff.as_mut() else {
            return self.command(s);
        };
        let dt = to.last_t_s.map_or(0.0, |t| (s.t_s - t).max(0.0));
        to.last_t_s = Some(s.t_s);
        let run = to.run;
        let wheels_m = gear::main_wheel_height_m(s.height_m, s.euler.pitch_rad);
        if to.lift_off_s.is_none() && wheels_m > WHEELS_CLEAR_M {
            to.lift_off_s = Some(s.t_s);
        }
        // Positive rate → gear up.
        if to.lift_off_s.is_some() && s.vertical_speed_mps > 1.0 {
            to.positive_for_s += dt;
        } else {
            to.positive_for_s = 0.0;
        }
        if to.gear_selected_s.is_none() && to.positive_for_s >= 1.0 {
            to.gear_selected_s = Some(s.t_s);
        }
        if let Some(t) = to.gear_selected_s
            && s.t_s - t >= GEAR_TRANSIT_S
        {
            to.configuration.gear_up = true;
        }
        // Stages.
        match to.stage {
            Stage::Roll if eas >= run.v_r_mps => {
                to.stage = Stage::Rotate;
                to.rotation_s = Some(s.t_s);
            }
            Stage::Rotate
                if s.euler.pitch_rad >= INITIAL_PITCH_RAD - 0.5f64.to_radians()
                    && to.lift_off_s.is_some() =>
            {
                to.stage = Stage::InitialClimb;
            }
            Stage::InitialClimb
                if to.gear_selected_s.is_some() && s.height_m >= run.acceleration_height_m =>
            {
                to.stage = Stage::Accelerate;
                // The speed command rises from the one in force.
                to.speed_cmd_mps = to.speed_cmd_mps.max(eas.min(run.initial_climb_eas_mps));
            }
            _ => {}
        }
        // Flaps on the speed schedule (each retraction at the manoeuvre speed of the flap in
        // use).
        let [v5, v1, v_up] = run.manoeuvre_speeds_mps;
        if matches!(to.stage, Stage::Accelerate | Stage::Climb) {
            if eas >= v5 {
                to.flap_target = to.flap_target.max(FLAPS_1_FRACTION);
            }
            if eas >= v1 && to.configuration.flap_fraction >= FLAPS_1_FRACTION - 1e-9 {
                to.flap_target = FLAPS_UP_FRACTION;
            }
            to.speed_cmd_mps = loops::ramp(to.speed_cmd_mps, v_up, ACCELERATION_MPS2, dt);
        }
        to.configuration.flap_fraction = loops::ramp(
            to.configuration.flap_fraction,
            to.flap_target,
            TAKEOFF_FLAP_RATE_PER_S,
            dt,
        );
        if to.stage == Stage::Accelerate && to.configuration.flap_fraction >= FLAPS_UP_FRACTION {
            to.stage = Stage::Climb;
        }
        let [lo, hi] = g.pitch_limits_rad;
        let trim_elevator = self.trim.elevator_rad;
        let (pitch_cmd, lever_target, elevator_override) = match to.stage {
            Stage::Roll => (s.euler.pitch_rad, p.throttle_max, Some(trim_elevator)),
            Stage::Rotate => {
                let q = s.omega_body_radps.y;
                let q_c = ROTATION_RATE_RADPS
                    .min((INITIAL_PITCH_RAD - s.euler.pitch_rad) / ROTATION_TAPER_S)
                    .max(0.0);
                let e_q = q - q_c;
                let unclipped =
                    trim_elevator + ROTATION_RATE_GAIN_S * e_q + ROTATION_RATE_I * to.rate_integral;
                let at_stop = (unclipped >= p.elevator.max_rad && e_q > 0.0)
                    || (unclipped <= p.elevator.min_rad && e_q < 0.0);
                if !at_stop {
                    to.rate_integral += e_q * dt;
                }
                (s.euler.pitch_rad, p.throttle_max, Some(unclipped))
            }
            Stage::InitialClimb | Stage::Accelerate | Stage::Climb => {
                let e_v = to.speed_cmd_mps - eas;
                let unclipped = INITIAL_PITCH_RAD
                    - g.speed_on_pitch_p * e_v
                    - g.speed_on_pitch_i * to.speed_integral;
                let (plo, phi) = (5f64.to_radians().max(lo), hi);
                if (plo..=phi).contains(&unclipped) {
                    to.speed_integral += e_v * dt;
                }
                let lever = if to.stage == Stage::InitialClimb {
                    p.throttle_max
                } else {
                    p.throttle_min + CLIMB_LEVER_FRACTION * (p.throttle_max - p.throttle_min)
                };
                (
                    loops::ramp(pitch_now, unclipped.clamp(plo, phi), g.pitch_rate_radps, dt),
                    lever,
                    None,
                )
            }
        };
        let configuration = to.configuration;
        self.pitch_cmd_rad = pitch_cmd;
        self.lever = loops::ramp(lever_now, lever_target, g.lever_rate_per_s, dt);
        self.configuration = configuration;
        self.last_t_s = Some(s.t_s);
        let mut c = self.surfaces(s, &obs);
        if let Some(e) = elevator_override {
            // The roll and the rotation fly the elevator themselves; the attitude loop waits
            // at rest and takes over at the initial pitch from the attitude there.
            self.hold.reset();
            c.elevator_rad = p.elevator.clip(e);
        }
        c
    }
}

#[cfg(test)]
mod tests;

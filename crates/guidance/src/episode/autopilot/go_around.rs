//! The autopilot's go-around mode (docs/envelope.md#the-go-around): TOGA, the go-around pitch
//! with speed protection, the gear and flap retraction schedule, and the climb to and level-off
//! at a stated height, then the autothrottle to the flaps-5 manoeuvre speed.
//!
//! # The sequence (Boeing 737 FCTM, go-around and missed approach; FAA Windshear Training Aid:
//! after the escape, the configuration is changed only once the climb is assured)
//! 1. **TOGA**: the thrust levers to the stop at [`TOGA_LEVER_RATE_PER_S`], flaps 15 selected.
//! 2. **Pitch**: the go-around attitude 15°, with speed protection: speed on pitch at the
//!    command speed (V_ref + 15 kt while flaps 15), `θ_c = 15° − K_v e_V − K_vi ∫e_V` (`e_V`
//!    the command speed less the EAS: slow lowers the nose), limited to 0–20°, at the AFDS
//!    pitch rate (1.5°/s).
//! 3. **Positive rate, gear up**: the vertical speed above 1 m/s for 1 s; the gear's drag goes
//!    when it is up, [`GEAR_TRANSIT_S`] later.
//! 4. **Acceleration height** (1,000 ft above the runway, or the level-off height if lower):
//!    the command speed becomes the flaps-5 manoeuvre speed (V_ref + 30 kt); flaps 5 are
//!    selected at V_ref + 20 kt.
//! 5. **Level-off**: the capture starts when the height to go is below the vertical speed
//!    times [`CAPTURE_LEAD_S`]; a vertical-speed command `ḣ_c = 0.1 s⁻¹ · (h_target − h)` (within ±5 m/s)
//!    through the approach's flight-path PI (bumpless: its integrator starts at the pitch
//!    command in force, and it integrates only while the pitch command is not rate-limited: no
//!    wind-up behind the AFDS's 1.5°/s); the autothrottle then holds the command speed (the approach's PI and
//!    lever rate, bumpless from the lever in force).
//! 6. **Lateral**: wings level on the runway heading (a straight-ahead missed approach), or the
//!    scenario's heading-select turn (`super::lateral`).

use super::Autopilot;
use shearguard_core::approach::go_around_speeds_mps;
use shearguard_core::contract::Observation;
use shearguard_core::contract::loops;
use shearguard_core::sim::Snapshot;
use shearguard_core::sim::actuators::Controls;
use shearguard_core::sim::configuration::{ConfigurationState, FLAPS_15_FRACTION};

/// Thrust-lever rate to TOGA, per second of the normalised lever (idle to TOGA in 4 s: the
/// 737's go-around thrust is reached within about 5 s of TOGA; an ESTIMATE).
pub const TOGA_LEVER_RATE_PER_S: f64 = 0.25;
/// The go-around attitude, rad (15°).
pub const GO_AROUND_PITCH_RAD: f64 = 15.0 * std::f64::consts::PI / 180.0;
/// Flap travel, fraction of the flaps 30 → 5 travel per second (25° in 15 s, an ESTIMATE).
pub const FLAP_RATE_PER_S: f64 = 1.0 / 15.0;
/// Gear retraction time, s (an ESTIMATE for a 737: 7–8 s).
pub const GEAR_TRANSIT_S: f64 = 8.0;
/// The acceleration height above the runway, m (1,000 ft).
pub const ACCELERATION_HEIGHT_M: f64 = 304.8;
/// Lead of the altitude capture, s of the vertical speed.
pub const CAPTURE_LEAD_S: f64 = 10.0;
/// Vertical speed per metre to go during the capture, 1/s.
pub const CAPTURE_PER_S: f64 = 0.1;

/// Where the go-around is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Stage {
    /// TOGA and the go-around pitch, flaps 15, gear down.
    Toga,
    /// Positive rate: gear up, climbing at the go-around pitch or speed.
    Climb,
    /// Above the acceleration height: accelerating to the flaps-5 speed, flaps 5.
    Accelerate,
    /// Capturing and holding the level-off height, autothrottle on speed.
    Level,
}

/// The go-around's state.
#[derive(Debug, Clone, PartialEq)]
pub struct GoAround {
    /// When it started, s.
    pub since_s: f64,
    /// The stage now.
    pub stage: Stage,
    /// The flaps and gear commanded (their positions, with the flap and gear travel).
    pub configuration: ConfigurationState,
    flap_target: f64,
    positive_for_s: f64,
    gear_selected_s: Option<f64>,
    accelerate: bool,
    speed_integral: f64,
    level: bool,
    path_integral: f64,
    throttle_integral: f64,
    capture_vs_mps: f64,
    last_t_s: f64,
}

impl GoAround {
    fn new(t_s: f64, configuration: ConfigurationState) -> Self {
        Self {
            since_s: t_s,
            stage: Stage::Toga,
            configuration,
            flap_target: FLAPS_15_FRACTION.max(configuration.flap_fraction),
            positive_for_s: 0.0,
            gear_selected_s: configuration.gear_up.then_some(t_s),
            accelerate: false,
            speed_integral: 0.0,
            level: false,
            path_integral: 0.0,
            throttle_integral: 0.0,
            capture_vs_mps: 0.0,
            last_t_s: t_s,
        }
    }

    /// The command speed now, EAS, m/s.
    pub fn command_speed_mps(&self, v_ref_mps: f64) -> f64 {
        let [v15, _, v5] = go_around_speeds_mps(v_ref_mps);
        if self.accelerate { v5 } else { v15 }
    }
}

impl Autopilot {
    /// Engage the go-around now (from the state `s`); a go-around in progress goes on.
    pub fn engage_go_around(&mut self, s: &Snapshot) {
        if self.go_around.is_none() {
            // Bumpless from whatever flew until now (the escape's TOGA and pitch, or the
            // approach's): the levers and the pitch command start where they are.
            self.lever = s.actuators.throttle;
            self.pitch_cmd_rad = s.euler.pitch_rad;
            self.last_t_s = Some(s.t_s);
            self.go_around = Some(GoAround::new(s.t_s, self.configuration));
        }
    }

    /// The go-around in progress, if any.
    pub fn go_around(&self) -> Option<&GoAround> {
        self.go_around.as_ref()
    }

    /// The go-around's commands at this instant (`engage_go_around` first).
    pub(super) fn go_around_command(&mut self, s: &Snapshot) -> Controls {
        let g = self.gains;
        let v_ref = self.plan.speeds.v_ref_mps;
        let altitude_m = self.plan.go_around.altitude_m;
        let eas = self.eas_mps(s);
        let obs = Observation::from_snapshot(s);
        let (lever_now, pitch_now) = (self.lever, self.pitch_cmd_rad);
        let [_, v_flaps5_select, _] = go_around_speeds_mps(v_ref);
        let p = self.profile.clone();
        let Some(ga) = self.go_around.as_mut() else {
            return self.command(s);
        };
        let dt = (s.t_s - ga.last_t_s).max(0.0);
        ga.last_t_s = s.t_s;
        // Configuration: positive rate → gear up; acceleration height → flaps 5 at speed.
        if s.vertical_speed_mps > 1.0 {
            ga.positive_for_s += dt;
        } else {
            ga.positive_for_s = 0.0;
        }
        if ga.gear_selected_s.is_none() && ga.positive_for_s >= 1.0 {
            ga.gear_selected_s = Some(s.t_s);
        }
        if let Some(t) = ga.gear_selected_s
            && s.t_s - t >= GEAR_TRANSIT_S
        {
            ga.configuration.gear_up = true;
        }
        let accel_height = ACCELERATION_HEIGHT_M.min(altitude_m);
        if ga.gear_selected_s.is_some() && s.height_m >= accel_height - 1.0 {
            ga.accelerate = true;
        }
        if ga.accelerate && eas >= v_flaps5_select {
            // Flaps 5, or those already retracted further (a take-off's flaps 1 or up).
            ga.flap_target = ga.flap_target.max(1.0);
        }
        ga.configuration.flap_fraction = loops::ramp(
            ga.configuration.flap_fraction,
            ga.flap_target,
            FLAP_RATE_PER_S,
            dt,
        );
        ga.stage = if ga.level {
            Stage::Level
        } else if ga.accelerate {
            Stage::Accelerate
        } else if ga.gear_selected_s.is_some() {
            Stage::Climb
        } else {
            Stage::Toga
        };
        let v_cmd = ga.command_speed_mps(v_ref);
        let e_v = v_cmd - eas;
        let v = s.airspeed_mps.max(1.0);
        // The level-off capture.
        let to_go = altitude_m - s.height_m;
        if !ga.level && to_go < s.vertical_speed_mps.max(0.0) * CAPTURE_LEAD_S {
            ga.level = true;
            ga.capture_vs_mps = s.vertical_speed_mps.max(0.0);
            // Bumpless: the path PI starts at the pitch command in force.
            ga.path_integral = if g.path_i > 0.0 {
                (pitch_now - self.trim_pitch_rad) / g.path_i
            } else {
                0.0
            };
            ga.throttle_integral = if g.speed_i > 0.0 {
                (lever_now - self.trim.throttle) / g.speed_i
            } else {
                0.0
            };
            ga.stage = Stage::Level;
        }
        let [lo, hi] = g.pitch_limits_rad;
        let (pitch_target, lever_target, lever_rate) = if ga.level {
            let vs_c = (CAPTURE_PER_S * to_go).clamp(-5.0, 5.0_f64.max(ga.capture_vs_mps));
            let e_gamma = (vs_c - s.vertical_speed_mps) / v;
            let unclipped = self.trim_pitch_rad + g.path_p * e_gamma + g.path_i * ga.path_integral;
            let rate_limited = (unclipped - pitch_now).abs() > g.pitch_rate_radps * dt.max(0.1);
            if (lo..=hi).contains(&unclipped) && !rate_limited {
                ga.path_integral += e_gamma * dt;
            }
            let unclipped_thr =
                self.trim.throttle + g.speed_p * e_v + g.speed_i * ga.throttle_integral;
            let at_stop = (unclipped_thr >= p.throttle_max && e_v > 0.0)
                || (unclipped_thr <= p.throttle_min && e_v < 0.0);
            if !at_stop {
                ga.throttle_integral += e_v * dt;
            }
            (
                unclipped.clamp(lo, hi),
                unclipped_thr.clamp(p.throttle_min, p.throttle_max),
                g.lever_rate_per_s,
            )
        } else {
            // Speed protection on the go-around attitude: slow lowers the nose.
            let unclipped = GO_AROUND_PITCH_RAD
                - g.speed_on_pitch_p * e_v
                - g.speed_on_pitch_i * ga.speed_integral;
            let (plo, phi) = (0.0, hi);
            if (plo..=phi).contains(&unclipped) {
                ga.speed_integral += e_v * dt;
            }
            (
                unclipped.clamp(plo, phi),
                p.throttle_max,
                TOGA_LEVER_RATE_PER_S,
            )
        };
        self.pitch_cmd_rad = loops::ramp(pitch_now, pitch_target, g.pitch_rate_radps, dt);
        self.lever = loops::ramp(lever_now, lever_target, lever_rate, dt);
        self.configuration = ga.configuration;
        self.last_t_s = Some(s.t_s);
        self.surfaces(s, &obs)
    }
}

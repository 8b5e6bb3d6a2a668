//! The autopilot flown before the warning: a transport AFDS in approach mode (glideslope and
//! localizer tracking through pitch and bank commands) with the autothrottle holding V_app, or,
//! on take-off, speed on pitch at V2 + 10 kt with take-off thrust and the runway heading.
//!
//! # Structure and limits (stated; a transport AFDS, not a certified 737 control law)
//! - **Glideslope**: the height error above the glidepath `e_h` commands a vertical speed
//!   `ḣ_c = −V_g tan γ_gs − ω_h e_h` (|ḣ_c − ḣ_nominal| ≤ 5 m/s); the flight-path error
//!   `(ḣ_c − ḣ)/V` commands pitch through a PI `θ_c = θ_trim + K_γ e_γ + K_γi ∫e_γ`; θ_c is
//!   limited to −10°…+20° and moves at most 1.5°/s (≈ ±0.2 g at 75 m/s, a normal AFDS rate
//!   and load-factor limit); a pitch-attitude loop with the escape controllers' gains
//!   (`contract::loops`, the same code as the controllers': P 2.0, D 1.5, I 0.3) turns it into elevator.
//! - **Lateral** ([`lateral`]): the localizer as a ground-track law with the measured drift
//!   angle added, its gain scheduled with height (tighter below 500 ft) and a small bounded
//!   integral, through the bank loop with the AFDS approach bank limit of 15°; the runway
//!   heading on the take-off and the go-around; heading select for a scenario's turn (30° bank
//!   by default) with the pitch feed-forward of the turn's load factor; a yaw damper (with the
//!   steady turn's rate washed out) on the rudder.
//! - **Flare** (below [`FLARE_HEIGHT_M`], latched): the vertical-speed command becomes the
//!   exponential flare `ḣ_c = −h/τ − ḣ_td`, flown through the same path loop, with τ chosen so
//!   that the command is continuous with the glideslope's nominal sink at the flare height
//!   and the touch-down sink `ḣ_td` = 2 ft/s, plus the feed-forward `T_θ2 γ̇_c` of the ramp
//!   in the path command (without it the loop lags the ramp by `γ̇_c/ω_γ`, ≈ 1.9 m/s of sink
//!   at touch-down); the autothrottle retards to idle at
//!   [`RETARD_HEIGHT_M`]. The episode judges the touch-down by the scenario's landing rule
//!   (`shearguard_core::sim::LandingRule`).
//! - **Autothrottle**: PI on the EAS error `throttle_c = throttle_trim + K_v e_V + K_vi ∫e_V`
//!   with a thrust-lever rate limit of **0.08 per second** of the normalised lever (about
//!   4°/s of thrust-lever angle over a 50° idle–TOGA travel; docs/envelope.md#approach-before-the-warning asks for "a few
//!   degrees per second": an ESTIMATE), within the profile's lever range, the integrator frozen
//!   while the lever is at a stop.
//!
//! # Gains from the linearised model
//! At the scenario's trim the flight path follows the attitude with the lift lag
//! `T_θ2 = 2 m / (ρ V S CLα)` (2.1 s at 64 t, 75 m/s, 500 m), so γ ≈ θ / (T_θ2 s + 1). The PI
//! with `K_γi = K_γ / T_θ2` cancels that pole and leaves `L = K_γ / (T_θ2 s)`: a path-loop
//! bandwidth `ω_γ = K_γ / T_θ2`, chosen at 0.5 rad/s (a third of the 1.4 rad/s pitch loop).
//! The glideslope loop is five times slower again: `ω_h = 0.1 s⁻¹`. The speed loop's plant is
//! `m V̇ = T_max Δthrottle` behind the engine lag (the profile's 2.5 s first-order lag, or the
//! spool law): `K_v = ω_V m / T_max` with `ω_V = 0.25 rad/s` (below 1/τ_engine = 0.4 rad/s) and
//! `K_vi = K_v ω_V / 4`: about 45° of phase margin.

use serde::{Deserialize, Serialize};
use shearguard_core::approach::{ApproachPlan, Phase};
use shearguard_core::contract::Observation;
use shearguard_core::contract::loops::LoopGains;
use shearguard_core::scenario::Scenario;
use shearguard_core::sim::Snapshot;
use shearguard_core::sim::actuators::Controls;
use shearguard_core::sim::aircraft::ActuatorProfile;
use shearguard_core::sim::atmosphere;

/// The autopilot's gains and limits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AutopilotGains {
    /// Pitch per flight-path error, rad/rad.
    pub path_p: f64,
    /// Pitch per integrated flight-path error, rad/(rad s).
    pub path_i: f64,
    /// Vertical speed per metre above the glidepath, 1/s.
    pub glideslope_per_s: f64,
    /// Limit on the commanded vertical-speed correction, m/s.
    pub max_vertical_speed_correction_mps: f64,
    /// Pitch command limits, rad.
    pub pitch_limits_rad: [f64; 2],
    /// Pitch command rate limit, rad/s.
    pub pitch_rate_radps: f64,
    /// Localizer: track command limit around the runway heading, rad.
    pub max_intercept_rad: f64,
    /// Bank limit, rad.
    pub max_bank_rad: f64,
    /// Throttle per EAS error, 1/(m/s).
    pub speed_p: f64,
    /// Throttle per integrated EAS error, 1/m.
    pub speed_i: f64,
    /// Thrust-lever rate limit, per second of the normalised lever.
    pub lever_rate_per_s: f64,
    /// Take-off: pitch per EAS error (speed on pitch), rad/(m/s).
    pub speed_on_pitch_p: f64,
    /// Take-off: pitch per integrated EAS error, rad/m.
    pub speed_on_pitch_i: f64,
    /// Flare: the height above the runway at which the glideslope gives way to the flare, m.
    pub flare_height_m: f64,
    /// Flare: the time constant of the exponential height decay, s.
    pub flare_tau_s: f64,
    /// Flare: the sink rate the flare aims to touch down with, m/s (positive down).
    pub touchdown_sink_mps: f64,
    /// Flare: the height at which the autothrottle retards to idle, m.
    pub retard_height_m: f64,
    /// The lift lag `T_θ2` at the trim, s (the flare's path-rate feed-forward).
    pub lift_lag_s: f64,
}

/// Flare engagement height, m: 50 ft, where an autoland's flare mode engages (Boeing 737 FCOM,
/// automatic flight: FLARE armed at 1,500 ft, engaged at about 50 ft radio altitude).
pub const FLARE_HEIGHT_M: f64 = 15.24;
/// Touch-down sink rate the flare aims at, m/s: 2 ft/s, a firm but normal touch-down (the
/// exponential flare of Abzug & Larrabee's automatic landing and FAA AC 20-57A's autoland
/// touch-down dispersion: typically 1–3 ft/s).
pub const TOUCHDOWN_SINK_MPS: f64 = 0.61;
/// The flare's path-loop gain over the approach's (module docs).
pub const FLARE_PATH_GAIN: f64 = 2.0;
/// Autothrottle retard height, m: 27 ft, the 737 autothrottle's RETARD during an autoland flare
/// (Boeing 737 FCOM).
pub const RETARD_HEIGHT_M: f64 = 8.23;

impl AutopilotGains {
    /// The gains for `scenario`'s trim, from the linearised lift lag and the thrust available
    /// (module docs).
    pub fn for_scenario(sc: &Scenario) -> Self {
        let ac = &sc.aircraft;
        let trim = &sc.initial.trim;
        let h = -sc.initial.position_ned_m[2];
        let atm = atmosphere::isa(h + sc.sim.field_elevation_m);
        let v = trim.airspeed_mps;
        let t_theta2 =
            2.0 * ac.mass_kg / (atm.density_kgpm3 * v * ac.wing_area_m2 * ac.aero.cl_alpha_per_rad);
        let omega_path = 0.5;
        let path_p = omega_path * t_theta2;
        let mach = v / atm.speed_of_sound_mps;
        let t_max = ac.max_thrust_n(atm.sigma(), mach).max(1.0);
        let omega_speed = 0.25;
        let speed_p = omega_speed * ac.mass_kg / t_max;
        // Take-off, speed on pitch: V̇ ≈ −g Δγ, so Δθ per m/s error gives a speed-loop gain
        // g·K; the same 0.25 rad/s bandwidth below the path loop: K = ω_V / g.
        let speed_on_pitch_p = omega_speed / shearguard_core::units::G0_MPS2;
        Self {
            path_p,
            path_i: path_p / t_theta2,
            glideslope_per_s: omega_path / 5.0,
            max_vertical_speed_correction_mps: 5.0,
            pitch_limits_rad: [(-10f64).to_radians(), 20f64.to_radians()],
            pitch_rate_radps: 1.5f64.to_radians(),
            max_intercept_rad: 30f64.to_radians(),
            max_bank_rad: 15f64.to_radians(),
            speed_p,
            speed_i: speed_p * omega_speed / 4.0,
            lever_rate_per_s: 0.08,
            speed_on_pitch_p,
            speed_on_pitch_i: speed_on_pitch_p * omega_speed / 4.0,
            flare_height_m: FLARE_HEIGHT_M,
            // Continuous with the glideslope's nominal sink at the flare height.
            flare_tau_s: FLARE_HEIGHT_M
                / (v * sc.approach.runway.glideslope_rad.tan() - TOUCHDOWN_SINK_MPS).max(0.5),
            touchdown_sink_mps: TOUCHDOWN_SINK_MPS,
            retard_height_m: RETARD_HEIGHT_M,
            lift_lag_s: t_theta2,
        }
    }
}

use shearguard_core::contract::loops::{self, PitchHold};
use shearguard_core::sim::configuration::ConfigurationState;

pub mod go_around;
pub mod lateral;
pub use go_around::{GoAround, Stage as GoAroundStage};
pub mod takeoff;

/// The AFDS + autothrottle.
#[derive(Debug, Clone)]
pub struct Autopilot {
    /// Gains and limits.
    pub gains: AutopilotGains,
    plan: ApproachPlan,
    profile: ActuatorProfile,
    loops: LoopGains,
    field_elevation_m: f64,
    trim: Controls,
    trim_pitch_rad: f64,
    trim_eas_mps: f64,
    hold: PitchHold,
    last_t_s: Option<f64>,
    path_integral: f64,
    speed_integral: f64,
    pitch_cmd_rad: f64,
    lever: f64,
    lateral: lateral::Lateral,
    go_around: Option<GoAround>,
    configuration: ConfigurationState,
    flaring: bool,
    takeoff: Option<takeoff::Takeoff>,
}

impl Autopilot {
    /// The autopilot for `scenario` (its plan, trim and actuator profile).
    pub fn new(scenario: &Scenario) -> Self {
        let trim = &scenario.initial.trim;
        let loops = LoopGains {
            max_bank_rad: 15f64.to_radians(),
            ..LoopGains::default()
        };
        let gains = AutopilotGains::for_scenario(scenario);
        Self {
            gains,
            plan: scenario.approach,
            profile: scenario.aircraft.profile.clone(),
            loops: LoopGains {
                max_bank_rad: gains.max_bank_rad,
                ..loops
            },
            field_elevation_m: scenario.sim.field_elevation_m,
            trim: trim.controls,
            trim_pitch_rad: trim.pitch_rad,
            trim_eas_mps: trim.eas_mps,
            hold: PitchHold::default(),
            last_t_s: None,
            path_integral: 0.0,
            speed_integral: 0.0,
            pitch_cmd_rad: trim.pitch_rad,
            lever: trim.controls.throttle,
            lateral: lateral::Lateral::new(scenario),
            go_around: None,
            configuration: match scenario.approach.takeoff_run {
                Some(_) => ConfigurationState::TAKEOFF_RUN,
                None => ConfigurationState::LANDING,
            },
            flaring: false,
            takeoff: scenario.approach.takeoff_run.map(takeoff::Takeoff::new),
        }
    }

    /// Whether the approach has gone over from the glideslope to the flare.
    pub fn flaring(&self) -> bool {
        self.flaring
    }

    /// The thrust-lever position the autothrottle commands now.
    pub fn lever(&self) -> f64 {
        self.lever
    }

    /// The pitch command now, rad.
    pub fn pitch_command_rad(&self) -> f64 {
        self.pitch_cmd_rad
    }

    /// The trim commands the loops work around.
    pub fn trim_controls(&self) -> Controls {
        self.trim
    }

    /// The equivalent airspeed of the scenario's trim, m/s (the condition the attitude loop's
    /// gains were chosen at).
    pub fn trim_eas_mps(&self) -> f64 {
        self.trim_eas_mps
    }

    /// The actuator profile.
    pub fn profile(&self) -> &ActuatorProfile {
        &self.profile
    }

    /// Equivalent airspeed of a snapshot, m/s.
    pub fn eas_mps(&self, s: &Snapshot) -> f64 {
        let atm = atmosphere::isa(s.height_m + self.field_elevation_m);
        s.airspeed_mps * atm.sigma().sqrt()
    }

    /// The flaps and gear the go-around, or a take-off from the runway, commands (`None`
    /// otherwise: the scenario's configuration stays).
    pub fn configuration(&self) -> Option<ConfigurationState> {
        self.go_around
            .as_ref()
            .map(|g| g.configuration)
            .or(self.takeoff.as_ref().map(|t| t.configuration))
    }

    /// The commands for this control instant (the go-around's once engaged, or once the
    /// height falls to the plan's `go_around.at_height_m` on an approach).
    pub fn command(&mut self, s: &Snapshot) -> Controls {
        if self.go_around.is_none()
            && self.plan.phase == Phase::Approach
            && self
                .plan
                .go_around
                .at_height_m
                .is_some_and(|h| s.height_m <= h)
        {
            self.engage_go_around(s);
        }
        if self.go_around.is_some() {
            return self.go_around_command(s);
        }
        if self.takeoff.is_some() {
            return self.takeoff_command(s);
        }
        let g = self.gains;
        let dt = self.last_t_s.map_or(0.0, |t| (s.t_s - t).max(0.0));
        self.last_t_s = Some(s.t_s);
        let obs = Observation::from_snapshot(s);
        let rwy = self.plan.runway;
        let e_v = self.plan.target_eas_mps - self.eas_mps(s);
        let v = s.airspeed_mps.max(1.0);
        let (pitch_target, lever_target) = match self.plan.phase {
            Phase::Approach => {
                let along = rwy.along_m(&s.position_ned_m);
                let e_h = s.height_m - rwy.glidepath_height_m(along);
                let vg = s.velocity_ned_mps.x.hypot(s.velocity_ned_mps.y);
                let vs_nominal = -vg * rwy.glideslope_rad.tan();
                let corr = (-g.glideslope_per_s * e_h).clamp(
                    -g.max_vertical_speed_correction_mps,
                    g.max_vertical_speed_correction_mps,
                );
                // The flare: from the flare height the glideslope gives way to the exponential
                // height decay ḣ_c = −h/τ − ḣ_td (latched), which touches down at ḣ_td.
                self.flaring |= s.height_m <= g.flare_height_m;
                let vs_cmd = if self.flaring {
                    -s.height_m.max(0.0) / g.flare_tau_s - g.touchdown_sink_mps
                } else {
                    vs_nominal + corr
                };
                let e_gamma = (vs_cmd - s.vertical_speed_mps) / v;
                // In the flare the path command is a ramp (γ̇_c = ḧ_c / V, ḧ_c = −ḣ/τ): the
                // loop alone would lag it by γ̇_c/ω_γ (≈ 1.9 m/s of sink at touch-down);
                // the feed-forward T_θ2·γ̇_c through the lift lag removes that lag.
                let flare_ff = if self.flaring {
                    g.lift_lag_s * (-s.vertical_speed_mps / g.flare_tau_s) / v
                } else {
                    0.0
                };
                // The flare's path loop is twice as fast (1 rad/s, still below the 1.4 rad/s
                // pitch loop): 50 ft leave about 4 s.
                let path_p = if self.flaring {
                    FLARE_PATH_GAIN * g.path_p
                } else {
                    g.path_p
                };
                let unclipped = self.trim_pitch_rad
                    + path_p * e_gamma
                    + g.path_i * self.path_integral
                    + flare_ff;
                let [lo, hi] = g.pitch_limits_rad;
                if (lo..=hi).contains(&unclipped) {
                    self.path_integral += e_gamma * dt;
                }
                // Autothrottle.
                let p = &self.profile;
                let unclipped_thr =
                    self.trim.throttle + g.speed_p * e_v + g.speed_i * self.speed_integral;
                let at_stop = (unclipped_thr >= p.throttle_max && e_v > 0.0)
                    || (unclipped_thr <= p.throttle_min && e_v < 0.0);
                let retard = self.flaring && s.height_m <= g.retard_height_m;
                if !at_stop && !retard {
                    self.speed_integral += e_v * dt;
                }
                (
                    unclipped.clamp(lo, hi),
                    if retard {
                        p.throttle_min
                    } else {
                        unclipped_thr.clamp(p.throttle_min, p.throttle_max)
                    },
                )
            }
            Phase::Takeoff => {
                // Speed on pitch: too fast → pitch up.
                let unclipped = self.trim_pitch_rad
                    - g.speed_on_pitch_p * e_v
                    - g.speed_on_pitch_i * self.speed_integral;
                let [lo, hi] = g.pitch_limits_rad;
                if (lo..=hi).contains(&unclipped) {
                    self.speed_integral += e_v * dt;
                }
                (unclipped.clamp(lo, hi), self.profile.throttle_max)
            }
        };
        self.pitch_cmd_rad = loops::ramp(self.pitch_cmd_rad, pitch_target, g.pitch_rate_radps, dt);
        self.lever = loops::ramp(self.lever, lever_target, g.lever_rate_per_s, dt);
        self.surfaces(s, &obs)
    }
}

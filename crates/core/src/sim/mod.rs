//! The flight simulator: aircraft data, atmosphere, air data, aerodynamics, actuators and
//! engines, 6-DOF equations of motion with wind, RK4, the landing gear on the runway for a
//! take-off run ([`gear`]), trim, linear modes, outcomes and metrics.
//!
//! The wiring of one physics step (all explicit, see [`Simulator::step`]):
//! 1. actuators and engine move towards the commands (discrete, exact for rate limits and the
//!    first-order lag);
//! 2. stochastic wind components advance once ([`WindField::advance`]);
//! 3. one RK4 step of the rigid body, the wind evaluated at every stage through air data;
//! 4. the quaternion is renormalised; outcome rules and metrics are evaluated.

pub mod actuators;
pub mod aero;
pub mod aircraft;
pub mod atmosphere;
pub mod configuration;
pub mod eom;
pub mod gear;
pub mod linear_modes;
mod peaks;
pub mod perturbation;
pub mod run;
pub mod trim;

use crate::frames::{self, Euler};
use crate::wind::{WindField, WindStepContext};
use actuators::{ActuatorState, Controls};
use aircraft::Aircraft;
use eom::{Aux, DerivContext, EomForm, ForceSwitches, MassProperties, StateArray};
use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Outcome rules of an episode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OutcomeRules {
    /// Height above ground at or below which the aircraft has crashed, m.
    pub crash_height_m: f64,
    /// α at or above which the aircraft has stalled, rad (the profile's by default).
    pub stall_alpha_rad: f64,
    /// End the episode on a stall (the paper does: its P_violation terminates).
    pub terminate_on_stall: bool,
    /// What a ground contact on the runway must satisfy to be a landing rather than a crash
    /// (`None`, the paper's rule: every ground contact is a crash).
    #[serde(default)]
    pub landing: Option<LandingRule>,
}

/// A touch-down that counts as a landing ([`Outcome::Landed`]) rather than a crash: gear down,
/// on the runway's paved surface, sink rate, pitch and bank within the aircraft's limits. Any
/// other ground contact is a crash.
///
/// The limits of [`LandingRule::b737_800`] and their sources:
/// - sink rate ≤ 3.05 m/s (10 ft/s): the limit descent velocity at the design landing weight
///   that the landing gear is designed to absorb (14 CFR 25.473(a)(2); CS 25.473);
/// - pitch 0…10°: nose-wheel-first below 0°; the 737-800 strikes its tail at about 10° of
///   pitch with the main gear on the ground (Boeing 737 Flight Crew Training Manual,
///   "Tail strike" pitch attitudes for the -800, 10–11° depending on strut extension: the
///   lower one taken);
/// - bank ≤ 6°: below the engine-nacelle / wing-tip ground-contact bank of the 737NG with the
///   gear on the ground (about 8–9° with the struts compressed, same manual): an ESTIMATE
///   with a margin;
/// - on the runway: from the threshold to its far end, within half the runway width of the
///   centreline (45 m: ICAO Annex 14 code letter C/D width).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LandingRule {
    /// Runway threshold, north and east, m.
    pub threshold_ne_m: [f64; 2],
    /// Runway direction, rad true.
    pub heading_rad: f64,
    /// Runway length, m.
    pub length_m: f64,
    /// Half the runway width, m.
    pub half_width_m: f64,
    /// Largest sink rate at contact, m/s.
    pub max_sink_mps: f64,
    /// Pitch at contact, smallest and largest, rad.
    pub pitch_range_rad: [f64; 2],
    /// Largest |bank| at contact, rad.
    pub max_abs_roll_rad: f64,
}

impl LandingRule {
    /// The 737-800's limits (type docs) on a runway of `length_m` and 45 m width whose
    /// threshold is at `threshold_ne_m`, direction `heading_rad`.
    pub fn b737_800(threshold_ne_m: [f64; 2], heading_rad: f64, length_m: f64) -> Self {
        Self {
            threshold_ne_m,
            heading_rad,
            length_m,
            half_width_m: 22.5,
            max_sink_mps: crate::units::ft_to_m(10.0),
            pitch_range_rad: [0.0, 10f64.to_radians()],
            max_abs_roll_rad: 6f64.to_radians(),
        }
    }

    /// Whether a ground contact at `position_ned_m` with sink rate `sink_mps` (positive down),
    /// attitude `euler`, gear down or not, is a landing.
    pub fn is_landing(
        &self,
        position_ned_m: &Vector3<f64>,
        sink_mps: f64,
        euler: &Euler,
        gear_down: bool,
    ) -> bool {
        let (s, c) = self.heading_rad.sin_cos();
        let dn = position_ned_m.x - self.threshold_ne_m[0];
        let de = position_ned_m.y - self.threshold_ne_m[1];
        let along = dn * c + de * s;
        let cross = -dn * s + de * c;
        gear_down
            && (0.0..=self.length_m).contains(&along)
            && cross.abs() <= self.half_width_m
            && sink_mps <= self.max_sink_mps
            && (self.pitch_range_rad[0]..=self.pitch_range_rad[1]).contains(&euler.pitch_rad)
            && euler.roll_rad.abs() <= self.max_abs_roll_rad
    }
}

/// Simulator configuration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SimConfig {
    /// Physics step, s (default 0.01: 100 Hz).
    pub dt_s: f64,
    /// Translational equation form.
    pub form: EomForm,
    /// Force switches (tests).
    pub forces: ForceSwitches,
    /// Gravity, m/s².
    pub gravity_mps2: f64,
    /// Runway elevation above MSL, m (for the atmosphere; heights are above the runway).
    pub field_elevation_m: f64,
    /// Outcome rules.
    pub rules: OutcomeRules,
}

impl SimConfig {
    /// Defaults for an aircraft: 100 Hz, inertial form, crash at h ≤ 0, the profile's stall α.
    pub fn for_aircraft(ac: &Aircraft) -> Self {
        Self {
            dt_s: 0.01,
            form: EomForm::Inertial,
            forces: ForceSwitches::default(),
            gravity_mps2: crate::units::G0_MPS2,
            field_elevation_m: 0.0,
            rules: OutcomeRules {
                crash_height_m: 0.0,
                stall_alpha_rad: ac.profile.stall_alpha_rad,
                terminate_on_stall: true,
                landing: None,
            },
        }
    }
}

/// How an episode stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Outcome {
    /// Still flying; at the end of an episode, survived to the time limit. Written `survived`
    /// (see [`Outcome::label`]); `running`, its name before, is still read.
    #[serde(rename = "survived", alias = "running")]
    Running,
    /// Height at or below the crash height.
    Crashed,
    /// On the runway within the [`LandingRule`] (only where the rules have one: an approach
    /// flown by an approach mode); an end of the episode that counts as surviving it.
    Landed,
    /// α at or above the stall α.
    Stalled,
    /// The numerical solution became non-finite or left any physical bound (reported, never
    /// propagated).
    Diverged,
}

impl Outcome {
    /// Whether the episode has ended.
    pub fn is_terminal(self) -> bool {
        self != Outcome::Running
    }

    /// Whether the aircraft came through intact: flying at the time limit, or landed.
    pub fn is_survival(self) -> bool {
        matches!(self, Outcome::Running | Outcome::Landed)
    }

    /// The one user-facing name of an outcome, on the terminal, in `--json`, in `metrics.csv`
    /// and in figure titles: `survived`, `crashed`, `landed`, `stalled`, `diverged` (serde
    /// writes the same).
    pub fn label(self) -> &'static str {
        match self {
            Outcome::Running => "survived",
            Outcome::Crashed => "crashed",
            Outcome::Landed => "landed",
            Outcome::Stalled => "stalled",
            Outcome::Diverged => "diverged",
        }
    }

    /// The outcome a [`Outcome::label`] names; `running` (the name of `survived` in files
    /// written before) is read as `survived`.
    pub fn from_label(s: &str) -> Option<Self> {
        [
            Outcome::Running,
            Outcome::Crashed,
            Outcome::Landed,
            Outcome::Stalled,
            Outcome::Diverged,
        ]
        .into_iter()
        .find(|o| o.label() == s)
        .or((s == "running").then_some(Outcome::Running))
    }
}

impl std::fmt::Display for Outcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.label())
    }
}

/// Episode metrics, accumulated every physics step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// Minimum height above ground, m.
    pub min_height_m: f64,
    /// Minimum true airspeed, m/s.
    pub min_airspeed_mps: f64,
    /// Maximum α, rad.
    pub max_alpha_rad: f64,
    /// Peak |pitch|, rad.
    pub peak_abs_pitch_rad: f64,
    /// Peak |roll|, rad.
    pub peak_abs_roll_rad: f64,
    /// Peak |heading change| from the initial heading, rad.
    pub peak_abs_yaw_change_rad: f64,
    /// Time with α above the stick-shaker α, s.
    pub time_above_shaker_s: f64,
    /// Largest |‖q‖ − 1| after an RK4 step, before renormalisation.
    pub max_quaternion_norm_error: f64,
}

impl Metrics {
    fn new() -> Self {
        Self {
            min_height_m: f64::INFINITY,
            min_airspeed_mps: f64::INFINITY,
            max_alpha_rad: f64::NEG_INFINITY,
            peak_abs_pitch_rad: 0.0,
            peak_abs_roll_rad: 0.0,
            peak_abs_yaw_change_rad: 0.0,
            time_above_shaker_s: 0.0,
            max_quaternion_norm_error: 0.0,
        }
    }
}

/// Everything observable about the aircraft at one instant, SI.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    /// Simulation time, s.
    pub t_s: f64,
    /// Position, NED, m.
    pub position_ned_m: Vector3<f64>,
    /// Height above ground, m.
    pub height_m: f64,
    /// Velocity over the ground, NED, m/s.
    pub velocity_ned_mps: Vector3<f64>,
    /// Vertical speed, m/s, positive up.
    pub vertical_speed_mps: f64,
    /// Attitude.
    pub euler: Euler,
    /// Body rates, rad/s.
    pub omega_body_radps: Vector3<f64>,
    /// True airspeed, m/s.
    pub airspeed_mps: f64,
    /// Rate of change of true airspeed, m/s².
    pub airspeed_rate_mps2: f64,
    /// Angle of attack, rad.
    pub alpha_rad: f64,
    /// Sideslip, rad.
    pub beta_rad: f64,
    /// Dynamic pressure, Pa.
    pub qbar_pa: f64,
    /// Mach number.
    pub mach: f64,
    /// Inertial flight-path angle γ = atan2(climb rate, ground speed), rad.
    pub flight_path_angle_rad: f64,
    /// Air-relative flight-path angle, rad.
    pub air_path_angle_rad: f64,
    /// Wind, NED, m/s.
    pub wind_ned_mps: Vector3<f64>,
    /// Wind rate along the flight path, NED, m/s².
    pub wind_rate_ned_mps2: Vector3<f64>,
    /// Instantaneous F-factor (positive: performance lost).
    pub f_factor: f64,
    /// Trailing mean F over the last 1 km of ground track, as filled in by the episode runner
    /// ([`run::run_episode`]); a bare [`Simulator::snapshot`] sets it to the instantaneous F.
    pub f_factor_1km: f64,
    /// Total thrust, N.
    pub thrust_n: f64,
    /// Aerodynamic drag (along the stability x axis), N.
    pub drag_n: f64,
    /// Aerodynamic side force (body y), N.
    pub side_force_n: f64,
    /// Lift coefficient.
    pub cl: f64,
    /// Drag coefficient.
    pub cd: f64,
    /// Specific-energy rate d(h + V²/2g)/dt, m/s, with the air-relative V.
    pub specific_energy_rate_mps: f64,
    /// Actuator and engine state.
    pub actuators: ActuatorState,
    /// The last commands.
    pub commands: Controls,
    /// α above the stick-shaker α.
    pub stick_shaker: bool,
    /// Episode outcome at this instant.
    pub outcome: Outcome,
}

/// The simulator: one aircraft, its state, its outcome and metrics.
#[derive(Debug, Clone)]
pub struct Simulator {
    /// Aircraft data.
    pub aircraft: Aircraft,
    mass: MassProperties,
    /// Configuration.
    pub config: SimConfig,
    /// Stabiliser setting, units.
    pub stabilizer_units: f64,
    stabilizer_rad: f64,
    /// Simulation time, s (always `steps × dt_s`, never accumulated).
    pub t_s: f64,
    /// Physics steps taken.
    pub steps: u64,
    /// Integrated state (see [`eom`]).
    pub x: StateArray,
    /// Actuator and engine state.
    pub actuators: ActuatorState,
    /// The last commands applied.
    pub commands: Controls,
    /// Outcome so far.
    pub outcome: Outcome,
    /// Metrics so far.
    pub metrics: Metrics,
    peaks: peaks::AttitudePeaks,
    last_aux: Aux,
    blend: Option<configuration::ConfigurationBlend>,
    configuration_state: configuration::ConfigurationState,
    ground_run: Option<gear::GroundRun>,
    lifted_off_s: Option<f64>,
}

impl Simulator {
    /// A simulator at state `x` (in the configured form), with actuators `actuators` and the
    /// stabiliser at `stabilizer_units`.
    pub fn new(
        aircraft: Aircraft,
        config: SimConfig,
        x: StateArray,
        actuators: ActuatorState,
        commands: Controls,
        stabilizer_units: f64,
        wind: &dyn WindField,
    ) -> Self {
        let mass = MassProperties::of(&aircraft);
        let stabilizer_rad = aircraft.stabilizer_rad(stabilizer_units);
        let initial_yaw_rad = frames::euler_of(&eom::attitude(&x)).yaw_rad;
        let mut sim = Self {
            aircraft,
            mass,
            config,
            stabilizer_units,
            stabilizer_rad,
            t_s: 0.0,
            steps: 0,
            x,
            actuators,
            commands,
            outcome: Outcome::Running,
            metrics: Metrics::new(),
            peaks: peaks::AttitudePeaks::new(initial_yaw_rad),
            last_aux: Aux::default(),
            blend: None,
            configuration_state: configuration::ConfigurationState::LANDING,
            ground_run: None,
            lifted_off_s: None,
        };
        let (_, aux) = eom::derivative(&sim.ctx(), wind, 0.0, &sim.x);
        sim.last_aux = aux;
        sim.metrics.min_height_m = -sim.x[2];
        sim
    }

    /// Move the flaps and the gear (between the landing and the retracted configuration,
    /// [`configuration`]); changes nothing for an aircraft not in its landing configuration.
    pub fn set_configuration(&mut self, state: configuration::ConfigurationState) {
        if state == self.configuration_state {
            return;
        }
        if self.blend.is_none() {
            self.blend = configuration::ConfigurationBlend::new(&self.aircraft);
        }
        if let Some(b) = &self.blend {
            b.apply(&mut self.aircraft, state);
            self.configuration_state = state;
        }
    }

    /// Where the flaps and the gear are.
    pub fn configuration_state(&self) -> configuration::ConfigurationState {
        self.configuration_state
    }

    /// Whether the aircraft is on its take-off run (the gear on the runway, [`gear`]).
    pub fn is_on_runway(&self) -> bool {
        self.ground_run.is_some()
    }

    /// When a take-off run ended with every wheel [`gear::LIFTOFF_CLEARANCE_M`] above the
    /// runway, s (`None` before, or without a take-off run).
    pub fn lifted_off_s(&self) -> Option<f64> {
        self.lifted_off_s
    }

    /// A simulator at rest on its gear on the runway, rolling along `heading_rad` at
    /// `ground_speed_mps` with the CG above `position_ne_m` (a take-off run, [`gear`]), the
    /// flaps and gear at `configuration` through `blend`. The height and pitch are the
    /// struts' equilibrium under the weight, the lift and the moments at that speed (a few
    /// Newton steps on the vertical and the pitch acceleration), so the run starts without a
    /// bounce.
    #[allow(clippy::too_many_arguments)]
    pub fn on_runway(
        aircraft: Aircraft,
        config: SimConfig,
        run: gear::GroundRun,
        position_ne_m: [f64; 2],
        heading_rad: f64,
        ground_speed_mps: f64,
        actuators: ActuatorState,
        commands: Controls,
        stabilizer_units: f64,
        blend: Option<(
            configuration::ConfigurationBlend,
            configuration::ConfigurationState,
        )>,
        wind: &dyn WindField,
    ) -> Self {
        let state = |h: f64, pitch: f64| -> StateArray {
            let p = Vector3::new(position_ne_m[0], position_ne_m[1], -h);
            let q = frames::ned_from_body(Euler {
                roll_rad: 0.0,
                pitch_rad: pitch,
                yaw_rad: heading_rad,
            });
            let v_ned = Vector3::new(heading_rad.cos(), heading_rad.sin(), 0.0) * ground_speed_mps;
            let v = match config.form {
                EomForm::Inertial => q.inverse() * v_ned,
                EomForm::AirRelative => q.inverse() * (v_ned - wind.wind_ned_mps(&p, 0.0)),
            };
            let v_air = q.inverse() * (v_ned - wind.wind_ned_mps(&p, 0.0));
            let alpha = v_air.z.atan2(v_air.x.max(1e-6));
            eom::pack(&p, &v, &q, &Vector3::zeros(), alpha)
        };
        let mut sim = Self::new(
            aircraft,
            config,
            state(gear::CG_HEIGHT_STATIC_M, 0.0),
            actuators,
            commands,
            stabilizer_units,
            wind,
        );
        if let Some((b, c)) = blend {
            b.apply(&mut sim.aircraft, c);
            sim.blend = Some(b);
            sim.configuration_state = c;
        }
        sim.ground_run = Some(run);
        // Newton on (vertical acceleration, pitch acceleration) over (height, pitch).
        let residual = |sim: &Self, h: f64, pitch: f64| -> [f64; 2] {
            let x = state(h, pitch);
            let (dx, _) = eom::derivative(&sim.ctx(), wind, 0.0, &x);
            // The body-z acceleration and q̇; at pitch ~0 body z is the vertical.
            [dx[5], dx[11]]
        };
        let (mut h, mut pitch) = (gear::CG_HEIGHT_STATIC_M, 0.0);
        for _ in 0..20 {
            let r0 = residual(&sim, h, pitch);
            if r0[0].abs() < 1e-9 && r0[1].abs() < 1e-12 {
                break;
            }
            let (dh, dp) = (1e-4, 1e-5);
            let rh = residual(&sim, h + dh, pitch);
            let rp = residual(&sim, h, pitch + dp);
            let j = nalgebra::Matrix2::new(
                (rh[0] - r0[0]) / dh,
                (rp[0] - r0[0]) / dp,
                (rh[1] - r0[1]) / dh,
                (rp[1] - r0[1]) / dp,
            );
            let Some(inv) = j.try_inverse() else { break };
            let step = inv * nalgebra::Vector2::new(r0[0], r0[1]);
            h -= step[0].clamp(-0.2, 0.2);
            pitch -= step[1].clamp(-0.02, 0.02);
        }
        sim.x = state(h, pitch);
        let (_, aux) = eom::derivative(&sim.ctx(), wind, 0.0, &sim.x);
        sim.last_aux = aux;
        sim.metrics.min_height_m = h;
        sim.peaks = peaks::AttitudePeaks::new(heading_rad);
        sim
    }

    /// A simulator started from a trim solution at `position_ned_m` with heading `heading_rad`,
    /// in the wind field (the air-relative motion is the trimmed one; the ground velocity adds
    /// the local wind).
    pub fn from_trim(
        aircraft: Aircraft,
        config: SimConfig,
        trim: &trim::TrimResult,
        position_ned_m: Vector3<f64>,
        heading_rad: f64,
        wind: &dyn WindField,
    ) -> Self {
        let q = frames::ned_from_body(Euler {
            roll_rad: 0.0,
            pitch_rad: trim.pitch_rad,
            yaw_rad: heading_rad,
        });
        let v_air_body =
            Vector3::new(trim.alpha_rad.cos(), 0.0, trim.alpha_rad.sin()) * trim.airspeed_mps;
        let w_body = q.inverse() * wind.wind_ned_mps(&position_ned_m, 0.0);
        let v = match config.form {
            EomForm::Inertial => v_air_body + w_body,
            EomForm::AirRelative => v_air_body,
        };
        let x = eom::pack(&position_ned_m, &v, &q, &Vector3::zeros(), trim.alpha_rad);
        let stab = trim.stabilizer_units;
        Self::new(
            aircraft,
            config,
            x,
            trim.actuators,
            trim.controls,
            stab,
            wind,
        )
    }

    fn ctx(&self) -> DerivContext<'_> {
        DerivContext {
            aircraft: &self.aircraft,
            mass: &self.mass,
            actuators: &self.actuators,
            stabilizer_rad: self.stabilizer_rad,
            field_elevation_m: self.config.field_elevation_m,
            gravity_mps2: self.config.gravity_mps2,
            form: self.config.form,
            forces: self.config.forces,
            gear: self.ground_run.as_ref().map(|r| &r.gear),
        }
    }

    /// Attitude `ned_from_body`.
    pub fn attitude(&self) -> UnitQuaternion<f64> {
        eom::attitude(&self.x)
    }

    /// Height above ground, m.
    pub fn height_m(&self) -> f64 {
        -self.x[2]
    }

    /// Advance one physics step with the given commands. Returns the outcome; once terminal,
    /// further calls change nothing.
    pub fn step(&mut self, commands: &Controls, wind: &mut dyn WindField) -> Outcome {
        if self.outcome.is_terminal() {
            return self.outcome;
        }
        let dt = self.config.dt_s;
        self.commands = *commands;
        let sigma = self.last_aux.air.sigma.max(1e-3);
        // Kept so that a step that ends the episode before integrating leaves no trace.
        let actuators_before = self.actuators;
        self.actuators.advance(&self.aircraft, commands, dt, sigma);
        let p = eom::position(&self.x);
        let wind_before = if self.config.form == EomForm::AirRelative {
            wind.wind_ned_mps(&p, self.t_s)
        } else {
            Vector3::zeros()
        };
        let ctx = WindStepContext {
            t_s: self.t_s,
            dt_s: dt,
            position_ned_m: p,
            velocity_ned_mps: self.last_aux.velocity_ned_mps,
            airspeed_mps: self.last_aux.air.airspeed_mps,
        };
        wind.advance(&ctx);
        if self.config.form == EomForm::AirRelative {
            // A stochastic component jumped between steps: the air-relative velocity jumps by
            // the opposite amount (the ground velocity is continuous).
            let jump_ned = wind.wind_ned_mps(&p, self.t_s) - wind_before;
            let jump_body = self.attitude().inverse() * jump_ned;
            for i in 0..3 {
                self.x[3 + i] -= jump_body[i];
            }
        }
        let (mut x_new, aux) = eom::rk4_step(&self.ctx(), &*wind, self.t_s, &self.x, dt);
        self.last_aux = aux;
        let m = &mut self.metrics;
        m.min_airspeed_mps = m.min_airspeed_mps.min(aux.air.airspeed_mps);
        m.max_alpha_rad = m.max_alpha_rad.max(aux.air.alpha_rad);
        if aux.air.alpha_rad > self.aircraft.stick_shaker_alpha_rad {
            m.time_above_shaker_s += dt;
        }
        if !aux.air.alpha_rad.is_finite() || !aux.air.airspeed_mps.is_finite() {
            self.actuators = actuators_before;
            self.outcome = Outcome::Diverged;
            return self.outcome;
        }
        if self.config.rules.terminate_on_stall
            && aux.air.alpha_rad >= self.config.rules.stall_alpha_rad
        {
            self.actuators = actuators_before;
            self.outcome = Outcome::Stalled;
            return self.outcome;
        }
        let qn =
            (x_new[6] * x_new[6] + x_new[7] * x_new[7] + x_new[8] * x_new[8] + x_new[9] * x_new[9])
                .sqrt();
        m.max_quaternion_norm_error = m.max_quaternion_norm_error.max((qn - 1.0).abs());
        for v in &mut x_new[6..10] {
            *v /= qn;
        }
        let finite = x_new.iter().all(|v| v.is_finite());
        let speed2 = x_new[3] * x_new[3] + x_new[4] * x_new[4] + x_new[5] * x_new[5];
        let rate2 = x_new[10] * x_new[10] + x_new[11] * x_new[11] + x_new[12] * x_new[12];
        if !finite || speed2 > 500.0 * 500.0 || rate2 > 20.0 * 20.0 {
            self.actuators = actuators_before;
            self.outcome = Outcome::Diverged;
            return self.outcome;
        }
        self.x = x_new;
        self.steps += 1;
        self.t_s = self.steps as f64 * dt;
        let h = -self.x[2];
        m.min_height_m = m.min_height_m.min(h);
        self.peaks.update(&eom::attitude(&self.x), m);
        if let Some(run) = &self.ground_run {
            // The take-off run: the gear carries the aircraft; a wheel off the paved surface is
            // a runway excursion; once every wheel is clear the gear is off for good.
            let r = eom::attitude(&self.x).to_rotation_matrix().into_inner();
            let wheels = run.wheels(&eom::position(&self.x), &r);
            if wheels.off_runway {
                self.outcome = Outcome::Crashed;
                return self.outcome;
            }
            if wheels.lowest_m > gear::LIFTOFF_CLEARANCE_M {
                self.ground_run = None;
                self.lifted_off_s = Some(self.t_s);
            }
        }
        if h <= self.config.rules.crash_height_m {
            let sink_mps = aux.velocity_ned_mps.z;
            let euler = frames::euler_of(&eom::attitude(&self.x));
            let gear_down = !self.configuration_state.gear_up;
            self.outcome = match &self.config.rules.landing {
                Some(rule)
                    if rule.is_landing(&eom::position(&self.x), sink_mps, &euler, gear_down) =>
                {
                    Outcome::Landed
                }
                _ => Outcome::Crashed,
            };
        }
        self.outcome
    }

    /// Everything observable now (one extra derivative evaluation and a wind gradient).
    pub fn snapshot(&self, wind: &dyn WindField) -> Snapshot {
        let ctx = self.ctx();
        let (dx, aux) = eom::derivative(&ctx, wind, self.t_s, &self.x);
        let q = self.attitude();
        let p = eom::position(&self.x);
        let g = self.config.gravity_mps2;
        let v_ned = aux.velocity_ned_mps;
        let wind_rate_ned = wind.wind_rate_along_path_ned_mps2(&p, &v_ned, self.t_s);
        let omega = eom::omega(&self.x);
        // Air-relative acceleration in body axes.
        let v_dot_int = Vector3::new(dx[3], dx[4], dx[5]);
        let v_air = aux.air_velocity_body_mps;
        let air_accel_body = match self.config.form {
            EomForm::Inertial => {
                let w_body = q.inverse() * aux.wind_ned_mps;
                v_dot_int - (q.inverse() * wind_rate_ned - omega.cross(&w_body))
            }
            EomForm::AirRelative => v_dot_int,
        };
        let v = aux.air.airspeed_mps.max(1e-9);
        let airspeed_rate = v_air.dot(&air_accel_body) / v;
        let ground_speed = (v_ned.x * v_ned.x + v_ned.y * v_ned.y).sqrt();
        let air_ned = q * v_air;
        let air_horizontal = (air_ned.x * air_ned.x + air_ned.y * air_ned.y).sqrt();
        let f_factor = f_factor_from_rates(&aux.wind_ned_mps, &wind_rate_ned, &air_ned, g);
        let vertical_speed = -v_ned.z;
        Snapshot {
            t_s: self.t_s,
            position_ned_m: p,
            height_m: -p.z,
            velocity_ned_mps: v_ned,
            vertical_speed_mps: vertical_speed,
            euler: frames::euler_of(&q),
            omega_body_radps: omega,
            airspeed_mps: aux.air.airspeed_mps,
            airspeed_rate_mps2: airspeed_rate,
            alpha_rad: aux.air.alpha_rad,
            beta_rad: aux.air.beta_rad,
            qbar_pa: aux.air.qbar_pa,
            mach: aux.air.mach,
            flight_path_angle_rad: vertical_speed.atan2(ground_speed),
            air_path_angle_rad: (-air_ned.z).atan2(air_horizontal),
            wind_ned_mps: aux.wind_ned_mps,
            wind_rate_ned_mps2: wind_rate_ned,
            f_factor,
            f_factor_1km: f_factor,
            thrust_n: aux.thrust_n,
            drag_n: aux.air.qbar_pa * self.aircraft.wing_area_m2 * aux.coefficients.cd,
            side_force_n: aux.air.qbar_pa * self.aircraft.wing_area_m2 * aux.coefficients.cy,
            cl: aux.coefficients.cl,
            cd: aux.coefficients.cd,
            specific_energy_rate_mps: vertical_speed + v * airspeed_rate / g,
            actuators: self.actuators,
            commands: self.commands,
            stick_shaker: aux.air.alpha_rad > self.aircraft.stick_shaker_alpha_rad,
            outcome: self.outcome,
        }
    }
}

/// F = Ẇx/g − W_h/V with W_x along the horizontal air-velocity direction (tailwind positive).
fn f_factor_from_rates(
    wind_ned_mps: &Vector3<f64>,
    wind_rate_ned_mps2: &Vector3<f64>,
    air_velocity_ned_mps: &Vector3<f64>,
    g: f64,
) -> f64 {
    let v = air_velocity_ned_mps.norm();
    let h = (air_velocity_ned_mps.x.powi(2) + air_velocity_ned_mps.y.powi(2)).sqrt();
    if v < 1e-6 || h < 1e-6 {
        return 0.0;
    }
    let (ux, uy) = (air_velocity_ned_mps.x / h, air_velocity_ned_mps.y / h);
    let wx_rate = wind_rate_ned_mps2.x * ux + wind_rate_ned_mps2.y * uy;
    crate::wind::ffactor::f_factor_from_components(
        wx_rate * crate::units::G0_MPS2 / g,
        -wind_ned_mps.z,
        v,
    )
}

#[cfg(test)]
mod tests {
    use super::{LandingRule, Outcome};
    use crate::frames::Euler;
    use nalgebra::Vector3;

    /// Each limit of the landing rule on its own: inside is a landing, just outside is not.
    #[test]
    fn landing_rule_limits_one_by_one() {
        // A runway heading east (90°) from (100, 200), 3000 m.
        let r = LandingRule::b737_800([100.0, 200.0], 90f64.to_radians(), 3000.0);
        let att = |pitch_deg: f64, roll_deg: f64| Euler {
            roll_rad: roll_deg.to_radians(),
            pitch_rad: pitch_deg.to_radians(),
            yaw_rad: 90f64.to_radians(),
        };
        let on = Vector3::new(110.0, 700.0, 0.0); // 500 m past, 10 m left of the centreline
        assert!(r.is_landing(&on, 1.0, &att(4.0, 2.0), true));
        assert!(!r.is_landing(&on, 1.0, &att(4.0, 2.0), false), "gear up");
        assert!(r.is_landing(&on, 3.04, &att(4.0, 2.0), true));
        assert!(
            !r.is_landing(&on, 3.06, &att(4.0, 2.0), true),
            "sink > 10 ft/s"
        );
        assert!(!r.is_landing(&on, 1.0, &att(-0.5, 2.0), true), "nose first");
        assert!(
            !r.is_landing(&on, 1.0, &att(10.5, 2.0), true),
            "tail strike"
        );
        assert!(!r.is_landing(&on, 1.0, &att(4.0, -6.5), true), "bank");
        let short = Vector3::new(100.0, 150.0, 0.0);
        assert!(!r.is_landing(&short, 1.0, &att(4.0, 0.0), true), "short");
        let long = Vector3::new(100.0, 3250.0, 0.0);
        assert!(
            !r.is_landing(&long, 1.0, &att(4.0, 0.0), true),
            "past the end"
        );
        let side = Vector3::new(77.0, 700.0, 0.0); // 23 m left
        assert!(
            !r.is_landing(&side, 1.0, &att(4.0, 0.0), true),
            "off the side"
        );
    }

    /// One name per outcome: the label, Display and serde agree; `running` is still read.
    #[test]
    fn outcome_has_one_name_everywhere() {
        for (o, name) in [
            (Outcome::Running, "survived"),
            (Outcome::Crashed, "crashed"),
            (Outcome::Landed, "landed"),
            (Outcome::Stalled, "stalled"),
            (Outcome::Diverged, "diverged"),
        ] {
            assert_eq!(o.label(), name);
            assert_eq!(o.to_string(), name);
            assert_eq!(serde_json::to_string(&o).unwrap(), format!("\"{name}\""));
            assert_eq!(Outcome::from_label(name), Some(o));
            assert_eq!(
                serde_json::from_str::<Outcome>(&format!("\"{name}\"")).unwrap(),
                o
            );
        }
        assert_eq!(Outcome::from_label("running"), Some(Outcome::Running));
        assert_eq!(
            serde_json::from_str::<Outcome>("\"running\"").unwrap(),
            Outcome::Running
        );
        assert_eq!(Outcome::from_label("Running"), None);
    }
}

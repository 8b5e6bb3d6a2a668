//! The vehicle's numeric core (pure, no I/O, no tokio): the simulator stepped at the physics
//! rate, the scenario's controller at the control rate, commands received over MAVLink
//! overriding it per axis while fresh, and the telemetry schedule. The async loop in
//! [`super`] feeds it messages and clocks and sends what it returns.
//!
//! # Commands (as ArduPlane treats them, docs/mavlink.md#commands)
//! - RC_CHANNELS_OVERRIDE and MANUAL_CONTROL are honoured only from the system ids in
//!   [`VehicleCore::gcs_sysids`] (ArduPilot: only `MAV_GCS_SYSID`, `SYSID_MYGCS` before 4.7, default 255). The default,
//!   [`DEFAULT_GCS_SYSIDS`], is 255 (a GCS) and 1 (the daemon's default system id: a
//!   companion on the vehicle's own system), so the daemon's default configuration can fly
//!   it; `--gcs-sysid 255` emulates ArduPilot exactly. Others are counted
//!   ([`InputCounters::rejected_sysid`]) and dropped.
//! - RC_CHANNELS_OVERRIDE per channel (MAVLink spec): channels 1–8: `UINT16_MAX` = ignore
//!   (the axis keeps whatever it had), 0 = release to the scenario's controller; channels
//!   9–18: 0 and `UINT16_MAX` = ignore, `UINT16_MAX − 1` = release. Other values must be a PWM
//!   in 800–2200 µs (else refused and counted, [`InputCounters::out_of_range`]; the axis keeps
//!   what it had); 800–1000 and 2000–2200 saturate at the travel ends.
//!   Each channel is read with its `RCn_MIN/TRIM/MAX/REVERSED` and its role from `RCMAP_*`
//!   (the parameter table, [`super::params`]), in ArduPilot's documented sense
//!   ([`channels::rc_sense`]: larger PWM = roll right, pitch up, more throttle, yaw right).
//!   An override stays in force for `RC_OVERRIDE_TIME` s (0: overrides ignored; −1: until
//!   released).
//! - MANUAL_CONTROL: `INT16_MAX` = axis unused (kept); values outside ±1000 are refused and
//!   counted. The axes as ArduPlane's `GCS_MAVLINK_Plane::handle_manual_control_axes` takes
//!   them: y → roll stick, r → yaw stick, z 0…1000 → throttle lever, and x → pitch stick
//!   **negated** (MAVLink common.xml MANUAL_CONTROL: x is "forward(1000)-backward(-1000)
//!   movement on a joystick and the pitch of a vehicle": stick forward is nose down; ArduPlane
//!   calls `manual_override(channel_pitch, x, …, reversed = true)`).
//! - PARAM_REQUEST_READ / PARAM_REQUEST_LIST / PARAM_SET: the [`ParamTable`]
//!   ([`ParamTable::arduplane_rc`]: ArduPlane's defaults, `MAV_GCS_SYSID` = the first GCS id,
//!   `RC_OVERRIDE_TIME` = [`DEFAULT_FRESH_S`]).
//! - When commands stop after they have flown (the daemon released the aircraft, or its
//!   commands went stale), a scenario with an approach mode flies the autopilot's go-around
//!   (`episode::autopilot::go_around`), never the approach again.
//! - SET_ATTITUDE_TARGET (ArduPlane GUIDED semantics): roll from `q` is applied when the
//!   attitude is not ignored or the roll-rate-ignore bit is clear, pitch likewise with the
//!   pitch-rate bit; yaw is left to the autopilot; throttle unless THROTTLE_IGNORE
//!   (`thrust_body[0]` with THRUST_BODY_SET, as PX4). An ignored field leaves that axis's
//!   earlier target in force; each axis has its own freshness.

use super::channels::{self, Axis, AxisValues, ChannelMap, ChannelValue, RcInput};
use super::intervals::{self, IntervalChange, Schedule};
use super::params::ParamTable;
use super::services::{self, STREAM_GROUPS};
use nalgebra::{Quaternion, UnitQuaternion};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use shearguard_core::contract::detector::{Warning, WarningState};
use shearguard_core::contract::loops::{self, LoopGains, PitchHold};
use shearguard_core::contract::{ControlInput, Controller, EpisodeContext, Observation};
use shearguard_core::scenario::Scenario;
use shearguard_core::sim::actuators::Controls;
use shearguard_core::sim::aircraft::ActuatorProfile;
use shearguard_core::sim::{Simulator, Snapshot};
use shearguard_core::wind::WindSum;
use shearguard_core::wind::ffactor::TrailingMeanF;
use shearguard_guidance::episode;
use shearguard_guidance::sensor::{self, WindEkf};
use shearguard_link::dialect::{
    AUTOPILOT_VERSION_DATA, COMMAND_ACK_DATA, MESSAGE_INTERVAL_DATA, MavCmd, MavMissionResult,
    MavParamType, MavProtocolCapability, MavResult,
};
use shearguard_link::{
    EncoderConfig, GeoOrigin, MavHeader, MavMessage, TelemetryEncoder, VEHICLE_SYSTEM_ID,
};

/// How long a received command stays in force, s (link clock).
pub const DEFAULT_FRESH_S: f64 = 0.5;

/// Counters of what came in.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct InputCounters {
    /// Messages handled (commands, overrides, targets).
    pub commands: u64,
    /// Messages addressed to another system, or of a kind the vehicle ignores.
    pub ignored: u64,
    /// Commands answered UNSUPPORTED or DENIED.
    pub refused: u64,
    /// RC_CHANNELS_OVERRIDE / MANUAL_CONTROL from a system id not in the GCS list.
    pub rejected_sysid: u64,
    /// Values refused: RC PWM outside 800–2200 µs (per channel), MANUAL_CONTROL axes outside
    /// ±1000, non-finite attitude targets.
    pub out_of_range: u64,
}

/// The system ids whose RC_CHANNELS_OVERRIDE / MANUAL_CONTROL are honoured by default: 255 (a
/// GCS, ArduPilot's `SYSID_MYGCS` default) and 1 (the daemon's default system id).
pub const DEFAULT_GCS_SYSIDS: [u8; 2] = [255, 1];

/// Per-axis attitude targets: (value, received at link time s).
#[derive(Debug, Clone, Copy, Default)]
struct AttitudeTarget {
    roll_rad: Option<(f64, f64)>,
    pitch_rad: Option<(f64, f64)>,
    throttle: Option<(f64, f64)>,
}

/// The simulated autopilot.
pub struct VehicleCore {
    sim: Simulator,
    wind: WindSum,
    controller: Box<dyn Controller>,
    ctx: EpisodeContext,
    warning: WarningState,
    warning_since_s: Option<f64>,
    encoder: TelemetryEncoder,
    /// One telemetry schedule per link (intervals are per link, as ArduPilot's).
    schedules: Vec<Schedule>,
    /// The link the message being handled came from.
    link: usize,
    f_mean: TrailingMeanF,
    map: ChannelMap,
    /// Freshness window of received commands, s.
    pub fresh_s: f64,
    direct: AxisValues<Option<(f64, f64)>>,
    target: AttitudeTarget,
    /// System ids whose RC_CHANNELS_OVERRIDE / MANUAL_CONTROL are honoured (the first is
    /// reported as `MAV_GCS_SYSID`).
    pub gcs_sysids: Vec<u8>,
    /// The parameter table (RCMAP_*, RCn_*, MAV_GCS_SYSID, RC_OVERRIDE_TIME, FBWA limits, …).
    pub params: ParamTable,
    pitch_hold: PitchHold,
    gains: LoopGains,
    commands: Controls,
    control_every: u64,
    n_steps: u64,
    k: u64,
    last: Snapshot,
    ended_at_s: Option<f64>,
    /// Input counters.
    pub counters: InputCounters,
    /// The scenario's approach mode, flown until the first command arrives (`trim-held`: the
    /// vehicle's own controller throughout).
    approach: shearguard_guidance::episode::approach::Handover,
    commanded: bool,
    /// The WIND message is an autopilot's estimate (EKF-like: the air-data wind of
    /// noisy sensors, lagged, no vertical), not the true wind.
    wind_ekf: WindEkf,
    wind_noise: ChaCha8Rng,
    wind_noise_scale: f64,
}

fn clip(x: f64, lo: f64, hi: f64) -> f64 {
    x.clamp(lo, hi)
}

impl VehicleCore {
    /// A vehicle at the scenario's initial condition, flying `controller` when nobody commands.
    pub fn new(scenario: &Scenario, mut controller: Box<dyn Controller>, map: ChannelMap) -> Self {
        let wind = scenario.wind_field(None);
        let sim = scenario.simulator(&wind);
        let ctx = episode::context(scenario, 0);
        controller.reset(&ctx);
        let dt = sim.config.dt_s;
        let origin = GeoOrigin::new(39.85, -104.67, sim.config.field_elevation_m)
            .or_else(|_| GeoOrigin::new(39.85, -104.67, 0.0))
            .expect("a valid origin");
        let mut f_mean = TrailingMeanF::new(1000.0);
        let mut last = sim.snapshot(&wind);
        last.f_factor_1km = f_mean.push(last.position_ned_m, last.f_factor);
        let commands = sim.commands;
        let approach = shearguard_guidance::episode::approach::Handover::new(
            scenario,
            Warning::Fixed {
                t_s: scenario.encounter.warning_time_s,
            },
            0,
        );
        let sensors = scenario.sensors();
        let mut wind_noise =
            ChaCha8Rng::seed_from_u64(shearguard_core::wind::mix_seed(sensors.seed ^ 0x5749_4E44));
        let mut wind_ekf = WindEkf::new(sensors.wind_lag_s);
        wind_ekf.update(
            &sensor::noisy(&last, sensors.noise_scale, &mut wind_noise),
            last.t_s,
        );
        let mut core = Self {
            approach,
            commanded: false,
            wind_ekf,
            wind_noise,
            wind_noise_scale: sensors.noise_scale,
            control_every: ((scenario.control_period_s / dt).round() as u64).max(1),
            n_steps: (scenario.duration_s / dt).round() as u64,
            warning: WarningState::new(Warning::Fixed {
                t_s: scenario.encounter.warning_time_s,
            }),
            warning_since_s: None,
            encoder: TelemetryEncoder::new(EncoderConfig {
                // The sticks of an RC override act as the surfaces here, as in ArduPlane's
                // MANUAL: that is the mode reported.
                mode: shearguard_link::dialect::PlaneMode::PLANE_MODE_MANUAL,
                ..EncoderConfig::new(origin)
            }),
            schedules: vec![Schedule::new(0.0, dt)],
            link: 0,
            f_mean,
            map,
            fresh_s: DEFAULT_FRESH_S,
            direct: [None; 4],
            target: AttitudeTarget::default(),
            gcs_sysids: DEFAULT_GCS_SYSIDS.to_vec(),
            params: ParamTable::arduplane_rc(
                [
                    map.channels[Axis::Aileron.index()],
                    map.channels[Axis::Elevator.index()],
                    map.channels[Axis::Throttle.index()],
                    map.channels[Axis::Rudder.index()],
                ],
                DEFAULT_GCS_SYSIDS[0],
                DEFAULT_FRESH_S as f32,
            ),
            pitch_hold: PitchHold::default(),
            gains: LoopGains::default(),
            commands,
            k: 0,
            last,
            ended_at_s: None,
            counters: InputCounters::default(),
            sim,
            wind,
            controller,
            ctx,
        };
        core.add_vehicle_params(scenario);
        core
    }

    /// MAV_SYSID, the scenario's facts (read-only) and link 0's stream rates.
    fn add_vehicle_params(&mut self, scenario: &Scenario) {
        use MavParamType::{MAV_PARAM_TYPE_INT16, MAV_PARAM_TYPE_REAL32};
        let facts: [(&str, MavParamType, f64); 4] = [
            (
                "MAV_SYSID",
                MAV_PARAM_TYPE_INT16,
                f64::from(VEHICLE_SYSTEM_ID),
            ),
            ("SIM_DURATION", MAV_PARAM_TYPE_REAL32, scenario.duration_s),
            (
                "SIM_WARN_T",
                MAV_PARAM_TYPE_REAL32,
                scenario.encounter.warning_time_s,
            ),
            ("SIM_DT", MAV_PARAM_TYPE_REAL32, self.dt_s()),
        ];
        for (name, kind, v) in facts {
            let _ = self.params.add(name, kind, v as f32, true, None);
        }
        self.add_stream_params(0);
    }

    fn add_stream_params(&mut self, link: usize) {
        for (suffix, _, kinds) in STREAM_GROUPS {
            let hz = intervals::default_rate_hz(kinds[0]) as f32;
            let _ = self.params.add(
                &services::stream_param(link, suffix),
                MavParamType::MAV_PARAM_TYPE_INT16,
                hz,
                false,
                Some((0.0, 50.0)),
            );
        }
    }

    /// Set stream group `group` of link `link` to `hz` (0 = off) on its schedule.
    fn apply_stream_rate(&mut self, link: usize, group: usize, hz: f64) {
        let now = self.stream_now();
        let Some(sched) = self.schedules.get_mut(link) else {
            return;
        };
        for &kind in STREAM_GROUPS[group].2 {
            let interval_us = if hz > 0.0 { 1e6 / hz } else { -1.0 };
            let _ = sched.set_interval(intervals::message_id(kind), interval_us, now);
        }
    }

    /// Simulation time, s.
    pub fn t_s(&self) -> f64 {
        self.sim.t_s
    }

    /// The physics step, s.
    pub fn dt_s(&self) -> f64 {
        self.sim.config.dt_s
    }

    /// Whether the episode is over (duration reached or a terminal outcome).
    pub fn finished(&self) -> bool {
        self.ended_at_s.is_some()
    }

    /// The latest snapshot.
    pub fn snapshot(&self) -> &Snapshot {
        &self.last
    }

    /// The commands in force.
    pub fn commands(&self) -> Controls {
        self.commands
    }

    /// The actuator profile.
    pub fn profile(&self) -> &ActuatorProfile {
        &self.ctx.profile
    }

    fn observe(&mut self) -> Snapshot {
        let mut s = self.sim.snapshot(&self.wind);
        s.f_factor_1km = self.f_mean.push(s.position_ned_m, s.f_factor);
        s.commands = self.commands;
        self.last = s;
        self.wind_ekf.update(
            &sensor::noisy(&s, self.wind_noise_scale, &mut self.wind_noise),
            s.t_s,
        );
        s
    }

    /// The calibration of RC channel `ch` (`RCn_MIN/TRIM/MAX/REVERSED`; ArduPilot's defaults
    /// where a value is missing).
    pub fn rc_input(&self, ch: u8) -> RcInput {
        let d = RcInput::default();
        let get = |k: &str, dv: u16| {
            self.params
                .get(&format!("RC{ch}_{k}"))
                .map_or(dv, |v| v as u16)
        };
        RcInput {
            min: get("MIN", d.min),
            trim: get("TRIM", d.trim),
            max: get("MAX", d.max),
            reversed: self
                .params
                .get(&format!("RC{ch}_REVERSED"))
                .is_some_and(|v| v != 0.0),
        }
    }

    /// The autopilot's wind estimate (what WIND sends), NED, m/s.
    pub fn wind_estimate_ned_mps(&self) -> nalgebra::Vector3<f64> {
        self.wind_ekf.wind_ned_mps()
    }

    /// The flight mode HEARTBEAT reports (default MANUAL: an RC override's sticks act as the
    /// surfaces here; SET_ATTITUDE_TARGET is taken in any mode, unlike ArduPlane, which takes
    /// it in GUIDED only).
    pub fn set_flight_mode(&mut self, mode: shearguard_link::dialect::PlaneMode) {
        self.encoder.config.mode = mode;
    }

    /// The flight mode HEARTBEAT reports.
    pub fn flight_mode(&self) -> shearguard_link::dialect::PlaneMode {
        self.encoder.config.mode
    }

    /// Serve `n` links (≥ 1), each with its own telemetry schedule (new ones start at the
    /// default rates now).
    pub fn set_links(&mut self, n: usize) {
        let t = self.last.t_s;
        let dt = self.dt_s();
        let before = self.schedules.len();
        self.schedules
            .resize_with(n.max(1), || Schedule::new(t, dt));
        for l in before..self.schedules.len() {
            self.add_stream_params(l);
        }
    }

    /// The number of links served.
    pub fn links(&self) -> usize {
        self.schedules.len()
    }

    /// Link 0's part of a per-link result.
    fn link0(v: Vec<(usize, Vec<MavMessage>)>) -> Vec<MavMessage> {
        v.into_iter()
            .find(|(l, _)| *l == 0)
            .map(|(_, m)| m)
            .unwrap_or_default()
    }

    /// Encode what each link's schedule has due at `t` from `s`.
    fn due_links(&mut self, s: &Snapshot, t: f64) -> Vec<(usize, Vec<MavMessage>)> {
        let mut out = Vec::new();
        for l in 0..self.schedules.len() {
            let kinds = self.schedules[l].due(t);
            let m = self.encoder.encode(s, &kinds);
            if !m.is_empty() {
                out.push((l, m));
            }
        }
        out
    }

    fn any_due(&self, t: f64) -> bool {
        self.schedules.iter().any(|s| s.any_due(t))
    }

    /// The telemetry due at the start (t = 0): call once before the first [`step`](Self::step).
    pub fn initial_telemetry(&mut self) -> Vec<MavMessage> {
        Self::link0(self.initial_telemetry_links())
    }

    /// [`initial_telemetry`](Self::initial_telemetry) for every link.
    pub fn initial_telemetry_links(&mut self) -> Vec<(usize, Vec<MavMessage>)> {
        let s = self.wind_ekf.apply(&self.last);
        self.due_links(&s, s.t_s)
    }

    fn control(&mut self, s: &Snapshot, link_now_s: f64) {
        let obs = Observation::from_snapshot(s);
        if self.warning_since_s.is_none() {
            self.warning_since_s = self.warning.update(&obs);
        }
        let mut c = self.controller.command(&ControlInput {
            obs,
            warning_since_s: self.warning_since_s,
        });
        let fresh = |at: f64| link_now_s - at < self.fresh_s && link_now_s >= at - 1.0;
        let live = |x: Option<(f64, f64)>| x.filter(|&(_, at)| fresh(at));
        let (pitch_t, roll_t, throttle_t) = (
            live(self.target.pitch_rad),
            live(self.target.roll_rad),
            live(self.target.throttle),
        );
        // The approach mode (autopilot, pilot) flies until the first command arrives; then it
        // disconnects and the commands (and the vehicle's own controller) fly.
        let any_direct = self
            .direct
            .iter()
            .any(|d| d.is_some_and(|(_, at)| fresh(at)));
        let live = pitch_t.is_some() || roll_t.is_some() || throttle_t.is_some() || any_direct;
        if live {
            self.commanded = true;
        }
        if !self.commanded {
            if let Some(a) = self.approach.approach_command(s) {
                c = a;
            }
        } else if !live && self.approach.has_approach_mode() {
            // The escape's commands have stopped (released, or no longer fresh): the
            // autopilot flies its go-around (TOGA, go-around pitch, the retraction schedule,
            // the level-off), not the approach again.
            self.approach.engage_go_around(s);
            if let Some(a) = self.approach.approach_command(s) {
                c = a;
            }
        }
        if let Some(state) = self.approach.configuration() {
            self.sim.set_configuration(state);
        }
        let p = &self.ctx.profile;
        if let Some((pitch, _)) = pitch_t {
            c.elevator_rad = self.pitch_hold.elevator_rad(
                &self.gains,
                &obs,
                pitch,
                self.ctx.trim.elevator_rad,
                &p.elevator,
            );
        } else {
            self.pitch_hold.reset();
        }
        if let Some((roll, _)) = roll_t {
            let g = &self.gains;
            c.aileron_rad = p
                .aileron
                .clip(-(g.roll_p * (obs.roll_rad - roll) + g.roll_d * obs.rates_body_radps[0]));
            c.rudder_rad = loops::rudder_rad(g, &obs, &p.rudder);
        }
        if let Some((th, _)) = throttle_t {
            c.throttle = th;
        }
        // RC_OVERRIDE_TIME: > 0 s in force that long; −1 until released; 0 overrides ignored.
        let rc_time_s = f64::from(self.params.get("RC_OVERRIDE_TIME").unwrap_or(0.0));
        let rc_fresh =
            |at: f64| link_now_s >= at - 1.0 && (rc_time_s < 0.0 || link_now_s - at < rc_time_s);
        for axis in Axis::ALL {
            // A direct override wins over an attitude target on the same axis when newer.
            let target_at = match axis {
                Axis::Throttle => throttle_t,
                Axis::Elevator => pitch_t,
                Axis::Aileron | Axis::Rudder => roll_t,
            }
            .map(|(_, at)| at);
            if let Some((v, at)) = self.direct[axis.index()]
                && rc_fresh(at)
                && target_at.is_none_or(|t| at >= t)
            {
                match axis {
                    Axis::Throttle => c.throttle = v,
                    Axis::Elevator => c.elevator_rad = v,
                    Axis::Aileron => c.aileron_rad = v,
                    Axis::Rudder => c.rudder_rad = v,
                }
            }
        }
        self.commands = c;
    }

    /// Advance one physics step (the controller and the overrides act at the control rate;
    /// `link_now_s` is the link clock that command freshness is measured on). Returns the
    /// telemetry due after the step. Does nothing once [`finished`](Self::finished).
    pub fn step(&mut self, link_now_s: f64) -> Vec<MavMessage> {
        Self::link0(self.step_links(link_now_s))
    }

    /// [`step`](Self::step), with the telemetry due on every link.
    pub fn step_links(&mut self, link_now_s: f64) -> Vec<(usize, Vec<MavMessage>)> {
        if self.finished() {
            return Vec::new();
        }
        if self.k.is_multiple_of(self.control_every) {
            let s = if self.k == 0 {
                self.last
            } else {
                self.observe()
            };
            self.control(&s, link_now_s);
        }
        let outcome = self.sim.step(&self.commands, &mut self.wind);
        self.k += 1;
        let end = outcome.is_terminal() || self.k >= self.n_steps;
        let t = self.sim.t_s;
        if end {
            self.ended_at_s = Some(t);
        }
        if end || self.any_due(t) {
            let s = self.observe();
            let s = self.wind_ekf.apply(&s);
            return self.due_links(&s, t);
        }
        Vec::new()
    }

    /// After the end: the final state, its clock advanced to `stream_t_s` (≥ the end time), with
    /// the messages due then.
    pub fn stream_final(&mut self, stream_t_s: f64) -> Vec<MavMessage> {
        Self::link0(self.stream_final_links(stream_t_s))
    }

    /// [`stream_final`](Self::stream_final) for every link.
    pub fn stream_final_links(&mut self, stream_t_s: f64) -> Vec<(usize, Vec<MavMessage>)> {
        let t = stream_t_s.max(self.ended_at_s.unwrap_or(self.last.t_s));
        if !self.any_due(t) {
            return Vec::new();
        }
        let mut s = self.wind_ekf.apply(&self.last);
        s.t_s = t;
        self.due_links(&s, t)
    }

    /// The stream clock now: simulation time while flying.
    fn stream_now(&self) -> f64 {
        self.last.t_s
    }

    fn ack(cmd: MavCmd, result: MavResult, from: &MavHeader) -> MavMessage {
        MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
            command: cmd,
            result,
            progress: 0,
            result_param2: 0,
            target_system: u8::try_from(from.system_id).unwrap_or(0),
            target_component: from.component_id,
        })
    }

    #[allow(deprecated)]
    fn autopilot_version() -> MavMessage {
        MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
            // What is implemented: MAVLink 2, the parameter protocol with float values, the
            // mission protocol (MISSION_INT, an empty mission), COMMAND_INT and
            // SET_ATTITUDE_TARGET. Not FTP (refused, see `services`), not terrain, not
            // SET_POSITION_TARGET, not flight termination.
            capabilities: MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
            uid: 0x5348_4541_5247_0001,
            flight_sw_version: 0x0001_0000,
            middleware_sw_version: 0,
            os_sw_version: 0,
            board_version: 0,
            vendor_id: 0,
            product_id: 0,
            flight_custom_version: [0; 8],
            middleware_custom_version: [0; 8],
            os_custom_version: [0; 8],
            uid2: [0; 18],
        })
    }

    #[allow(deprecated)]
    fn command(&mut self, from: &MavHeader, cmd: MavCmd, p1: f32, p2: f32) -> Vec<MavMessage> {
        self.counters.commands += 1;
        let now = self.stream_now();
        let mut out = Vec::new();
        let result = match cmd {
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
                match self.schedules[self.link].set_interval(p1 as u32, f64::from(p2), now) {
                    IntervalChange::Set(_) | IntervalChange::Disabled => {
                        MavResult::MAV_RESULT_ACCEPTED
                    }
                    IntervalChange::Unsupported => MavResult::MAV_RESULT_UNSUPPORTED,
                    IntervalChange::Invalid => MavResult::MAV_RESULT_DENIED,
                }
            }
            MavCmd::MAV_CMD_REQUEST_MESSAGE => {
                let id = p1 as u32;
                if id == 148 {
                    out.push(Self::autopilot_version());
                    MavResult::MAV_RESULT_ACCEPTED
                } else if id == 242 {
                    out.push(services::home_position(&self.encoder.config.origin, now));
                    MavResult::MAV_RESULT_ACCEPTED
                } else if id == 244 {
                    // MESSAGE_INTERVAL for the message id in param2.
                    let of = p2 as u32;
                    out.push(MavMessage::MESSAGE_INTERVAL(MESSAGE_INTERVAL_DATA {
                        interval_us: self.schedules[self.link].interval_us(of),
                        message_id: u16::try_from(of).unwrap_or(u16::MAX),
                    }));
                    MavResult::MAV_RESULT_ACCEPTED
                } else if let Some(kind) = intervals::kind_of(id) {
                    let s = self.last;
                    if let Some(m) = self.encoder.message(kind, &s) {
                        out.push(m);
                    }
                    MavResult::MAV_RESULT_ACCEPTED
                } else {
                    MavResult::MAV_RESULT_UNSUPPORTED
                }
            }
            MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => {
                out.push(Self::autopilot_version());
                MavResult::MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_GET_HOME_POSITION => {
                out.push(services::home_position(&self.encoder.config.origin, now));
                MavResult::MAV_RESULT_ACCEPTED
            }
            // Flying, and nothing to arm or disarm in a simulation: refused, not unsupported.
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => MavResult::MAV_RESULT_DENIED,
            _ => MavResult::MAV_RESULT_UNSUPPORTED,
        };
        if result != MavResult::MAV_RESULT_ACCEPTED {
            self.counters.refused += 1;
        }
        // The ACK first, then the data (as ArduPilot does).
        out.insert(0, Self::ack(cmd, result, from));
        out
    }

    fn param(&mut self, msg: &MavMessage) -> Vec<MavMessage> {
        self.counters.commands += 1;
        if let Some(&id) = self.gcs_sysids.first() {
            let _ = self.params.force("MAV_GCS_SYSID", f32::from(id));
        }
        let out = self
            .params
            .handle(msg)
            .map(|(out, _)| out)
            .unwrap_or_default();
        if let MavMessage::PARAM_SET(p) = msg
            && let Some((link, g)) =
                services::parse_stream_param(&super::params::param_name(&p.param_id))
            && let Some(hz) = self
                .params
                .get(&services::stream_param(link, STREAM_GROUPS[g].0))
        {
            self.apply_stream_rate(link, g, f64::from(hz));
        }
        out
    }

    /// REQUEST_DATA_STREAM on the current link: the group(s) to `rate_hz` (0 or stop: off).
    fn data_stream(&mut self, stream_id: u8, rate_hz: u16, start: bool) {
        let hz = if start {
            f64::from(rate_hz).min(50.0)
        } else {
            0.0
        };
        for (g, (suffix, id, _)) in STREAM_GROUPS.iter().enumerate() {
            if stream_id == 0 || *id == stream_id {
                let name = services::stream_param(self.link, suffix);
                let _ = self.params.set(&name, hz as f32);
                self.apply_stream_rate(self.link, g, hz);
            }
        }
    }

    /// [`handle`](Self::handle) for a message that arrived on link `link` (its
    /// SET_MESSAGE_INTERVAL, REQUEST_DATA_STREAM and stream parameters apply to that link).
    pub fn handle_on(
        &mut self,
        link: usize,
        from: &MavHeader,
        msg: &MavMessage,
        link_now_s: f64,
    ) -> Vec<MavMessage> {
        self.link = link.min(self.schedules.len() - 1);
        let r = self.handle(from, msg, link_now_s);
        self.link = 0;
        r
    }

    /// Handle a received message at link time `link_now_s`; returns the replies.
    // Legacy messages real ground stations still send (REQUEST_DATA_STREAM: MAVProxy,
    // Mission Planner; MISSION_REQUEST: old clients) are deliberately answered.
    #[allow(deprecated)]
    pub fn handle(
        &mut self,
        from: &MavHeader,
        msg: &MavMessage,
        link_now_s: f64,
    ) -> Vec<MavMessage> {
        let for_us = |sys: u8| sys == 0 || sys == VEHICLE_SYSTEM_ID;
        let from_gcs = u8::try_from(from.system_id).is_ok_and(|s| self.gcs_sysids.contains(&s));
        match msg {
            MavMessage::RC_CHANNELS_OVERRIDE(r) if for_us(r.target_system) && !from_gcs => {
                self.counters.rejected_sysid += 1;
                Vec::new()
            }
            MavMessage::MANUAL_CONTROL(m) if for_us(m.target) && !from_gcs => {
                self.counters.rejected_sysid += 1;
                Vec::new()
            }
            MavMessage::COMMAND_LONG(c) if for_us(c.target_system) => {
                self.command(from, c.command, c.param1, c.param2)
            }
            MavMessage::PARAM_REQUEST_READ(r) if for_us(r.target_system) => self.param(msg),
            MavMessage::PARAM_REQUEST_LIST(r) if for_us(r.target_system) => self.param(msg),
            MavMessage::PARAM_SET(r) if for_us(r.target_system) => self.param(msg),
            MavMessage::REQUEST_DATA_STREAM(r) if for_us(r.target_system) => {
                self.counters.commands += 1;
                self.data_stream(r.req_stream_id as u8, r.req_message_rate, r.start_stop != 0);
                Vec::new()
            }
            MavMessage::MISSION_REQUEST_LIST(r) if for_us(r.target_system) => {
                self.counters.commands += 1;
                vec![services::mission_count_empty(from, r.mission_type)]
            }
            MavMessage::MISSION_COUNT(r) if for_us(r.target_system) => {
                self.counters.commands += 1;
                let res = if r.count == 0 {
                    MavMissionResult::MAV_MISSION_ACCEPTED
                } else {
                    self.counters.refused += 1;
                    MavMissionResult::MAV_MISSION_NO_SPACE
                };
                vec![services::mission_ack(from, r.mission_type, res)]
            }
            MavMessage::MISSION_CLEAR_ALL(r) if for_us(r.target_system) => {
                self.counters.commands += 1;
                let ok = MavMissionResult::MAV_MISSION_ACCEPTED;
                vec![services::mission_ack(from, r.mission_type, ok)]
            }
            MavMessage::MISSION_REQUEST_INT(r) if for_us(r.target_system) => {
                self.counters.commands += 1;
                let bad = MavMissionResult::MAV_MISSION_INVALID_SEQUENCE;
                vec![services::mission_ack(from, r.mission_type, bad)]
            }
            MavMessage::MISSION_REQUEST(r) if for_us(r.target_system) => {
                self.counters.commands += 1;
                let bad = MavMissionResult::MAV_MISSION_INVALID_SEQUENCE;
                vec![services::mission_ack(from, r.mission_type, bad)]
            }
            MavMessage::TIMESYNC(t) if t.target_system == 0 || for_us(t.target_system) => {
                let now_ns = (self.stream_now() * 1e9) as i64;
                services::timesync_reply(from, t, now_ns)
                    .into_iter()
                    .collect()
            }
            MavMessage::FILE_TRANSFER_PROTOCOL(f) if for_us(f.target_system) => {
                self.counters.commands += 1;
                self.counters.refused += 1;
                vec![services::ftp_reply(from, f)]
            }
            MavMessage::COMMAND_INT(c) if for_us(c.target_system) => {
                self.command(from, c.command, c.param1, c.param2)
            }
            MavMessage::RC_CHANNELS_OVERRIDE(r) if for_us(r.target_system) => {
                self.counters.commands += 1;
                let raw = [
                    r.chan1_raw,
                    r.chan2_raw,
                    r.chan3_raw,
                    r.chan4_raw,
                    r.chan5_raw,
                    r.chan6_raw,
                    r.chan7_raw,
                    r.chan8_raw,
                    r.chan9_raw,
                    r.chan10_raw,
                    r.chan11_raw,
                    r.chan12_raw,
                    r.chan13_raw,
                    r.chan14_raw,
                    r.chan15_raw,
                    r.chan16_raw,
                    r.chan17_raw,
                    r.chan18_raw,
                ];
                let sel = self.map.select(&raw);
                for axis in Axis::ALL {
                    let input = self.rc_input(self.map.channels[axis.index()]);
                    let slot = &mut self.direct[axis.index()];
                    match sel[axis.index()] {
                        ChannelValue::Pwm(pwm) => {
                            *slot = Some((
                                channels::pwm_to_command(axis, pwm, &input, &self.ctx.profile),
                                link_now_s,
                            ));
                        }
                        ChannelValue::Release => *slot = None,
                        ChannelValue::Ignore => {}
                        ChannelValue::Refused(_) => self.counters.out_of_range += 1,
                    }
                }
                Vec::new()
            }
            MavMessage::MANUAL_CONTROL(m) if for_us(m.target) => {
                self.counters.commands += 1;
                let p = &self.ctx.profile;
                let mut refused = 0;
                let mut axis = |v: i16| {
                    if v == i16::MAX {
                        None
                    } else if (-1000..=1000).contains(&v) {
                        Some(f64::from(v) / 1000.0)
                    } else {
                        refused += 1;
                        None
                    }
                };
                // The sticks in ArduPilot's RC sense; x (forward = nose down) is negated, as
                // ArduPlane's handle_manual_control_axes does (module documentation).
                let set = [
                    axis(m.z).map(|z| channels::stick_to_command(Axis::Throttle, z, p)),
                    axis(m.x).map(|x| channels::stick_to_command(Axis::Elevator, -x, p)),
                    axis(m.y).map(|y| channels::stick_to_command(Axis::Aileron, y, p)),
                    axis(m.r).map(|r| channels::stick_to_command(Axis::Rudder, r, p)),
                ];
                self.counters.out_of_range += refused;
                for (slot, v) in self.direct.iter_mut().zip(set) {
                    if let Some(v) = v {
                        *slot = Some((v, link_now_s));
                    }
                }
                Vec::new()
            }
            MavMessage::SET_ATTITUDE_TARGET(a) if for_us(a.target_system) => {
                use shearguard_link::dialect::AttitudeTargetTypemask as M;
                self.counters.commands += 1;
                let mask = a.type_mask;
                let q = a.q.map(f64::from);
                let qn = (q.iter().map(|v| v * v).sum::<f64>()).sqrt();
                let attitude_on = !mask.contains(M::ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE);
                let roll_on = attitude_on
                    || !mask.contains(M::ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE);
                let pitch_on = attitude_on
                    || !mask.contains(M::ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE);
                let q_ok = qn.is_finite() && qn > 0.5;
                if (roll_on || pitch_on) && !q_ok {
                    self.counters.out_of_range += 1;
                }
                let attitude = (q_ok && (roll_on || pitch_on)).then(|| {
                    shearguard_core::frames::euler_of(&UnitQuaternion::from_quaternion(
                        Quaternion::new(q[0], q[1], q[2], q[3]),
                    ))
                });
                let thrust = if a
                    .type_mask
                    .contains(M::ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE)
                {
                    None
                } else if a
                    .type_mask
                    .contains(M::ATTITUDE_TARGET_TYPEMASK_THRUST_BODY_SET)
                {
                    Some(a.thrust_body[0])
                } else {
                    Some(a.thrust)
                };
                let thrust = thrust.map(f64::from);
                if thrust.is_some_and(|t| !t.is_finite()) {
                    self.counters.out_of_range += 1;
                }
                let thrust = thrust
                    .filter(|t| t.is_finite())
                    .map(|t| channels::lever_to_throttle(clip(t, 0.0, 1.0), &self.ctx.profile));
                let now = link_now_s;
                if let Some(e) = attitude {
                    if roll_on {
                        self.target.roll_rad = Some((clip(e.roll_rad, -0.6, 0.6), now));
                    }
                    if pitch_on {
                        self.target.pitch_rad = Some((clip(e.pitch_rad, -0.35, 0.45), now));
                    }
                }
                if let Some(t) = thrust {
                    self.target.throttle = Some((t, now));
                }
                Vec::new()
            }
            _ => {
                self.counters.ignored += 1;
                Vec::new()
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shearguard_link::dialect::{COMMAND_LONG_DATA, RC_CHANNELS_OVERRIDE_DATA};

    fn core() -> VehicleCore {
        let s = shearguard_core::scenario::load("paper-nominal").unwrap();
        let c = shearguard_guidance::control::build("hold").unwrap();
        VehicleCore::new(&s, c, ChannelMap::default())
    }

    fn gcs() -> MavHeader {
        MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: 0,
        }
    }

    fn rc(throttle: u16) -> MavMessage {
        let d = RC_CHANNELS_OVERRIDE_DATA {
            target_system: 1,
            target_component: 1,
            chan3_raw: throttle,
            ..Default::default()
        };
        MavMessage::RC_CHANNELS_OVERRIDE(d)
    }

    #[test]
    fn rc_override_is_applied_while_fresh_then_released() {
        let mut v = core();
        let trim = v.commands().throttle;
        let _ = v.initial_telemetry();
        v.handle(&gcs(), &rc(2000), 0.0);
        for _ in 0..10 {
            v.step(0.05);
        }
        assert_eq!(v.commands().throttle, v.profile().throttle_max);
        // Stale after 0.5 s of link time: back to the scenario's controller (hold = trim).
        for _ in 0..10 {
            v.step(0.6);
        }
        assert!((v.commands().throttle - trim).abs() < 1e-12);
    }

    /// The endpoint reads RC and MANUAL_CONTROL in ArduPilot's documented senses, through its
    /// own parameters, and answers and takes parameter messages.
    #[test]
    fn rc_pitch_sense_follows_the_parameters_and_manual_control_x_forward_is_nose_down() {
        use crate::vehicle::params::{param_id, param_name};
        use shearguard_link::dialect::{
            MANUAL_CONTROL_DATA, MavParamType, PARAM_REQUEST_READ_DATA, PARAM_SET_DATA,
        };
        let mut v = core();
        let _ = v.initial_telemetry();
        let elevator_after = |v: &mut VehicleCore, m: MavMessage, t: f64| {
            v.handle(&gcs(), &m, t);
            for _ in 0..10 {
                v.step(t);
            }
            v.commands().elevator_rad
        };
        let ch2 = |pwm| {
            MavMessage::RC_CHANNELS_OVERRIDE(RC_CHANNELS_OVERRIDE_DATA {
                target_system: 1,
                target_component: 1,
                chan1_raw: u16::MAX,
                chan2_raw: pwm,
                chan3_raw: u16::MAX,
                chan4_raw: u16::MAX,
                ..Default::default()
            })
        };
        // RC2_REVERSED = 0 (ArduPlane default): PWM above trim is pitch up (negative elevator).
        assert!(elevator_after(&mut v, ch2(1900), 0.0) < -0.1);
        // The parameter read by name.
        let read = MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
            param_index: -1,
            target_system: 1,
            target_component: 1,
            param_id: param_id("RC2_REVERSED").into(),
        });
        let out = v.handle(&gcs(), &read, 0.0);
        let [MavMessage::PARAM_VALUE(pv)] = out.as_slice() else {
            panic!("{out:?}")
        };
        assert_eq!(
            (param_name(&pv.param_id).as_str(), pv.param_value),
            ("RC2_REVERSED", 0.0)
        );
        // Set RC2_REVERSED = 1: the same PWM is now pitch down.
        let set = MavMessage::PARAM_SET(PARAM_SET_DATA {
            param_value: 1.0,
            target_system: 1,
            target_component: 1,
            param_id: param_id("RC2_REVERSED").into(),
            param_type: MavParamType::MAV_PARAM_TYPE_INT8,
        });
        let out = v.handle(&gcs(), &set, 0.0);
        assert!(matches!(out.as_slice(), [MavMessage::PARAM_VALUE(p)] if p.param_value == 1.0));
        assert!(elevator_after(&mut v, ch2(1900), 0.1) > 0.05);
        // MANUAL_CONTROL x = +1000 (stick forward, MAVLink) is nose down: positive elevator.
        let mc = |x| {
            MavMessage::MANUAL_CONTROL(MANUAL_CONTROL_DATA {
                target: 1,
                x,
                y: i16::MAX,
                z: i16::MAX,
                r: i16::MAX,
                ..Default::default()
            })
        };
        assert!(elevator_after(&mut v, mc(1000), 0.2) > 0.05);
        assert!(elevator_after(&mut v, mc(-1000), 0.3) < -0.1);
    }

    fn rc_from(sys: u32, throttle: u16) -> (MavHeader, MavMessage) {
        (
            MavHeader {
                system_id: sys,
                ..gcs()
            },
            rc(throttle),
        )
    }

    #[test]
    fn rc_override_only_from_gcs_sysids() {
        let mut v = core();
        let trim = v.commands().throttle;
        let _ = v.initial_telemetry();
        let (h, m) = rc_from(42, 2000);
        v.handle(&h, &m, 0.0);
        let mc = MavMessage::MANUAL_CONTROL(shearguard_link::dialect::MANUAL_CONTROL_DATA {
            target: 1,
            x: 0,
            y: 0,
            z: 1000,
            r: 0,
            ..Default::default()
        });
        v.handle(&h, &mc, 0.0);
        for _ in 0..10 {
            v.step(0.05);
        }
        assert_eq!(v.counters.rejected_sysid, 2);
        assert!((v.commands().throttle - trim).abs() < 1e-12, "not moved");
        // The daemon's default system id (1) and a GCS (255) are honoured by default; with
        // only 255 configured (ArduPilot's SYSID_MYGCS), 1 is refused.
        for (sys, accepted) in [(1, true), (255, true)] {
            let mut v = core();
            let (h, m) = rc_from(sys, 2000);
            v.handle(&h, &m, 0.0);
            v.step(0.05);
            assert_eq!(v.commands().throttle == v.profile().throttle_max, accepted);
        }
        let mut v = core();
        v.gcs_sysids = vec![255];
        let (h, m) = rc_from(1, 2000);
        v.handle(&h, &m, 0.0);
        assert_eq!(v.counters.rejected_sysid, 1);
    }

    #[test]
    fn rc_ignore_keeps_release_releases_and_out_of_range_is_refused() {
        let mut v = core();
        let trim = v.commands().throttle;
        let _ = v.initial_telemetry();
        v.handle(&gcs(), &rc(2000), 0.0);
        v.step(0.05);
        let full = v.profile().throttle_max;
        assert_eq!(v.commands().throttle, full);
        // UINT16_MAX: ignore — the override stays in force (fresh from t = 0).
        v.handle(&gcs(), &rc(u16::MAX), 0.1);
        for _ in 0..10 {
            v.step(0.2);
        }
        assert_eq!(v.commands().throttle, full, "ignore must not move the axis");
        // Out of range: refused and counted, the axis keeps its override.
        v.handle(&gcs(), &rc(2500), 0.25);
        v.handle(&gcs(), &rc(500), 0.25);
        for _ in 0..10 {
            v.step(0.3);
        }
        assert_eq!(v.counters.out_of_range, 2);
        assert_eq!(v.commands().throttle, full, "refused, not clamped");
        // 0 on channels 1–8: released to the scenario's controller at once.
        v.handle(&gcs(), &rc(0), 0.35);
        for _ in 0..10 {
            v.step(0.35);
        }
        assert!((v.commands().throttle - trim).abs() < 1e-12);
        // 800 and 2200 are accepted and saturate.
        v.handle(&gcs(), &rc(2200), 0.4);
        for _ in 0..10 {
            v.step(0.4);
        }
        assert_eq!(v.commands().throttle, full);
    }

    fn attitude_target(mask: u8, pitch_rad: f32, thrust: f32) -> MavMessage {
        use shearguard_link::dialect::{AttitudeTargetTypemask, SET_ATTITUDE_TARGET_DATA};
        let h = pitch_rad / 2.0;
        MavMessage::SET_ATTITUDE_TARGET(SET_ATTITUDE_TARGET_DATA {
            time_boot_ms: 0,
            q: [h.cos(), 0.0, h.sin(), 0.0],
            body_roll_rate: 0.0,
            body_pitch_rate: 0.0,
            body_yaw_rate: 0.0,
            thrust,
            target_system: 1,
            target_component: 1,
            type_mask: AttitudeTargetTypemask::from_bits_retain(mask),
            thrust_body: [thrust, 0.0, 0.0],
        })
    }

    #[test]
    fn attitude_target_ignore_bits_are_honoured() {
        let mut v = core();
        // Everything but yaw rate: roll, pitch and throttle set.
        v.handle(&gcs(), &attitude_target(0b0000_0100, 0.2, 0.9), 0.0);
        assert!(v.target.pitch_rad.is_some() && v.target.roll_rad.is_some());
        assert_eq!(v.target.throttle, Some((f64::from(0.9f32), 0.0)));
        // THROTTLE_IGNORE: the earlier throttle stays in force (its own freshness).
        v.handle(&gcs(), &attitude_target(0b0100_0100, 0.1, 0.0), 0.2);
        assert_eq!(v.target.throttle, Some((f64::from(0.9f32), 0.0)));
        assert!((v.target.pitch_rad.unwrap().0 - 0.1).abs() < 1e-6);
        // ATTITUDE_IGNORE with all rate bits set: no angle is taken from q.
        v.handle(&gcs(), &attitude_target(0b1000_0111, 0.3, 0.5), 0.3);
        assert!((v.target.pitch_rad.unwrap().0 - 0.1).abs() < 1e-6);
        assert_eq!(v.target.throttle, Some((0.5, 0.3)));
        // ATTITUDE_IGNORE but the pitch-rate bit clear: pitch from q (ArduPlane), not roll.
        v.handle(&gcs(), &attitude_target(0b1000_0101, 0.3, 0.5), 0.4);
        assert_eq!(v.target.pitch_rad.map(|p| p.1), Some(0.4));
        assert_eq!(v.target.roll_rad.map(|r| r.1), Some(0.2));
        // Non-finite values are refused and counted.
        v.handle(
            &gcs(),
            &attitude_target(0b0000_0100, f32::NAN, f32::NAN),
            0.5,
        );
        assert_eq!(v.counters.out_of_range, 2);
        assert_eq!(v.target.throttle, Some((0.5, 0.4)));
    }

    #[test]
    fn set_message_interval_is_acknowledged() {
        let mut v = core();
        let mut cmd = |command, p1: f32, p2: f32| {
            let m = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
                param1: p1,
                param2: p2,
                param3: 0.0,
                param4: 0.0,
                param5: 0.0,
                param6: 0.0,
                param7: 0.0,
                command,
                target_system: 1,
                target_component: 1,
                confirmation: 0,
            });
            v.handle(&gcs(), &m, 0.0)
        };
        let r = cmd(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, 30.0, 20_000.0);
        assert!(matches!(&r[0], MavMessage::COMMAND_ACK(a)
            if a.result == MavResult::MAV_RESULT_ACCEPTED && a.target_system == 255));
        let r = cmd(MavCmd::MAV_CMD_REQUEST_MESSAGE, 244.0, 30.0);
        assert!(matches!(&r[1], MavMessage::MESSAGE_INTERVAL(m) if m.interval_us == 20_000));
        let r = cmd(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, 9999.0, 20_000.0);
        assert!(matches!(&r[0], MavMessage::COMMAND_ACK(a)
            if a.result == MavResult::MAV_RESULT_UNSUPPORTED));
        let r = cmd(MavCmd::MAV_CMD_REQUEST_MESSAGE, 148.0, 0.0);
        assert!(matches!(&r[1], MavMessage::AUTOPILOT_VERSION(_)));
    }
}

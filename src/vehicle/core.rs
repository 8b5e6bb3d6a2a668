//! The vehicle's numeric core (pure, no I/O, no tokio): the simulator stepped at the physics
//! rate, the scenario's controller at the control rate, commands received over MAVLink
//! overriding it per axis while fresh, and the telemetry schedule. The async loop in
//! [`super`] feeds it datagrams and clocks and sends what it returns.

use super::channels::{self, Axis, AxisValues, ChannelMap};
use super::intervals::{self, IntervalChange, Schedule};
use crate::control::detector::{Warning, WarningState};
use crate::control::loops::{self, LoopGains, PitchHold};
use crate::control::{ControlInput, Controller, EpisodeContext, Observation};
use crate::eval::episode;
use crate::link::dialect::{
    AUTOPILOT_VERSION_DATA, COMMAND_ACK_DATA, MESSAGE_INTERVAL_DATA, MavCmd, MavProtocolCapability,
    MavResult,
};
use crate::link::{
    EncoderConfig, GeoOrigin, MavHeader, MavMessage, TelemetryEncoder, VEHICLE_SYSTEM_ID,
};
use crate::scenario::Scenario;
use crate::sim::actuators::Controls;
use crate::sim::aircraft::ActuatorProfile;
use crate::sim::{Simulator, Snapshot};
use crate::wind::WindSum;
use crate::wind::ffactor::TrailingMeanF;
use nalgebra::{Quaternion, UnitQuaternion};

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
}

#[derive(Debug, Clone, Copy)]
struct AttitudeTarget {
    roll_rad: Option<f64>,
    pitch_rad: Option<f64>,
    throttle: Option<f64>,
    at_s: f64,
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
    schedule: Schedule,
    f_mean: TrailingMeanF,
    map: ChannelMap,
    /// Freshness window of received commands, s.
    pub fresh_s: f64,
    direct: AxisValues<Option<(f64, f64)>>,
    target: Option<AttitudeTarget>,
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
        Self {
            control_every: ((scenario.control_period_s / dt).round() as u64).max(1),
            n_steps: (scenario.duration_s / dt).round() as u64,
            warning: WarningState::new(Warning::Fixed {
                t_s: scenario.encounter.warning_time_s,
            }),
            warning_since_s: None,
            encoder: TelemetryEncoder::new(EncoderConfig::new(origin)),
            schedule: Schedule::new(0.0, dt),
            f_mean,
            map,
            fresh_s: DEFAULT_FRESH_S,
            direct: [None; 4],
            target: None,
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
        s
    }

    /// The telemetry due at the start (t = 0): call once before the first [`step`](Self::step).
    pub fn initial_telemetry(&mut self) -> Vec<MavMessage> {
        let s = self.last;
        let kinds = self.schedule.due(s.t_s);
        self.encoder.encode(&s, &kinds)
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
        let target = self.target.filter(|t| fresh(t.at_s));
        let p = &self.ctx.profile;
        if let Some(t) = target {
            if let Some(pitch) = t.pitch_rad {
                c.elevator_rad = self.pitch_hold.elevator_rad(
                    &self.gains,
                    &obs,
                    pitch,
                    self.ctx.trim.elevator_rad,
                    &p.elevator,
                );
            }
            if let Some(roll) = t.roll_rad {
                let g = &self.gains;
                c.aileron_rad = p
                    .aileron
                    .clip(-(g.roll_p * (obs.roll_rad - roll) + g.roll_d * obs.rates_body_radps[0]));
                c.rudder_rad = loops::rudder_rad(g, &obs, &p.rudder);
            }
            if let Some(th) = t.throttle {
                c.throttle = th;
            }
        } else {
            self.pitch_hold.reset();
        }
        for axis in Axis::ALL {
            if let Some((v, at)) = self.direct[axis.index()]
                && fresh(at)
                && target.is_none_or(|t| at >= t.at_s)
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
        if end || self.schedule.any_due(t) {
            let s = self.observe();
            let kinds = self.schedule.due(t);
            return self.encoder.encode(&s, &kinds);
        }
        Vec::new()
    }

    /// After the end: the final state, its clock advanced to `stream_t_s` (≥ the end time), with
    /// the messages due then.
    pub fn stream_final(&mut self, stream_t_s: f64) -> Vec<MavMessage> {
        let t = stream_t_s.max(self.ended_at_s.unwrap_or(self.last.t_s));
        if !self.schedule.any_due(t) {
            return Vec::new();
        }
        let mut s = self.last;
        s.t_s = t;
        let kinds = self.schedule.due(t);
        self.encoder.encode(&s, &kinds)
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

    fn autopilot_version() -> MavMessage {
        MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
            capabilities: MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2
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

    fn command(&mut self, from: &MavHeader, cmd: MavCmd, p1: f32, p2: f32) -> Vec<MavMessage> {
        self.counters.commands += 1;
        let now = self.stream_now();
        let mut out = Vec::new();
        let result = match cmd {
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
                match self.schedule.set_interval(p1 as u32, f64::from(p2), now) {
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
                } else if id == 244 {
                    // MESSAGE_INTERVAL for the message id in param2.
                    let of = p2 as u32;
                    out.push(MavMessage::MESSAGE_INTERVAL(MESSAGE_INTERVAL_DATA {
                        interval_us: self.schedule.interval_us(of),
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
            _ => MavResult::MAV_RESULT_UNSUPPORTED,
        };
        if result != MavResult::MAV_RESULT_ACCEPTED {
            self.counters.refused += 1;
        }
        // The ACK first, then the data (as ArduPilot does).
        out.insert(0, Self::ack(cmd, result, from));
        out
    }

    /// Handle a received message at link time `link_now_s`; returns the replies.
    pub fn handle(
        &mut self,
        from: &MavHeader,
        msg: &MavMessage,
        link_now_s: f64,
    ) -> Vec<MavMessage> {
        let for_us = |sys: u8| sys == 0 || sys == VEHICLE_SYSTEM_ID;
        match msg {
            MavMessage::COMMAND_LONG(c) if for_us(c.target_system) => {
                self.command(from, c.command, c.param1, c.param2)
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
                    self.direct[axis.index()] = sel[axis.index()].map(|pwm| {
                        (
                            channels::pwm_to_command(axis, pwm, &self.ctx.profile),
                            link_now_s,
                        )
                    });
                }
                Vec::new()
            }
            MavMessage::MANUAL_CONTROL(m) if for_us(m.target) => {
                self.counters.commands += 1;
                let p = &self.ctx.profile;
                let axis = |v: i16| (v != i16::MAX).then_some(f64::from(v) / 1000.0);
                let set = [
                    axis(m.z).map(|z| channels::lever_to_throttle(z, p)),
                    axis(m.x).map(|x| channels::stick_to_surface(x, &p.elevator)),
                    axis(m.y).map(|y| channels::stick_to_surface(y, &p.aileron)),
                    axis(m.r).map(|r| channels::stick_to_surface(-r, &p.rudder)),
                ];
                for (slot, v) in self.direct.iter_mut().zip(set) {
                    *slot = v.map(|v| (v, link_now_s));
                }
                Vec::new()
            }
            MavMessage::SET_ATTITUDE_TARGET(a) if for_us(a.target_system) => {
                use crate::link::dialect::AttitudeTargetTypemask as M;
                self.counters.commands += 1;
                let q = a.q.map(f64::from);
                let qn = (q.iter().map(|v| v * v).sum::<f64>()).sqrt();
                let attitude = (!a
                    .type_mask
                    .contains(M::ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE)
                    && qn.is_finite()
                    && qn > 0.5)
                    .then(|| {
                        crate::frames::euler_of(&UnitQuaternion::from_quaternion(Quaternion::new(
                            q[0], q[1], q[2], q[3],
                        )))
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
                let thrust = thrust
                    .map(f64::from)
                    .filter(|t| t.is_finite())
                    .map(|t| channels::lever_to_throttle(clip(t, 0.0, 1.0), &self.ctx.profile));
                self.target = Some(AttitudeTarget {
                    roll_rad: attitude.map(|e| clip(e.roll_rad, -0.6, 0.6)),
                    pitch_rad: attitude.map(|e| clip(e.pitch_rad, -0.35, 0.45)),
                    throttle: thrust,
                    at_s: link_now_s,
                });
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
    use crate::link::dialect::{COMMAND_LONG_DATA, RC_CHANNELS_OVERRIDE_DATA};

    fn core() -> VehicleCore {
        let s = crate::scenario::load("paper-nominal").unwrap();
        let c = crate::control::build("hold").unwrap();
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

//! The 737-800 and its wind field as the physics of a real ArduPlane SITL (pure: no sockets;
//! the UDP loop is [`crate::vehicle::run_json_physics`]).
//!
//! ArduPilot's SITL takes its physics from an external process with `--model JSON:ADDR`
//! (ArduPilot `libraries/SITL/SIM_JSON.cpp`, documented in `libraries/SITL/examples/JSON/`):
//! - SITL sends a binary frame per physics step to UDP port 9002 of the physics process:
//!   `uint16 magic` (18458; 29569 with 32 channels), `uint16 frame_rate` (Hz, the step SITL
//!   asks for), `uint32 frame_count` (one more per frame; lower: SITL restarted; equal: a
//!   re-send after 10 s without an answer), `uint16 pwm[16]` (or `[32]`), little-endian
//!   ([`ServoFrame::parse`]).
//! - The physics answers each frame with one JSON object between newlines
//!   ([`reply_json`]): `timestamp` (s), `imu.gyro` (body rates, rad/s), `imu.accel_body`
//!   (specific force, body FRD, m/s²), `position` (NED from SITL's home, m), `velocity` (NED,
//!   m/s), `attitude` (roll, pitch, yaw, rad) and `airspeed` (m/s).
//!
//! The servo outputs are ArduPlane's defaults (`SERVO1..4_FUNCTION` = aileron, elevator,
//! throttle, rudder; `SERVOn_MIN/TRIM/MAX` 1100/1500/1900): a surface's PWM above trim is a
//! positive output (roll right, pitch up, yaw right, as the RC sense of [`channels`]), mapped
//! onto the 737's travel; the throttle's 1100…1900 onto the lever 0…1 ([`ServoMap`]).
//!
//! # Before ArduPlane flies
//! ArduPlane needs 20–40 s after boot to align its EKF and be armed, while the aircraft is
//! already airborne. The physics therefore flies the scenario's trim (controls held) until
//! ArduPlane **engages** — the first frame whose throttle is above idle by
//! [`ENGAGE_THROTTLE_US`] — and the scenario can be started `lead_s` earlier along its trimmed
//! flight path ([`JsonPhysics::new`]), so that the burst is still ahead when ArduPlane takes
//! over.

use super::channels;
use crate::vehicle::channels::Axis;
use nalgebra::Vector3;
use shearguard_core::scenario::Scenario;
use shearguard_core::sim::actuators::Controls;
use shearguard_core::sim::{Simulator, Snapshot};
use shearguard_core::wind::WindSum;
use shearguard_link::GeoOrigin;
use shearguard_link::convert::{EncoderConfig, TelemetryEncoder};

/// The 16-channel frame's magic.
pub const MAGIC_16: u16 = 18458;
/// The 32-channel frame's magic (`SERVO_32_ENABLE = 1`).
pub const MAGIC_32: u16 = 29569;
/// Throttle PWM this far above the servo minimum engages ArduPlane's control, µs.
pub const ENGAGE_THROTTLE_US: u16 = 50;

/// Why a frame was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// Too short for its magic.
    #[error("servo frame of {len} bytes, need {need}")]
    Short {
        /// Bytes received.
        len: usize,
        /// Bytes needed.
        need: usize,
    },
    /// Not a JSON-interface magic.
    #[error("servo frame magic {0}, expected 18458 or 29569")]
    Magic(u16),
    /// A frame rate of zero.
    #[error("servo frame rate 0 Hz")]
    ZeroRate,
}

/// One servo frame from SITL.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServoFrame {
    /// The physics rate SITL asks for, Hz.
    pub frame_rate_hz: u16,
    /// SITL's frame counter.
    pub frame_count: u32,
    /// Servo outputs, µs (16 or 32).
    pub pwm_us: Vec<u16>,
}

impl ServoFrame {
    /// Parse a datagram (little-endian, as SITL's packed struct on x86-64 and ARM).
    ///
    /// # Errors
    /// [`FrameError`].
    pub fn parse(buf: &[u8]) -> Result<Self, FrameError> {
        let u16_at = |i: usize| u16::from_le_bytes([buf[i], buf[i + 1]]);
        if buf.len() < 2 {
            return Err(FrameError::Short {
                len: buf.len(),
                need: 8 + 32,
            });
        }
        let channels = match u16_at(0) {
            MAGIC_16 => 16,
            MAGIC_32 => 32,
            m => return Err(FrameError::Magic(m)),
        };
        let need = 8 + 2 * channels;
        if buf.len() < need {
            return Err(FrameError::Short {
                len: buf.len(),
                need,
            });
        }
        let frame_rate_hz = u16_at(2);
        if frame_rate_hz == 0 {
            return Err(FrameError::ZeroRate);
        }
        let frame_count = u32::from_le_bytes([buf[4], buf[5], buf[6], buf[7]]);
        let pwm_us = (0..channels).map(|k| u16_at(8 + 2 * k)).collect();
        Ok(Self {
            frame_rate_hz,
            frame_count,
            pwm_us,
        })
    }

    /// The frame as SITL sends it (tests, tools).
    pub fn encode(&self) -> Vec<u8> {
        let magic = if self.pwm_us.len() > 16 {
            MAGIC_32
        } else {
            MAGIC_16
        };
        let n = if magic == MAGIC_32 { 32 } else { 16 };
        let mut out = Vec::with_capacity(8 + 2 * n);
        out.extend(magic.to_le_bytes());
        out.extend(self.frame_rate_hz.to_le_bytes());
        out.extend(self.frame_count.to_le_bytes());
        for k in 0..n {
            out.extend(self.pwm_us.get(k).copied().unwrap_or(0).to_le_bytes());
        }
        out
    }
}

/// Which servo output drives which control, and its PWM range (ArduPlane's defaults).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ServoMap {
    /// 1-based outputs: aileron, elevator, throttle, rudder.
    pub outputs: [u8; 4],
    /// `SERVOn_MIN`, µs.
    pub min_us: u16,
    /// `SERVOn_TRIM`, µs (surfaces).
    pub trim_us: u16,
    /// `SERVOn_MAX`, µs.
    pub max_us: u16,
}

impl Default for ServoMap {
    fn default() -> Self {
        Self {
            outputs: [1, 2, 3, 4],
            min_us: 1100,
            trim_us: 1500,
            max_us: 1900,
        }
    }
}

impl ServoMap {
    /// The controls of a frame on the 737's actuator profile (`None` for an output SITL
    /// reports as 0: not driven).
    pub fn controls(
        &self,
        f: &ServoFrame,
        profile: &shearguard_core::sim::aircraft::ActuatorProfile,
    ) -> Option<Controls> {
        let pwm = |k: usize| {
            f.pwm_us
                .get(usize::from(self.outputs[k]).checked_sub(1)?)
                .copied()
                .filter(|v| *v > 0)
        };
        let stick = |v: u16| {
            let v = f64::from(v.clamp(self.min_us, self.max_us));
            let trim = f64::from(self.trim_us);
            if v >= trim {
                (v - trim) / (f64::from(self.max_us) - trim)
            } else {
                (v - trim) / (trim - f64::from(self.min_us))
            }
        };
        let thr = f64::from(pwm(2)?.clamp(self.min_us, self.max_us) - self.min_us)
            / f64::from(self.max_us - self.min_us);
        Some(Controls {
            throttle: thr.clamp(profile.throttle_min, profile.throttle_max),
            aileron_rad: channels::stick_to_command(Axis::Aileron, stick(pwm(0)?), profile),
            elevator_rad: channels::stick_to_command(Axis::Elevator, stick(pwm(1)?), profile),
            rudder_rad: channels::stick_to_command(Axis::Rudder, stick(pwm(3)?), profile),
        })
    }

    /// Whether the frame's throttle is above idle (ArduPlane armed and flying).
    pub fn engaged(&self, f: &ServoFrame) -> bool {
        f.pwm_us
            .get(usize::from(self.outputs[2]).saturating_sub(1))
            .is_some_and(|v| *v >= self.min_us + ENGAGE_THROTTLE_US)
    }
}

/// The JSON answer to one frame: the state at `s` with the body specific force `f_body`.
pub fn reply_json(s: &Snapshot, f_body: &Vector3<f64>) -> String {
    let v3 = |v: &Vector3<f64>| format!("[{:.6},{:.6},{:.6}]", v.x, v.y, v.z);
    format!(
        "\n{{\"timestamp\":{:.6},\"imu\":{{\"gyro\":{},\"accel_body\":{}}},\"position\":{},\"velocity\":{},\"attitude\":[{:.6},{:.6},{:.6}],\"airspeed\":{:.4}}}\n",
        s.t_s,
        v3(&s.omega_body_radps),
        v3(f_body),
        v3(&s.position_ned_m),
        v3(&s.velocity_ned_mps),
        s.euler.roll_rad,
        s.euler.pitch_rad,
        s.euler.yaw_rad,
        s.airspeed_mps,
    )
}

/// What a frame did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameOutcome {
    /// Stepped one physics period.
    Stepped,
    /// A re-send of the last frame: answered again, not stepped.
    Resent,
    /// SITL restarted (its counter went back): the scenario started again.
    Restarted,
}

/// The physics process's state.
pub struct JsonPhysics {
    scenario: Scenario,
    lead_s: f64,
    sim: Simulator,
    wind: WindSum,
    encoder: TelemetryEncoder,
    map: ServoMap,
    last_count: Option<u32>,
    last_reply: String,
    /// Physics time at which ArduPlane engaged, s.
    pub engaged_at_s: Option<f64>,
    /// Frames stepped.
    pub frames: u64,
}

impl JsonPhysics {
    /// The scenario's aircraft at its initial condition moved `lead_s` back along its trimmed
    /// flight path (so that it is where the scenario starts after `lead_s` of trim-held flight
    /// in calm air), servo outputs as `map`.
    pub fn new(scenario: &Scenario, lead_s: f64, map: ServoMap) -> Self {
        let wind = scenario.wind_field(None);
        let (sim, encoder) = Self::start(scenario, lead_s, &wind);
        let s = sim.snapshot(&wind);
        Self {
            scenario: scenario.clone(),
            lead_s,
            last_reply: reply_json(
                &s,
                &Vector3::new(0.0, 0.0, -shearguard_core::units::G0_MPS2),
            ),
            sim,
            wind,
            encoder,
            map,
            last_count: None,
            engaged_at_s: None,
            frames: 0,
        }
    }

    fn start(scenario: &Scenario, lead_s: f64, wind: &WindSum) -> (Simulator, TelemetryEncoder) {
        let v0 = scenario.simulator(wind).snapshot(wind).velocity_ned_mps;
        let mut sc = scenario.clone();
        let p0 = Vector3::from(sc.initial.position_ned_m) - v0 * lead_s.max(0.0);
        sc.initial.position_ned_m = [p0.x, p0.y, p0.z];
        let sim = sc.simulator(wind);
        let origin = GeoOrigin::new(0.0, 0.0, 0.0).expect("a valid origin");
        (sim, TelemetryEncoder::new(EncoderConfig::new(origin)))
    }

    /// The state now.
    pub fn snapshot(&self) -> Snapshot {
        self.sim.snapshot(&self.wind)
    }

    /// Take one frame: step (trim held until ArduPlane engages, then its servo outputs) and
    /// return the JSON answer.
    pub fn frame(&mut self, f: &ServoFrame) -> (FrameOutcome, String) {
        let mut outcome = FrameOutcome::Stepped;
        match self.last_count {
            Some(c) if f.frame_count == c => {
                return (FrameOutcome::Resent, self.last_reply.clone());
            }
            Some(c) if f.frame_count < c => {
                let (sim, encoder) = Self::start(&self.scenario, self.lead_s, &self.wind);
                self.sim = sim;
                self.encoder = encoder;
                self.engaged_at_s = None;
                outcome = FrameOutcome::Restarted;
            }
            _ => {}
        }
        self.last_count = Some(f.frame_count);
        let dt = 1.0 / f64::from(f.frame_rate_hz);
        if (self.sim.config.dt_s - dt).abs() > 1e-12 {
            self.sim.config.dt_s = dt;
        }
        if self.engaged_at_s.is_none() && self.map.engaged(f) {
            self.engaged_at_s = Some(self.sim.t_s);
        }
        let commands = if self.engaged_at_s.is_some() {
            self.map
                .controls(f, &self.sim.aircraft.profile)
                .unwrap_or(self.sim.commands)
        } else {
            self.sim.commands
        };
        self.sim.step(&commands, &mut self.wind);
        self.frames += 1;
        let s = self.sim.snapshot(&self.wind);
        let f_body = self.encoder.observe(&s);
        self.last_reply = reply_json(&s, &f_body);
        (outcome, self.last_reply.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(count: u32, pwm: [u16; 4]) -> ServoFrame {
        let mut p = vec![0u16; 16];
        p[..4].copy_from_slice(&pwm);
        ServoFrame {
            frame_rate_hz: 400,
            frame_count: count,
            pwm_us: p,
        }
    }

    /// The byte layout of ArduPilot's `servo_packet_16` (SIM_JSON.h): magic, rate, count, pwm.
    #[test]
    fn servo_frames_parse_as_sitl_packs_them() {
        let mut raw = vec![0x1A, 0x48, 0x90, 0x01, 0x07, 0x00, 0x00, 0x00];
        for k in 0..16u16 {
            raw.extend((1000 + k).to_le_bytes());
        }
        let f = ServoFrame::parse(&raw).unwrap();
        assert_eq!((f.frame_rate_hz, f.frame_count), (400, 7));
        assert_eq!(f.pwm_us[0], 1000);
        assert_eq!(f.pwm_us[15], 1015);
        assert_eq!(f.encode(), raw);
        assert_eq!(
            ServoFrame::parse(&raw[..20]).unwrap_err(),
            FrameError::Short { len: 20, need: 40 }
        );
        assert_eq!(
            ServoFrame::parse(&[1, 2, 3, 4]).unwrap_err(),
            FrameError::Magic(0x0201)
        );
        let mut zero = raw.clone();
        zero[2] = 0;
        zero[3] = 0;
        assert_eq!(ServoFrame::parse(&zero).unwrap_err(), FrameError::ZeroRate);
    }

    #[test]
    fn servo_outputs_map_onto_the_737_in_arduplanes_sense() {
        let sc = shearguard_core::scenario::load("paper-severe").unwrap();
        let p = &sc.aircraft.profile;
        let m = ServoMap::default();
        let c = m.controls(&frame(1, [1500, 1900, 1900, 1500]), p).unwrap();
        // Pitch up (PWM above trim) is a trailing-edge-up, negative elevator: full travel.
        assert!((c.elevator_rad - p.elevator.min_rad).abs() < 1e-9, "{c:?}");
        assert!((c.throttle - p.throttle_max.min(1.0)).abs() < 1e-9);
        assert!(c.aileron_rad.abs() < 1e-12 && c.rudder_rad.abs() < 1e-12);
        let c = m.controls(&frame(1, [1900, 1100, 1100, 1500]), p).unwrap();
        assert!(c.elevator_rad > 0.0 && c.aileron_rad != 0.0);
        assert!((c.throttle - p.throttle_min).abs() < 1e-9);
        assert!(!m.engaged(&frame(1, [1500, 1500, 1100, 1500])));
        assert!(m.engaged(&frame(1, [1500, 1500, 1200, 1500])));
        assert!(m.controls(&frame(1, [0, 1500, 1200, 1500]), p).is_none());
    }

    #[test]
    fn frames_step_resends_repeat_and_a_restart_starts_again() {
        let sc = shearguard_core::scenario::load("paper-severe").unwrap();
        let mut ph = JsonPhysics::new(&sc, 10.0, ServoMap::default());
        let start = ph.snapshot();
        // 10 s back along the trimmed path: 10 s × the scenario's initial velocity.
        let wind = sc.wind_field(None);
        let v0 = sc.simulator(&wind).snapshot(&wind).velocity_ned_mps;
        let d = Vector3::from(sc.initial.position_ned_m) - start.position_ned_m;
        assert!((d - 10.0 * v0).norm() < 1e-6, "{d} vs {v0}");
        let idle = [1500, 1500, 1100, 1500];
        let (o, r1) = ph.frame(&frame(1, idle));
        assert_eq!(o, FrameOutcome::Stepped);
        let (o, r2) = ph.frame(&frame(1, idle));
        assert_eq!((o, r2.as_str()), (FrameOutcome::Resent, r1.as_str()));
        for k in 2..=400 {
            ph.frame(&frame(k, idle));
        }
        // One second at 400 Hz, trim held (not engaged at idle): the answer is a JSON object
        // SITL can read, at t = 1 s, level flight.
        assert!(ph.engaged_at_s.is_none());
        let (_, r) = ph.frame(&frame(401, idle));
        assert!(r.starts_with('\n') && r.ends_with('\n'));
        let v: serde_json::Value = serde_json::from_str(r.trim()).unwrap();
        assert!((v["timestamp"].as_f64().unwrap() - 401.0 / 400.0).abs() < 1e-6);
        let acc = v["imu"]["accel_body"].as_array().unwrap();
        let az = acc[2].as_f64().unwrap();
        // Specific force in steady flight ≈ −g along body z.
        assert!((az + 9.8).abs() < 0.5, "{az}");
        assert_eq!(v["imu"]["gyro"].as_array().unwrap().len(), 3);
        for key in ["position", "velocity", "attitude"] {
            assert_eq!(v[key].as_array().unwrap().len(), 3);
        }
        // Throttle above idle: ArduPlane engaged from here.
        ph.frame(&frame(402, [1500, 1500, 1900, 1500]));
        assert!(ph.engaged_at_s.is_some());
        // The counter going back: SITL restarted, so does the scenario.
        let (o, _) = ph.frame(&frame(3, idle));
        assert_eq!(o, FrameOutcome::Restarted);
        assert!(ph.engaged_at_s.is_none());
        assert!(ph.snapshot().t_s < 0.01);
    }
}

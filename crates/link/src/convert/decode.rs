//! Received messages → an SI `Telemetry` view: range limits, rejections counted by kind, freshness.

use super::*;

/// Physical ranges inbound values must lie in (inclusive). Wider than a 737 can fly, narrower
/// than nonsense.
pub mod limits {
    /// |roll|, rad (π plus f32 rounding).
    pub const ROLL_ABS_RAD: f64 = std::f64::consts::PI + 1e-3;
    /// |pitch|, rad (π/2 plus f32 rounding).
    pub const PITCH_ABS_RAD: f64 = std::f64::consts::FRAC_PI_2 + 1e-3;
    /// |yaw|, rad (ATTITUDE sends (−π, π]; some senders 0…2π).
    pub const YAW_ABS_RAD: f64 = std::f64::consts::TAU + 1e-3;
    /// |body rate|, rad/s (a 2000 °/s gyro's range).
    pub const RATE_ABS_RADPS: f64 = 35.0;
    /// Airspeed, m/s (≤ 350; 0 is a valid "no estimate").
    pub const AIRSPEED_MAX_MPS: f64 = 350.0;
    /// |velocity component| and ground speed, m/s.
    pub const SPEED_ABS_MPS: f64 = 400.0;
    /// |climb rate|, m/s.
    pub const CLIMB_ABS_MPS: f64 = 150.0;
    /// Altitude AMSL, m.
    pub const ALT_MIN_M: f64 = -1_000.0;
    /// Altitude AMSL, m.
    pub const ALT_MAX_M: f64 = 20_000.0;
    /// |local north/east|, m.
    pub const LOCAL_HORIZONTAL_ABS_M: f64 = 1.0e6;
    /// |specific force component|, m/s² (a 16 g accelerometer).
    pub const ACCEL_ABS_MPS2: f64 = 16.0 * shearguard_core::units::G0_MPS2;
    /// |magnetic field component|, gauss.
    pub const MAG_ABS_GAUSS: f64 = 10.0;
    /// Static pressure, hPa.
    pub const ABS_PRESSURE_MIN_HPA: f64 = 10.0;
    /// Static pressure, hPa.
    pub const ABS_PRESSURE_MAX_HPA: f64 = 1_200.0;
    /// Differential pressure, hPa.
    pub const DIFF_PRESSURE_MIN_HPA: f64 = -100.0;
    /// Differential pressure, hPa.
    pub const DIFF_PRESSURE_MAX_HPA: f64 = 1_000.0;
    /// Temperature, °C.
    pub const TEMPERATURE_MIN_DEGC: f64 = -100.0;
    /// Temperature, °C.
    pub const TEMPERATURE_MAX_DEGC: f64 = 100.0;
    /// |α|, |β|, deg.
    pub const AERO_ANGLE_ABS_DEG: f64 = 90.0;
    /// |wind direction|, deg.
    pub const WIND_DIRECTION_ABS_DEG: f64 = 360.0;
    /// Wind speed, m/s.
    pub const WIND_SPEED_MAX_MPS: f64 = 150.0;
    /// |vertical wind|, m/s.
    pub const WIND_VERTICAL_ABS_MPS: f64 = 100.0;
}

/// Why an inbound message was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RejectionKind {
    /// NaN or ±∞.
    NonFinite,
    /// Finite but outside [`limits`].
    OutOfRange,
}

/// A rejected inbound message: which field, what value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rejection {
    /// Message name.
    pub message: &'static str,
    /// Field name (MAVLink's).
    pub field: &'static str,
    /// The value as received (in wire units).
    pub value: f64,
    /// Non-finite or out of range.
    pub kind: RejectionKind,
}

/// What [`Telemetry::update`] did with a message.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum UpdateOutcome {
    /// The message updated its sample.
    Accepted,
    /// Not a telemetry message this struct reads (nothing changed).
    Ignored,
    /// A value failed its check; nothing changed.
    Rejected(Rejection),
}

/// Counters of [`Telemetry::update`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TelemetryCounters {
    /// Messages accepted.
    pub accepted: u64,
    /// Messages rejected for a non-finite value (including a non-finite receive time).
    pub non_finite: u64,
    /// Messages rejected for an out-of-range value.
    pub out_of_range: u64,
    /// Messages of other types.
    pub ignored: u64,
}

/// RC_CHANNELS (65), decoded: what the autopilot takes as its RC inputs (an RC override in
/// force shows here).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RcChannels {
    /// Local receive time, s.
    pub received_s: f64,
    /// The autopilot's `time_boot_ms`, s.
    pub time_boot_s: f64,
    /// Channels the receiver has.
    pub count: u8,
    /// Channel 1–18 PWM, µs (`raw_us[0]` is channel 1; UINT16_MAX: unused).
    pub raw_us: [u16; 18],
}

impl RcChannels {
    /// Channel `ch` (1-based) in µs, if present.
    pub fn channel(&self, ch: u8) -> Option<u16> {
        let v = *self.raw_us.get(usize::from(ch).checked_sub(1)?)?;
        (v != u16::MAX && ch <= self.count.max(8)).then_some(v)
    }
}

/// HEARTBEAT, decoded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Heartbeat {
    /// Local receive time, s.
    pub received_s: f64,
    /// Vehicle type.
    pub mav_type: MavType,
    /// Autopilot type.
    pub autopilot: MavAutopilot,
    /// Base mode flags (unknown bits kept).
    pub base_mode: MavModeFlag,
    /// Autopilot-specific mode (ArduPlane: the [`PlaneMode`] number).
    pub custom_mode: u32,
    /// System status.
    pub system_status: MavState,
    /// `mavlink_version` field.
    pub mavlink_version: u8,
}

impl Heartbeat {
    /// SAFETY_ARMED is set.
    pub fn armed(&self) -> bool {
        self.base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
    }

    /// The ArduPlane mode, if the autopilot is ArduPilot, the custom-mode flag is set and the
    /// number is a known mode.
    pub fn plane_mode(&self) -> Option<PlaneMode> {
        use num_like::plane_mode_from_u32;
        (self.autopilot == MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA
            && self
                .base_mode
                .contains(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED))
        .then(|| plane_mode_from_u32(self.custom_mode))
        .flatten()
    }
}

pub(super) mod num_like {
    use super::PlaneMode;

    /// The [`PlaneMode`] with this number (the generated enum has no `TryFrom`).
    pub(crate) fn plane_mode_from_u32(n: u32) -> Option<PlaneMode> {
        use PlaneMode as M;
        const ALL: [PlaneMode; 26] = [
            M::PLANE_MODE_MANUAL,
            M::PLANE_MODE_CIRCLE,
            M::PLANE_MODE_STABILIZE,
            M::PLANE_MODE_TRAINING,
            M::PLANE_MODE_ACRO,
            M::PLANE_MODE_FLY_BY_WIRE_A,
            M::PLANE_MODE_FLY_BY_WIRE_B,
            M::PLANE_MODE_CRUISE,
            M::PLANE_MODE_AUTOTUNE,
            M::PLANE_MODE_AUTO,
            M::PLANE_MODE_RTL,
            M::PLANE_MODE_LOITER,
            M::PLANE_MODE_TAKEOFF,
            M::PLANE_MODE_AVOID_ADSB,
            M::PLANE_MODE_GUIDED,
            M::PLANE_MODE_INITIALIZING,
            M::PLANE_MODE_QSTABILIZE,
            M::PLANE_MODE_QHOVER,
            M::PLANE_MODE_QLOITER,
            M::PLANE_MODE_QLAND,
            M::PLANE_MODE_QRTL,
            M::PLANE_MODE_QAUTOTUNE,
            M::PLANE_MODE_QACRO,
            M::PLANE_MODE_THERMAL,
            M::PLANE_MODE_LOITER_ALT_QLAND,
            M::PLANE_MODE_AUTOLAND,
        ];
        ALL.into_iter().find(|m| *m as u32 == n)
    }
}

/// ATTITUDE, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Attitude {
    /// Local receive time, s.
    pub received_s: f64,
    /// Vehicle time since boot, s.
    pub time_boot_s: f64,
    /// Attitude (yaw as sent, in (−π, π] for ArduPilot).
    pub euler: frames::Euler,
    /// Body rates p, q, r (FRD), rad/s.
    pub omega_body_radps: Vector3<f64>,
}

/// VFR_HUD, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AirData {
    /// Local receive time, s.
    pub received_s: f64,
    /// Airspeed as sent (an ArduPilot airspeed sensor's EAS), m/s.
    pub airspeed_eas_mps: f64,
    /// True airspeed, EAS / √σ with ISA density at `alt_amsl_m` (no temperature deviation:
    /// the simulator's atmosphere), m/s.
    pub airspeed_tas_mps: f64,
    /// Ground speed, m/s.
    pub groundspeed_mps: f64,
    /// Heading, rad, in [0, 2π) (whole degrees on the wire).
    pub heading_rad: f64,
    /// Throttle, fraction 0…1.
    pub throttle: f64,
    /// Altitude above mean sea level, m.
    pub alt_amsl_m: f64,
    /// Climb rate, m/s, positive up.
    pub climb_rate_mps: f64,
}

/// GLOBAL_POSITION_INT, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GlobalPosition {
    /// Local receive time, s.
    pub received_s: f64,
    /// Vehicle time since boot, s.
    pub time_boot_s: f64,
    /// Latitude, deg.
    pub lat_deg: f64,
    /// Longitude, deg.
    pub lon_deg: f64,
    /// Altitude above mean sea level, m.
    pub alt_amsl_m: f64,
    /// Height above home (`relative_alt`), m.
    pub height_m: f64,
    /// Position about the [`Telemetry::origin`], NED, m (from lat, lon and `alt`).
    pub position_ned_m: Vector3<f64>,
    /// Velocity over the ground, NED, m/s.
    pub velocity_ned_mps: Vector3<f64>,
    /// Heading, rad, [0, 2π); `None` when sent as unknown (65535).
    pub heading_rad: Option<f64>,
}

/// LOCAL_POSITION_NED, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalPosition {
    /// Local receive time, s.
    pub received_s: f64,
    /// Vehicle time since boot, s.
    pub time_boot_s: f64,
    /// Position about the EKF origin, NED, m.
    pub position_ned_m: Vector3<f64>,
    /// Velocity, NED, m/s.
    pub velocity_ned_mps: Vector3<f64>,
}

/// HIGHRES_IMU, SI; a field is `None` unless its `fields_updated` bit(s) were set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Imu {
    /// Local receive time, s.
    pub received_s: f64,
    /// Vehicle time (`time_usec`), s.
    pub time_s: f64,
    /// Specific force, body FRD, m/s² (all three axes flagged).
    pub specific_force_body_mps2: Option<Vector3<f64>>,
    /// Angular rate, body FRD, rad/s.
    pub omega_body_radps: Option<Vector3<f64>>,
    /// Magnetic field, body, gauss.
    pub mag_body_gauss: Option<Vector3<f64>>,
    /// Static pressure, Pa.
    pub abs_pressure_pa: Option<f64>,
    /// Differential (impact) pressure, Pa.
    pub diff_pressure_pa: Option<f64>,
    /// Pressure altitude, m.
    pub pressure_alt_m: Option<f64>,
    /// Temperature, K.
    pub temperature_k: Option<f64>,
}

/// AOA_SSA, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AoaSsa {
    /// Local receive time, s.
    pub received_s: f64,
    /// Vehicle time (`time_usec`), s.
    pub time_s: f64,
    /// Angle of attack, rad.
    pub alpha_rad: f64,
    /// Sideslip, rad.
    pub beta_rad: f64,
}

/// WIND, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindEstimate {
    /// Local receive time, s.
    pub received_s: f64,
    /// The wind (the air's velocity over the ground), NED, m/s; `speed_z` taken as down positive.
    pub wind_ned_mps: Vector3<f64>,
    /// Direction the wind comes from, rad, [0, 2π).
    pub from_direction_rad: f64,
    /// Horizontal speed, m/s.
    pub horizontal_speed_mps: f64,
}

/// SYS_STATUS, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SysStatus {
    /// Local receive time, s.
    pub received_s: f64,
    /// Sensors present (unknown bits kept).
    pub present: MavSysStatusSensor,
    /// Sensors enabled.
    pub enabled: MavSysStatusSensor,
    /// Sensors healthy.
    pub health: MavSysStatusSensor,
    /// Main-loop load, fraction (0…1).
    pub load: f64,
    /// Battery voltage, V (`None`: not measured).
    pub battery_voltage_v: Option<f64>,
    /// Battery current, A (`None`: not measured).
    pub battery_current_a: Option<f64>,
    /// Remaining battery, fraction 0…1 (`None`: not measured).
    pub battery_remaining: Option<f64>,
    /// Communication drop rate, fraction.
    pub drop_rate_comm: f64,
    /// Communication errors.
    pub errors_comm: u16,
}

impl SysStatus {
    /// Every enabled sensor is healthy.
    pub fn enabled_healthy(&self) -> bool {
        self.health.contains(self.enabled)
    }
}

/// The vehicle as the received telemetry describes it: SI, NED, one latest sample per message.
///
/// It does not look at senders: the caller feeds it the autopilot's messages only (system S,
/// component 1), with the local receive time. Staleness and reboot detection (a `time_boot`
/// going backwards) are the caller's, from `received_s` and `time_boot_s`.
#[derive(Debug, Clone, PartialEq)]
pub struct Telemetry {
    /// Geodetic position of the NED origin used for GLOBAL_POSITION_INT.
    pub origin: GeoOrigin,
    /// Latest HEARTBEAT.
    pub heartbeat: Option<Heartbeat>,
    /// Latest SYS_STATUS.
    pub sys_status: Option<SysStatus>,
    /// Latest ATTITUDE.
    pub attitude: Option<Attitude>,
    /// Latest VFR_HUD.
    pub air_data: Option<AirData>,
    /// Latest GLOBAL_POSITION_INT.
    pub global_position: Option<GlobalPosition>,
    /// Latest LOCAL_POSITION_NED.
    pub local_position: Option<LocalPosition>,
    /// Latest HIGHRES_IMU.
    pub imu: Option<Imu>,
    /// Latest AOA_SSA.
    pub aoa_ssa: Option<AoaSsa>,
    /// Latest WIND.
    pub wind: Option<WindEstimate>,
    /// Latest EXTENDED_SYS_STATE's landed state (the autopilot's own on-ground / in-air
    /// judgement; ArduPlane sends it when asked) and its local receive time, s.
    pub landed: Option<(MavLandedState, f64)>,
    /// Latest RC_CHANNELS (the autopilot's RC inputs, overrides included).
    pub rc_channels: Option<RcChannels>,
    /// Counters.
    pub counters: TelemetryCounters,
    /// The most recent rejection.
    pub last_rejection: Option<Rejection>,
}

pub(super) struct Checker {
    message: &'static str,
}

impl Checker {
    fn reject(&self, field: &'static str, value: f64, kind: RejectionKind) -> Rejection {
        Rejection {
            message: self.message,
            field,
            value,
            kind,
        }
    }

    /// `value` (wire units) must be finite and within `lo ..= hi`.
    fn range(&self, field: &'static str, value: f64, lo: f64, hi: f64) -> Result<f64, Rejection> {
        if !value.is_finite() {
            Err(self.reject(field, value, RejectionKind::NonFinite))
        } else if value < lo || value > hi {
            Err(self.reject(field, value, RejectionKind::OutOfRange))
        } else {
            Ok(value)
        }
    }

    fn abs(&self, field: &'static str, value: f64, max: f64) -> Result<f64, Rejection> {
        self.range(field, value, -max, max)
    }
}

impl Telemetry {
    /// Empty telemetry about `origin`.
    pub fn new(origin: GeoOrigin) -> Self {
        Self {
            origin,
            heartbeat: None,
            sys_status: None,
            attitude: None,
            air_data: None,
            global_position: None,
            local_position: None,
            imu: None,
            aoa_ssa: None,
            wind: None,
            landed: None,
            rc_channels: None,
            counters: TelemetryCounters::default(),
            last_rejection: None,
        }
    }

    /// Update from one received message at local time `t_s` (s). Checks every value the
    /// message carries before changing anything; counts the outcome. Never panics.
    pub fn update(&mut self, msg: &MavMessage, t_s: f64) -> UpdateOutcome {
        let result = if t_s.is_finite() {
            self.apply(msg, t_s)
        } else {
            Err(Rejection {
                message: message_name(msg),
                field: "receive time",
                value: t_s,
                kind: RejectionKind::NonFinite,
            })
        };
        match result {
            Ok(true) => {
                self.counters.accepted += 1;
                UpdateOutcome::Accepted
            }
            Ok(false) => {
                self.counters.ignored += 1;
                UpdateOutcome::Ignored
            }
            Err(r) => {
                match r.kind {
                    RejectionKind::NonFinite => self.counters.non_finite += 1,
                    RejectionKind::OutOfRange => self.counters.out_of_range += 1,
                }
                self.last_rejection = Some(r);
                UpdateOutcome::Rejected(r)
            }
        }
    }

    fn apply(&mut self, msg: &MavMessage, t: f64) -> Result<bool, Rejection> {
        match msg {
            MavMessage::HEARTBEAT(m) => {
                self.heartbeat = Some(Heartbeat {
                    received_s: t,
                    mav_type: m.mavtype,
                    autopilot: m.autopilot,
                    base_mode: m.base_mode,
                    custom_mode: m.custom_mode,
                    system_status: m.system_status,
                    mavlink_version: m.mavlink_version,
                });
            }
            MavMessage::SYS_STATUS(m) => self.sys_status = Some(decode_sys_status(m, t)?),
            MavMessage::EXTENDED_SYS_STATE(m) => self.landed = Some((m.landed_state, t)),
            MavMessage::RC_CHANNELS(m) => {
                self.rc_channels = Some(RcChannels {
                    received_s: t,
                    time_boot_s: f64::from(m.time_boot_ms) / 1e3,
                    count: m.chancount,
                    raw_us: [
                        m.chan1_raw,
                        m.chan2_raw,
                        m.chan3_raw,
                        m.chan4_raw,
                        m.chan5_raw,
                        m.chan6_raw,
                        m.chan7_raw,
                        m.chan8_raw,
                        m.chan9_raw,
                        m.chan10_raw,
                        m.chan11_raw,
                        m.chan12_raw,
                        m.chan13_raw,
                        m.chan14_raw,
                        m.chan15_raw,
                        m.chan16_raw,
                        m.chan17_raw,
                        m.chan18_raw,
                    ],
                });
            }
            MavMessage::ATTITUDE(m) => self.attitude = Some(decode_attitude(m, t)?),
            MavMessage::VFR_HUD(m) => self.air_data = Some(decode_vfr_hud(m, t)?),
            MavMessage::GLOBAL_POSITION_INT(m) => {
                self.global_position = Some(decode_global_position(m, t, &self.origin)?);
            }
            MavMessage::LOCAL_POSITION_NED(m) => {
                self.local_position = Some(decode_local_position(m, t)?);
            }
            MavMessage::HIGHRES_IMU(m) => self.imu = Some(decode_highres_imu(m, t)?),
            MavMessage::AOA_SSA(m) => self.aoa_ssa = Some(decode_aoa_ssa(m, t)?),
            MavMessage::WIND(m) => self.wind = Some(decode_wind(m, t)?),
            _ => return Ok(false),
        }
        Ok(true)
    }
}

pub(super) fn message_name(msg: &MavMessage) -> &'static str {
    use mavlink::Message;
    msg.message_name()
}

pub(super) fn decode_attitude(m: &ATTITUDE_DATA, t: f64) -> Result<Attitude, Rejection> {
    let c = Checker {
        message: "ATTITUDE",
    };
    let roll = c.abs("roll", f64::from(m.roll), limits::ROLL_ABS_RAD)?;
    let pitch = c.abs("pitch", f64::from(m.pitch), limits::PITCH_ABS_RAD)?;
    let yaw = c.abs("yaw", f64::from(m.yaw), limits::YAW_ABS_RAD)?;
    let p = c.abs("rollspeed", f64::from(m.rollspeed), limits::RATE_ABS_RADPS)?;
    let q = c.abs(
        "pitchspeed",
        f64::from(m.pitchspeed),
        limits::RATE_ABS_RADPS,
    )?;
    let r = c.abs("yawspeed", f64::from(m.yawspeed), limits::RATE_ABS_RADPS)?;
    Ok(Attitude {
        received_s: t,
        time_boot_s: f64::from(m.time_boot_ms) * 1e-3,
        euler: frames::Euler {
            roll_rad: roll,
            pitch_rad: pitch,
            yaw_rad: yaw,
        },
        omega_body_radps: Vector3::new(p, q, r),
    })
}

pub(super) fn decode_vfr_hud(m: &VFR_HUD_DATA, t: f64) -> Result<AirData, Rejection> {
    let c = Checker { message: "VFR_HUD" };
    let eas = c.range(
        "airspeed",
        f64::from(m.airspeed),
        0.0,
        limits::AIRSPEED_MAX_MPS,
    )?;
    let gs = c.range(
        "groundspeed",
        f64::from(m.groundspeed),
        0.0,
        limits::SPEED_ABS_MPS,
    )?;
    let alt = c.range(
        "alt",
        f64::from(m.alt),
        limits::ALT_MIN_M,
        limits::ALT_MAX_M,
    )?;
    let climb = c.abs("climb", f64::from(m.climb), limits::CLIMB_ABS_MPS)?;
    let heading = c.range("heading", f64::from(m.heading), -180.0, 360.0)?;
    let throttle = c.range("throttle", f64::from(m.throttle), 0.0, 100.0)?;
    let sigma = atmosphere::isa(alt).sigma();
    Ok(AirData {
        received_s: t,
        airspeed_eas_mps: eas,
        airspeed_tas_mps: eas / sigma.sqrt(),
        groundspeed_mps: gs,
        heading_rad: wrap_2pi(heading.to_radians()),
        throttle: throttle / 100.0,
        alt_amsl_m: alt,
        climb_rate_mps: climb,
    })
}

pub(super) fn decode_global_position(
    m: &GLOBAL_POSITION_INT_DATA,
    t: f64,
    origin: &GeoOrigin,
) -> Result<GlobalPosition, Rejection> {
    let c = Checker {
        message: "GLOBAL_POSITION_INT",
    };
    let lat = c.range("lat", f64::from(m.lat), -90e7, 90e7)? * 1e-7;
    let lon = c.range("lon", f64::from(m.lon), -180e7, 180e7)? * 1e-7;
    let alt = c.range(
        "alt",
        f64::from(m.alt) * 1e-3,
        limits::ALT_MIN_M,
        limits::ALT_MAX_M,
    )?;
    let height = c.abs(
        "relative_alt",
        f64::from(m.relative_alt) * 1e-3,
        limits::ALT_MAX_M - limits::ALT_MIN_M,
    )?;
    let heading_rad = match m.hdg {
        HDG_UNKNOWN => None,
        h => Some(c.range("hdg", f64::from(h), 0.0, 36_000.0)? * 1e-2),
    }
    .map(|deg| wrap_2pi(deg.to_radians()));
    Ok(GlobalPosition {
        received_s: t,
        time_boot_s: f64::from(m.time_boot_ms) * 1e-3,
        lat_deg: lat,
        lon_deg: lon,
        alt_amsl_m: alt,
        height_m: height,
        position_ned_m: origin.ned_of(lat, lon, alt),
        velocity_ned_mps: Vector3::new(
            f64::from(m.vx) * 1e-2,
            f64::from(m.vy) * 1e-2,
            f64::from(m.vz) * 1e-2,
        ),
        heading_rad,
    })
}

pub(super) fn decode_local_position(
    m: &LOCAL_POSITION_NED_DATA,
    t: f64,
) -> Result<LocalPosition, Rejection> {
    let c = Checker {
        message: "LOCAL_POSITION_NED",
    };
    let x = c.abs("x", f64::from(m.x), limits::LOCAL_HORIZONTAL_ABS_M)?;
    let y = c.abs("y", f64::from(m.y), limits::LOCAL_HORIZONTAL_ABS_M)?;
    let z = c.range(
        "z",
        f64::from(m.z),
        -(limits::ALT_MAX_M - limits::ALT_MIN_M),
        limits::ALT_MAX_M - limits::ALT_MIN_M,
    )?;
    let vx = c.abs("vx", f64::from(m.vx), limits::SPEED_ABS_MPS)?;
    let vy = c.abs("vy", f64::from(m.vy), limits::SPEED_ABS_MPS)?;
    let vz = c.abs("vz", f64::from(m.vz), limits::SPEED_ABS_MPS)?;
    Ok(LocalPosition {
        received_s: t,
        time_boot_s: f64::from(m.time_boot_ms) * 1e-3,
        position_ned_m: Vector3::new(x, y, z),
        velocity_ned_mps: Vector3::new(vx, vy, vz),
    })
}

pub(super) fn decode_highres_imu(m: &HIGHRES_IMU_DATA, t: f64) -> Result<Imu, Rejection> {
    use HighresImuUpdatedFlags as F;
    let c = Checker {
        message: "HIGHRES_IMU",
    };
    let has = |flags: F| m.fields_updated.contains(flags);
    let vector = |names: [&'static str; 3],
                  values: [f32; 3],
                  flags: F,
                  max: f64|
     -> Result<Option<Vector3<f64>>, Rejection> {
        if !has(flags) {
            return Ok(None);
        }
        let mut v = Vector3::zeros();
        for i in 0..3 {
            v[i] = c.abs(names[i], f64::from(values[i]), max)?;
        }
        Ok(Some(v))
    };
    let scalar = |name: &'static str,
                  value: f32,
                  flag: F,
                  lo: f64,
                  hi: f64|
     -> Result<Option<f64>, Rejection> {
        if has(flag) {
            c.range(name, f64::from(value), lo, hi).map(Some)
        } else {
            Ok(None)
        }
    };
    let acc = vector(
        ["xacc", "yacc", "zacc"],
        [m.xacc, m.yacc, m.zacc],
        F::HIGHRES_IMU_UPDATED_XACC | F::HIGHRES_IMU_UPDATED_YACC | F::HIGHRES_IMU_UPDATED_ZACC,
        limits::ACCEL_ABS_MPS2,
    )?;
    let gyro = vector(
        ["xgyro", "ygyro", "zgyro"],
        [m.xgyro, m.ygyro, m.zgyro],
        F::HIGHRES_IMU_UPDATED_XGYRO | F::HIGHRES_IMU_UPDATED_YGYRO | F::HIGHRES_IMU_UPDATED_ZGYRO,
        limits::RATE_ABS_RADPS,
    )?;
    let mag = vector(
        ["xmag", "ymag", "zmag"],
        [m.xmag, m.ymag, m.zmag],
        F::HIGHRES_IMU_UPDATED_XMAG | F::HIGHRES_IMU_UPDATED_YMAG | F::HIGHRES_IMU_UPDATED_ZMAG,
        limits::MAG_ABS_GAUSS,
    )?;
    let abs_p = scalar(
        "abs_pressure",
        m.abs_pressure,
        F::HIGHRES_IMU_UPDATED_ABS_PRESSURE,
        limits::ABS_PRESSURE_MIN_HPA,
        limits::ABS_PRESSURE_MAX_HPA,
    )?;
    let diff_p = scalar(
        "diff_pressure",
        m.diff_pressure,
        F::HIGHRES_IMU_UPDATED_DIFF_PRESSURE,
        limits::DIFF_PRESSURE_MIN_HPA,
        limits::DIFF_PRESSURE_MAX_HPA,
    )?;
    let p_alt = scalar(
        "pressure_alt",
        m.pressure_alt,
        F::HIGHRES_IMU_UPDATED_PRESSURE_ALT,
        limits::ALT_MIN_M,
        limits::ALT_MAX_M,
    )?;
    let temp = scalar(
        "temperature",
        m.temperature,
        F::HIGHRES_IMU_UPDATED_TEMPERATURE,
        limits::TEMPERATURE_MIN_DEGC,
        limits::TEMPERATURE_MAX_DEGC,
    )?;
    Ok(Imu {
        received_s: t,
        time_s: m.time_usec as f64 * 1e-6,
        specific_force_body_mps2: acc,
        omega_body_radps: gyro,
        mag_body_gauss: mag,
        abs_pressure_pa: abs_p.map(|hpa| hpa * 100.0),
        diff_pressure_pa: diff_p.map(|hpa| hpa * 100.0),
        pressure_alt_m: p_alt,
        temperature_k: temp.map(|c| c + 273.15),
    })
}

pub(super) fn decode_aoa_ssa(m: &AOA_SSA_DATA, t: f64) -> Result<AoaSsa, Rejection> {
    let c = Checker { message: "AOA_SSA" };
    let a = c.abs("AOA", f64::from(m.AOA), limits::AERO_ANGLE_ABS_DEG)?;
    let b = c.abs("SSA", f64::from(m.SSA), limits::AERO_ANGLE_ABS_DEG)?;
    Ok(AoaSsa {
        received_s: t,
        time_s: m.time_usec as f64 * 1e-6,
        alpha_rad: a.to_radians(),
        beta_rad: b.to_radians(),
    })
}

pub(super) fn decode_wind(m: &WIND_DATA, t: f64) -> Result<WindEstimate, Rejection> {
    let c = Checker { message: "WIND" };
    let dir = c.abs(
        "direction",
        f64::from(m.direction),
        limits::WIND_DIRECTION_ABS_DEG,
    )?;
    let speed = c.range("speed", f64::from(m.speed), 0.0, limits::WIND_SPEED_MAX_MPS)?;
    let down = c.abs(
        "speed_z",
        f64::from(m.speed_z),
        limits::WIND_VERTICAL_ABS_MPS,
    )?;
    let from = wrap_2pi(dir.to_radians());
    // The wind blows towards from + π.
    Ok(WindEstimate {
        received_s: t,
        wind_ned_mps: Vector3::new(-speed * from.cos(), -speed * from.sin(), down),
        from_direction_rad: from,
        horizontal_speed_mps: speed,
    })
}

pub(super) fn decode_sys_status(m: &SYS_STATUS_DATA, t: f64) -> Result<SysStatus, Rejection> {
    let c = Checker {
        message: "SYS_STATUS",
    };
    let load = c.range("load", f64::from(m.load), 0.0, 1000.0)? / 1000.0;
    let remaining = match m.battery_remaining {
        -1 => None,
        r => Some(c.range("battery_remaining", f64::from(r), 0.0, 100.0)? / 100.0),
    };
    let drop = c.range("drop_rate_comm", f64::from(m.drop_rate_comm), 0.0, 10_000.0)? / 10_000.0;
    Ok(SysStatus {
        received_s: t,
        present: m.onboard_control_sensors_present,
        enabled: m.onboard_control_sensors_enabled,
        health: m.onboard_control_sensors_health,
        load,
        battery_voltage_v: (m.voltage_battery != u16::MAX)
            .then(|| f64::from(m.voltage_battery) * 1e-3),
        battery_current_a: (m.current_battery != -1).then(|| f64::from(m.current_battery) * 1e-2),
        battery_remaining: remaining,
        drop_rate_comm: drop,
        errors_comm: m.errors_comm,
    })
}

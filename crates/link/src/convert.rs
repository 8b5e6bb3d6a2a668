//! SI ↔ MAVLink telemetry: the only place in the crate where MAVLink's scaled units exist.
//!
//! **Outbound** ([`TelemetryEncoder`], and one function per message): a
//! [`Snapshot`] of the simulator becomes the messages a fixed-wing
//! ArduPilot-style autopilot streams (system 1, component 1). **Inbound** ([`Telemetry`]):
//! received messages update an SI view of the vehicle, NED, with unit-suffixed fields; every
//! value is checked for finiteness and physical range first, and a message that fails is dropped
//! whole and counted (never a panic, never a half-updated sample).
//!
//! # Message / field mapping
//!
//! | message (id) | field | wire unit | SI source / target | note |
//! |---|---|---|---|---|
//! | HEARTBEAT (0) | `type` | enum | `MAV_TYPE_FIXED_WING` | |
//! | | `autopilot` | enum | `MAV_AUTOPILOT_ARDUPILOTMEGA` | |
//! | | `base_mode` | bitflags | [`plane_base_mode`] of the mode and arming | built explicitly, never `Default` (0x80!) |
//! | | `custom_mode` | u32 | ArduPlane mode number ([`PlaneMode`]) | GUIDED = 15 by default |
//! | | `system_status` | enum | outcome: running → ACTIVE, stalled → CRITICAL, crashed/diverged → EMERGENCY | |
//! | | `mavlink_version` | u8 | 3 | |
//! | ATTITUDE (30) | `time_boot_ms` | ms | `t_s` + boot offset | |
//! | | `roll`, `pitch`, `yaw` | rad (f32) | `euler` | yaw in (−π, π] |
//! | | `rollspeed`, `pitchspeed`, `yawspeed` | rad/s (f32) | `omega_body_radps` (p, q, r, body FRD) | |
//! | GLOBAL_POSITION_INT (33) | `lat`, `lon` | degE7 (i32) | `position_ned_m` about the [`GeoOrigin`] | 1e-7° ≈ 1.1 cm |
//! | | `alt` | mm AMSL (i32) | origin altitude + `height_m` | |
//! | | `relative_alt` | mm above home (i32) | `height_m` (home = runway threshold = origin) | |
//! | | `vx`, `vy`, `vz` | cm/s NED (i16) | `velocity_ned_mps` | vz positive **down**; saturates at ±327.67 m/s |
//! | | `hdg` | cdeg 0…35999 (u16) | yaw | 65535 = unknown (inbound: `None`) |
//! | LOCAL_POSITION_NED (32) | `x`, `y`, `z` | m (f32) | `position_ned_m` (origin = threshold) | |
//! | | `vx`, `vy`, `vz` | m/s (f32) | `velocity_ned_mps` | |
//! | VFR_HUD (74) | `airspeed` | m/s (f32) | **EAS** = √(2 q̄ / ρ₀) | what an ArduPilot airspeed sensor reports; inbound TAS = EAS/√σ(ISA at `alt`) |
//! | | `groundspeed` | m/s (f32) | ‖(v_N, v_E)‖ | |
//! | | `heading` | deg 0…359 (i16) | yaw | rounded to whole degrees |
//! | | `throttle` | % 0…100 (u16) | `actuators.throttle` × 100 | the lever, not the engine state |
//! | | `alt` | m AMSL (f32) | origin altitude + `height_m` | |
//! | | `climb` | m/s, **up** positive (f32) | `vertical_speed_mps` | |
//! | HIGHRES_IMU (105) | `time_usec` | µs since boot | `t_s` + boot offset | |
//! | | `xacc`, `yacc`, `zacc` | m/s² (f32) | specific force, body FRD: R_bn (a_ned − g_ned) | **approximation**, see below; level 1-g flight reads (0, 0, −g) |
//! | | `xgyro`, `ygyro`, `zgyro` | rad/s (f32) | `omega_body_radps` | exact |
//! | | `xmag`, `ymag`, `zmag` | gauss | not modelled: 0, and their `fields_updated` bits clear | |
//! | | `abs_pressure` | hPa | ISA static pressure at the AMSL altitude | |
//! | | `diff_pressure` | hPa | impact pressure q_c = p((1 + 0.2 M²)^3.5 − 1) | what a pitot-static probe measures |
//! | | `pressure_alt` | m | the AMSL altitude (ISA, so pressure altitude = altitude) | |
//! | | `temperature` | °C | ISA static temperature | |
//! | | `fields_updated` | bitflags | 0x1E3F: acc, gyro, pressures, pressure alt, temperature | inbound: unflagged fields are `None` |
//! | AOA_SSA (11020, ardupilotmega) | `time_usec` | µs since boot | `t_s` + boot offset | |
//! | | `AOA`, `SSA` | deg (f32) | `alpha_rad`, `beta_rad` | |
//! | WIND (168, ardupilotmega) | `direction` | deg 0…360, the direction the wind comes **from** | atan2(−w_E, −w_N) of `wind_ned_mps` | ArduPlane's formula; inbound accepts (−360, 360] |
//! | | `speed` | m/s | horizontal ‖(w_N, w_E)‖ | the XML's "in ground plane"; ArduPlane sends the 3-D length (equal when its w_D = 0) |
//! | | `speed_z` | m/s, **down** positive (NED) | w_D | ArduPlane sends `wind.z` (NED); a downburst is positive |
//! | SYS_STATUS (1) | sensor present/enabled/health | bitflags | gyro, accel, abs/diff pressure, GPS, rate/attitude/yaw/alt/xy control, motors, AHRS: all present and enabled; healthy unless the run diverged | |
//! | | `load` | ‰ | 0 | |
//! | | `voltage_battery`, `current_battery`, `battery_remaining` | mV, cA, % | UINT16_MAX, −1, −1 = not measured | no battery on a 737 model |
//! | | `drop_rate_comm`, `errors_*` | | 0 | extension masks 0 |
//!
//! Time: `time_boot_ms`/`time_usec` = ([`EncoderConfig::boot_offset_s`] + `t_s`) rounded; inbound
//! they become `time_boot_s`. Every inbound sample also carries `received_s`, the caller's local
//! receive time.
//!
//! # Specific-force approximation (HIGHRES_IMU)
//! A [`Snapshot`] holds no inertial acceleration, so [`TelemetryEncoder`] estimates it by a
//! backward difference of `velocity_ned_mps` between consecutive snapshots (a_ned ≈ Δv/Δt,
//! i.e. the mean over the last interval, half an interval late), then rotates
//! a_ned − (0, 0, g₀) into the body frame. On the first snapshot, after a time step ≤ 0 or
//! > 1 s, or with a non-finite difference, a_ned = 0 (the accelerometer reads gravity only).
//!
//! # Non-finite inputs (outbound)
//! A message any of whose inputs is non-finite is not produced at all (counted in
//! [`TelemetryEncoder::skipped_non_finite`]): integer fields have no NaN, and a plausible-looking
//! zero must not go out. HEARTBEAT is always produced (it says EMERGENCY for a diverged run).

use mavlink::dialects::ardupilotmega::{
    AOA_SSA_DATA, ATTITUDE_DATA, GLOBAL_POSITION_INT_DATA, HEARTBEAT_DATA, HIGHRES_IMU_DATA,
    HighresImuUpdatedFlags, LOCAL_POSITION_NED_DATA, MavAutopilot, MavLandedState, MavMessage,
    MavModeFlag, MavState, MavSysStatusSensor, MavSysStatusSensorExtended, MavType,
    SYS_STATUS_DATA, VFR_HUD_DATA, WIND_DATA,
};
use nalgebra::Vector3;
use shearguard_core::sim::Snapshot;
use shearguard_core::sim::atmosphere::{self, RHO0_KGPM3};
use shearguard_core::{frames, units};
use std::f64::consts::TAU;

pub use mavlink::dialects::ardupilotmega::PlaneMode;

/// WGS-84 semi-major axis, m.
pub const WGS84_A_M: f64 = 6_378_137.0;
/// WGS-84 flattening.
pub const WGS84_F: f64 = 1.0 / 298.257_223_563;
/// MAVLink version number sent in HEARTBEAT.
pub const MAVLINK_VERSION: u8 = 3;
/// `hdg` value meaning "unknown" in GLOBAL_POSITION_INT.
pub const HDG_UNKNOWN: u16 = u16::MAX;
/// HIGHRES_IMU `fields_updated` this encoder sets (0x1E3F).
pub const IMU_FIELDS_SENT: HighresImuUpdatedFlags = HighresImuUpdatedFlags::from_bits_retain(
    HighresImuUpdatedFlags::HIGHRES_IMU_UPDATED_XACC.bits()
        | HighresImuUpdatedFlags::HIGHRES_IMU_UPDATED_YACC.bits()
        | HighresImuUpdatedFlags::HIGHRES_IMU_UPDATED_ZACC.bits()
        | HighresImuUpdatedFlags::HIGHRES_IMU_UPDATED_XGYRO.bits()
        | HighresImuUpdatedFlags::HIGHRES_IMU_UPDATED_YGYRO.bits()
        | HighresImuUpdatedFlags::HIGHRES_IMU_UPDATED_ZGYRO.bits()
        | HighresImuUpdatedFlags::HIGHRES_IMU_UPDATED_ABS_PRESSURE.bits()
        | HighresImuUpdatedFlags::HIGHRES_IMU_UPDATED_DIFF_PRESSURE.bits()
        | HighresImuUpdatedFlags::HIGHRES_IMU_UPDATED_PRESSURE_ALT.bits()
        | HighresImuUpdatedFlags::HIGHRES_IMU_UPDATED_TEMPERATURE.bits(),
);

/// Errors of the conversion layer's configuration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConvertError {
    /// A configuration value is non-finite or outside its range.
    #[error("{field} = {value} is outside {lo} … {hi}")]
    OutOfRange {
        /// The field.
        field: &'static str,
        /// The offending value.
        value: f64,
        /// Lower bound.
        lo: f64,
        /// Upper bound.
        hi: f64,
    },
}

fn in_range(field: &'static str, value: f64, lo: f64, hi: f64) -> Result<f64, ConvertError> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(value)
    } else {
        Err(ConvertError::OutOfRange {
            field,
            value,
            lo,
            hi,
        })
    }
}

// ---------------------------------------------------------------------------------------------
// Geodesy
// ---------------------------------------------------------------------------------------------

/// The geodetic position of the simulator's NED origin (the runway threshold).
///
/// NED ↔ latitude/longitude uses the local tangent plane at the origin with the WGS-84 meridian
/// radius M and prime-vertical radius N at the origin's latitude (and altitude):
/// φ = φ₀ + x_N / (M + h₀), λ = λ₀ + y_E / ((N + h₀) cos φ₀), altitude = h₀ − z_D. Over the
/// few kilometres of an approach this differs from the exact geodesic by millimetres, less
/// than the 1e-7° (≈ 1.1 cm) quantisation of GLOBAL_POSITION_INT, and it is exactly invertible.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GeoOrigin {
    /// Latitude, deg, positive north (|φ| ≤ 85°).
    pub lat_deg: f64,
    /// Longitude, deg, positive east (−180 … 180).
    pub lon_deg: f64,
    /// Altitude above mean sea level, m (−500 … 9000); it should equal the simulator's
    /// `field_elevation_m`, so that EAS, pressure and altitude agree with the simulated ISA.
    pub alt_amsl_m: f64,
}

/// A geodetic position.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Geodetic {
    /// Latitude, deg.
    pub lat_deg: f64,
    /// Longitude, deg, wrapped to [−180, 180).
    pub lon_deg: f64,
    /// Altitude above mean sea level, m.
    pub alt_amsl_m: f64,
}

impl GeoOrigin {
    /// A checked origin.
    ///
    /// # Errors
    /// [`ConvertError::OutOfRange`] for a non-finite value, |lat| > 85°, |lon| > 180° or an
    /// altitude outside −500 … 9000 m.
    pub fn new(lat_deg: f64, lon_deg: f64, alt_amsl_m: f64) -> Result<Self, ConvertError> {
        Ok(Self {
            lat_deg: in_range("origin.lat_deg", lat_deg, -85.0, 85.0)?,
            lon_deg: in_range("origin.lon_deg", lon_deg, -180.0, 180.0)?,
            alt_amsl_m: in_range("origin.alt_amsl_m", alt_amsl_m, -500.0, 9000.0)?,
        })
    }

    /// (M + h₀, (N + h₀) cos φ₀): metres per radian of latitude and of longitude.
    fn metres_per_rad(&self) -> (f64, f64) {
        let e2 = WGS84_F * (2.0 - WGS84_F);
        let phi = self.lat_deg.to_radians();
        let s2 = phi.sin().powi(2);
        let w = (1.0 - e2 * s2).sqrt();
        let n = WGS84_A_M / w;
        let m = WGS84_A_M * (1.0 - e2) / (w * w * w);
        (m + self.alt_amsl_m, (n + self.alt_amsl_m) * phi.cos())
    }

    /// The geodetic position of a NED point, m.
    pub fn geodetic_of(&self, position_ned_m: &Vector3<f64>) -> Geodetic {
        let (m_lat, m_lon) = self.metres_per_rad();
        let lat_deg = self.lat_deg + (position_ned_m.x / m_lat).to_degrees();
        let lon_deg = wrap_deg_180(self.lon_deg + (position_ned_m.y / m_lon).to_degrees());
        Geodetic {
            lat_deg,
            lon_deg,
            alt_amsl_m: self.alt_amsl_m - position_ned_m.z,
        }
    }

    /// The NED point (m) of a geodetic position (the inverse of [`GeoOrigin::geodetic_of`]).
    pub fn ned_of(&self, lat_deg: f64, lon_deg: f64, alt_amsl_m: f64) -> Vector3<f64> {
        let (m_lat, m_lon) = self.metres_per_rad();
        Vector3::new(
            (lat_deg - self.lat_deg).to_radians() * m_lat,
            wrap_deg_180(lon_deg - self.lon_deg).to_radians() * m_lon,
            self.alt_amsl_m - alt_amsl_m,
        )
    }
}

fn wrap_deg_180(deg: f64) -> f64 {
    (deg + 180.0).rem_euclid(360.0) - 180.0
}

/// An angle wrapped to [0, 2π), rad.
pub fn wrap_2pi(rad: f64) -> f64 {
    let w = rad.rem_euclid(TAU);
    if w >= TAU { 0.0 } else { w }
}

// ---------------------------------------------------------------------------------------------
// Outbound: Snapshot → messages
// ---------------------------------------------------------------------------------------------

/// What the simulated autopilot reports about itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EncoderConfig {
    /// Geodetic position of the NED origin (home = EKF origin = runway threshold).
    pub origin: GeoOrigin,
    /// Autopilot uptime at simulation time 0, s (`time_boot_ms` = (offset + t_s) · 1000).
    pub boot_offset_s: f64,
    /// The flight mode reported in `custom_mode`.
    pub mode: PlaneMode,
    /// Whether HEARTBEAT reports the vehicle armed.
    pub armed: bool,
}

impl EncoderConfig {
    /// An armed vehicle in GUIDED, booted at simulation time 0.
    pub fn new(origin: GeoOrigin) -> Self {
        Self {
            origin,
            boot_offset_s: 0.0,
            mode: PlaneMode::PLANE_MODE_GUIDED,
            armed: true,
        }
    }

    fn boot_ms(&self, t_s: f64) -> Option<u32> {
        let ms = ((self.boot_offset_s + t_s) * 1e3).round();
        (ms.is_finite() && (0.0..=f64::from(u32::MAX)).contains(&ms)).then_some(ms as u32)
    }

    fn boot_us(&self, t_s: f64) -> Option<u64> {
        let us = ((self.boot_offset_s + t_s) * 1e6).round();
        (us.is_finite() && (0.0..1.8e19).contains(&us)).then_some(us as u64)
    }
}

/// ArduPlane's HEARTBEAT `base_mode` for a mode (`GCS_MAVLINK_Plane::base_mode`, with stick
/// mixing on, its default): CUSTOM_MODE_ENABLED always; MANUAL_INPUT_ENABLED for MANUAL,
/// TRAINING and ACRO, and in every mode but INITIALISING through stick mixing;
/// STABILIZE_ENABLED in every mode but MANUAL and INITIALISING; GUIDED_ENABLED in AUTO, RTL,
/// LOITER, THERMAL, AVOID_ADSB, GUIDED, CIRCLE, TAKEOFF, QRTL and LOITER_ALT_QLAND;
/// SAFETY_ARMED when armed (never while INITIALISING). ArduPlane never sets AUTO_ENABLED.
pub fn plane_base_mode(mode: PlaneMode, armed: bool) -> MavModeFlag {
    use PlaneMode as M;
    let mut f = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
    if mode == M::PLANE_MODE_INITIALIZING {
        return f;
    }
    if matches!(
        mode,
        M::PLANE_MODE_AUTO
            | M::PLANE_MODE_RTL
            | M::PLANE_MODE_LOITER
            | M::PLANE_MODE_THERMAL
            | M::PLANE_MODE_AVOID_ADSB
            | M::PLANE_MODE_GUIDED
            | M::PLANE_MODE_CIRCLE
            | M::PLANE_MODE_TAKEOFF
            | M::PLANE_MODE_QRTL
            | M::PLANE_MODE_LOITER_ALT_QLAND
    ) {
        f |= MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED;
    }
    if mode != M::PLANE_MODE_MANUAL {
        f |= MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED;
    }
    f |= MavModeFlag::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED;
    if armed {
        f |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    f
}

/// HEARTBEAT (every field explicit; never built from `Default`, whose `base_mode` is ARMED).
pub fn heartbeat(s: &Snapshot, cfg: &EncoderConfig) -> HEARTBEAT_DATA {
    use shearguard_core::sim::Outcome;
    HEARTBEAT_DATA {
        custom_mode: cfg.mode as u32,
        mavtype: MavType::MAV_TYPE_FIXED_WING,
        autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        base_mode: plane_base_mode(cfg.mode, cfg.armed),
        system_status: match s.outcome {
            Outcome::Running => MavState::MAV_STATE_ACTIVE,
            Outcome::Stalled => MavState::MAV_STATE_CRITICAL,
            Outcome::Crashed | Outcome::Diverged => MavState::MAV_STATE_EMERGENCY,
        },
        mavlink_version: MAVLINK_VERSION,
    }
}

fn all_finite(values: &[f64]) -> bool {
    values.iter().all(|v| v.is_finite())
}

/// ATTITUDE: Euler angles (rad) and body rates (rad/s).
pub fn attitude(s: &Snapshot, cfg: &EncoderConfig) -> Option<ATTITUDE_DATA> {
    let e = s.euler;
    let w = s.omega_body_radps;
    if !all_finite(&[e.roll_rad, e.pitch_rad, e.yaw_rad, w.x, w.y, w.z]) {
        return None;
    }
    Some(ATTITUDE_DATA {
        time_boot_ms: cfg.boot_ms(s.t_s)?,
        roll: e.roll_rad as f32,
        pitch: e.pitch_rad as f32,
        yaw: e.yaw_rad as f32,
        rollspeed: w.x as f32,
        pitchspeed: w.y as f32,
        yawspeed: w.z as f32,
    })
}

/// Equivalent airspeed from dynamic pressure, m/s.
pub fn eas_from_qbar_mps(qbar_pa: f64) -> f64 {
    (2.0 * qbar_pa.max(0.0) / RHO0_KGPM3).sqrt()
}

fn heading_deg_0_360(yaw_rad: f64) -> f64 {
    wrap_2pi(yaw_rad).to_degrees()
}

/// VFR_HUD: EAS, ground speed, heading, throttle, altitude AMSL, climb rate.
pub fn vfr_hud(s: &Snapshot, cfg: &EncoderConfig) -> Option<VFR_HUD_DATA> {
    let v = s.velocity_ned_mps;
    let throttle = s.actuators.throttle;
    if !all_finite(&[
        s.qbar_pa,
        v.x,
        v.y,
        s.height_m,
        s.vertical_speed_mps,
        s.euler.yaw_rad,
        throttle,
    ]) {
        return None;
    }
    let heading = heading_deg_0_360(s.euler.yaw_rad).round() as i32 % 360;
    Some(VFR_HUD_DATA {
        airspeed: eas_from_qbar_mps(s.qbar_pa) as f32,
        groundspeed: v.x.hypot(v.y) as f32,
        alt: (cfg.origin.alt_amsl_m + s.height_m) as f32,
        climb: s.vertical_speed_mps as f32,
        heading: heading as i16,
        throttle: (throttle * 100.0).round().clamp(0.0, 100.0) as u16,
    })
}

fn sat_i16(x: f64) -> i16 {
    x.round().clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16
}

fn sat_i32(x: f64) -> i32 {
    x.round().clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32
}

/// GLOBAL_POSITION_INT: degE7, mm, cm/s NED, cdeg.
pub fn global_position_int(s: &Snapshot, cfg: &EncoderConfig) -> Option<GLOBAL_POSITION_INT_DATA> {
    let p = s.position_ned_m;
    let v = s.velocity_ned_mps;
    if !all_finite(&[p.x, p.y, p.z, s.height_m, v.x, v.y, v.z, s.euler.yaw_rad]) {
        return None;
    }
    let g = cfg.origin.geodetic_of(&p);
    let hdg = (heading_deg_0_360(s.euler.yaw_rad) * 100.0).round() as u32 % 36_000;
    Some(GLOBAL_POSITION_INT_DATA {
        time_boot_ms: cfg.boot_ms(s.t_s)?,
        lat: sat_i32(g.lat_deg * 1e7),
        lon: sat_i32(g.lon_deg * 1e7),
        alt: sat_i32((cfg.origin.alt_amsl_m + s.height_m) * 1e3),
        relative_alt: sat_i32(s.height_m * 1e3),
        vx: sat_i16(v.x * 100.0),
        vy: sat_i16(v.y * 100.0),
        vz: sat_i16(v.z * 100.0),
        hdg: hdg as u16,
    })
}

/// LOCAL_POSITION_NED: m and m/s about the runway threshold.
pub fn local_position_ned(s: &Snapshot, cfg: &EncoderConfig) -> Option<LOCAL_POSITION_NED_DATA> {
    let p = s.position_ned_m;
    let v = s.velocity_ned_mps;
    if !all_finite(&[p.x, p.y, p.z, v.x, v.y, v.z]) {
        return None;
    }
    Some(LOCAL_POSITION_NED_DATA {
        time_boot_ms: cfg.boot_ms(s.t_s)?,
        x: p.x as f32,
        y: p.y as f32,
        z: p.z as f32,
        vx: v.x as f32,
        vy: v.y as f32,
        vz: v.z as f32,
    })
}

/// Impact pressure q_c = p((1 + (γ−1)/2 M²)^(γ/(γ−1)) − 1) (subsonic), Pa.
pub fn impact_pressure_pa(static_pressure_pa: f64, mach: f64) -> f64 {
    let g = atmosphere::GAMMA_AIR;
    static_pressure_pa * ((1.0 + 0.5 * (g - 1.0) * mach * mach).powf(g / (g - 1.0)) - 1.0)
}

/// HIGHRES_IMU, with the body-axis specific force supplied by the caller (m/s²; see the module
/// docs for how [`TelemetryEncoder`] estimates it).
pub fn highres_imu(
    s: &Snapshot,
    cfg: &EncoderConfig,
    specific_force_body_mps2: &Vector3<f64>,
) -> Option<HIGHRES_IMU_DATA> {
    let f = specific_force_body_mps2;
    let w = s.omega_body_radps;
    if !all_finite(&[f.x, f.y, f.z, w.x, w.y, w.z, s.height_m, s.mach]) {
        return None;
    }
    let alt = cfg.origin.alt_amsl_m + s.height_m;
    let atm = atmosphere::isa(alt);
    Some(HIGHRES_IMU_DATA {
        time_usec: cfg.boot_us(s.t_s)?,
        xacc: f.x as f32,
        yacc: f.y as f32,
        zacc: f.z as f32,
        xgyro: w.x as f32,
        ygyro: w.y as f32,
        zgyro: w.z as f32,
        xmag: 0.0,
        ymag: 0.0,
        zmag: 0.0,
        abs_pressure: (atm.pressure_pa / 100.0) as f32,
        diff_pressure: (impact_pressure_pa(atm.pressure_pa, s.mach) / 100.0) as f32,
        pressure_alt: alt as f32,
        temperature: (atm.temperature_k - 273.15) as f32,
        fields_updated: IMU_FIELDS_SENT,
        id: 0,
    })
}

/// AOA_SSA (ardupilotmega): α and β, deg.
pub fn aoa_ssa(s: &Snapshot, cfg: &EncoderConfig) -> Option<AOA_SSA_DATA> {
    if !all_finite(&[s.alpha_rad, s.beta_rad]) {
        return None;
    }
    Some(AOA_SSA_DATA {
        time_usec: cfg.boot_us(s.t_s)?,
        AOA: s.alpha_rad.to_degrees() as f32,
        SSA: s.beta_rad.to_degrees() as f32,
    })
}

/// WIND (ardupilotmega): the direction the wind comes from (deg, 0…360), horizontal speed
/// (m/s) and vertical speed (m/s, down positive).
pub fn wind(s: &Snapshot) -> Option<WIND_DATA> {
    let w = s.wind_ned_mps;
    if !all_finite(&[w.x, w.y, w.z]) {
        return None;
    }
    let from_deg = (-w.y).atan2(-w.x).to_degrees().rem_euclid(360.0);
    Some(WIND_DATA {
        direction: (if from_deg >= 360.0 { 0.0 } else { from_deg }) as f32,
        speed: w.x.hypot(w.y) as f32,
        speed_z: w.z as f32,
    })
}

/// The sensors and controllers SYS_STATUS reports present and enabled.
pub fn sensors_present() -> MavSysStatusSensor {
    MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_GYRO
        | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_ACCEL
        | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
        | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE
        | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_GPS
        | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
        | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
        | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_YAW_POSITION
        | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
        | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
        | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
        | MavSysStatusSensor::MAV_SYS_STATUS_AHRS
}

/// SYS_STATUS (every bitflag field explicit; `Default` would claim a gyro only).
pub fn sys_status(s: &Snapshot) -> SYS_STATUS_DATA {
    let present = sensors_present();
    let health = if s.outcome == shearguard_core::sim::Outcome::Diverged {
        MavSysStatusSensor::empty()
    } else {
        present
    };
    SYS_STATUS_DATA {
        onboard_control_sensors_present: present,
        onboard_control_sensors_enabled: present,
        onboard_control_sensors_health: health,
        load: 0,
        voltage_battery: u16::MAX,
        current_battery: -1,
        drop_rate_comm: 0,
        errors_comm: 0,
        errors_count1: 0,
        errors_count2: 0,
        errors_count3: 0,
        errors_count4: 0,
        battery_remaining: -1,
        onboard_control_sensors_present_extended: MavSysStatusSensorExtended::empty(),
        onboard_control_sensors_enabled_extended: MavSysStatusSensorExtended::empty(),
        onboard_control_sensors_health_extended: MavSysStatusSensorExtended::empty(),
    }
}

/// The telemetry messages the encoder produces.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TelemetryKind {
    /// HEARTBEAT (0).
    Heartbeat,
    /// SYS_STATUS (1).
    SysStatus,
    /// ATTITUDE (30).
    Attitude,
    /// GLOBAL_POSITION_INT (33).
    GlobalPositionInt,
    /// LOCAL_POSITION_NED (32).
    LocalPositionNed,
    /// VFR_HUD (74).
    VfrHud,
    /// HIGHRES_IMU (105).
    HighresImu,
    /// AOA_SSA (11020).
    AoaSsa,
    /// WIND (168).
    Wind,
}

impl TelemetryKind {
    /// Every kind, in the order [`TelemetryEncoder::encode_all`] emits them.
    pub const ALL: [TelemetryKind; 9] = [
        TelemetryKind::Heartbeat,
        TelemetryKind::SysStatus,
        TelemetryKind::Attitude,
        TelemetryKind::GlobalPositionInt,
        TelemetryKind::LocalPositionNed,
        TelemetryKind::VfrHud,
        TelemetryKind::HighresImu,
        TelemetryKind::AoaSsa,
        TelemetryKind::Wind,
    ];
}

/// Snapshot → telemetry messages, with the state the specific-force estimate needs.
#[derive(Debug, Clone)]
pub struct TelemetryEncoder {
    /// What the autopilot reports about itself.
    pub config: EncoderConfig,
    /// Gravity used for the specific force, m/s² (g₀ by default).
    pub gravity_mps2: f64,
    previous: Option<(f64, Vector3<f64>)>,
    specific_force_body_mps2: Vector3<f64>,
    /// Messages not produced because an input was non-finite.
    pub skipped_non_finite: u64,
}

impl TelemetryEncoder {
    /// A fresh encoder (no previous snapshot).
    pub fn new(config: EncoderConfig) -> Self {
        Self {
            config,
            gravity_mps2: units::G0_MPS2,
            previous: None,
            specific_force_body_mps2: Vector3::zeros(),
            skipped_non_finite: 0,
        }
    }

    /// Feed a snapshot: updates the acceleration estimate (call once per snapshot, in time
    /// order, whether or not HIGHRES_IMU is sent) and returns the body specific force, m/s².
    pub fn observe(&mut self, s: &Snapshot) -> Vector3<f64> {
        let v = s.velocity_ned_mps;
        let mut a_ned = Vector3::zeros();
        if let Some((t0, v0)) = self.previous {
            let dt = s.t_s - t0;
            if dt > 0.0 && dt <= 1.0 {
                let a = (v - v0) / dt;
                if a.iter().all(|c| c.is_finite()) {
                    a_ned = a;
                }
            }
        }
        self.previous =
            (s.t_s.is_finite() && v.iter().all(|c| c.is_finite())).then_some((s.t_s, v));
        let q = frames::ned_from_body(s.euler);
        let f_ned = a_ned - Vector3::new(0.0, 0.0, self.gravity_mps2);
        self.specific_force_body_mps2 = q.inverse() * f_ned;
        self.specific_force_body_mps2
    }

    /// The last specific-force estimate, body FRD, m/s².
    pub fn specific_force_body_mps2(&self) -> Vector3<f64> {
        self.specific_force_body_mps2
    }

    /// One message of `kind` for the snapshot last [`observe`](Self::observe)d (`None` if an
    /// input was non-finite; counted).
    pub fn message(&mut self, kind: TelemetryKind, s: &Snapshot) -> Option<MavMessage> {
        let cfg = &self.config;
        let m = match kind {
            TelemetryKind::Heartbeat => Some(MavMessage::HEARTBEAT(heartbeat(s, cfg))),
            TelemetryKind::SysStatus => Some(MavMessage::SYS_STATUS(sys_status(s))),
            TelemetryKind::Attitude => attitude(s, cfg).map(MavMessage::ATTITUDE),
            TelemetryKind::GlobalPositionInt => {
                global_position_int(s, cfg).map(MavMessage::GLOBAL_POSITION_INT)
            }
            TelemetryKind::LocalPositionNed => {
                local_position_ned(s, cfg).map(MavMessage::LOCAL_POSITION_NED)
            }
            TelemetryKind::VfrHud => vfr_hud(s, cfg).map(MavMessage::VFR_HUD),
            TelemetryKind::HighresImu => {
                highres_imu(s, cfg, &self.specific_force_body_mps2).map(MavMessage::HIGHRES_IMU)
            }
            TelemetryKind::AoaSsa => aoa_ssa(s, cfg).map(MavMessage::AOA_SSA),
            TelemetryKind::Wind => wind(s).map(MavMessage::WIND),
        };
        if m.is_none() {
            self.skipped_non_finite += 1;
        }
        m
    }

    /// Observe the snapshot, then encode the requested kinds (in the given order).
    pub fn encode(&mut self, s: &Snapshot, kinds: &[TelemetryKind]) -> Vec<MavMessage> {
        self.observe(s);
        kinds.iter().filter_map(|&k| self.message(k, s)).collect()
    }

    /// Observe the snapshot, then encode every kind ([`TelemetryKind::ALL`]).
    pub fn encode_all(&mut self, s: &Snapshot) -> Vec<MavMessage> {
        self.encode(s, &TelemetryKind::ALL)
    }
}

// ---------------------------------------------------------------------------------------------
// Inbound: messages → Telemetry
// ---------------------------------------------------------------------------------------------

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

mod num_like {
    use super::PlaneMode;

    /// The [`PlaneMode`] with this number (the generated enum has no `TryFrom`).
    pub(super) fn plane_mode_from_u32(n: u32) -> Option<PlaneMode> {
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

struct Checker {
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

fn message_name(msg: &MavMessage) -> &'static str {
    use mavlink::Message;
    msg.message_name()
}

fn decode_attitude(m: &ATTITUDE_DATA, t: f64) -> Result<Attitude, Rejection> {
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

fn decode_vfr_hud(m: &VFR_HUD_DATA, t: f64) -> Result<AirData, Rejection> {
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

fn decode_global_position(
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

fn decode_local_position(m: &LOCAL_POSITION_NED_DATA, t: f64) -> Result<LocalPosition, Rejection> {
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

fn decode_highres_imu(m: &HIGHRES_IMU_DATA, t: f64) -> Result<Imu, Rejection> {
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

fn decode_aoa_ssa(m: &AOA_SSA_DATA, t: f64) -> Result<AoaSsa, Rejection> {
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

fn decode_wind(m: &WIND_DATA, t: f64) -> Result<WindEstimate, Rejection> {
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

fn decode_sys_status(m: &SYS_STATUS_DATA, t: f64) -> Result<SysStatus, Rejection> {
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

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::{MavSeverity, STATUSTEXT_DATA};
    use shearguard_core::scenario;
    use shearguard_core::sim::Outcome;

    fn origin() -> GeoOrigin {
        GeoOrigin::new(39.85, -104.67, 0.0).unwrap()
    }

    /// Snapshots of the paper's severe encounter, stick fixed, at the given times (s).
    fn snapshots(times_s: &[f64]) -> Vec<Snapshot> {
        let sc = scenario::load("paper-severe").unwrap();
        let mut wind = sc.wind_field(None);
        let mut sim = sc.simulator(&wind);
        let c = sim.commands;
        let mut out = Vec::new();
        for &t in times_s {
            while sim.t_s < t - 1e-9 && !sim.outcome.is_terminal() {
                sim.step(&c, &mut wind);
            }
            out.push(sim.snapshot(&wind));
        }
        out
    }

    fn angle_diff(a: f64, b: f64) -> f64 {
        (a - b + PI_).rem_euclid(TAU) - PI_
    }
    const PI_: f64 = std::f64::consts::PI;

    fn feed(tel: &mut Telemetry, msgs: &[MavMessage], t: f64) {
        for m in msgs {
            assert_eq!(tel.update(m, t), UpdateOutcome::Accepted, "{m:?}");
        }
    }

    /// Snapshot → messages → Telemetry agrees with the snapshot within each field's
    /// quantisation.
    fn check_round_trip(s: &Snapshot, enc: &mut TelemetryEncoder) {
        let msgs = enc.encode_all(s);
        assert_eq!(msgs.len(), 9, "every message produced");
        let f_est = enc.specific_force_body_mps2();
        let mut tel = Telemetry::new(enc.config.origin);
        feed(&mut tel, &msgs, 123.0);
        assert_eq!(tel.counters.accepted, 9);

        let hb = tel.heartbeat.unwrap();
        assert_eq!(hb.mav_type, MavType::MAV_TYPE_FIXED_WING);
        assert_eq!(hb.autopilot, MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA);
        assert_eq!(hb.plane_mode(), Some(PlaneMode::PLANE_MODE_GUIDED));
        assert!(hb.armed());
        assert_eq!(hb.received_s, 123.0);

        let a = tel.attitude.unwrap();
        assert!((a.time_boot_s - (enc.config.boot_offset_s + s.t_s)).abs() <= 0.5e-3 + 1e-9);
        let imu_t = enc.config.boot_offset_s + s.t_s;
        assert!((a.euler.roll_rad - s.euler.roll_rad).abs() < 1e-6);
        assert!((a.euler.pitch_rad - s.euler.pitch_rad).abs() < 1e-6);
        assert!(angle_diff(a.euler.yaw_rad, s.euler.yaw_rad).abs() < 1e-6);
        assert!((a.omega_body_radps - s.omega_body_radps).norm() < 1e-6);

        let h = tel.air_data.unwrap();
        let eas = eas_from_qbar_mps(s.qbar_pa);
        assert!((h.airspeed_eas_mps - eas).abs() < 1e-4);
        assert!(
            (h.airspeed_tas_mps - s.airspeed_mps).abs() < 1e-3,
            "TAS {} vs {}",
            h.airspeed_tas_mps,
            s.airspeed_mps
        );
        let gs = s.velocity_ned_mps.x.hypot(s.velocity_ned_mps.y);
        assert!((h.groundspeed_mps - gs).abs() < 1e-4);
        assert!(angle_diff(h.heading_rad, s.euler.yaw_rad).abs() <= 0.5f64.to_radians() + 1e-9);
        assert!((h.throttle - s.actuators.throttle).abs() <= 0.005 + 1e-12);
        assert!((h.alt_amsl_m - (enc.config.origin.alt_amsl_m + s.height_m)).abs() < 1e-3);
        assert!((h.climb_rate_mps - s.vertical_speed_mps).abs() < 1e-5);

        let g = tel.global_position.unwrap();
        let dp = g.position_ned_m - s.position_ned_m;
        // 1e-7° is 1.11 cm of latitude, 0.85 cm of longitude at 40°: half of each, rounding.
        assert!(dp.x.abs() < 0.006 && dp.y.abs() < 0.005, "{dp:?}");
        assert!(dp.z.abs() <= 0.5e-3 + 1e-9);
        assert!((g.height_m - s.height_m).abs() <= 0.5e-3 + 1e-9);
        assert!((g.velocity_ned_mps - s.velocity_ned_mps).abs().max() <= 0.005 + 1e-9);
        let hdg = g.heading_rad.unwrap();
        assert!(angle_diff(hdg, s.euler.yaw_rad).abs() <= 0.005f64.to_radians() + 1e-9);

        let l = tel.local_position.unwrap();
        let tol = 1e-7 * s.position_ned_m.abs().max() + 1e-6;
        assert!((l.position_ned_m - s.position_ned_m).abs().max() < tol);
        assert!((l.velocity_ned_mps - s.velocity_ned_mps).abs().max() < 1e-4);

        let imu = tel.imu.unwrap();
        assert!((imu.time_s - imu_t).abs() <= 0.5e-6 + 1e-9);
        assert!((tel.aoa_ssa.unwrap().time_s - imu_t).abs() <= 0.5e-6 + 1e-9);
        assert!((imu.omega_body_radps.unwrap() - s.omega_body_radps).norm() < 1e-6);
        assert!((imu.specific_force_body_mps2.unwrap() - f_est).norm() < 1e-4);
        assert!(imu.mag_body_gauss.is_none());
        let atm = atmosphere::isa(enc.config.origin.alt_amsl_m + s.height_m);
        assert!((imu.abs_pressure_pa.unwrap() - atm.pressure_pa).abs() < 0.05);
        assert!((imu.temperature_k.unwrap() - atm.temperature_k).abs() < 1e-4);
        let qc = impact_pressure_pa(atm.pressure_pa, s.mach);
        assert!((imu.diff_pressure_pa.unwrap() - qc).abs() < 1e-3);
        assert!(qc > s.qbar_pa && qc < 1.02 * s.qbar_pa, "q_c ≈ q̄ at M 0.2");

        let aoa = tel.aoa_ssa.unwrap();
        assert!((aoa.alpha_rad - s.alpha_rad).abs() < 1e-6);
        assert!((aoa.beta_rad - s.beta_rad).abs() < 1e-6);

        let w = tel.wind.unwrap();
        assert!(
            (w.wind_ned_mps - s.wind_ned_mps).abs().max() < 1e-5,
            "{:?} vs {:?}",
            w.wind_ned_mps,
            s.wind_ned_mps
        );

        let st = tel.sys_status.unwrap();
        assert!(st.enabled_healthy());
        assert_eq!(st.battery_voltage_v, None);
        assert_eq!(st.battery_remaining, None);
    }

    #[test]
    fn snapshot_messages_telemetry_round_trip() {
        let snaps = snapshots(&[0.0, 5.0, 12.0, 17.5, 22.0]);
        let mut enc = TelemetryEncoder::new(EncoderConfig::new(origin()));
        for s in &snaps {
            check_round_trip(s, &mut enc);
        }
        // The encounter really has wind and motion in it.
        assert!(snaps.iter().any(|s| s.wind_ned_mps.z > 1.0));
        // Other headings, attitudes, a field elevation and a far-away origin.
        let mut enc = TelemetryEncoder::new(EncoderConfig {
            origin: GeoOrigin::new(-33.95, 151.18, 6.0).unwrap(),
            boot_offset_s: 3600.0,
            ..EncoderConfig::new(origin())
        });
        for (k, yaw_deg) in [0.0f64, 89.6, 179.9, -179.9, -90.4, 250.0]
            .into_iter()
            .enumerate()
        {
            let mut s = snaps[k % snaps.len()];
            s.euler.yaw_rad = yaw_deg.to_radians();
            s.euler.roll_rad = (k as f64 * 17.0 - 40.0).to_radians();
            s.wind_ned_mps = Vector3::new(-3.0 + k as f64, 7.0 - 2.0 * k as f64, 4.0);
            s.position_ned_m = Vector3::new(-9_000.0 + 3_000.0 * k as f64, 150.0, -480.0);
            s.height_m = 480.0;
            // The simulated atmosphere sits at the origin's elevation: keep q̄ consistent.
            let atm = atmosphere::isa(6.0 + 480.0);
            s.qbar_pa = 0.5 * atm.density_kgpm3 * s.airspeed_mps.powi(2);
            s.mach = s.airspeed_mps / atm.speed_of_sound_mps;
            check_round_trip(&s, &mut enc);
        }
    }

    #[test]
    fn heartbeat_is_explicit_arduplane() {
        let s = snapshots(&[0.0])[0];
        let cfg = EncoderConfig::new(origin());
        let hb = heartbeat(&s, &cfg);
        assert_eq!(hb.custom_mode, 15);
        assert_eq!(
            hb.base_mode.bits(),
            0xD9,
            "custom|guided|stabilize|manual-input|armed"
        );
        assert_eq!(hb.system_status, MavState::MAV_STATE_ACTIVE);
        assert_eq!(hb.mavlink_version, 3);
        // The generated Default would say ARMED with nothing else.
        assert_ne!(hb.base_mode, HEARTBEAT_DATA::default().base_mode);
        let p = |m, a| plane_base_mode(m, a).bits();
        assert_eq!(p(PlaneMode::PLANE_MODE_MANUAL, false), 0x41);
        assert_eq!(p(PlaneMode::PLANE_MODE_FLY_BY_WIRE_A, true), 0xD1);
        assert_eq!(p(PlaneMode::PLANE_MODE_AUTO, false), 0x59);
        assert_eq!(p(PlaneMode::PLANE_MODE_INITIALIZING, true), 0x01);
        for (outcome, state) in [
            (Outcome::Stalled, MavState::MAV_STATE_CRITICAL),
            (Outcome::Crashed, MavState::MAV_STATE_EMERGENCY),
            (Outcome::Diverged, MavState::MAV_STATE_EMERGENCY),
        ] {
            let mut s2 = s;
            s2.outcome = outcome;
            assert_eq!(heartbeat(&s2, &cfg).system_status, state);
        }
        for n in 0..40 {
            if let Some(m) = num_like::plane_mode_from_u32(n) {
                assert_eq!(m as u32, n);
            }
        }
        assert_eq!(num_like::plane_mode_from_u32(9), None);
    }

    #[test]
    fn sys_status_sets_every_bitflag_field() {
        let s = snapshots(&[0.0])[0];
        let m = sys_status(&s);
        assert_eq!(m.onboard_control_sensors_present, sensors_present());
        assert_ne!(
            m.onboard_control_sensors_present,
            SYS_STATUS_DATA::default().onboard_control_sensors_present
        );
        let mut d = s;
        d.outcome = Outcome::Diverged;
        assert!(sys_status(&d).onboard_control_sensors_health.is_empty());
    }

    #[test]
    fn wind_direction_is_where_it_comes_from() {
        let mut s = snapshots(&[0.0])[0];
        let cases = [
            (Vector3::new(-10.0, 0.0, 0.0), 0.0), // from the north, blowing south
            (Vector3::new(0.0, -10.0, 0.0), 90.0), // from the east
            (Vector3::new(10.0, 0.0, 5.0), 180.0), // from the south, downburst
            (Vector3::new(0.0, 10.0, -2.0), 270.0), // from the west, updraft
        ];
        for (w, from_deg) in cases {
            s.wind_ned_mps = w;
            let m = wind(&s).unwrap();
            assert!(
                (f64::from(m.direction) - from_deg).abs() < 1e-4,
                "{w:?}: {m:?}"
            );
            assert!((f64::from(m.speed) - 10.0).abs() < 1e-6);
            assert_eq!(f64::from(m.speed_z), w.z, "down positive");
        }
        // ArduPlane's negative directions are accepted and wrapped.
        let mut tel = Telemetry::new(origin());
        let m = MavMessage::WIND(WIND_DATA {
            direction: -90.0,
            speed: 5.0,
            speed_z: 0.0,
        });
        assert_eq!(tel.update(&m, 0.0), UpdateOutcome::Accepted);
        let w = tel.wind.unwrap();
        assert!((w.from_direction_rad - 1.5 * PI_).abs() < 1e-9);
        assert!((w.wind_ned_mps - Vector3::new(0.0, 5.0, 0.0)).norm() < 1e-9);
    }

    #[test]
    fn geodesy_inverts_and_scales() {
        let o = GeoOrigin::new(45.0, 7.0, 0.0).unwrap();
        let p = Vector3::new(1000.0, -2500.0, -300.0);
        let g = o.geodetic_of(&p);
        assert!((o.ned_of(g.lat_deg, g.lon_deg, g.alt_amsl_m) - p).norm() < 1e-6);
        assert!((g.alt_amsl_m - 300.0).abs() < 1e-12);
        // Meridian radius at 45°: 6 367 381.8 m, so 1 km north is 0.0089983°.
        assert!(((g.lat_deg - 45.0) - 0.008_998_3).abs() < 1e-7);
        // Prime vertical 6 388 838.3 m · cos 45°: 2.5 km west is 0.0317070°.
        assert!(((g.lon_deg - 7.0) + 0.031_707_0).abs() < 1e-7);
        // Across the antimeridian.
        let o = GeoOrigin::new(0.0, 179.999, 0.0).unwrap();
        let g = o.geodetic_of(&Vector3::new(0.0, 500.0, 0.0));
        assert!(g.lon_deg < -179.99);
        assert!((o.ned_of(g.lat_deg, g.lon_deg, 0.0).y - 500.0).abs() < 1e-6);
        for bad in [
            GeoOrigin::new(f64::NAN, 0.0, 0.0),
            GeoOrigin::new(89.0, 0.0, 0.0),
            GeoOrigin::new(0.0, 181.0, 0.0),
            GeoOrigin::new(0.0, 0.0, 1e5),
        ] {
            assert!(bad.is_err());
        }
    }

    #[test]
    fn specific_force_estimate() {
        // Steady trimmed flight in still air: the accelerometer reads gravity only,
        // (g sin θ, 0, −g cos θ) in body axes, both on the first sample and later.
        let sc = scenario::load("calm").unwrap();
        let mut wind = sc.wind_field(None);
        let mut sim = sc.simulator(&wind);
        let c = sim.commands;
        let mut enc = TelemetryEncoder::new(EncoderConfig::new(origin()));
        let g = units::G0_MPS2;
        for k in 0..=100 {
            let s = sim.snapshot(&wind);
            let f = enc.observe(&s);
            let th = s.euler.pitch_rad;
            let expect = Vector3::new(g * th.sin(), 0.0, -g * th.cos());
            assert!((f - expect).norm() < 0.05, "step {k}: {f:?} vs {expect:?}");
            for _ in 0..10 {
                sim.step(&c, &mut wind);
            }
        }
        // A known acceleration: 2 m/s² north at zero attitude reads (2, 0, −g).
        let mut s = sim.snapshot(&wind);
        s.euler = frames::Euler {
            roll_rad: 0.0,
            pitch_rad: 0.0,
            yaw_rad: 0.0,
        };
        let mut enc = TelemetryEncoder::new(EncoderConfig::new(origin()));
        enc.observe(&s);
        let mut s2 = s;
        s2.t_s += 0.1;
        s2.velocity_ned_mps.x += 0.2;
        let f = enc.observe(&s2);
        assert!((f - Vector3::new(2.0, 0.0, -g)).norm() < 1e-9, "{f:?}");
        // A time jump resets the difference.
        let mut s3 = s2;
        s3.t_s += 5.0;
        s3.velocity_ned_mps.x += 50.0;
        assert!((enc.observe(&s3) - Vector3::new(0.0, 0.0, -g)).norm() < 1e-9);
    }

    #[test]
    fn non_finite_snapshot_produces_no_misleading_messages() {
        let mut s = snapshots(&[0.0])[0];
        s.position_ned_m.x = f64::NAN;
        s.euler.roll_rad = f64::INFINITY;
        let mut enc = TelemetryEncoder::new(EncoderConfig::new(origin()));
        let msgs = enc.encode_all(&s);
        let names: Vec<_> = msgs.iter().map(message_name).collect();
        assert!(names.contains(&"HEARTBEAT"));
        assert!(!names.contains(&"GLOBAL_POSITION_INT"));
        assert!(!names.contains(&"LOCAL_POSITION_NED"));
        assert!(!names.contains(&"ATTITUDE"));
        assert!(
            !names.contains(&"HIGHRES_IMU"),
            "the attitude feeds the specific force"
        );
        assert_eq!(enc.skipped_non_finite, 9 - msgs.len() as u64);
        // Negative time since boot cannot be encoded either.
        let mut s = snapshots(&[0.0])[0];
        s.t_s = -1.0;
        assert!(attitude(&s, &EncoderConfig::new(origin())).is_none());
    }

    #[test]
    fn telemetry_rejects_and_counts_bad_values() {
        let s = snapshots(&[5.0])[0];
        let mut enc = TelemetryEncoder::new(EncoderConfig::new(origin()));
        let good = enc.encode_all(&s);
        let mut tel = Telemetry::new(origin());
        feed(&mut tel, &good, 1.0);
        let before = tel.clone();

        let att = |f: &dyn Fn(&mut ATTITUDE_DATA)| {
            let mut a = attitude(&s, &enc.config).unwrap();
            f(&mut a);
            MavMessage::ATTITUDE(a)
        };
        let cases: Vec<(MavMessage, RejectionKind, &str)> = vec![
            (
                att(&|a| a.roll = f32::NAN),
                RejectionKind::NonFinite,
                "roll",
            ),
            (
                att(&|a| a.yawspeed = f32::INFINITY),
                RejectionKind::NonFinite,
                "yawspeed",
            ),
            (att(&|a| a.pitch = 2.0), RejectionKind::OutOfRange, "pitch"),
            (
                att(&|a| a.rollspeed = -100.0),
                RejectionKind::OutOfRange,
                "rollspeed",
            ),
            (
                MavMessage::VFR_HUD(VFR_HUD_DATA {
                    throttle: 150,
                    ..vfr_hud(&s, &enc.config).unwrap()
                }),
                RejectionKind::OutOfRange,
                "throttle",
            ),
            (
                MavMessage::VFR_HUD(VFR_HUD_DATA {
                    airspeed: -1.0,
                    ..vfr_hud(&s, &enc.config).unwrap()
                }),
                RejectionKind::OutOfRange,
                "airspeed",
            ),
            (
                MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
                    lat: 950_000_000,
                    ..global_position_int(&s, &enc.config).unwrap()
                }),
                RejectionKind::OutOfRange,
                "lat",
            ),
            (
                MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
                    hdg: 40_000,
                    ..global_position_int(&s, &enc.config).unwrap()
                }),
                RejectionKind::OutOfRange,
                "hdg",
            ),
            (
                MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                    vz: f32::NAN,
                    ..local_position_ned(&s, &enc.config).unwrap()
                }),
                RejectionKind::NonFinite,
                "vz",
            ),
            (
                MavMessage::HIGHRES_IMU(HIGHRES_IMU_DATA {
                    zacc: 1e6,
                    ..highres_imu(&s, &enc.config, &Vector3::zeros()).unwrap()
                }),
                RejectionKind::OutOfRange,
                "zacc",
            ),
            (
                MavMessage::AOA_SSA(AOA_SSA_DATA {
                    AOA: f32::NAN,
                    ..aoa_ssa(&s, &enc.config).unwrap()
                }),
                RejectionKind::NonFinite,
                "AOA",
            ),
            (
                MavMessage::WIND(WIND_DATA {
                    direction: 0.0,
                    speed: -3.0,
                    speed_z: 0.0,
                }),
                RejectionKind::OutOfRange,
                "speed",
            ),
            (
                MavMessage::SYS_STATUS(SYS_STATUS_DATA {
                    battery_remaining: 120,
                    ..sys_status(&s)
                }),
                RejectionKind::OutOfRange,
                "battery_remaining",
            ),
        ];
        let n = cases.len() as u64;
        let mut nf = 0;
        for (m, kind, field) in &cases {
            match tel.update(m, 2.0) {
                UpdateOutcome::Rejected(r) => {
                    assert_eq!((r.kind, r.field), (*kind, *field), "{m:?}");
                    nf += u64::from(*kind == RejectionKind::NonFinite);
                }
                other => panic!("{m:?} gave {other:?}"),
            }
        }
        assert_eq!(tel.counters.non_finite, nf);
        assert_eq!(tel.counters.out_of_range, n - nf);
        // Nothing changed: every sample is still the good one.
        assert_eq!(tel.attitude, before.attitude);
        assert_eq!(tel.air_data, before.air_data);
        assert_eq!(tel.global_position, before.global_position);
        assert_eq!(tel.local_position, before.local_position);
        assert_eq!(tel.imu, before.imu);
        assert_eq!(tel.wind, before.wind);
        assert_eq!(tel.sys_status, before.sys_status);
        // A non-finite receive time, and an unrelated message.
        assert!(matches!(
            tel.update(&good[2], f64::NAN),
            UpdateOutcome::Rejected(Rejection {
                kind: RejectionKind::NonFinite,
                ..
            })
        ));
        let text = MavMessage::STATUSTEXT(STATUSTEXT_DATA {
            severity: MavSeverity::MAV_SEVERITY_INFO,
            text: "hello".into(),
            id: 0,
            chunk_seq: 0,
        });
        assert_eq!(tel.update(&text, 3.0), UpdateOutcome::Ignored);
        assert_eq!(tel.counters.ignored, 1);
        // Unflagged HIGHRES_IMU fields may be anything (PX4 sends NaN): not read.
        let mut imu = highres_imu(&s, &enc.config, &Vector3::zeros()).unwrap();
        imu.xmag = f32::NAN;
        imu.temperature = f32::NAN;
        imu.fields_updated =
            IMU_FIELDS_SENT - HighresImuUpdatedFlags::HIGHRES_IMU_UPDATED_TEMPERATURE;
        assert_eq!(
            tel.update(&MavMessage::HIGHRES_IMU(imu), 4.0),
            UpdateOutcome::Accepted
        );
        assert_eq!(tel.imu.unwrap().temperature_k, None);
        // hdg 65535 is "unknown".
        let gp = GLOBAL_POSITION_INT_DATA {
            hdg: HDG_UNKNOWN,
            ..global_position_int(&s, &enc.config).unwrap()
        };
        assert_eq!(
            tel.update(&MavMessage::GLOBAL_POSITION_INT(gp), 5.0),
            UpdateOutcome::Accepted
        );
        assert_eq!(tel.global_position.unwrap().heading_rad, None);
    }
}

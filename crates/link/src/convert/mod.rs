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

mod decode;
mod encode;
mod geo;
pub use decode::*;
pub use encode::*;
pub use geo::*;
#[cfg(test)]
mod tests;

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

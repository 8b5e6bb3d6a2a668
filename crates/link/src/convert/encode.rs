//! SI state → the messages a fixed-wing ArduPilot-style autopilot streams (MAVLink's scaled units exist only here and in `decode`).

use super::*;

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
            // On the runway, intact: MAVLink's "grounded and on standby".
            Outcome::Landed => MavState::MAV_STATE_STANDBY,
            Outcome::Stalled => MavState::MAV_STATE_CRITICAL,
            Outcome::Crashed | Outcome::Diverged => MavState::MAV_STATE_EMERGENCY,
        },
        mavlink_version: MAVLINK_VERSION,
    }
}

pub(super) fn all_finite(values: &[f64]) -> bool {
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

pub(super) fn heading_deg_0_360(yaw_rad: f64) -> f64 {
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

pub(super) fn sat_i16(x: f64) -> i16 {
    x.round().clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16
}

pub(super) fn sat_i32(x: f64) -> i32 {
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

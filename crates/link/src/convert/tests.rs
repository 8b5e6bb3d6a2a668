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
    imu.fields_updated = IMU_FIELDS_SENT - HighresImuUpdatedFlags::HIGHRES_IMU_UPDATED_TEMPERATURE;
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

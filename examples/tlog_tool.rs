//! Write and read `.tlog` files with shearguard's MAVLink layer, printing JSON lines; used by
//! `tests/oracles/tlog_oracle.py` to check interoperability with pymavlink.
//!
//! ```sh
//! cargo run --release --example tlog_tool -- write out.tlog [--scenario paper-severe] \
//!     [--duration-s 3] [--rate-hz 10] [--t0-us 1767225600000000]
//! cargo run --release --example tlog_tool -- read in.tlog [--origin LAT,LON,ALT]
//! ```
//!
//! `write` flies the scenario stick-fixed and logs every telemetry message of the simulated
//! autopilot (1/1) at each tick, MAVLink 2, plus one MAVLink 1 HEARTBEAT at the start and one
//! signed STATUSTEXT from the companion (1/191, key bytes 0..32, link id 1) at the end; it prints
//! one JSON line per record written. `read` prints one JSON line per record or bad region, then
//! a summary with the reader's counts and the SI telemetry assembled from the records of 1/1.
//! Field names and values in `fields` are MAVLink's (wire units; enums and bitflags as numbers).

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use mavlink::dialects::ardupilotmega::{MavMessage, MavSeverity, STATUSTEXT_DATA};
use mavlink::{MavHeader, MavlinkVersion, Message, SigningConfig, SigningData};
use serde_json::{Value, json};
use shearguard::link::convert::{EncoderConfig, GeoOrigin, Telemetry, TelemetryEncoder};
use shearguard::link::tlog::{TlogItem, TlogReader, TlogWriter};
use shearguard::link::{COMPANION_COMPONENT_ID, vehicle_header};
use std::path::{Path, PathBuf};

/// The signing key of the STATUSTEXT record: bytes 0, 1, …, 31.
const KEY: [u8; 32] = {
    let mut k = [0u8; 32];
    let mut i = 0;
    while i < 32 {
        k[i] = i as u8;
        i += 1;
    }
    k
};

#[derive(Parser)]
#[command(about = "Write/read .tlog files with shearguard (JSON lines out)")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Fly a scenario and log its telemetry.
    Write {
        out: PathBuf,
        #[arg(long, default_value = "paper-severe")]
        scenario: String,
        #[arg(long, default_value_t = 3.0)]
        duration_s: f64,
        #[arg(long, default_value_t = 10.0)]
        rate_hz: f64,
        /// Record timestamp of simulation time 0, µs since the Unix epoch.
        #[arg(long, default_value_t = 1_767_225_600_000_000)]
        t0_us: u64,
        /// Geodetic origin LAT,LON (deg); the altitude is the scenario's field elevation.
        #[arg(long, default_value = "39.85,-104.67")]
        origin: String,
    },
    /// Read a log.
    Read {
        input: PathBuf,
        /// Geodetic origin LAT,LON,ALT (deg, deg, m AMSL) for GLOBAL_POSITION_INT → NED.
        #[arg(long, default_value = "39.85,-104.67,0")]
        origin: String,
    },
}

fn parse_floats(s: &str, n: usize) -> Result<Vec<f64>> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("--origin {s:?}"))?;
    if v.len() != n {
        bail!("--origin {s:?}: expected {n} comma-separated numbers");
    }
    Ok(v)
}

/// An f32 field exactly; JSON has no NaN or infinity, so those are the strings "NaN",
/// "Infinity" and "-Infinity".
fn f(x: f32) -> Value {
    if x.is_finite() {
        json!(f64::from(x))
    } else if x.is_nan() {
        json!("NaN")
    } else if x > 0.0 {
        json!("Infinity")
    } else {
        json!("-Infinity")
    }
}

/// MAVLink field names and wire values of the messages this project uses.
fn fields(msg: &MavMessage) -> Option<Value> {
    Some(match msg {
        MavMessage::HEARTBEAT(m) => json!({
            "type": m.mavtype as u32, "autopilot": m.autopilot as u32,
            "base_mode": m.base_mode.bits(), "custom_mode": m.custom_mode,
            "system_status": m.system_status as u32, "mavlink_version": m.mavlink_version,
        }),
        MavMessage::SYS_STATUS(m) => json!({
            "onboard_control_sensors_present": m.onboard_control_sensors_present.bits(),
            "onboard_control_sensors_enabled": m.onboard_control_sensors_enabled.bits(),
            "onboard_control_sensors_health": m.onboard_control_sensors_health.bits(),
            "load": m.load, "voltage_battery": m.voltage_battery,
            "current_battery": m.current_battery, "battery_remaining": m.battery_remaining,
            "drop_rate_comm": m.drop_rate_comm, "errors_comm": m.errors_comm,
            "errors_count1": m.errors_count1, "errors_count2": m.errors_count2,
            "errors_count3": m.errors_count3, "errors_count4": m.errors_count4,
            "onboard_control_sensors_present_extended": m.onboard_control_sensors_present_extended.bits(),
            "onboard_control_sensors_enabled_extended": m.onboard_control_sensors_enabled_extended.bits(),
            "onboard_control_sensors_health_extended": m.onboard_control_sensors_health_extended.bits(),
        }),
        MavMessage::ATTITUDE(m) => json!({
            "time_boot_ms": m.time_boot_ms, "roll": f(m.roll), "pitch": f(m.pitch),
            "yaw": f(m.yaw), "rollspeed": f(m.rollspeed), "pitchspeed": f(m.pitchspeed),
            "yawspeed": f(m.yawspeed),
        }),
        MavMessage::GLOBAL_POSITION_INT(m) => json!({
            "time_boot_ms": m.time_boot_ms, "lat": m.lat, "lon": m.lon, "alt": m.alt,
            "relative_alt": m.relative_alt, "vx": m.vx, "vy": m.vy, "vz": m.vz, "hdg": m.hdg,
        }),
        MavMessage::LOCAL_POSITION_NED(m) => json!({
            "time_boot_ms": m.time_boot_ms, "x": f(m.x), "y": f(m.y), "z": f(m.z),
            "vx": f(m.vx), "vy": f(m.vy), "vz": f(m.vz),
        }),
        MavMessage::VFR_HUD(m) => json!({
            "airspeed": f(m.airspeed), "groundspeed": f(m.groundspeed), "heading": m.heading,
            "throttle": m.throttle, "alt": f(m.alt), "climb": f(m.climb),
        }),
        MavMessage::HIGHRES_IMU(m) => json!({
            "time_usec": m.time_usec, "xacc": f(m.xacc), "yacc": f(m.yacc), "zacc": f(m.zacc),
            "xgyro": f(m.xgyro), "ygyro": f(m.ygyro), "zgyro": f(m.zgyro),
            "xmag": f(m.xmag), "ymag": f(m.ymag), "zmag": f(m.zmag),
            "abs_pressure": f(m.abs_pressure), "diff_pressure": f(m.diff_pressure),
            "pressure_alt": f(m.pressure_alt), "temperature": f(m.temperature),
            "fields_updated": m.fields_updated.bits(), "id": m.id,
        }),
        MavMessage::AOA_SSA(m) => json!({
            "time_usec": m.time_usec, "AOA": f(m.AOA), "SSA": f(m.SSA),
        }),
        MavMessage::WIND(m) => json!({
            "direction": f(m.direction), "speed": f(m.speed), "speed_z": f(m.speed_z),
        }),
        MavMessage::STATUSTEXT(m) => json!({
            "severity": m.severity as u32, "text": m.text.to_str().unwrap_or(""),
            "id": m.id, "chunk_seq": m.chunk_seq,
        }),
        _ => return None,
    })
}

/// One JSON line on stdout (an error, not a panic, when stdout is closed).
fn print_line(v: &Value) -> Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    writeln!(out, "{v}").context("writing to stdout")
}

fn version_number(v: MavlinkVersion) -> u8 {
    match v {
        MavlinkVersion::V1 => 1,
        MavlinkVersion::V2 => 2,
    }
}

fn write(
    out: &Path,
    scenario: &str,
    duration_s: f64,
    rate_hz: f64,
    t0_us: u64,
    origin: &str,
) -> Result<()> {
    if !(duration_s.is_finite() && duration_s >= 0.0 && rate_hz.is_finite() && rate_hz > 0.0) {
        bail!("--duration-s must be ≥ 0 and --rate-hz > 0");
    }
    let sc = shearguard::scenario::load(scenario)?;
    let ll = parse_floats(origin, 2)?;
    let origin = GeoOrigin::new(ll[0], ll[1], sc.sim.field_elevation_m)?;
    let mut wind = sc.wind_field(None);
    let mut sim = sc.simulator(&wind);
    let commands = sim.commands;
    let mut enc = TelemetryEncoder::new(EncoderConfig::new(origin));
    let mut w = TlogWriter::create(out)?;
    let mut seq: u8 = 0;
    let emit = |w: &mut TlogWriter<_>,
                t_us: u64,
                header: MavHeader,
                msg: &MavMessage,
                version: MavlinkVersion,
                signing: Option<&SigningData>|
     -> Result<()> {
        w.set_version(version);
        match signing {
            Some(s) => w.write_message_signed(t_us, header, msg, s)?,
            None => w.write_message(t_us, header, msg)?,
        };
        let line = json!({
            "t_us": t_us, "msg": msg.message_name(), "id": msg.message_id(),
            "sysid": header.system_id, "compid": header.component_id, "seq": header.sequence,
            "version": version_number(version), "signed": signing.is_some(),
            "fields": fields(msg),
        });
        print_line(&line)
    };
    let steps_per_tick = ((1.0 / rate_hz) / sim.config.dt_s).round().max(1.0) as u64;
    let ticks = (duration_s * rate_hz).floor() as u64;
    for tick in 0..=ticks {
        let snap = sim.snapshot(&wind);
        let t_us = t0_us + (snap.t_s * 1e6).round() as u64;
        let msgs = enc.encode_all(&snap);
        for (k, msg) in msgs.iter().enumerate() {
            let version = if tick == 0 && k == 0 {
                MavlinkVersion::V1
            } else {
                MavlinkVersion::V2
            };
            emit(&mut w, t_us, vehicle_header(seq), msg, version, None)?;
            seq = seq.wrapping_add(1);
        }
        if tick < ticks {
            for _ in 0..steps_per_tick {
                sim.step(&commands, &mut wind);
            }
        }
    }
    let signing = SigningData::from_config(SigningConfig::new(KEY, 1, true, false));
    let text = MavMessage::STATUSTEXT(STATUSTEXT_DATA {
        severity: MavSeverity::MAV_SEVERITY_CRITICAL,
        text: "WINDSHEAR ESCAPE: MAX THRUST, PITCH 15".into(),
        id: 0,
        chunk_seq: 0,
    });
    let header = MavHeader {
        system_id: 1,
        component_id: COMPANION_COMPONENT_ID,
        sequence: 0,
    };
    let t_us = t0_us + (sim.t_s * 1e6).round() as u64 + 1;
    emit(
        &mut w,
        t_us,
        header,
        &text,
        MavlinkVersion::V2,
        Some(&signing),
    )?;
    w.flush()?;
    Ok(())
}

fn v3(v: &nalgebra::Vector3<f64>) -> Value {
    json!([v.x, v.y, v.z])
}

fn telemetry_json(t: &Telemetry) -> Value {
    json!({
        "accepted": t.counters.accepted, "non_finite": t.counters.non_finite,
        "out_of_range": t.counters.out_of_range, "ignored": t.counters.ignored,
        "heartbeat": t.heartbeat.map(|h| json!({
            "armed": h.armed(), "custom_mode": h.custom_mode,
            "plane_mode": h.plane_mode().map(|m| m as u32),
        })),
        "attitude": t.attitude.map(|a| json!({
            "time_boot_s": a.time_boot_s, "roll_rad": a.euler.roll_rad,
            "pitch_rad": a.euler.pitch_rad, "yaw_rad": a.euler.yaw_rad,
            "omega_body_radps": v3(&a.omega_body_radps),
        })),
        "air_data": t.air_data.map(|a| json!({
            "airspeed_eas_mps": a.airspeed_eas_mps, "airspeed_tas_mps": a.airspeed_tas_mps,
            "groundspeed_mps": a.groundspeed_mps, "heading_rad": a.heading_rad,
            "throttle": a.throttle, "alt_amsl_m": a.alt_amsl_m, "climb_rate_mps": a.climb_rate_mps,
        })),
        "global_position": t.global_position.map(|g| json!({
            "lat_deg": g.lat_deg, "lon_deg": g.lon_deg, "alt_amsl_m": g.alt_amsl_m,
            "height_m": g.height_m, "position_ned_m": v3(&g.position_ned_m),
            "velocity_ned_mps": v3(&g.velocity_ned_mps), "heading_rad": g.heading_rad,
        })),
        "local_position": t.local_position.map(|l| json!({
            "position_ned_m": v3(&l.position_ned_m), "velocity_ned_mps": v3(&l.velocity_ned_mps),
        })),
        "imu": t.imu.map(|i| json!({
            "specific_force_body_mps2": i.specific_force_body_mps2.map(|v| v3(&v)),
            "omega_body_radps": i.omega_body_radps.map(|v| v3(&v)),
            "abs_pressure_pa": i.abs_pressure_pa, "diff_pressure_pa": i.diff_pressure_pa,
            "temperature_k": i.temperature_k,
        })),
        "aoa_ssa": t.aoa_ssa.map(|a| json!({"alpha_rad": a.alpha_rad, "beta_rad": a.beta_rad})),
        "wind": t.wind.map(|w| json!({
            "wind_ned_mps": v3(&w.wind_ned_mps), "from_direction_rad": w.from_direction_rad,
        })),
        "sys_status": t.sys_status.map(|s| json!({
            "enabled_healthy": s.enabled_healthy(), "battery_voltage_v": s.battery_voltage_v,
        })),
    })
}

fn read(input: &Path, origin: &str) -> Result<()> {
    let o = parse_floats(origin, 3)?;
    let mut telemetry = Telemetry::new(GeoOrigin::new(o[0], o[1], o[2])?);
    let mut reader = TlogReader::open(input)?;
    for item in reader.by_ref() {
        let line = match item? {
            TlogItem::Record(r) => {
                let h = r.frame.header;
                if h.system_id == 1 && h.component_id == 1 {
                    telemetry.update(&r.frame.message, r.timestamp_s());
                }
                json!({
                    "kind": "record", "offset": r.offset, "t_us": r.timestamp_us,
                    "link": r.link(), "msg": r.frame.message.message_name(),
                    "id": r.frame.message_id, "sysid": h.system_id, "compid": h.component_id,
                    "seq": h.sequence, "version": version_number(r.frame.version),
                    "signed": r.frame.signature.is_some(),
                    "link_id": r.frame.signature.map(|s| s.link_id),
                    "fields": fields(&r.frame.message),
                })
            }
            TlogItem::Bad(b) => json!({
                "kind": "bad", "offset": b.offset, "len": b.len, "t_us": b.timestamp_us,
                "error": b.kind.name(), "detail": format!("{:?}", b.kind),
            }),
        };
        print_line(&line)?;
    }
    let s = reader.stats();
    print_line(&json!({
            "kind": "summary", "records": s.records, "bad": s.bad(), "garbage": s.garbage,
            "crc_errors": s.crc_errors, "unsupported_flags": s.unsupported_flags,
            "truncated": s.truncated, "unknown_messages": s.unknown_messages,
            "decode_errors": s.decode_errors, "skipped_bytes": s.skipped_bytes,
            "telemetry": telemetry_json(&telemetry),
    }))
}

fn main() {
    let cli = Cli::parse();
    let result = match &cli.cmd {
        Cmd::Write {
            out,
            scenario,
            duration_s,
            rate_hz,
            t0_us,
            origin,
        } => write(out, scenario, *duration_s, *rate_hz, *t0_us, origin),
        Cmd::Read { input, origin } => read(input, origin),
    };
    if let Err(e) = result {
        eprintln!("tlog_tool: {e:#}");
        std::process::exit(2);
    }
}

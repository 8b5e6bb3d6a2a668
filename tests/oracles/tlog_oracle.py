#!/usr/bin/env python3
"""pymavlink against shearguard's MAVLink telemetry and `.tlog` files (`tlog_tool`), both directions.

Independent pymavlink oracle for shearguard's MAVLink telemetry and `.tlog` files.

Drives the Rust side through the example binary `tlog_tool` (built here with
`cargo build --release --example tlog_tool`, a no-op when up to date) and checks it against
pymavlink, which shares no code with the Rust crate:

(a) shearguard writes a tlog (the `paper-severe` scenario flown stick-fixed, every telemetry
    message of the simulated autopilot 1/1 at 10 Hz, one MAVLink 1 HEARTBEAT, one signed
    STATUSTEXT from the companion 1/191). pymavlink (`mavutil.mavlink_connection(path)`, a
    `mavlogfile`) must read every record with no BAD_DATA, in order, with the same message
    types, ids, sender, sequence, wire version, timestamps (`_timestamp`, `_link`) and field
    values (bit-exact: f32 on both sides) that shearguard printed; HEARTBEAT must decode as an
    armed ArduPilot fixed wing in GUIDED (`mavutil.mode_string_v10`); the signature must verify
    (SHA-256 over the frame, and pymavlink's own `check_signature`).
(b) pymavlink writes a tlog (MAVLink 2 and 1 frames, a signed frame, a MAVProxy link-3
    timestamp, a NaN value) with injected garbage, a CRC-corrupted record and a truncated last
    record. shearguard must read every good record with pymavlink's field values, count exactly
    one garbage region, one CRC error and one truncation with the right byte counts, and its SI
    telemetry must match values computed here independently (ISA TAS from EAS, WGS-84 tangent
    plane NED from lat/lon, wind vector from "direction the wind comes from", deg -> rad).

Usage: tlog_oracle.py [--tool PATH] (default: $TLOG_TOOL or target/release/examples/tlog_tool).
Exit status 0 when every check passes, 1 on any failure (each one listed), 2 on a setup error.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import struct
import subprocess
import time
from pathlib import Path

import oracle_common as oc  # first: it chooses MAVLink 2 (shared/reference/mavlink.md §7.2)
from oracle_common import Report, mavutil
from pymavlink.dialects.v10 import ardupilotmega as mav1  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mav2  # noqa: E402

T0_US = 1_767_225_600_000_000          # 2026-01-01T00:00:00Z, the tool's default
ORIGIN = (39.85, -104.67, 0.0)         # lat, lon (deg), alt (m AMSL)
KEY = bytes(range(32))                 # tlog_tool's signing key
TEL_TYPES = ["HEARTBEAT", "SYS_STATUS", "ATTITUDE", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED",
             "VFR_HUD", "HIGHRES_IMU", "AOA_SSA", "WIND"]

# ISA troposphere and WGS-84 (independent of the Rust constants).
ISA_T0, ISA_P0, ISA_RHO0 = 288.15, 101325.0, 1.225
ISA_L, ISA_R, ISA_G0 = 0.0065, 287.05287, 9.80665
WGS84_A, WGS84_F = 6378137.0, 1.0 / 298.257223563


def f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def same(a, b) -> bool:
    """Equality of wire values; NaN equals NaN ("NaN"/"Infinity" strings from the tool's JSON),
    text compares without trailing NULs."""
    specials = ("NaN", "Infinity", "-Infinity")
    if isinstance(a, float) and isinstance(b, str) and b in specials:
        b = float(b)
    if isinstance(b, float) and isinstance(a, str) and a in specials:
        a = float(a)
    if isinstance(a, float) or isinstance(b, float):
        if a is None or b is None:
            return False
        return (math.isnan(a) and math.isnan(b)) or float(a) == float(b)
    if isinstance(a, (bytes, bytearray)):
        a = a.decode("utf-8", "replace")
    if isinstance(a, str) and isinstance(b, str):
        return a.rstrip("\x00") == b.rstrip("\x00")
    return a == b


def isa_sigma(alt_m: float) -> float:
    t = ISA_T0 - ISA_L * alt_m
    p = ISA_P0 * (t / ISA_T0) ** (ISA_G0 / (ISA_L * ISA_R))
    return p / (ISA_R * t) / ISA_RHO0


def tangent_plane(lat0: float, lon0: float, h0: float):
    """Metres per radian of latitude and of longitude at the origin (WGS-84 M and N)."""
    e2 = WGS84_F * (2.0 - WGS84_F)
    phi = math.radians(lat0)
    w = math.sqrt(1.0 - e2 * math.sin(phi) ** 2)
    n = WGS84_A / w
    m = WGS84_A * (1.0 - e2) / w ** 3
    return m + h0, (n + h0) * math.cos(phi)


def run_tool(tool: Path, *args: str) -> list[dict]:
    out = subprocess.run([str(tool), *args], check=True, capture_output=True, text=True,
                         timeout=300)
    return [json.loads(line) for line in out.stdout.splitlines() if line.strip()]


# ------------------------------------------------------------------------------------------
# (a) shearguard writes, pymavlink reads
# ------------------------------------------------------------------------------------------

def part_a(tool: Path, tmp: Path, rep: Report) -> None:
    path = tmp / "shearguard.tlog"
    written = run_tool(tool, "write", str(path), "--scenario", "paper-severe",
                       "--duration-s", "3", "--rate-hz", "10")
    rep.check(len(written) == 31 * 9 + 1, f"(a) {len(written)} records written, expected 280")

    got, bad = oc.read_tlog(path, dialect="ardupilotmega")
    rep.check(bad == 0, f"(a) pymavlink saw {bad} BAD_DATA records")
    rep.check(len(got) == len(written), f"(a) pymavlink read {len(got)} of {len(written)}")

    types = {}
    for k, (m, w) in enumerate(zip(got, written)):
        where = f"(a) record {k} ({w['msg']})"
        types[m.get_type()] = types.get(m.get_type(), 0) + 1
        rep.check(m.get_type() == w["msg"], f"{where}: pymavlink type {m.get_type()}")
        rep.check(m.get_msgId() == w["id"], f"{where}: id {m.get_msgId()}")
        rep.check((m.get_srcSystem(), m.get_srcComponent()) == (w["sysid"], w["compid"]),
                  f"{where}: sender {m.get_srcSystem()}/{m.get_srcComponent()}")
        rep.check(m.get_seq() == w["seq"], f"{where}: seq {m.get_seq()} vs {w['seq']}")
        marker = m.get_msgbuf()[0]
        rep.check(marker == (0xFE if w["version"] == 1 else 0xFD),
                  f"{where}: marker {marker:#x} for version {w['version']}")
        rep.check(abs(m._timestamp - w["t_us"] * 1e-6) < 1e-6,
                  f"{where}: _timestamp {m._timestamp!r} vs {w['t_us']} us")
        rep.check(m._link == w["t_us"] & 3, f"{where}: _link {m._link}")
        # pymavlink's get_signed() means "verified", which needs the key: read the flag.
        flagged = marker == 0xFD and bool(m.get_msgbuf()[2] & 0x01)
        rep.check(flagged == w["signed"], f"{where}: signed flag {flagged}")
        for name, value in (w["fields"] or {}).items():
            rep.check(same(getattr(m, name), value),
                      f"{where}: {name} = {getattr(m, name)!r} (pymavlink) vs {value!r}")
        if w["msg"] == "HEARTBEAT":
            rep.check(mavutil.mode_string_v10(m) == "GUIDED",
                      f"{where}: mode {mavutil.mode_string_v10(m)!r}, expected GUIDED")
            rep.check(m.type == mav2.MAV_TYPE_FIXED_WING
                      and m.autopilot == mav2.MAV_AUTOPILOT_ARDUPILOTMEGA
                      and m.base_mode & mav2.MAV_MODE_FLAG_SAFETY_ARMED,
                      f"{where}: type/autopilot/armed {m.type}/{m.autopilot}/{m.base_mode:#x}")
        if w["msg"] == "ATTITUDE":
            rep.check(m.time_boot_ms == round((w["t_us"] - T0_US) / 1000),
                      f"{where}: time_boot_ms {m.time_boot_ms} vs record time")
        if w["signed"]:
            buf = bytes(m.get_msgbuf())
            digest = hashlib.sha256(KEY + buf[:-6]).digest()[:6]
            rep.check(digest == buf[-6:], f"{where}: SHA-256 signature mismatch")
            rep.check(buf[-13] == 1, f"{where}: link id {buf[-13]}, expected 1")
            verifier = mav2.MAVLink(None)
            verifier.signing.secret_key = KEY
            verifier.signing.timestamp = 0
            rep.check(verifier.check_signature(bytearray(buf), 1, 191),
                      f"{where}: pymavlink check_signature rejected it")
            # The signing timestamp is the wall clock (10 us units since 2015-01-01).
            tlow, thigh = struct.unpack("<IH", buf[-12:-6])
            sig_s = (tlow + (thigh << 32)) * 1e-5 + 1420070400
            rep.check(abs(sig_s - time.time()) < 600, f"{where}: signing time {sig_s}")
    for t in TEL_TYPES:
        rep.check(types.get(t) == 31, f"(a) {types.get(t)} {t}, expected 31")
    rep.check(types.get("STATUSTEXT") == 1, "(a) one STATUSTEXT")
    rep.check(all(got[i]._timestamp <= got[i + 1]._timestamp for i in range(len(got) - 1)),
              "(a) timestamps non-decreasing")


# ------------------------------------------------------------------------------------------
# (b) pymavlink writes, shearguard reads
# ------------------------------------------------------------------------------------------

class Capture:
    """File-like sink for MAVLink.send(): keeps the last frame."""

    def __init__(self) -> None:
        self.last = b""

    def write(self, data) -> None:
        self.last = bytes(data)


def pymavlink_log(tmp: Path):
    """Write the tlog; return (path, expected good records, expected bad regions)."""
    cap = Capture()
    m2 = mav2.MAVLink(cap, srcSystem=1, srcComponent=1)
    m1 = mav1.MAVLink(cap, srcSystem=1, srcComponent=1)
    comp = mav2.MAVLink(cap, srcSystem=1, srcComponent=191)
    comp.signing.secret_key = KEY
    comp.signing.link_id = 2
    comp.signing.sign_outgoing = True
    comp.signing.timestamp = int((time.time() - 1420070400) * 1e5)

    m_lat, m_lon = tangent_plane(*ORIGIN)
    north, east, alt = -5000.0, 120.0, 600.0
    lat = ORIGIN[0] + math.degrees(north / m_lat)
    lon = ORIGIN[1] + math.degrees(east / m_lon)
    fu = 0x1E3F  # acc, gyro, pressures, pressure alt, temperature (no mag)
    nan = float("nan")
    msgs = [
        (m2, mav2.MAVLink_heartbeat_message(1, 3, 0xD9, 15, 4, 3)),
        (m1, mav1.MAVLink_heartbeat_message(1, 3, 0xD9, 15, 4, 3)),
        (m2, mav2.MAVLink_attitude_message(1000, 0.1, -0.05, 2.0, 0.01, -0.02, 0.03)),
        (m2, mav2.MAVLink_vfr_hud_message(70.0, 72.0, 271, 85, alt, -3.5)),
        (m2, mav2.MAVLink_global_position_int_message(
            1000, round(lat * 1e7), round(lon * 1e7), round(alt * 1000), round(alt * 1000),
            7400, -50, 250, 27100)),
        (m2, mav2.MAVLink_local_position_ned_message(1000, north, east, -alt, 74.0, -0.5, 2.5)),
        (m2, mav2.MAVLink_highres_imu_message(
            1_000_000, 0.8, 0.05, -9.7, 0.01, -0.02, 0.03, nan, nan, nan,
            942.1, 33.5, alt, 11.1, fu, 0)),
        (m2, mav2.MAVLink_aoa_ssa_message(1_000_000, 7.5, -1.0)),
        (m2, mav2.MAVLink_wind_message(-90.0, 8.0, 3.0)),
        (m2, mav2.MAVLink_sys_status_message(
            0x20FC3B, 0x20FC3B, 0x20FC3B, 0, 0xFFFF, -1, -1, 0, 0, 0, 0, 0, 0, 0, 0, 0)),
        (comp, mav2.MAVLink_statustext_message(2, b"WINDSHEAR ESCAPE", 0, 0)),
        # After the good ATTITUDE: a NaN roll that the telemetry must reject.
        (m2, mav2.MAVLink_attitude_message(1100, nan, -0.05, 2.0, 0.01, -0.02, 0.03)),
        # A message pymavlink knows that the telemetry ignores, with MAVProxy's link bits 3.
        (m2, mav2.MAVLink_named_value_float_message(1200, b"WS_FFACT", 0.125)),
    ]
    records = []  # (t_us, frame)
    for k, (mav, msg) in enumerate(msgs):
        mav.send(msg)
        t_us = T0_US + 100_000 * k + (3 if msg.get_type() == "NAMED_VALUE_FLOAT" else 0)
        records.append((t_us, cap.last))

    good, bad = [], []
    data = bytearray()

    def add_good(t_us: int, frame: bytes) -> None:
        good.append((len(data), t_us, frame))
        data.extend(struct.pack(">Q", t_us) + frame)

    for k, (t_us, frame) in enumerate(records):
        add_good(t_us, frame)
        if k == 3:  # 40 bytes of garbage
            bad.append(("garbage", len(data), 40))
            data.extend(b"\x00" * 40)
        if k == 6:  # a corrupted copy of the ATTITUDE record (one payload byte)
            t, f = records[2]
            corrupt = bytearray(f)
            corrupt[12] ^= 0x04
            bad.append(("crc", len(data), 8 + len(corrupt)))
            data.extend(struct.pack(">Q", t + 1) + bytes(corrupt))
    # A truncated last record: 12 bytes of a VFR_HUD record.
    t, f = records[3]
    tail = (struct.pack(">Q", t + 7) + f)[:12]
    bad.append(("truncated", len(data), len(tail)))
    data.extend(tail)
    path = tmp / "pymavlink.tlog"
    path.write_bytes(bytes(data))
    return path, good, bad, (north, east, alt)


def part_b(tool: Path, tmp: Path, rep: Report) -> None:
    path, good, bad, (north, east, alt) = pymavlink_log(tmp)
    lines = run_tool(tool, "read", str(path), "--origin", ",".join(str(x) for x in ORIGIN))
    records = [x for x in lines if x["kind"] == "record"]
    bads = [x for x in lines if x["kind"] == "bad"]
    summary = lines[-1]
    rep.check(summary["kind"] == "summary", "(b) summary line last")
    rep.check(len(records) == len(good), f"(b) shearguard read {len(records)} of {len(good)}")
    decoder = mav2.MAVLink(None)
    for k, (rec, (offset, t_us, frame)) in enumerate(zip(records, good)):
        msg = decoder.decode(bytearray(frame))
        where = f"(b) record {k} ({msg.get_type()})"
        rep.check(rec["msg"] == msg.get_type(), f"{where}: shearguard says {rec['msg']}")
        rep.check(rec["offset"] == offset, f"{where}: offset {rec['offset']} vs {offset}")
        rep.check(rec["t_us"] == t_us, f"{where}: t_us {rec['t_us']} vs {t_us}")
        rep.check(rec["link"] == t_us & 3, f"{where}: link {rec['link']}")
        rep.check((rec["sysid"], rec["compid"], rec["seq"])
                  == (msg.get_srcSystem(), msg.get_srcComponent(), msg.get_seq()),
                  f"{where}: header {rec['sysid']}/{rec['compid']}/{rec['seq']}")
        rep.check(rec["version"] == (1 if frame[0] == 0xFE else 2), f"{where}: version")
        rep.check(rec["signed"] == bool(frame[0] == 0xFD and frame[2] & 1), f"{where}: signed")
        if rec["signed"]:
            rep.check(rec["link_id"] == 2, f"{where}: link id {rec['link_id']}")
        for name, value in (rec["fields"] or {}).items():
            rep.check(same(getattr(msg, name), value),
                      f"{where}: {name} = {value!r} (shearguard) vs {getattr(msg, name)!r}")
        if rec["fields"] is None:
            rep.check(rec["msg"] == "NAMED_VALUE_FLOAT", f"{where}: no fields printed")
    rep.check([(b["error"], b["offset"], b["len"]) for b in bads] == bad,
              f"(b) bad regions {[(b['error'], b['offset'], b['len']) for b in bads]} vs {bad}")
    rep.check((summary["garbage"], summary["crc_errors"], summary["truncated"], summary["bad"])
              == (1, 1, 1, 3), f"(b) counts {summary}")
    rep.check(summary["skipped_bytes"] == sum(n for _, _, n in bad),
              f"(b) skipped {summary['skipped_bytes']}")

    tel = summary["telemetry"]
    # 1/1 frames: HEARTBEAT x2, ATTITUDE, VFR_HUD, GPI, LPN, IMU, AOA, WIND, SYS_STATUS,
    # bad ATTITUDE (rejected), NAMED_VALUE_FLOAT (ignored).
    rep.check((tel["accepted"], tel["non_finite"], tel["out_of_range"], tel["ignored"])
              == (10, 1, 0, 1), f"(b) telemetry counters {tel}")
    hb = tel["heartbeat"] or {}
    rep.check(hb.get("armed") is True and hb.get("plane_mode") == 15, f"(b) heartbeat {hb}")
    att = tel["attitude"] or {}
    rep.check(att.get("roll_rad") == f32(0.1) and att.get("yaw_rad") == f32(2.0)
              and abs(att.get("time_boot_s", 0) - 1.0) < 1e-12, f"(b) attitude kept {att}")
    ad = tel["air_data"] or {}
    tas = 70.0 / math.sqrt(isa_sigma(alt))
    rep.check(abs(ad.get("airspeed_tas_mps", 0) - tas) < 1e-6 * tas,
              f"(b) TAS {ad.get('airspeed_tas_mps')} vs ISA {tas}")
    rep.check(abs(ad.get("heading_rad", 0) - math.radians(271)) < 1e-12, f"(b) heading {ad}")
    rep.check(abs(ad.get("throttle", 0) - 0.85) < 1e-12, f"(b) throttle {ad}")
    rep.check(ad.get("climb_rate_mps") == -3.5, f"(b) climb {ad}")
    gp = tel["global_position"] or {}
    p = gp.get("position_ned_m", [0, 0, 0])
    rep.check(abs(p[0] - north) < 0.012 and abs(p[1] - east) < 0.012 and abs(p[2] + alt) < 1e-9,
              f"(b) NED from lat/lon {p} vs ({north}, {east}, {-alt})")
    v = gp.get("velocity_ned_mps", [0, 0, 0])
    rep.check(max(abs(a - b) for a, b in zip(v, (74.0, -0.5, 2.5))) < 1e-12, f"(b) velocity {v}")
    rep.check(abs(gp.get("heading_rad", 0) - math.radians(271.0)) < 1e-12, f"(b) hdg {gp}")
    rep.check(abs(gp.get("height_m", 0) - alt) < 1e-9, f"(b) relative_alt {gp}")
    lp = tel["local_position"] or {}
    rep.check(lp.get("position_ned_m") == [north, east, -alt], f"(b) local {lp}")
    imu = tel["imu"] or {}
    rep.check(imu.get("specific_force_body_mps2") == [f32(0.8), f32(0.05), f32(-9.7)]
              and abs(imu.get("abs_pressure_pa", 0) - f32(942.1) * 100) < 1e-6
              and abs(imu.get("temperature_k", 0) - (f32(11.1) + 273.15)) < 1e-9,
              f"(b) imu {imu}")
    aoa = tel["aoa_ssa"] or {}
    rep.check(abs(aoa.get("alpha_rad", 0) - math.radians(7.5)) < 1e-12
              and abs(aoa.get("beta_rad", 0) + math.radians(1.0)) < 1e-12, f"(b) aoa {aoa}")
    wind = tel["wind"] or {}
    w = wind.get("wind_ned_mps", [0, 0, 0])
    # From -90 deg = from the west: the air moves east; speed_z 3 m/s down.
    rep.check(max(abs(a - b) for a, b in zip(w, (0.0, 8.0, 3.0))) < 1e-9, f"(b) wind {w}")
    ss = tel["sys_status"] or {}
    rep.check(ss.get("enabled_healthy") is True and ss.get("battery_voltage_v") is None,
              f"(b) sys_status {ss}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tool", help="path of the tlog_tool example binary")
    args = ap.parse_args()
    try:
        import pymavlink
        tool = oc.tlog_tool(args.tool)
    except Exception as exc:  # noqa: BLE001
        oc.setup_error(f"{type(exc).__name__}: {exc}")
    version = getattr(pymavlink, "__version__", None)
    if version is None:
        from importlib.metadata import version as dist_version
        version = dist_version("pymavlink")
    print(f"tlog_oracle: pymavlink {version}, tool {tool}")
    rep = Report()
    t0 = time.time()
    with oc.tempdir("tlog_oracle_") as d:
        part_a(tool, d, rep)
        part_b(tool, d, rep)
    return rep.finish(f"{time.time() - t0:.1f} s")


if __name__ == "__main__":
    oc.main(main)

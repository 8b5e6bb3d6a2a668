#!/usr/bin/env python3
"""MAVSDK (the native Python binding, `mavsdk` 4.x: libcmavsdk.so inside the wheel, no
mavsdk_server and nothing downloaded) against `shearguard vehicle` on loopback UDP.

The vehicle streams to MAVSDK's udpin port (a free port chosen by the OS); MAVSDK must find an
autopilot (HEARTBEAT from component 1) and deliver position and attitude. The first values
are checked against the scenario's initial condition as `shearguard scenario show --json`
states it (a different path: SI from the scenario file, decoded here by MAVSDK from MAVLink
units), allowing for the few seconds flown in real time before they arrive (75 m/s, -3.9 m/s):
the relative altitude within 15 m of the initial height, the position within 500 m of the
initial point about the vehicle's origin (39.85 N, 104.67 W, the runway threshold; flat-earth
metres per degree at that latitude), pitch within 2 deg of the trim pitch and roll within 2 deg
of zero. Then SIGTERM and a clean exit."""
import json
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time

from mavsdk import Configuration, ComponentType, Mavsdk  # noqa: E402
from mavsdk.plugins.telemetry import Telemetry  # noqa: E402

BIN = os.environ.get("SHEARGUARD_BIN", "target/release/shearguard")
SCENARIO = "paper-nominal"


def fail(msg):
    print(f"mavsdk_oracle: FAIL: {msg}", file=sys.stderr)
    sys.exit(1)


def free_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


def main():
    show = json.loads(subprocess.run([BIN, "scenario", "show", SCENARIO, "--json"],
                                     check=True, capture_output=True, text=True).stdout)
    try:
        north0, east0, down0 = show["initial"]["position_ned_m"]
        pitch0 = show["initial"]["trim"]["pitch_rad"]
    except (KeyError, ValueError) as e:
        fail(f"scenario show --json lacks the initial position or trim pitch: {e}")
    height0 = -down0
    port = free_port()
    mav = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    mav.add_any_connection(f"udpin://127.0.0.1:{port}")
    proc = subprocess.Popen([BIN, "vehicle", "--scenario", SCENARIO,
                             "--link", f"udpout:127.0.0.1:{port}"],
                            stderr=subprocess.PIPE, text=True)
    try:
        t0 = time.time()
        system = mav.first_autopilot(10.0)
        if system is None:
            fail("MAVSDK found no autopilot within 10 s")
        print(f"autopilot found after {time.time() - t0:.2f} s (connected: {system.is_connected()})")
        telemetry = Telemetry(system)
        got = {}
        done = threading.Event()

        def on_position(p, _):
            got.setdefault("position", p)
            if "attitude" in got:
                done.set()

        def on_attitude(a, _):
            got.setdefault("attitude", a)
            if "position" in got:
                done.set()

        h1 = telemetry.subscribe_position(on_position)
        h2 = telemetry.subscribe_attitude_euler(on_attitude)
        if not done.wait(10.0):
            fail(f"no position and attitude within 10 s (got {sorted(got)})")
        telemetry.unsubscribe_position(h1)
        telemetry.unsubscribe_attitude_euler(h2)
        p, a = got["position"], got["attitude"]
        print(f"position: lat {p.latitude_deg:.6f} lon {p.longitude_deg:.6f} "
              f"abs {p.absolute_altitude_m:.1f} m rel {p.relative_altitude_m:.1f} m")
        print(f"attitude: roll {a.roll_deg:.2f} pitch {a.pitch_deg:.2f} yaw {a.yaw_deg:.2f} deg")
        if abs(p.relative_altitude_m - height0) > 15.0:
            fail(f"relative altitude {p.relative_altitude_m} m, initial height {height0} m")
        # Metres per degree at 39.85 N (WGS-84 meridian and parallel).
        m_lat, m_lon = 111_034.0, 85_395.0
        dn = (p.latitude_deg - 39.85) * m_lat - north0
        de = (p.longitude_deg + 104.67) * m_lon - east0
        if math.hypot(dn, de) > 500.0:
            fail(f"position {p.latitude_deg}, {p.longitude_deg} is {math.hypot(dn, de):.0f} m "
                 f"from the initial point ({north0:.0f} m N, {east0:.0f} m E of the origin)")
        if abs(a.pitch_deg - math.degrees(pitch0)) > 2.0:
            fail(f"pitch {a.pitch_deg} deg, trim pitch {math.degrees(pitch0)} deg")
        if abs(a.roll_deg) > 2.0:
            fail(f"roll {a.roll_deg} deg on a wings-level approach")
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            code = proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            fail("vehicle did not exit within 10 s of SIGTERM")
        err = proc.stderr.read()
        mav.destroy()
    if code != 0:
        fail(f"vehicle exit code {code}: {err}")
    print("mavsdk_oracle: OK")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""MAVSDK (native binding) against `shearguard vehicle`: autopilot found, position/attitude as scenario.

MAVSDK (the native Python binding, `mavsdk` 4.x: libcmavsdk.so inside the wheel, no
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
import threading
import time

import oracle_common as oc
from mavsdk.plugins.telemetry import Telemetry  # noqa: E402

# For run.sh: this oracle needs tests/oracles/requirements-interop.txt.
ORACLE_SET = "interop: MAVSDK (the mavsdk wheel)"
SCENARIO = "paper-nominal"


def main():
    oc.require_binary()
    show = json.loads(oc.run_shearguard("scenario", "show", SCENARIO, "--json").stdout)
    try:
        north0, east0, down0 = show["initial"]["position_ned_m"]
        pitch0 = show["initial"]["trim"]["pitch_rad"]
    except (KeyError, ValueError) as e:
        oc.fail(f"scenario show --json lacks the initial position or trim pitch: {e}")
    height0 = -down0
    port = oc.free_port()
    mav = oc.mavsdk_gcs(f"udpin://127.0.0.1:{port}")
    proc = oc.shearguard("vehicle", "--scenario", SCENARIO, "--link", f"udpout:127.0.0.1:{port}")
    try:
        t0 = time.time()
        system = mav.first_autopilot(10.0)
        if system is None:
            oc.fail("MAVSDK found no autopilot within 10 s")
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
            oc.fail(f"no position and attitude within 10 s (got {sorted(got)})")
        telemetry.unsubscribe_position(h1)
        telemetry.unsubscribe_attitude_euler(h2)
        p, a = got["position"], got["attitude"]
        print(f"position: lat {p.latitude_deg:.6f} lon {p.longitude_deg:.6f} "
              f"abs {p.absolute_altitude_m:.1f} m rel {p.relative_altitude_m:.1f} m")
        print(f"attitude: roll {a.roll_deg:.2f} pitch {a.pitch_deg:.2f} yaw {a.yaw_deg:.2f} deg")
        if abs(p.relative_altitude_m - height0) > 15.0:
            oc.fail(f"relative altitude {p.relative_altitude_m} m, initial height {height0} m")
        # Metres per degree at 39.85 N (WGS-84 meridian and parallel).
        m_lat, m_lon = 111_034.0, 85_395.0
        dn = (p.latitude_deg - 39.85) * m_lat - north0
        de = (p.longitude_deg + 104.67) * m_lon - east0
        if math.hypot(dn, de) > 500.0:
            oc.fail(f"position {p.latitude_deg}, {p.longitude_deg} is {math.hypot(dn, de):.0f} m "
                    f"from the initial point ({north0:.0f} m N, {east0:.0f} m E of the origin)")
        if abs(a.pitch_deg - math.degrees(pitch0)) > 2.0:
            oc.fail(f"pitch {a.pitch_deg} deg, trim pitch {math.degrees(pitch0)} deg")
        if abs(a.roll_deg) > 2.0:
            oc.fail(f"roll {a.roll_deg} deg on a wings-level approach")
    finally:
        code, err = oc.stop(proc, 10)
        mav.destroy()
    oc.exited_cleanly(code, err, "vehicle")
    oc.ok()


if __name__ == "__main__":
    oc.main(main)

#!/usr/bin/env python3
"""Real ArduPlane SITL flies `sitl-physics`' 737-800 through the microburst while the daemon commands.

The real ArduPlane flies shearguard's 737-800 through the microburst while the daemon
advises and commands: the whole topology of the product, end to end.

    shearguard sitl-physics (paper-severe: the 737 and its wind) <--UDP JSON--> ArduPlane SITL
    (`--model JSON`, its own EKF, FBWA controllers); the daemon (command mode, procedure,
    rc-override, modes FBWA, conventions from the autopilot, the scenario's detector arming
    height 700 m) on SITL SERIAL1; this script's ground station (system 255, as MAVProxy would
    be) on SERIAL0: arms, FBWA, home at the runway, holds cruise throttle until the daemon takes
    over, then lets go.

ArduPlane is started with `plane.parm` plus what a 737-sized model needs of it (the
`B737_PARAMS` below, and why). The physics starts 40 s before the scenario along its trimmed
path and holds the trim until ArduPlane's throttle leaves idle (`sitl-physics --lead-s`).

Checks (PASS/FAIL with the numbers; exit 1 if any failed):
1. json-fields: SITL reads every field of our answers (its "JSON received:" list).
2. ekf-aligned: ArduPlane's EKF3 uses GPS within 40 s of boot, in flight.
3. fbwa-holds-the-737: in FBWA in calm air (5-20 s into ArduPlane's flight, before the
   encounter, which the lead puts 40 s after the physics' start), |roll| < 3 deg and
   |pitch rate| < 10 deg/s (ArduPlane's own loops fly the 737 steadily).
4. daemon-commands-in-the-burst: the daemon's CRITICAL "WINDSHEAR ESCAPE" comes, and
   ArduPlane's RC_CHANNELS then show the daemon's TOGA (ch3 2000) and a nose-up pitch demand.
5. survived: the physics' outcome after 70 s of ArduPlane flight is "survived" (older binaries:
   "running"; no stall by the paper's alpha rule, no ground contact); the lowest height is
   reported, and ArduPlane's own lowest relative altitude (its EKF, from our position and IMU)
   agrees with it within 5 m.

SKIP (exit 0) only when the SITL binary is absent or cannot execute (as arduplane_sitl_oracle).
Runs about 110 s.
"""
import json
import os
import re
import subprocess
import time

import oracle_common as oc
from oracle_common import M

NAME = "arduplane_737_oracle"
LEAD_S = 40.0
RUN_S = 70.0
# SITL's home (plane.parm / SITL default): the physics' NED origin, the runway threshold.
HOME = (-35.363262, 149.165237, 584.0)
CRUISE_THROTTLE_US = 1650
# What ArduPlane needs to fly a 737-sized model (found on this run's predecessors):
# - ARSPD_SKIP_CAL 1: SITL boots in flight; the boot-time airspeed offset calibration against
#   75 m/s of dynamic pressure declares the sensor failed and ArduPlane falls back to a synthetic
#   airspeed that reads 10-30 m/s in the burst.
# - AIRSPEED_MIN/CRUISE/MAX 60/75/130: with the small plane's 10/22/30 m/s ArduPlane's
#   over-speed protection keeps raising the nose in FBWA (to 35 deg in the burst: a stall).
# - SCALING_SPEED 75: the surface gains scale with (SCALING_SPEED / airspeed)^2; at the small
#   plane's 15 m/s they would be 25x weaker at the 737's speed.
B737_PARAMS = {"ARSPD_SKIP_CAL": 1, "AIRSPEED_MIN": 60, "AIRSPEED_CRUISE": 75,
               "AIRSPEED_MAX": 130, "SCALING_SPEED": 75}
JSON_FIELDS = ("timestamp", "imu: gyro", "imu: accel_body", "position", "attitude", "velocity",
               "airspeed")


def main():
    sitl_bin, parm = oc.require_sitl()
    oc.require_binary()
    work = oc.workdir("sg-737-sitl-")
    with open(os.path.join(work, "b737.parm"), "w") as f:
        f.writelines(f"{k} {v}\n" for k, v in B737_PARAMS.items())
    n = oc.pick_sitl_instance()
    procs = []
    rep = oc.Report(echo=True)

    def check(name, ok, text):
        rep.check(ok, text, name=name)

    try:
        sitl_log = os.path.join(work, "sitl.log")
        sitl = subprocess.Popen([sitl_bin, "--model", "JSON:127.0.0.1", "--speedup", "1",
                                 "--defaults", f"{parm},{os.path.join(work, 'b737.parm')}",
                                 f"-I{n}", "-w"], cwd=work, stdout=open(sitl_log, "w"),
                                stderr=subprocess.STDOUT)
        procs.append(sitl)
        port = None
        for _ in range(50):
            m = re.search(r"JSON control interface set to [0-9.]+:(\d+)", open(sitl_log).read())
            if m:
                port = int(m.group(1))
                break
            time.sleep(0.1)
        if port is None:
            raise RuntimeError(f"SITL did not say its JSON port: {open(sitl_log).read()[-500:]}")
        phys_out = os.path.join(work, "physics.json")
        phys = subprocess.Popen([oc.BIN, "sitl-physics", "--scenario", "paper-severe",
                                 "--bind", f"127.0.0.1:{port}", "--lead-s", str(LEAD_S),
                                 "--run-s", str(RUN_S), "--json"],
                                stdout=open(phys_out, "w"),
                                stderr=open(os.path.join(work, "physics.log"), "w"))
        procs.append(phys)
        cfg = os.path.join(work, "daemon.toml")
        with open(cfg, "w") as f:
            f.write(f'[link]\naddress = "tcpout:127.0.0.1:{5762 + 10 * n}"\n'
                    '[guidance]\nmode = "command"\n[command]\noutput = "rc-override"\n'
                    '[detector]\narmed_below_m = 700.0\n')
        gcs = oc.connect(f"tcp:127.0.0.1:{5760 + 10 * n}", sysid=255, compid=0, retries=30)
        gcs.wait_heartbeat(timeout=30)
        boot = time.monotonic()
        for mid, hz in ((30, 25), (33, 10), (74, 10), (65, 20)):
            gcs.mav.command_long_send(1, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, mid, 1e6 / hz,
                                      0, 0, 0, 0, 0)
        aligned = None
        while time.monotonic() - boot < 45 and aligned is None:
            r = gcs.recv_match(type="STATUSTEXT", blocking=True, timeout=1)
            if r and "EKF3 IMU0 is using GPS" in r.text:
                aligned = time.monotonic() - boot
        text = open(sitl_log).read()
        seen = text.split("JSON received:")[-1] if "JSON received:" in text else ""
        missing = [f for f in JSON_FIELDS if f not in seen]
        check("json-fields", "JSON received:" in text and not missing,
              f"SITL read {[f for f in JSON_FIELDS if f in seen]}; missing {missing}")
        check("ekf-aligned", aligned is not None and aligned <= 40.0,
              f"EKF3 using GPS {aligned if aligned is None else round(aligned, 1)} s after boot")
        if aligned is None:
            oc.fail("ArduPlane's EKF never used GPS; the flight checks were not run")
        gcs.mav.param_set_send(1, 1, b"ARMING_CHECK", 0, M.MAV_PARAM_TYPE_INT32)
        time.sleep(0.3)
        gcs.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 21196,
                                  0, 0, 0, 0, 0)
        gcs.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_MODE, 0,
                                  M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, oc.FBWA, 0, 0, 0, 0, 0)
        gcs.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, 0, *HOME)
        dlog = os.path.join(work, "daemon.log")
        dmn = subprocess.Popen([oc.BIN, "daemon", "--config", cfg], stderr=open(dlog, "w"))
        procs.append(dmn)
        start = time.monotonic()
        warned_at = None
        pre = {"roll": 0.0, "q": 0.0, "n": 0}
        toga_seen = pitch_up_seen = False
        min_h = None
        while time.monotonic() - start < RUN_S + 15 and phys.poll() is None:
            if warned_at is None and "WINDSHEAR ESCAPE" in open(dlog).read():
                warned_at = time.monotonic() - start
                # The daemon commands from here: this ground station lets go of the throttle.
                gcs.mav.rc_channels_override_send(1, 1, 65535, 65535, 0, 65535, 65535, 65535,
                                                  65535, 65535)
            if warned_at is None:
                gcs.mav.rc_channels_override_send(1, 1, 65535, 65535, CRUISE_THROTTLE_US,
                                                  65535, 65535, 65535, 65535, 65535)
            r = gcs.recv_match(blocking=True, timeout=0.1)
            if r is None or r.get_srcComponent() != 1:
                continue
            t = r.get_type()
            hb = gcs.messages.get("HEARTBEAT")
            if t == "ATTITUDE" and warned_at is None and 5.0 < time.monotonic() - start < 20.0:
                pre["roll"] = max(pre["roll"], abs(r.roll) * 57.2958)
                pre["q"] = max(pre["q"], abs(r.pitchspeed) * 57.2958)
                pre["n"] += 1
            if t == "RC_CHANNELS" and warned_at is not None:
                toga_seen |= abs(r.chan3_raw - 2000) <= 5
                pitch_up_seen |= r.chan2_raw > 1550
            if t == "GLOBAL_POSITION_INT" and hb is not None and time.monotonic() - start > 5.0:
                min_h = r.relative_alt / 1000 if min_h is None else min(min_h, r.relative_alt / 1000)
        check("fbwa-holds-the-737", pre["n"] > 20 and pre["roll"] < 3.0 and pre["q"] < 10.0,
              f"calm air in FBWA, 5-20 s ({pre['n']} ATTITUDE samples): max |roll| "
              f"{pre['roll']:.1f} deg, max |pitch rate| {pre['q']:.1f} deg/s")
        check("daemon-commands-in-the-burst", warned_at is not None and toga_seen and pitch_up_seen,
              f"WINDSHEAR ESCAPE {warned_at if warned_at is None else round(warned_at, 1)} s "
              f"into ArduPlane's flight; RC_CHANNELS ch3 at 2000: {toga_seen}, ch2 nose-up: "
              f"{pitch_up_seen}")
        try:
            phys.wait(timeout=30)
        except subprocess.TimeoutExpired:
            phys.send_signal(2)
            phys.wait(timeout=5)
        try:
            s = json.load(open(phys_out))
        except ValueError:
            s = {}
        h = s.get("min_height_m")
        a = s.get("max_alpha_rad")
        agree = h is not None and min_h is not None and abs(h - min_h) <= 5.0
        # "survived" is the label of `sitl-physics --json` from the current sources, "running"
        # that of earlier binaries (the same outcome: no stall, no ground contact).
        check("survived", s.get("outcome") in ("survived", "running") and agree,
              f"physics outcome {s.get('outcome')!r} after {s.get('t_s')} s "
              f"(ArduPlane engaged at {s.get('engaged_at_s')} s); lowest height "
              f"{h if h is None else round(h, 1)} m, max alpha "
              f"{a if a is None else round(a * 57.2958, 2)} deg; ArduPlane's lowest relative "
              f"altitude {min_h} m")
    finally:
        oc.terminate_all(procs)
    # (5 checks: json-fields, ekf-aligned, fbwa-holds-the-737, daemon-commands-in-the-burst,
    # survived.)
    print(f"{NAME}: {rep.passed}/{len(rep.results)} checks passed; logs in {work}")
    if rep.failures or len(rep.results) != 5:
        oc.fail(", ".join(rep.failed_names()) or "run incomplete")
    return oc.ok()


if __name__ == "__main__":
    oc.main(main)

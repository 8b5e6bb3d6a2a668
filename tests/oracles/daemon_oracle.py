#!/usr/bin/env python3
"""pymavlink against `shearguard daemon` on loopback UDP: the CRITICAL advisory within 2 s of
the trigger.

pymavlink plays the autopilot (system 1, component 1), building every message in MAVLink's
own units (degE7, mm, cm/s, deg): a wings-level approach at 250 m and 75 m/s, 10 Hz, whose
airspeed starts falling at 3 m/s^2 at t = 2 s (the paper's energy-loss trigger: airspeed
rate < -2 m/s^2 below 300 m holds from then on). The daemon runs in advisory mode on
`udpin:127.0.0.1:PORT` (a free port chosen by the OS).

Checked: no CRITICAL before the loss; the first CRITICAL STATUSTEXT from 1/191 arrives within
2.0 s of the loss's first sample; reassembled by id/chunk_seq it starts "WINDSHEAR ESCAPE" and
names the recovery procedure ("RECOVERY PROCEDURE (FAA/BOEING)", never "SOP"); the daemon's
HEARTBEAT is an onboard controller (type 18, autopilot 8, base_mode 0) from component 191;
NAMED_VALUE_FLOAT ws_state = 2 after the trigger; no RC override or attitude target (advisory
mode); on SIGTERM a WARNING "WS GUIDANCE OFF" and exit status 0."""
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

BIN = os.environ.get("SHEARGUARD_BIN", "target/release/shearguard")
LOSS_AT_S = 2.0
RUN_S = 6.0


def fail(msg):
    print(f"daemon_oracle: FAIL: {msg}", file=sys.stderr)
    sys.exit(1)


def free_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


def send_telemetry(m, t, t_boot_ms):
    """One 10 Hz set at flight time t (s)."""
    v = 75.0 - 3.0 * max(0.0, t - LOSS_AT_S)  # EAS = TAS near sea level (field elevation 0)
    h = 250.0
    lat = 39.85 + (v * t) / 111_034.0
    m.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_FIXED_WING,
                         mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                         mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
                         | mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED, 15,
                         mavutil.mavlink.MAV_STATE_ACTIVE)
    m.mav.vfr_hud_send(v, v, 0, 30, h, 0.0)
    m.mav.global_position_int_send(t_boot_ms, int(lat * 1e7), int(-104.67 * 1e7),
                                   int(h * 1000), int(h * 1000), int(v * 100), 0, 0, 0)
    m.mav.aoa_ssa_send(t_boot_ms * 1000, 5.0, 0.0)
    m.mav.wind_send(0.0, 0.0, 0.0)
    m.mav.attitude_send(t_boot_ms, 0.0, 0.035, 0.0, 0.0, 0.0, 0.0)


def main():
    port = free_port()
    with tempfile.TemporaryDirectory() as d:
        cfg = os.path.join(d, "shearguard.toml")
        with open(cfg, "w") as f:
            f.write(f'[link]\naddress = "udpin:127.0.0.1:{port}"\nstream_rate_hz = 0\n'
                    '[guidance]\nmode = "advisory"\n')
        proc = subprocess.Popen([BIN, "daemon", "--config", cfg],
                                stderr=subprocess.PIPE, text=True)
        try:
            run(port, proc)
        finally:
            if proc.poll() is None:
                proc.kill()


def run(port, proc):
    m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1,
                                   source_component=1)
    t0 = time.time()
    k = 0
    chunks = {}
    first_critical = None
    critical_text = None
    heartbeat = None
    states = []
    commands = 0
    while time.time() - t0 < RUN_S:
        # The 10 Hz schedule on the wall clock.
        while time.time() - t0 >= k * 0.1:
            send_telemetry(m, k * 0.1, 1000 + k * 100)
            k += 1
        msg = m.recv_match(blocking=True, timeout=0.01)
        if msg is None:
            continue
        now = time.time() - t0
        if msg.get_srcSystem() != 1 or msg.get_srcComponent() != 191:
            continue
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            heartbeat = msg
        elif kind == "NAMED_VALUE_FLOAT" and msg.name == "ws_state":
            states.append((now, msg.value))
        elif kind in ("RC_CHANNELS_OVERRIDE", "SET_ATTITUDE_TARGET"):
            commands += 1
        elif kind == "STATUSTEXT" and msg.severity == mavutil.mavlink.MAV_SEVERITY_CRITICAL:
            if first_critical is None:
                first_critical = now
            if msg.id == 0:
                critical_text = critical_text or msg.text
            else:
                chunks.setdefault(msg.id, []).append((msg.chunk_seq, msg.text))
                if len(msg.text) < 50 and critical_text is None:
                    parts = sorted(chunks[msg.id])
                    if [s for s, _ in parts] != list(range(len(parts))):
                        fail(f"chunks of id {msg.id} arrived with gaps: {[s for s, _ in parts]}")
                    critical_text = "".join(t for _, t in parts)
    if first_critical is None:
        fail(f"no CRITICAL STATUSTEXT in {RUN_S} s (loss from {LOSS_AT_S} s)")
    latency = first_critical - LOSS_AT_S
    print(f"first CRITICAL at {first_critical:.3f} s, {latency:.3f} s after the loss began: "
          f"{critical_text!r}")
    if latency < 0:
        fail(f"CRITICAL at {first_critical:.3f} s, before the loss at {LOSS_AT_S} s")
    if latency > 2.0:
        fail(f"CRITICAL {latency:.3f} s after the loss (limit 2 s)")
    if not critical_text or not critical_text.startswith("WINDSHEAR ESCAPE"):
        fail(f"unexpected advisory text {critical_text!r}")
    if "RECOVERY PROCEDURE (FAA/BOEING)" not in critical_text or "SOP" in critical_text:
        fail(f"the advisory must name the recovery procedure, not an SOP: {critical_text!r}")
    if heartbeat is None:
        fail("no HEARTBEAT from 1/191")
    if (heartbeat.type, heartbeat.autopilot, heartbeat.base_mode) != (18, 8, 0):
        fail(f"HEARTBEAT type/autopilot/base_mode {heartbeat.type}/{heartbeat.autopilot}/"
             f"{heartbeat.base_mode}, want 18/8/0")
    if not any(v == 2.0 and t >= first_critical - 0.2 for t, v in states):
        fail(f"no ws_state = 2 after the trigger: {states[-5:]}")
    if commands:
        fail(f"{commands} commands in advisory mode")
    # Shutdown: the last word is a WARNING, then exit 0.
    proc.send_signal(signal.SIGTERM)
    deadline = time.time() + 5
    off = False
    while time.time() < deadline and not off:
        msg = m.recv_match(type="STATUSTEXT", blocking=True, timeout=0.2)
        if msg is not None and msg.severity == mavutil.mavlink.MAV_SEVERITY_WARNING \
                and msg.text.startswith("WS GUIDANCE OFF"):
            off = True
    try:
        code = proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        fail("daemon did not exit within 10 s of SIGTERM")
    if not off:
        fail("no 'WS GUIDANCE OFF' WARNING on SIGTERM")
    if code != 0:
        fail(f"daemon exit code {code}: {proc.stderr.read()[-2000:]}")
    print("daemon_oracle: OK")


if __name__ == "__main__":
    main()

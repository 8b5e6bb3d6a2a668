#!/usr/bin/env python3
"""pymavlink against `shearguard vehicle --lockstep`: HEARTBEAT, telemetry, message rates, clean exit.

pymavlink against `shearguard vehicle --lockstep` on loopback UDP.

Starts the vehicle on a free port, sends a HEARTBEAT (so it learns our address), checks its
HEARTBEAT (FIXED_WING, ARDUPILOTMEGA, MAVLink 2), sane ATTITUDE / GLOBAL_POSITION_INT / VFR_HUD
values, that SET_MESSAGE_INTERVAL is ACKed and changes the ATTITUDE rate (measured after the
lockstep episode ended, while the final state streams at wall-clock rates), then SIGTERM and a
clean exit."""
import time

import oracle_common as oc
from oracle_common import M


def rate(m, kind, seconds):
    """The rate on the vehicle's clock: 1 / the median spacing of time_boot_ms (socket
    buffering and the lockstep burst make wall-clock counts meaningless)."""
    times, end = [], time.time() + seconds
    while time.time() < end:
        msg = m.recv_match(type=kind, blocking=True, timeout=0.2)
        if msg is not None:
            times.append(msg.time_boot_ms)
    gaps = sorted(b - a for a, b in zip(times, times[1:]) if b > a)
    if len(gaps) < 5:
        oc.fail(f"too few {kind} messages ({len(times)})")
    return 1000.0 / gaps[len(gaps) // 2]


def main():
    oc.require_binary()
    port = oc.free_port()
    proc = oc.shearguard("vehicle", "--scenario", "paper-nominal",
                         "--link", f"udpin:127.0.0.1:{port}", "--lockstep")
    try:
        m = oc.connect(f"udpout:127.0.0.1:{port}", sysid=255, compid=190)
        hb = oc.wait_heartbeat(m, 10, poll=1.0)
        if hb is None:
            oc.fail("no HEARTBEAT within 10 s")
        if hb.get_srcSystem() != 1 or hb.get_srcComponent() != 1:
            oc.fail(f"heartbeat from {hb.get_srcSystem()}/{hb.get_srcComponent()}")
        if hb.type != M.MAV_TYPE_FIXED_WING or hb.autopilot != M.MAV_AUTOPILOT_ARDUPILOTMEGA:
            oc.fail(f"heartbeat type {hb.type} autopilot {hb.autopilot}")
        att = m.recv_match(type="ATTITUDE", blocking=True, timeout=5)
        gpi = m.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=5)
        hud = m.recv_match(type="VFR_HUD", blocking=True, timeout=5)
        if att is None or gpi is None or hud is None:
            oc.fail("missing ATTITUDE/GLOBAL_POSITION_INT/VFR_HUD")
        if abs(att.roll) > 3.2 or abs(att.pitch) > 1.6:
            oc.fail(f"attitude {att}")
        if not (-90e7 <= gpi.lat <= 90e7) or gpi.relative_alt < -1000 or gpi.relative_alt > 2_000_000:
            oc.fail(f"position {gpi}")
        if not (0 <= hud.airspeed < 200) or not (0 <= hud.throttle <= 100):
            oc.fail(f"vfr_hud {hud}")
        oc.gcs_heartbeat(m)
        before = rate(m, "ATTITUDE", 1.0)
        m.mav.command_long_send(1, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 30, 20000, 0, 0, 0, 0, 0)
        ack = m.recv_match(type="COMMAND_ACK", blocking=True, timeout=3)
        if ack is None or ack.command != M.MAV_CMD_SET_MESSAGE_INTERVAL or ack.result != 0:
            oc.fail(f"COMMAND_ACK {ack}")
        rate(m, "ATTITUDE", 0.3)  # what was already queued
        after = rate(m, "ATTITUDE", 1.0)
        print(f"ATTITUDE {before:.1f} Hz -> {after:.1f} Hz after SET_MESSAGE_INTERVAL(20 ms)")
        if not (after > before * 1.5 and after > 35):
            oc.fail(f"rate did not change: {before} -> {after}")
    finally:
        code, err = oc.stop(proc, 5)
    oc.exited_cleanly(code, err, "vehicle", 5)
    print(err.strip().splitlines()[-1] if err.strip() else "")
    oc.ok()


if __name__ == "__main__":
    oc.main(main)

#!/usr/bin/env python3
"""pymavlink autopilot against `shearguard daemon` (advisory): the CRITICAL advisory within 2 s.

pymavlink against `shearguard daemon` on loopback UDP: the CRITICAL advisory within 2 s of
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
import signal
import time

import oracle_common as oc
from oracle_common import M

LOSS_AT_S = 2.0
RUN_S = 6.0


def main():
    oc.require_binary()
    with oc.udp_daemon("advisory", oc.PAPER_TRIGGER, sysid=1, compid=1) as (proc, m):
        run(m, proc)


def run(m, proc):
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
            oc.send_approach(m, k * 0.1, 1000 + k * 100, LOSS_AT_S)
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
        elif kind == "STATUSTEXT" and msg.severity == M.MAV_SEVERITY_CRITICAL:
            if first_critical is None:
                first_critical = now
            if msg.id == 0:
                critical_text = critical_text or msg.text
            else:
                chunks.setdefault(msg.id, []).append((msg.chunk_seq, msg.text))
                if len(msg.text) < 50 and critical_text is None:
                    parts = sorted(chunks[msg.id])
                    if [s for s, _ in parts] != list(range(len(parts))):
                        oc.fail(f"chunks of id {msg.id} arrived with gaps: {[s for s, _ in parts]}")
                    critical_text = "".join(t for _, t in parts)
    if first_critical is None:
        oc.fail(f"no CRITICAL STATUSTEXT in {RUN_S} s (loss from {LOSS_AT_S} s)")
    latency = first_critical - LOSS_AT_S
    print(f"first CRITICAL at {first_critical:.3f} s, {latency:.3f} s after the loss began: "
          f"{critical_text!r}")
    if latency < 0:
        oc.fail(f"CRITICAL at {first_critical:.3f} s, before the loss at {LOSS_AT_S} s")
    if latency > 2.0:
        oc.fail(f"CRITICAL {latency:.3f} s after the loss (limit 2 s)")
    if not critical_text or not critical_text.startswith("WINDSHEAR ESCAPE"):
        oc.fail(f"unexpected advisory text {critical_text!r}")
    if "RECOVERY PROCEDURE (FAA/BOEING)" not in critical_text or "SOP" in critical_text:
        oc.fail(f"the advisory must name the recovery procedure, not an SOP: {critical_text!r}")
    if heartbeat is None:
        oc.fail("no HEARTBEAT from 1/191")
    if (heartbeat.type, heartbeat.autopilot, heartbeat.base_mode) != (18, 8, 0):
        oc.fail(f"HEARTBEAT type/autopilot/base_mode {heartbeat.type}/{heartbeat.autopilot}/"
                f"{heartbeat.base_mode}, want 18/8/0")
    if not any(v == 2.0 and t >= first_critical - 0.2 for t, v in states):
        oc.fail(f"no ws_state = 2 after the trigger: {states[-5:]}")
    if commands:
        oc.fail(f"{commands} commands in advisory mode")
    # Shutdown: the last word is a WARNING, then exit 0.
    proc.send_signal(signal.SIGTERM)
    off = oc.recv(m, "STATUSTEXT", 5.0, lambda x: x.severity == M.MAV_SEVERITY_WARNING
                  and x.text.startswith("WS GUIDANCE OFF")) is not None
    oc.stop_clean(proc, "daemon", sig=None)
    if not off:
        oc.fail("no 'WS GUIDANCE OFF' WARNING on SIGTERM")
    oc.ok()


if __name__ == "__main__":
    oc.main(main)

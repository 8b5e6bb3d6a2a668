#!/usr/bin/env python3
"""pymavlink GCS against `shearguard daemon`: COMMAND_LONG/INT answered per common.xml's COMMAND_ACK.

pymavlink against `shearguard daemon` on loopback UDP: the MAVLink command protocol of the
daemon's component (191).

pymavlink plays a ground station (system 255, component 190) on the daemon's `udpin` link; no
autopilot is connected, so the daemon's router has seen no component 1 and delivers
everything to the daemon itself: the daemon alone must tell its commands from the
autopilot's. Expectations are common.xml's (pymavlink's own copy decodes everything):
COMMAND_LONG / COMMAND_INT `target_component` "0 for all components"; COMMAND_ACK `command` =
the command's id, `result` a MAV_RESULT, `target_system` / `target_component` = the sender.

Checked, each command sent once and the replies collected for 1 s:
- COMMAND_LONG MAV_CMD_DO_SET_MODE to 1/191 (all parameters 0: pymavlink's MAVLink 2
  encoder truncates the payload's trailing zero bytes, a legal short frame): exactly one
  COMMAND_ACK from 1/191, command 176, MAV_RESULT_UNSUPPORTED, target 255/190;
- COMMAND_LONG MAV_CMD_REQUEST_MESSAGE(HEARTBEAT) to component 0 (broadcast): exactly one
  ACK, MAV_RESULT_ACCEPTED, and a HEARTBEAT from 1/191 after it;
- MAV_CMD_REQUEST_MESSAGE(AUTOPILOT_VERSION) to 1/191: one ACK, MAV_RESULT_DENIED;
- COMMAND_INT MAV_CMD_DO_REPOSITION to 1/191: one ACK, MAV_RESULT_UNSUPPORTED;
- COMMAND_LONG to 1/1 (the autopilot): no ACK from 191;
- a COMMAND_LONG to 1/191 with a corrupted CRC and one cut in the middle: no ACK; at SIGTERM
  the daemon's "link counters" log line counts both as rejected and exactly 4 ACKs sent."""
import re

import oracle_common as oc
from oracle_common import M

WINDOW_S = 1.0
US = (1, 191)  # the daemon's component


def collect(m, seconds):
    """Everything from 1/191 for `seconds`, with arrival order."""
    return oc.collect(m, seconds, src=US)


def acks(msgs):
    return [x for x in msgs if x.get_type() == "COMMAND_ACK"]


def one_ack(m, what, command, result):
    got = collect(m, WINDOW_S)
    a = acks(got)
    if len(a) != 1:
        oc.fail(f"{what}: {len(a)} COMMAND_ACKs from 1/191 in {WINDOW_S} s, want exactly 1: {a}")
    a = a[0]
    fields = (a.command, a.result, a.target_system, a.target_component, a.progress,
              a.result_param2)
    if fields != (command, result, 255, 190, 0, 0):
        oc.fail(f"{what}: ACK (command, result, target_system, target_component, progress, "
                f"result_param2) = {fields}, want {(command, result, 255, 190, 0, 0)}")
    print(f"{what}: one COMMAND_ACK command {a.command} result {a.result} "
          f"({M.enums['MAV_RESULT'][a.result].name}) to {a.target_system}/{a.target_component}")
    return got


def long_msg(m, sys_, comp, command, p1=0.0):
    return m.mav.command_long_encode(sys_, comp, command, 0, p1, 0, 0, 0, 0, 0, 0)


def main():
    oc.require_binary()
    with oc.udp_daemon("advisory", sysid=255, compid=190) as (proc, m):
        run(m, proc)


def run(m, proc):
    # Make ourselves heard, then wait for the daemon's HEARTBEAT (1 Hz).
    if oc.wait_heartbeat(m, 10, src=US) is None:
        oc.fail("no HEARTBEAT from 1/191 within 10 s")
    sent_to_us = 0

    m.mav.send(long_msg(m, 1, 191, M.MAV_CMD_DO_SET_MODE))
    sent_to_us += 1
    one_ack(m, "COMMAND_LONG DO_SET_MODE to 1/191", M.MAV_CMD_DO_SET_MODE,
            M.MAV_RESULT_UNSUPPORTED)

    m.mav.send(long_msg(m, 1, 0, M.MAV_CMD_REQUEST_MESSAGE, float(M.MAVLINK_MSG_ID_HEARTBEAT)))
    sent_to_us += 1
    got = one_ack(m, "COMMAND_LONG REQUEST_MESSAGE(HEARTBEAT) to 1/0", M.MAV_CMD_REQUEST_MESSAGE,
                  M.MAV_RESULT_ACCEPTED)
    kinds = [x.get_type() for x in got]
    k = kinds.index("COMMAND_ACK")
    if "HEARTBEAT" not in kinds[k + 1:]:
        oc.fail(f"no HEARTBEAT after the accepted REQUEST_MESSAGE: {kinds}")

    m.mav.send(long_msg(m, 1, 191, M.MAV_CMD_REQUEST_MESSAGE,
                        float(M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)))
    sent_to_us += 1
    one_ack(m, "COMMAND_LONG REQUEST_MESSAGE(AUTOPILOT_VERSION) to 1/191",
            M.MAV_CMD_REQUEST_MESSAGE, M.MAV_RESULT_DENIED)

    m.mav.command_int_send(1, 191, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_DO_REPOSITION,
                           0, 0, -1, 0, 0, 0, 398500000, -1046700000, 300)
    sent_to_us += 1
    one_ack(m, "COMMAND_INT DO_REPOSITION to 1/191", M.MAV_CMD_DO_REPOSITION,
            M.MAV_RESULT_UNSUPPORTED)

    m.mav.send(long_msg(m, 1, 1, M.MAV_CMD_DO_SET_MODE))
    a = acks(collect(m, WINDOW_S))
    if a:
        oc.fail(f"the daemon acknowledged a command for the autopilot (1/1): {a}")
    print("COMMAND_LONG to 1/1: no COMMAND_ACK from 1/191")

    # Bad frames addressed to us: a flipped CRC byte, and a frame cut in the middle.
    frame = bytearray(long_msg(m, 1, 191, M.MAV_CMD_DO_SET_SERVO, 5.0).pack(m.mav))
    bad_crc = bytearray(frame)
    bad_crc[-1] ^= 0xFF
    m.write(bytes(bad_crc))
    m.write(bytes(frame[: len(frame) // 2]))
    a = acks(collect(m, WINDOW_S))
    if a:
        oc.fail(f"a bad frame was acknowledged: {a}")
    print("corrupted and cut COMMAND_LONG to 1/191: no COMMAND_ACK")

    err = oc.stop_clean(proc, "daemon")
    line = next((x for x in err.splitlines() if "link counters" in x), None)
    if line is None:
        oc.fail(f"no 'link counters' line in the daemon's log: {err[-2000:]}")
    counts = {k: int(v) for k, v in re.findall(r"(\w+)=(\d+)", line)}
    print(f"daemon: {line.strip()}")
    if counts.get("rejected", 0) < 2:
        oc.fail(f"the two bad frames were not counted as rejected: {counts}")
    if counts.get("command_acks") != sent_to_us:
        oc.fail(f"{counts.get('command_acks')} ACKs counted, want {sent_to_us}")
    oc.ok()


if __name__ == "__main__":
    oc.main(main)

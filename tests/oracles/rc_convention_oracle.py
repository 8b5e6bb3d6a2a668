#!/usr/bin/env python3
"""pymavlink ArduPlane-convention autopilot against the daemon's RC override: PWM per ArduPilot docs.

pymavlink plays an ArduPlane-convention autopilot to `shearguard daemon` (command mode,
RC override, conventions read from the autopilot) and checks the first escape
RC_CHANNELS_OVERRIDE's PWM direction per axis against ArduPilot's documentation, not against
shearguard's own vehicle endpoint.

The convention ("Controlling Input Throw, Trim and Reversal", ArduPlane docs,
https://ardupilot.org/plane/docs/rc-throw-trim.html, "Meaning of Reversed"): with
RCn_REVERSED = 0 larger PWM = roll right, pitch up, more throttle, yaw right; 1 flips it.
ArduPlane's defaults: RCMAP_ROLL/PITCH/THROTTLE/YAW = 1/2/3/4, RCn_MIN/TRIM/MAX =
1100/1500/1900 (RC_Channel.cpp), SYSID_MYGCS = 255, RC_OVERRIDE_TIME = 3 s; ArduPilot takes
RC_CHANNELS_OVERRIDE only from system SYSID_MYGCS.

The fake autopilot answers PARAM_REQUEST_READ (by name) with those values and streams a
windshear encounter at 10 Hz (250 m, 75 m/s, airspeed falling 3 m/s^2 from t = 2 s: the
energy-loss trigger), banked 10 deg left and yawing left at 0.05 rad/s, so the recovery
procedure's first command must pull up (toward its pitch target), roll right (wings level),
yaw right (the yaw damper) and go to TOGA.

Per axis the first value off trim within 1 s of the first escape override is checked (the
pitch hold starts from trim).

Runs:
1. defaults: channel 2 above RC2_TRIM, channel 1 above trim, channel 4 above trim, channel 3
   at RC3_MAX (1900); sent as system 255 (SYSID_MYGCS), component 191; no override before
   every parameter the daemon asked for was answered; it asked for RCMAP_PITCH and RC2_REVERSED.
2. RC2_REVERSED = 1: channel 2 below trim (the same pull-up), the rest as in 1.
3. RC2_REVERSED = 1 but the config states elevator reversed = false: no override at all and
   an ERROR STATUSTEXT naming RC2_REVERSED.
"""
import time

import oracle_common as oc
from oracle_common import M

LOSS_AT_S = 2.0
RUN_S = 5.0


def arduplane_params(rc2_reversed):
    p = {"RCMAP_ROLL": 1, "RCMAP_PITCH": 2, "RCMAP_THROTTLE": 3, "RCMAP_YAW": 4,
         "MAV_GCS_SYSID": 255, "RC_OVERRIDE_TIME": 3.0,
         # FBWA limits, ArduPlane 4.7 names and defaults (read from ArduPlane SITL).
         "PTCH_LIM_MAX_DEG": 25.0, "PTCH_LIM_MIN_DEG": -20.0, "ROLL_LIMIT_DEG": 65.0}
    for ch in range(1, 17):
        p[f"RC{ch}_MIN"] = 1100
        p[f"RC{ch}_TRIM"] = 1500
        p[f"RC{ch}_MAX"] = 1900
        p[f"RC{ch}_REVERSED"] = 0
    p["RC2_REVERSED"] = rc2_reversed
    return p


def send_telemetry(m, t, t_boot_ms):
    # roll -10 deg (left wing down), pitch 2 deg, yaw rate -0.05 rad/s (nose left); MANUAL.
    oc.send_approach(m, t, t_boot_ms, LOSS_AT_S, custom_mode=0, roll=-0.1745, yawspeed=-0.05)


def fly(rc2_reversed, stated_reversed=None):
    params = arduplane_params(rc2_reversed)
    names = list(params)
    stated = ""
    if stated_reversed is not None:
        stated = f"[command.pwm.elevator]\nreversed = {str(stated_reversed).lower()}\n"
    extra = f'[command]\noutput = "rc-override"\nsource = "autopilot"\nmodes = ["MANUAL"]\n{stated}{oc.PAPER_TRIGGER}'
    with oc.udp_daemon("command", extra, sysid=1, compid=1) as (_, m):
        return run(m, params, names)


def run(m, params, names):
    t0 = time.time()
    k = 0
    asked, unanswered = set(), set()
    first = None
    texts = []
    offtrim = {}
    while time.time() - t0 < RUN_S and (first is None or len(offtrim) < 4) \
            and (first is None or time.time() - first[4] < 1.0):
        while time.time() - t0 >= k * 0.1:
            send_telemetry(m, k * 0.1, 1000 + k * 100)
            k += 1
        msg = m.recv_match(blocking=True, timeout=0.01)
        if msg is None:
            continue
        kind = msg.get_type()
        if kind == "PARAM_REQUEST_READ":
            name = msg.param_id
            asked.add(name)
            if msg.target_system != 1 or msg.target_component != 1:
                oc.fail(f"PARAM_REQUEST_READ to {msg.target_system}/{msg.target_component}")
            if name in params and msg.param_index == -1:
                ptype = (M.MAV_PARAM_TYPE_REAL32 if name == "RC_OVERRIDE_TIME"
                         else M.MAV_PARAM_TYPE_INT16)
                m.mav.param_value_send(name.encode(), float(params[name]), ptype,
                                       len(names), names.index(name))
            else:
                unanswered.add(name)
        elif kind == "STATUSTEXT":
            texts.append((msg.severity, msg.text))
        elif kind == "RC_CHANNELS_OVERRIDE":
            if msg.chan3_raw in (0, 65535):
                continue  # a release
            if first is None:
                first = (msg, msg.get_srcSystem(), msg.get_srcComponent(), set(asked),
                         time.time())
            # Per axis, the first value off trim (the pitch hold starts at trim).
            for i, v in enumerate([msg.chan1_raw, msg.chan2_raw, msg.chan3_raw, msg.chan4_raw]):
                if v != 1500 and i not in offtrim:
                    offtrim[i] = v
    if first is not None:
        first = (first[0], first[1], first[2], first[3], offtrim)
    return first, asked, unanswered, texts


def check_run(label, result, pitch_above):
    first, asked, unanswered, texts = result
    # The names of firmware before ArduPilot 4.7 / 4.5 are asked beside the current ones (the
    # daemon cannot know which it talks to); nothing else may be unanswered.
    older = {"SYSID_MYGCS", "LIM_PITCH_MAX", "LIM_PITCH_MIN", "LIM_ROLL_CD"}
    if set(unanswered) - older:
        oc.fail(f"{label}: asked for parameters an ArduPlane does not have: "
                f"{sorted(set(unanswered) - older)}")
    for n in ("RCMAP_PITCH", "RCMAP_ROLL", "RC2_REVERSED", "RC2_TRIM", "MAV_GCS_SYSID",
              "RC_OVERRIDE_TIME"):
        if n not in asked:
            oc.fail(f"{label}: the daemon never asked for {n} (asked {sorted(asked)})")
    if first is None:
        oc.fail(f"{label}: no escape RC_CHANNELS_OVERRIDE in {RUN_S} s; STATUSTEXT {texts}")
    msg, sysid, compid, asked_before, offtrim = first
    if (sysid, compid) != (255, 191):
        oc.fail(f"{label}: override from {sysid}/{compid}; ArduPilot takes it only from "
                "MAV_GCS_SYSID")
    for n in ("RCMAP_PITCH", "RC2_REVERSED", "RC2_TRIM", "MAV_GCS_SYSID"):
        if n not in asked_before:
            oc.fail(f"{label}: an override went out before {n} was read")
    raw = [msg.chan1_raw, msg.chan2_raw, msg.chan3_raw, msg.chan4_raw]
    ch = [offtrim.get(i, 1500) for i in range(4)]
    print(f"{label}: first escape override ch1-4 = {raw} from {sysid}/{compid}; "
          f"first value off trim per axis = {ch}")
    if pitch_above and not ch[1] > 1500:
        oc.fail(f"{label}: pull-up must be above RC2_TRIM 1500 with RC2_REVERSED = 0: {ch}")
    if not pitch_above and not ch[1] < 1500:
        oc.fail(f"{label}: pull-up must be below RC2_TRIM 1500 with RC2_REVERSED = 1: {ch}")
    if not ch[0] > 1500:
        oc.fail(f"{label}: right roll (from a left bank) must be above RC1_TRIM: {ch}")
    if not ch[3] > 1500:
        oc.fail(f"{label}: right yaw (against a left yaw rate) must be above RC4_TRIM: {ch}")
    if ch[2] != 1900:
        oc.fail(f"{label}: TOGA must be RC3_MAX 1900: {ch}")
    if any(not 1100 <= v <= 1900 for v in ch):
        oc.fail(f"{label}: outside RCn_MIN..RCn_MAX: {ch}")


def main():
    oc.require_binary()
    check_run("RC2_REVERSED=0", fly(0), pitch_above=True)
    check_run("RC2_REVERSED=1", fly(1), pitch_above=False)
    first, asked, _, texts = fly(1, stated_reversed=False)
    if first is not None:
        oc.fail(f"config says elevator not reversed, autopilot RC2_REVERSED=1: commanded anyway {first}")
    if not any(sev == M.MAV_SEVERITY_ERROR and "RC2_REVERSED" in t
               for sev, t in texts):
        oc.fail(f"no ERROR STATUSTEXT naming RC2_REVERSED on the mismatch: {texts}")
    print("mismatch: no override, ERROR STATUSTEXT names RC2_REVERSED")
    oc.ok()


if __name__ == "__main__":
    oc.main(main)

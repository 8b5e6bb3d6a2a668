#!/usr/bin/env python3
"""pymavlink decodes the daemon's caution and warning fields (STATUSTEXT, NAMED_VALUE_FLOAT) as docs/mavlink.md states them.

`shearguard demo --scenario paper-severe` (the vehicle endpoint and the daemon over loopback
UDP, in lockstep; the encounter's headwind gives a caution before the warning) writes
`demo.tlog`, every frame both ways at the vehicle's socket. pymavlink's own decoder (not
ours) reads it, and of the daemon's frames (system 1, component 191) checks:

- MAVLink: every frame decodes (no BAD_DATA); the daemon's HEARTBEAT is an onboard
  controller (MAV_TYPE 18).
- STATUSTEXT: each message's text at most 50 bytes; the caution is one message (id 0) of
  severity MAV_SEVERITY_WARNING (4), "WINDSHEAR CAUTION: INCREASING PERF F1KM -0.11" with the
  1-km F at or below -0.105 (to its two decimals); the warning's trigger line is
  MAV_SEVERITY_CRITICAL (2), below the caution's number (more severe), chunked under one
  non-zero id with chunk_seq 0, 1, 2 ... without gaps, every chunk but the last exactly 50
  bytes and the last shorter; joined it starts "WINDSHEAR ESCAPE" and carries
  "| WARNING F1KM +0.xxx |"; the clear ("WINDSHEAR CLEAR") comes after it, NOTICE (5); one
  caution, one trigger, one clear, in that order.
- NAMED_VALUE_FLOAT: every name at most 10 characters; `ws_level` is 0, 1 or 2: 1 from the
  caution to the trigger, 2 from the trigger to the clear, 0 after it; `ws_state` 2 while the
  warning is active; `ws_f` and `ws_f1km` finite and dimensionless (|F| < 1); the F1KM the
  caution and the warning quote is the `ws_f1km` published within 0.5 s of them (within 0.01:
  the 1-km mean moves by less than that in half a second); `ws_pitch` in degrees (-20 ... 30)
  and `ws_thr` a lever fraction (0 ... 1); time_boot_ms never going back.
"""
import math
import re
import sys

import oracle_common as oc
from oracle_common import M

SCENARIO = "paper-severe"
DAEMON = (1, 191)
# The 1-km mean F quoted in a text against the ws_f1km published nearest it.
F_TEXT_TOL = 0.01
F_TEXT_WINDOW_S = 0.5


def main():
    oc.require_binary()
    out = oc.workdir("alert-fields")
    oc.run_shearguard("demo", "--scenario", SCENARIO, "--out", out,
                      "--policy", f"{out}/none.onnx", "--sop", f"{out}/none.toml",
                      timeout=300)
    msgs, bad = oc.read_tlog(f"{out}/demo.tlog")
    t = oc.Report(echo=True)
    t.check(bad == 0 and len(msgs) > 1000, f"{len(msgs)} messages decoded, {bad} BAD_DATA")
    t0 = msgs[0]._timestamp
    mine = [m for m in msgs if (m.get_srcSystem(), m.get_srcComponent()) == DAEMON]
    hb = [m for m in mine if m.get_type() == "HEARTBEAT"]
    t.check(hb and all(m.type == M.MAV_TYPE_ONBOARD_CONTROLLER for m in hb),
            f"daemon HEARTBEAT type {sorted({m.type for m in hb})} (18 onboard controller)")

    # STATUSTEXT: single messages and chunked ones, reassembled by id.
    texts = []  # (t, severity, text, id, [chunk lengths])
    chunks = {}
    for m in mine:
        if m.get_type() != "STATUSTEXT":
            continue
        raw = m.text if isinstance(m.text, str) else m.text.decode("ascii", "replace")
        raw = raw.rstrip("\x00")
        if len(raw.encode()) > 50:
            t.check(False, f"STATUSTEXT longer than 50 bytes: {raw!r}")
        when = m._timestamp - t0
        if m.id == 0:
            texts.append((when, m.severity, raw, 0, [len(raw)]))
            continue
        c = chunks.setdefault(m.id, [])
        c.append((m.chunk_seq, m.severity, raw))
        if len(raw) < 50:
            seqs = [s for s, _, _ in c]
            t.check(seqs == list(range(len(c))), f"id {m.id}: chunk_seq {seqs} without gaps")
            t.check(len({s for _, s, _ in c}) == 1, f"id {m.id}: one severity for all chunks")
            texts.append((when, c[0][1], "".join(x for _, _, x in c), m.id,
                          [len(x) for _, _, x in c]))
            del chunks[m.id]
    alerts = [x for x in texts if x[2].startswith("WINDSHEAR ")]
    kinds = [x[2].split(":")[0] for x in alerts]
    t.check(kinds == ["WINDSHEAR CAUTION", "WINDSHEAR ESCAPE", "WINDSHEAR CLEAR"],
            f"alerts in order: {kinds}")
    if len(alerts) != 3:
        return t.finish()
    caution, warning, clear = alerts
    t.check(caution[1] == M.MAV_SEVERITY_WARNING == 4,
            f"caution severity {caution[1]} = MAV_SEVERITY_WARNING (4)")
    t.check(caution[3] == 0 and len(caution[2]) <= 50,
            f"caution one message (id {caution[3]}, {len(caution[2])} bytes)")
    mc = re.fullmatch(r"WINDSHEAR CAUTION: INCREASING PERF F1KM ([+-]\d\.\d\d)", caution[2])
    t.check(mc is not None, f"caution text {caution[2]!r}")
    t.check(warning[1] == M.MAV_SEVERITY_CRITICAL == 2 and warning[1] < caution[1],
            f"warning severity {warning[1]} = MAV_SEVERITY_CRITICAL (2), more severe than the caution")
    lens = warning[4]
    t.check(warning[3] != 0 and all(n == 50 for n in lens[:-1]) and lens[-1] < 50,
            f"warning chunked under id {warning[3]}: chunk lengths {lens}")
    mw = re.search(r"\| WARNING F1KM ([+-]\d\.\d\d\d) \|", warning[2])
    t.check(mw is not None, f"warning carries its level and F1KM: {warning[2]!r}")
    t.check(clear[1] == M.MAV_SEVERITY_NOTICE and caution[0] < warning[0] < clear[0],
            f"clear NOTICE ({clear[1]}) after the warning: {caution[0]:.2f} < {warning[0]:.2f} "
            f"< {clear[0]:.2f} s")

    # NAMED_VALUE_FLOAT.
    values = []  # (t, name, value, time_boot_ms)
    for m in mine:
        if m.get_type() == "NAMED_VALUE_FLOAT":
            name = m.name if isinstance(m.name, str) else m.name.decode("ascii", "replace")
            values.append((m._timestamp - t0, name.rstrip("\x00"), m.value, m.time_boot_ms))
    names = sorted({v[1] for v in values})
    t.check(values and all(len(n) <= 10 for n in names), f"names <= 10 chars: {names}")
    boots = [v[3] for v in values]
    t.check(all(b2 >= b1 for b1, b2 in zip(boots, boots[1:])), "time_boot_ms never goes back")

    def series(name, lo=-math.inf, hi=math.inf):
        return [(w, v) for w, n, v, _ in values if n == name and lo <= w < hi]

    lev = series("ws_level")
    t.check({v for _, v in lev} <= {0.0, 1.0, 2.0}, f"ws_level values {sorted({v for _, v in lev})}")
    # Published at 2 Hz: the first value after an alert may still be the tick's before it.
    slack = 0.55
    in_caution = series("ws_level", caution[0] + slack, warning[0])
    in_warning = series("ws_level", warning[0] + slack, clear[0])
    after = series("ws_level", clear[0] + slack)
    t.check(in_caution and all(v == 1.0 for _, v in in_caution),
            f"ws_level 1 from the caution to the trigger ({len(in_caution)} values)")
    t.check(in_warning and all(v == 2.0 for _, v in in_warning),
            f"ws_level 2 from the trigger to the clear ({len(in_warning)} values)")
    t.check(after and all(v == 0.0 for _, v in after), f"ws_level 0 after the clear ({len(after)})")
    st = series("ws_state", warning[0] + slack, clear[0])
    t.check(st and all(v == 2.0 for _, v in st), "ws_state 2 during the warning")
    f = series("ws_f") + series("ws_f1km")
    t.check(f and all(math.isfinite(v) and abs(v) < 1.0 for _, v in f),
            f"F estimates finite, |F| < 1 ({len(f)} values)")
    for label, when, quoted in (("caution", caution[0], mc), ("warning", warning[0], mw)):
        if quoted is None:
            continue
        near = [v for w, v in series("ws_f1km") if abs(w - when) <= F_TEXT_WINDOW_S]
        q = float(quoted.group(1))
        t.check(near and min(abs(v - q) for v in near) <= F_TEXT_TOL,
                f"{label}: F1KM {q:+.3f} in the text, ws_f1km within {F_TEXT_WINDOW_S} s: "
                f"{[round(v, 3) for v in near]}")
    q = float(mc.group(1)) if mc else 0.0
    t.check(q <= -0.10, f"caution F1KM {q:+.2f} at or below -0.105 (two decimals)")
    pitch = series("ws_pitch")
    thr = series("ws_thr")
    t.check(pitch and all(-20.0 <= v <= 30.0 for _, v in pitch),
            f"ws_pitch in degrees: {min(v for _, v in pitch):.1f} ... {max(v for _, v in pitch):.1f}")
    t.check(thr and all(0.0 <= v <= 1.0 for _, v in thr), "ws_thr a lever fraction 0 ... 1")
    return t.finish(f"caution at {caution[0]:.2f} s, warning at {warning[0]:.2f} s, "
                    f"clear at {clear[0]:.2f} s")


if __name__ == "__main__":
    oc.main(main)

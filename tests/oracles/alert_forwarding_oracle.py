#!/usr/bin/env python3
"""The daemon's caution, warning and F estimate reach ground stations unchanged through real ArduPlane SITL and MAVProxy `--out`.

In service the daemon is a companion component beside the autopilot; a ground station sees its
STATUSTEXT and NAMED_VALUE_FLOAT only if the autopilot (ArduPlane, `MAVLink_routing`) and a
router (MAVProxy) forward them. This oracle runs that path with the real programs.

Topology (loopback; N = a free SITL instance, its serial ports 5760 + 10 N and up):
    ArduPlane SITL (--sysid 2)
      SERIAL0 <--tcp-- GCS A (pymavlink, system 250): SITL boots on this first connection;
                       silent for SILENT_S s after the daemon starts, then a HEARTBEAT a second
      SERIAL1 <--tcp-- daemon link 2: the daemon as component 191 of SITL's own system
                       (link.system_id = 2), the companion's place
      SERIAL2 <--tcp-- MAVProxy (PyPI) --out udp:--> GCS B (pymavlink, listening only)
    shearguard vehicle (paper-severe, speed 1) <--udp-- daemon link 1 (the first: target
                       system 1): the aircraft whose telemetry the daemon reads, and the
                       encounter that provokes the alerts (a caution in the headwind, the
                       warning, the clear); command mode, so the escape is flown and clears.
                       (A real ArduPlane flight of SITL's small plane meets no microburst.)
    reference (pymavlink) <--udp-- daemon link 3: what the daemon sent, with receive times

Checks (PASS/FAIL each, with the numbers):
1. silent-port: while GCS A has sent nothing, ArduPilot forwards none of the daemon's
   STATUSTEXT / NAMED_VALUE_FLOAT to it (a broadcast goes only to ports with a learned route);
   within 3 s of its first HEARTBEAT they arrive (the time is reported).
2. per path (A: SITL; B: SITL then MAVProxy): every STATUSTEXT and NAMED_VALUE_FLOAT the
   daemon sent (its reference copy), from the one that reached the path first to 1 s before
   the daemon stopped, arrives from system 2 component 191, with every field equal (text bytes,
   severity, id, chunk_seq; name, time_boot_ms, the float's bits), none twice, none
   changed; latency median / p95 / max against the reference link.
3. per path: the alerts reassembled from chunks (id / chunk_seq 0, 1, 2 without gaps, every
   chunk but the last 50 bytes): "WINDSHEAR CAUTION" (severity 4, one message), "WINDSHEAR
   ESCAPE" (severity 2, chunked, "| WARNING F1KM +x.xxx |"), "WINDSHEAR CLEAR" (severity 5),
   in that order, texts equal to the reference's; `ws_level` 1, 2 and 0 after the clear,
   `ws_f1km` and `ws_f` present, the F1KM the caution and the warning quote within 0.02 of a
   `ws_f1km` this ground station got within 0.5 s; no WINDSHEAR text under another sender id.
4. mavproxy-console: MAVProxy (`--target-component=0`) prints the caution, the whole
   reassembled warning and the clear.
5. private-port: a second SITL whose daemon port is marked private (MAV2_OPTIONS = 2, "don't
   forward MAVLink to/from", ArduPilot 4.7; SERIALn_OPTIONS bit 10 before 4.7), the daemon
   linked to SITL alone: its HEARTBEAT, STATUSTEXT and NAMED_VALUE_FLOAT reach no ground
   station (the configuration to avoid; docs/mavlink.md#reaching-a-ground-station).

The MAVProxy path (B and check 4) needs requirements-interop.txt; with run.sh's core set
(SHEARGUARD_ORACLE_SET=core) and MAVProxy absent it is skipped and said so; otherwise its
absence is a failure. SKIP (exit 0) only when the SITL binary is absent or cannot execute.
Runs about 52 s. On a failure the logs stay in the printed temporary directory.
"""
import os
import re
import shutil
import statistics
import struct
import subprocess
import sys
import threading
import time
import tomllib
from collections import Counter

import oracle_common as oc
from oracle_common import mavutil

SITL_SYSID = 2
DAEMON = (SITL_SYSID, 191)
GCS_SYSID = 250
SILENT_S = 6.0
ROUTE_WITHIN_S = 3.0
READY_WITHIN_S = 40.0
EPISODE_TIMEOUT_S = 90.0
PRIVATE_BIT = 2          # MAVn_OPTIONS bit 1: don't forward MAVLink to/from
PRIVATE_S = 6.0
TAIL_S = 1.0            # messages sent this close to the daemon's stop are not counted
KINDS = ("STATUSTEXT", "NAMED_VALUE_FLOAT")
# The F1KM a text quotes against the nearest ws_f1km within 0.5 s at the ground station: in
# real time at 2 Hz the 1-km mean moves by up to about 0.01 in that time in the burst
# (0.008 measured); 0.02 still catches a wrong field, sign or scale.
F_TEXT_TOL = 0.02
F_TEXT_WINDOW_S = 0.5

T0 = time.monotonic()
REP = oc.Report(echo=True)


def now():
    return time.monotonic() - T0


def log(msg):
    print(f"[{now():6.1f} s] {msg}", flush=True)


class Link(oc.Listener):
    """A pymavlink connection read by its own thread (`oc.Listener`): every message with its
    receive time; a GCS HEARTBEAT every second once `beat` is set; `of` counts the daemon's
    (DAEMON) messages unless told another source."""

    def __init__(self, name, conn):
        super().__init__(name, conn, clock=now, heartbeat=oc.HEARTBEAT_ON_DEMAND, src=DAEMON)


def text_of(m):
    raw = m.text if isinstance(m.text, (bytes, bytearray)) else m.text.encode("latin-1")
    return bytes(raw).rstrip(b"\x00")


def key(m):
    """Every field a ground station reads, the float by its bits."""
    if m.get_type() == "STATUSTEXT":
        return ("ST", m.severity, m.id, m.chunk_seq, text_of(m))
    name = m.name if isinstance(m.name, str) else m.name.decode("ascii", "replace")
    return ("NV", name.rstrip("\x00"), m.time_boot_ms, struct.pack("<f", m.value))


def reassemble(entries):
    """[(t of the last chunk, severity, text, id, [chunk lengths], chunk_seqs ok)] from
    STATUSTEXT (t, msg), chunks joined by id."""
    out, pending = [], {}
    for t, m in entries:
        txt = text_of(m)
        if m.id == 0:
            out.append((t, m.severity, txt.decode("ascii", "replace"), 0, [len(txt)], True))
            continue
        c = pending.setdefault(m.id, [])
        c.append((m.chunk_seq, m.severity, txt))
        if len(txt) < 50:
            seqs = [s for s, _, _ in c]
            good = seqs == list(range(len(c))) and len({s for _, s, _ in c}) == 1
            out.append((t, c[0][1], b"".join(x for _, _, x in c).decode("ascii", "replace"),
                        m.id, [len(x) for _, _, x in c], good))
            del pending[m.id]
    return out


def toml_value(v):
    return f'"{v}"' if isinstance(v, str) else repr(float(v))


def daemon_config(tmp, vport, s0, rport):
    with open(oc.REPO / "scenarios" / "paper-severe.toml", "rb") as f:
        det = tomllib.load(f).get("detector", {})
    path = os.path.join(tmp, "daemon.toml")
    with open(path, "w") as f:
        f.write(
            "[[link]]\n"
            f'address = "udpout:127.0.0.1:{vport}"\n'
            f"system_id = {SITL_SYSID}\n"
            "target_system = 1\ntarget_component = 1\n"
            "[[link]]\n"
            f'address = "tcpout:127.0.0.1:{s0}"\n'
            "[[link]]\n"
            f'address = "udpout:127.0.0.1:{rport}"\n'
            '[guidance]\nmode = "command"\n'
            '[command]\noutput = "rc-override"\nmodes = ["MANUAL"]\n'
            "[detector]\n" + "".join(f"{k} = {toml_value(v)}\n" for k, v in det.items()))
    return path


def have_mavproxy():
    try:
        import MAVProxy  # noqa: F401
        return True
    except ImportError:
        return False


def check_path(label, link, ref, t_stop):
    """Checks 2 and 3 for one ground-station path; returns the latencies."""
    got = link.of(KINDS)
    if not got:
        REP.check(False, f"no STATUSTEXT or NAMED_VALUE_FLOAT from {DAEMON} arrived",
                  name=f"{label}-complete")
        return None
    # The reference counts from the daemon's copy of the path's first arrival (before it, the
    # daemon's link to SITL may not have been up, or the port had no route yet) to TAIL_S
    # before the daemon stopped.
    k0 = key(got[0][1])
    copies = [t for t, m in ref.of(KINDS, until=got[0][0]) if key(m) == k0]
    t_first = copies[-1] if copies else got[0][0]
    sent = ref.of(KINDS, since=t_first, until=t_stop - TAIL_S)
    by_key = {}
    for t, m in got:
        by_key.setdefault(key(m), []).append(t)
    ref_keys = {key(m) for _, m in ref.of(KINDS)}
    lat, missing = [], []
    for t, m in sent:
        ts = by_key.get(key(m))
        if not ts:
            missing.append((round(t, 2), key(m)[:4]))
            continue
        lat.append(ts.pop(0) - t)
    # A frame forwarded twice: more copies at the ground station than the daemon sent.
    c_got = Counter(key(m) for _, m in got)
    c_ref = Counter(key(m) for _, m in ref.of(KINDS))
    twice = sum(max(0, c - c_ref[k]) for k, c in c_got.items() if k in c_ref)
    changed = [k[:4] for k in by_key if k not in ref_keys]
    n_st = sum(1 for _, m in sent if m.get_type() == "STATUSTEXT")
    stats = (f"median {1e3 * statistics.median(lat):.1f} ms, p95 "
             f"{1e3 * sorted(lat)[int(0.95 * (len(lat) - 1))]:.1f} ms, max "
             f"{1e3 * max(lat):.1f} ms" if lat else "no latency")
    REP.check(not missing and not changed and twice == 0 and len(sent) > 50,
              f"{len(sent) - len(missing)}/{len(sent)} sent arrived ({n_st} STATUSTEXT, "
              f"{len(sent) - n_st} NAMED_VALUE_FLOAT) with every field equal; missing "
              f"{len(missing)} {missing[:3]}; changed {len(changed)} {changed[:3]}; twice "
              f"{twice}; latency {stats}", name=f"{label}-complete")

    texts = reassemble(link.of(("STATUSTEXT",)))
    ref_texts = reassemble(ref.of(("STATUSTEXT",)))
    alerts = [x for x in texts if x[2].startswith("WINDSHEAR ")]
    ref_alerts = [x for x in ref_texts if x[2].startswith("WINDSHEAR ")]
    kinds = [x[2].split(":")[0] for x in alerts]
    good = kinds == ["WINDSHEAR CAUTION", "WINDSHEAR ESCAPE", "WINDSHEAR CLEAR"]
    detail = f"alerts {kinds}"
    if good:
        c, w, cl = alerts
        good = (c[1] == 4 and c[3] == 0 and w[1] == 2 and w[3] != 0 and w[5]
                and all(n == 50 for n in w[4][:-1]) and w[4][-1] < 50 and cl[1] == 5
                and re.search(r"\| WARNING F1KM [+-]\d\.\d{3} \|", w[2]) is not None
                and [x[1:5] for x in alerts] == [x[1:5] for x in ref_alerts])
        detail += (f"; caution sev {c[1]} id {c[3]} {c[2]!r}; warning sev {w[1]} id {w[3]} "
                   f"chunks {w[4]} {w[2][:60]!r}...; clear sev {cl[1]}; equal to the "
                   f"reference {[x[1:5] for x in alerts] == [x[1:5] for x in ref_alerts]}")
    other = [(m.get_srcSystem(), m.get_srcComponent()) for _, m in link.of(("STATUSTEXT",),
                                                                          src=None)
             if text_of(m).startswith(b"WINDSHEAR") and
             (m.get_srcSystem(), m.get_srcComponent()) != DAEMON]
    nv = [(t, key(m)[1], m.value) for t, m in link.of(("NAMED_VALUE_FLOAT",))]
    levels = [v for _, n, v in nv if n == "ws_level"]
    after = [v for t, n, v in nv if n == "ws_level" and alerts and t > alerts[-1][0] + 0.6]
    names = sorted({n for _, n, _ in nv})
    good = (good and not other and 1.0 in levels and 2.0 in levels and after
            and all(v == 0.0 for v in after) and {"ws_f", "ws_f1km", "ws_state"} <= set(names))
    f1 = [v for _, n, v in nv if n == "ws_f1km"]
    # The F1KM each text quotes against the ws_f1km this ground station got within 0.5 s of it.
    quoted = []
    pats = (r"F1KM ([+-]\d\.\d\d)$", r"\| WARNING F1KM ([+-]\d\.\d{3}) \|")
    for x, pat in zip(alerts[:2], pats):
        q = re.search(pat, x[2])
        near = [v for t, n, v in nv if n == "ws_f1km" and abs(t - x[0]) <= F_TEXT_WINDOW_S]
        quoted.append((float(q.group(1)) if q else None,
                       min((abs(v - float(q.group(1))) for v in near), default=None) if q
                       else None))
    good = good and len(quoted) == 2 and all(d is not None and d <= F_TEXT_TOL for _, d in quoted)
    detail += f"; F1KM quoted / nearest ws_f1km within {F_TEXT_WINDOW_S} s " + ", ".join(
        f"{q:+.3f} / {d:.4f}" if d is not None else f"{q} / none" for q, d in quoted)
    REP.check(good, f"{detail}; WINDSHEAR under other ids {sorted(set(other))}; ws_level "
              f"values {sorted(set(levels))}, 0 in all {len(after)} after the clear; names "
              f"{names}; ws_f1km {min(f1, default=0):+.3f} ... {max(f1, default=0):+.3f}",
              name=f"{label}-alerts")
    return lat


def start_sitl(sitl, parm, tmp, procs, n, label, extra_defaults=None):
    """SITL instance `n` (system SITL_SYSID) in tmp/label, and a pymavlink connection to its
    SERIAL0 (SITL boots on it), or None when SERIAL0 never opened within 40 s."""
    sdir = os.path.join(tmp, label)
    os.mkdir(sdir)
    defaults = parm if extra_defaults is None else f"{parm},{extra_defaults}"
    sp = subprocess.Popen([sitl, "--model", "plane", "--speedup", "1", "--defaults", defaults,
                           "-I", str(n), "-w", "--sysid", str(SITL_SYSID)], cwd=sdir,
                          stdout=open(os.path.join(tmp, f"{label}.log"), "w"),
                          stderr=subprocess.STDOUT)
    procs.append(sp)
    end = time.monotonic() + 40
    while time.monotonic() < end and sp.poll() is None:
        try:
            return mavutil.mavtcp(f"127.0.0.1:{5760 + 10 * n}", source_system=GCS_SYSID,
                                  source_component=190, retries=0)
        except OSError:
            time.sleep(0.1)
    return None


def private_port(sitl, parm, tmp, procs, links):
    """Check 5: the daemon's port marked private (MAV2_OPTIONS bit 1, "don't forward MAVLink
    to/from": SERIAL1 is the second MAVLink channel) hides the daemon from every ground station."""
    n = oc.pick_sitl_instance()
    rport = oc.free_port()
    extra = os.path.join(tmp, "private.parm")
    with open(extra, "w") as f:
        f.write(f"MAV2_OPTIONS {PRIVATE_BIT}\n")
    ref = Link("reference-private", mavutil.mavlink_connection(
        f"udpin:127.0.0.1:{rport}", source_system=GCS_SYSID, source_component=190))
    links.append(ref)
    conn = start_sitl(sitl, parm, tmp, procs, n, "sitl-private", extra)
    if conn is None:
        REP.check(False, "SITL (MAV2_OPTIONS 2) never opened SERIAL0", name="private-port")
        return
    gcs = Link("gcs-private", conn)
    links.append(gcs)
    gcs.beat.set()
    cfg = os.path.join(tmp, "daemon-private.toml")
    with open(cfg, "w") as f:
        f.write(f'[[link]]\naddress = "tcpout:127.0.0.1:{5762 + 10 * n}"\n'
                f"system_id = {SITL_SYSID}\ntarget_system = {SITL_SYSID}\n"
                f'[[link]]\naddress = "udpout:127.0.0.1:{rport}"\n')
    dmn = oc.daemon(cfg, stderr=open(os.path.join(tmp, "daemon-private.log"), "w"))
    procs.append(dmn)
    t_d = now()
    time.sleep(PRIVATE_S)
    t_end = now()
    # The daemon heard SITL (its link is up) and published; GCS A got none of it.
    heard = len(ref.of(("HEARTBEAT",), src=(SITL_SYSID, 1), since=t_d))
    sent = len(ref.of(KINDS + ("HEARTBEAT",), since=t_d, until=t_end))
    got = len(gcs.of(KINDS + ("HEARTBEAT",), since=t_d, until=t_end))
    own = len(gcs.of(("HEARTBEAT",), src=(SITL_SYSID, 1), since=t_d, until=t_end))
    oc.stop(dmn, 10)
    REP.check(heard > 0 and sent > 0 and got == 0 and own > 0,
              f"MAV2_OPTIONS = {PRIVATE_BIT} on the daemon's port, {PRIVATE_S:.0f} s: the daemon "
              f"heard {heard} SITL HEARTBEATs (routed to its reference link) and sent {sent} "
              f"frames; the ground station on SERIAL0 got {got} of them and {own} of SITL's "
              "own HEARTBEATs", name="private-port")


def main():
    sitl, parm = oc.require_sitl()
    oc.require_binary()
    want_mpx = have_mavproxy()
    if not want_mpx and os.environ.get("SHEARGUARD_ORACLE_SET") != "core":
        oc.fail("MAVProxy is not importable (requirements-interop.txt); only the core set "
                "(SHEARGUARD_ORACLE_SET=core) may leave its path out")
    tmp = oc.workdir("sg-fwd-")
    procs, links = [], []
    ok = False
    try:
        ok = run(sitl, parm, tmp, procs, links, want_mpx)
        if ok:
            oc.terminate_all(procs)
            private_port(sitl, parm, tmp, procs, links)
    finally:
        for link in links:
            link.close()
        oc.terminate_all(procs)
        failed = REP.failures
        if ok and not failed:
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            print(f"{oc.NAME}: logs kept in {tmp}", file=sys.stderr)
    if not ok:
        REP.fail("run incomplete")
    return REP.finish(f"{now():.0f} s")


def run(sitl, parm, tmp, procs, links, want_mpx):
    n = oc.pick_sitl_instance()
    s0, s1, s2 = 5760 + 10 * n, 5762 + 10 * n, 5763 + 10 * n
    vport, rport, qport = oc.free_port(), oc.free_port(), oc.free_port()
    log(f"SITL instance {n} (sysid {SITL_SYSID}; GCS A on SERIAL0 {s0}, the daemon on SERIAL1 "
        f"{s1}, MAVProxy on SERIAL2 {s2} --out udp {qport}); vehicle udp {vport}; "
        f"reference udp {rport}; work dir {tmp}")
    ref = Link("reference", mavutil.mavlink_connection(
        f"udpin:127.0.0.1:{rport}", source_system=GCS_SYSID, source_component=190))
    links.append(ref)
    gcs = start_sitl(sitl, parm, tmp, procs, n, "sitl")
    if gcs is None:
        REP.fail("SITL never opened SERIAL0 within 40 s")
        return False
    gcs = Link("gcs-a", gcs)
    links.append(gcs)

    def sitl_heard(link):
        return link.of(("HEARTBEAT",), src=(SITL_SYSID, 1))

    end = time.monotonic() + 30
    while not sitl_heard(gcs) and time.monotonic() < end:
        time.sleep(0.1)
    if not sitl_heard(gcs):
        REP.fail("no HEARTBEAT from SITL on SERIAL0 within 30 s of connecting")
        return False
    log("SITL booted")

    mpx, gcs_b, mout = None, None, []
    if want_mpx:
        gcs_b = Link("gcs-b", mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{qport}", source_system=GCS_SYSID + 1, source_component=190))
        links.append(gcs_b)
        mpx = subprocess.Popen(
            [sys.executable, "-m", "MAVProxy.mavproxy", f"--master=tcp:127.0.0.1:{s2}",
             f"--out=udp:127.0.0.1:{qport}", "--non-interactive",
             f"--target-system={SITL_SYSID}", "--target-component=0",
             f"--state-basedir={tmp}", "--default-modules=link"],
            cwd=tmp, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            errors="replace")
        procs.append(mpx)
        threading.Thread(target=lambda: mout.extend(mpx.stdout), daemon=True).start()
        end = time.monotonic() + 30
        while not sitl_heard(gcs_b) and time.monotonic() < end:
            time.sleep(0.1)
        if not sitl_heard(gcs_b):
            REP.fail(f"MAVProxy did not pass SITL's HEARTBEAT to GCS B within 30 s: "
                     f"{''.join(mout)[-1500:]}")
            return False
        log("MAVProxy forwards SITL to GCS B")
    else:
        log("MAVProxy path left out: MAVProxy not installed (SHEARGUARD_ORACLE_SET=core)")

    # The encounter and the daemon, started together (the daemon reads the vehicle's RC
    # parameters at connect; the episode's clock runs from the vehicle's start).
    veh = oc.shearguard("vehicle", "--scenario", "paper-severe", "--speed", "1",
                        "--exit-at-end", "--link", f"udpin:127.0.0.1:{vport}")
    procs.append(veh)
    dlog = open(os.path.join(tmp, "daemon.log"), "w")
    dmn = oc.daemon(daemon_config(tmp, vport, s1, rport), stderr=dlog)
    procs.append(dmn)
    t_d = now()
    log(f"vehicle and daemon started; GCS A silent for {SILENT_S:.0f} s")

    # 1. The silent port, then the first HEARTBEAT.
    time.sleep(SILENT_S)
    t_silent_end = now()
    sitl_own = len(gcs.of(("HEARTBEAT",), src=(SITL_SYSID, 1), since=t_d))
    daemon_sent = len(ref.of(KINDS, since=t_d, until=t_silent_end))
    silent_got = len(gcs.of(KINDS, until=t_silent_end))
    silent_hb = len(gcs.of(("HEARTBEAT",), until=t_silent_end))
    gcs.beat.set()
    first = None
    end = time.monotonic() + ROUTE_WITHIN_S + 2
    while first is None and time.monotonic() < end:
        got = gcs.of(KINDS, since=t_silent_end)
        first = got[0][0] if got else None
        time.sleep(0.05)
    t_beat = gcs.first_beat or t_silent_end
    REP.check(sitl_own > 0 and daemon_sent > 0 and silent_got == 0 and first is not None
              and first - t_beat <= ROUTE_WITHIN_S,
              f"silent {SILENT_S:.0f} s: SITL's own HEARTBEAT {sitl_own}, the daemon sent "
              f"{daemon_sent} STATUSTEXT/NAMED_VALUE_FLOAT, GCS A got {silent_got} of them "
              f"and {silent_hb} of its HEARTBEATs; after GCS A's first HEARTBEAT the first "
              + ("never came" if first is None else f"came {first - t_beat:.2f} s later"),
              name="silent-port")

    try:
        _, verr = veh.communicate(timeout=EPISODE_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        REP.fail(f"the vehicle did not finish its episode in {EPISODE_TIMEOUT_S:.0f} s")
        return False
    ep = re.search(r"stopped at t = ([0-9.]+) s \(episode over\)", verr)
    log(f"vehicle: {ep.group(0) if ep else verr.strip()[-300:]}")
    time.sleep(2.0)
    t_stop = now()
    code, _ = oc.stop(dmn, 10)
    log(f"daemon stopped (exit {code})")
    time.sleep(0.5)
    for link in links:
        link.stop.set()

    lat_a = check_path("sitl", gcs, ref, t_stop)
    if gcs_b is not None:
        check_path("mavproxy", gcs_b, ref, t_stop)
        oc.stop(mpx, 10)
        console = "".join(mout)
        with open(os.path.join(tmp, "mavproxy.txt"), "w") as f:
            f.write(console)
        ref_alerts = [x for x in reassemble(ref.of(("STATUSTEXT",)))
                      if x[2].startswith("WINDSHEAR ")]
        shown = [f"AP: {x[2]}" in console for x in ref_alerts]
        REP.check(len(ref_alerts) == 3 and all(shown),
                  f"MAVProxy printed {sum(shown)}/{len(ref_alerts)} alerts whole "
                  f"({[x[2][:30] for x in ref_alerts]})", name="mavproxy-console")
    # For the record: the daemon's frames on its SITL link, by sequence number at GCS A.
    seqs = [m.get_seq() for _, m in gcs.msgs if (m.get_srcSystem(), m.get_srcComponent())
            == DAEMON]
    gaps = sum((b - a - 1) % 256 for a, b in zip(seqs, seqs[1:]))
    REP.note(f"GCS A: {len(seqs)} frames from {DAEMON}, {gaps} sequence numbers not seen "
             "(the daemon's addressed frames on that link are not for GCS A)")
    if lat_a:
        REP.note(f"SITL path latency over {len(lat_a)} messages: median "
                 f"{1e3 * statistics.median(lat_a):.1f} ms, max {1e3 * max(lat_a):.1f} ms")
    return True


if __name__ == "__main__":
    oc.main(main)

#!/usr/bin/env python3
"""`shearguard daemon` against real ArduPlane SITL: stream rates, conventions, quiet ground, FBWA escape.

`shearguard daemon` against a real ArduPlane SITL (the autopilot's own code, its built-in
`plane` model, real time), with a pymavlink ground station attached on another SITL port
throughout. One SITL instance serves the whole run; the daemon (command mode, procedure,
rc-override, conventions from the autopilot, `[command] modes = ["FBWA"]`, `[gate]` 15.24 m and
12 m/s for this small plane) runs three times: default detector on the ground, then a forced
escape on the ground (reported only), then a forced escape in flight.

Topology (loopback; N = a free SITL instance, ports 5760 + 10 N and up):
    daemon --tcpout--> SITL SERIAL0 (5760+10N)      SITL boots on this first connection
    daemon --udpout--> this script (a second [[link]]: the daemon routes the autopilot's
                       traffic there, so what SITL sends on the daemon's own link -- the rates
                       the daemon asked for -- is counted as it reaches the daemon; the
                       daemon's own broadcasts, STATUSTEXT and NAMED_VALUE_FLOAT, come too)
    ground station (pymavlink, system 250: never overrides) --tcp--> SITL SERIAL1 (5762+10N):
                       heartbeats, modes, arming, parameters; RC_CHANNELS at 20 Hz (the RC
                       inputs, overrides included), ATTITUDE at 25 Hz

Checks (each printed as PASS/FAIL with the measured numbers; exit 1 if any failed):
1. streams-after-late-autopilot: the daemon is started 2 s before SITL exists; within 10 s of
   SITL's first HEARTBEAT, ATTITUDE, VFR_HUD and GLOBAL_POSITION_INT arrive on the daemon's link
   at >= 8 Hz each over one 2-s window (stream_rate_hz = 10; SITL's own default is 1-2 Hz).
2. conventions-read: the daemon says (STATUSTEXT from 1/191, or its log) "COMMANDS READY"
   naming MAV_GCS_SYSID.
3. ground-quiet: default detector; SITL booted, disarmed through the EKF alignment and 10 s
   after it, then ARMED in FBWA at idle for 50 s (80 s on the ground, 60 of them aligned): no
   STATUSTEXT with "WINDSHEAR" from anyone, RC_CHANNELS ch1-4 at SITL's own RC values in every
   sample (no override took effect), and the daemon's "commands N" at shutdown is 0.
4. fbwa-escape: take-off in TAKEOFF mode (TKOFF_ALT 100 m); once it has levelled off above 90 m
   the forced-escape daemon is started and, as soon as it says COMMANDS READY, mode FBWA. Over
   20 s: pitch within +-2 deg of the daemon's demand (NAMED_VALUE_FLOAT ws_pitch) from 2 s after
   the demand's ramp has ended (a hold of >= 8 s), ch2 at an end (1000 or 2000 +-5 us) in < 10 %
   of the RC_CHANNELS samples, |ATTITUDE.pitchspeed| < 40 deg/s throughout.
5. release-on-sigterm: SIGTERM during the escape; RC_CHANNELS ch2/ch3 back to SITL's own RC
   values (or at least both off the daemon's last override) within 0.5 s.
6. fbwa-law: LOITER until level again at the take-off's airspeed (ArduPlane's own TECS: after
   the release the plane glides at SITL's idle RC throttle), then a fourth daemon with
   `controller = "toga-pitch:6"` (a law, under the daemon's monitor) and the same forcing, and
   FBWA once it says COMMANDS READY; over 15 s its FBWA demand (NAMED_VALUE_FLOAT ws_dem) ends
   within 0.5 deg of the law's 6 deg (not the procedure's target, ws_pitch, which it still
   advises), and the pitch follows it within +-2 deg from 2 s after the demand has settled.
The forced escape is `[guidance] forced_escape = true` where the daemon takes it (`daemon
--check`), else a detector that always warns (1-km mean F >= -1, armed below 5000 m).

SKIP (exit 0) only when the SITL binary is absent or cannot execute: $SHEARGUARD_SITL, else
<repo>/../shared/sitl/arduplane, else /work/shared/sitl/arduplane (plane.parm beside it).
Runs about 2 min 50 s. On a failure the logs stay in the printed temporary directory.
"""
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time

import oracle_common as oc
from oracle_common import M, mavutil

NAME = "arduplane_sitl_oracle"
BIN = oc.BIN

FBWA, LOITER, TAKEOFF, INITIALISING = oc.FBWA, oc.LOITER, oc.TAKEOFF, oc.INITIALISING
MODE_NAMES = oc.PLANE_MODES
GCS_SYSID = 250          # this script's ground station (not MAV_GCS_SYSID: never overrides)
STREAM_RATE_HZ = 10.0    # asked of the daemon
MIN_RATE_HZ = 8.0
RATE_WINDOW_S = 2.0
STREAMS_WITHIN_S = 10.0
DISARMED_AFTER_EKF_S = 10.0
ARMED_GROUND_S = 50.0
TKOFF_ALT_M = 100.0
FBWA_AT_M = 90.0       # FBWA once the take-off has levelled off above this
LEVEL_DEG = 6.0
ESCAPE_S = 20.0
SETTLE_S = 2.0           # after the demand's ramp ends, for FBWA's pitch loop to follow
PITCH_TOL_DEG = 2.0
PITCH_RATE_MAX_DPS = 40.0
END_FRACTION_MAX = 0.10
RELEASE_WITHIN_S = 0.5

LAW = "toga-pitch:6"     # the law flown in FBWA after the procedure (check 6)
LAW_PITCH_DEG = 6.0
LAW_ESCAPE_S = 15.0
DEMAND_TOL_DEG = 0.5

CHECKS = ("streams-after-late-autopilot", "conventions-read", "ground-quiet", "fbwa-escape",
          "release-on-sigterm", "fbwa-law")

T0 = time.monotonic()
REP = oc.Report(echo=True)  # (name, ok, text) in REP.results


def now():
    return time.monotonic() - T0


def log(msg):
    print(f"[{now():6.1f} s] {msg}", flush=True)


def check(name, ok, text):
    REP.check(ok, text, name=name)


class Link(oc.Listener):
    """A pymavlink connection read by its own thread (`oc.Listener`): every message is kept with
    its local receive time, a GCS HEARTBEAT each second throughout; sends go through one lock;
    `of` and `latest` read the autopilot's (1, 1) messages unless told another source."""

    def __init__(self, name, conn):
        super().__init__(name, conn, clock=now, heartbeat=oc.HEARTBEAT_ALWAYS, src=(1, 1))

    def command(self, cmd, *params):
        p = list(params) + [0.0] * (7 - len(params))
        self.send(lambda mav: mav.command_long_send(1, 1, cmd, 0, *p))


class Daemon:
    """`shearguard daemon --config FILE`, its stderr kept line by line with receive times."""

    def __init__(self, label, cfg_path, log_path):
        self.label = label
        self.lines = []  # (t, line)
        self.log = open(log_path, "w")
        self.proc = oc.daemon(cfg_path, stdout=subprocess.DEVNULL, errors="replace")
        self.started = now()
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self):
        for line in self.proc.stderr:
            self.lines.append((now(), line.rstrip("\n")))
            self.log.write(line)
            self.log.flush()

    def alive(self):
        return self.proc.poll() is None

    def sigterm(self):
        """SIGTERM, wait up to 10 s; returns (exit code or None, seconds to exit)."""
        t = now()
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            rc = self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            rc = None
        dt = now() - t
        self.thread.join(2)
        return rc, dt

    def kill(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=10)

    def text(self):
        return "\n".join(line for _, line in self.lines)

    def tail(self, n=15):
        return "\n".join(f"    {line}" for _, line in self.lines[-n:])


# The forced escape, in the order tried (`daemon --check` picks the first the daemon takes):
# the daemon's own test switch, else a detector that always warns (the 1-km mean F is always
# >= -1; armed below 5000 m).
FORCINGS = (
    ("[guidance] forced_escape = true", {"guidance": "forced_escape = true\n"}),
    ("[detector] f_mean_at_least = -1, armed_below_m = 5000",
     {"detector": "[detector]\nf_mean_at_least = -1.0\narmed_below_m = 5000.0\n"}),
)


def daemon_config(s0_port, udp_port, forcing=None, controller="procedure"):
    f = forcing or {}
    return (
        "[[link]]\n"
        f'address = "tcpout:127.0.0.1:{s0_port}"\n'
        f"stream_rate_hz = {STREAM_RATE_HZ}\n"
        "[[link]]\n"
        f'address = "udpout:127.0.0.1:{udp_port}"\n'
        "[guidance]\n"
        'mode = "command"\n'
        f'controller = "{controller}"\n'
        + f.get("guidance", "")
        + "[command]\n"
        'output = "rc-override"\n'
        'source = "autopilot"\n'
        'modes = ["FBWA"]\n'
        "[gate]\n"
        "min_height_m = 15.24\n"
        "min_airspeed_mps = 12.0\n"
        + f.get("detector", "")
    )


def write_config(tmp, label, s0, udp, forcing=None, controller="procedure"):
    """The file and, when `daemon --check` refuses it, its message (else None)."""
    cfg = os.path.join(tmp, f"{label}.toml")
    with open(cfg, "w") as f:
        f.write(daemon_config(s0, udp, forcing, controller))
    try:
        r = subprocess.run([BIN, "daemon", "--config", cfg, "--check"], stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, text=True, timeout=60, errors="replace")
    except subprocess.TimeoutExpired:
        return cfg, "`daemon --check` did not finish in 60 s"
    return cfg, (None if r.returncode == 0 else r.stdout.strip()[-600:])


def heartbeat_mode(gcs):
    _, hb = gcs.latest("HEARTBEAT")
    if hb is None:
        return None, False
    return hb.custom_mode, bool(hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)


def wait_for(pred, timeout, step=0.1):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        v = pred()
        if v:
            return v
        time.sleep(step)
    return pred()


def set_mode(gcs, mode, timeout=10.0):
    """DO_SET_MODE until the HEARTBEAT shows it; the time it was first seen, or None."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        gcs.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode)
        t_sent = now()
        got = wait_for(lambda: [t for t, m in gcs.of("HEARTBEAT", since=t_sent)
                                if m.custom_mode == mode], 1.5)
        if got:
            return got[0]
    return None


def set_param(gcs, name, value, timeout=6.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        t_sent = now()
        gcs.send(lambda mav: mav.param_set_send(1, 1, name.encode(), float(value),
                                                M.MAV_PARAM_TYPE_REAL32))
        got = wait_for(lambda: [m for _, m in gcs.of("PARAM_VALUE", since=t_sent)
                                if m.param_id == name], 1.0)
        if got and abs(got[-1].param_value - value) < 1e-3:
            return True
    return False


def statustexts(links, src=None, since=None, until=None):
    """STATUSTEXT (t, sys, comp, severity, text) from every link, chunks joined by id, each
    message once (the same text arriving on two links within 0.5 s is one)."""
    out = []
    for link in links:
        chunks = {}
        for t, m in link.of("STATUSTEXT", src=src, since=since, until=until):
            key = (m.get_srcSystem(), m.get_srcComponent(), getattr(m, "id", 0))
            if key[2] and key in chunks and getattr(m, "chunk_seq", 0) > 0:
                chunks[key][4] += m.text
                continue
            entry = [t, key[0], key[1], m.severity, m.text]
            if key[2]:
                chunks[key] = entry
            out.append(entry)
    out.sort(key=lambda e: e[0])
    uniq = []
    for e in out:
        if not any(u[1:] == e[1:] and abs(u[0] - e[0]) < 0.5 for u in uniq[-20:]):
            uniq.append(e)
    return [tuple(e) for e in uniq]


def rc4(m):
    return (m.chan1_raw, m.chan2_raw, m.chan3_raw, m.chan4_raw)


def rate_window(times_by_kind, start, end):
    """Earliest window [a, a + RATE_WINDOW_S] with start <= a, a + w <= end, in which every kind
    arrives at >= MIN_RATE_HZ; (a, {kind: Hz}) or (None, rates of the best window)."""
    w = RATE_WINDOW_S
    best = None
    a = start
    while a + w <= end + 1e-9:
        rates = {k: sum(1 for t in ts if a <= t < a + w) / w for k, ts in times_by_kind.items()}
        if all(r >= MIN_RATE_HZ for r in rates.values()):
            return a, rates
        if best is None or min(rates.values()) > min(best.values()):
            best = rates
        a += 0.05
    return None, best or {}


def interp(series, t):
    """The value of a (t, v) series at t: linear between neighbours, else the nearest earlier."""
    prev = None
    for ts, v in series:
        if ts >= t:
            if prev is None:
                return None
            t0, v0 = prev
            return v0 + (v - v0) * (t - t0) / (ts - t0) if ts > t0 else v
        prev = (ts, v)
    return prev[1] if prev is not None else None


def transcript(path, links):
    """Every STATUSTEXT and every HEARTBEAT mode/arming change, per link, for the record."""
    with open(path, "w") as f:
        f.write("# seconds since the oracle started; link; source; message\n")
        for link in links:
            last = None
            for t, m in list(link.msgs):
                kind = m.get_type()
                src = f"{m.get_srcSystem()}/{m.get_srcComponent()}"
                if kind == "STATUSTEXT":
                    f.write(f"{t:8.2f} {link.name} {src} STATUSTEXT sev {m.severity} "
                            f"id {getattr(m, 'id', 0)}.{getattr(m, 'chunk_seq', 0)} {m.text}\n")
                elif kind == "HEARTBEAT" and src == "1/1":
                    state = (m.custom_mode, bool(m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED))
                    if state != last:
                        f.write(f"{t:8.2f} {link.name} {src} HEARTBEAT mode "
                                f"{MODE_NAMES.get(state[0], state[0])} armed {state[1]}\n")
                        last = state


def main():
    sitl, parm = oc.require_sitl()
    oc.require_binary()

    tmp = oc.workdir("sg-sitl-oracle-")
    procs, links = [], []
    ok = False
    try:
        ok = run(sitl, parm, tmp, procs, links)
    finally:
        for link in links:
            link.stop.set()
        try:
            transcript(os.path.join(tmp, "transcript.txt"), links)
        except Exception as e:
            print(f"{NAME}: transcript: {e}", file=sys.stderr)
        for link in links:
            link.close()
        for p in procs:
            if isinstance(p, Daemon):
                try:
                    p.kill()
                except Exception as e:  # noqa: BLE001  (keep killing the others)
                    print(f"{NAME}: cleanup: {e}", file=sys.stderr)
        oc.terminate_all([p for p in procs if not isinstance(p, Daemon)])
        done = REP.names()
        for n in CHECKS:
            if n not in done:
                check(n, False, "not reached (the run stopped earlier)")
        failed = REP.failed_names()
        if ok and not failed:
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            print(f"{NAME}: logs (daemon, SITL, transcript.txt) kept in {tmp}", file=sys.stderr)
    print(f"{NAME}: {len(REP.results) - len(failed)}/{len(REP.results)} checks passed in "
          f"{now():.0f} s")
    if failed or not ok:
        oc.fail(', '.join(failed) or 'run incomplete')
    oc.ok()


def run(sitl, parm, tmp, procs, links):
    n = oc.pick_sitl_instance()
    s0, s1 = 5760 + 10 * n, 5762 + 10 * n
    udp = oc.free_port()
    log(f"SITL instance {n} (SERIAL0 tcp {s0}, ground station on SERIAL1 tcp {s1}); "
        f"daemon's second link udp {udp}; work dir {tmp}")

    # The daemon's second link: this end listens, the daemon sends to it.
    dl = Link("daemon-udp", mavutil.mavlink_connection(
        f"udpin:127.0.0.1:{udp}", source_system=GCS_SYSID, source_component=190))
    links.append(dl)

    # ---- Phase A: the default detector, daemon started before SITL listens.
    cfg1, refused = write_config(tmp, "daemon-default", s0, udp)
    if refused:
        check("daemon-config", False, f"`daemon --check` refuses the configuration:\n{refused}")
        return False
    d1 = Daemon("daemon-default", cfg1, os.path.join(tmp, "daemon-default.log"))
    procs.append(d1)
    time.sleep(2.0)
    if not d1.alive():
        check("daemon-start", False, f"the daemon exited (rc {d1.proc.returncode}) before SITL "
              f"was started:\n{d1.tail()}")
        return False
    if not oc.port_free(s0, socket.SOCK_STREAM):
        check("daemon-start", False, f"port {s0} is taken before SITL starts")
        return False
    sitl_dir = os.path.join(tmp, "sitl")
    os.mkdir(sitl_dir)
    t_sitl = now()
    sitl_log = open(os.path.join(tmp, "sitl.log"), "w")
    sp = subprocess.Popen([sitl, "--model", "plane", "--speedup", "1", "--defaults", parm,
                           "-I", str(n), "-w"], cwd=sitl_dir, stdout=sitl_log,
                          stderr=subprocess.STDOUT)
    procs.append(sp)
    log(f"daemon started {t_sitl - d1.started:.1f} s before SITL")

    # The ground station: SERIAL1 listens once SITL has booted (on the daemon's connection).
    gcs = None
    end = time.monotonic() + 40
    while gcs is None and time.monotonic() < end:
        if sp.poll() is not None:
            break
        try:
            gcs = mavutil.mavtcp(f"127.0.0.1:{s1}", source_system=GCS_SYSID,
                                 source_component=190, retries=0)
        except OSError:
            time.sleep(0.1)
    if gcs is None:
        check("streams-after-late-autopilot", False,
              f"SITL never booted (no SERIAL1 within 40 s: the daemon did not connect to "
              f"SERIAL0?); daemon log:\n{d1.tail()}")
        return False
    gcs = Link("gcs", gcs)
    links.append(gcs)
    hb = wait_for(lambda: gcs.of("HEARTBEAT") or dl.of("HEARTBEAT"), 10)
    if not hb:
        check("streams-after-late-autopilot", False, "no HEARTBEAT from SITL on either link")
        return False
    firsts = [ls[0][0] for ls in (gcs.of("HEARTBEAT"), dl.of("HEARTBEAT")) if ls]
    t_boot = min(firsts)
    log(f"SITL's first HEARTBEAT {t_boot - t_sitl:.1f} s after it was started")
    for mid, hz in ((M.MAVLINK_MSG_ID_RC_CHANNELS, 20), (M.MAVLINK_MSG_ID_ATTITUDE, 25),
                    (M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 5), (M.MAVLINK_MSG_ID_VFR_HUD, 5),
                    (M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 2)):
        gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, mid, 1e6 / hz)

    wait_for(lambda: heartbeat_mode(gcs)[0] not in (None, INITIALISING), 20)
    for mid, hz in ((M.MAVLINK_MSG_ID_RC_CHANNELS, 20), (M.MAVLINK_MSG_ID_ATTITUDE, 25)):
        gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, mid, 1e6 / hz)

    # Check 1 needs STREAMS_WITHIN_S of data from the boot; it is evaluated from the records.
    # EKF alignment ("EKF3 IMU0 is using GPS"), then disarmed a while, then armed in FBWA.
    ekf = wait_for(lambda: [t for t, _, _, _, x in statustexts([gcs], src=(1, 1))
                            if "is using GPS" in x], 90, step=0.5)
    if not ekf:
        check("ground-quiet", False, "the EKF never used GPS within 90 s of the boot")
        return False
    t_ekf = ekf[0]
    log(f"EKF aligned {t_ekf - t_boot:.1f} s after the boot; disarmed {DISARMED_AFTER_EKF_S} s")
    # FBWA now (the mode set at the boot does not stay: the RC mode switch is read later).
    if set_mode(gcs, FBWA) is None:
        check("ground-quiet", False, f"FBWA not entered; mode {heartbeat_mode(gcs)}")
        return False
    time.sleep(max(0.0, t_ekf + DISARMED_AFTER_EKF_S - now()))
    t_arm = None
    end = time.monotonic() + 40
    while t_arm is None and time.monotonic() < end:
        gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        t_arm = wait_for(lambda: next((t for t, m in gcs.of("HEARTBEAT", since=now() - 1.2)
                                       if m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED), None), 1.5)
    if t_arm is None:
        texts = [x for _, _, _, _, x in statustexts([gcs], src=(1, 1))][-5:]
        check("ground-quiet", False, f"could not arm in FBWA within 40 s: {texts}")
        return False
    log(f"armed in FBWA {t_arm - t_boot:.1f} s after the boot; holding {ARMED_GROUND_S} s")
    time.sleep(max(0.0, t_arm + ARMED_GROUND_S - now()))
    t_ground_end = now()
    hbs = [(m.custom_mode, bool(m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED))
           for _, m in gcs.of("HEARTBEAT", since=t_arm + 1.5, until=t_ground_end)]
    mode, armed = heartbeat_mode(gcs)
    held = bool(hbs) and all(h == (FBWA, True) for h in hbs)
    rc1, dt1 = d1.sigterm()
    log(f"daemon (default detector) stopped: exit {rc1} after {dt1:.1f} s")

    # -- Check 1.
    kinds = ("ATTITUDE", "VFR_HUD", "GLOBAL_POSITION_INT")
    times = {k: [t for t, _ in dl.of(k)] for k in kinds}
    a, rates = rate_window(times, t_boot, t_boot + STREAMS_WITHIN_S)
    late = {k: round(sum(1 for t in ts if t_boot + 8 <= t < t_boot + 10) / 2.0, 1)
            for k, ts in times.items()}
    whole = {k: round(sum(1 for t in ts if t_boot + 10 <= t < t_ground_end)
                      / (t_ground_end - t_boot - 10), 1) for k, ts in times.items()}
    rtxt = ", ".join(f"{k} {r:.1f} Hz" for k, r in rates.items())
    if a is not None:
        check("streams-after-late-autopilot", True,
              f"daemon started {t_sitl - d1.started:.1f} s before SITL; all three at >= "
              f"{MIN_RATE_HZ:.0f} Hz in [{a - t_boot:.1f}, {a - t_boot + RATE_WINDOW_S:.1f}] s "
              f"after SITL's first HEARTBEAT ({rtxt}); at 8-10 s {late}; from 10 s to the end "
              f"of the ground phase {whole}")
    else:
        check("streams-after-late-autopilot", False,
              f"no {RATE_WINDOW_S:.0f}-s window within {STREAMS_WITHIN_S:.0f} s of SITL's first "
              f"HEARTBEAT with all three at >= {MIN_RATE_HZ:.0f} Hz on the daemon's link (best: "
              f"{rtxt or 'nothing received'}); at 8-10 s {late}; later {whole}")

    # -- Check 2.
    texts1 = statustexts([dl, gcs], since=d1.started, until=t_ground_end + 1)
    ready = [(t, x) for t, s, c, _, x in texts1 if c == 191 and "COMMANDS READY" in x]
    ready_log = [line for _, line in d1.lines if "COMMANDS READY" in line]
    named = [(t, x) for t, x in ready if "MAV_GCS_SYSID" in x]
    named_log = [line for line in ready_log if "MAV_GCS_SYSID" in line]
    if named or named_log:
        where = (f"STATUSTEXT \"{named[0][1]}\" from 1/191 at {named[0][0] - t_boot:+.1f} s "
                 "from SITL's first HEARTBEAT"
                 if named else f"daemon log: {named_log[0].strip()[:160]}")
        check("conventions-read", True, where)
    else:
        check("conventions-read", False,
              f"no \"COMMANDS READY ... MAV_GCS_SYSID\": STATUSTEXT from 191 "
              f"{[x for t, s, c, _, x in texts1 if c == 191][:6]}; log {ready_log[:3]}")

    # -- Check 3.
    ws = [(round(t - t_boot, 1), f"{s}/{c}", f"severity {sev}", x) for t, s, c, sev, x in texts1
          if "WINDSHEAR" in x.upper() and t <= t_ground_end]
    rcs = gcs.of("RC_CHANNELS", until=t_ground_end)
    own = rc4(rcs[0][1]) if rcs else None
    changed = [(round(t - t_boot, 1), rc4(m)) for t, m in rcs if rc4(m) != own]
    cm = re.findall(r"commands (\d+)", d1.text())
    commands = int(cm[-1]) if cm else None
    disarmed_aligned = t_arm - t_ekf
    armed_s = t_ground_end - t_arm
    good = (not ws and own is not None and not changed and (commands in (None, 0))
            and held and len(rcs) > 10 * (t_ground_end - t_boot))
    check("ground-quiet", good,
          f"{t_ground_end - t_boot:.0f} s on the ground ({t_ekf - t_boot:.0f} s to EKF "
          f"alignment, {disarmed_aligned:.0f} s disarmed aligned, {armed_s:.0f} s armed in "
          f"{MODE_NAMES.get(mode, mode)} at idle, armed in FBWA in every HEARTBEAT {held}); "
          f"WINDSHEAR STATUSTEXT: "
          f"{len(ws)} {ws[:3]}; RC_CHANNELS ch1-4 {own} in {len(rcs)} samples, "
          f"{len(changed)} differing {changed[:3]}; daemon log 'commands': {commands}")

    # ---- Phase B: the forced escape; on the ground (reported), then take-off, FBWA, SIGTERM.
    if not set_param(gcs, "TKOFF_ALT", TKOFF_ALT_M):
        check("fbwa-escape", False, "TKOFF_ALT could not be set")
        return False
    cfg2 = None
    why = []
    for label, forcing in FORCINGS:
        cfg2, refused = write_config(tmp, "daemon-forced", s0, udp, forcing)
        if refused is None:
            break
        why.append(f"{label}: {refused}")
        cfg2 = None
    if cfg2 is None:
        check("fbwa-escape", False, f"`daemon --check` refuses every forced escape: {why}")
        return False
    log(f"forced escape by {label}")

    def ready_after(t_start, timeout=20.0):
        got = wait_for(lambda: [t for t, s, c, _, x in statustexts([dl, gcs], since=t_start)
                                if c == 191 and "COMMANDS READY" in x], timeout, step=0.1)
        return got[0] if got else None

    # The forced escape on the ground, armed in FBWA: the gate must hold it (reported only).
    dg = Daemon("daemon-forced-ground", cfg2, os.path.join(tmp, "daemon-forced-ground.log"))
    procs.append(dg)
    t_dg = now()
    t_rdy = ready_after(t_dg)
    time.sleep(5.0)
    t_dg_end = now()
    ground2 = [(round(t - t_dg, 1), x) for t, s, c, _, x in
               statustexts([dl, gcs], since=t_rdy or t_dg + 1.0, until=t_dg_end)
               if "WINDSHEAR" in x.upper()]
    rc_g2 = [rc4(m) for _, m in gcs.of("RC_CHANNELS", since=t_dg, until=t_dg_end)
             if rc4(m) != own]
    dg.sigterm()
    log(f"forced escape on the ground, armed in FBWA, {t_dg_end - t_dg:.0f} s (commands ready "
        f"{'never' if t_rdy is None else f'after {t_rdy - t_dg:.1f} s'}): WINDSHEAR STATUSTEXT "
        f"{len(ground2)} {ground2[:2]}; RC_CHANNELS off SITL's {len(rc_g2)}")

    # Take-off (TAKEOFF mode to TKOFF_ALT), until the climb has levelled off near it.
    t_to = set_mode(gcs, TAKEOFF)
    if t_to is None:
        check("fbwa-escape", False, f"TAKEOFF not entered (mode {heartbeat_mode(gcs)})")
        return False

    def alt():
        _, g = gcs.latest("GLOBAL_POSITION_INT")
        return g.relative_alt / 1000.0 if g is not None else -1e9

    def levelled():
        att = gcs.of("ATTITUDE", since=now() - 1.0)
        return alt() >= FBWA_AT_M and len(att) > 10 and \
            max(abs(m.pitch) for _, m in att) * 57.29578 < LEVEL_DEG

    if not wait_for(levelled, 90, step=0.05):
        check("fbwa-escape", False, f"the take-off did not level off above {FBWA_AT_M} m in "
              f"90 s (at {alt():.0f} m, mode {heartbeat_mode(gcs)})")
        return False
    _, a0 = gcs.latest("ATTITUDE")
    _, v0 = gcs.latest("VFR_HUD")
    log(f"TAKEOFF levelled at {alt():.0f} m, pitch {a0.pitch * 57.29578:.1f} deg, airspeed "
        f"{v0.airspeed:.1f} m/s after {now() - t_to:.0f} s")

    # The forced escape in the air: FBWA as soon as the daemon has read the conventions, so
    # that the escape's pitch demand ramps up in FBWA from level flight.
    d2, t_ready2 = start_daemon("daemon-forced", cfg2, tmp, procs, ready_after)
    t_d2 = d2.started
    if t_ready2 is None:
        check("fbwa-escape", False, f"the forced-escape daemon never said COMMANDS READY in "
              f"20 s:\n{d2.tail()}")
        return False
    t_fbwa = set_mode(gcs, FBWA)
    if t_fbwa is None:
        check("fbwa-escape", False, "FBWA not entered in flight")
        return False
    to_ws = [(round(t - t_d2, 1), x) for t, s, c, _, x in
             statustexts([dl, gcs], since=t_ready2, until=t_fbwa) if "WINDSHEAR" in x.upper()]
    to_rc = [rc4(m) for _, m in gcs.of("RC_CHANNELS", since=t_d2, until=t_fbwa)
             if rc4(m) != own]
    log(f"daemon ready {t_ready2 - t_d2:.1f} s after its start; in TAKEOFF until "
        f"{t_fbwa - t_d2:.1f} s: WINDSHEAR STATUSTEXT {len(to_ws)} {to_ws[:1]}; RC_CHANNELS "
        f"off SITL's {len(to_rc)}")
    log(f"FBWA at {alt():.0f} m; escape for {ESCAPE_S:.0f} s")
    time.sleep(max(0.0, t_fbwa + ESCAPE_S - now()))
    _, last_rc = gcs.latest("RC_CHANNELS")
    t_sig = now()
    d2.proc.send_signal(signal.SIGTERM)
    t_exit = None
    while now() - t_sig < 2.0:  # RC_CHANNELS keep coming for 2 s after the SIGTERM
        if t_exit is None and d2.proc.poll() is not None:
            t_exit = now()
        time.sleep(0.01)
    rc2, _ = d2.sigterm()
    if t_exit is None:
        t_exit = now()
    log(f"forced-escape daemon: SIGTERM, exit {rc2} {t_exit - t_sig:.2f} s after it")

    # -- Check 4.
    rc_esc = gcs.of("RC_CHANNELS", since=t_fbwa, until=t_sig)
    cmd = [t for t, m in rc_esc if rc4(m) != own]
    att = gcs.of("ATTITUDE", since=t_fbwa, until=t_sig)
    ws_src = dl if dl.of("NAMED_VALUE_FLOAT", src=(1, 191)) else gcs
    demand = [(t, m.value) for t, m in ws_src.of("NAMED_VALUE_FLOAT", src=(1, 191))
              if m.name == "ws_pitch"]
    if not cmd:
        check("fbwa-escape", False,
              f"no override took effect in {t_sig - t_fbwa:.0f} s of FBWA (RC_CHANNELS ch1-4 "
              f"stayed {own}); ws_pitch samples {len(demand)}; STATUSTEXT from 191: "
              f"{[x for t, s, c, _, x in statustexts([dl], since=t_d2) if c == 191][-4:]}; "
              f"daemon log:\n{d2.tail()}")
    else:
        t_cmd = cmd[0]
        dem = [(t, v) for t, v in demand if t >= t_cmd - 1.0]
        # The ramp: the escape's pitch target (ws_pitch) rises at 2.5 deg/s, 1.25 deg a 2-Hz
        # sample; it has ended at the first sample from the first override on that rose by
        # less than 0.5 deg. Where the daemon also publishes the FBWA demand it sends (ws_dem,
        # moved toward ws_pitch at its demand rate), the ramp lasts until that demand is within
        # 0.5 deg of ws_pitch too.
        t_ramp = None
        for (ta, va), (tb, vb) in zip(dem, dem[1:]):
            if tb >= t_cmd and vb - va < 0.5:
                t_ramp = tb
                break
        fbwa_dem = [(t, m.value) for t, m in ws_src.of("NAMED_VALUE_FLOAT", src=(1, 191))
                    if m.name == "ws_dem" and t >= t_cmd - 1.0]
        t_dem = None
        if fbwa_dem:
            t_dem = next((t for t, v in fbwa_dem if t >= t_cmd and interp(dem, t) is not None
                          and abs(v - interp(dem, t)) <= 0.5), None)
            t_ramp = None if t_dem is None or t_ramp is None else max(t_ramp, t_dem)
        errs, rates = [], [abs(m.pitchspeed) * 57.29578 for _, m in att]
        if t_ramp is not None:
            for t, m in att:
                if t >= t_ramp + SETTLE_S:
                    d = interp(dem, t)
                    if d is not None:
                        errs.append((abs(m.pitch * 57.29578 - d), t, m.pitch * 57.29578, d))
        ends = [m.chan2_raw for t, m in rc_esc if t >= t_cmd
                and (abs(m.chan2_raw - 1000) <= 5 or abs(m.chan2_raw - 2000) <= 5)]
        n_rc = sum(1 for t, _ in rc_esc if t >= t_cmd)
        frac = len(ends) / n_rc if n_rc else 1.0
        worst = max(errs) if errs else None
        hold_s = (t_sig - t_ramp - SETTLE_S) if t_ramp is not None else 0.0
        max_rate = max(rates) if rates else None
        ch3s = sorted({m.chan3_raw for t, m in rc_esc if t >= t_cmd})
        good = (worst is not None and worst[0] <= PITCH_TOL_DEG and hold_s >= 8.0
                and frac < END_FRACTION_MAX and max_rate is not None
                and max_rate < PITCH_RATE_MAX_DPS)
        dem_txt = (f"ws_pitch {dem[0][1]:.1f} -> {dem[-1][1]:.1f} deg" if dem else "no ws_pitch")
        if fbwa_dem:
            dem_txt += (f", ws_dem {fbwa_dem[0][1]:.1f} -> {fbwa_dem[-1][1]:.1f} deg (within "
                        f"0.5 deg of ws_pitch "
                        f"{'never' if t_dem is None else f'{t_dem - t_fbwa:.1f} s into FBWA'})")
        p_in = interp([(t, m.pitch * 57.29578) for t, m in att], t_cmd)
        dem_txt += f"; pitch {p_in:.1f} deg at the first override" if p_in is not None else ""
        ws_txt = ("no hold window (ramp end not found)" if worst is None else
                  f"max |pitch - demand| {worst[0]:.2f} deg (pitch {worst[2]:.1f}, demand "
                  f"{worst[3]:.1f} at {worst[1] - t_fbwa:.1f} s) over {hold_s:.1f} s from "
                  f"{SETTLE_S:.0f} s after the ramp ended ({t_ramp - t_fbwa:.1f} s into FBWA)")
        check("fbwa-escape", good,
              f"override in effect {t_cmd - t_fbwa:.1f} s after FBWA; {dem_txt}; {ws_txt}; "
              f"ch2 at an end in {len(ends)}/{n_rc} = {100 * frac:.1f} % of samples "
              f"(ch2 {min(m.chan2_raw for t, m in rc_esc if t >= t_cmd)}-"
              f"{max(m.chan2_raw for t, m in rc_esc if t >= t_cmd)}, ch3 {ch3s[:4]}); "
              f"max |pitch rate| {max_rate:.1f} deg/s over {len(rates)} samples")

    # -- Check 5.
    after = gcs.of("RC_CHANNELS", since=t_sig, until=t_sig + 2.0)
    if last_rc is None or not cmd:
        check("release-on-sigterm", False, "no override in effect at the SIGTERM")
    else:
        l2, l3 = last_rc.chan2_raw, last_rc.chan3_raw
        handed = [re.sub(r"\s+", " ", line.strip())[:120] for _, line in d2.lines
                  if "hand" in line.lower()]
        gone = None
        for t, m in after:
            back = (m.chan2_raw, m.chan3_raw) == (own[1], own[2])
            off = m.chan2_raw != l2 and m.chan3_raw != l3
            if back or off:
                gone = (t - t_sig, m.chan2_raw, m.chan3_raw, back)
                break
        if gone is None:
            check("release-on-sigterm", False,
                  f"RC_CHANNELS ch2/ch3 still at the override ({l2}, {l3}) in "
                  f"{len(after)} samples over 2 s after SIGTERM: "
                  f"{[(round(t - t_sig, 2), m.chan2_raw, m.chan3_raw) for t, m in after[:6]]}")
        else:
            check("release-on-sigterm", gone[0] <= RELEASE_WITHIN_S,
                  f"last override ch2/ch3 ({l2}, {l3}); {gone[0]:.2f} s after SIGTERM ch2/ch3 "
                  f"({gone[1]}, {gone[2]}) "
                  f"{'= SITL own RC values' if gone[3] else 'off the override, not SITL own'} "
                  f"{(own[1], own[2])}; RC_CHANNELS every "
                  f"{(after[-1][0] - after[0][0]) / max(1, len(after) - 1):.3f} s; daemon exit "
                  f"{rc2} after {t_exit - t_sig:.2f} s"
                  + (f"; its log: {handed[-1]}" if handed else ""))

    # ---- Phase C: a law in FBWA (the demand is the controller's own pitch reference).
    fbwa_law(tmp, procs, s0, udp, forcing, dl, gcs, ready_after, v0.airspeed)
    return True


def start_daemon(label, cfg, tmp, procs, ready_after):
    """`shearguard daemon` on `cfg` (logged to `tmp/label.log`), and when it said COMMANDS READY
    (None: not within `ready_after`'s 20 s, or it exited)."""
    d = Daemon(label, cfg, os.path.join(tmp, f"{label}.log"))
    procs.append(d)
    t = ready_after(d.started)
    return d, (t if t is not None and d.alive() else None)


def fbwa_law(tmp, procs, s0, udp, forcing, dl, gcs, ready_after, airspeed0):
    """Check 6: `controller = LAW` in FBWA: the demand goes to the law's pitch, the pitch follows."""
    cfg3, refused = write_config(tmp, "daemon-law", s0, udp, forcing, controller=LAW)
    if refused is not None:
        check("fbwa-law", False, f"`daemon --check` refuses `{LAW}` in FBWA: {refused}")
        return
    if set_mode(gcs, LOITER) is None:
        check("fbwa-law", False, f"LOITER not entered after the escape (mode "
              f"{heartbeat_mode(gcs)})")
        return

    def level_again():
        att = gcs.of("ATTITUDE", since=now() - 1.0)
        _, v = gcs.latest("VFR_HUD")
        return (v is not None and v.airspeed >= 0.9 * airspeed0 and len(att) > 10
                and max(abs(m.pitch) for _, m in att) * 57.29578 < LEVEL_DEG)

    t_loiter = now()
    if not wait_for(level_again, 40, step=0.05):
        _, v = gcs.latest("VFR_HUD")
        check("fbwa-law", False, f"not level at {0.9 * airspeed0:.1f} m/s within 40 s of LOITER "
              f"(airspeed {v.airspeed if v else float('nan'):.1f} m/s)")
        return
    log(f"LOITER level again after {now() - t_loiter:.1f} s")
    d3, t_ready0 = start_daemon("daemon-law", cfg3, tmp, procs, ready_after)
    if t_ready0 is None:
        check("fbwa-law", False, f"the `{LAW}` daemon never said COMMANDS READY in 20 s:\n"
              f"{d3.tail()}")
        return
    t_ready = set_mode(gcs, FBWA)
    if t_ready is None:
        check("fbwa-law", False, "FBWA not entered for the law")
        return
    time.sleep(max(0.0, t_ready + LAW_ESCAPE_S - now()))
    t_end = now()
    d3.sigterm()
    src = dl if dl.of("NAMED_VALUE_FLOAT", src=(1, 191)) else gcs

    def series(name):
        return [(t, m.value) for t, m in src.of("NAMED_VALUE_FLOAT", src=(1, 191), since=t_ready,
                                                until=t_end) if m.name == name]

    dem, adv = series("ws_dem"), series("ws_pitch")
    att = [(t, m.pitch * 57.29578) for t, m in gcs.of("ATTITUDE", since=t_ready, until=t_end)]
    t_set = next((t for t, v in dem if abs(v - LAW_PITCH_DEG) <= DEMAND_TOL_DEG), None)
    errs = []
    if t_set is not None:
        for t, p in att:
            d = interp(dem, t) if t >= t_set + SETTLE_S else None
            if d is not None:
                errs.append((abs(p - d), t, p, d))
    worst = max(errs) if errs else None
    hold_s = t_end - t_set - SETTLE_S if t_set is not None else 0.0
    last_dem = dem[-1][1] if dem else None
    good = (last_dem is not None and abs(last_dem - LAW_PITCH_DEG) <= DEMAND_TOL_DEG
            and worst is not None and worst[0] <= PITCH_TOL_DEG and hold_s >= 5.0)
    check("fbwa-law", good,
          f"`{LAW}`: ws_dem {dem[0][1] if dem else float('nan'):.1f} -> "
          f"{last_dem if last_dem is not None else float('nan'):.1f} deg "
          f"({'never' if t_set is None else f'{t_set - t_ready:.1f} s'} to within "
          f"{DEMAND_TOL_DEG} deg of {LAW_PITCH_DEG}); the procedure's advised ws_pitch "
          f"{adv[-1][1] if adv else float('nan'):.1f} deg; "
          + ("no hold window" if worst is None else
             f"max |pitch - demand| {worst[0]:.2f} deg (pitch {worst[2]:.1f}, demand "
             f"{worst[3]:.1f}) over {hold_s:.1f} s"))


if __name__ == "__main__":
    oc.main(main)

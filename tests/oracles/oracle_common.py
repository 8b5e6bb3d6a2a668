#!/usr/bin/env python3
"""Shared code of the oracles in tests/oracles/ (not an oracle: run.sh runs `*_oracle.py`).

Every oracle imports this module first (`import oracle_common as oc`; the script's own folder is
on sys.path when Python runs it) and takes from it:
- the release binary: `BIN` ($SHEARGUARD_BIN, else <repo>/target/release/shearguard), `REPO`,
  `require_binary()`, `shearguard()` / `run_shearguard()` to start or run it, `tlog_tool()`;
- subprocesses: `running()` (killed on the way out), `stop()` (SIGTERM, wait, kill),
  `stop_clean()` / `exited_cleanly()` (and FAIL unless it exits 0), `terminate_all()`;
  `daemon_config()` writes a daemon's TOML file, `udp_daemon()` starts one on a free UDP port;
- loopback ports: `free_port()`, `port_free()`;
- pymavlink: `mavutil` and `M` (imported lazily, MAVLink 2 chosen first), `connect()`,
  `gcs_heartbeat()`, `wait_heartbeat()`, `recv()`, `collect()`, `read_tlog()`,
  `send_approach()` (a fake autopilot's 10 Hz telemetry), `Listener` (a connection read by its
  own thread, every message kept with its receive time, GCS heartbeats by a policy); MAVSDK:
  `mavsdk_gcs()`;
- ArduPlane SITL: `require_sitl()` (SKIP when absent), `pick_sitl_instance()`, its modes;
- temporary directories: `tempdir()` (removed) and `workdir()` (kept for the logs);
- reporting: `fail()`, `setup_error()`, `skip()`, `ok()`, `Report` and `main()`.

Exit codes, the same for every oracle: 0 every check passed (or SKIP: what it needs is absent),
1 a check failed, 2 a setup error (no binary, a tool that would not run).

Run as a script it lists the oracles for run.sh from their module docstrings (see `plan`).
"""
from __future__ import annotations

import ast
import contextlib
import os
import random
import re
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from pathlib import Path

# pymavlink pitfall (mavlink.md §7.2): choose MAVLink 2 before pymavlink is first imported, or
# MAVLink 1 frames go out and setup_signing is lost. Importing this module first sees to it.
os.environ["MAVLINK20"] = "1"

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
NAME = Path(sys.argv[0]).stem or "oracle"
BIN = os.environ.get("SHEARGUARD_BIN", str(REPO / "target" / "release" / "shearguard"))
EXIT_OK, EXIT_FAIL, EXIT_SETUP = 0, 1, 2
LOOPBACK = "127.0.0.1"


def __getattr__(name):
    """`oc.mavutil` and `oc.M` (pymavlink's mavutil and its `mavlink` module), imported on first
    use so that the oracles without pymavlink do not load it."""
    if name in ("mavutil", "M"):
        from pymavlink import mavutil
        return mavutil if name == "mavutil" else mavutil.mavlink
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# ---- reporting and exit codes ------------------------------------------------------------------

def fail(msg: str, code: int = EXIT_FAIL):
    """The oracle's verdict on a failed check: `NAME: FAIL: msg` on stderr, exit 1."""
    print(f"{NAME}: FAIL: {msg}", file=sys.stderr, flush=True)
    sys.exit(code)


def setup_error(msg: str):
    """Something the oracle needs is missing or broken: exit 2."""
    fail(f"setup: {msg}", EXIT_SETUP)


def skip(reason: str):
    """What the oracle checks against is absent here: `NAME: SKIP: reason`, exit 0."""
    print(f"{NAME}: SKIP: {reason}", flush=True)
    sys.exit(EXIT_OK)


def ok(detail: str = "") -> int:
    print(f"{NAME}: OK" + (f" ({detail})" if detail else ""), flush=True)
    return EXIT_OK


class Report:
    """A tally of checks for the oracles that go on after a failure and list them all at the end.

    `check(ok, what)` counts one check; with `echo` every check is printed as it is made
    (`  ok    what` / `  FAIL  what`, or `PASS name: what` when it has a name). `finish()` prints
    the summary and returns the exit code."""

    def __init__(self, echo: bool = False):
        self.echo = echo
        self.passed = 0
        self.failures: list[str] = []
        self.results: list[tuple[str | None, bool, str]] = []  # (name, ok, what)
        self.notes: list[str] = []

    def check(self, ok: bool, what: str, name: str | None = None) -> bool:
        ok = bool(ok)
        self.results.append((name, ok, what))
        if ok:
            self.passed += 1
        else:
            self.failures.append(f"{name}: {what}" if name else what)
        if self.echo:
            if name:
                print(f"{'PASS' if ok else 'FAIL'} {name}: {what}", flush=True)
            else:
                print(("  ok    " if ok else "  FAIL  ") + what, flush=True)
        return ok

    def fail(self, what: str) -> None:
        """A failure found outside a `check` (printed at once)."""
        self.failures.append(what)
        print(f"FAIL: {what}", file=sys.stderr, flush=True)

    def line(self, text: str) -> None:
        print(text, flush=True)

    def note(self, text: str) -> None:
        self.notes.append(text)

    def names(self) -> set[str]:
        return {n for n, _, _ in self.results if n}

    def failed_names(self) -> list[str]:
        return [n for n, good, _ in self.results if n and not good]

    def finish(self, detail: str = "", most: int = 50) -> int:
        for n in self.notes:
            print(f"note: {n}")
        tail = f" ({detail})" if detail else ""
        print(f"{NAME}: {self.passed} passed, {len(self.failures)} failed{tail}", flush=True)
        if self.failures:
            print(f"{NAME}: FAIL: {len(self.failures)} check(s) failed:", file=sys.stderr)
            for f in self.failures[:most]:
                print(f"  - {f}", file=sys.stderr)
            if len(self.failures) > most:
                print(f"  ... and {len(self.failures) - most} more", file=sys.stderr)
            sys.stderr.flush()
            return EXIT_FAIL
        return ok("all checks passed")


def main(fn) -> None:
    """Run an oracle's `main()` and exit with what it returns (None is 0); an exception that
    escapes it is a failure with its traceback, never a silent exit."""
    try:
        code = fn()
    except SystemExit:
        raise
    except KeyboardInterrupt:
        print(f"{NAME}: interrupted", file=sys.stderr)
        sys.exit(130)
    except Exception as exc:  # noqa: BLE001
        traceback.print_exc()
        fail(f"{type(exc).__name__}: {exc}")
    sys.exit(code or EXIT_OK)


# ---- the binary and subprocesses ---------------------------------------------------------------

def require_binary(path: str | os.PathLike | None = None) -> str:
    """The binary's path, or exit 2 when it is not an executable file."""
    p = str(path or BIN)
    if not (os.path.isfile(p) and os.access(p, os.X_OK)):
        setup_error(f"no executable at {p}; run `cargo build --release` first")
    return p


def shearguard(*args, stdout=None, stderr=subprocess.PIPE, text=True, **kw) -> subprocess.Popen:
    """`shearguard ARGS...` started in the background (stderr piped, text)."""
    return subprocess.Popen([BIN, *map(str, args)], stdout=stdout, stderr=stderr, text=text,
                            **kw)


def run_shearguard(*args, check=True, timeout=None, cwd=REPO, binary=None):
    """`shearguard ARGS...` run to its end, output captured; with `check` a non-zero exit raises
    RuntimeError naming the command and its stderr."""
    p = subprocess.run([str(binary or BIN), *map(str, args)], capture_output=True, text=True,
                       timeout=timeout, cwd=cwd)
    if check and p.returncode != 0:
        raise RuntimeError(f"`shearguard {' '.join(map(str, args))}` exited {p.returncode}: "
                           f"{p.stderr.strip()[-2000:]}")
    return p


def tlog_tool(given=None, rebuild: bool = True) -> Path:
    """The example binary `tlog_tool` (shearguard's own tlog reader/writer): `given` or
    $TLOG_TOOL as is; otherwise examples/tlog_tool beside $SHEARGUARD_BIN (or in
    target/release), (re)built by cargo first when it is the repository's own, so that it is
    never older than the sources (a no-op when it is up to date); with `rebuild` False, built
    only when it is missing."""
    given = given or os.environ.get("TLOG_TOOL")
    if given:
        path = Path(given)
    else:
        path = Path(BIN).resolve().parent / "examples" / "tlog_tool"
        own = path.resolve() == (REPO / "target/release/examples/tlog_tool").resolve()
        if own and (rebuild or not path.exists()):
            try:
                subprocess.run(["cargo", "build", "--release", "--quiet", "--example",
                                "tlog_tool"], cwd=REPO, check=True, timeout=1800)
            except FileNotFoundError:
                if not path.exists():
                    raise
                print(f"{NAME}: warning: no cargo on PATH; using the existing tool",
                      file=sys.stderr)
    if not path.exists():
        raise FileNotFoundError(f"no executable at {path}; run "
                                "`cargo build --release --example tlog_tool`")
    return path


@contextlib.contextmanager
def running(proc: subprocess.Popen):
    """`with running(Popen(...)) as proc:`: killed (and reaped) on the way out if still alive."""
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
        with contextlib.suppress(Exception):
            proc.wait(timeout=10)


def stop(proc: subprocess.Popen, timeout: float = 10.0, sig=signal.SIGTERM):
    """Signal (SIGTERM; None: none, it was told already), wait up to `timeout`, read what is left
    of its piped output; a process that does not exit is killed. Returns (exit code, or None
    when it had to be killed; its stderr, or its stdout when only that was piped)."""
    if sig is not None and proc.poll() is None:
        proc.send_signal(sig)
    try:
        out, err = proc.communicate(timeout=timeout)
        code = proc.returncode
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        code = None
    return code, (err if err is not None else out) or ""


def exited_cleanly(code, err: str, what: str, timeout: float = 10.0) -> None:
    """FAIL unless `stop()`'s (code, err) is a clean exit (status 0 within the time)."""
    if code is None:
        fail(f"{what} did not exit within {timeout:g} s of SIGTERM")
    if code != 0:
        fail(f"{what} exit code {code}: {err[-2000:]}")


def stop_clean(proc: subprocess.Popen, what: str, timeout: float = 10.0, sig=signal.SIGTERM):
    """`stop()`, then FAIL unless it exited 0 in time; its stderr."""
    code, err = stop(proc, timeout, sig)
    exited_cleanly(code, err, what, timeout)
    return err


def terminate_all(procs, timeout: float = 5.0) -> None:
    """SIGTERM each live process, last started first; kill any that outlives `timeout`."""
    for p in reversed(list(procs)):
        try:
            if p.poll() is None:
                p.terminate()
                try:
                    p.wait(timeout=timeout)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait(timeout=timeout)
        except Exception as e:  # noqa: BLE001  (keep stopping the others)
            print(f"{NAME}: cleanup: {e}", file=sys.stderr)


# The paper's energy-loss trigger (the airspeed rate alone, at once) beside the fixed F levels
# (`DetectorConfig::paper()`): what the oracles that feed synthetic telemetry with an airspeed
# loss test. The daemon's default is the inertially
# compensated term, which needs the inertial data these feeds do not carry.
PAPER_TRIGGER = '[detector]\nenergy_loss = "airspeed-rate"\nenergy_hold_s = 0.0\nf_instant_filter_s = 0.0\nf_instant_at_least = 0.15\nf_instant_hold_s = 1.0\nf_smoothed_at_least = 0.0\nf_noise_gain = 0.0\n'


def daemon_config(directory, address: str, mode: str = "advisory", stream_rate_hz=0,
                  extra: str = "", name: str = "shearguard.toml") -> str:
    """Write a one-link daemon configuration into `directory` and return its path: `[link]`
    `address` (and `stream_rate_hz` unless None), `[guidance] mode`, then `extra` verbatim."""
    path = os.path.join(directory, name)
    rate = "" if stream_rate_hz is None else f"stream_rate_hz = {stream_rate_hz}\n"
    with open(path, "w") as f:
        f.write(f'[link]\naddress = "{address}"\n{rate}[guidance]\nmode = "{mode}"\n{extra}')
    return path


def daemon(cfg: str, **kw) -> subprocess.Popen:
    """`shearguard daemon --config CFG` (stderr piped)."""
    return shearguard("daemon", "--config", cfg, **kw)


@contextlib.contextmanager
def udp_daemon(mode: str = "advisory", extra: str = "", stream_rate_hz=0, sysid: int = 255,
               compid: int = 190):
    """`shearguard daemon` on `udpin:127.0.0.1:PORT` (a free port; its configuration in a
    temporary directory) and a pymavlink connection to it as `sysid`/`compid`:
    `with udp_daemon() as (proc, m):`; the daemon is killed on the way out."""
    port = free_port()
    with tempdir() as d:
        cfg = daemon_config(d, f"udpin:{LOOPBACK}:{port}", mode=mode,
                            stream_rate_hz=stream_rate_hz, extra=extra)
        with running(daemon(cfg)) as proc:
            yield proc, connect(f"udpout:{LOOPBACK}:{port}", sysid=sysid, compid=compid)


# ---- ports and temporary directories -------------------------------------------------------

def free_port(kind=socket.SOCK_DGRAM) -> int:
    """A loopback port the OS says is free now (UDP unless `kind` is SOCK_STREAM)."""
    s = socket.socket(socket.AF_INET, kind)
    try:
        s.bind((LOOPBACK, 0))
        return s.getsockname()[1]
    finally:
        s.close()


def port_free(port: int, kind=socket.SOCK_DGRAM) -> bool:
    s = socket.socket(socket.AF_INET, kind)
    try:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind(("0.0.0.0", port))
        return True
    except OSError:
        return False
    finally:
        s.close()


@contextlib.contextmanager
def tempdir(prefix: str | None = None):
    """A temporary directory (a Path), removed on the way out."""
    with tempfile.TemporaryDirectory(prefix=prefix or f"shearguard-{NAME}-") as d:
        yield Path(d)


def workdir(prefix: str | None = None) -> str:
    """A temporary directory the caller keeps (for the logs of a failed run) or removes."""
    return tempfile.mkdtemp(prefix=prefix or f"sg-{NAME}-")


# ---- pymavlink -----------------------------------------------------------------------------

def connect(address: str, sysid: int = 255, compid: int = 190, **kw):
    """`mavutil.mavlink_connection(address)` as system/component `sysid`/`compid`."""
    from pymavlink import mavutil
    return mavutil.mavlink_connection(address, source_system=sysid, source_component=compid,
                                      **kw)


def gcs_heartbeat(m, state: int = 0) -> None:
    """One ground-station HEARTBEAT (type GCS, autopilot invalid), so the other end learns our
    address."""
    M = __getattr__("M")
    m.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, state)


def from_(m, src) -> bool:
    """Whether message `m` comes from `src`: None (anyone), a system id or (system, component)."""
    if src is None:
        return True
    if isinstance(src, int):
        return m.get_srcSystem() == src
    return (m.get_srcSystem(), m.get_srcComponent()) == tuple(src)


def recv(m, kind, timeout: float = 5.0, pred=None, src=None):
    """The first `kind` message (a type name, a list of them, or None for any) within `timeout`
    s that is from `src` and satisfies `pred`; None if none came. BAD_DATA is passed over."""
    end = time.time() + timeout
    while time.time() < end:
        msg = m.recv_match(type=kind, blocking=True, timeout=min(0.2, max(0.01, end - time.time())))
        if msg is None or msg.get_type() == "BAD_DATA":
            continue
        if from_(msg, src) and (pred is None or pred(msg)):
            return msg
    return None


def wait_heartbeat(m, timeout: float = 10.0, src=None, pred=None, poll: float = 0.5,
                   state: int = 0):
    """Send a GCS HEARTBEAT every `poll` s until a HEARTBEAT from `src` (satisfying `pred`)
    arrives; that message, or None after `timeout` s."""
    end = time.time() + timeout
    while time.time() < end:
        gcs_heartbeat(m, state)
        hb = recv(m, "HEARTBEAT", min(poll, max(0.01, end - time.time())), pred, src)
        if hb is not None:
            return hb
    return None


def collect(m, seconds: float, src=None) -> list:
    """Every message (no BAD_DATA) from `src` that arrives in the next `seconds`, in order."""
    out = []
    end = time.time() + seconds
    while time.time() < end:
        msg = m.recv_match(blocking=True, timeout=0.05)
        if msg is None or msg.get_type() == "BAD_DATA":
            continue
        if from_(msg, src):
            out.append(msg)
    return out


def read_tlog(path, **kw):
    """Every message pymavlink reads from a .tlog, and the number of BAD_DATA records."""
    from pymavlink import mavutil
    log = mavutil.mavlink_connection(str(path), **kw)
    msgs, bad = [], 0
    while True:
        msg = log.recv_match()
        if msg is None:
            break
        if msg.get_type() == "BAD_DATA":
            bad += 1
        else:
            msgs.append(msg)
    return msgs, bad


def send_approach(m, t: float, t_boot_ms: int, loss_at_s: float = 2.0, custom_mode: int = 15,
                  roll: float = 0.0, yawspeed: float = 0.0) -> None:
    """One 10 Hz set of a fake ArduPlane's telemetry at flight time t (s), in MAVLink's own units
    (degE7, mm, cm/s, deg): an armed fixed wing at 250 m, 75 m/s (EAS = TAS near sea level)
    until `loss_at_s`, then losing airspeed at 3 m/s^2 (the paper's energy-loss trigger); pitch
    2 deg, `roll` (rad), `yawspeed` (rad/s)."""
    M = __getattr__("M")
    v = 75.0 - 3.0 * max(0.0, t - loss_at_s)
    h = 250.0
    lat = 39.85 + (v * t) / 111_034.0
    m.mav.heartbeat_send(M.MAV_TYPE_FIXED_WING, M.MAV_AUTOPILOT_ARDUPILOTMEGA,
                         M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_SAFETY_ARMED,
                         custom_mode, M.MAV_STATE_ACTIVE)
    m.mav.vfr_hud_send(v, v, 0, 30, h, 0.0)
    m.mav.global_position_int_send(t_boot_ms, int(lat * 1e7), int(-104.67 * 1e7),
                                   int(h * 1000), int(h * 1000), int(v * 100), 0, 0, 0)
    m.mav.aoa_ssa_send(t_boot_ms * 1000, 5.0, 0.0)
    m.mav.wind_send(0.0, 0.0, 0.0)
    m.mav.attitude_send(t_boot_ms, roll, 0.035, 0.0, 0.0, 0.0, yawspeed)


# `Listener`'s heartbeat policies.
HEARTBEAT_ALWAYS = "always"        # a GCS HEARTBEAT each second of the clock, from 1 s on
HEARTBEAT_ON_DEMAND = "on-demand"  # none until `beat` is set; then at once and each second
_OWN_SRC = object()                # `Listener.of` / `latest`: the listener's own default source


class Listener:
    """A pymavlink connection read by its own thread: every message but BAD_DATA is kept in
    `msgs` as (clock(), msg), `clock` being the oracle's own clock (seconds since it started).
    Sends go through one lock (`send`; the reader thread sends the heartbeats too).

    `heartbeat` is the policy for this end's ground-station HEARTBEAT (type GCS, state active),
    checked whenever the reader wakes (at least every 0.05 s):
    - HEARTBEAT_ALWAYS: one each second of the clock from the start (the first once the clock
      reads 1 s);
    - HEARTBEAT_ON_DEMAND: silent until `beat` (an Event) is set, then one at once and each
      second; `first_beat` is the clock time of the first.
    `src` is the default source filter of `of` and `latest` (see `from_`; None: anyone)."""

    def __init__(self, name, conn, clock, heartbeat, src=None):
        if heartbeat not in (HEARTBEAT_ALWAYS, HEARTBEAT_ON_DEMAND):
            raise ValueError(f"Listener heartbeat policy {heartbeat!r}: want "
                             f"{HEARTBEAT_ALWAYS!r} or {HEARTBEAT_ON_DEMAND!r}")
        self.name = name
        self.conn = conn
        self.clock = clock
        self.heartbeat = heartbeat
        self.src = src
        self.msgs = []  # (t, msg)
        self.lock = threading.Lock()
        self.beat = threading.Event()
        if heartbeat == HEARTBEAT_ALWAYS:
            self.beat.set()
        self.first_beat = None
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        last = 0.0 if self.heartbeat == HEARTBEAT_ALWAYS else -1e9
        M = __getattr__("M")
        while not self.stop.is_set():
            try:
                m = self.conn.recv_match(blocking=True, timeout=0.05)
            except Exception:  # noqa: BLE001  (a closed socket at the end)
                if self.stop.is_set():
                    return
                time.sleep(0.05)
                continue
            t = self.clock()
            if m is not None and m.get_type() != "BAD_DATA":
                self.msgs.append((t, m))
            if self.beat.is_set() and t - last >= 1.0:
                last = t
                if self.first_beat is None:
                    self.first_beat = t
                self.send(lambda mav: mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID,
                                                         0, 0, M.MAV_STATE_ACTIVE))

    def send(self, fn):
        """`fn(conn.mav)` under the send lock; an OSError (the peer gone) is passed over."""
        with self.lock:
            try:
                fn(self.conn.mav)
            except OSError:
                pass

    def of(self, kinds, src=_OWN_SRC, since=None, until=None):
        """(t, msg) of the type(s) `kinds` (a name or several) from `src` (default: the
        listener's own), received in [since, until]."""
        kinds = (kinds,) if isinstance(kinds, str) else tuple(kinds)
        src = self.src if src is _OWN_SRC else src
        return [(t, m) for t, m in list(self.msgs)
                if m.get_type() in kinds and from_(m, src)
                and (since is None or t >= since) and (until is None or t <= until)]

    def latest(self, kind, src=_OWN_SRC):
        """The last (t, msg) of type `kind` from `src`, or (None, None)."""
        src = self.src if src is _OWN_SRC else src
        for t, m in reversed(list(self.msgs)):
            if m.get_type() == kind and from_(m, src):
                return t, m
        return None, None

    def close(self):
        self.stop.set()
        self.thread.join(2)
        try:
            self.conn.close()
        except Exception:  # noqa: BLE001
            pass


def mavsdk_gcs(url: str):
    """A MAVSDK (native binding) ground station listening or sending on `url`
    (udpin://127.0.0.1:PORT, udpout://...); `.first_autopilot(timeout)` finds the vehicle. The
    caller destroys it."""
    from mavsdk import ComponentType, Configuration, Mavsdk
    mav = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    mav.add_any_connection(url)
    return mav


# ---- ArduPlane SITL ------------------------------------------------------------------------

# ArduPlane's custom modes (HEARTBEAT.custom_mode).
FBWA, LOITER, TAKEOFF, INITIALISING = 5, 12, 13, 16
PLANE_MODES = {0: "MANUAL", 5: "FBWA", 10: "AUTO", 12: "LOITER", 13: "TAKEOFF", 15: "GUIDED",
               16: "INITIALISING"}


def find_sitl():
    """The ArduPlane SITL binary ($SHEARGUARD_SITL, else <repo>/../shared/sitl/arduplane, else
    /work/shared/sitl/arduplane) or None, and the places looked at."""
    if os.environ.get("SHEARGUARD_SITL"):  # named: that one or none
        cands = [os.environ["SHEARGUARD_SITL"]]
    else:
        cands = [str(REPO.parent / "shared" / "sitl" / "arduplane"),
                 "/work/shared/sitl/arduplane"]
    for c in cands:
        if os.path.isfile(c):
            return c, cands
    return None, cands


def sitl_runs(path: str):
    """Why the SITL binary cannot execute, or None when `--help` runs."""
    try:
        r = subprocess.run([path, "--help"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                           text=True, timeout=20, errors="replace")
    except (OSError, subprocess.TimeoutExpired) as e:
        return f"{path}: {e}"
    if r.returncode != 0 or "--instance" not in r.stdout:
        return f"{path} --help: exit {r.returncode}: {r.stdout.strip()[-300:]}"
    return None


def require_sitl():
    """(SITL binary, plane.parm beside it); SKIP when the binary is absent or cannot execute,
    FAIL when plane.parm is missing."""
    sitl, cands = find_sitl()
    if sitl is None:
        skip(f"no ArduPlane SITL binary ({', '.join(cands)})")
    why = sitl_runs(sitl)
    if why is not None:
        skip(f"the ArduPlane SITL binary cannot execute: {why}")
    parm = os.path.join(os.path.dirname(sitl), "plane.parm")
    if not os.path.isfile(parm):
        fail(f"no plane.parm beside {sitl}")
    return sitl, parm


def pick_sitl_instance() -> int:
    """A SITL instance whose TCP serial ports and UDP simulator/RC ports are all free (instances
    30-89: ports 6060-6663, outside the ephemeral range `free_port` draws from)."""
    cands = list(range(30, 90))
    random.shuffle(cands)
    for n in cands:
        tcp = [5760 + 10 * n, 5762 + 10 * n, 5763 + 10 * n]
        udp = [5501 + 10 * n, 9002 + 10 * n, 9003 + 10 * n]
        if all(port_free(p, socket.SOCK_STREAM) for p in tcp) and \
                all(port_free(p, socket.SOCK_DGRAM) for p in udp):
            return n
    raise RuntimeError("no free SITL instance in 30..89")


# ---- the listing for run.sh ----------------------------------------------------------------

def oracle_info(path) -> dict:
    """An oracle's name, summary (its docstring's first line) and package set (`ORACLE_SET`,
    "core" when absent: "interop: why" for those that need requirements-interop.txt), read with
    `ast` so that nothing is imported."""
    path = Path(path)
    tree = ast.parse(path.read_text(), str(path))
    doc = (ast.get_docstring(tree) or "").strip()
    summary = doc.splitlines()[0].strip() if doc else "(no docstring)"
    needs = "core"
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "ORACLE_SET"
                                                for t in node.targets):
            needs = ast.literal_eval(node.value)
    kind, _, why = needs.partition(":")
    return {"name": path.stem, "path": str(path), "set": kind.strip(), "why": why.strip(),
            "summary": summary}


def plan(argv) -> int:
    """`oracle_common.py plan [DIR]`: one line per oracle in DIR (default: this folder), sorted,
    tab-separated: path, set (core/interop), why it needs that set ("-" for core), docstring
    summary."""
    d = Path(argv[0]) if argv else HERE
    for p in sorted(d.glob("*_oracle.py")):
        i = oracle_info(p)
        fields = [i["path"], i["set"], i["why"] or "-", i["summary"]]
        print("\t".join(re.sub(r"\s+", " ", f) for f in fields))
    return 0


if __name__ == "__main__":
    if sys.argv[1:2] == ["plan"]:
        sys.exit(plan(sys.argv[2:]))
    print(__doc__)
    print("usage: oracle_common.py plan [DIR]", file=sys.stderr)
    sys.exit(2)

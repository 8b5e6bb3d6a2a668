"""MAVProxy, MAVSDK and pymavlink at once beside the daemon, routed by `shearguard vehicle`.

Real ground stations beside the daemon, all at once, through the vehicle's routing.

Topology (loopback): `shearguard vehicle --scenario paper-severe --speed 1` with two links,
`udpin:P1` for the daemon (its companion port) and `udpin:P2` for the ground stations; the
daemon (`shearguard daemon`, command mode, recovery procedure) on `udpout:P1`; on P2 at the
same time:
- MAVProxy (PyPI, scripted: --non-interactive, --target-system 1 --target-component 0 so
  that it shows the companion's STATUSTEXT) must print "Received N parameters" (the vehicle's
  whole list, fetched without a time-out: FTP is refused at once, PARAM_REQUEST_LIST answered)
  and the daemon's "WINDSHEAR ESCAPE" advisory, which reaches it only by routing;
- MAVSDK (native binding) must find the autopilot and deliver attitude and position;
- pymavlink sets the vehicle's SR1_EXTRA3 (its WIND rate on P2) to 4 Hz and reads it back,
  reads the daemon's WS_MODE (component 191, routed to the daemon through the vehicle), and
  a fourth socket sends garbage on P2 all the while.
The daemon must report no stale telemetry (no "STALE" in its log), and the flight's outcome
(the simulated time at which the episode ended: 40 s = flown through, earlier = stall or
crash) must equal that of the run with the daemon alone. The vehicle's per-peer report must
count the garbage on the garbage sender's own peer entry only."""
import re
import socket
import subprocess
import sys
import threading
import time
import tomllib

import oracle_common as oc
from oracle_common import M
from mavsdk.plugins.telemetry import Telemetry  # noqa: E402

# For run.sh: this oracle needs tests/oracles/requirements-interop.txt.
ORACLE_SET = "interop: MAVProxy and MAVSDK"
PY = sys.executable
SPEED = "1"


def toml_value(v):
    """A scenario's [detector] value as TOML: strings (`energy_loss`) quoted, numbers as floats."""
    return f'"{v}"' if isinstance(v, str) else repr(float(v))


def start(tmp, p1, p2=None):
    links = ["--link", f"udpin:127.0.0.1:{p1}"]
    if p2 is not None:
        links += ["--link", f"udpin:127.0.0.1:{p2}"]
    veh = oc.shearguard("vehicle", "--scenario", "paper-severe", "--speed", SPEED,
                        "--exit-at-end", *links)
    # The scenario's detector thresholds (it arms below 700 m), as `shearguard demo` does.
    with open(oc.REPO / "scenarios" / "paper-severe.toml", "rb") as f:
        det = tomllib.load(f).get("detector", {})
    cfg = oc.daemon_config(tmp, f"udpout:127.0.0.1:{p1}", mode="command", stream_rate_hz=None,
                           name="d.toml",
                           extra='[command]\noutput = "rc-override"\nmodes = ["MANUAL"]\n'
                                 '[detector]\n'
                                 + "".join(f"{k} = {toml_value(v)}\n" for k, v in det.items()))
    return veh, oc.daemon(cfg)


def finish(veh, dmn, timeout):
    try:
        verr = veh.communicate(timeout=timeout)[1]
    except subprocess.TimeoutExpired:
        veh.kill()
        dmn.kill()
        oc.fail("the vehicle did not finish its episode in time")
    code, derr = oc.stop(dmn, 10)
    if code is None:
        oc.fail("the daemon did not stop on SIGTERM")
    m = re.search(r"stopped at t = ([0-9.]+) s \(episode over\)", verr)
    if m is None:
        oc.fail(f"vehicle did not report the end of the episode: {verr[-2000:]}")
    return float(m.group(1)), verr, derr


def mavsdk_client(port, out):
    mav = oc.mavsdk_gcs(f"udpout://127.0.0.1:{port}")
    try:
        system = mav.first_autopilot(15.0)
        if system is None:
            out["error"] = "MAVSDK found no autopilot within 15 s"
            return
        tel = Telemetry(system)
        done = threading.Event()
        got = {}

        def on_att(a, _):
            got["attitude"] = got.get("attitude", 0) + 1
            if got.get("position", 0) >= 5 and got["attitude"] >= 5:
                done.set()

        def on_pos(p, _):
            got["position"] = got.get("position", 0) + 1

        h1 = tel.subscribe_attitude_euler(on_att)
        h2 = tel.subscribe_position(on_pos)
        if not done.wait(15.0):
            out["error"] = f"MAVSDK telemetry incomplete: {got}"
        tel.unsubscribe_attitude_euler(h1)
        tel.unsubscribe_position(h2)
        out.update(got)
    finally:
        mav.destroy()


def pymavlink_client(port, out):
    m = oc.connect(f"udpout:127.0.0.1:{port}", sysid=250, compid=190)
    deadline = time.time() + 20
    if oc.wait_heartbeat(m, 10) is None:
        out["error"] = "pymavlink: no HEARTBEAT"
        return
    set_ok = mode_ok = False
    last = 0.0
    while time.time() < deadline and not (set_ok and mode_ok):
        if time.time() - last > 1.0:
            last = time.time()
            oc.gcs_heartbeat(m)
            if not set_ok:
                m.mav.param_set_send(1, 1, b"SR1_EXTRA3", 4.0,
                                     M.MAV_PARAM_TYPE_INT16)
            if not mode_ok:
                m.mav.param_request_read_send(1, 191, b"WS_MODE", -1)
        msg = m.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.2)
        if msg is None:
            continue
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if msg.param_id == "SR1_EXTRA3" and src == (1, 1) and msg.param_value == 4.0:
            set_ok = True
        if msg.param_id == "WS_MODE" and src == (1, 191):
            out["ws_mode"] = msg.param_value
            mode_ok = True
    if not set_ok:
        out["error"] = "pymavlink: SR1_EXTRA3 not set to 4 and read back"
    elif not mode_ok:
        out["error"] = "pymavlink: no WS_MODE from the daemon (1/191)"
    # The WIND rate on this link is now 4 Hz: count for 2 s.
    t0 = time.time()
    n = 0
    while time.time() - t0 < 2.0:
        if m.recv_match(type="WIND", blocking=True, timeout=0.5) is not None:
            n += 1
    out["wind_per_s"] = n / 2.0
    m.close()


def garbage(port, stop):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    out = s.getsockname()
    k = 0
    while not stop.is_set():
        s.sendto(bytes((k * 37 + i * 11) % 256 for i in range(40)) + b"\xfd\x09\x00", ("127.0.0.1", port))
        k += 1
        time.sleep(0.02)
    s.close()
    return out


def main():
    oc.require_binary()
    with oc.tempdir() as tmp:
        # 1. The daemon alone.
        p1 = oc.free_port()
        veh, dmn = start(tmp, p1)
        t_alone, _, derr = finish(veh, dmn, 90)
        print(f"daemon alone: episode over at t = {t_alone:.2f} s")

        # 2. The daemon and three ground stations and a garbage sender.
        p1, p2 = oc.free_port(), oc.free_port()
        veh, dmn = start(tmp, p1, p2)
        time.sleep(0.5)
        mpx = subprocess.Popen(
            [PY, "-m", "MAVProxy.mavproxy", f"--master=udpout:127.0.0.1:{p2}",
             "--non-interactive", "--target-system=1", "--target-component=0",
             f"--state-basedir={tmp}", "--default-modules=link,param,ftp,arm,mode,signing"],
            cwd=tmp, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        sdk, pym = {}, {}
        threads = [threading.Thread(target=mavsdk_client, args=(p2, sdk)),
                   threading.Thread(target=pymavlink_client, args=(p2, pym))]
        stop = threading.Event()
        gaddr = {}
        gt = threading.Thread(target=lambda: gaddr.update(a=garbage(p2, stop)))
        for t in threads + [gt]:
            t.start()
        for t in threads:
            t.join(60)
        t_all, verr, derr = finish(veh, dmn, 90)
        stop.set()
        gt.join(5)
        _, mout = oc.stop(mpx, 10)
    print(f"with ground stations: episode over at t = {t_all:.2f} s")
    for name, r in (("MAVSDK", sdk), ("pymavlink", pym)):
        if "error" in r:
            oc.fail(f"{name}: {r['error']}")
    print(f"MAVSDK: {sdk}; pymavlink: {pym}")
    params = re.search(r"Received (\d+) parameters", mout)
    if params is None:
        oc.fail(f"MAVProxy did not receive the parameter list:\n{mout[-3000:]}")
    if "WINDSHEAR ESCAPE" not in mout:
        oc.fail(f"MAVProxy did not print the daemon's advisory:\n{mout[-3000:]}")
    if "fence breach" in mout:
        oc.fail("MAVProxy reports a fence breach")
    print(f"MAVProxy: {params.group(0)}, advisory printed")
    if pym.get("ws_mode") != 1.0:
        oc.fail(f"WS_MODE {pym.get('ws_mode')}, expected 1 (command mode)")
    if not 2.0 <= pym["wind_per_s"] <= 6.0:
        oc.fail(f"WIND at {pym['wind_per_s']}/s on the ground-station link after SR1_EXTRA3 = 4")
    if "STALE" in derr:
        lines = [ln for ln in derr.splitlines() if "STALE" in ln]
        oc.fail(f"the daemon reported stale telemetry: {lines[:3]}")
    if (t_alone >= 39.9) != (t_all >= 39.9) or abs(t_alone - t_all) > 0.5:
        oc.fail(f"outcome differs: alone {t_alone} s, with ground stations {t_all} s")
    g = f"{gaddr['a'][0]}:{gaddr['a'][1]}"
    peer = [ln for ln in verr.splitlines() if g in ln]
    if not peer or not re.search(r"in 0 rejected [1-9]", peer[0]):
        oc.fail(f"the garbage sender's peer entry ({g}) does not count its garbage: {peer}")
    others = [ln for ln in verr.splitlines() if ln.startswith("  peer") and g not in ln]
    if any(not re.search(r"rejected 0 ", ln) for ln in others):
        oc.fail(f"garbage counted against other peers: {others}")
    print(f"garbage counted on its own peer: {peer[0].strip()}")
    oc.ok()


if __name__ == "__main__":
    oc.main(main)

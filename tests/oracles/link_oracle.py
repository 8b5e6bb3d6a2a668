#!/usr/bin/env python3
"""pymavlink against shearguard's links: MAVLink 2 signing, tlog writing and replay, TCP server.

pymavlink oracle for shearguard's links, MAVLink 2 signing, tlog writing and replay.

pymavlink shares no code with the Rust crate. Checks (each listed on failure):

(a) Signing against the release binary's vehicle endpoint (`vehicle --signing-key K
    --signing-link-id 3 --require-signing`, udpin on a free loopback port): a pymavlink GCS
    with the same key gets the vehicle's telemetry, every frame signed and verified by
    pymavlink (good signatures only, link id 3) and by an independent SHA-256 computed here;
    its signed SET_MESSAGE_INTERVAL is ACKed. An unsigned command, a command signed with
    another key and a replay of the first command's exact bytes are rejected and counted
    (the vehicle's exit summary: unsigned 1, bad signature 1, replayed 1), and the rejected
    senders never take over the reply path.
(b) A pymavlink-written tlog (signed and unsigned MAVLink 2 frames of a steady approach from
    1/1, a GCS heartbeat, MAVProxy link bits) is read by `shearguard replay`: every record
    read, only the autopilot's reach the telemetry, guidance degraded then restored, no
    trigger in steady flight.
(c) A tlog written by `shearguard vehicle --lockstep --tlog` is read by pymavlink
    (`mavutil.mavlink_connection` on the .tlog): the same message sequence (type, sender,
    sequence number, timestamp, link bits, ATTITUDE values bit-exact) as shearguard's own
    reader prints (`examples/tlog_tool read`), with no BAD_DATA.
(e) TCP: `vehicle --link tcpin:...`; a pymavlink TCP client gets HEARTBEAT and ATTITUDE; after
    it disconnects, a second client is served (the listener stays open).
(d) Benchmark (printed, never asserted): replay throughput in messages/s, `shearguard bench
    replay` against pymavlink reading the same log. `--bench FILE` runs only this on FILE.

Usage: link_oracle.py [--bench TLOG] ($SHEARGUARD_BIN, default target/release/shearguard).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import re
import socket
import struct
import subprocess
import time
from pathlib import Path

import oracle_common as oc  # first: it chooses MAVLink 2 (mavlink.md §7.2)
from oracle_common import mavutil, recv
from pymavlink.dialects.v20 import ardupilotmega as apm  # noqa: E402

REPO = oc.REPO
BIN = oc.BIN
KEY = bytes(range(100, 132))
WRONG_KEY = bytes(range(1, 33))
rep = oc.Report(echo=True)
check = rep.check


def sha256_48(key: bytes, buf: bytes) -> bytes:
    """The spec's signature: the first 6 bytes of SHA-256(key || frame up to the timestamp)."""
    return hashlib.sha256(key + buf).digest()[:6]


def part_a(tmp: Path) -> None:
    print("(a) signing with the vehicle endpoint")
    keyfile = tmp / "k.key"
    keyfile.write_text(KEY.hex() + "\n")
    port = oc.free_port()
    proc = oc.shearguard(
        "vehicle", "--scenario", "paper-nominal", "--link", f"udpin:127.0.0.1:{port}",
        "--signing-key", keyfile, "--signing-link-id", "3", "--require-signing")
    try:
        m = oc.connect(f"udpout:127.0.0.1:{port}", sysid=255, compid=190)
        m.setup_signing(KEY, sign_outgoing=True, allow_unsigned_callback=None, link_id=0)
        hb = oc.wait_heartbeat(m, 10, src=1)
        if not check(hb is not None, "signed GCS gets the signed vehicle's HEARTBEAT"):
            return
        att = recv(m, "ATTITUDE")
        check(att is not None, "and its ATTITUDE stream")
        buf = att.get_msgbuf() if att else b""
        signed = len(buf) > 13 and buf[0] == 0xFD and buf[2] & 1
        check(bool(signed), "frames are MAVLink 2 with the signed flag")
        if signed:
            body, link_id, ts6, sig = buf[:-13], buf[-13], buf[-12:-6], buf[-6:]
            check(link_id == 3, f"signature link id is the configured 3 (got {link_id})")
            check(sha256_48(KEY, body + bytes([link_id]) + ts6) == sig,
                  "independent SHA-256 signature matches")
            ts = int.from_bytes(ts6, "little")
            now = (time.time() - 1420070400) * 1e5
            check(abs(ts - now) < 60 * 1e5, "timestamp is 10 us units since 2015, near now")
        sg = m.mav.signing
        check(sg.goodsig_count > 0 and sg.badsig_count == 0,
              f"pymavlink verified every frame (good {sg.goodsig_count}, bad {sg.badsig_count})")
        # A signed command is accepted and ACKed.
        cmd = m.mav.command_long_encode(1, 1, apm.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                        30, 40000, 0, 0, 0, 0, 0)
        m.mav.send(cmd)
        raw_cmd = bytes(cmd.get_msgbuf())
        ack = recv(m, "COMMAND_ACK", 5, lambda a: a.command == apm.MAV_CMD_SET_MESSAGE_INTERVAL)
        check(ack is not None and ack.result == 0, "signed SET_MESSAGE_INTERVAL is ACKed")
        # Unsigned, wrongly signed, replayed: rejected; the reply path stays with m.
        m2 = oc.connect(f"udpout:127.0.0.1:{port}", sysid=255, compid=191)
        m2.mav.command_long_send(1, 1, apm.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 30, 10000,
                                 0, 0, 0, 0, 0)
        m3 = oc.connect(f"udpout:127.0.0.1:{port}", sysid=255, compid=192)
        m3.setup_signing(WRONG_KEY, sign_outgoing=True, link_id=0)
        m3.mav.command_long_send(1, 1, apm.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 30, 10000,
                                 0, 0, 0, 0, 0)
        m.write(raw_cmd)
        time.sleep(0.3)  # let the datagrams land before checking the stream is still ours
        check(recv(m, "ATTITUDE", 3) is not None, "the signed GCS keeps the stream")
        for c in (m2, m3):
            check(c.recv_match(blocking=True, timeout=0.5) is None,
                  "a rejected sender gets nothing")
    finally:
        _, err = oc.stop(proc, 10)
    check(proc.returncode == 0, f"vehicle exits 0 on SIGTERM (got {proc.returncode})")
    counts = {k: int(v) for k, v in re.findall(r"(unsigned|bad signature|replayed) (\d+)", err)}
    check(counts == {"unsigned": 1, "bad signature": 1, "replayed": 1},
          f"vehicle counted unsigned 1, bad signature 1, replayed 1 (summary: {counts})")


def steady_messages(t: float):
    """A steady 3 deg approach at 70 m/s from 400 m (the autopilot's telemetry)."""
    boot = int(t * 1000)
    h = 400.0 - 3.7 * t
    return [
        apm.MAVLink_attitude_message(boot, 0.0, 0.035, 1.0, 0.0, 0.0, 0.0),
        apm.MAVLink_vfr_hud_message(70.0, 70.0, 57, 30, 1600.0 + h, -3.7),
        apm.MAVLink_global_position_int_message(boot, 398000000 + int(t * 400), -1046700000,
                                                int((1600 + h) * 1000), int(h * 1000),
                                                3800, 5900, 370, 5700),
        apm.MAVLink_aoa_ssa_message(boot * 1000, 4.0, 0.0),
        apm.MAVLink_wind_message(180.0, 2.0, 0.0),
    ]


def part_b(tmp: Path) -> None:
    print("(b) a pymavlink-written tlog (signed and unsigned frames) through shearguard replay")
    path = tmp / "pymavlink.tlog"
    plain = apm.MAVLink(None, srcSystem=1, srcComponent=1)
    signed = apm.MAVLink(None, srcSystem=1, srcComponent=1)
    signed.signing.secret_key = KEY
    signed.signing.sign_outgoing = True
    signed.signing.link_id = 2
    signed.signing.timestamp = int((time.time() - 1420070400) * 1e5)
    gcs = apm.MAVLink(None, srcSystem=255, srcComponent=190)
    t0 = int(time.time() * 1e6)
    n = n_signed = 0
    with open(path, "wb") as f:
        for k in range(30):  # 3 s at 10 Hz
            t = k * 0.1
            for i, msg in enumerate(steady_messages(t)):
                mav = signed if (k + i) % 2 else plain
                buf = msg.pack(mav)
                n_signed += mav is signed
                link = 2 if k % 3 == 0 else 0  # MAVProxy's link bits
                f.write(struct.pack(">Q", ((t0 + int(t * 1e6)) & ~3) | link) + buf)
                n += 1
            if k % 10 == 0:
                hb = apm.MAVLink_heartbeat_message(apm.MAV_TYPE_GCS, apm.MAV_AUTOPILOT_INVALID,
                                                   0, 0, 0, 3)
                f.write(struct.pack(">Q", (t0 + int(t * 1e6)) | 3) + hb.pack(gcs))
                n += 1
    csv = tmp / "timeline.csv"
    r = subprocess.run([BIN, "replay", str(path), "--out", str(csv)], capture_output=True,
                       text=True, timeout=60)
    if not check(r.returncode == 0, f"replay exits 0 ({r.stderr.strip()[-300:]})"):
        return
    m = re.search(r"(\d+) records over ([\d.]+) s of log \((\d+) from the autopilot", r.stderr)
    check(m is not None and int(m.group(1)) == n,
          f"replay read all {n} records ({n_signed} signed): {m.group(1) if m else r.stderr}")
    check(m is not None and int(m.group(3)) == n - 3, "only the autopilot's reach telemetry")
    events = [line.split(",")[1] for line in csv.read_text().splitlines()[1:]]
    check("DEGRADED" in events and "RESTORED" in events
          and events.index("DEGRADED") < events.index("RESTORED"),
          f"degraded until the inputs are complete, then restored: {events}")
    check("TRIGGER" not in events, "no windshear trigger in steady flight")


def part_c(tmp: Path) -> None:
    print("(c) a shearguard vehicle tlog read by pymavlink")
    path = tmp / "vehicle.tlog"
    r = subprocess.run([BIN, "vehicle", "--scenario", "paper-nominal", "--link",
                        f"udpout:127.0.0.1:{oc.free_port()}", "--lockstep", "--exit-at-end",
                        "--tlog", str(path)], capture_output=True, text=True, timeout=120)
    if not check(r.returncode == 0 and path.exists(), "vehicle --lockstep --tlog runs"):
        print(r.stderr)
        return
    tool = oc.tlog_tool(rebuild=False)  # the one in target/, built only when missing
    out = subprocess.run([str(tool), "read", str(path)], capture_output=True, text=True,
                         check=True, timeout=120).stdout
    ours = [json.loads(line) for line in out.splitlines()]
    ours = [o for o in ours if o.get("kind") == "record"]
    theirs, bad = oc.read_tlog(path)
    check(bad == 0, f"pymavlink: no BAD_DATA ({bad})")
    check(len(theirs) == len(ours) and len(ours) > 1000,
          f"same record count (pymavlink {len(theirs)}, shearguard {len(ours)})")
    mismatch = None
    for k, (o, t) in enumerate(zip(ours, theirs)):
        same = (o["msg"] == t.get_type() and o["sysid"] == t.get_srcSystem()
                and o["compid"] == t.get_srcComponent() and o["seq"] == t.get_seq()
                and abs(o["t_us"] * 1e-6 - t._timestamp) < 2e-6 and o["link"] == t._link)
        if same and o["msg"] == "ATTITUDE":
            same = all(struct.pack("<f", o["fields"][f]) == struct.pack("<f", getattr(t, f))
                       for f in ("roll", "pitch", "yaw", "rollspeed", "pitchspeed"))
        if not same:
            mismatch = (k, o["msg"], t.get_type())
            break
    check(mismatch is None, f"identical message sequence (first mismatch: {mismatch})")
    ts = [t._timestamp for t in theirs]
    check(all(b >= a for a, b in zip(ts, ts[1:])) and ts[-1] - ts[0] > 30,
          f"timestamps on the simulation clock: {ts[-1] - ts[0]:.1f} s of log")


def part_e() -> None:
    print("(e) the vehicle as a TCP server, two clients in turn")
    port = oc.free_port(socket.SOCK_STREAM)
    proc = oc.shearguard("vehicle", "--scenario", "paper-nominal", "--link",
                         f"tcpin:127.0.0.1:{port}")
    try:
        for k in (1, 2):
            m = None
            end = time.time() + 10
            while m is None and time.time() < end:
                try:
                    m = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=255,
                                                   autoreconnect=False, retries=1)
                except Exception:  # not listening yet
                    time.sleep(0.1)
            if not check(m is not None, f"TCP client {k} connects"):
                return
            hb = recv(m, "HEARTBEAT", 5, lambda x: x.get_srcSystem() == 1)
            att = recv(m, "ATTITUDE", 5)
            check(hb is not None and hb.type == apm.MAV_TYPE_FIXED_WING and att is not None,
                  f"TCP client {k} gets HEARTBEAT (fixed wing) and ATTITUDE")
            m.close()
    finally:
        oc.stop(proc, 10)
    check(proc.returncode == 0, "vehicle (tcpin) exits 0 on SIGTERM")


def bench(path: Path) -> None:
    print(f"(d) replay throughput on {path.name}")
    best_py = float("inf")
    n_py = 0
    for _ in range(3):
        t = time.perf_counter()
        log = mavutil.mavlink_connection(str(path))
        n = 0
        while log.recv_match() is not None:
            n += 1
        best_py = min(best_py, time.perf_counter() - t)
        n_py = n
    r = subprocess.run([BIN, "bench", "replay", "--tlog", str(path), "--repeat", "20",
                        "--json"], capture_output=True, text=True, check=True, timeout=600)
    ours = json.loads(r.stdout)
    py_rate = n_py / best_py
    print(f"  pymavlink {py_rate:,.0f} messages/s ({n_py} in {best_py:.3f} s, read only); "
          f"shearguard replay {ours['messages_per_s']:,.0f} messages/s "
          f"({ours['records']} through the full pipeline in {ours['best_wall_s']:.4f} s): "
          f"{ours['messages_per_s'] / py_rate:.0f}x")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--bench", type=Path, help="only benchmark replay on this tlog")
    a = ap.parse_args()
    oc.require_binary()
    if a.bench:
        bench(a.bench)
        return 0
    with oc.tempdir() as tmp:
        part_a(tmp)
        part_b(tmp)
        part_c(tmp)
        part_e()
        if (tmp / "vehicle.tlog").exists():
            bench(tmp / "vehicle.tlog")
    if rep.failures:
        oc.fail(f"{len(rep.failures)}: " + "; ".join(rep.failures))
    return oc.ok()


if __name__ == "__main__":
    oc.main(main)

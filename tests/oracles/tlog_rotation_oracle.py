#!/usr/bin/env python3
"""pymavlink reads every file of the daemon's rotated `.tlog` set, each on its own.

The daemon's `.tlog` is rotated by size and count (`[log] max_bytes`, `max_files`,
`total_bytes`). A short `shearguard bench soak` (vehicle, daemon, ground station, faults at
random) writes a set with small limits; pymavlink (`mavutil.mavlink_connection(path)`, which
shares no code with shearguard) must read every kept file with no BAD_DATA and at least one
record, the files must keep the limits (count, size per file, total), and the records must run
on in time across the files in their numbered order (oldest first, the active file last).

Usage: tlog_rotation_oracle.py. Exit status 0 when every check passes, 1 on any failure, 2 on a
setup error.
"""

from __future__ import annotations

import re
import tempfile
from pathlib import Path

import oracle_common as oc  # first: it chooses MAVLink 2

from pymavlink import mavutil

MAX_BYTES = 128 * 1024
MAX_FILES = 5
TOTAL_BYTES = 512 * 1024


def main() -> int:
    oc.require_binary()
    rep = oc.Report(echo=True)
    with tempfile.TemporaryDirectory(prefix="sg-rotation-") as d:
        out = Path(d)
        oc.run_shearguard("bench", "soak", "--hours", "0.05", "--seed", "5", "--fault-every", "20",
                          "--out", out, "--max-bytes", MAX_BYTES, "--max-files", MAX_FILES,
                          "--total-bytes", TOTAL_BYTES, timeout=600)
        rotated = sorted((p for p in out.iterdir() if re.fullmatch(r"daemon\.\d{6}\.tlog", p.name)),
                         key=lambda p: int(p.name.split(".")[1]))
        files = rotated + [out / "daemon.tlog"]
        rep.check(len(rotated) >= 2, f"{len(rotated)} rotated files kept beside the active one")
        rep.check(len(files) <= MAX_FILES, f"{len(files)} files ≤ max_files {MAX_FILES}")
        total = sum(p.stat().st_size for p in files)
        rep.check(total <= TOTAL_BYTES, f"{total} bytes ≤ total_bytes {TOTAL_BYTES}")
        last_t = None
        for p in files:
            size = p.stat().st_size
            rep.check(size <= MAX_BYTES, f"{p.name}: {size} bytes ≤ max_bytes {MAX_BYTES}")
            m = mavutil.mavlink_connection(str(p))
            n = bad = 0
            first = prev = None
            ordered = True
            while True:
                msg = m.recv_match()
                if msg is None:
                    break
                if msg.get_type() == "BAD_DATA":
                    bad += 1
                    continue
                n += 1
                t = msg._timestamp
                first = t if first is None else first
                if prev is not None and t + 1e-3 < prev:
                    ordered = False
                prev = t
            rep.check(n > 0 and bad == 0, f"{p.name}: pymavlink read {n} records, {bad} BAD_DATA")
            rep.check(ordered, f"{p.name}: timestamps in order")
            if last_t is not None and first is not None:
                rep.check(first + 1e-3 >= last_t,
                          f"{p.name} starts at or after the end of the file before it")
            last_t = prev if prev is not None else last_t
    return rep.finish()


if __name__ == "__main__":
    oc.main(main)

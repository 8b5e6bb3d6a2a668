"""scripts/monitor-change.py against hand-made before/after campaigns of four cases: a monitored
controller that gains a case with 2 m more height lost on the three both survive passes; one that
loses a case fails the change; the bare controller must be the same runs (a pair where it
differs is refused, naming it)."""
import csv
import importlib.util
import io
import os
import tempfile
from contextlib import redirect_stdout

HERE = os.path.dirname(os.path.abspath(__file__))
spec = importlib.util.spec_from_file_location(
    "monitor_change", os.path.join(HERE, "..", "..", "scripts", "monitor-change.py"))
mod = importlib.util.module_from_spec(spec)
spec.loader.exec_module(mod)

FIELDS = ["controller", "case_id", "seed", "survived", "height_lost_after_warning_m", "rta_alpha_engaged"]


def write(path, runs):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(FIELDS)
        for c, rs in runs.items():
            for k, (s, h, a) in enumerate(rs):
                w.writerow([c, f"case{k}", 1, s, h, a])


bare = [(1, 20, "")] * 3 + [(0, 5, "")]
before = {
    "onnx:p.onnx": [(1, 20, 1)] * 3 + [(0, 5, 0)],
    "onnx-bare:p.onnx": bare,
    "rta:toga-pitch:6": [(1, 30, 0)] * 4,
}
after_good = {
    "onnx:p.onnx": [(1, 22, 1)] * 3 + [(1, 30, 1)],
    "onnx-bare:p.onnx": bare,
    "rta:toga-pitch:6": [(1, 30, 1)] * 4,
}
after_bad = dict(after_good, **{"rta:toga-pitch:6": [(1, 30, 0)] * 3 + [(0, 5, 0)]})

d = tempfile.mkdtemp()
paths = {n: os.path.join(d, n + ".csv") for n in ["before", "good", "bad", "other"]}
write(paths["before"], before)
write(paths["good"], after_good)
write(paths["bad"], after_bad)
write(paths["other"], dict(after_good, **{"onnx-bare:p.onnx": [(1, 20, "")] * 4}))


def run(*args):
    out = io.StringIO()
    with redirect_stdout(out):
        mod.main(["monitor-change.py", *args])
    return out.getvalue()


text = run(paths["before"], paths["good"])
assert "onnx:p.onnx | 3 -> 4 | 3 -> 4 | +2.00 (3)" in text, text
assert "rta:toga-pitch:6 | 4 -> 4 | 0 -> 4 | +0.00 (4)" in text, text
assert "onnx-bare" not in text.split("\n", 2)[2], text
assert text.strip().endswith("monitored survival summed: 7 -> 8; the change passes"), text

text = run(paths["before"], paths["bad"], paths["before"], paths["good"])
assert "rta:toga-pitch:6 | 4 -> 3  (fewer)" in text, text
assert "; the change fails (a monitored controller survives fewer runs)" in text, text

try:
    run(paths["before"], paths["other"])
    raise AssertionError("a pair whose bare controller differs must be refused")
except SystemExit as e:
    assert "onnx-bare:p.onnx" in str(e) and "not one set of draws" in str(e), e
print("ok")

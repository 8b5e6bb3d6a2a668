"""scripts/adoption-rule.py against a hand-made pair of campaigns of four cases: the default
survives 3/4 monitored and bare; a family of two seeds that survives 4/4 bare and monitored with
less height lost than the law is adopted; a candidate that survives more bare but loses more
height than the law fails the rule; one that engages the α protection more often fails it; a
family that passes but is no better than the default (the same runs) is not adopted."""
import csv
import importlib.util
import io
import os
import sys
import tempfile
from contextlib import redirect_stdout

HERE = os.path.dirname(os.path.abspath(__file__))
spec = importlib.util.spec_from_file_location(
    "adoption_rule", os.path.join(HERE, "..", "..", "scripts", "adoption-rule.py"))
mod = importlib.util.module_from_spec(spec)
spec.loader.exec_module(mod)

FIELDS = ["controller", "case_id", "survived", "height_lost_after_warning_m", "rta_alpha_engaged"]
# controller -> per case (survived, height lost, α engaged)
runs = {
    "rta:toga-pitch:6": [(1, 30, 0)] * 4,
    "procedure": [(1, 20, 0)] * 3 + [(0, 50, 0)],
    "onnx:d.onnx": [(1, 20, 1)] * 3 + [(0, 5, 0)],
    "onnx-bare:d.onnx": [(1, 20, 0)] * 3 + [(0, 5, 0)],
    "onnx:x-mr-s1.onnx": [(1, 25, 0)] * 4,
    "onnx-bare:x-mr-s1.onnx": [(1, 25, 0)] * 4,
    "onnx:x-mr-s2.onnx": [(1, 27, 1)] * 4,
    "onnx-bare:x-mr-s2.onnx": [(1, 27, 0)] * 4,
    "onnx:deep.onnx": [(1, 40, 0)] * 4,        # more height than the law: fails
    "onnx-bare:deep.onnx": [(1, 40, 0)] * 4,
    "onnx:solo.onnx": [(1, 20, 0)] * 4,        # passes, one seed: not adopted
    "onnx-bare:solo.onnx": [(1, 20, 0)] * 4,
    "onnx:busy.onnx": [(1, 10, 1)] * 4,        # α protection in every run (default: 3 of 4)
    "onnx-bare:busy.onnx": [(1, 10, 0)] * 4,
    # The default's runs under two seeds' names: passes, no better, not adopted.
    "onnx:same-mr-s1.onnx": [(1, 20, 1)] * 3 + [(0, 5, 0)],
    "onnx-bare:same-mr-s1.onnx": [(1, 20, 0)] * 3 + [(0, 5, 0)],
    "onnx:same-mr-s2.onnx": [(1, 20, 1)] * 3 + [(0, 5, 0)],
    "onnx-bare:same-mr-s2.onnx": [(1, 20, 0)] * 3 + [(0, 5, 0)],
}


def write(path):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(FIELDS)
        for c, rs in runs.items():
            for k, (s, h, a) in enumerate(rs):
                w.writerow([c, f"case{k}", s, h, a])


d = tempfile.mkdtemp()
a, b = os.path.join(d, "ops.csv"), os.path.join(d, "paper.csv")
write(a)
write(b)
out = io.StringIO()
with redirect_stdout(out):
    mod.main(["adoption-rule.py", a, b, "--default", "d.onnx"])
text = out.getvalue()
rows = {l.split(" | ")[0]: l.split(" | ") for l in text.splitlines() if " | " in l}
assert rows["x-mr-sN.onnx"][1] == "2", rows["x-mr-sN.onnx"]
assert rows["x-mr-sN.onnx"][4] == "yes", text
assert rows["deep.onnx"][4] == "no", text
assert rows["busy.onnx"][4] == "no", text
assert rows["d.onnx"][4] == "(default)", text
assert rows["solo.onnx"][4] == "yes, but 1 seed(s)", text
assert rows["same-mr-sN.onnx"][4] == "yes, but no better than the default", text
# x: height vs the law (25 - 30 and 27 - 30 over four cases) = -4.0 m on both sets.
assert "-4.0 m" in rows["x-mr-sN.onnx"][2], rows["x-mr-sN.onnx"]
assert text.strip().endswith("adopted: x-mr-sN.onnx"), text
print("ok")

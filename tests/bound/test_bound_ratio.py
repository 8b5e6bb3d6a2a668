"""scripts/bound-ratio.py against a hand-computed fixture: the bound loses 10, 20, 30 m on three
warned cases, the policy 12, 24, 36 m (ratio 1.2 exactly, every resample too); a case the
policy does not survive, one without a warning and one the bound does not survive are left out;
survival counts every case."""
import csv
import importlib.util
import io
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
spec = importlib.util.spec_from_file_location(
    "bound_ratio", os.path.join(HERE, "..", "..", "scripts", "bound-ratio.py"))
mod = importlib.util.module_from_spec(spec)
spec.loader.exec_module(mod)

cases = [  # case, bound lost, bound survived, policy lost, policy survived
    ("a", "10", "1", "12", "1"),
    ("b", "20", "1", "24", "1"),
    ("c", "30", "1", "36", "1"),
    ("d", "15", "1", "90", "0"),   # the policy crashed: out
    ("e", "", "1", "", "1"),       # never warned: out
    ("f", "40", "0", "5", "1"),    # the bound crashed: out
]
rows = []
for cid, bl, bs, pl, ps in cases:
    rows.append({"controller": "optimal", "case_id": cid, "survived": bs,
                 "height_lost_after_warning_m": bl})
    rows.append({"controller": "policy", "case_id": cid, "survived": ps,
                 "height_lost_after_warning_m": pl})
table = {c: (k, n, r) for c, k, n, r in mod.ratio_table(rows)}
k, n, r = table["policy"]
assert (k, n) == (5, 6), (k, n)
assert r[0] == 3, r
assert abs(r[1] - 24.0) < 1e-12 and abs(r[2] - 20.0) < 1e-12, r
assert abs(r[3] - 1.2) < 1e-12, r
assert abs(r[4][0] - 1.2) < 1e-12 and abs(r[4][1] - 1.2) < 1e-12, r
assert table["optimal"][:2] == (5, 6)
# A bound name that is not in the campaign is refused naming it.
try:
    mod.ratio_table(rows, bound="oracle")
except SystemExit as e:
    assert "oracle" in str(e)
else:
    raise AssertionError("an unknown bound was accepted")
# A second campaign of the same cases replaces the policy's rows (the policy flown again, now
# losing 11, 22, 33 m: ratio 1.1) and keeps the bound's; other cases are refused.
again = [{"controller": "policy", "case_id": cid, "survived": ps,
          "height_lost_after_warning_m": str(float(pl) * 11 / 12) if pl else ""}
         for cid, _, _, pl, ps in cases]
merged = mod.merge([("first", rows), ("again", again)])
assert sum(r["controller"] == "policy" for r in merged) == len(cases)
table = {c: (k, n, r) for c, k, n, r in mod.ratio_table(merged)}
assert abs(table["policy"][2][3] - 1.1) < 1e-12, table["policy"]
# The same ids with other sensors (F against F-sensed) are other cases.
sensed = [dict(r, sensors="model") for r in again]
try:
    mod.merge([("first", rows), ("sensed.csv", sensed)])
except SystemExit as e:
    assert "sensed.csv" in str(e) and "sensors" in str(e)
else:
    raise AssertionError("a campaign of other sensors was merged")
try:
    mod.merge([("first", rows), ("other.csv", again[:2])])
except SystemExit as e:
    assert "other.csv" in str(e)
else:
    raise AssertionError("a campaign of other cases was merged")
print("ok")

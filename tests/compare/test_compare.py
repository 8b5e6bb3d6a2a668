#!/usr/bin/env python3
"""Tests of scripts/compare.py against a fixture computed by hand (tests/compare/metrics.csv).

Run: python3 tests/compare/test_compare.py (also run by the integration test `compare_script`).

The fixture: controllers A (baseline) and B on five cases. A survives c1, c2, c3, c5 (4/5), B
c1-c4 (4/5). Both survive c1, c2, c3, where B − A loses −2, −5, +1 m: mean −2 m, sample standard
deviation 3 m, t(0.975, 2) = 4.302653 (tables), half-width 4.302653 · 3 / √3 = 4.302653 · √3 = 7.452413 m. Wilson
for 4/5 at z = 1.959964: centre 0.669654, half-width 0.294121 → [0.375533, 0.963775]. Mean
height lost over the cases survived: A (10 + 20 + 12 + 5) / 4 = 11.75 m, B (8 + 15 + 13 + 30) / 4
= 16.5 m. Height band < 500 ft (100 m = 328 ft): c1, c2: −2, −5, mean −3.5, sd 2.121320, t(0.975,
1) = 12.706205, half-width 19.059307.
"""
import importlib.util
import io
import os
import subprocess
import sys
import unittest
from contextlib import redirect_stdout

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
SCRIPT = os.path.join(ROOT, "scripts", "compare.py")

spec = importlib.util.spec_from_file_location("compare", SCRIPT)
compare = importlib.util.module_from_spec(spec)
spec.loader.exec_module(compare)


class Compare(unittest.TestCase):
    def setUp(self):
        self.runs, self.order = compare.load(HERE)
        self.keys = sorted(self.runs["A"])

    def test_t_quantiles_match_the_tables(self):
        for df, t in [(1, 12.706205), (2, 4.302653), (4, 2.776445), (10, 2.228139), (30, 2.042272)]:
            self.assertAlmostEqual(compare.t_quantile(0.975, df), t, places=5)

    def test_overall(self):
        a, b = compare.compare(self.runs, ["A", "B"], "A", self.keys)
        self.assertEqual((a["survived"], a["runs"], b["survived"]), (4, 5, 4))
        for lo_hi in (a["ci"], b["ci"]):
            self.assertAlmostEqual(lo_hi[0], 0.375533, places=5)
            self.assertAlmostEqual(lo_hi[1], 0.963775, places=5)
        self.assertAlmostEqual(a["lost_mean"], 11.75)
        self.assertAlmostEqual(b["lost_mean"], 16.5)
        self.assertIsNone(a["paired"])
        m, lo, hi = b["paired"]
        self.assertEqual(b["pairs"], 3)
        self.assertAlmostEqual(m, -2.0)
        self.assertAlmostEqual(lo, -2.0 - 7.452413, places=4)
        self.assertAlmostEqual(hi, -2.0 + 7.452413, places=4)

    def test_bins(self):
        base = self.runs["A"]
        band = [k for k in self.keys if compare.height_band(base[k]) == "< 500 ft"]
        self.assertEqual([k[0] for k in band], ["c1", "c2"])
        _, b = compare.compare(self.runs, ["A", "B"], "A", band)
        m, lo, hi = b["paired"]
        self.assertAlmostEqual(m, -3.5)
        self.assertAlmostEqual(hi - m, 19.059307, places=4)
        self.assertEqual(compare.model_error_bin(base[("c2", "0")]), "adverse")
        self.assertEqual(compare.model_error_bin(base[("c3", "0")]), "mild")
        self.assertEqual(compare.model_error_bin(base[("c1", "0")]), "nominal")
        self.assertEqual(compare.intensity_bin(base[("c2", "0")]), "15-20 m/s")

    def test_command_line(self):
        out = io.StringIO()
        with redirect_stdout(out):
            compare.main(["compare.py", HERE, "A", "B", "--markdown"])
        text = out.getvalue()
        self.assertIn("| B | 4/5 | 80.0 % [37.6, 96.4] | 16.5 | -2.0 [-9.5, +5.5] (n=3) |", text)
        for axis in ("height band", "intensity", "phase", "model error"):
            self.assertIn(f"### By {axis}", text)
        # An unknown controller is an error naming it.
        r = subprocess.run([sys.executable, SCRIPT, HERE, "A", "C"], capture_output=True, text=True)
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("'C'", r.stderr)


if __name__ == "__main__":
    unittest.main()

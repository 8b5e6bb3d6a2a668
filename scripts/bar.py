#!/usr/bin/env python3
"""the bar from campaign metrics: every controller against a baseline (the procedure).

Usage: bar.py METRICS.csv [METRICS.csv ...] [--baseline procedure] [--markdown]

Runs are paired by case_id (the same case flown by each controller; files of separate campaigns
over the same suite can be given together). Per controller: survival with the 95 % Wilson
interval and its difference from the baseline; the mean paired difference of minimum height over
the cases both survive, with a 95 % normal interval; the number of height bands at the warning
and of intensity bins (the summary's bins: < 500 / 500-1000 / 1000-1500 / >= 1500 ft and 5 m/s)
and phases where it survives fewer cases than the baseline, and the worst such deficit.
"""
import csv
import math
import os
import statistics
import sys


# One copy of the bins and the Wilson interval: scripts/compare.py's.
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from compare import height_band, intensity_bin, wilson  # noqa: E402

AXES = [("height band", height_band), ("intensity", intensity_bin), ("phase", lambda r: r["phase"])]


def main(argv):
    files, baseline, markdown = [], "procedure", False
    i = 1
    while i < len(argv):
        if argv[i] == "--baseline":
            baseline = argv[i + 1]
            i += 2
        elif argv[i] == "--markdown":
            markdown = True
            i += 1
        else:
            files.append(argv[i])
            i += 1
    if not files:
        raise SystemExit(__doc__)
    runs = {}
    order = []
    for f in files:
        for r in csv.DictReader(open(f)):
            c = r["controller"]
            if c not in runs:
                runs[c] = {}
                order.append(c)
            runs[c][r["case_id"] + "#" + r["seed"]] = r
    if baseline not in runs:
        raise SystemExit(f"baseline `{baseline}` not among {order}")
    base = runs[baseline]
    header = "| controller | survival (95 % CI) | vs baseline | paired min height (cases) | bins below baseline (worst) |"
    print(header if markdown else header.replace("|", " ").strip())
    if markdown:
        print("|---|---|---|---|---|")
    for c in order:
        rs = runs[c]
        keys = [k for k in rs if k in base]
        n = len(keys)
        k_ok = sum(rs[k]["survived"] == "1" for k in keys)
        kb = sum(base[k]["survived"] == "1" for k in keys)
        lo, hi = wilson(k_ok, n)
        surv = f"{100 * k_ok / n:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]" if n else "-"
        delta = f"{100 * (k_ok - kb) / n:+.1f} pt" if n else "-"
        if c == baseline:
            print(f"| {c} | {surv} | - | - | - |" if markdown else f"{c}: {surv}")
            continue
        d = [float(rs[k]["min_height_m"]) - float(base[k]["min_height_m"]) for k in keys
             if rs[k]["survived"] == "1" and base[k]["survived"] == "1"]
        if len(d) >= 2:
            m = statistics.fmean(d)
            h = 1.959963984540054 * statistics.stdev(d) / math.sqrt(len(d))
            paired = f"{m:+.1f} m [{m - h:+.1f}, {m + h:+.1f}] ({len(d)})"
        else:
            paired = "-"
        below, worst = 0, None
        for _, of in AXES:
            bins = {}
            for k in keys:
                b = of(base[k])
                s = bins.setdefault(b, [0, 0])
                s[0] += rs[k]["survived"] == "1"
                s[1] += base[k]["survived"] == "1"
            for b, (a, bb) in bins.items():
                if a < bb:
                    below += 1
                    if worst is None or a - bb < worst[1]:
                        worst = (b, a - bb)
        bins_txt = f"{below}" + (f" ({worst[0]}: {worst[1]:+d})" if worst else "")
        line = f"| {c} | {surv} | {delta} | {paired} | {bins_txt} |"
        print(line if markdown else line.replace("|", " ").strip())


if __name__ == "__main__":
    main(sys.argv)

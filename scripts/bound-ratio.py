#!/usr/bin/env python3
"""Height lost after the warning against the optimal bound's, from campaigns' metrics.csv.

Usage: bound-ratio.py METRICS.csv [MORE.csv ...] [--bound CONTROLLER] [--markdown]

Per controller, over the cases that it and the bound (default `optimal`) both survive and in
which both were warned: the mean height lost after the warning (`height_lost_after_warning_m`:
the height at the warning less the lowest height from the warning on), the bound's mean over
the same cases, and their ratio (the issue's "no more than 1.2 x the bound's height") with a
95 % paired bootstrap interval (2,000 resamples of the cases, seed 1). Also each controller's
survival count. Runs are paired by case_id.

Several files of the same suite (the same case_ids; refused otherwise, naming the file) are
read in order, a controller's rows in a later file replacing its rows in the earlier ones: the
bound, which costs minutes per case, is flown once and a changed controller flown again in a
campaign of its own.
"""
import csv
import importlib.util
import os
import random
import sys


def _load(name, file):
    spec = importlib.util.spec_from_file_location(
        name, os.path.join(os.path.dirname(os.path.abspath(__file__)), file))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


_ablation = _load("learn_ablation", "learn-ablation.py")


def lost(r):
    v = r.get("height_lost_after_warning_m", "")
    return float(v) if v not in ("", None) else None


def ratio_table(rows, bound="optimal", resamples=2000, seed=1):
    by, order = _ablation.group(rows)
    if bound not in by:
        raise SystemExit(f"bound-ratio: `{bound}` is not in the campaign ({', '.join(order)})")
    out = []
    for c in order:
        rs = by[c]
        survived = sum(int(r["survived"]) for r in rs.values())
        if c == bound:
            out.append((c, survived, len(rs), None))
            continue
        pairs = _ablation.paired(by, c, bound, lost)
        if not pairs or sum(b for _, b in pairs) <= 0:
            out.append((c, survived, len(rs), (len(pairs), None, None, None, None)))
            continue
        mean_c = sum(a for a, _ in pairs) / len(pairs)
        mean_b = sum(b for _, b in pairs) / len(pairs)
        rng = random.Random(seed)
        boot = []
        for _ in range(resamples):
            s = [pairs[rng.randrange(len(pairs))] for _ in pairs]
            den = sum(b for _, b in s)
            if den > 0:
                boot.append(sum(a for a, _ in s) / den)
        boot.sort()
        lo, hi = boot[int(0.025 * len(boot))], boot[int(0.975 * len(boot)) - 1]
        out.append((c, survived, len(rs), (len(pairs), mean_c, mean_b, mean_c / mean_b, (lo, hi))))
    return out


# The columns that describe a case in metrics.csv, beside its id.
CASE_FIELDS = ("base", "seed", "sensors", "phase", "max_downdraft_mps", "radius_m")


def merge(tables):
    """Rows of several campaigns, `tables` a list of (name, rows): a controller in a later one
    replaces its rows in the earlier ones; every campaign must cover the same case_ids."""
    cases, out = None, {}
    for name, rows in tables:
        # A case is its id and what the campaign says it was (F and F-sensed share the ids).
        ids = {(r["case_id"],) + tuple(r.get(k, "") for k in CASE_FIELDS) for r in rows}
        if cases is None:
            cases = ids
        elif ids != cases:
            raise SystemExit(f"bound-ratio: {name} has other cases than the first file "
                             f"({len(ids ^ cases)} differ in {', '.join(('case_id',) + CASE_FIELDS)}): "
                             "not the same suite")
        per = {}
        for r in rows:
            per.setdefault(r["controller"], []).append(r)
        out.update(per)
    return [r for rs in out.values() for r in rs]


def main(argv):
    files, bound, markdown = [], "optimal", False
    i = 1
    while i < len(argv):
        if argv[i] == "--bound":
            bound = argv[i + 1]
            i += 2
            continue
        if argv[i] == "--markdown":
            markdown = True
        else:
            files.append(argv[i])
        i += 1
    if not files:
        sys.exit(__doc__)
    tables = []
    for f in files:
        with open(f, newline="") as fh:
            tables.append((f, list(csv.DictReader(fh))))
    rows = merge(tables)
    head = ["controller", "survived", "n (both survive, warned)", "height lost (m)",
            f"{bound}'s (m)", "ratio [95 % CI]"]
    lines = [head]
    for c, k, n, r in ratio_table(rows, bound):
        if r is None:
            lines.append([c, f"{k}/{n}", "—", "—", "—", "—"])
        elif r[1] is None:
            lines.append([c, f"{k}/{n}", str(r[0]), "–", "–", "–"])
        else:
            m, mb, q, (lo, hi) = r[1], r[2], r[3], r[4]
            lines.append([c, f"{k}/{n}", str(r[0]), f"{m:.1f}", f"{mb:.1f}",
                          f"{q:.2f} [{lo:.2f}, {hi:.2f}]"])
    _ablation.print_table(lines, markdown)


if __name__ == "__main__":
    main(sys.argv)

#!/usr/bin/env python3
"""The learning ablation table from one campaign's metrics.csv (or several over the same suite).

Usage: learn-ablation.py METRICS.csv [...] --ref CONTROLLER [--ref CONTROLLER ...] [--markdown]

Per controller: survival with the 95 % Wilson interval; for each reference controller the mean
paired height lost after the warning (this controller minus the reference, over the cases both
survive, with a 95 % t interval; negative = loses less height); and, where the campaign has the
column, the share of monitored escapes in which the monitor's alpha protection engaged.

Height lost after the warning = warning height - minimum height after the warning: the
campaign's column `height_lost_after_warning_m` (`eval::campaign::metrics`), else, for campaigns
written before it, warning_height_m - min_height_m (the same only when the episode's minimum
comes after the warning: on a take-off the minimum is the runway before lift-off, so that
fallback counts the whole warning height for every controller and dilutes a paired difference;
a case without a warning is left out of the paired heights). Until 2026-12-25 the script read a
column name the campaigns never wrote and always took the fallback: its tables before then
(`ablation.txt` files of val20-val22) are diluted on ops-train by its take-off draws (e.g. the
law against the procedure on val23-ops-train: +16.7 m then, +22.0 m by the column; on the
paper's trim-held draws they agree within 0.1 m). Runs are paired by case_id.
"""
import csv
import importlib.util
import math
import os
import statistics
import sys


def _load(name, file):
    spec = importlib.util.spec_from_file_location(
        name, os.path.join(os.path.dirname(os.path.abspath(__file__)), file))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


wilson = _load("summary_table", "summary-table.py").wilson

# Student t 0.975 quantiles (df 1..30), then the normal's.
T975 = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179,
        2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064,
        2.060, 2.056, 2.052, 2.048, 2.045, 2.042]


def t975(df):
    return T975[df - 1] if df <= len(T975) else 1.96


def height_lost(r):
    v = r.get("height_lost_after_warning_m", "")
    if v not in ("", None):
        return float(v)
    if r["warning_height_m"] == "":
        return None
    return float(r["warning_height_m"]) - float(r["min_height_m"])


def alpha_engaged(r):
    """True/False where the campaign says whether the alpha protection engaged; None if not."""
    for key in ("alpha_protection", "rta_alpha_engaged", "alpha_engaged"):
        v = r.get(key, "")
        if v not in ("", None):
            return v not in ("0", "false", "no")
    v = r.get("rta_alpha_limited_s", "")
    if v not in ("", None):
        return float(v) > 0.0
    return None


def group(rows):
    """Runs by controller, then by case_id, and the controllers in their first-seen order."""
    by, order = {}, []
    for r in rows:
        c = r["controller"]
        if c not in by:
            by[c] = {}
            order.append(c)
        by[c][r["case_id"]] = r
    return by, order


def paired(by, c, ref, value):
    """(value of c's run, value of ref's run) over the cases both survive where both values
    are known (`value(row)` not None), paired by case_id."""
    out = []
    for cid, r in by[c].items():
        q = by[ref].get(cid)
        if q is None or r["survived"] != "1" or q["survived"] != "1":
            continue
        a, b = value(r), value(q)
        if a is not None and b is not None:
            out.append((a, b))
    return out


def main(argv):
    files, refs, markdown = [], [], False
    i = 1
    while i < len(argv):
        if argv[i] == "--ref":
            refs.append(argv[i + 1])
            i += 2
            continue
        if argv[i] == "--markdown":
            markdown = True
        else:
            files.append(argv[i])
        i += 1
    if not files:
        sys.exit(__doc__)
    rows = []
    for f in files:
        with open(f, newline="") as fh:
            rows.extend(csv.DictReader(fh))
    by, order = group(rows)
    for ref in refs:
        if ref not in by:
            sys.exit(f"learn-ablation: reference `{ref}` is not in the campaign ({', '.join(order)})")
    head = ["controller", "runs", "survival [95 % CI]"]
    head += [f"height lost vs {ref} (m, paired, n)" for ref in refs]
    head += ["alpha protection engaged"]
    out = [head]
    for c in order:
        rs = by[c]
        n = len(rs)
        k = sum(int(r["survived"]) for r in rs.values())
        lo, hi = wilson(k, n)
        line = [c, str(n), f"{100 * k / n:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]"]
        for ref in refs:
            if ref == c:
                line.append("—")
                continue
            d = [a - b for a, b in paired(by, c, ref, height_lost)]
            if len(d) >= 2:
                m = statistics.fmean(d)
                h = t975(len(d) - 1) * statistics.stdev(d) / math.sqrt(len(d))
                line.append(f"{m:+.1f} [{m - h:+.1f}, {m + h:+.1f}] ({len(d)})")
            else:
                line.append(f"– ({len(d)})")
        eng = [alpha_engaged(r) for r in rs.values()]
        eng = [e for e in eng if e is not None]
        line.append(f"{100 * sum(eng) / len(eng):.1f} % ({sum(eng)}/{len(eng)})" if eng else "–")
        out.append(line)
    print_table(out, markdown)


def print_table(out, markdown):
    """Print rows `out` (the first the header) as a Markdown table or as aligned columns."""
    if markdown:
        print("| " + " | ".join(out[0]) + " |")
        print("|" + "---|" * len(out[0]))
        for line in out[1:]:
            print("| " + " | ".join(line) + " |")
    else:
        w = [max(len(x[i]) for x in out) for i in range(len(out[0]))]
        for line in out:
            print("  ".join(x.ljust(w[i]) for i, x in enumerate(line)))


if __name__ == "__main__":
    main(sys.argv)

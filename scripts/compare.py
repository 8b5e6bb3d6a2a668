#!/usr/bin/env python3
"""Compare controllers of one campaign: survival and paired height lost after the warning.

Usage: compare.py CAMPAIGN_DIR_OR_METRICS.csv CONTROLLER CONTROLLER [CONTROLLER ...]
                  [--baseline CONTROLLER] [--markdown] [--min-runs N]

Runs are paired by (case_id, seed). For every controller: survival (survived / runs) with its
95 % Wilson score interval, and the mean height lost after the warning (metrics.csv
`height_lost_after_warning_m`: the height at the warning less the lowest height from the warning
on) over the runs it survives. Against the baseline (the first controller unless --baseline):
the paired mean difference of height lost (controller − baseline) over the cases both survive,
with a 95 % Student t interval (negative: the controller loses less height). Overall, then per
bin of: height band at the warning (< 500 / 500-1000 / 1000-1500 / >= 1500 ft), intensity
(5 m/s bins of the maximum downdraft), phase, and model-error bin (`nominal`; `adverse`: drag
factor cd >= 1.15 or thrust factor thr <= 0.92, the performance-losing model errors; `mild`:
every other perturbation). Bins with fewer than --min-runs runs (default 1) are left out.

Python 3.11 standard library only. Test: tests/compare/test_compare.py (a fixture computed by
hand).
"""
import csv
import math
import os
import re
import sys

Z95 = 1.959963984540054


def wilson(k, n, z=Z95):
    """The Wilson score interval for k successes in n trials."""
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (max(0.0, c - h), min(1.0, c + h))


def _betacf(a, b, x):
    # Continued fraction of the regularised incomplete beta function (Lentz's method, as in
    # Press et al., Numerical Recipes, 2nd ed., section 6.4); written here because the standard
    # library has no Student t distribution.
    tiny = 1e-300
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c, d = 1.0, 1.0 - qab * x / qap
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 300):
        m2 = 2 * m
        aa = m * (b - m) * x / ((qam + m2) * (a + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        h *= d * c
        aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        de = d * c
        h *= de
        if abs(de - 1.0) < 1e-15:
            break
    return h


def _betai(a, b, x):
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    lbt = math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log(1 - x)
    if x < (a + 1) / (a + b + 2):
        return math.exp(lbt) * _betacf(a, b, x) / a
    return 1.0 - math.exp(lbt) * _betacf(b, a, 1 - x) / b


def t_cdf(t, df):
    """The Student t distribution function with df degrees of freedom."""
    x = df / (df + t * t)
    tail = 0.5 * _betai(df / 2.0, 0.5, x)
    return 1.0 - tail if t >= 0 else tail


def t_quantile(p, df):
    """The p-quantile of Student's t with df degrees of freedom (bisection on t_cdf)."""
    lo, hi = -1e3, 1e3
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if t_cdf(mid, df) < p:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def mean_interval(xs):
    """Mean of xs with its 95 % Student t interval ((mean, lo, hi); lo = hi = mean for one)."""
    n = len(xs)
    if n == 0:
        return None
    m = sum(xs) / n
    if n == 1:
        return (m, m, m)
    sd = math.sqrt(sum((x - m) ** 2 for x in xs) / (n - 1))
    half = t_quantile(0.975, n - 1) * sd / math.sqrt(n)
    return (m, m - half, m + half)


def height_band(r):
    h = r.get("warning_height_m", "")
    if h == "":
        return "no warning"
    ft = float(h) / 0.3048
    if ft < 500:
        return "< 500 ft"
    if ft < 1000:
        return "500-1000 ft"
    if ft < 1500:
        return "1000-1500 ft"
    return ">= 1500 ft"


def intensity_bin(r):
    lo = math.floor(float(r["max_downdraft_mps"]) / 5.0) * 5
    return f"{lo}-{lo + 5} m/s"


def model_error_bin(r):
    label = r.get("model_error", "nominal")
    if label in ("nominal", "", "not recorded"):
        return "nominal"
    factors = {k: float(v) for k, v in re.findall(r"([a-z]+)(-?[0-9.eE+-]+?)(?=\+[a-z]|$)", label)}
    if factors.get("cd", 1.0) >= 1.15 or factors.get("thr", 1.0) <= 0.92:
        return "adverse"
    return "mild"


AXES = [
    ("height band", height_band),
    ("intensity", intensity_bin),
    ("phase", lambda r: r["phase"]),
    ("model error", model_error_bin),
]


def _key(s):
    m = re.search(r"-?[0-9]+(\.[0-9]+)?", s)
    return (float(m.group(0)) if m else math.inf, s)


def load(path):
    if os.path.isdir(path):
        path = os.path.join(path, "metrics.csv")
    runs, order = {}, []
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        if "height_lost_after_warning_m" not in (reader.fieldnames or []):
            raise SystemExit(f"{path}: no `height_lost_after_warning_m` column (a campaign written before it; fly it again)")
        for r in reader:
            c = r["controller"]
            if c not in runs:
                runs[c] = {}
                order.append(c)
            runs[c][(r["case_id"], r["seed"])] = r
    return runs, order


def lost(r):
    v = r["height_lost_after_warning_m"]
    return float(v) if v != "" else None


def compare(runs, controllers, baseline, keys):
    """Rows for `controllers` over the run keys `keys` (common to all)."""
    out = []
    base = runs[baseline]
    for c in controllers:
        mine = [runs[c][k] for k in keys]
        n = len(mine)
        k = sum(r["survived"] == "1" for r in mine)
        lo, hi = wilson(k, n)
        own = [lost(r) for r in mine if r["survived"] == "1" and lost(r) is not None]
        pairs = [
            lost(runs[c][key]) - lost(base[key])
            for key in keys
            if runs[c][key]["survived"] == "1" and base[key]["survived"] == "1"
            and lost(runs[c][key]) is not None and lost(base[key]) is not None
        ]
        out.append({
            "controller": c,
            "runs": n,
            "survived": k,
            "survival": k / n if n else float("nan"),
            "ci": (lo, hi),
            "lost_mean": sum(own) / len(own) if own else None,
            "paired": None if c == baseline else mean_interval(pairs),
            "pairs": len(pairs),
        })
    return out


def fmt_rows(rows, markdown, baseline, label=None):
    lines = []
    for r in rows:
        surv = f"{100 * r['survival']:.1f} % [{100 * r['ci'][0]:.1f}, {100 * r['ci'][1]:.1f}]"
        lm = "–" if r["lost_mean"] is None else f"{r['lost_mean']:.1f}"
        if r["controller"] == baseline:
            pd = "(baseline)"
        elif r["paired"] is None:
            pd = "– (no case both survive)"
        else:
            m, a, b = r["paired"]
            pd = f"{m:+.1f} [{a:+.1f}, {b:+.1f}] (n={r['pairs']})"
        cells = ([label] if label is not None else []) + [r["controller"], f"{r['survived']}/{r['runs']}", surv, lm, pd]
        lines.append("| " + " | ".join(cells) + " |" if markdown else "  ".join(cells))
    return lines


def main(argv):
    args, baseline, markdown, min_runs = [], None, False, 1
    i = 1
    while i < len(argv):
        if argv[i] == "--baseline":
            baseline = argv[i + 1]
            i += 2
        elif argv[i] == "--markdown":
            markdown = True
            i += 1
        elif argv[i] == "--min-runs":
            min_runs = int(argv[i + 1])
            i += 2
        else:
            args.append(argv[i])
            i += 1
    if len(args) < 3:
        raise SystemExit(__doc__)
    runs, order = load(args[0])
    controllers = args[1:]
    missing = [c for c in controllers if c not in runs]
    if missing:
        raise SystemExit(f"controllers {missing} not in the campaign (it has {order})")
    baseline = baseline or controllers[0]
    if baseline not in runs:
        raise SystemExit(f"baseline `{baseline}` not in the campaign (it has {order})")
    if baseline not in controllers:
        controllers = [baseline] + controllers
    keys = set(runs[controllers[0]])
    for c in controllers[1:]:
        keys &= set(runs[c])
    keys = sorted(keys)
    if not keys:
        raise SystemExit("no run common to all the controllers")
    head = "| controller | survived | survival [95 % CI] | mean height lost, survived (m) | paired Δ height lost vs baseline (m) [95 % t CI] |"
    sep = "|---|---:|---|---:|---|"
    print(f"{len(keys)} runs per controller; baseline {baseline}; Δ = controller − baseline over the cases both survive")
    print()
    print("Overall" if not markdown else "### Overall\n")
    if markdown:
        print(head)
        print(sep)
    for line in fmt_rows(compare(runs, controllers, baseline, keys), markdown, baseline):
        print(line)
    base = runs[controllers[0]]
    for axis, bin_of in AXES:
        bins = sorted({bin_of(base[k]) for k in keys}, key=_key)
        if len(bins) < 2:
            continue
        print()
        print(f"By {axis}" if not markdown else f"### By {axis}\n")
        if markdown:
            print("| bin " + head)
            print("|---" + sep)
        for b in bins:
            sub = [k for k in keys if bin_of(base[k]) == b]
            if len(sub) < min_runs:
                continue
            for line in fmt_rows(compare(runs, controllers, baseline, sub), markdown, baseline, label=b):
                print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))

#!/usr/bin/env python3
"""Choose each guidance law's gains from a search campaign (scripts/tune-laws.sh).

Usage: choose-gains.py CAMPAIGN_DIR

Reads CAMPAIGN_DIR/metrics.csv (each law as `rta:LAW:GAINS`, every candidate on the same draws)
and applies the criterion fixed before the search: per law family (`toga-pitch`, `alpha-hold`,
`gamma`, `sgg`, `altitude`, `zhao-bryson`, `guided`), (1) the most draws survived; (2) among the candidates
tied on (1), the lowest mean height lost after the warning over the draws every tied candidate
survives (paired); (3) the first in the campaign's order. Writes CAMPAIGN_DIR/chosen-gains.json
(machine-readable: per family the chosen spec, its gains, survival and the runner-up) and
CAMPAIGN_DIR/chosen-gains.md (the table), and prints the table. Python 3.11 standard library.
"""
import csv
import importlib.util
import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
_spec = importlib.util.spec_from_file_location("compare", os.path.join(HERE, "compare.py"))
compare = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(compare)

CRITERION = (
    "per law family: (1) most draws survived; (2) among those tied, lowest mean height lost "
    "after the warning over the draws with a warning that every tied candidate survives (paired); (3) grid order"
)


def family(spec):
    inner = spec[4:] if spec.startswith("rta:") else spec
    return inner.split(":", 1)[0]


def choose(runs, order):
    families = {}
    for c in order:
        if c.startswith("rta:"):
            families.setdefault(family(c), []).append(c)
    keys = sorted(set.intersection(*(set(runs[c]) for c in order)))
    out = {}
    for fam, cands in families.items():
        surv = {c: sum(runs[c][k]["survived"] == "1" for k in keys) for c in cands}
        best = max(surv.values())
        tied = [c for c in cands if surv[c] == best]
        # The escapes every tied candidate survives (draws without a warning have no height lost).
        common = [
            k
            for k in keys
            if all(runs[c][k]["survived"] == "1" and runs[c][k]["height_lost_after_warning_m"] != "" for c in tied)
        ]

        def lost_mean(c, ks):
            xs = [float(runs[c][k]["height_lost_after_warning_m"]) for k in ks]
            return sum(xs) / len(xs) if xs else float("inf")

        ranked = sorted(tied, key=lambda c: (lost_mean(c, common), tied.index(c)))
        rows = []
        for c in cands:
            lo, hi = compare.wilson(surv[c], len(keys))
            rows.append({
                "spec": c,
                "survived": surv[c],
                "runs": len(keys),
                "survival_ci95": [lo, hi],
                "tied_on_survival": c in tied,
                "mean_height_lost_paired_m": lost_mean(c, common) if c in tied else None,
            })
        chosen = ranked[0]
        out[fam] = {
            "chosen": chosen,
            "gains": chosen.split(":")[2:],
            "survived": surv[chosen],
            "runs": len(keys),
            "paired_draws": len(common),
            "mean_height_lost_paired_m": lost_mean(chosen, common),
            "runner_up": ranked[1] if len(ranked) > 1 else None,
            "candidates": rows,
        }
    return out, len(keys)


def main(argv):
    if len(argv) != 2:
        raise SystemExit(__doc__)
    d = argv[1]
    runs, order = compare.load(d)
    info = json.load(open(os.path.join(d, "campaign.json")))
    chosen, n = choose(runs, order)
    doc = {
        "format": "shearguard-law-gains/1",
        "suite": info.get("suite"),
        "draws": info.get("cases"),
        "warning": info.get("warning"),
        "command": "scripts/tune-laws.sh",
        "criterion": CRITERION,
        "laws": chosen,
    }
    lines = [
        f"Gain search on {n} validation draws of ops-train ({info.get('suite')}, warning {info.get('warning')}); "
        f"criterion: {CRITERION}.",
        "",
        "| law | grid | chosen | survived | 95 % CI | mean height lost, paired (m) | runner-up |",
        "|---|---|---|---:|---|---:|---|",
    ]
    for fam, c in chosen.items():
        grid = ", ".join(r["spec"].split(":", 2)[2] for r in c["candidates"])
        r = next(r for r in c["candidates"] if r["spec"] == c["chosen"])
        lines.append(
            f"| {fam} | {grid} | `{c['chosen']}` | {c['survived']}/{c['runs']} | "
            f"[{100 * r['survival_ci95'][0]:.1f}, {100 * r['survival_ci95'][1]:.1f}] % | "
            f"{c['mean_height_lost_paired_m']:.1f} (n={c['paired_draws']}) | {c['runner_up'] or '–'} |"
        )
    text = "\n".join(lines) + "\n"
    tmp = os.path.join(d, "chosen-gains.json.tmp")
    with open(tmp, "w") as f:
        json.dump(doc, f, indent=2)
        f.write("\n")
    os.replace(tmp, os.path.join(d, "chosen-gains.json"))
    tmp = os.path.join(d, "chosen-gains.md.tmp")
    with open(tmp, "w") as f:
        f.write(text)
    os.replace(tmp, os.path.join(d, "chosen-gains.md"))
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))

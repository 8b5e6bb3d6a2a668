"""Reading a campaign's metrics.csv for the scripts that judge campaigns (adoption-rule.py,
monitor-change.py): every run keyed by controller, then (case_id, seed)."""
import collections
import csv
import sys


def load(path, tool):
    """`{controller: {(case_id, seed): row}}` of the campaign `path`; a run flown twice stops
    `tool` with a message naming the file, the controller and the case."""
    by = collections.defaultdict(dict)
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            key = (r["case_id"], r.get("seed", ""))
            if key in by[r["controller"]]:
                sys.exit(f"{tool}: {path}: `{r['controller']}` flies `{key[0]}` twice with seed {key[1]}")
            by[r["controller"]][key] = r
    return by


def alpha_engaged(row):
    """The run's α protection engaged (`rta_alpha_engaged`: `1` or `true`)."""
    return row.get("rta_alpha_engaged") in ("1", "true")


def paired_height_delta(runs, baseline):
    """The mean of `runs`' height lost after the warning less `baseline`'s over the cases
    (keys of `runs`) both survive with a value, and their number (`nan`, 0 without one)."""
    d = []
    for k, r in runs.items():
        o = baseline[k]
        a, b = r["height_lost_after_warning_m"], o["height_lost_after_warning_m"]
        if r["survived"] == "1" and o["survived"] == "1" and a and b:
            d.append(float(a) - float(b))
    return (sum(d) / len(d) if d else float("nan")), len(d)

#!/usr/bin/env python3
"""The adoption rule of policies/ops/LEARNING-20.md on two validation campaigns.

Usage: adoption-rule.py OPS_TRAIN_METRICS.csv PAPER_TRAIN_METRICS.csv [--default SPEC_PATH]
       [--law SPEC] [--procedure SPEC] [--min-seeds N]

Every policy file flown as `onnx:F` and `onnx-bare:F` in both campaigns is a candidate; files
that differ only in the seed (`-mr-s1`/`-mr-s2`, `l22-s1-`/`l22-s2-`) are one family, scored by
its mean. A family passes when, on both sets, it survives bare at least as often as the
procedure and as the current default (`--default`, default policies/guidance-ops.onnx),
monitored at least as often as the default, engages the α protection in no more runs, and loses
no more height after the warning than the law (`--law`, default rta:toga-pitch:6; mean paired
difference over the cases both survive). Among those that pass and were flown with at least
`--min-seeds` seeds (default 2: the rule is on two-seed means), the most bare survival summed
over both sets is adopted, ties by the most monitored survival summed — if that pair is above
the default's (a family that passes but is no better than the default on it is not adopted:
there is nothing to adopt; added 2026-12-25, after `val27-reward-*` passed a family equal to the
default within one draw). Prints one row a family.
"""
import collections
import re
import statistics as st
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import campaign_metrics  # noqa: E402


def load(path):
    return campaign_metrics.load(path, "adoption-rule")


def survival(by, c):
    return 100 * sum(int(r["survived"]) for r in by[c].values()) / len(by[c])


def alpha_protection(by, c):
    return 100 * sum(campaign_metrics.alpha_engaged(r) for r in by[c].values()) / len(by[c])


def height_vs(by, c, law):
    return campaign_metrics.paired_height_delta(by[c], by[law])[0]


def family(path):
    """The file's family: its seed (`-mr-sK/`, `-mr-sK.`, or the first `-sK-` after the run name
    `lNN[-tag…]`) as `N`."""
    path = re.sub(r"-mr-s\d+(?=[/.])", "-mr-sN", path)
    return re.sub(r"(l\d+(?:-[^/-]+)*?)-s\d+-", r"\1-sN-", path, count=1)


def main(argv):
    opts = {"--default": "policies/guidance-ops.onnx", "--law": "rta:toga-pitch:6", "--procedure": "procedure",
            "--min-seeds": "2"}
    files = []
    i = 1
    while i < len(argv):
        if argv[i] in opts:
            opts[argv[i]] = argv[i + 1]
            i += 2
        else:
            files.append(argv[i])
            i += 1
    if len(files) != 2:
        sys.exit(__doc__)
    sets = {name: load(f) for name, f in zip(("ops-train", "paper-train"), files)}
    law, proc, default = opts["--law"], opts["--procedure"], opts["--default"]
    fams = collections.defaultdict(list)
    for c in sets["ops-train"]:
        if c.startswith("onnx:") and all(c in s and "onnx-bare:" + c[5:] in s for s in sets.values()):
            fams[family(c[5:])].append(c[5:])
    score = {}
    for key, members in fams.items():
        score[key] = {
            name: tuple(st.mean(f(by, m) for m in members) for f in (
                lambda by, m: survival(by, "onnx:" + m),
                lambda by, m: survival(by, "onnx-bare:" + m),
                lambda by, m: alpha_protection(by, "onnx:" + m),
                lambda by, m: height_vs(by, "onnx:" + m, law)))
            for name, by in sets.items()}
    default = family(default)
    if default not in score:
        sys.exit(f"adoption-rule: the default `{default}` is not in both campaigns")
    base = score[default]
    procs = {name: survival(by, proc) for name, by in sets.items()}
    print(f"law {law}: " + ", ".join(f"{n} {survival(by, law):.2f} %" for n, by in sets.items())
          + f"; {proc}: " + ", ".join(f"{n} {v:.2f} %" for n, v in procs.items()))
    print("family | seeds | ops-train mon / bare, α prot., height vs law | paper-train mon / bare, α prot., height vs law | passes | bare sum")
    best = None
    for key, m in score.items():
        ok = key != default and all(
            m[n][1] >= procs[n] - 1e-9 and m[n][1] >= base[n][1] - 1e-9 and m[n][0] >= base[n][0] - 1e-9
            and m[n][2] <= base[n][2] + 1e-9 and m[n][3] <= 0 for n in sets)
        bare = sum(m[n][1] for n in sets)
        mon = sum(m[n][0] for n in sets)
        o, p = m["ops-train"], m["paper-train"]
        seeds = len(fams[key])
        base_key = (sum(base[n][1] for n in sets), sum(base[n][0] for n in sets))
        verdict = "(default)" if key == default else ("no" if not ok else (
            f"yes, but {seeds} seed(s)" if seeds < int(opts["--min-seeds"]) else (
                "yes" if (bare, mon) > tuple(v + 1e-9 for v in base_key)
                else "yes, but no better than the default")))
        print(f"{key} | {seeds} | {o[0]:.2f} / {o[1]:.2f} %, {o[2]:.1f} %, {o[3]:+.1f} m | "
              f"{p[0]:.2f} / {p[1]:.2f} %, {p[2]:.1f} %, {p[3]:+.1f} m | {verdict} | {bare:.2f}")
        if verdict == "yes" and (best is None or (bare, mon) > best[1]):
            best = (key, (bare, mon))
    print(f"adopted: {best[0] if best else 'none (the default stays)'}")


if __name__ == "__main__":
    main(sys.argv)

#!/usr/bin/env python3
"""A change to the run-time assurance monitor, judged on validation campaigns flown before and
after it (the same suite, draws and controllers; policies/ops/LEARNING-20.md, "The α-hold's lead").

Usage: monitor-change.py BEFORE_METRICS.csv AFTER_METRICS.csv [BEFORE2.csv AFTER2.csv ...]

A monitor is every monitored controller's net, so a change is judged on all of them, not on the
candidate policy's: for each pair and each monitored controller (`onnx:`, `rta:`) it prints the
survival before → after, the runs with the α protection engaged, and the mean paired change in
height lost after the warning (after − before, over the runs both survive). Bare controllers
(`onnx-bare:`, plain laws) must be the same runs before and after (a check that the pair is one
set of draws flown by two monitors); a difference stops the script. The rule, fixed before
`val30`: the change passes when no monitored controller survives fewer runs after than before on
any pair, and the monitored survival summed over all of them rises. Prints the verdict last.
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import campaign_metrics  # noqa: E402


def load(path):
    return campaign_metrics.load(path, "monitor-change")


def monitored(c):
    return c.startswith("onnx:") or c.startswith("rta:")


def compare(before_path, after_path):
    """Rows (controller, survived before, after, α before, after, Δ height, n) and whether the
    pair passes; exits on a pair that is not one set of draws."""
    b, a = load(before_path), load(after_path)
    if set(b) != set(a):
        sys.exit(f"monitor-change: {before_path} and {after_path} fly different controllers")
    rows, ok = [], True
    for c in b:
        if set(b[c]) != set(a[c]):
            sys.exit(f"monitor-change: `{c}` flies different cases in {before_path} and {after_path}")
        if not monitored(c):
            same = all(b[c][k]["survived"] == a[c][k]["survived"]
                       and b[c][k]["height_lost_after_warning_m"] == a[c][k]["height_lost_after_warning_m"]
                       for k in b[c])
            if not same:
                sys.exit(f"monitor-change: the unmonitored `{c}` differs between {before_path} and "
                         f"{after_path}: not one set of draws, or not only the monitor changed")
            continue
        sb = sum(int(r["survived"]) for r in b[c].values())
        sa = sum(int(r["survived"]) for r in a[c].values())
        eb = sum(campaign_metrics.alpha_engaged(r) for r in b[c].values())
        ea = sum(campaign_metrics.alpha_engaged(r) for r in a[c].values())
        dh, n = campaign_metrics.paired_height_delta(a[c], b[c])
        rows.append((c, sb, sa, eb, ea, dh, n))
        ok &= sa >= sb
    return rows, ok


def main(argv):
    paths = argv[1:]
    if len(paths) < 2 or len(paths) % 2:
        sys.exit(__doc__)
    all_ok, total_b, total_a = True, 0, 0
    for before, after in zip(paths[0::2], paths[1::2]):
        rows, ok = compare(before, after)
        all_ok &= ok
        print(f"{before} -> {after}")
        print("controller | survived before -> after | α protection before -> after | Δ height lost (m, paired, n)")
        for c, sb, sa, eb, ea, dh, n in rows:
            total_b, total_a = total_b + sb, total_a + sa
            print(f"{c} | {sb} -> {sa}{'  (fewer)' if sa < sb else ''} | {eb} -> {ea} | {dh:+.2f} ({n})")
    rises = total_a > total_b
    verdict = "passes" if all_ok and rises else "fails"
    why = [] if all_ok else ["a monitored controller survives fewer runs"]
    if not rises:
        why.append("the summed monitored survival does not rise")
    print(f"monitored survival summed: {total_b} -> {total_a}; the change {verdict}"
          + (f" ({'; '.join(why)})" if why else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))

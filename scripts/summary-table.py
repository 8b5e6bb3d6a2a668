#!/usr/bin/env python3
"""Compact Markdown tables from campaign metrics.csv files (README / REPORT tables).

Usage: summary-table.py METRICS.csv [--by COLUMN] [--rename SPEC=LABEL ...]
Prints one row per controller: runs, survival with the 95 % Wilson interval, mean and worst
minimum height; with --by, one column of survival per value of COLUMN (e.g. phase).
"""
import csv
import math
import sys


def wilson(k, n, z=1.959963984540054):
    if n == 0:
        return (0.0, 0.0)
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (c - h, c + h)


def main(argv):
    path = argv[1]
    by = None
    names = {}
    i = 2
    while i < len(argv):
        if argv[i] == "--by":
            by = argv[i + 1]
            i += 2
        elif argv[i] == "--rename":
            k, v = argv[i + 1].split("=", 1)
            names[k] = v
            i += 2
        else:
            raise SystemExit(f"unknown argument {argv[i]}")
    rows = list(csv.DictReader(open(path)))
    ctrls = []
    for r in rows:
        if r["controller"] not in ctrls:
            ctrls.append(r["controller"])
    keys = sorted({r[by] for r in rows}) if by else []
    head = "| controller | runs | survival (95 % CI) | min height mean / worst (m) |"
    sep = "|---|---:|---|---:|"
    for k in keys:
        head += f" {k} |"
        sep += "---:|"
    print(head)
    print(sep)
    for c in ctrls:
        mine = [r for r in rows if r["controller"] == c]
        n = len(mine)
        s = sum(r["survived"] == "1" for r in mine)
        lo, hi = wilson(s, n)
        h = [float(r["min_height_m"]) for r in mine]
        line = f"| {names.get(c, c)} | {n} | {100*s/n:.1f} % [{100*lo:.1f}, {100*hi:.1f}] | {sum(h)/n:.1f} / {min(h):.1f} |"
        for k in keys:
            at = [r for r in mine if r[by] == k]
            sk = sum(r["survived"] == "1" for r in at)
            line += f" {100*sk/len(at):.1f} % |" if at else " – |"
        print(line)


if __name__ == "__main__":
    main(sys.argv)

#!/usr/bin/env python3
"""`shearguard signal` (distillation core) against PyWavelets, scikit-learn, prefixspan, numpy MSSA.

Independent oracle for shearguard's distillation core (crates/learning/src/distill/): PyWavelets,
scikit-learn, the `prefixspan` package and a numpy MSSA, against the release binary.

Every check drives `shearguard signal ...` on seeded random inputs (numpy default_rng) and
compares its output with the reference library:

1. `signal denoise` (db4, mode 'symmetric'): `pywt.wavedec` -> sigma = median(|cD1|)/0.6745
   (universal) or per band (level-dependent), lambda = sigma*sqrt(2 ln N) -> `pywt.threshold(soft)`
   -> `pywt.waverec`, truncated to N. Levels 1-4 (past pywt's max level too), odd/even lengths.
   Signal to 1e-12 (absolute, signals of order 1), sigma/lambda to 1e-13 relative; untouched
   columns must come back byte-identical.
2. `signal mssa`: a numpy MSSA written here from the definition (vertical (ML)xK block
   trajectory matrix, `np.linalg.svd` of the matrix itself -- not an eigendecomposition of X X^T
   as in the Rust -- then anti-diagonal averaging per channel), with and without
   standardisation, fixed r / energy fraction / Gavish-Donoho, and W-MSSA (pywt denoising
   first). Singular values to 1e-9 relative, r equal, reconstruction to 1e-8 x channel scale.
3. `signal tree --json`: sklearn 1.9 `DecisionTreeClassifier` / `DecisionTreeRegressor`
   (random_state=0) on datasets with ties, duplicated columns (exact ties between features,
   broken by sklearn's random feature order), constant and integer-valued columns, sample
   weights (with zeros), min_samples_leaf/split, max_depth and max_leaf_nodes (best-first).
   Node for node: feature, threshold (bit-identical), children, n_node_samples,
   weighted_n_node_samples, impurity and value (1e-12); `export_text` byte-identical.
4. `signal prefixspan --json`: the `prefixspan` package (`PrefixSpan(db).frequent(minsup)`,
   `maxlen`) on random sequence databases, as sets of (support, pattern); closed patterns
   against the package's frequent patterns filtered by the definition (the package's own
   `closed=True` over-reports; the Rust list must be a subset of it); the gap-constrained
   variant against a brute-force count written here.

Usage: distill_oracle.py [--bin PATH] (default: $SHEARGUARD_BIN or target/release/shearguard).
Exit status 0 when every check passes, 1 on any failure (each one listed), 2 on a setup error.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
from pathlib import Path

import numpy as np
import pywt
from prefixspan import PrefixSpan
from sklearn.tree import DecisionTreeClassifier, DecisionTreeRegressor, export_text

import oracle_common as oc

SEED = 20260505
TOL_DWT = 1e-12
TOL_SIGMA_REL = 1e-13
TOL_SV_REL = 1e-9
TOL_MSSA = 1e-8
TOL_TREE = 1e-12
TOL_THRESHOLD = 0.0   # thresholds are reproduced bit for bit (f32 values, midpoint in f64)
GD_OMEGA = 2.858
N_RANDOM_TREES = 40

rep = oc.Report()
fail = rep.fail
notes = rep.notes
counts = {"denoise": 0, "mssa": 0, "tree": 0, "prefixspan": 0}
tree_max_diff = {"impurity": 0.0, "value": 0.0}


def run(bin_path: str, args: list[str]) -> str:
    return oc.run_shearguard(*args, binary=bin_path, cwd=None).stdout


def write_csv(path: Path, header: list[str], cols: list[list]) -> None:
    with open(path, "w") as f:
        f.write(",".join(header) + "\n")
        for row in zip(*cols):
            f.write(",".join(c if isinstance(c, str) else repr(float(c)) for c in row) + "\n")


def read_csv(path: Path) -> tuple[list[str], list[list[str]]]:
    lines = [l for l in path.read_text().splitlines() if l.strip()]
    header = lines[0].split(",")
    rows = [l.split(",") for l in lines[1:]]
    return header, rows


# ---------------------------------------------------------------------------------------------
# 1. Wavelet denoising
# ---------------------------------------------------------------------------------------------

def ref_denoise(x: np.ndarray, level: int, rule: str):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # level above dwt_max_level: pywt warns, proceeds
        coeffs = pywt.wavedec(x, "db4", mode="symmetric", level=level)
        n = len(x)
        factor = math.sqrt(2.0 * math.log(n))
        if rule == "universal":
            s = float(np.median(np.abs(coeffs[-1]))) / 0.6745
            sigma = [s] * level
        else:
            sigma = [float(np.median(np.abs(c))) / 0.6745 for c in coeffs[1:]]
        lam = [s * factor for s in sigma]
        th = [coeffs[0]] + [pywt.threshold(c, l, mode="soft") for c, l in zip(coeffs[1:], lam)]
        rec = pywt.waverec(th, "db4", mode="symmetric")[:n]
    return rec, sigma, lam


def check_denoise(bin_path: str, tmp: Path, rng: np.random.Generator) -> None:
    cases = [(37, 3), (64, 1), (100, 2), (255, 3), (256, 4), (400, 3), (1001, 3), (9, 3), (2, 1), (3, 2),
             (5, 3), (7, 3), (15, 4)]
    for n, level in cases:
        for rule in ("universal", "level-dependent"):
            t = np.arange(n) * 0.1
            a = np.sin(2 * np.pi * rng.uniform(0.05, 0.5) * t) + 0.3 * rng.standard_normal(n)
            b = 5.0 * np.cos(2 * np.pi * 0.02 * t) + rng.standard_normal(n)
            flag = [str(i % 3) for i in range(n)]
            tcol = [f"{v:.2f}" for v in t]
            inp, out = tmp / f"dn_{n}_{rule}.csv", tmp / f"dn_{n}_{rule}_out.csv"
            write_csv(inp, ["t_s", "a_deg", "flag", "b_mps"], [tcol, a, flag, b])
            rep = json.loads(run(bin_path, ["signal", "denoise", "--in", str(inp), "--out", str(out),
                                            "--columns", "a_deg,b_mps", "--level", str(level),
                                            "--rule", rule, "--json"]))
            header, rows = read_csv(out)
            what = f"denoise n={n} level={level} rule={rule}"
            if header != ["t_s", "a_deg", "flag", "b_mps"]:
                fail(f"{what}: header {header}")
                continue
            if [r[0] for r in rows] != tcol or [r[2] for r in rows] != flag:
                fail(f"{what}: untouched columns changed")
            for col, x, r in ((1, a, rep[0]), (3, b, rep[1])):
                want, sigma, lam = ref_denoise(np.asarray([float(repr(float(v))) for v in x]), level, rule)
                got = np.array([float(row[col]) for row in rows])
                err = float(np.max(np.abs(got - want)))
                if err > TOL_DWT:
                    fail(f"{what} column {header[col]}: max |rust - pywt| = {err:.3e}")
                for name, g, w in (("sigma", r["sigma"], sigma), ("lambda", r["lambda"], lam)):
                    if len(g) != len(w) or any(abs(p - q) > TOL_SIGMA_REL * abs(q) for p, q in zip(g, w)):
                        fail(f"{what} column {header[col]}: {name} {g} vs pywt {w}")
            counts["denoise"] += 1


# ---------------------------------------------------------------------------------------------
# 2. MSSA (numpy reference from the definition)
# ---------------------------------------------------------------------------------------------

def ref_mssa(ch: np.ndarray, window: int, rule: tuple, standardize: bool):
    m, n = ch.shape
    k = n - window + 1
    if standardize:
        mean = ch.mean(axis=1)
        std = ch.std(axis=1)
        scale = np.where(std > 0, std, 1.0)
    else:
        mean, scale = np.zeros(m), np.ones(m)
    z = (ch - mean[:, None]) / scale[:, None]
    X = np.vstack([np.array([z[p, i:i + k] for i in range(window)]) for p in range(m)])  # (mL) x K
    U, s, Vt = np.linalg.svd(X, full_matrices=False)
    lam = s ** 2
    if rule[0] == "fixed":
        r = rule[1]
    elif rule[0] == "energy":
        c = np.cumsum(lam)
        r = next(i + 1 for i in range(len(c)) if c[i] >= rule[1] * lam.sum())
    else:
        r = int(np.sum(s >= GD_OMEGA * np.median(s)))
    Xr = (U[:, :r] * s[:r]) @ Vt[:r]
    rec = np.zeros((m, n))
    for p in range(m):
        B = Xr[p * window:(p + 1) * window]
        for t in range(n):
            i = np.arange(max(0, t - k + 1), min(window, t + 1))
            rec[p, t] = B[i, t - i].mean()
    return rec * scale[:, None] + mean[:, None], s, r, lam[:r].sum() / lam.sum()


def check_trajectory(bin_path: str, tmp: Path) -> None:
    """W-MSSA with the CLI defaults on a real `simulate --out` trajectory (the four actuator
    columns, window 40, 95 % energy, standardised, denoised at level 3 universal)."""
    traj, out = tmp / "run.csv", tmp / "run_wmssa.csv"
    run(bin_path, ["simulate", "--scenario", "paper-nominal", "--out", str(traj)])
    rep = json.loads(run(bin_path, ["signal", "mssa", "--in", str(traj), "--out", str(out), "--denoise", "--json"]))
    header, rows = read_csv(traj)
    header2, rows2 = read_csv(out)
    cols = ["throttle", "elevator_deg", "aileron_deg", "rudder_deg"]
    idx = [header.index(c) for c in cols]
    if header2 != header:
        fail("trajectory W-MSSA: header changed")
        return
    untouched = [j for j in range(len(header)) if j not in idx]
    if any([r[j] for j in untouched] != [r2[j] for j in untouched] for r, r2 in zip(rows, rows2)):
        fail("trajectory W-MSSA: untouched columns changed")
    ch = np.array([[float(r[j]) for r in rows] for j in idx])
    den = np.array([ref_denoise(c, 3, "universal")[0] for c in ch])
    want, s, r, energy = ref_mssa(den, 40, ("energy", 0.95), True)
    got = np.array([[float(r2[j]) for r2 in rows2] for j in idx])
    scale = np.maximum(np.max(np.abs(den), axis=1), 1e-12)
    err = float(np.max(np.abs(got - want) / scale[:, None]))
    if rep["components"] != r or err > TOL_MSSA:
        fail(f"trajectory W-MSSA: r {rep['components']} vs {r}, max rel err {err:.3e}")
    counts["mssa"] += 1


def check_mssa(bin_path: str, tmp: Path, rng: np.random.Generator) -> None:
    cases = [
        (1, 120, 10, ("fixed", 2), True, False),
        (3, 200, 25, ("energy", 0.9), True, False),
        (9, 400, 40, ("fixed", 4), False, False),
        (9, 400, 40, ("energy", 0.95), True, False),
        (4, 300, 30, ("gd",), True, False),
        (4, 256, 40, ("energy", 0.95), True, True),
        (2, 80, 40, ("fixed", 3), False, False),
        (5, 150, 60, ("energy", 0.99), True, False),
    ]
    for ci, (m, n, window, rule, std, den) in enumerate(cases):
        t = np.arange(n) * 0.1
        ch = np.array([
            (1 + 0.1 * p) * np.sin(2 * np.pi * 0.25 * t + 0.3 * p)
            + (0.5 - 0.03 * p) * np.sin(2 * np.pi * 0.5 * t + 0.7 * p)
            + 0.3 * rng.standard_normal(n)
            + rng.uniform(-3, 3)
            for p in range(m)
        ]) * rng.uniform(0.1, 20, size=(m, 1))
        ch = np.array([[float(repr(float(v))) for v in row] for row in ch])
        names = [f"c{p}_deg" for p in range(m)]
        inp, out = tmp / f"ms_{ci}.csv", tmp / f"ms_{ci}_out.csv"
        write_csv(inp, ["t_s", *names], [[f"{v:.1f}" for v in t], *ch])
        args = ["signal", "mssa", "--in", str(inp), "--out", str(out), "--columns", ",".join(names),
                "--window", str(window), "--json"]
        if rule[0] == "fixed":
            args += ["--components", str(rule[1])]
        elif rule[0] == "energy":
            args += ["--energy", repr(rule[1])]
        else:
            args += ["--gavish-donoho"]
        if not std:
            args += ["--raw"]
        src = ch
        if den:
            args += ["--denoise"]
            src = np.array([ref_denoise(c, 3, "universal")[0] for c in ch])
        rep = json.loads(run(bin_path, args))
        want, s, r, energy = ref_mssa(src, window, rule, std)
        what = f"mssa case {ci} (M={m}, N={n}, L={window}, {rule}, standardize={std}, denoise={den})"
        _, rows = read_csv(out)
        got = np.array([[float(row[1 + p]) for row in rows] for p in range(m)])
        gs = np.array(rep["singular_values"])
        if len(gs) != len(s) or np.max(np.abs(gs - s) / s[0]) > TOL_SV_REL:
            fail(f"{what}: singular values differ (first {gs[:4]} vs {s[:4]})")
        if rep["components"] != r:
            fail(f"{what}: r = {rep['components']}, numpy {r}")
            continue
        if abs(rep["energy_fraction"] - energy) > 1e-12:
            fail(f"{what}: energy {rep['energy_fraction']} vs {energy}")
        scale = np.max(np.abs(src), axis=1)
        err = float(np.max(np.abs(got - want) / scale[:, None]))
        if err > TOL_MSSA:
            fail(f"{what}: reconstruction max rel err {err:.3e}")
        counts["mssa"] += 1


# ---------------------------------------------------------------------------------------------
# 3. CART against scikit-learn
# ---------------------------------------------------------------------------------------------

def make_tree_data(rng: np.random.Generator, n: int, nf: int, kind: str):
    X = rng.standard_normal((n, nf))
    if nf >= 2:
        X[:, 1] = np.round(X[:, 1], 1)                 # many ties within a feature
    if nf >= 3:
        X[:, 2] = X[:, 0]                               # exact ties between features
    if nf >= 4:
        X[:, 3] = rng.integers(0, 4, n)                 # integer-valued
    if nf >= 5:
        X[:, 4] = 1.25                                  # constant
    if nf >= 6:
        X[:, 5] = X[:, 0] * 1e-9 + 3.0                  # range below FEATURE_THRESHOLD in f32
    z = X[:, 0] + 0.7 * (X[:, 1] if nf > 1 else 0) - 0.4 * (X[:, 3] if nf > 3 else 0)
    z = z + 0.5 * rng.standard_normal(n)
    return X, z


def compare_tree(what: str, skl, rep: dict, names: list[str], classifier: bool) -> None:
    t = skl.tree_
    nodes = rep["tree"]["nodes"]
    if len(nodes) != t.node_count:
        fail(f"{what}: {len(nodes)} nodes, sklearn {t.node_count}\nrust:\n{rep['export_text']}\nsklearn:\n"
             f"{export_text(skl, feature_names=names)}")
        return
    for i, nd in enumerate(nodes):
        leaf = t.children_left[i] == -1
        f = -2 if nd["feature"] is None else nd["feature"]
        problems = []
        if f != t.feature[i]:
            problems.append(f"feature {f} vs {t.feature[i]}")
        if abs(nd["threshold"] - t.threshold[i]) > TOL_THRESHOLD:
            problems.append(f"threshold {nd['threshold']!r} vs {t.threshold[i]!r}")
        left = -1 if nd["left"] >= 2 ** 63 else nd["left"]
        right = -1 if nd["right"] >= 2 ** 63 else nd["right"]
        if (left, right) != (t.children_left[i], t.children_right[i]):
            problems.append(f"children {(left, right)} vs {(t.children_left[i], t.children_right[i])}")
        if nd["n_samples"] != t.n_node_samples[i]:
            problems.append(f"n {nd['n_samples']} vs {t.n_node_samples[i]}")
        if abs(nd["weighted_n"] - t.weighted_n_node_samples[i]) > TOL_TREE * max(1, t.weighted_n_node_samples[i]):
            problems.append(f"weighted n {nd['weighted_n']} vs {t.weighted_n_node_samples[i]}")
        if abs(nd["impurity"] - t.impurity[i]) > TOL_TREE:
            problems.append(f"impurity {nd['impurity']!r} vs {t.impurity[i]!r}")
        tree_max_diff["impurity"] = max(tree_max_diff["impurity"], abs(nd["impurity"] - t.impurity[i]))
        sv = t.value[i][0]
        if len(nd["value"]) == len(sv):
            tree_max_diff["value"] = max(tree_max_diff["value"], float(np.max(np.abs(np.array(nd["value"]) - sv))))
        if len(nd["value"]) != len(sv) or np.max(np.abs(np.array(nd["value"]) - sv)) > TOL_TREE:
            problems.append(f"value {nd['value']} vs {list(sv)}")
        if problems:
            fail(f"{what}: node {i} ({'leaf' if leaf else 'split'}): " + "; ".join(problems))
            return
    want = export_text(skl, feature_names=names, decimals=3)
    if rep["export_text"] != want:
        fail(f"{what}: export_text differs\nrust:\n{rep['export_text']}\nsklearn:\n{want}")


def check_trees(bin_path: str, tmp: Path, rng: np.random.Generator) -> None:
    configs = [
        # n, nf, classes (0 = regression), max_depth, min_leaf, min_split, max_leaf_nodes, weights
        (60, 2, 3, 2, 1, 2, None, None),
        (200, 4, 3, 3, 1, 2, None, None),
        (200, 6, 4, 5, 1, 2, None, None),
        (300, 6, 2, 8, 3, 10, None, "float"),
        (150, 3, 5, 4, 1, 2, None, "int0"),
        (500, 5, 3, 30, 1, 2, None, None),
        (250, 6, 3, 6, 2, 2, 9, None),
        (250, 4, 3, 10, 1, 2, 4, "float"),
        (40, 1, 2, 3, 1, 2, None, None),
        (200, 4, 0, 3, 1, 2, None, None),
        (300, 6, 0, 6, 5, 2, None, "float"),
        (200, 6, 0, 4, 1, 2, 7, None),
        (400, 5, 0, 30, 4, 12, None, "int0"),
        (120, 3, 0, 5, 1, 2, 12, "int0"),
    ]
    # Plus random configurations.
    for _ in range(N_RANDOM_TREES):
        configs.append((
            int(rng.integers(20, 400)), int(rng.integers(1, 7)), int(rng.choice([0, 2, 3, 4, 6])),
            int(rng.choice([1, 2, 3, 4, 6, 12, 40])), int(rng.choice([1, 1, 2, 5])),
            int(rng.choice([2, 2, 6, 20])), [None, None, 2, 5, 16][int(rng.integers(0, 5))],
            [None, "float", "int0"][int(rng.integers(0, 3))],
        ))
    for ci, (n, nf, ncls, depth, msl, mss, mln, wkind) in enumerate(configs):
        X, z = make_tree_data(rng, n, nf, "c")
        X = np.array([[float(repr(float(v))) for v in row] for row in X])
        if ncls:
            edges = np.quantile(z, np.linspace(0, 1, ncls + 1)[1:-1])
            y = np.searchsorted(edges, z)
        else:
            y = np.array([float(repr(float(v))) for v in z])
        w = None
        if wkind == "float":
            w = np.array([float(repr(float(v))) for v in rng.uniform(0.1, 3.0, n)])
        elif wkind == "int0":
            w = rng.integers(0, 4, n).astype(float)
        names = [f"f{j}_m" for j in range(nf)]
        header = names + ["target"] + (["w"] if w is not None else [])
        cols = [X[:, j] for j in range(nf)] + [[str(v) for v in y] if ncls else y] + ([w] if w is not None else [])
        inp = tmp / f"tree_{ci}.csv"
        write_csv(inp, header, cols)
        args = ["signal", "tree", "--in", str(inp), "--target", "target", "--features", ",".join(names),
                "--max-depth", str(depth), "--min-samples-leaf", str(msl), "--min-samples-split", str(mss),
                "--decimals", "3", "--json"]
        if mln is not None:
            args += ["--max-leaf-nodes", str(mln)]
        if w is not None:
            args += ["--weights", "w"]
        if not ncls:
            args += ["--regression"]
        rep = json.loads(run(bin_path, args))
        kw = dict(max_depth=depth, min_samples_leaf=msl, min_samples_split=mss, max_leaf_nodes=mln, random_state=0)
        skl = (DecisionTreeClassifier(**kw) if ncls else DecisionTreeRegressor(**kw)).fit(X, y, sample_weight=w)
        what = f"tree case {ci} (n={n}, nf={nf}, {'classes=' + str(ncls) if ncls else 'regression'}, depth={depth}, " \
               f"min_leaf={msl}, min_split={mss}, max_leaf_nodes={mln}, weights={wkind})"
        compare_tree(what, skl, rep, names, bool(ncls))
        counts["tree"] += 1


# ---------------------------------------------------------------------------------------------
# 4. PrefixSpan
# ---------------------------------------------------------------------------------------------

def is_subseq(a, b) -> bool:
    it = iter(b)
    return all(x in it for x in a)


def brute_gap_support(db, pattern, gap):
    def contains(seq):
        ends = {i for i, v in enumerate(seq) if v == pattern[0]}
        for item in pattern[1:]:
            ends = {q for q, v in enumerate(seq) if v == item and any(e < q <= e + gap for e in ends)}
            if not ends:
                return False
        return bool(ends)
    return sum(1 for s in db if contains(s))


def check_prefixspan(bin_path: str, tmp: Path, rng: np.random.Generator) -> None:
    alphabet = ["T+E+", "T+E0", "T0E0", "T0E-", "T0E+", "T-E0"]
    cases = [(4, 5, 3, 3), (10, 8, 4, 3), (20, 10, 5, 5), (15, 12, 6, 4), (30, 6, 3, 10)]
    for ci, (nseq, maxlen_seq, nsym, minsup) in enumerate(cases):
        db = [[alphabet[i] for i in rng.integers(0, nsym, rng.integers(2, maxlen_seq + 1))] for _ in range(nseq)]
        if ci == 0:  # the algorithms.md §5 database
            db = [["T+E+", "T+E0", "T0E0", "T0E-", "T0E0"], ["T+E+", "T0E+", "T+E0", "T0E0", "T0E-"],
                  ["T0E0", "T+E+", "T+E0", "T0E-"], ["T+E+", "T+E0", "T0E-", "T0E0"]]
        inp = tmp / f"seq_{ci}.txt"
        inp.write_text("\n".join(" ".join(s) for s in db) + "\n")
        for closed, maxlen in ((False, 1000), (True, 1000), (False, 2)):
            args = ["signal", "prefixspan", "--in", str(inp), "--min-support", str(minsup),
                    "--max-len", str(maxlen), "--json"]
            if closed:
                args.append("--closed")
            rep = json.loads(run(bin_path, args))
            got = sorted((p["support"], tuple(p["items"])) for p in rep["patterns"])
            ps = PrefixSpan(db)
            ps.maxlen = maxlen
            frequent = sorted((s, tuple(p)) for s, p in ps.frequent(minsup))
            if closed:
                # The package's own closed=True (BIDE) lists some non-closed patterns (its
                # forward-extension check scans back from the last occurrence only; cf.
                # chuanconggao/PrefixSpan-py#14). Reference: the package's frequent patterns,
                # filtered by the definition (no super-pattern of equal support). The Rust list
                # must also be a subset of the package's closed list.
                want = sorted((s, p) for s, p in frequent
                              if not any(s2 == s and len(p2) > len(p) and is_subseq(p, p2) for s2, p2 in frequent))
                pkg = sorted((s, tuple(p)) for s, p in ps.frequent(minsup, closed=True))
                if not set(got) <= set(pkg):
                    fail(f"prefixspan case {ci}: closed patterns the package does not list: "
                         f"{sorted(set(got) - set(pkg))[:5]}")
                extra = sorted(set(pkg) - set(want))
                if extra:
                    notes.append(f"prefixspan case {ci}: the package's closed=True also lists {len(extra)} "
                                 f"non-closed pattern(s), e.g. {extra[0]}")
            else:
                want = frequent
            if got != want:
                fail(f"prefixspan case {ci} closed={closed} maxlen={maxlen}: {len(got)} patterns vs "
                     f"{len(want)}; only rust {sorted(set(got) - set(want))[:5]}, only reference "
                     f"{sorted(set(want) - set(got))[:5]}")
            if ci == 0 and not closed and maxlen == 1000 and len(got) != 12:
                fail(f"prefixspan reference database: {len(got)} patterns, algorithms.md says 12")
            counts["prefixspan"] += 1
        for gap in (1, 2):
            rep = json.loads(run(bin_path, ["signal", "prefixspan", "--in", str(inp), "--min-support",
                                            str(minsup), "--max-len", "4", "--max-gap", str(gap), "--json"]))
            got = {tuple(p["items"]): p["support"] for p in rep["patterns"]}
            symbols = sorted({v for s in db for v in s})
            want = {}
            for length in range(1, 5):
                for pat in itertools.product(symbols, repeat=length):
                    sup = brute_gap_support(db, pat, gap)
                    if sup >= minsup:
                        want[pat] = sup
            if got != want:
                fail(f"prefixspan case {ci} max_gap={gap}: {len(got)} patterns vs brute force {len(want)}")
            counts["prefixspan"] += 1


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bin", default=oc.BIN)
    a = ap.parse_args()
    oc.require_binary(a.bin)
    rng = np.random.default_rng(SEED)
    with oc.tempdir("shearguard-distill-oracle-") as tmp:
        try:
            check_denoise(a.bin, tmp, rng)
            check_mssa(a.bin, tmp, rng)
            check_trajectory(a.bin, tmp)
            check_trees(a.bin, tmp, rng)
            check_prefixspan(a.bin, tmp, rng)
        except RuntimeError as e:
            fail(str(e))
    summary = ", ".join(f"{k} {v}" for k, v in counts.items())
    for n in notes:
        print(f"note: {n}")
    print(f"trees: thresholds bit-identical; max |impurity diff| {tree_max_diff['impurity']:.1e}, "
          f"max |value diff| {tree_max_diff['value']:.1e}")
    if rep.failures:
        oc.fail(f"{len(rep.failures)} FAILURE(S) ({summary} cases passed)")
    from importlib.metadata import version

    libs = ", ".join(f"{p} {version(p)}" for p in ("pywavelets", "scikit-learn", "prefixspan", "numpy"))
    return oc.ok(f"{summary} cases; {libs}")


if __name__ == "__main__":
    oc.main(main)

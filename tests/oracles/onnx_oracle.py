#!/usr/bin/env python3
"""`shearguard policy` ONNX files against onnx's checker, onnxruntime and a NumPy evaluation.

Independent onnx/onnxruntime oracle for shearguard's policy files (`policies/*.onnx`).

The release binary ($SHEARGUARD_BIN) writes seeded random policies
(`shearguard policy random --layout L --hidden H --seed S --out F.onnx`) with the real
observation layouts and actuator bounds. For each one, checked here with the `onnx` and
`onnxruntime` Python packages, which share no code with the Rust exporter:

(a) `onnx.checker.check_model(full_check=True)` passes (with shape inference); IR 10, opset 17;
    input `obs` float32 [batch, n_obs] and output `action` float32 [batch, 4] with the symbolic
    batch dimension; every initializer is float32 `raw_data`.
(b) onnxruntime loads it; `custom_metadata_map` has observation_layout, action_layout, algorithm,
    scenarios, seed, git_revision and shearguard_version; the layouts agree with
    `shearguard policy show --json`, the seed with the one asked for, and the action names/order
    with the contract (throttle, elevator_rad, rudder_rad, aileron_rad).
(c) On 2000 seeded observations (spread to ±15 σ around the normaliser's mean, so the ±10 clip
    is exercised), onnxruntime's actions equal the binary's own evaluation
    (`shearguard policy eval F --in obs.csv --out act.csv`, the graph in Rust) and the binary's
    ONNX Runtime evaluation (`--engine ort`) to 1e-5, and both equal a float64 NumPy evaluation of
    the documented formula from the file's initializers; actions lie within [low, high], and not
    all of them are saturated (the comparison is not vacuous). Batch sizes 1 and 2000 agree.
(d) A truncated file and a garbage file are refused with an error naming the file (exit 2, no
    panic), and an observation CSV with the wrong header is refused naming its line.

Exit status 0 when every check passes, 1 on any failure (each one listed), 2 on a setup error.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
from onnx import numpy_helper

import oracle_common as oc
from oracle_common import Report

TOL = 1e-5
N_OBS_ROWS = 2000
ACTIONS = ["throttle", "elevator_rad", "rudder_rad", "aileron_rad"]
CASES = [("instruments", "64,64", 1), ("paper", "16", 2), ("instruments", "32,24,16", 3)]


def run(args: list[str], check: bool = True) -> subprocess.CompletedProcess:
    return oc.run_shearguard(*args, check=check)


def numpy_policy(model: onnx.ModelProto, obs: np.ndarray, meta: dict) -> np.ndarray:
    """The documented formula in float64 from the initializers (names as the README states):
    o_n = clip((o - mean)/std, -10, 10); h = tanh(W h + b) per hidden layer; a = clip(W h + b,
    -1, 1); low + (a + 1)(high - low)/2 with low/high from action_layout."""
    init = {t.name: numpy_helper.to_array(t).astype(np.float64) for t in model.graph.initializer}
    h = np.clip((obs.astype(np.float64) - init["obs_mean"]) / init["obs_std"], -10.0, 10.0)
    k = 0
    while f"hidden{k}_weight" in init:
        h = np.tanh(h @ init[f"hidden{k}_weight"].T + init[f"hidden{k}_bias"])
        k += 1
    a = np.clip(h @ init["output_weight"].T + init["output_bias"], -1.0, 1.0)
    al = json.loads(meta["action_layout"])
    low = np.array([c["low"] for c in al], dtype=np.float64)
    high = np.array([c["high"] for c in al], dtype=np.float64)
    return low + (a + 1.0) * (high - low) / 2.0


def read_actions(path: Path) -> tuple[list[str], np.ndarray]:
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    rows = [[np.float32(float(v)) for v in line.split(",")] for line in lines[1:] if line]
    return header, np.array(rows, dtype=np.float32)


def check_case(r: Report, tmp: Path, layout: str, hidden: str, seed: int) -> None:
    tag = f"[{layout} {hidden} seed {seed}]"
    f = tmp / f"{layout}-{seed}.onnx"
    run(["policy", "random", "--layout", layout, "--hidden", hidden, "--seed", str(seed),
         "--out", str(f)])
    print(f"  {tag} {f.stat().st_size} bytes")

    # (a) the checker and the graph's interface
    model = onnx.load(str(f))
    try:
        onnx.checker.check_model(model, full_check=True)
        r.check(True, "")
    except Exception as e:  # noqa: BLE001
        r.check(False, f"{tag} onnx.checker: {e}")
    r.check(model.ir_version == 10, f"{tag} ir_version {model.ir_version}")
    ops = {(o.domain, o.version) for o in model.opset_import}
    r.check(ops == {("", 17)}, f"{tag} opset {ops}")
    g = model.graph
    r.check([i.name for i in g.input] == ["obs"] and [o.name for o in g.output] == ["action"],
            f"{tag} io names {[i.name for i in g.input]} {[o.name for o in g.output]}")

    def dims(v):
        return [d.dim_param or d.dim_value for d in v.type.tensor_type.shape.dim]

    for t in g.initializer:
        r.check(t.data_type == onnx.TensorProto.FLOAT and len(t.raw_data) == 4 * int(np.prod(t.dims)),
                f"{tag} initializer {t.name} not float32 raw_data")

    # (b) onnxruntime's view and the metadata
    sess = ort.InferenceSession(str(f), providers=["CPUExecutionProvider"])
    meta = sess.get_modelmeta().custom_metadata_map
    for k in ["observation_layout", "action_layout", "algorithm", "scenarios", "seed",
              "git_revision", "shearguard_version"]:
        r.check(k in meta, f"{tag} custom_metadata_map lacks {k}")
    r.check(meta.get("seed") == str(seed), f"{tag} seed {meta.get('seed')}")
    show = json.loads(run(["policy", "show", str(f), "--json"]).stdout)
    ol = json.loads(meta["observation_layout"])
    r.check(ol == show["observation_layout"], f"{tag} observation_layout differs from show")
    r.check(ol["layout"] == layout, f"{tag} layout {ol['layout']}")
    names = [c["name"] for c in ol["fields"]]
    n_obs = len(names)
    r.check(n_obs == (5 if layout == "paper" else 16), f"{tag} {n_obs} observation fields")
    r.check(len(set(names)) == n_obs and all(c["unit"] for c in ol["fields"]),
            f"{tag} observation names unique, units stated")
    al = json.loads(meta["action_layout"])
    r.check([c["name"] for c in al] == ACTIONS, f"{tag} action names {[c['name'] for c in al]}")
    r.check(all(c["low"] < c["high"] for c in al), f"{tag} action bounds ordered")
    r.check(al == show["action_layout"], f"{tag} action_layout differs from show")
    want_hidden = [int(h) for h in hidden.split(",")]
    r.check(show["network"]["hidden"] == want_hidden, f"{tag} hidden {show['network']}")
    i0, o0 = sess.get_inputs()[0], sess.get_outputs()[0]
    r.check(i0.type == "tensor(float)" and o0.type == "tensor(float)", f"{tag} io types")
    r.check(i0.shape == ["batch", n_obs] and o0.shape == ["batch", 4],
            f"{tag} io shapes {i0.shape} {o0.shape}")
    r.check(dims(g.input[0]) == ["batch", n_obs], f"{tag} graph input dims {dims(g.input[0])}")

    # (c) the numbers
    init = {t.name: numpy_helper.to_array(t) for t in g.initializer}
    rng = np.random.default_rng(1000 + seed)
    z = rng.uniform(-15.0, 15.0, size=(N_OBS_ROWS, n_obs))
    obs = (init["obs_mean"] + z * init["obs_std"]).astype(np.float32)
    csv_in = tmp / f"obs-{seed}.csv"
    with csv_in.open("w") as fh:
        fh.write(",".join(names) + "\n")
        for row in obs:
            fh.write(",".join(repr(float(v)) for v in row) + "\n")
    y_ort = sess.run(["action"], {"obs": obs})[0]
    r.check(y_ort.shape == (N_OBS_ROWS, 4) and y_ort.dtype == np.float32,
            f"{tag} ort output {y_ort.shape} {y_ort.dtype}")
    y_one = np.concatenate([sess.run(["action"], {"obs": obs[i:i + 1]})[0] for i in range(50)])
    r.check(np.max(np.abs(y_one - y_ort[:50])) <= TOL, f"{tag} batch 1 vs batch {N_OBS_ROWS}")
    y_np = numpy_policy(model, obs, meta)
    d = float(np.max(np.abs(y_ort - y_np)))
    r.check(d <= TOL, f"{tag} onnxruntime vs float64 formula: max |diff| {d:.3e}")
    low = np.array([c["low"] for c in al], dtype=np.float32)
    high = np.array([c["high"] for c in al], dtype=np.float32)
    inside = np.all((y_ort >= low - 1e-6) & (y_ort <= high + 1e-6))
    r.check(bool(inside), f"{tag} actions outside [low, high]")
    interior = np.mean((y_ort > low + 1e-6) & (y_ort < high - 1e-6))
    r.check(interior > 0.2, f"{tag} only {interior:.0%} of the actions are unsaturated")
    clipped = np.mean(np.abs(z) > 10.0)
    r.check(clipped > 0.1, f"{tag} the ±10 clip is exercised ({clipped:.0%})")
    for engine in ["rust", "ort"]:
        csv_out = tmp / f"act-{seed}-{engine}.csv"
        run(["policy", "eval", str(f), "--in", str(csv_in), "--out", str(csv_out),
             "--engine", engine])
        header, y_bin = read_actions(csv_out)
        r.check(header == ACTIONS, f"{tag} {engine}: actions header {header}")
        r.check(y_bin.shape == y_ort.shape, f"{tag} {engine}: {y_bin.shape} rows")
        if y_bin.shape == y_ort.shape:
            d = float(np.max(np.abs(y_bin - y_ort)))
            r.check(d <= TOL, f"{tag} shearguard ({engine}) vs onnxruntime: max |diff| {d:.3e}")
            d = float(np.max(np.abs(y_bin - y_np)))
            r.check(d <= TOL, f"{tag} shearguard ({engine}) vs float64 formula: {d:.3e}")
            print(f"  {tag} {engine}: max |shearguard - onnxruntime| = "
                  f"{float(np.max(np.abs(y_bin - y_ort))):.2e}")


def check_bad_input(r: Report, tmp: Path) -> None:
    good = tmp / "instruments-1.onnx"
    data = good.read_bytes()
    trunc = tmp / "truncated.onnx"
    trunc.write_bytes(data[: len(data) // 2])
    junk = tmp / "junk.onnx"
    junk.write_bytes(b"this is not an ONNX model\n" * 10)
    for f in [trunc, junk]:
        for args in (["policy", "show", str(f)],
                     ["policy", "eval", str(f), "--in", str(tmp / "obs-1.csv"), "--out",
                      str(tmp / "x.csv")],
                     ["simulate", "--scenario", "paper-nominal", "--controller", f"onnx:{f}"]):
            p = run(args, check=False)
            r.check(p.returncode == 2 and f.name in p.stderr and "panicked" not in p.stderr,
                    f"{' '.join(args[:2])} {f.name}: exit {p.returncode}, stderr {p.stderr!r}")
    bad_csv = tmp / "bad.csv"
    bad_csv.write_text("height_m,airspeed_mps\n1,2\n")
    p = run(["policy", "eval", str(good), "--in", str(bad_csv), "--out", str(tmp / "x.csv")],
            check=False)
    r.check(p.returncode == 2 and "bad.csv" in p.stderr and "line 1" in p.stderr,
            f"bad CSV header: exit {p.returncode}, stderr {p.stderr!r}")
    r.check(not (tmp / "x.csv").exists(), "a failed eval wrote its output")


def main() -> int:
    oc.require_binary()
    print(f"onnx {onnx.__version__}, onnxruntime {ort.__version__}, numpy {np.__version__}")
    r = Report()
    with oc.tempdir("shearguard-onnx-oracle-") as tmp:
        try:
            for layout, hidden, seed in CASES:
                check_case(r, tmp, layout, hidden, seed)
            check_bad_input(r, tmp)
        except RuntimeError as e:
            oc.setup_error(str(e))
    return r.finish()


if __name__ == "__main__":
    oc.main(main)

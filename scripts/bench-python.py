"""Environment steps/s from Python: one ``Paper-v0`` environment, the vector environment with N
environments stepped in Rust, beside the Rust trainer's own rate (``shearguard bench train``:
environment steps/s *including* PPO updates) and JSBSim's Python API flying its 737 for the
same 0.1 s decision (12 frames at its 120 Hz, four controls set, 16 properties read), in one run.

    .venv/bin/python scripts/bench-python.py [--seconds 3] [--envs 8] [--train-steps 100000] [--json]

JSBSim is optional (``pip install -r python/requirements-bench.txt``); without it its row says so.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import subprocess
import time

import numpy as np

import shearguard as sg

ROOT = pathlib.Path(__file__).resolve().parents[1]
TOGA = np.array([1.0, -0.05, 0.0, 0.0], dtype=np.float32)


def single(seconds: float) -> float:
    env = sg.ShearguardEnv("paper")
    env.reset(seed=0)
    n, seed, t0 = 0, 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        _, _, term, trunc, _ = env.step(TOGA)
        n += 1
        if term or trunc:
            seed += 1
            env.reset(seed=seed)
    return n / (time.perf_counter() - t0)


def vector(n_envs: int, seconds: float) -> float:
    v = sg.ShearguardVectorEnv(n_envs, "paper")
    v.reset(seed=0)
    acts = np.tile(TOGA, (n_envs, 1))
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        v.step(acts)
        n += n_envs
    return n / (time.perf_counter() - t0)


def trainer(steps: int) -> float | None:
    b = pathlib.Path(os.environ.get("SHEARGUARD_BIN") or pathlib.Path(
        os.environ.get("CARGO_TARGET_DIR", ROOT / "target")) / "release" / "shearguard")
    if not b.is_file():
        return None
    out = subprocess.run([str(b), "bench", "train", "--steps", str(steps), "--json"],
                         cwd=ROOT, check=True, capture_output=True, text=True).stdout
    data = json.loads(out)
    runs = data["runs"] if isinstance(data, dict) and "runs" in data else data
    if isinstance(runs, list):
        runs = runs[0]
    for k in ("env_steps_per_s", "steps_per_s"):
        if k in runs:
            return float(runs[k])
    raise KeyError(f"no steps/s in {out[:200]}")


JSB_OBS = ["velocities/vt-fps", "position/h-agl-ft", "attitude/theta-rad", "attitude/psi-rad",
           "attitude/phi-rad", "velocities/h-dot-fps", "accelerations/vdot-ft_sec2",
           "aero/alpha-rad", "aero/beta-rad", "velocities/p-rad_sec", "velocities/q-rad_sec",
           "velocities/r-rad_sec", "fcs/throttle-pos-norm", "fcs/elevator-pos-rad",
           "fcs/rudder-pos-rad", "fcs/left-aileron-pos-rad"]


def jsbsim_737(seconds: float) -> float | None:
    try:
        import jsbsim
    except ImportError:
        return None
    fdm = jsbsim.FGFDMExec(None)
    fdm.set_debug_level(0)
    if not fdm.load_model("737"):
        return None

    def reset():
        fdm["ic/h-agl-ft"] = 1500
        fdm["ic/vc-kts"] = 150
        fdm["ic/gamma-deg"] = -3
        fdm.run_ic()

    reset()
    frames = round(0.1 / fdm.get_delta_t())
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        fdm["fcs/throttle-cmd-norm[0]"] = 1.0
        fdm["fcs/throttle-cmd-norm[1]"] = 1.0
        fdm["fcs/elevator-cmd-norm"] = -0.2
        fdm["fcs/rudder-cmd-norm"] = 0.0
        fdm["fcs/aileron-cmd-norm"] = 0.0
        for _ in range(frames):
            fdm.run()
        np.array([fdm[p] for p in JSB_OBS], dtype=np.float32)
        n += 1
        if n % 300 == 0:
            reset()
    return n / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--envs", type=int, default=8)
    ap.add_argument("--train-steps", type=int, default=100_000)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    r = {
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs",
        "python_1_env": single(a.seconds),
        f"python_vector_{a.envs}_envs": vector(a.envs, a.seconds),
        "rust_trainer_with_updates": trainer(a.train_steps),
        "jsbsim_737_python": jsbsim_737(a.seconds),
    }
    if a.json:
        print(json.dumps(r, indent=2))
        return
    base = r["python_1_env"]
    print(f"env steps/s (one step = 0.1 s of flight), {r['machine']}")
    for k, v in r.items():
        if k == "machine":
            continue
        if v is None:
            print(f"  {k:28s} not available")
        else:
            print(f"  {k:28s} {v:10.0f}   x{v / base:5.2f} of python_1_env")


if __name__ == "__main__":
    main()

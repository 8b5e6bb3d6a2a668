"""Campaigns past one machine with Ray: the CLI's ``--shard I/N`` as Ray tasks, merged by the
CLI's own ``evaluate merge`` (``eval::campaign::merge``) into the single-process result.

    import ray, shearguard.ray
    ray.init()                       # a local instance, or ray.init(address="auto") on a cluster
    df = shearguard.ray.evaluate("F", ["pid", "procedure"], shards=4)

Nothing here manages machines: Ray schedules the tasks (one CPU each, ``jobs`` threads inside).
An exception in a task reaches the caller as :class:`shearguard.ShearguardError` naming the
shard and carrying the Rust message (which names the case where a case failed).
"""

from __future__ import annotations

from typing import Sequence

import pandas as pd

from . import _shearguard as _rs
from .envs import resolve_path
from .frames import read_metrics


def _shard(suite: str, controllers: list[str], shard: str, kwargs: dict) -> str:
    from shearguard import _shearguard as rs  # imported inside the worker

    try:
        csv, _ = rs.evaluate(suite, controllers, shard=shard, **kwargs)
    except rs.ShearguardError as e:
        raise rs.ShearguardError(f"shard {shard}: {e}") from None
    return csv


def evaluate(suite: str, controllers: Sequence[str] | str, *, shards: int,
             warning: str = "fixed", rta: bool = True, jobs: int = 1,
             seeds_per_case: int = 1, draws: int | None = None,
             with_summary: bool = False, num_cpus_per_shard: float = 1.0
             ) -> pd.DataFrame | tuple[pd.DataFrame, str]:
    """``shearguard.evaluate`` split into ``shards`` Ray tasks (``--shard i/shards``), merged.

    The result equals the single-process run's DataFrame row for row.
    """
    import ray

    if shards < 1:
        raise ValueError(f"shards {shards}: expected at least 1")
    if isinstance(controllers, str):
        controllers = [c for c in controllers.split(",") if c]
    if not ray.is_initialized():
        raise RuntimeError("ray is not initialised: call ray.init() (local or a cluster) first")
    suite = resolve_path(suite) or suite
    kwargs = dict(warning=warning, rta=rta, jobs=jobs, seeds_per_case=seeds_per_case,
                  draws=draws)
    task = ray.remote(num_cpus=num_cpus_per_shard)(_shard)
    refs = [task.remote(suite, list(controllers), f"{i}/{shards}", kwargs)
            for i in range(shards)]
    texts = []
    for i, ref in enumerate(refs):
        try:
            texts.append((f"shard {i}/{shards}", ray.get(ref)))
        except ray.exceptions.RayTaskError as e:
            cause = e.as_instanceof_cause()
            raise _rs.ShearguardError(str(getattr(cause, "cause", None) or cause)) from None
    csv, md = _rs.merge_metrics(texts)
    df = read_metrics(csv)
    return (df, md) if with_summary else df


def _train_trial(config: dict) -> None:
    """One Ray Tune trial: ``shearguard train`` (the Rust trainer) with the trial's seed and
    switches; reports the last row of its ``NAME.curve.csv`` (survival, mean meta-objective J,
    mean minimum height m, …)."""
    import os
    import subprocess
    import tempfile

    from ray import tune

    out = os.path.join(tempfile.mkdtemp(prefix="shearguard-tune-"), "policy.onnx")
    args = [config["binary"], "train", "--algo", config["algo"], "--seed", str(config["seed"]),
            "--steps", str(config["steps"]), "--out", out, "--quiet", "--no-resume"]
    for k, v in config.get("switches", {}).items():
        args += [f"--{k}", str(v)]
    p = subprocess.run(args, capture_output=True, text=True, cwd=config.get("cwd"))
    if p.returncode != 0:
        raise _rs.ShearguardError(f"shearguard train (seed {config['seed']}): {p.stderr.strip()}")
    curve = pd.read_csv(out[: -len(".onnx")] + ".curve.csv")
    last = curve.iloc[-1].to_dict()
    tune.report({k: float(v) for k, v in last.items()} | {"policy": out})


def tune_trainer(binary: str, *, seeds: Sequence[int], algos: Sequence[str] = ("ar-ppo",),
                 steps: int = 200_000, switches: dict | None = None,
                 cwd: str | None = None, metric: str = "mean_meta"):
    """A Ray Tune grid over the Rust trainer's seeds and algorithms (and fixed CLI switches,
    e.g. ``{"scenario": "paper-nominal", "activation": "libm-tanh"}``, or
    ``{"env": "operational", "action-space": "guidance:6", "thrust-rule": "off"}`` for the
    guidance action space, which needs the thrust rule off): one trial per
    (seed, algo), each one ``shearguard train`` process. Returns the ``ResultGrid``
    (``.get_dataframe()``: the last curve row of every trial, ``policy`` its ONNX file).

    Recipe, on a local instance or a cluster::

        import ray, shearguard.ray
        ray.init()
        grid = shearguard.ray.tune_trainer("target/release/shearguard", seeds=[1, 2, 3],
                                           algos=["ar-ppo", "mr-ppo"], steps=2_000_000)
        print(grid.get_dataframe()[["config/seed", "config/algo", "survival", "mean_meta"]])
    """
    from ray import tune

    space = {
        "binary": binary,
        "seed": tune.grid_search(list(seeds)),
        "algo": tune.grid_search(list(algos)),
        "steps": steps,
        "switches": dict(switches or {}),
        "cwd": cwd,
    }
    tuner = tune.Tuner(_train_trial, param_space=space,
                       tune_config=tune.TuneConfig(metric=metric, mode="max"))
    return tuner.fit()

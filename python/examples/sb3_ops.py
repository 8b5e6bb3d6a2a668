"""Stable-Baselines3 PPO on ``shearguard/Ops-v0``, exported as a shearguard policy file and flown
on ops-test beside the Rust AR-PPO policy (both under the run-time assurance monitor, the
detector's warning), the numbers from the same campaign code as ``shearguard evaluate``.

    .venv/bin/pip install -r python/requirements-sb3.txt
    .venv/bin/python python/examples/sb3_ops.py --steps 2000000 --out out/sb3-ops.onnx

``--action-space guidance:6`` trains in the guidance action space instead (references for the
expert laws' loops, the thrust rule off) and exports a guidance policy file, flown beside
``policies/guidance-ops.onnx`` too.
"""

from __future__ import annotations

import argparse
import pathlib

import gymnasium as gym
import shearguard as sg
from shearguard.export import export_sb3


def train(steps: int, seed: int, n_envs: int, action_space: str):
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    venv = make_vec_env("shearguard/Ops-v0", n_envs=n_envs, seed=seed,
                        env_kwargs={"action_space": action_space})
    model = PPO("MlpPolicy", venv, seed=seed, n_steps=256, batch_size=256, verbose=0,
                policy_kwargs=dict(net_arch=dict(pi=[64, 64], vf=[64, 64])))
    model.learn(total_timesteps=steps)
    return model


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=200_000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--envs", type=int, default=8)
    ap.add_argument("--out", default="out/sb3-ops.onnx")
    ap.add_argument("--action-space", default="surfaces",
                    help="surfaces | guidance:DEG (as shearguard train --action-space)")
    a = ap.parse_args()
    pathlib.Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    model = train(a.steps, a.seed, a.envs, a.action_space)
    export_sb3(model, a.out, gym.make("shearguard/Ops-v0").unwrapped.layout,
               metadata={"algorithm": "sb3-ppo", "scenarios": "ops-train", "seed": str(a.seed),
                         "total_steps": str(a.steps)})
    others = ["onnx:policies/ar-ppo-ops.onnx"]
    if a.action_space != "surfaces":
        others.append("onnx:policies/guidance-ops.onnx")
    df = sg.evaluate("scenarios/suites/ops-test.toml", [f"onnx:{a.out}", *others],
                     warning="detector")
    print(df.groupby("controller")["survived"].mean().map(lambda s: f"{100 * s:.1f} %"))


if __name__ == "__main__":
    main()

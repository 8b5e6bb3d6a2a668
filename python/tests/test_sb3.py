"""Stable-Baselines3: its env checker passes, PPO trains a few thousand steps on Ops-v0, the
exported file loads with its layout, and Rust, ONNX Runtime and SB3's deterministic actions
agree on recorded observations; a model trained in the guidance space exports as a guidance
policy, and a Box of no known space is refused; the file says who commands thrust, as the
model's environment does."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import onnxruntime as ort
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import shearguard as sg
from shearguard.export import export_sb3, policy_action_space, policy_actions


@pytest.mark.parametrize("env_id", ["shearguard/Paper-v0", "shearguard/Ops-v0"])
def test_sb3_env_checker_passes(env_id):
    # Raises on a violation; its warnings (unnormalised physical spaces) are by design.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        sb3_check_env(gym.make(env_id).unwrapped, warn=True)


def test_ppo_trains_exports_and_agrees(tmp_path):
    torch.set_num_threads(1)
    env = gym.make("shearguard/Ops-v0")
    model = PPO("MlpPolicy", env, n_steps=512, batch_size=128, n_epochs=2, seed=1, verbose=0,
                policy_kwargs=dict(net_arch=dict(pi=[64, 64], vf=[64, 64]),
                                   activation_fn=torch.nn.Tanh))
    model.learn(total_timesteps=2048)
    path = tmp_path / "sb3.onnx"
    export_sb3(model, str(path), env.unwrapped.layout,
               metadata={"algorithm": "sb3-ppo", "scenarios": "ops-train", "seed": "1"})
    obs = []
    o, _ = env.reset(seed=40)
    for _ in range(150):
        obs.append(o)
        a, _ = model.predict(o, deterministic=True)
        o, _, term, trunc, _ = env.step(a)
        if term or trunc:
            o, _ = env.reset()
    obs = np.asarray(obs, np.float32)
    sb3 = np.asarray([model.predict(x, deterministic=True)[0] for x in obs])
    rust = policy_actions(path, obs)
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    name = sess.get_inputs()[0].name
    onnx = np.concatenate([sess.run(None, {name: x[None, :]})[0] for x in obs])
    np.testing.assert_allclose(rust, sb3, atol=5e-5)
    np.testing.assert_allclose(onnx, sb3, atol=5e-5)
    # Trained with the thrust rule on (Ops-v0's default): the file says the rule commands thrust.
    assert env.unwrapped.thrust_authority == "rule"
    assert sess.get_modelmeta().custom_metadata_map["thrust_authority"] == "rule"
    # The layout is accepted where policies are flown.
    df = sg.simulate("approach-low-severe", f"onnx:{path}", warning="detector")
    assert len(df) > 100


def test_export_sb3_refuses_another_activation(tmp_path):
    env = gym.make("shearguard/Paper-v0")
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, seed=0,
                policy_kwargs=dict(activation_fn=torch.nn.ReLU))
    with pytest.raises(sg.ShearguardError, match="Tanh"):
        export_sb3(model, str(tmp_path / "r.onnx"), "instruments",
                   metadata={"algorithm": "x", "scenarios": "y", "seed": "0"})


@pytest.mark.filterwarnings("ignore:.*maximum and minimum values are equal")  # TOGA alone
def test_ppo_in_a_guidance_environment_exports_a_guidance_policy(tmp_path):
    """A model trained with `action_space="guidance:6"` exports as a guidance file (its Box is
    that space's); Rust and SB3 agree on its references and the file flies."""
    torch.set_num_threads(1)
    env = gym.make("shearguard/Paper-v0", action_space="guidance:6")
    model = PPO("MlpPolicy", env, n_steps=256, batch_size=128, n_epochs=1, seed=2, verbose=0,
                policy_kwargs=dict(net_arch=dict(pi=[32, 32], vf=[32, 32]),
                                   activation_fn=torch.nn.Tanh))
    model.learn(total_timesteps=256)
    path = tmp_path / "guid.onnx"
    export_sb3(model, str(path), env.unwrapped.layout,
               metadata={"algorithm": "sb3-ppo", "scenarios": "paper-nominal", "seed": "2"})
    name, fields, lo, hi = policy_action_space(path)
    assert name == "guidance" and fields == sg.GUIDANCE_ACTION_FIELDS
    np.testing.assert_array_equal(lo, env.action_space.low)
    obs = []
    o, _ = env.reset(seed=41)
    for _ in range(60):
        obs.append(o)
        o, _, term, trunc, _ = env.step(model.predict(o, deterministic=True)[0])
        if term or trunc:
            o, _ = env.reset()
    obs = np.asarray(obs, np.float32)
    sb3 = np.asarray([model.predict(x, deterministic=True)[0] for x in obs])
    np.testing.assert_allclose(policy_actions(path, obs), sb3, atol=5e-5)
    assert (sb3[:, 0] == 1.0).all(), "TOGA: the Box's one throttle"
    df = sg.simulate("paper-severe", f"onnx:{path}")
    assert len(df) > 100


def test_export_sb3_refuses_a_box_of_no_known_action_space(tmp_path):
    # A model trained on rescaled actions ([-1, 1]): its outputs are not a shearguard space's.
    one = np.ones(4, np.float32)
    env = gym.wrappers.RescaleAction(gym.make("shearguard/Paper-v0"), -one, one)
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, seed=0,
                policy_kwargs=dict(activation_fn=torch.nn.Tanh))
    with pytest.raises(sg.ShearguardError, match="not a known action space"):
        export_sb3(model, str(tmp_path / "r.onnx"), "instruments",
                   metadata={"algorithm": "x", "scenarios": "y", "seed": "0"})
    assert not (tmp_path / "r.onnx").exists()

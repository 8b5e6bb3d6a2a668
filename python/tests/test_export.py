"""A Python-trained actor as a policy file: it loads, its layout is accepted, the Rust and
ONNX Runtime actions agree with the network on recorded observations, and the CLI flies it."""

from __future__ import annotations

import json
import re

import numpy as np
import onnxruntime as ort
import pytest

import shearguard as sg
from shearguard.export import export_mlp, policy_actions


def actor(rng, n_obs, width=64):
    shapes = [(width, n_obs), (width, width)]
    hidden = [(rng.normal(0, 1 / np.sqrt(s[1]), s).astype(np.float32),
               rng.normal(0, 0.1, s[0]).astype(np.float32)) for s in shapes]
    out = (rng.normal(0, 0.05, (4, width)).astype(np.float32),
           np.array([0.9, -0.05, 0.0, 0.0], np.float32))
    return hidden, out


def reference(obs, hidden, out, mean, var, low, high):
    """SB3's deterministic MlpPolicy action on a physical Box: tanh MLP, linear, clip."""
    x = np.clip((obs - mean) / np.sqrt(var + 1e-8), -10, 10)
    for w, b in hidden:
        x = np.tanh(x @ w.T + b)
    return np.clip(x @ out[0].T + out[1], low, high)


def recorded_observations(env_id, n=200):
    env = __import__("gymnasium").make(env_id)
    obs, _ = env.reset(seed=8)
    rows = [obs]
    rng = np.random.default_rng(1)
    while len(rows) < n:
        obs, _, term, trunc, _ = env.step(env.action_space.sample())
        rows.append(obs)
        if term or trunc:
            obs, _ = env.reset(seed=int(rng.integers(1000)))
            rows.append(obs)
    return np.asarray(rows[:n], np.float32), env.action_space


@pytest.mark.parametrize("env_id, layout", [("shearguard/Paper-v0", "instruments"),
                                            ("shearguard/Ops-v0", "operational")])
def test_exported_actor_agrees_in_rust_and_onnx_runtime(tmp_path, env_id, layout):
    obs, space = recorded_observations(env_id)
    rng = np.random.default_rng(0)
    hidden, out = actor(rng, obs.shape[1])
    mean, var = obs.mean(0), obs.var(0)
    path = tmp_path / "actor.onnx"
    export_mlp(path, layout, hidden, out, obs_mean=mean, obs_var=var,
               metadata={"algorithm": "test-mlp", "seed": "0", "scenarios": env_id})
    ref = reference(obs, hidden, out, mean, var, space.low, space.high)
    rust = policy_actions(path, obs)
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    meta = sess.get_modelmeta().custom_metadata_map
    assert meta["algorithm"] == "test-mlp"
    obs_layout = json.loads(meta["observation_layout"])
    assert obs_layout["layout"] == layout
    assert [(f["name"], f["unit"]) for f in obs_layout["fields"]] == dict(sg.LAYOUTS)[layout]
    act = json.loads(meta["action_layout"])
    np.testing.assert_allclose([a["low"] for a in act], space.low, rtol=1e-6)
    np.testing.assert_allclose([a["high"] for a in act], space.high, rtol=1e-6)
    name = sess.get_inputs()[0].name
    onnx = np.concatenate([sess.run(None, {name: o[None, :]})[0] for o in obs])
    np.testing.assert_allclose(rust, ref, atol=2e-5)
    np.testing.assert_allclose(onnx, ref, atol=2e-5)
    np.testing.assert_allclose(onnx, rust, atol=2e-5)
    assert ((rust >= space.low) & (rust <= space.high)).all()


def test_a_network_on_raw_observations_exports_exactly(tmp_path):
    """Without observation statistics (SB3 without VecNormalize): heights of hundreds of metres
    pass the file's ±10 clip and the actions match the raw network."""
    obs, space = recorded_observations("shearguard/Paper-v0", 100)
    rng = np.random.default_rng(6)
    hidden, out = actor(rng, obs.shape[1])
    hidden[0] = (hidden[0][0] / 300.0, hidden[0][1])  # O(1) pre-activations on raw SI inputs
    path = tmp_path / "raw.onnx"
    export_mlp(path, "instruments", hidden, out,
               metadata={"algorithm": "test-mlp", "seed": "6", "scenarios": "paper-nominal"})
    x = obs.astype(np.float64)
    for w, b in hidden:
        x = np.tanh(x @ w.T + b)
    ref = np.clip(x @ out[0].T + out[1], space.low, space.high)
    assert np.abs(obs).max() > 100, "the check needs raw values beyond the ±10 clip"
    np.testing.assert_allclose(policy_actions(path, obs), ref, atol=2e-5)


def test_the_cli_flies_the_exported_policy(tmp_path, cli):
    obs, _ = recorded_observations("shearguard/Paper-v0", 50)
    hidden, out = actor(np.random.default_rng(3), obs.shape[1])
    path = tmp_path / "actor.onnx"
    export_mlp(path, "instruments", hidden, out, obs_mean=obs.mean(0), obs_var=obs.var(0),
               metadata={"algorithm": "test-mlp", "seed": "3", "scenarios": "paper-nominal"})
    p = cli("policy", "show", str(path))
    assert "instruments" in p.stdout
    df = sg.simulate("paper-severe", f"onnx-bare:{path}")
    assert len(df) > 100
    text = cli("simulate", "--scenario", "paper-severe", "--controller", f"onnx-bare:{path}",
               "--out", str(tmp_path / "t.csv")).stdout
    assert (tmp_path / "t.csv").read_text() == sg._shearguard.simulate(
        "paper-severe", f"onnx-bare:{path}")[0]


def test_a_campaign_flies_the_exported_policy_under_the_monitor(tmp_path, cli):
    obs, _ = recorded_observations("shearguard/Ops-v0", 50)
    hidden, out = actor(np.random.default_rng(4), obs.shape[1])
    path = tmp_path / "ops.onnx"
    export_mlp(path, "operational", hidden, out, obs_mean=obs.mean(0), obs_var=obs.var(0),
               metadata={"algorithm": "test-mlp", "seed": "4", "scenarios": "ops-train"})
    cli("evaluate", "--warning", "detector", "--controllers", f"onnx:{path}", "--suite", "F",
        "--out", str(tmp_path / "camp"), "--no-figures", "--no-progress", "--jobs", "2")
    df = sg.read_metrics(str(tmp_path / "camp" / "metrics.csv"))
    assert len(df) > 100 and (df["controller"] == f"onnx:{path}").all()


def test_the_daemon_flies_the_exported_policy(tmp_path, cli):
    """`shearguard demo --policy`: the daemon runs the file over loopback MAVLink (command mode,
    under its monitor) against the simulated 737."""
    obs, _ = recorded_observations("shearguard/Ops-v0", 50)
    hidden, out = actor(np.random.default_rng(5), obs.shape[1])
    path = tmp_path / "ops.onnx"
    export_mlp(path, "operational", hidden, out, obs_mean=obs.mean(0), obs_var=obs.var(0),
               metadata={"algorithm": "test-mlp", "seed": "5", "scenarios": "ops-train"})
    p = cli("demo", "--policy", str(path), "--out", str(tmp_path / "demo"), "--json")
    s = json.loads(p.stdout)
    assert s["controller"] == f"onnx:{path}"
    assert s["assisted"]["flown_by"] == f"daemon (onnx:{path}) over MAVLink"
    assert s["assisted"]["end_s"] > 0 and s["assisted"]["warning_s"] is not None


def test_bad_exports_name_the_argument(tmp_path):
    rng = np.random.default_rng(0)
    hidden, out = actor(rng, 16)
    with pytest.raises(sg.ShearguardError, match="obs_mean/obs_var"):
        export_mlp(tmp_path / "a.onnx", "operational", hidden, out, obs_mean=np.zeros(16),
                   obs_var=np.ones(16))
    with pytest.raises(sg.ShearguardError, match="output: expected 4 actions"):
        export_mlp(tmp_path / "a.onnx", "instruments", hidden, (out[0][:3], out[1][:3]))
    with pytest.raises(sg.ShearguardError, match="metadata has no `scenarios`"):
        export_mlp(tmp_path / "a.onnx", "instruments", hidden, out,
                   metadata={"algorithm": "x", "seed": "1"})
    bad = [(hidden[0][0].copy(), hidden[0][1]), hidden[1]]
    bad[0][0][0, 0] = np.nan
    with pytest.raises(sg.ShearguardError, match="weight"):
        export_mlp(tmp_path / "a.onnx", "instruments", bad, out)
    assert not (tmp_path / "a.onnx").exists(), "nothing half-written"


def test_the_file_says_who_commands_thrust(tmp_path, cli):
    """A surface actor trained with the thrust rule on exports as `thrust_authority = rule`
    (the environment says so), and such a file is refused bare (`--rta off`) naming the key;
    `policy` flies bare; a value that is neither, or one the metadata contradicts, is refused
    and nothing is written."""
    on = sg.ShearguardEnv("ops")
    off = sg.ShearguardEnv("paper")
    assert (on.thrust_authority, off.thrust_authority) == ("rule", "policy")
    assert sg.ShearguardEnv("paper", thrust_rule="on").thrust_authority == "rule"
    assert sg.ShearguardVectorEnv(2, "ops").thrust_authority == "rule"
    obs, _ = recorded_observations("shearguard/Ops-v0", 50)
    hidden, out = actor(np.random.default_rng(6), obs.shape[1])
    meta = {"algorithm": "test-mlp", "seed": "6", "scenarios": "ops-train"}
    paths = {}
    for who in ("rule", "policy"):
        paths[who] = tmp_path / f"{who}.onnx"
        export_mlp(paths[who], "operational", hidden, out, obs_mean=obs.mean(0),
                   obs_var=obs.var(0), metadata=meta, thrust_authority=who)
        shown = cli("policy", "show", str(paths[who])).stdout
        assert re.search(rf"thrust_authority\s+{who}\b", shown), shown
    p = cli("simulate", "--scenario", "approach-low-severe", "--warning", "detector",
            "--controller", f"onnx-bare:{paths['rule']}", check=False)
    assert p.returncode != 0 and "thrust_authority" in p.stderr, p.stderr
    cli("simulate", "--scenario", "approach-low-severe", "--warning", "detector",
        "--controller", f"onnx-bare:{paths['policy']}")
    for kwargs, msg in [(dict(thrust_authority="sometimes"), "sometimes"),
                        (dict(thrust_authority="rule",
                              metadata={**meta, "thrust_authority": "policy"}), "disagree")]:
        kw = {"metadata": meta, **kwargs}
        with pytest.raises(sg.ShearguardError, match=msg):
            export_mlp(tmp_path / "bad.onnx", "operational", hidden, out, obs_mean=obs.mean(0),
                       obs_var=obs.var(0), **kw)
        assert not (tmp_path / "bad.onnx").exists()

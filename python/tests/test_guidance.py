"""The guidance action space (``action_space="guidance:DEG"``): the Box is the Rust bounds, a
constant pitch reference flies the library's ``toga-pitch`` law, bad values are refused naming
the option, and a model trained in it exports to a file that Rust reads and flies as guidance."""

from __future__ import annotations

import json
import math
import warnings

import gymnasium as gym
import numpy as np
import onnxruntime as ort
import pytest
from gymnasium.utils.env_checker import check_env

import shearguard as sg
from shearguard.export import export_mlp, policy_action_space, policy_actions

# Gymnasium's passive checker warns of the TOGA-only throttle channel (low = high): by design.
pytestmark = pytest.mark.filterwarnings("ignore:.*maximum and minimum values are equal")

GUIDANCE_NAMES = ["throttle", "pitch_reference_rad", "rudder_over_yaw_damper_rad",
                  "bank_reference_rad"]
#: How far apart (m) two flights of the same law may be: the references are f32 in the
#: environment and the file (≤ 1e-7 rad from the law's f64 ones) over a 30 s escape.
HEIGHT_TOL_M = 1e-3


def guidance_bounds(centre_deg):
    """By hand from the stated design: TOGA alone, pitch CENTRE ± 10°, rudder over the yaw
    damper ± 5°, bank ± 15° (rad)."""
    r = math.radians
    return ([1.0, r(centre_deg - 10), -r(5), -r(15)], [1.0, r(centre_deg + 10), r(5), r(15)])


def fly_constant(env, action, seed=0):
    """The true heights (t_s → height_m) of one episode flown with a constant action."""
    env.reset(seed=seed)
    a = np.asarray(action, np.float32)
    while True:
        _, _, term, trunc, info = env.step(a)
        if term or trunc:
            break
    track = env.unwrapped._track
    return {round(t, 6): h for t, _, _, h, _, _ in track}, info


def law_heights(scenario, controller):
    df = sg.simulate(scenario, controller, rta=False)
    return {round(t, 6): h for t, h in zip(df["t_s"], df["height_m"])}


def max_gap(a, b, min_common=250):
    """The largest height difference (m) over the instants both flights have (at least
    `min_common` of them: 25 s of a 30 s escape at 10 Hz)."""
    common = sorted(set(a) & set(b))
    assert len(common) > min_common, f"only {len(common)} common instants"
    return max(abs(a[t] - b[t]) for t in common)


@pytest.mark.parametrize("centre", [0.0, 6.0, 15.0])
def test_the_box_is_the_rust_guidance_bounds(centre):
    env = gym.make("shearguard/Paper-v0", action_space=f"guidance:{centre:g}")
    u = env.unwrapped
    lo, hi = guidance_bounds(centre)
    np.testing.assert_allclose(env.action_space.low, lo, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(env.action_space.high, hi, rtol=1e-6, atol=1e-7)
    assert env.action_space.dtype == np.float32
    assert [n for n, _ in u.action_fields] == GUIDANCE_NAMES
    assert u.action_fields == sg.GUIDANCE_ACTION_FIELDS and u.action_space_name == "guidance"
    assert u.settings["action_space"] == f"guidance:{centre:g}"
    v = gym.make_vec("shearguard/Paper-v0", num_envs=2, vectorization_mode="vector_entry_point",
                     action_space=f"guidance:{centre:g}")
    np.testing.assert_array_equal(v.single_action_space.low, env.action_space.low)
    np.testing.assert_array_equal(v.single_action_space.high, env.action_space.high)
    assert v.action_space.shape == (2, 4) and v.unwrapped.action_fields == u.action_fields
    with warnings.catch_warnings():
        # The checker recommends [-1, 1] actions: the spaces are physical, by design.
        warnings.simplefilter("ignore", UserWarning)
        check_env(gym.make("shearguard/Ops-v0", action_space=f"guidance:{centre:g}").unwrapped)
    # The default is unchanged: the surfaces.
    s = sg.ShearguardEnv("paper")
    assert s.action_fields == sg.ACTION_FIELDS and s.action_space_name == "surfaces"


@pytest.mark.parametrize("scenario, centre, theta", [("severe", 6.0, 8.0),
                                                     ("vicroy", 8.0, 3.0)])
def test_a_constant_pitch_reference_flies_the_constant_pitch_law(scenario, centre, theta):
    """The independent reference is the library's `toga-pitch:θ*` law flown by `simulate`
    (the law's own ramp and pitch hold, bare): the environment's episode of the constant
    reference θ* (TOGA, no rudder, wings level) is the same flight to HEIGHT_TOL_M."""
    env = sg.ShearguardEnv("paper", scenario=scenario, action_space=f"guidance:{centre:g}")
    heights, info = fly_constant(env, [1.0, math.radians(theta), 0.0, 0.0])
    law = law_heights(scenario, f"toga-pitch:{theta:g}")
    gap = max_gap(heights, law)
    assert gap < HEIGHT_TOL_M, f"{scenario} θ*={theta}°: {gap} m apart"
    # A reference of another pitch is another flight (the check can fail).
    other = law_heights(scenario, f"toga-pitch:{theta + 4:g}")
    assert max_gap(heights, other) > 1.0
    # The surfaces environment given the same numbers flies an elevator of θ* rad instead.
    surf = sg.ShearguardEnv("paper", scenario=scenario)
    surf_heights, _ = fly_constant(surf, [1.0, math.radians(theta), 0.0, 0.0])
    assert max_gap(heights, surf_heights, min_common=50) > 1.0


def test_the_vector_environment_steps_guidance_as_single_environments():
    n = 3
    v = gym.make_vec("shearguard/Ops-v0", num_envs=n, vectorization_mode="vector_entry_point",
                     action_space="guidance:6")
    singles = [sg.ShearguardEnv("ops", action_space="guidance:6") for _ in range(n)]
    obs, _ = v.reset(seed=[5, 6, 7])
    for i, e in enumerate(singles):
        assert np.array_equal(obs[i], e.reset(seed=5 + i)[0])
    rng = np.random.default_rng(2)
    lo, hi = v.single_action_space.low, v.single_action_space.high
    for _ in range(12):
        acts = rng.uniform(lo, hi, size=(n, 4)).astype(np.float32)
        acts[:, 0] = hi[0]
        obs, rew, term, trunc, info = v.step(acts)
        for i, e in enumerate(singles):
            if info["autoreset"][i]:
                continue
            o, r, te, _, _ = e.step(acts[i])
            assert np.array_equal(obs[i], o) and rew[i] == r and term[i] == te


@pytest.mark.parametrize("bad", ["guidance", "guidance:", "guidance:abc", "guidance:16",
                                 "guidance:-1", "surface", "", "GUIDANCE:6", "guidance:6:1",
                                 "guidance:6:shaker-0", "guidance:6:shaker-6",
                                 "guidance:6:shaker-4@300-100"])
def test_bad_action_space_values_are_refused_naming_the_option(bad):
    with pytest.raises(sg.ShearguardError, match=r"action_space.*expected `surfaces` or "
                                                 r"`guidance:PITCH_CENTRE_DEG\[:shaker"):
        gym.make("shearguard/Paper-v0", action_space=bad)
    with pytest.raises(sg.ShearguardError, match="action_space"):
        gym.make_vec("shearguard/Ops-v0", num_envs=2, vectorization_mode="vector_entry_point",
                     action_space=bad)


def test_non_string_values_and_a_thrust_rule_with_guidance_are_refused():
    with pytest.raises(sg.ShearguardError, match="action_space 6"):
        sg.ShearguardEnv("paper", action_space=6)
    for rule in ("on", "low"):
        with pytest.raises(sg.ShearguardError,
                           match=rf"action_space `guidance:6` with thrust_rule `{rule}`.*"
                                 r"needs the thrust rule off"):
            sg.ShearguardEnv("ops", action_space="guidance:6", thrust_rule=rule)
    with pytest.raises(sg.ShearguardError, match="thrust_rule.*`sometimes`"):
        sg.ShearguardEnv("ops", thrust_rule="sometimes")
    # The operational protocol's thrust rule is off with a guidance space (the CLI's
    # `--thrust-rule off`), and saying so is accepted.
    sg.ShearguardEnv("ops", action_space="guidance:6")
    sg.ShearguardEnv("ops", action_space="guidance:6", thrust_rule="off")


def test_the_thrust_rule_option_sets_the_rule_on_surface_actions():
    """`thrust_rule="on"` in the paper protocol: an idle throttle command is raised to the
    maximum while the warning is active (the lever moves up at its rate); the default (off)
    flies it (the lever moves down)."""
    idle = np.array([0.1, -0.02, 0.0, 0.0], np.float32)
    lever = {}
    for rule in (None, "on"):
        env = sg.ShearguardEnv("paper", scenario="calm", thrust_rule=rule)
        obs, _ = env.reset(seed=0)
        start = float(obs[12])
        for _ in range(20):
            obs, *_ = env.step(idle)
        lever[rule] = (start, float(obs[12]))
    assert lever[None][1] < lever[None][0] - 0.1, lever
    assert lever["on"][1] > lever["on"][0] + 0.1 or lever["on"][1] > 0.99, lever


def test_guidance_actions_are_checked_naming_the_guidance_channel():
    env = sg.ShearguardEnv("paper", action_space="guidance:6")
    env.reset(seed=1)
    with pytest.raises(sg.ShearguardError, match=r"action\[0\] \(throttle\) = 0.9 .*bounds \[1, 1\]"):
        env.step([0.9, 0.1, 0.0, 0.0])
    with pytest.raises(sg.ShearguardError, match=r"action\[1\] \(pitch_reference_rad\) = 0.5"):
        env.step([1.0, 0.5, 0.0, 0.0])
    with pytest.raises(sg.ShearguardError, match=r"action\[3\] \(bank_reference_rad\) is NaN"):
        env.step([1.0, 0.1, 0.0, float("nan")])


def constant_policy(n_obs, theta_rad, width=8):
    """A tanh MLP whose physical output is the constant guidance action (TOGA, θ*, 0, 0)."""
    hidden = [(np.zeros((width, n_obs), np.float32), np.zeros(width, np.float32))]
    out = (np.zeros((4, width), np.float32), np.array([1.0, theta_rad, 0.0, 0.0], np.float32))
    return hidden, out


def test_an_exported_guidance_policy_is_read_and_flown_as_guidance(tmp_path, cli):
    """The file declares the guidance space as the Rust trainer's do; `simulate` and
    `shearguard evaluate --controllers onnx:FILE` fly it through the guidance loops: a constant
    θ* output is the `toga-pitch:θ*` law's flight (which an elevator of θ* rad is not)."""
    env = sg.ShearguardEnv("paper", action_space="guidance:6")
    theta = 9.0
    hidden, out = constant_policy(len(env.observation_fields), math.radians(theta))
    path = tmp_path / "guid.onnx"
    export_mlp(path, env.layout, hidden, out,
               action_bounds=(env.action_space.low, env.action_space.high),
               metadata={"algorithm": "test-const", "seed": "0", "scenarios": "paper-nominal"})
    name, fields, lo, hi = policy_action_space(path)
    assert name == "guidance" and fields == sg.GUIDANCE_ACTION_FIELDS
    np.testing.assert_array_equal(lo, env.action_space.low)
    np.testing.assert_array_equal(hi, env.action_space.high)
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    meta = sess.get_modelmeta().custom_metadata_map
    assert meta["action_space"] == "guidance" and meta["thrust_authority"] == "policy"
    assert meta["action_order"] == ",".join(GUIDANCE_NAMES)
    assert [a["name"] for a in json.loads(meta["action_layout"])] == GUIDANCE_NAMES
    obs = np.stack([env.reset(seed=s)[0] for s in range(3)])
    np.testing.assert_allclose(policy_actions(path, obs),
                               np.tile([1.0, math.radians(theta), 0, 0], (3, 1)), atol=1e-6)
    assert "guidance" in cli("policy", "show", str(path)).stdout
    # Bare through `simulate`: the law's flight.
    gap = max_gap(law_heights("severe", f"onnx-bare:{path}"),
                  law_heights("severe", f"toga-pitch:{theta:g}"))
    assert gap < HEIGHT_TOL_M, gap
    # Under the monitor through the CLI's campaign, beside the monitored law.
    suite = tmp_path / "two.toml"
    suite.write_text('name = "two"\ndescription = "two paper draws"\nbase = "severe"\n'
                     '[grid]\nmax_downdraft_mps = [14.0, 20.0]\n')
    cli("evaluate", "--controllers", f"onnx:{path},rta:toga-pitch:{theta:g},rta:toga-pitch:14",
        "--suite", str(suite), "--out", str(tmp_path / "camp"),
        "--no-figures", "--no-progress", "--jobs", "1")
    df = sg.read_metrics(str(tmp_path / "camp" / "metrics.csv"))
    by = {c: g.sort_values("case_index")["min_height_m"].to_numpy()
          for c, g in df.groupby("controller")}
    assert len(by[f"onnx:{path}"]) == 2
    # metrics.csv prints heights to 1 mm: each value is within 0.5 mm of the flight's.
    np.testing.assert_allclose(by[f"onnx:{path}"], by[f"rta:toga-pitch:{theta:g}"],
                               atol=HEIGHT_TOL_M + 1e-3)
    assert np.abs(by[f"onnx:{path}"] - by["rta:toga-pitch:14"]).max() > 0.1


def test_export_refuses_bounds_of_no_known_action_space(tmp_path):
    hidden, out = constant_policy(16, 0.1)
    lo, hi = guidance_bounds(6.0)
    wide = (lo, [1.0, hi[1], math.radians(10), hi[3]])  # rudder ± 5° / + 10°
    with pytest.raises(sg.ShearguardError, match="not a known action space"):
        export_mlp(tmp_path / "a.onnx", "instruments", hidden, out, action_bounds=wide,
                   metadata={"algorithm": "x", "seed": "0", "scenarios": "y"})
    with pytest.raises(sg.ShearguardError, match="not a known action space"):
        export_mlp(tmp_path / "a.onnx", "instruments", hidden, out,
                   action_bounds=([-1.0] * 4, [1.0] * 4),
                   metadata={"algorithm": "x", "seed": "0", "scenarios": "y"})
    # A named space whose bounds are another's, and metadata that contradicts the bounds.
    surfaces = sg.ShearguardEnv("paper").action_space
    with pytest.raises(sg.ShearguardError, match=r"action_layout\[0\]\.low"):
        export_mlp(tmp_path / "a.onnx", "instruments", hidden, out, action_space="guidance:6",
                   action_bounds=(surfaces.low, surfaces.high),
                   metadata={"algorithm": "x", "seed": "0", "scenarios": "y"})
    with pytest.raises(sg.ShearguardError, match="action_space.*guidance:99"):
        export_mlp(tmp_path / "a.onnx", "instruments", hidden, out, action_space="guidance:99",
                   metadata={"algorithm": "x", "seed": "0", "scenarios": "y"})
    with pytest.raises(sg.ShearguardError, match="metadata `action_space` = `guidance`"):
        export_mlp(tmp_path / "a.onnx", "instruments", hidden, out,
                   metadata={"algorithm": "x", "seed": "0", "scenarios": "y",
                             "action_space": "guidance"})
    with pytest.raises(sg.ShearguardError, match="metadata `thrust_authority` = `rule`"):
        export_mlp(tmp_path / "a.onnx", "instruments", hidden, out, action_space="guidance:6",
                   metadata={"algorithm": "x", "seed": "0", "scenarios": "y",
                             "thrust_authority": "rule"})
    assert not (tmp_path / "a.onnx").exists(), "nothing written"
    # Named with its own bounds from Rust: accepted.
    export_mlp(tmp_path / "b.onnx", "instruments", hidden, out, action_space="guidance:6",
               metadata={"algorithm": "x", "seed": "0", "scenarios": "y"})
    assert policy_action_space(tmp_path / "b.onnx")[0] == "guidance"


def test_the_shaker_cap_is_a_guidance_space_of_its_own():
    # Same bounds as the uncapped space; the name the policy file will carry says the cap.
    capped = gym.make("shearguard/Ops-v0", action_space="guidance:6:shaker")
    free = gym.make("shearguard/Ops-v0", action_space="guidance:6")
    assert capped.unwrapped.action_space_name == "guidance-shaker"
    assert free.unwrapped.action_space_name == "guidance"
    assert np.array_equal(capped.action_space.low, free.action_space.low)
    assert np.array_equal(capped.action_space.high, free.action_space.high)


def test_a_cap_margin_and_its_height_schedule_are_named_and_exported(tmp_path):
    """`guidance:DEG:shaker-M@LO-HI`: the environment and the exported file carry the margin and
    its schedule in the space's name, which Rust reads back."""
    spec, name = "guidance:6:shaker-4@150-450", "guidance-shaker-4@150-450"
    env = gym.make("shearguard/Ops-v0", action_space=spec)
    assert env.unwrapped.action_space_name == name
    rng = np.random.default_rng(2)
    n = len(env.unwrapped.observation_fields)
    hidden = [(rng.normal(0, 0.1, (8, n)).astype(np.float32), np.zeros(8, np.float32))]
    out = (rng.normal(0, 0.1, (4, 8)).astype(np.float32), np.zeros(4, np.float32))
    path = tmp_path / "m.onnx"
    export_mlp(path, env.unwrapped.layout, hidden, out, action_space=spec,
               metadata={"algorithm": "x", "seed": "0", "scenarios": "ops-train"})
    assert policy_action_space(path)[0] == name

"""The Gymnasium environments: spaces from the policy-file layout, the trainer's reward, the
Gymnasium 1.x semantics, rendering and bad input."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import shearguard as sg

NOSE_UP = np.array([1.0, -0.10, 0.0, 0.0], dtype=np.float32)  # TOGA, elevator up (rad)
NOSE_DOWN = np.array([0.1, 0.2617994, 0.0, 0.0], dtype=np.float32)  # idle, full nose-down


def hold(obs):
    """The throttle and elevator positions at the take-over (trimmed), rudder and aileron 0."""
    return np.array([obs[12], obs[13], 0.0, 0.0], dtype=np.float32)


def fly(env, action, seed):
    env.reset(seed=seed)
    n, total = 0, 0.0
    while True:
        obs, r, term, trunc, info = env.step(action)
        n += 1
        total += r
        if term or trunc:
            return n, total, term, trunc, info


@pytest.mark.parametrize("env_id, layout", [("shearguard/Paper-v0", "instruments"),
                                            ("shearguard/Ops-v0", "operational")])
def test_spaces_come_from_the_policy_file_layout(env_id, layout):
    env = gym.make(env_id)
    u = env.unwrapped
    assert u.layout == layout
    assert u.observation_fields == dict(sg.LAYOUTS)[layout]
    assert env.observation_space.shape == (len(u.observation_fields),)
    assert env.observation_space.dtype == np.float32
    assert [n for n, _ in u.action_fields] == ["throttle", "elevator_rad", "rudder_rad",
                                               "aileron_rad"]
    lo, hi = env.action_space.low, env.action_space.high
    np.testing.assert_allclose(lo, [0.1, -math.radians(15), -math.radians(20),
                                    -math.radians(20)], rtol=1e-6)
    np.testing.assert_allclose(hi, [1.0, math.radians(15), math.radians(20),
                                    math.radians(20)], rtol=1e-6)
    obs, info = env.reset(seed=2)
    assert obs.shape == env.observation_space.shape and obs.dtype == np.float32
    # Field 1 is the height (m): a 737 on approach at the take-over is between 30 and 1000 m.
    assert 30.0 < obs[1] < 1000.0, obs
    env.close()


@pytest.mark.parametrize("env_id", ["shearguard/Paper-v0", "shearguard/Ops-v0"])
def test_gymnasium_env_checker_passes(env_id):
    env = gym.make(env_id).unwrapped
    with warnings.catch_warnings():
        # The checker recommends [-1, 1] actions and finite observation bounds: the spaces are
        # the policy file's physical units, by design.
        warnings.simplefilter("ignore", UserWarning)
        check_env(env, skip_render_check=False)
    env.close()


def test_reset_seed_is_the_trainer_episode_seed_and_deterministic():
    a, b = gym.make("shearguard/Paper-v0"), gym.make("shearguard/Paper-v0")
    oa, ia = a.reset(seed=11)
    ob, ib = b.reset(seed=11)
    assert ia["episode_seed"] == 11 and np.array_equal(oa, ob)
    oc, _ = b.reset(seed=12)
    assert not np.array_equal(oa, oc), "another seed draws another encounter"
    for _ in range(20):
        ra = a.step(hold(oa))
    b.reset(seed=11)
    for _ in range(20):
        rb = b.step(hold(oa))
    assert np.array_equal(ra[0], rb[0]) and ra[1] == rb[1]
    # Seeding from np_random: the same reset(seed=s) then reset() sequence repeats.
    a.reset(seed=99)
    s1 = a.reset()[1]["episode_seed"]
    b.reset(seed=99)
    s2 = b.reset()[1]["episode_seed"]
    assert s1 == s2 and s1 != 99


def test_reward_is_table_1_on_the_trainer_features():
    env = gym.make("shearguard/Paper-v0")
    env.reset(seed=4)
    names = list(sg.FEATURE_NAMES)
    assert names == ["alive", "e_V", "e_h", "e_theta", "e_phi", "e_psi", "violation"]
    for _ in range(30):
        _, r, term, trunc, info = env.step(NOSE_UP)
        f = info["features"]
        table1 = (1.0 * f["alive"] - 0.5 * f["e_V"] - 0.3 * f["e_h"] - 0.1 * f["e_theta"]
                  - 0.1 * f["e_phi"] - 0.1 * f["e_psi"] - 1000.0 * f["violation"])
        assert r == pytest.approx(table1, rel=1e-12, abs=1e-12)
        assert r == sg.reward(sg.MANUAL_WEIGHTS, [f[n] for n in names])
        if term or trunc:
            break


def test_terminated_is_a_crash_and_truncated_the_time_limit():
    env = gym.make("shearguard/Paper-v0", scenario="calm")
    n, _, term, trunc, info = fly(env, NOSE_DOWN, seed=0)
    assert term and not trunc
    assert info["outcome"] in ("crashed", "stalled")
    assert info["meta"] < 0 and info["summary"]["steps"] == n
    trim = hold(env.reset(seed=0)[0])
    n, _, term, trunc, info = fly(env, trim, seed=0)
    assert trunc and not term, info
    assert n == 300, "10 Hz from the warning at 10 s to 40 s"
    assert info["outcome"] == "survived" and info["meta"] > 0


def test_weights_option_changes_the_reward_only():
    a = gym.make("shearguard/Paper-v0")
    w = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1000.0]
    b = gym.make("shearguard/Paper-v0", weights=w)
    o0, _ = a.reset(seed=1)
    b.reset(seed=1)
    for _ in range(10):
        oa, ra, *_ , ia = a.step(hold(o0))
        ob, rb, *_ , ib = b.step(hold(o0))
    assert np.array_equal(oa, ob) and ia["features"] == ib["features"]
    assert rb == ib["features"]["alive"] - 1000 * ib["features"]["violation"]


def test_render_draws_the_trajectory_so_far():
    env = gym.make("shearguard/Paper-v0", render_mode="rgb_array")
    obs, _ = env.reset(seed=0)
    first = env.render()
    assert first.shape == (240, 320, 3) and first.dtype == np.uint8
    for _ in range(50):
        env.step(hold(obs))
    later = env.render()
    blue = lambda img: int(np.all(img == (20, 60, 200), axis=-1).sum())
    assert blue(later) > blue(first) + 50, "the flown path is drawn"


def test_options_scenario_layout_warning():
    env = gym.make("shearguard/Ops-v0", scenario="approach-low-severe", layout="instruments",
                   warning="fixed", rta_in_loop=True)
    obs, info = env.reset(seed=3)
    assert obs.shape == (16,) and info["scenario"].startswith("approach-low-severe")
    with pytest.raises(TypeError, match="'colour'"):
        gym.make("shearguard/Paper-v0", colour="red")
    with pytest.raises(sg.ShearguardError, match="layout.*pixels"):
        gym.make("shearguard/Paper-v0", layout="pixels")
    with pytest.raises(sg.ShearguardError, match="warning `late`"):
        gym.make("shearguard/Paper-v0", warning="late")
    with pytest.raises(sg.ShearguardError, match=r"weights\[2\] \(e_h\)"):
        gym.make("shearguard/Paper-v0", weights=[1, 1, float("nan"), 1, 1, 1, 1])
    with pytest.raises(sg.ShearguardError, match="not both"):
        sg.ShearguardEnv("paper", scenario="calm", suite="F")


def test_bad_actions_raise_naming_the_channel_and_change_nothing():
    a = sg.ShearguardEnv("paper")
    b = sg.ShearguardEnv("paper")
    with pytest.raises(sg.ShearguardError, match="before reset"):
        a._env.step(NOSE_UP)
    a.reset(seed=5)
    b.reset(seed=5)
    with pytest.raises(ValueError, match=r"shape \(4,\)"):
        a.step(np.zeros(3))
    with pytest.raises(ValueError, match=r"shape \(4,\)"):
        a.step(np.zeros((1, 4)))
    with pytest.raises(sg.ShearguardError, match=r"action\[1\] \(elevator_rad\) is NaN"):
        a.step([1.0, float("nan"), 0.0, 0.0])
    with pytest.raises(sg.ShearguardError, match=r"action\[0\] \(throttle\) = 1.5 .*bounds"):
        a.step([1.5, 0.0, 0.0, 0.0])
    with pytest.raises(sg.ShearguardError, match=r"action\[3\] \(aileron_rad\)"):
        a.step([1.0, 0.0, 0.0, -1.0])
    # The refused actions did not move the aircraft.
    assert np.array_equal(a.step(NOSE_UP)[0], b.step(NOSE_UP)[0])


def test_stepping_a_finished_or_closed_environment_raises():
    env = sg.ShearguardEnv("paper", scenario="calm")
    fly(env, NOSE_DOWN, seed=0)
    with pytest.raises(sg.ShearguardError, match="episode is over"):
        env.step(NOSE_UP)
    env.close()
    with pytest.raises(sg.ShearguardError, match="closed"):
        env.step(NOSE_UP)
    with pytest.raises(sg.ShearguardError, match="closed"):
        env.reset(seed=0)
    env.close()  # twice is harmless


def test_a_scenario_file_with_errors_names_the_file_and_field(tmp_path):
    bad = tmp_path / "bad.toml"
    text = (sg.envs.resolve_path("scenarios/paper-nominal.toml"))
    src = open(text).read()
    bad.write_text(src + "\n[nonsense]\nfoo = 1\n")
    with pytest.raises(sg.ShearguardError) as e:
        sg.ShearguardEnv("paper", scenario=str(bad))
    assert str(bad) in str(e.value) and "nonsense" in str(e.value)
    suite = tmp_path / "suite.toml"
    suite.write_text('name = "x"\nbogus_field = 3\n')
    with pytest.raises(sg.ShearguardError) as e:
        sg.ShearguardEnv("ops", suite=str(suite))
    assert str(suite) in str(e.value) and "bogus_field" in str(e.value)


def test_ops_observations_go_through_the_sensor_model_and_paper_ones_do_not():
    """Ops-v0's parts fly the MAVLink sensor model (latency, noise, quantisation): the observed
    height is not the true one; Paper-v0 observes the true state."""
    diffs = {}
    for env_id in ("shearguard/Paper-v0", "shearguard/Ops-v0"):
        env = gym.make(env_id)
        obs, _ = env.reset(seed=21)
        d = []
        for _ in range(20):
            obs, _, term, trunc, _ = env.step(hold(obs))
            t, n, e, h, v, a = env.unwrapped._env.true_state()
            d.append(abs(float(obs[1]) - h))
            if term or trunc:
                break
        diffs[env_id] = max(d)
    assert diffs["shearguard/Paper-v0"] < 1e-3, diffs
    assert diffs["shearguard/Ops-v0"] > 1e-3, diffs

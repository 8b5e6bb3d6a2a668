"""The vector environment: N Rust environments on a thread pool, NEXT_STEP autoreset, the
same numbers as N single environments."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import shearguard as sg


def make(n=4, **kw):
    return gym.make_vec("shearguard/Paper-v0", num_envs=n,
                        vectorization_mode="vector_entry_point", **kw)


def test_spaces_and_autoreset_mode_are_stated():
    v = make(3)
    assert isinstance(v, gym.vector.VectorEnv)
    assert v.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert v.single_observation_space.shape == (16,)
    assert v.observation_space.shape == (3, 16) and v.action_space.shape == (3, 4)
    assert v.unwrapped.threads >= 1
    v.close()


def test_vector_steps_equal_single_environments():
    n = 4
    v = make(n)
    singles = [sg.ShearguardEnv("paper") for _ in range(n)]
    obs, info = v.reset(seed=[7, 8, 9, 10])
    for i, e in enumerate(singles):
        o, _ = e.reset(seed=7 + i)
        assert np.array_equal(obs[i], o)
    rng = np.random.default_rng(0)
    lo, hi = v.single_action_space.low, v.single_action_space.high
    for _ in range(15):
        acts = rng.uniform(lo, hi, size=(n, 4)).astype(np.float32)
        acts[:, 0] = 1.0
        obs, rew, term, trunc, info = v.step(acts)
        for i, e in enumerate(singles):
            if info["autoreset"][i]:
                continue
            o, r, te, tr, inf = e.step(acts[i])
            assert np.array_equal(obs[i], o) and rew[i] == r and term[i] == te
            assert list(info["features"][i]) == list(inf["features"].values())


def test_next_step_autoreset_draws_the_next_seed():
    v = make(2)
    obs, _ = v.reset(seed=[3, 4])
    crash = np.tile(np.array([0.1, 0.2617994, 0.0, 0.0], np.float32), (2, 1))
    for _ in range(400):
        obs, rew, term, trunc, info = v.step(crash)
        if (term | trunc).any():
            break
    ended = term | trunc
    assert ended.any() and info["_meta"][ended].all() and np.isfinite(info["meta"][ended]).all()
    obs, rew, term, trunc, info = v.step(crash)
    for i in np.flatnonzero(ended):
        assert info["autoreset"][i] and rew[i] == 0.0 and not term[i] and not trunc[i]
        seed = v.unwrapped._env.seeds[i]
        assert seed not in (3, 4)
        single = sg.ShearguardEnv("paper")
        o, _ = single.reset(seed=int(seed))
        assert np.array_equal(obs[i], o)


def test_arrays_own_rust_buffers_without_copies():
    v = make(2)
    obs, _ = v.reset(seed=0)
    base = obs
    while base.base is not None and isinstance(base.base, np.ndarray):
        base = base.base
    # The buffer is the Rust Vec, handed over (numpy holds PyO3's container, not a copy).
    assert base.base is not None and "Container" in type(base.base).__name__
    assert obs.dtype == np.float32 and obs.flags.c_contiguous


def test_bad_actions_raise_and_move_nothing():
    v, w = make(2), make(2)
    v.reset(seed=[1, 2])
    w.reset(seed=[1, 2])
    good = np.tile(np.array([1.0, -0.05, 0.0, 0.0], np.float32), (2, 1))
    with pytest.raises(sg.ShearguardError, match=r"shape \(2, 4\)"):
        v.step(good[:1])
    bad = good.copy()
    bad[1, 2] = np.nan
    with pytest.raises(sg.ShearguardError, match=r"actions\[1\]\[2\] \(rudder_rad\) is NaN"):
        v.step(bad)
    bad = good.copy()
    bad[0, 0] = 0.0
    with pytest.raises(sg.ShearguardError, match=r"actions\[0\]\[0\] \(throttle\) = 0"):
        v.step(bad)
    assert np.array_equal(v.step(good)[0], w.step(good)[0])
    v.close()
    with pytest.raises(sg.ShearguardError, match="closed"):
        v.step(good)
    with pytest.raises(sg.ShearguardError, match="seeds"):
        w.reset(seed=[1, 2, 3])

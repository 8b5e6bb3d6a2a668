"""A ``gymnasium.vector.VectorEnv`` stepping N environments inside Rust.

The N ``Env``s are stepped on a rayon thread pool with the GIL released; observations,
rewards, flags and features come back as NumPy arrays that own the Rust buffers (no copy).
Autoreset: ``AutoresetMode.NEXT_STEP`` (Gymnasium 1.x's default): the step after an episode
ends resets that environment with the next seed of its sequence, ignores its action and returns
its first observation with reward 0 and both flags false.

Options, spaces and units are the single environment's (``shearguard.envs``), ``action_space``
included: ``"guidance:DEG"`` steps every environment's references through the guidance loops
(``Env::step_physical``), with the thrust rule off.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _shearguard as _rs
from .envs import _PRESETS, _action_space, _observation_space, _settings


class ShearguardVectorEnv(VectorEnv):
    """``num_envs`` copies of the preset's environment (``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``).

    ``info``: ``features`` (N, 7), ``meta`` (N,) with the mask ``_meta`` (episodes that ended
    this step), ``autoreset`` (N,) bool (this step was a reset).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, preset: str = "paper", threads: int = 0,
                 **kwargs: Any) -> None:
        if preset not in _PRESETS:
            raise ValueError(f"preset {preset!r}: expected one of {sorted(_PRESETS)}")
        if kwargs.get("render_mode") is not None:
            raise ValueError("render_mode: the vector environment does not render")
        kwargs.pop("render_mode", None)
        self._default_seed = kwargs.pop("seed", None)
        settings = _settings(preset, kwargs)
        self._env = _rs.RustVecEnv(int(num_envs), threads=int(threads), **settings)
        self.num_envs = int(num_envs)
        self.observation_fields = self._env.obs_fields
        self.action_fields = self._env.action_fields
        self.action_space_name = self._env.action_space
        self.thrust_authority = self._env.thrust_authority
        self.single_observation_space = _observation_space(self.observation_fields)
        self.single_action_space = _action_space(self._env.action_bounds)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

    def reset(self, *, seed: int | list[int] | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        if options:
            raise TypeError(f"reset: unknown option(s) {sorted(options)}; none are accepted")
        if seed is None and self._default_seed is not None and self._np_random is None:
            seed = self._default_seed
        if isinstance(seed, (list, tuple, np.ndarray)):
            seeds = [int(s) for s in seed]
            super().reset(seed=seeds[0] if seeds else None)
        else:
            super().reset(seed=seed)
            if seed is not None:
                seeds = [int(seed) + i for i in range(self.num_envs)]
            else:
                seeds = [int(s) for s in self.np_random.integers(0, 2**63 - 1, self.num_envs)]
        if any(s < 0 for s in seeds):
            raise ValueError(f"seed {seed}: expected integers >= 0")
        obs = self._env.reset(seeds)
        return obs, {"episode_seed": np.asarray(seeds, dtype=np.uint64)}

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                          dict[str, Any]]:
        a = np.ascontiguousarray(np.asarray(actions, dtype=np.float32))
        obs, rew, term, trunc, feats, meta, reset = self._env.step(a)
        ended = ~np.isnan(meta)
        info = {"features": feats, "meta": meta, "_meta": ended, "autoreset": reset}
        return obs, rew, term, trunc, info

    def close_extras(self, **kwargs: Any) -> None:
        self._env.close()

    @property
    def threads(self) -> int:
        """Threads of the Rust pool."""
        return self._env.threads


def paper_vec(num_envs: int = 1, **kwargs: Any) -> ShearguardVectorEnv:
    """``gymnasium.make_vec("shearguard/Paper-v0", num_envs, vectorization_mode="vector_entry_point")``."""
    return ShearguardVectorEnv(num_envs, "paper", **kwargs)


def ops_vec(num_envs: int = 1, **kwargs: Any) -> ShearguardVectorEnv:
    """``gymnasium.make_vec("shearguard/Ops-v0", num_envs, vectorization_mode="vector_entry_point")``."""
    return ShearguardVectorEnv(num_envs, "ops", **kwargs)

"""Gymnasium environments over the trainer's own environment (``shearguard_learning::env::Env``).

No physics, reward or termination rule lives here: every step is the Rust ``Env::step_physical``
the trainer calls, and the reward is the trainer's ``Σ sign_j w_j φ_j`` on its features.

Units: observations are SI in the policy-file layout's order and units (``format::obs``:
m, m/s, m/s², rad, rad/s, normalised lever). Actions are **physical**, one decision per control
period (0.1 s), inside the ``Box`` (the Rust ``Env::action_bounds``); what they are depends on
the ``action_space`` option (the trainer's ``--action-space``):

* ``"surfaces"`` (default): ``[throttle (1), elevator_rad, rudder_rad, aileron_rad]``, flown as
  they are, inside the aircraft profile's bounds (737: throttle 0.1–1, elevator ±15°, rudder and
  aileron ±20°; elevator positive trailing edge down, so a pull-up is negative).
* ``"guidance:DEG"`` (DEG in 0..15): references for the expert laws' own loops,
  ``[throttle (1), pitch_reference_rad, rudder_over_yaw_damper_rad, bank_reference_rad]``: the
  throttle's range is the profile's maximum alone (TOGA, ``[1, 1]``), the pitch-attitude
  reference DEG ± 10° (moved towards at 2.5°/s from the attitude at the take-over, flown by the
  laws' pitch hold), a rudder added to the yaw damper ±5°, a bank reference ±15° (the roll
  loop). A constant pitch reference θ* flies the ``toga-pitch:θ*`` law. The thrust rule is off
  (``thrust_rule`` defaults to ``"off"`` and refuses ``"on"``/``"low"``), as ``shearguard train
  --action-space guidance:DEG`` requires ``--thrust-rule off``; the policy file exported from
  such an environment says ``action_space = guidance`` and is flown through the same loops.

``action_fields`` names the channels of the environment's space; the policy file's
``action_layout`` is the same list.
"""

from __future__ import annotations

import json
import os
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import _shearguard as _rs

#: Keyword options every environment accepts (anything else is a ``TypeError`` naming it).
OPTIONS = (
    "scenario",
    "suite",
    "protocol",
    "layout",
    "warning",
    "warning_jitter_s",
    "rta_in_loop",
    "weights",
    "action_space",
    "thrust_rule",
    "seed",
    "render_mode",
)

_PRESETS: dict[str, dict[str, Any]] = {
    # The paper's protocol: paper-nominal's [randomize] draws, the fixed 10 s warning, the
    # paper's reward forms and Table-1 weights (the AR-PPO features in info["features"]).
    "paper": dict(
        scenario="paper-nominal",
        suite=None,
        protocol="paper",
        layout="instruments",
        warning="fixed",
        warning_jitter_s=0.0,
        rta_in_loop=False,
        action_space="surfaces",
        thrust_rule=None,
    ),
    # The operational environment: ops-train's parts (sensor model per part), the detector's
    # take-over, the relative error forms and the thrust rule; the monitor in the loop optional.
    "ops": dict(
        scenario=None,
        suite="scenarios/suites/ops-train.toml",
        protocol="operational",
        layout="operational",
        warning="detector",
        warning_jitter_s=0.0,
        rta_in_loop=False,
        action_space="surfaces",
        thrust_rule=None,
    ),
}


def _observation_space(obs_fields: list[tuple[str, str]]) -> spaces.Box:
    n = len(obs_fields)
    return spaces.Box(low=-np.inf, high=np.inf, shape=(n,), dtype=np.float32)


def _action_space(bounds: tuple[list[float], list[float]]) -> spaces.Box:
    low, high = (np.asarray(b, dtype=np.float32) for b in bounds)
    return spaces.Box(low=low, high=high, dtype=np.float32)


def resolve_path(name: str | None) -> str | None:
    """A scenario or suite argument: an embedded name is kept; a relative path that does not
    exist from the working directory is taken from the source tree the module was built from
    (``SOURCE_ROOT``), so ``scenarios/suites/ops-train.toml`` works from any directory."""
    if name is None or not (name.endswith(".toml") or "/" in name):
        return name
    if os.path.exists(name) or os.path.isabs(name):
        return name
    alt = os.path.normpath(os.path.join(_rs.SOURCE_ROOT, name))
    return alt if os.path.exists(alt) else name


def _settings(preset: str, kwargs: dict[str, Any]) -> dict[str, Any]:
    unknown = sorted(set(kwargs) - set(OPTIONS))
    if unknown:
        raise TypeError(
            f"unknown option(s) {', '.join(map(repr, unknown))}; known: {', '.join(OPTIONS)}"
        )
    s = dict(_PRESETS[preset])
    if "scenario" in kwargs and kwargs["scenario"] is not None and "suite" not in kwargs:
        s["suite"] = None
    if "suite" in kwargs and kwargs["suite"] is not None and "scenario" not in kwargs:
        s["scenario"] = None
    for k in ("scenario", "suite", "protocol", "layout", "warning", "warning_jitter_s",
              "rta_in_loop", "weights", "action_space", "thrust_rule"):
        if k in kwargs:
            s[k] = kwargs[k]
    if not isinstance(s["action_space"], str):
        raise _rs.ShearguardError(
            f"action_space {s['action_space']!r}: expected `surfaces` or "
            "`guidance:PITCH_CENTRE_DEG` (a string, as `shearguard train --action-space`)")
    if s["thrust_rule"] is not None and not isinstance(s["thrust_rule"], str):
        raise _rs.ShearguardError(
            f"thrust_rule {s['thrust_rule']!r}: expected None, `on`, `low` or `off`")
    s["scenario"] = resolve_path(s["scenario"])
    s["suite"] = resolve_path(s["suite"])
    return s


class ShearguardEnv(gym.Env):
    """One windshear encounter per episode, flown from the take-over (the warning) to 40 s.

    ``reset(seed=s)`` draws encounter ``s`` (the trainer's episode seed); later resets without a
    seed draw from ``self.np_random``. ``terminated``: crash, stall (α ≥ 15°) or divergence;
    ``truncated``: the 40 s time limit (survival). ``info``: ``features`` (the 7 reward features,
    ``FEATURE_NAMES``), ``meta`` (AR-PPO's episodic meta-objective, on the last step),
    ``outcome``, ``scenario``, ``episode_seed``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, preset: str = "paper", **kwargs: Any) -> None:
        if preset not in _PRESETS:
            raise ValueError(f"preset {preset!r}: expected one of {sorted(_PRESETS)}")
        render_mode = kwargs.get("render_mode")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode {render_mode!r}: expected None or 'rgb_array'")
        seed = kwargs.get("seed")
        self.settings = _settings(preset, kwargs)
        self._env = _rs.RustEnv(**self.settings)
        self.render_mode = render_mode
        #: Observation fields ``[(name, unit)]``: the policy file's ``observation_layout``.
        self.observation_fields: list[tuple[str, str]] = self._env.obs_fields
        #: Action fields ``[(name, unit)]`` of the action space: the policy file's
        #: ``action_layout`` (``ACTION_FIELDS`` or ``GUIDANCE_ACTION_FIELDS``).
        self.action_fields: list[tuple[str, str]] = self._env.action_fields
        #: ``surfaces`` or ``guidance`` (the policy file's ``action_space``).
        self.action_space_name: str = self._env.action_space
        #: Who commands thrust in the warning: ``rule`` (the thrust rule overrides the throttle
        #: output) or ``policy`` — what an exported file must declare (``export_sb3`` reads it).
        self.thrust_authority: str = self._env.thrust_authority
        self.layout: str = self._env.layout
        self.observation_space = _observation_space(self.observation_fields)
        self.action_space = _action_space(self._env.action_bounds)
        self._track: list[tuple[float, float, float, float, float, float]] = []
        self._default_seed = seed

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if options:
            raise TypeError(f"reset: unknown option(s) {sorted(options)}; none are accepted")
        if seed is None and self._default_seed is not None and self._np_random is None:
            seed = self._default_seed
        super().reset(seed=seed)
        if seed is not None:
            episode_seed = int(seed)
        else:
            episode_seed = int(self.np_random.integers(0, 2**63 - 1))
        if episode_seed < 0:
            raise ValueError(f"seed {seed}: expected an integer >= 0")
        obs = self._env.reset(episode_seed)
        self._track = [self._env.true_state()]
        self._episode_seed = episode_seed
        return obs, {"scenario": self._env.scenario_name, "episode_seed": episode_seed}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = np.asarray(action, dtype=np.float32)
        if a.shape != (4,):
            raise ValueError(
                f"action: expected shape (4,) ({', '.join(n for n, _ in self.action_fields)}), "
                f"got {a.shape}"
            )
        obs, reward, terminated, truncated, features, meta, outcome = self._env.step(
            np.ascontiguousarray(a)
        )
        self._track.append(self._env.true_state())
        info: dict[str, Any] = {
            "features": dict(zip(_rs.FEATURE_NAMES, features)),
            "outcome": outcome,
            "scenario": self._env.scenario_name,
            "episode_seed": self._episode_seed,
        }
        if meta is not None:
            info["meta"] = meta
            info["summary"] = json.loads(self._env.summary())
        return obs, float(reward), bool(terminated), bool(truncated), info

    def render(self) -> np.ndarray | None:
        """``rgb_array``: the trajectory so far, height (m) against distance flown (m), on a
        240×320 white canvas with the ground in brown; ``None`` without a render mode."""
        if self.render_mode is None:
            return None
        return draw_track(self._track)

    def close(self) -> None:
        if not self._env.closed:
            self._env.close()
        super().close()

    def privileged(self) -> np.ndarray:
        """The true state the policy does not see (``PRIVILEGED_FIELDS``, SI)."""
        return self._env.privileged()


def draw_track(track: list[tuple[float, ...]], height: int = 240, width: int = 320) -> np.ndarray:
    """Height against along-track distance from the first point, as an RGB uint8 image."""
    img = np.full((height, width, 3), 255, dtype=np.uint8)
    ground = height - 12
    img[ground:, :] = (150, 110, 60)
    if not track:
        return img
    t = np.asarray(track, dtype=np.float64)
    d = np.hypot(t[:, 1] - t[0, 1], t[:, 2] - t[0, 2])
    h = t[:, 3]
    d_max = max(float(d.max()), 1.0)
    h_max = max(float(h.max()), 1.0) * 1.1
    xs = (d / d_max * (width - 9)).clip(0, width - 1)
    ys = (ground - 1 - h / h_max * (ground - 8)).clip(0, height - 1)
    for i in range(len(xs)):
        x0, y0 = xs[max(i - 1, 0)], ys[max(i - 1, 0)]
        n = int(max(abs(xs[i] - x0), abs(ys[i] - y0), 1)) + 1
        px = np.linspace(x0, xs[i], n).round().astype(int)
        py = np.linspace(y0, ys[i], n).round().astype(int)
        for dy in (-1, 0, 1):
            img[(py + dy).clip(0, height - 1), px] = (20, 60, 200)
    x, y = int(round(xs[-1])), int(round(ys[-1]))
    img[max(y - 3, 0) : y + 4, max(x - 3, 0) : x + 4] = (220, 30, 30)
    return img


def paper_env(**kwargs: Any) -> ShearguardEnv:
    """``shearguard/Paper-v0``."""
    return ShearguardEnv("paper", **kwargs)


def ops_env(**kwargs: Any) -> ShearguardEnv:
    """``shearguard/Ops-v0``."""
    return ShearguardEnv("ops", **kwargs)

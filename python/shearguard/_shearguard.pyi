"""Typed stubs of the Rust extension module (crates/python). Units: SI (m, m/s, rad, rad/s,
s, normalised lever) unless a name says otherwise. Environment options: `action_space`
(`surfaces` | `guidance:PITCH_CENTRE_DEG`, as `shearguard train --action-space`) and
`thrust_rule` (`on` | `low` | `off`; default the protocol's, off with a guidance space)."""

from typing import Final

import numpy as np
import numpy.typing as npt

__version__: Final[str]
#: The source tree the module was built from (relative scenario/suite paths fall back to it).
SOURCE_ROOT: Final[str]
#: The 7 reward features, in order: alive, e_V, e_h, e_theta, e_phi, e_psi, violation.
FEATURE_NAMES: Final[list[str]]
#: The paper's Table-1 weights on FEATURE_NAMES (signs: +alive, − the rest).
MANUAL_WEIGHTS: Final[list[float]]
#: The privileged (true-state) vector's fields, unit-suffixed.
PRIVILEGED_FIELDS: Final[list[str]]
#: The four actions `(name, unit)` of the surfaces space: throttle (1), elevator_rad,
#: rudder_rad, aileron_rad.
ACTION_FIELDS: Final[list[tuple[str, str]]]
#: The four actions `(name, unit)` of a guidance space (`action_space="guidance:DEG"`): throttle
#: (1, TOGA alone), pitch_reference_rad, rudder_over_yaw_damper_rad, bank_reference_rad.
GUIDANCE_ACTION_FIELDS: Final[list[tuple[str, str]]]
#: Every observation layout: `(name, [(field, unit), ...])` (the policy file's metadata).
LAYOUTS: Final[list[tuple[str, list[tuple[str, str]]]]]

class ShearguardError(ValueError):
    """A Rust-side error (file, field, argument or action named in the message)."""

def reward(weights: list[float], phi: list[float]) -> float:
    """`Σ sign_j w_j φ_j` on 7 features (the trainer's reward)."""

def simulate(
    scenario: str,
    controller: str = "procedure",
    *,
    warning: str = "fixed",
    rta: bool = True,
    seed: int | None = None,
) -> tuple[str, str]:
    """`shearguard simulate`: (trajectory CSV text, JSON summary)."""

def evaluate(
    suite: str,
    controllers: list[str],
    *,
    warning: str = "fixed",
    rta: bool = True,
    jobs: int = 0,
    shard: str | None = None,
    seeds_per_case: int = 1,
    draws: int | None = None,
) -> tuple[str, str]:
    """`shearguard evaluate`: (metrics.csv text, summary markdown without timing)."""

def merge_metrics(parts: list[tuple[str, str]]) -> tuple[str, str]:
    """`shearguard evaluate merge` on `[(label, metrics.csv text)]`: (merged text, summary)."""

def export_policy(
    path: str,
    *,
    layout: str,
    hidden: list[tuple[list[list[float]], list[float]]],
    output: tuple[list[list[float]], list[float]],
    obs_mean: list[float],
    obs_var: list[float],
    action_low: list[float] | None = None,
    action_high: list[float] | None = None,
    output_space: str = "physical",
    metadata: dict[str, str] | None = None,
    action_space: str | None = None,
    profile: str = "paper",
    thrust_authority: str | None = None,
) -> None:
    """Write a tanh-MLP actor (weights [n_out][n_in]) as a shearguard policy file; the action
    space is `action_space` (`surfaces` | `guidance:DEG[:shaker[-M[@LO-HI]]][:speed-R[@LO-HI]]`) or the one the
    bounds are (refused if none); bounds default to the space's under the 737 profile `profile`;
    `thrust_authority` (`rule` | `policy`; a guidance file is `policy`) says who commands
    thrust."""

def policy_action_space(
    path: str,
) -> tuple[str, list[tuple[str, str]], list[float], list[float]]:
    """A policy file's action space as Rust reads it: `(name, fields, low, high)`."""

def policy_actions(path: str, obs: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
    """A policy file's physical actions (N, 4) for observations (N, L), computed in Rust."""

class RustEnv:
    """One `shearguard_learning::env::Env` with physical actions."""

    def __init__(
        self,
        *,
        scenario: str | None = None,
        suite: str | None = None,
        protocol: str = "paper",
        layout: str = "instruments",
        warning: str = "fixed",
        warning_jitter_s: float = 0.0,
        rta_in_loop: bool = False,
        weights: list[float] | None = None,
        action_space: str = "surfaces",
        thrust_rule: str | None = None,
    ) -> None: ...
    def reset(self, seed: int) -> npt.NDArray[np.float32]:
        """Draw encounter `seed`; the first observation (layout order, SI)."""
    def step(
        self, action: npt.NDArray[np.float32]
    ) -> tuple[npt.NDArray[np.float32], float, bool, bool, list[float], float | None, str]:
        """`(obs, reward, terminated, truncated, features, meta, outcome)` after 0.1 s; the
        action is physical in `action_fields` (`Env::step_physical`)."""
    def true_state(self) -> tuple[float, float, float, float, float, float]:
        """`(t_s, north_m, east_m, height_m, airspeed_mps, alpha_rad)`, true."""
    def privileged(self) -> npt.NDArray[np.float32]: ...
    def summary(self) -> str:
        """The episode's summary as JSON."""
    def close(self) -> None: ...
    @property
    def scenario_name(self) -> str: ...
    @property
    def done(self) -> bool: ...
    @property
    def closed(self) -> bool: ...
    @property
    def obs_fields(self) -> list[tuple[str, str]]: ...
    @property
    def layout(self) -> str: ...
    @property
    def action_bounds(self) -> tuple[list[float], list[float]]: ...
    @property
    def action_space(self) -> str:
        """`surfaces`, `guidance`, `guidance-shaker` or `guidance-shaker-M[@LO-HI]`, either with `:speed-R[@LO-HI]`."""
    @property
    def thrust_authority(self) -> str:
        """`rule` (the thrust rule overrides the throttle output) or `policy`."""
    @property
    def action_fields(self) -> list[tuple[str, str]]: ...

class RustVecEnv:
    """N environments stepped on a rayon pool with the GIL released (NEXT_STEP autoreset)."""

    def __init__(
        self,
        num_envs: int,
        *,
        threads: int = 0,
        scenario: str | None = None,
        suite: str | None = None,
        protocol: str = "paper",
        layout: str = "instruments",
        warning: str = "fixed",
        warning_jitter_s: float = 0.0,
        rta_in_loop: bool = False,
        weights: list[float] | None = None,
        action_space: str = "surfaces",
        thrust_rule: str | None = None,
    ) -> None: ...
    def reset(self, seeds: list[int]) -> npt.NDArray[np.float32]: ...
    def step(
        self, actions: npt.NDArray[np.float32]
    ) -> tuple[
        npt.NDArray[np.float32],
        npt.NDArray[np.float64],
        npt.NDArray[np.bool_],
        npt.NDArray[np.bool_],
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        npt.NDArray[np.bool_],
    ]:
        """`(obs (N,L), rewards, terminated, truncated, features (N,7), meta (NaN: none),
        autoreset)`."""
    def close(self) -> None: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def seeds(self) -> list[int]: ...
    @property
    def threads(self) -> int: ...
    @property
    def obs_fields(self) -> list[tuple[str, str]]: ...
    @property
    def action_bounds(self) -> tuple[list[float], list[float]]: ...
    @property
    def action_space(self) -> str:
        """`surfaces`, `guidance`, `guidance-shaker` or `guidance-shaker-M[@LO-HI]`, either with `:speed-R[@LO-HI]`."""
    @property
    def thrust_authority(self) -> str:
        """`rule` (the thrust rule overrides the throttle output) or `policy`."""
    @property
    def action_fields(self) -> list[tuple[str, str]]: ...

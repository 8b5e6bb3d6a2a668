"""shearguard for Python: windshear escape of a Boeing 737-800.

* ``gymnasium.make("shearguard/Paper-v0")`` / ``"shearguard/Ops-v0"``: the trainer's own
  environment (Rust) as Gymnasium environments; ``gymnasium.make_vec(...,
  vectorization_mode="vector_entry_point")`` steps N of them in Rust; ``action_space=
  "guidance:DEG"`` makes the actions references for the expert laws' loops (``shearguard.envs``).
* ``simulate(...)`` → the trajectory DataFrame; ``evaluate(...)`` → the campaign metrics.
* Errors from Rust arrive as :class:`ShearguardError` (a ``ValueError``) with Rust's message.

Units are SI (m, s, rad) unless a column name says otherwise (``_deg``, ``_ft``).
"""

from __future__ import annotations

import gymnasium as _gym

from ._shearguard import (
    ACTION_FIELDS,
    FEATURE_NAMES,
    GUIDANCE_ACTION_FIELDS,
    LAYOUTS,
    MANUAL_WEIGHTS,
    PRIVILEGED_FIELDS,
    ShearguardError,
    __version__,
    reward,
)
from .envs import ShearguardEnv
from .frames import evaluate, read_metrics, simulate
from .vector import ShearguardVectorEnv

__all__ = [
    "ACTION_FIELDS",
    "FEATURE_NAMES",
    "GUIDANCE_ACTION_FIELDS",
    "LAYOUTS",
    "MANUAL_WEIGHTS",
    "PRIVILEGED_FIELDS",
    "ShearguardEnv",
    "ShearguardError",
    "ShearguardVectorEnv",
    "__version__",
    "evaluate",
    "read_metrics",
    "reward",
    "simulate",
]

for _id, _preset in (("shearguard/Paper-v0", "paper"), ("shearguard/Ops-v0", "ops")):
    if _id not in _gym.registry:
        _gym.register(
            id=_id,
            entry_point=f"shearguard.envs:{_preset}_env",
            vector_entry_point=f"shearguard.vector:{_preset}_vec",
        )

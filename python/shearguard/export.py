"""Policies trained in Python as shearguard policy files (ONNX with the project's metadata:
layout, units, action bounds, provenance), which ``shearguard evaluate onnx:…``, ``simulate``
and the daemon fly like the Rust trainer's.

The network is the policy file's: ``(obs - mean) / sqrt(var + 1e-8)`` clipped to ±10, tanh
hidden layers, a linear output, the action clipped to the bounds. A Stable-Baselines3 PPO
``MlpPolicy`` actor maps onto it directly (weights as ``Linear.weight``, ``[n_out][n_in]``)::

    pol = model.policy
    hidden = [(l.weight.detach().numpy(), l.bias.detach().numpy())
              for l in pol.mlp_extractor.policy_net if hasattr(l, "weight")]
    out = (pol.action_net.weight.detach().numpy(), pol.action_net.bias.detach().numpy())
    export_mlp("out/sb3.onnx", env.unwrapped.layout, hidden, out,
               metadata={"algorithm": "sb3-ppo", "scenarios": "ops-train", "seed": "1"})

(with ``VecNormalize``, pass its ``obs_rms.mean`` / ``obs_rms.var``). That SB3 path is not yet
exercised by a test here (no torch in the pinned set); ``export_mlp`` itself is.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from . import _shearguard as _rs


#: The divisor of raw observations in a file exported without observation statistics.
RAW_SCALE = 1000.0


def export_mlp(path: str, layout: str, hidden: Sequence[tuple[Any, Any]],
               output: tuple[Any, Any], *, obs_mean: Any = None, obs_var: Any = None,
               action_bounds: tuple[Any, Any] | None = None, output_space: str = "physical",
               metadata: dict[str, str] | None = None) -> None:
    """Write the tanh MLP ``hidden`` → ``output`` as a policy file at ``path``.

    ``layout``: the observation layout it was trained on (``paper`` | ``instruments`` |
    ``operational``); ``action_bounds``: physical ``(low, high)`` (default: the 737 profile's,
    as the environments' action space); ``output_space``: ``physical`` (SB3 on the environments'
    physical Box) or ``canonical`` ([-1, 1]); ``metadata``: provenance, at least
    ``algorithm``, ``scenarios`` and ``seed`` (the policy file requires them).
    """
    fields = dict(_rs.LAYOUTS)
    if layout not in fields:
        raise _rs.ShearguardError(f"layout `{layout}`: expected one of {sorted(fields)}")
    n = len(fields[layout])
    hidden = [(np.asarray(w, np.float64), np.asarray(b, np.float64)) for w, b in hidden]
    if (obs_mean is None) != (obs_var is None):
        raise _rs.ShearguardError("obs_mean and obs_var: give both or neither")
    if obs_mean is None:
        # A network on raw observations (SB3 without VecNormalize): the file's normalisation
        # clips at ±10, so it divides by RAW_SCALE (|obs| up to 10 * RAW_SCALE passes) and the
        # first layer multiplies back.
        mean = np.zeros(n, np.float32)
        var = np.full(n, RAW_SCALE**2, np.float32)
        if hidden:
            w, b = hidden[0]
            hidden[0] = (w * np.sqrt(var.astype(np.float64) + 1e-8)[None, :], b)
    else:
        mean, var = np.asarray(obs_mean, np.float32), np.asarray(obs_var, np.float32)
    if action_bounds is None:
        env = _rs.RustEnv(scenario="paper-nominal")
        action_bounds = env.action_bounds
        env.close()
    low, high = (np.asarray(b, np.float32).tolist() for b in action_bounds)
    as_layer = lambda wb: (np.asarray(wb[0], np.float32).tolist(),
                           np.asarray(wb[1], np.float32).tolist())
    _rs.export_policy(str(path), layout=layout, hidden=[as_layer(l) for l in hidden],
                      output=as_layer(output), obs_mean=mean.tolist(), obs_var=var.tolist(),
                      action_low=low, action_high=high, output_space=output_space,
                      metadata=dict(metadata or {}))


def export_sb3(model: Any, path: str, layout: str, *, metadata: dict[str, str]) -> None:
    """A Stable-Baselines3 ``PPO`` ``MlpPolicy`` actor (tanh hidden layers, no
    ``VecNormalize``) on a shearguard environment's physical action Box as a policy file: the
    file's action is SB3's ``predict(obs, deterministic=True)``."""
    import torch

    pol = model.policy
    acts = [m for m in pol.mlp_extractor.policy_net if not hasattr(m, "weight")]
    if any(not isinstance(m, torch.nn.Tanh) for m in acts):
        raise _rs.ShearguardError(
            f"export_sb3: the actor's activations must be Tanh (policy_kwargs "
            f"activation_fn=torch.nn.Tanh), got {[type(m).__name__ for m in acts]}")
    hidden = [(m.weight.detach().cpu().numpy(), m.bias.detach().cpu().numpy())
              for m in pol.mlp_extractor.policy_net if hasattr(m, "weight")]
    out = (pol.action_net.weight.detach().cpu().numpy(),
           pol.action_net.bias.detach().cpu().numpy())
    low, high = model.action_space.low, model.action_space.high
    export_mlp(path, layout, hidden, out, action_bounds=(low, high), metadata=metadata)


def policy_actions(path: str, obs: Any) -> np.ndarray:
    """The policy file's physical actions (N, 4) for observations (N, L), computed in Rust."""
    return _rs.policy_actions(str(path), np.ascontiguousarray(np.asarray(obs, np.float32)))

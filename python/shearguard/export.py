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

(with ``VecNormalize``, pass its ``obs_rms.mean`` / ``obs_rms.var``); ``export_sb3`` does this
for a PPO model (``python/tests/test_sb3.py``).

The action space: the file's four outputs are those of the environment the network was trained
in (``action_space`` of ``shearguard.envs``). ``export_mlp(..., action_space=None)`` takes the
space the ``action_bounds`` are (the surfaces' when none are given) and refuses bounds that are
no known space's; ``action_space="guidance:DEG"`` names it. A guidance file carries the Rust
trainer's metadata (``action_space = guidance``, ``action_order`` = its channels,
``thrust_authority = policy``), so ``shearguard evaluate --controllers onnx:FILE``, ``simulate``
and the daemon fly its references through the guidance loops.

Who commands thrust: ``thrust_authority="rule"`` (trained with the thrust rule on: the rule
overrode the throttle output, so the output is not a command and the file refuses to fly bare,
``--rta off``) or ``"policy"`` (the output was flown), as the environment's
``thrust_authority`` says; ``export_sb3`` reads it from the model's environment. A surface file
exported without it declares nothing (as files before the key).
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
               metadata: dict[str, str] | None = None, action_space: str | None = None,
               profile: str = "paper", thrust_authority: str | None = None) -> None:
    """Write the tanh MLP ``hidden`` → ``output`` as a policy file at ``path``.

    ``layout``: the observation layout it was trained on (``paper`` | ``instruments`` |
    ``operational``); ``action_bounds``: physical ``(low, high)`` (default: the action space's
    under the 737 profile ``profile``, as the environments' ``Box``); ``action_space``:
    ``surfaces`` | ``guidance:DEG`` (default: the space ``action_bounds`` are; bounds of no known
    space are refused); ``output_space``: ``physical`` (SB3 on the environments' physical Box)
    or ``canonical`` ([-1, 1]); ``metadata``: provenance, at least ``algorithm``, ``scenarios``
    and ``seed`` (the policy file requires them); ``thrust_authority``: ``rule`` | ``policy``
    (the training environment's ``thrust_authority``; a guidance file is ``policy``).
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
        low = high = None  # the action space's own, from Rust
    else:
        low, high = (np.asarray(b, np.float32).reshape(-1).tolist() for b in action_bounds)
        if len(low) != 4 or len(high) != 4:
            raise _rs.ShearguardError(
                f"action_bounds: expected (low, high) of 4 values each, got {len(low)} and "
                f"{len(high)}")
    as_layer = lambda wb: (np.asarray(wb[0], np.float32).tolist(),
                           np.asarray(wb[1], np.float32).tolist())
    _rs.export_policy(str(path), layout=layout, hidden=[as_layer(l) for l in hidden],
                      output=as_layer(output), obs_mean=mean.tolist(), obs_var=var.tolist(),
                      action_low=low, action_high=high, output_space=output_space,
                      metadata=dict(metadata or {}), action_space=action_space,
                      profile=profile, thrust_authority=thrust_authority)


def export_sb3(model: Any, path: str, layout: str, *, metadata: dict[str, str],
               action_space: str | None = None, profile: str = "paper",
               thrust_authority: str | None = None) -> None:
    """A Stable-Baselines3 ``PPO`` ``MlpPolicy`` actor (tanh hidden layers, no
    ``VecNormalize``) on a shearguard environment's physical action Box as a policy file: the
    file's action is SB3's ``predict(obs, deterministic=True)``.

    The file's action space is the one the model's ``Box`` is (the surfaces', or a guidance
    space's: a model trained with ``action_space="guidance:DEG"`` exports as a guidance policy);
    a ``Box`` that is no known space's is refused. ``action_space`` names it instead
    (``surfaces`` | ``guidance:DEG``), checked against the ``Box``. ``thrust_authority``
    (``rule`` | ``policy``) defaults to the model's environment's (``model.get_env()``, a
    shearguard environment's ``thrust_authority``), so a model trained with the thrust rule on
    exports as a file whose thrust is the rule's."""
    import torch
    from gymnasium import spaces

    box = model.action_space
    if not isinstance(box, spaces.Box) or box.shape != (4,):
        raise _rs.ShearguardError(
            f"export_sb3: the model's action space must be a shearguard environment's Box of "
            f"shape (4,), got {box!r}")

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
    if thrust_authority is None and model.get_env() is not None:
        try:
            thrust_authority = model.get_env().get_attr("thrust_authority")[0]
        except AttributeError:
            thrust_authority = None  # not a shearguard environment: the file declares nothing
    export_mlp(path, layout, hidden, out, action_bounds=(box.low, box.high), metadata=metadata,
               action_space=action_space, profile=profile, thrust_authority=thrust_authority)


def policy_action_space(path: str) -> tuple[str, list[tuple[str, str]], list[float],
                                            list[float]]:
    """A policy file's action space as Rust reads it: ``(name, [(field, unit)], low, high)``
    (``name``: ``surfaces`` | ``guidance``)."""
    return _rs.policy_action_space(str(path))


def policy_actions(path: str, obs: Any) -> np.ndarray:
    """The policy file's physical actions (N, 4) for observations (N, L), computed in Rust (in
    its action space's fields: the surfaces, or a guidance file's references)."""
    return _rs.policy_actions(str(path), np.ascontiguousarray(np.asarray(obs, np.float32)))

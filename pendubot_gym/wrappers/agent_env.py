"""The env an agent meets, built the same way for training, evaluation and the comparison.

An agent's run configuration (or the metadata of a shipped agent) names the env id,
its kwargs, the model-error condition, whether the agent is a residual on the
reference (its scale and gate) and, optionally, an ``env_wrapper`` (rl-baselines3-zoo's
key): ``"module:Class"`` or ``{"module:Class": {kwargs}}``, applied over the
condition. A wrapper class with ``residual_capable = True`` (e.g.
:class:`~pendubot_gym.realaigym.torque_rate.TorqueRate`) is built with
``residual=True`` for a residual agent; otherwise a residual agent gets
:class:`~pendubot_gym.wrappers.ResidualAction` outermost.
"""

from __future__ import annotations

import importlib

import gymnasium as gym

from pendubot_gym.wrappers.model_error import make_condition_env
from pendubot_gym.wrappers.residual import ResidualAction

__all__ = ["MOVED", "make_agent_env", "resolve_wrapper"]

#: Wrappers that earlier releases named by another import path, as shipped agents'
#: metadata may still name them: the old ``"module:Class"`` and the current one.
MOVED = {
    "pendubot_gym.wrappers.torque_rate:TorqueRate": "pendubot_gym.realaigym.torque_rate:TorqueRate",
    "pendubot_gym.wrappers:TorqueRate": "pendubot_gym.realaigym.torque_rate:TorqueRate",
}


def resolve_wrapper(spec) -> tuple[type, dict]:
    """The class and kwargs of an ``env_wrapper`` entry (see the module docstring); a
    path of :data:`MOVED` resolves to where the class lives now."""
    if isinstance(spec, dict):
        if len(spec) != 1:
            raise ValueError(f"env_wrapper must name one wrapper, got {spec!r}")
        ((path, kwargs),) = spec.items()
        kwargs = dict(kwargs or {})
    elif isinstance(spec, str):
        path, kwargs = spec, {}
    else:
        raise ValueError(
            f'env_wrapper must be "module:Class" or {{"module:Class": {{...}}}}, got {spec!r}'
        )
    module, sep, name = MOVED.get(path, path).partition(":")
    if not sep:
        raise ValueError(f'env_wrapper must read "module:Class", got {path!r}')
    try:
        cls = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as e:
        raise ValueError(f"env_wrapper {path!r} cannot be imported: {e}") from None
    return cls, kwargs


def make_agent_env(
    env_id: str,
    env_kwargs: dict | None = None,
    residual: bool = False,
    residual_scale: float = 0.2,
    condition: str = "nominal",
    env_wrapper=None,
    residual_gate=None,
) -> gym.Env:
    """``env_id`` with ``env_kwargs`` under ``condition``, the ``env_wrapper`` over it and,
    for a ``residual`` agent, the residual action of ``residual_scale`` and
    ``residual_gate`` (see :class:`~pendubot_gym.wrappers.ResidualAction`)."""
    if residual_gate is not None and not residual:
        raise ValueError(f"residual_gate={residual_gate!r} is for residual agents only")
    env = make_condition_env(env_id, condition, **(env_kwargs or {}))
    handled = False
    if env_wrapper:
        cls, kwargs = resolve_wrapper(env_wrapper)
        if residual and getattr(cls, "residual_capable", False):
            kwargs["residual"], handled = True, True
        env = cls(env, **kwargs)
    if residual and not handled:
        env = ResidualAction(env, scale=residual_scale, gate=residual_gate)
    elif residual_gate is not None:
        raise ValueError(f"residual_gate is not supported by the env_wrapper {env_wrapper!r}")
    return env

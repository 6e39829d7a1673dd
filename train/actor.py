"""Surgery on a stable-baselines3 model's actor: a residual that starts at zero, and an
actor held while its critic learns. torch is imported only by the functions."""

from __future__ import annotations

import copy

__all__ = ["actor_state", "set_actor_state", "zero_output_layer"]


def zero_output_layer(model) -> None:
    """Zero the last layer of the actor: an untrained residual agent outputs 0.

    A SAC actor (without gSDE) also gets a constant log std, its policy's
    ``log_std_init`` (stable-baselines3's default -3: a std of 0.05 before the
    squashing), so that it explores near the reference: stable-baselines3 applies
    ``log_std_init`` only with gSDE, and its state-dependent log std otherwise
    starts near 0, a std of about 1, the whole action range.
    """
    import torch as th

    policy = model.policy
    log_std = getattr(getattr(policy, "actor", None), "log_std", None)
    if isinstance(log_std, th.nn.Linear):
        with th.no_grad():
            log_std.weight.zero_()
            log_std.bias.fill_(float(policy.actor_kwargs.get("log_std_init", -3.0)))
    if hasattr(policy, "actor") and hasattr(policy.actor, "mu"):
        mu = policy.actor.mu
        layer = (
            mu
            if isinstance(mu, th.nn.Linear)
            else [m for m in mu if isinstance(m, th.nn.Linear)][-1]
        )
    else:  # on-policy: the action head
        layer = policy.action_net
    with th.no_grad():
        layer.weight.zero_()
        layer.bias.zero_()


def actor_state(model) -> dict:
    """Copies of an off-policy model's actor (and its target, TD3) and SAC's entropy
    coefficient: what :func:`set_actor_state` puts back."""
    state = {"actor": copy.deepcopy(model.actor.state_dict())}
    if getattr(model, "actor_target", None) is not None:
        state["actor_target"] = copy.deepcopy(model.actor_target.state_dict())
    if getattr(model, "log_ent_coef", None) is not None:
        state["log_ent_coef"] = model.log_ent_coef.detach().clone()
    return state


def set_actor_state(model, state: dict) -> None:
    """Put back an :func:`actor_state` (in place: the optimisers keep their tensors)."""
    import torch as th

    model.actor.load_state_dict(state["actor"])
    if "actor_target" in state:
        model.actor_target.load_state_dict(state["actor_target"])
    if "log_ent_coef" in state:
        with th.no_grad():
            model.log_ent_coef.copy_(state["log_ent_coef"])

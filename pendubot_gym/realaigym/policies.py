"""The protocol's model-based policies besides the plain reference: ``reference-fast``
and ``tvlqr``, by name (:data:`POLICIES`)."""

from __future__ import annotations

import math

import gymnasium as gym

from pendubot_gym.control.reference import reference_policy
from pendubot_gym.envs.swingup import PendubotSwingUpEnv
from pendubot_gym.realaigym.profile import profile_tvlqr

__all__ = ["POLICIES", "fast_reference"]


def fast_reference(env: gym.Env):
    """The swing-up reference with the ``energy_fast`` law (``reference-fast``).

    Its gains are tuned for the swing-up to the top: it is defined for
    PendubotSwingUp-v0 with a target reached from the top (``"top"`` or a q1 in
    (0, pi)); towards the mid position it barely moves the arm (ValueError naming
    what the env is instead).
    """
    base = env.unwrapped
    need = 'PendubotSwingUp-v0 with target "top" (or a q1 in (0, pi))'
    if not isinstance(base, PendubotSwingUpEnv):
        given = env.spec.id if env.spec is not None else type(base).__name__
        raise ValueError(f"the energy_fast swing-up is tuned for {need}; this env is {given}")
    if not math.remainder(base.target_q1, 2 * math.pi) > 0:
        raise ValueError(
            f"the energy_fast swing-up is tuned for {need}; this env's target is "
            f"q1 = {base.target_q1:.4g} rad (use --policy reference)"
        )
    return reference_policy(env, swingup="energy_fast")


#: The protocol's policies by name: each takes the env and returns a policy.
POLICIES = {"reference-fast": fast_reference, "tvlqr": profile_tvlqr}

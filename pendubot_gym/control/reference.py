"""``reference_policy(env)``: the paper's controller for an env, from its nominal model."""

from __future__ import annotations

import math

import gymnasium as gym

from pendubot_gym.control.balance import LQRBalance
from pendubot_gym.control.energy import EnergySwingUp
from pendubot_gym.control.pfl import PFLSwingUp
from pendubot_gym.control.policy import Controller
from pendubot_gym.control.supervisor import SwitchingController

__all__ = ["reference_policy", "swingup_reference"]


def swingup_reference(params, target_q1: float, dt: float, torque_limit: float,
                      swingup: str | None = None) -> SwitchingController:
    """Swing-up plus balancing for the equilibrium with link 1 at ``target_q1``.

    ``swingup``: ``"pfl_mid"`` (the paper's mid trajectory with collocated PFL,
    Kp = 32, Kd = 4.85), ``"energy"`` (Fantoni, Lozano & Spong), or None: the
    paper's recipe for the mid position, the energy law for every other target.
    Balancing: LQR on the nominal linear model at the target (the paper's
    weights, discrete at ``dt``), with the holding torque as feedforward, and the
    paper's switching rule.
    """
    is_mid = abs(math.remainder(target_q1 + math.pi / 2, 2 * math.pi)) < 1e-9
    if swingup is None:
        swingup = "pfl_mid" if is_mid else "energy"
    if swingup == "pfl_mid":
        if not is_mid:
            raise ValueError("the paper's PFL trajectory swings up to the mid position only")
        up: Controller = PFLSwingUp(params, dt, torque_limit)
    elif swingup == "energy":
        up = EnergySwingUp(params, dt, torque_limit, q1_target=target_q1)
    else:
        raise ValueError(f'swingup must be "pfl_mid", "energy" or None, got {swingup!r}')
    balance = LQRBalance(params, target_q1, dt, torque_limit)
    return SwitchingController(up, balance)


def reference_policy(env: gym.Env, **kwargs) -> Controller:
    """The source paper's controller for ``env``, built from ``env.unwrapped.nominal_params``.

    The returned object keeps the stable-baselines3 ``predict`` contract.
    Keyword arguments go to the env's reference builder (for the swing-up:
    ``swingup=``, see :func:`swingup_reference`).
    """
    from pendubot_gym.envs.swingup import PendubotSwingUpEnv

    base = env.unwrapped
    if isinstance(base, PendubotSwingUpEnv):
        return swingup_reference(base.nominal_params, base.target_q1, base.dt,
                                 base.torque_limit, **kwargs)
    raise ValueError(f"no reference policy for {type(base).__name__}")

"""``reference_policy(env)``: the paper's controller for an env, from its nominal model."""

from __future__ import annotations

import math

import gymnasium as gym

from pendubot_gym.control.balance import LQRBalance, ManifoldBalance
from pendubot_gym.control.energy import MID_GAINS, TOP_GAINS, EnergySwingUp
from pendubot_gym.control.pfl import MID_TRAJECTORY_END, PFLSwingUp
from pendubot_gym.control.policy import Controller
from pendubot_gym.control.supervisor import SwitchingController, TimedHandover

__all__ = ["reference_policy", "swingup_reference"]


SWINGUPS = ("pfl_mid", "pfl_mid_energy", "energy")


def swingup_reference(
    params,
    target_q1: float,
    dt: float,
    torque_limit: float,
    swingup: str | None = None,
    exit_windows=(0.5, 0.8),
    balance: LQRBalance | None = None,
) -> SwitchingController:
    """Swing-up plus balancing for the equilibrium with link 1 at ``target_q1``.

    ``swingup``:

    * ``"pfl_mid"``: the paper's mid recipe alone (collocated PFL on the
      trajectory q1d = 1.4 sin 5t - pi/2, then q1d = -pi/2; Kp = 32, Kd = 4.85).
      It rarely catches (see the README): link 1 is still moving when the
      trajectory ends and link 2 is left with the wrong energy.
    * ``"pfl_mid_energy"``: the paper's trajectory for its first 2 pi / 5 s, then
      the energy law towards the mid position, which corrects the energy.
    * ``"energy"``: the energy law from the start (:class:`EnergySwingUp`).
    * None (default): ``"pfl_mid_energy"`` for the mid target, ``"energy"`` otherwise.

    ``balance`` replaces the balancing controller (it must catch at the top or
    the mid position, e.g. a :class:`~pendubot_gym.control.balance.SteppedBalance`).

    A target other than the top or the mid position is reached by swinging up
    to the top (for q1 in (0, pi)) or the mid position (q1 in (-pi, 0)) and then
    moving the balanced pose along the equilibrium manifold with gain-scheduled
    LQR (:class:`~pendubot_gym.control.balance.ManifoldBalance`).

    Balancing: LQR on the nominal model linearised at the target (the paper's
    weights, "LQRD" at ``dt``) with the holding torque as feedforward, behind the
    paper's switching rule (``exit_windows``: see :class:`SwitchingController`).
    """
    q1t = math.remainder(target_q1, 2 * math.pi)
    is_top = abs(q1t - math.pi / 2) < 1e-9
    is_mid = abs(q1t + math.pi / 2) < 1e-9
    # Other targets: swing up to the top (q1 in (0, pi)) or the mid position
    # (q1 in (-pi, 0)), then move along the equilibrium manifold.
    base = math.pi / 2 if (is_top or (not is_mid and q1t > 0)) else -math.pi / 2
    to_mid = base < 0
    if swingup is None:
        swingup = "pfl_mid_energy" if to_mid else "energy"
    if swingup not in SWINGUPS:
        raise ValueError(f"swingup must be one of {SWINGUPS} or None, got {swingup!r}")
    if swingup.startswith("pfl_mid") and not to_mid:
        raise ValueError("the paper's PFL trajectory swings up to the mid position only")
    if swingup == "pfl_mid":
        up: Controller = PFLSwingUp(params, dt, torque_limit)
    elif swingup == "pfl_mid_energy":
        up = TimedHandover(
            PFLSwingUp(params, dt, torque_limit),
            EnergySwingUp(params, dt, torque_limit, base, MID_GAINS),
            MID_TRAJECTORY_END,
        )
    else:
        up = EnergySwingUp(params, dt, torque_limit, base, MID_GAINS if to_mid else TOP_GAINS)
    if balance is not None:
        pass
    elif is_top or is_mid:
        balance = LQRBalance(params, q1t, dt, torque_limit)
    else:
        balance = ManifoldBalance(params, base, q1t, dt, torque_limit)
    return SwitchingController(up, balance, exit_windows=exit_windows)


def reference_policy(env: gym.Env, **kwargs) -> Controller:
    """The source paper's controller for ``env``, built from ``env.unwrapped.nominal_params``.

    The returned object keeps the stable-baselines3 ``predict`` contract.
    Keyword arguments go to the env's reference builder (for the swing-up:
    ``swingup=``, see :func:`swingup_reference`).
    """
    from pendubot_gym.envs.swingup import PendubotSwingUpEnv

    base = env.unwrapped
    if isinstance(base, PendubotSwingUpEnv):
        return swingup_reference(
            base.nominal_params, base.target_q1, base.dt, base.torque_limit, **kwargs
        )
    raise ValueError(f"no reference policy for {type(base).__name__}")

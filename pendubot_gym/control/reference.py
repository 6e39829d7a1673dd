"""``reference_policy(env)``: the paper's controller for an env, from its nominal model;
and the builders of :data:`pendubot_gym.registration.REFERENCES`."""

from __future__ import annotations

import math

import gymnasium as gym

from pendubot_gym.control.balance import FIGURE6_K_MID, LQRBalance, ManifoldBalance
from pendubot_gym.control.energy import FAST_GAINS, MID_GAINS, TOP_GAINS, EnergySwingUp
from pendubot_gym.control.flip import FlipReference
from pendubot_gym.control.pfl import MID_TRAJECTORY_END, PFLSwingUp
from pendubot_gym.control.policy import Controller
from pendubot_gym.control.supervisor import SwitchingController, TimedHandover
from pendubot_gym.control.throw import OutputZeroing
from pendubot_gym.registration import REFERENCES, env_id_of, resolve

__all__ = [
    "flip_policy",
    "reference_policy",
    "swingup_policy",
    "swingup_reference",
    "throw_policy",
]


#: Distance (rad) from q1 = 0, +-pi within which no reference target is offered (the
#: linearisation loses controllability at q1 = 0 and +-pi).
SINGULAR_MARGIN = 0.2

SWINGUPS = ("pfl_mid", "pfl_mid_energy", "energy", "energy_fast")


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
      trajectory q1d = 1.4 sin 5t - pi/2, then q1d = -pi/2; Kp = 32, Kd = 4.85;
      the balancing gains of Figure 6 for the Block & Spong presets). From the
      exact hanging state it catches; with the start noise of the env it is
      fragile (the documentation's controllers page gives the rates).
    * ``"pfl_mid_energy"``: the paper's trajectory for its first 2 pi / 5 s, then
      the energy law towards the mid position, which corrects the energy.
    * ``"energy"``: the energy law from the start (:class:`EnergySwingUp`).
    * ``"energy_fast"``: the energy law with the stiffer ``FAST_GAINS`` and the
      swing-up torque capped at half the limit (gentler on torque; the
      RealAIGym protocol's ``reference-fast``).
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
    if not SINGULAR_MARGIN <= abs(q1t) <= math.pi - SINGULAR_MARGIN:
        raise ValueError(
            f"no reference controller for target q1 = {target_q1:.3f} rad: it supports "
            f"{SINGULAR_MARGIN} <= |q1| <= pi - {SINGULAR_MARGIN} (the linearisation loses "
            "controllability at q1 = 0 and +-pi, Spong & Block sec. 4.1)"
        )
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
    elif swingup == "energy_fast":
        up = EnergySwingUp(params, dt, torque_limit, base, FAST_GAINS, max_torque=torque_limit / 2)
    else:
        up = EnergySwingUp(params, dt, torque_limit, base, MID_GAINS if to_mid else TOP_GAINS)
    if balance is not None:
        pass
    elif swingup == "pfl_mid" and params.name.startswith("block_spong"):
        # The printed recipe: the balancing gains of the paper's Figure 6.
        balance = LQRBalance(params, q1t, dt, torque_limit, K=FIGURE6_K_MID)
    elif is_top or is_mid:
        balance = LQRBalance(params, q1t, dt, torque_limit)
    else:
        balance = ManifoldBalance(params, base, q1t, dt, torque_limit)
    return SwitchingController(up, balance, exit_windows=exit_windows)


def swingup_policy(env, **kwargs) -> SwitchingController:
    """:func:`swingup_reference` for a ``PendubotSwingUp-v0`` env, from its nominal model."""
    base = env.unwrapped
    return swingup_reference(
        base.nominal_params, base.target_q1, base.dt, base.torque_limit, **kwargs
    )


def throw_policy(env, **kwargs) -> OutputZeroing:
    """The output-zeroing controller of Shoji et al. for a ``PendubotThrow-v0`` env: the
    paper's release rule, or the env's objective when the agent releases."""
    base = env.unwrapped
    release = None if base.release_mode == "paper" else base.objective
    return OutputZeroing(
        base.nominal_params,
        base.dt,
        base.torque_limit,
        theta2d=base.theta2d,
        release=release,
        floor_y=base.floor_y,
        **kwargs,
    )


def flip_policy(env, **kwargs) -> FlipReference:
    """The flat-output flip of Grizzle et al. IV-D for a ``TwoLinkFlip-v0`` env."""
    base = env.unwrapped
    kwargs.setdefault("start_at_rest", base.through_singularity)
    return FlipReference(
        base.nominal_params,
        base.dt,
        base.torque_limit,
        target=base.target,
        through_singularity=base.through_singularity,
        nominal_liftoff=base.nominal_liftoff,
        **kwargs,
    )


def _first_env(venv):
    """The first env of a vectorised env: itself if it runs in this process, else a copy
    of its unwrapped env from the worker (``get_attr("unwrapped")``, pickled).

    stable-baselines3's VecEnvs take ``get_attr(name, indices)``; Gymnasium's VectorEnvs
    take ``get_attr(name)`` and answer for every env (their ``get_attr`` calls what is
    callable, so a copy of the env serves where reading its methods would not).
    """
    if hasattr(venv, "envs"):  # in process: DummyVecEnv, SyncVectorEnv
        return venv.envs[0]
    if isinstance(venv, gym.vector.VectorEnv):  # Gymnasium's, e.g. AsyncVectorEnv
        return venv.get_attr("unwrapped")[0]
    return venv.get_attr("unwrapped", indices=[0])[0]  # stable-baselines3's, e.g. SubprocVecEnv


def reference_policy(env, **kwargs) -> Controller:
    """The source paper's controller for ``env``, built from ``env.unwrapped.nominal_params``.

    ``env`` is a Gymnasium env (wrapped or not) or a vectorised env of copies of one
    env: a stable-baselines3 VecEnv (``DummyVecEnv``, ``SubprocVecEnv``) or a
    Gymnasium VectorEnv (``SyncVectorEnv``, ``AsyncVectorEnv``); the controller is
    built from its first env (for envs in other processes, a copy of it) and serves
    all. The controllers can be pickled (but for the swing-up to the mid position,
    whose PFL trajectory is a closure).
    The returned object keeps the stable-baselines3 ``predict`` contract.
    The builder is the env's entry in :data:`pendubot_gym.registration.REFERENCES`;
    keyword arguments go to it (for the swing-up: ``swingup=``, ``exit_windows=``,
    ``balance=``, see :func:`swingup_reference`).
    """
    if not isinstance(env, gym.Env):
        if not (hasattr(env, "envs") or hasattr(env, "get_attr")):
            raise ValueError(
                "reference_policy needs a Gymnasium env or a vectorised env (a "
                f"stable-baselines3 VecEnv or a Gymnasium VectorEnv), got {type(env).__name__}"
            )
        env = _first_env(env)
    base = env.unwrapped
    env_id = env_id_of(type(base))
    if env_id is None:
        raise ValueError(f"no reference policy for {type(base).__name__}")
    return resolve(REFERENCES[env_id])(env, **kwargs)

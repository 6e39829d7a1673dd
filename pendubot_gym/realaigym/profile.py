"""An optimised RealAIGym swing-up: a torque profile, the LQR's basin catch, and TVLQR.

The profile is a swing-up torque piecewise linear through 12 knots 0.1 s apart
(:data:`KNOTS`), found by CMA-ES on the RealAIGym protocol's score, starting from
the shipped SAC agent's torque (the search is not shipped; its result is). On the
nominal model from exactly hanging the LQR takes over at the first 2 ms step at
which :class:`~pendubot_gym.control.balance.LQRBasin` predicts that it holds the
arm (exit windows 1.0, 1.6 rad, 1.5 s), its torque blended from the profile's with
the 50 ms decay that :class:`~pendubot_gym.realaigym.torque_rate.TorqueRate` uses
(:func:`profile_rollout`). Open loop the profile is a knife edge (how sharp one:
``python -m pendubot_gym.realaigym profile``); :func:`profile_tvlqr` tracks its
nominal trajectory with time-varying LQR (:class:`~pendubot_gym.control.tvlqr.TrajectoryLQR`).

Valid for the protocol's arm only: the ``"realaigym"`` preset, 6 N m, 2 ms, RK4.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np

from pendubot_gym.control.balance import LQRBalance, LQRBasin
from pendubot_gym.control.supervisor import BASIN_EXIT_WINDOWS, BASIN_HORIZON
from pendubot_gym.control.tvlqr import TRACKING_Q, TRACKING_R, TrajectoryLQR
from pendubot_gym.envs.swingup import PendubotSwingUpEnv
from pendubot_gym.models import pendubot as pb
from pendubot_gym.realaigym import protocol as ra
from pendubot_gym.sim import Simulator

__all__ = [
    "EXIT_WINDOWS",
    "KNOTS",
    "KNOT_TIMES",
    "profile_rollout",
    "profile_scored",
    "profile_tvlqr",
]

#: N m at t = 0, 0.1, ..., 1.1 s; held at the last value after 1.1 s.
KNOTS = np.array([
    -0.6224243712786119, -0.4648023788322462, -0.4933456573926378, -0.638701218587812,
    -0.43927498246193863, 0.3741972593415994, 1.6793585334089585, 2.7285148759838194,
    3.0366369175026193, 2.441349657747196, 1.2770460142637603, 0.30190776390372775,
])  # fmt: skip
KNOT_TIMES = np.linspace(0.0, 1.1, len(KNOTS))
#: Exit windows (rad) of the basin catch and of its prediction: BasinSwitch's.
EXIT_WINDOWS = BASIN_EXIT_WINDOWS
#: s of the profile's nominal trajectory that :func:`profile_tvlqr` tracks.
TRACK_TIME = 2.0
#: Time constant (s) of the blend from the swing-up's torque to the LQR's at a catch
#: (the profile's and :class:`~pendubot_gym.realaigym.torque_rate.TorqueRate`'s).
CATCH_TAU = 0.05


def catch_blend(offset: float, elapsed: float) -> float:
    """What is left, ``elapsed`` s after a catch, of the ``offset`` between the torque
    applied last and the LQR's: ``offset exp(-elapsed / CATCH_TAU)`` (same unit)."""
    return offset * math.exp(-elapsed / CATCH_TAU)


def _protocol_arm() -> tuple[pb.PendubotParams, LQRBalance]:
    p = pb.as_params("realaigym")
    return p, LQRBalance(p, math.pi / 2, ra.DT, ra.ENV_KWARGS["torque_limit"])


def profile_rollout(
    knots=KNOTS, x0=ra.HANGING, duration: float = ra.DURATION, plant: dict | None = None
) -> dict:
    """The profile, then the blended LQR from its basin catch, on the protocol's arm.

    Args:
        knots: (12,) N m at :data:`KNOT_TIMES`.
        x0: start (4,) in our convention (default exactly hanging).
        duration: s.
        plant: :func:`~pendubot_gym.models.pendubot.scaled` kwargs (``mass``,
            ``length``, ``friction``) of the simulated arm; the LQR and its basin
            prediction keep the nominal model. Default: the nominal arm.

    Returns ``T`` (N + 1,) s, ``X`` (N + 1, 4) our convention, ``U`` (N,) N m (held
    from ``T[k]`` to ``T[k + 1]``), and ``catch_index``, the first period of the
    LQR (None if it never catches).
    """

    knots = np.asarray(knots, dtype=np.float64)
    if knots.shape != KNOT_TIMES.shape or not np.all(np.isfinite(knots)):
        raise ValueError(f"knots must be {KNOT_TIMES.shape[0]} finite torques, got {knots!r}")
    p, lqr = _protocol_arm()
    holds = LQRBasin(lqr, BASIN_HORIZON, 1, EXIT_WINDOWS)
    limit, dt = lqr.torque_limit, ra.DT
    arm = pb.scaled(p, **plant) if plant else p
    sim = Simulator(pb.state_derivative, arm.vector, dt, 1, x0)
    n = int(round(duration / dt))
    X, U = np.empty((n + 1, 4)), np.empty(n)
    X[0] = sim.x
    catch, offset = None, 0.0
    for k in range(n):
        x, t = X[k], k * dt
        profile = float(np.interp(t, KNOT_TIMES, knots))
        if catch is None:
            e = lqr.error(x)
            if abs(e[0]) <= EXIT_WINDOWS[0] and abs(e[1]) <= EXIT_WINDOWS[1] and holds(x):
                last = U[k - 1] if k else profile  # the torque applied last
                catch, offset = k, last - lqr.torque(x)
        if catch is None:
            u = profile
        else:
            u = lqr.torque(x) + catch_blend(offset, (k - catch) * dt)
        U[k] = min(max(u, -limit), limit)
        X[k + 1] = sim.step(U[k])
    return {"T": dt * np.arange(n + 1), "X": X, "U": U, "catch_index": catch}


def profile_scored(knots=KNOTS, x0=ra.HANGING, plant: dict | None = None) -> dict:
    """:func:`profile_rollout` over the protocol's 10 s, scored by its criteria
    (what :func:`~pendubot_gym.realaigym.protocol.run_protocol` returns; ``U[-1]``
    repeats the last torque)."""
    out = profile_rollout(knots, x0, plant=plant)
    return ra.scored(out["T"], out["X"], np.r_[out["U"], out["U"][-1]])


@cache
def _nominal() -> dict:
    """The nominal rollout that :func:`profile_tvlqr` tracks (computed once)."""
    nominal = profile_rollout(duration=TRACK_TIME)
    if nominal["catch_index"] is None:
        raise RuntimeError("the profile's nominal rollout does not catch")  # pragma: no cover
    return nominal


def profile_tvlqr(env=None, Q=TRACKING_Q, R=TRACKING_R) -> TrajectoryLQR:
    """TVLQR on the profile's nominal trajectory (the first :data:`TRACK_TIME` s from
    exactly hanging), then the LQR at the top; a policy for the protocol's env.

    ``env`` (optional) is checked to be the protocol's arm: the ``"realaigym"``
    model, 6 N m, 2 ms, one RK4 step per period (ValueError naming what differs).
    """
    p, lqr = _protocol_arm()
    if env is not None:
        base = env.unwrapped
        if type(base) is not PendubotSwingUpEnv:
            given = env.spec.id if env.spec is not None else type(base).__name__
            raise ValueError(
                "profile_tvlqr is planned for the RealAIGym protocol's arm, PendubotSwingUp-v0 "
                f"with realaigym.ENV_KWARGS; this env is {given}"
            )
        found = {
            "params": np.allclose(base.nominal_params.vector, p.vector, rtol=1e-12, atol=0),
            "torque_limit": base.torque_limit == lqr.torque_limit,
            "dt": base.dt == ra.DT,
            "substeps": base.substeps == 1,
        }
        wrong = [k for k, ok in found.items() if not ok]
        if wrong:
            raise ValueError(
                "profile_tvlqr is planned for the RealAIGym protocol's arm "
                f"(realaigym.ENV_KWARGS); this env differs in {', '.join(wrong)}"
            )
    nominal = _nominal()  # TrajectoryLQR copies its arrays
    return TrajectoryLQR(
        p, ra.DT, lqr.torque_limit, nominal["X"], nominal["U"], lqr, nominal["catch_index"], Q, R
    )

"""TwoLinkFlip-v0: the flight phase of a flip, from lift-off to touchdown (IV-D).

The model is :mod:`pendubot_gym.models.chains`, stepped by its compiled kernel
(:mod:`pendubot_gym.models.chain_kernel`) in :func:`pendubot_gym.sim.rk4_integrator`,
the touchdown's root finding included.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from scipy.optimize import brentq

from pendubot_gym.checks import (
    action_vector,
    check_render_mode,
    episode_steps,
    finite_vector,
    half_width,
    positive_integer,
    positive_quantity,
    reset_state,
)
from pendubot_gym.envs.common import ChainPlant, EpisodeGuard, env_limit
from pendubot_gym.envs.rendering import RenderedChain
from pendubot_gym.metrics import peak_magnitude
from pendubot_gym.models import chain_kernel, chains
from pendubot_gym.models.flight import LIFTOFF, TARGET, flight_time, liftoff_state
from pendubot_gym.sim import rk4_integrator

__all__ = ["TwoLinkFlipEnv"]

#: Success tolerance at touchdown: |q0 - q0*|, |q1 - q1*| (rad) and |dq1| (rad/s).
TOLERANCE = (0.05, 0.05, 0.5)
#: A mass other than m2 counts as touching the ground below this height (m): m0
#: starts on it, and round-off must not end the flight at lift-off.
CONTACT_SLACK = 1e-6
#: Speed (rad/s) beyond which the episode ends as diverged.
MAX_SPEED = 100.0


def _phi(x: np.ndarray) -> float:
    """Shaping potential: minus the distance of ``(q0, q1, dq1)`` to the target."""
    q0T, q1T, dq1T = TARGET
    return -(abs(x[0] - q0T) + abs(x[1] - q1T) + 0.1 * abs(x[5] - dq1T))


class TwoLinkFlipEnv(EpisodeGuard, ChainPlant, RenderedChain, gym.Env):
    """Land a two-link body on its far end after a flip through the air (IV-D).

    ## Description

    Grizzle, Moog & Chevallereau's IV-D: three point masses ``m0 = 1``,
    ``m1 = 2``, ``m2 = 1`` kg joined by two massless bars of 1 m (D.5; preset
    ``"flip_two_link"``), one motor at the joint ``m1``, in a vertical plane under
    gravity; the model is their (52)-(53). The episode is the flight: it starts at
    lift-off, with ``m0`` on the ground and at rest and the body rotating about it,
    and ends at touchdown, when ``m2`` reaches the ground. The goal is to touch down
    in the configuration ``q0 = -0.5``, ``q1 = -pi/4`` with ``dq1 = 0`` (D.5, D.6;
    D.6's final velocity "proportional to dq0 = 0, dq1 = 1" is read as D.5's, as
    docs/ERRATA.md explains).
    In flight the centre of mass is ballistic and the angular momentum about it is
    conserved: the body can only turn by changing its shape. ``q0`` is the angle of
    the bar m0-m1 from the horizontal, ``q1`` the joint angle; the state is
    ``(q0, q1, xc, yc, dq0, dq1, dxc, dyc)``.

    ``case="D5"``: lift-off at ``q = (3 pi/4, -pi/4)``, ``dq = (-5, 0)``; the
    target is in the same configuration class (flight 0.5173 s).
    ``case="D6"``: lift-off at ``q1 = +pi/4``; the body must pass through the
    aligned, singular shape ``q1 = 0`` (flight 0.7062 s). The flight time follows
    from the ballistic centre of mass and the touchdown configuration (D.2).
    ``pendubot_gym.reference_policy(env)`` is the paper's plan in the flat output
    ``p1`` of (41), (55)-(59): a quintic in t for D.5, a seventh-order polynomial
    through the singularity for D.6.

    ## Action Space

    A float32 ``ndarray`` of shape ``(1,)``, clipped to [-1, 1]; a non-finite action
    is a ValueError.

    | Num | Action                                        | Min | Max |
    |-----|-----------------------------------------------|-----|-----|
    | 0   | joint torque u / torque_limit (dimensionless) | -1  | 1   |

    ``torque_limit`` defaults to 200 N m; ``info["torque"]`` is the applied torque
    (N m).

    ## Observation Space

    A float32 ``ndarray`` of shape ``(7,)``: the body, the height and vertical speed
    of the centre of mass, and the time since lift-off, clipped to the bounds:

    | Num | Observation                                       | Min   | Max  |
    |-----|---------------------------------------------------|-------|------|
    | 0   | q0, the bar m0-m1 from the horizontal (rad)       | -4 pi | 4 pi |
    | 1   | q1, the bar m1-m2 relative to the bar m0-m1 (rad) | -2 pi | 2 pi |
    | 2   | dq0 (rad/s)                                       | -100  | 100  |
    | 3   | dq1 (rad/s)                                       | -100  | 100  |
    | 4   | yc, height of the centre of mass (m)              | -20   | 20   |
    | 5   | dyc (m/s)                                         | -50   | 50   |
    | 6   | t, time since lift-off (s)                        | 0     | 3    |

    The Max of ``t`` is ``episode_time`` (3 s by default).

    ## Rewards

    Potential-based shaping plus a touchdown bonus: per step
    ``r = phi(x') - phi(x) - 0.001 a^2`` with ``phi = -(|q0 - q0*| + |q1 - q1*| +
    0.1 |dq1|)``, so the shaping sums to the change in distance to the target over
    the flight; at touchdown ``+10 exp(-(e_q0/0.05)^2 - (e_q1/0.05)^2 -
    (e_dq1/0.5)^2)``; a failure (another mass touching first, no touchdown
    within ``episode_time``, divergence) costs 10.

    ## Starting State

    The lift-off of ``case``; with ``liftoff_noise=(a, b)`` (rad, rad/s)
    uniform perturbations of +-a on ``q0, q1`` and +-b on ``dq0, dq1`` from the
    env's ``np_random``, ``m0`` still on the ground and at rest.
    ``reset(options={"liftoff": (q0, q1, dq0, dq1)})`` starts from that lift-off,
    ``reset(options={"state": x0})`` from exactly ``x0`` (8,); any other option is
    a ValueError.

    ## Episode End

    The episode ends if one of the following occurs:

    1. Termination at touchdown of ``m2`` (the last step is cut at the crossing,
       found by root finding, so the touchdown state is exact to the integrator).
    2. Termination (failure) when ``m0`` or ``m1`` reaches the ground first
       (``info["contact"]`` says which).
    3. Termination (failure) on divergence: a non-finite state or a joint speed
       above 100 rad/s (``info["diverged"] = True``; the state stays at the start
       of that step).
    4. Truncation (failure) after ``episode_time`` (default 3 s) without touchdown.

    After a termination a further ``step`` is a RuntimeError that says to call
    ``reset()``; after a truncation the simulation may be stepped on (every further
    step reports ``truncated`` again). The same rule holds in every env of the package.
    The speed bound of 100 rad/s is the flip's (the swing-up's is 200 rad/s, the
    pivots' 30 rad/s).
    ``info["is_success"]``: touchdown of ``m2`` with ``|e_q0|, |e_q1| <= 0.05``
    rad and ``|e_dq1| <= 0.5`` rad/s. ``info`` also has ``state``, ``time`` (s),
    ``torque``, ``touchdown`` (bool), ``contact`` (which mass touched, or None),
    ``touchdown_error`` (``(e_q0, e_q1, e_dq1)`` at touchdown), ``momentum``
    (about the centre of mass, kg m^2/s) and ``diverged``.

    ## Arguments

    ```python
    gym.make("TwoLinkFlip-v0", case="D5", params="flip_two_link", dt=0.001,
             substeps=1, torque_limit=200.0, liftoff_noise=(0.0, 0.0),
             episode_time=3.0, render_mode=None)
    ```

    - ``case``: ``"D5"`` or ``"D6"``.
    - ``params``: a preset name, a :class:`~pendubot_gym.models.chains.ChainParams`
      or a dict of overrides on ``"flip_two_link"``; a free two-link chain, else
      ValueError; its ``torque_limit`` field unset (inf, as in the preset): the limit
      is the ``torque_limit`` kwarg.
    - ``dt``: control period (s), the torque held over it, positive, finite and at
      most ``episode_time``; ``substeps``: RK4 steps per period (a positive integer:
      an int or a whole float, not a bool).
    - ``torque_limit``: N m, positive and finite; the default leaves room for the
      reference's peak torque, at touchdown in D.6 (docs/cyclic.md gives its
      torques).
    - ``liftoff_noise``: ``(angle rad, rate rad/s)``, two finite numbers >= 0 (not
      bools or strings) with finite widths.
    - ``episode_time``: the longest flight (s), positive and finite.

    Every kwarg is checked at ``gym.make``: a bad value is a ValueError that names it.
    ``reset(options=...)`` takes ``"state"`` (8 finite numbers) and ``"liftoff"`` (4);
    anything else, a dict or a string among them, is a ValueError.
    - ``render_mode``: None, ``"rgb_array"`` or ``"human"``.

    ## Version History

    * v0: first release

    ## References

    - Grizzle, J. W., Moog, C. H., and Chevallereau, C. (2005). Nonlinear Control of
      Mechanical Systems with an Unactuated Cyclic Variable. IEEE Transactions on
      Automatic Control, 50(5), 559-576. Section IV-D.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 50}
    render_size = 400
    CASES = ("D5", "D6")

    def __init__(
        self,
        case: str = "D5",
        params: chains.ChainParams | str | dict | None = None,
        dt: float = 0.001,
        substeps: int = 1,
        torque_limit: float = 200.0,
        liftoff_noise=(0.0, 0.0),
        episode_time: float = 3.0,
        render_mode: str | None = None,
    ) -> None:
        if not (isinstance(case, str) and case in self.CASES):
            raise ValueError(f"case must be one of {self.CASES}, got {case!r}")
        params = chains.as_chain_params(params, default="flip_two_link")
        if params.base != "free" or params.n_links != 2:
            raise ValueError("TwoLinkFlip-v0 needs a free two-link chain (chains.flip_two_link)")
        positive_quantity("torque_limit", torque_limit, "N m")
        env_limit("TwoLinkFlip-v0", params)
        if (
            isinstance(liftoff_noise, (str, bytes, dict))
            or not hasattr(liftoff_noise, "__len__")
            or len(liftoff_noise) != 2
        ):
            raise ValueError(
                f"liftoff_noise must be (angle rad, rate rad/s), two numbers >= 0, "
                f"got {liftoff_noise!r}"
            )
        noise = (
            half_width("liftoff_noise[0]", liftoff_noise[0], "rad"),
            half_width("liftoff_noise[1]", liftoff_noise[1], "rad/s"),
        )
        max_steps = episode_steps(dt, episode_time)
        positive_integer("substeps", substeps)
        check_render_mode(render_mode, self.metadata["render_modes"])
        self.case = case
        self.params = self.nominal_params = params
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.torque_limit = float(torque_limit)
        self.liftoff_noise = noise
        self.episode_time = float(episode_time)
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": 50}
        self.target = TARGET
        #: The paper's lift-off state of ``case`` (8,).
        self.nominal_liftoff = liftoff_state(params, *LIFTOFF[case])
        #: Flight time (s) of the nominal lift-off.
        self.nominal_flight_time = flight_time(params, self.nominal_liftoff)
        self.through_singularity = case == "D6"
        self._max_steps = max_steps
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        high = np.array(
            [4 * np.pi, 2 * np.pi, MAX_SPEED, MAX_SPEED, 20.0, 50.0, self.episode_time],
            dtype=np.float32,
        )
        low = -high
        low[-1] = 0.0
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._x = self.nominal_liftoff.copy()
        self._t = 0.0
        self._steps = 0
        self._torque = 0.0
        self._renderer = None
        self._trail: list[np.ndarray] = []
        self._ghost = None
        self._end: dict[str, Any] = {}
        # The compiled RK4 of the chain kernel, its scratch and torque (an array, as
        # the pivots': one compiled specialisation), the masses' positions, and the
        # observation's bounds in float64 (the clip is done before the cast).
        self._integrate = rk4_integrator(chain_kernel.state_derivative)
        self._work = np.zeros((5, 8))
        self._u = np.zeros(1)
        self._positions = np.zeros((3, 2))
        self._obs_low = self.observation_space.low.astype(np.float64)
        self._obs_high = self.observation_space.high.astype(np.float64)

    # ------------------------------------------------------------------
    def _obs(self, x: np.ndarray) -> np.ndarray:
        q0, q1, _, yc, dq0, dq1, _, dyc = x.tolist()
        o = np.array([q0, q1, dq0, dq1, yc, dyc, self._t])
        return np.minimum(np.maximum(o, self._obs_low), self._obs_high).astype(np.float32)

    def _advance(self, x_start: np.ndarray, u: float, h: float, n_sub: int) -> np.ndarray:
        """The state after ``n_sub`` RK4 steps of ``h`` (s) from ``x_start`` (a new array)
        with the torque ``u`` (N m) held (the compiled kernel of the chain)."""
        x = x_start.copy()
        self._u[0] = u
        self._integrate(x, self._u, self.params.vector, h, n_sub, self._work)
        return x

    def _heights(self, x: np.ndarray) -> list[float]:
        """Heights of m0, m1, m2 (m)."""
        chain_kernel.positions(x, self.params.vector, self._positions)
        return self._positions[:, 1].tolist()

    def _info(self, x: np.ndarray) -> dict[str, Any]:
        info = {
            "state": x.copy(),
            "time": self._t,
            "torque": self._torque,
            "momentum": chain_kernel.momentum(x, self.params.vector),
            "touchdown": False,
            "contact": None,
            "touchdown_error": None,
            "diverged": False,
            "is_success": False,
        }
        info.update(self._end)
        return info

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        x0 = reset_state(options, 8, others=("liftoff",))
        if x0 is None:
            lift = (options or {}).get("liftoff")
            if lift is None:
                a, b = self.liftoff_noise
                lift = np.array(LIFTOFF[self.case]) + np.concatenate(
                    [self.np_random.uniform(-a, a, 2), self.np_random.uniform(-b, b, 2)]
                )
            lift = finite_vector('options["liftoff"] (q0, q1, dq0, dq1)', lift, 4)
            x0 = liftoff_state(self.params, *lift)
        self._x = np.array(x0, dtype=np.float64)
        self._begin_episode()
        self._t = 0.0
        self._steps = 0
        self._torque = 0.0
        self._end = {}
        self._trail = [chains.positions(self.params, x0)]
        # The touchdown pose, drawn as a ghost where the planned flight would land.
        try:
            T = flight_time(self.params, x0)
        except ValueError:
            T = 0.0
        q0T, q1T, _ = TARGET
        height = -float(chains.positions(self.params, np.array([q0T, q1T, 0.0, 0.0]))[2, 1])
        self._ghost = chains.positions(self.params, np.array([q0T, q1T, x0[2] + x0[6] * T, height]))
        if self.render_mode == "human":
            self.render()
        return self._obs(x0), self._info(x0)

    def step(self, action):
        self._check_running()
        a = float(action_vector(action, 1)[0])
        a = min(max(a, -1.0), 1.0)
        u = self._torque = a * self.torque_limit
        x_start = self._x
        x = self._advance(x_start, u, self.dt / self.substeps, self.substeps)
        tau = self.dt
        heights = self._heights(x)
        crossed = [i for i in range(3) if heights[i] < (0.0 if i == 2 else -CONTACT_SLACK)]
        reward = -0.001 * a * a
        terminated = False
        xs = x.tolist()
        if not all(map(math.isfinite, xs)) or max(abs(xs[4]), abs(xs[5])) > MAX_SPEED:
            x = np.nan_to_num(x_start)
            self._end = {"diverged": True}
            terminated = True
            reward -= 10.0
        elif crossed:
            # Cut the step at the first contact: the crossing time of each mass.
            def first_contact(i):
                level = 0.0 if i == 2 else -CONTACT_SLACK
                g = lambda s: self._heights(self._advance(x_start, u, s, 1))[i] - level  # noqa: E731
                return brentq(g, 0.0, self.dt, xtol=1e-14) if g(0.0) > 0 else 0.0

            times = {i: first_contact(i) for i in crossed}
            i = min(times, key=times.get)
            tau = times[i]
            x = self._advance(x_start, u, tau, 1)
            terminated = True
            if i == 2:
                err = (x[0] - TARGET[0], x[1] - TARGET[1], x[5] - TARGET[2])
                ok = all(abs(e) <= tol for e, tol in zip(err, TOLERANCE, strict=True))
                score = sum((e / tol) ** 2 for e, tol in zip(err, TOLERANCE, strict=True))
                reward += 10.0 * math.exp(-score)
                self._end = {
                    "touchdown": True,
                    "contact": "m2",
                    "touchdown_error": tuple(float(e) for e in err),
                    "is_success": bool(ok),
                }
            else:
                reward -= 10.0
                self._end = {"contact": f"m{i}"}
        reward += _phi(x) - _phi(x_start)
        self._x = x
        self._t += tau
        self._steps += 1
        if self.render_mode is not None:
            self._trail.append(chains.positions(self.params, x))
        truncated = not terminated and self._steps >= self._max_steps
        if truncated:
            reward -= 10.0
        if terminated:
            why = (
                "diverged" if self._end.get("diverged") else f"{self._end['contact']} touched down"
            )
            self._end_episode(True, why)
        if self.render_mode == "human":
            self.render()
        return self._obs(x), reward, terminated, truncated, self._info(x)

    def episode_metrics(self, states, torques, info) -> dict[str, float]:
        """Touchdown errors (rad, rad/s; NaN without a touchdown of m2), flight time (s)
        and peak torque (N m)."""
        err = info["touchdown_error"] or (math.nan,) * 3
        return {
            "touchdown_error_q0": abs(err[0]),
            "touchdown_error_q1": abs(err[1]),
            "touchdown_error_dq1": abs(err[2]),
            "flight_time": float(info["time"]) if info["touchdown"] else math.nan,
            "peak_torque": peak_magnitude(torques),
        }

    # ------------------------------------------------------------------
    def _view(self) -> dict:
        return {"extent": 1.9, "center": (0.1, 1.15)}

    def _frame(self) -> tuple:
        joints = chains.positions(self.params, self._x)
        text = [f"t = {self._t:5.3f} s", f"u = {self._torque:+6.1f} N m"]
        trail = [tr[2] for tr in self._trail[:: max(1, len(self._trail) // 40)]]
        return joints, self._ghost, text, trail

"""Balancing on an unactuated pivot: SpringAcrobotBalance-v0 and ThreeLinkBalance-v0.

The two examples of Grizzle, Moog & Chevallereau (IV-B and IV-C) where the
momentum conjugate to the pivot angle is not conserved: a chain of point masses
on a frictionless, unactuated pivot, every other joint driven. Both envs share
:class:`PivotBalanceEnv`; the model is :mod:`pendubot_gym.models.chains`, stepped
by its compiled kernel (:mod:`pendubot_gym.models.chain_kernel`) in
:func:`pendubot_gym.sim.rk4_integrator`.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from pendubot_gym.checks import (
    action_vector,
    check_render_mode,
    episode_steps,
    half_width,
    positive_integer,
    positive_quantity,
    reset_state,
)
from pendubot_gym.envs.common import ChainPlant, EpisodeGuard, env_limit
from pendubot_gym.envs.rendering import RenderedChain
from pendubot_gym.metrics import peak_magnitude, settling_time
from pendubot_gym.models import chain_kernel, chains
from pendubot_gym.sim import rk4_integrator

__all__ = [
    "KNEE_BENDS",
    "PivotBalanceEnv",
    "SpringAcrobotBalanceEnv",
    "ThreeLinkBalanceEnv",
    "knee_bend_reference",
]

#: A joint speed (rad/s) beyond which the episode ends as a failure (``info["diverged"]``).
MAX_SPEED = 30.0
#: Success: at the end of the episode every angle within this of ``q^e`` (rad) ...
SUCCESS_ANGLE = 0.01
#: ... and every joint speed below this (rad/s).
SUCCESS_SPEED = 0.05

#: The knee-bend reference: amplitude (rad) and period (s) of the hip output,
#: and the time (s) after which the references are set to the equilibrium.
KNEE_BENDS = {"amplitude": 0.3, "period": 5.0, "duration": 40.0}


def knee_bend_reference(
    t: float, amplitude: float = 0.3, period: float = 5.0, duration: float = 40.0
) -> np.ndarray:
    """The references of the outputs (47) during the knee bends, ``R`` (2, 4).

    Rows: ``y_1 = K p_1 + sigma`` and ``y_2 = q_2 - q_2^e``; columns: the reference
    and its first three time derivatives at time ``t`` (s). ``y_1`` is held at 0
    (balance: the zero dynamics keeps the centre of mass over the pivot), the hip
    output follows ``y_2r = amplitude sin(2 pi t / period)`` for ``t < duration``;
    afterwards both references are 0 (the paper's abrupt switch at 40 s). With
    the hip moving and the centre of mass held over the pivot, the knee
    ``q_1`` bends and stretches.
    """
    R = np.zeros((2, 4))
    if t < duration:
        w = 2.0 * math.pi / period
        s, c = math.sin(w * t), math.cos(w * t)
        R[1] = amplitude * np.array([s, w * c, -w * w * s, -(w**3) * c])
    return R


class PivotBalanceEnv(EpisodeGuard, ChainPlant, RenderedChain, gym.Env):
    """Common shell of SpringAcrobotBalance-v0 and ThreeLinkBalance-v0 (Grizzle, Moog &
    Chevallereau IV-B and IV-C); the subclasses' docstrings have the full sections.

    Subclasses set ``env_id``, ``default_params``, ``start``, the equilibrium and
    the reward/observation details.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 50}
    render_size = 400
    env_id = "PivotBalance"
    default_params = "spring_two_link"

    def __init__(
        self,
        params: chains.ChainParams | str | dict | None,
        q_e,
        start,
        start_noise: float,
        dt: float,
        substeps: int,
        torque_limit: float,
        episode_time: float,
        render_mode: str | None,
    ) -> None:
        params = chains.as_chain_params(params, default=self.default_params)
        if params.base != "pivot":
            raise ValueError(f"{self.env_id} needs a chain on a pivot, got base={params.base!r}")
        if params.n_dof > chain_kernel.MAX_DOF:
            raise ValueError(
                f"{self.env_id} simulates at most {chain_kernel.MAX_DOF} links, got params "
                f"with {params.n_links}"
            )
        positive_quantity("torque_limit", torque_limit, "N m")
        env_limit(self.env_id, params)
        half_width("start_noise", start_noise, "rad, rad/s")
        max_steps = episode_steps(dt, episode_time)
        positive_integer("substeps", substeps)
        check_render_mode(render_mode, self.metadata["render_modes"])
        if np.shape(q_e) != (params.n_links,):
            raise ValueError(
                f"{self.env_id} balances a chain of {np.shape(q_e)[0]} links, got params "
                f"with {params.n_links}"
            )
        n = params.n_links
        #: The plant's parameters, and those a model-based controller is given.
        self.params = self.nominal_params = params
        self.q_e = np.array(q_e, dtype=np.float64)
        self.start = np.array(start, dtype=np.float64)
        self.start_noise = float(start_noise)
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.torque_limit = float(torque_limit)
        self.episode_time = float(episode_time)
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.dt)}
        self._n = n
        self._max_steps = max_steps
        self.action_space = spaces.Box(-1.0, 1.0, shape=(params.n_inputs,), dtype=np.float32)
        high = np.concatenate(
            [np.full(n, 2 * np.pi), np.full(n, MAX_SPEED), self._extra_high()]
        ).astype(np.float32)
        self.observation_space = spaces.Box(-high, high, dtype=np.float32)
        self._x = np.concatenate([self.q_e, np.zeros(n)])
        self._steps = 0
        self._torque = np.zeros(params.n_inputs)
        self._renderer = None
        # The compiled RK4 of the chain kernel steps self._x in place; the bounds the
        # state is clipped to in the observation (float64, as the state).
        self._integrate = rk4_integrator(chain_kernel.state_derivative)
        self._work = np.zeros((5, 2 * n))
        self._clip_high = np.concatenate([np.full(n, 2 * np.pi), np.full(n, MAX_SPEED)])
        self._clip_low = -self._clip_high

    # --- hooks -----------------------------------------------------------
    def _extra_high(self) -> np.ndarray:
        return np.zeros(0)

    def _extra_obs(self, t: float) -> np.ndarray | None:
        """Entries appended to the observation at time ``t`` (s), or None for none."""
        return None

    def _cost(self, x: np.ndarray, t: float) -> float:
        xs, n = x.tolist(), self._n
        e = [q - r for q, r in zip(xs, self.q_e.tolist(), strict=False)]
        # d * d overflows to inf (as numpy's dot did), where d ** 2 would raise.
        return sum(d * d for d in e) + 0.01 * sum(v * v for v in xs[n:])

    def _fallen(self, x: np.ndarray) -> bool:
        return max(self._errors(x)) > np.pi

    # ---------------------------------------------------------------------
    def _errors(self, x: np.ndarray) -> list[float]:
        """``|q_i - q^e_i|`` (rad), as floats (the per-step checks run on floats)."""
        return [abs(q - r) for q, r in zip(x.tolist(), self.q_e.tolist(), strict=False)]

    def _obs(self, x: np.ndarray) -> np.ndarray:
        obs = np.minimum(np.maximum(x, self._clip_low), self._clip_high)
        extra = self._extra_obs(self._steps * self.dt)
        if extra is not None:
            obs = np.concatenate([obs, extra])
        return obs.astype(np.float32)

    def _converged(self, x: np.ndarray, errors: list[float]) -> bool:
        return max(errors) < SUCCESS_ANGLE and max(map(abs, x.tolist()[self._n :])) < SUCCESS_SPEED

    def _info(self, x: np.ndarray, failed: bool = False, diverged: bool = False) -> dict[str, Any]:
        errors = self._errors(x)
        return {
            "state": x.copy(),
            "time": self._steps * self.dt,
            "torque": self._torque.copy(),
            "error": max(errors),
            "momentum": chain_kernel.momentum(x, self.params.vector),
            "fallen": failed,
            "diverged": diverged,
            "is_success": (not failed) and self._converged(x, errors),
        }

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        x0 = reset_state(options, 2 * self._n)
        if x0 is None:
            noise = self.np_random.uniform(-self.start_noise, self.start_noise, 2 * self._n)
            x0 = self.start + noise
        self._x = np.array(x0, dtype=np.float64)  # the integrator's, stepped in place
        self._begin_episode()
        self._steps = 0
        self._torque = np.zeros(self.params.n_inputs)
        if self.render_mode == "human":
            self.render()
        return self._obs(self._x), self._info(self._x)

    def step(self, action):
        self._check_running()
        a = np.minimum(np.maximum(action_vector(action, self.params.n_inputs), -1.0), 1.0)
        self._torque = a * self.torque_limit
        x = self._x
        self._integrate(
            x, self._torque, self.params.vector, self.dt / self.substeps, self.substeps, self._work
        )
        self._steps += 1
        t = self._steps * self.dt
        n = self._n
        xs = x.tolist()
        diverged = not (all(map(math.isfinite, xs)) and max(map(abs, xs[n:])) <= MAX_SPEED)
        if diverged:
            x = np.nan_to_num(x, nan=0.0, posinf=MAX_SPEED, neginf=-MAX_SPEED)
            x[n:] = np.clip(x[n:], -MAX_SPEED, MAX_SPEED)
        self._x = x
        failed = diverged or self._fallen(x)
        reward = math.exp(-self._cost(x, t)) - 0.01 * float(a @ a) - (10.0 if failed else 0.0)
        truncated = not failed and self._steps >= self._max_steps
        self._end_episode(failed, "diverged" if diverged else "fallen")
        if self.render_mode == "human":
            self.render()
        return self._obs(x), reward, failed, truncated, self._info(x, failed, diverged)

    def episode_metrics(self, states, torques, info) -> dict[str, float]:
        """Final error (rad), peak torque (N m) and the time (s) after which every angle
        stayed within 1e-2 rad of ``q^e`` (NaN if it never settled)."""
        states = np.asarray(states)
        err = np.abs(states[:, : self._n] - self.q_e).max(axis=1)
        settle = settling_time(self.dt * np.arange(len(err)), err >= SUCCESS_ANGLE)
        return {
            "final_error": float(info["error"]),
            "settling_time": float(settle),
            "peak_torque": peak_magnitude(torques),
        }

    # ---------------------------------------------------------------------
    def _view(self) -> dict:
        return {"extent": 1.1 * sum(self.params.lengths)}

    def _frame(self) -> tuple:
        p = self.params
        joints = np.vstack([[0.0, 0.0], chains.positions(p, self._x)])
        target = np.vstack([[0.0, 0.0], chains.positions(p, self.q_e)])
        torques = " ".join(f"{u:+6.1f}" for u in self._torque)
        text = [f"t = {self._steps * self.dt:5.2f} s", f"u = {torques} N m"]
        return joints, target, text, ()


class SpringAcrobotBalanceEnv(PivotBalanceEnv):
    """Stabilise a two-link arm on a pivot, held by a spring, at a bent equilibrium (IV-B).

    ## Description

    Grizzle, Moog & Chevallereau's IV-B: two point masses on massless links in a
    *horizontal* plane (no gravity), the pivot free and unactuated, a linear
    torsional spring ``Ks`` (rest angle 0) between link 1 and the world, a motor
    at the elbow. The model is their modified Spong normal form (38)-(39), with
    the parameters of B.3 (preset ``"spring_two_link"``: ``Ks = 5`` N m/rad,
    ``L = (0.5, 0.75)`` m, ``m = (7, 7)`` kg). Without the spring the angular
    momentum ``sigma`` (9) about the pivot would be conserved and no smooth
    feedback could stabilise an equilibrium. The task is to bring the arm to rest
    at the equilibrium of B.3, ``q^e = (0, -pi/4)``. ``q_0`` is link 1's angle from
    the spring's rest direction, ``q_1`` the elbow angle.
    ``pendubot_gym.reference_policy(env)`` is the paper's controller: the output
    (40)-(41) linearised and stabilised by (44), with the Lie derivatives (42)-(43)
    derived again (the printed ones are wrong: docs/ERRATA.md).

    ## Action Space

    A float32 ``ndarray`` of shape ``(1,)``, clipped to [-1, 1]; a non-finite action
    is a ValueError.

    | Num | Action                                        | Min | Max |
    |-----|-----------------------------------------------|-----|-----|
    | 0   | elbow torque u / torque_limit (dimensionless) | -1  | 1   |

    ``torque_limit`` defaults to 10 N m; ``info["torque"]`` is the applied torque
    (N m).

    ## Observation Space

    A float32 ``ndarray`` of shape ``(4,)``, the state, angles not wrapped (the
    spring is not periodic), clipped to the bounds:

    | Num | Observation                                    | Min   | Max  |
    |-----|------------------------------------------------|-------|------|
    | 0   | q_0, link 1 from the spring's rest angle (rad) | -2 pi | 2 pi |
    | 1   | q_1, elbow: link 2 relative to link 1 (rad)    | -2 pi | 2 pi |
    | 2   | dq_0 (rad/s)                                   | -30   | 30   |
    | 3   | dq_1 (rad/s)                                   | -30   | 30   |

    ## Rewards

    ``r = exp(-(|q - q^e|^2 + 0.01 |dq|^2)) - 0.01 |a|^2`` per step, of the true
    state and the clipped action ``a``, in (-0.01, 1]; -10 more on a failure
    (below).

    ## Starting State

    The paper's ``(pi/4, pi/4, 0, 0)`` (B.3) plus uniform noise of +-``start_noise``
    (default 0.05, rad and rad/s) on every entry from the env's ``np_random``;
    ``reset(options={"state": x0})`` starts from exactly ``x0`` (4,).

    ## Episode End

    The episode ends if one of the following occurs:

    1. Termination (failure, ``info["fallen"] = True``): an angle leaves
       ``q^e +- pi``, or a speed exceeds 30 rad/s or the state is no longer finite
       (then also ``info["diverged"] = True``; the state is clamped to a finite
       one).
    2. Truncation after ``episode_time`` (default 40 s, at any ``dt``; the zero
       dynamics (23) of the paper's controller, ``dp_1 = -K p_1 / d_00``, converges
       at about K / d_00(q^e) = 0.36 /s with K = 4).

    After a termination a further ``step`` is a RuntimeError that says to call
    ``reset()``; after a truncation the simulation may be stepped on (every further
    step reports ``truncated`` again). The same rule holds in every env of the package.
    The speed bound of 30 rad/s is the pivots' (the swing-up's is 200 rad/s, the
    throw's and the flip's 100 rad/s).

    ``info["is_success"]``: not failed and, at that step, every angle within
    0.01 rad of ``q^e`` and every speed below 0.05 rad/s. ``info`` also holds
    ``state``, ``time`` (s), ``torque``, ``error`` (max angle error, rad),
    ``momentum`` (sigma about the pivot, kg m^2/s), ``fallen`` and ``diverged``.

    ## Arguments

    ```python
    gym.make("SpringAcrobotBalance-v0", params="spring_two_link", dt=0.01, substeps=2,
             torque_limit=10.0, start_noise=0.05, episode_time=40.0, render_mode=None)
    ```

    - ``params``: a preset name, a :class:`~pendubot_gym.models.chains.ChainParams`
      or a dict of overrides on ``"spring_two_link"``; a chain on a pivot, else
      ValueError. Its ``torque_limit`` field must stay unset (inf, as in the
      presets): the limit is the ``torque_limit`` kwarg, and a limit in the
      parameters is a ValueError rather than silently ignored.
    - ``dt``: control period (s), the torque held over it, positive, finite and at
      most ``episode_time``; ``substeps``: RK4 steps per period (a positive integer:
      an int or a whole float, not a bool).
    - ``torque_limit``: N m, positive and finite; the default leaves headroom above
      what the paper's controller needs (docs/cyclic.md gives its torques).
    - ``start_noise``: half-width of the start noise (rad and rad/s), a finite
      number >= 0 (numpy floats too; not a bool) with a finite width.
    - ``episode_time``: the episode's length (s) at any ``dt``, positive and finite.
    - ``render_mode``: None, ``"rgb_array"`` or ``"human"``.

    Every kwarg is checked at ``gym.make``: a bad value is a ValueError that names it.

    ## Version History

    * v0: first release

    ## References

    - Grizzle, J. W., Moog, C. H., and Chevallereau, C. (2005). Nonlinear Control of
      Mechanical Systems with an Unactuated Cyclic Variable. IEEE Transactions on
      Automatic Control, 50(5), 559-576. Section IV-B.
    """

    env_id = "SpringAcrobotBalance-v0"
    default_params = "spring_two_link"

    def __init__(
        self,
        params: chains.ChainParams | str | dict | None = None,
        dt: float = 0.01,
        substeps: int = 2,
        torque_limit: float = 10.0,
        start_noise: float = 0.05,
        episode_time: float = 40.0,
        render_mode: str | None = None,
    ) -> None:
        super().__init__(
            params,
            q_e=chains.SPRING_TWO_LINK_EQUILIBRIUM,
            start=(np.pi / 4, np.pi / 4, 0.0, 0.0),
            start_noise=start_noise,
            dt=dt,
            substeps=substeps,
            torque_limit=torque_limit,
            episode_time=episode_time,
            render_mode=render_mode,
        )


class ThreeLinkBalanceEnv(PivotBalanceEnv):
    """Balance a three-link body on an unactuated pivot, or do knee bends on it (IV-C).

    ## Description

    Grizzle, Moog & Chevallereau's IV-C: three point masses on massless links
    (Table I, roughly the biped RABBIT with its legs together: shank, thigh,
    torso; preset ``"three_link"``: ``L = (0.4, 0.4, 0.3)`` m,
    ``m = (6.4, 13.6, 12.0)`` kg), standing on a frictionless pivot in a vertical
    plane (g = 9.81 m/s^2); knee (``q_1``) and hip (``q_2``) are driven, the pivot
    (``q_0``, link 1 from the horizontal) is not. The model is their modified Spong
    normal form (45)-(46). The upright equilibrium of C.2,
    ``q^e = (pi/3, 1.4522, -1.4522)`` (computed from the parameters), has the
    centre of mass over the pivot (dV/dq_0 = 0) and the torso at pi/3.

    ``task="balance"``: bring the body to rest at ``q^e``.
    ``task="knee_bends"``: for the first 40 s follow the hip reference
    ``q_2 = q_2^e + 0.3 sin(2 pi t / 5)`` while balancing (the knee follows),
    as the paper's first forty seconds do (C.3), then hold ``q^e`` (the references
    switch abruptly at 40 s); see :func:`knee_bend_reference`.
    ``pendubot_gym.reference_policy(env)`` is the paper's controller: the outputs
    (47) with the dynamic extension (48), tracked by (51).

    ## Action Space

    A float32 ``ndarray`` of shape ``(2,)``, clipped to [-1, 1]; a non-finite action
    is a ValueError.

    | Num | Action                                         | Min | Max |
    |-----|------------------------------------------------|-----|-----|
    | 0   | knee torque u_1 / torque_limit (dimensionless) | -1  | 1   |
    | 1   | hip torque u_2 / torque_limit (dimensionless)  | -1  | 1   |

    ``torque_limit`` defaults to 250 N m per joint; ``info["torque"]`` is the
    applied torque (2,) (N m).

    ## Observation Space

    A float32 ``ndarray`` of shape ``(8,)``, the same for both tasks: the state
    (angles not wrapped) and the hip reference, clipped to the bounds:

    | Num | Observation                                   | Min      | Max     |
    |-----|-----------------------------------------------|----------|---------|
    | 0   | q_0, link 1 (shank) from the horizontal (rad) | -2 pi    | 2 pi    |
    | 1   | q_1, knee: link 2 relative to link 1 (rad)    | -2 pi    | 2 pi    |
    | 2   | q_2, hip: link 3 relative to link 2 (rad)     | -2 pi    | 2 pi    |
    | 3   | dq_0 (rad/s)                                  | -30      | 30      |
    | 4   | dq_1 (rad/s)                                  | -30      | 30      |
    | 5   | dq_2 (rad/s)                                  | -30      | 30      |
    | 6   | r = q_2r - q_2^e, the hip reference (rad)     | -0.3     | 0.3     |
    | 7   | dr, its rate (rad/s)                          | -0.12 pi | 0.12 pi |

    ``r`` and ``dr`` are 0 in ``"balance"`` and after 40 s of ``"knee_bends"``.

    ## Rewards

    ``reward = exp(-c) - 0.01 |a|^2`` per step (in (-0.02, 1]), -10 more on a failure,
    with ``c = |q - q^e|^2 + 0.01 |dq|^2`` (balance and the hold phase) or, during
    the bends, ``c = (q_2 - q_2^e - r)^2 + (x_c / 0.1 m)^2 + 0.01 |dq|^2`` with
    ``x_c`` the horizontal offset of the centre of mass from the pivot (m); of the
    true state and the clipped action ``a``.

    ## Starting State

    The paper's ``(1.1, 1.42, -1.80, 0, 0, 0)`` (C.3) plus uniform noise of
    +-``start_noise`` (default 0.02, rad and rad/s) on every entry from the env's
    ``np_random``; ``reset(options={"state": x0})`` starts from exactly ``x0`` (6,).

    ## Episode End

    The episode ends if one of the following occurs:

    1. Termination (failure, ``info["fallen"] = True``): the body falls (its centre
       of mass below the pivot, or link 1 below the horizontal: q_0 outside
       (0, pi)), or a speed exceeds 30 rad/s or the state is no longer finite (then
       also ``info["diverged"] = True``).
    2. Truncation after ``episode_time`` (default 40 s for ``"balance"``, 80 s for
       ``"knee_bends"``), at any ``dt``.

    After a termination a further ``step`` is a RuntimeError that says to call
    ``reset()``; after a truncation the simulation may be stepped on (every further
    step reports ``truncated`` again). The same rule holds in every env of the package.
    The speed bound of 30 rad/s is the pivots' (the swing-up's is 200 rad/s, the
    throw's and the flip's 100 rad/s).

    ``info["is_success"]`` as in SpringAcrobotBalance-v0: not failed and, at that
    step, every angle within 0.01 rad of ``q^e`` and every speed below 0.05 rad/s.
    ``info`` has the same keys as there plus ``reference`` (``r``, rad).

    ## Arguments

    ```python
    gym.make("ThreeLinkBalance-v0", task="balance", params="three_link", dt=0.01,
             substeps=2, torque_limit=250.0, start_noise=0.02, episode_time=None,
             render_mode=None)
    ```

    - ``task``: ``"balance"`` or ``"knee_bends"``.
    - ``params``: a preset name, a :class:`~pendubot_gym.models.chains.ChainParams`
      or a dict of overrides on ``"three_link"``; a three-link chain on a pivot,
      else ValueError; its ``torque_limit`` field unset (inf), as in
      SpringAcrobotBalance-v0.
    - ``torque_limit``: N m per joint, positive and finite; the default leaves room
      for the large transients of the paper's controller from the noisy starts
      (docs/cyclic.md gives its torques).
    - ``episode_time``: None for the task's default, else as in
      SpringAcrobotBalance-v0.
    - ``dt``, ``substeps``, ``start_noise``, ``render_mode``: as in
      SpringAcrobotBalance-v0.

    ## Version History

    * v0: first release

    ## References

    - Grizzle, J. W., Moog, C. H., and Chevallereau, C. (2005). Nonlinear Control of
      Mechanical Systems with an Unactuated Cyclic Variable. IEEE Transactions on
      Automatic Control, 50(5), 559-576. Section IV-C.
    - Chevallereau, C., Abba, G., Aoustin, Y., Plestan, F., Westervelt, E. R.,
      Canudas-de-Wit, C., and Grizzle, J. W. (2003). RABBIT: A Testbed for Advanced
      Control Theory. IEEE Control Systems Magazine, 23(5), 57-79 (the robot Table I
      approximates).
    """

    env_id = "ThreeLinkBalance-v0"
    default_params = "three_link"
    TASKS = ("balance", "knee_bends")
    #: Fall: the centre of mass below this height above the pivot (m).
    FALL_HEIGHT = 0.0

    def __init__(
        self,
        task: str = "balance",
        params: chains.ChainParams | str | dict | None = None,
        dt: float = 0.01,
        substeps: int = 2,
        torque_limit: float = 250.0,
        start_noise: float = 0.02,
        episode_time: float | None = None,
        render_mode: str | None = None,
    ) -> None:
        if not (isinstance(task, str) and task in self.TASKS):
            raise ValueError(f"task must be one of {self.TASKS}, got {task!r}")
        self.task = task
        p = chains.as_chain_params(params, default=self.default_params)
        if p.n_links != 3:
            raise ValueError(f"ThreeLinkBalance-v0 needs three links, got {p.n_links}")
        if p.base != "pivot":
            raise ValueError(f"{self.env_id} needs a chain on a pivot, got base={p.base!r}")
        q_e, _ = chains.three_link_equilibrium(p)
        self._reference_memo: tuple[float, np.ndarray] = (math.nan, np.zeros((2, 4)))
        if episode_time is None:
            episode_time = 40.0 if task == "balance" else 80.0
        super().__init__(
            p,
            q_e=q_e,
            start=(1.1, 1.42, -1.80, 0.0, 0.0, 0.0),
            start_noise=start_noise,
            dt=dt,
            substeps=substeps,
            torque_limit=torque_limit,
            episode_time=episode_time,
            render_mode=render_mode,
        )

    def reference(self, t: float) -> np.ndarray:
        """The output references ``R`` (2, 4) at time ``t`` (s), zero for ``"balance"``."""
        if self.task == "balance":
            return np.zeros((2, 4))
        return knee_bend_reference(t, **KNEE_BENDS)

    def _extra_high(self) -> np.ndarray:
        a, w = KNEE_BENDS["amplitude"], 2 * np.pi / KNEE_BENDS["period"]
        return np.array([a, a * w])

    def _reference_now(self, t: float) -> np.ndarray:
        """:meth:`reference` at ``t``, computed once per step (read-only use)."""
        if self._reference_memo[0] != t:
            self._reference_memo = (t, self.reference(t))
        return self._reference_memo[1]

    def _extra_obs(self, t: float) -> np.ndarray:
        return self._reference_now(t)[1, :2]

    def _cost(self, x: np.ndarray, t: float) -> float:
        if self.task == "balance":
            return super()._cost(x, t)
        R = self._reference_now(t)
        if not R.any():
            return super()._cost(x, t)
        xc = chain_kernel.center_of_mass(x, self.params.vector)[0]
        e2 = x[2] - self.q_e[2] - R[1, 0]
        return float(e2 * e2 + (xc / 0.1) ** 2 + 0.01 * x[3:] @ x[3:])

    def _fallen(self, x: np.ndarray) -> bool:
        height = chain_kernel.center_of_mass(x, self.params.vector)[1]
        return bool(height < self.FALL_HEIGHT or not 0.0 < x[0] < np.pi)

    def _info(self, x: np.ndarray, failed: bool = False, diverged: bool = False) -> dict[str, Any]:
        info = super()._info(x, failed, diverged)
        info["reference"] = float(self._reference_now(self._steps * self.dt)[1, 0])
        return info

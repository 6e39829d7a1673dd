"""PendubotThrow-v0: throw a ball with the Pendubot (Shoji, Sekiguchi & Sampei)."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from pendubot_gym.checks import (
    check_render_mode,
    episode_steps,
    finite_number,
    positive_integer,
    positive_quantity,
    reset_state,
)
from pendubot_gym.envs.common import EpisodeGuard
from pendubot_gym.envs.hardware import TorqueActuator, make_sensor
from pendubot_gym.envs.rendering import RenderedChain
from pendubot_gym.metrics import peak_magnitude
from pendubot_gym.models import pendubot as pb
from pendubot_gym.sim import Simulator, ballistic_flight

__all__ = ["PendubotThrowEnv"]

#: The paper's initial state (explosive case), x0 = (theta1, theta2, dtheta1, dtheta2).
PAPER_X0 = (-0.59, -1.57, 0.0, 0.0)
#: Joint speed (rad/s) beyond which the arm is taken to have escaped (finite escape time).
ESCAPE_SPEED = 100.0
#: Observation bound of both joint velocities (rad/s).
VELOCITY_BOUND = ESCAPE_SPEED
#: A throw succeeds if the ball lands (or peaks) beyond this many arm lengths (l1 + l2).
SUCCESS_REACH = 1.0


class PendubotThrowEnv(EpisodeGuard, RenderedChain, gym.Env):
    """Throw a ball as far (or as high) as possible by the unstable zero dynamics of the Pendubot.

    ## Description

    The Pendubot of Shoji, Sekiguchi & Sampei (Table I: preset ``"shoji"``) holds a
    0.05 kg ball at the tip of link 2; the model is their eqs. (1)-(15), with the
    ball's mass in the parameters p1..p5 of (7)-(11). Their controller holds the elbow
    at ``theta2d`` by output zeroing of ``y = theta2 - theta2d`` (16) and lets the
    zero dynamics of joint 1, (31)-(32), explosively unstable (Theorem 1), accelerate
    the arm; the ball is released when the tip first enters the first quadrant while
    turning counter-clockwise about joint 1 (Section II). At release the arm loses
    the ball's mass (the model switches to the parameters without it) and the ball
    flies ballistically from the tip's position and velocity until it lands on the
    floor at ``floor_y`` (default ``-(l1 + l2)``, the lowest point the hanging arm
    reaches; coordinates relative to joint 1, y up). The landing is computed in
    closed form, so the episode ends at the release. Angles as in Block & Spong:
    q1 = theta1 from the horizontal, q2 = theta2 relative to link 1.
    ``pendubot_gym.reference_policy(env)`` is the paper's output-zeroing controller,
    the preliminary feedback (19) with the PD (28).

    ## Action Space

    A float32 ``ndarray`` of shape ``(1,)`` with ``release="paper"`` (row 0 only),
    of shape ``(2,)`` with ``release="agent"``:

    | Num | Action                                                  | Min | Max |
    |-----|---------------------------------------------------------|-----|-----|
    | 0   | shoulder torque u / torque_limit (dimensionless)        | -1  | 1   |
    | 1   | release command (``release="agent"`` only; > 0 lets go) | -1  | 1   |

    The torque entry is clipped to [-1, 1]; a non-finite action is a ValueError.
    With ``release="agent"`` the ball is let go at the first step whose release
    command is > 0, from the state at the start of that step (that step does not
    integrate the arm). ``info["torque"]`` is the applied torque (N m),
    ``info["torque_command"]`` the command.

    ## Observation Space

    A float32 ``ndarray`` of shape ``(7,)``:

    | Num | Observation                                    | Min  | Max |
    |-----|------------------------------------------------|------|-----|
    | 0   | cos q1                                         | -1   | 1   |
    | 1   | sin q1                                         | -1   | 1   |
    | 2   | cos q2                                         | -1   | 1   |
    | 3   | sin q2                                         | -1   | 1   |
    | 4   | dq1 (rad/s)                                    | -100 | 100 |
    | 5   | dq2 (rad/s)                                    | -100 | 100 |
    | 6   | held: 1 while the ball is in the hand, 0 after | 0    | 1   |

    The velocities are clipped to +-100 rad/s, the speed at which the episode ends
    (below). The true state ``(q1, q2, dq1, dq2)`` is ``info["state"]``.

    ## Rewards

    0 per step; at the release the objective: ``objective="distance"`` the signed
    horizontal landing distance from joint 1 along +x (m), ``"height"`` the apex
    height of the ball above joint 1 (m; the release height if the ball leaves
    downwards). No shaping term; 0 on divergence.

    ## Starting State

    The paper's explosive case, ``x0 = (theta1, theta2, dtheta1, dtheta2) =
    (-0.59, -1.57, 0, 0)`` (Section V-A), plus uniform noise of +-0.01 rad and
    +-0.01 rad/s from the env's ``np_random``; ``reset(options={"state": x0})``
    starts exactly there (any other reset option is a ValueError).

    ## Episode End

    The episode ends if one of the following occurs:

    1. Termination at the release; ``info`` then holds ``release_time``,
       ``release_position``, ``release_velocity``, ``landing_point``,
       ``flight_time``, ``apex_height`` and ``objective``. (On a plant made longer by
       ``set_plant``, an agent can let go below ``floor_y``: the ball then lands where
       it is, flight time 0.)
    2. Termination when a joint speed passes 100 rad/s (or the state is no longer
       finite) with the ball still held: the finite escape of the zero dynamics,
       ``info["diverged"] = True``, reward 0, finite observation. Under the torque
       limit the saturated arm can also spin up past the speed bound, which ends
       the episode the same way.
    3. Truncation after ``episode_time`` (default 3 s) at any ``dt``
       (``max_episode_steps`` of ``gym.make`` can only shorten it).

    After a termination a further ``step`` is a RuntimeError that says to call
    ``reset()``; after a truncation the simulation may be stepped on (every further
    step reports ``truncated`` again). The same rule holds in every env of the package.
    The speed bound of 100 rad/s is this env's (the swing-up's is 200 rad/s, the
    pivots' 30 rad/s).

    ``info["is_success"]``: released, and the objective beyond ``l1 + l2`` (0.5 m for
    ``"shoji"``). ``info`` after every reset and step also holds ``state``,
    ``time`` (s), ``torque``, ``torque_command``, ``held`` and ``diverged``.

    ## Arguments

    ```python
    gym.make("PendubotThrow-v0", params="shoji", release="paper", objective="distance",
             theta2d=-pi/2, torque_limit=20.0, dt=0.001, substeps=1, floor_y=None,
             render_mode=None, episode_time=3.0, sensor="ideal", torque_delay=0,
             torque_noise=0.0)
    ```

    - ``params``: a preset name, a :class:`~pendubot_gym.models.PendubotParams` or
      a dict of overrides on ``"shoji"``; it needs physical parameters with a ball
      (``mb > 0``), else ValueError.
    - ``release``: ``"paper"`` (the rule of Section II) or ``"agent"`` (action 1).
    - ``objective``: ``"distance"`` or ``"height"``.
    - ``theta2d``: a finite elbow angle (rad, a number, not a bool), the paper's
      -pi/2 (Section V). The env does not use it, and the release rule does not
      depend on it: it is the set-point of the output (16) that
      ``reference_policy(env)`` holds.
    - ``torque_limit``: a positive finite number of N m; ``None`` keeps the
      preset's (20 N m for ``"shoji"``), which must then be finite. The paper gives
      none.
    - ``dt``: control period (s), the torque held over it, positive, finite and at
      most ``episode_time``; ``substeps``: RK4 steps per period, a positive integer
      (an int or a whole float; 2.7 or ``"3"`` is a ValueError).
    - ``floor_y``: None (``-(l1 + l2)``) or the finite height of the floor (m,
      relative to joint 1) below every point the ball can leave from: at most 0
      with ``release="paper"`` (the release is in the first quadrant), at most
      ``-(l1 + l2)`` with ``release="agent"``.
    - ``episode_time``: the episode's length (s) at any ``dt``, positive and finite.
    - ``sensor``, ``torque_delay``, ``torque_noise``: as in PendubotSwingUp-v0
      (encoders, dead time, torque noise); joint friction through ``params``.
    - ``render_mode``: None, ``"rgb_array"`` or ``"human"``.

    Every kwarg is checked at ``gym.make``: a bad value is a ValueError that names it.

    ## Version History

    * v0: first release

    ## References

    - Shoji, T., Sekiguchi, K., and Sampei, M. Throwing Motion Control of the
      Pendubot and Instability Analysis of the Zero Dynamics. Department of
      Mechanical and Control Engineering, Tokyo Institute of Technology (the
      project's copy of the paper names no venue or year; it cites work up to 2010).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 50}
    render_size = 400

    def __init__(
        self,
        params=None,
        release: str = "paper",
        objective: str = "distance",
        theta2d: float = -math.pi / 2,
        torque_limit: float | None = 20.0,
        dt: float = 0.001,
        substeps: int = 1,
        floor_y: float | None = None,
        render_mode: str | None = None,
        episode_time: float = 3.0,
        sensor: str = "ideal",
        torque_delay: int = 0,
        torque_noise: float = 0.0,
    ) -> None:
        params = pb.as_params(params, default="shoji")
        if params.physical is None or params.physical.mb <= 0:
            raise ValueError("PendubotThrow-v0 needs physical parameters with a ball (mb > 0)")
        if torque_limit is not None:
            positive_quantity("torque_limit", torque_limit, "N m")
            params = params.with_limit(float(torque_limit))
        if not math.isfinite(params.torque_limit):
            raise ValueError(
                "torque_limit must be a positive finite number of N m: give torque_limit= "
                f"or params with a finite limit, got {params.torque_limit!r}"
            )
        if not (isinstance(release, str) and release in ("paper", "agent")):
            raise ValueError(f'release must be "paper" or "agent", got {release!r}')
        if not (isinstance(objective, str) and objective in ("distance", "height")):
            raise ValueError(f'objective must be "distance" or "height", got {objective!r}')
        max_steps = episode_steps(dt, episode_time)
        positive_integer("substeps", substeps)
        finite_number("theta2d", theta2d, "rad")
        # The ball leaves from the tip: in the first quadrant (y > 0) under the paper's
        # rule, anywhere the tip reaches (y >= -(l1 + l2)) when the agent lets go.
        highest = 0.0 if release == "paper" else -(params.l1 + params.l2)
        if floor_y is not None and not (finite_number("floor_y", floor_y, "m") <= highest):
            raise ValueError(
                f"floor_y must be a finite height (m) at most {highest:g} with "
                f"release={release!r} (below every point the ball can leave from), "
                f"got {floor_y!r}"
            )
        check_render_mode(render_mode, self.metadata["render_modes"])
        self.params = params
        self.nominal_params = params
        self.params_released = (
            params.physical.without_ball()
            .to_params(name=params.name, units=params.units)
            .with_limit(params.torque_limit)
        )
        self._nominal_released = self.params_released
        self.release_mode, self.objective = release, objective
        self.theta2d = float(theta2d)
        self.torque_limit = float(params.torque_limit)
        self.dt = float(dt)
        self.floor_y = -(params.l1 + params.l2) if floor_y is None else float(floor_y)
        self.episode_time = float(episode_time)
        self._max_steps = max_steps
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.dt)}
        high = np.array([1, 1, 1, 1, VELOCITY_BOUND, VELOCITY_BOUND, 1], dtype=np.float32)
        self.observation_space = spaces.Box(-high, high, dtype=np.float32)
        self.observation_space.low[6] = 0.0
        n_act = 1 if release == "paper" else 2
        self.action_space = spaces.Box(-1.0, 1.0, shape=(n_act,), dtype=np.float32)
        self._sim = Simulator(
            pb.state_derivative, params.vector, self.dt, int(substeps), np.zeros(4)
        )
        self._held = True
        self._steps = 0
        self._torque = self._command = 0.0
        self._result: dict[str, Any] = {}
        self._renderer = None
        self._ball = None
        self.sensor = make_sensor(sensor, self.dt)
        self.actuator = TorqueActuator(self.torque_limit, torque_delay, torque_noise, max_steps)

    # ------------------------------------------------------------------
    def _obs(self, measured: np.ndarray | None = None) -> np.ndarray:
        """Observation of the measured state (default: the true one)."""
        x = self._sim.x if measured is None else measured
        q1, q2, dq1, dq2 = (float(v) for v in x)
        v = VELOCITY_BOUND
        return np.array(
            [
                math.cos(q1),
                math.sin(q1),
                math.cos(q2),
                math.sin(q2),
                min(max(dq1, -v), v),
                min(max(dq2, -v), v),
                float(self._held),
            ],
            dtype=np.float32,
        )

    def _info(self, diverged: bool = False) -> dict[str, Any]:
        info = {
            "state": self._sim.x.copy(),
            "time": self._steps * self.dt,
            "torque": self._torque,
            "torque_command": self._command,
            "held": self._held,
            "diverged": diverged,
        }
        info.update(self._result)
        return info

    def _paper_rule(self, x: np.ndarray) -> bool:
        """The tip is in the first quadrant and turns counter-clockwise about joint 1."""
        pos = pb.tip_position(self.params, x[:2])
        vel = pb.tip_velocity(self.params, x)
        return bool(pos[0] > 0 and pos[1] > 0 and pos[0] * vel[1] - pos[1] * vel[0] > 0)

    def _release(self, x: np.ndarray) -> float:
        pos = pb.tip_position(self.params, x[:2])
        vel = pb.tip_velocity(self.params, x)
        if pos[1] < self.floor_y:
            # Only on a plant perturbed longer than the floor allows (set_plant): the
            # ball leaves from under the floor and lands where it is.
            y = float(pos[1])
            flight = {"flight_time": 0.0, "landing_x": float(pos[0]), "apex_y": y}
        else:
            flight = ballistic_flight(pos, vel, self.params.g, self.floor_y)
        self._held = False
        self._sim.p[:] = self.params_released.vector
        value = flight["landing_x"] if self.objective == "distance" else flight["apex_y"]
        self._result = {
            "release_time": self._steps * self.dt,
            "release_position": pos.copy(),
            "release_velocity": vel.copy(),
            "landing_point": np.array([flight["landing_x"], self.floor_y]),
            "flight_time": flight["flight_time"],
            "apex_height": flight["apex_y"],
            "objective": value,
            "is_success": bool(value > SUCCESS_REACH * (self.params.l1 + self.params.l2)),
        }
        self._ball = (pos, vel, flight)
        return value

    # ------------------------------------------------------------------
    def set_plant(self, mass: float = 1.0, length: float = 1.0, friction=(0.0, 0.0)) -> None:
        """Simulate a perturbed arm (and ball) from now on: the nominal ones with masses and
        lengths scaled and friction ``(b, fc)`` added on both joints; see
        :meth:`PendubotSwingUpEnv.set_plant`. ``nominal_params`` does not change."""
        self.params = pb.scaled(self.nominal_params, mass, length, friction)
        self.params_released = pb.scaled(self._nominal_released, mass, length, friction)
        self._sim.p[:] = (self.params if self._held else self.params_released).vector

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        x0 = reset_state(options, 4)
        if x0 is None:
            x0 = np.array(PAPER_X0) + self.np_random.uniform(-0.01, 0.01, size=4)
        self._sim.p[:] = self.params.vector
        self._sim.set_state(x0)
        self._held, self._steps, self._torque, self._command = True, 0, 0.0, 0.0
        self._begin_episode()
        self.actuator.reset()
        self._measured = np.concatenate(self.sensor.reset(self._sim.x))
        self._result = {"is_success": False}
        self._ball = None
        return self._obs(self._measured), self._info()

    def step(self, action):
        self._check_running()
        try:
            a = np.asarray(action, dtype=np.float64).reshape(self.action_space.shape)
        except (TypeError, ValueError):
            raise ValueError(
                f"action must have shape {self.action_space.shape}, got {action!r}"
            ) from None
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite, got {action!r}")
        self._command = float(np.clip(a[0], -1.0, 1.0)) * self.torque_limit
        self._torque = self.actuator.apply(self._command, self.np_random)
        x = self._sim.x
        reward, terminated = 0.0, False
        if self.release_mode == "agent" and a[1] > 0:
            reward, terminated = self._release(x), True
        else:
            self._sim.step(self._torque)
            self._steps += 1
            x = self._sim.x
            if not (np.all(np.isfinite(x)) and np.abs(x[2:]).max() <= ESCAPE_SPEED):
                x[:] = np.nan_to_num(x, nan=0.0, posinf=ESCAPE_SPEED, neginf=-ESCAPE_SPEED)
                np.clip(x[2:], -ESCAPE_SPEED, ESCAPE_SPEED, out=x[2:])
                self._end_episode(True, "diverged")
                return self._obs(), 0.0, True, False, self._info(diverged=True)
            if self.release_mode == "paper" and self._paper_rule(x):
                reward, terminated = self._release(x), True
        if self.render_mode == "human":
            self.render()
        truncated = not terminated and self._steps >= self._max_steps
        if not terminated:
            self._measured = np.concatenate(self.sensor.measure(self._sim.x))
        self._end_episode(terminated, "the ball was released")
        return self._obs(self._measured), float(reward), terminated, truncated, self._info()

    def episode_metrics(self, states, torques, info) -> dict[str, float]:
        """Throw figures of one episode (NaN when the ball was never released)."""
        released = "release_time" in info
        nan = math.nan
        return {
            "objective": info.get("objective", nan) if released else nan,
            "landing_x": float(info["landing_point"][0]) if released else nan,
            "apex_height": info.get("apex_height", nan) if released else nan,
            "release_time": info.get("release_time", nan) if released else nan,
            "release_speed": float(np.linalg.norm(info["release_velocity"])) if released else nan,
            "max_abs_torque": peak_magnitude(torques),
            "diverged": float(info.get("diverged", False)),
        }

    # ------------------------------------------------------------------
    def _view(self) -> dict:
        return {"extent": 4.0 * (self.params.l1 + self.params.l2)}

    def _frame(self) -> tuple:
        p, x = self.params, self._sim.x
        joints = [(0.0, 0.0), pb.elbow_position(p, x[:2]), pb.tip_position(p, x[:2])]
        balls = [joints[-1]] if self._held else []
        if self._ball is not None:
            pos, vel, flight = self._ball
            ts = np.linspace(0.0, flight["flight_time"], 30)
            balls = [(pos[0] + vel[0] * t, pos[1] + vel[1] * t - 0.5 * p.g * t * t) for t in ts]
        text = [f"t = {self._steps * self.dt:5.3f} s", f"u = {self._torque:+6.2f} N m"]
        return joints, None, text, balls

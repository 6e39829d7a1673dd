"""PendubotSwingUp-v0: swing the Pendubot up from hanging and balance it."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from pendubot_gym.checks import (
    check_render_mode,
    episode_steps,
    positive_integer,
    positive_quantity,
    reset_state,
)
from pendubot_gym.envs.common import EpisodeGuard
from pendubot_gym.envs.hardware import IdealSensor, TorqueActuator, make_sensor
from pendubot_gym.envs.rendering import RenderedChain
from pendubot_gym.metrics import swingup_metrics
from pendubot_gym.models import pendubot as pb
from pendubot_gym.sim import Simulator

__all__ = [
    "EnergyGap",
    "HANGING_STATE",
    "PendubotSwingUpEnv",
    "require_swingup",
    "resolve_target",
]

#: Observation bounds of the joint velocities (rad/s); the true state is never clipped.
VELOCITY_BOUNDS = (8.0 * np.pi, 16.0 * np.pi)
#: A joint speed (rad/s) beyond which the episode ends with ``info["diverged"]``.
DIVERGENCE_SPEED = 200.0
#: Balancing region (Block & Spong catch region plus a speed bound).
REGION_Q1, REGION_Q2, REGION_DQ = 0.1, 0.2, 1.0
#: The hanging rest (q1, q2, dq1, dq2): the env's start (before its noise).
HANGING_STATE = (-np.pi / 2, 0.0, 0.0, 0.0)
#: Time (s) the state must stay in the region at the end for success.
SUCCESS_HOLD = 2.0


class EnergyGap:
    """``|E(x) - E*| / (E* - E_0)``: a state's total-energy gap to the target's, in
    units of the swing-up's (``E`` in the model ``params``, J; ``E*`` of
    ``target_state``, ``E_0`` of :data:`HANGING_STATE`): 1 hanging at rest, 0 at the
    target's energy."""

    def __init__(self, params, target_state) -> None:
        self.params = params
        self.target = float(pb.total_energy(params, np.asarray(target_state, np.float64)))
        self.span = self.target - float(pb.total_energy(params, np.array(HANGING_STATE)))

    def __call__(self, x) -> float:
        e = float(pb.total_energy(self.params, np.asarray(x, dtype=np.float64)))
        return abs(e - self.target) / self.span


def resolve_target(target: str | float) -> float:
    """The q1 (rad) of a target: ``"top"`` (pi/2), ``"mid"`` (-pi/2) or a number."""
    if isinstance(target, str):
        if target == "top":
            return np.pi / 2
        if target == "mid":
            return -np.pi / 2
        raise ValueError(f'target must be "top", "mid" or a q1 in rad, got {target!r}')
    if isinstance(target, bool) or not isinstance(target, (int, float, np.floating, np.integer)):
        raise ValueError(f'target must be "top", "mid" or a q1 in rad, got {target!r}')
    if not math.isfinite(target):
        raise ValueError(f"target q1 must be finite, got {target!r}")
    return float(target)


def require_swingup(env: gym.Env, what: str) -> PendubotSwingUpEnv:
    """``env.unwrapped`` if it is a ``PendubotSwingUp-v0`` env, else a ValueError saying
    that ``what`` (a wrapper or an option) is defined for that env only."""
    base = env.unwrapped
    if not isinstance(base, PendubotSwingUpEnv):
        name = base.spec.id if base.spec is not None else type(base).__name__
        raise ValueError(f"{what} is defined for PendubotSwingUp-v0, not {name}")
    return base


class PendubotSwingUpEnv(EpisodeGuard, RenderedChain, gym.Env):
    """Swing the Pendubot up from hanging to an equilibrium with link 2 up and balance it there.

    ## Description

    The Pendubot of Block & Spong (1995): two links in a vertical plane, a motor
    at the shoulder (joint 1), the elbow (joint 2) free. The task of their paper:
    bring the arm from the hanging position to an unstable equilibrium, the
    *top* (q1 = pi/2, q2 = 0), the *mid* (q1 = -pi/2, q2 = pi, link 1 down and
    link 2 up) or any point of the equilibrium manifold (link 2 vertical up,
    q1 + q2 = pi/2, link 1 at q1, held by the torque u_r = theta4 g cos q1 of their
    "Balancing control" section), and balance it there. Angles: q1 from the
    horizontal, counter-clockwise; q2 relative to link 1; hanging is (-pi/2, 0).

    The plant is their model, eq. (1) with D, C and g of eq. (3) in the identified
    parameters theta1..theta5 of eq. (2), integrated by RK4 with the torque held over
    each control period. The balancing region of the reward and of the success
    criterion is the catch region of their switching rule ("Combining and
    implementing the controllers"). ``pendubot_gym.reference_policy(env)`` is their
    swing-up and LQR balancing behind that rule (with an energy-based swing-up after
    Fantoni, Lozano & Spong where the printed recipe falls short), built from the
    env's ``nominal_params``.

    ## Action Space

    A float32 ``ndarray`` of shape ``(1,)``: the shoulder torque as a fraction of the
    torque limit. It is clipped to [-1, 1]; a non-finite action is a ValueError.

    | Num | Action                                           | Min | Max |
    |-----|--------------------------------------------------|-----|-----|
    | 0   | shoulder torque u / torque_limit (dimensionless) | -1  | 1   |

    The applied torque ``u`` is ``info["torque"]``, in the preset's unit (amplifier
    volts for ``"block_spong"``, N m for the SI presets such as ``"realaigym"``);
    ``info["torque_command"]`` is the command (they differ only with
    ``torque_delay`` or ``torque_noise``, see Arguments).

    ## Observation Space

    A float32 ``ndarray`` of shape ``(6,)``:

    | Num | Observation | Min    | Max   |
    |-----|-------------|--------|-------|
    | 0   | cos q1      | -1     | 1     |
    | 1   | sin q1      | -1     | 1     |
    | 2   | cos q2      | -1     | 1     |
    | 3   | sin q2      | -1     | 1     |
    | 4   | dq1 (rad/s) | -8 pi  | 8 pi  |
    | 5   | dq2 (rad/s) | -16 pi | 16 pi |

    The velocities are clipped to these bounds in the observation only: the true
    state ``(q1, q2, dq1, dq2)`` (rad, rad/s) is ``info["state"]``, never clipped.
    With ``sensor="encoder"`` the observation is of the measured state (Arguments).

    ## Rewards

    Per step, with the wrapped errors ``e1 = q1 - q1*``, ``e2 = q2 - q2*`` (rad, in
    [-pi, pi)) of the true state to the target, the normalised (clipped) action ``a``
    and the joint speeds (rad/s)::

        r = -(e1^2 + e2^2) / (2 pi^2) - 0.001 (dq1^2 + dq2^2) - 0.01 a^2 + 1[in region]

    The first term lies in [-1, 0]; balancing earns about +1 per step, a hanging
    arm about -0.5 (top target). Region: Block & Spong's catch region plus a speed
    bound, |e1| < 0.1, |e2| < 0.2 (rad), |dq1|, |dq2| < 1 (rad/s).

    ## Starting State

    Hanging at rest, ``(q1, q2, dq1, dq2) = (-pi/2, 0, 0, 0)``, plus uniform noise of
    +-0.05 rad on the angles and +-0.05 rad/s on the velocities from the env's
    ``np_random``. ``reset(options={"state": x0})`` starts from exactly ``x0`` (4,);
    any other reset option is a ValueError.

    ## Episode End

    The episode ends if one of the following occurs:

    1. Termination: a joint speed exceeds 200 rad/s or the state is no longer
       finite (``info["diverged"] = True``; the state is clamped so that the
       observation stays finite). Reaching or leaving the target does not end it.
    2. Truncation: ``episode_time`` (default 10 s, 2000 steps at the default
       period) has passed, at any ``dt``. ``gym.make(..., max_episode_steps=N)``
       adds Gymnasium's TimeLimit, which can end episodes earlier (use
       ``episode_time`` for longer ones).

    After a termination a further ``step`` is a RuntimeError that says to call
    ``reset()``; after a truncation the simulation may be stepped on (every further
    step reports ``truncated`` again). The same rule holds in every env of the package.
    The speed bound of 200 rad/s is this env's (the throw and the flip stop at
    100 rad/s, the pivots at 30 rad/s).

    ``info`` after every reset and step: ``state`` (float64 copy of the true
    state), ``time`` (s), ``torque`` (applied), ``torque_command``, ``in_region``,
    ``is_success`` (in the region for the last 2 s; meaningful on the last step),
    ``swingup_time`` (s, when the state entered the region for good; None while
    outside), ``diverged``.

    ## Arguments

    ```python
    gym.make("PendubotSwingUp-v0", params="block_spong", target="top", dt=0.005,
             substeps=None, torque_limit=None, render_mode=None, sensor="ideal",
             torque_delay=0, torque_noise=0.0, episode_time=10.0)
    ```

    - ``params``: a preset name, a :class:`~pendubot_gym.models.PendubotParams` or
      a dict of overrides on ``"block_spong"`` (Block & Spong's identified set, per
      metre with g = 9.81 m/s^2, torque in volts, limit 10 V; ``"realaigym"`` is the
      RealAIGym pendubot, design C.1, model 1.0, 6 N m, no friction). Joint friction
      comes with the parameters (``params={"b1": ..., "fc1": ...}``).
    - ``target``: ``"top"`` (q1* = pi/2), ``"mid"`` (q1* = -pi/2) or a finite q1* (rad)
      of the manifold; a target whose holding torque exceeds the torque limit is a
      ValueError.
    - ``dt``: control period (s), the torque held over it (the render rate is
      1 / dt): a positive finite number with a finite 1 / dt, at most
      ``episode_time``; ``substeps``: RK4 steps per period, None (default: steps of
      at most 1 ms) or a positive integer (an int or a whole float, not a bool, a
      string or 2.5).
    - ``torque_limit``: None (the preset's) or a positive finite number that
      overrides it (in the preset's unit); the limit in use must be finite.
    - ``episode_time``: the episode's length (s) at any ``dt``, positive and finite.
    - ``render_mode``: None, ``"rgb_array"`` or ``"human"``.
    - ``sensor``: ``"ideal"`` or ``"encoder"``; ``torque_delay``: an integer number
      of control steps, 0 to the steps of an episode; ``torque_noise``: a finite
      number >= 0 (torque unit).

    Every kwarg is checked here, at ``gym.make``: a bad value is a ValueError that
    names it and says what it must be.

    What a real rig adds (all off by default; see :mod:`pendubot_gym.envs.hardware`):
    ``sensor="encoder"`` observes angles quantised by 1024 counts/rev encoders and
    velocities as the mean of the last three finite differences (Block & Spong's
    estimate; the true state stays in ``info["state"]``); ``torque_delay=k`` applies
    each command k control steps late (zero torque for the first k steps);
    ``torque_noise=sigma`` adds N(0, sigma^2) (torque unit) to the applied torque,
    drawn from the env's ``np_random``, and clips the sum to the limit.

    ## Version History

    * v0: first release

    ## References

    - Block, D. J., and Spong, M. W. (1995). Mechanical Design and Control of the
      Pendubot. SAE Earthmoving Industry Conference, Peoria, IL, April 4-5, 1995.
    - Spong, M. W., and Block, D. J. (1995). The Pendubot: A Mechatronic System for
      Control Research and Education. 34th IEEE Conference on Decision and Control
      (CDC'95), New Orleans, December 1995, pp. 555-556.
    - National Technical University of Athens, Robotics Laboratory (K. Tzafestas).
      Exercise 2: Pendubot control (the course text that reprints both papers).
    - Fantoni, I., Lozano, R., and Spong, M. W. (2000). Energy Based Control of the
      Pendubot. IEEE Transactions on Automatic Control, 45(4) (the energy-based
      swing-up of the reference policy).
    - Wiebe, F., Kumar, S., Shala, L. J., Vyas, S., Javadi, M., and Kirchner, F.
      (2024). Open Source Dual-Purpose Acrobot and Pendubot Platform: Benchmarking
      Control Algorithms for Underactuated Robotics. IEEE Robotics & Automation
      Magazine, 31(2), 113-124 (RealAIGym: the ``"realaigym"`` preset and the
      leaderboard protocol of :mod:`pendubot_gym.realaigym`).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 50}
    #: Side of the rendered square in pixels.
    render_size = 400

    def __init__(
        self,
        params: pb.PendubotParams | str | dict | None = None,
        target: str | float = "top",
        dt: float = 0.005,
        substeps: int | None = None,
        torque_limit: float | None = None,
        render_mode: str | None = None,
        sensor: str = "ideal",
        torque_delay: int = 0,
        torque_noise: float = 0.0,
        episode_time: float = 10.0,
    ) -> None:
        params = pb.as_params(params, default="block_spong")
        if torque_limit is not None:
            unit = params.units.split(",")[0].strip()
            positive_quantity("torque_limit", torque_limit, "N m" if unit == "SI" else unit)
            params = params.with_limit(float(torque_limit))
        if not math.isfinite(params.torque_limit):
            raise ValueError(
                "torque_limit must be finite: give torque_limit= or a preset that has one"
            )
        max_steps = episode_steps(dt, episode_time)
        if substeps is not None:
            positive_integer("substeps", substeps)
        check_render_mode(render_mode, self.metadata["render_modes"])
        #: The plant's parameters.
        self.params = params
        #: The parameters a model-based controller is given (equal to the plant's here).
        self.nominal_params = params
        self.torque_limit = float(params.torque_limit)
        self.dt = float(dt)
        self.substeps = (
            int(substeps) if substeps is not None else max(1, math.ceil(dt / 1e-3 - 1e-9))
        )
        self.target_q1 = resolve_target(target)
        self.target_state, self.target_torque = pb.equilibrium(params, self.target_q1)
        if abs(self.target_torque) > self.torque_limit:
            raise ValueError(
                f"target q1 = {self.target_q1:.3f} needs a holding torque of "
                f"{self.target_torque:.3f}, "
                f"beyond the torque_limit {self.torque_limit}"
            )
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.dt)}

        v1, v2 = VELOCITY_BOUNDS
        high = np.array([1.0, 1.0, 1.0, 1.0, v1, v2], dtype=np.float32)
        self.observation_space = spaces.Box(-high, high, dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)

        self._sim = Simulator(
            pb.state_derivative, params.vector, self.dt, self.substeps, self.target_state * 0.0
        )
        self._steps = 0
        self._entered: int | None = None  # step index at which the current stay in the region began
        self._torque = 0.0
        self._hold_steps = int(round(SUCCESS_HOLD / self.dt))
        self.episode_time = float(episode_time)
        self._max_steps = max_steps
        self._renderer = None
        self.sensor = make_sensor(sensor, self.dt)
        self.actuator = TorqueActuator(self.torque_limit, torque_delay, torque_noise, max_steps)
        self._ideal_io = isinstance(self.sensor, IdealSensor) and not (torque_delay or torque_noise)
        self._command = 0.0

    def set_plant(self, mass: float = 1.0, length: float = 1.0, friction=(0.0, 0.0)) -> None:
        """Simulate a perturbed arm from now on: the nominal one with masses and lengths
        scaled (:func:`~pendubot_gym.models.pendubot.scaled`) and viscous and Coulomb
        friction ``(b, fc)`` added on both joints (torque unit s/rad, torque unit).
        ``nominal_params``, which controllers are built from, does not change."""
        self.params = pb.scaled(self.nominal_params, mass, length, friction)
        self._sim.p[:] = self.params.vector

    # ------------------------------------------------------------------
    def _obs(self, x: np.ndarray) -> np.ndarray:
        """Observation of the measured state ``x`` (4,)."""
        q1, q2, dq1, dq2 = x.tolist()
        v1, v2 = VELOCITY_BOUNDS
        return np.array(
            [
                math.cos(q1),
                math.sin(q1),
                math.cos(q2),
                math.sin(q2),
                min(max(dq1, -v1), v1),
                min(max(dq2, -v2), v2),
            ],
            dtype=np.float32,
        )

    @property
    def state(self) -> np.ndarray:
        """The true state ``(q1, q2, dq1, dq2)`` (4,) now, a float64 copy (rad, rad/s)."""
        return self._sim.x.copy()

    def angle_errors(self, q1: float, q2: float) -> tuple[float, float]:
        """The wrapped errors ``(e1, e2)`` (rad, in [-pi, pi)) of the angles to the target."""
        t1, t2 = self.target_state[0], self.target_state[1]
        e1 = pb.wrap_angle(q1 - t1)
        e2 = pb.wrap_angle(q2 - t2)
        return e1, e2

    def _info(self, x: np.ndarray, in_region: bool, diverged: bool = False) -> dict[str, Any]:
        return {
            "state": x.copy(),
            "time": self._steps * self.dt,
            "torque": self._torque,
            "torque_command": self._command,
            "in_region": in_region,
            "is_success": self._entered is not None
            and self._steps - self._entered >= self._hold_steps,
            "swingup_time": None if self._entered is None else self._entered * self.dt,
            "diverged": diverged,
        }

    def _in_region(self, x: np.ndarray) -> bool:
        e1, e2 = self.angle_errors(x[0], x[1])
        return (
            abs(e1) < REGION_Q1
            and abs(e2) < REGION_Q2
            and abs(x[2]) < REGION_DQ
            and abs(x[3]) < REGION_DQ
        )

    # ------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        x0 = reset_state(options, 4)
        if x0 is None:
            x0 = np.array(HANGING_STATE) + self.np_random.uniform(-0.05, 0.05, size=4)
        self._sim.set_state(x0)
        self._begin_episode()
        self._steps = 0
        self._torque = self._command = 0.0
        x = self._sim.x
        in_region = self._in_region(x)
        self._entered = 0 if in_region else None
        self.actuator.reset()
        q_m, dq_m = self.sensor.reset(x)
        if self.render_mode == "human":
            self.render()
        return self._obs(np.concatenate([q_m, dq_m])), self._info(x, in_region)

    def step(self, action):
        self._check_running()
        try:
            a = float(np.asarray(action, dtype=np.float64).reshape(1)[0])
        except (TypeError, ValueError):
            raise ValueError(
                f"action must be a single number (shape (1,)), got {action!r}"
            ) from None
        if not math.isfinite(a):
            raise ValueError(f"action must be finite, got {action!r}")
        a = min(max(a, -1.0), 1.0)
        self._command = a * self.torque_limit
        if self._ideal_io:
            self._torque = self._command
        else:
            self._torque = self.actuator.apply(self._command, self.np_random)
        x = self._sim.step(self._torque)
        self._steps += 1
        q1, q2, dq1, dq2 = x.tolist()
        diverged = not (
            math.isfinite(q1)
            and math.isfinite(q2)
            and abs(dq1) <= DIVERGENCE_SPEED
            and abs(dq2) <= DIVERGENCE_SPEED
        )
        if diverged:
            # Keep the observation finite: stop the arm where it is, at the speed bound.
            x[:] = np.nan_to_num(x, nan=0.0, posinf=DIVERGENCE_SPEED, neginf=-DIVERGENCE_SPEED)
            np.clip(x[2:], -DIVERGENCE_SPEED, DIVERGENCE_SPEED, out=x[2:])
            q1, q2, dq1, dq2 = x.tolist()
        e1, e2 = self.angle_errors(q1, q2)
        in_region = (
            abs(e1) < REGION_Q1
            and abs(e2) < REGION_Q2
            and abs(dq1) < REGION_DQ
            and abs(dq2) < REGION_DQ
        )
        if not in_region:
            self._entered = None
        elif self._entered is None:
            self._entered = self._steps
        reward = (
            -(e1 * e1 + e2 * e2) / (2.0 * math.pi**2)
            - 0.001 * (dq1 * dq1 + dq2 * dq2)
            - 0.01 * a * a
            + (1.0 if in_region else 0.0)
        )
        if self.render_mode == "human":
            self.render()
        obs = self._obs(x) if self._ideal_io else self._obs(np.concatenate(self.sensor.measure(x)))
        # The episode lasts episode_time seconds at any dt (a TimeLimit from
        # gym.make(..., max_episode_steps=N) can end it earlier).
        truncated = not diverged and self._steps >= self._max_steps
        self._end_episode(diverged, "diverged")
        return obs, reward, diverged, truncated, self._info(x, in_region, diverged)

    def episode_metrics(self, states, torques, info) -> dict[str, float]:
        """The swing-up criteria of one episode (see :func:`~.metrics.swingup_metrics`).

        ``states`` (N, 4) at the start of each step, ``torques`` (N,), ``info`` the last
        step's; ``swingup_time`` is NaN for an unsuccessful episode.
        """
        up = info["swingup_time"]
        out = {"swingup_time": float(up) if info["is_success"] and up is not None else math.nan}
        out.update(swingup_metrics(np.asarray(states)[:, 2:], torques, self.dt))
        return out

    # ------------------------------------------------------------------
    def _view(self) -> dict:
        return {"extent": 1.15 * (self.params.l1 + self.params.l2)}

    def _frame(self) -> tuple:
        p, x = self.params, self._sim.x
        joints = [(0.0, 0.0), pb.elbow_position(p, x[:2]), pb.tip_position(p, x[:2])]
        xt = self.target_state
        target = [(0.0, 0.0), pb.elbow_position(p, xt[:2]), pb.tip_position(p, xt[:2])]
        unit = p.units.split(",")[0].strip()
        unit = "N m" if unit == "SI" else unit
        text = [f"t = {self._steps * self.dt:5.2f} s", f"u = {self._torque:+6.2f} {unit}"]
        return joints, target, text, ()

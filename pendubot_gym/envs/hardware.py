"""What a real rig adds between controller and mechanics: encoders and an imperfect actuator.

Block & Spong's Pendubot reads both joints with 1024 counts/rev optical
encoders and estimates velocities by finite differences, "the average of the
last three velocities" ("Combining and implementing the controllers"). Its
amplifier passes a torque command; real ones add a dead time and noise.
"""

from __future__ import annotations

import math

import numpy as np

from pendubot_gym.checks import nonnegative_integer, nonnegative_quantity

__all__ = ["EncoderSensor", "IdealSensor", "TorqueActuator", "make_sensor"]


class IdealSensor:
    """Measures the true joint angles and velocities."""

    name = "ideal"

    def reset(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return x[:2].copy(), x[2:].copy()

    def measure(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return x[:2].copy(), x[2:].copy()


class EncoderSensor:
    """Incremental encoders on both joints and finite-difference velocities.

    Angles are quantised to the nearest count of ``counts_per_rev`` per
    revolution (a step of 2 pi / 1024 = 6.1 mrad by default); the velocity
    estimate is the mean of the last ``n_average`` finite differences
    ``(q[k] - q[k-1]) / dt`` of the quantised angles. At reset the encoder is
    read once and the difference history is zero (the arm is assumed at rest).

    Args:
        dt: sampling period (s), the env's control period.
        counts_per_rev: encoder resolution.
        n_average: finite differences averaged.
    """

    name = "encoder"

    def __init__(self, dt: float, counts_per_rev: int = 1024, n_average: int = 3) -> None:
        if int(counts_per_rev) != counts_per_rev or counts_per_rev < 1:
            raise ValueError(f"counts_per_rev must be a positive integer, got {counts_per_rev!r}")
        if int(n_average) != n_average or n_average < 1:
            raise ValueError(f"n_average must be a positive integer, got {n_average!r}")
        self.dt = float(dt)
        self.step = 2.0 * math.pi / int(counts_per_rev)
        self.n_average = int(n_average)
        self._diffs = np.zeros((self.n_average, 2))
        self._last = np.zeros(2)
        self._k = 0

    def quantize(self, q: np.ndarray) -> np.ndarray:
        """Angles (rad) as the encoders read them."""
        return self.step * np.round(np.asarray(q, dtype=np.float64) / self.step)

    def reset(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self._last = self.quantize(x[:2])
        self._diffs[:] = 0.0
        self._k = 0
        return self._last.copy(), np.zeros(2)

    def measure(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q = self.quantize(x[:2])
        self._diffs[self._k % self.n_average] = (q - self._last) / self.dt
        self._k += 1
        self._last = q
        return q.copy(), self._diffs.mean(axis=0)


def make_sensor(sensor: str, dt: float):
    """``"ideal"`` or ``"encoder"`` (1024 counts/rev, three-sample velocity average)."""
    if isinstance(sensor, str) and sensor == "ideal":
        return IdealSensor()
    if isinstance(sensor, str) and sensor == "encoder":
        return EncoderSensor(dt)
    raise ValueError(f'sensor must be "ideal" or "encoder", got {sensor!r}')


class TorqueActuator:
    """A torque command delayed by ``delay_steps`` control steps, with Gaussian noise.

    The torque applied at step k is ``clip(u_cmd[k - delay_steps] + noise, -limit, limit)``
    (zero for the first ``delay_steps`` steps of an episode), the noise
    N(0, ``noise_std``^2) in the torque unit, drawn from the generator given to
    :meth:`apply` (the env's ``np_random``, so seeded episodes repeat).
    ``max_delay`` (steps, optional) bounds ``delay_steps``: the envs pass the steps of
    an episode (a longer dead time would never apply a command).
    """

    def __init__(
        self,
        torque_limit: float,
        delay_steps: int = 0,
        noise_std: float = 0.0,
        max_delay: int | None = None,
    ) -> None:
        self.delay_steps = nonnegative_integer("torque_delay", delay_steps, max_delay)
        self.noise_std = nonnegative_quantity("torque_noise", noise_std, "torque unit")
        self.limit = float(torque_limit)
        self._queue = np.zeros(self.delay_steps)
        self._k = 0

    def reset(self) -> None:
        self._queue[:] = 0.0
        self._k = 0

    def apply(self, u_cmd: float, rng: np.random.Generator) -> float:
        if self.delay_steps:
            i = self._k % self.delay_steps
            u, self._queue[i] = float(self._queue[i]), u_cmd
        else:
            u = u_cmd
        self._k += 1
        if self.noise_std:
            u += self.noise_std * float(rng.standard_normal())
        return min(max(u, -self.limit), self.limit)

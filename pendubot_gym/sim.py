"""Fixed-step RK4 integration with substeps and a zero-order-hold input.

One implementation for every env: :func:`rk4_integrator` compiles, once per
model, a numba kernel around the model's element-wise ``state_derivative(x, u,
p, out)`` (see :func:`pendubot_gym.models.pendubot.state_derivative` and, for
the point-mass chains, :func:`pendubot_gym.models.chain_kernel.state_derivative`)
and, if the kernel carries one as its ``impulse`` attribute, ``impulse(x, p, h)``
after each step (the Pendubot's Coulomb friction,
:func:`pendubot_gym.models.pendubot.coulomb_impulse`). The kernel advances the
state in place and allocates nothing; the caller owns a work array of shape
(5, n).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache

import numba
import numpy as np

__all__ = ["Simulator", "ballistic_flight", "rk4", "rk4_integrator"]


def rk4(deriv: Callable[[np.ndarray], np.ndarray], x, h: float, n_sub: int = 1) -> np.ndarray:
    """``n_sub`` classical RK4 steps of length ``h`` (s) of ``dx/dt = deriv(x)`` from ``x``.

    The plain-numpy counterpart of :func:`rk4_integrator`, for models written
    with numpy arrays (e.g. :func:`pendubot_gym.models.chains.dynamics`, in the
    tests and analyses); returns a new array.
    """
    x = np.array(x, dtype=np.float64)
    for _ in range(n_sub):
        k1 = deriv(x)
        k2 = deriv(x + 0.5 * h * k1)
        k3 = deriv(x + 0.5 * h * k2)
        k4 = deriv(x + h * k3)
        x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


@cache
def rk4_integrator(state_derivative: Callable) -> Callable:
    """A compiled ``integrate(x, u, p, h, n_sub, work)``.

    Advances ``x`` (n,) in place by ``n_sub`` classical RK4 steps of length ``h``
    (s) with the input ``u`` held constant (zero-order hold). ``u`` is whatever the
    model's kernel reads: a float (the Pendubot's torque) or a float64 array (the
    chains' ``n - 1`` joint torques); numba compiles one specialisation per type,
    so neither slows the other. ``p`` is the model's parameter vector, ``work`` a
    float64 scratch array (5, n).
    ``state_derivative.impulse(x, p, h)``, if the kernel has that attribute, acts
    on ``x`` in place after each RK4 step: forces that the step cannot integrate,
    such as the Pendubot's Coulomb friction
    (:func:`pendubot_gym.models.pendubot.coulomb_impulse`). The model declares it
    once, so no simulator of the model can leave it out.
    """
    deriv = numba.njit(state_derivative)
    kick = numba.njit(getattr(state_derivative, "impulse", _no_impulse))

    @numba.njit
    def integrate(x, u, p, h, n_sub, work):  # pragma: no cover - compiled
        k1, k2, k3, k4, xt = work[0], work[1], work[2], work[3], work[4]
        n = x.shape[0]
        for _ in range(n_sub):
            deriv(x, u, p, k1)
            for i in range(n):
                xt[i] = x[i] + 0.5 * h * k1[i]
            deriv(xt, u, p, k2)
            for i in range(n):
                xt[i] = x[i] + 0.5 * h * k2[i]
            deriv(xt, u, p, k3)
            for i in range(n):
                xt[i] = x[i] + h * k3[i]
            deriv(xt, u, p, k4)
            for i in range(n):
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            kick(x, p, h)

    return integrate


def _no_impulse(x, p, h):  # pragma: no cover - compiled
    pass


class Simulator:
    """Holds a model's state and advances it by control periods.

    Args:
        state_derivative: the model's element-wise kernel ``f(x, u, p, out)``.
        params_vector: the model's parameter vector (float64).
        dt: control period (s); the input is held over it.
        substeps: RK4 steps per control period.
        x0: initial state.
    """

    def __init__(
        self, state_derivative: Callable, params_vector: np.ndarray, dt: float, substeps: int, x0
    ) -> None:
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive finite number of seconds, got {dt!r}")
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
        self._integrate = rk4_integrator(state_derivative)
        self.p = np.array(
            params_vector, dtype=np.float64
        )  # own copy: models may switch (a release)
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.h = self.dt / self.substeps
        self.x = np.array(x0, dtype=np.float64)
        self._work = np.zeros((5, self.x.shape[0]))

    def set_state(self, x) -> None:
        """Overwrite the state in place."""
        self.x[:] = x

    def step(self, u: float) -> np.ndarray:
        """Advance by one control period with input ``u``; returns the state (no copy)."""
        self._integrate(self.x, float(u), self.p, self.h, self.substeps, self._work)
        return self.x

    def rollout(self, us) -> np.ndarray:
        """States after each input of ``us`` (N,): array (N + 1, n), the first the current."""
        us = np.asarray(us, dtype=np.float64).reshape(-1)
        out = np.empty((us.shape[0] + 1, self.x.shape[0]))
        out[0] = self.x
        for k, u in enumerate(us):
            out[k + 1] = self.step(u)
        return out


def ballistic_flight(position, velocity, g: float, floor_y: float) -> dict[str, float]:
    """Free flight of a point mass from ``position`` (2,) with ``velocity`` (2,) under gravity
    ``g`` (pointing to -y) until it reaches the floor ``y = floor_y`` (closed form).

    The landing time is the later root of ``y0 + vy t - g t^2 / 2 = floor_y``.
    Returns ``flight_time`` (s), ``landing_x``, ``apex_y`` (the highest point of the
    flight; ``y0`` if the ball starts downwards) and ``apex_time``. Raises ValueError
    if the ball starts below the floor or gravity is not positive.
    """
    x0, y0 = (float(v) for v in position)
    vx, vy = (float(v) for v in velocity)
    if not all(map(np.isfinite, (x0, y0, vx, vy))):
        raise ValueError("ballistic_flight needs a finite position and velocity")
    if not g > 0:
        raise ValueError(f"g must be positive, got {g!r}")
    h = y0 - floor_y
    if h < 0:
        raise ValueError(f"the ball starts below the floor ({y0} < {floor_y})")
    t = (vy + np.sqrt(vy * vy + 2.0 * g * h)) / g
    t_apex = max(vy / g, 0.0)
    return {
        "flight_time": float(t),
        "landing_x": float(x0 + vx * t),
        "apex_y": float(y0 + vy * t_apex - 0.5 * g * t_apex**2),
        "apex_time": float(t_apex),
    }

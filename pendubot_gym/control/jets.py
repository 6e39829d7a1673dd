"""Exact time derivatives along a motion: truncated Taylor series ("jets") in time.

The output-linearising controllers of Grizzle, Moog & Chevallereau need the
first three time derivatives of an output along the motion of the system,
``y, dy, ddy, y^(3)``, split into the part that does not depend on the input and
the part that does (the decoupling matrix). Rather than typing out the Lie
derivatives (the paper's printed ones for IV-B are wrong, ERRATA item 1), they
are computed from the model's own functions by Taylor-mode differentiation:

* every coordinate is a polynomial in time ``c_0 + c_1 t + c_2 t^2 + c_3 t^3``
  (its Taylor coefficients, ``c_n = f^(n)(0) / n!``);
* an analytic function of such polynomials is evaluated at ``M`` points on a
  circle ``t = r exp(2 pi i k / M)`` of the complex time plane, and its Taylor
  coefficients are read back by the discrete Cauchy integral (an FFT):
  ``c_n = mean_k f(t_k) exp(-2 pi i k n / M) / r^n``. The error of ``c_n`` is the
  aliased coefficient ``c_{n+M} r^M`` plus round-off ``eps |f| / r^n``, about
  1e-12 relative here;
* the unactuated coordinates follow from their differential equations by Picard
  iteration on the truncated series, one correct order per iteration.

Shapes: a jet is an array ``(..., order + 1)`` of Taylor coefficients (not
derivatives); values on the circle are ``(..., M)``.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["TimeJets"]


class TimeJets:
    """Taylor coefficients in time up to ``order`` on a circle of ``points`` nodes.

    Args:
        order: highest Taylor coefficient kept (3 for a relative degree three).
        points: nodes on the circle, ``> order``; 24 keeps aliasing below round-off
            for the smooth mechanics here.
    """

    def __init__(self, order: int = 3, points: int = 24) -> None:
        if points <= order:
            raise ValueError(f"points must exceed order ({order}), got {points}")
        self.order = int(order)
        self.points = int(points)
        self._roots = np.exp(2j * np.pi * np.arange(points) / points)  # (M,)
        self._factorials = np.array([math.factorial(n) for n in range(order + 1)], dtype=float)

    def nodes(self, radius: float) -> np.ndarray:
        """The complex times ``t_k = r exp(2 pi i k / M)`` (M,) (s)."""
        return radius * self._roots

    def evaluate(self, jet, radius: float) -> np.ndarray:
        """Values (..., M) (complex) at the nodes of the polynomials ``jet`` (..., K)."""
        jet = np.asarray(jet)
        powers = self.nodes(radius)[:, None] ** np.arange(jet.shape[-1])  # (M, K)
        return jet @ powers.T

    def derivative_values(self, jet, radius: float) -> np.ndarray:
        """Values ``(..., M)`` of the time derivative of the polynomials ``jet``."""
        jet = np.asarray(jet)
        k = np.arange(1, jet.shape[-1])
        return self.evaluate(jet[..., 1:] * k, radius)

    def coefficients(self, values, radius: float) -> np.ndarray:
        """Taylor coefficients (..., order + 1) (real) of a function from its values at the nodes.

        The imaginary parts of the coefficients of a real analytic function are
        round-off; they are dropped.
        """
        values = np.asarray(values)
        c = np.fft.fft(values, axis=-1)[..., : self.order + 1] / self.points
        return (c / radius ** np.arange(self.order + 1)).real

    def integral(self, start, rate_values, radius: float) -> np.ndarray:
        """The jet (..., order + 1) of ``start + int_0^t rate``, given the rate at the nodes."""
        rate = self.coefficients(rate_values, radius)[..., : self.order]
        out = np.empty(rate.shape[:-1] + (self.order + 1,))
        out[..., 0] = start
        out[..., 1:] = rate / np.arange(1, self.order + 1)
        return out

    def derivatives(self, jet) -> np.ndarray:
        """Time derivatives ``f, f', f'', ...`` (..., order + 1) at t = 0 from a jet."""
        return np.asarray(jet) * self._factorials[: np.shape(jet)[-1]]

"""What every env of the package shares: checks of the make kwargs and the reset options."""

from __future__ import annotations

import math
import numbers

import numpy as np

__all__ = ["positive_seconds", "reset_state"]


def positive_seconds(name: str, value) -> float:
    """``value`` as a float; ValueError naming ``name`` unless a positive finite time (s)."""
    if not (isinstance(value, numbers.Real) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a positive number of seconds, got {value!r}")
    return float(value)


def reset_state(options: dict | None, n: int) -> np.ndarray | None:
    """The start state ``options["state"]`` (float64 copy, shape (n,)), or None if not given.

    Raises ValueError on an unknown option or a state that is not n finite numbers.
    """
    options = options or {}
    unknown = set(options) - {"state"}
    if unknown:
        raise ValueError(f"unknown reset option(s) {sorted(unknown)}; supported: 'state'")
    if options.get("state") is None:
        return None
    try:
        x0 = np.array(options["state"], dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(
            f'options["state"] must be {n} numbers, got {options["state"]!r}'
        ) from None
    if x0.shape != (n,):
        raise ValueError(f'options["state"] must have shape ({n},), got {x0.shape}')
    if not np.all(np.isfinite(x0)):
        raise ValueError(f'options["state"] must be finite, got {x0}')
    return x0

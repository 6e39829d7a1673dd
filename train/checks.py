"""Checks of the values a run key or a training wrapper takes, shared by
:mod:`train.config` (which names the key) and :mod:`train.shaping` (whose wrappers
are also built by hand). Pure Python and numpy: no stable-baselines3, no YAML."""

from __future__ import annotations

import math

import numpy as np


def is_count(value) -> bool:
    """``value`` is a whole number >= 0 (an int, not a bool)."""
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def is_number(value) -> bool:
    """``value`` is a finite real number (an int or float, not a bool)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def is_weight(value) -> bool:
    """``value`` is a reward weight: a number >= 0 (an int or float, not a bool)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and value >= 0


def reward_weight(name: str, value) -> float:
    """``value`` as a reward weight (a number >= 0), else a ValueError naming ``name``."""
    if not is_weight(value):
        raise ValueError(f"{name} must be a weight >= 0, got {value!r}")
    return float(value)


def finite_state(value, n: int = 4) -> np.ndarray | None:
    """``value`` as a float64 state (n,) of finite numbers, else None."""
    try:
        x = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        return None
    return x if x.shape == (n,) and np.all(np.isfinite(x)) else None

"""Validators shared by every layer: make kwargs, actions, reset options, presets.

Each raises a ValueError that names what is wrong.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

__all__ = [
    "finite_state",
    "is_count",
    "is_number",
    "is_weight",
    "known_fields",
    "named",
    "action_vector",
    "check_render_mode",
    "positive_integer",
    "positive_quantity",
    "positive_seconds",
    "reset_state",
]


def action_vector(action, k: int) -> np.ndarray:
    """``action`` as a float64 array (k,) (not clipped); ValueError unless k finite numbers."""
    try:
        a = np.asarray(action, dtype=np.float64).reshape(k)
    except (TypeError, ValueError):
        raise ValueError(f"action must be {k} number(s) (shape ({k},)), got {action!r}") from None
    if not np.all(np.isfinite(a)):
        raise ValueError(f"action must be finite, got {action!r}")
    return a


def check_render_mode(render_mode, modes) -> None:
    """ValueError unless ``render_mode`` is None or one of ``modes``."""
    if render_mode is not None and render_mode not in modes:
        raise ValueError(f"render_mode must be one of {list(modes)}, got {render_mode!r}")


def is_count(value) -> bool:
    """``value`` is a whole number >= 0 (an int, not a bool)."""
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def is_number(value) -> bool:
    """``value`` is a finite real number (not a bool)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


def is_weight(value) -> bool:
    """``value`` is a weight: a real number >= 0 (not a bool)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and value >= 0


def finite_state(value, n: int = 4) -> np.ndarray | None:
    """``value`` as a float64 state (n,) of finite numbers, else None."""
    try:
        x = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        return None
    return x if x.shape == (n,) and np.all(np.isfinite(x)) else None


def positive_integer(name: str, value) -> int:
    """``value`` as an int; ValueError naming ``name`` unless a positive integer."""
    if not (isinstance(value, numbers.Real) and value == int(value) and value >= 1):
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def positive_quantity(name: str, value, unit: str) -> float:
    """``value`` as a float; ValueError naming ``name`` unless a positive finite number."""
    if not (is_number(value) and value > 0):
        raise ValueError(f"{name} must be a positive finite number of {unit}, got {value!r}")
    return float(value)


def positive_seconds(name: str, value) -> float:
    """``value`` as a float; ValueError naming ``name`` unless a positive finite time (s)."""
    return positive_quantity(name, value, "seconds")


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


def named(table: dict, name, what: str):
    """``table[name]``; ValueError naming ``what`` and the choices if there is no such entry."""
    try:
        return table[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown {what} {name!r}; choose one of {sorted(table)}") from None


def known_fields(changes, fields, what: str) -> None:
    """ValueError naming the keys of ``changes`` that are not in ``fields``."""
    unknown = set(changes) - set(fields)
    if unknown:
        raise ValueError(f"unknown {what}(s): {sorted(unknown)}")

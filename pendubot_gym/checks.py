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
    "value_or_range",
    "action_vector",
    "check_render_mode",
    "episode_steps",
    "finite_number",
    "finite_vector",
    "half_width",
    "nonnegative_integer",
    "nonnegative_quantity",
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
    if render_mode is not None and not (isinstance(render_mode, str) and render_mode in modes):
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


def _is_whole(value) -> bool:
    """``value`` is a finite real number (not a bool) with no fractional part."""
    return is_number(value) and value == int(value)


def positive_integer(name: str, value) -> int:
    """``value`` as an int; ValueError naming ``name`` unless a positive integer
    (an int or a whole float such as 3.0; not a bool, a string or 2.5)."""
    if not (_is_whole(value) and value >= 1):
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def nonnegative_integer(name: str, value, most: int | None = None) -> int:
    """``value`` as an int; ValueError naming ``name`` unless a whole number >= 0
    (and <= ``most`` if given); not a bool or a string."""
    if not (_is_whole(value) and value >= 0 and (most is None or value <= most)):
        bound = "" if most is None else f" and at most {most}"
        raise ValueError(f"{name} must be an integer >= 0{bound}, got {value!r}")
    return int(value)


def finite_number(name: str, value, unit: str) -> float:
    """``value`` as a float; ValueError naming ``name`` unless a finite real number
    (not a bool or a string)."""
    if not is_number(value):
        raise ValueError(f"{name} must be a finite number ({unit}), got {value!r}")
    return float(value)


def nonnegative_quantity(name: str, value, unit: str) -> float:
    """``value`` as a float; ValueError naming ``name`` unless a finite number >= 0."""
    if not (is_number(value) and value >= 0):
        raise ValueError(f"{name} must be a finite number >= 0 ({unit}), got {value!r}")
    return float(value)


def half_width(name: str, value, unit: str) -> float:
    """``value`` as a float, the half-width ``a`` of a uniform draw on [-a, a];
    ValueError naming ``name`` unless a finite number >= 0 whose width 2 a is finite."""
    if not (is_number(value) and value >= 0 and math.isfinite(2.0 * float(value))):
        raise ValueError(
            f"{name} must be a finite number >= 0 ({unit}) with a finite width 2 * {name}, "
            f"got {value!r}"
        )
    return float(value)


def positive_quantity(name: str, value, unit: str) -> float:
    """``value`` as a float; ValueError naming ``name`` unless a positive finite number."""
    if not (is_number(value) and value > 0):
        raise ValueError(f"{name} must be a positive finite number of {unit}, got {value!r}")
    return float(value)


def positive_seconds(name: str, value) -> float:
    """``value`` as a float; ValueError naming ``name`` unless a positive finite time (s)."""
    return positive_quantity(name, value, "seconds")


def episode_steps(dt, episode_time) -> int:
    """The control steps of an episode, ``round(episode_time / dt)``; ValueError naming
    ``dt`` or ``episode_time`` unless both are positive finite times (s), ``1 / dt`` is
    finite and ``dt <= episode_time`` (an episode lasts at least one step)."""
    dt = positive_seconds("dt", dt)
    episode_time = positive_seconds("episode_time", episode_time)
    if not math.isfinite(1.0 / dt):
        raise ValueError(
            f"dt must be a positive finite number of seconds with a finite 1 / dt, got {dt!r}"
        )
    if dt > episode_time:
        raise ValueError(
            f"episode_time must be at least one control period dt = {dt!r} s, got {episode_time!r}"
        )
    steps = episode_time / dt
    if not math.isfinite(steps):
        raise ValueError(f"episode_time / dt must be finite, got {episode_time!r} / {dt!r}")
    return int(round(steps))


def finite_vector(name: str, value, n: int) -> np.ndarray:
    """``value`` as a float64 array (n,) (a copy); ValueError naming ``name`` unless it is
    n finite numbers (a dict, a string or a ragged list is a ValueError too)."""
    if isinstance(value, (str, bytes, dict)):
        raise ValueError(f"{name} must be {n} numbers, got {value!r}")
    try:
        x = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {n} numbers, got {value!r}") from None
    if x.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} must be finite, got {x}")
    return x


def reset_state(options: dict | None, n: int, others: tuple[str, ...] = ()) -> np.ndarray | None:
    """The start state ``options["state"]`` (float64 copy, shape (n,)), or None if not given.

    Raises ValueError on options that are not a dict, an option other than ``"state"``
    and ``others``, or a state that is not n finite numbers (:func:`finite_vector`).
    """
    if options is not None and not isinstance(options, dict):
        raise ValueError(f"reset options must be a dict, got {options!r}")
    options = options or {}
    supported = ("state",) + tuple(others)
    unknown = set(options) - set(supported)
    if unknown:
        raise ValueError(
            f"unknown reset option(s) {sorted(map(str, unknown))}; supported: "
            + ", ".join(repr(k) for k in supported)
        )
    if options.get("state") is None:
        return None
    return finite_vector('options["state"]', options["state"], n)


def value_or_range(name: str, spec, check) -> None:
    """ValueError naming ``name`` unless ``spec`` is one value that ``check(name, v)``
    accepts, or a range ``(lo, hi)`` of two such values with ``lo <= hi`` (a value
    drawn per episode)."""
    if isinstance(spec, (tuple, list)):
        if len(spec) != 2:
            raise ValueError(f"{name} must be one value or a range (lo, hi), got {spec!r}")
        lo, hi = (check(f"{name}[{i}]", v) for i, v in enumerate(spec))
        if lo > hi:
            raise ValueError(f"{name} must be a range (lo, hi) with lo <= hi, got {spec!r}")
    else:
        check(name, spec)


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

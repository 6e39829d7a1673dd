"""``python -m pendubot_gym.lab identify``: energy-based parameter identification (Block & Spong).

Drives ``PendubotSwingUp-v0`` from (near) hanging with an open-loop torque,
records what the sensors observe, identifies theta1..theta5 by the energy
theorem (:func:`pendubot_gym.analysis.identification.identify_energy`) and
prints them against the preset's true values.
"""

from __future__ import annotations

import argparse
import sys

import gymnasium as gym
import numpy as np

import pendubot_gym  # noqa: F401  (registers the envs)
from pendubot_gym.analysis.identification import (
    DEFAULT_AMPLITUDE,
    EXCITATIONS,
    PULSE_WIDTH,
    THETA_NAMES,
    energy_identification,
    record_trajectory,
    torque_unit,
)
from pendubot_gym.io import check_writable, write_json_atomic
from pendubot_gym.models import pendubot as pb

ENV_ID = "PendubotSwingUp-v0"
#: The longest run the command accepts (s): 720 000 samples at the env's 5 ms.
MAX_DURATION = 3600.0


def make_env(preset: str, sensor: str, duration: float) -> gym.Env:
    """``PendubotSwingUp-v0`` with ``preset`` and ``sensor``, its episode ``duration`` s long."""
    return gym.make(ENV_ID, params=preset, sensor=sensor, episode_time=float(duration))


def units_of(params: pb.PendubotParams) -> tuple[str, str]:
    """Units of theta1..theta3 and of theta4, theta5, e.g. ``("V s^2", "V s^2/m")``."""
    length = "m" if params.units == "SI" else (params.units.partition(",")[2].strip() or "m")
    return f"{torque_unit(params)} s^2", f"{torque_unit(params)} s^2/{length}"


def _finite_or_none(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def run_identification(
    preset: str = "block_spong",
    sensor: str = "ideal",
    excitation: str = "pulse",
    duration: float = 10.0,
    seed: int = 0,
    amplitude: float | None = None,
    width: float = PULSE_WIDTH,
    skip: int = 10,
) -> dict:
    """The whole experiment; a JSON-ready dict (true and identified parameters, errors)."""
    params = pb.PendubotParams.preset(preset)
    env = make_env(preset, sensor, duration)
    try:
        traj = record_trajectory(
            env, excitation, duration=duration, amplitude=amplitude, width=width, seed=seed
        )
    finally:
        env.close()
    result = energy_identification(traj.t, traj.q, traj.dq, traj.tau, g=params.g, skip=skip)
    true = np.array([getattr(params, name) for name in THETA_NAMES])
    rel = (result.theta - true) / true
    unit_a, unit_b = units_of(params)
    return {
        "preset": preset,
        "units": {name: (unit_a if i < 3 else unit_b) for i, name in enumerate(THETA_NAMES)},
        "sensor": traj.sensor,
        "excitation": traj.excitation,
        "duration": float(traj.t[-1]),
        "dt": float(traj.t[1] - traj.t[0]),
        "n_samples": int(traj.t.size),
        "seed": seed,
        "skip": skip,
        "g": params.g,
        "true": {name: float(v) for name, v in zip(THETA_NAMES, true, strict=True)},
        "identified": {name: float(v) for name, v in zip(THETA_NAMES, result.theta, strict=True)},
        "relative_error": {name: float(v) for name, v in zip(THETA_NAMES, rel, strict=True)},
        "max_abs_relative_error": float(np.max(np.abs(rel))),
        "residual": result.residual,
        # inf (no motion at all) is not JSON: None then.
        "relative_residual": _finite_or_none(result.relative_residual),
        "condition_number": _finite_or_none(result.condition_number),
        "n_equations": result.n_equations,
    }


def _fmt(x: float | None, spec: str) -> str:
    return "inf" if x is None else format(x, spec)


def format_report(r: dict) -> str:
    """The printed table of :func:`run_identification`'s result."""
    unit = pb.PendubotParams.preset(r["preset"]).units
    lines = [
        f"Energy-based identification (Block & Spong), preset {r['preset']} ({unit}), "
        f"sensor {r['sensor']}",
        f"excitation: {r['excitation']}; {r['duration']:g} s from near hanging "
        f"(seed {r['seed']}), "
        f"{r['n_samples']} samples every {1e3 * r['dt']:g} ms",
        f"{'parameter':<10} {'true':>10} {'identified':>11} {'rel. error':>11}  unit",
    ]
    for name in THETA_NAMES:
        lines.append(
            f"{name:<10} {r['true'][name]:>10.5f} {r['identified'][name]:>11.5f} "
            f"{100 * r['relative_error'][name]:>+9.2f} %  {r['units'][name]}"
        )
    lines.append(
        f"worst |rel. error| {100 * r['max_abs_relative_error']:.2f} %; least squares: "
        f"{r['n_equations']} equations, relative residual {_fmt(r['relative_residual'], '.2g')}, "
        f"condition number {_fmt(r['condition_number'], '.1f')}"
    )
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m pendubot_gym.lab identify",
        description="Energy-based identification of theta1..theta5 (Block & Spong): drive "
        f"{ENV_ID} open loop, identify, print identified against true parameters.",
    )
    ap.add_argument("--preset", default="block_spong", choices=sorted(pb.PRESETS))
    ap.add_argument("--sensor", default="ideal", choices=["ideal", "encoder"])
    ap.add_argument(
        "--excitation",
        default="pulse",
        choices=list(EXCITATIONS),
        help="open-loop torque: pulse (default: the paper's step switched off after --width "
        "s), step (the paper's), chirp (0.2 to 3 Hz) or multisine",
    )
    ap.add_argument(
        "--amplitude",
        type=float,
        default=None,
        help="torque amplitude in the preset's unit (default: "
        + ", ".join(f"{k} {v:g}" for k, v in DEFAULT_AMPLITUDE.items())
        + " times the torque limit)",
    )
    ap.add_argument(
        "--width", type=float, default=PULSE_WIDTH, help="length of the pulse in s (default 0.6)"
    )
    ap.add_argument(
        "--duration", type=float, default=10.0, help="length of the run in s (10; at most 3600)"
    )
    ap.add_argument("--seed", type=int, default=0, help="seed of the env's start (near hanging)")
    ap.add_argument("--skip", type=int, default=10, help="samples dropped at the start (10)")
    ap.add_argument("--json", metavar="PATH", help="also write the result as JSON to PATH")
    args = ap.parse_args(argv)
    if not (0 < args.duration <= MAX_DURATION):  # not NaN either
        ap.error(f"--duration must be a number of seconds > 0 and at most {MAX_DURATION:g}")
    if args.seed < 0:
        ap.error(f"--seed must be >= 0, got {args.seed}")
    if args.skip < 1:
        ap.error(f"--skip must be a positive number of samples, got {args.skip}")
    if args.json is not None:
        try:
            check_writable(args.json, ".json")
        except ValueError as e:
            ap.error(f"--json: {e}; choose another path")
    try:
        result = run_identification(
            preset=args.preset,
            sensor=args.sensor,
            excitation=args.excitation,
            duration=args.duration,
            seed=args.seed,
            amplitude=args.amplitude,
            width=args.width,
            skip=args.skip,
        )
    except ValueError as e:
        print(f"{ap.prog}: error: {e}", file=sys.stderr)
        return 2
    print(format_report(result))
    if args.json is not None:
        path = write_json_atomic(args.json, result)
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

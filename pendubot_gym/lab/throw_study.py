"""``python -m pendubot_gym.lab throw-study``: how far and how high the paper's controller throws.

A study the paper does not make: the reference controller of PendubotThrow-v0
(output zeroing of the elbow at ``theta2d``, the paper's gains) with the
analytic release (let go when the predicted landing distance, or apex, of a
ball released now peaks), from rest on the zero-dynamics manifold at
``theta1(0) = z0``, ``theta2(0) = theta2d``, over a grid of ``theta2d`` and
``z0``, under the torque limit (20 N m). Where the torque saturates the elbow
is no longer held (the output leaves zero) and the arm whips; the study
reports the best throw overall and the best with the elbow held
(|theta2 - theta2d| < 0.05 rad until the release). Writes ``throw_study.csv``,
``throw_study.png`` and ``throw_study.json`` under ``--out``.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import pendubot_gym  # noqa: F401  (registers the envs)
from pendubot_gym.control.reference import reference_policy
from pendubot_gym.episodes import run_episode
from pendubot_gym.io import atomic_path, check_output_folder, write_json_atomic
from pendubot_gym.models import pendubot as pb

#: The most points of a grid axis the command accepts (2 N_theta2d N_z0 throws).
MAX_POINTS = 1000
#: What the command writes into ``--out``.
OUTPUTS = ("throw_study.csv", "throw_study.png", "throw_study.json")
#: A throw "holds the elbow" when |theta2 - theta2d| stays below this (rad) until the release.
HELD = 0.05


def throw(theta2d: float, z0: float, objective: str, torque_limit: float = 20.0) -> dict:
    """One throw from rest at (z0, theta2d); returns objective, landing x, apex, max |u|."""
    env = gym.make(
        "PendubotThrow-v0",
        release="agent",
        objective=objective,
        theta2d=theta2d,
        torque_limit=torque_limit,
    )
    try:
        ep = run_episode(reference_policy(env), env, options={"state": [z0, theta2d, 0.0, 0.0]})
    finally:
        env.close()
    info = ep["info"]
    released = "release_time" in info
    nan = math.nan
    return {
        "theta2d": theta2d,
        "z0": z0,
        "objective": objective,
        "released": released,
        "diverged": bool(info.get("diverged", False)),
        "value": info["objective"] if released else nan,
        "landing_x": float(info["landing_point"][0]) if released else nan,
        "apex": info["apex_height"] if released else nan,
        "release_time": info["release_time"] if released else nan,
        "max_abs_torque": float(np.abs(ep["torques"]).max()) if len(ep["torques"]) else 0.0,
        # How well the elbow was held: the output y = theta2 - theta2d before the release.
        "max_abs_y": float(np.abs(pb.wrap_angle(ep["states"][:, 1] - theta2d)).max()),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pendubot_gym.lab throw-study", description=__doc__)
    ap.add_argument(
        "--theta2d",
        nargs=3,
        type=float,
        default=[-2.6, -0.4, 12],
        metavar=("MIN", "MAX", "N"),
        help="grid of theta2d (rad)",
    )
    ap.add_argument(
        "--z0",
        nargs=3,
        type=float,
        default=[-1.4, -0.1, 14],
        metavar=("MIN", "MAX", "N"),
        help="grid of the start angle theta1(0) (rad)",
    )
    ap.add_argument("--torque-limit", type=float, default=20.0)
    ap.add_argument("--out", default="runs/throw_study", help="output folder")
    args = ap.parse_args(argv)
    for flag, (lo, hi, n) in (("--theta2d", args.theta2d), ("--z0", args.z0)):
        if not (math.isfinite(lo) and math.isfinite(hi)):
            ap.error(f"{flag}: MIN and MAX must be finite angles (rad), got {lo:g} and {hi:g}")
        if not (1 <= n <= MAX_POINTS and n == int(n)):
            ap.error(f"{flag}: N must be a whole number from 1 to {MAX_POINTS}, got {n:g}")
    if not (0 < args.torque_limit < math.inf):
        ap.error("--torque-limit must be a finite number > 0 (N m)")
    try:
        check_output_folder(args.out, OUTPUTS)
    except ValueError as e:
        ap.error(str(e))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t2 = np.linspace(args.theta2d[0], args.theta2d[1], int(args.theta2d[2]))
    z0 = np.linspace(args.z0[0], args.z0[1], int(args.z0[2]))
    rows = []
    grid = [(a, b, o) for o in ("distance", "height") for a in t2 for b in z0]
    for a, b, o in tqdm(grid, desc="throws", unit="throw"):
        rows.append(throw(float(a), float(b), o, args.torque_limit))

    with atomic_path(f"{args.out}/throw_study.csv") as tmp:
        with open(tmp, "w", newline="", encoding="utf-8") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    best = {}
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    for ax, objective, title in zip(
        axes,
        ("distance", "height"),
        ("landing distance [m]", "apex above joint 1 [m]"),
        strict=True,
    ):
        sel = [r for r in rows if r["objective"] == objective]
        V = np.array([r["value"] for r in sel]).reshape(len(t2), len(z0))
        im = ax.pcolormesh(z0, t2, np.ma.masked_invalid(V), shading="nearest")
        fig.colorbar(im, ax=ax, label=title)
        ok = [r for r in sel if r["released"] and math.isfinite(r["value"])]
        held = [r for r in ok if r["max_abs_y"] < HELD]
        if ok:
            b = max(ok, key=lambda r: r["value"])
            best[objective] = b
            ax.plot(b["z0"], b["theta2d"], "r*", ms=14, label=f"best {b['value']:.2f} m")
        if held:
            h = max(held, key=lambda r: r["value"])
            best[f"{objective}, elbow held"] = h
            ax.plot(
                h["z0"],
                h["theta2d"],
                "wo",
                ms=9,
                mec="k",
                label=f"best with |y| < {HELD:g} rad: {h['value']:.2f} m",
            )
        ax.legend(loc="lower left", fontsize=8)
        ax.set_xlabel("start angle theta1(0) [rad]")
        ax.set_ylabel("theta2d [rad]")
        ax.set_title(f"{objective}: analytic release, |u| <= {args.torque_limit:g} N m")
    fig.tight_layout()
    with atomic_path(f"{args.out}/throw_study.png") as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    paper = throw(-math.pi / 2, -0.59, "distance", args.torque_limit)
    path = write_json_atomic(
        f"{args.out}/throw_study.json",
        {"best": best, "paper_start_distance": paper, "theta2d": t2.tolist(), "z0": z0.tolist()},
    )
    for objective, b in best.items():
        print(
            f"best {objective}: {b['value']:.3f} m at theta2d = {b['theta2d']:.3f} rad, "
            f"theta1(0) = {b['z0']:.3f} rad (release at {b['release_time']:.3f} s, "
            f"max |u| {b['max_abs_torque']:.1f} N m, max |y| {b['max_abs_y']:.3f} rad)"
        )
    print(f"the paper's start (-0.59, -pi/2) with the analytic release: {paper['value']:.3f} m")
    for name in ("throw_study.csv", "throw_study.png"):
        print(f"wrote {args.out}/{name}")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

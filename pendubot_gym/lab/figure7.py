"""``python -m pendubot_gym.lab figure7``: Block & Spong's Figure 7 and the controllability profile.

Swing up to the mid position (the reference: the paper's PFL trajectory, then
the energy law), catch, then step the balanced pose along the equilibrium
manifold by 5 degrees every 2 s, each pose with its own LQR gains and its
holding torque theta4 g cos q1 (gain scheduling). Both directions are run, up
towards q1 = 0 and down towards q1 = -pi, as far as the arm holds. Writes
``figure7.png``, ``controllability.png`` and ``figure7.json`` under ``--out``.
"""

from __future__ import annotations

import argparse
import math
import sys

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import pendubot_gym  # noqa: F401  (registers the envs)
from pendubot_gym.analysis.controllability import controllability_profile
from pendubot_gym.control.balance import SteppedBalance
from pendubot_gym.control.reference import swingup_reference
from pendubot_gym.episodes import run_episode
from pendubot_gym.io import atomic_path, check_output_folder, write_json_atomic
from pendubot_gym.models import pendubot as pb

#: The longest run the command accepts (s of simulated time, each direction).
MAX_DURATION = 3600.0
#: What the command writes into ``--out``.
OUTPUTS = ("figure7.png", "controllability.png", "figure7.json")


def pose_steps(distance: float, step: float) -> int:
    """Poses stepped to, ``step`` (rad) at a time, over ``distance`` (rad) from the mid position."""
    return int(math.floor(abs(distance) / step + 1e-9))


def run_time(distance: float, step: float, period: float) -> float:
    """Length (s) of a run over ``distance`` (rad): 6 s to swing up and catch, then
    ``period`` per pose."""
    return 6.0 + (pose_steps(distance, step) + 1) * period


def run_direction(preset: str, q1_end: float, step: float, period: float) -> dict:
    """One Figure 7 run from the mid position to ``q1_end``; returns the recorded signals."""
    n_steps = pose_steps(q1_end + math.pi / 2, step)
    duration = run_time(q1_end + math.pi / 2, step, period)
    env = gym.make(
        "PendubotSwingUp-v0",
        params=preset,
        target="mid",
        episode_time=duration,
    )
    base = env.unwrapped
    p = base.nominal_params
    balance = SteppedBalance(p, -math.pi / 2, q1_end, base.dt, base.torque_limit, step, period)
    policy = swingup_reference(p, -math.pi / 2, base.dt, base.torque_limit, balance=balance)
    t, ref, mode = [], [], []

    def record(info_before, memory, obs, info):
        t.append(info_before["time"])
        ref.append(balance.reference(memory[0]))
        mode.append(memory[0, 1])

    episode = run_episode(policy, env, seed=0, on_step=record)
    X, U = episode["states"], episode["torques"]
    t, ref, mode = map(np.asarray, (t, ref, mode))
    # A pose is held if, over the last 0.5 s of its window, balancing is on and the
    # arm is within 0.1 rad of it with link 2 within 0.1 rad of vertical.
    held = []
    catch = t[np.argmax(mode == 1)] if np.any(mode == 1) else None
    if catch is not None:
        for k in range(n_steps + 1):
            q_ref = -math.pi / 2 + math.copysign(k * step, q1_end + math.pi / 2)
            w = (t >= catch + (k + 1) * period - 0.5) & (t < catch + (k + 1) * period)
            if not np.any(w):
                break
            e1 = pb.wrap_angle(X[w, 0] - q_ref)
            e2 = pb.wrap_angle(X[w, 0] + X[w, 1] - math.pi / 2)
            if np.all(mode[w] == 1) and np.abs(e1).max() < 0.1 and np.abs(e2).max() < 0.1:
                held.append(q_ref)
            else:
                break
    return {
        "t": t,
        "X": X,
        "U": U,
        "ref": ref,
        "mode": mode,
        "catch_time": catch,
        "held": held,
        "q1_end": q1_end,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pendubot_gym.lab figure7", description=__doc__)
    ap.add_argument(
        "--preset",
        default="block_spong",
        choices=sorted(pb.PRESETS),
        help="parameter preset (default block_spong)",
    )
    ap.add_argument("--step-deg", type=float, default=5.0, help="pose step in degrees (default 5)")
    ap.add_argument("--period", type=float, default=2.0, help="seconds per pose (default 2)")
    ap.add_argument(
        "--max-deg",
        type=float,
        default=89.0,
        help="farthest step from the mid position, degrees (default 89)",
    )
    ap.add_argument("--out", default="runs/figure7", help="output folder (default runs/figure7)")
    args = ap.parse_args(argv)
    step_ok = 0 < math.radians(args.step_deg) and args.step_deg <= args.max_deg <= 180
    if not step_ok or not (0 < args.period < math.inf):
        ap.error("need 0 < --step-deg <= --max-deg <= 180 and a finite --period > 0")
    duration = run_time(math.radians(args.max_deg), math.radians(args.step_deg), args.period)
    if duration > MAX_DURATION:
        ap.error(
            f"each run would last {duration:.6g} s (6 s, then --period per pose): at most "
            f"{MAX_DURATION:g} s; take a larger --step-deg or a shorter --period"
        )
    try:
        check_output_folder(args.out, OUTPUTS)
    except ValueError as e:
        ap.error(str(e))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    params = pb.PendubotParams.preset(args.preset)
    step = math.radians(args.step_deg)
    ends = {
        "up (towards q1 = 0)": -math.pi / 2 + math.radians(args.max_deg),
        "down (towards q1 = -pi)": -math.pi / 2 - math.radians(args.max_deg),
    }
    runs = {
        name: run_direction(args.preset, end, step, args.period)
        for name, end in tqdm(ends.items(), desc="figure 7", unit="run")
    }

    fig, axes = plt.subplots(3, len(runs), figsize=(12, 8), sharex="col", squeeze=False)
    for j, (name, r) in enumerate(runs.items()):
        ax = axes[:, j]
        ax[0].plot(r["t"], np.degrees(r["X"][:, 0]), label="q1")
        ax[0].plot(r["t"], np.degrees(r["ref"]), "--", label="pose reference")
        ax[0].set_ylabel("q1 [deg]")
        ax[0].set_title(name)
        ax[0].legend(loc="best", fontsize=8)
        ax[1].plot(r["t"], np.degrees(pb.wrap_angle(r["X"][:, 0] + r["X"][:, 1] - math.pi / 2)))
        ax[1].set_ylabel("link 2 from vertical [deg]")
        ax[1].set_ylim(-30, 30)
        ax[2].plot(r["t"], r["U"], lw=0.7)
        ax[2].set_ylabel("u [V]" if params.units.startswith("V") else "u [N m]")
        ax[2].set_xlabel("t [s]")
    fig.suptitle(
        f"Figure 7: balancing along the equilibrium manifold ({args.preset}, "
        f"{args.step_deg:g} deg every {args.period:g} s)"
    )
    fig.tight_layout()

    q1 = np.concatenate(
        [
            np.linspace(-np.pi, np.pi, 721),
            np.concatenate(
                [s * np.logspace(-6, -1, 60) + c for c in (0.0, np.pi, -np.pi) for s in (-1, 1)]
            ),
        ]
    )
    q1 = np.unique(q1[(q1 >= -np.pi) & (q1 <= np.pi)])
    prof = controllability_profile(params, q1)
    fig2, ax2 = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    ax2[0].semilogy(np.degrees(q1), prof["condition_number"])
    ax2[0].set_ylabel("cond [B AB A^2B A^3B]")
    ax2[0].set_title(f"Controllability along the manifold ({args.preset})")
    ax2[1].semilogy(np.degrees(q1), np.maximum(prof["pbh_distance"], 1e-16))
    ax2[1].set_ylabel("PBH distance min sv [A - lambda I, B]")
    ax2[1].set_xlabel("q1 of the equilibrium [deg]")
    for a in ax2:
        for c in (-180, 0, 180):
            a.axvline(c, color="grey", lw=0.5)
    fig2.tight_layout()

    out = {}
    for fname, f in (("figure7.png", fig), ("controllability.png", fig2)):
        with atomic_path(f"{args.out}/{fname}") as tmp:
            f.savefig(tmp, format="png", dpi=110)
        out[fname] = f"{args.out}/{fname}"
    plt.close("all")
    summary = {
        "preset": args.preset,
        "step_deg": args.step_deg,
        "period_s": args.period,
        "runs": {
            name: {
                "catch_time_s": r["catch_time"],
                "held_q1_deg": [round(math.degrees(q), 3) for q in r["held"]],
                "max_abs_torque": float(np.abs(r["U"]).max()),
            }
            for name, r in runs.items()
        },
        "controllability": {
            "q1_deg": np.degrees(prof["q1"]).round(6).tolist(),
            "condition_number": [
                None if not np.isfinite(c) else float(c) for c in prof["condition_number"]
            ],
            "pbh_distance": prof["pbh_distance"].tolist(),
        },
    }
    path = write_json_atomic(f"{args.out}/figure7.json", summary)
    for name, r in runs.items():
        held = r["held"]
        rng = f"{math.degrees(held[0]):.0f} to {math.degrees(held[-1]):.0f} deg" if held else "none"
        print(
            f"{name}: caught at {r['catch_time']} s; held poses {rng} ({len(held)} poses), "
            f"max |u| {np.abs(r['U']).max():.2f}"
        )
    degs = (90, 45, 10, 1, -1, -10, -45, -90, -179)
    near = controllability_profile(params, np.radians(degs))
    print("q1 [deg]            " + " ".join(f"{d:>8g}" for d in degs) + "        0")
    print(
        "cond(ctrb matrix)   "
        + " ".join(f"{c:8.3g}" for c in near["condition_number"])
        + "      inf"
    )
    print(
        "PBH distance        " + " ".join(f"{c:8.2g}" for c in near["pbh_distance"]) + "        0"
    )
    for f in out.values():
        print(f"wrote {f}")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

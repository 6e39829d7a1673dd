"""How high a RealAIGym score the LQR's basin catch allows, how precisely the
optimised profile must be aimed open loop, and how TVLQR holds it.

A study of :mod:`pendubot_gym.realaigym.profile`: the optimised 12-knot
swing-up profile then the basin catch, scored on the protocol (from exactly
hanging on the nominal model, ``profile_rollout``), then with its knots perturbed
by Gaussian noise; then the profile and catch against its TVLQR
(``profile_tvlqr``, in the protocol's env), from perturbed starts and with
every mass of the arm scaled::

    python -m pendubot_gym.realaigym profile [--draws 20]
"""

from __future__ import annotations

import argparse

import numpy as np

from pendubot_gym.realaigym import protocol as ra
from pendubot_gym.realaigym.profile import KNOTS, profile_scored, profile_tvlqr


def score(knots=KNOTS, start=ra.HANGING, plant=None) -> float:
    """The protocol's score of the profile then the basin catch (``profile_scored``)."""
    return profile_scored(knots, start, plant)["score"]


def tvlqr(start=None, plant=None) -> float:
    """The protocol's score of the profile tracked by TVLQR, in the protocol's env."""
    return ra.run_protocol(profile_tvlqr, start=start, plant=plant)["score"]


def summary(scores) -> str:
    s = np.asarray(scores)
    ok = s > 0
    mean = f"{s[ok].mean():.3f}" if ok.any() else "-"
    return f"success {ok.mean():4.0%}, mean score of the successes {mean}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m pendubot_gym.realaigym profile", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--draws", type=int, default=20, help="random draws per row")
    args = parser.parse_args(argv)
    if args.draws < 1:
        parser.error(f"--draws must be at least 1, got {args.draws}")
    out = profile_scored()
    c = out["criteria"]
    print(f"profile: score {out['score']:.4f} " + ", ".join(f"{k} {c[k]:.4g}" for k in ra.CRITERIA))
    rng = np.random.default_rng(0)
    for sigma in (0.001, 0.01, 0.05):
        s = [score(KNOTS + rng.normal(0.0, sigma, KNOTS.shape)) for _ in range(args.draws)]
        print(f"knots + N(0, {sigma} N m): {summary(s)}")
    for half in (0.05, 0.1):
        starts = [
            np.array(ra.HANGING) + np.r_[rng.uniform(-half, half, 2), 0.0, 0.0]
            for _ in range(args.draws)
        ]
        print(
            f"start angles + U(-{half}, {half}) rad: profile and catch "
            f"{summary([score(start=x0) for x0 in starts])}; "
            f"TVLQR {summary([tvlqr(start=x0) for x0 in starts])}"
        )
    for mass in (0.8, 0.9, 1.1, 1.2):
        plant = {"mass": mass}
        print(
            f"masses x {mass}: score of the profile and catch {score(plant=plant):.3f}, "
            f"TVLQR {tvlqr(plant=plant):.3f}"
        )
    return 0

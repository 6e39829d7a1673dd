"""How high a RealAIGym score the LQR's basin catch allows, and how precisely it must be aimed.

A study, not a policy of the package: a swing-up torque that is piecewise linear
through 12 knots 0.1 s apart (found by CMA-ES on the protocol's score, starting
from the shipped SAC agent's torque; the search itself is not shipped), then the
LQR from the first 2 ms step at which :class:`~pendubot_gym.control.balance.LQRBasin`
predicts that it holds the arm (exit windows 1.0, 1.6 rad, 1.5 s), its torque
blended from the profile's with the 50 ms decay TorqueRate uses. It runs in the
protocol's own env and scoring (``realaigym.run_protocol``), then again with the
knots perturbed by Gaussian noise to show how sharp the optimum is::

    python baselines/realaigym_profile.py [--draws 20]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from pendubot_gym.analysis import realaigym as ra
from pendubot_gym.control.balance import LQRBalance, LQRBasin
from pendubot_gym.models import pendubot as pb
from pendubot_gym.wrappers.torque_rate import CATCH_TAU

#: N m at t = 0, 0.1, ..., 1.1 s; held at the last value after 1.1 s.
KNOTS = np.array([
    -0.6224243712786119, -0.4648023788322462, -0.4933456573926378, -0.638701218587812,
    -0.43927498246193863, 0.3741972593415994, 1.6793585334089585, 2.7285148759838194,
    3.0366369175026193, 2.441349657747196, 1.2770460142637603, 0.30190776390372775,
])  # fmt: skip
KNOT_TIMES = np.linspace(0.0, 1.1, len(KNOTS))
EXIT_WINDOWS = (1.0, 1.6)


class ProfileThenLQR:
    """The profile until the basin test says the LQR holds, then the blended LQR."""

    def __init__(self, env, knots):
        self.sim = env.unwrapped._sim  # the exact state (the protocol has no sensor)
        self.knots, self.k, self.t_catch, self.offset, self.u = knots, 0, None, 0.0, None
        p = pb.as_params("realaigym")
        self.lqr = LQRBalance(p, math.pi / 2, ra.DT, env.unwrapped.torque_limit)
        self.holds = LQRBasin(self.lqr, 1.5, 1, EXIT_WINDOWS)
        self.limit = env.unwrapped.torque_limit

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        x, t = self.sim.x.copy(), self.k * ra.DT
        self.k += 1
        profile = float(np.interp(t, KNOT_TIMES, self.knots))
        if self.t_catch is None:
            e = self.lqr.error(x)
            inside = abs(e[0]) <= EXIT_WINDOWS[0] and abs(e[1]) <= EXIT_WINDOWS[1]
            if inside and self.holds(x):
                last = profile if self.u is None else self.u  # the torque applied last
                self.t_catch, self.offset = t, last - self.lqr.torque(x)
        if self.t_catch is None:
            u = profile
        else:
            decay = math.exp(-(t - self.t_catch) / CATCH_TAU)
            u = self.lqr.torque(x) + self.offset * decay
        self.u = min(max(u, -self.limit), self.limit)
        return np.array([self.u / self.limit]), state


def score(knots) -> dict:
    return ra.run_protocol(lambda env: ProfileThenLQR(env, knots))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=20, help="perturbed profiles per noise level")
    args = parser.parse_args(argv)
    out = score(KNOTS)
    c = out["criteria"]
    print(f"profile: score {out['score']:.4f} " + ", ".join(f"{k} {c[k]:.4g}" for k in ra.CRITERIA))
    rng = np.random.default_rng(0)
    for sigma in (0.001, 0.01, 0.05):
        s = np.array(
            [score(KNOTS + rng.normal(0.0, sigma, KNOTS.shape))["score"] for _ in range(args.draws)]
        )
        ok = s > 0
        mean = f"{s[ok].mean():.3f}" if ok.any() else "-"
        print(
            f"knots + N(0, {sigma} N m): success {ok.mean():.0%} of {args.draws}, "
            f"mean score of the successes {mean}"
        )


if __name__ == "__main__":
    main()

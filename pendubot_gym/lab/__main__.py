"""``python -m pendubot_gym.lab <experiment> [options]``: the lab experiments as commands."""

from __future__ import annotations

import importlib
import sys

EXPERIMENTS = {
    "identify": (
        "pendubot_gym.lab.identify",
        "energy-based parameter identification (Block & Spong)",
    ),
    "pd-study": (
        "pendubot_gym.lab.pd_study",
        "joint-1 PD tuning and gravity compensation (lab 3.1-3.2)",
    ),
    "figure7": ("pendubot_gym.lab.figure7", "balancing along the equilibrium manifold (Figure 7)"),
    "throw-study": ("pendubot_gym.lab.throw_study", "throw distance and apex vs theta2d and start"),
    "phase-portrait": (
        "pendubot_gym.lab.throw_portrait",
        "zero-dynamics phase portrait (Figure 2)",
    ),
    "randomized-balance": (
        "pendubot_gym.lab.randomized_balance",
        "holding the top under the randomized condition, part by part",
    ),
}


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help") or argv[0] not in EXPERIMENTS:
        lines = ["usage: python -m pendubot_gym.lab <experiment> [options]", "", "experiments:"]
        lines += [f"  {name:<18} {desc}" for name, (_, desc) in EXPERIMENTS.items()]
        if argv and argv[0] not in ("-h", "--help"):
            print("\n".join(lines) + "\n", file=sys.stderr)
            print(
                f"python -m pendubot_gym.lab: error: unknown experiment {argv[0]!r}; choose "
                f"one of {', '.join(EXPERIMENTS)}",
                file=sys.stderr,
            )
            return 2
        print("\n".join(lines))
        return 0
    module = importlib.import_module(EXPERIMENTS[argv[0]][0])
    return module.main(argv[1:])


if __name__ == "__main__":
    sys.exit(main())

"""``python -m pendubot_gym.realaigym <command> [options]``: RealAIGym studies and scoring.

The protocol's own episode is ``python -m pendubot_gym.evaluate --protocol realaigym-v2``.
"""

from __future__ import annotations

import sys

from pendubot_gym.realaigym import conditions, profile_study, score_csv

STUDIES = {
    "conditions": (conditions.main, "the controllers and shipped agents under model error"),
    "profile": (profile_study.main, "how precisely the optimised profile must be aimed"),
    "score": (score_csv.main, "the protocol's criteria and score of trajectory CSV files"),
}


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    usage = ["usage: python -m pendubot_gym.realaigym <command> [options]", "", "commands:"]
    usage += [f"  {name:<11} {desc}" for name, (_, desc) in STUDIES.items()]
    if not argv or argv[0] in ("-h", "--help"):
        print("\n".join(usage))
        return 0
    if argv[0] not in STUDIES:
        print("\n".join(usage) + "\n", file=sys.stderr)
        print(
            f"python -m pendubot_gym.realaigym: error: unknown command {argv[0]!r}; choose "
            f"one of {', '.join(STUDIES)}",
            file=sys.stderr,
        )
        return 2
    return STUDIES[argv[0]][0](argv[1:])


if __name__ == "__main__":
    sys.exit(main())

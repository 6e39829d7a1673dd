"""``python -m pendubot_gym.realaigym <study> [options]``: the RealAIGym studies as commands.

The protocol's own episode is ``python -m pendubot_gym.evaluate --protocol realaigym-v2``.
"""

from __future__ import annotations

import sys

from pendubot_gym.realaigym import conditions, profile_study

STUDIES = {
    "conditions": (conditions.main, "the controllers and shipped agents under model error"),
    "profile": (profile_study.main, "how precisely the optimised profile must be aimed"),
}


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    usage = ["usage: python -m pendubot_gym.realaigym <study> [options]", "", "studies:"]
    usage += [f"  {name:<11} {desc}" for name, (_, desc) in STUDIES.items()]
    if not argv or argv[0] in ("-h", "--help"):
        print("\n".join(usage))
        return 0
    if argv[0] not in STUDIES:
        print(f"unknown study {argv[0]!r}\n", file=sys.stderr)
        print("\n".join(usage), file=sys.stderr)
        return 2
    return STUDIES[argv[0]][0](argv[1:])


if __name__ == "__main__":
    sys.exit(main())

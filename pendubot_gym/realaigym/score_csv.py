"""``python -m pendubot_gym.realaigym score FILE.csv [...]``: the protocol's criteria and
score of trajectories read from CSV files (ours, or the leaderboard's ``sim_swingup.csv``).

Each file is read by :func:`~pendubot_gym.realaigym.protocol.read_trajectory_csv` and
scored by :func:`~pendubot_gym.metrics.realaigym_criteria` and
:func:`~pendubot_gym.metrics.realaigym_score`; ``--json`` writes them (atomically; a
``.json`` path, checked before any file is read).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from pendubot_gym.io import check_writable, write_json_atomic
from pendubot_gym.realaigym.protocol import CRITERIA, criteria, read_trajectory_csv, score


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m pendubot_gym.realaigym score", description=__doc__.splitlines()[0]
    )
    ap.add_argument("csv", nargs="+", help="trajectory files (.csv or .csv.gz)")
    ap.add_argument("--json", metavar="PATH", help="write the criteria and scores")
    args = ap.parse_args(argv)
    if args.json is not None:
        try:
            check_writable(args.json, ".json")
        except ValueError as e:
            ap.error(f"--json: {e}; choose another path")
    rows = []
    for path in args.csv:
        try:
            with np.errstate(over="ignore", invalid="ignore"):
                c = criteria(*read_trajectory_csv(path))
        except (OSError, ValueError) as e:
            ap.error(str(e))
        overflow = [k for k, v in c.items() if not math.isfinite(v)]
        if overflow:
            ap.error(f"{path}: {', '.join(overflow)} overflow: its values are too large")
        rows.append({"file": path, "criteria": c, "score": score(c)})
    print(f"{'file':<40} {'success':>7} " + " ".join(f"{k:>17}" for k in CRITERIA) + "  score")
    for r in rows:
        c = r["criteria"]
        print(
            f"{r['file'][-40:]:<40} {int(c['success']):>7} "
            + " ".join(f"{c[k]:17.6g}" for k in CRITERIA)
            + f"  {r['score']:.4f}"
        )
    if args.json is not None:
        print(f"wrote {write_json_atomic(args.json, {'trajectories': rows})}")
    return 0

"""``python -m pendubot_gym.reproduce [--json PATH]``: the papers' numbers, recomputed."""

from __future__ import annotations

import argparse
import sys

from pendubot_gym.analysis.balance import block_spong_rows
from pendubot_gym.analysis.pivot import cyclic_variable_rows
from pendubot_gym.analysis.published import Row
from pendubot_gym.analysis.throw import zero_dynamics_rows
from pendubot_gym.io import check_writable, write_json_atomic


def reproduction_table() -> list[Row]:
    """Every reproduced number of every paper."""
    return block_spong_rows() + zero_dynamics_rows() + cyclic_variable_rows()


def format_table(rows) -> str:
    head = (
        f"{'paper':<20} {'where':<22} {'quantity':<16} {'published':>11} {'ours':>13} "
        f"{'diff':>10}  ok"
    )
    lines = [head, "-" * len(head)]
    known = []
    for r in rows:
        if r.known_wrong and not r.ok:
            status = f"no, known misprint [{len(known) + 1}]"
            known.append(r.known_wrong)
        else:
            status = "yes" if r.ok else "NO"
        lines.append(
            f"{r.paper:<20} {r.where:<22} {r.quantity:<16} {r.published:>11.{r.decimals}f} "
            f"{r.ours:>13.{r.decimals + 2}f} {r.difference:>10.1e}  {status}"
        )
    n_ok = sum(r.ok for r in rows)
    lines.append(f"{n_ok} of {len(rows)} published numbers reproduced to their printed precision")
    for i, why in enumerate(known, 1):
        lines.append(f"[{i}] {why}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pendubot_gym.reproduce", description=__doc__)
    ap.add_argument("--json", metavar="PATH", help="also write the table as JSON to PATH")
    args = ap.parse_args(argv)
    if args.json is not None:
        try:
            check_writable(args.json, ".json")
        except ValueError as e:
            ap.error(f"--json: {e}; choose another path")
    rows = reproduction_table()
    print(format_table(rows))
    if args.json is not None:
        path = write_json_atomic(args.json, [r.as_dict() for r in rows])
        print(f"wrote {path}")
    return 0 if all(r.as_expected for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())

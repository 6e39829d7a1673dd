"""The RealAIGym arm's controllers and shipped agents under the model-error conditions.

Each policy runs ``--episodes`` episodes per condition of
:data:`pendubot_gym.wrappers.CONDITIONS` on the protocol's arm (``realaigym``
preset, 6 N m, RK4 at 2 ms, 10 s), from the env's seeded noisy starts (+-0.05
rad, +-0.05 rad/s; episode ``i`` uses seed ``--seed + i`` for every policy), and
is scored by the protocol's criteria (:func:`pendubot_gym.realaigym.protocol.play_episode`):
success (the tip above 0.9 (l1 + l2) to the end) and the score. Policies:
``reference-fast`` (the paper's energy swing-up with faster gains and its LQR),
``tvlqr`` (the optimised profile tracked by TVLQR) and the agents shipped in
``baselines/models/realaigym/``. Writes a JSON file (atomically) and prints a
markdown table (default ``baselines/realaigym_conditions.json``)::

    python -m pendubot_gym.realaigym conditions [--episodes 20] [--models DIR] [--out PATH]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from tqdm import tqdm

from pendubot_gym.agents import baselines_dir, load_agent, models_dir
from pendubot_gym.io import check_writable, write_json_atomic
from pendubot_gym.metrics import wilson_interval
from pendubot_gym.realaigym import protocol as ra
from pendubot_gym.realaigym.policies import POLICIES
from pendubot_gym.realaigym.scoring import MODELS_TASK, protocol_agent_env
from pendubot_gym.wrappers import CONDITIONS, make_condition_env

CONTROLLERS = ("reference-fast", "tvlqr")


def policies(models: Path) -> list[tuple[str, object, object]]:
    """(name, make_env(condition), make_policy(env)) of every policy compared."""
    out = []
    for name in CONTROLLERS:
        out.append(
            (
                name,
                lambda c: make_condition_env("PendubotSwingUp-v0", c, **ra.ENV_KWARGS),
                lambda env, name=name: POLICIES[name](env),
            )
        )
    for name in ("scratch", "residual"):
        loaded = load_agent(models, MODELS_TASK, name)
        if loaded is not None:
            model, meta = loaded
            out.append(
                (
                    f"{meta['algo'].upper()} {name}",
                    lambda c, meta=meta: protocol_agent_env(meta, c),
                    lambda env, model=model: model,
                )
            )
    return out


def run(episodes: int, seed: int, compared: list[tuple[str, object, object]]) -> list[dict]:
    """Rows of ``compared`` (:func:`policies`) under every condition."""
    rows = []
    todo = [(p, c) for p in compared for c in CONDITIONS]
    for (name, make_env, make_pol), condition in tqdm(todo, desc="policy x condition"):
        env = make_env(condition)
        try:
            policy = make_pol(env)
            scores = [ra.play_episode(policy, env, seed=seed + i)["score"] for i in range(episodes)]
        finally:
            env.close()
        s = np.array(scores)
        ok = int((s > 0).sum())
        rows.append(
            {
                "policy": name,
                "condition": condition,
                "episodes": episodes,
                "success_rate": ok / episodes,
                "success_ci95": wilson_interval(ok, episodes),
                "score_mean": float(s.mean()),
                "score_mean_of_successes": float(s[s > 0].mean()) if ok else None,
            }
        )
    return rows


def markdown(rows: list[dict]) -> str:
    names = list(dict.fromkeys(r["policy"] for r in rows))
    lines = [
        "| condition | " + " | ".join(names) + " |",
        "| --- | " + " | ".join("---" for _ in names) + " |",
    ]
    for c in CONDITIONS:
        cells = []
        for n in names:
            r = next(r for r in rows if r["policy"] == n and r["condition"] == c)
            lo, hi = r["success_ci95"]
            cells.append(f"{r['success_rate']:.0%} [{lo:.0%}, {hi:.0%}], {r['score_mean']:.3f}")
        lines.append(f"| `{c}` | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m pendubot_gym.realaigym conditions", description=__doc__.splitlines()[0]
    )
    ap.add_argument("--episodes", type=int, default=20, help="episodes per condition (default 20)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the first episode (default 0)")
    ap.add_argument("--models", help="the shipped agents' folder (default baselines/models)")
    ap.add_argument(
        "--out", help="the JSON file to write (default baselines/realaigym_conditions.json)"
    )
    args = ap.parse_args(argv)
    if args.episodes < 1:
        ap.error("--episodes must be at least 1")
    if args.seed < 0:
        ap.error(f"--seed must be >= 0, got {args.seed}")
    if args.models is not None and not Path(args.models).is_dir():
        ap.error(f"--models {args.models}: no such folder")
    out = Path(args.out) if args.out is not None else baselines_dir() / "realaigym_conditions.json"
    try:
        check_writable(out, ".json")
    except ValueError as e:
        ap.error(f"--out: {e}; choose another path")
    try:
        compared = policies(models_dir(args.models))
    except ValueError as e:  # a shipped agent that does not load
        ap.error(f"--models: {e}")
    rows = run(args.episodes, args.seed, compared)
    path = write_json_atomic(
        out, {"episodes": args.episodes, "seed": args.seed, "env_kwargs": ra.ENV_KWARGS,
                   "rows": rows}
    )  # fmt: skip
    print("success [95 % interval], mean score (failures score 0):\n")
    print(markdown(rows))
    print(f"\nwrote {path}")
    return 0

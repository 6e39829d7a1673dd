"""``python -m train ship RUN_DIR --name scratch|residual [--model best|final|ZIP --steps N]
[--models DIR] [--task T] [--replace]`` (also ``python -m train.ship``): copy a trained run's
model (or a copy of one of its checkpoints, ``ZIP``, taken at step ``N``) into
``<models>/<task>/<name>.zip`` (``<models>``: :func:`pendubot_gym.agents.models_dir`,
``baselines/models``; ``<task>``: the env id unless given, e.g. ``realaigym``) with its
metadata (``<name>.json``: env id, algorithm, residual scale, env kwargs and wrapper,
training condition, steps, wall-clock time, versions, evaluations, the observation
statistics of a run trained behind VecNormalize, and for a run started from a trained
agent (``init_model``) that agent's lineage, ``init_from``), for the comparison suite.
An agent shipped already is replaced only with ``--replace``."""

from __future__ import annotations

import argparse
import json
import pickle
import shutil
import sys
from pathlib import Path

import yaml

from pendubot_gym.agents import models_dir as default_models_dir
from pendubot_gym.agents import normalization_stats
from pendubot_gym.io import atomic_path, write_json_atomic
from train.eval_records import best_row, read_evaluations

#: The source tree ``train/`` lives in: where a relative ``init_model`` is looked for
#: when it is not found from the working directory (:func:`_lineage`).
SOURCE_ROOT = Path(__file__).resolve().parents[1]
MAX_BYTES = 5 * 1024 * 1024


def ship(
    run_dir,
    name: str,
    model: str = "best",
    models_dir=None,
    task: str | None = None,
    steps: int | None = None,
    replace: bool = False,
) -> list[Path]:
    """Copy ``<run_dir>/<model>_model.zip`` (``model`` best or final) or the checkpoint
    copy ``model`` (a .zip path, taken at step ``steps``) and write its metadata;
    returns the paths. ``models_dir``: the models folder (default
    :func:`pendubot_gym.agents.models_dir`). An agent shipped already under that
    name is a ValueError unless ``replace``."""
    run_dir = Path(run_dir)
    for needed in ("config.yml", "summary.json"):
        if not (run_dir / needed).is_file():
            raise ValueError(
                f"{run_dir} is not a finished run folder (it has no {needed}): "
                "give the --out of a python -m train run that ended"
            )
    cfg = yaml.safe_load((run_dir / "config.yml").read_text())
    summary = json.loads((run_dir / "summary.json").read_text())
    kept = model.endswith(".zip")
    if not kept and model not in ("best", "final"):
        raise ValueError(f"--model must be best, final or a .zip, got {model!r}")
    if kept != (steps is not None):
        raise ValueError("a checkpoint .zip needs --steps (its step), best and final do not")
    src = Path(model) if kept else run_dir / f"{model}_model.zip"
    if kept and cfg["config"].get("normalize"):
        raise ValueError("a checkpoint of a run with normalize: true has no statistics to ship")
    if not src.exists():
        raise ValueError(f"no {src}")
    if src.stat().st_size > MAX_BYTES:
        raise ValueError(
            f"{src} is {src.stat().st_size / 1e6:.1f} MB, over the 5 MB a model may take"
        )
    out = default_models_dir(models_dir or None)
    folder = out / (task or cfg["env_id"])
    c = cfg["config"]
    evaluations = read_evaluations(run_dir)
    best = best_row(evaluations, c)
    meta = {
        "env_id": cfg["env_id"],
        "observation_normalization": _normalization(run_dir, model, c),
        "algo": cfg["algo"],
        "residual": cfg["residual"],
        "residual_scale": c.get("residual_scale"),
        "residual_gate": c.get("residual_gate"),
        "env_kwargs": c.get("env_kwargs", {}),
        "env_wrapper": c.get("env_wrapper"),
        "condition": c.get("condition", "nominal"),
        "timesteps": summary["num_timesteps"],
        "wall_time_min": round(summary["wall_time_s"] / 60.0, 1),
        "model": Path(model).name if kept else model,
        "model_timesteps": (
            int(steps)
            if kept
            else summary["num_timesteps"]
            if model == "final" or best is None
            else best["num_timesteps"]
        ),
        "seed": cfg["seed"],
        "config": c,
        "config_history": cfg.get("history", []),
        "versions": cfg["versions"],
        "evaluations": evaluations,
        "init_from": _lineage(c),
    }
    target = folder / f"{name}.zip"
    if target.exists() and not replace:
        raise ValueError(f"{target} is shipped already: give --replace to replace it")
    folder.mkdir(parents=True, exist_ok=True)
    with atomic_path(target) as tmp:
        shutil.copyfile(src, tmp)
    return [target, write_json_atomic(folder / f"{name}.json", meta)]


def _lineage(config: dict) -> dict | None:
    """The trained agent a run started from (its ``init_model``), None for a run from
    its own start. For a run's best or final model: that run's folder, the model's
    step and the training wall-clock time up to it (the evaluation row of that step),
    the run's configuration at that step, its history and, in turn, its own
    ``init_from`` (the time of a lineage is the sum of its stages' up to the model
    each next one started from); for another file, its path only."""
    init = config.get("init_model")
    if not init:
        return None
    path = Path(init) if Path(init).exists() else SOURCE_ROOT / init
    run_dir = path.parent
    if not (run_dir / "config.yml").exists():  # an agent from outside a run folder
        return {"model": str(path)}
    cfg = yaml.safe_load((run_dir / "config.yml").read_text())
    evaluations = read_evaluations(run_dir)
    if path.name == "best_model.zip":
        row = best_row(evaluations, cfg["config"])
    elif path.name == "final_model.zip":
        row = evaluations[-1] if evaluations else None
    else:
        row = None
    if row is None:
        raise ValueError(f"init_model {init}: no evaluation of it in {run_dir}")
    # The configuration in force at the model's step (a resume may have changed it since).
    history = cfg.get("history", [])
    config = next(
        (h["config"] for h in history if h["until_timestep"] >= row["num_timesteps"]),
        cfg["config"],
    )
    return {
        "run": str(run_dir),
        "model": path.name,
        "model_timesteps": row["num_timesteps"],
        "wall_time_min": round(row["wall_time_s"] / 60.0, 1),
        "evaluation": row,
        "config": config,
        "config_history": history,
        "init_from": _lineage(config),
    }


def _normalization(run_dir: Path, model: str, config: dict) -> dict | None:
    """The observation statistics of a run trained behind VecNormalize (``normalize:
    true``), as :func:`pendubot_gym.agents.load_agent` applies them: ``mean``,
    ``var`` (lists, the observation's shape), ``epsilon``, ``clip``; None otherwise."""
    if not config.get("normalize"):
        return None
    path = run_dir / f"{model}_vecnormalize.pkl"
    if not path.exists():
        raise ValueError(f"{run_dir} normalises observations but has no {path.name}")
    with open(path, "rb") as f:
        return normalization_stats(pickle.load(f))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m train ship", description=__doc__.splitlines()[0])
    ap.add_argument("run_dir")
    ap.add_argument("--name", required=True, choices=["scratch", "residual"])
    ap.add_argument("--model", default="best", help="best, final, or a checkpoint's .zip")
    ap.add_argument("--steps", type=int, help="the step of a checkpoint .zip")
    ap.add_argument("--models", help="models folder (default baselines/models)")
    ap.add_argument("--task", help="subfolder of the models folder (default: the env id)")
    ap.add_argument("--replace", action="store_true", help="replace an agent shipped already")
    args = ap.parse_args(argv)
    try:
        paths = ship(
            args.run_dir, args.name, args.model, args.models, args.task, args.steps, args.replace
        )
    except (ValueError, FileNotFoundError) as e:
        ap.error(str(e))
    except OSError as e:  # a models folder it may not write: nothing shipped
        ap.exit(1, f"{ap.prog}: error: {e}; nothing was shipped\n")
    for p in paths:
        print(f"wrote {p}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

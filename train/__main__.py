"""``python -m train``: train an agent on a pendubot_gym env with stable-baselines3.

    python -m train --env PendubotSwingUp-v0 --algo sac [--residual] [--timesteps N]
        [--seed S] [--n-envs K] [--condition C] [--config PATH] [--hp key=value ...] [--out DIR]
        [--resume] [--no-progress]
    python -m train ship RUN_DIR --name scratch|residual ...     (train.ship)
    python -m train distill TEACHER_RUN [--switch] ...            (train.distill)

Hyperparameters come from ``baselines/hyperparams/<algo>.yml`` (or ``--config``):
the section of the env over the ``default`` section; ``--timesteps``,
``--n-envs`` and ``--hp key=value`` override them (the run keys:
:class:`train.config.RunConfig`). The run folder (default
``runs/train/<env>-<algo>[-residual]-s<seed>``) is described in
:mod:`train.run`. Ctrl-C (or SIGTERM) writes a checkpoint and stops;
``--resume`` continues from it. Bad input (a key, a value, a folder that holds
another run or none to resume) exits with code 2 and one line saying what is wrong.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from train.config import ALGOS, load_config, parse_overrides
from train.run import Run, run_contents

#: ``python -m train <command> ...``: the module whose ``main(argv)`` runs it.
COMMANDS = {
    "ship": "train.ship",  # ship a run's model into the models folder
    "distill": "train.distill",  # distil a privileged residual teacher (DAgger)
}


def parse(argv: list[str]) -> tuple[argparse.ArgumentParser, argparse.Namespace, dict]:
    """The parser, the arguments and the run's configuration of a command line
    (``--hp`` may be given several times; every override applies, the last of a key wins)."""
    ap = argparse.ArgumentParser(
        prog="python -m train",
        description=__doc__.splitlines()[0],
        epilog="commands: python -m train ship --help (ship a run's model), "
        "python -m train distill --help (distil a privileged residual teacher)",
    )
    ap.add_argument("--env", required=True, help="env id, e.g. PendubotSwingUp-v0")
    ap.add_argument("--algo", required=True, help=f"one of {', '.join(ALGOS)}")
    ap.add_argument("--residual", action="store_true", help="learn a residual on the reference")
    ap.add_argument("--timesteps", type=int, help="total environment steps (n_timesteps)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--n-envs", type=int, help="parallel training envs (n_envs)")
    ap.add_argument(
        "--condition",
        help="model-error condition of the training envs (randomized = domain randomisation)",
    )
    ap.add_argument("--config", help="a hyperparameter YAML file instead of baselines/hyperparams")
    ap.add_argument(
        "--hp", nargs="+", action="extend", default=[], metavar="KEY=VALUE", help="overrides"
    )
    ap.add_argument("--out", help="run folder")
    ap.add_argument("--resume", action="store_true", help="continue the run in --out")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    try:
        overrides = parse_overrides(args.hp)
        if args.timesteps is not None:
            overrides["n_timesteps"] = args.timesteps
        if args.n_envs is not None:
            overrides["n_envs"] = args.n_envs
        if args.condition is not None:
            overrides["condition"] = args.condition
        config = load_config(args.env, args.algo, args.config, overrides, args.residual)
    except ValueError as e:
        usage_error(ap, e)
    return ap, args, config


def usage_error(ap: argparse.ArgumentParser, error: Exception) -> None:
    """Exit with code 2 and one line: what is wrong with the command and what to do
    (a message over several lines, e.g. with an array in it, joined into one)."""
    ap.exit(2, f"{ap.prog}: error: {' '.join(str(error).split())}\n")


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] in COMMANDS:
        return importlib.import_module(COMMANDS[argv[0]]).main(argv[1:])
    ap, args, config = parse(argv)
    name = f"{args.env}-{args.algo}{'-residual' if args.residual else ''}-s{args.seed}"
    out = args.out or f"runs/train/{name}"
    run = Run(out, args.env, args.algo, args.residual, args.seed, config, argv)
    try:
        summary = run.train(resume=args.resume, progress=not args.no_progress)
    except ValueError as e:
        usage_error(ap, e)
    except OSError as e:  # a full disk, a folder it may not write: the run's checkpoint stays
        ap.exit(1, f"{ap.prog}: error: {e}; the run folder keeps its last complete checkpoint\n")
    state = "stopped at" if summary["stopped"] else "trained"
    print(f"{state} {summary['num_timesteps']} steps in {summary['wall_time_s']:.0f} s")
    if "final_evaluation" in summary:
        ev = summary["final_evaluation"]
        print(f"evaluation: success {ev['success_rate']:.2f}, return {ev['return_mean']:.2f}")
    print(f"wrote {out}/ ({', '.join(run_contents(out))})")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""A training run on stable-baselines3 in a folder: record, build, callbacks, learn,
finish (:meth:`Run.train`), with checkpoints and resume.

A run folder holds::

    config.yml          the exact configuration, the command line and package versions
                        (``effective``: values the run used in place of the
                        configuration's, e.g. ``learning_starts`` 0 for a residual);
                        written once the run is built, so a command that fails in
                        its setup leaves no run behind
    monitor/            Monitor logs of the training envs (episode returns, lengths and
                        the run's step count at each episode's end, ``run_step``);
                        ``*.superseded.csv``: the episodes a resume past a lost
                        checkpoint collected again (:mod:`train.monitor`)
    tb/                 TensorBoard logs
    evaluations.json    periodic evaluations on a separate, seeded env
                        (:mod:`train.eval_records`)
    checkpoints/<step>/ the checkpoint, one unit (:mod:`train.checkpoints`): model.zip,
                        replay_buffer.pkl (off-policy: the whole buffer as allocated,
                        about 64 MB for buffer_size 1M of the swing-up),
                        vecnormalize.pkl, live_state.pkl (the random generators and
                        the training envs mid-episode, :mod:`train.live_state`), a
                        copy of the best model so far (``best_model.zip``,
                        ``best_vecnormalize.pkl``, put back by a resume), and
                        state.json (the step count, the step of the last evaluation,
                        each file's size and SHA-256), written into a partial folder
                        renamed to its step once complete
    checkpoint          a link to that folder (``checkpoint/model.zip`` reads the model)
    .lock               the lock a running run holds (:mod:`train.lock`)
    best_model.zip      the best evaluated model (``select_by``);  final_model.zip  the last one
    best_vecnormalize.pkl, final_vecnormalize.pkl   their observation statistics
                        (runs with ``normalize: true``)
    summary.json        steps, training wall-clock time (s), the final evaluation

Every file is written atomically (a temporary file, then a rename), a checkpoint
as a whole. One run at a time writes a folder (a second is refused). SIGINT and
SIGTERM make the run write a checkpoint at the current step and stop, so
``--resume`` continues without losing a completed step. A run killed otherwise
(SIGKILL, a crash, a full disk) resumes from its last complete checkpoint with the
step count, buffer, evaluation schedule, random generators and training envs of
that step, its later Monitor rows and evaluations set aside (superseded), so it ends
as the uninterrupted run would: on CPU with one torch thread, SAC, TD3 and PPO end
with the same weights, bit for bit. One killed before its first checkpoint starts
again. stable-baselines3, torch and YAML are imported only by the methods that
need them.
"""

from __future__ import annotations

import logging
import pickle
import platform
import shutil
import signal
import sys
import time
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np

import pendubot_gym
from pendubot_gym.io import atomic_path, write_json_atomic
from train import live_state
from train.actor import zero_output_layer
from train.checkpoints import LINK, clean, latest_checkpoint, read_state, verify, write_checkpoint
from train.config import RunConfig, algorithm_class, algorithm_kwargs, load_config
from train.eval_records import (
    best_row,
    evaluation_row,
    mark_superseded,
    read_evaluations,
    selection_key,
)
from train.lock import RunLock
from train.make_env import make_env, make_vec_env, native_blocker
from train.monitor import supersede_episodes

__all__ = ["BEST_FILES", "Run", "run_contents", "save_model", "versions"]

#: The best model's files, copied into every checkpoint.
BEST_FILES = ("best_model.zip", "best_vecnormalize.pkl")

logger = logging.getLogger(__name__)


class Run:
    """A training run of ``algo`` on ``env_id`` in the folder ``out`` (see the module
    docstring for its files), with the configuration ``config`` (a dict of run keys and
    the algorithm's keys, :func:`train.config.load_config`; default: the shipped
    hyperparameters) and ``argv``, the command line it records."""

    def __init__(
        self,
        out: str | Path,
        env_id: str,
        algo: str,
        residual: bool = False,
        seed: int = 0,
        config: dict | None = None,
        argv: list[str] | None = None,
    ) -> None:
        self.out = Path(out)
        self.env_id, self.algo, self.residual, self.seed = env_id, algo, residual, seed
        self.config = dict(config or load_config(env_id, algo, residual=residual))
        self.argv = argv or []
        #: Set by SIGINT or SIGTERM during training: checkpoint and stop.
        self.stop_requested = False
        #: The checkpoint's live state (:mod:`train.live_state`), put back before learning.
        self._live: dict | None = None
        # Training wall-clock time (s): before this process, and when this one started.
        self._wall_prior, self._wall_start = 0.0, time.perf_counter()

    def settings(self) -> RunConfig:
        """The run keys of the configuration, checked, for this run's algorithm too
        (a ValueError names the key)."""
        settings = RunConfig.from_dict(self.config)
        settings.check_algorithm(self.algo)
        return settings

    # --- the run -------------------------------------------------------------------
    def train(self, resume: bool = False, progress: bool = True) -> dict:
        """Train to ``n_timesteps`` (continuing the checkpoint with ``resume``); returns
        the summary, also written to ``summary.json``. The run holds the folder's lock
        (:class:`train.lock.RunLock`) throughout: a second run into it is refused."""
        settings = self.settings()  # a bad key is named before the folder is touched
        if self.out.exists() and not self.out.is_dir():
            raise ValueError(f"--out {self.out} is a file, not a run folder: give a folder")
        if resume and not (self.out / "config.yml").is_file():
            raise ValueError(
                f"--resume: {self.out} holds no run to resume; start it without --resume"
            )
        self.out.mkdir(parents=True, exist_ok=True)
        with RunLock(self.out):
            return self._train(settings, self._start(resume), progress)

    def _start(self, resume: bool) -> bool:
        """Tidy the folder for this run (what a killed writer left, :func:`clean`) and
        say whether it resumes: a run with a complete checkpoint is continued with
        ``resume`` and refused without it; a run that ended before its first complete
        checkpoint (a kill, a full disk, a failure in its first steps) has nothing to
        continue and starts again, its files removed."""
        clean(self.out)
        if latest_checkpoint(self.out) is not None:
            if not resume:
                raise ValueError(
                    f"{self.out} holds a run already: continue it with --resume "
                    "or give another --out"
                )
            self._check_same_run()
            return True
        if resume:
            logger.warning(
                "--resume: %s has no complete checkpoint (the run ended before its first): "
                "starting the run again",
                self.out,
            )
        self._remove_unfinished()
        return False

    def _check_same_run(self) -> None:
        """A resume continues the run in the folder: its env, algorithm, residual flag
        and seed are the command's, else a ValueError names what differs."""
        import yaml

        path = self.out / "config.yml"
        if not path.is_file():
            return
        old = yaml.safe_load(path.read_text()) or {}
        ours = {"env_id": self.env_id, "algo": self.algo, "residual": self.residual}
        ours["seed"] = self.seed
        differ = [f"{k} {old.get(k)!r}" for k in ours if k in old and old[k] != ours[k]]
        if differ:
            given = ", ".join(f"{k} {ours[k]!r}" for k in ours if f"{k} {old.get(k)!r}" in differ)
            raise ValueError(
                f"--resume: {self.out} holds a run of {', '.join(differ)}, not {given}: "
                "resume it with its own --env, --algo, --residual and --seed, "
                "or give another --out"
            )

    def _remove_unfinished(self) -> None:
        """Remove the files of a run that ended before its first checkpoint (its
        configuration, Monitor logs, evaluations), so that a new run starts clean."""
        for name in ("config.yml", "evaluations.json", "summary.json"):
            (self.out / name).unlink(missing_ok=True)
        shutil.rmtree(self.out / "monitor", ignore_errors=True)

    def _train(self, settings: RunConfig, resume: bool, progress: bool) -> dict:
        """:meth:`train`, in the locked folder."""
        from train.callbacks import Periodic  # stable-baselines3's BaseCallback

        # 1. Record: what config.yml holds, written once the run is built.
        record = self._record(resume)
        # 2. Build: the model on its training envs, and the evaluation envs.
        model = self.build(resume)
        eval_envs = {
            name: make_env(
                self.env_id, dict(self.config, condition=name), self.residual, training=False
            )
            for name in settings.evaluation_conditions
        }
        if record is not None:
            # Written once the run is built: a command that fails in its setup (a bad
            # hyperparameter's value, an unknown condition) leaves no run to block
            # the corrected command, nor a configuration change on a resumed one.
            _write_yaml(self.out / "config.yml", record)
        self._warn_about_length(model, settings.n_timesteps)
        # 3. Callbacks: warm-ups, checkpoints, evaluations, a stop request.
        evals_path = self.out / "evaluations.json"
        evaluations = read_evaluations(self.out) if resume else []
        state = self.checkpoint_state() if resume else None
        if resume:
            mark_superseded(evaluations, model.num_timesteps, evals_path)
            self._restore_best()
        self._wall_start = time.perf_counter()
        self._wall_prior = state.get("wall_time", 0.0) if state else 0.0

        def evaluate(m, n):
            self._evaluate(m, eval_envs, n, evaluations, evals_path)

        # The evaluation schedule goes on from the checkpoint's last evaluation, as
        # if the run had not stopped (a checkpoint before this field: its step).
        last = state.get("last_evaluation", model.num_timesteps) if state else 0
        callback = Periodic(self, model, evaluate, last_evaluation=last)
        if not resume:
            # The untrained agent is evaluated too: for a residual run it is the
            # reference, so the best model is never worse than the reference there.
            evaluate(model, 0)
        # 4. Learn, until n_timesteps or a stop request.
        self._learn(model, callback, settings.n_timesteps, progress)
        # 5. Finish: the last checkpoint, the final model and its evaluation, the summary.
        return self._finish(model, callback, evaluate, evaluations)

    def _record(self, resume: bool) -> dict | None:
        """The content of ``config.yml``: env, algorithm, seed, configuration, command
        line, versions and ``effective``; on a resume that changes the configuration
        (a curriculum), the earlier configurations in ``history`` with the step at which
        each ended; None for a resume that leaves it as it is."""
        import yaml

        c = self.config
        record = {
            "env_id": self.env_id,
            "algo": self.algo,
            "residual": self.residual,
            "seed": self.seed,
            "config": c,
            "argv": self.argv,
            "versions": versions(),
        }
        if resume:
            old = yaml.safe_load((self.out / "config.yml").read_text())
            history = old.pop("history", [])
            if old["config"] == c:
                return None
            # The configuration is this command's (the YAML and its --hp), not the
            # earlier one plus changes: say what a resume changes, so that an
            # override left out of the command is seen.
            changed = ", ".join(
                f"{k} {old['config'].get(k)!r} -> {c.get(k)!r}"
                for k in sorted(set(old["config"]) | set(c))
                if old["config"].get(k) != c.get(k)
            )
            logger.warning("--resume changes the configuration: %s", changed)
            steps = (self.checkpoint_state() or {}).get("num_timesteps")
            history.append({"until_timestep": steps, "config": old["config"], "argv": old["argv"]})
            record["history"] = history
        effective = self.effective()
        if effective:
            record["effective"] = effective
        return record

    def _warn_about_length(self, model, total: int) -> None:
        """Warn of a run that makes no gradient step (``learning_starts`` >= ``total``,
        its ``n_timesteps``) and of a PPO run that rounds ``total`` up to whole rollouts."""
        if getattr(model, "learning_starts", 0) >= total > model.num_timesteps:
            logger.warning(
                "learning_starts %d >= n_timesteps %d: the run makes no gradient step",
                model.learning_starts,
                total,
            )
        rollout = model.n_steps * model.n_envs if self.algo == "ppo" else 0
        if rollout and total % rollout:  # PPO collects whole rollouts
            logger.warning(
                "PPO collects whole rollouts of n_steps %d x n_envs %d = %d steps: "
                "n_timesteps %d runs to %d",
                model.n_steps,
                model.n_envs,
                rollout,
                total,
                -(-total // rollout) * rollout,
            )

    def _learn(self, model, callback, total: int, progress: bool) -> None:
        """``model.learn`` up to step ``total``, SIGINT and SIGTERM requesting a stop."""

        def request_stop(signum, frame):
            self.stop_requested = True

        old = {s: signal.signal(s, request_stop) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            remaining = total - model.num_timesteps
            if self._live is not None:  # last: nothing may draw from the generators after it
                live_state.restore(model, self._live)
                self._live = None
            if remaining > 0:
                model.learn(
                    total_timesteps=remaining,
                    callback=callback,
                    reset_num_timesteps=False,
                    progress_bar=progress,
                    tb_log_name="run",
                )
        finally:
            for s, h in old.items():
                signal.signal(s, h)

    def _finish(self, model, callback, evaluate, evaluations: list[dict]) -> dict:
        """Unless stopped, the final evaluation; the last checkpoint (after it, so that
        a resume does not evaluate that step again); unless stopped, ``final_model.zip``;
        writes and returns ``summary.json``."""
        last_evaluation = callback.last_eval
        if not self.stop_requested:
            n = model.num_timesteps
            if not evaluations or evaluations[-1]["num_timesteps"] != n:
                evaluate(model, n)
            last_evaluation = n
        # A stop has written its checkpoint already (at the start of the rollout it
        # came in); a finished run, or a stop in its last rollout, writes it now.
        if not callback.stop_saved:
            self.save_checkpoint(model, last_evaluation)
        state = self.checkpoint_state()
        summary = {"num_timesteps": state["num_timesteps"], "wall_time_s": state["wall_time"]}
        if not self.stop_requested:
            save_model(model, self.out, "final_")
            summary["final_evaluation"] = evaluations[-1]
        summary["stopped"] = self.stop_requested
        write_json_atomic(self.out / "summary.json", summary)
        return summary

    # --- building ------------------------------------------------------------------
    def effective(self) -> dict:
        """Values the run uses in place of its configuration's: no uniform random
        warm-up (``learning_starts`` 0) around the reference of a residual or the
        trained agent of an ``init_model`` run (which acts with its own policy before
        its first update), for the off-policy algorithms."""
        if (self.residual or self.settings().init_model) and self.algo in ("sac", "td3"):
            return {"learning_starts": 0}
        return {}

    def build(self, resume: bool):
        """The run's model on its training envs (behind VecNormalize with
        ``normalize``): the checkpoint's with ``resume`` (the run's hyperparameters
        from here on, the checkpoint's network and buffer), else one started from
        ``init_model``, else a new one (a residual's with its actor's output zeroed)."""
        settings = self.settings()
        cls = algorithm_class(self.algo)
        state = verify(self.checkpoint_dir) if resume else None
        if resume and state is None:
            raise ValueError(f"--resume: no checkpoint in {self.out}")
        # A resumed run seeds its envs past the original seeds, not replaying its first episodes.
        offset = state["num_timesteps"] if state else 0
        if state is not None:
            supersede_episodes(self.out / "monitor", offset)
        env = make_vec_env(
            self.env_id,
            self.config,
            self.residual,
            self.seed + offset,
            monitor_dir=self.out / "monitor",
            resume=resume,
            start_step=offset,
            native=self._native(state),
        )
        if settings.normalize:
            from stable_baselines3.common.vec_env import VecNormalize

            if state is not None:
                env = VecNormalize.load(str(self.checkpoint_dir / "vecnormalize.pkl"), env)
            else:
                env = VecNormalize(env, norm_obs=True, norm_reward=True)
        # A copy: stable-baselines3 writes into policy_kwargs (use_sde), the run's config stays.
        kwargs = algorithm_kwargs(self.config)
        kwargs.update(self.effective())
        init = None if state is not None else settings.init_model
        if settings.action_noise:
            # Gaussian exploration noise on the actions (std in action units):
            # stable-baselines3's TD3 explores with none unless it is given.
            from stable_baselines3.common.noise import NormalActionNoise

            n, sigma = env.action_space.shape[0], float(settings.action_noise)
            kwargs["action_noise"] = NormalActionNoise(np.zeros(n), np.full(n, sigma))
        if state is not None:
            # The run's (possibly changed) hyperparameters apply from the resume on;
            # the network and the buffer's size are those of the checkpoint.
            fixed = {"policy", "policy_kwargs", "buffer_size"}
            model = self._load_checkpoint(
                cls, env, {k: v for k, v in kwargs.items() if k not in fixed}
            )
            self._live = live_state.read(self.checkpoint_dir)
        elif init:
            model = self._init_from(cls, Path(init), env, kwargs)
        else:
            try:
                model = cls(env=env, seed=self.seed, tensorboard_log=str(self.out / "tb"), **kwargs)
            except (AssertionError, TypeError, ValueError) as e:
                raise ValueError(f"{self.algo} does not take these hyperparameters: {e}") from None
            if self.residual:
                zero_output_layer(model)
        return model

    def _native(self, state: dict | None) -> bool:
        """Whether the run trains on one native batch (:mod:`train.native`): a new run
        where it can, a resumed one as its checkpoint did (``vec_env`` in its state)."""
        if state is not None:
            return state.get("vec_env") == "native"
        reason = native_blocker(self.env_id, self.config, self.residual)
        if reason is not None and self.settings().n_envs > 1:
            logger.info("training envs in a DummyVecEnv, not one native batch: %s", reason)
        return reason is None

    def _load_checkpoint(self, cls, env, kwargs: dict):
        """The checkpoint's model on ``env`` with ``kwargs``, and its replay buffer; a
        file that cannot be read (a truncated copy of a checkpoint written before its
        manifest) is a ValueError that names it."""
        d = self.checkpoint_dir
        path = d / "model.zip"
        try:
            model = cls.load(str(path), env=env, tensorboard_log=str(self.out / "tb"), **kwargs)
            path = d / "replay_buffer.pkl"
            if path.exists():
                model.load_replay_buffer(str(path))
        except (EOFError, OSError, pickle.UnpicklingError, zipfile.BadZipFile) as e:
            raise ValueError(
                f"--resume: {path} cannot be read ({type(e).__name__}: {e}); "
                "put back a complete copy of the checkpoint, or start the run again in a new --out"
            ) from None
        return model

    def _init_from(self, cls, path: Path, env, kwargs: dict):
        """A new run that starts from a trained agent's weights (run key ``init_model``,
        rl-baselines3-zoo's ``--trained-agent``): its actor, critics and entropy
        coefficient from the ``.zip`` of the same algorithm, the run's hyperparameters
        from here on, an empty replay buffer and a step count from 0 (its first
        ``learning_starts`` steps act with the trained agent's policy, before any
        update: no uniform random warm-up). The network must be the file's
        (``policy_kwargs`` equal or unset); a ValueError names the file otherwise, or
        if it is missing or of another algorithm or env."""
        if self.residual:
            raise ValueError(
                "init_model: a residual run starts as its reference, not a trained agent"
            )
        if not path.is_file():
            raise ValueError(f"init_model: no model file {path}")
        asked = kwargs.get("policy_kwargs") or {}
        kwargs = {k: v for k, v in kwargs.items() if k not in ("policy", "policy_kwargs")}
        try:
            model = cls.load(
                str(path), env=env, seed=self.seed, tensorboard_log=str(self.out / "tb"), **kwargs
            )
        except (ValueError, KeyError) as e:
            raise ValueError(
                f"init_model {path}: not a {self.algo} model of this env ({e})"
            ) from None
        differ = {k: v for k, v in asked.items() if model.policy_kwargs.get(k) != v}
        if differ:
            raise ValueError(
                f"init_model {path}: its network is {model.policy_kwargs}, "
                f"the run's policy_kwargs ask {differ}"
            )
        model.num_timesteps, model._episode_num, model._n_updates = 0, 0, 0
        return model

    # --- files ---------------------------------------------------------------------
    @property
    def checkpoint_dir(self) -> Path:
        """The folder of the run's checkpoint (:func:`train.checkpoints.latest_checkpoint`;
        ``checkpoint`` in the run folder if it has none)."""
        return latest_checkpoint(self.out) or self.out / LINK

    def checkpoint_state(self) -> dict | None:
        """The checkpoint's ``state.json`` (``num_timesteps``, ``time``, ``wall_time``
        in s, ``last_evaluation``, the step of the evaluation before it, and ``files``,
        its manifest), None if the run has no checkpoint."""
        folder = latest_checkpoint(self.out)
        return read_state(folder) if folder is not None else None

    def save_checkpoint(self, model, last_evaluation: int | None = None) -> None:
        """Write the checkpoint of the model's step as one unit
        (:func:`train.checkpoints.write_checkpoint`): the model, its VecNormalize
        statistics, the replay buffer, then ``state.json`` (with ``last_evaluation``,
        the step of the run's last evaluation, from which a resume keeps the schedule)."""
        files = {"model.zip": lambda p: model.save(str(p))}
        venv = model.get_vec_normalize_env()
        if venv is not None:
            files["vecnormalize.pkl"] = lambda p: venv.save(str(p))
        if getattr(model, "replay_buffer", None) is not None:
            files["replay_buffer.pkl"] = lambda p: model.save_replay_buffer(str(p))
        live = live_state.capture(model)
        files[live_state.FILE] = lambda p: live_state.write(p, live)
        for name in BEST_FILES:  # the best model so far, put back by a resume
            if (self.out / name).is_file():
                files[name] = lambda p, src=self.out / name: shutil.copyfile(src, p)
        state = {
            "time": time.time(),
            "wall_time": self._wall_prior + time.perf_counter() - self._wall_start,
            "vec_env": "native" if live["batch"] is not None else "dummy",
        }
        if last_evaluation is not None:
            state["last_evaluation"] = int(last_evaluation)
        write_checkpoint(self.out, int(model.num_timesteps), files, state)

    def _restore_best(self) -> None:
        """On a resume, put back the checkpoint's copies of ``best_model.zip`` (and its
        statistics): the best model of the evaluations up to the checkpoint's step.
        The killed run may have replaced it after that step (by a model of a row now
        superseded), or died between an evaluation's row and its model."""
        for name in BEST_FILES:
            src = self.checkpoint_dir / name
            if src.is_file():
                with atomic_path(self.out / name) as tmp:
                    shutil.copyfile(src, tmp)

    def _evaluate(self, model, eval_envs: dict, n, evaluations: list[dict], path: Path) -> None:
        """Append the evaluation row of step ``n`` (:func:`train.eval_records.evaluation_row`)
        to ``evaluations`` and its file ``path``; the model becomes ``best_model.zip``
        if the row beats the best one before it (``select_by``)."""
        row = evaluation_row(
            model,
            eval_envs,
            self.settings().eval_episodes,
            n,
            lambda: self._wall_prior + time.perf_counter() - self._wall_start,
            self.config,
            self.residual,
        )
        best = best_row(evaluations, self.config)
        evaluations.append(row)
        write_json_atomic(path, evaluations)
        key = selection_key(self.config)
        if best is None or row[key] > best[key]:
            save_model(model, self.out, "best_")


def save_model(model, out: Path, prefix: str = "") -> None:
    """Write ``<prefix>model.zip`` and, if the model learns behind VecNormalize, the
    observation statistics it acts with, ``<prefix>vecnormalize.pkl`` (both
    atomically; the statistics first, so a model file always has its own)."""
    venv = model.get_vec_normalize_env()
    if venv is not None:
        with atomic_path(out / f"{prefix}vecnormalize.pkl") as tmp:
            venv.save(tmp)
    with atomic_path(out / f"{prefix}model.zip") as tmp:
        model.save(tmp)


def run_contents(run_dir) -> list[str]:
    """The names in a run folder, sorted, a folder's with a trailing ``/`` (not the
    hidden ones: the lock, temporary files)."""
    return sorted(
        p.name + ("/" if p.is_dir() else "")
        for p in Path(run_dir).iterdir()
        if not p.name.startswith(".")
    )


def versions() -> dict[str, str]:
    """The versions of Python, the platform and the packages a run used."""
    import stable_baselines3
    import torch

    return {
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "pendubot_gym": pendubot_gym.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": str(torch.__version__),
        "gymnasium": gym.__version__,
        "numpy": np.__version__,
    }


def _write_yaml(path: Path, data: dict) -> None:
    import yaml

    with atomic_path(path) as tmp:
        Path(tmp).write_text(yaml.safe_dump(data, sort_keys=False))

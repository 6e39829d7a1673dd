"""A run's training envs as one native batch (:mod:`pendubot_gym.vector`), where the run
allows it: the same numbers as the DummyVecEnv of single envs, bit for bit
(:func:`pendubot_gym.vector.sb3.make_sb3_vec_env`), stepped in one compiled call.

A run trains on the batch when its env has one, it has several training envs, and
it needs nothing per env that the batch does not do: no residual, no
``env_wrapper``, one condition for all envs (:func:`train.make_env.native_blocker`
names what stops it). The start and reward shaping of :mod:`train.shaping` act on
the batch as they act on each single env: :class:`~train.shaping.BatchStarts` draws
each env's starts, :class:`~train.shaping.BatchShaping` adds to its rewards. Its
Monitor log is then one file, ``monitor/batch.monitor.csv`` (the episodes of every
env in the order they end, each with its ``run_step``), written by
:class:`BatchMonitor`.
Imports stable-baselines3 (imported by :func:`train.make_env.make_vec_env` only).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from stable_baselines3.common.monitor import ResultsWriter
from stable_baselines3.common.vec_env import VecEnvWrapper

from pendubot_gym.vector.sb3 import make_sb3_vec_env
from train.config import RunConfig
from train.monitor import log_path, monitor_start
from train.shaping import BatchShaping, BatchStarts, RandomStarts

__all__ = ["LOG", "BatchMonitor", "native_vec_env"]

#: The Monitor log of a batch (in ``monitor/``, without the suffix).
LOG = "batch"


class BatchMonitor(VecEnvWrapper):
    """The Monitor of a native batch: at the end of each env's episode, its return
    (the float64 rewards summed, as stable-baselines3's Monitor sums them per env),
    length and time in ``info["episode"]``, the run's step count (``start + n_envs k``
    after the batch's ``k``-th step) in ``info["run_step"]``, and a row of the log
    ``path`` (``r, l, t, run_step``; appended to with ``resume``)."""

    def __init__(self, venv, start: int, path: Path | None, env_id: str, resume: bool) -> None:
        super().__init__(venv)
        self.run_step = int(start)
        self.returns = np.zeros(self.num_envs)
        self.lengths = np.zeros(self.num_envs, dtype=np.int64)
        self.t_start = time.time()
        self.writer = None
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            if resume:
                self.t_start = monitor_start(path, self.t_start)
            self.writer = ResultsWriter(
                str(path),
                header={"t_start": self.t_start, "env_id": env_id},
                extra_keys=("run_step",),
                override_existing=not (resume and log_path(path).exists()),
            )

    def reset(self):
        self.returns[:] = 0.0
        self.lengths[:] = 0
        return self.venv.reset()

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        self.run_step += self.num_envs
        self.returns += self.venv.rewards64
        self.lengths += 1
        for i in np.flatnonzero(dones):
            episode = {
                "r": round(float(self.returns[i]), 6),
                "l": int(self.lengths[i]),
                "t": round(time.time() - self.t_start, 6),
            }
            infos[i]["episode"] = episode
            infos[i]["run_step"] = self.run_step
            if self.writer is not None:
                self.writer.write_row({**episode, "run_step": self.run_step})
            self.returns[i], self.lengths[i] = 0.0, 0
        return obs, rewards, dones, infos


def native_vec_env(
    env_id: str,
    config: dict,
    seed: int,
    monitor_dir: Path | None = None,
    resume: bool = False,
    start_step: int = 0,
):
    """The run's ``n_envs`` training envs as one batch, env ``i`` seeded ``seed + i``,
    logged (with ``monitor_dir``) to ``monitor_dir/batch.monitor.csv`` (appended to
    with ``resume``, its times counted from the log's start). ``start_step``, the
    run's step count when the batch is built, counts against ``balance_first``."""
    run = RunConfig.from_dict(config)
    venv = make_sb3_vec_env(
        env_id, run.n_envs, seed=seed, condition=run.condition_of(0), **run.env_kwargs
    )
    batch = venv.venv
    starts = None
    if run.random_starts or run.target_starts or run.balance_first:
        starts = RandomStarts(
            batch.template,
            run.random_starts,
            run.target_starts,
            run.target_spread,
            balance_steps=-(-max(0, run.balance_first - start_step) // run.n_envs),
        )
    if starts is not None or run.fixed_start is not None:
        target = batch.template.unwrapped.target_state
        batch.start_sampler = BatchStarts(run.n_envs, target, starts, run.fixed_start)
    weights = {
        "top_bonus": run.top_bonus,
        "energy_shaping": run.energy_shaping,
        "action_rate_penalty": run.action_rate_penalty,
        "success_bonus": run.success_bonus,
    }
    if any(weights.values()):
        venv.venv = BatchShaping(batch, gamma=config.get("gamma", 0.99), **weights)
    path = None if monitor_dir is None else Path(monitor_dir) / LOG
    return BatchMonitor(venv, start_step, path, env_id, resume)

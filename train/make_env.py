"""The envs of a run: one training or evaluation env (:func:`make_env`) and the
training VecEnv (:func:`make_vec_env`). stable-baselines3 is imported only by the
VecEnv's builder."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym

from pendubot_gym.registration import VECTOR_ENTRY_POINTS
from pendubot_gym.wrappers import make_agent_env
from train.config import RunConfig
from train.monitor import monitored
from train.shaping import (
    ActionRatePenalty,
    EnergyShaping,
    FixedStart,
    RandomStarts,
    SuccessBonus,
    TopBonus,
)

__all__ = ["make_env", "make_vec_env", "native_blocker"]


def native_blocker(env_id: str, config: Mapping[str, Any], residual: bool) -> str | None:
    """Why the run's training envs cannot be one native batch
    (:mod:`train.native`), None if they can: the env has a native vector env, the run
    several training envs, no residual, no ``env_wrapper`` (a wrapper per env) and
    one condition for all (the start and reward shaping act on the batch,
    :mod:`train.native`)."""
    run = RunConfig.from_dict(config)
    if env_id not in VECTOR_ENTRY_POINTS:
        return f"{env_id} has no native vector env"
    if run.n_envs < 2:
        return "one training env"
    if residual:
        return "a residual run (its reference acts per env)"
    if run.env_wrapper is not None:
        return "env_wrapper acts per env"
    if len(set(run.conditions)) > 1:
        return "a condition per env"
    return None


def make_env(
    env_id: str,
    config: Mapping[str, Any],
    residual: bool,
    training: bool = True,
    index: int = -1,
    start_step: int = 0,
) -> gym.Env:
    """The env of a run: :func:`~pendubot_gym.wrappers.make_agent_env` with the run's
    env kwargs, condition (domain randomisation with ``"randomized"``; entry ``index``
    of a list of conditions), ``env_wrapper`` and residual scale and gate, and for the
    training envs the wrappers of :mod:`train.shaping` the run keys ask for.
    ``start_step`` is the run's step count when this env is built (on a resume):
    ``balance_first`` counts the run's first steps, of all its ``n_envs`` envs together.
    A bad run key is a ValueError naming it (:class:`~train.config.RunConfig`)."""
    run = RunConfig.from_dict(config)
    try:
        env = make_agent_env(
            env_id,
            run.env_kwargs,
            residual,
            run.residual_scale,
            run.condition_of(index),
            run.env_wrapper,
            run.residual_gate if residual else None,
        )
    except TypeError as e:  # gym.make's: an argument the env does not take
        raise ValueError(f"env_kwargs {run.env_kwargs!r} do not fit {env_id}: {e}") from None
    if not training:
        return env
    # The reward first, then the starts, outermost.
    if run.top_bonus:
        env = TopBonus(env, run.top_bonus)
    if run.energy_shaping:
        env = EnergyShaping(env, run.energy_shaping, config.get("gamma", 0.99))
    if run.action_rate_penalty:
        env = ActionRatePenalty(env, run.action_rate_penalty)
    if run.success_bonus:
        env = SuccessBonus(env, run.success_bonus)
    if run.fixed_start is not None:
        env = FixedStart(env, run.fixed_start)
    if run.random_starts or run.target_starts or run.balance_first:
        env = RandomStarts(
            env,
            run.random_starts,
            run.target_starts,
            run.target_spread,
            balance_steps=-(-max(0, run.balance_first - start_step) // run.n_envs),
        )
    return env


def make_vec_env(
    env_id: str,
    config: Mapping[str, Any],
    residual: bool,
    seed: int,
    monitor_dir: Path | None = None,
    resume: bool = False,
    start_step: int = 0,
    native: bool = False,
):
    """The training envs of a run: with ``native``, one native batch
    (:func:`train.native.native_vec_env`, for a run that :func:`train.native.blocker`
    allows); else ``n_envs`` of :func:`make_env` in a DummyVecEnv, env ``i`` reset
    with seed ``seed + i`` (its action space seeded alike) and, with ``monitor_dir``,
    logged to ``monitor_dir/env<i>.monitor.csv`` (:func:`train.monitor.monitored`;
    appended to with ``resume``). The two give the same numbers."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    if native:
        from train.native import native_vec_env

        return native_vec_env(env_id, dict(config), seed, monitor_dir, resume, start_step)

    n_envs = RunConfig.from_dict(config).n_envs

    def factory(i):
        def make():
            env = make_env(env_id, config, residual, index=i, start_step=start_step)
            if monitor_dir is not None:
                env = monitored(env, Path(monitor_dir) / f"env{i}", start_step, n_envs, resume)
            env.reset(seed=seed + i)
            env.action_space.seed(seed + i)
            return env

        return make

    return DummyVecEnv([factory(i) for i in range(n_envs)])

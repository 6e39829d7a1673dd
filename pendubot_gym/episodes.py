"""The episode runner: one episode of a policy on an env, and many seeded ones with the
task's metrics, one by one or as a native batch."""

from __future__ import annotations

import logging
import math
import sys
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.wrappers import OrderEnforcing, PassiveEnvChecker
from tqdm import tqdm

from pendubot_gym.metrics import summarize, wilson_interval

__all__ = [
    "EvaluationResult",
    "batch_predictor",
    "episode_row",
    "evaluate_policy",
    "native_batch",
    "run_batch",
    "run_episode",
    "vector_forms",
]

log = logging.getLogger(__name__)

#: The most envs :func:`evaluate_policy` steps in one native batch by default.
MAX_BATCH = 256
#: The fewest episodes :func:`evaluate_policy` plays in a native batch by default: a
#: batch kernel's first use in a process compiles it (numba, 10-15 s of CPU for the
#: swing-up's and the throw's), which fewer episodes do not repay.
MIN_BATCH = 20


@dataclass
class EvaluationResult:
    """Per-episode rows and their summary. ``episodes[i]`` holds seed, success, return,
    length, diverged and the env's own metrics (``episode_metrics``)."""

    env_id: str
    policy: str
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    episodes: list[dict[str, Any]] = field(default_factory=list)

    @property
    def success_rate(self) -> float:
        return (
            float(np.mean([e["is_success"] for e in self.episodes])) if self.episodes else math.nan
        )

    def summary(self) -> dict[str, Any]:
        n = len(self.episodes)
        k = int(sum(bool(e["is_success"]) for e in self.episodes))
        out: dict[str, Any] = {
            "episodes": n,
            "success_rate": k / n if n else None,
            "success_ci95": list(wilson_interval(k, n)) if n else None,
            "return": summarize(e["return"] for e in self.episodes),
        }
        keys = [
            key
            for key in (self.episodes[0] if self.episodes else {})
            if key not in ("seed", "is_success", "return", "length", "diverged")
        ]
        for key in keys:
            out[key] = summarize(e[key] for e in self.episodes)
        return out

    def to_dict(self) -> dict[str, Any]:
        def clean(v):
            return None if isinstance(v, float) and not math.isfinite(v) else v

        return {
            "env_id": self.env_id,
            "policy": self.policy,
            "env_kwargs": self.env_kwargs,
            "summary": self.summary(),
            "episodes": [{k: clean(v) for k, v in e.items()} for e in self.episodes],
        }


def run_episode(
    policy,
    env: gym.Env,
    seed: int | None = None,
    options: dict | None = None,
    render: bool = False,
    on_step: Callable[[dict, Any, np.ndarray, dict], None] | None = None,
    render_every: int = 1,
) -> dict[str, Any]:
    """One episode of ``policy`` (the ``predict`` contract, its memory passed back) on ``env``.

    The package's one episode loop: every evaluation, protocol and study plays its
    episodes through it (or, many at once on a native vector env, through
    :func:`run_batch`, which gives the same episodes). ``on_step(info_before, memory,
    obs, info)``, if given, is called after every step with the ``info`` the step
    started from, the policy's memory (the ``state`` its ``predict`` returned), and
    the step's observation and ``info``: for a caller that needs more of the
    trajectory than the states and torques recorded here (it may raise to stop the
    episode).

    Returns a dict with ``is_success``, ``return``, ``length``, ``diverged``,
    ``states`` (N, n) at the start of each step, ``torques`` (N,), the last
    ``info``, and ``frames`` (list of RGB arrays) if ``render``: the frames after the
    reset and after every ``render_every``-th step, and the last one (after the
    episode's last step) also when that is not one of them.
    """
    if not isinstance(render_every, int) or isinstance(render_every, bool) or render_every < 1:
        raise ValueError(f"render_every must be a positive integer, got {render_every!r}")
    obs, info = env.reset(seed=seed, options=options)
    state, start = None, True
    states, torques, frames = [], [], []
    total, done = 0.0, False
    if render:
        frames.append(env.render())
    while not done:
        action, state = policy.predict(
            obs, state=state, episode_start=np.array([start]), deterministic=True
        )
        start = False
        states.append(info["state"])
        info_before = info
        obs, reward, terminated, truncated, info = env.step(action)
        if on_step is not None:
            on_step(info_before, state, obs, info)
        torques.append(info["torque"])
        total += float(reward)
        done = terminated or truncated
        if render and (done or len(torques) % render_every == 0):
            frames.append(env.render())
    return _episode(info, total, np.asarray(states), np.asarray(torques, dtype=np.float64), frames)


def _episode(info: dict, total: float, states, torques, frames=()) -> dict[str, Any]:
    """An episode's record (:func:`run_episode`'s dict) from its last ``info``, its
    return, its states (N, n) and torques (N,)."""
    return {
        "is_success": bool(info.get("is_success", False)),
        "return": total,
        "length": len(torques),
        "diverged": bool(info.get("diverged", False)),
        "states": states,
        "torques": torques,
        "info": info,
        "frames": list(frames),
    }


def episode_row(seed: int, ep: dict, metrics_fn=None) -> dict[str, Any]:
    """The result row of an episode ``ep`` (:func:`run_episode`'s dict) played from ``seed``:
    seed, success, return, length, diverged and the env's metrics (``metrics_fn``,
    the env's ``episode_metrics``, if it has one)."""
    row = {
        "seed": seed,
        "is_success": ep["is_success"],
        "return": ep["return"],
        "length": ep["length"],
        "diverged": ep["diverged"],
    }
    if metrics_fn is not None:
        row.update(metrics_fn(ep["states"], ep["torques"], ep["info"]))
    return row


def _env_info(infos: dict, i: int) -> dict[str, Any]:
    """Env ``i``'s ``info`` from a vector env's (dict of arrays with ``_key`` masks), in
    the single env's types: the keys its mask sets; numbers as Python numbers, a vector
    as a tuple; NaN (every entry NaN) as None, the native vector envs' stand-in for the
    single env's None."""
    out = {}
    for key, values in infos.items():
        if key.startswith("_"):
            continue
        mask = infos.get(f"_{key}")
        if mask is not None and not mask[i]:
            continue
        v = values[i]
        if isinstance(v, np.ndarray) and v.dtype.kind == "f" and v.size and np.isnan(v).all():
            v = None
        elif isinstance(v, np.ndarray) and v.ndim == 1:
            v = tuple(v.tolist())
        elif isinstance(v, np.generic):
            v = None if v.dtype.kind == "f" and np.isnan(v) else v.item()
        out[key] = v
    return out


def run_batch(
    predict: Callable,
    venv: gym.vector.VectorEnv,
    seeds: Sequence[int],
) -> Iterator[tuple[int, dict[str, Any]]]:
    """The episodes seeded ``seeds`` on the native vector env ``venv``, many at once.

    The batched form of :func:`run_episode`: each of ``venv``'s envs plays one
    episode after another, reset with the next episode's seed (``reset(seed=[...],
    options={"reset_mask": ...})``, so ``venv`` must have ``autoreset_mode``
    DISABLED), and every step asks ``predict`` (a batch predictor,
    :func:`batch_predictor`) for the actions of the envs that are playing, their
    memory kept per env and reset at their episode's start (``episode_start``).
    An episode is what :func:`run_episode` gives for its seed on the single env:
    the same observations reach the policy, the same actions the envs, the return
    summed in the same order.

    ``predict(obs, state, episode_start, deterministic)`` takes the observations
    (k, n_obs) of the k envs playing, their memory rows (k, ...) as it returned them
    (None at first) and (k,) bools, True where an episode starts; it returns actions
    (k, n_actions) and the memory rows (or None).

    Yields ``(k, episode)`` as each ends, ``k`` its index in ``seeds`` and
    ``episode`` :func:`run_episode`'s dict (``states`` (N, n), ``torques`` (N,) or
    (N, joints), its ``info`` the last step's, from the vector env's info arrays in
    the single env's types; no ``frames``).
    """
    seeds = [int(s) for s in seeds]
    n_envs = venv.num_envs
    if venv.metadata.get("autoreset_mode") != AutoresetMode.DISABLED:
        raise ValueError("run_batch needs a vector env with autoreset_mode DISABLED")
    if not seeds:
        return
    first = seeds[:n_envs] + [None] * max(0, n_envs - len(seeds))
    playing = np.arange(n_envs) < len(seeds)
    episode = np.where(playing, np.arange(n_envs), -1)  # each env's episode index
    next_episode = int(playing.sum())
    obs, infos = venv.reset(seed=first)
    state_now = np.array(infos["state"], dtype=np.float64)
    starts = np.ones(n_envs, dtype=bool)
    totals = np.zeros(n_envs)
    lengths = np.zeros(n_envs, dtype=np.int64)
    capacity = 256
    states = np.empty((capacity, n_envs, state_now.shape[1]))
    torque = np.asarray(infos["torque"], dtype=np.float64)  # (n_envs, ...) per env
    torques = np.empty((capacity, *torque.shape))
    actions = None  # (n_envs, ...) of the policy's dtype, as the single env gets them
    memory = None
    while playing.any():
        idx = np.flatnonzero(playing)
        sub = None if memory is None else memory[idx]
        act, sub = predict(obs[idx], state=sub, episode_start=starts[idx], deterministic=True)
        if sub is not None:
            if memory is None:
                memory = np.zeros((n_envs, *np.shape(sub)[1:]), dtype=np.asarray(sub).dtype)
            memory[idx] = sub
        act = np.asarray(act)
        if actions is None:
            actions = np.zeros((n_envs, *venv.single_action_space.shape), dtype=act.dtype)
        actions[idx] = act.reshape(len(idx), *actions.shape[1:])
        starts[idx] = False
        if int(lengths.max()) >= capacity:
            capacity *= 2
            states = np.concatenate([states, np.empty_like(states)])
            torques = np.concatenate([torques, np.empty_like(torques)])
        steps = lengths[idx]
        states[steps, idx] = state_now[idx]
        obs, rewards, terminated, truncated, infos = venv.step(actions)
        torques[steps, idx] = infos["torque"][idx]
        totals[idx] += np.asarray(rewards, dtype=np.float64)[idx]
        lengths[idx] += 1
        state_now = np.array(infos["state"], dtype=np.float64)
        ended = np.asarray(terminated) | np.asarray(truncated)
        if not ended.any():
            continue
        done = ended & playing  # an idle env may end too: it is only reset
        again: list[int | None] = [None] * n_envs
        for i in np.flatnonzero(done):
            n = int(lengths[i])
            ep = _episode(
                _env_info(infos, i),
                float(totals[i]),
                states[:n, i].copy(),
                torques[:n, i].copy(),
            )
            yield int(episode[i]), ep
            totals[i], lengths[i] = 0.0, 0
            if next_episode < len(seeds):
                again[i] = seeds[next_episode]
                episode[i], starts[i] = next_episode, True
                next_episode += 1
            else:  # no episode left: reset to keep the env steppable, then idle
                playing[i], episode[i] = False, -1
                actions[i] = 0
        fresh, new_infos = venv.reset(seed=again, options={"reset_mask": ended})
        obs = np.array(obs, copy=True)
        obs[ended] = fresh[ended]
        state_now[ended] = np.asarray(new_infos["state"], dtype=np.float64)[ended]


def native_batch(env: gym.Env) -> tuple[gym.envs.registration.EnvSpec, dict] | None:
    """How a native vector env plays ``env``'s episodes: ``(spec, kwargs)`` for
    ``gym.make_vec(spec, num_envs=N, vectorization_mode="vector_entry_point",
    **kwargs)``, or None if it cannot.

    ``env`` must be ``gym.make(id, **kwargs)`` (Gymnasium's OrderEnforcing and
    PassiveEnvChecker are the only wrappers it may add), or
    :func:`~pendubot_gym.wrappers.make_condition_env` of it (which names its
    condition in the outermost wrapper's ``model_error_condition``; ``kwargs`` then
    has the ``condition``), of an env whose spec names a ``vector_entry_point``,
    without a ``render_mode`` or a step limit of Gymnasium's (TimeLimit). Any other
    wrapper (a residual, an agent's ``env_wrapper``, a condition's wrapper built by
    hand) has no batch here (a residual's batch is its vector form over the batch of
    the env it wraps: :func:`vector_forms`). The batch is built from the spec's
    kwargs: an env changed after ``make`` (an attribute set) is not seen (evaluate
    such an env with ``batch=False``).
    """
    base = env.unwrapped
    spec = base.spec
    if spec is None or spec.vector_entry_point is None or spec.max_episode_steps is not None:
        return None
    kwargs = dict(spec.kwargs)
    if kwargs.pop("render_mode", None) is not None:
        return None
    condition = vars(env).get("model_error_condition", "nominal")
    inner = env
    while isinstance(inner, gym.Wrapper):
        if not isinstance(inner, (OrderEnforcing, PassiveEnvChecker)) and not (
            condition != "nominal" and getattr(type(inner), "model_error_wrapper", False)
        ):
            return None
        inner = inner.env
    return spec, {**kwargs, "condition": condition}


def batch_predictor(policy) -> Callable | None:
    """A ``predict(obs (B, n), state, episode_start (B,), deterministic)`` whose row
    ``i`` is, bit for bit, what ``policy.predict`` gives for ``obs[i]`` alone with that
    row's memory (``state[i]``), or None if ``policy`` has none.

    * An object with a ``batch_predictor()`` method: what it returns (a
      :class:`~pendubot_gym.agents.NormalizedAgent`: its normalisation on the batch,
      element-wise, then its model's).
    * An object with ``predicts_batch = True``: its ``predict`` (a
      :class:`~pendubot_gym.control.policy.Controller`, every reference controller,
      computes each row from that row's memory alone).
    * A stable-baselines3 model (or its policy), not recurrent: one forward pass per
      row on a batch's row (a forward pass of the batch at once sums in another order
      in torch's matrix products, and its float32 actions differ in the last bits),
      the rest of SB3's ``predict`` (scaling, clipping) on the batch.
    """
    own = getattr(policy, "batch_predictor", None)
    if callable(own):
        return own()
    if getattr(policy, "predicts_batch", False) is True:
        return policy.predict
    if "stable_baselines3" in sys.modules:
        return _sb3_predictor(policy)
    return None


def _sb3_predictor(model) -> Callable | None:
    """:func:`batch_predictor` of a stable-baselines3 model or policy (None if ``model``
    is neither, or is recurrent)."""
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.policies import BasePolicy

    policy = model.policy if isinstance(model, BaseAlgorithm) else model
    if not isinstance(policy, BasePolicy) or "lstm" in type(policy).__name__.lower():
        return None
    if not isinstance(policy.observation_space, gym.spaces.Box):
        return None  # (dict observations: not the package's)
    import torch as th

    space = policy.action_space
    mode = _sb3_mode(policy)

    def predict(observation, state=None, episode_start=None, deterministic=True):
        # SB3's BasePolicy.predict, with its forward pass row by row.
        if policy.training:  # (SB3's predict sets it every call; once is enough)
            policy.set_training_mode(False)
        obs_tensor, _ = policy.obs_to_tensor(np.asarray(observation))
        act = mode if deterministic and mode is not None else None
        with th.no_grad():
            rows = [
                act(obs_tensor[i : i + 1])
                if act is not None
                else policy._predict(obs_tensor[i : i + 1], deterministic=deterministic)
                for i in range(obs_tensor.shape[0])
            ]
        actions = th.cat(rows).cpu().numpy().reshape((-1, *space.shape))
        if isinstance(space, gym.spaces.Box):
            if policy.squash_output:
                actions = policy.unscale_action(actions)
            else:
                actions = np.clip(actions, space.low, space.high)
        return actions, state

    return predict


def _sb3_mode(policy) -> Callable | None:
    """The deterministic action of a stable-baselines3 PPO / A2C (diagonal Gaussian) or
    SAC policy on a batch of observation tensors, as its ``_predict(obs, True)`` computes
    it but without building the action distribution it takes the mode of (most of the
    time of a one-row forward pass): the mean of the Gaussian, for SAC squashed by
    ``tanh``, the same tensor operations, so the same bits. None for any other policy
    (or one that overrides those steps): its ``_predict`` then."""
    from stable_baselines3.common.distributions import (
        DiagGaussianDistribution,
        SquashedDiagGaussianDistribution,
    )
    from stable_baselines3.common.policies import ActorCriticPolicy, BasePolicy
    from stable_baselines3.sac.policies import Actor, SACPolicy

    kind = type(policy)
    if (
        isinstance(policy, ActorCriticPolicy)
        and kind._predict is ActorCriticPolicy._predict
        and kind.get_distribution is ActorCriticPolicy.get_distribution
        and kind._get_action_dist_from_latent is ActorCriticPolicy._get_action_dist_from_latent
        and type(policy.action_dist) is DiagGaussianDistribution
    ):

        def gaussian_mean(obs):
            features = BasePolicy.extract_features(policy, obs, policy.pi_features_extractor)
            return policy.action_net(policy.mlp_extractor.forward_actor(features))

        return gaussian_mean
    actor = getattr(policy, "actor", None)
    if (
        isinstance(policy, SACPolicy)
        and kind._predict is SACPolicy._predict
        and type(actor) is Actor
        and not actor.use_sde
        and type(actor.action_dist) is SquashedDiagGaussianDistribution
    ):
        import torch as th

        def squashed_mean(obs):
            features = actor.extract_features(obs, actor.features_extractor)
            return th.tanh(actor.mu(actor.latent_pi(features)))

        return squashed_mean
    return None


def evaluate_policy(
    policy,
    env: gym.Env | str,
    n_episodes: int = 100,
    seed: int = 0,
    env_kwargs: dict | None = None,
    policy_name: str | None = None,
    progress: bool = False,
    batch: bool | None = None,
    num_envs: int | None = None,
) -> EvaluationResult:
    """Evaluate ``policy`` on ``n_episodes`` episodes seeded ``seed, seed + 1, ...``.

    Args:
        policy: anything with ``predict(obs, state, episode_start, deterministic)``,
            e.g. :func:`pendubot_gym.reference_policy` or a stable-baselines3 model;
            or a callable ``env -> policy`` (built once the env exists).
        env: an env or an env id (made with ``env_kwargs``).
        progress: show a progress bar on stderr.
        batch: None (default): from :data:`MIN_BATCH` episodes on, play them on the
            env's native vector env (:func:`run_batch`) where there is one for ``env``
            (:func:`native_batch`, under the wrappers that have a vector form,
            :func:`vector_forms`: the residual ones) and ``policy`` predicts a batch
            (:func:`batch_predictor`), else one by one (:func:`run_episode`); False:
            one by one; True: in a batch, or a ValueError saying why not. Both give
            the same rows.
        num_envs: the batch's envs (default: ``n_episodes``, at most
            :data:`MAX_BATCH`); each plays one episode after another.

    Returns an :class:`EvaluationResult`; its episodes carry the env's own
    metrics (``env.unwrapped.episode_metrics``) when it defines them.
    """
    if not isinstance(n_episodes, int) or isinstance(n_episodes, bool) or n_episodes < 1:
        raise ValueError(f"n_episodes must be a positive integer, got {n_episodes!r}")
    if batch not in (None, True, False):
        raise ValueError(f"batch must be None, True or False, got {batch!r}")
    if num_envs is not None and (
        not isinstance(num_envs, int) or isinstance(num_envs, bool) or num_envs < 1
    ):
        raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
    env_kwargs = dict(env_kwargs or {})
    own_env = isinstance(env, str)
    env_obj = gym.make(env, **env_kwargs) if own_env else env
    try:
        if not hasattr(policy, "predict") and callable(policy):
            policy = policy(env_obj)
        env_id = env_obj.spec.id if env_obj.spec is not None else type(env_obj.unwrapped).__name__
        result = EvaluationResult(
            env_id=env_id, env_kwargs=env_kwargs, policy=policy_name or type(policy).__name__
        )
        metrics_fn = getattr(env_obj.unwrapped, "episode_metrics", None)
        seeds = [seed + i for i in range(n_episodes)]
        bar = None
        if progress:
            bar = tqdm(total=n_episodes, desc=f"{env_id} {result.policy}", unit="ep", leave=False)
        try:
            venv, predict = None, None
            if batch or (batch is None and n_episodes >= MIN_BATCH):
                venv, predict = _batch_of(env_obj, policy, num_envs or min(n_episodes, MAX_BATCH))
                if venv is None and batch:
                    raise ValueError(f"no batch for {result.policy} on this env: {predict}")
            if venv is not None:
                rows: list = [None] * n_episodes
                try:
                    for k, ep in run_batch(predict, venv, seeds):
                        rows[k] = episode_row(seeds[k], ep, metrics_fn)
                        if bar is not None:
                            bar.update()
                finally:
                    venv.close()
                result.episodes.extend(rows)
            else:
                for s in seeds:
                    result.episodes.append(
                        episode_row(s, run_episode(policy, env_obj, seed=s), metrics_fn)
                    )
                    if bar is not None:
                        bar.update()
        finally:
            if bar is not None:
                bar.close()
        return result
    finally:
        if own_env:
            env_obj.close()


def vector_forms(env: gym.Env) -> tuple[gym.Env, list[Callable]] | None:
    """The wrappers over ``env`` that say how a batch plays them, peeled off: ``(inner,
    builds)``, ``inner`` the env under them and ``builds`` (innermost first) the
    functions that wrap a native vector env of ``inner`` into one of ``env``; None if
    a wrapper says it has no batch.

    A wrapper says so by a ``vector_form()`` method returning ``(inner, build)``, the
    env it wraps (it may take more wrappers under it along) and ``build(venv)`` its
    vector form over ``venv`` (autoreset DISABLED), or None
    (:meth:`pendubot_gym.wrappers.ResidualAction.vector_form`). ``(env, [])`` for an
    env without such wrappers.
    """
    builds: list[Callable] = []
    while isinstance(env, gym.Wrapper) and callable(getattr(env, "vector_form", None)):
        form = env.vector_form()
        if form is None:
            return None
        env, build = form
        builds.append(build)
    return env, builds[::-1]


def _batch_of(env: gym.Env, policy, num_envs: int):
    """``(vector env, batch predictor)`` that plays ``env``'s episodes under ``policy``
    (autoreset DISABLED, ``num_envs`` envs), or ``(None, why not)``: the native vector
    env of the env under the wrappers that have a vector form (:func:`vector_forms`),
    in those forms."""
    predict = batch_predictor(policy)
    if predict is None:
        return None, f"{type(policy).__name__} does not predict a batch"
    peeled = vector_forms(env)
    found = None if peeled is None else native_batch(peeled[0])
    if found is None:
        return None, "the env has no native vector env (or wrappers a batch does not model)"
    spec, kwargs = found
    try:
        venv = gym.make_vec(
            spec,
            num_envs=num_envs,
            vectorization_mode="vector_entry_point",
            autoreset_mode=AutoresetMode.DISABLED,
            **kwargs,
        )
    except (gym.error.Error, TypeError, ValueError) as e:
        log.debug("no native batch of %s with %s: %s", spec.id, kwargs, e)
        return None, f"its native vector env refuses {kwargs}: {e}"
    for build in peeled[1]:
        venv = build(venv)
    return venv, predict

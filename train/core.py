"""Training runs on stable-baselines3: configuration, run folder, checkpoints, resume.

A run folder holds::

    config.yml          the exact configuration, the command line and package versions
                        (``effective``: values the run used in place of the
                        configuration's, e.g. ``learning_starts`` 0 for a residual);
                        written once the run is built, so a command that fails in
                        its setup leaves no run behind
    monitor/            Monitor logs of the training envs (episode returns, lengths and
                        the run's step count at each episode's end, ``run_step``);
                        ``*.superseded.csv``: the episodes a resume past a lost
                        checkpoint collected again
    tb/                 TensorBoard logs
    evaluations.json    periodic evaluations on a separate, seeded env
    checkpoint/         model.zip, replay_buffer.pkl (off-policy: the whole buffer as
                        allocated, about 64 MB for buffer_size 1M of the swing-up),
                        vecnormalize.pkl,
                        state.json (the step count; written last, so a checkpoint is
                        complete when state.json names it)
    best_model.zip      the best evaluated model (``select_by``);  final_model.zip  the last one
    best_vecnormalize.pkl, final_vecnormalize.pkl   their observation statistics
                        (runs with ``normalize: true``)

Every file is written atomically (a temporary file, then a rename). SIGINT and
SIGTERM make the run write a checkpoint at the current step and stop, so
``--resume`` continues without losing a completed step.
"""

from __future__ import annotations

import copy
import csv
import inspect
import json
import logging
import math
import platform
import signal
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import yaml

import pendubot_gym
from pendubot_gym.evaluation import evaluate_policy
from pendubot_gym.io import atomic_path, write_json_atomic

logger = logging.getLogger(__name__)

ROOT = Path(__file__).resolve().parents[1]
HYPERPARAMS = ROOT / "baselines" / "hyperparams"
ALGOS = ("sac", "td3", "ppo")
#: Seed of the first evaluation episode (the training envs use ``seed + i``).
EVAL_SEED = 10_000

#: Keys of a hyperparameter section that configure the run, not the algorithm.
RUN_KEYS = {
    "n_timesteps": 100_000,
    "n_envs": 1,
    "env_kwargs": {},
    "residual_scale": 0.2,
    "residual_gate": None,
    "eval_freq": 10_000,
    "eval_episodes": 10,
    "checkpoint_freq": 10_000,
    "normalize": False,
    "condition": "nominal",
    "random_starts": 0.0,
    "target_starts": 0.0,
    "balance_first": 0,
    "target_spread": [0.2, 0.5],
    "fixed_start": None,
    "top_bonus": 0.0,
    "energy_shaping": 0.0,
    "action_rate_penalty": 0.0,
    "success_bonus": 0.0,
    "residual_warmup": 0,
    "action_noise": 0.0,
    "eval_conditions": None,
    "env_wrapper": None,
    "select_by": "return",
    "init_model": None,
    "critic_warmup": 0,
}
#: What picks ``best_model.zip`` among the evaluations (``select_by``): the mean
#: return of the training reward, or the RealAIGym protocol's score of one episode
#: (``analysis.realaigym.score_agent``; runs with a TorqueRate ``env_wrapper``).
SELECT_BY = ("return", "realaigym")


def algorithm_class(algo: str):
    """The stable-baselines3 class of ``algo`` (``sac``, ``td3`` or ``ppo``)."""
    if algo not in ALGOS:
        raise ValueError(f"unknown algorithm {algo!r}; choose one of {', '.join(ALGOS)}")
    import stable_baselines3 as sb3

    return {"sac": sb3.SAC, "td3": sb3.TD3, "ppo": sb3.PPO}[algo]


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """``["key=value", ...]`` with YAML values (``learning_rate=1e-3``, ``policy_kwargs={...}``)."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"a hyperparameter override must read key=value, got {item!r}")
        parsed = yaml.safe_load(value)
        if isinstance(parsed, str):  # YAML 1.1 reads 1e-4 as a string
            try:
                parsed = float(parsed)
            except ValueError:
                pass
        out[key.strip()] = parsed
    return out


def load_config(
    env_id: str,
    algo: str,
    config_path: str | Path | None = None,
    overrides: dict | None = None,
    residual: bool = False,
) -> dict[str, Any]:
    """The hyperparameters of ``env_id`` for ``algo``, with ``overrides`` applied.

    From ``config_path`` or ``baselines/hyperparams/<algo>.yml``: the section named
    by the env id over the file's ``default`` section, and for ``residual`` runs the
    sections ``residual`` and ``"<env id> residual"`` over those. Keys are the run settings of
    :data:`RUN_KEYS` and keyword arguments of the algorithm's constructor; anything
    else is a ValueError naming the key.
    """
    cls = algorithm_class(algo)
    if env_id not in gym.registry:
        raise ValueError(
            f"unknown env id {env_id!r}; registered: {', '.join(pendubot_gym.ENV_IDS)}"
        )
    path = Path(config_path) if config_path else HYPERPARAMS / f"{algo}.yml"
    if not path.exists():
        raise ValueError(f"no hyperparameter file {path}")
    sections = yaml.safe_load(path.read_text()) or {}
    config = dict(RUN_KEYS)
    config.update(sections.get("default", {}) or {})
    config.update(sections.get(env_id, {}) or {})
    if residual:
        config.update(sections.get("residual", {}) or {})
        config.update(sections.get(f"{env_id} residual", {}) or {})
    config.update(overrides or {})
    allowed = set(inspect.signature(cls.__init__).parameters) - {"self", "env"}
    unknown = sorted(k for k in config if k not in RUN_KEYS and k not in allowed)
    if unknown:
        raise ValueError(
            f"unknown hyperparameter(s) {unknown} for {algo}; run keys: {sorted(RUN_KEYS)}, "
            f"{cls.__name__} takes: {sorted(allowed)}"
        )
    _check_values(config)
    _check_selection(config)
    config.setdefault("policy", "MlpPolicy")
    return config


#: Checks of the values most often given by hand (``--timesteps``, ``--n-envs``,
#: ``--hp``), so that a bad one is named at the start, not deep in stable-baselines3.
VALUE_CHECKS = {
    "n_timesteps": ("a whole number of steps >= 0", lambda v: _is_count(v)),
    "n_envs": ("a whole number of envs >= 1", lambda v: _is_count(v) and v >= 1),
    "learning_rate": ("a number > 0", lambda v: _is_number(v) and v > 0),
    "batch_size": ("a whole number >= 1", lambda v: _is_count(v) and v >= 1),
    "buffer_size": ("a whole number >= 1", lambda v: _is_count(v) and v >= 1),
    "learning_starts": ("a whole number of steps >= 0", lambda v: _is_count(v)),
    "gamma": ("a number in (0, 1]", lambda v: _is_number(v) and 0 < v <= 1),
    "n_steps": ("a whole number of steps >= 1", lambda v: _is_count(v) and v >= 1),
}


def _check_values(config: dict) -> None:
    """A ValueError naming the first key of :data:`VALUE_CHECKS` whose value is wrong."""
    for key, (what, ok) in VALUE_CHECKS.items():
        if key in config and not ok(config[key]):
            raise ValueError(f"{key} must be {what}, got {config[key]!r}")


def _check_selection(config: dict) -> None:
    """A ValueError naming ``select_by`` unless the run can be selected that way."""
    by = config["select_by"]
    if by not in SELECT_BY:
        raise ValueError(f"select_by must be one of {', '.join(SELECT_BY)}, got {by!r}")
    if by == "realaigym":
        from pendubot_gym.analysis.realaigym import torque_rate_wrapper

        try:
            torque_rate_wrapper(config["env_wrapper"])
        except ValueError as e:
            raise ValueError(f"select_by: realaigym scores the protocol: {e}") from None
        if config["normalize"]:
            raise ValueError("select_by: realaigym scores raw observations: set normalize false")


def selection_key(config: dict) -> str:
    """The evaluation row's entry that picks ``best_model.zip`` (the first row with
    its largest value): ``protocol_score`` with ``select_by: realaigym``, else
    ``return_mean``."""
    return "protocol_score" if config.get("select_by") == "realaigym" else "return_mean"


def run_contents(run_dir) -> list[str]:
    """The names in a run folder, sorted, a folder's with a trailing ``/``."""
    return sorted(p.name + ("/" if p.is_dir() else "") for p in Path(run_dir).iterdir())


def read_evaluations(run_dir: Path) -> list[dict]:
    """The run's ``evaluations.json`` rows ([] if it has none)."""
    path = Path(run_dir) / "evaluations.json"
    return json.loads(path.read_text()) if path.exists() else []


def best_row(evaluations: list[dict], config: dict) -> dict | None:
    """The evaluation row that picked the run's ``best_model.zip`` (``select_by``)."""
    key = selection_key(config)
    return max((e for e in evaluations if key in e), key=lambda e: e[key], default=None)


class RunStep(gym.Wrapper):
    """Puts the run's step count after each step into ``info["run_step"]``, for the
    Monitor log: env ``i`` of ``stride`` envs stepped together, built at the run's step
    ``start``, is at ``start + stride * k`` after its ``k``-th step."""

    def __init__(self, env: gym.Env, start: int, stride: int):
        super().__init__(env)
        self.run_step, self.stride = int(start), int(stride)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.run_step += self.stride
        if terminated or truncated:  # the Monitor reads it at an episode's end only
            info["run_step"] = self.run_step
        return obs, reward, terminated, truncated, info


class RandomStarts(gym.Wrapper):
    """Training only: start some episodes of the Pendubot elsewhere than the env's own
    start (hanging): a fraction ``p_target`` near the target (its state plus uniform
    noise of +-``spread`` = (rad, rad/s)) and a fraction ``p`` anywhere (angles uniform
    on the circle, speeds uniform in +-``speed`` rad/s). The agent then meets the
    balancing region from its first episodes instead of only after it has learned to
    swing up: exploration of the state space, not a change of the task (the
    evaluation envs keep the env's own start). For its first ``balance_steps`` steps
    every episode starts near the target (a balance-first curriculum: the agent
    learns to hold the top before it learns to get there). Draws from its own
    generator, seeded by the first ``reset(seed=...)``."""

    def __init__(
        self,
        env: gym.Env,
        p: float,
        p_target: float = 0.0,
        spread=(0.2, 0.5),
        speed: float = 2.0,
        balance_steps: int = 0,
    ) -> None:
        super().__init__(env)
        from pendubot_gym.envs.swingup import require_swingup

        require_swingup(env, "random_starts")
        if not _is_count(balance_steps):
            raise ValueError(f"balance_steps must be a whole number >= 0, got {balance_steps!r}")
        self.balance_steps, self.steps = balance_steps, 0
        for name, value in (("random_starts", p), ("target_starts", p_target)):
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must be a probability in [0, 1], got {value!r}")
        if p + p_target > 1.0:
            raise ValueError(f"random_starts + target_starts must be <= 1, got {p} + {p_target}")
        self.p, self.p_target, self.speed = float(p), float(p_target), float(speed)
        self.spread = np.repeat(np.asarray(spread, dtype=np.float64), 2)
        self._rng = np.random.default_rng()

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            self._rng = np.random.default_rng([seed, 1])
        u = self._rng.random()
        if options is None and (self.steps < self.balance_steps or u < self.p_target):
            x0 = self.env.unwrapped.target_state + self._rng.uniform(-self.spread, self.spread)
            options = {"state": x0}
        elif options is None and u < self.p_target + self.p:
            q = self._rng.uniform(-np.pi, np.pi, 2)
            dq = self._rng.uniform(-self.speed, self.speed, 2)
            options = {"state": np.concatenate([q, dq])}
        return self.env.reset(seed=seed, options=options)

    def step(self, action):
        self.steps += 1
        return self.env.step(action)


class FixedStart(gym.Wrapper):
    """Training only: every episode of the Pendubot starts exactly at ``state`` (q1,
    q2, dq1, dq2) instead of the env's noisy start, e.g. the RealAIGym protocol's
    hanging rest, the one start the protocol scores (run key ``fixed_start``)."""

    def __init__(self, env: gym.Env, state) -> None:
        super().__init__(env)
        from pendubot_gym.envs.swingup import require_swingup

        require_swingup(env, "fixed_start")
        try:
            x = np.array(state, dtype=np.float64)
        except (TypeError, ValueError):
            x = np.full(1, np.nan)
        if x.shape != (4,) or not np.all(np.isfinite(x)):
            raise ValueError(
                f"fixed_start must be 4 finite numbers (q1, q2, dq1, dq2), got {state!r}"
            )
        self.state = x

    def reset(self, *, seed=None, options=None):
        return self.env.reset(
            seed=seed, options={"state": self.state} if options is None else options
        )


class TopBonus(gym.Wrapper):
    """Training only: add ``weight * exp(-(e1^2 + e2^2) / 0.05 - (dq1^2 + dq2^2) / 2)``
    to the Pendubot swing-up reward (``e`` the wrapped errors from the target, rad;
    ``dq`` rad/s): a smooth bonus that peaks at rest on the target, where the env's
    own +1 is a box. It rewards holding still at the top over passing through the
    box; evaluation keeps the env's reward."""

    def __init__(self, env: gym.Env, weight: float) -> None:
        super().__init__(env)
        from pendubot_gym.envs.swingup import require_swingup

        require_swingup(env, "top_bonus")
        self.weight = _weight("top_bonus", weight)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        x = info["state"]
        e1, e2 = self.env.unwrapped._errors(x[0], x[1])
        c = (e1 * e1 + e2 * e2) / 0.05 + (x[2] * x[2] + x[3] * x[3]) / 2.0
        return obs, reward + self.weight * float(np.exp(-c)), terminated, truncated, info


class EnergyShaping(gym.Wrapper):
    """Training only: potential-based shaping (Ng, Harada & Russell, ICML 1999) of the
    Pendubot swing-up reward by the energy, ``F = gamma Phi(x') - Phi(x)`` with
    ``Phi(x) = -weight |E(x) - E*| / (E* - E_hang)`` (``E`` the total energy of the
    true state in the nominal model, J; ``E*`` that of the target equilibrium,
    ``E_hang`` that of the hanging rest) and ``Phi = 0`` after a termination.
    Shaping of this form leaves the optimal policies of the discounted task
    unchanged; it pays at once for the energy a swing-up must gain, where the
    env's reward pays only once link 2 is up. Evaluation keeps the env's reward."""

    def __init__(self, env: gym.Env, weight: float, gamma: float) -> None:
        super().__init__(env)
        from pendubot_gym.envs.swingup import EnergyGap, require_swingup

        require_swingup(env, "energy_shaping")
        self.weight = _weight("energy_shaping", weight)
        self.gamma = float(gamma)
        base = env.unwrapped
        self._gap = EnergyGap(base.nominal_params, base.target_state)
        self._phi = 0.0

    def potential(self, x) -> float:
        """``Phi(x)`` of the true state ``x`` (4,)."""
        return -self.weight * self._gap(x)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._phi = self.potential(info["state"])
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        phi = 0.0 if terminated else self.potential(info["state"])
        shaped = reward + self.gamma * phi - self._phi
        self._phi = phi
        return obs, shaped, terminated, truncated, info


class ActionRatePenalty(gym.Wrapper):
    """Training only: subtract ``weight * |a - a_prev|^2`` (the agent's actions, in
    [-1, 1]^k, of this step and the one before; nothing on an episode's first step)
    from the reward (any env): a price on the torque chatter a deterministic policy
    falls into when nothing else prices it. Evaluation keeps the env's reward."""

    def __init__(self, env: gym.Env, weight: float) -> None:
        super().__init__(env)
        self.weight = _weight("action_rate_penalty", weight)
        self._previous = None

    def reset(self, **kwargs):
        self._previous = None
        return self.env.reset(**kwargs)

    def step(self, action):
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(-1), -1.0, 1.0)
        obs, reward, terminated, truncated, info = self.env.step(action)
        if self._previous is not None:
            reward -= self.weight * float(np.sum((a - self._previous) ** 2))
        self._previous = a
        return obs, reward, terminated, truncated, info


class SuccessBonus(gym.Wrapper):
    """Training only: add ``weight`` to the reward of every step whose ``info`` says
    ``is_success`` (any env). Where the env's reward cannot tell the success
    tolerance from near misses (the pivot envs': within 0.01 rad and 0.05 rad/s,
    where ``exp(-|q - q^e|^2)`` is flat), it pays for the precision the evaluation
    asks; evaluation keeps the env's reward."""

    def __init__(self, env: gym.Env, weight: float) -> None:
        super().__init__(env)
        self.weight = _weight("success_bonus", weight)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        bonus = self.weight if info.get("is_success") else 0.0
        return obs, reward + bonus, terminated, truncated, info


def _weight(name: str, value) -> float:
    """``value`` as a reward weight (a number >= 0), else a ValueError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 0:
        raise ValueError(f"{name} must be a weight >= 0, got {value!r}")
    return float(value)


def _is_count(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def _count(n: int, noun: str) -> str:
    """``"1 episode"``, ``"3 episodes"``."""
    return f"{n} {noun}{'' if n == 1 else 's'}"


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def conditions_of(config: dict) -> list[str]:
    """The run's model-error conditions: ``condition`` is one name or a list of them
    (training env ``i`` takes entry ``i`` modulo the list's length: a mixture; the
    evaluation env takes the last)."""
    c = config["condition"]
    names = list(c) if isinstance(c, (list, tuple)) else [c]
    if not names:
        raise ValueError("condition must name at least one condition")
    return names


def eval_conditions(config: dict) -> list[str]:
    """The conditions a run is evaluated on: ``eval_conditions`` (a list), else the last
    of ``condition``; the best model is the best mean return over them."""
    names = config["eval_conditions"]
    if names is None:
        return conditions_of(config)[-1:]
    if not isinstance(names, (list, tuple)) or not names:
        raise ValueError(f"eval_conditions must be a list of condition names, got {names!r}")
    return list(names)


def make_env(
    env_id: str,
    config: dict,
    residual: bool,
    training: bool = True,
    index: int = -1,
    start_step: int = 0,
):
    """The env of a run: :func:`~pendubot_gym.wrappers.make_agent_env` with the run's
    env kwargs, condition (domain randomisation with ``"randomized"``; entry ``index``
    of a list of conditions), ``env_wrapper`` and residual scale, and for the training
    envs :class:`TopBonus`, :class:`SuccessBonus`, :class:`FixedStart` (``fixed_start``) and
    :class:`RandomStarts` (``random_starts``,
    ``target_starts``, and ``balance_first``: the run's first steps, of all its
    ``n_envs`` envs together, start near the target; ``start_step`` is the run's step
    count when this env is built, on a resume)."""
    from pendubot_gym.wrappers import make_agent_env

    names = conditions_of(config)
    env = make_agent_env(
        env_id,
        config["env_kwargs"],
        residual,
        config["residual_scale"],
        names[index % len(names)],
        config["env_wrapper"],
        config["residual_gate"] if residual else None,
    )
    if training and config["top_bonus"]:
        env = TopBonus(env, config["top_bonus"])
    if training and config["energy_shaping"]:
        env = EnergyShaping(env, config["energy_shaping"], config.get("gamma", 0.99))
    if training and config["action_rate_penalty"]:
        env = ActionRatePenalty(env, config["action_rate_penalty"])
    if training and config["success_bonus"]:
        env = SuccessBonus(env, config["success_bonus"])
    first = config["balance_first"]
    if not _is_count(first):
        raise ValueError(f"balance_first must be a whole number of steps >= 0, got {first!r}")
    if training and config["fixed_start"] is not None:
        if config["random_starts"] or config["target_starts"] or first:
            raise ValueError("fixed_start excludes random_starts, target_starts and balance_first")
        env = FixedStart(env, config["fixed_start"])
    if training and (config["random_starts"] or config["target_starts"] or first):
        n_envs = int(config["n_envs"])
        env = RandomStarts(
            env,
            config["random_starts"],
            config["target_starts"],
            config["target_spread"],
            balance_steps=-(-max(0, first - start_step) // n_envs),
        )
    return env


def zero_output_layer(model) -> None:
    """Zero the last layer of the actor: an untrained residual agent outputs 0.

    A SAC actor (without gSDE) also gets a constant log std, its policy's
    ``log_std_init`` (stable-baselines3's default -3: a std of 0.05 before the
    squashing), so that it explores near the reference: stable-baselines3 applies
    ``log_std_init`` only with gSDE, and its state-dependent log std otherwise
    starts near 0, a std of about 1, the whole action range.
    """
    import torch as th

    policy = model.policy
    log_std = getattr(getattr(policy, "actor", None), "log_std", None)
    if isinstance(log_std, th.nn.Linear):
        with th.no_grad():
            log_std.weight.zero_()
            log_std.bias.fill_(float(policy.actor_kwargs.get("log_std_init", -3.0)))
    if hasattr(policy, "actor") and hasattr(policy.actor, "mu"):
        mu = policy.actor.mu
        layer = (
            mu
            if isinstance(mu, th.nn.Linear)
            else [m for m in mu if isinstance(m, th.nn.Linear)][-1]
        )
    else:  # on-policy: the action head
        layer = policy.action_net
    with th.no_grad():
        layer.weight.zero_()
        layer.bias.zero_()


def actor_state(model) -> dict:
    """Copies of an off-policy model's actor (and its target, TD3) and SAC's entropy
    coefficient: what :func:`set_actor_state` puts back."""
    import copy

    state = {"actor": copy.deepcopy(model.actor.state_dict())}
    if getattr(model, "actor_target", None) is not None:
        state["actor_target"] = copy.deepcopy(model.actor_target.state_dict())
    if getattr(model, "log_ent_coef", None) is not None:
        state["log_ent_coef"] = model.log_ent_coef.detach().clone()
    return state


def set_actor_state(model, state: dict) -> None:
    """Put back an :func:`actor_state` (in place: the optimisers keep their tensors)."""
    import torch as th

    model.actor.load_state_dict(state["actor"])
    if "actor_target" in state:
        model.actor_target.load_state_dict(state["actor_target"])
    if "log_ent_coef" in state:
        with th.no_grad():
            model.log_ent_coef.copy_(state["log_ent_coef"])


def versions() -> dict[str, str]:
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
    with atomic_path(path) as tmp:
        Path(tmp).write_text(yaml.safe_dump(data, sort_keys=False))


class Run:
    """A training run in a folder; see the module docstring for its files."""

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
        self.stop_requested = False
        # Training wall-clock time (s): before this process, and when this one started.
        self._wall_prior, self._wall_start = 0.0, time.perf_counter()

    # --- files --------------------------------------------------------
    @property
    def checkpoint_dir(self) -> Path:
        return self.out / "checkpoint"

    def checkpoint_state(self) -> dict | None:
        path = self.checkpoint_dir / "state.json"
        return json.loads(path.read_text()) if path.exists() else None

    def save_checkpoint(self, model) -> None:
        d = self.checkpoint_dir
        d.mkdir(parents=True, exist_ok=True)
        save_model(model, d)
        if hasattr(model, "replay_buffer") and model.replay_buffer is not None:
            with atomic_path(d / "replay_buffer.pkl") as tmp:
                model.save_replay_buffer(tmp)
        write_json_atomic(
            d / "state.json",
            {
                "num_timesteps": int(model.num_timesteps),
                "time": time.time(),
                "wall_time": self._wall_prior + time.perf_counter() - self._wall_start,
            },
        )

    # --- building -----------------------------------------------------
    def _vec_env(
        self, n_envs: int, seed: int, monitor: bool, resume: bool = False, start_step: int = 0
    ):
        from stable_baselines3.common.monitor import Monitor
        from stable_baselines3.common.vec_env import DummyVecEnv

        c = self.config

        def factory(i):
            def make():
                env = make_env(self.env_id, c, self.residual, index=i, start_step=start_step)
                if monitor:
                    (self.out / "monitor").mkdir(parents=True, exist_ok=True)
                    # A resumed run appends to its Monitor logs (logs written before
                    # run_step was, go on without it).
                    path = self.out / "monitor" / f"env{i}"
                    keys = monitor_keys(path) if resume else ("run_step",)
                    env = RunStep(env, start_step, n_envs) if keys else env
                    env = Monitor(env, str(path), info_keywords=keys, override_existing=not resume)
                    if resume:  # its times go on from the log's start, not from 0
                        env.t_start = monitor_start(path, env.t_start)
                env.reset(seed=seed + i)
                env.action_space.seed(seed + i)
                return env

            return make

        return DummyVecEnv([factory(i) for i in range(n_envs)])

    def effective(self) -> dict:
        """Values the run uses in place of its configuration's: no uniform random
        warm-up (``learning_starts`` 0) around the reference of a residual or the
        trained agent of an ``init_model`` run (which acts with its own policy before
        its first update), for the off-policy algorithms."""
        if (self.residual or self.config["init_model"]) and self.algo in ("sac", "td3"):
            return {"learning_starts": 0}
        return {}

    def build(self, resume: bool):
        cls = algorithm_class(self.algo)
        c = self.config
        state = self.checkpoint_state() if resume else None
        if resume and state is None:
            raise ValueError(f"--resume: no checkpoint in {self.checkpoint_dir}")
        # A resumed run seeds its envs past the original seeds, not replaying its first episodes.
        offset = state["num_timesteps"] if state else 0
        if state is not None:
            supersede_episodes(self.out / "monitor", offset)
        env = self._vec_env(
            int(c["n_envs"]), self.seed + offset, monitor=True, resume=resume, start_step=offset
        )
        if c["normalize"]:
            from stable_baselines3.common.vec_env import VecNormalize

            if state is not None:
                env = VecNormalize.load(str(self.checkpoint_dir / "vecnormalize.pkl"), env)
            else:
                env = VecNormalize(env, norm_obs=True, norm_reward=True)
        # A copy: stable-baselines3 writes into policy_kwargs (use_sde), the run's config stays.
        kwargs = copy.deepcopy({k: v for k, v in c.items() if k not in RUN_KEYS})
        kwargs.update(self.effective())
        init = None if state is not None else c["init_model"]
        sigma = c["action_noise"]
        if sigma:
            # Gaussian exploration noise on the actions (std in action units):
            # stable-baselines3's TD3 explores with none unless it is given.
            if self.algo == "ppo" or not (isinstance(sigma, (int, float)) and sigma > 0):
                raise ValueError(f"action_noise is a std > 0 for sac or td3, got {sigma!r}")
            from stable_baselines3.common.noise import NormalActionNoise

            n = env.action_space.shape[0]
            kwargs["action_noise"] = NormalActionNoise(np.zeros(n), np.full(n, float(sigma)))
        if state is not None:
            # The run's (possibly changed) hyperparameters apply from the resume on;
            # the network and the buffer's size are those of the checkpoint.
            fixed = {"policy", "policy_kwargs", "buffer_size"}
            model = cls.load(
                str(self.checkpoint_dir / "model.zip"),
                env=env,
                tensorboard_log=str(self.out / "tb"),
                **{k: v for k, v in kwargs.items() if k not in fixed},
            )
            if (self.checkpoint_dir / "replay_buffer.pkl").exists():
                model.load_replay_buffer(str(self.checkpoint_dir / "replay_buffer.pkl"))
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

    # --- training -----------------------------------------------------
    def train(self, resume: bool = False, progress: bool = True) -> dict:
        """Train to ``n_timesteps`` (continuing a checkpoint with ``resume``); returns the
        summary written to ``config.yml``'s neighbour ``summary.json``."""
        from stable_baselines3.common.callbacks import BaseCallback

        critic_warmup = self.config["critic_warmup"]
        if not _is_count(critic_warmup):
            raise ValueError(
                f"critic_warmup must be a whole number of steps >= 0, got {critic_warmup!r}"
            )
        if critic_warmup and not (self.config["init_model"] and self.algo in ("sac", "td3")):
            raise ValueError("critic_warmup holds a trained agent's actor: it needs init_model")
        if not resume and (self.out / "config.yml").exists():
            raise ValueError(
                f"{self.out} holds a run already: continue it with --resume or give another --out"
            )
        self.out.mkdir(parents=True, exist_ok=True)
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
            # A resumed run may change its configuration (a curriculum): the
            # configurations before keep the step at which they ended.
            old = yaml.safe_load((self.out / "config.yml").read_text())
            history = old.pop("history", [])
            if old["config"] != c:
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
                history.append(
                    {"until_timestep": steps, "config": old["config"], "argv": old["argv"]}
                )
                record["history"] = history
        write = not resume or "history" in record
        model = self.build(resume)
        total = int(c["n_timesteps"])
        eval_envs = {
            name: make_env(self.env_id, dict(c, condition=name), self.residual, training=False)
            for name in eval_conditions(c)
        }
        if write:
            # Written once the run is built: a command that fails in its setup (a bad
            # hyperparameter's value, an unknown condition) leaves no run to block
            # the corrected command, nor a configuration change on a resumed one.
            effective = self.effective()
            if effective:
                record["effective"] = effective
            _write_yaml(self.out / "config.yml", record)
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
        run = self
        # An init_model run collects its first learning_starts steps with the trained
        # agent's own actions before any update: its gradient steps are held at 0.
        hold, gradient_steps = 0, None
        if c["init_model"] and self.algo in ("sac", "td3"):
            defaults = inspect.signature(algorithm_class(self.algo).__init__).parameters
            hold = int(c.get("learning_starts", defaults["learning_starts"].default))
            gradient_steps = c.get("gradient_steps", defaults["gradient_steps"].default)
        warmup = c["residual_warmup"]
        if not _is_count(warmup):
            raise ValueError(
                f"residual_warmup must be a whole number of steps >= 0, got {warmup!r}"
            )
        # critic_warmup: the trained agent's actor (and entropy coefficient) is put back
        # at every rollout for the first N steps, while the critic learns this run's
        # reward; a checkpoint within it holds that actor, so a resume keeps it.
        frozen = None
        if model.num_timesteps < critic_warmup:
            frozen = actor_state(model)
        evals_path = self.out / "evaluations.json"
        evaluations = read_evaluations(self.out) if resume else []
        if resume:
            mark_superseded(evaluations, model.num_timesteps, evals_path)
        self._wall_start = time.perf_counter()
        self._wall_prior = (self.checkpoint_state() or {}).get("wall_time", 0.0) if resume else 0.0

        class Periodic(BaseCallback):
            # Checkpoints are taken at the start of a rollout: every collected step is
            # then stored (and, for PPO, trained on), so count and buffer agree. A stop
            # request takes one there and ends training at the next step, which is not
            # part of the checkpoint and is collected again on --resume.
            def __init__(self):
                super().__init__()
                self.last_eval = model.num_timesteps
                self.last_ckpt = model.num_timesteps
                self.stop_saved = False

            def _on_rollout_start(self) -> None:
                n = self.model.num_timesteps
                if run.residual and n < warmup:
                    # Critic warm-up: the actor's output stays zero (the agent acts as
                    # the reference) while the critic learns the reference's values.
                    zero_output_layer(self.model)
                if hold:
                    self.model.gradient_steps = 0 if n < hold else gradient_steps
                held = frozen is not None and n < critic_warmup
                if held:
                    set_actor_state(self.model, frozen)
                if run.stop_requested:
                    run.save_checkpoint(self.model)
                    self.stop_saved = True
                    return
                if n - self.last_ckpt >= c["checkpoint_freq"]:
                    run.save_checkpoint(self.model)
                    self.last_ckpt = n
                # Within the critic warm-up the actor is the trained agent's, evaluated
                # at step 0: the evaluations start again with the first free step.
                if n - self.last_eval >= c["eval_freq"] and not held:
                    self.last_eval = n
                    run._evaluate(self.model, eval_envs, n, evaluations, evals_path)

            def _on_step(self) -> bool:
                return not self.stop_saved

            def _on_training_end(self) -> None:
                if run.residual and self.model.num_timesteps < warmup:
                    zero_output_layer(self.model)  # saved as it acted: the reference
                if frozen is not None and self.model.num_timesteps < critic_warmup:
                    set_actor_state(self.model, frozen)  # saved as it acted

        def request_stop(signum, frame):
            run.stop_requested = True

        if not resume:
            # The untrained agent is evaluated too: for a residual run it is the
            # reference, so the best model is never worse than the reference there.
            self._evaluate(model, eval_envs, 0, evaluations, evals_path)
        old = {s: signal.signal(s, request_stop) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            remaining = total - model.num_timesteps
            if remaining > 0:
                model.learn(
                    total_timesteps=remaining,
                    callback=Periodic(),
                    reset_num_timesteps=False,
                    progress_bar=progress,
                    tb_log_name="run",
                )
        finally:
            for s, h in old.items():
                signal.signal(s, h)
        # A stop has written its checkpoint already (unless it came before the first
        # rollout ended); a finished run writes its last one now.
        if not self.stop_requested or self.checkpoint_state() is None:
            self.save_checkpoint(model)
        state = self.checkpoint_state()
        summary = {"num_timesteps": state["num_timesteps"], "wall_time_s": state["wall_time"]}
        if not self.stop_requested:
            save_model(model, self.out, "final_")
            if not evaluations or evaluations[-1]["num_timesteps"] != model.num_timesteps:
                self._evaluate(model, eval_envs, model.num_timesteps, evaluations, evals_path)
            summary["final_evaluation"] = evaluations[-1]
        summary["stopped"] = self.stop_requested
        write_json_atomic(self.out / "summary.json", summary)
        return summary

    def _evaluate(self, model, eval_envs: dict, n, evaluations, path) -> None:
        """Evaluate on each evaluation env ({condition: env}, the same seeds); the row's
        success rate and mean return are the means over the envs (and, with several,
        per condition). A model behind VecNormalize acts on its current statistics."""
        from pendubot_gym.compare import NormalizedAgent, normalization_stats

        venv = model.get_vec_normalize_env()
        policy = model if venv is None else NormalizedAgent(model, **normalization_stats(venv))
        rows = {}
        for name, env in eval_envs.items():
            s = evaluate_policy(
                policy,
                env,
                n_episodes=int(self.config["eval_episodes"]),
                seed=EVAL_SEED,
            ).summary()
            rows[name] = {"success_rate": s["success_rate"], "return_mean": s["return"]["mean"]}
        row = {
            "num_timesteps": int(n),
            "wall_time_s": round(self._wall_prior + time.perf_counter() - self._wall_start, 1),
            "success_rate": float(np.mean([r["success_rate"] for r in rows.values()])),
            "return_mean": float(np.mean([r["return_mean"] for r in rows.values()])),
        }
        if len(rows) > 1:
            row["conditions"] = rows
        key = selection_key(self.config)
        if key == "protocol_score":
            from pendubot_gym.analysis.realaigym import score_agent

            meta = {"residual": self.residual, "env_wrapper": self.config["env_wrapper"]}
            row[key] = score_agent(model, meta)["score"]
        best = best_row(evaluations, self.config)
        evaluations.append(row)
        write_json_atomic(path, evaluations)
        if best is None or row[key] > best[key]:
            save_model(model, self.out, "best_")


def mark_superseded(evaluations: list[dict], step: int, path: Path) -> None:
    """A run killed without its stop checkpoint (SIGKILL, a crash) resumes from an
    earlier checkpoint, at ``step``, and evaluates its later steps again. Its rows past
    ``step`` stay (``best_model.zip`` may be one of their models) and get
    ``"superseded": true``; the rows without it are one timeline, a row per step."""
    late = [e for e in evaluations if e["num_timesteps"] > step and not e.get("superseded")]
    if late:
        logger.warning(
            "--resume from step %d: marked superseded, %s after it",
            step,
            _count(len(late), "evaluation"),
        )
        for e in late:
            e["superseded"] = True
        write_json_atomic(path, evaluations)


def _monitor_header(csv_path: Path) -> tuple[dict, list[str]]:
    """A Monitor log's header: its first line's JSON (``t_start``, ``env_id``) and its
    second line's column names ({} and [] where it has none)."""
    if not csv_path.exists():
        return {}, []
    with open(csv_path, encoding="utf-8") as f:
        first, second = f.readline(), f.readline()
    try:
        meta = json.loads(first.lstrip("#"))
    except ValueError:
        meta = {}
    columns = second.rstrip("\r\n").split(",") if second.strip() else []
    return (meta if isinstance(meta, dict) else {}), columns


def _monitor_csv(path: Path) -> Path:
    """The Monitor log of ``path`` (``env<i>``, without the suffix)."""
    return path.with_name(path.name + ".monitor.csv")


def monitor_start(path: Path, default: float) -> float:
    """The ``t_start`` (s since the epoch) in the header of the Monitor log at ``path``
    (``env<i>``, without the suffix), else ``default``. A resumed Monitor appends to
    the log but counts its ``t`` from its own start; counted from the log's,
    ``t_start + t`` (what ``load_results`` sorts the episodes by) keeps rising."""
    start = _monitor_header(_monitor_csv(path))[0].get("t_start")
    return float(start) if isinstance(start, (int, float)) else default


def monitor_keys(path: Path) -> tuple[str, ...]:
    """The info keys the Monitor log at ``path`` (``env<i>``, without the suffix)
    records: ``("run_step",)``, or ``()`` for a log written before it was."""
    csv_path = _monitor_csv(path)
    if not csv_path.exists():
        return ("run_step",)
    return ("run_step",) if "run_step" in _monitor_header(csv_path)[1] else ()


def supersede_episodes(monitor_dir: Path, step: int) -> None:
    """A resume from the checkpoint at ``step`` collects the steps after it again: the
    Monitor rows of episodes that ended after it move from ``env<i>.monitor.csv`` to
    ``env<i>.superseded.csv`` (both written atomically; stable-baselines3's
    ``load_results`` reads only the first), so the Monitor logs are one timeline."""
    for path in sorted(monitor_dir.glob("*.monitor.csv")):
        columns = _monitor_header(path)[1]
        if "run_step" not in columns:
            continue
        column = columns.index("run_step")
        lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
        keep, late = lines[:2], []
        for line in lines[2:]:
            (late if int(next(csv.reader([line]))[column]) > step else keep).append(line)
        if not late:
            continue
        logger.warning(
            "--resume from step %d: %s of %s after it moved to its superseded log",
            step,
            _count(len(late), "episode"),
            path.name,
        )
        old = path.with_name(path.name.replace(".monitor.csv", ".superseded.csv"))
        before = old.read_text(encoding="utf-8") if old.exists() else lines[1]
        with atomic_path(old) as tmp:
            Path(tmp).write_text(before + "".join(late), encoding="utf-8")
        with atomic_path(path) as tmp:
            Path(tmp).write_text("".join(keep), encoding="utf-8")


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

"""The configuration of a training run: its run keys, typed and checked where they are
declared (:class:`RunConfig`), and the YAML hyperparameter files it is read from.

A run's configuration is one dict, as ``config.yml`` records it: the run keys of
:class:`RunConfig` and keyword arguments of the algorithm's constructor
(``learning_rate``, ``batch_size``, ``policy_kwargs``, ...). :func:`load_config`
reads it from ``<baselines>/hyperparams/<algo>.yml`` (rl-baselines3-zoo style: the
env's section over the ``default`` one) and checks every run key and the
algorithm's keys most often given by hand, so that a bad value is named at the
start, not deep in stable-baselines3. The checks that need the run's algorithm
(:meth:`RunConfig.check_algorithm`) are made when the run is built.

YAML and stable-baselines3 are imported only by the functions that need them.
"""

from __future__ import annotations

import copy
import dataclasses
import inspect
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym

import pendubot_gym
from pendubot_gym.agents import baselines_dir
from pendubot_gym.checks import finite_state, is_count, is_number, is_weight
from pendubot_gym.realaigym.scoring import torque_rate_wrapper
from pendubot_gym.wrappers.residual import GATES

__all__ = [
    "ACTIVATIONS",
    "ALGORITHM_CHECKS",
    "ALGOS",
    "RUN_KEYS",
    "SELECT_BY",
    "Check",
    "RunConfig",
    "algorithm_class",
    "algorithm_kwargs",
    "hyperparams_dir",
    "load_config",
    "parse_overrides",
]

ALGOS = ("sac", "td3", "ppo")
#: What picks ``best_model.zip`` among the evaluations (``select_by``): the mean
#: return of the training reward, or the RealAIGym protocol's score of one episode
#: (:func:`pendubot_gym.realaigym.scoring.score_agent`; runs with a TorqueRate ``env_wrapper``).
SELECT_BY = ("return", "realaigym")


@dataclass(frozen=True)
class Check:
    """What a key's value must be: ``ok(value)`` true, else the ValueError
    ``"<key> must be <what>, got <value!r>"`` (or ``message``, where given)."""

    what: str
    ok: Callable[[Any], bool]
    message: str | None = None

    def __call__(self, key: str, value) -> None:
        if not self.ok(value):
            raise ValueError(self.message or f"{key} must be {self.what}, got {value!r}")


def _is_mapping(value) -> bool:
    return isinstance(value, Mapping)


def key(default=None, check: Check | None = None, *, factory=None):
    """A field of :class:`RunConfig`: its default (``factory()`` for a list or a dict)
    and the :class:`Check` of its value (None: the key is not checked here)."""
    metadata = {"check": check} if check is not None else {}
    if factory is not None:
        return field(default_factory=factory, metadata=metadata)
    return field(default=default, metadata=metadata)


STEPS = Check("a whole number of steps >= 0", is_count)
#: A period or a count that must be at least one.
AT_LEAST_ONE = Check("a whole number >= 1", lambda v: is_count(v) and v >= 1)
#: A reward weight; 0 (or anything false) leaves the wrapper out.
WEIGHT = Check("a weight >= 0", lambda v: not v or is_weight(v))
PROBABILITY = Check(
    "a probability in [0, 1]", lambda v: not v or (isinstance(v, (int, float)) and 0 <= v <= 1)
)


@dataclass(frozen=True)
class RunConfig:
    """The run keys of a configuration: what configures the run rather than the
    algorithm, with their defaults. Each field's check is declared beside it and made
    on creation (a ValueError naming the key), then the checks between keys.

    Build one from a whole configuration with :meth:`from_dict`; the training-only
    keys (starts, shaping) apply to the training envs only, never to the evaluation.
    """

    # --- length and parallelism -------------------------------------------------
    n_timesteps: int = key(100_000, STEPS)
    """Environment steps of the run, all training envs together (PPO collects whole
    rollouts, ``n_steps * n_envs`` steps, so it runs to the next multiple)."""
    n_envs: int = key(1, Check("a whole number of envs >= 1", lambda v: is_count(v) and v >= 1))
    """Training envs stepped together (a DummyVecEnv); env ``i`` is seeded ``seed + i``."""

    # --- the env and the residual ----------------------------------------------
    env_kwargs: dict = key(factory=dict, check=Check("a mapping of gym.make kwargs", _is_mapping))
    """Keyword arguments of ``gym.make`` for the training and evaluation envs (e.g.
    ``dt``, ``episode_time``, s); checked by the env."""
    residual_scale: float = key(
        0.2, Check("a number in (0, 2]", lambda v: is_number(v) and 0 < v <= 2)
    )
    """Residual runs: the residual's authority, a fraction of the torque limit in (0, 2]
    (checked by :class:`~pendubot_gym.wrappers.ResidualAction`)."""
    residual_gate: str | None = key(None, Check(f"one of {list(GATES)}", GATES.__contains__))
    """Residual runs: None (the residual acts on every step), ``"swingup"`` (only while
    the reference swings up) or ``"balance"`` (only while it balances)."""

    # --- evaluations and checkpoints --------------------------------------------
    eval_freq: int = key(10_000, AT_LEAST_ONE)
    """Steps between evaluations (taken at the start of a rollout)."""
    eval_episodes: int = key(10, AT_LEAST_ONE)
    """Episodes of each evaluation, per evaluation condition (seeds from 10000)."""
    checkpoint_freq: int = key(10_000, AT_LEAST_ONE)
    """Steps between checkpoints (``checkpoint/``)."""
    normalize: bool = key(False, Check("true or false", lambda v: isinstance(v, bool)))
    """Learn behind VecNormalize (observations and rewards); the statistics are saved
    beside each model."""

    # --- model errors ------------------------------------------------------------
    condition: str | list[str] = key(
        "nominal",
        Check(
            "at least one condition",
            lambda v: not isinstance(v, (list, tuple)) or bool(v),
            message="condition must name at least one condition",
        ),
    )
    """The model-error condition of the training envs
    (:data:`pendubot_gym.wrappers.CONDITIONS`; ``randomized`` is domain
    randomisation), or a list: training env ``i`` takes entry ``i`` modulo its length
    (a mixture), the evaluation the last."""

    # --- training starts (PendubotSwingUp-v0) -------------------------------------
    random_starts: float = key(0.0, PROBABILITY)
    """Fraction of the training episodes that start anywhere: angles uniform on the
    circle, speeds uniform within +-2 rad/s (:class:`train.shaping.RandomStarts`)."""
    target_starts: float = key(0.0, PROBABILITY)
    """Fraction of the training episodes that start near the target, within
    ``target_spread``."""
    balance_first: int = key(0, STEPS)
    """Steps of the run (all envs together) during which every training episode starts
    near the target: a balance-first curriculum."""
    target_spread: list[float] = key(
        factory=lambda: [0.2, 0.5],
        check=Check(
            "two numbers >= 0 (rad, rad/s)",
            lambda v: (
                isinstance(v, (list, tuple))
                and len(v) == 2
                and all(is_number(x) and x >= 0 for x in v)
            ),
        ),
    )
    """Half-widths of the starts near the target: ``[rad, rad/s]`` (angles, speeds)."""
    fixed_start: list[float] | None = key(
        None,
        Check(
            "4 finite numbers (q1, q2, dq1, dq2)",
            lambda v: v is None or finite_state(v) is not None,
        ),
    )
    """Every training episode starts exactly at this state ``[q1, q2, dq1, dq2]`` (rad,
    rad/s), e.g. the RealAIGym protocol's hanging rest (:class:`train.shaping.FixedStart`;
    not with the three keys above)."""

    # --- reward shaping (training reward only) ------------------------------------
    top_bonus: float = key(0.0, WEIGHT)
    """Weight of the smooth bonus for holding still at the top
    (:class:`train.shaping.TopBonus`; PendubotSwingUp-v0)."""
    energy_shaping: float = key(0.0, WEIGHT)
    """Weight of the potential-based energy shaping
    (:class:`train.shaping.EnergyShaping`; PendubotSwingUp-v0)."""
    action_rate_penalty: float = key(0.0, WEIGHT)
    """Price of the change of action per step, ``w |a - a_prev|^2``
    (:class:`train.shaping.ActionRatePenalty`; any env)."""
    success_bonus: float = key(0.0, WEIGHT)
    """Reward added on every step whose ``info["is_success"]`` is true
    (:class:`train.shaping.SuccessBonus`; any env)."""

    # --- the learner ---------------------------------------------------------------
    residual_warmup: int = key(0, STEPS)
    """Residual runs: steps during which the actor's output is held at zero (the agent
    acts as the reference) while the critic learns the reference's values."""
    action_noise: float = key(0.0, Check("a std >= 0", lambda v: is_number(v) and v >= 0))
    """Std of Gaussian exploration noise on the actions (action units, in [-1, 1]);
    0: none (SAC, TD3 only; :meth:`check_algorithm`)."""
    eval_conditions: list[str] | None = key(
        None,
        Check(
            "a list of condition names",
            lambda v: v is None or (isinstance(v, (list, tuple)) and bool(v)),
        ),
    )
    """The conditions each evaluation runs on (the same seeds on each; the row's figures
    are their means); None: the last of ``condition``."""
    env_wrapper: str | dict | None = key(
        None,
        Check(
            'None, "module:Class" or {"module:Class": {kwargs}}',
            lambda v: v is None or isinstance(v, str) or (_is_mapping(v) and len(v) == 1),
        ),
    )
    """A wrapper over the env, ``"module:Class"`` or ``{"module:Class": {kwargs}}``
    (rl-baselines3-zoo's key; :func:`pendubot_gym.wrappers.agent_env.resolve_wrapper`)."""
    select_by: str = key("return", Check(f"one of {', '.join(SELECT_BY)}", SELECT_BY.__contains__))
    """What picks ``best_model.zip``: ``return`` (the evaluations' mean return) or
    ``realaigym`` (the protocol's score; a TorqueRate ``env_wrapper``, raw observations)."""
    init_model: str | None = key(
        None, Check("a path to a .zip", lambda v: v is None or isinstance(v, (str, Path)))
    )
    """A trained agent's ``.zip`` (same algorithm and env) a new run starts from, with
    this run's hyperparameters, an empty buffer and a step count from 0 (runs from
    scratch; rl-baselines3-zoo's ``--trained-agent``)."""
    critic_warmup: int = key(0, STEPS)
    """``init_model`` runs (SAC, TD3): steps during which the trained actor and entropy
    coefficient are put back at every rollout while the critic learns this run's reward."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            check = f.metadata.get("check")
            if check is not None:
                check(f.name, getattr(self, f.name))
        starts = self.random_starts or self.target_starts or self.balance_first
        if self.fixed_start is not None and starts:
            raise ValueError("fixed_start excludes random_starts, target_starts and balance_first")
        p, p_target = self.random_starts, self.target_starts
        if (p or 0.0) + (p_target or 0.0) > 1.0:
            raise ValueError(f"random_starts + target_starts must be <= 1, got {p} + {p_target}")
        if self.select_by == "realaigym":
            try:
                torque_rate_wrapper(self.env_wrapper)
            except ValueError as e:
                raise ValueError(f"select_by: realaigym scores the protocol: {e}") from None
            if self.normalize:
                raise ValueError(
                    "select_by: realaigym scores raw observations: set normalize false"
                )

    @classmethod
    def from_dict(cls, config: Mapping[str, Any]) -> RunConfig:
        """The run keys of a whole configuration (the algorithm's keys left out; a
        missing key takes its default), checked."""
        return cls(**{k: config[k] for k in RUN_KEYS if k in config})

    def as_dict(self) -> dict[str, Any]:
        """The run keys and their values (copies), in declaration order."""
        return dataclasses.asdict(self)

    def check_algorithm(self, algo: str) -> None:
        """The checks that need the run's algorithm: ``critic_warmup`` holds an
        ``init_model`` actor of SAC or TD3; ``action_noise`` is a std > 0 for SAC or TD3."""
        if self.critic_warmup and not (self.init_model and algo in ("sac", "td3")):
            raise ValueError("critic_warmup holds a trained agent's actor: it needs init_model")
        sigma = self.action_noise
        if sigma and (algo == "ppo" or not (isinstance(sigma, (int, float)) and sigma > 0)):
            raise ValueError(f"action_noise is a std > 0 for sac or td3, got {sigma!r}")

    @property
    def conditions(self) -> list[str]:
        """The training envs' conditions: ``condition`` as a list."""
        c = self.condition
        return list(c) if isinstance(c, (list, tuple)) else [c]

    def condition_of(self, index: int) -> str:
        """The condition of training env ``index`` (-1: the evaluation's default)."""
        names = self.conditions
        return names[index % len(names)]

    @property
    def evaluation_conditions(self) -> list[str]:
        """The conditions a run is evaluated on: ``eval_conditions``, else the last of
        ``condition``."""
        if self.eval_conditions is None:
            return self.conditions[-1:]
        return list(self.eval_conditions)


#: The run keys, in the order a configuration (and ``config.yml``) lists them.
RUN_KEYS = tuple(f.name for f in dataclasses.fields(RunConfig))

#: Checks of the algorithm's keys most often given by hand (``--hp``).
#: The activations a configuration names in ``policy_kwargs: {activation_fn: ...}``
#: (YAML holds a name, stable-baselines3 takes the torch.nn class).
ACTIVATIONS = {"tanh": "Tanh", "relu": "ReLU", "elu": "ELU", "silu": "SiLU"}


def _policy_kwargs_ok(v) -> bool:
    return isinstance(v, Mapping) and v.get("activation_fn", "tanh") in ACTIVATIONS


ALGORITHM_CHECKS = {
    "policy_kwargs": Check(
        f"a mapping, its activation_fn (if given) one of {', '.join(ACTIVATIONS)}",
        _policy_kwargs_ok,
    ),
    "learning_rate": Check("a number > 0", lambda v: is_number(v) and v > 0),
    "batch_size": Check("a whole number >= 1", lambda v: is_count(v) and v >= 1),
    "buffer_size": Check("a whole number >= 1", lambda v: is_count(v) and v >= 1),
    "learning_starts": Check("a whole number of steps >= 0", is_count),
    "gamma": Check("a number in (0, 1]", lambda v: is_number(v) and 0 < v <= 1),
    "n_steps": Check("a whole number of steps >= 1", lambda v: is_count(v) and v >= 1),
    # stable-baselines3 takes a tau out of (0, 1] and trains to NaN on it.
    "tau": Check("a number in (0, 1]", lambda v: is_number(v) and 0 < v <= 1),
}


def algorithm_class(algo: str):
    """The stable-baselines3 class of ``algo`` (``sac``, ``td3`` or ``ppo``)."""
    if algo not in ALGOS:
        raise ValueError(f"unknown algorithm {algo!r}; choose one of {', '.join(ALGOS)}")
    import stable_baselines3 as sb3

    return {"sac": sb3.SAC, "td3": sb3.TD3, "ppo": sb3.PPO}[algo]


def algorithm_kwargs(config: Mapping[str, Any]) -> dict[str, Any]:
    """The keys of a configuration that are the algorithm's (not run keys), a copy,
    ``policy_kwargs["activation_fn"]`` the torch.nn class it names."""
    kwargs = copy.deepcopy({k: v for k, v in config.items() if k not in RUN_KEYS})
    name = (kwargs.get("policy_kwargs") or {}).get("activation_fn")
    if name is not None:
        import torch.nn

        kwargs["policy_kwargs"]["activation_fn"] = getattr(torch.nn, ACTIVATIONS[name])
    return kwargs


def hyperparams_dir() -> Path:
    """The folder of the hyperparameter files, ``<baselines>/hyperparams``
    (:func:`pendubot_gym.agents.baselines_dir`)."""
    return baselines_dir() / "hyperparams"


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """``["key=value", ...]`` with YAML values (``learning_rate=1e-3``, ``policy_kwargs={...}``)."""
    import yaml

    out = {}
    for item in items:
        k, sep, value = item.partition("=")
        if not sep or not k:
            raise ValueError(f"a hyperparameter override must read key=value, got {item!r}")
        try:
            parsed = yaml.safe_load(value)
        except yaml.YAMLError as e:
            problem = getattr(e, "problem", None) or type(e).__name__
            raise ValueError(
                f"--hp {item!r}: the value is not YAML ({problem}); quote a string, "
                "e.g. key='a b', and close every bracket"
            ) from None
        if isinstance(parsed, str):  # YAML 1.1 reads 1e-4 as a string
            try:
                parsed = float(parsed)
            except ValueError:
                pass
        out[k.strip()] = parsed
    return out


def _read_sections(path: Path, yaml) -> dict:
    """The sections of a hyperparameter file given by hand (``--config``): a mapping
    with at least one section, else a ValueError (an empty file would silently train
    on the built-in defaults)."""
    try:
        sections = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise ValueError(f"{path} is not YAML: {e}") from None
    if not sections:
        raise ValueError(
            f"{path} is empty: give it a default section and/or one named for the env "
            "(e.g. 'default: {learning_rate: 3.0e-4}')"
        )
    if not isinstance(sections, Mapping):
        raise ValueError(f"{path} must map section names to keys, got {sections!r}")
    return sections


def load_config(
    env_id: str,
    algo: str,
    config_path: str | Path | None = None,
    overrides: dict | None = None,
    residual: bool = False,
) -> dict[str, Any]:
    """The configuration of a run of ``algo`` on ``env_id``, with ``overrides`` applied.

    From ``config_path`` or ``<baselines>/hyperparams/<algo>.yml``: the section named
    by the env id over the file's ``default`` section, and for ``residual`` runs the
    sections ``residual`` and ``"<env id> residual"`` over those, all over the
    defaults of :class:`RunConfig`. Keys are run keys and keyword arguments of the
    algorithm's constructor; anything else, or a bad value of a run key or of
    :data:`ALGORITHM_CHECKS`, is a ValueError naming the key.
    """
    import yaml

    cls = algorithm_class(algo)
    if env_id not in gym.registry:
        raise ValueError(
            f"unknown env id {env_id!r}; registered: {', '.join(pendubot_gym.ENV_IDS)}"
        )
    path = Path(config_path) if config_path else hyperparams_dir() / f"{algo}.yml"
    if not path.exists():
        raise ValueError(f"no hyperparameter file {path}")
    sections = _read_sections(path, yaml) if config_path else yaml.safe_load(path.read_text())
    names = ["default", env_id] + (["residual", f"{env_id} residual"] if residual else [])
    config = RunConfig().as_dict()
    for name in names:
        section = (sections or {}).get(name) or {}
        if not isinstance(section, Mapping):
            raise ValueError(f"{path}: section {name!r} must map keys to values, got {section!r}")
        config.update(section)
    config.update(overrides or {})
    allowed = set(inspect.signature(cls.__init__).parameters) - {"self", "env"}
    unknown = sorted(k for k in config if k not in RUN_KEYS and k not in allowed)
    if unknown:
        raise ValueError(
            f"unknown hyperparameter(s) {unknown} for {algo}; run keys: {sorted(RUN_KEYS)}, "
            f"{cls.__name__} takes: {sorted(allowed)}"
        )
    RunConfig.from_dict(config)
    for name, check in ALGORITHM_CHECKS.items():
        if name in config:
            check(name, config[name])
    config.setdefault("policy", "MlpPolicy")
    return config

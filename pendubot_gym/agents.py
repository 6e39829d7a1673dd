"""Trained agents: where the shipped ones live, loading them, and the env each one meets.

A shipped agent is ``<models>/<env>/<name>.zip`` (a stable-baselines3 model) and
``<name>.json``, its metadata, with at least ``algo`` (sac, td3, ppo), ``residual``
(bool), ``residual_scale`` and ``env_kwargs``; ``env_wrapper`` names the wrapper it
acts through as ``"module:Class"`` (:func:`pendubot_gym.wrappers.agent_env.resolve_wrapper`
also reads the import paths of earlier releases). ``scratch`` and ``residual`` are
the names the comparison looks for. stable-baselines3 is imported only to load one.
"""

from __future__ import annotations

import copy
import json
import logging
import os
import zipfile
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from pendubot_gym.episodes import batch_predictor
from pendubot_gym.registration import ENTRY_POINTS
from pendubot_gym.wrappers import make_agent_env

__all__ = [
    "AGENTS",
    "BASELINES_ENV",
    "NormalizedAgent",
    "shipped_agent_env",
    "baselines_dir",
    "check_agent_spaces",
    "load_agent",
    "missing_agent",
    "models_dir",
    "normalization_stats",
    "shipped_models",
]

log = logging.getLogger(__name__)

#: Environment variable naming the baselines folder (hyperparams/, models/, results).
BASELINES_ENV = "PENDUBOT_GYM_BASELINES"


def baselines_dir() -> Path:
    """The baselines folder (RL hyperparameters, shipped models, results).

    ``$PENDUBOT_GYM_BASELINES`` if set; else ``baselines/`` of the source tree the
    package runs from, when it has one (a clone, or an editable install of it); else
    ``baselines/`` under the working directory. An installed wheel ships no models:
    point the variable, or the commands' ``--models``, at a clone's ``baselines/``.
    """
    if os.environ.get(BASELINES_ENV):
        return Path(os.environ[BASELINES_ENV])
    tree = Path(__file__).resolve().parents[1]
    if (tree / "pyproject.toml").is_file() and (tree / "baselines").is_dir():  # a source tree
        return tree / "baselines"
    return Path("baselines")


def models_dir(models: str | os.PathLike | None = None) -> Path:
    """``models`` if given, else the shipped agents' folder ``baselines_dir() / "models"``."""
    return Path(models) if models is not None else baselines_dir() / "models"


def shipped_models(pattern: str, models: Path) -> Path | None:
    """``models`` if it holds agents matching ``pattern`` and stable-baselines3 is
    installed to run them (else None, with a warning if agents are shipped but
    cannot run)."""
    if not any(models.glob(pattern)):
        return None
    try:
        import stable_baselines3  # noqa: F401
    except ImportError:
        log.warning("agents are shipped in %s; pip install '.[train]' to evaluate them", models)
        return None
    return models


def missing_agent(folder: Path, name: str) -> str:
    """What an error about the missing agent ``folder/name.zip`` adds: the file
    looked for and the agents shipped in ``folder``."""
    shipped = sorted(p.stem for p in folder.glob("*.zip"))
    return f"(no {folder / name}.zip; shipped there: {', '.join(shipped) or 'none'})"


#: The agents the comparison looks for in ``<models>/<env>/``.
AGENTS = ("scratch", "residual")


#: The algorithm of a stable-baselines3 zip, by the module of its policy class.
POLICY_MODULES = {
    "stable_baselines3.sac.policies": "sac",
    "stable_baselines3.td3.policies": "td3",
    "stable_baselines3.common.policies": "ppo",  # ActorCriticPolicy (PPO, A2C)
}


def zip_algo(zip_path: Path) -> str | None:
    """The algorithm (sac, td3, ppo) whose model the stable-baselines3 zip holds, read from
    its policy class; None if not one of those. ValueError if it is no such zip."""
    try:
        with zipfile.ZipFile(zip_path) as f:
            data = json.loads(f.read("data"))
        module = data["policy_class"]["__module__"]
    except (OSError, KeyError, TypeError, ValueError, zipfile.BadZipFile) as e:
        raise ValueError(f"{zip_path} is not a stable-baselines3 model ({e})") from None
    return POLICY_MODULES.get(module)


def load_agent(models_dir: str | Path, env_id: str, name: str) -> tuple[Any, dict] | None:
    """The shipped agent ``name`` of ``env_id`` and its metadata, or None if absent.

    A ValueError names the file and what does not fit: a ``.json`` that is not valid
    JSON, an ``algo`` that is not the zip's algorithm, a zip that is no model, or a
    model whose observation or action space is not that of its env (``env_id``, or the
    ``.json``'s ``env_id``, with the ``.json``'s env kwargs and wrapper).
    """
    folder = Path(models_dir) / env_id
    zip_path, meta_path = folder / f"{name}.zip", folder / f"{name}.json"
    if not zip_path.exists():
        return None
    try:
        meta = json.loads(meta_path.read_text()) if meta_path.exists() else {}
    except ValueError as e:
        raise ValueError(f"{meta_path} is not valid JSON ({e}): fix or replace it") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{meta_path} must hold a JSON object, got {type(meta).__name__}")
    algo = meta.get("algo")
    import stable_baselines3 as sb3  # an optional extra, imported when an agent is loaded

    classes = {"sac": sb3.SAC, "td3": sb3.TD3, "ppo": sb3.PPO}
    if algo not in classes:
        raise ValueError(f"{meta_path}: 'algo' must be one of {sorted(classes)}, got {algo!r}")
    held = zip_algo(zip_path)
    if held is not None and held != algo:
        raise ValueError(
            f"{zip_path} holds a {held.upper()} model but {meta_path.name} says 'algo': "
            f"{algo!r}: set 'algo' to {held!r} or ship the .json of that model"
        )
    try:
        model = classes[algo].load(str(zip_path), device="cpu")
    except (AttributeError, KeyError, RuntimeError, TypeError, ValueError) as e:
        raise ValueError(
            f"{zip_path} does not load as {algo.upper()} ({type(e).__name__}: {e}): "
            f"check 'algo' in {meta_path.name}"
        ) from None
    check_agent_spaces(model, env_id, meta, zip_path)
    if meta.get("observation_normalization"):
        try:
            model = NormalizedAgent(model, **meta["observation_normalization"])
        except (TypeError, ValueError) as e:
            raise ValueError(f"{meta_path}: 'observation_normalization': {e}") from None
    return model, meta


def check_agent_spaces(model, env_id: str, meta: dict, zip_path: Path) -> None:
    """ValueError unless ``model`` (from ``zip_path``) acts on the env its metadata
    ``meta`` builds: the env it is shipped for (``env_id``, when registered; the
    ``.json``'s ``env_id`` must agree) with the ``.json``'s env kwargs and wrapper.
    Nothing is checked for a folder that is no env id and a ``.json`` without one."""
    trained_on = meta.get("env_id") or env_id
    if env_id in ENTRY_POINTS and trained_on != env_id:
        raise ValueError(
            f"{zip_path} was trained on {trained_on} (its .json's env_id), not on {env_id}: "
            f"move it to the {trained_on} folder"
        )
    if trained_on not in ENTRY_POINTS:
        return
    try:
        env = shipped_agent_env(trained_on, meta)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{zip_path}: its .json does not make a {trained_on} env ({e})") from None
    try:
        for space in ("observation_space", "action_space"):
            theirs, ours = getattr(model, space).shape, getattr(env, space).shape
            if theirs != ours:
                raise ValueError(
                    f"{zip_path}: the model's {space.replace('_', ' ')} has shape {theirs}, "
                    f"that of {trained_on} with its .json's env kwargs and wrapper {ours}: the "
                    "model was trained on another env; ship it with the .json of its training"
                )
    finally:
        env.close()


def normalization_stats(venv) -> dict:
    """The observation statistics of a stable-baselines3 VecNormalize, as
    :class:`NormalizedAgent` takes them: ``mean``, ``var`` (lists), ``epsilon``, ``clip``."""
    return {
        "mean": venv.obs_rms.mean.tolist(),
        "var": venv.obs_rms.var.tolist(),
        "epsilon": float(venv.epsilon),
        "clip": float(venv.clip_obs),
    }


class NormalizedAgent:
    """A model trained behind stable-baselines3's VecNormalize, acting on raw
    observations: ``predict`` feeds it ``clip((obs - mean) / sqrt(var + epsilon),
    -clip, clip)`` (VecNormalize's formula, with the statistics given: those shipped
    with the model, or, in training's evaluations, the run's current ones)."""

    def __init__(self, model, mean, var, epsilon: float, clip: float) -> None:
        self.model = model
        self.mean = np.asarray(mean, dtype=np.float64)
        self.scale = np.sqrt(np.asarray(var, dtype=np.float64) + epsilon)
        self.clip = float(clip)
        if self.mean.shape != model.observation_space.shape or self.scale.shape != self.mean.shape:
            raise ValueError(
                f"normalisation statistics of shape {self.mean.shape} / {self.scale.shape} do "
                f"not fit the model's observations {model.observation_space.shape}"
            )

    @property
    def observation_space(self):
        return self.model.observation_space

    @property
    def action_space(self):
        return self.model.action_space

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.clip((np.asarray(observation) - self.mean) / self.scale, -self.clip, self.clip)
        return self.model.predict(obs.astype(np.float32), state, episode_start, deterministic)

    def batch_predictor(self):
        """Its ``predict`` on a batch, row ``i`` bit for bit ``predict(obs[i])``: the
        normalisation (element-wise) on the batch, then the model's batch predictor
        (:func:`pendubot_gym.episodes.batch_predictor`); None if the model has none."""
        inner = batch_predictor(self.model)
        if inner is None:
            return None
        rows = copy.copy(self)
        rows.model = SimpleNamespace(predict=inner)
        return rows.predict


def shipped_agent_env(env_id: str, meta: dict, condition: str = "nominal", env_kwargs=None):
    """The env of a shipped agent (its metadata ``meta``; ``{}`` for the reference) under
    ``condition``, with ``env_kwargs`` (default: the agent's)."""
    return make_agent_env(
        env_id,
        meta.get("env_kwargs", {}) if env_kwargs is None else env_kwargs,
        bool(meta.get("residual")),
        meta.get("residual_scale") or 0.2,
        condition,
        meta.get("env_wrapper"),
        meta.get("residual_gate"),
    )

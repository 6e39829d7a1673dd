"""What a run's checkpoint holds beyond the model and its buffer: the state of data
collection at the checkpoint's step, so that a resumed run goes on as the
uninterrupted one would have.

That is ``live_state.pkl`` of a checkpoint (:mod:`train.checkpoints`):

* the random number generators: numpy's global one (stable-baselines3's replay
  buffer and rollout minibatches, Gaussian action noise), Python's, torch's (the
  policy's action sampling, gSDE), and the model's action space's (the random
  warm-up actions before ``learning_starts``);
* every training env as it is mid-episode: the wrappers below the Monitor, pickled
  whole (the plant's state, its random generator, the step counters, a residual's
  reference, the shaping wrappers' memory), and the Monitor's episode in progress;
* the model's last observation and episode-start flags, and VecNormalize's running
  discounted returns (which its own file does not keep).

:func:`capture` takes it from a model at the start of a rollout (where checkpoints
are taken) and :func:`restore` puts it back into a model loaded from that checkpoint
before ``learn``. With it a resumed SAC, TD3 or PPO run on CPU with one torch thread
ends with the same weights, buffer, Monitor rows and evaluations as the uninterrupted
run, bit for bit (``tests/test_train_checkpoints.py``); not with gSDE
(``use_sde``), whose noise stable-baselines3 draws at the start of a rollout,
before the checkpoint is taken, and draws again on the resume. Without this file
(a checkpoint written before it) a resume plays new episodes from fresh generators.
Imported by :mod:`train.run` only; torch is imported by the functions that use it.
"""

from __future__ import annotations

import pickle
import random
from pathlib import Path

import numpy as np

__all__ = ["FILE", "capture", "read", "restore", "write"]

#: The file of a checkpoint that holds the live state.
FILE = "live_state.pkl"
#: The Monitor's fields of the episode in progress.
_MONITOR_FIELDS = ("rewards", "needs_reset", "current_reset_info", "total_steps")


def _dummy_vec_env(model):
    """The model's DummyVecEnv, under its VecEnv wrappers (VecNormalize)."""
    venv = model.get_env()
    while not hasattr(venv, "envs"):
        venv = venv.venv
    return venv


def capture(model) -> dict:
    """The live state of ``model``'s data collection now (see the module docstring)."""
    import torch

    envs = []
    for env in _dummy_vec_env(model).envs:
        monitor = {k: getattr(env, k) for k in _MONITOR_FIELDS if hasattr(env, k)}
        inner = env.env if monitor else env
        envs.append({"env": pickle.dumps(inner), "monitor": monitor})
    venv = model.get_vec_normalize_env()
    return {
        "numpy": np.random.get_state(),  # noqa: NPY002 - stable-baselines3 draws from it
        "python": random.getstate(),
        "torch": torch.get_rng_state(),
        "action_space": model.action_space.np_random.bit_generator.state,
        "envs": envs,
        "last_obs": model._last_obs,
        "last_episode_starts": model._last_episode_starts,
        "last_original_obs": getattr(model, "_last_original_obs", None),
        "vecnormalize_returns": None if venv is None else venv.returns.copy(),
    }


def restore(model, state: dict) -> None:
    """Put the live ``state`` (of :func:`capture`) back into ``model``, loaded from the
    same checkpoint on envs built alike; a ValueError if the run's envs differ in
    number from the checkpoint's (``n_envs`` changed on resume)."""
    import torch

    vec = _dummy_vec_env(model)
    if len(state["envs"]) != len(vec.envs):
        raise ValueError(
            f"--resume: the checkpoint has {len(state['envs'])} training envs, the run "
            f"now {len(vec.envs)} (n_envs): resume with the checkpoint's n_envs"
        )
    for i, saved in enumerate(state["envs"]):
        inner = pickle.loads(saved["env"])
        if saved["monitor"]:
            monitor = vec.envs[i]
            monitor.env = inner
            for k, v in saved["monitor"].items():
                setattr(monitor, k, v)
        else:
            vec.envs[i] = inner
    model._last_obs = state["last_obs"]
    model._last_episode_starts = state["last_episode_starts"]
    if state["last_original_obs"] is not None:
        model._last_original_obs = state["last_original_obs"]
    venv = model.get_vec_normalize_env()
    if venv is not None and state["vecnormalize_returns"] is not None:
        venv.returns = state["vecnormalize_returns"].copy()
    np.random.set_state(state["numpy"])  # noqa: NPY002 - stable-baselines3 draws from it
    random.setstate(state["python"])
    torch.set_rng_state(state["torch"])
    model.action_space.np_random.bit_generator.state = state["action_space"]


def write(path: Path, state: dict) -> None:
    """Pickle ``state`` to ``path`` (a checkpoint's file, written into its partial folder)."""
    with open(path, "wb") as f:
        pickle.dump(state, f, protocol=pickle.HIGHEST_PROTOCOL)


def read(folder: Path) -> dict | None:
    """The live state in the checkpoint ``folder``, None if it has none."""
    path = Path(folder) / FILE
    if not path.is_file():
        return None
    with open(path, "rb") as f:
        return pickle.load(f)

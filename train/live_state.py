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
  or a native batch (:mod:`train.native`) pickled whole, with its Monitor's running figures;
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

import copy
import pickle
import random
from pathlib import Path

import gymnasium as gym
import numpy as np

__all__ = ["FILE", "capture", "read", "restore", "write"]

#: The file of a checkpoint that holds the live state.
FILE = "live_state.pkl"
#: The Monitor's fields of the episode in progress.
_MONITOR_FIELDS = ("rewards", "needs_reset", "current_reset_info", "total_steps")


#: The fields of the VecEnv wrappers of a native batch (:mod:`train.native`) that
#: change as it runs.
_WRAPPER_FIELDS = {"BatchMonitor": ("run_step", "returns", "lengths")}


def _chain(model) -> list:
    """The model's VecEnv and its wrappers, outermost first, down to the DummyVecEnv
    (it has ``envs``) or the native batch's adapter (its ``venv`` is a Gymnasium
    vector env)."""
    venv, chain = model.get_env(), []
    while True:
        chain.append(venv)
        if hasattr(venv, "envs") or isinstance(venv.venv, gym.vector.VectorEnv):
            return chain
        venv = venv.venv


def _dummy_vec_env(model):
    """The model's DummyVecEnv, under its VecEnv wrappers (VecNormalize)."""
    return _chain(model)[-1]


def _batch_state(chain: list) -> dict | None:
    """A native batch's own state: the batch pickled whole (states, counters, each
    env's generators), the adapter's pending seed and its wrappers' counters; None
    for a DummyVecEnv."""
    adapter = chain[-1]
    if hasattr(adapter, "envs"):
        return None
    wrappers = {
        type(w).__name__: {k: copy.deepcopy(getattr(w, k)) for k in fields}
        for w in chain
        for name, fields in _WRAPPER_FIELDS.items()
        if type(w).__name__ == name
    }
    return {"venv": pickle.dumps(adapter.venv), "seed": adapter._seed, "wrappers": wrappers}


def _restore_batch(chain: list, saved: dict) -> None:
    adapter = chain[-1]
    adapter.venv = pickle.loads(saved["venv"])
    adapter._seed = saved["seed"]
    for w in chain:
        for k, v in saved["wrappers"].get(type(w).__name__, {}).items():
            setattr(w, k, copy.deepcopy(v))


def capture(model) -> dict:
    """The live state of ``model``'s data collection now (see the module docstring)."""
    import torch

    chain = _chain(model)
    envs = []
    for env in getattr(chain[-1], "envs", ()):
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
        "batch": _batch_state(chain),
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

    chain = _chain(model)
    vec = chain[-1]
    batch = state.get("batch")
    if batch is not None:
        if hasattr(vec, "envs"):
            raise ValueError("--resume: the checkpoint is of a native batch, the run's envs not")
        _restore_batch(chain, batch)
        if vec.venv.num_envs != vec.num_envs:
            raise ValueError(
                f"--resume: the checkpoint has {vec.venv.num_envs} training envs, the run "
                f"now {vec.num_envs} (n_envs): resume with the checkpoint's n_envs"
            )
    elif len(state["envs"]) != len(getattr(vec, "envs", ())):
        raise ValueError(
            f"--resume: the checkpoint has {len(state['envs'])} training envs, the run "
            f"now {vec.num_envs} (n_envs): resume with the checkpoint's n_envs"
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

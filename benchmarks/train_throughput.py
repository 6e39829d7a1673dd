"""Training speed: SAC's steps per second on our envs against Gymnasium's Pendulum-v1.

    python benchmarks/train_throughput.py [--steps N] [--repeats R] [--json PATH]

What a user's training run waits for: stable-baselines3's SAC with its default
settings (MlpPolicy 256x256, one gradient step of batch 256 per env step, one
env, torch on one thread as ``python -m train`` sets it), timed over N steps
after a warm-up that fills the buffer past ``learning_starts``; and, for scale,
the same env stepped alone with random actions (3 N steps). The envs:

* ``Pendulum-v1``, the peer: one Euler step of a pendulum per env step, pure
  Python (the env of stable-baselines3's own SAC examples);
* ``PendubotSwingUp-v0`` with its defaults (5 ms step, 5 RK4 substeps);
* the RealAIGym agent env of ``baselines/hyperparams/realaigym_ramp.yml``
  (:class:`~pendubot_gym.wrappers.TorqueRate`, one decision = 50 protocol
  steps of 2 ms, the LQR's basin predicted near the top).

Each repeat measures every env once, in turn, so that a machine whose speed
drifts slows all of them alike; the figure is the best of R repeats.
"""

from __future__ import annotations

import argparse
import pathlib
import platform
import sys
import time

import gymnasium as gym
import numpy as np
import yaml

import pendubot_gym
from pendubot_gym.wrappers.agent_env import make_agent_env

RAMP = pathlib.Path(__file__).resolve().parents[1] / "baselines/hyperparams/realaigym_ramp.yml"
WARMUP = 300  # env steps before timing: past SAC's default learning_starts (100)


def realaigym_env() -> gym.Env:
    """The env the shipped RealAIGym agent from scratch was trained on."""
    section = yaml.safe_load(RAMP.read_text())["PendubotSwingUp-v0"]
    return make_agent_env(
        "PendubotSwingUp-v0", section["env_kwargs"], env_wrapper=section["env_wrapper"]
    )


ENVS = {
    "Pendulum-v1": lambda: gym.make("Pendulum-v1"),
    "PendubotSwingUp-v0": lambda: gym.make("PendubotSwingUp-v0"),
    "RealAIGym agent env": realaigym_env,
}


def env_steps_per_second(env: gym.Env, n_steps: int, seed: int = 0) -> float:
    """Random-action steps per second of ``env`` (episodes that end are reset)."""
    env.reset(seed=seed)
    env.action_space.seed(seed)
    t0 = time.perf_counter()
    for _ in range(n_steps):
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        if term or trunc:
            env.reset()
    return n_steps / (time.perf_counter() - t0)


def sac_steps_per_second(model, n_steps: int) -> float:
    """Env steps per second of ``model.learn`` (collection and updates) over ``n_steps``."""
    t0 = time.perf_counter()
    model.learn(total_timesteps=n_steps, reset_num_timesteps=False)
    return n_steps / (time.perf_counter() - t0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=300, help="SAC steps per repeat")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--json", metavar="PATH")
    args = ap.parse_args(argv)
    if args.steps < 1 or args.repeats < 1:
        ap.error("--steps and --repeats must be at least 1")
    import torch
    from stable_baselines3 import SAC

    torch.set_num_threads(1)
    models = {}
    for name, make in ENVS.items():
        model = SAC("MlpPolicy", make(), seed=0, device="cpu")
        model.learn(total_timesteps=WARMUP)
        models[name] = model
    sac = {name: 0.0 for name in ENVS}
    alone = {name: 0.0 for name in ENVS}
    for _ in range(args.repeats):
        for name, make in ENVS.items():
            sac[name] = max(sac[name], sac_steps_per_second(models[name], args.steps))
            env = make()
            alone[name] = max(alone[name], env_steps_per_second(env, 3 * args.steps))
            env.close()
    peer = sac["Pendulum-v1"]
    result = {
        "sac_steps_per_s": sac,
        "env_steps_per_s": alone,
        "sac_ratio_to_pendulum": {name: v / peer for name, v in sac.items()},
        "steps": args.steps,
        "repeats": args.repeats,
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "torch": torch.__version__,
        "gymnasium": gym.__version__,
        "pendubot_gym": pendubot_gym.__version__,
        "machine": platform.machine(),
    }
    print(f"{'env':<22} {'SAC steps/s':>12} {'vs Pendulum-v1':>15} {'env alone steps/s':>18}")
    for name in ENVS:
        print(f"{name:<22} {sac[name]:12.1f} {sac[name] / peer:14.2f}x {alone[name]:18.0f}")
    if args.json:
        from pendubot_gym.io import write_json_atomic

        print(f"wrote {write_json_atomic(args.json, result)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

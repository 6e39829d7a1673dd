"""The Gymnasium environments, one module per task."""

from pendubot_gym.envs.swingup import PendubotSwingUpEnv

__all__ = ["PendubotSwingUpEnv"]

"""What the envs share: the rule for a step after the end of an episode, and the
perturbed plant of :mod:`pendubot_gym.models.chains`."""

from __future__ import annotations

import math

from pendubot_gym.models import chains

__all__ = ["ChainPlant", "EpisodeGuard", "env_limit"]


def env_limit(env_id: str, params: chains.ChainParams) -> None:
    """ValueError unless ``params.torque_limit`` is unset (inf, as in every chain
    preset): the chain envs take their limit from their ``torque_limit`` kwarg only,
    so a limit in the parameters would be silently ignored."""
    if math.isfinite(params.torque_limit):
        raise ValueError(
            f"{env_id} takes its limit from torque_limit=, not from params: "
            f"params.torque_limit must be inf (unset), got {params.torque_limit!r}"
        )


class EpisodeGuard:
    """The one rule of every env for a ``step`` after the end of an episode (a mixin).

    Once a step has returned ``terminated=True`` (a terminal state: a divergence, a
    fall, a release, a touchdown), the next ``step`` raises a RuntimeError that says to
    call ``reset()``. A truncation (the env's ``episode_time``, or Gymnasium's
    ``TimeLimit``) is a limit from outside the task, not a terminal state: the
    simulation may be stepped on, and the env's own truncation is reported again on
    every further step.
    """

    _ended: str | None = None

    def _begin_episode(self) -> None:
        self._ended = None

    def _end_episode(self, terminated: bool, why: str) -> None:
        if terminated:
            self._ended = why

    def _check_running(self) -> None:
        if self._ended is not None:
            name = self.spec.id if getattr(self, "spec", None) is not None else type(self).__name__
            raise RuntimeError(
                f"{name}: step() after the episode terminated ({self._ended}); call reset()"
            )


class ChainPlant:
    """``set_plant`` for the envs of :mod:`pendubot_gym.models.chains` (a mixin: the env
    has ``nominal_params`` and simulates ``params``)."""

    def set_plant(self, mass: float = 1.0, length: float = 1.0, friction=(0.0, 0.0)) -> None:
        """Simulate a perturbed chain from now on: the nominal one with every point mass
        and link length scaled (:func:`~pendubot_gym.models.chains.scaled`).
        ``nominal_params`` does not change. The chains have no joint friction model:
        a non-zero ``friction`` is a ValueError."""
        if any(friction):
            raise ValueError(f"{type(self).__name__} has no joint friction model")
        self.params = chains.scaled(self.nominal_params, mass, length)

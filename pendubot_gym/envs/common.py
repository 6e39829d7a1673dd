"""What the chain envs share: the perturbed plant of :mod:`pendubot_gym.models.chains`."""

from __future__ import annotations

from pendubot_gym.models import chains

__all__ = ["ChainPlant"]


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

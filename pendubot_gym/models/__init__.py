"""Analytic mechanics of the systems: parameters, dynamics, energy, kinematics."""

from pendubot_gym.models.pendubot import PRESETS, PendubotParams, PhysicalParams

__all__ = ["PRESETS", "PendubotParams", "PhysicalParams"]

"""Simulated arms behind one small protocol (:mod:`kinodyn.plants.base`).

``PyBulletPlant`` (:mod:`kinodyn.plants.pybullet`) is the one engine today; it is imported only
when used, so ``import kinodyn`` does not load PyBullet.
"""

from __future__ import annotations

from typing import Any

from .base import (
    MODEL_TOLERANCE,
    Plant,
    PlantProbe,
    PlantState,
    StepResult,
    check_plant_matches_model,
)

__all__ = [
    "MODEL_TOLERANCE",
    "Plant",
    "PlantProbe",
    "PlantState",
    "PyBulletPlant",
    "StepResult",
    "check_plant_matches_model",
]


def __getattr__(name: str) -> Any:
    if name == "PyBulletPlant":
        from .pybullet import PyBulletPlant

        return PyBulletPlant
    raise AttributeError(f"module 'kinodyn.plants' has no attribute {name!r}")

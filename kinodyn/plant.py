"""Where the PyBullet plant used to live; kept so that ``from kinodyn.plant import
PyBulletPlant`` goes on working. The plants are in :mod:`kinodyn.plants`."""

from __future__ import annotations

from .plants.base import PlantState, StepResult
from .plants.pybullet import URDF_DIR, PyBulletPlant

__all__ = ["URDF_DIR", "PlantState", "PyBulletPlant", "StepResult"]

"""Simulated (and real) arms behind one small protocol (:mod:`kinodyn.plants.base`), found by
engine name in :data:`~kinodyn.plants.base.PLANTS`.

The built-in engines, registered here: ``"pybullet"`` (:class:`~kinodyn.plants.pybullet.PyBulletPlant`,
the default), ``"mujoco"`` (:class:`~kinodyn.plants.mujoco.MuJoCoPlant`) and ``"fci"``, a real
Franka (:class:`~kinodyn.plants.fci.FciPlant`). Their modules are
imported only when a plant is built (deferred: they load PyBullet and MuJoCo), so ``import
kinodyn`` loads neither.
"""

from __future__ import annotations

from typing import Any

from .base import (
    MODEL_TOLERANCE,
    PLANTS,
    Plant,
    PlantProbe,
    PlantSpec,
    PlantState,
    StepResult,
    check_plant_matches_model,
    register_plant,
)


def _pybullet(urdf_path: Any, **kwargs: Any) -> Any:
    from .pybullet import PyBulletPlant  # deferred: loads pybullet

    return PyBulletPlant(urdf_path, **kwargs)


def _mujoco(urdf_path: Any, **kwargs: Any) -> Any:
    from .mujoco import MuJoCoPlant  # deferred: loads mujoco

    return MuJoCoPlant(urdf_path, **kwargs)


PLANTS.register(
    "pybullet",
    PlantSpec("pybullet", _pybullet, "PyBullet in torque mode (the default)", True, True),
    builtin=True,
)


PLANTS.register(
    "mujoco",
    PlantSpec("mujoco", _mujoco, "MuJoCo, the same URDF compiled by MuJoCo (no geometry)"),
    builtin=True,
)


def _fci(urdf_path: Any, **kwargs: Any) -> Any:
    from .fci import FciPlant  # deferred: loads pylibfranka

    return FciPlant(urdf_path, **kwargs)


PLANTS.register(
    "fci",
    PlantSpec(
        "fci",
        _fci,
        "a real Franka (FR3) through libfranka's torque interface (plant.address)",
        real=True,
    ),
    builtin=True,
)

__all__ = [
    "MODEL_TOLERANCE",
    "PLANTS",
    "Plant",
    "PlantProbe",
    "PlantSpec",
    "PlantState",
    "PyBulletPlant",
    "StepResult",
    "check_plant_matches_model",
    "register_plant",
]


def __getattr__(name: str) -> Any:
    if name == "PyBulletPlant":
        from .pybullet import PyBulletPlant  # deferred: loads pybullet

        return PyBulletPlant
    raise AttributeError(f"module 'kinodyn.plants' has no attribute {name!r}")

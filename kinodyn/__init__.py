"""kinodyn: kinematics, dynamics and control of the Franka Panda.

Pinocchio is the model (:class:`RobotModel`), PyBullet the simulated robot
(:class:`PyBulletPlant`). ``import kinodyn`` loads neither PyBullet nor matplotlib: they load
when the plant or a figure is first used.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

from ._version import __version__

# public name -> module that defines it (loaded on first access)
_EXPORTS = {
    "KinodynError": "errors",
    "InvalidInputError": "errors",
    "FrameNotFoundError": "errors",
    "URDFNotFoundError": "errors",
    "ConfigError": "errors",
    "SimulationError": "errors",
    "RobotModel": "model.robot",
    "JointLimits": "model.robot",
    "PANDA_READY_Q": "model.robot",
    "panda_urdf_path": "model.robot",
    "PyBulletPlant": "plants.pybullet",
    "PlantState": "plants.base",
    "IKSolver": "ik.solver",
    "IKOptions": "ik.solver",
    "IKResult": "ik.solver",
    "IKBatchResult": "ik.solver",
    "solve_ik": "ik.solver",
    "quintic": "model.trajectory",
    "JointSegment": "model.trajectory",
    "CartesianSegment": "model.trajectory",
    "GoalSequence": "model.trajectory",
    "Reference": "control.base",
    "ArmState": "control.base",
    "Plan": "loop.plan",
    "JointSpaceController": "control.joint_space",
    "ResolvedRateController": "control.resolved_rate",
    "ImpedanceController": "control.impedance",
    "PoseImpedanceController": "control.pose_impedance",
    "OperationalSpaceController": "control.osc",
    "LawController": "control.base",
    "jit": "_numba_cache",
    "run_closed_loop": "loop.runner",
    "Trace": "loop.trace",
    "load_trace": "loop.trace",
}

__all__ = sorted(_EXPORTS) + ["__version__"]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'kinodyn' has no attribute {name!r}")
    value = getattr(import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__

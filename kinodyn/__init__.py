"""kinodyn: kinematics, dynamics and control of the Franka Panda.

Pinocchio is the model (:class:`RobotModel`), PyBullet the simulated robot
(:class:`PyBulletPlant`). ``import kinodyn`` loads neither PyBullet nor matplotlib: they load
when the plant or a figure is first used.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

__version__ = "0.1.0"

# public name -> module that defines it (loaded on first access)
_EXPORTS = {
    "KinodynError": "errors",
    "InvalidInputError": "errors",
    "FrameNotFoundError": "errors",
    "URDFNotFoundError": "errors",
    "ConfigError": "errors",
    "SimulationError": "errors",
    "RobotModel": "robot",
    "JointLimits": "robot",
    "PANDA_READY_Q": "robot",
    "panda_urdf_path": "robot",
    "PyBulletPlant": "plant",
    "PlantState": "plant",
    "IKSolver": "ik",
    "IKOptions": "ik",
    "IKResult": "ik",
    "IKBatchResult": "ik",
    "solve_ik": "ik",
    "quintic": "trajectory",
    "JointSegment": "trajectory",
    "CartesianSegment": "trajectory",
    "GoalSequence": "trajectory",
    "Reference": "controllers.base",
    "ArmState": "controllers.base",
    "Plan": "plan",
    "JointSpaceController": "controllers.joint_space",
    "ResolvedRateController": "controllers.resolved_rate",
    "ImpedanceController": "controllers.impedance",
    "PoseImpedanceController": "controllers.pose_impedance",
    "OperationalSpaceController": "controllers.osc",
    "run_closed_loop": "runner",
    "Trace": "trace",
    "load_trace": "trace",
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

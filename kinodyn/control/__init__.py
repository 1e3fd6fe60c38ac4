"""Controllers, one per module, and the registry that finds them by name.

``CONTROLLERS.get("impedance")`` (or ``"package.module:Name"``) gives a
:class:`~kinodyn.control.base.ControllerSpec`: the gains schema, the reference the
controller follows and how to build it. See ``docs/own-components.md``.
"""

from __future__ import annotations

from .base import (
    CONTROLLERS,
    ArmState,
    Controller,
    ControllerSpec,
    Reference,
    TorqueRateLimited,
    register_controller,
)
from .impedance import ImpedanceController, ImpedanceGains
from .joint_space import JointSpaceController, JointSpaceGains
from .osc import OperationalSpaceController, OSCGains
from .pose_impedance import PoseImpedanceController, PoseImpedanceGains
from .resolved_rate import ResolvedRateController, ResolvedRateGains

for _cls in (
    JointSpaceController,
    ResolvedRateController,
    ImpedanceController,
    PoseImpedanceController,
    OperationalSpaceController,
):
    CONTROLLERS.register(_cls.name, _cls, builtin=True)

__all__ = [
    "CONTROLLERS",
    "ArmState",
    "Controller",
    "ControllerSpec",
    "ImpedanceController",
    "ImpedanceGains",
    "JointSpaceController",
    "JointSpaceGains",
    "OSCGains",
    "OperationalSpaceController",
    "PoseImpedanceController",
    "PoseImpedanceGains",
    "Reference",
    "ResolvedRateController",
    "ResolvedRateGains",
    "TorqueRateLimited",
    "register_controller",
]

"""Controllers, one per module, each one law, and the registry that finds them by name.

Each built-in module holds a frozen ``Gains`` dataclass (the config schema, with ``pack`` beside
the law that reads what it packs), the law itself — one compiled function that both loops call,
written as its equation — and a thin class (:class:`~kinodyn.control.base.LawController`).
``CONTROLLERS.get("impedance")`` (or ``"package.module:Name"``) gives a
:class:`~kinodyn.control.base.ControllerSpec`. See ``docs/own-components.md``.
"""

from __future__ import annotations

from .base import (
    CONTROLLERS,
    QUANTITIES,
    ArmState,
    Controller,
    ControllerSpec,
    LawController,
    Reference,
    TorqueRateLimited,
    register_controller,
)
from .impedance import ImpedanceController, ImpedanceGains, impedance_law
from .joint_space import JointSpaceController, JointSpaceGains, joint_space_law
from .osc import OperationalSpaceController, OSCGains, osc_law
from .pose_impedance import PoseImpedanceController, PoseImpedanceGains, pose_impedance_law
from .resolved_rate import ResolvedRateController, ResolvedRateGains, resolved_rate_law

#: The built-in controllers, in the order ``kinodyn list`` shows them.
BUILTINS = (
    JointSpaceController,
    ResolvedRateController,
    ImpedanceController,
    PoseImpedanceController,
    OperationalSpaceController,
)
for _cls in BUILTINS:
    CONTROLLERS.register(_cls.name, _cls, builtin=True)

__all__ = [
    "BUILTINS",
    "CONTROLLERS",
    "QUANTITIES",
    "ArmState",
    "Controller",
    "ControllerSpec",
    "ImpedanceController",
    "ImpedanceGains",
    "JointSpaceController",
    "JointSpaceGains",
    "LawController",
    "OSCGains",
    "OperationalSpaceController",
    "PoseImpedanceController",
    "PoseImpedanceGains",
    "Reference",
    "ResolvedRateController",
    "ResolvedRateGains",
    "TorqueRateLimited",
    "impedance_law",
    "joint_space_law",
    "osc_law",
    "pose_impedance_law",
    "register_controller",
    "resolved_rate_law",
]

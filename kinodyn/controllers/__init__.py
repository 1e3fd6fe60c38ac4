"""Controllers, one per module, and the registry that builds them by name."""

from __future__ import annotations

from .base import ArmState, Controller, Reference
from .impedance import ImpedanceController
from .joint_space import JointSpaceController
from .resolved_rate import ResolvedRateController

#: Controller classes by the name used in experiment configs.
CONTROLLERS: dict[str, type] = {
    "joint-space": JointSpaceController,
    "resolved-rate": ResolvedRateController,
    "impedance": ImpedanceController,
}

__all__ = [
    "CONTROLLERS",
    "ArmState",
    "Controller",
    "ImpedanceController",
    "JointSpaceController",
    "Reference",
    "ResolvedRateController",
]

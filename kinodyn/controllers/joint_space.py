"""Joint-space PD with gravity compensation, optionally with inverse-dynamics feedforward.

τ = Kp(θ_d − θ) + Kd(θ̇_d − θ̇) + G(θ)                         (default)
τ = Kp(θ_d − θ) + Kd(θ̇_d − θ̇) + M(θ)θ̈_d + C(θ, θ̇)θ̇ + G(θ)     (feedforward=True)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from .._validation import check_array
from ..errors import InvalidInputError
from ..robot import RobotModel
from .base import ArmState, Reference

#: Default gains. Kp is Franka's joint-impedance stiffness (franka_ros
#: ``joint_impedance_example``): stiff on the heavy shoulder and elbow, soft on the light wrist.
#: Kd is *not* Franka's (``FRANKA_KD``): the real robot's motors add rotor inertia
#: that the URDF lacks, and on the URDF alone a torque loop at 1 kHz is stable only while
#: dt·λ_max(M(q)⁻¹Kd) < 2. Near θ2 = 0 joints 1 and 3 are collinear and the mode q1 − q3 has
#: ~0.04 kg·m² of inertia, so Franka's Kd gives dt·λ_max = 2.7 (ready pose with θ2 = 0) and the shoulder chatters into
#: saturation. These Kd keep dt·λ_max ≈ 0.9 at worst over random configurations while damping
#: the heavy joints; ``tests/test_controllers.py`` checks both margins (< 1 here, > 2 for Franka's).
FRANKA_KD = (50.0, 50.0, 50.0, 20.0, 20.0, 20.0, 10.0)
DEFAULT_KP = (600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0)
DEFAULT_KD = (15.0, 40.0, 10.0, 30.0, 5.0, 5.0, 1.0)


@dataclass
class JointSpaceController:
    """Joint-space tracking (the seed's question 2).

    Args:
        robot: the model (gravity, and M and C for the feedforward).
        kp: stiffness per joint [N·m/rad], (n,), >= 0.
        kd: damping per joint [N·m·s/rad], (n,), >= 0.
        feedforward: add the inverse-dynamics feedforward for tight tracking.
    """

    robot: RobotModel
    kp: np.ndarray = field(default_factory=lambda: np.array(DEFAULT_KP))
    kd: np.ndarray = field(default_factory=lambda: np.array(DEFAULT_KD))
    feedforward: bool = False

    def __post_init__(self) -> None:
        n = self.robot.nq
        for name in ("kp", "kd"):
            value = getattr(self, name)
            arr = np.full(n, float(value)) if np.ndim(value) == 0 else value
            arr = check_array(name, arr, (n,))
            if np.any(arr < 0):
                raise InvalidInputError(f"{name}: gains must be >= 0, received {arr.tolist()}")
            setattr(self, name, arr)

    def torque(self, state: ArmState, reference: Reference) -> np.ndarray:
        m, d = self.robot.model, self.robot.data
        if self.feedforward:
            ff = pin.rnea(m, d, state.q, state.dq, reference.ddq)
        else:
            ff = pin.computeGeneralizedGravity(m, d, state.q)
        return self.kp * (reference.q - state.q) + self.kd * (reference.dq - state.dq) + ff

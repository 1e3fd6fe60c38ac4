"""Cartesian impedance control with gravity compensation (the seed's question 4).

    τ = Jᵀ(P(p_d − p) + D(ṗ_d − ṗ)) + G(θ) + (I − Jᵀ J^{T†})(K_n(θ̄ − θ) − D_n θ̇)

with J the translational LOCAL_WORLD_ALIGNED Jacobian, G(θ) = RNEA(θ, 0, 0), and the last term
an optional posture torque projected so that (to first order) it exerts no force at the hand.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from .._validation import check_array, check_gain, check_scalar
from ..linalg import damped_pinv
from ..robot import RobotModel
from .base import ArmState, Reference


@dataclass
class ImpedanceController:
    """Args:
    robot: the model.
    stiffness: P [N/m]: scalar, (3,) diagonal or (3, 3) symmetric PSD (seed: 850).
    damping: D [N·s/m]: scalar, (3,) or (3, 3) symmetric PSD (seed: 10).
    gravity_compensation: add G(θ).
    nullspace_stiffness: K_n [N·m/rad] of the posture torque (0: off).
    nullspace_damping: D_n [N·m·s/rad] of the posture torque.
    rest_posture: θ̄ [rad]; the ready pose when ``None``.
    pinv_damping: λ [m²] of the pseudo-inverse in the projector.
    """

    robot: RobotModel
    stiffness: Any = 850.0
    damping: Any = 10.0
    gravity_compensation: bool = True
    nullspace_stiffness: float = 0.0
    nullspace_damping: float = 0.0
    rest_posture: np.ndarray | None = None
    pinv_damping: float = 1e-4

    def __post_init__(self) -> None:
        self.stiffness = check_gain("stiffness", self.stiffness, 3, unit="N/m")
        self.damping = check_gain("damping", self.damping, 3, unit="N·s/m")
        self.nullspace_stiffness = check_scalar(
            "nullspace_stiffness", self.nullspace_stiffness, low=0.0
        )
        self.nullspace_damping = check_scalar("nullspace_damping", self.nullspace_damping, low=0.0)
        self.pinv_damping = check_scalar("pinv_damping", self.pinv_damping, low=0.0, unit="m^2")
        rest = self.robot.q_ready if self.rest_posture is None else self.rest_posture
        self.rest_posture = check_array("rest_posture", rest, (self.robot.nq,))
        self._rest: np.ndarray = self.rest_posture  # validated, never None from here on

    def force(self, state: ArmState, reference: Reference) -> np.ndarray:
        """The commanded hand force F_E_W = P(p_d − p) + D(ṗ_d − ṗ) [N], world axes, (3,)."""
        return self.stiffness @ (reference.p - state.p_WE) + self.damping @ (
            reference.dp - state.v_WE
        )

    def torque(self, state: ArmState, reference: Reference) -> np.ndarray:
        J = state.J_WE
        tau = J.T @ self.force(state, reference)
        if self.gravity_compensation:
            tau = tau + pin.computeGeneralizedGravity(self.robot.model, self.robot.data, state.q)
        if self.nullspace_stiffness > 0.0 or self.nullspace_damping > 0.0:
            tau0 = (
                self.nullspace_stiffness * (self._rest - state.q)
                - self.nullspace_damping * state.dq
            )
            J_pinv = damped_pinv(J, self.pinv_damping)  # (n, 3); J^{T†} = J†ᵀ
            tau = tau + tau0 - J.T @ (J_pinv.T @ tau0)
        return tau

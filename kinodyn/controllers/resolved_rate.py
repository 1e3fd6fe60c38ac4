"""Resolved-rate control: Cartesian velocity resolved into joint velocities every tick.

    θ̇_des = J†(P(x_d − x) + ẋ_d) + (I − J†J)·k·(θ̄ − θ)       J† = Jᵀ(JJᵀ + λI)⁻¹
    τ     = D(θ̇_des − θ̇) + G(θ)

J is the translational LOCAL_WORLD_ALIGNED Jacobian of the end-effector. The seed writes
τ = D(θ̇_des − θ̇) without G(θ); on the Panda that sags 10-20 cm under gravity, so gravity
compensation is on by default (``gravity_compensation=False`` reproduces the seed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .._validation import check_array, check_scalar
from ..linalg import damped_pinv, nullspace_projector
from ..robot import RobotModel
from .base import ArmState, Reference


@dataclass
class ResolvedRateController:
    """Args:
    robot: the model.
    p_gain: Cartesian position gain P [1/s] (seed: 30).
    d_gain: joint velocity gain D [N·m·s/rad] (seed: 4).
    damping: Tikhonov λ of J† [m²] (bounds θ̇_des near singularities).
    gravity_compensation: add G(θ) to the torque.
    nullspace_gain: k [1/s] of the posture term; 0 switches it off.
    rest_posture: θ̄ [rad], (n,); the ready pose when ``None``.
    """

    robot: RobotModel
    p_gain: float = 30.0
    d_gain: float = 4.0
    damping: float = 1e-4
    gravity_compensation: bool = True
    nullspace_gain: float = 0.0
    rest_posture: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.p_gain = check_scalar("p_gain", self.p_gain, low=0.0, unit="1/s")
        self.d_gain = check_scalar("d_gain", self.d_gain, low=0.0, unit="N·m·s/rad")
        self.damping = check_scalar("damping", self.damping, low=0.0, unit="m^2")
        self.nullspace_gain = check_scalar(
            "nullspace_gain", self.nullspace_gain, low=0.0, unit="1/s"
        )
        rest = self.robot.q_ready if self.rest_posture is None else self.rest_posture
        self.rest_posture = check_array("rest_posture", rest, (self.robot.nq,))
        self._rest: np.ndarray = self.rest_posture  # validated, never None from here on

    def joint_velocity(self, state: ArmState, reference: Reference) -> np.ndarray:
        """θ̇_des [rad/s], (n,)."""
        J = state.J_WE
        J_pinv = damped_pinv(J, self.damping)  # (n, 3)
        v = self.p_gain * (reference.p - state.p_WE) + reference.dp
        dq_des = J_pinv @ v
        if self.nullspace_gain > 0.0:
            N = nullspace_projector(J, J_pinv)
            dq_des = dq_des + N @ (self.nullspace_gain * (self._rest - state.q))
        return dq_des

    def torque(self, state: ArmState, reference: Reference) -> np.ndarray:
        tau = self.d_gain * (self.joint_velocity(state, reference) - state.dq)
        if self.gravity_compensation:
            tau = tau + pin.computeGeneralizedGravity(self.robot.model, self.robot.data, state.q)
        return tau

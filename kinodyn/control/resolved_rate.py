"""Resolved-rate control: Cartesian velocity resolved into joint velocities every tick.

    θ̇_des = J†(P(x_d − x) + ẋ_d) + (I − J†J)·k·(θ̄ − θ)       J† = Jᵀ(JJᵀ + λI)⁻¹
    τ     = D(θ̇_des − θ̇) + G(θ)

J is the translational LOCAL_WORLD_ALIGNED Jacobian of the end-effector. The reference study
writes τ = D(θ̇_des − θ̇) without G(θ) (``gravity_compensation=False`` reproduces it); gravity
compensation is on by default.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .._numba_cache import jit
from .._validation import check_array, check_scalar
from ..model.linalg import damped_pinv, damped_pinv_into, nullspace_projector
from ..model.robot import RobotModel
from .base import ArmState, Reference, gains_kwargs
from .terms import gravity_torque


@dataclass(frozen=True)
class ResolvedRateGains:
    """Gains of :class:`ResolvedRateController` (``type = "resolved-rate"``).

    Attributes:
        p_gain: Cartesian position gain P [1/s].
        d_gain: joint velocity gain D [N·m·s/rad].
        damping: Tikhonov λ of J† [m²].
        gravity_compensation: add G(θ).
        nullspace_gain: k [1/s] of the posture term (0: off).
        rest_posture: θ̄ [rad], one per joint; empty: the robot's ready pose.
    """

    p_gain: float = 30.0
    d_gain: float = 4.0
    damping: float = 1e-4
    gravity_compensation: bool = True
    nullspace_gain: float = 0.0
    rest_posture: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        check_scalar("p_gain", self.p_gain, low=0.0, unit="1/s")
        check_scalar("d_gain", self.d_gain, low=0.0, unit="N·m·s/rad")
        check_scalar("damping", self.damping, low=0.0, unit="m^2")
        check_scalar("nullspace_gain", self.nullspace_gain, low=0.0, unit="1/s")


@dataclass(frozen=True, eq=False)
class ResolvedRateController:
    """Resolved-rate: θ̇_des = J†(P e + ẋ_d) (+ nullspace), τ = D(θ̇_des − θ̇) + G(θ).

    Args:
        robot: the model.
        p_gain: Cartesian position gain P [1/s] (the study: 30).
        d_gain: joint velocity gain D [N·m·s/rad] (the study: 4).
        damping: Tikhonov λ of J† [m²] (bounds θ̇_des near singularities).
        gravity_compensation: add G(θ) to the torque.
        nullspace_gain: k [1/s] of the posture term; 0 switches it off.
        rest_posture: θ̄ [rad], (n,); the ready pose when ``None``.
    """

    name: ClassVar[str] = "resolved-rate"
    reference: ClassVar[str] = "cartesian"
    Gains: ClassVar[type] = ResolvedRateGains

    robot: RobotModel
    p_gain: float = 30.0
    d_gain: float = 4.0
    damping: float = 1e-4
    gravity_compensation: bool = True
    nullspace_gain: float = 0.0
    rest_posture: np.ndarray | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name, unit in (
            ("p_gain", "1/s"),
            ("d_gain", "N·m·s/rad"),
            ("damping", "m^2"),
            ("nullspace_gain", "1/s"),
        ):
            set_(self, name, check_scalar(name, getattr(self, name), low=0.0, unit=unit))
        rest = self.robot.q_ready if self.rest_posture is None else self.rest_posture
        set_(self, "rest_posture", check_array("rest_posture", rest, (self.robot.nq,)))
        set_(self, "_data", self.robot.model.createData())  # its own workspace

    @classmethod
    def from_gains(cls, robot: RobotModel, gains: ResolvedRateGains) -> ResolvedRateController:
        return cls(robot, **gains_kwargs(gains))

    def compiled(self) -> tuple[Any, np.ndarray]:
        """(:func:`compiled_torque`, its gains vector) for :mod:`kinodyn.loop.compiled`."""
        head = [self.p_gain, self.d_gain, self.damping, float(self.gravity_compensation)]
        gains = np.concatenate([head, [self.nullspace_gain], self.rest_posture])  # type: ignore[list-item]
        return compiled_torque, gains

    def joint_velocity(self, state: ArmState, reference: Reference) -> np.ndarray:
        """θ̇_des [rad/s], (n,)."""
        J = state.J_WE
        J_pinv = damped_pinv(J, self.damping)  # (n, 3)
        v = self.p_gain * (reference.p - state.p_WE) + reference.dp
        dq_des = J_pinv @ v
        if self.nullspace_gain > 0.0:
            N = nullspace_projector(J, J_pinv)
            dq_des = dq_des + N @ (self.nullspace_gain * (self.rest_posture - state.q))
        return dq_des

    def torque(self, state: ArmState, reference: Reference) -> np.ndarray:
        tau = self.d_gain * (self.joint_velocity(state, reference) - state.dq)
        if self.gravity_compensation:
            tau = tau + gravity_torque(self.robot.model, self._data, state.q)  # type: ignore[attr-defined]
        return tau


@jit
def compiled_torque(gains, i, q, dq, p, R, v, w, J, G, dynamics, plan, tau):  # type: ignore[no-untyped-def]
    """:meth:`ResolvedRateController.torque` for the compiled loop (a
    :data:`~kinodyn.loop.compiled.Kernel`); ``gains`` as :meth:`ResolvedRateController.compiled`
    packs them: P, D, λ, gravity flag, k, θ̄ (n)."""
    n = q.shape[0]
    p_d, dp_d = plan[3], plan[4]
    P, D, lam, gravity, k_ns = gains[0], gains[1], gains[2], gains[3], gains[4]
    J3 = np.ascontiguousarray(J[:3])
    J_pinv = np.empty((n, 3))
    damped_pinv_into(J3, lam, J_pinv)
    e = np.empty(3)
    for r in range(3):
        e[r] = P * (p_d[i, r] - p[r]) + dp_d[i, r]
    dq_des = np.empty(n)
    for k in range(n):
        dq_des[k] = J_pinv[k, 0] * e[0] + J_pinv[k, 1] * e[1] + J_pinv[k, 2] * e[2]
    if k_ns > 0.0:
        u = np.empty(n)  # k (θ̄ − θ)
        for k in range(n):
            u[k] = k_ns * (gains[5 + k] - q[k])
        Ju = np.zeros(3)
        for r in range(3):
            for k in range(n):
                Ju[r] += J3[r, k] * u[k]
        for k in range(n):  # (I − J†J) u
            dq_des[k] += u[k] - (J_pinv[k, 0] * Ju[0] + J_pinv[k, 1] * Ju[1] + J_pinv[k, 2] * Ju[2])
    for k in range(n):
        t = D * (dq_des[k] - dq[k])
        tau[k] = t + G[k] if gravity != 0.0 else t

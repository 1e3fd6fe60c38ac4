"""Resolved-rate control: a Cartesian velocity resolved into joint velocities every tick.

    θ̇_des = J†(P(x_d − x) + ẋ_d) + (I − J†J)·k·(θ̄ − θ)       J† = Jᵀ(JJᵀ + λI)⁻¹
    τ     = D(θ̇_des − θ̇) + G(θ)            D = diag(D₁ … Dₙ)

J is the translational LOCAL_WORLD_ALIGNED Jacobian of the end-effector. The reference study
writes τ = D(θ̇_des − θ̇) without G(θ) (``gravity_compensation=False`` reproduces it); gravity
compensation is on by default. D is one gain for every joint (the study's 4 N·m·s/rad) or one
per joint: the explicit 1 kHz loop needs Δt·μ_max(M⁻¹D) < 2 (:mod:`kinodyn.control.stability`),
so an arm whose wrist is 10⁴ times lighter than its base needs its own D per joint.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .._numba_cache import jit
from .._validation import check_array, check_joint_gain, check_scalar, joint_gain
from ..model.linalg import damped_pinv, nullspace_projector
from ..model.robot import RobotModel
from .base import ArmState, LawController, Reference


class ResolvedRatePacked(NamedTuple):
    """What :func:`resolved_rate_law` reads: P [1/s], D [N·m·s/rad] (n,), λ [m²], the gravity
    flag, k [1/s] and θ̄ [rad] (n,)."""

    P: float
    D: np.ndarray
    damping: float
    gravity_compensation: bool
    k: float
    rest: np.ndarray


@dataclass(frozen=True)
class ResolvedRateGains:
    """Gains of :class:`ResolvedRateController` (``type = "resolved-rate"``).

    Attributes:
        p_gain: Cartesian position gain P [1/s].
        d_gain: joint velocity gain D [N·m·s/rad]: one value for every joint, or one per joint.
        damping: Tikhonov λ of J† [m²].
        gravity_compensation: add G(θ).
        nullspace_gain: k [1/s] of the posture term (0: off).
        rest_posture: θ̄ [rad], one per joint; empty: the robot's ready pose.
    """

    p_gain: float = 30.0
    d_gain: float | tuple[float, ...] = 4.0
    damping: float = 1e-4
    gravity_compensation: bool = True
    nullspace_gain: float = 0.0
    rest_posture: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        check_scalar("p_gain", self.p_gain, low=0.0, unit="1/s")
        check_joint_gain("d_gain", self.d_gain, unit="N·m·s/rad")
        check_scalar("damping", self.damping, low=0.0, unit="m^2")
        check_scalar("nullspace_gain", self.nullspace_gain, low=0.0, unit="1/s")

    @property
    def reads(self) -> tuple[str, ...]:
        """G(q), for the gravity compensation."""
        return ("G",)

    def pack(self, robot: RobotModel) -> ResolvedRatePacked:
        rest = robot.q_ready if not self.rest_posture else self.rest_posture
        return ResolvedRatePacked(
            float(self.p_gain),
            joint_gain("d_gain", self.d_gain, robot.nq),
            float(self.damping),
            bool(self.gravity_compensation),
            float(self.nullspace_gain),
            check_array("rest_posture", rest, (robot.nq,)),
        )


@jit
def joint_velocity(g: ResolvedRatePacked, x: ArmState, r: Reference) -> np.ndarray:
    """θ̇_des = J†(P(x_d − x) + ẋ_d) + (I − J†J)·k·(θ̄ − θ) [rad/s], (n,)."""
    J = x.J_WE
    J_pinv = damped_pinv(J, g.damping)  # (n, 3)
    dq_des = J_pinv @ (g.P * (r.p - x.p_WE) + r.dp)
    if g.k > 0.0:
        dq_des = dq_des + nullspace_projector(J, J_pinv) @ (g.k * (g.rest - x.q))
    return dq_des


@jit
def resolved_rate_law(g: ResolvedRatePacked, x: ArmState, r: Reference) -> np.ndarray:
    """τ = D(θ̇_des − θ̇) + G(θ) [N·m] (:func:`joint_velocity`)."""
    tau = g.D * (joint_velocity(g, x, r) - x.dq)
    if g.gravity_compensation:
        tau = tau + x.G
    return tau


class ResolvedRateController(LawController):
    """Resolved-rate: θ̇_des = J†(P e + ẋ_d) (+ nullspace), τ = D(θ̇_des − θ̇) + G(θ).

    Args:
        robot: the model.
        gains: :class:`ResolvedRateGains`, or the gains by name (the study: ``p_gain=30``,
            ``d_gain=4``).
    """

    name = "resolved-rate"
    reference = "cartesian"
    Gains = ResolvedRateGains
    law = resolved_rate_law

    def joint_velocity(self, state: ArmState, reference: Reference) -> np.ndarray:
        """θ̇_des [rad/s], (n,): the velocity the law resolves (its ``θ̇_des``)."""
        return joint_velocity(self.packed, state, reference.complete())  # type: ignore[no-any-return]

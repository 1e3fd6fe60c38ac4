"""Cartesian impedance control with gravity compensation (the reference study's question 4):

    τ = Jᵀ(P(p_d − p) + D(ṗ_d − ṗ)) + G(θ) + (I − Jᵀ J^{T#})(K_n(θ̄ − θ) − D_n θ̇)

with J the translational rows of J_WE_W (LOCAL_WORLD_ALIGNED), G(θ) = RNEA(θ, 0, 0), and the
last term an optional posture torque projected so that (to first order) it exerts no force at
the hand (:func:`~kinodyn.control.terms.projected_posture`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .._numba_cache import jit
from .._validation import check_array, check_gain, check_scalar
from ..model.robot import RobotModel
from .base import ArmState, LawController, Reference
from .terms import projected_posture

#: A gain as a config gives it: a scalar, a diagonal (3 values) or a full 3×3 matrix.
Gain3 = float | tuple[float, ...] | tuple[tuple[float, ...], ...]


class ImpedancePacked(NamedTuple):
    """What :func:`impedance_law` reads: P [N/m] and D [N·s/m] (3, 3), the gravity flag, K_n
    [N·m/rad], D_n [N·m·s/rad], λ [m²] and θ̄ [rad] (n,)."""

    P: np.ndarray
    D: np.ndarray
    gravity_compensation: bool
    K_n: float
    D_n: float
    pinv_damping: float
    rest: np.ndarray


@dataclass(frozen=True)
class ImpedanceGains:
    """Gains of :class:`ImpedanceController` (the ``[controller]`` table of ``type = "impedance"``).

    Attributes:
        stiffness: P [N/m]: scalar, 3 diagonal values or a 3×3 symmetric PSD matrix.
        damping: D [N·s/m]: scalar, 3 values or 3×3.
        gravity_compensation: add G(θ).
        nullspace_stiffness: K_n [N·m/rad] of the projected posture torque (0: off).
        nullspace_damping: D_n [N·m·s/rad] of the posture torque.
        rest_posture: θ̄ [rad], one per joint; empty: the robot's ready pose.
        pinv_damping: λ [m²] of the pseudo-inverse in the projector.
    """

    stiffness: Gain3 = 850.0
    damping: Gain3 = 10.0
    gravity_compensation: bool = True
    nullspace_stiffness: float = 0.0
    nullspace_damping: float = 0.0
    rest_posture: tuple[float, ...] = ()
    pinv_damping: float = 1e-4

    def __post_init__(self) -> None:
        check_gain("stiffness", self.stiffness, 3, unit="N/m")
        check_gain("damping", self.damping, 3, unit="N·s/m")
        check_scalar("nullspace_stiffness", self.nullspace_stiffness, low=0.0, unit="N·m/rad")
        check_scalar("nullspace_damping", self.nullspace_damping, low=0.0, unit="N·m·s/rad")
        check_scalar("pinv_damping", self.pinv_damping, low=0.0, unit="m^2")

    @property
    def reads(self) -> tuple[str, ...]:
        """G(q), for the gravity compensation."""
        return ("G",)

    def pack(self, robot: RobotModel) -> ImpedancePacked:
        rest = robot.q_ready if not self.rest_posture else self.rest_posture
        return ImpedancePacked(
            check_gain("stiffness", self.stiffness, 3),
            check_gain("damping", self.damping, 3),
            bool(self.gravity_compensation),
            float(self.nullspace_stiffness),
            float(self.nullspace_damping),
            float(self.pinv_damping),
            check_array("rest_posture", rest, (robot.nq,)),
        )


@jit
def impedance_law(g: ImpedancePacked, x: ArmState, r: Reference) -> np.ndarray:
    """τ = Jᵀ F + G(θ) + (I − Jᵀ J^{T#})(K_n(θ̄ − θ) − D_n θ̇) [N·m], with the hand force
    F_E_W = P(p_d − p) + D(ṗ_d − ṗ) [N], world axes."""
    J = x.J_WE
    F = g.P @ (r.p - x.p_WE) + g.D @ (r.dp - x.v_WE)
    tau = J.T @ F
    if g.gravity_compensation:
        tau = tau + x.G
    if g.K_n > 0.0 or g.D_n > 0.0:
        tau0 = g.K_n * (g.rest - x.q) - g.D_n * x.dq
        tau = tau + projected_posture(J, tau0, g.pinv_damping)
    return tau


class ImpedanceController(LawController):
    """Cartesian impedance P, D on the hand position, G(θ) and a projected posture torque.

    Args:
        robot: the model.
        gains: :class:`ImpedanceGains`, or the gains by name (the study: ``stiffness=850``,
            ``damping=10``).
    """

    name = "impedance"
    reference = "cartesian"
    Gains = ImpedanceGains
    law = impedance_law

    def force(self, state: ArmState, reference: Reference) -> np.ndarray:
        """The commanded hand force F_E_W = P(p_d − p) + D(ṗ_d − ṗ) [N], world axes, (3,)."""
        g = self.packed
        return g.P @ (reference.p - state.p_WE) + g.D @ (reference.dp - state.v_WE)  # type: ignore[no-any-return]

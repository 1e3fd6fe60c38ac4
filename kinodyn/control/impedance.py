"""Cartesian impedance control with gravity compensation (the reference study's question 4).

    τ = Jᵀ(P(p_d − p) + D(ṗ_d − ṗ)) + G(θ) + (I − Jᵀ J^{T†})(K_n(θ̄ − θ) − D_n θ̇)

with J the translational LOCAL_WORLD_ALIGNED Jacobian, G(θ) = RNEA(θ, 0, 0), and the last term
an optional posture torque projected so that (to first order) it exerts no force at the hand.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .._numba_cache import jit
from .._validation import check_array, check_gain, check_scalar
from ..model.robot import RobotModel
from .base import ArmState, Reference, gains_kwargs
from .terms import (
    add_projected_posture_into,
    gravity_torque,
    posture_torque,
    projected_posture_torque,
)

#: A gain as a config gives it: a scalar, a diagonal (3 values) or a full 3×3 matrix.
Gain3 = float | tuple[float, ...] | tuple[tuple[float, ...], ...]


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


@dataclass(frozen=True, eq=False)
class ImpedanceController:
    """Cartesian impedance P, D on the hand position, G(θ) and a projected posture torque.

    Args:
        robot: the model.
        stiffness: P [N/m]: scalar, (3,) diagonal or (3, 3) symmetric PSD (the study: 850).
        damping: D [N·s/m]: scalar, (3,) or (3, 3) symmetric PSD (the study: 10).
        gravity_compensation: add G(θ).
        nullspace_stiffness: K_n [N·m/rad] of the posture torque (0: off).
        nullspace_damping: D_n [N·m·s/rad] of the posture torque.
        rest_posture: θ̄ [rad]; the ready pose when ``None``.
        pinv_damping: λ [m²] of the pseudo-inverse in the projector.
    """

    name: ClassVar[str] = "impedance"
    reference: ClassVar[str] = "cartesian"
    Gains: ClassVar[type] = ImpedanceGains

    robot: RobotModel
    stiffness: Any = 850.0
    damping: Any = 10.0
    gravity_compensation: bool = True
    nullspace_stiffness: float = 0.0
    nullspace_damping: float = 0.0
    rest_posture: np.ndarray | None = None
    pinv_damping: float = 1e-4

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "stiffness", check_gain("stiffness", self.stiffness, 3, unit="N/m"))
        set_(self, "damping", check_gain("damping", self.damping, 3, unit="N·s/m"))
        for name, unit in (("nullspace_stiffness", "N·m/rad"), ("nullspace_damping", "N·m·s/rad")):
            set_(self, name, check_scalar(name, getattr(self, name), low=0.0, unit=unit))
        set_(
            self,
            "pinv_damping",
            check_scalar("pinv_damping", self.pinv_damping, low=0.0, unit="m^2"),
        )
        rest = self.robot.q_ready if self.rest_posture is None else self.rest_posture
        set_(self, "rest_posture", check_array("rest_posture", rest, (self.robot.nq,)))
        set_(self, "_data", self.robot.model.createData())  # its own workspace

    @classmethod
    def from_gains(cls, robot: RobotModel, gains: ImpedanceGains) -> ImpedanceController:
        return cls(robot, **gains_kwargs(gains))

    def force(self, state: ArmState, reference: Reference) -> np.ndarray:
        """The commanded hand force F_E_W = P(p_d − p) + D(ṗ_d − ṗ) [N], world axes, (3,)."""
        return self.stiffness @ (reference.p - state.p_WE) + self.damping @ (
            reference.dp - state.v_WE
        )

    def compiled(self) -> tuple[Any, np.ndarray]:
        """(:func:`compiled_torque`, its gains vector) for :mod:`kinodyn.loop.compiled`."""
        gains = np.concatenate(
            [
                self.stiffness.ravel(),
                self.damping.ravel(),
                [
                    float(self.gravity_compensation),
                    self.nullspace_stiffness,
                    self.nullspace_damping,
                    self.pinv_damping,
                ],
                self.rest_posture,  # type: ignore[list-item]
            ]
        )
        return compiled_torque, gains

    def torque(self, state: ArmState, reference: Reference) -> np.ndarray:
        J = state.J_WE
        tau = J.T @ self.force(state, reference)
        if self.gravity_compensation:
            tau = tau + gravity_torque(self.robot.model, self._data, state.q)  # type: ignore[attr-defined]
        if self.nullspace_stiffness > 0.0 or self.nullspace_damping > 0.0:
            tau0 = posture_torque(
                state.q,
                state.dq,
                self.rest_posture,  # type: ignore[arg-type]
                self.nullspace_stiffness,
                self.nullspace_damping,
            )
            tau = tau + projected_posture_torque(J, tau0, self.pinv_damping)
        return tau


@jit
def compiled_torque(gains, i, q, dq, p, R, v, w, J, G, dynamics, plan, tau):  # type: ignore[no-untyped-def]
    """:meth:`ImpedanceController.torque` for the compiled loop (a
    :data:`~kinodyn.loop.compiled.Kernel`); ``gains`` as :meth:`ImpedanceController.compiled`
    packs them: P (9), D (9), gravity flag, K_n, D_n, λ, θ̄ (n)."""
    n = q.shape[0]
    p_d, dp_d = plan[3], plan[4]
    F = np.empty(3)
    for r in range(3):
        f = 0.0
        for c in range(3):
            f += gains[3 * r + c] * (p_d[i, c] - p[c])
            f += gains[9 + 3 * r + c] * (dp_d[i, c] - v[c])
        F[r] = f
    gravity, kn, dn, lam = gains[18], gains[19], gains[20], gains[21]
    for k in range(n):
        t = J[0, k] * F[0] + J[1, k] * F[1] + J[2, k] * F[2]
        tau[k] = t + G[k] if gravity != 0.0 else t
    if kn > 0.0 or dn > 0.0:
        tau0 = np.empty(n)
        for k in range(n):
            tau0[k] = kn * (gains[22 + k] - q[k]) - dn * dq[k]
        add_projected_posture_into(J, 3, tau0, lam, tau)

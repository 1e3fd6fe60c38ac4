"""Full-pose (6D) Cartesian impedance: franka_ros's ``cartesian_impedance_example_controller``.

    e = [p − p_d; e_o],   ė = J q̇ − [ṗ_d; ω_d]
    τ = Jᵀ(−K e − D ė) + (I − Jᵀ J^{T#})(K_n(θ̄ − θ) − D_n θ̇) + C(θ, θ̇)θ̇ (+ G(θ))

with J = J_WE_W (6 × n, LOCAL_WORLD_ALIGNED), K = diag(K_t, K_r), D = 2ζ K^½ (franka_ros:
ζ = 1), D_n = 2ζ √K_n, e_o the orientation error of :func:`~kinodyn.control.terms.orientation_error`
(world axes), J^{T#} the damped pseudo-inverse of Jᵀ (franka_ros: SVD-damped with λ = 0.2, i.e.
(J Jᵀ + λ² I)⁻¹ J). On the real Panda G is compensated by the robot; a simulated plant with
gravity needs it added. franka_ros follows a set point (ṗ_d = ω_d = 0); here the reference's
velocities enter ė, which is the same law when they are zero. franka_ros also rate-limits the
torque (1 N·m per 1 ms tick): ``max_torque_rate = 1000`` in the ``[controller]`` table.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Literal

import numpy as np

from .._numba_cache import jit
from .._validation import check_array, check_gain, check_scalar
from ..errors import ConfigError, InvalidInputError
from ..model.robot import RobotModel
from .base import ArmState, Reference, gains_kwargs
from .impedance import Gain3
from .terms import (
    ORIENTATION_ERRORS,
    add_coriolis_gravity_into,
    add_projected_posture_into,
    coriolis_gravity_torque,
    critical_damping,
    orientation_error,
    orientation_error_into,
    projected_posture_torque,
)


@dataclass(frozen=True)
class PoseImpedanceGains:
    """Gains of :class:`PoseImpedanceController` (``type = "pose-impedance"``).

    Attributes:
        translational_stiffness: K_t [N/m]: scalar, 3 diagonal values or 3×3 SPD.
        rotational_stiffness: K_r [N·m/rad]: scalar, 3 values or 3×3.
        damping_ratio: ζ of D = 2ζ K^½ and D_n = 2ζ √K_n (franka_ros: 1).
        translational_damping: D_t [N·s/m]; empty: 2ζ K_t^½.
        rotational_damping: D_r [N·m·s/rad]; empty: 2ζ K_r^½. The "unit mass" rule 2√K
            overdamps the Panda's light wrist (~0.01 kg·m²) once K_r is raised: a damping
            D_r·Δt/I above 2 makes a 1 ms loop unstable, so stiff settings name D_r.
        nullspace_stiffness: K_n [N·m/rad] of the projected posture torque (0: off).
        rest_posture: θ̄ [rad]; empty: the robot's ready pose (franka_ros: the start pose).
        orientation_error: ``"log"`` (rotation vector) or ``"quaternion"`` (vector part; see
            :data:`~kinodyn.control.terms.ORIENTATION_ERRORS`).
        coriolis_compensation: add C(θ, θ̇)θ̇ (franka_ros does).
        gravity_compensation: add G(θ) (the real Panda does it itself; a simulated one needs it).
        pinv_damping: λ² of the damped pseudo-inverse in the projector (franka_ros: 0.2² = 0.04).
    """

    translational_stiffness: Gain3 = 200.0
    rotational_stiffness: Gain3 = 10.0
    damping_ratio: float = 1.0
    translational_damping: Gain3 = ()
    rotational_damping: Gain3 = ()
    nullspace_stiffness: float = 0.5
    rest_posture: tuple[float, ...] = ()
    orientation_error: Literal["log", "quaternion"] = "log"
    coriolis_compensation: bool = True
    gravity_compensation: bool = True
    pinv_damping: float = 0.04

    def __post_init__(self) -> None:
        check_gain("translational_stiffness", self.translational_stiffness, 3, unit="N/m")
        check_gain("rotational_stiffness", self.rotational_stiffness, 3, unit="N·m/rad")
        check_scalar("damping_ratio", self.damping_ratio, low=0.0)
        for name, unit in (("translational_damping", "N·s/m"), ("rotational_damping", "N·m·s/rad")):
            if getattr(self, name) != ():
                check_gain(name, getattr(self, name), 3, unit=unit)
        check_scalar("nullspace_stiffness", self.nullspace_stiffness, low=0.0, unit="N·m/rad")
        check_scalar("pinv_damping", self.pinv_damping, low=0.0)
        if self.orientation_error not in ORIENTATION_ERRORS:
            raise InvalidInputError(
                f"orientation_error: expected one of {ORIENTATION_ERRORS}, received "
                f"{self.orientation_error!r}"
            )


@dataclass(frozen=True, eq=False)
class PoseImpedanceController:
    """6D Cartesian impedance on the hand pose, with a projected posture torque and C q̇ (+ G).

    Args: as :class:`PoseImpedanceGains`, plus ``robot``.

    Example:
        >>> from kinodyn import RobotModel
        >>> robot = RobotModel()
        >>> ctrl = PoseImpedanceController(robot)
        >>> float(ctrl.stiffness[3, 3]), round(float(ctrl.damping[0, 0]), 3)  # K_r, 2√200
        (10.0, 28.284)
    """

    name: ClassVar[str] = "pose-impedance"
    reference: ClassVar[str] = "cartesian"
    Gains: ClassVar[type] = PoseImpedanceGains

    robot: RobotModel
    translational_stiffness: Any = 200.0
    rotational_stiffness: Any = 10.0
    damping_ratio: float = 1.0
    translational_damping: Any = ()
    rotational_damping: Any = ()
    nullspace_stiffness: float = 0.5
    rest_posture: np.ndarray | None = None
    orientation_error: str = "log"
    coriolis_compensation: bool = True
    gravity_compensation: bool = True
    pinv_damping: float = 0.04

    def __post_init__(self) -> None:
        gains = PoseImpedanceGains(
            self.translational_stiffness,
            self.rotational_stiffness,
            self.damping_ratio,
            _empty_or(self.translational_damping),
            _empty_or(self.rotational_damping),
            self.nullspace_stiffness,
            (),
            self.orientation_error,  # type: ignore[arg-type]
            self.coriolis_compensation,
            self.gravity_compensation,
            self.pinv_damping,
        )  # validates every gain once, with the messages the config shows
        set_ = object.__setattr__
        K = np.zeros((6, 6))
        K[:3, :3] = check_gain("translational_stiffness", self.translational_stiffness, 3)
        K[3:, 3:] = check_gain("rotational_stiffness", self.rotational_stiffness, 3)
        set_(self, "stiffness", K)  # K [N/m; N·m/rad], (6, 6)
        D = critical_damping(K, gains.damping_ratio)
        for rows, name in (
            (slice(0, 3), "translational_damping"),
            (slice(3, 6), "rotational_damping"),
        ):
            value = _empty_or(getattr(self, name))
            if value != ():
                D[rows, rows] = check_gain(name, value, 3)
        set_(self, "damping", D)  # D [N·s/m; N·m·s/rad], (6, 6)
        set_(
            self, "nullspace_damping", 2.0 * gains.damping_ratio * np.sqrt(self.nullspace_stiffness)
        )
        rest = self.robot.q_ready if self.rest_posture is None else self.rest_posture
        set_(self, "rest_posture", check_array("rest_posture", rest, (self.robot.nq,)))
        set_(self, "_data", self.robot.model.createData())  # its own workspace

    @classmethod
    def from_gains(cls, robot: RobotModel, gains: PoseImpedanceGains) -> PoseImpedanceController:
        return cls(robot, **gains_kwargs(gains))

    def pose_error(self, state: ArmState, reference: Reference) -> np.ndarray:
        """e = (p − p_d, e_o) [m and rad], world axes, (6,)."""
        if reference.R is None:
            raise ConfigError(
                f"{self.name}: the reference has no orientation R_d; build the plan with "
                "Plan.build (Cartesian plans carry one)"
            )
        e = np.empty(6)
        e[:3] = state.p_WE - reference.p
        e[3:] = orientation_error(state.R_WE, reference.R, self.orientation_error)  # type: ignore[arg-type]
        return e

    def wrench(self, state: ArmState, reference: Reference) -> np.ndarray:
        """The commanded hand wrench −K e − D ė [N; N·m], world axes, (6,)."""
        de = np.empty(6)
        de[:3] = state.v_WE - reference.dp
        de[3:] = state.w_WE - reference.w  # type: ignore[operator]
        return -self.stiffness @ self.pose_error(state, reference) - self.damping @ de  # type: ignore[attr-defined]

    def compiled(self) -> tuple[Any, np.ndarray]:
        """(:func:`compiled_torque`, its gains vector) for :mod:`kinodyn.loop.compiled`."""
        return compiled_torque, compiled_gains(self)

    def torque(self, state: ArmState, reference: Reference) -> np.ndarray:
        J = state.J_WE_W
        tau = J.T @ self.wrench(state, reference)  # type: ignore[union-attr]
        if self.nullspace_stiffness > 0.0:
            tau0 = self.nullspace_stiffness * (self.rest_posture - state.q) - (
                self.nullspace_damping * state.dq  # type: ignore[attr-defined]
            )
            tau = tau + projected_posture_torque(J, tau0, self.pinv_damping)  # type: ignore[arg-type]
        if self.coriolis_compensation or self.gravity_compensation:
            tau = tau + coriolis_gravity_torque(
                self.robot.model,
                self._data,  # type: ignore[attr-defined]
                state.q,
                state.dq,
                coriolis=self.coriolis_compensation,
                gravity=self.gravity_compensation,
            )
        return tau


def compiled_gains(ctrl: PoseImpedanceController) -> np.ndarray:
    """The gains vector of :func:`compiled_torque`: K (36), D (36), K_n, D_n, λ, the orientation
    error (0 log, 1 quaternion), the Coriolis and gravity flags, θ̄ (n)."""
    flags = [
        ctrl.nullspace_stiffness,
        ctrl.nullspace_damping,  # type: ignore[attr-defined]
        ctrl.pinv_damping,
        float(ctrl.orientation_error == "quaternion"),
        float(ctrl.coriolis_compensation),
        float(ctrl.gravity_compensation),
    ]
    return np.concatenate([ctrl.stiffness.ravel(), ctrl.damping.ravel(), flags, ctrl.rest_posture])  # type: ignore[attr-defined]


@jit
def compiled_torque(gains, i, q, dq, p, R, v, w, J, G, dynamics, plan, tau):  # type: ignore[no-untyped-def]
    """:meth:`PoseImpedanceController.torque` for the compiled loop (a
    :data:`~kinodyn.loop.compiled.Kernel`), gains as :func:`compiled_gains` packs them."""
    n = q.shape[0]
    p_d, dp_d, R_d, w_d = plan[3], plan[4], plan[6], plan[7]
    e = np.empty(6)
    de = np.empty(6)
    eo = np.empty(3)
    orientation_error_into(R, R_d[i], gains[75] != 0.0, eo)
    for r in range(3):
        e[r] = p[r] - p_d[i, r]
        e[3 + r] = eo[r]
        de[r] = v[r] - dp_d[i, r]
        de[3 + r] = w[r] - w_d[i, r]
    F = np.empty(6)  # −K e − D ė
    for r in range(6):
        f = 0.0
        for c in range(6):
            f -= gains[6 * r + c] * e[c] + gains[36 + 6 * r + c] * de[c]
        F[r] = f
    for k in range(n):
        t = 0.0
        for r in range(6):
            t += J[r, k] * F[r]
        tau[k] = t
    kn, dn, lam = gains[72], gains[73], gains[74]
    if kn > 0.0:
        tau0 = np.empty(n)
        for k in range(n):
            tau0[k] = kn * (gains[78 + k] - q[k]) - dn * dq[k]
        add_projected_posture_into(J, 6, tau0, lam, tau)
    add_coriolis_gravity_into(q, dq, G, dynamics, gains[76] != 0.0, gains[77] != 0.0, tau)


def _empty_or(value: Any) -> Any:
    """``()`` for "not given" (``None`` or an empty sequence), else ``value``."""
    if value is None or (isinstance(value, (tuple, list)) and len(value) == 0):
        return ()
    return value

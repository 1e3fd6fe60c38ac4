"""Full-pose (6D) Cartesian impedance, after franka_ros's ``cartesian_impedance_example_controller``:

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

# The laws read ArmState and Reference fields that are Optional for a caller building them by
# hand and always arrays where a law runs (the loops, LawController.torque):
# mypy: disable-error-code="union-attr, operator, arg-type, index"
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np

from .._numba_cache import jit
from .._validation import check_array, check_gain, check_scalar
from ..errors import ConfigError, InvalidInputError
from ..model.robot import RobotModel
from .base import ArmState, LawController, Reference
from .impedance import Gain3
from .terms import ORIENTATION_ERRORS, critical_damping, orientation_error, projected_posture


class PoseImpedancePacked(NamedTuple):
    """What :func:`pose_impedance_law` reads: K [N/m; N·m/rad] and D [N·s/m; N·m·s/rad], (6, 6)
    each, K_n [N·m/rad], D_n [N·m·s/rad], λ², the orientation error (quaternion or not), the
    Coriolis and gravity flags, θ̄ [rad] (n,)."""

    K: np.ndarray
    D: np.ndarray
    K_n: float
    D_n: float
    pinv_damping: float
    quaternion: bool
    coriolis_compensation: bool
    gravity_compensation: bool
    rest: np.ndarray


@dataclass(frozen=True)
class PoseImpedanceGains:
    """Gains of :class:`PoseImpedanceController` (``type = "pose-impedance"``).

    Attributes:
        translational_stiffness: K_t [N/m]: scalar, 3 diagonal values or 3×3 SPD.
        rotational_stiffness: K_r [N·m/rad]: scalar, 3 values or 3×3.
        damping_ratio: ζ of D = 2ζ K^½ and D_n = 2ζ √K_n (franka_ros: 1).
        translational_damping: D_t [N·s/m]; empty: 2ζ K_t^½.
        rotational_damping: D_r [N·m·s/rad]; empty: 2ζ K_r^½. The "unit mass" rule 2√K
            overdamps the Panda's light wrist once K_r is raised: a damping D_r·Δt/I above 2
            makes a 1 ms loop unstable, so stiff settings name D_r.
        nullspace_stiffness: K_n [N·m/rad] of the projected posture torque (0: off).
        rest_posture: θ̄ [rad]; empty: the robot's ready pose (franka_ros: the start pose).
        orientation_error: ``"log"`` (rotation vector) or ``"quaternion"`` (vector part, as
            franka_ros computes it; see :data:`~kinodyn.control.terms.ORIENTATION_ERRORS`).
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

    @property
    def reads(self) -> tuple[str, ...]:
        """G(q) and h = C(q, q̇)q̇ + G(q), for the Coriolis and gravity compensation."""
        return ("G", "h")

    def pack(self, robot: RobotModel) -> PoseImpedancePacked:
        K = np.zeros((6, 6))
        K[:3, :3] = check_gain("translational_stiffness", self.translational_stiffness, 3)
        K[3:, 3:] = check_gain("rotational_stiffness", self.rotational_stiffness, 3)
        D = critical_damping(K, self.damping_ratio)
        for rows, value in (
            (slice(0, 3), self.translational_damping),
            (slice(3, 6), self.rotational_damping),
        ):
            if value != ():
                D[rows, rows] = check_gain("damping", value, 3)
        rest = robot.q_ready if not self.rest_posture else self.rest_posture
        return PoseImpedancePacked(
            K,
            D,
            float(self.nullspace_stiffness),
            float(2.0 * self.damping_ratio * np.sqrt(self.nullspace_stiffness)),
            float(self.pinv_damping),
            self.orientation_error == "quaternion",
            bool(self.coriolis_compensation),
            bool(self.gravity_compensation),
            check_array("rest_posture", rest, (robot.nq,)),
        )


@jit
def pose_error(g: PoseImpedancePacked, x: ArmState, r: Reference) -> np.ndarray:
    """e = (p − p_d, e_o) [m and rad], world axes, (6,)."""
    e = np.empty(6)
    e[:3] = x.p_WE - r.p
    e[3:] = orientation_error(x.R_WE, r.R, g.quaternion)
    return e


@jit
def wrench(g: PoseImpedancePacked, x: ArmState, r: Reference) -> np.ndarray:
    """The commanded hand wrench −K e − D ė [N; N·m], world axes, (6,)."""
    de = np.empty(6)
    de[:3] = x.v_WE - r.dp
    de[3:] = x.w_WE - r.w
    return -g.K @ pose_error(g, x, r) - g.D @ de


@jit
def pose_impedance_law(g: PoseImpedancePacked, x: ArmState, r: Reference) -> np.ndarray:
    """τ = Jᵀ(−K e − D ė) + (I − Jᵀ J^{T#})(K_n(θ̄ − θ) − D_n θ̇) + C q̇ (+ G) [N·m]."""
    J = x.J_WE_W
    tau = J.T @ wrench(g, x, r)
    if g.K_n > 0.0:
        tau0 = g.K_n * (g.rest - x.q) - g.D_n * x.dq
        tau = tau + projected_posture(J, tau0, g.pinv_damping)
    if g.coriolis_compensation and g.gravity_compensation:
        tau = tau + x.h
    elif g.gravity_compensation:
        tau = tau + x.G
    elif g.coriolis_compensation:
        tau = tau + (x.h - x.G)
    return tau


class PoseImpedanceController(LawController):
    """6D Cartesian impedance on the hand pose, with a projected posture torque and C q̇ (+ G).

    Args:
        robot: the model.
        gains: :class:`PoseImpedanceGains`, or the gains by name.

    Example:
        >>> from kinodyn import RobotModel
        >>> ctrl = PoseImpedanceController(RobotModel())
        >>> float(ctrl.packed.K[3, 3]), round(float(ctrl.packed.D[0, 0]), 3)  # K_r, 2√200
        (10.0, 28.284)
    """

    name = "pose-impedance"
    reference = "cartesian"
    Gains = PoseImpedanceGains
    law = pose_impedance_law

    def check_reference(self, reference: Reference) -> None:
        if reference.R is None:
            raise ConfigError(
                f"{self.name}: the reference has no orientation R_d; build the plan with "
                "Plan.build (Cartesian plans carry one)"
            )

    def wrench(self, state: ArmState, reference: Reference) -> np.ndarray:
        """The commanded hand wrench −K e − D ė [N; N·m], world axes, (6,)."""
        self.check_reference(reference)
        return wrench(self.packed, state, reference.complete())  # type: ignore[no-any-return]

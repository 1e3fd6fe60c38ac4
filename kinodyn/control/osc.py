"""Operational-space control (Khatib 1987): decoupled hand dynamics, in its coupled form.

    a = [p̈_d; ω̇_d] + K_p [p_d − p; −e_o] + K_d ([ṗ_d; ω_d] − J q̇)
    Λ = (J M⁻¹ Jᵀ)⁻¹,   F = Λ (a − J̇ q̇)
    τ = Jᵀ F + (I − Jᵀ J̄ᵀ) M (K_n(θ̄ − θ) − D_n θ̇) + C(θ, θ̇)θ̇ + G(θ)

with J = J_WE_W (6 × n; its first 3 rows for ``task = "position"``), e_o = log(R R_dᵀ) (world
axes), J̄ = M⁻¹ Jᵀ Λ the dynamically consistent pseudo-inverse (its nullspace torque causes no
hand acceleration), K_d = 2ζ K_p^½. On the model the hand then obeys ë + K_d ė + K_p e = 0 exactly:
the gains are accelerations per error [1/s²], not stiffnesses, and the same for every pose.

This is not robosuite's default OSC, which decouples position and orientation (Λ_pos and Λ_ori
apart, SVD-thresholded) and has no J̇q̇ term; its gains are quoted below only as a scale.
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
from .terms import critical_damping, orientation_error

TASKS = ("pose", "position")


class OSCPacked(NamedTuple):
    """What :func:`osc_law` reads: the task size m (6 or 3), K_p [1/s²] and K_d [1/s], (m, m)
    each, K_n [1/s²], D_n [1/s], the gravity flag, θ̄ [rad] (n,)."""

    m: int
    K_p: np.ndarray
    K_d: np.ndarray
    K_n: float
    D_n: float
    gravity_compensation: bool
    rest: np.ndarray


@dataclass(frozen=True)
class OSCGains:
    """Gains of :class:`OperationalSpaceController` (``type = "osc"``).

    Attributes:
        position_gain: K_p of the position [1/s²]: scalar, 3 values or 3×3 (robosuite: 150).
        orientation_gain: K_p of the orientation [1/s²] (robosuite: 150).
        damping_ratio: ζ of K_d = 2ζ K_p^½ (robosuite: 1).
        task: ``"pose"`` (6D) or ``"position"`` (the hand position only, 3D).
        nullspace_gain: K_n of the posture acceleration [1/s²] (robosuite: 10; 0: off).
        rest_posture: θ̄ [rad]; empty: the robot's ready pose.
        gravity_compensation: add G(θ) (C q̇ is always compensated).
    """

    position_gain: Gain3 = 150.0
    orientation_gain: Gain3 = 150.0
    damping_ratio: float = 1.0
    task: Literal["pose", "position"] = "pose"
    nullspace_gain: float = 10.0
    rest_posture: tuple[float, ...] = ()
    gravity_compensation: bool = True

    def __post_init__(self) -> None:
        check_gain("position_gain", self.position_gain, 3, unit="1/s^2")
        check_gain("orientation_gain", self.orientation_gain, 3, unit="1/s^2")
        check_scalar("damping_ratio", self.damping_ratio, low=0.0)
        check_scalar("nullspace_gain", self.nullspace_gain, low=0.0, unit="1/s^2")
        if self.task not in TASKS:
            raise InvalidInputError(f"task: expected one of {TASKS}, received {self.task!r}")

    @property
    def reads(self) -> tuple[str, ...]:
        """M(q), h = C(q, q̇)q̇ + G(q), G(q) and the hand's J̇q̇."""
        return ("G", "M", "h", "a_WE_bias")

    def pack(self, robot: RobotModel) -> OSCPacked:
        Kp = np.zeros((6, 6))
        Kp[:3, :3] = check_gain("position_gain", self.position_gain, 3)
        Kp[3:, 3:] = check_gain("orientation_gain", self.orientation_gain, 3)
        m = 6 if self.task == "pose" else 3
        rest = robot.q_ready if not self.rest_posture else self.rest_posture
        return OSCPacked(
            m,
            Kp[:m, :m].copy(),
            critical_damping(Kp, self.damping_ratio)[:m, :m].copy(),
            float(self.nullspace_gain),
            float(2.0 * self.damping_ratio * np.sqrt(self.nullspace_gain)),
            bool(self.gravity_compensation),
            check_array("rest_posture", rest, (robot.nq,)),
        )


@jit
def task_acceleration(g: OSCPacked, x: ArmState, r: Reference) -> np.ndarray:
    """a: the commanded hand acceleration [m/s²; rad/s²], world axes, (m,)."""
    e = np.empty(6)  # desired − actual
    de = np.empty(6)
    ff = np.zeros(6)
    e[:3] = r.p - x.p_WE
    de[:3] = r.dp - x.v_WE
    if np.all(np.isfinite(r.ddp)):
        ff[:3] = r.ddp
    if g.m == 6:
        e[3:] = -orientation_error(x.R_WE, r.R, False)
        de[3:] = r.w - x.w_WE
        if np.all(np.isfinite(r.dw)):
            ff[3:] = r.dw
    m = g.m
    return ff[:m] + g.K_p @ e[:m] + g.K_d @ de[:m]


@jit
def osc_law(g: OSCPacked, x: ArmState, r: Reference) -> np.ndarray:
    """τ = Jᵀ Λ(a − J̇q̇) + (I − Jᵀ J̄ᵀ) M q̈₀ + C q̇ (+ G) [N·m], Λ = (J M⁻¹ Jᵀ)⁻¹."""
    M = x.M
    M_inv = np.linalg.inv(M)
    J = np.ascontiguousarray(x.J_WE_W[: g.m])
    Lam = np.linalg.inv(J @ M_inv @ J.T)
    F = Lam @ (task_acceleration(g, x, r) - x.a_WE_bias[: g.m])
    tau = J.T @ F
    if g.K_n > 0.0:
        ddq0 = g.K_n * (g.rest - x.q) - g.D_n * x.dq
        tau0 = M @ ddq0
        J_bar = M_inv @ J.T @ Lam  # dynamically consistent pseudo-inverse, (n, m)
        tau = tau + tau0 - J.T @ (J_bar.T @ tau0)
    if g.gravity_compensation:
        return tau + x.h
    return tau + (x.h - x.G)


class OperationalSpaceController(LawController):
    """Operational-space control of the hand pose (or position) with a dynamically consistent
    posture term.

    Args:
        robot: the model.
        gains: :class:`OSCGains`, or the gains by name.
    """

    name = "osc"
    reference = "cartesian"
    Gains = OSCGains
    law = osc_law

    def check_reference(self, reference: Reference) -> None:
        if self.packed.m == 6 and reference.R is None:
            raise ConfigError(f"{self.name}: task 'pose' needs a reference orientation R_d")

    def task_inertia(self, J: np.ndarray, M_inv: np.ndarray) -> np.ndarray:
        """Λ = (J M⁻¹ Jᵀ)⁻¹ [kg; kg·m²], (m, m)."""
        return np.linalg.inv(J @ M_inv @ J.T)  # type: ignore[no-any-return]

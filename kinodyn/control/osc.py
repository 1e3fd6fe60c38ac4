"""Operational-space control (Khatib 1987; robosuite's OSC): decoupled hand dynamics.

    a = [p̈_d; ω̇_d] + K_p [p_d − p; −e_o] + K_d ([ṗ_d; ω_d] − J q̇)
    Λ = (J M⁻¹ Jᵀ)⁻¹,   F = Λ (a − J̇ q̇)
    τ = Jᵀ F + (I − Jᵀ J̄ᵀ) M (K_n(θ̄ − θ) − D_n θ̇) + C(θ, θ̇)θ̇ + G(θ)

with J = J_WE_W (6 × n; its first 3 rows for ``task = "position"``), e_o = log(R R_dᵀ) (world
axes), J̄ = M⁻¹ Jᵀ Λ the dynamically consistent pseudo-inverse (its nullspace torque causes no
hand acceleration), K_d = 2ζ K_p^½. On the model the hand then obeys ë + K_d ė + K_p e = 0 exactly:
the gains are accelerations per error [1/s²], not stiffnesses, and the same for every pose.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Literal

import numpy as np
import pinocchio as pin

from .._numba_cache import jit
from .._validation import check_array, check_gain, check_scalar
from ..errors import ConfigError, InvalidInputError
from ..model.chain import mass_matrix_rnea_and_tip_bias
from ..model.linalg import cholesky_into, cholesky_solve_into, symmetric_from_upper
from ..model.robot import RobotModel
from .base import ArmState, Reference, gains_kwargs
from .impedance import Gain3
from .terms import (
    coriolis_gravity_torque,
    critical_damping,
    orientation_error,
    orientation_error_into,
)

TASKS = ("pose", "position")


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


@dataclass(frozen=True, eq=False)
class OperationalSpaceController:
    """Operational-space control of the hand pose (or position) with a dynamically consistent
    posture term.

    Args: as :class:`OSCGains`, plus ``robot``.
    """

    name: ClassVar[str] = "osc"
    reference: ClassVar[str] = "cartesian"
    Gains: ClassVar[type] = OSCGains

    robot: RobotModel
    position_gain: Any = 150.0
    orientation_gain: Any = 150.0
    damping_ratio: float = 1.0
    task: str = "pose"
    nullspace_gain: float = 10.0
    rest_posture: np.ndarray | None = None
    gravity_compensation: bool = True

    def __post_init__(self) -> None:
        g = OSCGains(
            self.position_gain,
            self.orientation_gain,
            self.damping_ratio,
            self.task,  # type: ignore[arg-type]
            self.nullspace_gain,
            (),
            self.gravity_compensation,
        )  # validates every gain once
        set_ = object.__setattr__
        Kp = np.zeros((6, 6))
        Kp[:3, :3] = check_gain("position_gain", self.position_gain, 3)
        Kp[3:, 3:] = check_gain("orientation_gain", self.orientation_gain, 3)
        m = 6 if self.task == "pose" else 3
        set_(self, "task_dim", m)
        set_(self, "kp", Kp[:m, :m].copy())  # K_p [1/s²], (m, m)
        set_(self, "kd", critical_damping(Kp, g.damping_ratio)[:m, :m].copy())  # K_d [1/s]
        set_(self, "nullspace_damping", 2.0 * g.damping_ratio * np.sqrt(self.nullspace_gain))
        rest = self.robot.q_ready if self.rest_posture is None else self.rest_posture
        set_(self, "rest_posture", check_array("rest_posture", rest, (self.robot.nq,)))
        set_(self, "_data", self.robot.model.createData())
        set_(self, "_fid", self.robot.frame_id())

    @classmethod
    def from_gains(cls, robot: RobotModel, gains: OSCGains) -> OperationalSpaceController:
        return cls(robot, **gains_kwargs(gains))

    # ------------------------------------------------------------------ the pieces
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(θ) [kg·m²], (n, n), symmetric."""
        M = pin.crba(self.robot.model, self._data, q)  # type: ignore[attr-defined]
        return symmetric_from_upper(M)

    def task_jacobian(self, state: ArmState) -> np.ndarray:
        """J: the rows of J_WE_W the task uses, (m, n)."""
        return state.J_WE_W[: self.task_dim]  # type: ignore[index,attr-defined]

    def task_inertia(self, J: np.ndarray, M_inv: np.ndarray) -> np.ndarray:
        """Λ = (J M⁻¹ Jᵀ)⁻¹ [kg; kg·m²], (m, m)."""
        return np.linalg.inv(J @ M_inv @ J.T)

    def bias_acceleration(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """J̇ q̇ = [p̈; ω̇] of the hand at q̈ = 0 [m/s²; rad/s²], world axes, (m,)."""
        model, data, fid = self.robot.model, self._data, self._fid  # type: ignore[attr-defined]
        pin.forwardKinematics(model, data, q, dq, np.zeros(model.nv))
        a = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        return np.concatenate([a.linear, a.angular])[: self.task_dim]  # type: ignore[attr-defined]

    def task_acceleration(self, state: ArmState, reference: Reference) -> np.ndarray:
        """a: the commanded hand acceleration [m/s²; rad/s²], world axes, (m,)."""
        m = self.task_dim  # type: ignore[attr-defined]
        e = np.empty(6)  # desired − actual
        de = np.empty(6)
        ff = np.zeros(6)
        e[:3] = reference.p - state.p_WE
        de[:3] = reference.dp - state.v_WE
        if reference.ddp is not None and np.all(np.isfinite(reference.ddp)):
            ff[:3] = reference.ddp
        if m == 6:
            if reference.R is None:
                raise ConfigError(f"{self.name}: task 'pose' needs a reference orientation R_d")
            e[3:] = -orientation_error(state.R_WE, reference.R, "log")  # type: ignore[arg-type]
            de[3:] = reference.w - state.w_WE  # type: ignore[operator]
            if reference.dw is not None and np.all(np.isfinite(reference.dw)):
                ff[3:] = reference.dw
        return ff[:m] + self.kp @ e[:m] + self.kd @ de[:m]  # type: ignore[attr-defined]

    def compiled(self) -> tuple[Any, np.ndarray]:
        """(:func:`compiled_torque`, its gains vector) for :mod:`kinodyn.loop.compiled`: the
        task size m, K_p and K_d (each m×m in a 6×6 block), K_n, D_n, the gravity flag, θ̄."""
        m = self.task_dim  # type: ignore[attr-defined]
        Kp, Kd = np.zeros((6, 6)), np.zeros((6, 6))
        Kp[:m, :m], Kd[:m, :m] = self.kp, self.kd  # type: ignore[attr-defined]
        head = [float(m), self.nullspace_gain, self.nullspace_damping]  # type: ignore[attr-defined]
        gains = [head, Kp.ravel(), Kd.ravel(), [float(self.gravity_compensation)]]
        return compiled_torque, np.concatenate([*gains, self.rest_posture])  # type: ignore[list-item]

    def torque(self, state: ArmState, reference: Reference) -> np.ndarray:
        q, dq = state.q, state.dq
        M = self.mass_matrix(q)
        M_inv = np.linalg.inv(M)
        J = self.task_jacobian(state)
        Lam = self.task_inertia(J, M_inv)
        F = Lam @ (self.task_acceleration(state, reference) - self.bias_acceleration(q, dq))
        tau = J.T @ F
        if self.nullspace_gain > 0.0:
            ddq0 = self.nullspace_gain * (self.rest_posture - q) - self.nullspace_damping * dq  # type: ignore[attr-defined,operator]
            tau0 = M @ ddq0
            J_bar = M_inv @ J.T @ Lam  # dynamically consistent pseudo-inverse, (n, m)
            tau = tau + tau0 - J.T @ (J_bar.T @ tau0)
        return tau + coriolis_gravity_torque(
            self.robot.model,
            self._data,  # type: ignore[attr-defined]
            q,
            dq,
            coriolis=True,
            gravity=self.gravity_compensation,
        )


@jit
def compiled_torque(gains, i, q, dq, p, R, v, w, J, G, dynamics, plan, tau):  # type: ignore[no-untyped-def]
    """:meth:`OperationalSpaceController.torque` for the compiled loop (a
    :data:`~kinodyn.loop.compiled.Kernel`), gains as :meth:`OperationalSpaceController.compiled`
    packs them."""
    n = q.shape[0]
    m = int(gains[0])
    kn, dn, gravity = gains[1], gains[2], gains[75] != 0.0
    p_d, dp_d, ddp_d, R_d, w_d, dw_d = plan[3], plan[4], plan[5], plan[6], plan[7], plan[8]
    M = np.empty((n, n))
    bias = np.empty(6)  # J̇q̇, and h = C q̇ (+ G), from M's pass
    h = np.empty(n)
    g_W = dynamics[6] if gravity else np.zeros(3)
    mass_matrix_rnea_and_tip_bias(q, dq, dynamics, g_W, M, h, bias)
    LM = np.zeros((n, n))
    cholesky_into(M, LM)
    # X = M⁻¹ Jᵀ, a column per task row (rows of XT), and A = J M⁻¹ Jᵀ = Λ⁻¹ (m, m): small
    # loops, not BLAS (its call costs more than these 7 × 6 products)
    XT = np.empty((m, n))
    for r in range(m):
        cholesky_solve_into(LM, J[r], XT[r])
    A = np.empty((m, m))
    for r in range(m):
        for c in range(m):
            t = 0.0
            for k in range(n):
                t += J[r, k] * XT[c, k]
            A[r, c] = t
    LA = np.zeros((m, m))
    cholesky_into(A, LA)
    e = np.zeros(6)  # desired − actual
    de = np.zeros(6)
    ff = np.zeros(6)
    for r in range(3):
        e[r] = p_d[i, r] - p[r]
        de[r] = dp_d[i, r] - v[r]
    if ddp_d.shape[0] > i and np.all(np.isfinite(ddp_d[i])):
        for r in range(3):
            ff[r] = ddp_d[i, r]
    if m == 6:
        eo = np.empty(3)
        orientation_error_into(R, R_d[i], False, eo)
        for r in range(3):
            e[3 + r] = -eo[r]
            de[3 + r] = w_d[i, r] - w[r]
        if dw_d.shape[0] > i and np.all(np.isfinite(dw_d[i])):
            for r in range(3):
                ff[3 + r] = dw_d[i, r]
    a = np.empty(m)  # a − J̇q̇
    for r in range(m):
        s = ff[r]
        for c in range(m):
            s += gains[3 + 6 * r + c] * e[c] + gains[39 + 6 * r + c] * de[c]
        a[r] = s - bias[r]
    F = np.empty(m)  # Λ (a − J̇q̇)
    cholesky_solve_into(LA, a, F)
    for k in range(n):
        t = 0.0
        for r in range(m):
            t += J[r, k] * F[r]
        tau[k] = t
    if kn > 0.0:
        ddq0 = np.empty(n)
        for k in range(n):
            ddq0[k] = kn * (gains[76 + k] - q[k]) - dn * dq[k]
        tau0 = np.empty(n)  # M q̈₀
        for r in range(n):
            t = 0.0
            for k in range(n):
                t += M[r, k] * ddq0[k]
            tau0[r] = t
        # J̄ᵀ τ₀ with J̄ = M⁻¹ Jᵀ Λ: Λ (Xᵀ τ₀)
        xt = np.empty(m)
        for r in range(m):
            t = 0.0
            for k in range(n):
                t += XT[r, k] * tau0[k]
            xt[r] = t
        y = np.empty(m)
        cholesky_solve_into(LA, xt, y)
        for k in range(n):
            s = 0.0
            for r in range(m):
                s += J[r, k] * y[r]
            tau[k] += tau0[k] - s
    for k in range(n):
        tau[k] += h[k]

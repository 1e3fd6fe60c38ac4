"""Terms that several controllers compose, written once.

- :func:`gravity_torque`: G(q) = RNEA(q, 0, 0) [N·m].
- :func:`projected_posture_torque`: a joint torque τ₀ projected so that, to first order, it
  exerts no force at the hand: (I − Jᵀ J^{T#}) τ₀ with J^{T#} = J†ᵀ.
- :func:`posture_torque`: the posture spring-damper K_n (θ̄ − θ) − D_n θ̇ [N·m].

The damped pseudo-inverse and the velocity nullspace projector live in :mod:`kinodyn.model.linalg`.
The ``*_into`` functions at the end are the same terms compiled, for the controllers' compiled
mirrors (:mod:`kinodyn.loop.compiled`).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .._numba_cache import jit
from ..model.chain import rnea
from ..model.linalg import damped_pinv, damped_pinv_into
from ..model.rotations import log3_into, matrix_to_quaternion_into


def gravity_torque(model: pin.Model, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """G(q) [N·m], shape (n,), computed in the caller's own ``data`` (never a shared one)."""
    return pin.computeGeneralizedGravity(model, data, q)


def posture_torque(
    q: np.ndarray, dq: np.ndarray, rest: np.ndarray, stiffness: float, damping: float
) -> np.ndarray:
    """K_n (θ̄ − θ) − D_n θ̇ [N·m], shape (n,); K_n in N·m/rad, D_n in N·m·s/rad."""
    return stiffness * (rest - q) - damping * dq


def projected_posture_torque(J: np.ndarray, tau0: np.ndarray, pinv_damping: float) -> np.ndarray:
    """(I − Jᵀ J^{T#}) τ₀ [N·m], shape (n,), for a task Jacobian J of shape (m, n).

    ``pinv_damping`` is λ of the damped pseudo-inverse, in the squared units of J's rows.
    """
    J_pinv = damped_pinv(J, pinv_damping)  # (n, m); J^{T#} = J†ᵀ
    return tau0 - J.T @ (J_pinv.T @ tau0)


#: How a full-pose controller measures the orientation error e_o [rad], world axes:
#: ``"log"``: the rotation vector log(R R_dᵀ) (franka_ros's current example controller, the
#: angle-axis of orientation · orientation_d⁻¹; e_o = θ·u exactly); ``"quaternion"``: the
#: vector part of the error quaternion, −R (q⁻¹ q_d).xyz, as earlier franka_ros versions
#: computed it (sin(θ/2)·u: half the rotation vector for small angles).
ORIENTATION_ERRORS = ("log", "quaternion")


def orientation_error(R: np.ndarray, R_d: np.ndarray, kind: str = "log") -> np.ndarray:
    """e_o [rad], world axes, (3,): zero at R = R_d; for R = exp([δu]×) R_d with small δ,
    e_o ≈ δ·u (``"log"``) or δ/2·u (``"quaternion"``). See :data:`ORIENTATION_ERRORS`."""
    if kind == "log":
        return pin.log3(R @ R_d.T)
    q = pin.Quaternion(R).coeffs()  # xyzw
    q_d = pin.Quaternion(R_d).coeffs()
    if q_d.dot(q) < 0.0:
        q = -q
    v, w, v_d, w_d = q[:3], q[3], q_d[:3], q_d[3]
    # vector part of q⁻¹ ⊗ q_d (the rotation from the actual to the desired orientation, hand
    # axes), with q⁻¹ = (−v, w)
    err = w * v_d - w_d * v - np.cross(v, v_d)
    return -R @ err


def coriolis_gravity_torque(
    model: pin.Model,
    data: pin.Data,
    q: np.ndarray,
    dq: np.ndarray,
    *,
    coriolis: bool,
    gravity: bool,
) -> np.ndarray:
    """C(q, q̇)q̇ and/or G(q) [N·m], shape (n,), from one Pinocchio call where possible."""
    if coriolis and gravity:
        return pin.nonLinearEffects(model, data, q, dq).copy()
    if gravity:
        return pin.computeGeneralizedGravity(model, data, q).copy()
    if coriolis:
        return pin.nonLinearEffects(model, data, q, dq) - pin.computeGeneralizedGravity(
            model, data, q
        )
    return np.zeros(model.nv)


def critical_damping(stiffness: np.ndarray, ratio: float) -> np.ndarray:
    """D = 2ζ·K^½ for a symmetric PSD stiffness matrix K (franka_ros's and robosuite's "damping
    ratio": with a unit mass, ζ = 1 is critically damped)."""
    w, V = np.linalg.eigh(stiffness)
    return 2.0 * ratio * (V * np.sqrt(np.clip(w, 0.0, None))) @ V.T


# ---------------------------------------------------------------- compiled terms
@jit
def add_projected_posture_into(J, m, tau0, pinv_damping, tau):  # type: ignore[no-untyped-def]
    """tau += (I − Jᵀ J^{T#}) τ₀ for the first ``m`` rows of J (6, n): compiled
    :func:`projected_posture_torque`."""
    n = tau0.shape[0]
    Jm = np.ascontiguousarray(J[:m])
    J_pinv = np.empty((n, m))
    damped_pinv_into(Jm, pinv_damping, J_pinv)
    y = np.zeros(m)  # J^{T#} τ₀ = J†ᵀ τ₀
    for r in range(m):
        for k in range(n):
            y[r] += J_pinv[k, r] * tau0[k]
    for k in range(n):
        s = 0.0
        for r in range(m):
            s += Jm[r, k] * y[r]
        tau[k] += tau0[k] - s


@jit
def orientation_error_into(R, R_d, quaternion, out):  # type: ignore[no-untyped-def]
    """Compiled :func:`orientation_error` [rad], world axes, into ``out`` (3,): the rotation
    vector of R R_dᵀ, or with ``quaternion`` the vector part of the error quaternion."""
    if not quaternion:
        E = np.empty((3, 3))
        for r in range(3):
            for c in range(3):
                E[r, c] = R[r, 0] * R_d[c, 0] + R[r, 1] * R_d[c, 1] + R[r, 2] * R_d[c, 2]
        log3_into(E, out)
        return
    qa = np.empty(4)
    qd = np.empty(4)
    matrix_to_quaternion_into(R, qa)
    matrix_to_quaternion_into(R_d, qd)
    if qa[0] * qd[0] + qa[1] * qd[1] + qa[2] * qd[2] + qa[3] * qd[3] < 0.0:
        for k in range(4):
            qa[k] = -qa[k]
    w, w_d = qa[3], qd[3]
    err = np.empty(3)  # w v_d − w_d v − v × v_d
    err[0] = w * qd[0] - w_d * qa[0] - (qa[1] * qd[2] - qa[2] * qd[1])
    err[1] = w * qd[1] - w_d * qa[1] - (qa[2] * qd[0] - qa[0] * qd[2])
    err[2] = w * qd[2] - w_d * qa[2] - (qa[0] * qd[1] - qa[1] * qd[0])
    for r in range(3):
        out[r] = -(R[r, 0] * err[0] + R[r, 1] * err[1] + R[r, 2] * err[2])


@jit
def add_coriolis_gravity_into(q, dq, G, dynamics, coriolis, gravity, tau):  # type: ignore[no-untyped-def]
    """tau += C(q, q̇)q̇ and/or G(q) [N·m]: compiled :func:`coriolis_gravity_torque` (``G`` is
    G(q), already computed)."""
    n = q.shape[0]
    if coriolis:
        h = np.empty(n)
        g = dynamics[6] if gravity else np.zeros(3)
        rnea(q, dq, np.zeros(n), dynamics, g, h)
        for k in range(n):
            tau[k] += h[k]
    elif gravity:
        for k in range(n):
            tau[k] += G[k]

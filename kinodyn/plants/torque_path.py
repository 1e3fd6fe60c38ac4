"""The torque path every engine plant shares, from the controller's command to the joints,
written once: every plant's ``step`` and the compiled loop (:mod:`kinodyn.loop.compiled`) call
these same compiled functions.

    τ_motor   = clip(τ_cmd, −τ_max, τ_max)              (the effort limits)
    τ_applied = τ_motor − b·q̇ − τ_f(q̇)                 (damping b, friction τ_f if modelled)

with Gaz et al.'s friction (IEEE RA-L 2019, :mod:`kinodyn.plants.franka`) per joint

    τ_f(q̇) = φ1 / (1 + exp(−φ2 (q̇ + φ3))) − φ1 / (1 + exp(−φ2 φ3))        (zero at rest)

and, for an engine without rotor inertia, the torque that makes its rigid bodies move as if
each joint had armature a [kg·m²]: with M(q), h(q, q̇) of the rigid bodies and the external
force's joint torque Jᵀf, the arm must follow (M + A) q̈ = τ − h + Jᵀf, which the engine
(M q̈ = τ_engine − h + Jᵀf) does for

    τ_engine = τ − A (M + A)⁻¹ (τ − h + Jᵀf),   A = diag(a).

Friction coefficients travel as one (3, n) array of rows φ1, φ2, φ3, or a (0, n) one for no
friction; the armature as (n,), or (0,) for none.
"""

from __future__ import annotations

import numpy as np

from .._numba_cache import jit

#: "No friction": φ rows absent.
NO_FRICTION_ROWS = 0


@jit
def motor_torque(tau_cmd: np.ndarray, effort_limit: np.ndarray) -> np.ndarray:
    """τ_motor = clip(τ_cmd, −τ_max, τ_max) [N·m], (n,)."""
    return np.minimum(np.maximum(tau_cmd, -effort_limit), effort_limit)


@jit
def friction_torque(dq: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Gaz et al.'s sigmoid friction τ_f(q̇) [N·m], (n,), zero at rest; ``phi`` = (φ1 [N·m],
    φ2 [s/rad], φ3 [rad/s]) as rows, (3, n)."""
    phi1, phi2, phi3 = phi[0], phi[1], phi[2]
    return phi1 / (1.0 + np.exp(-phi2 * (dq + phi3))) - phi1 / (1.0 + np.exp(-phi2 * phi3))


@jit
def joint_torque(
    tau_motor: np.ndarray, damping: np.ndarray, dq: np.ndarray, phi: np.ndarray
) -> np.ndarray:
    """τ_applied = τ_motor − b·q̇ − τ_f(q̇) [N·m], (n,): what the joints receive; ``damping``
    b [N·m·s/rad] (n,); no friction for a ``phi`` without rows."""
    tau = tau_motor - damping * dq
    if phi.shape[0] == 3:
        tau = tau - friction_torque(dq, phi)
    return tau


@jit
def armature_engine_torque(
    tau: np.ndarray,
    h: np.ndarray,
    M: np.ndarray,
    J: np.ndarray,
    force_W: np.ndarray,
    armature: np.ndarray,
) -> np.ndarray:
    """τ_engine = τ − A (M + A)⁻¹ (τ − h + Jᵀf) [N·m], (n,) (the module docstring).

    Args:
        tau: the joints' torque τ_applied [N·m], (n,).
        h: C(q, q̇)q̇ + G(q) of the rigid bodies [N·m], (n,).
        M: the rigid bodies' M(q) [kg·m²], (n, n), symmetric.
        J: the translational Jacobian of the point the force pushes [m/rad], (3, n).
        force_W: that force [N], world axes, (3,) (zeros for none).
        armature: a [kg·m²], (n,).
    """
    M_a = M.copy()
    for k in range(M_a.shape[0]):
        M_a[k, k] += armature[k]
    return tau - armature * np.linalg.solve(M_a, tau - h + J.T @ force_W)

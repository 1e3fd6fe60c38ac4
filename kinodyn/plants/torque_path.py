"""The torque path every engine plant shares, from the controller's command to the joints.

    τ_motor   = clip(τ_cmd, −τ_max, τ_max)              (the effort limits)
    τ_applied = τ_motor − b·q̇ − τ_f(q̇)                 (damping b, friction τ_f if modelled)

and, for an engine without rotor inertia, the torque that makes its rigid bodies move as if
each joint had armature a [kg·m²]: with M(q), h(q, q̇) of the rigid bodies and the external
force's joint torque Jᵀf, the arm must follow (M + A) q̈ = τ − h + Jᵀf, which the engine
(M q̈ = τ_engine − h + Jᵀf) does for

    τ_engine = τ − A (M + A)⁻¹ (τ − h + Jᵀf),   A = diag(a).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..model.linalg import symmetric_from_upper


def motor_and_joint_torques(
    tau_cmd: np.ndarray,
    effort_limit: np.ndarray,
    neg_effort_limit: np.ndarray,
    damping: np.ndarray,
    dq: np.ndarray,
    joints: Any = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(τ_motor, τ_applied) [N·m], each (n,), of the command ``tau_cmd`` at velocity ``dq``.

    Args:
        tau_cmd: the controller's torque [N·m], (n,).
        effort_limit: τ_max [N·m], (n,); ``neg_effort_limit`` is −τ_max (kept by the caller so
            the tick does not negate it every time).
        damping: viscous damping b [N·m·s/rad], (n,).
        dq: joint velocities [rad/s], (n,).
        joints: a :class:`~kinodyn.plants.franka.JointModel` whose ``joint_friction(dq)`` the
            joints lose as well, or ``None``.
    """
    tau_motor = np.minimum(np.maximum(tau_cmd, neg_effort_limit), effort_limit)
    tau_applied = tau_motor - damping * dq
    if joints is not None:
        tau_applied = tau_applied - joints.joint_friction(dq)
    return tau_motor, tau_applied


def armature_engine_torque(
    tau: np.ndarray, rhs: np.ndarray, M_upper: np.ndarray, armature: np.ndarray
) -> np.ndarray:
    """τ_engine = τ − A (M + A)⁻¹ rhs [N·m], (n,), with rhs = τ − h + Jᵀf (module docstring).

    Args:
        tau: the joints' torque τ_applied [N·m], (n,).
        rhs: τ − h(q, q̇) + Jᵀf [N·m], (n,).
        M_upper: the rigid bodies' M(q) [kg·m²], (n, n); only its upper triangle is read
            (Pinocchio's ``crba`` fills that one).
        armature: a [kg·m²], (n,).
    """
    M = symmetric_from_upper(M_upper)
    M.flat[:: len(M) + 1] += armature
    return tau - armature * np.linalg.solve(M, rhs)

"""Terms that several controllers compose, written once.

- :func:`gravity_torque`: G(q) = RNEA(q, 0, 0) [N·m].
- :func:`projected_posture_torque`: a joint torque τ₀ projected so that, to first order, it
  exerts no force at the hand: (I − Jᵀ J^{T#}) τ₀ with J^{T#} = J†ᵀ.
- :func:`posture_torque`: the posture spring-damper K_n (θ̄ − θ) − D_n θ̇ [N·m].

The damped pseudo-inverse and the velocity nullspace projector live in :mod:`kinodyn.linalg`.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..linalg import damped_pinv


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

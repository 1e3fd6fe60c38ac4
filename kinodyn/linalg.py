"""Shared small linear algebra: the Tikhonov-damped pseudo-inverse and the nullspace projector.

Used by the IK solver's reference path, the resolved-rate controller and the impedance
controller's nullspace torque, so the formula lives once.
"""

from __future__ import annotations

import numpy as np


def damped_pinv(J: np.ndarray, damping: float) -> np.ndarray:
    """J† = Jᵀ(JJᵀ + λI)⁻¹, the Tikhonov-regularised pseudo-inverse.

    Args:
        J: a (m, n) matrix with m <= n (a task Jacobian).
        damping: λ >= 0, in the squared units of J's rows (m² for a translational Jacobian).

    Returns:
        J†, shape (n, m).
    """
    m = J.shape[0]
    A = J @ J.T  # (m, m)
    A.flat[:: m + 1] += damping
    return np.linalg.solve(A, J).T  # A symmetric: (A⁻¹J)ᵀ = JᵀA⁻¹


def nullspace_projector(J: np.ndarray, J_pinv: np.ndarray) -> np.ndarray:
    """N = I − J†J, shape (n, n): maps joint motions to ones that (nearly) leave the task still.

    With λ = 0 and J of full row rank, J N = 0 exactly; with damping it is O(λ/σ²).
    """
    n = J.shape[1]
    N = -J_pinv @ J
    N.flat[:: n + 1] += 1.0
    return N

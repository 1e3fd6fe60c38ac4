"""Shared small linear algebra: the Tikhonov-damped pseudo-inverse and the nullspace projector.

Used by the IK solver's reference path, the resolved-rate controller and the impedance
controller's nullspace torque, so the formula lives once.
"""

from __future__ import annotations

import numpy as np

from .._numba_cache import jit


def symmetric_from_upper(M_upper: np.ndarray) -> np.ndarray:
    """The symmetric matrix whose upper triangle is ``M_upper``'s (Pinocchio's ``crba`` fills
    only that one), as a new array of the same memory order.

    Equal bit for bit to ``np.triu(M) + np.triu(M, 1).T`` — each entry is its upper-triangle
    value plus 0.0, which also turns −0.0 into +0.0 — in one compiled pass (~1 µs for 7 × 7,
    against 14 µs for the two ``triu`` and ~7 µs for NumPy's fancy-indexed mirror).
    """
    S = np.empty_like(M_upper)
    _mirror_upper_into(M_upper, S)
    return S


@jit
def _mirror_upper_into(M_upper: np.ndarray, S: np.ndarray) -> None:
    """S[i, j] = S[j, i] = M_upper[i, j] + 0.0 for i <= j."""
    n = M_upper.shape[0]
    for j in range(n):
        for i in range(j + 1):
            v = M_upper[i, j] + 0.0
            S[i, j] = v
            S[j, i] = v


@jit
def damped_pinv(J: np.ndarray, damping: float) -> np.ndarray:
    """J† = Jᵀ(JJᵀ + λI)⁻¹, the Tikhonov-regularised pseudo-inverse.

    Args:
        J: a (m, n) float64 matrix with m <= n (a task Jacobian).
        damping: λ >= 0, in the squared units of J's rows (m² for a translational Jacobian).

    Returns:
        J†, shape (n, m).
    """
    Jc = np.ascontiguousarray(J)
    out = np.empty((Jc.shape[1], Jc.shape[0]))
    damped_pinv_into(Jc, damping, out)
    return out


@jit
def nullspace_projector(J: np.ndarray, J_pinv: np.ndarray) -> np.ndarray:
    """N = I − J†J, shape (n, n): maps joint motions to ones that (nearly) leave the task still.

    With λ = 0 and J of full row rank, J N = 0 exactly; with damping it is O(λ/σ²).
    """
    n = J.shape[1]
    N = -J_pinv @ J
    for k in range(n):
        N[k, k] += 1.0
    return N


@jit
def cholesky_solve(A: np.ndarray, b: np.ndarray, m: int, out: np.ndarray) -> None:
    """Solve A x = b for the symmetric positive definite leading (m, m) block of A, into the
    first m entries of ``out`` (:func:`cholesky_into` and :func:`cholesky_solve_into`)."""
    L = np.zeros((m, m))
    cholesky_into(A[:m, :m], L)
    cholesky_solve_into(L, b[:m], out[:m])


@jit
def damped_pinv_into(J: np.ndarray, lam: float, out: np.ndarray) -> None:
    """out = Jᵀ(JJᵀ + λI)⁻¹ for J of shape (m <= 6, n): one Cholesky solve per column of Jᵀ."""
    m, n = J.shape
    A = np.empty((m, m))
    damped_gram(J, m, lam, A)
    b = np.empty(m)
    x = np.empty(m)
    for k in range(n):  # row k of Jᵀ A⁻¹ is (A⁻¹ J[:, k])ᵀ since A is symmetric
        for r in range(m):
            b[r] = J[r, k]
        cholesky_solve(A, b, m, x)
        for r in range(m):
            out[k, r] = x[r]


@jit
def damped_gram(J: np.ndarray, m: int, lam: float, A: np.ndarray) -> None:
    """A[:m, :m] = J[:m] J[:m]ᵀ + λI, the matrix the damped pseudo-inverse inverts."""
    n = J.shape[1]
    for r in range(m):
        for c in range(r + 1):
            s = 0.0
            for k in range(n):
                s += J[r, k] * J[c, k]
            A[r, c] = s
            A[c, r] = s
        A[r, r] += lam


@jit
def cholesky_into(A: np.ndarray, L: np.ndarray) -> None:
    """The lower Cholesky factor L of a symmetric positive definite A (n, n), into ``L``
    (only its lower triangle is written)."""
    n = A.shape[0]
    for i in range(n):
        for j in range(i + 1):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i == j:
                L[i, i] = np.sqrt(max(s, 1e-300))
            else:
                L[i, j] = s / L[j, j]


@jit
def cholesky_solve_into(L: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """Solve (L Lᵀ) x = b for the factor L of :func:`cholesky_into`, into ``out`` (n,)."""
    n = L.shape[0]
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * out[k]
        out[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = out[i]
        for k in range(i + 1, n):
            s -= L[k, i] * out[k]
        out[i] = s / L[i, i]

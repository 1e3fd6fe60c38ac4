"""Compiled (numba) kernels of the damped least-squares IK in :mod:`kinodyn.ik.solver`.

One target is solved by :func:`solve_one`: a descent from the start, then seeded restarts while
no descent has converged; :func:`solve_many` and :func:`solve_many_parallel` loop over targets
(the latter in threads). Every function works on preallocated float64 arrays, without Python
objects, so that an iteration costs well under a microsecond.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .._numba_cache import is_cached, jit
from ..model.chain import fk_jacobian
from ..model.linalg import cholesky_solve, damped_gram
from ..model.rotations import log3_into


@jit
def _wrap_to_limits(q, lo, hi):  # type: ignore[no-untyped-def]
    """Report angles in [−π, π] where that stays inside the limits (same pose either way)."""
    for k in range(q.shape[0]):
        w = (q[k] + np.pi) % (2.0 * np.pi) - np.pi
        if lo[k] <= w <= hi[k]:
            q[k] = w


@jit
def split_pose(X, p, R):  # type: ignore[no-untyped-def]
    """Copy a pose X (4, 4)'s translation into ``p`` (3,) and rotation block into ``R``
    (3, 3) when X is plainly valid: finite, its rotation block orthonormal to 5e-7 (half the
    solver's own tolerance, so that rounding never lets through what its check refuses) with
    a positive determinant; False (nothing decided) otherwise. The per-solve fast path of a
    pose target: the same check in NumPy costs ~30 µs, most of a typical solve."""
    for r in range(4):
        for c in range(4):
            if not np.isfinite(X[r, c]):
                return False
    for r in range(3):
        p[r] = X[r, 3]
        for c in range(3):
            R[r, c] = X[r, c]
    for r in range(3):
        for c in range(3):
            s = R[r, 0] * R[c, 0] + R[r, 1] * R[c, 1] + R[r, 2] * R[c, 2]
            if abs(s - (1.0 if r == c else 0.0)) > 5e-7:
                return False
    det = (
        R[0, 0] * (R[1, 1] * R[2, 2] - R[1, 2] * R[2, 1])
        - R[0, 1] * (R[1, 0] * R[2, 2] - R[1, 2] * R[2, 0])
        + R[0, 2] * (R[1, 0] * R[2, 1] - R[1, 1] * R[2, 0])
    )
    return det > 0.0


@jit
def _residual(p_d, R_d, X, is_pose, w, e, rot_err):  # type: ignore[no-untyped-def]
    """Task error e (3 or 6,) and (position error [m], orientation error [rad])."""
    for r in range(3):
        e[r] = p_d[r] - X[r, 3]
    pos = np.sqrt(e[0] ** 2 + e[1] ** 2 + e[2] ** 2)
    if not is_pose:
        return pos, 0.0
    Rerr = np.empty((3, 3))
    for r in range(3):
        for c in range(3):
            Rerr[r, c] = R_d[r, 0] * X[c, 0] + R_d[r, 1] * X[c, 1] + R_d[r, 2] * X[c, 2]
    log3_into(Rerr, rot_err)
    for r in range(3):
        e[3 + r] = w * rot_err[r]
    return pos, np.sqrt(rot_err[0] ** 2 + rot_err[1] ** 2 + rot_err[2] ** 2)


@jit
def _evaluate(q, p_d, R_d, is_pose, w, placements, axes, tip, X, J, e, rot):  # type: ignore[no-untyped-def]
    """FK, Jacobian (orientation rows weighted) and residual at q; returns (cost, pos, rot)."""
    fk_jacobian(q, placements, axes, tip, X, J)
    pos, rerr = _residual(p_d, R_d, X, is_pose, w, e, rot)
    if is_pose:
        for r in range(3, 6):
            for c in range(q.shape[0]):
                J[r, c] *= w
        return pos + w * rerr, pos, rerr
    return pos, pos, 0.0


@jit
def _descend(p_d, R_d, q, lo, hi, rest, prm, placements, axes, tip, q_best):  # type: ignore[no-untyped-def]
    """One damped least-squares descent from ``q``; the best iterate is written to ``q_best``.

    Each step Δθ is tried at α; a step that does not lower the error is halved (backtracking),
    so the error decreases monotonically and an unreachable goal settles at a local minimum of
    the distance instead of bouncing between joint limits. Returns (position error [m],
    orientation error [rad], iterations, converged).
    """
    alpha, eps, eps_rot, lam = prm[0], prm[1], prm[2], prm[3]
    max_it, k_null, stall_it, stall_ratio = int(prm[4]), prm[5], int(prm[6]), prm[7]
    w, is_pose = prm[8], prm[9] > 0.5
    n = q.shape[0]
    m = 6 if is_pose else 3
    X, Xt = np.empty((4, 4)), np.empty((4, 4))
    J, Jt = np.empty((6, n)), np.empty((6, n))
    e, et = np.zeros(6), np.zeros(6)
    rot = np.zeros(3)
    A = np.zeros((6, 6))
    y = np.zeros(6)
    dq = np.zeros(n)
    v = np.zeros(n)
    Jv = np.zeros(6)
    z = np.zeros(6)
    qt = np.empty(n)
    cost, pos, rerr = _evaluate(q, p_d, R_d, is_pose, w, placements, axes, tip, X, J, e, rot)
    ref_cost, ref_it = cost, 0
    it = 0
    converged = False
    # With a posture term, a converged iterate is kept and the descent goes on: the posture
    # steps may leave the ε-ball by up to 100 ε (the next Gauss-Newton step brings the hand
    # back), and it stops once ‖θ − θ̄‖ improves by less than 0.1 % between converged iterates.
    polish = k_null > 0.0
    have_conv = False
    q_conv = np.empty(n)
    pos_conv, rot_conv, posture_prev = 0.0, 0.0, np.inf
    while True:
        if pos <= eps and (not is_pose or rerr <= eps_rot):
            if not polish:
                converged = True
                break
            posture = 0.0
            for k in range(n):
                posture += (rest[k] - q[k]) ** 2
            posture = np.sqrt(posture)
            if have_conv and posture > posture_prev * (1.0 - 1e-3):
                break
            have_conv = True
            q_conv[:] = q
            pos_conv, rot_conv, posture_prev = pos, rerr, posture
        if it >= max_it:
            break
        if it - ref_it >= stall_it:  # stalled: too little progress over the window
            if cost > ref_cost * (1.0 - stall_ratio):
                if k_null == 0.0 or have_conv:
                    break
                # The damped projector leaks O(λ/σ²) of the posture pull into the task, which
                # can hold the error just above ε: finish this descent without the pull.
                k_null = 0.0
            ref_cost, ref_it = cost, it
        # Joints at a limit whose descent direction (Jᵀe) points outward are frozen for this
        # step (their Jacobian columns zeroed): the step then moves the free joints only.
        for k in range(n):
            g = 0.0
            for r in range(m):
                g += J[r, k] * e[r]
            if (q[k] <= lo[k] and g < 0.0) or (q[k] >= hi[k] and g > 0.0):
                for r in range(m):
                    J[r, k] = 0.0
        # A = J Jᵀ + λ I ;  Δθ = Jᵀ A⁻¹ e
        damped_gram(J, m, lam, A)
        cholesky_solve(A, e, m, y)
        for k in range(n):
            s = 0.0
            for r in range(m):
                s += J[r, k] * y[r]
            dq[k] = s
        if k_null > 0.0:
            # (I − J†J) v with v = k (θ̄ − θ):  v − Jᵀ A⁻¹ (J v)
            for k in range(n):
                v[k] = k_null * (rest[k] - q[k])
            for r in range(m):
                s = 0.0
                for k in range(n):
                    s += J[r, k] * v[k]
                Jv[r] = s
            cholesky_solve(A, Jv, m, z)
            for k in range(n):
                s = 0.0
                for r in range(m):
                    s += J[r, k] * z[r]
                dq[k] += v[k] - s
        step = alpha
        accepted = False
        for attempt in range(24):
            if attempt == 12:  # the Gauss-Newton step does not descend: try the gradient Jᵀe
                gg, jg = 0.0, 0.0
                for k in range(n):
                    s = 0.0
                    for r in range(m):
                        s += J[r, k] * e[r]
                    dq[k] = s
                    gg += s * s
                for r in range(m):
                    s = 0.0
                    for k in range(n):
                        s += J[r, k] * dq[k]
                    jg += s * s
                step = gg / jg if jg > 0.0 else 0.0  # exact line minimum of the linear model
            for k in range(n):
                qt[k] = min(hi[k], max(lo[k], q[k] + step * dq[k]))
            ct, pt, rt = _evaluate(qt, p_d, R_d, is_pose, w, placements, axes, tip, Xt, Jt, et, rot)
            if (
                ct < cost
                or (pt <= eps and (not is_pose or rt <= eps_rot))
                or (have_conv and pt <= 100.0 * eps and (not is_pose or rt <= 100.0 * eps_rot))
            ):
                accepted = True
                break
            step *= 0.5
        it += 1
        if not accepted:
            break  # no descent direction left: a (local) minimum
        q[:] = qt
        X[:, :] = Xt
        J[:, :] = Jt
        e[:] = et
        cost, pos, rerr = ct, pt, rt
    if have_conv:
        q_best[:] = q_conv
        return pos_conv, rot_conv, it, True
    q_best[:] = q
    return pos, rerr, it, converged


@jit
def solve_one(p_d, R_d, q0, starts, lo, hi, rest, prm, placements, axes, tip, q_out, stats):  # type: ignore[no-untyped-def]
    n = q0.shape[0]
    q = q0.copy()
    q_try = np.empty(n)
    pos, rerr, iters, conv = _descend(p_d, R_d, q, lo, hi, rest, prm, placements, axes, tip, q_out)
    w = prm[8]
    best = pos + w * rerr
    total, used = iters, 0
    for r in range(starts.shape[0]):
        if conv:
            break
        used += 1
        q[:] = starts[r]
        p2, r2, it2, c2 = _descend(p_d, R_d, q, lo, hi, rest, prm, placements, axes, tip, q_try)
        total += it2
        if c2 or p2 + w * r2 < best:
            best, pos, rerr, conv = p2 + w * r2, p2, r2, c2
            q_out[:] = q_try
    _wrap_to_limits(q_out, lo, hi)
    stats[0], stats[1], stats[2] = pos, rerr, total
    stats[3], stats[4] = 1.0 if conv else 0.0, used


@jit
def solve_many(P, R, Q0, starts, lo, hi, rest, prm, placements, axes, tip, Q_out, S):  # type: ignore[no-untyped-def]
    for i in range(P.shape[0]):
        solve_one(
            P[i], R[i], Q0[i], starts, lo, hi, rest, prm, placements, axes, tip, Q_out[i], S[i]
        )


@jit(parallel=True)
def solve_many_parallel(P, R, Q0, starts, lo, hi, rest, prm, placements, axes, tip, Q_out, S):  # type: ignore[no-untyped-def]
    for i in nb.prange(P.shape[0]):
        solve_one(
            P[i], R[i], Q0[i], starts, lo, hi, rest, prm, placements, axes, tip, Q_out[i], S[i]
        )


def kernels_cached() -> bool:
    """Whether numba's on-disk cache holds this module's compiled kernels (else the first solve
    compiles them, ~20 s of CPU)."""
    return is_cached(solve_one)

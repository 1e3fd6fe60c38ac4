"""Orientations: unit quaternions (x, y, z, w), rotation matrices, the SO(3) log and exp maps,
and the geodesic between two orientations.

Conventions (as in docs/conventions.md): a quaternion is stored **xyzw** (Pinocchio's,
Eigen's and ROS's order) and is unit; R_WE maps hand-frame coordinates to world coordinates;
a rotation vector r = θ·u [rad] is the axis u times the angle θ ∈ [0, π], so R = exp([r]×).
Every function takes one item or a stack (leading axes) and is vectorised over the stack.
"""

from __future__ import annotations

import numpy as np

from .._numba_cache import jit
from ..errors import InvalidInputError

#: How far from 1 a quaternion's norm may be in an input file before it is refused (it is
#: normalised otherwise; 1e-3 leaves room for 4-digit values written by hand).
QUATERNION_NORM_TOLERANCE = 1e-3


def skew(v: np.ndarray) -> np.ndarray:
    """[v]×, the matrix of the cross product v × ·, shape (..., 3, 3)."""
    v = np.asarray(v, dtype=np.float64)
    S = np.zeros(v.shape[:-1] + (3, 3))
    S[..., 0, 1], S[..., 0, 2] = -v[..., 2], v[..., 1]
    S[..., 1, 0], S[..., 1, 2] = v[..., 2], -v[..., 0]
    S[..., 2, 0], S[..., 2, 1] = -v[..., 1], v[..., 0]
    return S


def normalize_quaternion(q: np.ndarray, name: str = "quaternion") -> np.ndarray:
    """``q`` (..., 4) xyzw scaled to unit norm.

    Raises:
        InvalidInputError: a norm differs from 1 by more than :data:`QUATERNION_NORM_TOLERANCE`
            (a typo, or a different convention such as Euler angles), or a value is not finite.
    """
    q = np.asarray(q, dtype=np.float64)
    if q.shape[-1:] != (4,) or not np.all(np.isfinite(q)):
        raise InvalidInputError(
            f"{name}: expected finite (x, y, z, w) values, received {q!r}"[:200]
        )
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    bad = np.abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE
    if np.any(bad):
        worst = float(norm[bad].flat[0])
        raise InvalidInputError(
            f"{name}: a unit quaternion (x, y, z, w) is expected; one has norm {worst:.4g}"
        )
    return q / norm


def quaternion_to_matrix(q: np.ndarray) -> np.ndarray:
    """R from unit quaternions (..., 4) xyzw, shape (..., 3, 3)."""
    q = np.asarray(q, dtype=np.float64)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - z * w)
    R[..., 0, 2] = 2 * (x * z + y * w)
    R[..., 1, 0] = 2 * (x * y + z * w)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - x * w)
    R[..., 2, 0] = 2 * (x * z - y * w)
    R[..., 2, 1] = 2 * (y * z + x * w)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def matrix_to_quaternion(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) xyzw with w ≥ 0 from rotation matrices (..., 3, 3).

    Uses the largest of the four candidate pivots (Shepperd's method), so it is accurate for
    every rotation, including half turns.
    """
    R = np.asarray(R, dtype=np.float64)
    m00, m11, m22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    trace = m00 + m11 + m22
    pivots = np.stack([trace, m00, m11, m22], axis=-1)
    k = np.argmax(pivots, axis=-1)
    # k == 0: w is largest
    s0 = np.sqrt(np.maximum(1.0 + trace, 1e-300)) * 2.0
    c0 = np.stack(
        [
            (R[..., 2, 1] - R[..., 1, 2]) / s0,
            (R[..., 0, 2] - R[..., 2, 0]) / s0,
            (R[..., 1, 0] - R[..., 0, 1]) / s0,
            0.25 * s0,
        ],
        axis=-1,
    )
    s1 = np.sqrt(np.maximum(1.0 + m00 - m11 - m22, 1e-300)) * 2.0
    c1 = np.stack(
        [
            0.25 * s1,
            (R[..., 0, 1] + R[..., 1, 0]) / s1,
            (R[..., 0, 2] + R[..., 2, 0]) / s1,
            (R[..., 2, 1] - R[..., 1, 2]) / s1,
        ],
        axis=-1,
    )
    s2 = np.sqrt(np.maximum(1.0 + m11 - m00 - m22, 1e-300)) * 2.0
    c2 = np.stack(
        [
            (R[..., 0, 1] + R[..., 1, 0]) / s2,
            0.25 * s2,
            (R[..., 1, 2] + R[..., 2, 1]) / s2,
            (R[..., 0, 2] - R[..., 2, 0]) / s2,
        ],
        axis=-1,
    )
    s3 = np.sqrt(np.maximum(1.0 + m22 - m00 - m11, 1e-300)) * 2.0
    c3 = np.stack(
        [
            (R[..., 0, 2] + R[..., 2, 0]) / s3,
            (R[..., 1, 2] + R[..., 2, 1]) / s3,
            0.25 * s3,
            (R[..., 1, 0] - R[..., 0, 1]) / s3,
        ],
        axis=-1,
    )
    kk = k[..., None]
    q = np.where(kk == 0, c0, np.where(kk == 1, c1, np.where(kk == 2, c2, c3)))
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., 3:4] < 0.0, -q, q)


def exp_so3(r: np.ndarray) -> np.ndarray:
    """R = exp([r]×) for rotation vectors r [rad] (..., 3), shape (..., 3, 3) (Rodrigues)."""
    r = np.asarray(r, dtype=np.float64)
    theta = np.linalg.norm(r, axis=-1)[..., None, None]
    K = skew(r)
    small = theta < 1e-8
    safe = np.where(small, 1.0, theta)
    a = np.where(small, 1.0 - theta**2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    return np.eye(3) + a * K + b * (K @ K)


def log_so3(R: np.ndarray) -> np.ndarray:
    """The rotation vector r = θ·u [rad], θ ∈ [0, π], of rotation matrices (..., 3, 3).

    Computed through the quaternion (r = 2·atan2(‖v‖, w)·v/‖v‖ with w ≥ 0), which is accurate
    near 0 and near π alike.
    """
    q = matrix_to_quaternion(R)
    v, w = q[..., :3], q[..., 3]
    s = np.linalg.norm(v, axis=-1)
    theta = 2.0 * np.arctan2(s, w)
    small = s < 1e-12
    scale = np.where(small, 2.0, theta / np.where(small, 1.0, s))  # θ/sin(θ/2) → 2 as θ → 0
    return v * scale[..., None]


def rotation_angle(R_a: np.ndarray, R_b: np.ndarray) -> np.ndarray:
    """The angle [rad] of the rotation that takes R_a to R_b, ‖log(R_aᵀ R_b)‖, shape (...)."""
    return np.linalg.norm(log_so3(np.swapaxes(R_a, -1, -2) @ R_b), axis=-1)


def orientation_error_world(R: np.ndarray, R_d: np.ndarray) -> np.ndarray:
    """e_o = log(R R_dᵀ) [rad], world axes: the rotation vector that takes the desired
    orientation to the actual one (zero at the goal; for a small rotation δ about the world
    axis u applied to R_d, e_o ≈ δ·u). Shape (..., 3)."""
    return log_so3(R @ np.swapaxes(R_d, -1, -2))


def geodesic(R_start: np.ndarray, R_goal: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Orientations on the shortest rotation from R_start to R_goal at fractions ``s``:
    R(s) = exp(s·[r]×) R_start with r = log(R_goal R_startᵀ) (world axes), shape (len(s), 3, 3).

    For every s the angular velocity is ω_W = ṡ·r and the angular acceleration ω̇_W = s̈·r:
    the rotation axis is fixed in the world, which is what a quintic s(t) then times.
    """
    r = log_so3(np.asarray(R_goal) @ np.swapaxes(np.asarray(R_start), -1, -2))
    return exp_so3(np.asarray(s, dtype=np.float64)[..., None] * r) @ R_start


# ---------------------------------------------------------------- compiled, one item at a time
@jit
def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b of two 3-vectors, as a new (3,) array (numba's general ``np.cross`` takes seconds
    to compile; this is the three-term formula)."""
    out = np.empty(3)
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out


@jit
def log3(R: np.ndarray) -> np.ndarray:
    """The rotation vector θ·u [rad] of one rotation matrix R (3, 3), as a new (3,) array
    (:func:`log3_into`)."""
    out = np.empty(3)
    log3_into(R, out)
    return out


@jit
def log3_into(R: np.ndarray, out: np.ndarray) -> None:
    """Rotation vector (axis·angle) [rad] of the rotation matrix R, written to ``out`` (3,):
    :func:`log_so3` for one matrix, compiled (for the IK kernels and the compiled loop)."""
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    c = min(1.0, max(-1.0, c))
    theta = np.arccos(c)
    w0, w1, w2 = R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]
    if theta < 1e-6:
        f = 0.5 + theta * theta / 12.0
    elif theta < np.pi - 1e-4:
        f = 0.5 * theta / np.sin(theta)
    else:  # near π: axis from the diagonal
        k = 0
        if R[1, 1] > R[k, k]:
            k = 1
        if R[2, 2] > R[k, k]:
            k = 2
        a = np.zeros(3)
        a[k] = np.sqrt(max(0.0, (R[k, k] - c) / (1.0 - c)))
        for j in range(3):
            if j != k:
                a[j] = (R[k, j] + R[j, k]) / (2.0 * a[k] * (1.0 - c))
        nrm = np.sqrt(a[0] ** 2 + a[1] ** 2 + a[2] ** 2)
        sgn = 1.0 if (a[0] * w0 + a[1] * w1 + a[2] * w2) >= 0 else -1.0
        for j in range(3):
            out[j] = sgn * theta * a[j] / nrm
        return
    out[0], out[1], out[2] = f * w0, f * w1, f * w2


@jit
def matrix_to_quaternion_into(R: np.ndarray, out: np.ndarray) -> None:
    """:func:`matrix_to_quaternion` for one matrix (xyzw, w ≥ 0), compiled, into ``out`` (4,)."""
    m00, m11, m22 = R[0, 0], R[1, 1], R[2, 2]
    trace = m00 + m11 + m22
    if trace >= m00 and trace >= m11 and trace >= m22:
        s = np.sqrt(max(1.0 + trace, 1e-300)) * 2.0
        x, y, z, w = (
            (R[2, 1] - R[1, 2]) / s,
            (R[0, 2] - R[2, 0]) / s,
            (R[1, 0] - R[0, 1]) / s,
            0.25 * s,
        )
    elif m00 >= m11 and m00 >= m22:
        s = np.sqrt(max(1.0 + m00 - m11 - m22, 1e-300)) * 2.0
        x, y, z, w = (
            0.25 * s,
            (R[0, 1] + R[1, 0]) / s,
            (R[0, 2] + R[2, 0]) / s,
            (R[2, 1] - R[1, 2]) / s,
        )
    elif m11 >= m22:
        s = np.sqrt(max(1.0 + m11 - m00 - m22, 1e-300)) * 2.0
        x, y, z, w = (
            (R[0, 1] + R[1, 0]) / s,
            0.25 * s,
            (R[1, 2] + R[2, 1]) / s,
            (R[0, 2] - R[2, 0]) / s,
        )
    else:
        s = np.sqrt(max(1.0 + m22 - m00 - m11, 1e-300)) * 2.0
        x, y, z, w = (
            (R[0, 2] + R[2, 0]) / s,
            (R[1, 2] + R[2, 1]) / s,
            0.25 * s,
            (R[1, 0] - R[0, 1]) / s,
        )
    n = np.sqrt(x * x + y * y + z * z + w * w)
    sign = -1.0 if w < 0.0 else 1.0
    out[0], out[1], out[2], out[3] = sign * x / n, sign * y / n, sign * z / n, sign * w / n

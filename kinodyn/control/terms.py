"""Terms that several laws compose, written once (compiled; the laws call them):

- :func:`projected_posture`: a joint torque τ₀ projected so that, to first order, it exerts no
  force at the hand: (I − Jᵀ J^{T#}) τ₀ with J^{T#} = J†ᵀ, J† the damped pseudo-inverse
  (:func:`~kinodyn.model.linalg.damped_pinv`).
- :func:`orientation_error`: e_o [rad], world axes, the rotation vector of R R_dᵀ or the
  vector part of the error quaternion.
- :func:`critical_damping`: D = 2ζ K^½ from a stiffness (computed once, when gains are packed).
"""

from __future__ import annotations

import numpy as np

from .._numba_cache import jit
from ..model.linalg import damped_pinv
from ..model.rotations import cross3, log3, matrix_to_quaternion_into


@jit
def projected_posture(J: np.ndarray, tau0: np.ndarray, pinv_damping: float) -> np.ndarray:
    """(I − Jᵀ J^{T#}) τ₀ [N·m], shape (n,), for a task Jacobian J of shape (m, n).

    ``pinv_damping`` is λ of the damped pseudo-inverse, in the squared units of J's rows.
    """
    J_pinv = damped_pinv(J, pinv_damping)  # (n, m); J^{T#} = J†ᵀ
    return tau0 - J.T @ (J_pinv.T @ tau0)


#: How a full-pose controller measures the orientation error e_o [rad], world axes:
#: ``"log"``: the rotation vector log(R R_dᵀ) = θ·u (the angle-axis error franka_ros's example
#: used before release 0.7.0, and its dual-arm example still does); ``"quaternion"``: the vector
#: part of the error quaternion, −R (q⁻¹ ⊗ q_d).xyz, as franka_ros's
#: ``cartesian_impedance_example_controller`` computes it in every release since 0.7.0
#: (sin(θ/2)·u: half the rotation vector for small angles).
ORIENTATION_ERRORS = ("log", "quaternion")


@jit
def orientation_error(R: np.ndarray, R_d: np.ndarray, quaternion: bool) -> np.ndarray:
    """e_o [rad], world axes, (3,): zero at R = R_d; for R = exp([δu]×) R_d with small δ,
    e_o ≈ δ/2·u (``quaternion``) or δ·u (the rotation vector). See :data:`ORIENTATION_ERRORS`."""
    if not quaternion:
        return log3(R @ R_d.T)
    q = np.empty(4)  # xyzw
    q_d = np.empty(4)
    matrix_to_quaternion_into(R, q)
    matrix_to_quaternion_into(R_d, q_d)
    if q_d[0] * q[0] + q_d[1] * q[1] + q_d[2] * q[2] + q_d[3] * q[3] < 0.0:
        q = -q
    v, w, v_d, w_d = q[:3], q[3], q_d[:3], q_d[3]
    # the vector part of q⁻¹ ⊗ q_d (the rotation from the actual to the desired orientation,
    # hand axes), with q⁻¹ = (−v, w); then in world axes, with the sign of an error
    err = w * v_d - w_d * v - cross3(v, v_d)
    return -(R @ err)


def critical_damping(stiffness: np.ndarray, ratio: float) -> np.ndarray:
    """D = 2ζ·K^½ for a symmetric PSD stiffness matrix K (franka_ros's and robosuite's "damping
    ratio": with a unit mass, ζ = 1 is critically damped)."""
    w, V = np.linalg.eigh(stiffness)
    return 2.0 * ratio * (V * np.sqrt(np.clip(w, 0.0, None))) @ V.T  # type: ignore[no-any-return]

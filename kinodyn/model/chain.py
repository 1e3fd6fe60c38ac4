"""A compiled copy of the arm's kinematic chain, for inner loops that call FK thousands of times.

Pinocchio is the reference model; this module reads the joint placements and axes *from* the
Pinocchio model once and evaluates forward kinematics and the LOCAL_WORLD_ALIGNED Jacobian in
numba-compiled code, so that an IK solve (tens of iterations) runs without Python overhead per
iteration and a batch of solves runs in parallel threads. ``tests/test_kinematic_chain.py``
checks it against Pinocchio at random configurations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._numba_cache import jit
from ..errors import BackendError
from .robot import RobotModel


@dataclass(frozen=True)
class KinematicChain:
    """A serial chain of revolute joints ending at one frame.

    Attributes:
        placements: X_{parent joint, joint i} at q = 0, shape (n, 4, 4).
        axes: joint axes in their own joint frame (unit), shape (n, 3).
        tip: X_{last joint, tip frame}, shape (4, 4).
        masses: mass of the body each joint moves (links fixed to it included) [kg], (n,).
        coms: that body's centre of mass in its joint frame [m], (n, 3).
        inertias: its rotational inertia about that centre, joint-frame axes [kg·m²],
            (n, 3, 3).
        gravity: the model's gravitational acceleration, world axes [m/s²], (3,).
    """

    placements: np.ndarray
    axes: np.ndarray
    tip: np.ndarray
    masses: np.ndarray
    coms: np.ndarray
    inertias: np.ndarray
    gravity: np.ndarray

    @classmethod
    def from_model(cls, robot: RobotModel, frame: str | None = None) -> KinematicChain:
        """Extract the chain from the root to ``frame`` (the end-effector frame by default).

        Raises:
            BackendError: a joint is not revolute, or the arm is not a serial chain.
        """
        model = robot.model
        placements, axes, masses, coms, inertias = [], [], [], [], []
        for i in range(1, model.njoints):
            if model.parents[i] != i - 1:
                raise BackendError(
                    "the compiled chain needs a serial arm (joint i's parent is i-1)"
                )
            kind = model.joints[i].shortname()
            fixed = {
                "JointModelRX": (1, 0, 0),
                "JointModelRY": (0, 1, 0),
                "JointModelRZ": (0, 0, 1),
            }
            if kind in fixed:
                axis = np.array(fixed[kind], dtype=float)
            elif kind == "JointModelRevoluteUnaligned":
                axis = np.array(model.joints[i].extract().axis, dtype=float)
            else:
                raise BackendError(
                    f"joint {model.names[i]} is {kind}; only revolute joints are supported"
                )
            placements.append(model.jointPlacements[i].homogeneous)
            axes.append(axis / np.linalg.norm(axis))
            masses.append(model.inertias[i].mass)
            coms.append(np.array(model.inertias[i].lever))
            inertias.append(np.array(model.inertias[i].inertia))
        f = model.frames[robot.frame_id(frame)]
        parent = getattr(f, "parentJoint", None)
        if parent is None:  # Pinocchio 2
            parent = f.parent
        if parent != model.njoints - 1:
            raise BackendError(f"frame {f.name} is not attached to the last joint of the chain")
        return cls(
            placements=np.ascontiguousarray(placements, dtype=np.float64),
            axes=np.ascontiguousarray(axes, dtype=np.float64),
            tip=np.ascontiguousarray(f.placement.homogeneous, dtype=np.float64),
            masses=np.ascontiguousarray(masses, dtype=np.float64),
            coms=np.ascontiguousarray(coms, dtype=np.float64),
            inertias=np.ascontiguousarray(inertias, dtype=np.float64),
            gravity=np.array(model.gravity.linear, dtype=np.float64),
        )

    def pose_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(X_WF (4, 4), J_WF_W (6, n)) at ``q`` (unchecked; for tests and batch use)."""
        X = np.empty((4, 4))
        J = np.empty((6, len(self.axes)))
        fk_jacobian(np.asarray(q, dtype=np.float64), self.placements, self.axes, self.tip, X, J)
        return X, J

    @property
    def dynamics(self) -> tuple[np.ndarray, ...]:
        """(placements, axes, tip, masses, coms, inertias, gravity): what the compiled dynamics
        (:func:`rnea`, :func:`mass_matrix`, :func:`tip_bias_acceleration`) take, as one tuple."""
        return (
            self.placements, self.axes, self.tip, self.masses, self.coms, self.inertias,
            self.gravity,
        )  # fmt: skip

    def inverse_dynamics(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """τ = M(q)q̈ + C(q, q̇)q̇ + G(q) [N·m], (n,) (unchecked; for tests)."""
        out = np.empty(len(self.axes))
        f = np.asarray
        rnea(f(q, float), f(dq, float), f(ddq, float), self.dynamics, self.gravity, out)
        return out

    def gravity_torque(self, q: np.ndarray) -> np.ndarray:
        """G(q) [N·m], (n,) (unchecked; for tests)."""
        out = np.empty(len(self.axes))
        gravity_torque(
            np.asarray(q, dtype=np.float64),
            self.placements,
            self.axes,
            self.masses,
            self.coms,
            self.gravity,
            out,
        )
        return out


@jit
def _advance(
    i: int,
    q_i: float,
    placements: np.ndarray,
    axes: np.ndarray,
    R: np.ndarray,
    p: np.ndarray,
    z: np.ndarray,
    o: np.ndarray,
    Rn: np.ndarray,
) -> None:
    """One joint outward: (R, p), the pose of joint frame i−1 in world, becomes joint i's at
    q_i; writes joint i's world axis z[i] and origin o[i]. ``Rn`` is scratch (3, 3)."""
    M = placements[i]
    # pose of joint frame i at q_i = 0:  (R, p) * M
    for r in range(3):
        pr = p[r]
        for c in range(3):
            pr += R[r, c] * M[c, 3]
        o[i, r] = pr
        for c in range(3):
            Rn[r, c] = R[r, 0] * M[0, c] + R[r, 1] * M[1, c] + R[r, 2] * M[2, c]
    # rotate about the joint axis by q_i (Rodrigues), axis fixed in joint frame
    a0, a1, a2 = axes[i, 0], axes[i, 1], axes[i, 2]
    s, cth = np.sin(q_i), np.cos(q_i)
    v = 1.0 - cth
    Rq00 = cth + a0 * a0 * v
    Rq01 = a0 * a1 * v - a2 * s
    Rq02 = a0 * a2 * v + a1 * s
    Rq10 = a1 * a0 * v + a2 * s
    Rq11 = cth + a1 * a1 * v
    Rq12 = a1 * a2 * v - a0 * s
    Rq20 = a2 * a0 * v - a1 * s
    Rq21 = a2 * a1 * v + a0 * s
    Rq22 = cth + a2 * a2 * v
    for r in range(3):
        z[i, r] = Rn[r, 0] * a0 + Rn[r, 1] * a1 + Rn[r, 2] * a2
        x0, x1, x2 = Rn[r, 0], Rn[r, 1], Rn[r, 2]
        R[r, 0] = x0 * Rq00 + x1 * Rq10 + x2 * Rq20
        R[r, 1] = x0 * Rq01 + x1 * Rq11 + x2 * Rq21
        R[r, 2] = x0 * Rq02 + x1 * Rq12 + x2 * Rq22
        p[r] = o[i, r]


@jit
def fk_jacobian(
    q: np.ndarray,
    placements: np.ndarray,
    axes: np.ndarray,
    tip: np.ndarray,
    X_out: np.ndarray,
    J_out: np.ndarray,
) -> None:
    """Write X_WF (4, 4) and J_WF_W (6, n) (linear rows first, world axes) for joints ``q``."""
    n = q.shape[0]
    R = np.eye(3)
    p = np.zeros(3)
    z = np.empty((n, 3))
    o = np.empty((n, 3))
    Rn = np.empty((3, 3))
    for i in range(n):
        _advance(i, q[i], placements, axes, R, p, z, o, Rn)
    for r in range(3):
        pr = p[r]
        for c in range(3):
            pr += R[r, c] * tip[c, 3]
        X_out[r, 3] = pr
        for c in range(3):
            X_out[r, c] = R[r, 0] * tip[0, c] + R[r, 1] * tip[1, c] + R[r, 2] * tip[2, c]
    X_out[3, 0] = 0.0
    X_out[3, 1] = 0.0
    X_out[3, 2] = 0.0
    X_out[3, 3] = 1.0
    for i in range(n):
        d0 = X_out[0, 3] - o[i, 0]
        d1 = X_out[1, 3] - o[i, 1]
        d2 = X_out[2, 3] - o[i, 2]
        J_out[0, i] = z[i, 1] * d2 - z[i, 2] * d1
        J_out[1, i] = z[i, 2] * d0 - z[i, 0] * d2
        J_out[2, i] = z[i, 0] * d1 - z[i, 1] * d0
        J_out[3, i] = z[i, 0]
        J_out[4, i] = z[i, 1]
        J_out[5, i] = z[i, 2]


@jit
def gravity_torque(
    q: np.ndarray,
    placements: np.ndarray,
    axes: np.ndarray,
    masses: np.ndarray,
    coms: np.ndarray,
    g_W: np.ndarray,
    out: np.ndarray,
) -> None:
    """Write G(q) [N·m], (n,): the joint torques that hold the chain still against gravity.

    G_i = z_iᵀ ((Σ_{j≥i} m_j p_Wc_j − o_i Σ_{j≥i} m_j) × (−g_W)), with z_i, o_i joint i's axis
    and origin and p_Wc_j body j's centre of mass, all in world axes; the same quantity as
    Pinocchio's RNEA(q, 0, 0) (``tests/test_kinematic_chain.py`` compares them).
    """
    n = q.shape[0]
    R = np.eye(3)
    p = np.zeros(3)
    z = np.empty((n, 3))
    o = np.empty((n, 3))
    mc = np.empty((n, 3))  # m_j p_Wc_j
    Rn = np.empty((3, 3))
    for i in range(n):
        _advance(i, q[i], placements, axes, R, p, z, o, Rn)
        for r in range(3):
            c_r = p[r] + R[r, 0] * coms[i, 0] + R[r, 1] * coms[i, 1] + R[r, 2] * coms[i, 2]
            mc[i, r] = masses[i] * c_r
    s0 = s1 = s2 = 0.0
    m = 0.0
    for i in range(n - 1, -1, -1):
        s0 += mc[i, 0]
        s1 += mc[i, 1]
        s2 += mc[i, 2]
        m += masses[i]
        d0 = s0 - m * o[i, 0]
        d1 = s1 - m * o[i, 1]
        d2 = s2 - m * o[i, 2]
        # (d × (−g)) · z
        f0 = -(d1 * g_W[2] - d2 * g_W[1])
        f1 = -(d2 * g_W[0] - d0 * g_W[2])
        f2 = -(d0 * g_W[1] - d1 * g_W[0])
        out[i] = f0 * z[i, 0] + f1 * z[i, 1] + f2 * z[i, 2]


@jit
def _cross(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@jit
def _rotated_inertia(R: np.ndarray, I_B: np.ndarray, out: np.ndarray) -> None:
    """out = R I_B Rᵀ: an inertia [kg·m²] given in a body's axes, in world axes (3, 3)."""
    for r in range(3):
        for k in range(3):
            s = 0.0
            for u in range(3):
                s += R[r, u] * (I_B[u, 0] * R[k, 0] + I_B[u, 1] * R[k, 1] + I_B[u, 2] * R[k, 2])
            out[r, k] = s


@jit
def _motion(q, dq, ddq, dynamics, g_W):  # type: ignore[no-untyped-def]
    """The outward pass, world axes: (z, o, Rs, w, dw, a), each (n, 3) ((n, 3, 3) for Rs):
    joint i's axis z[i], origin o[i], orientation Rs[i], angular velocity w[i] and acceleration
    dw[i] of its body, and the (classical) linear acceleration a[i] of its origin, with the
    base accelerating at −g_W (gravity's effect)."""
    placements, axes = dynamics[0], dynamics[1]
    n = q.shape[0]
    z = np.empty((n, 3))
    o = np.empty((n, 3))
    Rs = np.empty((n, 3, 3))
    w = np.empty((n, 3))
    dw = np.empty((n, 3))
    a = np.empty((n, 3))
    R = np.eye(3)
    p = np.zeros(3)
    Rn = np.empty((3, 3))
    w_prev = np.zeros(3)
    dw_prev = np.zeros(3)
    a_prev = np.empty(3)
    o_prev = np.zeros(3)
    t1 = np.empty(3)
    t2 = np.empty(3)
    d = np.empty(3)
    for r in range(3):
        a_prev[r] = -g_W[r]
    for i in range(n):
        _advance(i, q[i], placements, axes, R, p, z, o, Rn)
        Rs[i] = R
        for r in range(3):
            d[r] = o[i, r] - o_prev[r]
        _cross(w_prev, d, t1)
        _cross(w_prev, t1, t2)
        _cross(dw_prev, d, t1)
        for r in range(3):
            a[i, r] = a_prev[r] + t1[r] + t2[r]
        _cross(w_prev, z[i], t1)
        for r in range(3):
            w[i, r] = w_prev[r] + z[i, r] * dq[i]
            dw[i, r] = dw_prev[r] + z[i, r] * ddq[i] + t1[r] * dq[i]
            w_prev[r], dw_prev[r], a_prev[r], o_prev[r] = w[i, r], dw[i, r], a[i, r], o[i, r]
    return z, o, Rs, w, dw, a


@jit
def rnea(q, dq, ddq, dynamics, g_W, out):  # type: ignore[no-untyped-def]
    """Write τ = M(q)q̈ + C(q, q̇)q̇ + G(q) [N·m], (n,) for gravity ``g_W`` [m/s²] (world axes;
    zeros leave G out): the recursive Newton-Euler algorithm on the serial chain, world axes,
    from ``dynamics`` (:attr:`KinematicChain.dynamics`). ``tests/test_kinematic_chain.py``
    compares it with Pinocchio's."""
    z, o, Rs, w, dw, a = _motion(q, dq, ddq, dynamics, g_W)
    _forces(dynamics, z, o, Rs, w, dw, a, out)


@jit
def rnea_and_tip_bias(q, dq, dynamics, g_W, out, bias):  # type: ignore[no-untyped-def]
    """:func:`rnea` at q̈ = 0 (C(q, q̇)q̇ + G(q) for gravity ``g_W``) into ``out``, and the tip's
    J̇q̇ (:func:`tip_bias_acceleration`) into ``bias`` (6,), from one outward pass: with the
    base accelerating at −g_W every origin's acceleration is shifted by −g_W, added back here."""
    n = q.shape[0]
    z, o, Rs, w, dw, a = _motion(q, dq, np.zeros(n), dynamics, g_W)
    _forces(dynamics, z, o, Rs, w, dw, a, out)
    _tip_bias_under_gravity(dynamics, g_W, Rs, w, dw, a, bias)


@jit
def mass_matrix_rnea_and_tip_bias(q, dq, dynamics, g_W, M, out, bias):  # type: ignore[no-untyped-def]
    """:func:`mass_matrix` into ``M`` and :func:`rnea_and_tip_bias` into ``out`` and ``bias``,
    from one outward pass (what the operational-space controller needs each tick)."""
    n = q.shape[0]
    z, o, Rs, w, dw, a = _motion(q, dq, np.zeros(n), dynamics, g_W)
    c, IW = np.empty((n, 3)), np.empty((n, 3, 3))
    for i in range(n):
        _body_in_world(i, Rs[i], o, dynamics, c, IW)
    _composite_inertias(z, o, c, IW, dynamics[3], M)
    _forces(dynamics, z, o, Rs, w, dw, a, out)
    _tip_bias_under_gravity(dynamics, g_W, Rs, w, dw, a, bias)


@jit
def _tip_bias_under_gravity(dynamics, g_W, Rs, w, dw, a, bias):  # type: ignore[no-untyped-def]
    """The tip's J̇q̇ into ``bias`` from an outward pass whose base accelerated at −g_W (every
    origin's acceleration shifted by −g_W, added back here)."""
    n = Rs.shape[0]
    _tip_acceleration(dynamics[2], Rs[n - 1], w[n - 1], dw[n - 1], a[n - 1], bias)
    for r in range(3):
        bias[r] += g_W[r]


@jit
def _tip_acceleration(tip, R, w, dw, a, out):  # type: ignore[no-untyped-def]
    """The classical acceleration of the tip frame's origin (linear, then angular) from the
    last body's orientation R, angular velocity w and acceleration dw and its origin's
    acceleration a, into ``out`` (6,)."""
    r_t = np.empty(3)
    for r in range(3):
        r_t[r] = R[r, 0] * tip[0, 3] + R[r, 1] * tip[1, 3] + R[r, 2] * tip[2, 3]
    t1 = np.empty(3)
    t2 = np.empty(3)
    t3 = np.empty(3)
    _cross(dw, r_t, t1)
    _cross(w, r_t, t2)
    _cross(w, t2, t3)
    for r in range(3):
        out[r] = a[r] + t1[r] + t3[r]
        out[3 + r] = dw[r]


@jit
def _forces(dynamics, z, o, Rs, w, dw, a, out):  # type: ignore[no-untyped-def]
    """The inward pass of :func:`rnea`: each joint's torque from the bodies' motion.

    A body's inertia acts in its own axes: I ω and I ω̇ are R (I_B (Rᵀ ω)) (three small
    products, not the rotated inertia R I_B Rᵀ); scalars, no temporaries."""
    masses, coms, inertias = dynamics[3], dynamics[4], dynamics[5]
    n = z.shape[0]
    f0 = f1 = f2 = 0.0  # force and moment about o[i] of the bodies from i outward
    n0 = n1 = n2 = 0.0
    for i in range(n - 1, -1, -1):
        R, I_B, m = Rs[i], inertias[i], masses[i]
        wx, wy, wz = w[i, 0], w[i, 1], w[i, 2]
        ax_, ay_, az_ = dw[i, 0], dw[i, 1], dw[i, 2]
        # the centre of mass from the origin, world axes
        cx = R[0, 0] * coms[i, 0] + R[0, 1] * coms[i, 1] + R[0, 2] * coms[i, 2]
        cy = R[1, 0] * coms[i, 0] + R[1, 1] * coms[i, 1] + R[1, 2] * coms[i, 2]
        cz = R[2, 0] * coms[i, 0] + R[2, 1] * coms[i, 1] + R[2, 2] * coms[i, 2]
        # its acceleration a + ω̇ × c + ω × (ω × c), and F = m a_c
        ux, uy, uz = wy * cz - wz * cy, wz * cx - wx * cz, wx * cy - wy * cx  # ω × c
        Fx = m * (a[i, 0] + (ay_ * cz - az_ * cy) + (wy * uz - wz * uy))
        Fy = m * (a[i, 1] + (az_ * cx - ax_ * cz) + (wz * ux - wx * uz))
        Fz = m * (a[i, 2] + (ax_ * cy - ay_ * cx) + (wx * uy - wy * ux))
        # I ω and I ω̇ in world axes: R (I_B (Rᵀ ω))
        bx = R[0, 0] * wx + R[1, 0] * wy + R[2, 0] * wz
        by = R[0, 1] * wx + R[1, 1] * wy + R[2, 1] * wz
        bz = R[0, 2] * wx + R[1, 2] * wy + R[2, 2] * wz
        ex = R[0, 0] * ax_ + R[1, 0] * ay_ + R[2, 0] * az_
        ey = R[0, 1] * ax_ + R[1, 1] * ay_ + R[2, 1] * az_
        ez = R[0, 2] * ax_ + R[1, 2] * ay_ + R[2, 2] * az_
        Ibx = I_B[0, 0] * bx + I_B[0, 1] * by + I_B[0, 2] * bz
        Iby = I_B[1, 0] * bx + I_B[1, 1] * by + I_B[1, 2] * bz
        Ibz = I_B[2, 0] * bx + I_B[2, 1] * by + I_B[2, 2] * bz
        Iex = I_B[0, 0] * ex + I_B[0, 1] * ey + I_B[0, 2] * ez
        Iey = I_B[1, 0] * ex + I_B[1, 1] * ey + I_B[1, 2] * ez
        Iez = I_B[2, 0] * ex + I_B[2, 1] * ey + I_B[2, 2] * ez
        Iwx = R[0, 0] * Ibx + R[0, 1] * Iby + R[0, 2] * Ibz
        Iwy = R[1, 0] * Ibx + R[1, 1] * Iby + R[1, 2] * Ibz
        Iwz = R[2, 0] * Ibx + R[2, 1] * Iby + R[2, 2] * Ibz
        # moment about the origin: I ω̇ + ω × I ω + c × F, plus the outer bodies' moment
        # moved from o[i+1] to o[i]: (o[i+1] − o[i]) × f
        Nx = R[0, 0] * Iex + R[0, 1] * Iey + R[0, 2] * Iez + (wy * Iwz - wz * Iwy)
        Ny = R[1, 0] * Iex + R[1, 1] * Iey + R[1, 2] * Iez + (wz * Iwx - wx * Iwz)
        Nz = R[2, 0] * Iex + R[2, 1] * Iey + R[2, 2] * Iez + (wx * Iwy - wy * Iwx)
        Nx += cy * Fz - cz * Fy
        Ny += cz * Fx - cx * Fz
        Nz += cx * Fy - cy * Fx
        if i < n - 1:
            dx, dy, dz = o[i + 1, 0] - o[i, 0], o[i + 1, 1] - o[i, 1], o[i + 1, 2] - o[i, 2]
            Nx += dy * f2 - dz * f1
            Ny += dz * f0 - dx * f2
            Nz += dx * f1 - dy * f0
        n0 += Nx
        n1 += Ny
        n2 += Nz
        f0 += Fx
        f1 += Fy
        f2 += Fz
        out[i] = z[i, 0] * n0 + z[i, 1] * n1 + z[i, 2] * n2


@jit
def mass_matrix(q, dynamics, out):  # type: ignore[no-untyped-def]
    """Write M(q) [kg·m²], (n, n), by the composite-rigid-body algorithm in world axes: the
    bodies j..n−1 form a composite C_j (mass m, centre c, inertia I about c); a unit
    acceleration of joint j alone (at rest) needs the force f = m z_j × (c − o_j) and the moment
    I z_j + (c − o_j) × f about o_j, and M_ij (i ≤ j) is that wrench's moment about joint i's
    axis. ``tests/test_kinematic_chain.py`` compares it with Pinocchio's CRBA."""
    placements, axes = dynamics[0], dynamics[1]
    n = q.shape[0]
    R = np.eye(3)
    p = np.zeros(3)
    z = np.empty((n, 3))
    o = np.empty((n, 3))
    Rn = np.empty((3, 3))
    c = np.empty((n, 3))  # each body's centre of mass, world
    IW = np.empty((n, 3, 3))  # each body's inertia about its centre, world axes
    for i in range(n):
        _advance(i, q[i], placements, axes, R, p, z, o, Rn)
        _body_in_world(i, R, o, dynamics, c, IW)
    _composite_inertias(z, o, c, IW, dynamics[3], out)


@jit
def _body_in_world(i, R, o, dynamics, c, IW):  # type: ignore[no-untyped-def]
    """Body i's centre of mass c[i] and inertia about it IW[i], world axes, from its joint
    frame's orientation R and origin o[i]."""
    coms, inertias = dynamics[4], dynamics[5]
    for r in range(3):
        c[i, r] = o[i, r] + R[r, 0] * coms[i, 0] + R[r, 1] * coms[i, 1] + R[r, 2] * coms[i, 2]
    _rotated_inertia(R, inertias[i], IW[i])


@jit
def _composite_inertias(z, o, c, IW, masses, out):  # type: ignore[no-untyped-def]
    """The inward part of :func:`mass_matrix`, from the joints' world axes z and origins o and
    the bodies' centres c and inertias IW (:func:`_body_in_world`)."""
    n = z.shape[0]
    m = 0.0
    mc = np.zeros(3)  # Σ m_k c_k
    IO = np.zeros((3, 3))  # Σ (I_k + m_k (|c_k|² 1 − c_k c_kᵀ)): about the world origin
    IC = np.empty((3, 3))
    cc = np.empty(3)
    d = np.empty(3)
    f = np.empty(3)
    nj = np.empty(3)
    for j in range(n - 1, -1, -1):
        mk = masses[j]
        m += mk
        c2 = c[j, 0] * c[j, 0] + c[j, 1] * c[j, 1] + c[j, 2] * c[j, 2]
        for r in range(3):
            mc[r] += mk * c[j, r]
            for k in range(3):
                IO[r, k] += IW[j, r, k] + mk * ((c2 if r == k else 0.0) - c[j, r] * c[j, k])
        if m <= 0.0:  # massless links beyond: they need no torque
            for i in range(j + 1):
                out[i, j] = 0.0
                out[j, i] = 0.0
            continue
        for r in range(3):
            cc[r] = mc[r] / m
        cc2 = cc[0] * cc[0] + cc[1] * cc[1] + cc[2] * cc[2]
        for r in range(3):  # about the composite's centre (parallel axes)
            for k in range(3):
                IC[r, k] = IO[r, k] - m * ((cc2 if r == k else 0.0) - cc[r] * cc[k])
        for r in range(3):
            d[r] = cc[r] - o[j, r]
        _cross(z[j], d, f)
        for r in range(3):
            f[r] *= m
        _cross(d, f, nj)
        for r in range(3):
            nj[r] += IC[r, 0] * z[j, 0] + IC[r, 1] * z[j, 1] + IC[r, 2] * z[j, 2]
        for i in range(j + 1):
            # moment about o_i: n_j + (o_j − o_i) × f, along z_i
            e0, e1, e2 = o[j, 0] - o[i, 0], o[j, 1] - o[i, 1], o[j, 2] - o[i, 2]
            m0 = nj[0] + e1 * f[2] - e2 * f[1]
            m1 = nj[1] + e2 * f[0] - e0 * f[2]
            m2 = nj[2] + e0 * f[1] - e1 * f[0]
            v = z[i, 0] * m0 + z[i, 1] * m1 + z[i, 2] * m2
            out[i, j] = v
            out[j, i] = v


@jit
def tip_bias_acceleration(q, dq, dynamics, out):  # type: ignore[no-untyped-def]
    """Write J̇q̇ of the tip frame, (p̈, ω̇) at q̈ = 0 [m/s², rad/s²], world axes, (6,): the
    classical acceleration of the tip's origin (Pinocchio's
    ``getFrameClassicalAcceleration``, LOCAL_WORLD_ALIGNED)."""
    n = q.shape[0]
    _, _, Rs, w, dw, a = _motion(q, dq, np.zeros(n), dynamics, np.zeros(3))
    _tip_acceleration(dynamics[2], Rs[n - 1], w[n - 1], dw[n - 1], a[n - 1], out)

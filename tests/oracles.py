"""Independent oracles of kinodyn's laws and plant formulas: each written again here, in plain
numpy on Pinocchio, from its source (the reference study, franka_ros, Khatib 1987, Gaz et al.
2019), never calling the package's law. ``tests/test_laws.py`` checks every compiled law and
formula of the package against these on random states of every shipped arm.

Every function takes the robot, the measured (q, q̇) and the reference as plain arrays.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def kinematics(robot, q, dq):
    """(p_WE, R_WE, J_WE_W (6, n), V_WE_W (6,)) from Pinocchio, LOCAL_WORLD_ALIGNED."""
    model, data = robot.model, robot.model.createData()
    fid = robot.frame_id()
    J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
    pin.updateFramePlacement(model, data, fid)
    X = data.oMf[fid]
    return X.translation.copy(), X.rotation.copy(), J.copy(), J @ dq


def gravity(robot, q):
    return pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q).copy()


def nonlinear(robot, q, dq):
    return pin.nonLinearEffects(robot.model, robot.model.createData(), q, dq).copy()


def mass(robot, q):
    M = pin.crba(robot.model, robot.model.createData(), q)
    return np.triu(M) + np.triu(M, 1).T


def pinv(J, lam):
    """J† = Jᵀ(JJᵀ + λI)⁻¹ by numpy's solve."""
    return J.T @ np.linalg.inv(J @ J.T + lam * np.eye(J.shape[0]))


def log3(R):
    """The rotation vector of R (Pinocchio's log3)."""
    return pin.log3(R)


def quaternion_error(R, R_d):
    """franka_ros's cartesian_impedance_example_controller (0.7.0 on): with Eigen quaternions
    (x, y, z, w), ``if (q_d.coeffs().dot(q.coeffs()) < 0) q.coeffs() << -q.coeffs();``
    ``error_quaternion = q.inverse() * q_d;`` ``error.tail(3) = error_quaternion.xyz;``
    ``error.tail(3) << -transform.linear() * error.tail(3);``."""
    q = pin.Quaternion(R)
    q_d = pin.Quaternion(R_d)
    if q_d.coeffs().dot(q.coeffs()) < 0.0:
        q = pin.Quaternion(-q.coeffs())
    e = q.inverse() * q_d
    return -R @ np.array([e.x, e.y, e.z])


def joint_space(robot, q, dq, q_d, dq_d, ddq_d, kp, kd, feedforward=False):
    """τ = Kp(θ_d − θ) + Kd(θ̇_d − θ̇) + G(θ), or + RNEA(θ, θ̇, θ̈_d) with the feedforward."""
    model, data = robot.model, robot.model.createData()
    ff = pin.rnea(model, data, q, dq, ddq_d) if feedforward else gravity(robot, q)
    return kp * (q_d - q) + kd * (dq_d - dq) + ff


def resolved_rate(robot, q, dq, p_d, dp_d, P, D, lam, gravity_on=True, k=0.0, rest=None):
    """The reference study's resolved rate: θ̇_des = J†(P e + ẋ_d) + (I − J†J) k (θ̄ − θ),
    τ = D(θ̇_des − θ̇) (+ G)."""
    p, _, J6, _ = kinematics(robot, q, dq)
    J = J6[:3]
    Jp = pinv(J, lam)
    dq_des = Jp @ (P * (p_d - p) + dp_d)
    if k > 0.0:
        dq_des += (np.eye(len(q)) - Jp @ J) @ (k * (rest - q))
    tau = D * (dq_des - dq)
    return tau + gravity(robot, q) if gravity_on else tau


def impedance(robot, q, dq, p_d, dp_d, P, D, gravity_on=True, kn=0.0, dn=0.0, rest=None, lam=1e-4):
    """τ = Jᵀ(P(p_d − p) + D(ṗ_d − ṗ)) + G + (I − Jᵀ J^{T#})(K_n(θ̄ − θ) − D_n θ̇)."""
    p, _, J6, V = kinematics(robot, q, dq)
    J = J6[:3]
    tau = J.T @ (P @ (p_d - p) + D @ (dp_d - V[:3]))
    if gravity_on:
        tau = tau + gravity(robot, q)
    if kn > 0.0 or dn > 0.0:
        tau0 = kn * (rest - q) - dn * dq
        tau = tau + (np.eye(len(q)) - J.T @ pinv(J, lam).T) @ tau0
    return tau


def franka_ros_impedance(robot, q, dq, p_d, R_d, K, D, kn, rest, coriolis=True, gravity_on=True):
    """franka_ros's ``CartesianImpedanceExampleController::update()`` (set point, 0.7.0 on):

        error.head(3) << position - position_d_;  (quaternion error, above)
        pseudoInverse(jacobian.transpose(), jacobian_transpose_pinv);  (SVD, λ = 0.2)
        tau_task << jacobian.transpose() * (-cartesian_stiffness_ * error -
                    cartesian_damping_ * (jacobian * dq));
        tau_nullspace << (I - jacobian.transpose() * jacobian_transpose_pinv) *
                         (nullspace_stiffness_ * (q_d_nullspace_ - q) -
                          (2.0 * sqrt(nullspace_stiffness_)) * dq);
        tau_d << tau_task + tau_nullspace + coriolis;

    with franka_ros's damped pseudo-inverse: from the SVD J = U S Vᵀ, S_inv = S/(S² + λ²)."""
    p, R, J, V = kinematics(robot, q, dq)
    e = np.concatenate([p - p_d, quaternion_error(R, R_d)])
    U, S, Vt = np.linalg.svd(J.T, full_matrices=False)
    lam = 0.2
    Jt_pinv = Vt.T @ np.diag(S / (S**2 + lam**2)) @ U.T  # pinv of Jᵀ, (6, n)
    tau_task = J.T @ (-K @ e - D @ V)
    tau_null = (np.eye(len(q)) - J.T @ Jt_pinv) @ (kn * (rest - q) - 2.0 * np.sqrt(kn) * dq)
    tau = tau_task + tau_null
    if coriolis:
        tau = tau + nonlinear(robot, q, dq) - gravity(robot, q)
    if gravity_on:
        tau = tau + gravity(robot, q)
    return tau


def pose_impedance(robot, q, dq, ref, K, D, kn, dn, rest, lam, quaternion, coriolis, gravity_on):
    """kinodyn's 6D impedance with its reference velocities and λ² damped projector."""
    p, R, J, V = kinematics(robot, q, dq)
    eo = quaternion_error(R, ref["R"]) if quaternion else log3(R @ ref["R"].T)
    e = np.concatenate([p - ref["p"], eo])
    de = V - np.concatenate([ref["dp"], ref["w"]])
    tau = J.T @ (-K @ e - D @ de)
    if kn > 0.0:
        tau = tau + (np.eye(len(q)) - J.T @ pinv(J, lam).T) @ (kn * (rest - q) - dn * dq)
    G, h = gravity(robot, q), nonlinear(robot, q, dq)
    if coriolis:
        tau = tau + (h - G)
    if gravity_on:
        tau = tau + G
    return tau


def osc(robot, q, dq, ref, Kp, Kd, m, kn, dn, rest, gravity_on):
    """Khatib's operational-space control, coupled (Λ of the whole task), with J̇q̇ and the
    dynamically consistent posture term, all by numpy inverses."""
    model, data = robot.model, robot.model.createData()
    p, R, J6, V = kinematics(robot, q, dq)
    J = J6[:m]
    M = mass(robot, q)
    Mi = np.linalg.inv(M)
    Lam = np.linalg.inv(J @ Mi @ J.T)
    pin.forwardKinematics(model, data, q, dq, np.zeros(model.nv))
    a = pin.getFrameClassicalAcceleration(model, data, robot.frame_id(), pin.LOCAL_WORLD_ALIGNED)
    bias = np.concatenate([a.linear, a.angular])[:m]
    e = np.concatenate([ref["p"] - p, -log3(R @ ref["R"].T)])[:m]
    de = (np.concatenate([ref["dp"], ref["w"]]) - V)[:m]
    ff = np.concatenate([ref["ddp"], ref["dw"]])[:m]
    F = Lam @ (ff + Kp @ e + Kd @ de - bias)
    tau = J.T @ F
    if kn > 0.0:
        tau0 = M @ (kn * (rest - q) - dn * dq)
        J_bar = Mi @ J.T @ Lam
        tau = tau + (np.eye(len(q)) - J.T @ J_bar.T) @ tau0
    h, G = nonlinear(robot, q, dq), gravity(robot, q)
    return tau + (h if gravity_on else h - G)


def friction(dq, phi1, phi2, phi3):
    """Gaz et al. (RA-L 2019), eq. of their friction model, per joint, zero at rest."""
    phi1, phi2, phi3 = map(np.asarray, (phi1, phi2, phi3))
    return phi1 / (1 + np.exp(-phi2 * (dq + phi3))) - phi1 / (1 + np.exp(-phi2 * phi3))


def torque_path(tau_cmd, effort, b, dq, phi=None):
    """(τ_motor, τ_applied): saturation at the effort limits, then damping and friction."""
    motor = np.clip(tau_cmd, -effort, effort)
    applied = motor - b * dq
    if phi is not None:
        applied = applied - friction(dq, *phi)
    return motor, applied


def armature_engine_torque(tau, h, M, Jt_f, a):
    """τ_engine with which rigid bodies (M) move as (M + A)q̈ = τ − h + Jᵀf."""
    qdd = np.linalg.solve(M + np.diag(a), tau - h + Jt_f)
    return tau - a * qdd


def rate_limited(tau, last, step):
    """franka_ros's saturateTorqueRate: last + clip(τ − last, −Δ, Δ)."""
    return last + np.clip(tau - last, -step, step)

"""Full-pose control: orientations, pose goals and plans, the 6D impedance law, operational-space
control, and pose IK — each checked against an independent computation."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

from kinodyn import RobotModel
from kinodyn.control import (
    ArmState,
    OperationalSpaceController,
    PoseImpedanceController,
    Reference,
)
from kinodyn.control.terms import orientation_error
from kinodyn.errors import InvalidInputError
from kinodyn.model.rotations import (
    exp_so3,
    log_so3,
    matrix_to_quaternion,
    quaternion_to_matrix,
    rotation_angle,
)


@pytest.fixture(scope="module")
def robot():
    return RobotModel()


def _random_rotations(rng, n):
    return Rotation.random(n, random_state=rng.integers(1 << 31)).as_matrix()


# ---------------------------------------------------------------------- rotations
def test_quaternions_and_rotation_vectors_match_scipy():
    R = _random_rotations(np.random.default_rng(1), 500)
    q = matrix_to_quaternion(R)
    ref = Rotation.from_matrix(R).as_quat()  # xyzw
    ref = np.where(ref[:, 3:] < 0, -ref, ref)
    np.testing.assert_allclose(q, ref, atol=1e-12)
    np.testing.assert_allclose(quaternion_to_matrix(q), R, atol=1e-12)
    r = log_so3(R)
    np.testing.assert_allclose(r, Rotation.from_matrix(R).as_rotvec(), atol=1e-9)
    np.testing.assert_allclose(exp_so3(r), R, atol=1e-12)
    # near a half turn and near identity, where naive formulas lose digits
    for angle in (np.pi - 1e-7, 1e-9, 0.0):
        u = np.array([0.36, -0.48, 0.8])
        Rh = Rotation.from_rotvec(angle * u).as_matrix()
        assert np.linalg.norm(log_so3(Rh)) == pytest.approx(angle, abs=1e-8)
        assert rotation_angle(np.eye(3), Rh) == pytest.approx(angle, abs=1e-8)


@pytest.mark.parametrize("kind, slope", [("log", 1.0), ("quaternion", 0.5)])
def test_orientation_error_is_zero_at_the_goal_and_points_along_the_rotation(kind, slope):
    """e_o(R_d) = 0; for R = exp(δu) R_d the derivative de_o/dδ at 0 is u (log) or u/2
    (quaternion), by central differences; the sign: e_o points along +u for δ > 0."""
    rng = np.random.default_rng(2)
    for R_d in _random_rotations(rng, 20):
        assert np.abs(orientation_error(R_d, R_d, kind == "quaternion")).max() < 1e-12
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        h = 1e-6
        ep = orientation_error(exp_so3(h * u) @ R_d, R_d, kind == "quaternion")
        em = orientation_error(exp_so3(-h * u) @ R_d, R_d, kind == "quaternion")
        np.testing.assert_allclose((ep - em) / (2 * h), slope * u, atol=1e-6)
        assert ep @ u > 0
        # and larger rotations: the log error is the rotation vector itself
        big = 0.9 * u
        e = orientation_error(exp_so3(big) @ R_d, R_d, kind == "quaternion")
        want = big if kind == "log" else np.sin(0.45) * u
        np.testing.assert_allclose(e, want, atol=1e-10)


# ---------------------------------------------------------------------- goals and plans
def test_pose_goal_files(tmp_path):
    from kinodyn.study.goals import load_goals, split_goals

    f = tmp_path / "g.csv"
    f.write_text("x,y,z,qx,qy,qz,qw\n0.5,0.1,0.4, 1,0,0,0\n0.4,0,0.5, 0,0.7072,0,0.7071\n")
    p, R = split_goals(np.array(load_goals(f)))
    np.testing.assert_allclose(p[1], [0.4, 0.0, 0.5])
    np.testing.assert_allclose(R[0], np.diag([1.0, -1.0, -1.0]), atol=1e-12)  # 180° about x
    np.testing.assert_allclose(R[1] @ R[1].T, np.eye(3), atol=1e-12)  # normalised
    f.write_text("0.5,0.1,0.4,1,0,0,0.2\n")  # norm 1.02: a typo, not a rotation
    with pytest.raises(InvalidInputError, match="unit quaternion"):
        load_goals(f)
    f.write_text("0.5,0.1,0.4,1,0,0,0\n0.5,0.1,0.4\n")
    with pytest.raises(InvalidInputError, match=":2: expected 7 numbers"):
        load_goals(f)


def test_a_cartesian_plan_turns_on_the_geodesic_with_consistent_rates(robot):
    """R_d reaches each goal orientation at its segment's end; ω_d and ω̇_d are the time
    derivatives of R_d and ω_d (central differences); the axis is fixed per segment."""
    from kinodyn.loop.plan import Plan

    rng = np.random.default_rng(3)
    R0 = robot.pose(robot.q_ready)[:3, :3]
    R_goals = exp_so3(rng.uniform(-0.6, 0.6, size=(3, 3))) @ R0
    p_goals = robot.position(robot.q_ready) + rng.uniform(-0.05, 0.05, size=(3, 3))
    dt, T = 1e-3, 1.0
    plan = Plan.build(robot, robot.q_ready, np.tile(robot.q_ready, (3, 1)), p_goals,
                      space="cartesian", time_step=dt, segment_duration=T, hold=0.1,
                      R_goals=R_goals)  # fmt: skip
    for k in range(3):
        end = int(round((k + 1) * T / dt)) - 1  # the segment's last tick: s(τ) ≈ 1
        assert rotation_angle(plan.R[end], R_goals[k]) < 1e-6
    w_fd = log_so3(plan.R[2:] @ np.swapaxes(plan.R[:-2], 1, 2)) / (2 * dt)
    np.testing.assert_allclose(w_fd, plan.w[1:-1], atol=2e-5)
    dw_fd = (plan.w[2:] - plan.w[:-2]) / (2 * dt)
    inner = np.ones(len(dw_fd), bool)  # not across a junction, where the axis changes
    inner[[int(round(k * T / dt)) - 1 for k in (1, 2, 3)]] = False
    np.testing.assert_allclose(dw_fd[inner], plan.dw[1:-1][inner], atol=1e-4)
    seg = plan.w[10 : int(T / dt) - 10]
    axes = seg / np.linalg.norm(seg, axis=1, keepdims=True)
    assert np.abs(axes - axes[0]).max() < 1e-9  # one fixed world axis in a segment
    # the reference handed to a controller carries all of it
    ref = plan.at(5)
    assert ref.R is not None and ref.w is not None and ref.dw is not None


# ---------------------------------------------------------------------- the controllers
def _state(robot, q, dq, t=0.0):
    return ArmState.measure(robot, t, q, dq)


def _franka_ros_torque(robot, state, ref, K, D, k_n, q_n, lam, quaternion):
    """franka_ros's cartesian_impedance_example_controller update(), transcribed: the SVD-damped
    pseudo-inverse of Jᵀ, the error quaternion or angle-axis, τ_task + τ_nullspace + coriolis
    (+ G for a simulated arm)."""
    J = robot.jacobian(state.q)
    X = robot.pose(state.q)
    error = np.zeros(6)
    error[:3] = X[:3, 3] - ref.p
    if quaternion:
        q = Rotation.from_matrix(X[:3, :3]).as_quat()
        q_d = Rotation.from_matrix(ref.R).as_quat()
        if q_d @ q < 0:
            q = -q
        err = (Rotation.from_quat(q).inv() * Rotation.from_quat(q_d)).as_quat()
        if err[3] < 0:  # scipy normalises w ≥ 0; Eigen's product keeps the sign of the inputs
            err = -err
        error[3:] = -X[:3, :3] @ err[:3]
    else:
        error[3:] = Rotation.from_matrix(X[:3, :3] @ ref.R.T).as_rotvec()
    U, S, Vt = np.linalg.svd(J.T, full_matrices=False)
    JT_pinv = Vt.T @ np.diag(S / (S**2 + lam**2)) @ U.T
    de = J @ state.dq - np.concatenate([ref.dp, ref.w])
    tau_task = J.T @ (-K @ error - D @ de)
    tau_null = (np.eye(7) - J.T @ JT_pinv) @ (k_n * (q_n - state.q) - 2 * np.sqrt(k_n) * state.dq)
    coriolis = robot.nonlinear_effects(state.q, state.dq) - robot.gravity(state.q)
    return tau_task + tau_null + coriolis + robot.gravity(state.q)


@pytest.mark.parametrize("kind", ["log", "quaternion"])
def test_pose_impedance_is_franka_ros_law_on_random_states(robot, kind):
    rng = np.random.default_rng(4)
    ctrl = PoseImpedanceController(robot, translational_stiffness=300.0,
                                   rotational_stiffness=[12.0, 15.0, 20.0], nullspace_stiffness=0.7,
                                   orientation_error=kind, pinv_damping=0.2**2)  # fmt: skip
    K = np.diag([300.0] * 3 + [12.0, 15.0, 20.0])
    D = 2 * np.sqrt(K)
    for q in robot.random_configurations(rng, 25, margin=0.1):
        dq = rng.normal(0, 0.5, 7)
        s = _state(robot, q, dq)
        X_d = robot.pose(np.clip(q + rng.normal(0, 0.2, 7), robot.limits.lower, robot.limits.upper))
        ref = Reference(q, dq, dq, X_d[:3, 3], rng.normal(0, 0.1, 3), None, X_d[:3, :3],
                        rng.normal(0, 0.2, 3), np.zeros(3))  # fmt: skip
        want = _franka_ros_torque(
            robot, s, ref, K, D, 0.7, robot.q_ready, 0.2, kind == "quaternion"
        )
        np.testing.assert_allclose(ctrl.torque(s, ref), want, atol=1e-9)


def test_osc_task_inertia_and_decoupled_hand_dynamics(robot):
    """Λ = (J M⁻¹ Jᵀ)⁻¹ with M and J computed apart; under the OSC torque the model's forward
    dynamics (Pinocchio's ABA) give the hand exactly the commanded acceleration, and the posture
    torque adds none."""
    rng = np.random.default_rng(5)
    model, data = robot.model, robot.model.createData()
    for task, m in (("pose", 6), ("position", 3)):
        ctrl = OperationalSpaceController(robot, position_gain=400.0, orientation_gain=300.0,
                                          task=task, nullspace_gain=25.0)  # fmt: skip
        for q in robot.random_configurations(rng, 10, margin=0.2):
            dq = rng.normal(0, 0.5, 7)
            s = _state(robot, q, dq)
            J = robot.jacobian(q)[:m]
            M = robot.mass_matrix(q)
            Lam = ctrl.task_inertia(J, np.linalg.inv(M))
            np.testing.assert_allclose(Lam @ (J @ np.linalg.solve(M, J.T)), np.eye(m), atol=1e-8)
            X_d = robot.pose(
                np.clip(q + rng.normal(0, 0.1, 7), robot.limits.lower, robot.limits.upper)
            )
            ref = Reference(q, dq, dq, X_d[:3, 3], rng.normal(0, 0.1, 3), rng.normal(0, 0.3, 3),
                            X_d[:3, :3], rng.normal(0, 0.2, 3), rng.normal(0, 0.3, 3))  # fmt: skip
            ddq = pin.aba(model, data, q, dq, ctrl.torque(s, ref))
            h = 1e-6  # J̇q̇ by a central difference along the motion
            Jdot_dq = (robot.jacobian(q + h * dq) @ dq - robot.jacobian(q - h * dq) @ dq) / (2 * h)
            hand_acc = J @ ddq + Jdot_dq[:m]
            e = np.concatenate(
                [ref.p - s.p_WE, -Rotation.from_matrix(s.R_WE @ ref.R.T).as_rotvec()]
            )
            de = np.concatenate([ref.dp, ref.w]) - J6dq(robot, q, dq)
            ff = np.concatenate([ref.ddp, ref.dw])
            Kp = np.diag([400.0] * 3 + [300.0] * 3)[:m, :m]
            want = ff[:m] + Kp @ e[:m] + 2 * np.sqrt(Kp) @ de[:m]
            np.testing.assert_allclose(hand_acc, want, atol=1e-6 * max(1.0, np.abs(want).max()))


def J6dq(robot, q, dq):
    return robot.jacobian(q) @ dq


def test_6d_push_deflects_by_the_inverse_stiffness(robot):
    """A constant wrench W = (F, τ) on the hand of an arm under 6D impedance (no posture term,
    G compensated) settles at e = K⁻¹ W: the hand moves by F/K_t and turns by τ/K_r (rotation
    vector, world axes). The wrench enters the plant as the joint torques J_WE_Wᵀ W, exactly
    what a wrench at the hand frame's origin does to the arm."""
    from kinodyn.loop.plan import Plan
    from kinodyn.loop.runner import run_closed_loop
    from kinodyn.plants.pybullet import PyBulletPlant

    K_t, K_r = np.array([400.0, 500.0, 600.0]), np.array([30.0, 40.0, 35.0])
    W = np.array([4.0, -3.0, 5.0, 0.3, -0.25, 0.2])
    inner = PoseImpedanceController(robot, translational_stiffness=K_t, rotational_stiffness=K_r,
                                    rotational_damping=2.0, nullspace_stiffness=0.0)  # fmt: skip

    class Pushed:
        robot = inner.robot

        def torque(self, state, reference):
            return inner.torque(state, reference) + state.J_WE_W.T @ W

    plan = Plan.hold_position(robot, robot.q_ready, time_step=1e-3, duration=3.0)
    with PyBulletPlant(robot.urdf_path, joint_damping=0.5) as plant:
        trace = run_closed_loop(plant, Pushed(), plan)
    dp = trace.x[-1] - trace.x_d[-1]
    R, R_d = quaternion_to_matrix(trace.quat[-1]), quaternion_to_matrix(trace.quat_d[-1])
    dr = log_so3(R @ R_d.T)
    np.testing.assert_allclose(dp, W[:3] / K_t, rtol=0.01)
    np.testing.assert_allclose(dr, W[3:] / K_r, rtol=0.01)


def test_a_short_pose_run_tracks_position_and_orientation(robot, tmp_path):
    """The shipped pose-osc experiment, shortened: two pose goals, 1.5 s segments. Its metrics
    report the orientation error and the report a full-pose table."""
    from kinodyn.study.cli import main

    sets = ["trajectory.segment_duration=1.5", "trajectory.hold=0.2"]
    goals = tmp_path / "two.csv"
    goals.write_text("0.45,0.25,0.45,0.955336,0.29552,0,0\n0.55,-0.2,0.3,-0.988771,0,0,0.149438\n")
    args = ["run", "pose-osc", "--goals", str(goals), "--out", str(tmp_path), "--quiet"]
    assert main(args + [a for s in sets for a in ("--set", s)]) == 0
    import json

    m = json.loads((tmp_path / "pose-osc" / "metrics.json").read_text())
    assert m["pose_goals"] and m["goals_reached"] == 2
    assert m["ee_error_rms_m"] < 1e-3 and m["orientation_error_rms_rad"] < 5e-3
    assert all(g["final_orientation_error_rad"] < 2e-3 for g in m["goals"])
    assert (tmp_path / "pose-osc" / "figures" / "orientation.png").stat().st_size > 10_000


# ---------------------------------------------------------------------- pose IK
def test_pose_ik_solves_random_reachable_poses(robot):
    from kinodyn.ik.solver import IKSolver

    rng = np.random.default_rng(2026)
    poses = np.array([robot.pose(q) for q in robot.random_configurations(rng, 300)])
    solver = IKSolver(robot)
    res = solver.solve_batch(poses, parallel=False)
    ok = res.converged & robot.limits.contains(res.q)
    assert ok.mean() >= 0.995
    for X, q in zip(poses[ok], res.q[ok]):
        X_got = robot.pose(q)
        assert np.linalg.norm(X_got[:3, 3] - X[:3, 3]) <= solver.options.epsilon * 1.0001
        assert rotation_angle(X_got[:3, :3], X[:3, :3]) <= solver.options.epsilon_rotation * 1.0001
    with pytest.raises(InvalidInputError, match="pose_max_iterations"):
        solver.with_options(pose_max_iterations=0)


def test_rotation_helpers_at_their_edges():
    """exp near zero (the series branch) to machine precision; the geodesic's ends and fixed
    axis; the world-axes orientation error as the log of R R_dᵀ; quaternion norms checked by
    name; [v]× is the cross product."""
    from kinodyn.model.rotations import (
        geodesic,
        normalize_quaternion,
        orientation_error_world,
        skew,
    )

    rng = np.random.default_rng(6)
    for theta in (1e-9, 5e-9, 2e-8, 1e-3):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        K = skew(theta * u)
        exact = np.eye(3) + np.sin(theta) * K / theta + (1 - np.cos(theta)) * (K @ K) / theta**2
        np.testing.assert_allclose(exp_so3(theta * u), exact, atol=1e-15, rtol=0)
        np.testing.assert_allclose(log_so3(exp_so3(theta * u)), theta * u, atol=1e-15, rtol=1e-9)
    a, b = rng.normal(size=3), rng.normal(size=3)
    np.testing.assert_allclose(skew(a) @ b, np.cross(a, b), atol=1e-15)
    R0, R1 = _random_rotations(rng, 2)
    path = geodesic(R0, R1, np.linspace(0.0, 1.0, 11))
    np.testing.assert_allclose(path[0], R0, atol=1e-12)
    np.testing.assert_allclose(path[-1], R1, atol=1e-12)
    steps = log_so3(path[1:] @ np.swapaxes(path[:-1], 1, 2))
    np.testing.assert_allclose(steps, np.tile(steps[0], (10, 1)), atol=1e-12)  # one world axis
    np.testing.assert_allclose(orientation_error_world(R1, R0), log_so3(R1 @ R0.T), atol=1e-15)
    np.testing.assert_allclose(
        orientation_error_world(R1, R0), orientation_error(R1, R0, False), atol=1e-12
    )
    with pytest.raises(InvalidInputError, match="quaternion: a unit quaternion"):
        normalize_quaternion(np.array([1.0, 0.0, 0.0, 0.5]))
    with pytest.raises(InvalidInputError, match="quaternion: expected finite"):
        normalize_quaternion(np.array([1.0, 0.0, np.nan, 0.0]))
    with pytest.raises(InvalidInputError, match="goal 3"):
        normalize_quaternion(np.array([[0.0, 0.0, 0.0, 2.0]]), "goal 3")
    np.testing.assert_allclose(
        normalize_quaternion(np.array([0.0, 0.0, 0.0, 1.0005])), [0, 0, 0, 1]
    )


def test_half_turns_and_stacks():
    """Half turns about each axis (where three of Shepperd's four pivots vanish) and stacks of
    rotations (where the axes to swap matter) convert exactly."""
    from kinodyn.model.rotations import orientation_error_world

    for axis in np.eye(3):
        R = Rotation.from_rotvec(np.pi * axis).as_matrix()
        q = matrix_to_quaternion(R)
        np.testing.assert_allclose(np.abs(q[:3]), axis, atol=1e-12)
        np.testing.assert_allclose(quaternion_to_matrix(q), R, atol=1e-12)
    rng = np.random.default_rng(7)
    R, R_d = _random_rotations(rng, 5), _random_rotations(rng, 5)
    want = Rotation.from_matrix(R @ np.swapaxes(R_d, 1, 2)).as_rotvec()
    np.testing.assert_allclose(orientation_error_world(R, R_d), want, atol=1e-9)


def test_a_pose_goal_is_reached_only_with_its_orientation(tmp_path):
    """Red team 34.5: pose-goals-impedance said 6/6 beside 863 mrad RMS; a pose goal now
    counts as reached within 1 mm *and* goals.orientation_tolerance (10 mrad by default)."""
    import json

    from kinodyn.study.cli import main

    args = ["run", "pose-goals-impedance", "--quiet", "--no-figures", "--set", "goals.first=1"]
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    m = json.loads((tmp_path / "a" / "pose-goals-impedance" / "metrics.json").read_text())
    goal = m["goals"][0]
    assert goal["final_error_m"] <= 1e-3 and goal["final_orientation_error_rad"] > 0.3
    assert m["goals_reached"] == 0  # the position alone no longer counts
    loose = ["--set", "goals.orientation_tolerance=3.0"]
    assert main([*args, *loose, "--out", str(tmp_path / "b")]) == 0
    m = json.loads((tmp_path / "b" / "pose-goals-impedance" / "metrics.json").read_text())
    assert m["goals_reached"] == 1
    assert (
        main([*args, "--set", "goals.orientation_tolerance=-1.0", "--out", str(tmp_path / "c")])
        == 2
    )

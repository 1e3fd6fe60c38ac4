"""The per-tick plan: what each tick's reference holds."""

from __future__ import annotations

import numpy as np
import pytest

from kinodyn.errors import InvalidInputError
from kinodyn.loop.plan import Plan


def test_a_joint_plan_s_hand_reference_is_fk_of_the_joint_reference(robot):
    """p_d = p_WE(q_d) and ṗ_d = J(q_d) q̇_d — checked against finite differences of p_d."""
    goals = np.array([[0.45, 0.25, 0.45], [0.55, -0.2, 0.3]])
    from kinodyn.ik.solver import IKSolver

    q_goals = IKSolver(robot).solve_batch(goals).q
    plan = Plan.build(robot, robot.q_ready, q_goals, goals, space="joint", time_step=1e-3,
                      segment_duration=0.5, hold=0.0)  # fmt: skip
    for i in (0, 100, 250, 600, 999):
        np.testing.assert_allclose(plan.p[i], robot.position(plan.q[i]), atol=1e-12)
    fd = np.gradient(plan.p, 1e-3, axis=0)
    np.testing.assert_allclose(plan.dp[1:-1], fd[1:-1], atol=5e-4)
    assert np.abs(plan.dp).max() > 0.1  # the hand moves


def test_a_cartesian_plan_carries_a_consistent_acceleration(robot):
    goals = np.array([[0.45, 0.25, 0.45]])
    plan = Plan.build(robot, robot.q_ready, robot.q_ready[None], goals, space="cartesian",
                      time_step=1e-3, segment_duration=0.5, hold=0.0)  # fmt: skip
    fd = np.gradient(plan.dp, 1e-3, axis=0)
    np.testing.assert_allclose(plan.ddp[2:-2], fd[2:-2], atol=2e-2)
    ref = plan.at(100)
    assert ref.ddp is not None and np.array_equal(ref.ddp, plan.ddp[100])
    np.testing.assert_allclose(plan.p[-1], goals[0], atol=1e-9)


def _random_plan(rng, n=20, nq=3, with_orientation=True, ddp=True):
    arrays = {k: rng.normal(size=(n, nq)) for k in ("q", "dq", "ddq")}
    arrays |= {k: rng.normal(size=(n, 3)) for k in ("p", "dp")}
    extra = {}
    if ddp:
        extra["ddp"] = rng.normal(size=(n, 3))
    if with_orientation:
        extra |= {"R": rng.normal(size=(n, 3, 3)), "w": rng.normal(size=(n, 3))}
        extra["dw"] = rng.normal(size=(n, 3))
    return Plan(np.arange(n) * 1e-3, **arrays, switch_times=np.zeros(1),
                goals=np.zeros((1, 3)), space="cartesian", **extra)  # fmt: skip


@pytest.mark.parametrize("with_orientation", [True, False])
@pytest.mark.parametrize("ddp", [True, False])
def test_each_tick_s_reference_is_that_tick_of_every_array(with_orientation, ddp):
    rng = np.random.default_rng(1)
    plan = _random_plan(rng, with_orientation=with_orientation, ddp=ddp)
    assert len(plan) == 20
    for i in (0, 7, 19):
        ref = plan.at(i)
        for name in ("q", "dq", "ddq", "p", "dp"):
            assert np.array_equal(getattr(ref, name), getattr(plan, name)[i]), name
        assert (ref.ddp is None) is not ddp
        if ddp:
            assert np.array_equal(ref.ddp, plan.ddp[i])
        for name in ("R", "w", "dw"):
            got = getattr(ref, name)
            if with_orientation:
                assert np.array_equal(got, getattr(plan, name)[i]), name
            else:
                assert got is None, name


def test_holding_a_position_references_the_pose_of_q_with_no_motion(robot):
    q = robot.q_ready + 0.1
    plan = Plan.hold_position(robot, q, time_step=2e-3, duration=0.1)
    X = robot.pose(q)
    assert len(plan) == 50 and np.allclose(np.diff(plan.t), 2e-3) and plan.t[0] == 0.0
    assert plan.space == "cartesian"
    assert np.array_equal(plan.q, np.tile(q, (50, 1)))
    assert np.array_equal(plan.p, np.tile(X[:3, 3], (50, 1)))
    assert np.array_equal(plan.R, np.tile(X[:3, :3], (50, 1, 1)))
    for name in ("dq", "ddq", "dp", "ddp", "w", "dw"):
        arr = getattr(plan, name)
        assert arr.shape == (50, robot.nq if name in ("dq", "ddq") else 3), name
        assert not arr.any(), name
    assert np.array_equal(plan.switch_times, [0.0])
    assert np.array_equal(plan.goals, X[None, :3, 3])
    assert plan.goal_orientations is None


def test_position_goals_hold_the_start_orientation_and_bad_arguments_are_named(robot):
    goals = np.array([[0.45, 0.2, 0.45], [0.5, -0.1, 0.4]])
    q_goals = np.tile(robot.q_ready, (2, 1))
    kw = {"time_step": 1e-3, "segment_duration": 0.05, "hold": 0.0}
    plan = Plan.build(robot, robot.q_ready, q_goals, goals, space="cartesian", **kw)
    R0 = robot.pose(robot.q_ready)[:3, :3]
    assert plan.R.shape == (100, 3, 3) and np.array_equal(plan.R, np.tile(R0, (100, 1, 1)))
    for name in ("w", "dw"):
        arr = getattr(plan, name)
        assert arr.shape == (100, 3) and not arr.any(), name
    assert plan.goal_orientations is None and plan.p.shape == (100, 3)
    np.testing.assert_allclose(plan.p[50], goals[0], atol=1e-12)  # the next segment starts on it
    assert np.array_equal(plan.switch_times, [0.0, 0.05])
    held = Plan.build(robot, robot.q_ready, q_goals, [[0, 1, 1], [1, 0, 1]], space="cartesian",
                      time_step=1e-3, segment_duration=0.05, hold=0.02)  # fmt: skip
    assert held.goals.dtype == np.float64 and np.array_equal(held.goals, [[0, 1, 1], [1, 0, 1]])
    assert len(held) == 120 and np.array_equal(held.switch_times, [0.0, 0.05])
    np.testing.assert_allclose(held.p[100:], np.tile([1.0, 0.0, 1.0], (20, 1)), atol=1e-12)
    R_goals = np.tile(np.eye(3), (2, 1, 1)).astype(int)
    turned = Plan.build(robot, robot.q_ready, q_goals, goals, space="cartesian", R_goals=R_goals,
                        **kw)  # fmt: skip
    assert turned.goal_orientations.dtype == np.float64
    assert np.array_equal(turned.goal_orientations, R_goals)
    with pytest.raises(InvalidInputError, match=r"R_goals: expected one orientation per goal, "
                       r"\(2, 3, 3\), received \(1, 3, 3\)"):  # fmt: skip
        Plan.build(robot, robot.q_ready, q_goals, goals, space="cartesian", R_goals=R_goals[:1],
                   **kw)  # fmt: skip
    with pytest.raises(InvalidInputError, match="space: expected 'joint' or 'cartesian', "
                       "received 'task'"):  # fmt: skip
        Plan.build(robot, robot.q_ready, q_goals, goals, space="task", **kw)


def test_a_joint_plan_s_orientation_is_fk_and_its_accelerations_unplanned(robot):
    goals = np.array([[0.45, 0.2, 0.45]])
    q_goal = robot.q_ready + np.array([0.3, -0.2, 0.2, 0.1, -0.3, 0.2, 0.4])
    plan = Plan.build(robot, robot.q_ready, q_goal[None], goals, space="joint", time_step=1e-3,
                      segment_duration=0.5, hold=0.0)  # fmt: skip
    from kinodyn.model.rotations import log_so3

    assert len(plan) == 500 and plan.space == "joint"
    for i in (0, 77, 499):
        np.testing.assert_allclose(plan.R[i], robot.pose(plan.q[i])[:3, :3], atol=1e-12)
    w_fd = log_so3(plan.R[2:] @ np.swapaxes(plan.R[:-2], 1, 2)) / 2e-3
    np.testing.assert_allclose(plan.w[1:-1], w_fd, atol=2e-4)
    assert np.abs(plan.w).max() > 0.5
    assert np.isnan(plan.ddp).all() and np.isnan(plan.dw).all()
    assert plan.ddp.shape == plan.dw.shape == plan.dp.shape == plan.w.shape == (500, 3)
    assert np.array_equal(plan.goals, goals) and plan.goals.dtype == np.float64


def _two_goals(robot, T):
    q_goals = np.array([robot.q_ready + [0.6, -0.3, 0.5, 0.4, -0.6, 0.5, 0.8],
                        robot.q_ready + [-0.2, 0.2, -0.3, 0.1, 0.4, -0.3, -0.5]])  # fmt: skip
    p = np.array([robot.position(q) for q in q_goals])
    return Plan.build(robot, robot.q_ready, q_goals, p, space="joint", time_step=1e-3,
                      segment_duration=T, hold=0.1)  # fmt: skip


def test_a_plan_s_demands_on_the_arm_and_the_stretch_that_meets_them(robot):
    """Red team 34.6: |θ̇_d| / limit scales as 1/T, the torque by inverse dynamics along the
    plan, and stretching every segment by the reported factor brings both within limits."""
    from kinodyn.loop.plan_limits import check_plan

    slow, fast = (
        check_plan(robot, _two_goals(robot, 2.0)),
        check_plan(robot, _two_goals(robot, 0.2)),
    )
    assert slow.within and not fast.within
    assert fast.velocity_ratio == pytest.approx(10 * slow.velocity_ratio, rel=1e-3)
    plan = _two_goals(robot, 0.2)  # the peak: 1.875·Δθ/T on the joint with the largest Δθ/v
    dtheta = np.abs(np.diff(np.vstack([robot.q_ready, plan.q[[200, -1]]]), axis=0))  # goals
    assert fast.velocity_ratio == pytest.approx(
        (1.875 * dtheta / 0.2 / robot.limits.velocity).max(), rel=1e-3
    )
    i = int(np.argmax(np.abs(plan.dq).max(axis=0) / robot.limits.velocity))
    assert fast.velocity_joint == robot.joint_names[i] and fast.velocity_segment in (1, 2)
    k = 37  # the torque ratio is the inverse dynamics' at the worst sampled tick, or more
    tau = robot.inverse_dynamics(plan.q[k * 5], plan.dq[k * 5], plan.ddq[k * 5])
    assert fast.torque_ratio >= (np.abs(tau) / robot.limits.effort).max() - 1e-12
    stretched = check_plan(robot, _two_goals(robot, 0.2 * fast.stretch * 1.001))
    assert stretched.within and stretched.velocity_ratio == pytest.approx(1 / 1.001, rel=2e-3)
    assert "segment" in fast.describe() and "velocity limit" in fast.describe()

"""The per-tick plan: what each tick's reference holds."""

from __future__ import annotations

import numpy as np

from kinodyn.plan import Plan


def test_a_joint_plan_s_hand_reference_is_fk_of_the_joint_reference(robot):
    """p_d = p_WE(q_d) and ṗ_d = J(q_d) q̇_d — checked against finite differences of p_d."""
    goals = np.array([[0.45, 0.25, 0.45], [0.55, -0.2, 0.3]])
    from kinodyn.ik import IKSolver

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

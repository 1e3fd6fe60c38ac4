"""Quintic profile, segments and goal sequences."""

from __future__ import annotations

import numpy as np
import pytest

from kinodyn.errors import InvalidInputError
from kinodyn.model.trajectory import CartesianSegment, GoalSequence, JointSegment, quintic


@pytest.mark.parametrize("T", [0.5, 5.0, 13.0])
def test_quintic_meets_its_six_boundary_conditions(T):
    s, ds, dds = quintic(np.array([0.0, T]), T)
    assert s.tolist() == [0.0, 1.0]
    assert ds.tolist() == [0.0, 0.0]
    assert dds.tolist() == [0.0, 0.0]


def test_quintic_derivatives_match_finite_differences():
    T, h = 5.0, 1e-6
    t = np.linspace(0.01, T - 0.01, 97)
    s, ds, dds = quintic(t, T)
    sp, dsp, _ = quintic(t + h, T)
    sm, dsm, _ = quintic(t - h, T)
    np.testing.assert_allclose((sp - sm) / (2 * h), ds, atol=1e-8)
    np.testing.assert_allclose((dsp - dsm) / (2 * h), dds, atol=1e-7)


def test_joint_segment_is_the_seed_formula():
    a, b = np.zeros(7), np.arange(7.0)
    seg = JointSegment(a, b, 5.0)
    q, dq, ddq = seg.sample(np.array([0.0, 2.5, 5.0]))
    np.testing.assert_allclose(q[1], 0.5 * b)  # s(1/2) = 1/2 by symmetry
    np.testing.assert_allclose(q[2], b)
    assert np.all(dq[[0, 2]] == 0) and np.all(ddq[[0, 2]] == 0)


def test_cartesian_segment_moves_on_the_straight_line():
    seg = CartesianSegment([0.3, 0.0, 0.5], [0.5, 0.2, 0.3], 2.0)
    p, _, _ = seg.sample(np.linspace(0, 2, 41))
    d = seg.p_goal - seg.p_start
    rel = p - seg.p_start
    cross = np.cross(rel, d)
    assert np.abs(cross).max() <= 1e-15


def test_goal_sequence_visits_every_goal_and_holds():
    start = np.zeros(3)
    goals = np.array([[1.0, 0, 0], [1.0, 1.0, 0], [0, 1.0, 1.0]])
    seq = GoalSequence(start, goals, segment_duration=2.0, hold=1.0)
    assert seq.duration == 7.0
    x, dx, _ = seq.sample(np.array([2.0, 4.0, 6.0, 6.5, 7.0]))
    np.testing.assert_allclose(x[0], goals[0])
    np.testing.assert_allclose(x[1], goals[1])
    np.testing.assert_allclose(x[2:], np.tile(goals[2], (3, 1)))
    assert np.all(dx == 0)
    # continuity across a switch
    x_before, _, _ = seq.sample(np.array([2.0 - 1e-9]))
    np.testing.assert_allclose(x_before[0], goals[0], atol=1e-12)


@pytest.mark.parametrize("T", [0.0, -1.0, np.nan])
def test_bad_durations_are_rejected(T):
    with pytest.raises(InvalidInputError, match="duration"):
        GoalSequence(np.zeros(3), np.ones((1, 3)), segment_duration=T)
    with pytest.raises(InvalidInputError, match="duration"):
        quintic(0.0, T)


def test_segments_name_the_bad_argument():
    """A user's mistake is reported with the argument's name and unit (what they must fix)."""
    from kinodyn.errors import InvalidInputError

    for make, name in (
        (lambda: JointSegment([0.0, 0.1], [0.0, 0.1, 0.2], 1.0), "q_goal"),
        (lambda: JointSegment([[0.0]], [0.0], 1.0), "q_start"),
        (lambda: JointSegment([0.0], [1.0], 0.0), "duration"),
        (lambda: JointSegment([0.0], [1.0], -1.0), "duration"),
        (lambda: CartesianSegment([0.0, 0.1], [0.0, 0.1, 0.2], 1.0), "p_start"),
        (lambda: CartesianSegment([0.0, 0.1, 0.2], [0.0, float("nan"), 0.2], 1.0), "p_goal"),
        (lambda: CartesianSegment([0.0, 0.1, 0.2], [0.0, 0.1, 0.2], 0.0), "duration"),
        (lambda: GoalSequence([0.0, 0.0], [[1.0, 1.0]], 0.0), "segment_duration"),
        (lambda: GoalSequence([0.0, 0.0], [[1.0, 1.0]], 1.0, -0.5), "hold"),
        (lambda: GoalSequence([0.0, 0.0], np.zeros((0, 2)), 1.0), "waypoints"),
        (lambda: GoalSequence([0.0, 0.0], [[1.0, 1.0, 1.0]], 1.0), "waypoints"),
    ):
        with pytest.raises(InvalidInputError, match=rf"^{name}\b"):  # the message starts with it
            make()
    for make in (JointSegment, CartesianSegment):  # the unit is in the message; 0.5 s is fine
        with pytest.raises(InvalidInputError, match=r"expected > 0.0 s, received -1.0 s"):
            make([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], -1.0)
        assert make([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 0.5).duration == 0.5
    seg = JointSegment([0, 1], [2, 3], 2)  # integers become float arrays of their own
    assert seg.q_start.dtype == np.float64 and seg.q_goal.tolist() == [2.0, 3.0]
    cart = CartesianSegment([0, 0, 1], [1, 0, 1], 1)
    assert all(
        isinstance(v, np.ndarray) and v.dtype == np.float64 for v in (cart.p_start, cart.p_goal)
    )
    seq = GoalSequence([0, 0], [[1, 1]], 1)
    assert seq.start.dtype == np.float64 and seq.waypoints.dtype == np.float64


def test_timing_messages_state_the_unit_and_times_before_a_segment_hold_its_start():
    from kinodyn.errors import InvalidInputError
    from kinodyn.model.trajectory import GoalSequence, quintic

    with pytest.raises(InvalidInputError, match=r"^duration: expected > 0\.0 s, received 0\.0 s$"):
        quintic(0.5, 0.0)
    with pytest.raises(InvalidInputError, match=r"^segment_duration: expected > 0\.0 s, "
                       r"received 0\.0 s$"):  # fmt: skip
        GoalSequence(np.zeros(2), np.ones((1, 2)), segment_duration=0.0)
    with pytest.raises(InvalidInputError, match=r"^hold: expected >= 0\.0 s, received -1\.0 s$"):
        GoalSequence(np.zeros(2), np.ones((1, 2)), segment_duration=1.0, hold=-1.0)
    with pytest.raises(InvalidInputError, match=r"^start\b"):
        GoalSequence([0.0, np.nan], np.ones((1, 2)), segment_duration=1.0)
    s, ds, dds = quintic(np.array([-0.5, -1e-3]), 2.0)  # before the segment: at rest at its start
    assert np.array_equal(s, [0.0, 0.0]) and not ds.any() and not dds.any()
    seq = GoalSequence(np.zeros(2), np.array([[1.0, 2.0], [3.0, 1.0]]), segment_duration=1.0)
    x, dx, ddx = seq.sample(np.array([-0.3, 0.0]))
    assert np.array_equal(x, np.zeros((2, 2))) and not dx.any() and not ddx.any()
    assert seq.segment_index(np.array([-0.3, 0.2, 1.0, 7.0])).tolist() == [0, 0, 1, 1]

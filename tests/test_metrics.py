"""Tracking metrics on synthetic traces whose answers are known."""

from __future__ import annotations

import numpy as np
import pytest

from kinodyn.metrics import straight_line_deviation, tracking_metrics
from kinodyn.trace import Trace


def test_straight_line_deviation():
    start, goal = np.zeros(3), np.array([1.0, 0.0, 0.0])
    x = np.array([[0.0, 0.0, 0.0], [0.5, 0.02, 0.0], [1.0, 0.0, -0.01], [1.2, 0.0, 0.0]])
    assert straight_line_deviation(x, start, goal) == pytest.approx(0.2)  # past the goal counts
    assert straight_line_deviation(x[:3], start, goal) == pytest.approx(0.02)


def test_tracking_metrics_of_a_synthetic_run():
    n = 2000
    trace = Trace.allocate(
        n,
        7,
        {"complete": True, "switch_times": [0.0, 1.0], "goals": [[0.1, 0.0, 0.0], [0.1, 0.1, 0.0]]},
    )
    a = trace.arrays
    a["t"][:] = np.arange(n) * 1e-3
    a["q_d"][:] = 0.0
    a["q"][:, 0] = 0.01  # a constant 0.01 rad error on one joint
    first = a["t"] < 1.0
    a["x_d"][first] = [[0.1 * min(t, 1.0), 0.0, 0.0] for t in a["t"][first]]
    a["x_d"][~first] = [[0.1, 0.1 * min(t - 1.0, 1.0), 0.0] for t in a["t"][~first]]
    a["x"][:] = a["x_d"] + [0.0, 0.0, 0.002]  # 2 mm above the path
    a["x"][-1] = [0.1, 0.1, 0.0005]  # ends within 1 mm of goal 2
    m = tracking_metrics(trace, np.zeros(7), np.full(7, 87.0))
    assert m["joint_error_max_rad"] == pytest.approx(0.01)
    assert m["joint_error_rms_rad"] == pytest.approx(0.01 / np.sqrt(7))
    assert m["ee_error_max_m"] == pytest.approx(0.002)
    g1, g2 = m["goals"]
    assert g1["final_error_m"] == pytest.approx(np.hypot(0.1 * 0.001, 0.002), rel=1e-6)
    assert not g1["reached"] and g2["reached"]
    assert g1["straight_line_deviation_m"] == pytest.approx(0.002)
    assert m["posture_distance_mean_rad"] == pytest.approx(0.01)
    assert m["torque_saturated_fraction"] == 0.0

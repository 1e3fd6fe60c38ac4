"""Tracking metrics on synthetic traces whose answers are known."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from kinodyn.loop.trace import Trace
from kinodyn.study.metrics import straight_line_deviation, tracking_metrics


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


# --- every metric against a second, per-tick computation written independently -------------


def _reference_metrics(a, meta, rest, effort, lim):
    """The metrics by explicit loops over ticks and goals (no shared helper with kinodyn)."""
    import math

    t = a["t"]
    n, nq = a["q"].shape
    ref = {}
    sq = [(a["q"][i, j] - a["q_d"][i, j]) ** 2 for i in range(n) for j in range(nq)]
    ref["joint_error_rms_rad"] = math.sqrt(sum(sq) / len(sq))
    ref["joint_error_max_rad"] = max(math.sqrt(s) for s in sq)
    ex = [math.dist(a["x"][i], a["x_d"][i]) for i in range(n)]
    ref["ee_error_rms_m"] = math.sqrt(sum(e * e for e in ex) / n)
    ref["ee_error_max_m"] = max(ex)
    from scipy.spatial.transform import Rotation

    eo = [
        (Rotation.from_quat(a["quat"][i]).inv() * Rotation.from_quat(a["quat_d"][i])).magnitude()
        for i in range(n)
    ]
    ref["orientation_error_rms_rad"] = math.sqrt(sum(e * e for e in eo) / n)
    ref["orientation_error_max_rad"] = max(eo)
    switch = meta["switch_times"]
    goals = []
    for k, goal in enumerate(meta["goals"]):
        first = next((i for i in range(n) if t[i] >= switch[k]), None) if k < len(switch) else None
        if first is None:
            goals.append({"simulated": False, "reached": False})
            continue
        nxt = switch[k + 1] if k + 1 < len(switch) else math.inf
        last = max(i for i in range(n) if t[i] < nxt)
        start = np.array(a["x_d"][first])
        d = np.array(goal) - start
        dev = 0.0
        for i in range(first, last + 1):
            s = min(max(float((a["x"][i] - start) @ d / (d @ d)), 0.0), 1.0)
            dev = max(dev, math.dist(a["x"][i], start + s * d))
        final = math.dist(a["x"][last], goal)
        goals.append(
            {
                "simulated": True,
                "final_error_m": final,
                "reached": final <= 1e-3,
                "straight_line_deviation_m": dev,
                "final_orientation_error_rad": eo[last],
            }
        )
    ref["goals"] = goals
    ref["posture_distance_mean_rad"] = sum(math.dist(a["q"][i], rest) for i in range(n)) / n
    ref["posture_distance_final_rad"] = math.dist(a["q"][-1], rest)
    ref["joint_path_length_rad"] = sum(math.dist(a["q"][i + 1], a["q"][i]) for i in range(n - 1))
    ref["torque_saturated_fraction"] = (
        sum(any(abs(a["tau_cmd"][i, j]) > effort[j] for j in range(nq)) for i in range(n)) / n
    )
    ref["torque_max_ratio_to_limit"] = max(
        abs(a["tau_motor"][i, j]) / effort[j] for i in range(n) for j in range(nq)
    )
    tol = 1e-6
    at = [
        [
            a["q"][i, j] <= lim.lower[j] + tol or a["q"][i, j] >= lim.upper[j] - tol
            for j in range(nq)
        ]
        for i in range(n)
    ]
    ratio = [
        [abs(a["dq"][i, j]) / lim.velocity[j] if lim.velocity[j] > 0 else 0.0 for j in range(nq)]
        for i in range(n)
    ]
    ref["limits"] = {
        "ticks": n,
        "position_limit_ticks": [sum(at[i][j] for i in range(n)) for j in range(nq)],
        "position_limit_ticks_any": sum(any(row) for row in at),
        "stop_torque_max_Nm": [max(abs(a["tau_limit"][i, j]) for i in range(n)) for j in range(nq)],
        "velocity_peak_rad_s": [max(abs(a["dq"][i, j]) for i in range(n)) for j in range(nq)],
        "velocity_limit_rad_s": list(lim.velocity),
        "velocity_peak_ratio_to_limit": max(max(r) for r in ratio),
        "velocity_over_limit_ticks": [sum(ratio[i][j] > 1.0 for i in range(n)) for j in range(nq)],
        "torque_saturated_ticks": [
            sum(abs(a["tau_cmd"][i, j]) > lim.effort[j] for i in range(n)) for j in range(nq)
        ],
    }
    return ref


def _random_run(rng, n=240, nq=4, goals=3, switch=(0.0, 0.07, 0.15)):
    from kinodyn.model.robot import JointLimits

    meta = {"complete": False, "stop_reason": "a test", "switch_times": list(switch)}
    meta["goals"] = rng.uniform(-0.3, 0.3, (goals, 3)).tolist()
    trace = Trace.allocate(n, nq, meta)
    a = trace.arrays
    a["t"][:] = np.arange(n) * 1e-3 + 0.0005  # ticks between the switch times
    for k in ("q", "q_d", "dq", "tau_cmd", "tau_motor", "tau_limit"):
        a[k][:] = rng.normal(0, 1, (n, nq))
    a["x_d"][:] = rng.normal(0, 0.2, (n, 3))
    a["x"][:] = a["x_d"] + rng.normal(0, 0.01, (n, 3))
    q = rng.normal(size=(n, 4))
    a["quat"][:] = q / np.linalg.norm(q, axis=1, keepdims=True)
    qd = a["quat"] + rng.normal(0, 0.05, (n, 4))
    a["quat_d"][:] = qd / np.linalg.norm(qd, axis=1, keepdims=True)
    lim = JointLimits(
        lower=np.array([-1.0, -0.5, -2.0, -1e9]),
        upper=np.array([1.0, 0.5, 2.0, 1e9]),
        velocity=np.array([1.5, 0.0, 2.5, 0.8]),  # joint 1 has no velocity limit
        effort=np.array([1.2, 2.0, 0.9, 1.5]),
    )
    return trace, lim


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_every_metric_agrees_with_a_per_tick_computation(seed):
    rng = np.random.default_rng(seed)
    trace, lim = _random_run(rng)
    a = trace.arrays
    # make one goal reached, one missed by a hair, and put joints exactly around the tolerance
    a["x"][69] = np.array(trace.meta["goals"][0]) + [0.0, 0.0, 0.999e-3]  # last tick < 0.07 s
    a["x"][149] = np.array(trace.meta["goals"][1]) + [1.001e-3, 0.0, 0.0]
    a["q"][5, 0] = 1.0 - 0.5e-6  # within the tolerance of the upper limit
    a["q"][6, 0] = 1.0 - 2e-6  # not
    a["q"][7, 2] = -2.0 + 0.5e-6
    a["q"][8, 2] = -2.0 + 2e-6
    a["dq"][9, 0] = 1.5  # exactly at the velocity limit: not over it
    a["tau_cmd"][10, 1] = 2.0  # exactly at the effort limit: not saturated
    a["q"][11, 1] = lim.lower[1] + 1e-6  # exactly at the tolerance: at the limit
    a["q"][12, 2] = lim.upper[2] - 1e-6
    a["dq"][13, 1] = 0.0  # 0/0 where a joint has no velocity limit, without a warning
    effort = np.array([1.1, 2.2, 1.0, 1.3])
    a["tau_cmd"][14] = [0.0, 0.0, effort[2], 0.0]  # exactly at the limit: not saturated
    a["x"][68] += [3.0, 0.0, 0.0]  # far off the line on a segment's second-last tick
    a["x"][70] += [0.0, 4.0, 0.0]  # and on the next segment's first tick
    rest = rng.normal(size=4)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m = tracking_metrics(trace, rest, effort, lim)
    ref = _reference_metrics(a, trace.meta, rest, effort, lim)
    assert m["complete"] is False and m["stop_reason"] == "a test" and m["ticks"] == 240
    for key in (
        "joint_error_rms_rad",
        "joint_error_max_rad",
        "ee_error_rms_m",
        "ee_error_max_m",
        "orientation_error_rms_rad",
        "orientation_error_max_rad",
        "posture_distance_mean_rad",
        "posture_distance_final_rad",
        "joint_path_length_rad",
        "torque_saturated_fraction",
        "torque_max_ratio_to_limit",
    ):
        assert m[key] == pytest.approx(ref[key], rel=1e-9, abs=1e-12), key
    assert len(m["goals"]) == 3 and m["goals_total"] == 3
    for got, want, goal in zip(m["goals"], ref["goals"], trace.meta["goals"], strict=True):
        assert got["goal"] == goal
        assert got["simulated"] is want["simulated"] and got["reached"] is want["reached"]
        for key in ("final_error_m", "straight_line_deviation_m", "final_orientation_error_rad"):
            assert got[key] == pytest.approx(want[key], rel=1e-9, abs=1e-12), key
    assert [g["reached"] for g in m["goals"]][:2] == [True, False]
    assert m["goals_reached"] == sum(g["reached"] for g in ref["goals"])
    assert m["straight_line_deviation_max_m"] == pytest.approx(
        max(g["straight_line_deviation_m"] for g in ref["goals"]), rel=1e-12
    )
    assert m["limits"].keys() == ref["limits"].keys()
    for key, want in ref["limits"].items():
        assert m["limits"][key] == pytest.approx(want, rel=1e-12), key
    assert m["position_limit_ticks_any"] == ref["limits"]["position_limit_ticks_any"]
    assert m["velocity_peak_ratio_to_limit"] == ref["limits"]["velocity_peak_ratio_to_limit"]
    assert all(type(v) is int for v in m["limits"]["position_limit_ticks"])
    for key in ("torque_saturated_ticks", "velocity_over_limit_ticks"):
        assert all(type(v) is int for v in m["limits"][key]), key


def test_a_complete_run_on_goals_without_switch_times_reached_at_exactly_the_tolerance():
    """Goals stored as integers (JSON) still give float results; one goal and no switch times
    means one segment from t = 0; a hand exactly 1 mm from the goal has reached it."""
    trace = Trace.allocate(30, 2, {"complete": True, "goals": [[0, 1, 0]]})
    a = trace.arrays
    a["t"][:] = np.arange(30) * 1e-3
    a["x"][:] = [0.0, 1.0, 1e-3]
    a["x_d"][:] = [0.0, 1.0, 0.0]
    a["x"][0] = a["x_d"][0] = [0.0, 0.0, 0.0]  # the segment starts at the origin
    m = tracking_metrics(trace, np.zeros(2), np.ones(2))
    assert m["complete"] is True
    (g,) = m["goals"]
    assert g["goal"] == [0.0, 1.0, 0.0] and all(type(c) is float for c in g["goal"])
    assert g["final_error_m"] == 1e-3 and g["reached"] is True
    assert g["straight_line_deviation_m"] == pytest.approx(1e-3)


def test_deviation_from_a_zero_length_segment_is_the_distance_from_its_point():
    p = np.array([0.1, -0.2, 0.3])
    x = p + np.array([[0.0, 0.0, 0.0], [0.03, 0.0, 0.04], [0.0, -0.01, 0.0]])
    assert straight_line_deviation(x, p, p.copy()) == pytest.approx(0.05, rel=1e-12)


def test_goals_a_run_never_reached_are_not_simulated():
    """A run stopped early: the third segment starts after the last tick, a fourth has no switch."""
    rng = np.random.default_rng(5)
    trace, lim = _random_run(rng, n=100, goals=4, switch=(0.0, 0.05, 0.5))
    m = tracking_metrics(trace, np.zeros(4), np.ones(4), lim)
    ref = _reference_metrics(trace.arrays, trace.meta, np.zeros(4), np.ones(4), lim)
    assert [g["simulated"] for g in m["goals"]] == [True, True, False, False]
    assert [g["simulated"] for g in ref["goals"][:3]] == [True, True, False]
    assert m["goals"][1]["final_error_m"] == pytest.approx(ref["goals"][1]["final_error_m"])
    assert m["goals"][2] == {"goal": trace.meta["goals"][2], "simulated": False, "reached": False}
    assert m["goals_total"] == 4 and "straight_line_deviation_max_m" not in m


def test_metrics_without_orientations_stop_torques_or_ticks():
    rng = np.random.default_rng(3)
    trace, lim = _random_run(rng)
    for k in ("quat", "quat_d", "tau_limit"):
        del trace.arrays[k]
    trace.arrays["dq"] *= 0.1 / np.abs(trace.arrays["dq"]).max()  # every joint below its limit
    m = tracking_metrics(trace, np.zeros(4), np.ones(4), lim)
    dq = np.abs(trace.arrays["dq"][:, [0, 2, 3]])  # the joints with a velocity limit
    assert m["velocity_peak_ratio_to_limit"] == pytest.approx((dq / [1.5, 2.5, 0.8]).max())
    assert "orientation_error_rms_rad" not in m and "orientation_error_max_rad" not in m
    assert all("final_orientation_error_rad" not in g for g in m["goals"])
    assert m["limits"]["stop_torque_max_Nm"] == [0.0] * 4
    assert "limits" not in tracking_metrics(trace, np.zeros(4), np.ones(4))
    empty = trace.truncated(0)
    assert tracking_metrics(empty, np.zeros(4), np.ones(4), lim) == {
        "complete": False,
        "stop_reason": "a test",
        "ticks": 0,
    }
    from kinodyn.study.metrics import limit_events

    assert limit_events(empty, lim) == {"ticks": 0}


def test_a_trace_without_goal_metadata_has_no_goals():
    trace = Trace.allocate(10, 2, {})
    trace.arrays["t"][:] = np.arange(10) * 1e-3
    m = tracking_metrics(trace, np.zeros(2), np.ones(2))
    assert m["goals"] == [] and m["goals_reached"] == 0 and m["complete"] is False
    assert m["stop_reason"] == ""

"""Numbers that summarise a tracking run, computed from its trace alone."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..loop.trace import Trace
from ..model.rotations import quaternion_to_matrix, rotation_angle

#: A goal counts as reached when the hand ends its segment within this distance [m].
GOAL_TOLERANCE = 1e-3


def _segment_ends(t: np.ndarray, switch_times: np.ndarray) -> np.ndarray:
    """Index of the last tick of each segment (the tick before the next switch, or the end)."""
    ends = [int(np.searchsorted(t, s, side="left")) - 1 for s in switch_times[1:]]
    return np.array([*ends, len(t) - 1], dtype=int)


def straight_line_deviation(x: np.ndarray, start: np.ndarray, goal: np.ndarray) -> float:
    """Largest distance [m] of the points ``x`` (N, 3) from the segment start → goal."""
    d = goal - start
    length2 = float(d @ d)
    if length2 == 0.0:
        return float(np.linalg.norm(x - start, axis=1).max())
    s = np.clip((x - start) @ d / length2, 0.0, 1.0)
    return float(np.linalg.norm(x - (start + s[:, None] * d), axis=1).max())


#: A joint within this distance of a position limit [rad] counts as at the limit.
LIMIT_TOLERANCE = 1e-6


def limit_events(trace: Trace, limits: Any) -> dict[str, Any]:
    """How a run met the joint limits, per joint (lists of nq values) and in total.

    Args:
        trace: the run.
        limits: a :class:`~kinodyn.model.robot.JointLimits` (lower, upper [rad], velocity [rad/s],
            effort [N·m]).

    Keys: ``position_limit_ticks`` (ticks at or past a position limit, within
    :data:`LIMIT_TOLERANCE`), ``position_limit_ticks_any`` (ticks with any joint there),
    ``stop_torque_max_Nm`` (largest torque a joint stop applied; 0 where the trace does not
    record it), ``velocity_peak_rad_s``, ``velocity_limit_rad_s``,
    ``velocity_peak_ratio_to_limit`` (largest |q̇|/limit over joints), ``velocity_over_limit_ticks``,
    ``torque_saturated_ticks`` (|τ_cmd| above the effort limit), ``ticks``.
    """
    q, dq = trace.q, trace.dq
    n = len(trace.t)
    if n == 0:
        return {"ticks": 0}
    lower, upper = np.asarray(limits.lower), np.asarray(limits.upper)
    at = (q <= lower + LIMIT_TOLERANCE) | (q >= upper - LIMIT_TOLERANCE)
    vel_limit = np.asarray(limits.velocity, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(vel_limit > 0, np.abs(dq) / vel_limit, 0.0)
    tau_limit = trace.arrays.get("tau_limit")
    stop = np.abs(tau_limit).max(axis=0) if tau_limit is not None else np.zeros(q.shape[1])
    return {
        "ticks": int(n),
        "position_limit_ticks": at.sum(axis=0).astype(int).tolist(),
        "position_limit_ticks_any": int(at.any(axis=1).sum()),
        "stop_torque_max_Nm": stop.tolist(),
        "velocity_peak_rad_s": np.abs(dq).max(axis=0).tolist(),
        "velocity_limit_rad_s": vel_limit.tolist(),
        "velocity_peak_ratio_to_limit": float(ratio.max()),
        "velocity_over_limit_ticks": (ratio > 1.0).sum(axis=0).astype(int).tolist(),
        "torque_saturated_ticks": (np.abs(trace.tau_cmd) > np.asarray(limits.effort))
        .sum(axis=0)
        .astype(int)
        .tolist(),
    }


def tracking_metrics(
    trace: Trace, rest_posture: np.ndarray, effort_limit: np.ndarray, limits: Any = None
) -> dict[str, Any]:
    """Tracking errors, per-goal results, path and posture measures of a run.

    Keys (units in the name's suffix): ``joint_error_rms_rad``, ``joint_error_max_rad``,
    ``ee_error_rms_m``, ``ee_error_max_m``, ``goals`` (per goal: final error to the goal, reached,
    largest deviation from the straight line), ``posture_distance_mean_rad``,
    ``joint_path_length_rad``, ``torque_saturated_fraction``, ``complete``; for a trace that
    records orientations, ``orientation_error_rms_rad`` and ``orientation_error_max_rad`` (the
    angle between R_WE and the plan's R_d per tick; for a position-only controller on position
    goals that is how far the hand turned from its start orientation) and per goal
    ``final_orientation_error_rad``; with ``limits``
    (:class:`~kinodyn.model.robot.JointLimits`) also ``limits`` (see :func:`limit_events`) and
    ``position_limit_ticks_any`` and ``velocity_peak_ratio_to_limit`` at the top level.
    """
    t, q, q_d, x, x_d = trace.t, trace.q, trace.q_d, trace.x, trace.x_d
    meta = trace.meta
    out: dict[str, Any] = {
        "complete": bool(meta.get("complete", False)),
        "stop_reason": meta.get("stop_reason", ""),
        "ticks": int(len(t)),
    }
    if len(t) == 0:
        return out
    dq_err = q - q_d
    ex = np.linalg.norm(x - x_d, axis=1)
    out["joint_error_rms_rad"] = float(np.sqrt(np.mean(dq_err**2)))
    out["joint_error_max_rad"] = float(np.abs(dq_err).max())
    out["ee_error_rms_m"] = float(np.sqrt(np.mean(ex**2)))
    out["ee_error_max_m"] = float(ex.max())
    eo = None
    if trace.has_orientation:
        eo = rotation_angle(quaternion_to_matrix(trace.quat), quaternion_to_matrix(trace.quat_d))
        out["orientation_error_rms_rad"] = float(np.sqrt(np.mean(eo**2)))
        out["orientation_error_max_rad"] = float(eo.max())
    switch = np.asarray(meta.get("switch_times", [0.0]), dtype=float)
    turn_tolerance = meta.get("orientation_tolerance_rad") if meta.get("pose_goals") else None
    goals = np.asarray(meta.get("goals", []), dtype=float).reshape(-1, 3)
    ends = _segment_ends(t, switch)
    starts_idx = [int(np.searchsorted(t, s, side="left")) for s in switch]
    per_goal = []
    for k, goal in enumerate(goals):
        if k >= len(ends) or starts_idx[k] >= len(t):
            per_goal.append({"goal": goal.tolist(), "simulated": False, "reached": False})
            continue
        end = ends[k]
        seg = slice(starts_idx[k], end + 1)
        start_p = x_d[starts_idx[k]]
        final = float(np.linalg.norm(x[end] - goal))
        per_goal.append(
            {
                "goal": goal.tolist(),
                "simulated": True,
                "final_error_m": final,
                "reached": final <= GOAL_TOLERANCE,
                "straight_line_deviation_m": straight_line_deviation(x[seg], start_p, goal),
            }
        )
        if eo is not None:
            per_goal[-1]["final_orientation_error_rad"] = float(eo[end])
            if turn_tolerance is not None:  # a pose goal: its orientation too
                per_goal[-1]["reached"] &= bool(eo[end] <= turn_tolerance)
    out["goals"] = per_goal
    out["goals_reached"] = int(sum(g["reached"] for g in per_goal))
    out["goals_total"] = len(per_goal)
    if per_goal and all(g["simulated"] for g in per_goal):
        out["straight_line_deviation_max_m"] = max(g["straight_line_deviation_m"] for g in per_goal)
    posture = np.linalg.norm(q - rest_posture, axis=1)
    out["posture_distance_mean_rad"] = float(posture.mean())
    out["posture_distance_final_rad"] = float(posture[-1])
    out["joint_path_length_rad"] = float(np.linalg.norm(np.diff(q, axis=0), axis=1).sum())
    sat = np.any(np.abs(trace.tau_cmd) > effort_limit, axis=1)
    out["torque_saturated_fraction"] = float(sat.mean())
    out["torque_max_ratio_to_limit"] = float((np.abs(trace.tau_motor) / effort_limit).max())
    if limits is not None:
        events = limit_events(trace, limits)
        out["limits"] = events
        out["position_limit_ticks_any"] = events["position_limit_ticks_any"]
        out["velocity_peak_ratio_to_limit"] = events["velocity_peak_ratio_to_limit"]
    return out

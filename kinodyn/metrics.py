"""Numbers that summarise a tracking run, computed from its trace alone."""

from __future__ import annotations

from typing import Any

import numpy as np

from .trace import Trace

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


def tracking_metrics(
    trace: Trace, rest_posture: np.ndarray, effort_limit: np.ndarray
) -> dict[str, Any]:
    """Tracking errors, per-goal results, path and posture measures of a run.

    Keys (units in the name's suffix): ``joint_error_rms_rad``, ``joint_error_max_rad``,
    ``ee_error_rms_m``, ``ee_error_max_m``, ``goals`` (per goal: final error to the goal, reached,
    largest deviation from the straight line), ``posture_distance_mean_rad``,
    ``joint_path_length_rad``, ``torque_saturated_fraction``, ``complete``.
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
    switch = np.asarray(meta.get("switch_times", [0.0]), dtype=float)
    goals = np.asarray(meta.get("goals", []), dtype=float).reshape(-1, 3)
    ends = _segment_ends(t, switch)
    starts_idx = [int(np.searchsorted(t, s, side="left")) for s in switch]
    per_goal = []
    for k, goal in enumerate(goals):
        if k >= len(ends) or starts_idx[k] >= len(t):
            per_goal.append({"goal": goal.tolist(), "simulated": False, "reached": False})
            continue
        end = min(ends[k], len(t) - 1)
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
    return out

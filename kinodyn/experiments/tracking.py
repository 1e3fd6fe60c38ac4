"""Tracking experiments: a controller follows quintic segments through the reachable goals.

The plan follows the controller's declared reference: joint-space controllers follow the joint
quintics between IK solutions; Cartesian controllers follow straight hand lines through the
goal positions.
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np

from ..config import COMMON_TABLES, ExperimentConfig
from ..metrics import tracking_metrics
from ..plan import Plan
from ..rundir import RunFolder
from ..runner import RunInterrupted, run_closed_loop
from ..trace import Trace, load_trace
from .base import ExperimentKind, RunOptions
from .common import (
    base_meta,
    check_run_size,
    fmt,
    goals_of,
    make_plant,
    require,
    solve_goals,
    stopped,
)

TABLES = ("robot", "goals", "ik", "plant", "trajectory", "controller", "video")


def _plan(cfg: ExperimentConfig, robot: Any, opts: RunOptions) -> tuple[Plan, Any, np.ndarray]:
    goals = goals_of(cfg, opts.goals_file)
    ik = solve_goals(robot, cfg, goals)
    keep = ik.converged if cfg.goals.select == "reachable" else np.ones(len(goals), bool)
    require(bool(keep.any()), f"{cfg.name}: none of the {len(goals)} goals is reachable")
    tr = cfg.trajectory
    seconds = tr.segment_duration * int(keep.sum()) + tr.hold
    check_run_size(cfg.name, int(seconds / cfg.plant.time_step), robot.nq)
    plan = Plan.build(
        robot,
        robot.q_ready,
        ik.q[keep],
        goals[keep],
        space=cfg.controller.reference,
        time_step=cfg.plant.time_step,
        segment_duration=tr.segment_duration,
        hold=tr.hold,
    )
    return plan, ik, keep


def check(cfg: ExperimentConfig, opts: RunOptions) -> None:
    """Robot, goals, reachability, memory and the controller's gains against the robot."""
    robot = cfg.build_robot()
    goals = goals_of(cfg, opts.goals_file)
    ik = solve_goals(robot, cfg, goals)
    keep = ik.converged if cfg.goals.select == "reachable" else np.ones(len(goals), bool)
    require(bool(keep.any()), f"{cfg.name}: none of the {len(goals)} goals is reachable")
    tr = cfg.trajectory
    seconds = tr.segment_duration * int(keep.sum()) + tr.hold
    check_run_size(cfg.name, int(seconds / cfg.plant.time_step), robot.nq)
    cfg.controller.build(robot)


def run(cfg: ExperimentConfig, out: Path, opts: RunOptions) -> dict[str, Any]:
    robot = cfg.build_robot()
    controller = cfg.controller.build(robot)
    plan, ik, keep = _plan(cfg, robot, opts)
    meta = {
        **base_meta(cfg, robot),
        "space": plan.space,
        "switch_times": plan.switch_times.tolist(),
        "goals": plan.goals.tolist(),
        "goal_numbers": (np.flatnonzero(keep) + 1).tolist(),
        "ik_errors_m": ik.error[keep].tolist(),
        "controller": cfg.controller.type,
    }
    recorder = None
    video = opts.video or cfg.video.enabled
    with make_plant(cfg, robot, floor=video) as plant:
        if video:
            from ..video import VideoRecorder

            v = cfg.video
            recorder = VideoRecorder(v.fps, v.width, v.height, cfg.plant.time_step)
        failure: RunInterrupted | None = None
        try:
            trace = run_closed_loop(
                plant,
                controller,
                plan,
                meta=meta,
                progress=opts.progress,
                label=cfg.name,
                on_tick=recorder,
            )
        except RunInterrupted as exc:
            trace, failure = exc.trace, exc
        metrics = tracking_metrics(trace, cfg.controller.rest_posture(robot), robot.limits.effort)
        with RunFolder(out) as folder:
            folder.write_json("config.json", cfg.to_dict())
            trace.save(folder.path / "trace.npz")
            folder.write_json("metrics.json", metrics)
            plot(folder.path, folder.path / "figures", trace)
            if recorder is not None and recorder.frames:
                recorder.save(folder.path / "video")
            folder.commit()
    if failure is not None:
        raise stopped(cfg.name, failure, len(trace), out)
    if not trace.complete:  # ended on a non-finite torque or state
        raise stopped(cfg.name, trace.meta.get("stop_reason", "incomplete"), len(trace), out)
    return metrics


def plot(run_dir: Path, figures_dir: Path | None = None, trace: Trace | None = None) -> list[Path]:
    """The run's figures, from its trace alone, into ``figures_dir`` (``run_dir/figures``)."""
    from ..plots import tracking_figures

    run_dir = Path(run_dir)
    figures = Path(figures_dir) if figures_dir is not None else run_dir / "figures"
    return tracking_figures(trace if trace is not None else load_trace(run_dir), figures)


def headline(m: dict[str, Any]) -> str:
    flag = "" if m.get("complete") else "  INCOMPLETE"
    return (
        f"RMS hand error {fmt(m.get('ee_error_rms_m'), '.2f', 1e3)} mm, "
        f"goals reached {m.get('goals_reached', 0)}/{m.get('goals_total', 0)}{flag}"
    )


# ---------------------------------------------------------------------- report
#: What the comparisons report, with units and scale: metric key -> (label, scale, unit, fmt).
COMPARED = {
    "ee_error_rms_m": ("RMS hand error", 1e3, "mm", ".3f"),
    "ee_error_max_m": ("largest hand error", 1e3, "mm", ".2f"),
    "straight_line_deviation_max_m": ("largest deviation from the straight line", 1e3, "mm", ".2f"),
    "joint_path_length_rad": ("joint path length", 1.0, "rad", ".2f"),
    "posture_distance_mean_rad": ("mean distance to the rest posture θ̄", 1.0, "rad", ".3f"),
    "torque_max_ratio_to_limit": ("largest torque", 100.0, "% of its limit", ".0f"),
}
#: Config entries that never make two runs different experiments.
_IGNORED = {"name", "description", "source", "overrides", "video"}


def _flat(config: dict[str, Any]) -> dict[str, Any]:
    out = {}
    for table, values in config.items():
        if table in _IGNORED:
            continue
        if isinstance(values, dict):
            for k, v in values.items():
                out[f"{table}.{k}"] = v
        else:
            out[table] = values
    return out


def differences(a: dict[str, Any], b: dict[str, Any]) -> dict[str, tuple[Any, Any]]:
    """The config entries in which two runs differ: key -> (value in a, value in b)."""
    fa, fb = _flat(a), _flat(b)
    return {k: (fa.get(k), fb.get(k)) for k in sorted(set(fa) | set(fb)) if fa.get(k) != fb.get(k)}


def _trend(a: float, b: float) -> str:
    if not (np.isfinite(a) and np.isfinite(b)):
        return ""
    if abs(b - a) <= 1e-3 * max(abs(a), abs(b), 1e-12):
        return " (unchanged)"
    return " (up)" if b > a else " (down)"


def report(r: Any, runs: list[Any]) -> None:
    """Tracking results: a table of every tracking run, then each run with its parameters,
    numbers and figures, then comparisons of runs that differ in one or two settings."""
    from ..report import FIGURES

    r.h(2, "Tracking")
    rows = []
    for x in runs:
        m = x.metrics
        rows.append(
            [
                x.name,
                r.num(f"{x.name}.ee_error_rms_m", 1e3 * m["ee_error_rms_m"], ".3f"),
                r.num(f"{x.name}.ee_error_max_m", 1e3 * m["ee_error_max_m"], ".3f"),
                r.num(f"{x.name}.joint_error_rms_rad", m["joint_error_rms_rad"], ".4f"),
                f"{m.get('goals_reached', 0)}/{m.get('goals_total', 0)}",
                r.num(
                    f"{x.name}.straight_line_deviation_max_m",
                    1e3 * m["straight_line_deviation_max_m"],
                    ".2f",
                ),
                "yes" if m.get("complete") else "NO",
            ]
        )
    r.table(
        [
            "experiment",
            "RMS hand error [mm]",
            "max hand error [mm]",
            "RMS joint error vs IK plan [rad]",
            "goals reached (≤ 1 mm)",
            "max deviation from straight line [mm]",
            "complete",
        ],
        rows,
    )
    r.p(
        "Each error is against the run's own reference. For the Cartesian controllers the joint "
        "error is measured against the joint-space plan (quintic between IK solutions), which "
        "they do not follow: it shows how differently they move the joints, not a tracking failure."
    )
    for x in runs:
        m = x.metrics
        r.h(3, f"{x.name}: {x.description}" if x.description else x.name)
        if x.overrides and x.description:
            r.p("*The title is the experiment file's description; the overrides below change it.*")
        r.parameters(x, ("controller", "plant", "trajectory", "robot"))
        r.p(
            f"RMS hand error {fmt(m['ee_error_rms_m'], '.3f', 1e3)} mm, largest deviation from "
            f"the straight line between goals {fmt(m['straight_line_deviation_max_m'], '.2f', 1e3)} mm, "
            f"joint-space path length {fmt(m['joint_path_length_rad'], '.2f')} rad, mean distance "
            f"to the rest posture {fmt(m['posture_distance_mean_rad'], '.3f')} rad, largest torque "
            f"{fmt(m['torque_max_ratio_to_limit'], '.0f', 100)} % of its limit, goals reached "
            f"{m.get('goals_reached', 0)}/{m.get('goals_total', 0)}."
            + ("" if m.get("complete") else f" **Incomplete**: {m.get('stop_reason', '')}.")
        )
        for fname, caption in FIGURES:
            r.fig(x.folder / "figures" / fname, f"{x.name}: {caption}")
    _comparisons(r, runs)


def _comparisons(r: Any, runs: list[Any]) -> None:
    """Every pair of runs of one controller type that differ in one or two config entries: what
    changed and how each compared metric moved, from the numbers alone."""
    items = []
    for a, b in itertools.combinations(runs, 2):
        if a.controller_type() != b.controller_type():
            continue
        diff = differences(a.config, b.config)
        if not 1 <= len(diff) <= 2:
            continue
        what = ", ".join(f"`{k}` {_short(va)} → {_short(vb)}" for k, (va, vb) in diff.items())
        parts = []
        for key, (label, scale, unit, spec) in COMPARED.items():
            va, vb = scale * a.metrics[key], scale * b.metrics[key]
            parts.append(
                f"{label} {r.num(f'{a.name}.{key}', va, spec)} → "
                f"{r.num(f'{b.name}.{key}', vb, spec)} {unit}{_trend(va, vb)}"
            )
        goals = (
            f"goals reached {a.metrics.get('goals_reached', 0)}/{a.metrics.get('goals_total', 0)} "
            f"→ {b.metrics.get('goals_reached', 0)}/{b.metrics.get('goals_total', 0)}"
        )
        items.append(f"**{a.name} → {b.name}** ({what}): " + "; ".join([*parts, goals]) + ".")
    if items:
        r.h(3, "Comparisons")
        r.p(
            "Runs of the same controller whose configurations differ in one or two entries, "
            "with how each number moved (up / down) from the first run to the second:"
        )
        for it in items:
            r.p(it)


def _short(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, list):
        return "[" + ", ".join(_short(v) for v in value) + "]" if value else "(default)"
    return str(value)


KIND = ExperimentKind(
    name="tracking",
    tables={k: COMMON_TABLES[k] for k in TABLES},
    run=run,
    plot=lambda run_dir, figures_dir: plot(run_dir, figures_dir),
    headline=headline,
    report=report,
    check=check,
    description="a controller follows quintic segments through the reachable goals",
    order=20,
)

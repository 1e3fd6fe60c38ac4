"""Tracking experiments: a controller follows quintic segments through the reachable goals.

Joint-space controllers follow the joint quintics between IK solutions; Cartesian controllers
(resolved-rate, impedance) follow straight hand lines through the goal positions.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..config import ExperimentConfig
from ..metrics import tracking_metrics
from ..plan import Plan
from ..rundir import RunFolder
from ..runner import RunInterrupted, run_closed_loop
from ..trace import Trace, load_trace
from . import RunOptions
from .common import (
    base_meta,
    check_run_size,
    goals_of,
    make_plant,
    require,
    solve_goals,
    stopped,
)


def run(cfg: ExperimentConfig, out: Path, opts: RunOptions) -> dict[str, Any]:
    robot = cfg.build_robot()
    goals = goals_of(cfg, opts.goals_file)
    ik = solve_goals(robot, cfg, goals)
    keep = ik.converged if cfg.goals.select == "reachable" else np.ones(len(goals), bool)
    require(bool(keep.any()), f"{cfg.name}: none of the {len(goals)} goals is reachable")
    tr = cfg.trajectory
    seconds = tr.segment_duration * int(keep.sum()) + tr.hold
    check_run_size(cfg.name, int(seconds / cfg.plant.time_step), robot.nq)
    space = "joint" if cfg.controller.type == "joint-space" else "cartesian"
    plan = Plan.build(
        robot,
        robot.q_ready,
        ik.q[keep],
        goals[keep],
        space=space,
        time_step=cfg.plant.time_step,
        segment_duration=cfg.trajectory.segment_duration,
        hold=cfg.trajectory.hold,
    )
    controller = cfg.controller.build(robot)
    meta = {
        **base_meta(cfg),
        "space": space,
        "switch_times": plan.switch_times.tolist(),
        "goals": goals[keep].tolist(),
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
            plot(folder.path, trace)
            if recorder is not None and recorder.frames:
                recorder.save(folder.path / "video")
            folder.commit()
    if failure is not None:
        raise stopped(cfg.name, failure, len(trace), out)
    if not trace.complete:  # ended on a non-finite torque or state
        raise stopped(cfg.name, trace.meta.get("stop_reason", "incomplete"), len(trace), out)
    return metrics


def plot(run_dir: Path, trace: Trace | None = None, figures_dir: Path | None = None) -> list[Path]:
    from ..plots import tracking_figures

    run_dir = Path(run_dir)
    figures = Path(figures_dir) if figures_dir is not None else run_dir / "figures"
    return tracking_figures(trace if trace is not None else load_trace(run_dir), figures)

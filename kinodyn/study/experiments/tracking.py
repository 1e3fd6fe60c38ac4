"""Tracking experiments: a controller follows quintic segments through the reachable goals.

The plan follows the controller's declared reference: joint-space controllers follow the joint
quintics between IK solutions; Cartesian controllers follow straight hand lines through the
goal positions.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import shutil
import tempfile
import warnings
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ...control.stability import STABLE_BELOW, damping_number
from ...errors import ConfigError, PlanWarning, RunStoppedError
from ...loop.plan import Plan
from ...loop.plan_limits import PlanLimits, check_plan
from ...loop.runner import RunInterrupted, run_closed_loop
from ...loop.trace import Trace, load_trace
from ...model.arms import interface_limits_for
from ...plants import PLANTS
from ..config import COMMON_TABLES, ExperimentConfig
from ..goals import split_goals
from ..kinds import ExperimentKind, RunOptions, incomplete
from ..metrics import tracking_metrics
from ..readiness import check_readiness, describe, not_applicable
from ..rundir import RunFolder
from .common import (
    base_meta,
    check_plant_applies,
    check_run_size,
    fmt,
    goals_of,
    loop_choice,
    make_plant,
    replay_page,
    require,
    solve_goals,
    stopped,
)

TABLES = ("robot", "goals", "ik", "plant", "trajectory", "controller", "video")


def _goals(
    cfg: ExperimentConfig, robot: Any, opts: RunOptions
) -> tuple[np.ndarray, Any, np.ndarray]:
    """The goals, their IK and which are kept; refuses no reachable goal and oversized runs."""
    goals = goals_of(cfg, opts.goals_file)
    ik = solve_goals(robot, cfg, goals)
    keep = ik.converged if cfg.goals.select == "reachable" else np.ones(len(goals), bool)
    require(bool(keep.any()), f"{cfg.name}: none of the {len(goals)} goals is reachable")
    if cfg.goals.first:
        keep = keep.copy()
        keep[np.flatnonzero(keep)[cfg.goals.first :]] = False
    tr = cfg.trajectory
    seconds = tr.segment_duration * int(keep.sum()) + tr.hold
    check_run_size(cfg.name, int(seconds / cfg.plant.time_step), robot.nq)
    return goals, ik, keep


class _Planned(NamedTuple):
    plan: Plan
    ik: Any
    keep: np.ndarray  # which goals the plan visits
    limits: PlanLimits | None  # what the plan asks of the arm (None: trajectory.limits = "off")
    segment_duration: float  # [s], as run


def _plan(cfg: ExperimentConfig, robot: Any, opts: RunOptions) -> _Planned:
    """The plan as run (with ``trajectory.limits = "stretch"`` every segment lengthened to
    keep within the arm's velocity and effort limits), and what it asks of the arm."""
    goals, ik, keep = _goals(cfg, robot, opts)
    tr = cfg.trajectory
    p_goals, R_goals = split_goals(goals[keep])

    def build(segment_duration: float) -> Plan:
        return Plan.build(
            robot,
            robot.q_ready,
            ik.q[keep],
            p_goals,
            space=cfg.controller.reference,
            time_step=cfg.plant.time_step,
            segment_duration=segment_duration,
            hold=tr.hold,
            R_goals=R_goals,
        )

    plan = build(tr.segment_duration)
    if tr.limits == "off":
        return _Planned(plan, ik, keep, None, tr.segment_duration)
    limits = check_plan(robot, plan)
    if tr.limits == "stretch" and not limits.within and np.isfinite(limits.stretch):
        longer = math.ceil(tr.segment_duration * limits.stretch * 1e3 - 1e-9) / 1e3  # whole ms
        seconds = longer * int(keep.sum()) + tr.hold
        check_run_size(cfg.name, int(seconds / cfg.plant.time_step), robot.nq)
        return _Planned(build(longer), ik, keep, limits, longer)
    return _Planned(plan, ik, keep, limits, tr.segment_duration)


def _plan_note(cfg: ExperimentConfig, limits: PlanLimits) -> str:
    """What a plan beyond the arm's limits needs, and the two ways out."""
    longer = (
        f"trajectory.segment_duration >= {cfg.trajectory.segment_duration * limits.stretch:.3g} s"
        if np.isfinite(limits.stretch)
        else "no timing helps: gravity alone exceeds a joint's effort limit on the plan"
    )
    return (
        f"{cfg.name}: {limits.describe()}; longer segments ({longer}) or "
        "trajectory.limits = 'stretch'"
    )


def check(cfg: ExperimentConfig, opts: RunOptions) -> None:
    """Robot, goals, reachability, memory and the controller's gains against the robot."""
    robot = cfg.build_robot()
    check_plant_applies(cfg, robot)
    engine = PLANTS.get(cfg.plant.engine)
    if opts.gui and not engine.window:
        raise ConfigError(
            f"{cfg.name}: the live view is PyBullet's window; plant.engine = {engine.name!r} "
            "has none: use plant.engine = 'pybullet' with --gui (or watch any run afterwards: "
            "kinodyn replay RUN_DIR)"
        )
    if (opts.video or cfg.video.enabled) and not engine.pictures:
        raise ConfigError(
            f"{cfg.name}: videos are rendered by PyBullet; plant.engine = {engine.name!r} "
            "draws no pictures (the MuJoCo plant strips the meshes MuJoCo cannot read): use "
            "plant.engine = 'pybullet' for --video"
        )
    cfg.controller.build(robot)
    if cfg.plant.stability == "off" and cfg.trajectory.limits == "off":
        _goals(cfg, robot, opts)
        return
    plan, _, _, limits, _ = _plan(cfg, robot, opts)
    if limits is not None and not limits.within and cfg.trajectory.limits != "stretch":
        if cfg.trajectory.limits == "refuse":
            raise ConfigError(
                f"{_plan_note(cfg, limits)} (or trajectory.limits = 'warn' runs it anyway)"
            )
        warnings.warn(PlanWarning(_plan_note(cfg, limits)), stacklevel=2)
    if cfg.plant.stability != "off":
        found = _damping(cfg, robot, plan)
        if found is not None and not found.stable and cfg.plant.stability == "refuse":
            raise ConfigError(
                f"{cfg.name}: the controller's damping is unstable in the {1 / cfg.plant.time_step:g} "
                f"Hz loop on this arm: Δt·μ_max(M⁻¹B) = {found.value:.3g} at t = "
                f"{plan.t[found.tick]:.2f} s (B = −∂τ/∂q̇ of the law and the plant's joint damping; {found.joint} dominates; "
                f"stable below 2): lower its damping more than {1 / found.margin:.3g} times "
                "(or plant.stability = 'warn' runs it anyway)"
            )


def _damping(cfg: ExperimentConfig, robot: Any, plan: Plan) -> Any:
    """The controller's :class:`~kinodyn.control.stability.DampingNumber` along the plan, or
    ``None`` when its law cannot be differentiated there (it raised, or gave a non-finite
    torque): the run then shows what the law does, and stops with the reason if it must."""
    try:
        found = damping_number(cfg.controller.build(robot), robot, plan, cfg.plant.time_step,
                               plant_damping=cfg.plant.joint_damping)  # fmt: skip
    except (Exception, SystemExit):  # a law that fails on the probe states fails in the run
        return None
    return found if np.isfinite(found.value) else None


def stability_of(cfg: ExperimentConfig, robot: Any, plan: Plan) -> dict[str, Any]:
    """The controller's damping number along the plan (:mod:`kinodyn.control.stability`)."""
    found = _damping(cfg, robot, plan)
    if found is None:
        return {"checked": False, "reason": "the law gave no finite torque on the probe states"}
    return {
        "damping_number": found.value,
        "stable_below": STABLE_BELOW,
        "stable": found.stable,
        "t_s": float(plan.t[found.tick]),
        "joint": found.joint,
    }


def _preflight(cfg: ExperimentConfig, out: Path, opts: RunOptions) -> tuple[Path, dict[str, Any]]:
    """The same experiment on the realistic simulated arm (``plant.engine = "pybullet"``,
    ``plant.model = "franka"``), into a hidden folder beside ``out``: (that folder, its
    metrics, with ``complete`` false and the reason when the simulation itself stopped)."""
    plant = dataclasses.replace(cfg.plant, engine="pybullet", model="franka")
    sim = dataclasses.replace(cfg, tables={**cfg.tables, "plant": plant})
    out.parent.mkdir(parents=True, exist_ok=True)
    folder = Path(tempfile.mkdtemp(prefix=f".{out.name}.preflight-", dir=out.parent)) / "preflight"
    quiet = dataclasses.replace(opts, progress=False, figures=False, video=False, gui=False)
    try:
        metrics = run(sim, folder, quiet)
    except RunStoppedError as exc:
        metrics = {"complete": False, "stop_reason": str(exc)}
    return folder, metrics


def _refusal(verdict: dict[str, Any], metrics: dict[str, Any]) -> str:
    """Why a preflight refuses the robot run (empty: it does not)."""
    if not metrics.get("complete"):
        return f"the simulated run stopped ({metrics.get('stop_reason', 'incomplete')})"
    if not verdict:
        return "kinodyn knows no interface limits for this arm"
    if verdict.get("applicable") is False:
        return str(verdict.get("reason", "the interface cannot produce this run"))
    if not verdict.get("accepted"):
        return describe(verdict).replace("a real arm would", "the robot would")
    return ""


def run(cfg: ExperimentConfig, out: Path, opts: RunOptions) -> dict[str, Any]:
    robot = cfg.build_robot()
    controller = cfg.controller.build_for_loop(robot, cfg.plant.time_step)
    plan, ik, keep, limits, segment_duration = _plan(cfg, robot, opts)
    engine = PLANTS.get(cfg.plant.engine)
    preflight: Path | None = None
    if engine.real and cfg.plant.fci.preflight:  # the gate before a real arm moves
        preflight, pre = _preflight(cfg, out, opts)
        refused = _refusal(pre.get("readiness") or {}, pre)
        if refused:
            metrics = {"complete": False, "stop_reason": f"refused before anything was sent: "
                       f"{refused}", "preflight": _summary(pre)}  # fmt: skip
            with RunFolder(out) as folder:
                folder.write_json("config.json", cfg.to_dict())
                folder.write_json("metrics.json", metrics)
                _keep_preflight(preflight, folder.path)
                folder.commit()
            raise RunStoppedError(
                f"{cfg.name}: refused before anything was sent to the robot: {refused} (the "
                f"simulated run is kept in {out / 'preflight'})",
                interrupted=False, folder=str(out),
            )  # fmt: skip
    meta = {
        **base_meta(cfg, robot),
        "space": plan.space,
        "switch_times": plan.switch_times.tolist(),
        "goals": plan.goals.tolist(),
        "pose_goals": plan.goal_orientations is not None,
        "orientation_tolerance_rad": cfg.goals.orientation_tolerance,
        "goal_numbers": (np.flatnonzero(keep) + 1).tolist(),
        "ik_errors_m": ik.error[keep].tolist(),
        "controller": cfg.controller.type,
        "joint_limits": {
            "lower": robot.limits.lower.tolist(),
            "upper": robot.limits.upper.tolist(),
            "velocity": robot.limits.velocity.tolist(),
            "effort": robot.limits.effort.tolist(),
            "enforced": cfg.plant.joint_limits,
        },
    }
    recorder = None
    video = opts.video or cfg.video.enabled
    gui = {"mode": "gui"} if opts.gui else {}
    with make_plant(cfg, robot, floor=video or opts.gui, **gui) as plant:
        on_tick: Any = None
        if video:
            from ..video import VideoRecorder

            v = cfg.video
            recorder = VideoRecorder(
                v.fps, v.width, v.height, cfg.plant.time_step, plan, title=cfg.name
            )
            on_tick = recorder
        if opts.gui:
            from ..live import LiveView

            view = LiveView(plant, plan, opts.gui_speed)
            on_tick = view if recorder is None else _both(recorder, view)
        compiled, loop = loop_choice(opts, plant, controller, on_tick)
        meta |= loop
        failure: RunInterrupted | None = None
        try:
            trace = run_closed_loop(
                plant,
                controller,
                plan,
                meta=meta,
                progress=opts.progress,
                label=cfg.name,
                on_tick=on_tick,
                compiled=compiled,
            )
        except RunInterrupted as exc:
            trace, failure = exc.trace, exc
        metrics = tracking_metrics(
            trace, cfg.controller.rest_posture(robot), robot.limits.effort, robot.limits
        )
        metrics["pose_goals"] = plan.goal_orientations is not None
        if limits is not None:  # what the plan asked of the arm, and the timing it ran with
            metrics["plan"] = {
                **limits.as_dict(),
                "within_limits": limits.within,
                "segment_duration_s": segment_duration,
                "stretched": bool(cfg.trajectory.limits == "stretch" and not limits.within),
            }
        if cfg.plant.stability != "off":
            metrics["stability"] = stability_of(cfg, robot, plan)
        if engine.real:  # the robot judged the run itself: what it received, not a verdict
            metrics["robot"] = robot_summary(trace, cfg, getattr(plant, "model_check", {}))
            trace.meta["robot"] = metrics["robot"]
        else:
            metrics |= readiness_of(trace, robot, cfg.controller.gains)
        if preflight is not None:
            metrics["preflight"] = _summary(json.loads((preflight / "metrics.json").read_text()))
        with RunFolder(out) as folder:
            folder.write_json("config.json", cfg.to_dict())
            trace.save(folder.path / "trace.npz")
            folder.write_json("metrics.json", metrics)
            if preflight is not None:
                _keep_preflight(preflight, folder.path)
            if recorder is not None and recorder.frames:
                recorder.save(folder.path / "video")
            folder.commit()
    if recorder is not None:
        recorder.discard()  # a video no folder took (the run stopped before the folder)
    if failure is not None:
        raise stopped(cfg.name, failure, len(trace), out)
    if not trace.complete:  # ended on a non-finite torque or state
        raise stopped(cfg.name, trace.meta.get("stop_reason", "incomplete"), len(trace), out)
    return metrics


def robot_summary(
    trace: Trace, cfg: ExperimentConfig, model_check: dict[str, Any]
) -> dict[str, Any]:
    """What a run on a robot sent it, from the trace: the ticks on which the torque-rate
    limiter shaped τ_d (sent ≠ τ_cmd − G), the largest rate sent [N·m/s], the address and the
    model check made before the arm moved."""
    n = len(trace)
    summary: dict[str, Any] = {"address": cfg.plant.address, "model_check": model_check, "ticks": n}
    if n and "tau_sent" in trace.arrays and "gravity" in trace.arrays:
        wanted = trace.tau_cmd - trace.gravity
        shaped = np.abs(trace.tau_sent - wanted).max(axis=1) > 1e-9
        sent = np.vstack([np.zeros((1, trace.tau_sent.shape[1])), trace.tau_sent])  # from τ_d = 0
        rate = np.abs(np.diff(sent, axis=0))
        summary |= {
            "rate_limited_ticks": int(shaped.sum()),
            "torque_rate_max_Nm_per_s": float(rate.max() / cfg.plant.time_step),
            "torque_rate_limit_Nm_per_s": float(cfg.plant.fci.max_torque_rate),
        }
    return summary


def _summary(metrics: dict[str, Any]) -> dict[str, Any]:
    """What a run's metrics say in brief (a preflight's, kept in the robot run's metrics)."""
    keys = ("complete", "stop_reason", "ee_error_rms_m", "ee_error_max_m", "goals_reached",
            "goals_total", "orientation_error_rms_rad", "readiness")  # fmt: skip
    return {k: metrics[k] for k in keys if k in metrics}


def _keep_preflight(preflight: Path, folder: Path) -> None:
    """Move the preflight's folder into the run folder being written (as ``preflight/``)."""
    if (preflight / "metrics.json").is_file():
        shutil.move(str(preflight), str(folder / "preflight"))
    shutil.rmtree(preflight.parent, ignore_errors=True)


def _both(a: Any, b: Any) -> Any:
    def tick(i: int, plant: Any) -> None:
        a(i, plant)
        b(i, plant)

    return tick


def plot(run_dir: Path, figures_dir: Path | None = None) -> list[Path]:
    """The run's figures, from its trace alone, into ``figures_dir`` (``run_dir/figures``)."""
    from ..plots import tracking_figures

    run_dir = Path(run_dir)
    figures = Path(figures_dir) if figures_dir is not None else run_dir / "figures"
    trace = load_trace(run_dir)
    if len(trace) == 0:  # stopped at tick 0: nothing to draw, the folder says why
        return []
    return tracking_figures(trace, figures)


def readiness_of(trace: Trace, robot: Any, gains: Any = None) -> dict[str, Any]:
    """``{"readiness": ...}`` when kinodyn knows the real arm's interface limits, else ``{}``:
    the command judged as the interface receives it, τ_d = τ_cmd − G(q) at the measured q
    (:mod:`kinodyn.study.readiness`); a law without gravity compensation (``gains`` says so)
    is not applicable."""
    limits = interface_limits_for(robot.joint_names, robot.urdf_path.name)
    if not limits or not len(trace):
        return {}
    if getattr(gains, "gravity_compensation", True) is False:
        reason = (
            "the law does not compensate gravity, and the robot always adds its own "
            "(τ_c = τ_d + τ_f + τ_g): the interface cannot produce this system"
        )
        return {"readiness": not_applicable(reason, limits)}
    gravity = np.array([robot.gravity(q) for q in trace.q])
    return {"readiness": check_readiness(trace, limits, gravity)}


def headline(m: dict[str, Any]) -> str:
    flag = "" if m.get("complete") else "  INCOMPLETE"
    ready = m.get("readiness")
    verdict = ""
    on_robot = m.get("robot")
    if isinstance(on_robot, dict):
        verdict = f"; on the robot at {on_robot.get('address')}: " + _shaped(on_robot)
    elif isinstance(ready, dict):
        from ..readiness import describe

        verdict = "; " + describe(ready).replace("a real arm", "the real robot")
    orientation = (
        f" and {fmt(m.get('orientation_error_rms_rad'), '.2f', 1e3)} mrad"
        if m.get("pose_goals")
        else ""
    )
    return (
        f"RMS hand error {fmt(m.get('ee_error_rms_m'), '.2f', 1e3)} mm{orientation}, "
        f"goals reached {m.get('goals_reached', 0)}/{m.get('goals_total', 0)}"
        f"{_at_limits(m)}{verdict}{flag}"
    )


#: The share of ticks with a commanded torque beyond its effort limit that the headline names.
SATURATION_NAMED = 0.01


def flags(m: dict[str, Any]) -> list[str]:
    """Why a tracking run's numbers are not a controller's result: it stopped, reached no
    goal, rested on a joint stop, ran at its limits (:func:`_limit_parts`), would be stopped by
    the real robot's interface, or followed a plan beyond the arm's limits."""
    out = incomplete(m)
    if m.get("goals_total") and not m.get("goals_reached"):
        out.append("no goal reached")
    out += _limit_parts(m)
    ready = m.get("readiness")
    if isinstance(ready, dict) and ready.get("applicable", True) and ready.get("accepted") is False:
        out.append("the real robot would stop it")
    plan = m.get("plan")
    if isinstance(plan, dict) and plan.get("within_limits") is False and not plan.get("stretched"):
        out.append("its plan exceeds the arm's limits")
    return out


def _at_limits(m: dict[str, Any]) -> str:
    """What the headline says when the joints ran at their limits."""
    parts = _limit_parts(m)
    return "; " + ", ".join(parts) if parts else ""


def _limit_parts(m: dict[str, Any]) -> list[str]:
    """A joint resting on a stop, a command beyond the effort limit on at least 1 % of the
    ticks, a joint faster than its velocity limit, an unstable damping (the tracking numbers
    before it are then not the controller's)."""
    parts = []
    stops = m.get("position_limit_ticks_any")
    if isinstance(stops, (int, float)) and stops > 0:
        parts.append(f"on a joint stop on {stops:,.0f} ticks")
    sat = m.get("torque_saturated_fraction")
    if isinstance(sat, (int, float)) and sat >= SATURATION_NAMED:
        parts.append(f"torque at its effort limit on {sat:.0%} of the ticks")
    peak = m.get("velocity_peak_ratio_to_limit")
    if isinstance(peak, (int, float)) and peak > 1.0:
        parts.append(f"a joint at {peak:.0%} of its velocity limit")
    stability = m.get("stability")
    if isinstance(stability, dict) and stability.get("stable") is False:
        parts.append(f"the gains' damping number {stability.get('damping_number', 0.0):.3g} ≥ 2 "
                     "(unstable in the 1 kHz loop)")  # fmt: skip
    return parts


# ---------------------------------------------------------------------- report
#: What the comparisons report, with units and scale: metric key -> (label, scale, unit, fmt).
COMPARED = {
    "ee_error_rms_m": ("RMS hand error", 1e3, "mm", ".3f"),
    "ee_error_max_m": ("largest hand error", 1e3, "mm", ".2f"),
    "straight_line_deviation_max_m": ("largest deviation from the straight line", 1e3, "mm", ".2f"),
    "joint_path_length_rad": ("joint path length", 1.0, "rad", ".2f"),
    "posture_distance_mean_rad": ("mean distance to the rest posture θ̄", 1.0, "rad", ".3f"),
    "torque_max_ratio_to_limit": ("largest torque", 100.0, "% of its limit", ".0f"),
    "position_limit_ticks_any": ("ticks at a joint position limit", 1.0, "", ".0f"),
    "velocity_peak_ratio_to_limit": ("peak joint velocity", 100.0, "% of its limit", ".0f"),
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
    from ..plots import TRACKING_FIGURES

    r.h(2, "Tracking")
    rows = []
    for x in runs:
        m = x.metrics
        rows.append(
            [
                x.name,
                r.num(f"{x.name}.ee_error_rms_m", 1e3 * m["ee_error_rms_m"], ".3f"),
                r.num(f"{x.name}.ee_error_max_m", 1e3 * m["ee_error_max_m"], ".3f"),
                _orientation_cell(r, x),
                r.num(f"{x.name}.joint_error_rms_rad", m["joint_error_rms_rad"], ".4f"),
                f"{m.get('goals_reached', 0)}/{m.get('goals_total', 0)}",
                r.num(
                    f"{x.name}.straight_line_deviation_max_m",
                    1e3 * m["straight_line_deviation_max_m"],
                    ".2f",
                ),
                "yes" if m.get("complete") else "NO",
                _accepted(m),
            ]
        )
    r.table(
        [
            "experiment",
            "RMS hand error [mm]",
            "max hand error [mm]",
            "RMS orientation error [mrad]",
            "RMS joint error vs IK plan [rad]",
            "goals reached (≤ 1 mm; pose goals also within their orientation tolerance)",
            "max deviation from straight line [mm]",
            "complete",
            "real robot accepts",
        ],
        rows,
    )
    r.p(
        "Each error is against the run's own reference. For the Cartesian controllers the joint "
        "error is measured against the joint-space plan (quintic between IK solutions), which "
        "they do not follow: it shows how differently they move the joints, not a tracking failure. "
        "The orientation error is the angle between the hand's orientation and the plan's: on "
        "pose goals the goal orientations, on position goals the start orientation held (for a "
        "Cartesian plan) or FK of the joint plan — so for a controller of the position only it "
        "measures how far the hand turned, which nothing asked it to prevent."
    )
    for x in runs:
        m = x.metrics
        r.h(3, x.title())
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
        limits = m.get("limits")
        if isinstance(limits, dict) and limits.get("ticks"):
            r.p(_limits_sentence(x, limits))
        ready = m.get("readiness")
        if isinstance(ready, dict):
            from ..readiness import describe

            r.p(
                f"**Would the real robot accept it?** {describe(ready).capitalize()} "
                f"(interface limits: {ready.get('source', '')})."
            )
        if (x.folder / "replay.html").is_file():
            r.p(
                f"[Watch the run in 3D]({x.name}/replay.html) (`{x.name}/replay.html`: the arm, "
                "the goals and both hand paths, with play / pause and a time scrubber)."
            )
        for fname, caption in TRACKING_FIGURES:
            r.fig(x.folder / "figures" / fname, f"{x.name}: {caption}")
    _pose_goals(r, runs)
    _sim_to_real(r, runs)
    _on_robot(r, runs)
    _comparisons(r, runs)


def _shaped(robot: dict[str, Any]) -> str:
    """How much the torque-rate limiter shaped what a robot run sent, in words."""
    n, k = robot.get("ticks", 0), robot.get("rate_limited_ticks")
    if k is None:
        return "nothing sent"
    if not k:
        return f"sent τ − G(q) unshaped on all {n:,} ticks"
    return f"the torque-rate limiter shaped {k:,} of {n:,} ticks"


def _on_robot(r: Any, runs: list[Any]) -> None:
    """Runs on a robot (``plant.engine = "fci"``), each beside its simulated preflight."""
    real = [x for x in runs if isinstance(x.metrics.get("robot"), dict) or
            isinstance(x.metrics.get("preflight"), dict)]  # fmt: skip
    if not real:
        return
    r.h(3, "Runs on a robot")
    r.p(
        "Each run on a robot was first run on the realistic simulated arm (the preflight: "
        '`plant.engine = "pybullet"`, `plant.model = "franka"`, kept in the run\'s '
        "`preflight/` folder) and sent to the robot only if the robot's interface would accept "
        "it there. On the robot, kinodyn sends τ_d = τ − G(q) (the robot adds its own gravity "
        "model) through a torque-rate limiter."
    )
    rows = []
    for x in real:
        m, pre = x.metrics, x.metrics.get("preflight") or {}
        robot = m.get("robot") or {}
        check = robot.get("model_check") or {}
        rows.append(
            [
                x.name,
                f"`{robot.get('address') or x.config.get('plant', {}).get('address', '?')}`",
                f"{fmt(m.get('ee_error_rms_m'), '.2f', 1e3)} / {fmt(pre.get('ee_error_rms_m'), '.2f', 1e3)}",
                f"{fmt(m.get('ee_error_max_m'), '.2f', 1e3)} / {fmt(pre.get('ee_error_max_m'), '.2f', 1e3)}",
                f"{m.get('goals_reached', 0)}/{m.get('goals_total', 0)} / "
                f"{pre.get('goals_reached', 0)}/{pre.get('goals_total', 0)}",
                _shaped(robot) if robot else "—",
                fmt(check.get("position_m"), ".1e"),
                "yes" if m.get("complete") else f"NO: {m.get('stop_reason', '')}",
            ]
        )
    r.table(
        [
            "experiment",
            "robot",
            "RMS hand error, robot / preflight [mm]",
            "max hand error, robot / preflight [mm]",
            "goals reached, robot / preflight",
            "what was sent",
            "model check: FK vs the robot's pose [m]",
            "complete",
        ],
        rows,
    )
    ratios = [
        x.metrics["ee_error_rms_m"] / x.metrics["preflight"]["ee_error_rms_m"]
        for x in real
        if x.metrics.get("robot") and x.metrics.get("complete")
        and (x.metrics.get("preflight") or {}).get("ee_error_rms_m")
    ]  # fmt: skip
    if ratios:
        r.p(
            f"On the robot the RMS hand error is {min(ratios):.2f}–{max(ratios):.2f}× the "
            f"preflight's over {len(ratios)} complete run(s): the robot's arm is not the "
            "simulated one, and the difference is what the controller's feedback absorbed."
        )


def _orientation_cell(r: Any, x: Any) -> str:
    value = x.metrics.get("orientation_error_rms_rad")
    if value is None:
        return "—"
    return r.num(f"{x.name}.orientation_error_rms_rad", 1e3 * value, ".2f")


def _pose_goals(r: Any, runs: list[Any]) -> None:
    """Every controller run on the same pose goals (position and orientation), side by side."""
    groups: dict[str, list[Any]] = {}
    for x in runs:
        if x.metrics.get("pose_goals"):
            key = repr(sorted((x.config.get("goals") or {}).items()))
            groups.setdefault(key, []).append(x)
    for group in groups.values():
        goals = group[0].config.get("goals", {})
        r.h(3, "Full-pose goals: the Cartesian controllers side by side")
        r.p(
            f"The same {group[0].metrics.get('goals_total', 0)} pose goals "
            f"(`{Path(str(goals.get('file', 'inline'))).name}`: a position and a hand orientation "
            "each), with "
            "the hand moving on straight lines and turning about a fixed axis (the geodesic) to "
            "each goal's orientation, both on the quintic timing. A controller of the position "
            "only follows the lines and leaves the orientation to the arm's dynamics."
        )
        rows = []
        tolerances = {
            float(x.config.get("goals", {}).get("orientation_tolerance", 0.01)) for x in group
        }
        tolerance = " / ".join(f"{1e3 * t:g}" for t in sorted(tolerances))
        for x in sorted(group, key=lambda x: x.metrics.get("ee_error_rms_m", np.inf)):
            m = x.metrics
            finals = [g.get("final_orientation_error_rad") for g in m.get("goals", [])]
            finals = [f for f in finals if f is not None]
            rows.append(
                [
                    x.name,
                    x.controller_type(),
                    fmt(m.get("ee_error_rms_m"), ".3f", 1e3),
                    fmt(m.get("ee_error_max_m"), ".2f", 1e3),
                    fmt(m.get("orientation_error_rms_rad"), ".2f", 1e3),
                    fmt(m.get("orientation_error_max_rad"), ".1f", 1e3),
                    fmt(max(finals) if finals else None, ".2f", 1e3),
                    f"{m.get('goals_reached', 0)}/{m.get('goals_total', 0)}",
                    fmt(m.get("position_limit_ticks_any"), ".0f"),
                    _accepted(m),
                ]
            )
        r.table(
            [
                "experiment",
                "controller",
                "RMS position error [mm]",
                "max position error [mm]",
                "RMS orientation error [mrad]",
                "max orientation error [mrad]",
                "largest orientation error at a goal [mrad]",
                f"goals reached (≤ 1 mm, ≤ {tolerance} mrad)",
                "ticks at a joint limit",
                "real robot accepts",
            ],
            rows,
        )


def _sim_to_real(r: Any, runs: list[Any]) -> None:
    """Pairs of runs that differ only in the plant model (ideal URDF vs realistic Panda)."""
    pairs = [
        (a, b)
        for a, b in itertools.permutations(runs, 2)
        if set(differences(a.config, b.config)) == {"plant.model"}
        and a.config.get("plant", {}).get("model", "ideal") == "ideal"
    ]
    if not pairs:
        return
    r.h(3, "Sim-to-real: the ideal plant vs the realistic Panda")
    franka = pairs[0][1].config.get("plant", {}).get("franka", {})
    effects = [
        name
        for name, on in (
            ("rotor inertia (armature)", franka.get("armature")),
            ("Gaz et al.'s joint friction", franka.get("friction")),
            (
                f"{franka.get('delay_ticks', 0)} tick(s) of actuation delay",
                franka.get("delay_ticks"),
            ),
            (
                f"encoder noise (σ = {franka.get('noise_q', 0):g} rad, {franka.get('noise_dq', 0):g} rad/s)",
                franka.get("noise_q") or franka.get("noise_dq"),
            ),
            (
                f"a torque-rate limit of {franka.get('max_torque_rate', 0):g} N·m/s",
                franka.get("max_torque_rate"),
            ),
        )
        if on
    ]
    r.p(
        "The same controller and gains on the URDF's rigid bodies and on a plant with what the "
        f"real Panda adds: {', '.join(effects)}. The controllers keep the URDF model, so the "
        "mismatch is real, as on hardware."
    )
    rows = []
    for a, b in pairs:
        ma, mb = a.metrics, b.metrics
        rows.append(
            [
                f"{a.name} → {b.name}",
                f"{fmt(ma['ee_error_rms_m'], '.3f', 1e3)} → {fmt(mb['ee_error_rms_m'], '.3f', 1e3)}",
                f"{fmt(ma['ee_error_max_m'], '.2f', 1e3)} → {fmt(mb['ee_error_max_m'], '.2f', 1e3)}",
                f"{ma.get('goals_reached', 0)}/{ma.get('goals_total', 0)} → "
                f"{mb.get('goals_reached', 0)}/{mb.get('goals_total', 0)}",
                f"{fmt(ma['position_limit_ticks_any'], '.0f')} → {fmt(mb['position_limit_ticks_any'], '.0f')}",
                f"{_accepted(ma)} → {_accepted(mb)}",
            ]
        )
    r.table(
        [
            "ideal → realistic",
            "RMS hand error [mm]",
            "max hand error [mm]",
            "goals reached",
            "ticks at a joint limit",
            "real robot accepts",
        ],
        rows,
    )
    worse = [a.name for a, b in pairs if b.metrics["ee_error_rms_m"] > a.metrics["ee_error_rms_m"]]
    ratios = [b.metrics["ee_error_rms_m"] / a.metrics["ee_error_rms_m"] for a, b in pairs]
    finite = [x for x in ratios if np.isfinite(x)]
    if finite:
        r.p(
            f"On the realistic plant the RMS hand error is {min(finite):.2f}–{max(finite):.2f}× the "
            f"ideal one; it grows for {len(worse)} of {len(pairs)} controllers"
            + (f" ({', '.join(worse)})" if worse else "")
            + ". The friction and the rotor inertia are forces the controllers' model does not "
            "contain, so what their feedback must absorb."
        )
    _ablation(r, runs, pairs)


#: What a ``plant.franka`` setting turns off, for the ablation table.
_EFFECTS = {
    "armature": "rotor inertia",
    "friction": "friction",
    "delay_ticks": "delay",
    "noise_q": "encoder noise",
    "noise_dq": "velocity noise",
    "max_torque_rate": "rate limit",
}


def _ablation(r: Any, runs: list[Any], pairs: list[tuple[Any, Any]]) -> None:
    """Each group of the realistic plant's effects, measured: the runs that differ from a
    realistic run only in ``plant.franka`` settings, and the share of the ideal → realistic
    gap in RMS hand error that turning those effects off closes."""
    for a, b in pairs:
        ablations = []
        for c in runs:
            if c is b or set(differences(b.config, c.config)) != {"plant.franka"}:
                continue
            fb = b.config.get("plant", {}).get("franka", {})
            fc = c.config.get("plant", {}).get("franka", {})
            ablations.append((c, sorted(k for k in fb if fb.get(k) != fc.get(k))))
        gap = b.metrics["ee_error_rms_m"] - a.metrics["ee_error_rms_m"]
        if not ablations or not np.isfinite(gap) or gap <= 0:
            continue
        r.h(4, f"What makes {b.name} differ from {a.name}: the effects turned off in turn")
        rows, shares = [], []
        for c, off in ablations:
            share = (b.metrics["ee_error_rms_m"] - c.metrics["ee_error_rms_m"]) / gap
            label = ", ".join(_EFFECTS.get(k, k) for k in off)
            shares.append((share, label))
            rows.append([c.name, label, fmt(c.metrics["ee_error_rms_m"], ".3f", 1e3),
                         f"{100 * share:.0f} %"])  # fmt: skip
        r.table(["run", "off", "RMS hand error [mm]", "share of the gap closed"], rows)
        listed = "; ".join(f"{lab} off: {100 * sh:.0f} %" for sh, lab in sorted(shares)[::-1])
        singles = [(sh, lab) for (sh, lab), (_, off) in zip(shares, ablations) if len(off) == 1]
        main = ""
        if singles:
            sh, lab = max(singles)
            main = f" The largest single cause measured is the {lab}: {100 * sh:.0f} % of the gap."
        r.p(
            f"The realistic plant adds {1e3 * gap:.3f} mm to {a.name}'s RMS hand error "
            f"({fmt(a.metrics['ee_error_rms_m'], '.3f', 1e3)} → "
            f"{fmt(b.metrics['ee_error_rms_m'], '.3f', 1e3)} mm). Share of it closed with "
            f"{listed} (computed from the stored runs above; near 0: an effect this run does "
            f"not feel).{main}"
        )


def _accepted(m: dict[str, Any]) -> str:
    ready = m.get("readiness")
    if not isinstance(ready, dict):
        return "—"
    if ready.get("accepted"):
        return "yes"
    v = ready.get("first_violation") or {}
    return f"no: {v.get('limit')} j{v.get('joint')} at {v.get('t', float('nan')):.3f} s"


def _limits_sentence(x: Any, ev: dict[str, Any]) -> str:
    """What the joint limits did in a run, from its metrics."""
    ticks = ev["ticks"]
    at = ev.get("position_limit_ticks", [])
    joints = [f"{j + 1} ({n:,} ticks)" for j, n in enumerate(at) if n]
    enforced = x.config.get("plant", {}).get("joint_limits", "hard")
    if joints:
        text = (
            f"**Joint limits.** Joints {', '.join(joints)} were at or past a position limit; "
            f"{ev['position_limit_ticks_any']:,} of {ticks:,} ticks had a joint there"
        )
        if enforced == "hard":
            text += ": the stops held them there, so this result depends on the stops"
        else:
            text += " (this plant has no stops: the joints went past their limits)"
        stop = max(ev.get("stop_torque_max_Nm", [0.0]) or [0.0])
        if enforced == "hard" and stop > 0:
            text += f"; the largest stop torque was {stop:.1f} N·m"
        text += ". "
    else:
        text = f"**Joint limits.** No joint reached a position limit in {ticks:,} ticks. "
    peak = ev.get("velocity_peak_ratio_to_limit", float("nan"))
    over = sum(ev.get("velocity_over_limit_ticks", []))
    text += f"Peak joint velocity {100 * peak:.0f} % of its limit"
    text += (
        f" (over the limit on {over:,} joint-ticks; velocity limits are not enforced)."
        if over
        else "."
    )
    sat = sum(ev.get("torque_saturated_ticks", []))
    if sat:
        text += f" The commanded torque exceeded the effort limit on {sat:,} joint-ticks."
    return text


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
    pages=replay_page,
    headline=headline,
    report=report,
    check=check,
    description="a controller follows quintic segments through the reachable goals",
    order=20,
    flags=flags,
    quick=("goals.first=1",),  # the study's own first motion and hold: 6 s instead of 31
    compared={
        "ee_error_rms_m": "RMS hand error [m]",
        "ee_error_max_m": "largest hand error [m]",
        "goals_reached": "goals reached",
        "straight_line_deviation_max_m": "largest deviation from the straight line [m]",
        "joint_path_length_rad": "joint path length [rad]",
        "posture_distance_mean_rad": "mean distance to θ̄ [rad]",
        "torque_max_ratio_to_limit": "largest torque / limit",
        "position_limit_ticks_any": "ticks at a joint position limit",
        "velocity_peak_ratio_to_limit": "peak joint velocity / limit",
        "orientation_error_rms_rad": "RMS orientation error [rad]",
        "readiness.accepted": "the real arm's interface accepts (1 = yes)",
    },
)

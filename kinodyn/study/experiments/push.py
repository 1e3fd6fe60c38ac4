"""The compliance experiment: hold a set point, push the hand with a force F, release.

Under Cartesian impedance with stiffness P and gravity compensated, the hand settles at a
deflection δ = P⁻¹F (the commanded compliance). The same push under resolved-rate control has
the stiffness D·P·(JJᵀ + λI)⁻¹ set by its velocity loop; with the reference study's gains
(P = 30 /s, D = 4 N·m·s/rad) that is a few hundred N/m and depends on the posture and
direction. Each (controller, stiffness, force) case is one run.

Config tables: ``robot``, ``plant``, ``controller`` (must be ``type = "impedance"``: its gains,
with the stiffness replaced by each of ``push.stiffnesses``) and ``push`` (the cases, and the
resolved-rate gains of the comparison case in ``[push.resolved_rate]``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..._validation import joint_gain
from ...control import ResolvedRateController, ResolvedRateGains
from ...loop.plan import Plan
from ...loop.runner import RunInterrupted, run_closed_loop
from ...loop.trace import Trace, load_trace
from ...model.robot import RobotModel
from ...plants import PLANTS
from ..config import COMMON_TABLES, ConfigError, ExperimentConfig, positive
from ..kinds import ExperimentKind, RunOptions
from ..rundir import RunFolder
from .common import (
    base_meta,
    check_plant_applies,
    check_run_size,
    fmt,
    loop_choice,
    make_plant,
    stopped,
)

Vector3 = tuple[float, float, float]


@dataclass(frozen=True)
class PushConfig:
    """The ``[push]`` table: hold a set point, push the hand, release.

    Attributes:
        stiffnesses: impedance stiffnesses P to test [N/m].
        forces: push forces on the hand, world axes [N].
        settle: time before the push [s].
        duration: push duration [s].
        release: time after the push [s].
        average: window at the end of the push over which the deflection is averaged [s].
        resolved_rate: gains of the resolved-rate comparison case (``[push.resolved_rate]``).
    """

    stiffnesses: tuple[float, ...] = (500.0, 850.0, 1500.0)
    forces: tuple[Vector3, ...] = ((0.0, 0.0, -10.0), (15.0, 0.0, 0.0))
    settle: float = 0.5
    duration: float = 6.0
    release: float = 1.0
    average: float = 1.0
    resolved_rate: ResolvedRateGains = field(default_factory=ResolvedRateGains)


def check_config(cfg: ExperimentConfig) -> None:
    """The push measures impedance compliance: the controller must be impedance, and the push
    a simulated force."""
    if PLANTS.get(cfg.plant.engine).real:
        raise ConfigError(
            f"plant.engine: the push experiment applies a simulated force to the hand; a real "
            f"robot ({cfg.plant.engine!r}) is pushed by hand: run it on a simulated plant"
        )
    if cfg.controller.type != "impedance":
        raise ConfigError(
            "controller.type: the push experiment measures the compliance F/P of impedance "
            f"control and needs type = 'impedance', received {cfg.controller.type!r} "
            "(the resolved-rate comparison case takes its gains from [push.resolved_rate])"
        )
    pc = cfg.push
    for key in ("settle", "duration", "release", "average"):
        positive(f"push.{key}", getattr(pc, key))
    if pc.average > pc.duration:
        raise ConfigError("push.average: must not exceed push.duration")
    if not pc.stiffnesses:
        raise ConfigError("push.stiffnesses: expected at least one stiffness [N/m], received []")
    if not pc.forces:
        raise ConfigError("push.forces: expected at least one force [N], received []")
    for k in pc.stiffnesses:
        positive("push.stiffnesses", k)
    for f in pc.forces:
        if not any(f):
            raise ConfigError("push.forces: a push force must not be zero, received [0, 0, 0]")
    if 10 * cfg.plant.time_step > min(pc.settle, pc.duration, pc.release, pc.average):
        raise ConfigError("push: every phase must last at least 10 time steps")


def check(cfg: ExperimentConfig, opts: RunOptions) -> None:
    robot = cfg.build_robot()
    check_plant_applies(cfg, robot)
    pc = cfg.push
    ticks = int((pc.settle + pc.duration + pc.release) / cfg.plant.time_step)
    check_run_size(cfg.name, ticks, robot.nq, runs=len(pc.forces) * (len(pc.stiffnesses) + 1))
    cfg.controller.build(robot)
    ResolvedRateController.from_gains(robot, pc.resolved_rate)


def _force_schedule(force: np.ndarray, start: float, stop: float):  # type: ignore[no-untyped-def]
    def schedule(t: float) -> np.ndarray | None:
        return force if start <= t < stop else None

    return schedule


def deflection(trace: Trace, force: np.ndarray, p0: np.ndarray) -> np.ndarray:
    """Signed deflection of the hand along the force direction [m], per tick."""
    u = force / np.linalg.norm(force)
    return (trace.x - p0) @ u


def run(cfg: ExperimentConfig, out: Path, opts: RunOptions) -> dict[str, Any]:
    robot = cfg.build_robot()
    pc = cfg.push
    total = pc.settle + pc.duration + pc.release
    q0 = robot.q_ready
    p0 = robot.position(q0)
    n_cases = len(pc.forces) * (len(pc.stiffnesses) + 1)
    check_run_size(cfg.name, int(total / cfg.plant.time_step), robot.nq, runs=n_cases)
    plan = Plan.hold_position(robot, q0, time_step=cfg.plant.time_step, duration=total)
    spec, gains = cfg.controller.spec, cfg.controller.gains
    cases: list[tuple[str, Any, float | None, np.ndarray]] = []
    for force in pc.forces:
        f = np.array(force, dtype=float)
        for k in pc.stiffnesses:
            ctrl = spec.build(robot, replace(gains, stiffness=k))
            if cfg.controller.max_torque_rate > 0:
                from ...control import TorqueRateLimited

                ctrl = TorqueRateLimited(ctrl, cfg.controller.max_torque_rate, cfg.plant.time_step)
            cases.append((f"impedance P={k:g} N/m, F={_fstr(f)}", ctrl, k, f))
        rr_ctrl = ResolvedRateController.from_gains(robot, pc.resolved_rate)
        cases.append((f"resolved-rate, F={_fstr(f)}", rr_ctrl, None, f))
    results, traces = [], {}
    failure: RunInterrupted | None = None
    with make_plant(cfg, robot) as plant:
        for i, (label, ctrl, stiffness, f) in enumerate(cases):
            meta = {
                **base_meta(cfg, robot),
                "case": label,
                "force_N": f.tolist(),
                "stiffness_N_per_m": stiffness,
                "push_window_s": [pc.settle, pc.settle + pc.duration],
                "p0_m": p0.tolist(),
                "switch_times": [0.0, pc.settle, pc.settle + pc.duration],
                "space": "cartesian",
                "goals": [p0.tolist()],
            }
            compiled, loop = loop_choice(opts, plant, ctrl)
            meta |= loop
            try:
                trace = run_closed_loop(
                    plant,
                    ctrl,
                    plan,
                    q0=q0,
                    meta=meta,
                    progress=opts.progress,
                    label=f"push {i + 1}/{len(cases)}",
                    external_force=_force_schedule(f, pc.settle, pc.settle + pc.duration),
                    compiled=compiled,
                )
            except RunInterrupted as exc:
                trace, failure = exc.trace, exc
            traces[f"case{i}"] = trace
            if failure is not None or not trace.complete:
                break
            results.append(measure(trace, cfg, f, stiffness, p0, label, robot))
    imp = [r for r in results if r["controller"] == "impedance"]
    rr = [r for r in results if r["controller"] == "resolved-rate"]
    metrics = {
        "complete": all(t.complete for t in traces.values()),
        "cases": results,
        "max_relative_error_impedance": max((r["relative_error"] for r in imp), default=None),
        "max_relative_error_resolved_rate_model": max(
            (r["relative_error"] for r in rr), default=None
        ),
        "resolved_rate_deflection_m": {r["force"]: r["deflection_m"] for r in rr},
    }
    with RunFolder(out) as folder:
        folder.write_json("config.json", cfg.to_dict())
        for name, trace in traces.items():
            trace.save(folder.path / "traces" / f"{name}.npz")
        traces["case0"].save(folder.path / "trace.npz")
        folder.write_json("metrics.json", metrics)
        folder.commit()
    last = traces[f"case{len(traces) - 1}"]
    if failure is not None:
        raise stopped(cfg.name, failure, len(last), out)
    if not last.complete:  # ended on a non-finite torque or state
        raise stopped(cfg.name, last.meta.get("stop_reason", "incomplete"), len(last), out)
    return metrics


def _fstr(f: np.ndarray) -> str:
    return "(" + ", ".join(f"{v:g}" for v in f) + ") N"


def measure(
    trace: Trace,
    cfg: ExperimentConfig,
    f: np.ndarray,
    k: float | None,
    p0: np.ndarray,
    label: str,
    robot: RobotModel,
) -> dict[str, Any]:
    """Steady deflection: the mean over the last ``average`` seconds of the push.

    For impedance the expected deflection is P⁻¹F. For resolved-rate the torque balance
    JᵀF = D·Jᵀ(JJᵀ + λI)⁻¹·P·δ gives a stiffness D·P·(JJᵀ + λI)⁻¹ [N/m], so the predicted
    deflection is (JJᵀ + λI)F/(D·P), with J at the pushed posture.
    """
    pc = cfg.push
    t = trace.t
    end = pc.settle + pc.duration
    window = (t >= end - pc.average) & (t < end)
    delta = trace.x[window].mean(axis=0) - p0  # (3,)
    after = t >= end + pc.release - pc.average
    row: dict[str, Any] = {
        "label": label,
        "controller": "impedance" if k is not None else "resolved-rate",
        "force": _fstr(f),
        "force_N": f.tolist(),
        "stiffness_N_per_m": k,
        "deflection_vector_m": delta.tolist(),
        "deflection_m": float(np.linalg.norm(delta)),
        "residual_after_release_m": float(np.linalg.norm(trace.x[after].mean(axis=0) - p0)),
        "posture_drift_rad": float(np.linalg.norm(trace.q[-1] - trace.q[0])),
    }
    if k is not None:
        expected = f / k
    else:
        rr = pc.resolved_rate
        J = robot.translational_jacobian(trace.q[window].mean(axis=0))
        D = joint_gain("d_gain", rr.d_gain, robot.nq)
        A = J @ J.T + rr.damping * np.eye(3)
        if np.all(D == D[0]):  # at rest D J†P δ = Jᵀf: δ = (JJᵀ + λI) f / (D P)
            expected = A @ f / (D[0] * rr.p_gain)
        else:  # one D per joint: the same balance seen through J (least squares in δ)
            expected = A @ np.linalg.solve(J @ J.T, J @ ((J.T @ f) / D)) / rr.p_gain
    row["expected_m"] = float(np.linalg.norm(expected))
    row["expected_vector_m"] = expected.tolist()
    row["relative_error"] = float(np.linalg.norm(delta - expected) / np.linalg.norm(expected))
    return row


def plot(run_dir: Path, figures_dir: Path | None = None) -> list[Path]:
    """The deflection figure and case 1's tracking figures, from the folder alone."""
    from ..plots import push_figure, tracking_figures

    run_dir = Path(run_dir)
    figures = Path(figures_dir) if figures_dir is not None else run_dir / "figures"
    metrics = json.loads((run_dir / "metrics.json").read_text())
    runs = []
    for i, case in enumerate(metrics["cases"]):
        trace = load_trace(run_dir / "traces" / f"case{i}.npz")
        f = np.array(case["force_N"])
        u = f / np.linalg.norm(f)
        expected = float(np.array(case["expected_vector_m"]) @ u)
        runs.append(
            {
                "t": trace.t,
                "deflection": deflection(trace, f, np.array(trace.meta["p0_m"])),
                "expected": expected,
                "label": case["label"],
            }
        )
    paths = [push_figure(runs, figures / "push_deflection.png")]
    paths += tracking_figures(load_trace(run_dir / "trace.npz"), figures)
    return paths


def headline(m: dict[str, Any]) -> str:
    return f"impedance deflection within {fmt(m.get('max_relative_error_impedance'), '.2f', 100)} % of F/P"


def report(r: Any, runs: list[Any]) -> None:
    """Each push run: the measured vs predicted deflection of every case."""
    for x in runs:
        m = x.metrics
        r.h(2, f"Compliance: {x.title(' — ')}")
        r.parameters(x, ("controller", "plant", "push"))
        rows = []
        for i, c in enumerate(m.get("cases", [])):
            rows.append(
                [
                    str(c["label"]),
                    r.num(f"{x.name}.{i}.deflection_m", 1e3 * c["deflection_m"], ".3f"),
                    r.num(f"{x.name}.{i}.expected_m", 1e3 * c["expected_m"], ".3f"),
                    r.num(f"{x.name}.{i}.relative_error", 100 * c["relative_error"], ".3f"),
                ]
            )
        r.table(["case", "measured deflection [mm]", "predicted [mm]", "difference [%]"], rows)
        rr = x.config.get("push", {}).get("resolved_rate", {})
        r.p(
            "Impedance: predicted = F/P, the commanded compliance. Resolved-rate: predicted = "
            "(JJᵀ + λI)F/(D·P), the stiffness its velocity loop implies, here with "
            f"P = {fmt(rr.get('p_gain'), 'g')} /s, D = {fmt(rr.get('d_gain'), 'g')} N·m·s/rad, "
            f"λ = {fmt(rr.get('damping'), 'g')} m²; it depends on the posture and the direction. "
            f"Largest difference from the prediction: impedance "
            f"{fmt(m.get('max_relative_error_impedance'), '.3f', 100)} %, resolved-rate "
            f"{fmt(m.get('max_relative_error_resolved_rate_model'), '.3f', 100)} %."
        )
        r.fig(x.folder / "figures" / "push_deflection.png", f"{x.name}: deflection along the push")


KIND = ExperimentKind(
    name="push",
    tables={**{k: COMMON_TABLES[k] for k in ("robot", "plant", "controller")}, "push": PushConfig},
    run=run,
    plot=plot,
    headline=headline,
    report=report,
    check=check,
    check_config=check_config,
    description="hold a set point, push the hand, compare the deflection with the compliance",
    order=30,
    quick=("push.settle=0.3", "push.duration=1.5", "push.average=0.5", "push.release=0.3"),
    compared={
        "max_relative_error_impedance": "impedance: largest deflection error vs F/P",
        "max_relative_error_resolved_rate_model": "resolved-rate: largest error vs its model",
        "complete": "complete (1 = yes)",
    },
)

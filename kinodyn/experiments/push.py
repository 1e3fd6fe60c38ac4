"""The compliance experiment: hold a set point, push the hand with a force F, release.

Under Cartesian impedance with stiffness P and gravity compensated, the hand settles at a
deflection δ = P⁻¹F (the commanded compliance). The same push under resolved-rate control,
has the stiffness D·P·(JJᵀ + λI)⁻¹ set by its velocity loop; with the seed's gains (P = 30 /s,
D = 4 N·m·s/rad) that is a few hundred N/m and depends on the posture and direction. Each
(controller, stiffness, force) case is one run.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ..config import ExperimentConfig, ImpedanceConfig, ResolvedRateConfig, controller_kwargs
from ..controllers import ImpedanceController, ResolvedRateController
from ..plan import Plan
from ..robot import RobotModel
from ..rundir import RunFolder
from ..runner import RunInterrupted, run_closed_loop
from ..trace import Trace, load_trace
from . import RunOptions
from .common import base_meta, check_run_size, make_plant, stopped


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
    gains = (
        cfg.controller.gains
        if isinstance(cfg.controller.gains, ImpedanceConfig)
        else ImpedanceConfig()
    )
    cases: list[tuple[str, Any, float | None, np.ndarray]] = []
    for force in pc.forces:
        f = np.array(force, dtype=float)
        for k in pc.stiffnesses:
            ctrl = ImpedanceController(robot, **{**controller_kwargs(gains, robot), "stiffness": k})
            cases.append((f"impedance P={k:g} N/m, F={_fstr(f)}", ctrl, k, f))
        cases.append(
            (
                f"resolved-rate, F={_fstr(f)}",
                ResolvedRateController(robot, **controller_kwargs(ResolvedRateConfig(), robot)),
                None,
                f,
            )
        )
    results, traces = [], {}
    failure: RunInterrupted | None = None
    with make_plant(cfg, robot) as plant:
        for i, (label, ctrl, stiffness, f) in enumerate(cases):
            meta = {
                **base_meta(cfg),
                "case": label,
                "force_N": f.tolist(),
                "stiffness_N_per_m": stiffness,
                "push_window_s": [pc.settle, pc.settle + pc.duration],
                "p0_m": p0.tolist(),
                "switch_times": [0.0, pc.settle, pc.settle + pc.duration],
                "space": "cartesian",
                "goals": [p0.tolist()],
            }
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
        plot(folder.path)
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
        rr = ResolvedRateConfig()
        J = robot.translational_jacobian(trace.q[window].mean(axis=0))
        expected = (J @ J.T + rr.damping * np.eye(3)) @ f / (rr.d_gain * rr.p_gain)
    row["expected_m"] = float(np.linalg.norm(expected))
    row["expected_vector_m"] = expected.tolist()
    row["relative_error"] = float(np.linalg.norm(delta - expected) / np.linalg.norm(expected))
    return row


def plot(run_dir: Path, figures_dir: Path | None = None) -> list[Path]:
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

"""The ik study (the reference study's question 1): goals solved with and without the
nullspace term.

Writes ``table.md``, ``table.csv``, ``table.json`` (per goal and variant: error [m], iterations,
converged, restarts, distance of the solution to the rest posture [rad], and q), ``metrics.json``
and figures of the arm at a reachable and an unreachable solution, with and without nullspace.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

from ...ik.solver import IKSolver
from ..config import COMMON_TABLES, ExperimentConfig
from ..kinds import ExperimentKind, RunOptions
from ..rundir import RunFolder
from .common import base_meta, fmt, goals_of, ik_targets, replay_page

VARIANTS = (("plain", False), ("nullspace", True))
#: Arm colours of the two variants in the figures (Okabe-Ito blue and orange, RGBA).
ARM_COLORS = {"plain": (0.0, 0.45, 0.70, 1.0), "nullspace": (0.90, 0.62, 0.0, 1.0)}


def run(cfg: ExperimentConfig, out: Path, opts: RunOptions) -> dict[str, Any]:
    robot = cfg.build_robot()
    goals = goals_of(cfg, opts.goals_file)
    targets = ik_targets(goals)
    rows: list[dict[str, Any]] = []
    for variant, use_null in VARIANTS:
        solver = IKSolver(robot, cfg.ik.options(cfg.seed, use_null))
        for k, goal in enumerate(goals):
            r = solver.solve(targets[k], robot.q_ready)  # same start for both variants
            rows.append(
                {
                    "goal": k + 1,
                    "variant": variant,
                    "x": goal[0],
                    "y": goal[1],
                    "z": goal[2],
                    "error_m": r.error,
                    "orientation_error_rad": r.orientation_error,
                    "iterations": r.iterations,
                    "converged": r.converged,
                    "restarts": r.restarts,
                    "rest_distance_rad": float(np.linalg.norm(r.q - robot.q_ready)),
                    "q": r.q.tolist(),
                }
            )
    metrics = summarise(rows, cfg)
    with RunFolder(out) as folder:
        folder.write_json("config.json", {**cfg.to_dict(), "goals_used": goals.tolist()})
        folder.write_json("table.json", rows)
        write_tables(rows, folder.path)
        folder.write_json("metrics.json", {**metrics, "meta": base_meta(cfg, robot)})
        folder.commit()
    return metrics


def summarise(rows: list[dict[str, Any]], cfg: ExperimentConfig) -> dict[str, Any]:
    out: dict[str, Any] = {"complete": True, "epsilon_m": cfg.ik.epsilon}
    for variant, _ in VARIANTS:
        sub = [r for r in rows if r["variant"] == variant]
        reach = [r for r in sub if r["converged"]]
        unreach = [r for r in sub if not r["converged"]]
        out[variant] = {
            "reachable_goals": [r["goal"] for r in reach],
            "unreachable_goals": [r["goal"] for r in unreach],
            "max_error_reachable_m": max((r["error_m"] for r in reach), default=None),
            "errors_unreachable_m": {str(r["goal"]): r["error_m"] for r in unreach},
            "mean_rest_distance_reachable_rad": (
                float(np.mean([r["rest_distance_rad"] for r in reach])) if reach else None
            ),
            "mean_iterations_reachable": float(np.mean([r["iterations"] for r in reach]))
            if reach
            else None,
        }
    return out


def _fmt_err(e: float) -> str:
    return f"{e:.3e}" if e < 1e-3 else f"{e:.5f}"


def write_tables(rows: list[dict[str, Any]], folder: Path) -> None:
    cols = [
        "goal",
        "variant",
        "x",
        "y",
        "z",
        "error_m",
        "iterations",
        "converged",
        "restarts",
        "rest_distance_rad",
    ]
    with open(folder / "table.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    (folder / "table.md").write_text(markdown_table(rows))


def markdown_table(rows: list[dict[str, Any]]) -> str:
    """Side-by-side table: one line per goal, plain and nullspace columns."""
    by = {(r["goal"], r["variant"]): r for r in rows}
    goals = sorted({r["goal"] for r in rows})
    lines = [
        "| goal | x, y, z [m] | error [m] | iter. | reached | ‖q − θ̄‖ [rad] "
        "| error, nullspace [m] | iter. | reached | ‖q − θ̄‖, nullspace [rad] |",
        "|---:|---|---:|---:|:---:|---:|---:|---:|:---:|---:|",
    ]
    for g in goals:
        a, b = by[(g, "plain")], by[(g, "nullspace")]
        pos = f"{a['x']:.2f}, {a['y']:.2f}, {a['z']:.2f}"
        lines.append(
            f"| {g} | {pos} | {_fmt_err(a['error_m'])} | {a['iterations']} | {'yes' if a['converged'] else 'no'} "
            f"| {a['rest_distance_rad']:.3f} | {_fmt_err(b['error_m'])} | {b['iterations']} "
            f"| {'yes' if b['converged'] else 'no'} | {b['rest_distance_rad']:.3f} |"
        )
    return "\n".join(lines) + "\n"


def plot(run_dir: Path, figures_dir: Path | None = None) -> list[Path]:
    """Figures of the arm at the solutions (needs the renderer, not a simulation), drawn into
    ``figures_dir`` (``run_dir/figures`` by default)."""
    from ...plants.pybullet import PyBulletPlant
    from ..plots import image_grid

    run_dir = Path(run_dir)
    figures = Path(figures_dir) if figures_dir is not None else run_dir / "figures"
    rows = json.loads((run_dir / "table.json").read_text())
    reach = next((r["goal"] for r in rows if r["variant"] == "plain" and r["converged"]), None)
    unreach = next(
        (r["goal"] for r in rows if r["variant"] == "plain" and not r["converged"]), None
    )
    by = {(r["goal"], r["variant"]): r for r in rows}
    paths = []
    robot_cfg = json.loads((run_dir / "config.json").read_text()).get("robot", {})
    kwargs: dict[str, Any] = {
        "arm_joints": robot_cfg.get("arm_joints") or None,
        "ee_frame": robot_cfg.get("ee_frame") or None,
    }
    with PyBulletPlant(robot_cfg.get("urdf") or None, floor=True, **kwargs) as plant:
        for goal, kind in ((reach, "reachable"), (unreach, "unreachable")):
            if goal is None:
                continue
            images, titles = [], []
            for variant in ("plain", "nullspace"):
                r = by[(goal, variant)]
                plant.reset(np.array(r["q"]))
                plant.set_arm_color(ARM_COLORS[variant])
                plant.show_marker([r["x"], r["y"], r["z"]])
                center, goal_p = np.array([0.25, 0.0, 0.4]), np.array([r["x"], r["y"], r["z"]])
                target = 0.5 * (center + goal_p)  # frame both the arm and the goal
                distance = max(1.35, 1.3 * float(np.linalg.norm(goal_p - center)) + 0.6)
                images.append(plant.camera_image(520, 400, distance=distance, target=tuple(target)))
                label = (
                    "without nullspace (blue)" if variant == "plain" else "with nullspace (orange)"
                )
                titles.append(
                    f"{label}: error {_fmt_err(r['error_m'])} m, ‖q−θ̄‖ = {r['rest_distance_rad']:.2f} rad"
                )
            a, b = by[(goal, "plain")], by[(goal, "nullspace")]
            overlay = (0.5 * images[0].astype(float) + 0.5 * images[1].astype(float)).astype(
                np.uint8
            )
            images.append(overlay)
            delta = float(np.linalg.norm(np.array(a["q"]) - np.array(b["q"])))
            closer = (
                "closer to" if b["rest_distance_rad"] < a["rest_distance_rad"] else "further from"
            )
            titles.append(f"both: the postures differ by ‖Δq‖ = {delta:.2f} rad")
            paths.append(
                image_grid(
                    images,
                    titles,
                    figures / f"ik_{kind}_goal{goal}.png",
                    f"IK solution for goal {goal} ({kind}; red sphere = goal): with the nullspace "
                    f"term the arm ends {closer} θ̄",
                )
            )
    return paths


def check(cfg: ExperimentConfig, opts: RunOptions) -> None:
    cfg.build_robot()
    goals_of(cfg, opts.goals_file)


def headline(m: dict[str, Any]) -> str:
    p, n = m.get("plain", {}), m.get("nullspace", {})
    return (
        f"{len(p.get('reachable_goals', []))} reachable, {len(p.get('unreachable_goals', []))} "
        f"not; rest distance {fmt(p.get('mean_rest_distance_reachable_rad'), '.2f')} -> "
        f"{fmt(n.get('mean_rest_distance_reachable_rad'), '.2f')} rad with nullspace"
    )


def report(r: Any, runs: list[Any]) -> None:
    """Each ik run: the per-goal table, what the nullspace term changed, the figures."""
    for x in runs:
        r.h(2, f"Inverse kinematics: {x.title(' — ')}")
        r.parameters(x, ("ik",))
        path = x.folder / "table.json"
        try:
            rows = json.loads(path.read_text())
        except (OSError, ValueError):
            r.p(f"`{path}` is missing or unreadable: the table cannot be shown.")
            continue
        by = {(g["goal"], g["variant"]): g for g in rows}
        table, worse = [], []
        for g in sorted({g["goal"] for g in rows}):
            a, b = by[(g, "plain")], by[(g, "nullspace")]
            table.append(
                [
                    str(g),
                    f"{a['x']:.2f}, {a['y']:.2f}, {a['z']:.2f}",
                    r.num(f"{x.name}.{g}.plain.error_m", a["error_m"], ".3e"),
                    "yes" if a["converged"] else "no",
                    r.num(f"{x.name}.{g}.plain.rest_distance_rad", a["rest_distance_rad"], ".3f"),
                    r.num(f"{x.name}.{g}.nullspace.error_m", b["error_m"], ".3e"),
                    "yes" if b["converged"] else "no",
                    r.num(
                        f"{x.name}.{g}.nullspace.rest_distance_rad", b["rest_distance_rad"], ".3f"
                    ),
                ]
            )
            if b["rest_distance_rad"] > a["rest_distance_rad"] + 1e-3:
                worse.append(
                    f"goal {g} ({'reachable' if a['converged'] else 'unreachable'}: "
                    f"{a['rest_distance_rad']:.2f} → {b['rest_distance_rad']:.2f} rad)"
                )
        r.table(
            [
                "goal",
                "x, y, z [m]",
                "error [m]",
                "reached",
                "‖q − θ̄‖ [rad]",
                "error, nullspace [m]",
                "reached",
                "‖q − θ̄‖, nullspace [rad]",
            ],
            table,
        )
        m = x.metrics
        p, n = m.get("plain", {}), m.get("nullspace", {})
        a_mean, b_mean = (
            p.get("mean_rest_distance_reachable_rad"),
            n.get("mean_rest_distance_reachable_rad"),
        )
        text = (
            f"Reachable goals {p.get('reachable_goals')} converge to ε = {fmt(m['epsilon_m'], 'g')} m "
            f"(largest error {fmt(p.get('max_error_reachable_m'), '.2e')} m); goals "
            f"{p.get('unreachable_goals')} cannot be reached and their error is the distance of "
            "the closest configuration found. "
        )
        if a_mean is not None and b_mean is not None:
            closer = "closer to" if b_mean < a_mean else "further from"
            text += (
                f"On the reachable goals the nullspace term moves the solutions {closer} the "
                f"rest posture θ̄: mean ‖q − θ̄‖ {r.num(f'{x.name}.plain.mean_rest', a_mean, '.3f')} "
                f"→ {r.num(f'{x.name}.nullspace.mean_rest', b_mean, '.3f')} rad, at the same "
                "hand error."
            )
        r.p(text)
        goals_file = str(x.config.get("goals", {}).get("file", ""))
        if goals_file.endswith("data/experiments/goals.csv") and not x.config.get("goals", {}).get(
            "positions"
        ):
            r.p(
                "The reference study did not publish its goal coordinates: these ten goals are "
                "the project's own, chosen to match its reachability pattern (goals 2–5, 9 and "
                "10 reachable). The study reported reachable errors of 9.3–9.9 × 10⁻⁶ m, and its "
                "nullspace variant missed its own ε of 1e-5 m on four of its six reachable goals "
                f"(2.2–6.0 × 10⁻⁵ m); here the largest reachable error is "
                f"{fmt(p.get('max_error_reachable_m'), '.2e')} m without and "
                f"{fmt(n.get('max_error_reachable_m'), '.2e')} m with the nullspace term."
            )
        if worse:
            r.p(
                "With the nullspace term the solution ends further from θ̄ on "
                + "; ".join(worse)
                + "."
            )
        for f in sorted((x.folder / "figures").glob("ik_*_goal*.png")):
            kind, goal = f.stem.split("_")[1], f.stem.rsplit("goal", 1)[1]
            article = "an" if kind == "unreachable" else "a"
            r.fig(
                f,
                f"IK solution for {article} {kind} goal (goal {goal}): without (left, blue) and "
                "with (middle, orange) the nullspace projector, and both overlaid (right)",
            )


KIND = ExperimentKind(
    name="ik",
    tables={k: COMMON_TABLES[k] for k in ("robot", "goals", "ik")},
    run=run,
    plot=plot,
    pages=replay_page,
    headline=headline,
    report=report,
    check=check,
    description="IK of each goal with and without the nullspace posture term",
    order=10,
    compared={
        "plain.reachable_goals": "reachable goals",
        "plain.max_error_reachable_m": "largest error on a reachable goal [m]",
        "plain.mean_rest_distance_reachable_rad": "mean ‖q − θ̄‖ [rad]",
        "nullspace.mean_rest_distance_reachable_rad": "mean ‖q − θ̄‖ with nullspace [rad]",
    },
)

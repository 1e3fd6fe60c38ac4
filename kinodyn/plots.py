"""Figures from stored results only (never runs a simulation); matplotlib loads on first use.

Desired and actual use the Okabe-Ito colour-blind-safe palette with distinct line styles:
desired dashed blue, actual solid vermilion; goal switch times are dotted grey lines.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .trace import Trace

DESIRED = {"color": "#0072B2", "linestyle": "--", "linewidth": 1.6, "label": "desired"}
ACTUAL = {"color": "#D55E00", "linestyle": "-", "linewidth": 1.1, "label": "actual"}


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: str | Path, dpi: int = 110, rect: Any = None) -> Path:
    """Lay out, write ``path`` (creating its folder) and release the figure."""
    fig.tight_layout(rect=rect)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    _plt().close(fig)
    return path


def _mark_switches(ax: Any, switch_times: list[float]) -> None:
    for s in switch_times[1:]:
        ax.axvline(s, color="0.6", linestyle=":", linewidth=0.9)


LIMIT = {"color": "0.35", "linestyle": "-.", "linewidth": 1.0, "label": "joint limit"}


def _mark_limits(ax: Any, lower: float, upper: float) -> None:
    """Limit lines, the forbidden side shaded, for limits within 15 % of the data's view (a
    limit far away would squash the data to a line)."""
    lo, hi = ax.get_ylim()
    margin = 0.15 * (hi - lo)
    view = [lo, hi]
    for value, sign in ((lower, -1.0), (upper, 1.0)):
        if np.isfinite(value) and lo - margin <= value <= hi + margin:
            ax.axhline(value, **LIMIT)
            ax.axhspan(value, value + sign * 10 * (hi - lo + 1e-9), color="0.85", alpha=0.5, lw=0)
            view = [min(view[0], value - 0.05 * (hi - lo)), max(view[1], value + 0.05 * (hi - lo))]
    ax.set_ylim(*view)


def _grid(
    t: np.ndarray,
    actual: np.ndarray,
    desired: np.ndarray,
    labels: list[str],
    unit: str,
    title: str,
    switch: list[float],
    path: Path,
    desired_label: str = "desired",
    bounds: tuple[np.ndarray, np.ndarray] | None = None,
) -> Path:
    """One subplot per channel, desired and actual; ``bounds`` (lower, upper per channel) are
    drawn as grey limit lines where they lie near the data, the side beyond them shaded."""
    plt = _plt()
    n = actual.shape[1]
    cols = 1 if n <= 3 else 2
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(
        rows, cols, figsize=(10 if cols == 2 else 8, 1.9 * rows + 0.8), sharex=True, squeeze=False
    )
    for k in range(rows * cols):
        ax = axes[k // cols][k % cols]
        if k >= n:
            ax.axis("off")
            continue
        ax.plot(t, desired[:, k], **{**DESIRED, "label": desired_label})
        ax.plot(t, actual[:, k], **ACTUAL)
        _mark_switches(ax, switch)
        if bounds is not None:
            _mark_limits(ax, float(bounds[0][k]), float(bounds[1][k]))
        ax.set_ylabel(f"{labels[k]} [{unit}]")
        ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    if n % cols:
        axes[-1][-1].set_xlabel("")
        axes[-2][-1].set_xlabel("time [s]")
        axes[-2][-1].tick_params(labelbottom=True)
    handles, lbls = axes[0][0].get_legend_handles_labels()
    for row in axes:  # a limit line drawn in any subplot gets its legend entry
        for ax in row:
            for h, lbl in zip(*ax.get_legend_handles_labels()):
                if lbl not in lbls:
                    handles.append(h)
                    lbls.append(lbl)
    fig.legend(handles, lbls, loc="upper right", ncol=3, frameon=False)
    fig.suptitle(title, x=0.02, ha="left")
    return _save(fig, path, rect=(0, 0, 1, 0.96))


def tracking_figures(trace: Trace, out_dir: str | Path) -> list[Path]:
    """The four desired-vs-actual figures of a run (the seed's Figures 5-8 and kin), and the path.

    Writes ``joint_positions.png``, ``joint_velocities.png``, ``ee_positions.png``,
    ``ee_velocities.png`` and ``hand_path.png`` in ``out_dir`` and returns their paths.
    """
    out = Path(out_dir)
    name = trace.meta.get("experiment", "run")
    switch = list(trace.meta.get("switch_times", [0.0]))
    t = trace.t
    joints = [f"θ{i + 1}" for i in range(trace.q.shape[1])]
    lim = trace.meta.get("joint_limits") or {}
    position_bounds = (
        (np.asarray(lim["lower"], float), np.asarray(lim["upper"], float))
        if "lower" in lim and "upper" in lim
        else None
    )
    velocity_bounds = (
        (-np.asarray(lim["velocity"], float), np.asarray(lim["velocity"], float))
        if "velocity" in lim
        else None
    )
    joint_label = "desired" if trace.meta.get("space") == "joint" else "joint plan (IK quintic)"
    suffix = "" if trace.complete else "  (incomplete run)"
    return [
        _grid(
            t,
            trace.q,
            trace.q_d,
            joints,
            "rad",
            f"{name}: joint positions{suffix}",
            switch,
            out / "joint_positions.png",
            joint_label,
            position_bounds,
        ),
        _grid(
            t,
            trace.dq,
            trace.dq_d,
            [f"θ̇{i + 1}" for i in range(len(joints))],
            "rad/s",
            f"{name}: joint velocities{suffix}",
            switch,
            out / "joint_velocities.png",
            joint_label,
            velocity_bounds,
        ),
        _grid(
            t,
            trace.x,
            trace.x_d,
            ["x", "y", "z"],
            "m",
            f"{name}: end-effector position (world frame){suffix}",
            switch,
            out / "ee_positions.png",
        ),
        _grid(
            t,
            trace.dx,
            trace.dx_d,
            ["ẋ", "ẏ", "ż"],
            "m/s",
            f"{name}: end-effector velocity (world frame){suffix}",
            switch,
            out / "ee_velocities.png",
        ),
        hand_path_figure(trace, out / "hand_path.png"),
    ]


def hand_path_figure(trace: Trace, path: str | Path) -> Path:
    """The hand's path seen from above (x-y) and from the side (x-z), goals numbered.

    Straight Cartesian segments show as straight lines here; a joint-space plan shows curves.
    """
    plt = _plt()
    name = trace.meta.get("experiment", "run")
    goals = np.asarray(trace.meta.get("goals", []), dtype=float).reshape(-1, 3)
    numbers = trace.meta.get("goal_numbers", list(range(1, len(goals) + 1)))
    fig, axes = plt.subplots(1, 2, figsize=(11, 5))
    for ax, (i, j), title in zip(axes, ((0, 1), (0, 2)), ("top view", "side view")):
        ax.plot(trace.x_d[:, i], trace.x_d[:, j], **DESIRED)
        ax.plot(trace.x[:, i], trace.x[:, j], **ACTUAL)
        if len(trace):  # a run that stopped on its first tick has no start to show
            ax.plot(trace.x[0, i], trace.x[0, j], "o", color="0.3", label="start")
        ax.plot(goals[:, i], goals[:, j], "s", color="#009E73", markersize=7, label="goals")
        for g, k in zip(goals, numbers):
            ax.annotate(str(k), (g[i], g[j]), textcoords="offset points", xytext=(6, 4))
        ax.set_xlabel(f"{'xyz'[i]} [m]")
        ax.set_ylabel(f"{'xyz'[j]} [m]")
        ax.set_title(title)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    fig.suptitle(
        f"{name}: hand path in the world frame (goals numbered as in the ik study)",
        x=0.02,
        ha="left",
    )
    return _save(fig, path, dpi=110)


def image_grid(
    images: list[np.ndarray], titles: list[str], path: str | Path, suptitle: str = ""
) -> Path:
    """Tile camera images with titles into one PNG."""
    plt = _plt()
    n = len(images)
    cols = min(n, 2)
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, 4.1 * rows), squeeze=False)
    for k, ax in enumerate(axes.flat):
        ax.axis("off")
        if k < n:
            ax.imshow(images[k])
            ax.set_title(titles[k], fontsize=10)
    if suptitle:
        fig.suptitle(suptitle)
    return _save(fig, path, dpi=100)


def push_figure(runs: list[dict[str, Any]], path: str | Path) -> Path:
    """Hand deflection along the push direction over time, with the commanded F/P dashed."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 4.8))
    palette = ["#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#0072B2", "#000000"]
    for k, run in enumerate(runs):
        c = palette[k % len(palette)]
        ax.plot(run["t"], 1e3 * np.asarray(run["deflection"]), color=c, label=run["label"])
        if run.get("expected") is not None:
            ax.axhline(1e3 * run["expected"], color=c, linestyle="--", linewidth=0.9)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("deflection along F [mm]")
    ax.set_title("Hand pushed by an external force (dashed: predicted deflection)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    return _save(fig, path, dpi=110)

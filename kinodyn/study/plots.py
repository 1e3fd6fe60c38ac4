"""Figures from stored results only (never runs a simulation); matplotlib loads on first use.

Desired and actual use the Okabe-Ito colour-blind-safe palette with distinct line styles:
desired dashed blue, actual solid vermilion; goal switch times are dotted grey lines.
"""

from __future__ import annotations

import re
import weakref
from pathlib import Path
from typing import Any

import numpy as np

from ..loop.trace import Trace
from .labels import metric_label
from .metrics import GOAL_TOLERANCE

DESIRED = {"color": "#0072B2", "linestyle": "--", "linewidth": 1.6, "label": "desired"}
ACTUAL = {"color": "#D55E00", "linestyle": "-", "linewidth": 1.1, "label": "actual"}


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def new_figure(figsize: tuple[float, float]) -> Any:
    """A matplotlib figure of ``figsize`` [in] whose text is drawn from cached glyphs
    (:mod:`kinodyn.study.agg_text`: the same pixels as matplotlib's Agg canvas)."""
    from .agg_text import new_figure as agg_figure

    return agg_figure(figsize)


def warm_up() -> None:
    """Load matplotlib and its fonts now rather than at the first figure (a process that will
    draw, started ahead of its work), and check the text caches once."""
    from .agg_text import why_not_cached

    _plt()
    why_not_cached()
    fig = new_figure((1, 1))
    fig.text(0.5, 0.5, "0")
    fig.canvas.draw()


#: Figures drawn and saved, kept for the next figure of the same kind and grid (see
#: :func:`_figure`): ``(kind, rows, cols, figsize, sharex) -> [(figure, axes), ...]``.
_POOL: dict[tuple[Any, ...], list[tuple[Any, Any]]] = {}
#: figure -> (its pool key, its axes) while it is being drawn; weak, so a figure whose drawing
#: failed is simply collected.
_POOLED: weakref.WeakKeyDictionary[Any, tuple[tuple[Any, ...], Any]] = weakref.WeakKeyDictionary()


def _figure(
    kind: str, rows: int, cols: int, figsize: tuple[float, float], sharex: bool = False
) -> tuple[Any, Any]:
    """(figure, axes (rows, cols)) for a figure of ``kind``: a cleared one of the same kind and
    grid when one was saved before, else a new one.

    Most of a figure's cost is matplotlib building its axes and their ticks; a run writes the
    same eight figures as the run before it, so they are built once per process and only
    their contents are redrawn (the same pixels as a new figure: tested). A figure of one
    kind receives the same layout calls every time, so nothing but its contents changes.
    """
    key = (kind, rows, cols, figsize, sharex)
    free = _POOL.get(key)
    if free:
        fig, axes = free.pop()
    else:
        fig = new_figure(figsize)
        axes = fig.subplots(rows, cols, sharex=sharex, squeeze=False)
    _POOLED[fig] = (key, axes)
    return fig, axes


#: Legends a pooled figure kept from its last use: the next use takes one back when it asks
#: for the same legend (:func:`_legend`), and the others are removed before it is drawn.
_KEPT: weakref.WeakSet[Any] = weakref.WeakSet()
#: legend -> what it was made of (:func:`_legend_key`)
_LEGEND_KEYS: weakref.WeakKeyDictionary[Any, Any] = weakref.WeakKeyDictionary()


def _legends_of(fig: Any) -> list[Any]:
    return [*fig.legends, *(ax.get_legend() for ax in fig.axes if ax.get_legend() is not None)]


def _clear(fig: Any, axes: Any) -> None:
    """Remove what a figure was drawn with (lines, shading, texts), keep its axes and, for
    the next use, its legends (see :func:`_legend`)."""
    _KEPT.update(_legends_of(fig))
    for ax in axes.flat:
        for artist in [*ax.lines, *ax.collections, *ax.patches, *ax.texts, *ax.images]:
            artist.remove()
        ax.relim()
        ax.set_autoscale_on(True)
        ax.set_title("")
        ax.set_prop_cycle(None)  # the next line without a colour starts the cycle again


def _save(
    fig: Any, path: str | Path, dpi: int = 110, layout: dict[str, float] | None = None
) -> Path:
    """Lay out (a fixed layout: ``tight_layout`` costs as much as drawing; its margins grow
    where wide tick labels would push an axis label off the figure), write ``path`` (creating
    its folder) and release the figure (to the pool of :func:`_figure`, cleared)."""
    fig.subplots_adjust(**(layout or {"left": 0.08, "right": 0.97, "bottom": 0.1, "top": 0.9}))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    canvas = fig.canvas
    for legend in _legends_of(fig):  # kept from the last use and not asked for again
        if legend in _KEPT:
            legend.remove()
            _KEPT.discard(legend)
    if hasattr(canvas, "buffer_rgba"):  # Agg: draw at ``dpi``, then kinodyn's PNG writer
        from .png import write_png

        before = fig.dpi
        fig.set_dpi(dpi)
        frozen: list[tuple[Any, Any]] = []
        try:
            frozen = freeze_ticks(fig)
            place_axis_labels(fig)
            left, bottom = _overhang(fig)
            if left or bottom:  # wide tick labels: widen the margin by what they lack
                box = fig.subplotpars
                fig.subplots_adjust(
                    left=box.left + left / fig.bbox.width,
                    bottom=box.bottom + bottom / fig.bbox.height,
                )
                thaw_ticks(frozen)  # the axes are narrower now: their ticks again
                frozen = freeze_ticks(fig)
                place_axis_labels(fig)
            canvas.draw()
            write_png(path, np.asarray(canvas.buffer_rgba()))
        finally:
            thaw_ticks(frozen)
            fig.set_dpi(before)  # as savefig leaves it: a pooled figure is built at its own dpi
    else:  # a backend without a pixel buffer (a vector one): matplotlib writes it
        fig.savefig(path, dpi=dpi)
    pooled = _POOLED.pop(fig, None)
    if pooled is not None:  # else a figure of its own (no pyplot): dropped
        key, axes = pooled
        _clear(fig, axes)
        _POOL.setdefault(key, []).append((fig, axes))
    return path


#: What a legend entry's look is read from (each artist has some of these).
_LOOKS = (
    "get_color", "get_colors", "get_facecolor", "get_edgecolor", "get_linestyle",
    "get_linestyles", "get_linewidth", "get_linewidths", "get_marker", "get_markersize",
    "get_markerfacecolor", "get_markeredgecolor", "get_markeredgewidth", "get_alpha",
    "get_hatch", "get_drawstyle", "get_fill",
)  # fmt: skip


def _legend_key(handles: list[Any], labels: list[str], options: dict[str, Any]) -> str:
    """What a legend is made of: its labels, each entry's artist type and look, its options."""
    looks = []
    for h in handles:
        look = [type(h).__name__]
        for getter in _LOOKS:
            if hasattr(h, getter):
                value = getattr(h, getter)()
                look.append(np.asarray(value).tolist() if isinstance(value, np.ndarray) else value)
        looks.append(look)
    return repr((labels, looks, sorted(options.items())))


def _legend(
    owner: Any, handles: list[Any] | None = None, labels: list[str] | None = None, **options: Any
) -> Any:
    """``owner.legend(handles, labels, **options)`` for a figure or an axes (handles and labels
    default to the axes' labelled artists), or the same legend a pooled figure kept from its
    last use: building a legend costs as much as drawing it, and a figure of one kind asks for
    the same legend every time (the same pixels: tested)."""
    if handles is None or labels is None:
        handles, labels = owner.get_legend_handles_labels()
    key = _legend_key(handles, labels, options)
    kept = owner.legends if hasattr(owner, "legends") else [owner.get_legend()]
    for legend in kept:
        if legend in _KEPT and _LEGEND_KEYS.get(legend) == key:
            _KEPT.discard(legend)
            return legend
    legend = owner.legend(handles, labels, **options)
    _LEGEND_KEYS[legend] = key
    return legend


#: The locators :func:`freeze_ticks` made (a shared axis is frozen once, through one panel).
_FROZEN: weakref.WeakSet[Any] = weakref.WeakSet()


def freeze_ticks(fig: Any) -> list[tuple[Any, Any]]:
    """Fix each axis's major tick locations for one draw, chosen once by its own locator at
    the figure's dpi and layout; returns (axis, locator) to give back (:func:`thaw_ticks`).

    Matplotlib asks an axis's locator for its ticks several times per draw (to draw them, to
    place the axis label, once per panel of a shared axis); fixed, the figure is the same
    pixels for a fraction of that (tested). Call it after the layout, at the dpi the figure is
    drawn at.
    """
    from matplotlib.ticker import FixedLocator

    frozen = []
    for ax in fig.axes:
        if not ax.axison:
            continue
        ax.apply_aspect()  # an equal-aspect axes sets its view limits now, not at the draw
        for axis in (ax.xaxis, ax.yaxis):
            locator = axis.get_major_locator()
            if locator in _FROZEN:  # a shared axis, frozen through another panel
                continue
            fixed = FixedLocator(locator())
            _FROZEN.add(fixed)
            axis.set_major_locator(fixed)
            frozen.append((axis, locator))
    return frozen


def thaw_ticks(frozen: list[tuple[Any, Any]]) -> None:
    """Give the axes frozen by :func:`freeze_ticks` their own locators back."""
    for axis, locator in frozen:
        axis.set_major_locator(locator)


#: (text, font, dpi) -> (width, height) [px] of a tick label: matplotlib's extent, kept.
_EXTENTS: dict[tuple[str, Any, float], tuple[float, float]] = {}


def place_axis_labels(fig: Any) -> None:
    """Put each axis label of ``fig`` where matplotlib's automatic placement would (its
    ``labelpad`` beyond the farthest tick label), measured once here.

    Matplotlib places a label at every draw by laying out the axis's ticks a second time and
    measuring every tick label again (a tenth of drawing a figure). Here the tick labels are
    the locator's and formatter's strings, measured with matplotlib's own text layout (kept
    per string and font), and the position is fixed for this draw: the same pixels (tested).
    Call it at the dpi the figure is drawn at, after its layout.
    """
    from matplotlib.text import Text
    from matplotlib.transforms import IdentityTransform, blended_transform_factory

    renderer = fig.canvas.get_renderer()
    px = fig.dpi / 72.0  # pixels per point
    probe = Text()  # measures a tick label not measured before
    probe.set_figure(fig)
    for ax in fig.axes:
        if not ax.axison:
            continue
        ax.apply_aspect()  # an equal-aspect axes sets its view limits now, not at the draw
        for axis, side in ((ax.xaxis, "bottom"), (ax.yaxis, "left")):
            if not axis.label.get_text() or axis.get_label_position() != side:
                continue
            tick = axis.get_major_ticks()[0]
            depth = 0.0  # the tick labels' extent beyond their anchor [px]
            if tick.label1.get_visible():
                locs = axis.get_major_locator()()
                texts = axis.get_major_formatter().format_ticks(locs)
                lo, hi = sorted(axis.get_view_interval())
                tol = 1e-10 * max(hi - lo, 1e-300)  # matplotlib's: ticks at the view's ends
                font = tick.label1.get_fontproperties()
                for loc, text in zip(locs, texts):
                    if lo - tol <= loc <= hi + tol and text:
                        key = (text, font, fig.dpi)
                        size = _EXTENTS.get(key)
                        if size is None:
                            probe.set_fontproperties(font)
                            probe.set_text(text)
                            box = probe.get_window_extent(renderer)
                            size = _EXTENTS[key] = (box.width, box.height)
                        depth = max(depth, size[1] if side == "bottom" else size[0])
                reach = (tick.get_tick_padding() + tick.get_pad()) * px + depth
            else:
                reach = tick.get_tick_padding() * px  # the tick marks only
            gap = reach + axis.labelpad * px
            if side == "bottom":
                axis.set_label_coords(
                    0.5,
                    ax.bbox.y0 - gap,
                    transform=blended_transform_factory(ax.transAxes, IdentityTransform()),
                )
            else:
                axis.set_label_coords(
                    ax.bbox.x0 - gap,
                    0.5,
                    transform=blended_transform_factory(IdentityTransform(), ax.transAxes),
                )


def _overhang(fig: Any, margin: float = 3.0) -> tuple[float, float]:
    """How far [px] the axis labels at the left and at the bottom reach beyond the figure's
    edges, ``margin`` included; (0, 0) when they fit."""
    renderer = fig.canvas.get_renderer()
    left = bottom = 0.0
    for ax in fig.axes:
        if not ax.axison:
            continue
        if ax.yaxis.label.get_text() and ax.yaxis.get_label_position() == "left":
            left = max(left, margin - ax.yaxis.label.get_window_extent(renderer).x0)
        if ax.xaxis.label.get_text() and ax.xaxis.get_label_position() == "bottom":
            bottom = max(bottom, margin - ax.xaxis.label.get_window_extent(renderer).y0)
    return left, bottom


#: A time series longer than this is drawn through each of ``MAX_POINTS // 2`` buckets' lowest
#: and highest samples, in time order: at the figures' width (under 1,100 pixels) every pixel
#: column spans several buckets, so the line covers the same pixels as with every sample, and
#: drawing costs a fraction (a 31 s run has 31,000 samples per line).
MAX_POINTS = 4000


def thin_for_drawing(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(t, y) to draw for a time series ``y`` (N,) at times ``t`` (N,): unchanged up to
    :data:`MAX_POINTS` samples or when it has gaps (NaN); else the first and last samples and,
    per bucket of consecutive samples, its minimum and maximum (see :data:`MAX_POINTS`)."""
    n = len(t)
    if n <= MAX_POINTS or not np.isfinite(y).all():
        return t, y
    buckets = MAX_POINTS // 2
    per = -(-n // buckets)  # samples per bucket (the last bucket padded with its last value)
    blocks = np.concatenate([y, np.full(buckets * per - n, y[-1])]).reshape(buckets, per)
    base = np.arange(buckets) * per
    pair = np.sort(np.stack([blocks.argmin(axis=1), blocks.argmax(axis=1)], axis=1), axis=1)
    idx = np.concatenate([[0], (base[:, None] + pair).ravel(), [n - 1]])
    idx = np.minimum(idx, n - 1)  # padding points to the last sample
    # already in time order (each bucket's two samples sorted, buckets consecutive): drop the
    # repeats (a bucket whose lowest and highest sample coincide, the padding)
    keep = np.concatenate([[True], idx[1:] != idx[:-1]])
    return t[idx[keep]], y[idx[keep]]


def _line(ax: Any, t: np.ndarray, y: np.ndarray, *args: Any, **style: Any) -> Any:
    """``ax.plot`` of a time series, thinned for drawing (:func:`thin_for_drawing`)."""
    return ax.plot(*thin_for_drawing(t, y), *args, **style)


def _time_axes(axes: Any, n: int, cols: int) -> None:
    """Label the time axis under each column of a grid of ``n`` panels; where the last row has
    an empty slot, the panel above it carries its column's time axis."""
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    if n % cols:
        axes[-1][-1].set_xlabel("")
        axes[-2][-1].set_xlabel("time [s]")
        axes[-2][-1].tick_params(labelbottom=True)


def _mark_switches(ax: Any, switch_times: list[float]) -> None:
    """A dotted grey line across the panel at each goal switch after the first (one artist)."""
    if len(switch_times) > 1:  # what ax.vlines draws, without its argument handling
        from matplotlib.collections import LineCollection

        x = np.asarray(switch_times[1:], dtype=float)
        lines = LineCollection(
            list(
                np.stack([np.stack([x, np.zeros_like(x)], 1), np.stack([x, np.ones_like(x)], 1)], 1)
            ),
            colors="0.6",
            linestyles=":",
            linewidths=0.9,
            transform=ax.get_xaxis_transform(),
        )
        ax.add_collection(lines, autolim=False)
        ax.update_datalim(np.stack([x, np.zeros_like(x)], 1), updatey=False)  # as vlines
        ax.autoscale_view(scaley=False)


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


#: The fixed layout of the one-subplot-per-joint figures.
GRID_LAYOUT = {
    "left": 0.09,
    "right": 0.98,
    "bottom": 0.06,
    "top": 0.9,
    "hspace": 0.3,
    "wspace": 0.28,
}


def grid_layout(fig: Any) -> dict[str, float]:
    """:data:`GRID_LAYOUT` with margins of at least 0.8 in at the left and 0.5 in at the
    bottom: the tick and axis labels fit on every grid (fractions alone cut them on the
    shorter and narrower ones)."""
    width, height = fig.get_size_inches()
    return {
        **GRID_LAYOUT,
        "left": max(GRID_LAYOUT["left"], 0.8 / width),
        "bottom": max(GRID_LAYOUT["bottom"], 0.5 / height),
    }


def _figure_legend(
    fig: Any, axes: Any, ncol: int, rename: dict[str, str] | None = None, **kwargs: Any
) -> None:
    """One legend for the figure, with every entry drawn in any of its subplots once."""
    handles, labels = [], []
    for row in axes:
        for ax in row:
            for h, lbl in zip(*ax.get_legend_handles_labels()):
                lbl = (rename or {}).get(lbl, lbl)
                if lbl not in labels:
                    handles.append(h)
                    labels.append(lbl)
    _legend(fig, handles, labels, loc="upper right", ncol=ncol, frameon=False, **kwargs)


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
    n = actual.shape[1]
    cols = 1 if n <= 3 else 2
    rows = int(np.ceil(n / cols))
    fig, axes = _figure(
        f"grid{n}", rows, cols, (10 if cols == 2 else 8, 1.9 * rows + 0.8), sharex=True
    )
    for k in range(rows * cols):
        ax = axes[k // cols][k % cols]
        if k >= n:
            ax.axis("off")
            continue
        _line(ax, t, desired[:, k], **{**DESIRED, "label": desired_label})
        _line(ax, t, actual[:, k], **ACTUAL)
        _mark_switches(ax, switch)
        if bounds is not None:
            _mark_limits(ax, float(bounds[0][k]), float(bounds[1][k]))
        ax.set_ylabel(f"{labels[k]} [{unit}]")
        ax.grid(True, alpha=0.3)
    _time_axes(axes, n, cols)
    _figure_legend(fig, axes, ncol=3)
    fig.suptitle(title, x=0.02, ha="left")
    return _save(fig, path, layout=grid_layout(fig))


#: Every tracking run's figures, with their captions.
TRACKING_FIGURES = (
    ("joint_positions.png", "desired and actual joint positions"),
    ("joint_velocities.png", "desired and actual joint velocities"),
    ("ee_positions.png", "desired and actual end-effector positions"),
    ("ee_velocities.png", "desired and actual end-effector velocities"),
    ("hand_path.png", "hand path seen from above and from the side"),
    ("errors.png", "tracking errors over time (dotted lines: a new goal's segment starts)"),
    ("torques.png", "commanded and applied joint torques against the effort limits"),
    (
        "orientation.png",
        "hand orientation as a rotation vector from the start orientation (world axes), desired "
        "dashed, and the orientation error",
    ),
)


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
    return (
        [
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
            error_figure(trace, out / "errors.png"),
            torque_figure(
                trace,
                np.asarray(lim["effort"], float) if "effort" in lim else None,
                out / "torques.png",
            ),
        ]
        + ([orientation_figure(trace, out / "orientation.png")] if trace.has_orientation else [])
        + (
            [stop_torque_figure(trace, out / "stop_torques.png")]
            if "tau_limit" in trace.arrays and np.any(trace.tau_limit)
            else []
        )
    )


def hand_path_figure(trace: Trace, path: str | Path) -> Path:
    """The hand's path seen from above (x-y) and from the side (x-z), goals numbered.

    Straight Cartesian segments show as straight lines here; a joint-space plan shows curves.
    """
    name = trace.meta.get("experiment", "run")
    goals = np.asarray(trace.meta.get("goals", []), dtype=float).reshape(-1, 3)
    numbers = trace.meta.get("goal_numbers", list(range(1, len(goals) + 1)))
    fig, grid = _figure("hand_path", 1, 2, (11, 5))
    axes = grid[0]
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
    _legend(axes[0], loc="best", fontsize=8)
    fig.suptitle(
        f"{name}: hand path in the world frame (goals numbered as in the ik study)",
        x=0.02,
        ha="left",
    )
    return _save(
        fig,
        path,
        dpi=110,
        layout={"left": 0.085, "right": 0.98, "bottom": 0.1, "top": 0.86, "wspace": 0.2},
    )


def image_grid(
    images: list[np.ndarray], titles: list[str], path: str | Path, suptitle: str = ""
) -> Path:
    """Tile camera images with titles into one PNG."""
    n = len(images)
    cols = min(n, 3)
    rows = int(np.ceil(n / cols))
    fig = new_figure((5.0 * cols, 4.1 * rows))
    axes = fig.subplots(rows, cols, squeeze=False)
    for k, ax in enumerate(axes.flat):
        ax.axis("off")
        if k < n:
            ax.imshow(images[k])
            ax.set_title(titles[k], fontsize=9)
    if suptitle:
        fig.suptitle(suptitle)
    return _save(
        fig,
        path,
        dpi=100,
        layout={"left": 0.02, "right": 0.98, "bottom": 0.02, "top": 0.88, "wspace": 0.05},
    )


#: Okabe-Ito colours (colour-blind safe), and line styles to multiply them: ``styles(n)`` gives
#: n distinct (colour, line style, marker) combinations for any n.
OKABE_ITO = ("#D55E00", "#0072B2", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000", "#F0E442")
LINE_STYLES = ("-", "--", "-.", ":")
MARKERS = ("", "o", "s", "^")


def styles(n: int) -> list[dict[str, Any]]:
    """``n`` plot styles, all distinct: colours first, then line styles, then markers."""
    out = []
    for k in range(n):
        c = OKABE_ITO[k % len(OKABE_ITO)]
        rest = k // len(OKABE_ITO)
        ls = LINE_STYLES[rest % len(LINE_STYLES)]
        marker = MARKERS[(rest // len(LINE_STYLES)) % len(MARKERS)]
        out.append({"color": c, "linestyle": ls, "marker": marker, "markevery": 0.1})
    return out


def push_figure(runs: list[dict[str, Any]], path: str | Path) -> Path:
    """Hand deflection along the push direction over time, the predicted deflection of each case
    as a thin line of its colour; the legend sits outside the axes so it hides no data."""
    fig, grid = _figure("push", 1, 1, (11, 4.8))
    ax = grid[0][0]
    for run, style in zip(runs, styles(len(runs))):
        ax.plot(
            run["t"],
            1e3 * np.asarray(run["deflection"]),
            label=run["label"],
            linewidth=1.2,
            **style,
        )
        if run.get("expected") is not None:
            ax.axhline(
                1e3 * run["expected"], color=style["color"], linestyle=(0, (1, 3)), linewidth=0.9
            )
    ax.set_xlabel("time [s]")
    ax.set_ylabel("deflection along F [mm]")
    ax.set_title("Hand pushed by an external force (dotted: the predicted deflection of each case)")
    ax.grid(True, alpha=0.3)
    _legend(ax, fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    return _save(
        fig, path, dpi=110, layout={"left": 0.07, "right": 0.66, "bottom": 0.11, "top": 0.9}
    )


#: Smallest vertical span of an error plot [m or rad]: noise below it is not magnified.
MIN_SPAN = {"m": 1e-4, "rad": 1e-4, "N·m": 1.0}


def _min_span(ax: Any, span: float) -> None:
    lo, hi = ax.get_ylim()
    if hi - lo < span:
        mid = 0.5 * (hi + lo)
        ax.set_ylim(mid - span / 2, mid + span / 2)


def _two_panels(
    fig: Any, axes: tuple[Any, Any], switch: list[float], title: str, path: Any
) -> Path:
    """Finish a figure of two stacked time panels: goal switches dotted, grids, legends beside
    the axes (they hide no data), the time label, the title, a fixed layout."""
    for ax in axes:
        _mark_switches(ax, switch)
        ax.grid(True, alpha=0.3)
        _legend(ax, fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    axes[1].set_xlabel("time [s]  (dotted: a new goal's segment starts)")
    fig.suptitle(title, x=0.02, ha="left")
    return _save(
        fig, path, layout={"left": 0.08, "right": 0.84, "bottom": 0.08, "top": 0.92, "hspace": 0.12}
    )


def error_figure(trace: Trace, path: str | Path) -> Path:
    """Tracking errors over time: the hand position error (norm and per axis) [mm] and each
    joint's error against the joint plan [rad], goal switches dotted."""
    name = trace.meta.get("experiment", "run")
    switch = list(trace.meta.get("switch_times", [0.0]))
    t = trace.t
    fig, grid = _figure("errors", 2, 1, (10, 7), sharex=True)
    ax1, ax2 = grid[:, 0]
    e = 1e3 * (trace.x - trace.x_d)  # (N, 3) [mm]
    _line(ax1, t, np.linalg.norm(e, axis=1), color="#000000", linewidth=1.4, label="‖p − p_d‖")
    ax1.axhline(1e3 * GOAL_TOLERANCE, color="#009E73", linestyle="--", linewidth=1.0,
                label=f"{1e3 * GOAL_TOLERANCE:g} mm: a goal counts as reached")  # fmt: skip
    for k, (axis, style) in enumerate(zip("xyz", styles(3))):
        _line(ax1, t, e[:, k], label=f"{axis} − {axis}_d", linewidth=0.9, color=style["color"])
    ax1.set_ylabel("hand position error [mm]")
    _min_span(ax1, 1e3 * MIN_SPAN["m"])
    ejoint = trace.q - trace.q_d
    for k, style in enumerate(styles(ejoint.shape[1])):
        _line(ax2, t, ejoint[:, k], label=f"θ{k + 1}", linewidth=0.9, color=style["color"],
              linestyle=style["linestyle"])  # fmt: skip
    plan = "the joint plan" if trace.meta.get("space") == "joint" else "the IK joint plan"
    ax2.set_ylabel(f"joint error vs {plan} [rad]")
    _min_span(ax2, MIN_SPAN["rad"])
    return _two_panels(fig, (ax1, ax2), switch, f"{name}: tracking errors", path)


def orientation_figure(trace: Trace, path: str | Path) -> Path:
    """The hand orientation over time: r = log(R R₀ᵀ) [rad] (world axes; R₀ the planned start
    orientation), actual solid and desired dashed, and the error angle ‖log(R R_dᵀ)‖ [mrad]."""
    from ..model.rotations import log_so3, quaternion_to_matrix

    name = trace.meta.get("experiment", "run")
    switch = list(trace.meta.get("switch_times", [0.0]))
    t = trace.t
    R = quaternion_to_matrix(trace.quat)
    R_d = quaternion_to_matrix(trace.quat_d)
    R0_T = R_d[0].T
    r, r_d = log_so3(R @ R0_T), log_so3(R_d @ R0_T)
    e = log_so3(R @ np.swapaxes(R_d, 1, 2))
    fig, grid = _figure("orientation", 2, 1, (10, 7), sharex=True)
    ax1, ax2 = grid[:, 0]
    for k, (axis, style) in enumerate(zip("xyz", styles(3))):
        _line(ax1, t, r[:, k], color=style["color"], linewidth=1.2, label=f"r_{axis}")
        _line(ax1, t, r_d[:, k], color=style["color"], linewidth=1.0, linestyle="--",
              label=f"r_{axis}, desired")  # fmt: skip
    ax1.set_ylabel("rotation from the start [rad]")
    _min_span(ax1, MIN_SPAN["rad"])
    _line(ax2, t, 1e3 * np.linalg.norm(e, axis=1), color="#000000", linewidth=1.4,
          label="‖log(R R_dᵀ)‖")  # fmt: skip
    for k, (axis, style) in enumerate(zip("xyz", styles(3))):
        _line(ax2, t, 1e3 * e[:, k], color=style["color"], linewidth=0.9, label=f"e_{axis}")
    ax2.set_ylabel("orientation error [mrad]")
    _min_span(ax2, 1e3 * MIN_SPAN["rad"])
    return _two_panels(fig, (ax1, ax2), switch, f"{name}: hand orientation", path)


def _joint_torque_panels(
    trace: Trace, key: str, ylabel: str, draw: Any, title: str, path: str | Path, **legend: Any
) -> Path:
    """One panel per joint of torques [N·m] over time (two columns past three joints), each
    drawn by ``draw(ax, k)``, with the goal switches, a shared time axis and one legend."""
    n = trace.tau_cmd.shape[1]
    cols = 1 if n <= 3 else 2
    rows = int(np.ceil(n / cols))
    fig, axes = _figure(f"{key}{n}", rows, cols, (10, 1.9 * rows + 0.8), sharex=True)
    for k in range(rows * cols):
        ax = axes[k // cols][k % cols]
        if k >= n:
            ax.axis("off")
            continue
        draw(ax, k)
        _min_span(ax, MIN_SPAN["N·m"])
        _mark_switches(ax, list(trace.meta.get("switch_times", [0.0])))
        ax.set_ylabel(ylabel.format(k + 1))
        ax.grid(True, alpha=0.3)
    _time_axes(axes, n, cols)
    _figure_legend(fig, axes, fontsize=8, **legend)
    fig.suptitle(f"{trace.meta.get('experiment', 'run')}: {title}", x=0.02, ha="left")
    return _save(fig, path, layout=grid_layout(fig))


def torque_figure(trace: Trace, effort: np.ndarray | None, path: str | Path) -> Path:
    """Commanded and applied torque of each joint against its effort limit (shaded beyond)."""

    def draw(ax: Any, k: int) -> None:
        _line(ax, trace.t, trace.tau_cmd[:, k], color="#0072B2", linewidth=0.9, label="commanded")
        _line(ax, trace.t, trace.tau_applied[:, k], color="#D55E00", linewidth=0.9,
              linestyle="--", label="applied (after saturation, damping)")  # fmt: skip
        if effort is not None:  # shaded when in view; always stated
            _mark_limits(ax, -float(effort[k]), float(effort[k]))
            ax.text(0.99, 0.95, f"limit ±{float(effort[k]):g} N·m", transform=ax.transAxes,
                    ha="right", va="top", fontsize=7, color="0.35")  # fmt: skip

    return _joint_torque_panels(trace, "torques", "τ{} [N·m]", draw,
                                "joint torques (joint-stop torques: stop_torques.png)", path,
                                ncol=4, rename={"joint limit": "effort limit"})  # fmt: skip


def stop_torque_figure(trace: Trace, path: str | Path) -> Path:
    """The torques the joint stops applied (``tau_limit``), one panel per joint, on axes of
    their own: hundreds of N·m at a stop beside a command of a few would flatten the command."""

    def draw(ax: Any, k: int) -> None:
        _line(ax, trace.t, trace.tau_limit[:, k], color="#009E73", linewidth=0.9,
              label="joint stop's torque")  # fmt: skip

    return _joint_torque_panels(trace, "stops", "τ{} stop [N·m]", draw,
                                "torques the joint stops applied", path, ncol=2)  # fmt: skip


# ---------------------------------------------------------------------- sweeps
def _numeric(values: list[Any]) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def sweep_figures(
    rows: list[dict[str, Any]],
    grid: dict[str, list[Any]],
    sampled: bool,
    metrics: list[str],
    out_dir: str | Path,
    key_labels: dict[str, str] | None = None,
    captions: dict[Path, str] | None = None,
) -> list[Path]:
    """The figures of a sweep, from its table's rows, per metric: the metric against the one
    numeric grid parameter (a line per experiment; a band of the samples' 5–95 % where a grid
    point has several), a heatmap over two grid parameters (the median over samples; failed
    points marked), and, for random samples, the distributions side by side per group. Metrics
    are shown in words in the unit people read them in (:func:`~kinodyn.study.labels.metric_label`),
    the grid's keys as ``key_labels`` names them (words with units; the key itself by default);
    ``captions``, when given, receives each figure's caption in words."""
    out = Path(out_dir)
    paths: list[Path] = []
    names = dict(key_labels or {})
    experiments = list(dict.fromkeys(str(r.get("experiment", "")) for r in rows))
    numeric_keys = [k for k, v in grid.items() if _numeric(v) and len(v) > 1]

    def add(path: Path, caption: str) -> None:
        paths.append(path)
        if captions is not None:
            captions[path] = caption

    for metric in metrics:
        words = metric_label(metric)[0]
        if len(numeric_keys) == 1:
            key = numeric_keys[0]
            add(_sweep_line(rows, key, metric, experiments, sampled, out, names),
                f"{words} against {names.get(key, key)}")  # fmt: skip
        elif len(numeric_keys) >= 2:
            kx, ky = numeric_keys[:2]
            for exp in experiments:
                add(_sweep_heatmap(rows, numeric_keys[:2], metric, exp, out, names),
                    f"{exp + ': ' if exp else ''}{words} over {names.get(kx, kx)} and "
                    f"{names.get(ky, ky)}")  # fmt: skip
        if sampled or (not numeric_keys and len(experiments) > 1):
            add(_sweep_distributions(rows, grid, metric, experiments, out),
                f"{words} of every point, per group")  # fmt: skip
    return paths


def _values(rows: list[dict[str, Any]], metric: str) -> np.ndarray:
    return np.array([
        float(r[metric]) if r.get("state") == "complete" and isinstance(r.get(metric), (int, float))
        else np.nan for r in rows
    ])  # fmt: skip


def _sweep_line(rows, key, metric, experiments, sampled, out, names) -> Path:  # type: ignore[no-untyped-def]
    label, scale = metric_label(metric)
    fig = new_figure((8, 5))
    ax = fig.subplots()
    any_failed = any_flagged = any_band = False
    for exp, style in zip(experiments, styles(len(experiments))):
        mine = [r for r in rows if str(r.get("experiment", "")) == exp]
        xs = sorted({r[key] for r in mine})
        med, lo, hi = [], [], []
        most = 0  # the most complete samples at one grid point
        for x in xs:
            v = scale * _values([r for r in mine if r[key] == x], metric)
            v = v[np.isfinite(v)]
            most = max(most, len(v))
            med.append(np.median(v) if len(v) else np.nan)
            lo.append(np.percentile(v, 5) if len(v) else np.nan)
            hi.append(np.percentile(v, 95) if len(v) else np.nan)
        band = sampled and most > 1  # a band of one sample would be a line
        any_band |= band
        ax.plot(xs, med, color=style["color"], linestyle=style["linestyle"],
                marker=style["marker"] or "o",
                label=(exp or "all points") + (" (median)" if band else ""))  # fmt: skip
        if band:
            ax.fill_between(xs, lo, hi, color=style["color"], alpha=0.2, linewidth=0)
        failed = [
            x
            for x in xs
            if not np.isfinite(_values([r for r in mine if r[key] == x], metric)).any()
        ]
        any_failed |= bool(failed)
        any_flagged |= any(r.get("flags") for r in mine)
        for x in failed:
            ax.axvline(x, color="#D55E00", linestyle=":", linewidth=1.0)
        bad = [r for r in mine if r.get("flags")]
        if bad:  # points whose numbers are not a result (sweep.md says why)
            ax.plot([r[key] for r in bad], scale * _values(bad, metric), "x", color="#D55E00",
                    markersize=9, markeredgewidth=2, linestyle="none",
                    label=f"{exp + ': ' if exp else ''}flagged point")  # fmt: skip
    ax.set_xlabel(names.get(key, key))
    ax.set_ylabel(label)
    ax.grid(True, alpha=0.3)
    title = f"{label.split(' [')[0]} against {names.get(key, key).split(' [')[0]}"
    if any_band:
        title += " (band: 5–95 % of the samples)"
    notes = [n for n, shown in (("dotted: no complete point", any_failed),
                                ("×: flagged, not a result", any_flagged)) if shown]  # fmt: skip
    ax.set_title(title + (f"  ({'; '.join(notes)})" if notes else ""), fontsize=10)
    _legend(ax, fontsize=8, frameon=False)
    safe = re.sub(r"[^A-Za-z0-9_]+", "_", f"{metric}_vs_{key}")
    return _save(
        fig, out / f"{safe}.png", layout={"left": 0.12, "right": 0.97, "bottom": 0.12, "top": 0.9}
    )


def _sweep_heatmap(rows, keys, metric, exp, out, names) -> Path:  # type: ignore[no-untyped-def]
    from matplotlib.patches import Rectangle

    label, scale = metric_label(metric)
    kx, ky = keys
    mine = [r for r in rows if str(r.get("experiment", "")) == exp]
    xs = sorted({r[kx] for r in mine})
    ys = sorted({r[ky] for r in mine})
    Z = np.full((len(ys), len(xs)), np.nan)
    for i, y in enumerate(ys):
        for j, x in enumerate(xs):
            v = scale * _values([r for r in mine if r[kx] == x and r[ky] == y], metric)
            v = v[np.isfinite(v)]
            if len(v):
                Z[i, j] = np.median(v)
    fig = new_figure((8, 6))
    ax = fig.subplots()
    im = ax.imshow(Z, origin="lower", aspect="auto", cmap="viridis")
    fig.colorbar(im, ax=ax, label=label)
    ax.set_xticks(range(len(xs)), [f"{x:g}" for x in xs])
    ax.set_yticks(range(len(ys)), [f"{y:g}" for y in ys])
    ax.set_xlabel(names.get(kx, kx))
    ax.set_ylabel(names.get(ky, ky))
    finite = Z[np.isfinite(Z)]
    mid = float(np.median(finite)) if len(finite) else 0.0
    flagged = 0
    for i, y in enumerate(ys):
        for j, x in enumerate(xs):
            cell = [r for r in mine if r[kx] == x and r[ky] == y]
            marked = sum(1 for r in cell if r.get("flags"))
            text = "failed" if not np.isfinite(Z[i, j]) else f"{Z[i, j]:.3g}"
            if marked and np.isfinite(Z[i, j]):
                text += f"\n× {marked}/{len(cell)} flagged"
                flagged += 1
                ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, hatch="xx",
                                       edgecolor="#D55E00", linewidth=0))  # fmt: skip
            ax.text(j, i, text, ha="center", va="center", fontsize=8,
                    color="white" if not np.isfinite(Z[i, j]) or Z[i, j] < mid else "black")  # fmt: skip
    notes = ["median over samples"] if len(mine) > len(xs) * len(ys) else []
    if not np.isfinite(Z).all():
        notes.append("'failed': no complete point")
    if flagged:
        notes.append("hatched ×: flagged points, not a result")
    head = f"{exp + ': ' if exp else ''}{label}"
    ax.set_title(head + (f"\n({'; '.join(notes)})" if notes else ""), fontsize=10)
    safe = re.sub(r"[^A-Za-z0-9_]+", "_", f"{exp}_{metric}_{kx}_{ky}".strip("_"))
    return _save(
        fig,
        out / f"heatmap_{safe}.png",
        layout={"left": 0.12, "right": 0.98, "bottom": 0.1, "top": 0.9},
    )


def _sweep_distributions(rows, grid, metric, experiments, out) -> Path:  # type: ignore[no-untyped-def]
    keys = (["experiment"] if len(experiments) > 1 else []) + list(grid)
    groups: dict[str, np.ndarray] = {}
    for r in rows:
        label = "\n".join(f"{k.split('.')[-1]}={r.get(k)}" for k in keys) or "all"
        groups.setdefault(label, np.array([]))
        groups[label] = np.append(groups[label], _values([r], metric))
    labels = list(groups)
    unit_label, scale = metric_label(metric)
    data = [scale * v[np.isfinite(v)] for v in groups.values()]
    fig = new_figure((max(7.5, 1.2 * len(labels) + 2), 5))
    ax = fig.subplots()
    ax.boxplot([d if len(d) else [np.nan] for d in data], whis=(5, 95), showfliers=True)
    rng = np.random.default_rng(0)
    for i, d in enumerate(data, 1):
        ax.plot(
            i + rng.uniform(-0.15, 0.15, len(d)), d, ".", color="#0072B2", alpha=0.35, markersize=3
        )
    ax.set_xticks(range(1, len(labels) + 1), labels, fontsize=8)
    ax.set_ylabel(unit_label)
    counts = ", ".join(f"{len(d)}/{len(groups[k])}" for k, d in zip(labels, data))
    every = np.concatenate([d for d in data if len(d)]) if any(len(d) for d in data) else None
    if every is not None and every.min() > 0 and every.max() / every.min() > 30:
        ax.set_yscale("log")  # errors spread over decades
    ax.set_title(
        f"{unit_label.split(' [')[0]} per group\nbox 25–75 %, whiskers 5–95 %, dots: every "
        f"complete point ({counts})",
        fontsize=9,
    )
    ax.grid(True, axis="y", alpha=0.3)
    safe = re.sub(r"[^A-Za-z0-9_]+", "_", f"distribution_{metric}")
    return _save(
        fig, out / f"{safe}.png", layout={"left": 0.12, "right": 0.98, "bottom": 0.18, "top": 0.88}
    )

"""The experiment layer: a registry of experiment kinds, each run into a self-describing folder.

``run_experiment(config, runs_dir)`` runs one experiment and writes ``runs_dir/<name>/`` with
``config.json`` (the resolved config), ``metrics.json``, results (``trace.npz`` or tables) and
``figures/*.png``. Which kind runs a config is found in :data:`~kinodyn.study.kinds.KINDS` by its ``kind``; the
built-in kinds (:mod:`.ik_study`, :mod:`.tracking`, :mod:`.push`) are registered here.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ...errors import KinodynError, OutputError, RunStoppedError
from ..config import ExperimentConfig
from ..kinds import KINDS, ExperimentKind, RunOptions, register_kind
from . import ik_study, push, tracking

__all__ = [
    "KINDS",
    "ExperimentKind",
    "RunOptions",
    "check_experiment",
    "draw_outputs",
    "register_kind",
    "replot",
    "run_experiment",
]


for _module in (ik_study, tracking, push):
    KINDS.register(_module.KIND.name, _module.KIND, builtin=True)


def check_experiment(config: ExperimentConfig, options: RunOptions | None = None) -> None:
    """Everything about ``config`` that can be checked without simulating: the robot loads,
    the goals load, a tracking run has a reachable goal and fits in memory. ``kinodyn run``
    checks every experiment this way before it runs the first, so bad input found late never
    leaves some folders written and others not.

    Raises:
        KinodynError: what is wrong, in one line.
    """
    KINDS.get(config.kind).check(config, options or RunOptions())


def run_experiment(
    config: ExperimentConfig, runs_dir: str | Path, options: RunOptions | None = None
) -> dict[str, Any]:
    """Run ``config`` and write its folder ``runs_dir/<config.name>``; returns its metrics.

    The data (config, results, metrics) are committed first; the figures and pages are drawn
    after, from the folder (:func:`draw_outputs`). A run stopped while drawing (Ctrl-C, a
    process manager's SIGTERM) or whose figures fail keeps its data, and the error says so.

    Raises:
        RunStoppedError: the run, or the drawing after it, stopped midway (data kept).
        OutputError: the run is complete and stored, its figures or pages could not be drawn.
    """
    import dataclasses

    kind = KINDS.get(config.kind)
    opts = options or RunOptions()
    folder = Path(runs_dir) / config.name
    try:
        metrics = kind.run(config, folder, dataclasses.replace(opts, figures=False))
    except RunStoppedError as stop:
        if opts.figures and (folder / "config.json").is_file():
            _draw_after(folder, stop)
        raise
    if opts.figures:
        _draw_after(folder, None)
    return metrics


def _draw_after(folder: Path, stop: RunStoppedError | None) -> None:
    """Draw a committed run's figures and pages; a stop or failure while drawing keeps the
    data and says so (added to ``stop``, the run's own stop, when there is one)."""
    how = f"`kinodyn plot {folder}` and `kinodyn replay {folder}` draw them from its data"
    try:
        draw_outputs(folder)
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM while drawing: the data are committed
        if stop is not None:
            stop.args = (f"{stop}; its figures were not drawn ({how})",)
            stop.interrupted = True
            return
        raise RunStoppedError(
            f"{folder.name}: stopped while drawing its figures; the run is complete and "
            f"stored in {folder} ({how})",
            interrupted=True,
            folder=str(folder),
        ) from None
    except (KinodynError, ValueError, KeyError, TypeError, IndexError, OSError) as exc:
        if stop is not None:
            stop.args = (f"{stop}; its figures were not drawn: {exc}",)
            return
        raise OutputError(
            f"{folder.name}: figures not drawn (the run's data are stored): {exc}; {how}"
        ) from exc


def read_run_config(run_dir: str | Path) -> dict[str, Any]:
    """The ``config.json`` of a run folder, checked to be a table with a known ``kind``.

    Raises:
        InvalidInputError: not a run folder, or its config is malformed.
    """
    import json

    from ...errors import ConfigError, InvalidInputError

    cfg_path = Path(run_dir) / "config.json"
    if not cfg_path.is_file():
        raise InvalidInputError(f"{str(run_dir)!r} is not a run folder (no config.json)")
    try:
        data = json.loads(cfg_path.read_text())
        kind = data["kind"]
    except (ValueError, KeyError, TypeError, OSError) as exc:
        raise InvalidInputError(f"{cfg_path}: not a kinodyn run config ({exc})") from None
    try:
        KINDS.get(kind)
    except ConfigError:
        raise InvalidInputError(f"{cfg_path}: unknown experiment kind {kind!r}") from None
    return dict(data)


def replot(run_dir: str | Path) -> list[Path]:
    """Re-make the figures of a run folder from its stored results alone.

    The new figures are drawn into a hidden sibling folder and swapped in at the end, so a
    folder whose data turn out to be malformed keeps its earlier figures.

    Raises:
        InvalidInputError: not a run folder, or a file in it is malformed (the message names it).
    """
    import os
    import shutil

    from ...errors import InvalidInputError, KinodynError

    run_dir = Path(run_dir)
    kind = KINDS.get(read_run_config(run_dir)["kind"])
    staging = run_dir / f".figures.partial-{os.getpid()}"
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir()
    try:
        paths = kind.plot(run_dir, staging)
    except BaseException as exc:  # nothing half-drawn stays, whatever stopped the drawing
        shutil.rmtree(staging, ignore_errors=True)
        if isinstance(exc, KinodynError) or not isinstance(
            exc, (ValueError, KeyError, TypeError, IndexError, OSError)
        ):
            raise
        raise InvalidInputError(
            f"{run_dir}: cannot re-make the figures, a file is malformed "
            f"({type(exc).__name__}: {str(exc)[:120]})"
        ) from None
    if not any(staging.iterdir()):  # a kind without figures: no empty folder
        staging.rmdir()
        return []
    final = run_dir / "figures"
    old = run_dir / f".figures.old-{os.getpid()}"
    if final.exists():
        os.replace(final, old)
    os.replace(staging, final)
    shutil.rmtree(old, ignore_errors=True)
    return [final / p.name for p in paths]


def draw_outputs(run_dir: str | Path) -> list[Path]:
    """Everything a run with figures shows, drawn from its folder's stored data alone: the
    figures (:func:`replot`) and its kind's pages (the replay page) — what ``kinodyn run`` draws
    in a second process while the next experiment simulates (:mod:`kinodyn.study.execution`), and
    the same pixels as a run drawing its own.

    Raises:
        InvalidInputError: not a run folder, or a file in it is malformed.
    """
    run_dir = Path(run_dir)
    paths = replot(run_dir)
    kind = KINDS.get(read_run_config(run_dir)["kind"])
    return paths + list(kind.pages(run_dir))

"""The experiment layer: a registry of experiment kinds, each run into a self-describing folder.

``run_experiment(config, runs_dir)`` runs one experiment and writes ``runs_dir/<name>/`` with
``config.json`` (the resolved config), ``metrics.json``, results (``trace.npz`` or tables) and
``figures/*.png``. Which function runs a config is chosen by its ``kind``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..config import ExperimentConfig


@dataclass
class RunOptions:
    """How to run: progress bar, video, and an optional goals file overriding the config's."""

    progress: bool = True
    video: bool = False
    goals_file: str | None = None


def _registry() -> dict[str, Callable[..., dict[str, Any]]]:
    from . import ik_study, push, tracking

    return {"ik": ik_study.run, "tracking": tracking.run, "push": push.run}


def check_experiment(config: ExperimentConfig, options: RunOptions | None = None) -> None:
    """Everything about ``config`` that can be checked without simulating: the robot loads,
    the goals load, a tracking run has a reachable goal and fits in memory. ``kinodyn run``
    checks every experiment this way before it runs the first, so bad input found late never
    leaves some folders written and others not.

    Raises:
        KinodynError: what is wrong, in one line.
    """
    from . import common

    opts = options or RunOptions()
    robot = config.build_robot()
    if config.kind in ("ik", "tracking"):
        goals = common.goals_of(config, opts.goals_file)
        if config.kind == "tracking":
            ik = common.solve_goals(robot, config, goals)
            keep = ik.converged if config.goals.select == "reachable" else ik.converged | True
            common.require(
                bool(keep.any()), f"{config.name}: none of the {len(goals)} goals is reachable"
            )
            tr = config.trajectory
            seconds = tr.segment_duration * int(keep.sum()) + tr.hold
            common.check_run_size(config.name, int(seconds / config.plant.time_step), robot.nq)
    if config.kind == "push":
        pc = config.push
        ticks = int((pc.settle + pc.duration + pc.release) / config.plant.time_step)
        n_cases = len(pc.forces) * (len(pc.stiffnesses) + 1)
        common.check_run_size(config.name, ticks, robot.nq, runs=n_cases)


def run_experiment(
    config: ExperimentConfig, runs_dir: str | Path, options: RunOptions | None = None
) -> dict[str, Any]:
    """Run ``config`` and write its folder ``runs_dir/<config.name>``; returns its metrics."""
    return _registry()[config.kind](config, Path(runs_dir) / config.name, options or RunOptions())


def replot(run_dir: str | Path) -> list[Path]:
    """Re-make the figures of a run folder from its stored results alone.

    The new figures are drawn into a hidden sibling folder and swapped in at the end, so a
    folder whose data turn out to be malformed keeps its earlier figures.

    Raises:
        InvalidInputError: not a run folder, or a file in it is malformed (the message names it).
    """
    import json
    import os
    import shutil

    from ..errors import InvalidInputError, KinodynError

    run_dir = Path(run_dir)
    cfg_path = run_dir / "config.json"
    if not cfg_path.is_file():
        raise InvalidInputError(f"{str(run_dir)!r} is not a run folder (no config.json)")
    try:
        kind = json.loads(cfg_path.read_text())["kind"]
    except (ValueError, KeyError, TypeError, OSError) as exc:
        raise InvalidInputError(f"{cfg_path}: not a kinodyn run config ({exc})") from None
    from . import ik_study, push, tracking

    plotters: dict[str, Callable[..., list[Path]]] = {
        "ik": ik_study.plot,
        "tracking": tracking.plot,
        "push": push.plot,
    }
    if kind not in plotters:
        raise InvalidInputError(f"{cfg_path}: unknown experiment kind {kind!r}")
    staging = run_dir / f".figures.partial-{os.getpid()}"
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir()
    try:
        paths = plotters[kind](run_dir, figures_dir=staging)
    except KinodynError:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    except (ValueError, KeyError, TypeError, IndexError, OSError) as exc:
        shutil.rmtree(staging, ignore_errors=True)
        raise InvalidInputError(
            f"{run_dir}: cannot re-make the figures, a file is malformed "
            f"({type(exc).__name__}: {str(exc)[:120]})"
        ) from None
    final = run_dir / "figures"
    old = run_dir / f".figures.old-{os.getpid()}"
    if final.exists():
        os.replace(final, old)
    os.replace(staging, final)
    shutil.rmtree(old, ignore_errors=True)
    return [final / p.name for p in paths]

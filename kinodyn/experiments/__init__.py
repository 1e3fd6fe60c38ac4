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


def run_experiment(
    config: ExperimentConfig, runs_dir: str | Path, options: RunOptions | None = None
) -> dict[str, Any]:
    """Run ``config`` and write its folder ``runs_dir/<config.name>``; returns its metrics."""
    return _registry()[config.kind](config, Path(runs_dir) / config.name, options or RunOptions())


def replot(run_dir: str | Path) -> list[Path]:
    """Re-make the figures of a run folder from its stored results alone."""
    import json

    run_dir = Path(run_dir)
    cfg_path = run_dir / "config.json"
    if not cfg_path.is_file():
        from ..errors import InvalidInputError

        raise InvalidInputError(f"{str(run_dir)!r} is not a run folder (no config.json)")
    kind = json.loads(cfg_path.read_text())["kind"]
    from . import ik_study, push, tracking

    return {"ik": ik_study.plot, "tracking": tracking.plot, "push": push.plot}[kind](run_dir)

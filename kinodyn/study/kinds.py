"""What an experiment kind declares, and the registry of kinds.

An experiment kind is one module that declares a :class:`ExperimentKind`: the config tables it
reads (common ones from :data:`kinodyn.study.config.COMMON_TABLES`, or its own frozen dataclasses),
how it runs into a run folder, how it re-draws its figures from that folder, the one-line
summary the CLI prints, and its section of the report. ``kinodyn run``, ``kinodyn plot``,
``kinodyn list`` and ``kinodyn report`` find everything through :data:`KINDS`, so a user's kind
(``kind = "package.module:KIND"`` in a TOML, or the ``kinodyn.experiment_kinds`` entry-point
group) is treated exactly like a built-in.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from ..registry import Registry


@dataclass
class RunOptions:
    """How to run: progress bar, video, the live window (``gui``, paced at ``gui_speed`` times
    real time), an optional goals file overriding the config's, and whether the run folder gets
    its figures and replay page (``figures``; without them ``kinodyn plot`` / ``kinodyn
    replay`` draw them later from the stored data — sweeps skip them by default), and whether
    closed loops run compiled where they can (``compiled``, :mod:`kinodyn.loop.compiled`:
    several times faster, equal to the Python loop to rounding; a run it cannot take keeps the
    Python loop and its trace's metadata says why).
    """

    progress: bool = True
    video: bool = False
    goals_file: str | None = None
    gui: bool = False
    gui_speed: float = 1.0
    figures: bool = True
    compiled: bool = False


def _nothing(*args: Any) -> None:
    return None


def _no_pages(run_dir: Path) -> list[Path]:
    return []


def incomplete(metrics: dict[str, Any]) -> list[str]:
    """The flag every kind raises: a run that stopped midway."""
    if metrics.get("complete", True):
        return []
    return [f"incomplete ({str(metrics.get('stop_reason') or 'stopped midway')[:120]})"]


@dataclass(frozen=True)
class ExperimentKind:
    """An experiment kind.

    Attributes:
        name: the ``kind = "..."`` of experiment files.
        tables: the config tables it reads: name -> frozen dataclass type (use
            :class:`~kinodyn.study.config.ControllerConfig` for a ``[controller]`` table).
        run: ``(config, run folder path, RunOptions) -> metrics``; writes the folder's data
            (:func:`~kinodyn.study.experiments.run_experiment` calls it with ``figures`` off
            and draws ``plot`` and ``pages`` from the committed folder after it).
        plot: ``(run folder, figures folder) -> figure paths``: the figures from the folder
            alone.
        pages: ``run folder -> paths``: what else a run with figures shows, drawn from the
            folder alone (the replay page); none by default.
        headline: ``metrics -> one line`` for the terminal.
        report: ``(ReportBuilder, [RunRecord]) -> None``: the kind's report section(s) for its
            runs (see :mod:`kinodyn.study.report`).
        check: ``(config, RunOptions) -> None``: what can be checked before any run starts
            (goals load, reachable, memory); raises a KinodynError.
        check_config: ``config -> None``: cross-table value checks at load time.
        description: one line for ``kinodyn list``.
        compared: the metrics ``kinodyn compare`` puts side by side: dotted key in
            ``metrics.json`` -> label with unit.
        flags: ``metrics -> [reason]``: why a run's numbers are not a result (it stopped, it
            reached no goal, sat on its limits, ...), in words; empty for a run that is one.
            The one-line result, the report's summary, ``kinodyn compare`` and sweep tables,
            pages and figures mark such a run (default: incomplete runs).
        quick: ``--set`` items that make a run of this kind short, for a first look that
            shows everything runs (``kinodyn run --quick``); the report marks a run that has
            them as the quick version, not a result.
    """

    name: str
    tables: Mapping[str, type]
    run: Callable[..., dict[str, Any]]
    plot: Callable[[Path, Path], list[Path]]
    headline: Callable[[dict[str, Any]], str]
    report: Callable[..., None] = _nothing
    check: Callable[..., None] = _nothing
    check_config: Callable[[Any], None] = _nothing
    description: str = ""
    order: int = field(default=100, compare=False)  # position of its section in the report
    compared: Mapping[str, str] = field(default_factory=lambda: {"complete": "complete (1 = yes)"})
    pages: Callable[[Path], list[Path]] = _no_pages
    quick: tuple[str, ...] = ()
    flags: Callable[[dict[str, Any]], list[str]] = incomplete

    def is_quick(self, overrides: list[str]) -> bool:
        """Whether a run with these overrides is this kind's quick version."""
        return bool(self.quick) and set(self.quick) <= {o.replace(" ", "") for o in overrides}


def kind_spec(name: str, obj: Any) -> ExperimentKind:
    """Check what a kind name points at (an :class:`ExperimentKind`).

    Raises:
        ConfigError: it is not an ExperimentKind.
    """
    if isinstance(obj, ExperimentKind):
        return obj
    raise ConfigError(
        f"experiment kind {name!r}: expected a kinodyn.study.kinds.ExperimentKind, "
        f"received {obj!r}"[:300]
    )


#: The experiment kinds by name: the built-ins (registered by :mod:`kinodyn.study.experiments`),
#: ``"package.module:KIND"``, entry points.
KINDS: Registry[ExperimentKind] = Registry("experiment kind", "kinodyn.experiment_kinds", kind_spec)


def register_kind(kind: ExperimentKind, *, replace: bool = False) -> ExperimentKind:
    """Make ``kind`` available as ``kind = "<kind.name>"`` in experiment files."""
    return KINDS.register(kind.name, kind, replace=replace)

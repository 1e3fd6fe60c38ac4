"""The study report: ``runs/report.md`` and a self-contained ``runs/report.html``, rebuilt from
stored run folders alone (``kinodyn report RUNS_DIR``; ``kinodyn run all`` writes it too).

The report is a list of blocks (headings, paragraphs, tables, figures) rendered twice, so the
Markdown and the HTML say the same thing. Every number in it is read from a run's
``metrics.json`` (or the ik ``table.json``); ``report.json`` lists them by source for checking.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import InvalidInputError
from .compare import compare, section
from .document import ReportBuilder, RunRecord, _html, _md, collect_runs, nested_sweeps
from .kinds import KINDS
from .presets import DEFAULT_ROBOT, load_preset
from .rundir import dumps_json, write_text_atomic


def _default_urdf() -> str:
    return f"{Path(load_preset(DEFAULT_ROBOT).robot['urdf']).name} (default)"


def _robots(records: list[RunRecord]) -> str:
    """Each robot once (an ik run knows no joint count, a tracking run does: the fuller
    description of the same URDF and end-effector wins)."""
    seen: list[str] = []
    for r in records:
        robot = r.config.get("robot", {})
        if not isinstance(robot, dict):
            continue
        urdf = Path(str(robot.get("urdf") or _default_urdf())).name
        joints = r.metrics.get("meta", {}).get("joints") or r.config.get("joints")
        text = f"`{urdf}`" + (
            f", end-effector `{robot['ee_frame']}`" if robot.get("ee_frame") else ""
        )
        if joints:
            text += f", {joints} joints"
        same = [s for s in seen if s.startswith(text) or text.startswith(s)]
        if not same:
            seen.append(text)
        elif len(text) > len(same[0]):
            seen[seen.index(same[0])] = text
    return "; ".join(seen)


def build(runs: Path) -> ReportBuilder:
    """The report over every run folder in ``runs``: a summary, then each experiment kind's
    sections (declared by the kind), every sentence derived from the stored runs."""
    r = ReportBuilder(runs)
    records = collect_runs(runs)
    r.h(1, "kinodyn study report")
    r.p(
        f"Rebuilt from the {len(records)} run folders in `{runs}` by `kinodyn report {runs}`. "
        "Units: m, rad, s, N, N·m."
    )
    robots = _robots(records)
    if robots:
        r.p(f"Robot: {robots}.")
    sweeps = nested_sweeps(runs)
    if sweeps:
        r.p(
            "Sweeps below this folder have reports of their own: "
            + ", ".join(f"`kinodyn report {s}`" for s in sweeps)
            + "."
        )
    quick = [x for x in records if KINDS.get(x.kind).is_quick(x.overrides)]
    if quick:
        settings = sorted({o for x in quick for o in KINDS.get(x.kind).quick})
        r.p(
            f"**The quick version** (`kinodyn run --quick`): {len(quick)} of {len(records)} "
            f"runs are at short durations ({', '.join(f'`{s}`' for s in settings)}). Their "
            "numbers show that everything runs; they are not the study's results (short "
            "segments are faster, harder motions) — `kinodyn run all` gives those."
        )
    r.h(2, "Summary")
    flagged = {x.name: KINDS.get(x.kind).flags(x.metrics) for x in records}
    if any(flagged.values()):
        r.p(
            f"⚠ marks the {sum(map(bool, flagged.values()))} of {len(records)} runs whose "
            "numbers are not a controller's result as they stand: they stopped, reached no goal, "
            "rested on a joint stop, ran at an effort or velocity limit, would be stopped by the "
            "real robot, or followed a plan beyond the arm's limits (the last column says which)."
        )
    r.table(
        ["run", "kind", "controller", "result", "complete", "flags"],
        [
            [
                x.name,
                x.kind,
                x.controller_type() or "—",
                ("⚠ " if flagged[x.name] else "") + KINDS.get(x.kind).headline(x.metrics),
                "yes" if x.metrics.get("complete") else "NO",
                "⚠ " + "; ".join(flagged[x.name]) if flagged[x.name] else "—",
            ]
            for x in records
        ],
    )
    kinds = sorted({x.kind for x in records}, key=lambda k: (KINDS.get(k).order, k))
    for kind in kinds:
        KINDS.get(kind).report(r, [x for x in records if x.kind == kind])
    return r


def write_report(
    runs_dir: str | Path,
    compare_with: list[tuple[str | Path, str]] | None = None,
    *,
    embed: bool = False,
) -> tuple[Path, Path]:
    """Write ``report.md``, ``report.html`` and ``report.json`` in ``runs_dir``.

    ``report.html`` links its figures from the run folders next to it (a light page that opens
    at once; keep it with the folders), or, with ``embed``, carries them inside (one file to
    send, tens of MB for the whole study).

    Args:
        runs_dir: the folder of run folders.
        compare_with: other run folders to compare with, each with its section title (e.g. the
            same study on a realistic plant or on another engine; see :mod:`kinodyn.study.compare`).

    Raises:
        InvalidInputError: ``runs_dir`` holds no run folders.
    """
    runs = Path(runs_dir)
    if not runs.is_dir() or not any(
        (p / "metrics.json").is_file() for p in runs.iterdir() if p.is_dir()
    ):
        raise InvalidInputError(
            f"{str(runs)!r} holds no run folders; run experiments first (`kinodyn run all --out {runs}`)"
        )
    try:
        r = build(runs)
        for other, title in compare_with or []:
            section(r, compare(runs, Path(other)), title)
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
        if isinstance(exc, InvalidInputError):
            raise
        raise InvalidInputError(
            f"{runs}: a run folder holds malformed results ({type(exc).__name__}: "
            f"{str(exc)[:120]}); re-run it or move it out of the way"
        ) from None
    md, page = runs / "report.md", runs / "report.html"
    # each whole or not at all: a full disk leaves the previous complete report in place
    write_text_atomic(md, _md(r, md))
    write_text_atomic(page, _html(r, embed))
    write_text_atomic(runs / "report.json", dumps_json(r.numbers) + "\n")
    return md, page

"""The report as a document: the run folders it reads (:func:`collect_runs`), a list of blocks
(headings, paragraphs, tables, figures: :class:`ReportBuilder`) and their two renderings,
Markdown and HTML, so that both say the same thing. :mod:`kinodyn.study.report` builds the
study report with it, :mod:`kinodyn.study.compare` its comparison sections.
"""

from __future__ import annotations

import base64
import html
import json
import os
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import ConfigError, InvalidInputError
from .config import RUN_ORDER
from .kinds import KINDS


class Metrics(dict):  # type: ignore[type-arg]
    """metrics.json of a run; a number an incomplete run never produced reads as NaN."""

    def __missing__(self, key: str) -> float:
        return float("nan")


@dataclass
class RunRecord:
    """One run folder as the report reads it.

    Attributes:
        name: the folder's name.
        folder: its path.
        kind: its experiment kind.
        config: its ``config.json``.
        metrics: its ``metrics.json`` (missing numbers read as NaN).
    """

    name: str
    folder: Path
    kind: str
    config: dict[str, Any]
    metrics: Metrics

    @property
    def overrides(self) -> list[str]:
        """What was applied on top of the experiment file (``--set`` items, a robot preset)."""
        return [str(o) for o in self.config.get("overrides", [])]

    @property
    def description(self) -> str:
        return str(self.config.get("description", ""))

    def title(self, sep: str = ": ") -> str:
        """The run's name, its experiment's description and, after them, what overrode the
        experiment file (a description can say "on a damped plant" of a run at b = 0)."""
        text = self.name + (f"{sep}{self.description}" if self.description else "")
        shown = [o.replace(" ", "") for o in self.overrides]
        if shown:
            more = f" and {len(shown) - 4} more" if len(shown) > 4 else ""
            text += f" — with {', '.join(shown[:4])}{more}"
        return text

    @property
    def loop(self) -> str:
        """Which closed loop made the run: ``"compiled"`` or ``"python"`` (its trace's
        metadata; runs without a trace or from before the compiled loop: ``"python"``)."""
        trace = self.folder / "trace.npz"
        if not trace.is_file():
            return "python"
        try:
            import numpy as np

            with np.load(trace) as data:
                meta = json.loads(str(data["__meta__"]))
        except (OSError, ValueError, KeyError):
            return "python"
        return str(meta.get("loop", "python"))

    def controller_type(self) -> str:
        return str(self.config.get("controller", {}).get("type", ""))


@dataclass
class ReportBuilder:
    """The report as a list of blocks (headings, paragraphs, tables, figures), rendered to
    Markdown and HTML alike. :meth:`num` formats a number and records where it came from (in
    ``report.json``), so every number the report states is traceable to a run's files."""

    runs: Path
    blocks: list[tuple[str, Any]] = field(default_factory=list)
    numbers: dict[str, float] = field(default_factory=dict)

    def h(self, level: int, text: str) -> None:
        self.blocks.append(("h", (level, text)))

    def p(self, text: str) -> None:
        self.blocks.append(("p", text))

    def table(self, header: list[str], rows: list[list[str]]) -> None:
        self.blocks.append(("table", (header, rows)))

    def fig(self, path: Path, caption: str) -> None:
        if path.is_file():
            self.blocks.append(("fig", (path, caption)))

    def num(self, key: str, value: float, fmt: str) -> str:
        """Format a number from a metrics file and remember where it came from."""
        self.numbers[key] = value
        return format(value, fmt)

    def parameters(self, run: RunRecord, tables: tuple[str, ...]) -> None:
        """A table of the run's configured values in ``tables``, and a line naming what was
        overridden on top of its experiment file."""
        rows = []
        for table in tables:
            values = run.config.get(table)
            if not isinstance(values, dict):
                continue
            for key, value in values.items():
                if key == "urdf" and value:
                    value = Path(str(value)).name
                rows.append([f"{table}.{key}", _value(value)])
        if rows:
            self.table(["parameter", "value"], rows)
        if run.overrides:
            self.p(
                "**Overridden** on top of the experiment file: "
                + ", ".join(f"`{o}`" for o in run.overrides)
                + "."
            )
        if run.loop == "compiled":
            self.p(
                "Run with the **compiled loop** (`--compiled`): its numbers equal the default "
                "loop's to rounding, not bit for bit."
            )


def _value(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, (list, tuple)):
        if not value:
            return "(default)"
        return "[" + ", ".join(_value(v) for v in value) + "]"
    if value == "":
        return "(default)"
    return str(value)


def _load_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except (ValueError, OSError) as exc:
        raise InvalidInputError(f"{path}: not readable JSON ({str(exc)[:120]})") from None


#: How deep :func:`collect_runs` looks for run folders below the folder it is given.
MAX_DEPTH = 3


def _is_run(folder: Path) -> bool:
    return (folder / "config.json").is_file() and (folder / "metrics.json").is_file()


def is_sweep(folder: Path) -> bool:
    """A sweep's folder (its table, or the lock of a sweep writing it)."""
    return (folder / "results.json").is_file() or (folder / ".sweep.lock").is_file()


def _folders(root: Path, depth: int = 0) -> Iterator[Path]:
    """The run folders below ``root``: a run folder is not looked into (a robot run's
    ``preflight/`` belongs to it), nor is a sweep's folder below the top."""
    for p in sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")):
        if _is_run(p):
            yield p
        elif depth < MAX_DEPTH and not is_sweep(p):
            yield from _folders(p, depth + 1)


def nested_sweeps(runs: Path) -> list[Path]:
    """The sweep folders below ``runs`` that :func:`collect_runs` leaves to ``kinodyn report
    SWEEP`` (their points would crowd out the runs)."""
    found: list[Path] = []

    def walk(root: Path, depth: int) -> None:
        for p in sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")):
            if is_sweep(p):
                found.append(p)
            elif depth < MAX_DEPTH and not _is_run(p):
                walk(p, depth + 1)

    walk(runs, 0)
    return found


def collect_runs(runs: Path) -> list[RunRecord]:
    """Every run folder under ``runs`` (a folder with ``config.json`` and ``metrics.json``;
    nested ones too, named by their path: ``undamped/impedance``, up to :data:`MAX_DEPTH`
    levels; not the points of a sweep folder below ``runs``), in run order: shipped
    experiments first, then by name.

    Raises:
        InvalidInputError: a run folder's files are malformed or name an unknown kind.
    """
    records = []
    for folder in _folders(runs):
        cfg_path, m_path = folder / "config.json", folder / "metrics.json"
        config, metrics = _load_json(cfg_path), _load_json(m_path)
        if not isinstance(config, dict) or not isinstance(metrics, dict):
            raise InvalidInputError(f"{folder}: config.json and metrics.json must be JSON tables")
        kind = config.get("kind")
        try:
            KINDS.get(kind)  # type: ignore[arg-type]
        except ConfigError:
            raise InvalidInputError(f"{cfg_path}: unknown experiment kind {kind!r}") from None
        name = folder.relative_to(runs).as_posix()
        records.append(RunRecord(name, folder, str(kind), config, Metrics(metrics)))
    order = {n: i for i, n in enumerate(RUN_ORDER)}
    records.sort(key=lambda r: (r.name.count("/"), order.get(r.name, len(order)), r.name))
    return records


# ---------------------------------------------------------------------- rendering
def _md(r: ReportBuilder, out: Path) -> str:
    lines: list[str] = []
    toc = _toc(r)
    first_h2 = True
    for kind, data in r.blocks:
        if kind == "h":
            if data[0] == 2 and first_h2:
                lines += ["## Contents", ""]
                lines += [f"{'  ' * (lvl - 2)}- [{text}](#{i})" for lvl, text, i in toc]
                lines.append("")
                first_h2 = False
            lines += ["#" * data[0] + " " + data[1], ""]
        elif kind == "p":
            lines += [data, ""]
        elif kind == "table":
            header, rows = data
            lines.append("| " + " | ".join(header) + " |")
            lines.append("|" + "|".join("---" for _ in header) + "|")
            lines += ["| " + " | ".join(row) + " |" for row in rows]
            lines.append("")
        elif kind == "fig":
            path, caption = data
            lines += [
                f"![{caption}]({path.relative_to(out.parent).as_posix()})",
                f"*{caption}*",
                "",
            ]
    return "\n".join(lines)


def render_markdown(r: ReportBuilder, out: Path | None = None) -> str:
    """The blocks as Markdown (figure links relative to ``out``'s folder)."""
    return _md(r, out if out is not None else r.runs / "report.md")


def render_html(r: ReportBuilder, *, embed: bool = False) -> str:
    """The blocks as an HTML page with a table of contents; figures linked from the files next
    to it (relative to ``r.runs``), or embedded in the page with ``embed``."""
    return _html(r, embed)


def _inline_md(text: str) -> str:
    t = html.escape(text)
    t = re.sub(r"\*\*(.+?)\*\*", r"<strong>\1</strong>", t)
    t = re.sub(r"\[([^\]]+)\]\(([^)\s]+)\)", _link, t)  # [text](link)
    return re.sub(r"`(.+?)`", r"<code>\1</code>", t)


def _link(m: re.Match[str]) -> str:
    """``[text](target)`` as a link when the target is a page's own kind (a relative path, an
    anchor, http or https); any other scheme (``javascript:``, ``data:``) stays text."""
    text, target = m.group(1), m.group(2)
    scheme = re.match(r"([A-Za-z][\w+.-]*):", target)
    if scheme and scheme.group(1).lower() not in ("http", "https"):
        return m.group(0)
    return f"<a href='{target}'>{text}</a>"


def anchor(text: str) -> str:
    """The id of a heading (GitHub-style: lower case, punctuation dropped, spaces to dashes)."""
    slug = re.sub(r"[^\w\- ]", "", text.lower().replace("`", "")).strip()
    return re.sub(r"\s+", "-", slug)


def _toc(r: ReportBuilder) -> list[tuple[int, str, str]]:
    """(level, text, id) of every level-2 and -3 heading, ids made unique."""
    seen: dict[str, int] = {}
    out = []
    for kind, data in r.blocks:
        if kind == "h" and data[0] in (2, 3):
            base = anchor(data[1])
            n = seen.get(base, 0)
            seen[base] = n + 1
            out.append((data[0], data[1], base if n == 0 else f"{base}-{n}"))
    return out


#: Largest figure ``--embed`` reads into a page [bytes] (kinodyn's are ~0.1–0.4 MB).
MAX_EMBEDDED_BYTES = 16 * 1024 * 1024


def _embeddable(path: Path) -> bool:
    """A figure ``--embed`` reads into the page: a regular file (not a symbolic link, which
    could point anywhere on the machine), at most :data:`MAX_EMBEDDED_BYTES`; others are
    linked as without ``--embed``."""
    try:
        return not path.is_symlink() and path.stat().st_size <= MAX_EMBEDDED_BYTES
    except OSError:
        return False


#: A table cell that is a number (right-aligned): 1.23, −4 %, 6/6, 1,973, n/a.
_NUMBER = re.compile(r"[−+-]?[\d.,]+(e[−+-]?\d+)?( ?%| ?/ ?\d+)?|n/a|—")


def _html(r: ReportBuilder, embed: bool = True) -> str:
    toc = _toc(r)
    ids = iter(toc)
    parts = [
        "<!doctype html><html lang='en'><head><meta charset='utf-8'><title>kinodyn study report</title>",
        "<style>body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;"
        "line-height:1.45;color:#222}table{border-collapse:collapse;margin:1em 0;font-size:.9em}"
        "td,th{border:1px solid #ccc;padding:.3em .6em;text-align:left;vertical-align:top}"
        "th{background:#f3f3f3}td.num{text-align:right;white-space:nowrap}"
        "tr.flagged td{background:#fff1e0}figure{margin:1.5em 0}img{max-width:100%}"
        "figcaption{color:#555;font-size:.9em}nav ul{list-style:none;padding-left:0}"
        "nav summary{cursor:pointer;font-weight:600}"
        "nav li.l3{padding-left:1.5em;font-size:.92em}</style></head><body>",
    ]
    first_h2 = True
    for kind, data in r.blocks:
        if kind == "h":
            if data[0] in (2, 3):
                if first_h2:  # the table of contents goes before the first section
                    # folded: the summary is what a reader sees first
                    parts.append(
                        f"<nav id='contents'><details><summary>Contents ({len(toc)} sections)"
                        "</summary><ul>"
                    )
                    parts += [
                        f"<li class='l{lvl}'><a href='#{i}'>{_inline_md(text)}</a></li>"
                        for lvl, text, i in toc
                    ]
                    parts.append("</ul></details></nav>")
                    first_h2 = False
                _, _, hid = next(ids)
                parts.append(f"<h{data[0]} id='{hid}'>{_inline_md(data[1])}</h{data[0]}>")
            else:
                parts.append(f"<h{data[0]}>{_inline_md(data[1])}</h{data[0]}>")
        elif kind == "p":
            parts.append(f"<p>{_inline_md(data)}</p>")
        elif kind == "table":
            header, rows = data
            parts.append(
                "<table><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in header) + "</tr>"
            )
            parts += [
                ("<tr class='flagged'>" if any(c.startswith("⚠") for c in row) else "<tr>")
                + "".join(
                    f"<td class='num'>{html.escape(c)}</td>"
                    if _NUMBER.fullmatch(c)
                    else f"<td>{html.escape(c)}</td>"
                    for c in row
                )
                + "</tr>"
                for row in rows
            ]  # text left, numbers right; a row that is not a result shaded (it has its ⚠)
            parts.append("</table>")
        elif kind == "fig":
            path, caption = data
            alt = html.escape(caption)
            if embed and _embeddable(path):
                b64 = base64.b64encode(path.read_bytes()).decode()
                img = f"<img alt='{alt}' src='data:image/png;base64,{b64}'>"
            else:  # a link to the file next to the page, loaded when scrolled to
                rel = html.escape(Path(os.path.relpath(path, r.runs)).as_posix())
                img = f"<a href='{rel}'><img alt='{alt}' src='{rel}' loading='lazy'></a>"
            parts.append(f"<figure>{img}<figcaption>{alt}</figcaption></figure>")
    parts.append("</body></html>")
    return "\n".join(parts)

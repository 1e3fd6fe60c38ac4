"""Two sets of runs side by side: ``kinodyn compare RUNS_A RUNS_B``.

For every run name in both folders it lists each compared metric in A and in B, their
difference, and a verdict: the runs **agree** when every metric is within the tolerance
(relative ``rtol`` of the larger magnitude, or absolute ``atol``, whichever is larger), and
**differ** otherwise, naming the metric that differs most. Which metrics are compared is
declared by each experiment kind (:attr:`~kinodyn.study.kinds.ExperimentKind.compared`),
so a user's kind takes part too. The same table is a section of the report
(``kinodyn report RUNS_A --compare RUNS_B``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import InvalidInputError

#: Default tolerances of the verdict.
RTOL = 0.01
ATOL = 1e-9


@dataclass(frozen=True)
class Row:
    """One metric of one run in both sets."""

    run: str
    metric: str
    label: str
    a: float
    b: float

    @property
    def difference(self) -> float:
        return self.b - self.a

    def relative(self) -> float:
        scale = max(abs(self.a), abs(self.b))
        return abs(self.b - self.a) / scale if scale > 0 else 0.0

    def agrees(self, rtol: float, atol: float) -> bool:
        if not (math.isfinite(self.a) and math.isfinite(self.b)):
            return math.isnan(self.a) and math.isnan(self.b)
        return abs(self.b - self.a) <= max(atol, rtol * max(abs(self.a), abs(self.b)))


def _get(metrics: dict[str, Any], key: str) -> float:
    value: Any = metrics
    for part in key.split("."):
        if not isinstance(value, dict) or part not in value:
            return float("nan")
        value = value[part]
    if isinstance(value, bool):
        return float(value)
    if isinstance(value, (int, float)):
        return float(value)
    if isinstance(value, list):
        return float(len(value))
    return float("nan")


def compare(
    runs_a: Path, runs_b: Path, *, rtol: float = RTOL, atol: float = ATOL
) -> dict[str, Any]:
    """The comparison of two run folders: per run, its rows and its verdict.

    Raises:
        InvalidInputError: a folder holds no runs, or they share no run name.
    """
    from .document import collect_runs
    from .kinds import KINDS

    a = {r.name: r for r in collect_runs(Path(runs_a))} if Path(runs_a).is_dir() else {}
    b = {r.name: r for r in collect_runs(Path(runs_b))} if Path(runs_b).is_dir() else {}
    if not a or not b:
        missing = runs_a if not a else runs_b
        raise InvalidInputError(f"{str(missing)!r} holds no run folders")
    common = [name for name in a if name in b]
    if not common:
        raise InvalidInputError(
            f"{runs_a} and {runs_b} share no run name (A: {', '.join(a)}; B: {', '.join(b)})"
        )
    out: dict[str, Any] = {
        "a": str(runs_a),
        "b": str(runs_b),
        "rtol": rtol,
        "atol": atol,
        "runs": {},
    }
    for name in common:
        ra, rb = a[name], b[name]
        if ra.kind != rb.kind:
            out["runs"][name] = {
                "verdict": "differ",
                "why": f"kinds {ra.kind} and {rb.kind}",
                "rows": [],
            }
            continue
        rows = [
            Row(name, key, label, _get(ra.metrics, key), _get(rb.metrics, key))
            for key, label in KINDS.get(ra.kind).compared.items()
        ]
        bad = [row for row in rows if not row.agrees(rtol, atol)]
        why = ""
        done_a, done_b = bool(ra.metrics.get("complete")), bool(rb.metrics.get("complete"))
        if done_a != done_b:  # first: numbers of a run cut short are not comparable ones
            short = rb if done_a else ra
            why = (f"{'A' if done_a else 'B'} is complete, {'B' if done_a else 'A'} stopped "
                   f"({short.metrics.get('stop_reason') or 'incomplete'})")  # fmt: skip
        elif bad:
            both = [r for r in bad if math.isfinite(r.a) and math.isfinite(r.b)]
            if both:  # the largest difference between two numbers
                worst = max(both, key=lambda r: r.relative())
                why = (f"{worst.label}: {worst.a:.4g} vs {worst.b:.4g} "
                       f"({100 * worst.relative():.1f} %)")  # fmt: skip
            else:  # only metrics that one side has (a verdict not given on a robot run)
                one = bad[0]
                why = f"{one.label}: {_v(one.a)} vs {_v(one.b)} (given for one side only)"
        from .experiments.tracking import differences

        config_differences = {
            k: [va, vb] for k, (va, vb) in differences(ra.config, rb.config).items()
        }
        if ra.loop != rb.loop:  # not configuration, but what made the numbers
            config_differences["loop"] = [ra.loop, rb.loop]
        kind = KINDS.get(ra.kind)
        out["runs"][name] = {
            "verdict": "differ" if bad or done_a != done_b else "agree",
            "why": why,
            "flags_a": kind.flags(ra.metrics),  # why a side's numbers are not a result
            "flags_b": KINDS.get(rb.kind).flags(rb.metrics),
            "config_differences": config_differences,
            "rows": [
                {
                    "metric": r.metric,
                    "label": r.label,
                    "a": r.a,
                    "b": r.b,
                    "difference": r.difference,
                }
                for r in rows
            ],
        }
    out["only_in_a"] = [n for n in a if n not in b]
    out["only_in_b"] = [n for n in b if n not in a]
    return out


def section(r: Any, result: dict[str, Any], title: str) -> None:
    """The comparison as a report section (a verdict table and a table per run)."""
    r.h(2, title)
    r.p(
        f"`{result['a']}` (A) against `{result['b']}` (B): each metric in A and B, and whether "
        f"they agree within {100 * result['rtol']:g} % (or {result['atol']:g} absolute)."
    )
    rows = []
    for name, run in result["runs"].items():
        diffs = ", ".join(
            f"`{k}` {_v(v[0])} → {_v(v[1])}" for k, v in run.get("config_differences", {}).items()
        )
        flags = [
            f"{side}: ⚠ " + "; ".join(run[f"flags_{side.lower()}"])
            for side in ("A", "B")
            if run.get(f"flags_{side.lower()}")
        ]
        rows.append([name, run["verdict"], run["why"] or "—", diffs or "none",
                     " · ".join(flags) or "—"])  # fmt: skip
    r.table(["run", "verdict", "largest difference", "configuration differences", "flags"], rows)
    alone = [(side, result.get(f"only_in_{side.lower()}", [])) for side in ("A", "B")]
    if any(names for _, names in alone):  # runs with no partner: named, not silently left out
        r.p("No partner on the other side (not compared): " + "; ".join(
            f"only in {side}: {', '.join(f'`{n}`' for n in names)}" for side, names in alone if names
        ) + ".")  # fmt: skip
    for name, run in result["runs"].items():
        if not run["rows"]:
            continue
        r.h(3, f"{name}: A vs B")
        r.table(
            ["metric", "A", "B", "B − A"],
            [[x["label"], _n(x["a"]), _n(x["b"]), _n(x["difference"])] for x in run["rows"]],
        )


def _n(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{x:.4g}"


def _v(x: Any) -> str:
    if isinstance(x, float):
        return "n/a" if math.isnan(x) else f"{x:g}"
    return str(x)


def markdown(result: dict[str, Any], title: str) -> str:
    """The comparison as a Markdown page."""
    from .document import ReportBuilder, render_markdown

    r = ReportBuilder(Path(result["a"]))
    section(r, result, title)
    return render_markdown(r)

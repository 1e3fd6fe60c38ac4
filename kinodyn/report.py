"""The study report: ``runs/report.md`` and a self-contained ``runs/report.html``, rebuilt from
stored run folders alone (``kinodyn report RUNS_DIR``; ``kinodyn run all`` writes it too).

The report is a list of blocks (headings, paragraphs, tables, figures) rendered twice, so the
Markdown and the HTML say the same thing. Every number in it is read from a run's
``metrics.json`` (or the ik ``table.json``); ``report.json`` lists them by source for checking.
"""

from __future__ import annotations

import base64
import html
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .config import RUN_ORDER
from .errors import InvalidInputError
from .rundir import dumps_json

#: The tracking experiments, in run order (every experiment but the ik study and the push).
TRACKING = tuple(n for n in RUN_ORDER if n not in ("ik", "impedance-push"))
FIGURES = (
    ("joint_positions.png", "desired and actual joint positions"),
    ("joint_velocities.png", "desired and actual joint velocities"),
    ("ee_positions.png", "desired and actual end-effector positions"),
    ("ee_velocities.png", "desired and actual end-effector velocities"),
    ("hand_path.png", "hand path seen from above and from the side"),
)


@dataclass
class _Report:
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


class _Metrics(dict):  # type: ignore[type-arg]
    """metrics.json of a run; a number an incomplete run never produced reads as NaN."""

    def __missing__(self, key: str) -> float:
        return float("nan")


def _load(runs: Path, name: str) -> dict[str, Any] | None:
    path = runs / name / "metrics.json"
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text())
    except (ValueError, OSError) as exc:
        raise InvalidInputError(f"{path}: not readable JSON ({str(exc)[:120]})") from None
    if not isinstance(data, dict):
        raise InvalidInputError(f"{path}: expected a JSON table of metrics")
    return _Metrics(data)


def build(runs: Path) -> _Report:
    r = _Report(runs)
    r.h(1, "kinodyn study report")
    r.p(
        f"Rebuilt from the run folders in `{runs}` by `kinodyn report {runs}`. Units: m, rad, s, N, N·m."
    )
    metrics = {n: _load(runs, n) for n in ("ik", *TRACKING, "impedance-push")}
    _summary(r, metrics)
    _ik(r, metrics["ik"])
    _tracking(r, metrics)
    _push(r, metrics["impedance-push"])
    _comparisons(r, metrics)
    return r


def _summary(r: _Report, m: dict[str, Any]) -> None:
    r.h(2, "Summary")
    rows = []
    for name in TRACKING:
        x = m[name]
        if x is None:
            rows.append([name, "not run", "", "", "", ""])
            continue
        rows.append(
            [
                name,
                r.num(f"{name}.ee_error_rms_m", 1e3 * x["ee_error_rms_m"], ".3f"),
                r.num(f"{name}.ee_error_max_m", 1e3 * x["ee_error_max_m"], ".3f"),
                r.num(f"{name}.joint_error_rms_rad", x["joint_error_rms_rad"], ".4f"),
                f"{x['goals_reached']}/{x['goals_total']}",
                "yes" if x["complete"] else "NO",
            ]
        )
    r.table(
        [
            "experiment",
            "RMS hand error [mm]",
            "max hand error [mm]",
            "RMS joint error vs IK plan [rad]",
            "goals reached (≤ 1 mm)",
            "complete",
        ],
        rows,
    )
    r.p(
        "For the Cartesian controllers the joint error is measured against the joint-space plan "
        "(quintic between IK solutions), which they do not follow: it shows how differently they move "
        "the joints, not a tracking failure."
    )


def _ik(r: _Report, m: dict[str, Any] | None) -> None:
    r.h(2, "1. Inverse kinematics (damped least squares, with and without nullspace)")
    if m is None:
        r.p("The ik experiment has not been run (`kinodyn run ik`).")
        return
    rows = json.loads((r.runs / "ik" / "table.json").read_text())
    by = {(x["goal"], x["variant"]): x for x in rows}
    table = []
    for g in sorted({x["goal"] for x in rows}):
        a, b = by[(g, "plain")], by[(g, "nullspace")]
        table.append(
            [
                str(g),
                f"{a['x']:.2f}, {a['y']:.2f}, {a['z']:.2f}",
                r.num(f"ik.{g}.plain.error_m", a["error_m"], ".3e"),
                "yes" if a["converged"] else "no",
                r.num(f"ik.{g}.plain.rest_distance_rad", a["rest_distance_rad"], ".3f"),
                r.num(f"ik.{g}.nullspace.error_m", b["error_m"], ".3e"),
                "yes" if b["converged"] else "no",
                r.num(f"ik.{g}.nullspace.rest_distance_rad", b["rest_distance_rad"], ".3f"),
            ]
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
    p = m["plain"]
    r.p(
        f"Reachable goals {p['reachable_goals']} converge to ε = {m['epsilon_m']:g} m; goals "
        f"{p['unreachable_goals']} cannot be reached and the error column is the distance of the "
        "closest configuration found (checked against an independent multi-start search in the tests)."
    )
    for f in sorted((r.runs / "ik" / "figures").glob("ik_*_goal*.png")):
        kind, goal = f.stem.split("_")[1], f.stem.rsplit("goal", 1)[1]
        article = "an" if kind == "unreachable" else "a"
        r.fig(
            f,
            f"IK solution for {article} {kind} goal (goal {goal}): without (left) and with "
            "(right) the nullspace projector",
        )


def _tracking(r: _Report, m: dict[str, Any]) -> None:
    titles = {
        "joint-space": "2. Quintic joint trajectories, joint-space control",
        "resolved-rate": "3. Resolved-rate control",
        "resolved-rate-nullspace": "3.4 Resolved-rate control with the nullspace posture term",
        "resolved-rate-no-gravity": "3.5 Resolved-rate control with the seed's law, no gravity compensation",
        "impedance": "4. Cartesian impedance control (joint damping b = 0.1)",
        "impedance-no-damping": "4.3 Cartesian impedance control without joint damping",
    }
    for name in TRACKING:
        r.h(2, titles[name])
        x = m[name]
        if x is None:
            r.p(f"Not run yet (`kinodyn run {name}`).")
            continue
        r.p(
            f"RMS hand error {r.num(f'{name}.ee_error_rms_m', 1e3 * x['ee_error_rms_m'], '.3f')} mm, "
            f"largest deviation from the straight line between goals "
            f"{r.num(f'{name}.straight_line_deviation_max_m', 1e3 * x['straight_line_deviation_max_m'], '.2f')} mm, "
            f"joint-space path length {r.num(f'{name}.joint_path_length_rad', x['joint_path_length_rad'], '.2f')} rad, "
            f"mean distance to the rest posture {r.num(f'{name}.posture_distance_mean_rad', x['posture_distance_mean_rad'], '.3f')} rad, "
            f"largest torque {r.num(f'{name}.torque_max_ratio_to_limit', 100 * x['torque_max_ratio_to_limit'], '.0f')} % of its limit."
        )
        for fname, caption in FIGURES:
            r.fig(r.runs / name / "figures" / fname, f"{name}: {caption}")


def _push(r: _Report, m: dict[str, Any] | None) -> None:
    r.h(2, "4.4 Compliance: pushing the hand")
    if m is None:
        r.p("Not run yet (`kinodyn run impedance-push`).")
        return
    rows = []
    for i, c in enumerate(m["cases"]):
        rows.append(
            [
                c["label"],
                r.num(f"push.{i}.deflection_m", 1e3 * c["deflection_m"], ".3f"),
                r.num(f"push.{i}.expected_m", 1e3 * c["expected_m"], ".3f"),
                r.num(f"push.{i}.relative_error", 100 * c["relative_error"], ".3f"),
            ]
        )
    r.table(["case", "measured deflection [mm]", "predicted [mm]", "difference [%]"], rows)
    r.p(
        "Impedance: predicted = F/P, the commanded compliance. Resolved-rate: predicted = "
        "(JJᵀ + λI)F/(D·P), the stiffness its velocity loop implies; with the seed's gains "
        "(P = 30 /s, D = 4 N·m·s/rad) it is posture-dependent and of the order of the impedance gains."
    )
    r.fig(
        r.runs / "impedance-push" / "figures" / "push_deflection.png", "deflection along the push"
    )


def _comparisons(r: _Report, m: dict[str, Any]) -> None:
    r.h(2, "Comparisons")
    items = []
    ik = m["ik"]
    if ik:
        a = ik["plain"]["mean_rest_distance_reachable_rad"]
        b = ik["nullspace"]["mean_rest_distance_reachable_rad"]
        items.append(
            f"**IK, nullspace vs not.** On the reachable goals the mean distance of the solution to "
            f"the rest posture is {r.num('ik.plain.mean_rest', a, '.3f')} rad without and "
            f"{r.num('ik.nullspace.mean_rest', b, '.3f')} rad with the nullspace term, at the same "
            "hand error (≤ ε): the hand goes to the same place, the arm differently."
        )
    rr, rn = m["resolved-rate"], m["resolved-rate-nullspace"]
    if rr and rn:
        items.append(
            f"**Resolved-rate, nullspace vs not.** Mean distance to θ̄ "
            f"{r.num('rr.posture', rr['posture_distance_mean_rad'], '.3f')} → "
            f"{r.num('rrn.posture', rn['posture_distance_mean_rad'], '.3f')} rad, while the RMS hand error "
            f"goes {r.num('rr.rms', 1e3 * rr['ee_error_rms_m'], '.3f')} → "
            f"{r.num('rrn.rms', 1e3 * rn['ee_error_rms_m'], '.3f')} mm."
        )
    ng = m["resolved-rate-no-gravity"]
    if rr and ng:
        items.append(
            "**Resolved-rate, gravity compensation vs the seed's law.** Without G(θ) the velocity "
            f"loop alone holds the arm up, and the hand sags: RMS hand error "
            f"{r.num('rr.rms3', 1e3 * rr['ee_error_rms_m'], '.3f')} mm with G, "
            f"{r.num('rrng.rms', 1e3 * ng['ee_error_rms_m'], '.1f')} mm without (largest "
            f"{r.num('rrng.max', 1e3 * ng['ee_error_max_m'], '.1f')} mm); goals reached "
            f"{rr['goals_reached']}/{rr['goals_total']} vs {ng['goals_reached']}/{ng['goals_total']}."
        )
    im, nd = m["impedance"], m["impedance-no-damping"]
    if im and nd:
        items.append(
            f"**Impedance, joint damping vs none.** Without joint damping the joints travel "
            f"{r.num('imp.path', im['joint_path_length_rad'], '.2f')} → "
            f"{r.num('impnd.path', nd['joint_path_length_rad'], '.2f')} rad and the mean posture distance "
            f"grows {r.num('imp.posture', im['posture_distance_mean_rad'], '.3f')} → "
            f"{r.num('impnd.posture', nd['posture_distance_mean_rad'], '.3f')} rad: the redundant joint "
            f"motion the seed describes. The hand still tracks (RMS "
            f"{r.num('impnd.rms', 1e3 * nd['ee_error_rms_m'], '.3f')} mm vs "
            f"{r.num('imp.rms', 1e3 * im['ee_error_rms_m'], '.3f')} mm)."
        )
    js = m["joint-space"]
    if js and rr and im:
        items.append(
            "**Joint-space vs resolved-rate vs impedance.** Largest deviation of the hand from the "
            f"straight line between goals: {r.num('js.line', 1e3 * js['straight_line_deviation_max_m'], '.1f')} / "
            f"{r.num('rr.line', 1e3 * rr['straight_line_deviation_max_m'], '.2f')} / "
            f"{r.num('im.line', 1e3 * im['straight_line_deviation_max_m'], '.2f')} mm; RMS hand error "
            f"{r.num('js.rms', 1e3 * js['ee_error_rms_m'], '.3f')} / "
            f"{r.num('rr.rms2', 1e3 * rr['ee_error_rms_m'], '.3f')} / "
            f"{r.num('im.rms2', 1e3 * im['ee_error_rms_m'], '.3f')} mm (RMS against each one's own "
            "reference). Joint-space control tracks its joint plan but leaves the hand path "
            "uncontrolled; the Cartesian controllers draw straight lines and leave the joints free."
        )
    for it in items:
        r.p(it)


# ---------------------------------------------------------------------- rendering
def _md(r: _Report, out: Path) -> str:
    lines: list[str] = []
    for kind, data in r.blocks:
        if kind == "h":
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


def _inline_md(text: str) -> str:
    import re

    t = html.escape(text)
    t = re.sub(r"\*\*(.+?)\*\*", r"<strong>\1</strong>", t)
    return re.sub(r"`(.+?)`", r"<code>\1</code>", t)


def _html(r: _Report) -> str:
    parts = [
        "<!doctype html><html lang='en'><head><meta charset='utf-8'><title>kinodyn study report</title>",
        "<style>body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;"
        "line-height:1.45;color:#222}table{border-collapse:collapse;margin:1em 0;font-size:.9em}"
        "td,th{border:1px solid #ccc;padding:.3em .6em;text-align:right}th{background:#f3f3f3}"
        "td:first-child,th:first-child{text-align:left}figure{margin:1.5em 0}img{max-width:100%}"
        "figcaption{color:#555;font-size:.9em}</style></head><body>",
    ]
    for kind, data in r.blocks:
        if kind == "h":
            parts.append(f"<h{data[0]}>{_inline_md(data[1])}</h{data[0]}>")
        elif kind == "p":
            parts.append(f"<p>{_inline_md(data)}</p>")
        elif kind == "table":
            header, rows = data
            parts.append(
                "<table><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in header) + "</tr>"
            )
            parts += [
                "<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>"
                for row in rows
            ]
            parts.append("</table>")
        elif kind == "fig":
            path, caption = data
            b64 = base64.b64encode(path.read_bytes()).decode()
            parts.append(
                f"<figure><img alt='{html.escape(caption)}' src='data:image/png;base64,{b64}'>"
                f"<figcaption>{html.escape(caption)}</figcaption></figure>"
            )
    parts.append("</body></html>")
    return "\n".join(parts)


def write_report(runs_dir: str | Path) -> tuple[Path, Path]:
    """Write ``report.md``, ``report.html`` (figures embedded) and ``report.json`` in ``runs_dir``.

    Raises:
        InvalidInputError: ``runs_dir`` holds no run folders.
    """
    runs = Path(runs_dir)
    if not runs.is_dir() or not any((p / "metrics.json").is_file() for p in runs.iterdir()):
        raise InvalidInputError(
            f"{str(runs)!r} holds no run folders; run experiments first (`kinodyn run all --out {runs}`)"
        )
    try:
        r = build(runs)
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
        if isinstance(exc, InvalidInputError):
            raise
        raise InvalidInputError(
            f"{runs}: a run folder holds malformed results ({type(exc).__name__}: "
            f"{str(exc)[:120]}); re-run it or move it out of the way"
        ) from None
    md, page = runs / "report.md", runs / "report.html"
    md.write_text(_md(r, md))
    page.write_text(_html(r))
    (runs / "report.json").write_text(dumps_json(r.numbers) + "\n")
    return md, page

"""Every number the documentation states about a run, read from the run that backs it.

A result in a page is written with the run it comes from right after it, in an HTML comment
that neither mkdocs nor GitHub renders::

    the RMS hand error is 2.01 mm<!--@ impedance-no-damping ee_error_rms_m -->
    joint 5 ... 5/6<!--@ impedance-no-damping goals_reached/goals_total --> goals
    the realistic plant adds 0.543 mm<!--@ {impedance-franka ee_error_rms_m}
        - {impedance ee_error_rms_m} -->

The reference is ``[SOURCE:]RUN METRIC`` (METRIC a dotted path into the run's
``metrics.json``, list items by index: ``goals.5.final_error_m``; ``goals.*.final_error_m`` is the list), or an arithmetic
expression of such references in braces, with ``max(...)`` and ``min(...)`` of a list. SI values are scaled by the stated unit (mm and mrad: 10³, %:
10²). SOURCE names a set of runs declared in ``docs/measured/sources.toml`` (default
``study``: ``kinodyn run all``); ``python docs/claims.py measure [SOURCE ...]`` runs its
commands and stores every run's metrics in ``docs/measured/SOURCE.json``. A number that is a
given (a tolerance, a threshold), not a result, says so: ``within 2 mm<!--given-->``.

``python docs/claims.py check`` (and ``tests/test_docs.py``) reads every page and fails on

- a claimed number that its run does not give, to the digits stated;
- a number in mm or mrad, a "k/n goals" or an "n ticks" in the prose (code blocks excluded)
  that carries neither a claim nor ``given``: a result no run backs.

The stored metrics are themselves checked against runs the test suite makes
(``tests/test_experiments.py``), so a changed default cannot leave a page behind.
"""

from __future__ import annotations

import ast
import json
import operator
import re
import shlex
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]


DOCS = Path(__file__).resolve().parent
MEASURED = DOCS / "measured"
SOURCES = MEASURED / "sources.toml"

#: the pages checked: every page of the site and the README.
PAGES = sorted(DOCS.glob("**/*.md")) + [DOCS.parent / "README.md"]

_NUM = r"[−-]?\d[\d,]*(?:\.\d+)?"
_COMMENT = r"<!--(?P<body>.*?)-->"
#: a number (or k/n), its unit and the comment right after it.
_CLAIMED = re.compile(
    rf"(?P<num>{_NUM}(?:/\d+)?)(?P<unit>\s?(?:mm|mrad|rad|%|s|N·m|N/m|ticks)\b)?\s*{_COMMENT}",
    re.S,
)
_SEP = r"\s*(?:,|–|→|\band\b|\bor\b|\bto\b)\s*"
_C = r"(?:\s*<!--(?:(?!-->).)*-->)?"  # a claim's comment, never reaching past its own end
#: the numbers that must be backed: lengths and angles of results, goal counts, tick counts.
_MUST = [
    re.compile(rf"(?:{_NUM}{_C}{_SEP})*{_NUM}{_C}\s?(?:mm|mrad)\b", re.S),
    re.compile(rf"\d+/\d+{_C}\s+goals\b"),
    re.compile(rf"(?:{_NUM}{_C}{_SEP})*{_NUM}{_C}(?:\s+of\s+{_NUM}{_C})?\s+ticks\b", re.S),
]
_SCALE = {"mm": 1e3, "mrad": 1e3, "%": 1e2}


@dataclass(frozen=True)
class Problem:
    page: Path
    line: int
    text: str
    why: str

    def __str__(self) -> str:
        where = (
            self.page.relative_to(DOCS.parent)
            if self.page.is_relative_to(DOCS.parent)
            else self.page
        )
        text = self.text if len(self.text) <= 90 else self.text[:87] + "..."
        return f"{where}:{self.line}: {text!r}: {self.why}"


def _blank_code(text: str) -> str:
    """The page with fenced blocks and inline code replaced by spaces (lines kept)."""

    def blank(m: re.Match[str]) -> str:
        return re.sub(r"[^\n]", " ", m.group(0))

    text = re.sub(r"^(```|~~~).*?^\1[^\n]*$", blank, text, flags=re.M | re.S)
    return re.sub(r"`[^`\n]*`", blank, text)


def load(source: str) -> dict[str, Any]:
    """The stored runs of one source: {run name: metrics}."""
    path = MEASURED / f"{source}.json"
    if not path.is_file():
        raise KeyError(f"no stored runs for source {source!r} ({path} missing)")
    return json.loads(path.read_text())["runs"]


def _lookup(ref: str, stores: dict[str, dict[str, Any]]) -> Any:
    head, _, metric = ref.strip().partition(" ")
    source, _, run = head.rpartition(":")
    source = source or "study"
    if source not in stores:
        stores[source] = load(source)
    runs = stores[source]
    if run not in runs:
        raise KeyError(f"source {source!r} has no run {run!r}")
    value: Any = runs[run]
    values = _walk(value, metric.strip().split("."), f"{source}:{run} {metric.strip()}")
    return values if "*" in metric else values[0]


def _walk(value: Any, parts: list[str], what: str) -> list[float]:
    """The numbers at a dotted path (``*``: every item of a list)."""
    if not parts:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise KeyError(f"{what} is {value!r}, not a number")
        return [float(value)]
    part, rest = parts[0], parts[1:]
    if isinstance(value, list) and part == "*":
        return [x for item in value for x in _walk(item, rest, what)]
    if isinstance(value, list) and part.lstrip("-").isdigit():
        return _walk(value[int(part)], rest, what)
    if isinstance(value, dict) and part in value:
        return _walk(value[part], rest, what)
    raise KeyError(f"{what}: no {part!r} there")


_OPS = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
}


def _evaluate(expr: str, stores: dict[str, dict[str, Any]]) -> float:
    """A reference or an arithmetic expression of ``{reference}``s."""
    if "{" not in expr:
        expr = "{" + expr + "}"
    values: list[Any] = []

    def name(m: re.Match[str]) -> str:
        values.append(_lookup(m.group(1), stores))
        return f"v{len(values) - 1}"

    tree = ast.parse(re.sub(r"\{([^}]*)\}", name, expr).replace("−", "-"), mode="eval")

    def ev(node: ast.AST) -> Any:
        if isinstance(node, ast.Expression):
            return ev(node.body)
        if isinstance(node, ast.BinOp) and type(node.op) in _OPS:
            return _OPS[type(node.op)](ev(node.left), ev(node.right))
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
            return -ev(node.operand)
        if isinstance(node, ast.Constant) and isinstance(node.value, int | float):
            return float(node.value)
        if isinstance(node, ast.Name) and node.id.startswith("v"):
            return values[int(node.id[1:])]
        if (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name)
            and node.func.id in ("max", "min")
            and node.args
        ):
            args = [ev(a) for a in node.args]
            items = args[0] if len(args) == 1 else args  # max(list) or max(a, b, ...)
            return {"max": max, "min": min}[node.func.id](items)
        raise KeyError(f"not an arithmetic expression of references: {expr!r}")

    result = ev(tree)
    if not isinstance(result, float):
        raise KeyError(f"{expr!r} is not one number (max{{...}} or min{{...}} of a list)")
    return result


def _agrees(stated: str, value: float) -> bool:
    """``stated`` is ``value`` rounded to the digits it shows."""
    s = stated.replace(",", "").replace("−", "-")
    decimals = len(s.partition(".")[2])
    return abs(float(s) - value) <= 0.5 * 10.0**-decimals * (1 + 1e-9) + 1e-12 * abs(value)


def check_page(path: Path, text: str | None = None) -> list[Problem]:
    """Every claim on one page checked, and every result-like number without one named."""
    text = path.read_text() if text is None else text
    plain = _blank_code(text)
    stores: dict[str, dict[str, Any]] = {}
    problems: list[Problem] = []
    covered: set[int] = set()

    def line(pos: int) -> int:
        return text.count("\n", 0, pos) + 1

    for m in _CLAIMED.finditer(plain):
        body = m.group("body").strip()
        if body.startswith("given"):
            covered.add(m.start("num"))
            continue
        if not body.startswith("@"):
            continue
        covered.add(m.start("num"))
        num, unit = m.group("num"), (m.group("unit") or "").strip()
        refs = body[1:].strip()
        try:
            if "/" in num and "/" in refs and "{" not in refs:
                head, _, metrics = refs.partition(" ")
                top, bottom = metrics.split("/")
                pairs = zip(num.split("/"), (f"{head} {top}", f"{head} {bottom}"), strict=True)
                wrong = [(s, v) for s, r in pairs if not _agrees(s, v := _evaluate(r, stores))]
            else:
                value = _evaluate(refs, stores) * _SCALE.get(unit, 1.0)
                wrong = [] if _agrees(num, value) else [(num, value)]
        except (KeyError, ValueError, IndexError, SyntaxError, ZeroDivisionError) as e:
            problems.append(Problem(path, line(m.start()), m.group(0), f"bad reference: {e}"))
            continue
        for s, v in wrong:
            problems.append(
                Problem(path, line(m.start()), m.group(0), f"the run gives {v:.6g}, not {s}")
            )
    for pattern in _MUST:
        for m in pattern.finditer(plain):
            inner = re.sub(r"<!--.*?-->", lambda c: " " * len(c.group(0)), m.group(0), flags=re.S)
            for n in re.finditer(rf"{_NUM}(?:/\d+)?", inner):
                if m.start() + n.start() not in covered:
                    problems.append(
                        Problem(
                            path,
                            line(m.start() + n.start()),
                            " ".join(m.group(0).split()),
                            f"{n.group(0)} is stated with no run behind it "
                            "(add <!--@ RUN METRIC--> or <!--given-->)",
                        )
                    )
    return problems


def check(pages: list[Path] = PAGES) -> list[Problem]:
    return [p for page in pages for p in check_page(page)]


def _collect(out: Path) -> dict[str, Any]:
    runs = {}
    for m in sorted(out.rglob("metrics.json")):
        name = m.parent.relative_to(out).as_posix()
        runs[name] = json.loads(m.read_text())
    return runs


def host() -> str:
    """The CPU this machine runs on (numpy's kernels, and so a chaotic run's digits, follow it)."""
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.is_file():
        for line in cpuinfo.read_text().splitlines():
            if line.startswith("model name"):
                return line.partition(":")[2].strip()
    import platform

    return platform.processor() or platform.machine()


def measure(names: list[str]) -> None:
    """Run each source's commands in a fresh folder and store its runs' metrics."""
    sources = tomllib.loads(SOURCES.read_text())
    for name in names or list(sources):
        spec = sources[name]
        with tempfile.TemporaryDirectory(prefix=f"kinodyn-docs-{name}-") as tmp:
            out = Path(tmp) / "out"
            for command in spec["commands"]:
                argv = [a.replace("{out}", str(out)) for a in shlex.split(command)]
                print("$", shlex.join(argv), flush=True)
                done = subprocess.run(argv, check=False)
                if done.returncode not in spec.get("exit", [0]):
                    raise SystemExit(f"{name}: {command!r} exited {done.returncode}")
            commit = subprocess.run(
                ["git", "-C", str(DOCS), "describe", "--always", "--dirty"],
                capture_output=True,
                text=True,
                check=False,
            ).stdout.strip()
            stored = {
                "source": name,
                "commands": spec["commands"],
                "made": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                "kinodyn": commit,
                "host": host(),
                "runs": _collect(out),
            }
        (MEASURED / f"{name}.json").write_text(json.dumps(stored, indent=1, sort_keys=True) + "\n")
        print(f"{name}: {len(stored['runs'])} runs -> {MEASURED / (name + '.json')}")


def main(argv: list[str]) -> int:
    if argv[:1] == ["measure"]:
        measure(argv[1:])
        return 0
    if argv[:1] == ["check"]:
        problems = check([Path(p).resolve() for p in argv[1:]] or PAGES)
        for p in problems:
            print(p)
        print(f"{len(problems)} problem(s)")
        return 1 if problems else 0
    print(__doc__)
    return 2


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))


def _leaves(
    x: Any, key: str = "", out: list[tuple[str, float]] | None = None
) -> list[tuple[str, float]]:
    out = [] if out is None else out
    if isinstance(x, int | float) and not isinstance(x, bool):
        out.append((key, float(x)))
    elif isinstance(x, dict):
        for k, v in x.items():
            _leaves(v, k, out)
    elif isinstance(x, list):
        for v in x:
            _leaves(v, key, out)
    return out


#: a report number's unit → (the metric names it can come from, the scale from SI).
_REPORT_UNITS = {"mm": ("_m", 1e3), "mrad": ("_rad", 1e3), "ticks": ("ticks", 1.0), "%": ("", 1e2)}


def unbacked_report_numbers(root: Path) -> list[str]:
    """Every number in mm, mrad, % or ticks in ``root/report.md`` that is not, to its printed
    digits, a metric of a run the line (or its section's heading) names, the difference of
    two such runs' metric, or an ablation share (a − c)/(a − b) of their RMS hand errors."""
    text = (root / "report.md").read_text()
    runs: dict[str, list[tuple[str, float]]] = {}
    for path in root.rglob("metrics.json"):
        name = path.parent.relative_to(root).as_posix()
        runs[name] = _leaves(json.loads(path.read_text()))
        if (path.parent / "table.json").is_file():
            runs[name] += _leaves(json.loads((path.parent / "table.json").read_text()), "error_m")
    names = sorted(runs, key=len, reverse=True)

    def named(line: str) -> list[str]:
        found, rest = [], line
        for n in names:  # longest first: "impedance-franka" is not also "impedance"
            pattern = rf"(?<![\w-]){re.escape(n)}(?![\w-])"
            if re.search(pattern, rest):
                found.append(n)
                rest = re.sub(pattern, " ", rest)
        return found

    problems, section = [], list(runs)
    for i, line in enumerate(_blank_code(text).splitlines(), 1):
        if line.startswith("#"):
            section = named(line) or list(runs)
            continue
        scope = set(section) | set(named(line))
        for m in re.finditer(rf"({_NUM})\s?(mm|mrad|%|ticks)\b", line):
            suffix, scale = _REPORT_UNITS[m.group(2)]
            values = [v * scale for n in scope for k, v in runs[n] if suffix in k]
            rms = [v for n in scope for k, v in runs[n] if k == "ee_error_rms_m"]
            if m.group(2) == "mm":
                values += [(a - b) * scale for a in rms for b in rms]
            if m.group(2) == "%":
                values += [
                    (a - c) / (a - b) * scale for a in rms for b in rms for c in rms if a != b
                ]
            if not any(_agrees(m.group(1), v) for v in values):
                problems.append(
                    f"report.md:{i}: {m.group(0)!r} is not a number of {sorted(scope)[:4]}"
                )
    return problems

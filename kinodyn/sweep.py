"""Parameter sweeps: one experiment over a grid of values, each point an ordinary run folder.

``kinodyn sweep impedance --grid controller.stiffness=[200,500,850] --grid
plant.joint_damping=[0,0.1] --out sweeps/stiffness`` writes, in the output folder, one run
folder per point (``p000-…``, so ``kinodyn plot`` and ``kinodyn report`` work on them), and
``results.csv`` / ``results.json``: every parameter and every scalar metric per point, read
back from the points' own ``metrics.json``. Points run in local worker processes
(``--jobs N``, the same machinery as ``kinodyn run --jobs``).

Robust by construction: a point that fails or stops midway is recorded as such and the others
go on; rerunning the sweep into the same folder skips the points whose folder holds a complete
run of the same configuration (``resume``); a table is written at the end and after an
interruption, from what is on disk.

Not here yet (see the issue on sweeps): random samples, a Ray backend, sweep figures.
"""

from __future__ import annotations

import csv
import itertools
import json
import sys
from pathlib import Path
from typing import Any

import tomllib

from .errors import ConfigError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["parse_grid", "points", "results_table", "run_sweep"]


def parse_grid(items: list[str]) -> dict[str, list[Any]]:
    """``["a.b=[1, 2]", ...]`` -> ``{"a.b": [1, 2]}`` (values in TOML syntax, a list each).

    Raises:
        ConfigError: not ``key=[...]``, an empty list, or a key given twice.
    """
    grid: dict[str, list[Any]] = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(f"--grid {item!r}: expected key=[v1, v2, ...]")
        key, raw = (x.strip() for x in item.split("=", 1))
        try:
            values = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            values = None
        if not isinstance(values, list) or not values:
            raise ConfigError(f"--grid {item!r}: expected a non-empty TOML list, e.g. [0.0, 0.1]")
        if key in grid:
            raise ConfigError(f"--grid {key}: given twice")
        grid[key] = values
    if not grid:
        raise ConfigError("a sweep needs at least one --grid key=[...]")
    return grid


def points(grid: dict[str, list[Any]]) -> list[dict[str, Any]]:
    """Every combination of the grid, in order (the last key varies fastest)."""
    keys = list(grid)
    return [dict(zip(keys, combo)) for combo in itertools.product(*(grid[k] for k in keys))]


def _toml(value: Any) -> str:
    return json.dumps(value)  # TOML accepts JSON's numbers, booleans, strings and lists


def point_name(index: int, point: dict[str, Any]) -> str:
    """``p003`` and a readable, folder-safe suffix from the values."""
    import re

    tail = "_".join(f"{k.split('.')[-1]}{v}" for k, v in point.items())
    return f"p{index:03d}-" + re.sub(r"[^A-Za-z0-9._+-]", "", tail)[:80]


def run_sweep(
    experiment: Path, grid: dict[str, list[Any]], out: Path, *, jobs: int = 1, quiet: bool = False,
    overrides: list[str] | None = None,
) -> dict[str, Any]:  # fmt: skip
    """Run every point of ``grid`` for the experiment file ``experiment`` into ``out``.

    Returns:
        ``{"points": n, "ran": k, "skipped": s, "failed": f, "table": path}``.
    """
    from .cli import _execute
    from .config import load_config
    from .experiments import RunOptions, check_experiment
    from .rundir import check_output_dir

    configs = []
    for i, point in enumerate(points(grid)):
        sets = [*(overrides or []), *(f"{k}={_toml(v)}" for k, v in point.items())]
        sets.append(f"name={_toml(point_name(i, point))}")
        configs.append(load_config(experiment, sets))
    opts = RunOptions(progress=False)
    check_experiment(configs[0], opts)
    out = check_output_dir(out)
    todo, skipped = [], 0
    for cfg in configs:
        if _finished(out / cfg.name, cfg):
            skipped += 1
        else:
            todo.append(cfg)
    if not quiet:
        print(f"sweep: {len(configs)} points, {skipped} already done, {len(todo)} to run",
              file=sys.stderr, flush=True)  # fmt: skip
    failed = 0
    try:
        for cfg, outcome, seconds in _execute(todo, out, opts, jobs, quiet=True):
            bad = not isinstance(outcome, dict)
            failed += bad
            if not quiet:
                state = "FAILED" if bad else "done"
                print(f"sweep: {cfg.name} {state} ({seconds:.1f} s)", file=sys.stderr, flush=True)
    finally:  # the table describes what is on disk, also after Ctrl-C
        table = results_table(out, configs, grid)
    return {
        "points": len(configs),
        "ran": len(todo),
        "skipped": skipped,
        "failed": failed,
        "table": table,
    }


def _finished(folder: Path, cfg: Any) -> bool:
    """A complete run of exactly this configuration is already there."""
    try:
        saved = json.loads((folder / "config.json").read_text())
        metrics = json.loads((folder / "metrics.json").read_text())
    except (OSError, ValueError):
        return False
    return bool(metrics.get("complete")) and saved == json.loads(json.dumps(cfg.to_dict()))


def results_table(out: Path, configs: list[Any], grid: dict[str, list[Any]]) -> Path:
    """``results.csv`` and ``results.json``: per point its parameters, its state (complete,
    incomplete, missing) and every scalar top-level metric, read from its folder."""
    rows = []
    for cfg, point in zip(configs, points(grid)):
        row: dict[str, Any] = {"point": cfg.name, **point}
        try:
            metrics = json.loads((out / cfg.name / "metrics.json").read_text())
        except (OSError, ValueError):
            metrics = None
        row["state"] = (
            "missing"
            if metrics is None
            else "complete"
            if metrics.get("complete")
            else "incomplete"
        )
        for key, value in (metrics or {}).items():
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                row[key] = value
        rows.append(row)
    columns = list(dict.fromkeys(k for row in rows for k in row))
    with open(out / "results.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)
    from .rundir import dumps_json

    (out / "results.json").write_text(dumps_json({"grid": grid, "points": rows}) + "\n")
    return out / "results.csv"

"""Parameter studies: experiments over a grid of values and/or random samples, each point an
ordinary run folder, on local processes or on Ray.

A sweep is described by a :class:`SweepSpec`, from the command line (``kinodyn sweep impedance
--grid controller.stiffness=[200,500,850] --grid plant.joint_damping=[0,0.1] --out DIR``) or a
sweep file (``kinodyn sweep --file study.toml``)::

    experiments = ["impedance", "resolved-rate"]   # or experiment = "impedance"
    set = ["trajectory.hold=0.5"]                   # overrides for every point
    metrics = ["ee_error_rms_m"]                    # what the figures show
    [grid]
    "controller.stiffness" = [200.0, 500.0, 850.0]
    [random]
    samples = 200        # random samples per grid point
    seed = 0
    goals = 5            # a random goal sequence of 5 reachable goals per sample (0: keep the goals)
    [random.ranges]
    "controller.damping" = [5.0, 20.0]              # uniform in [low, high] per sample

Sample s draws its goals and ranged values from the seed (``seed``, s): every experiment and
every grid point sees the same random goal sequences, so their error distributions compare
like for like. The goals are forward kinematics of uniform configurations inside the joint
limits (reachable by construction), kept away from the base axis and the floor.

The sweep folder holds one run folder per point (``p000-…``), ``goals/`` (the sampled goal
files), ``results.csv``, ``results.json`` and ``results.npz`` (one typed column per parameter
and scalar metric, read back from the points' own ``metrics.json``), ``figures/`` (a metric
against one parameter, a heatmap for two, distributions for random samples) and
``sweep.md`` / ``sweep.html``.

Robust by construction: a point that fails or stops midway is recorded as such and the others
go on; rerunning a sweep into the same folder skips the points whose folder holds a complete
run of the same configuration; the table is rewritten at the end and after Ctrl-C from what is
on disk; traces stay on disk, so memory does not grow with the number of points.
"""

from __future__ import annotations

import csv
import dataclasses
import itertools
import json
import re
import sys
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from .._paths import DATA_DIR
from ..errors import BackendError, ConfigError, KinodynError, PlanWarning
from .goals import are_pose_goals
from .schema import build_table

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "SweepPoint",
    "SweepSpec",
    "find_sweep",
    "parse_grid",
    "parse_ranges",
    "points",
    "results_table",
    "run_sweep",
    "sweep_points",
]

#: The shipped sweep files (``kinodyn sweep --file NAME``).
SWEEPS_DIR = DATA_DIR / "sweeps"
#: Most points one sweep may have (each is a run folder on disk).
MAX_POINTS = 100_000
BACKENDS = ("local", "ray")


def _toml_value(item: str, flag: str) -> tuple[str, Any]:
    if "=" not in item:
        raise ConfigError(f"{flag} {item!r}: expected key=VALUE")
    key, raw = (x.strip() for x in item.split("=", 1))
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = None
    return key, value


def parse_grid(items: list[str]) -> dict[str, list[Any]]:
    """``["a.b=[1, 2]", ...]`` -> ``{"a.b": [1, 2]}`` (values in TOML syntax, a list each).

    Raises:
        ConfigError: not ``key=[...]``, an empty list, or a key given twice.
    """
    grid: dict[str, list[Any]] = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(f"--grid {item!r}: expected key=[v1, v2, ...]")
        key, values = _toml_value(item, "--grid")
        if not isinstance(values, list) or not values:
            raise ConfigError(f"--grid {item!r}: expected a non-empty TOML list, e.g. [0.0, 0.1]")
        if key in grid:
            raise ConfigError(f"--grid {key}: given twice")
        grid[key] = values
    return grid


def parse_ranges(items: list[str]) -> dict[str, tuple[float, float]]:
    """``["a.b=[0.5, 2.0]", ...]`` -> ``{"a.b": (0.5, 2.0)}``: uniform ranges [low, high].

    Raises:
        ConfigError: not two finite numbers with low <= high, or a key given twice.
    """
    ranges: dict[str, tuple[float, float]] = {}
    for item in items:
        key, value = _toml_value(item, "--range")
        ranges[_check_range(key, value)] = (float(value[0]), float(value[1]))  # type: ignore[index]
    return ranges


def _check_range(key: str, value: Any) -> str:
    ok = (
        isinstance(value, list)
        and len(value) == 2
        and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
        and all(np.isfinite(value))
        and value[0] <= value[1]
    )
    if not ok:
        raise ConfigError(f"range {key}: expected [low, high] with low <= high, received {value!r}")
    return key


@dataclass(frozen=True)
class RandomTable:
    """``[random]`` of a sweep file: random samples per grid point, their seed, the goals of each
    sample's random goal sequence (0: the experiment's own), uniform ranges ``key = [low, high]``."""

    samples: int = 0
    seed: int = 0
    goals: int = 0
    ranges: dict[str, tuple[float, float]] = field(default_factory=dict)


@dataclass(frozen=True)
class SweepFile:
    """The schema of a sweep file (:func:`~kinodyn.study.schema.build_table`; the module
    docstring shows one): the fields of :class:`SweepSpec` as a file writes them."""

    experiment: str = ""
    experiments: tuple[str, ...] = ()
    grid: dict[str, tuple[Any, ...]] = field(default_factory=dict)
    random: RandomTable = field(default_factory=RandomTable)
    set: tuple[str, ...] = ()
    metrics: tuple[str, ...] = ()
    backend: Literal["local", "ray"] = "local"
    jobs: int = 1
    address: str | None = None
    point_figures: bool = False
    compiled: bool = False


@dataclass(frozen=True)
class SweepSpec:
    """What a sweep runs.

    Attributes:
        experiments: experiment names (``kinodyn list``) or TOML paths; several make the
            experiment a parameter of the sweep.
        grid: key -> values; every combination is a grid point.
        samples: random samples per grid point (0: none).
        seed: seed of the random samples.
        goals: goals of each sample's random goal sequence (0: the experiment's own goals).
        ranges: key -> (low, high), drawn uniformly per sample.
        overrides: ``key=value`` settings for every point.
        metrics: the metrics the figures show (default: the hand error, or the first one).
        backend: ``"local"`` (processes on this machine) or ``"ray"``.
        jobs: local worker processes, or the CPUs of a Ray started here.
        address: an existing Ray cluster (``"auto"``, ``"ray://host:10001"``); None starts one.
        point_figures: draw every point's figures and replay page (a couple of seconds each);
            by default points keep their data only, and ``kinodyn plot DIR/POINT`` or
            ``kinodyn replay DIR/POINT`` draws any of them later.
        compiled: run the points' closed loops compiled where they can
            (:mod:`kinodyn.loop.compiled`; equal to the Python loop to rounding).
    """

    experiments: tuple[str, ...]
    grid: dict[str, list[Any]] = field(default_factory=dict)
    samples: int = 0
    seed: int = 0
    goals: int = 0
    ranges: dict[str, tuple[float, float]] = field(default_factory=dict)
    overrides: tuple[str, ...] = ()
    metrics: tuple[str, ...] = ()
    backend: Literal["local", "ray"] = "local"
    jobs: int = 1
    address: str | None = None
    point_figures: bool = False
    compiled: bool = False

    def __post_init__(self) -> None:
        if not self.experiments:
            raise ConfigError("a sweep needs an experiment")
        if self.backend not in BACKENDS:
            raise ConfigError(f"backend: expected one of {BACKENDS}, received {self.backend!r}")
        for name, value, low in (("samples", self.samples, 0), ("seed", self.seed, 0),
                                 ("goals", self.goals, 0), ("jobs", self.jobs, 1)):  # fmt: skip
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ConfigError(f"{name}: expected an integer >= {low}, received {value!r}")
        for name in ("point_figures", "compiled"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(
                    f"{name}: expected true or false, received {getattr(self, name)!r}"
                )
        if self.ranges and not self.samples:
            raise ConfigError("ranges are drawn per random sample: set samples >= 1")
        if self.goals and not self.samples:
            raise ConfigError("random goal sequences are drawn per sample: set samples >= 1")
        if not self.grid and not self.samples and len(self.experiments) < 2:
            raise ConfigError(
                "a sweep needs something to vary: --grid key=[...], --samples N, or several "
                "experiments"
            )
        if set(self.grid) & set(self.ranges):
            raise ConfigError(
                f"{sorted(set(self.grid) & set(self.ranges))}: both gridded and ranged"
            )
        n = len(self.experiments) * max(1, self.samples)
        for values in self.grid.values():
            n *= len(values)
        if n > MAX_POINTS:
            raise ConfigError(f"{n} points; a sweep may have at most {MAX_POINTS}")

    @classmethod
    def from_file(cls, path: str | Path, **changes: Any) -> SweepSpec:
        """A sweep file (see the module docstring); ``changes`` (e.g. ``jobs``) win over it.

        Raises:
            ConfigError: unreadable TOML, an unknown key, or a bad value (named).
        """
        from .._validation import read_text_file

        path = Path(path)
        try:
            data = tomllib.loads(read_text_file(path, "sweep file"))
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"{path}: not valid TOML: {exc}") from None
        try:
            f = build_table(SweepFile, data)
        except ConfigError as exc:
            raise ConfigError(f"{path}: {exc}") from None
        exps = list(f.experiments) or ([f.experiment] if f.experiment else [])
        if not exps or (f.experiment and f.experiments):
            raise ConfigError(
                f"{path}: 'experiment' (a name) or 'experiments' (a list) is needed, one of them"
            )
        exps = [str(path.parent / e) if e.endswith(".toml") else e for e in exps]
        empty = [k for k, v in f.grid.items() if not v]
        if empty:
            raise ConfigError(f"{path}: grid.{empty[0]}: expected a non-empty list of values")
        ranges = {
            _check_range(k, list(v)): (float(v[0]), float(v[1])) for k, v in f.random.ranges.items()
        }
        kwargs: dict[str, Any] = dict(
            experiments=tuple(exps),
            grid={k: list(v) for k, v in f.grid.items()},
            samples=f.random.samples,
            seed=f.random.seed,
            goals=f.random.goals,
            ranges=ranges,
            overrides=f.set,
            metrics=f.metrics,
            backend=f.backend,
            jobs=f.jobs,
            address=f.address,
            point_figures=f.point_figures,
            compiled=f.compiled,
        )
        kwargs.update({k: v for k, v in changes.items() if v is not None})
        return cls(**kwargs)


def sweep_names() -> list[str]:
    """The shipped sweep files' names."""
    return sorted(p.stem for p in SWEEPS_DIR.glob("*.toml"))


def find_sweep(name_or_path: str | Path) -> Path:
    """A sweep file: a path, or the name of a shipped one.

    Raises:
        ConfigError: neither a file nor a shipped sweep (the shipped ones are named).
    """
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        return path
    shipped = SWEEPS_DIR / f"{name_or_path}.toml"
    if shipped.is_file():
        return shipped
    raise ConfigError(
        f"no sweep file or shipped sweep {str(name_or_path)!r}; shipped: {', '.join(sweep_names())}"
    )


def describe(path: Path) -> str:
    """The first sentence of a sweep file's leading comment."""
    words = []
    for line in path.read_text().splitlines():
        if not line.startswith("#"):
            break
        words.append(line.lstrip("# ").strip())
    text = " ".join(words)
    end = re.search(r"[.?:](\s|$)", text)
    return text[: end.end()].strip() if end else text


def points(grid: dict[str, list[Any]]) -> list[dict[str, Any]]:
    """Every combination of the grid, in order (the last key varies fastest)."""
    keys = list(grid)
    return [dict(zip(keys, combo)) for combo in itertools.product(*(grid[k] for k in keys))]


def _toml(value: Any) -> str:
    return json.dumps(value)  # TOML accepts JSON's numbers, booleans, strings and lists


def point_name(index: int, point: dict[str, Any]) -> str:
    """``p003`` and a readable, folder-safe suffix from the values."""

    def short(v: Any) -> str:
        return f"{v:.4g}" if isinstance(v, float) else str(v)

    tail = "_".join(f"{k.split('.')[-1]}{short(v)}" for k, v in point.items())
    return f"p{index:03d}-" + re.sub(r"[^A-Za-z0-9._+-]", "", tail)[:80]


# ---------------------------------------------------------------------- random samples
def random_goals(robot: Any, rng: np.random.Generator, k: int, pose: bool) -> np.ndarray:
    """``k`` reachable goals (rows x, y, z or x, y, z, qx, qy, qz, qw): FK of uniform
    configurations inside the limits (0.1 rad margin), kept at least 35 % of the arm's reach
    from the base axis and 5 % of it above the base, where straight lines between goals do
    not cross the base column."""
    from ..model.rotations import matrix_to_quaternion

    reach = float(np.linalg.norm(robot.position(robot.q_ready)))
    probe = robot.random_configurations(np.random.default_rng(0), 200)
    reach = max(reach, max(float(np.linalg.norm(robot.position(q))) for q in probe))
    rows: list[np.ndarray] = []
    for _ in range(1000 * k):
        q = robot.random_configurations(rng, 1, margin=0.1)[0]
        X = robot.pose(q)
        p = X[:3, 3]
        if np.hypot(p[0], p[1]) < 0.35 * reach or p[2] < 0.05 * reach:
            continue
        rows.append(np.concatenate([p, matrix_to_quaternion(X[:3, :3])]) if pose else p)
        if len(rows) == k:
            return np.array(rows)
    raise ConfigError(f"could not draw {k} goals away from the base of this arm")


def _write_goals(path: Path, goals: np.ndarray) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    header = "x,y,z,qx,qy,qz,qw" if are_pose_goals(goals) else "x,y,z"
    lines = [header] + [",".join(f"{v:.9g}" for v in row) for row in goals]
    path.write_text("\n".join(lines) + "\n")
    return path


@dataclass(frozen=True)
class SweepPoint:
    """One point of a sweep: its run folder's name, the values the table shows for it, and
    its experiment configuration."""

    name: str
    params: dict[str, Any]
    config: Any


def sweep_points(
    spec: SweepSpec, out: Path, robot: str | None = None, say: Any = None
) -> list[SweepPoint]:
    """Every point of the sweep, with its configuration (sampled goal files are written to
    ``out/goals``); ``say(message)``, if given, hears how far the set-up is every 2 s (a
    point takes ~50 ms: a large grid is minutes of it)."""
    from .config import find_experiment, load_config
    from .experiments.common import goals_of

    result: list[SweepPoint] = []
    combos = points(spec.grid) if spec.grid else [{}]
    samples = range(spec.samples) if spec.samples else [None]
    index = 0
    total = len(spec.experiments) * len(combos) * len(samples)
    last_said = time.perf_counter()
    for exp in spec.experiments:
        path = Path(exp) if exp.endswith(".toml") else find_experiment(exp)
        base = load_config(path, list(spec.overrides), robot=robot)
        pose_goals = spec.goals and are_pose_goals(goals_of(base))
        sample_goals: dict[int, Path] = {}
        for combo, s in itertools.product(combos, samples):
            params: dict[str, Any] = {}
            if len(spec.experiments) > 1:
                params["experiment"] = base.name
            params |= combo
            sets = [*spec.overrides, *(f"{k}={_toml(v)}" for k, v in combo.items())]
            if s is not None:
                params["sample"] = s
                if spec.goals:
                    if s not in sample_goals:
                        goal_rng = np.random.default_rng([spec.seed, s, 0])
                        goals = random_goals(
                            base.build_robot(), goal_rng, spec.goals, bool(pose_goals)
                        )
                        tag = "pose" if pose_goals else "position"
                        sample_goals[s] = _write_goals(
                            out / "goals" / f"sample{s:04d}-{tag}.csv", goals
                        )
                    sets.append(f"goals.file={_toml(str(sample_goals[s].resolve()))}")
                    # the sampled goals replace any inline ones (which a file never overrides)
                    sets.append("goals.positions=[]")
                    params["goals_file"] = sample_goals[s].name
                rng = np.random.default_rng([spec.seed, s, 1])
                for key, (low, high) in spec.ranges.items():
                    value = float(rng.uniform(low, high))
                    params[key] = value
                    sets.append(f"{key}={_toml(value)}")
            name = point_name(index, {k: v for k, v in params.items() if k != "goals_file"})
            sets.append(f"name={_toml(name)}")
            result.append(SweepPoint(name, params, load_config(path, sets, robot=robot)))
            index += 1
            if say is not None and time.perf_counter() - last_said > 2.0:
                say(f"sweep: setting up the points, {index:,} of {total:,} ...")
                last_said = time.perf_counter()
    return result


# ---------------------------------------------------------------------- running
def run_sweep(
    spec: SweepSpec, out: Path, *, quiet: bool = False, robot: str | None = None
) -> dict[str, Any]:
    """Run every point of ``spec`` into ``out``; write the table, figures and page.

    Returns:
        ``{"points": n, "ran": k, "skipped": s, "failed": f, "table": path, "seconds": t}``.
    """
    from .rundir import SWEEP_LOCK, check_output_dir, sweep_lock

    made = not Path(out).exists()
    out = check_output_dir(out)
    try:
        with sweep_lock(out):
            return _run_sweep(spec, out, quiet=quiet, robot=robot)
    except KinodynError:  # bad input found before any point ran: leave no empty folder
        if made and [p.name for p in out.iterdir()] == [SWEEP_LOCK]:
            (out / SWEEP_LOCK).unlink()
            out.rmdir()
        raise


def _run_sweep(spec: SweepSpec, out: Path, *, quiet: bool, robot: str | None) -> dict[str, Any]:
    from .experiments import RunOptions, check_experiment

    say = (lambda *a: None) if quiet else (lambda m: print(m, file=sys.stderr, flush=True))
    pts = sweep_points(spec, out, robot, say=say)
    opts = RunOptions(progress=False, figures=spec.point_figures, compiled=spec.compiled)
    checked: set[str] = set()
    last_said = time.perf_counter()
    beyond: list[str] = []  # points whose plan needs more than the arm's limits
    for n, p in enumerate(pts, 1):  # every experiment (and its first point's settings) first
        if p.config.kind not in checked or not spec.samples:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", PlanWarning)
                check_experiment(p.config, opts)  # goals, memory, the gains' stability, plan
            beyond += [str(w.message) for w in caught if issubclass(w.category, PlanWarning)]
            checked.add(p.config.kind)
            if time.perf_counter() - last_said > 2.0:
                say(f"sweep: checking the points before any runs, {n:,} of {len(pts):,} ...")
                last_said = time.perf_counter()
    if beyond:  # these points' numbers are not a controller's (each metrics.json says so)
        more = f" (and {len(beyond) - 1} more)" if len(beyond) > 1 else ""
        say(f"note: {len(beyond)} points' plans exceed the arm's limits: {beyond[0]}{more}")
    todo = [p for p in pts if not _finished(out / p.name, p.config)]
    skipped = len(pts) - len(todo)
    say(f"sweep: {len(pts)} points, {skipped} already done, {len(todo)} to run "
        f"({spec.backend}, {spec.jobs} {'job' if spec.jobs == 1 else 'jobs'})")  # fmt: skip
    failed = done = 0
    unstarted = False
    t0 = time.perf_counter()
    by_name = {p.name: p for p in todo}
    outcomes = _execute(spec, [p.config for p in todo], out, opts)
    try:
        for cfg, outcome, seconds in outcomes:  # (the same closing as `kinodyn run`'s loop)
            done += 1
            bad = not isinstance(outcome, dict)
            failed += bad
            elapsed = time.perf_counter() - t0
            left = elapsed / done * (len(todo) - done)
            say(f"sweep: [{done}/{len(todo)} done, {failed} failed, {len(todo) - done} "
                f"remaining, ~{_duration(left)} left] {cfg.name} "
                f"{'FAILED' if bad else 'done'} ({seconds:.1f} s)")  # fmt: skip
            by_name.pop(cfg.name, None)
    except BackendError:  # the backend never ran (Ray did not start): no table of only
        unstarted = not (done or skipped or (out / "results.json").exists())  # missing points
        raise
    finally:
        # the workers stopped first (closing the generator runs its cleanup now, not when it
        # is collected: until then the queued points would go on starting), then the table
        # describes what is on disk, also after Ctrl-C
        outcomes.close()
        if not unstarted:
            table = results_table(out, pts, spec)
    rows = json.loads(table.with_suffix(".json").read_text())["points"]
    for name in unknown_metrics(rows, spec):
        known = ", ".join(m for m in _numeric(rows) if m not in ("sample",))[:300]
        say(f"note: --metric {name}: no point has such a number; known: {known}")
    if not quiet:
        say(f"sweep: figures and page in {out}")
    return {
        "points": len(pts),
        "ran": done,
        "skipped": skipped,
        "failed": failed,
        "table": table,
        "seconds": time.perf_counter() - t0,
    }


def _execute(spec: SweepSpec, configs: list[Any], out: Path, opts: Any) -> Any:
    """The points' outcomes as they finish: a generator (closed by the caller on the way
    out, which stops the workers at once)."""
    if not configs:
        return
    if spec.backend == "ray":
        from .execution import execute_ray

        yield from execute_ray(configs, out, opts, cpus=spec.jobs, address=spec.address)
        return
    from .execution import execute

    yield from execute(configs, out, opts, spec.jobs, quiet=True)


def _duration(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.0f} min"


def _finished(folder: Path, cfg: Any) -> bool:
    """A complete run of exactly this configuration is already there."""
    try:
        saved = json.loads((folder / "config.json").read_text())
        metrics = json.loads((folder / "metrics.json").read_text())
    except (OSError, ValueError):
        return False
    if not isinstance(metrics, dict):  # a metrics.json that is not a table: run it again
        return False
    if "ticks" in metrics and not (folder / "trace.npz").is_file():  # its trace is gone
        return False
    return bool(metrics.get("complete")) and saved == json.loads(json.dumps(cfg.to_dict()))


# ---------------------------------------------------------------------- results
def results_table(out: Path, pts: list[SweepPoint], spec: SweepSpec) -> Path:
    """``results.csv``, ``results.json`` and ``results.npz``: per point its parameters, its
    state (complete, incomplete, missing) and every scalar top-level metric, read from its
    folder; then the figures and the page."""
    rows = []
    for p in pts:
        row: dict[str, Any] = {"point": p.name, **p.params}
        try:
            metrics = json.loads((out / p.name / "metrics.json").read_text())
        except (OSError, ValueError):
            metrics = None
        if not isinstance(metrics, dict | None):  # not a table: not a run's metrics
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
        row["flags"] = "; ".join(_point_flags(p, metrics)) if metrics is not None else ""
        rows.append(row)
    columns = list(dict.fromkeys(k for row in rows for k in row))
    with open(out / "results.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)
    from .rundir import dumps_json, write_text_atomic

    description = {k: v for k, v in dataclasses.asdict(spec).items() if k != "address"}
    write_text_atomic(
        out / "results.json", dumps_json({"sweep": description, "points": rows}) + "\n"
    )
    _write_npz(out / "results.npz", rows, columns)
    sweep_page(out, rows, spec)
    return out / "results.csv"


def _point_flags(p: SweepPoint, metrics: dict[str, Any]) -> list[str]:
    """Why a point's numbers are not a result (its kind's ``flags``)."""
    from .experiments import KINDS

    return list(KINDS.get(p.config.kind).flags(metrics))


def _write_npz(path: Path, rows: list[dict[str, Any]], columns: list[str]) -> None:
    """One typed array per column: float64 for numbers (NaN where a point has none), else
    strings."""
    arrays = {}
    for c in columns:
        values = [r.get(c) for r in rows]
        numeric = all(
            v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)) for v in values
        )
        if numeric:
            arrays[c] = np.array([np.nan if v is None else float(v) for v in values])
        else:
            arrays[c] = np.array(["" if v is None else str(v) for v in values])
    np.savez(path, **arrays)  # type: ignore[arg-type]


def _numeric(rows: list[dict[str, Any]]) -> list[str]:
    return [
        k for k in dict.fromkeys(k for r in rows for k in r)
        if any(isinstance(r.get(k), (int, float)) and not isinstance(r.get(k), bool) for r in rows)
    ]  # fmt: skip


def unknown_metrics(rows: list[dict[str, Any]], spec: SweepSpec) -> list[str]:
    """The ``--metric`` names no point has a number for (misspelt, or not a scalar)."""
    numeric = set(_numeric(rows))
    return [m for m in spec.metrics if m not in numeric] if rows else []


def _metrics_to_show(rows: list[dict[str, Any]], spec: SweepSpec) -> list[str]:
    numeric = _numeric(rows)
    if spec.metrics:
        return [m for m in spec.metrics if m in numeric]
    for preferred in ("ee_error_rms_m",):
        if preferred in numeric:
            return [preferred]
    skip = {"sample", "ticks", *spec.grid, *spec.ranges}
    return [m for m in numeric if m not in skip][:1]


def sweep_page(out: Path, rows: list[dict[str, Any]], spec: SweepSpec) -> list[Path]:
    """The sweep's figures and ``sweep.md`` / ``sweep.html`` (a summary table and the
    figures), from the table's rows alone."""
    from .document import ReportBuilder, render_html, render_markdown
    from .labels import config_key_label, metric_label
    from .plots import sweep_figures
    from .rundir import write_text_atomic

    metrics = _metrics_to_show(rows, spec)
    names = {key: config_key_label(key, _controllers(spec)) for key in spec.grid}
    captions: dict[Path, str] = {}
    figures = sweep_figures(rows, spec.grid, bool(spec.samples), metrics, out / "figures",
                            names, captions)  # fmt: skip
    r = ReportBuilder(out)
    r.h(1, "Sweep")
    what = [f"`{k}` ∈ {v}" for k, v in spec.grid.items()]
    if spec.samples:
        what.append(f"{spec.samples} random samples (seed {spec.seed})")
        if spec.goals:
            what.append(f"each with a random sequence of {spec.goals} reachable goals")
        what += [f"`{k}` uniform in [{lo:g}, {hi:g}]" for k, (lo, hi) in spec.ranges.items()]
    r.p(f"Experiments: {', '.join(f'`{Path(e).stem}`' for e in spec.experiments)}; "
        f"varied: {'; '.join(what) or 'the experiment'}. "
        f"Settings for every point: {', '.join(f'`{s}`' for s in spec.overrides) or 'none'}.")  # fmt: skip
    states = [r_["state"] for r_ in rows]
    flagged = [r_ for r_ in rows if r_.get("flags")]
    r.p(f"{len(rows)} points: {states.count('complete')} complete, "
        f"{states.count('incomplete')} incomplete, {states.count('missing')} missing; "
        f"{len(flagged)} flagged ⚠. "
        "Every number is read from the point's own `metrics.json`; `results.csv` holds them all.")  # fmt: skip
    if flagged:
        r.p(
            f"⚠ **{len(flagged)} of {len(rows)} points are not a result as they stand** (marked "
            "× in the figures and left out of the best point below):"
        )
        r.table(["point", "why"], [[x["point"], x["flags"]] for x in flagged[:30]])
        if len(flagged) > 30:
            r.p(f"… and {len(flagged) - 30} more (`results.csv`, column `flags`).")
    if metrics:
        fine = [x for x in rows if x["state"] == "complete" and not x.get("flags")]
        scored = [x for x in fine if isinstance(x.get(metrics[0]), (int, float))]
        if scored:
            best = min(scored, key=lambda x: x[metrics[0]])
            words, scale = metric_label(metrics[0])
            r.p(f"Lowest `{metrics[0]}` ({words}) among the unflagged complete points: "
                f"`{best['point']}` ({scale * best[metrics[0]]:.4g}).")  # fmt: skip
        else:
            r.p(f"No unflagged complete point: no best `{metrics[0]}` to name.")
    unknown = unknown_metrics(rows, spec)
    if unknown:
        r.p(f"Not shown: {', '.join(f'`{m}`' for m in unknown)} — no point has such a number "
            "(`results.csv` has every metric the points stored).")  # fmt: skip
    groups = _groups(rows, spec)
    if metrics:
        several = any(len(members) > 1 for members in groups.values())
        header = ["group", "points", "flagged",
                  *[f"{metric_label(m)[0]}: median" if several else metric_label(m)[0]
                    for m in metrics],
                  *([f"{metric_label(m)[0]}: 5 %–95 %" for m in metrics] if several else [])]  # fmt: skip
        table = []
        for label, members in groups.items():
            marked = sum(1 for x in members if x.get("flags"))
            line = [label, str(len(members)), f"⚠ {marked}" if marked else "0"]
            spans = []
            for m in metrics:
                scale = metric_label(m)[1]
                vals = scale * np.array(
                    [x[m] for x in members if isinstance(x.get(m), (int, float))]
                )
                line.append(f"{np.median(vals):.4g}" if len(vals) else "—")
                spans.append(  # a spread of one number is none
                    f"{np.percentile(vals, 5):.4g}–{np.percentile(vals, 95):.4g}"
                    if len(vals) > 1
                    else "—"
                )
            table.append(line + (spans if several else []))
        r.table(header, table)
    for path in figures:
        r.fig(path, captions.get(path, path.stem.replace("_", " ")))
    write_text_atomic(out / "sweep.md", render_markdown(r, out / "sweep.md"))
    write_text_atomic(out / "sweep.html", render_html(r))
    return figures


def _controllers(spec: SweepSpec) -> list[Any]:
    """The controller specs of the sweep's experiments (for the units of their gains), those
    that can be read."""
    from .config import find_experiment, load_config

    specs = []
    for experiment in spec.experiments:
        try:
            specs.append(load_config(find_experiment(experiment), []).controller.spec)
        except Exception:  # an experiment without a controller (ik), or unreadable now
            continue
    return specs


def _groups(rows: list[dict[str, Any]], spec: SweepSpec) -> dict[str, list[dict[str, Any]]]:
    """Rows grouped by experiment and grid point (the random samples of one group together)."""
    keys = (["experiment"] if len(spec.experiments) > 1 else []) + list(spec.grid)
    groups: dict[str, list[dict[str, Any]]] = {}
    for row in rows:
        label = ", ".join(f"{k.split('.')[-1]}={row.get(k)}" for k in keys) or "all points"
        groups.setdefault(label, []).append(row)
    return groups

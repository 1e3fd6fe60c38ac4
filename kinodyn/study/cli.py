"""kinodyn: kinematics, dynamics and control of robot arms, from the command line.

Run the reference study (damped least-squares IK, quintic joint trajectories, resolved-rate and
Cartesian impedance control) or your own experiments; each run writes a folder with its config,
trace, metrics and figures, and `kinodyn report` turns folders into a report.

examples:
  kinodyn list                                   what can be run
  kinodyn run all                                the whole study into runs/, with runs/report.html
  kinodyn run all --quick                        a first look at short durations (runs-quick/)
  kinodyn run impedance --set plant.joint_damping=0.0 --out runs/undamped
  kinodyn run all --robot ur5                    the study on a UR5 (runs-ur5/)
  kinodyn run --config my-experiment.toml        your own experiment file
  kinodyn replay runs/impedance --open           watch a run in 3D in the browser
  kinodyn compare runs runs-plant.engine=mujoco  two sets of runs side by side
  kinodyn bench control                          speed, as ratios to a peer in the same run

Bad input prints one line and exits with status 2, writing nothing; a run that stops midway
keeps its partial folder and exits with status 1 (130 on Ctrl-C, 143 on SIGTERM).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import time
from pathlib import Path
from typing import Any

from ..errors import KinodynError, OutputError, RunStoppedError
from .execution import execute, terminate_as_interrupt, terminated

EXIT_USAGE = 2


def _announce_compiled_loop(configs: list[Any]) -> None:
    """Say on the terminal, once per controller, what ``--compiled`` will do with it: compile
    the closed loop (a built-in's, when not cached), build it in this process (a user's law),
    or keep the default loop (a controller that declares no law)."""
    from ..loop.compiled import compile_note

    specs: dict[str, Any] = {}
    for cfg in configs:
        if "controller" in cfg.tables:
            spec = cfg.controller.spec
            specs.setdefault(spec.name, spec)
    for line in dict.fromkeys(filter(None, (compile_note(s) for s in specs.values()))):
        print(f"note: {line}", file=sys.stderr, flush=True)


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a whole number >= 1, received {text!r}"
        ) from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, received {value}")
    return value


def _parser() -> argparse.ArgumentParser:
    from .._version import __version__

    doc = (__doc__ or "").split("\n\n", 1)
    p = argparse.ArgumentParser(
        prog="kinodyn",
        description=doc[0],
        epilog=doc[1] if len(doc) > 1 else None,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--version", action="version", version=f"kinodyn {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    sub.add_parser("list", help="list the experiments")
    run = sub.add_parser("run", help="run experiments and store traces, metrics and figures")
    run.add_argument("names", nargs="*", metavar="NAME", help="experiment names, or 'all'")
    run.add_argument(
        "--out",
        default=None,
        help="folder of run folders (default: runs, or runs-ROBOT with --robot ROBOT)",
    )
    run.add_argument(
        "--robot",
        metavar="NAME|FILE",
        help="run on another arm: a shipped preset (ur5, xarm7; see `kinodyn list`) or a preset file",
    )
    run.add_argument(
        "--config",
        action="append",
        default=[],
        metavar="FILE",
        help="run the experiment described by this TOML file (repeatable)",
    )
    run.add_argument(
        "--set",
        action="append",
        default=[],
        dest="overrides",
        metavar="KEY=VALUE",
        help="override a config value, e.g. --set plant.joint_damping=0.2",
    )
    run.add_argument("--goals", metavar="FILE", help="goal positions from a CSV or JSON file")
    run.add_argument(
        "--video",
        action="store_true",
        help="also write video.mp4 of each tracking run (goals, paths, clock; ~57 ms a frame "
        "here: a 31 s run at 25 fps takes ~45 s more)",
    )
    run.add_argument(
        "--gui",
        action="store_true",
        help="watch tracking runs live in PyBullet's window, paced to real time (needs a "
        "display; xvfb-run gives a virtual one)",
    )
    run.add_argument(
        "--gui-speed",
        type=float,
        default=1.0,
        metavar="X",
        help="with --gui: simulated seconds per real second (default 1; 0.25 slow motion)",
    )
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.add_argument(
        "--no-figures",
        action="store_true",
        help="store data only (config, trace, metrics; the report without figures): "
        "`kinodyn plot RUN_DIR` and `kinodyn replay RUN_DIR` draw them later",
    )
    run.add_argument(
        "--compiled",
        action="store_true",
        help="run closed loops compiled where they can (built-in controllers on PyBullet or "
        "MuJoCo, no video or live view): several times faster, equal to the default loop to "
        "rounding rather than bit for bit",
    )
    run.add_argument(
        "--jobs",
        type=_positive_int,
        default=1,
        metavar="N",
        help="run experiments in N processes at once (default 1)",
    )
    run.add_argument("--no-report", action="store_true", help="with 'all': skip the report")
    run.add_argument(
        "--quick",
        action="store_true",
        help="a first look: every run at short durations (each kind's own quick settings; "
        "`kinodyn run all --quick` is ~30 s of CPU here), into runs-quick/; the report says "
        "it is the quick version, whose numbers are not the study's",
    )
    plot = sub.add_parser("plot", help="re-make the figures of a run folder")
    plot.add_argument("run_dir")
    rp = sub.add_parser(
        "replay",
        help="make (and open) a run folder's replay.html: the arm moving in 3D in a browser",
        description="Write RUN_DIR/replay.html (every tracking and ik run has one): the arm, "
        "the goals, the desired and actual hand paths, play / pause, a time scrubber and the "
        "speed. It works from file:// with no network.",
    )
    rp.add_argument("run_dir")
    rp.add_argument("--open", action="store_true", help="open it in the default browser")
    rep = sub.add_parser("report", help="rebuild report.md / report.html from stored runs")
    rep.add_argument("runs_dir", nargs="?", default="runs")
    rep.add_argument(
        "--compare",
        action="append",
        default=[],
        metavar="OTHER_RUNS",
        help="add a section comparing with another folder of runs (repeatable)",
    )
    rep.add_argument(
        "--embed",
        action="store_true",
        help="put the figures inside report.html (one file to send) instead of linking them",
    )
    sw = sub.add_parser(
        "sweep",
        help="experiments over a grid of values and/or random samples (a run folder per point)",
        description="Run experiments over a grid and/or random samples; each point is a run "
        "folder, and the sweep writes results.csv/.json/.npz, figures and sweep.html. Rerun "
        "into the same --out to resume. Backends: local processes (--jobs N) or Ray "
        "(--backend ray, a local Ray started on demand or --address of a cluster).",
    )
    sw.add_argument(
        "experiment", nargs="?", help="an experiment name (kinodyn list) or a TOML file"
    )
    sw.add_argument("--file", help="a sweep file (TOML), or a shipped sweep's name (kinodyn list)")
    sw.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="KEY=[V1,V2,...]",
        help="a parameter and its values (repeatable; every combination is a point)",
    )
    sw.add_argument("--samples", type=int, default=None, metavar="N",
                    help="random samples per grid point")  # fmt: skip
    sw.add_argument("--seed", type=int, default=None, help="seed of the random samples")
    sw.add_argument("--random-goals", type=int, default=None, metavar="K", dest="goals",
                    help="each sample follows its own sequence of K random reachable goals")  # fmt: skip
    sw.add_argument("--range", action="append", default=[], dest="ranges",
                    metavar="KEY=[LOW,HIGH]", help="a parameter drawn uniformly per sample")  # fmt: skip
    sw.add_argument("--metric", action="append", default=[], dest="metrics",
                    help="a metric the figures show (repeatable; default the hand error)")  # fmt: skip
    sw.add_argument("--set", action="append", default=[], dest="overrides", metavar="KEY=VALUE")
    sw.add_argument("--out", required=True, help="the sweep's folder (rerun into it to resume)")
    sw.add_argument("--jobs", type=_positive_int, default=None, metavar="N",
                    help="local worker processes, or the CPUs of a Ray started here")  # fmt: skip
    sw.add_argument("--backend", choices=["local", "ray"], default=None)
    sw.add_argument("--address", default=None, help="an existing Ray cluster ('auto', ray://...)")
    sw.add_argument("--robot", default=None, help="a robot preset name or file")
    sw.add_argument(
        "--point-figures",
        action="store_true",
        default=None,
        help="draw every point's figures and replay (a couple of seconds a point); by default "
        "points keep their data and kinodyn plot/replay draws any of them later",
    )
    sw.add_argument(
        "--compiled",
        action="store_true",
        default=None,
        help="run the points' closed loops compiled where they can (see kinodyn run --compiled)",
    )
    sw.add_argument("--quiet", action="store_true")
    cmp_ = sub.add_parser(
        "compare", help="two folders of runs side by side: every metric and a verdict per run"
    )
    cmp_.add_argument("runs_a")
    cmp_.add_argument("runs_b")
    cmp_.add_argument("--rtol", type=float, default=0.01, help="relative tolerance (default 0.01)")
    cmp_.add_argument("--json", action="store_true", help="print JSON instead of Markdown")
    bench = sub.add_parser("bench", help="benchmarks (speed as ratios to a peer in the same run)")
    bench.add_argument("what", choices=["model", "ik", "control", "fci", "sweep", "outputs"])
    bench.add_argument("--quick", action="store_true", help="fewer calls (for smoke tests)")
    bench.add_argument("--json", action="store_true", help="print JSON instead of a table")
    return p


def main(argv: list[str] | None = None) -> int:
    import signal

    for stream in (sys.stdout, sys.stderr):  # a path or a sign the terminal cannot show is
        with contextlib.suppress(AttributeError, ValueError):  # escaped, not a traceback
            stream.reconfigure(errors="backslashreplace")  # type: ignore[union-attr]
    args = _parser().parse_args(argv)
    previous = signal.getsignal(signal.SIGTERM)
    terminate_as_interrupt()
    try:
        return _dispatch(args)
    finally:
        from .execution import terminated

        with contextlib.suppress(ValueError):
            # asked to stop by SIGTERM: this process is on its way out, and a second SIGTERM
            # (a Ray whose raylet was stopped too sends one) must not turn exit 143 into a
            # kill; otherwise the caller's handler again
            signal.signal(signal.SIGTERM, signal.SIG_IGN if terminated() else previous)


def _dispatch(args: argparse.Namespace) -> int:
    try:
        commands = {
            "list": _list,
            "run": _run,
            "plot": _plot,
            "replay": _replay,
            "report": _report,
            "compare": _compare,
            "sweep": _sweep,
            "bench": _bench,
        }
        return commands[args.command](args)
    except RunStoppedError as exc:
        print(f"kinodyn: {exc}", file=sys.stderr)
        return _interrupted_status() if exc.interrupted else 1
    except OutputError as exc:  # the runs ran and their data are stored
        print(f"kinodyn: error: {exc}", file=sys.stderr)
        return 1
    except KinodynError as exc:
        print(f"kinodyn: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("kinodyn: interrupted; nothing unfinished was committed", file=sys.stderr)
        return _interrupted_status()
    except BrokenPipeError:  # `kinodyn list | head`: the reader left; leave quietly
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except OSError as exc:  # a full disk, a folder made read-only midway: nothing half-written
        where = f" ({exc.filename})" if exc.filename else ""
        print(f"kinodyn: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return 1


def default_out(robot: str | None, overrides: list[str]) -> str:
    """The output folder of a run given no ``--out``: ``runs`` for the plain study, else
    ``runs-`` and the robot and overrides (``runs-ur5``, ``runs-plant.model=franka``), so
    that a variant never replaces the default run folders."""
    import hashlib
    import re

    parts = ([Path(str(robot)).stem] if robot else []) + [o.replace(" ", "") for o in overrides]
    if not parts:
        return "runs"
    slug = re.sub(r"[^A-Za-z0-9._=+-]", "_", "+".join(parts))
    if len(slug) > 80:
        slug = slug[:60] + "-" + hashlib.sha1(slug.encode()).hexdigest()[:8]
    return f"runs-{slug}"


def _interrupted_status() -> int:
    """130 after Ctrl-C (128 + SIGINT), 143 after SIGTERM (128 + SIGTERM)."""
    return 143 if terminated() else 130


def _list(args: argparse.Namespace) -> int:
    from ..control import CONTROLLERS
    from ..plants import PLANTS
    from .config import EXPERIMENTS_DIR, experiment_names, load_config
    from .experiments import KINDS
    from .presets import load_preset, preset_names
    from .sweep import describe, find_sweep, sweep_names

    sections = [
        ("experiments (kinodyn run NAME)",
         [(n, load_config(EXPERIMENTS_DIR / f"{n}.toml").description) for n in experiment_names()]),
        ("experiment kinds (kind = ...)", [(n, KINDS.get(n).description) for n in KINDS.names()]),
        ("controllers ([controller] type = ...)",
         [(n, f"follows the {CONTROLLERS.get(n).reference} reference; "
              f"{CONTROLLERS.get(n).description}") for n in CONTROLLERS.names()]),
        ("plant engines (--set plant.engine=NAME)",
         [(n, PLANTS.get(n).description) for n in PLANTS.names()]),
        ("robots (kinodyn run ... --robot NAME)",
         [(n, load_preset(n).description) for n in preset_names()]),
        ("sweeps (kinodyn sweep --file NAME --out DIR)",
         [(n, describe(find_sweep(n))) for n in sweep_names()]),
    ]  # fmt: skip
    for title, rows in sections:
        print(f"{title}:")
        _print_rows(rows)
    return 0


def _print_rows(rows: list[tuple[str, str]]) -> None:
    """Names in a column as wide as the longest, descriptions wrapped whole to the terminal
    (never cut) under their own column."""
    import shutil
    import textwrap

    width = max((len(name) for name, _ in rows), default=0)
    columns = max(60, shutil.get_terminal_size((100, 24)).columns)
    indent = " " * (width + 3)
    for name, text in rows:
        lines = textwrap.wrap(text, width=max(30, columns - len(indent))) or [""]
        print(f"  {name:<{width}} {lines[0]}")
        for line in lines[1:]:
            print(indent + line)


def _run(args: argparse.Namespace) -> int:
    from ..errors import ConfigError
    from .config import experiment_names, find_experiment, load_config
    from .experiments import KINDS, RunOptions

    names = list(args.names)
    if not names and not args.config:
        raise ConfigError("name an experiment to run (see `kinodyn list`), or 'all'")
    run_all = names == ["all"]
    if run_all:
        names = experiment_names()
    elif "all" in names:
        raise ConfigError("'all' cannot be combined with other experiment names")
    # Load and check every config before running anything: a typo fails fast, nothing is written.
    notices: list[str] = []
    paths = [find_experiment(n) for n in names] + [Path(c) for c in args.config]
    several = len(paths) > 1  # then a --set applies to the experiments that read its key
    configs: list[Any] = []
    skipped: dict[str, list[str]] = {}
    for path in paths:
        missed: list[str] = []
        configs.append(
            load_config(
                path,
                args.overrides,
                robot=args.robot,
                notices=notices,
                skip_foreign=several,
                skipped=missed,
            )
        )
        for item in missed:
            skipped.setdefault(item, []).append(configs[-1].name)
    if args.quick:  # each kind's declared quick settings, before the user's own --set
        for i, (path, cfg) in enumerate(zip(paths, configs, strict=True)):
            quick = list(KINDS.get(cfg.kind).quick)
            if quick:
                configs[i] = load_config(
                    path, quick + list(args.overrides), robot=args.robot, skip_foreign=several
                )
    for item, where in skipped.items():
        if len(where) == len(paths):
            raise ConfigError(f"--set {item}: none of the experiments reads this key")
        notices.append(f"--set {item} does not apply to {', '.join(where)}")
    if not args.quiet:
        for line in dict.fromkeys(notices):
            print(f"note: {line}", file=sys.stderr)
        from ..ik.kernels import kernels_cached

        if not kernels_cached():
            print(
                "note: compiling the IK kernels (first use after an install: ~20 s of CPU, "
                "cached for the next runs) ...",
                file=sys.stderr,
                flush=True,
            )
        if args.compiled:
            _announce_compiled_loop(configs)
    seen: dict[str, str] = {}
    for cfg in configs:
        if cfg.name in seen:
            raise ConfigError(
                f"two experiments are named {cfg.name!r} ({seen[cfg.name]} and {cfg.source}); "
                "their run folders would overwrite each other: give one another `name`"
            )
        seen[cfg.name] = cfg.source
    if args.goals:
        from .goals import load_goals

        load_goals(Path(args.goals))  # a bad goals file fails before anything runs
    if args.gui and args.jobs > 1:
        raise ConfigError("--gui shows one window: run with --jobs 1")
    if args.gui and sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
        raise ConfigError(
            "--gui needs a display and DISPLAY is not set: run on a desktop or under a virtual "
            "display (xvfb-run kinodyn run ... --gui); kinodyn replay RUN_DIR shows any run "
            "afterwards in a browser"
        )
    if not args.gui_speed > 0:
        raise ConfigError(f"--gui-speed: expected a number > 0, received {args.gui_speed}")
    opts = RunOptions(
        progress=not args.quiet,
        video=args.video,
        goals_file=args.goals,
        gui=args.gui,
        gui_speed=args.gui_speed,
        figures=not args.no_figures,
        compiled=args.compiled,
    )
    from .experiments import check_experiment
    from .rundir import check_output_dir

    if args.out is None:
        args.out = default_out(args.robot, (["quick"] if args.quick else []) + args.overrides)
        if args.out != "runs" and not args.quiet:
            print(
                f"note: with --robot or --set and no --out, the runs go to {args.out}/ "
                "(runs/ keeps the plain study)",
                file=sys.stderr,
            )
    check_output_dir(args.out, create=False)  # before any check: a file as --out fails fast
    import warnings

    from ..errors import NotApplicableError, PlanWarning

    kept = []
    for cfg in configs:  # robot, goals, reachability, size: all before the first run
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", PlanWarning)
                check_experiment(cfg, opts)
            for w in caught:  # a plan beyond the arm's limits: said before anything runs
                if issubclass(w.category, PlanWarning):
                    if not args.quiet:  # (metrics.json's plan has it either way)
                        print(f"note: {w.message}", file=sys.stderr)
                else:
                    warnings.showwarning(w.message, w.category, w.filename, w.lineno)
            kept.append(cfg)
        except NotApplicableError as exc:
            if not run_all:
                raise
            print(f"note: skipped: {exc}", file=sys.stderr)
        except KinodynError as exc:
            if str(exc).startswith(f"{cfg.name}:"):
                raise
            raise ConfigError(f"{cfg.name}: {exc}") from None
    configs = kept
    out = check_output_dir(args.out)  # now made
    start, cpu_start = time.perf_counter(), time.process_time()
    stopped: list[RunStoppedError] = []
    usage: dict[str, float] = {}
    # closed on the way out, so that an interruption stops the workers at once (a suspended
    # generator's cleanup would otherwise wait for the garbage collector)
    width = max((len(c.name) for c in configs), default=0)  # one column, however long a name
    with contextlib.closing(execute(configs, out, opts, args.jobs, args.quiet, usage)) as runs:
        for cfg, outcome, seconds in runs:
            if isinstance(outcome, RunStoppedError):  # its partial folder is kept; others run
                if outcome.interrupted or len(configs) == 1:
                    raise outcome
                print(f"kinodyn: {outcome}; going on with the others", file=sys.stderr)
                stopped.append(outcome)
                continue
            kind = KINDS.get(cfg.kind)
            mark = "⚠ " if kind.flags(outcome) else ""  # its numbers are not a result
            print(f"{cfg.name:<{width}} {mark}{kind.headline(outcome)}  ({seconds:.1f} s) -> "
                  f"{out / cfg.name}")  # fmt: skip
    if run_all and not args.no_report:
        from .report import write_report

        md, html = write_report(out)
        print(f"report: {md} and {html}")
    print(f"done in {time.perf_counter() - start:.1f} s{_cpu_note(cpu_start, usage)}")
    if stopped:
        folders = ", ".join(e.folder for e in stopped)
        print(
            f"kinodyn: {len(stopped)} run(s) stopped midway, partial results in {folders}",
            file=sys.stderr,
        )
        return 1
    return 0


def _plot(args: argparse.Namespace) -> int:
    from .experiments import replot

    for path in replot(args.run_dir):
        print(path)
    return 0


def _replay(args: argparse.Namespace) -> int:
    from .replay import write_replay

    path = write_replay(Path(args.run_dir))
    print(path)
    if args.open:
        import webbrowser

        if not webbrowser.open(path.resolve().as_uri()):
            print("kinodyn: no browser to open it here; open the file above", file=sys.stderr)
    return 0


def _report(args: argparse.Namespace) -> int:
    from .report import write_report

    others = [(o, f"Compared with {o}") for o in args.compare]
    md, html = write_report(Path(args.runs_dir), others, embed=args.embed)
    print(md)
    print(html)
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from .sweep import SweepSpec, parse_grid, parse_ranges, run_sweep

    cli = dict(
        samples=args.samples,
        seed=args.seed,
        goals=args.goals,
        jobs=args.jobs,
        backend=args.backend,
        address=args.address,
        point_figures=args.point_figures,
        compiled=args.compiled,
    )
    if args.grid:
        cli["grid"] = parse_grid(args.grid)
    if args.ranges:
        cli["ranges"] = parse_ranges(args.ranges)
    if args.metrics:
        cli["metrics"] = tuple(args.metrics)
    if args.overrides:
        cli["overrides"] = tuple(args.overrides)
    if args.file:
        if args.experiment:
            raise KinodynError("give an experiment or --file, not both")
        from .sweep import find_sweep

        spec = SweepSpec.from_file(find_sweep(args.file), **cli)
    else:
        if not args.experiment:
            raise KinodynError("kinodyn sweep: name an experiment, or give --file SWEEP.toml")
        spec = SweepSpec((args.experiment,), **{k: v for k, v in cli.items() if v is not None})
    if spec.compiled and not args.quiet:
        from .config import find_experiment, load_config

        try:  # what the sweep's experiments run with --compiled (run_sweep checks them itself)
            bases = [load_config(find_experiment(n), robot=args.robot) for n in spec.experiments]
        except KinodynError:
            bases = []
        _announce_compiled_loop(bases)
    result = run_sweep(spec, Path(args.out), quiet=args.quiet, robot=args.robot)
    print(
        f"sweep: {result['points']} points ({result['ran']} run, {result['skipped']} resumed, "
        f"{result['failed']} failed) -> {result['table']}"
    )
    return 1 if result["failed"] else 0


def _compare(args: argparse.Namespace) -> int:
    from .compare import compare, markdown
    from .rundir import dumps_json

    if not args.rtol >= 0:
        raise KinodynError(f"--rtol: expected >= 0, received {args.rtol}")
    result = compare(Path(args.runs_a), Path(args.runs_b), rtol=args.rtol)
    if args.json:
        print(dumps_json(result))
    else:
        print(markdown(result, f"{args.runs_a} vs {args.runs_b}"))
    return 0


def _cpu_note(cpu_start: float, usage: dict[str, float]) -> str:
    """Where a serial run's CPU went, when its figures were drawn beside it: "" otherwise."""
    drawing = usage.get("drawing_cpu_s")
    if drawing is None:
        return ""
    total = time.process_time() - cpu_start + drawing
    share = 100.0 * drawing / total if total > 0 else 0.0
    return (
        f"; {total:.1f} s of CPU, {drawing:.1f} s of it ({share:.0f} %) drawing the figures and "
        "replay pages beside the runs"
    )


def _bench(args: argparse.Namespace) -> int:
    from . import bench
    from .rundir import dumps_json

    if not args.json:
        print(f"kinodyn bench {args.what}: measuring ...", file=sys.stderr, flush=True)
    result = bench.run(args.what, quick=args.quick)
    if args.json:
        print(dumps_json(result))
    else:
        print(bench.table(result))
        line = bench.summary(args.what, result)
        if line:
            print(line)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

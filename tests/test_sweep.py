"""Grid sweeps: a run folder per point, a table read from them, resume, failures recorded."""

from __future__ import annotations

import contextlib
import csv
import json

import pytest

from kinodyn.study.cli import main

pytestmark = pytest.mark.slow  # sweeps on both backends (a local Ray)

SHORT = ["--set", "trajectory.segment_duration=0.2", "--set", "trajectory.hold=0.0", "--quiet"]


def test_a_grid_sweep_writes_points_a_table_and_resumes(tmp_path, capsys):
    out = tmp_path / "sweep"
    args = ["sweep", "impedance", "--grid", "controller.stiffness=[300.0, 850.0]"]
    args += ["--grid", "plant.joint_damping=[0.0]", "--out", str(out), *SHORT]
    assert main(args) == 0
    assert "2 points (2 run, 0 resumed, 0 failed)" in capsys.readouterr().out
    with open(out / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [(float(r["controller.stiffness"]), float(r["plant.joint_damping"])) for r in rows] == [
        (300.0, 0.0), (850.0, 0.0)
    ]  # fmt: skip
    for row in rows:  # the table's numbers are the points' own metrics
        folder = out / row["point"]
        metrics = json.loads((folder / "metrics.json").read_text())
        config = json.loads((folder / "config.json").read_text())
        assert float(row["ee_error_rms_m"]) == pytest.approx(metrics["ee_error_rms_m"], rel=1e-12)
        assert config["controller"]["stiffness"] == float(row["controller.stiffness"])
        assert row["state"] == "complete"
    assert main(args) == 0  # resume: nothing to run again
    assert "2 points (0 run, 2 resumed, 0 failed)" in capsys.readouterr().out
    first = out / rows[0]["point"] / "metrics.json"  # red team 33.10: a metrics.json that is
    first.write_text("[1, 2, 3]")  # a JSON list is not a finished point: run it again
    assert main(args) == 0
    assert "2 points (1 run, 1 resumed, 0 failed)" in capsys.readouterr().out
    assert json.loads(first.read_text())["complete"] is True
    (first.parent / "trace.npz").unlink()  # red team 33.15: complete metrics, trace gone
    assert main([*args[:-1], "--metric", "ee_eror_rms_m"]) == 0  # (and a misspelt metric)
    captured = capsys.readouterr()
    assert "2 points (1 run, 1 resumed, 0 failed)" in captured.out
    assert (first.parent / "trace.npz").is_file()
    assert "note: --metric ee_eror_rms_m: no point has such a number; known: " in captured.err
    assert "Not shown: `ee_eror_rms_m`" in (out / "sweep.md").read_text()
    assert main(["report", str(out)]) == 0  # the points are ordinary run folders
    point = out / rows[0]["point"]  # data only by default; figures drawn on demand
    assert not (point / "figures").exists() and not (point / "replay.html").exists()
    assert main(["plot", str(point)]) == 0 and (point / "figures" / "errors.png").is_file()


def test_a_failing_point_is_recorded_and_the_others_go_on(tmp_path, capsys, monkeypatch):
    import numpy as np

    from kinodyn.control.impedance import ImpedanceController

    original = ImpedanceController.torque

    def breaks_when_soft(self, state, reference):
        tau = original(self, state, reference)
        soft = self.packed.P[0, 0] < 400.0
        return tau * np.nan if soft and state.t > 0.05 else tau

    monkeypatch.setattr(ImpedanceController, "torque", breaks_when_soft)
    out = tmp_path / "sweep"
    args = ["sweep", "impedance", "--grid", "controller.stiffness=[300.0, 850.0]"]
    assert main([*args, "--out", str(out), *SHORT]) == 1
    assert "2 points (2 run, 0 resumed, 1 failed)" in capsys.readouterr().out
    rows = json.loads((out / "results.json").read_text())["points"]
    assert [r["state"] for r in rows] == ["incomplete", "complete"]


def test_bad_grids_are_one_line(tmp_path, capsys):
    for grid, message in (
        ("controller.stiffness=300", "expected a non-empty TOML list"),
        ("controller.stiffness=[]", "expected a non-empty TOML list"),
        ("controller.stiffnes=[1.0]", "unknown key 'stiffnes'"),
    ):
        status = main(
            ["sweep", "impedance", "--grid", grid, "--out", str(tmp_path / "s"), "--quiet"]
        )
        assert status == 2 and message in capsys.readouterr().err


def test_the_grid_is_every_combination():
    from kinodyn.study.sweep import parse_grid, points

    grid = parse_grid(["a.x=[1, 2]", "b.y=[0.1, 0.2, 0.3]"])
    got = points(grid)
    assert len(got) == 6 and got[0] == {"a.x": 1, "b.y": 0.1} and got[-1] == {"a.x": 2, "b.y": 0.3}
    assert len({tuple(p.values()) for p in got}) == 6


# ---------------------------------------------------------------------- random samples, files
def test_random_samples_are_reproducible_reachable_and_shared_by_every_experiment(tmp_path):
    """Sample s gets the same goal sequence and ranged values in every experiment and run of
    the sweep (seeded by (seed, s)); the goals are reachable: IK from the ready pose finds them."""
    import numpy as np

    from kinodyn import RobotModel
    from kinodyn.ik.solver import IKSolver
    from kinodyn.study.goals import load_goals
    from kinodyn.study.sweep import SweepSpec, sweep_points

    spec = SweepSpec(("impedance", "resolved-rate"), samples=3, seed=7, goals=4,
                     ranges={"plant.joint_damping": (0.05, 0.2)})  # fmt: skip
    a = sweep_points(spec, tmp_path / "a", None)
    b = sweep_points(spec, tmp_path / "b", None)
    assert [p.params for p in a] == [p.params for p in b]  # reproducible
    assert (
        len(a) == 6
        and [p.params["experiment"] for p in a] == ["impedance"] * 3 + ["resolved-rate"] * 3
    )
    for s in range(3):  # both experiments see sample s alike
        imp, rr = a[s], a[3 + s]
        assert imp.params["plant.joint_damping"] == rr.params["plant.joint_damping"]
        assert imp.config.goals.file == rr.config.goals.file
        assert imp.config.plant.joint_damping == imp.params["plant.joint_damping"]
    samples = {p.params["plant.joint_damping"] for p in a}
    assert len(samples) == 3 and all(0.05 <= v <= 0.2 for v in samples)
    robot = RobotModel()
    solver = IKSolver(robot)
    for s in range(3):
        goals = np.array(load_goals(tmp_path / "a" / "goals" / f"sample{s:04d}-position.csv"))
        assert goals.shape == (4, 3)
        assert solver.solve_batch(goals, parallel=False).converged.all()
    other = sweep_points(
        SweepSpec(("impedance",), samples=3, seed=8, goals=4), tmp_path / "c", None
    )
    assert other[0].config.goals.file != a[0].config.goals.file or not np.allclose(
        load_goals(tmp_path / "c" / "goals" / "sample0000-position.csv"),
        load_goals(tmp_path / "a" / "goals" / "sample0000-position.csv"),
    )  # another seed, other goals


def test_a_sweep_file_is_the_command_line_and_draws_its_figures(tmp_path, capsys):
    """A sweep file with a grid and samples gives the same points as the flags; the sweep writes
    the typed table, a line figure, a distribution and its page."""
    import numpy as np

    file = tmp_path / "study.toml"
    file.write_text(
        'experiment = "impedance"\n'
        'set = ["trajectory.segment_duration=0.2", "trajectory.hold=0.0"]\n'
        '[grid]\n"controller.stiffness" = [300.0, 850.0]\n'
        "[random]\nsamples = 2\nseed = 3\n"
        '[random.ranges]\n"controller.damping" = [5.0, 15.0]\n'
    )
    out = tmp_path / "from-file"
    assert main(["sweep", "--file", str(file), "--out", str(out), "--quiet"]) == 0
    from kinodyn.study.sweep import SweepSpec, parse_grid, parse_ranges, sweep_points

    capsys.readouterr()
    flags = SweepSpec(("impedance",), grid=parse_grid(["controller.stiffness=[300.0, 850.0]"]),
                      samples=2, seed=3, ranges=parse_ranges(["controller.damping=[5.0, 15.0]"]),
                      overrides=("trajectory.segment_duration=0.2", "trajectory.hold=0.0"))  # fmt: skip
    by_flags = sweep_points(flags, tmp_path / "flags")
    a = json.loads((out / "results.json").read_text())["points"]
    assert [r["point"] for r in a] == [p.name for p in by_flags] and len(a) == 4
    for row, point in zip(a, by_flags):  # the same configurations, so the same runs
        saved = json.loads((out / row["point"] / "config.json").read_text())
        assert saved == json.loads(json.dumps(point.config.to_dict()))
    cols = np.load(out / "results.npz")
    assert cols["controller.stiffness"].dtype == np.float64 and cols["state"].dtype.kind == "U"
    np.testing.assert_array_equal(cols["ee_error_rms_m"], [r["ee_error_rms_m"] for r in a])
    figures = {p.name for p in (out / "figures").iterdir()}
    assert figures == {
        "ee_error_rms_m_vs_controller_stiffness.png",
        "distribution_ee_error_rms_m.png",
    }
    page = (out / "sweep.md").read_text()
    assert "4 points: 4 complete" in page and "stiffness=300.0" in page
    page = (out / "sweep.html").read_text()  # the figures linked from figures/
    assert "src='figures/ee_error_rms_m_vs_controller_stiffness.png'" in page


def test_two_grid_keys_draw_a_heatmap_and_bad_sweep_files_are_one_line(tmp_path, capsys):
    out = tmp_path / "two"
    args = ["sweep", "impedance", "--grid", "controller.stiffness=[300.0, 850.0]",
            "--grid", "controller.damping=[5.0, 10.0]", "--out", str(out), *SHORT]  # fmt: skip
    assert main(args) == 0
    assert [p.name for p in (out / "figures").iterdir()] == [
        "heatmap_ee_error_rms_m_controller_stiffness_controller_damping.png"
    ]
    bad = tmp_path / "bad.toml"
    for text, message in (
        (
            'experiment = "impedance"\nsamples = 3\n',
            "bad.toml: unknown key 'samples'; valid keys: address",
        ),
        (
            'experiment = "impedance"\n[random]\nsample = 3\n',
            "bad.toml: random: unknown key 'sample'; valid keys: goals, ranges, samples, seed",
        ),
        ('experiment = "impedance"\nmetrics = 5\n', "metrics: expected list of str, received 5"),
        (
            'experiment = "impedance"\nmetrics = "abc"\n',
            "metrics: expected list of str, received 'abc'",
        ),
        (
            'experiment = "impedance"\n[random]\nsamples = 2\n[random.ranges]\n"a.b" = [2, 1]\n',
            "expected [low, high]",
        ),  # fmt: skip
        ('experiment = "impedance"\n', "needs something to vary"),
        (
            'experiment = "impedance"\ncompiled = "yes"\n[grid]\n"controller.damping" = [5.0]\n',
            "bad.toml: compiled: expected bool, received 'yes'",
        ),  # fmt: skip
    ):
        bad.write_text(text)
        assert main(["sweep", "--file", str(bad), "--out", str(tmp_path / "x")]) == 2
        assert message in capsys.readouterr().err
    assert main(["sweep", "--file", "no-such-study", "--out", str(tmp_path / "x")]) == 2
    assert "shipped: impedance-stiffness-damping" in capsys.readouterr().err


def test_a_compiled_sweep_runs_its_points_compiled_and_matches_the_python_one(tmp_path, capsys):
    from kinodyn.loop.trace import load_trace

    tables = {}
    for name, flags in (("fast", ["--compiled"]), ("slow", [])):
        out = tmp_path / name
        args = ["sweep", "impedance", "--grid", "controller.stiffness=[300.0, 850.0]"]
        assert main([*args, "--out", str(out), *SHORT, *flags]) == 0
        with open(out / "results.csv") as fh:
            tables[name] = list(csv.DictReader(fh))
        loops = {load_trace(out / r["point"]).meta["loop"] for r in tables[name]}
        assert loops == {"compiled" if flags else "python"}
    for fast, slow in zip(tables["fast"], tables["slow"]):
        assert float(fast["ee_error_rms_m"]) == pytest.approx(
            float(slow["ee_error_rms_m"]), rel=1e-6
        )


def test_the_shipped_sweeps_load():
    from kinodyn.study.sweep import SweepSpec, find_sweep, sweep_names

    names = sweep_names()
    assert {"impedance-stiffness-damping", "joint-damping", "tracking-monte-carlo"} <= set(names)
    for name in names:
        spec = SweepSpec.from_file(find_sweep(name))
        assert spec.experiments
    mc = SweepSpec.from_file(find_sweep("tracking-monte-carlo"))
    assert mc.samples >= 200 and mc.goals > 0 and len(mc.experiments) >= 3


# ---------------------------------------------------------------------- the Ray backend
def test_the_ray_backend_gives_the_local_table(tmp_path, capsys):
    """A small grid on a local Ray started here with 2 CPUs: the same points and numbers as
    the local processes, bit for bit."""
    pytest.importorskip("ray")
    args = ["sweep", "impedance", "--grid", "controller.stiffness=[300.0, 850.0]", *SHORT]
    assert main([*args, "--out", str(tmp_path / "local")]) == 0  # in this process
    assert main([*args, "--out", str(tmp_path / "ray"), "--backend", "ray", "--jobs", "2"]) == 0
    capsys.readouterr()
    local = json.loads((tmp_path / "local" / "results.json").read_text())["points"]
    ray_ = json.loads((tmp_path / "ray" / "results.json").read_text())["points"]
    assert len(local) == 2 and local == ray_
    for row in ray_:
        assert row["state"] == "complete"


def test_case_2_random_goals_replace_inline_goal_positions(tmp_path, capsys):
    """Red team case 2: with inline ``goals.positions`` (the experiment's or a --set), every
    sample ran the same goal while sweep.md said each had its own random sequence. Now the
    sampled goals replace the inline ones, and each point's config.json says so."""
    from kinodyn.loop.trace import load_trace

    out = tmp_path / "sweep"
    assert main(["sweep", "joint-space", "--set", "goals.positions=[[0.45, 0.15, 0.45]]",
                 "--random-goals", "2", "--samples", "2", "--set", "trajectory.segment_duration=0.2",
                 "--set", "trajectory.hold=0.0", "--out", str(out), "--quiet"]) == 0  # fmt: skip
    points = sorted(p for p in out.iterdir() if p.name.startswith("p"))
    assert len(points) == 2
    goals = []
    for p in points:
        config = json.loads((p / "config.json").read_text())
        assert config["goals"]["positions"] == [] and "goals" in config["goals"]["file"]
        goals.append(load_trace(p).meta["goals"])
    assert goals[0] != goals[1] and [0.45, 0.15, 0.45] not in goals[0] + goals[1]


def test_case_3_a_second_sweep_into_a_folder_being_swept_is_refused(tmp_path, capsys):
    """Red team case 3: two sweeps into one folder at once both exited 0 and the folder kept
    only the later one's points. The folder is locked while a sweep writes into it: a second
    one is refused with one line (exit 2), naming the first one's process; once the first
    is done, the folder is free again."""
    import os
    import subprocess
    import sys
    import time

    out = tmp_path / "sweep"
    out.mkdir()
    holder = subprocess.Popen(  # another process holding the lock, as a running sweep does
        [sys.executable, "-c", "import sys, time; from pathlib import Path; "
         "from kinodyn.study.rundir import sweep_lock\n"
         "with sweep_lock(Path(sys.argv[1])):\n    print('held', flush=True); time.sleep(60)",
         str(out)], stdout=subprocess.PIPE, text=True)  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "held"
        args = ["sweep", "joint-space", "--grid", "plant.joint_damping=[0.1]", *SHORT,
                "--out", str(out)]  # fmt: skip
        assert main(args) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and f"another sweep (process {holder.pid})" in err[0], err
        assert not [p for p in out.iterdir() if p.name.startswith("p")]  # it wrote no point
    finally:
        holder.kill()
        holder.wait()
    time.sleep(0.1)
    assert main(args) == 0 and (out / "results.csv").is_file()  # free again: it runs
    assert os.path.getsize(out / ".sweep.lock") < 32


def test_case_6_ctrl_c_during_a_local_sweep_starts_no_queued_point(tmp_path):
    """Red team case 6: after Ctrl-C a local sweep let its queued points start and finish,
    then said nothing unfinished was committed. Now the workers take nothing new: of 8 short
    points interrupted after the first, at most the two in flight get a folder."""
    import csv
    import os
    import signal
    import subprocess
    import sys
    from pathlib import Path

    exe = Path(sys.executable).parent / "kinodyn"
    out = tmp_path / "sweep"
    stiffness = ",".join(f"{300.0 + 100 * i}" for i in range(8))
    proc = subprocess.Popen([str(exe), "sweep", "impedance", "--grid",
                             f"controller.stiffness=[{stiffness}]", "--set",
                             "trajectory.segment_duration=0.3", "--set", "trajectory.hold=0.0",
                             "--out", str(out), "--jobs", "2"], stderr=subprocess.PIPE,
                            text=True, start_new_session=True)  # fmt: skip
    seen = ""
    while "1/8 done" not in seen:  # the event: the first point is done
        line = proc.stderr.readline()
        assert line, seen
        seen += line
    os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal does
    err = proc.communicate(timeout=120)[1]
    assert proc.returncode == 130, err
    assert "Traceback" not in err, err
    states = [row["state"] for row in csv.DictReader((out / "results.csv").open())]
    assert len(states) == 8 and states.count("missing") >= 5, states


def test_case_7_a_large_grid_says_how_far_its_set_up_is(tmp_path, monkeypatch):
    """Red team case 7: a large grid printed nothing while every point was set up (~50 ms a
    point; 10⁴ points silent for minutes). The set-up reports its progress every 2 s."""
    import itertools
    from pathlib import Path

    from kinodyn.study import sweep as sweep_module
    from kinodyn.study.sweep import SweepSpec, sweep_points

    clock = itertools.count(0.0, 1.5)  # each reading 1.5 s later: a slow machine
    monkeypatch.setattr(sweep_module.time, "perf_counter", lambda: next(clock))
    heard: list[str] = []
    spec = SweepSpec(
        ("impedance",), grid={"controller.stiffness": tuple(300.0 + i for i in range(6))}
    )
    points = sweep_points(spec, Path(tmp_path), say=heard.append)
    assert len(points) == 6
    assert heard and all("setting up the points" in m and "of 6" in m for m in heard), heard


def _committed(out):
    """The sweep's point folders in place (not hidden) and their metrics.json bytes."""
    return {
        p.name: (p / "metrics.json").read_bytes()
        for p in out.glob("p*")
        if p.is_dir() and (p / "metrics.json").is_file()
    }


@pytest.mark.parametrize("backend", ["local", "ray"])
def test_case_5_a_sweep_killed_at_seeded_moments_loses_no_committed_point(tmp_path, backend):
    """Red team 33.5: a complete point went missing after a SIGTERM to the sweep's process
    group (once in six tries). A run folder now holds Ctrl-C and SIGTERM while its data are
    written and committed, so at every moment tried (the first point's commit, and seeded
    delays): every point in place before the kill is still there, byte for byte; nothing
    half-written is left; rerunning the command resumes and finishes every point."""
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    import numpy as np

    if backend == "ray":
        pytest.importorskip("ray")
    exe = Path(sys.executable).parent / "kinodyn"
    rng = np.random.default_rng(5)
    delays = [None, *rng.uniform(0.0, 3.0, 2 if backend == "local" else 1)]
    for k, delay in enumerate(delays):  # None: kill as the first point's folder appears
        out = tmp_path / f"try{k}"
        argv = [str(exe), "sweep", "impedance", "--grid",
                "controller.stiffness=[300.0,400.0,500.0,600.0,700.0,800.0]", "--set",
                "trajectory.segment_duration=0.2", "--set", "trajectory.hold=0.0",
                "--out", str(out), "--jobs", "2", "--backend", backend, "--quiet"]  # fmt: skip
        proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                start_new_session=True)  # fmt: skip
        end = time.monotonic() + 240  # a guard against a hang, not a bound
        while not _committed(out) and proc.poll() is None:  # the first point is in place
            assert time.monotonic() < end, "no point was ever committed"
            time.sleep(0.01)
        if delay:
            time.sleep(delay)
        before = _committed(out)
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGTERM)
        said, err = proc.communicate(timeout=240)
        finished = "6 points (6 run" in said  # the sweep had ended: 0, or the SIGTERM's own
        # (a SIGTERM to the group stops the local Ray's raylet too, and Ray then ends its
        # driver itself, by SIGTERM: the points are what must not suffer)
        ends = (143, -15) if backend == "ray" else (143,)
        assert proc.returncode in ends or finished, err[-2000:]  # or exit as it was exiting
        after = _committed(out)
        lost = {name for name in before if after.get(name) != before[name]}
        assert not lost, f"try {k} (delay {delay}): {sorted(lost)} lost or rewritten\n{err[-1500:]}"
        assert not [p.name for p in out.glob(".p*")], f"half-written folders left: {err[-800:]}"
        resumed = subprocess.run(argv, capture_output=True, text=True, timeout=300)
        assert resumed.returncode == 0, resumed.stderr[-2000:]
        rows = json.loads((out / "results.json").read_text())["points"]
        assert [r["state"] for r in rows] == ["complete"] * 6


def test_flagged_points_are_marked_and_left_out_of_the_best(tmp_path):
    """Red team 34.5: a sweep's points that are not results (here: segments far too short) are
    flagged in its table, counted and listed on its page, and no flagged point is called best."""
    import csv

    out = tmp_path / "sweep"
    args = ["sweep", "impedance", "--grid", "controller.stiffness=[300.0,850.0]", "--out", str(out),
            "--set", "trajectory.segment_duration=0.3", "--set", "trajectory.hold=0.0", "--quiet"]  # fmt: skip
    assert main(args) == 0
    rows = list(csv.DictReader((out / "results.csv").open()))
    assert all(r["flags"] for r in rows), rows  # every point: no goal reached, on its stops...
    page = (out / "sweep.md").read_text()
    assert "2 flagged ⚠" in page and "No unflagged complete point" in page
    assert all(r["point"] in page for r in rows)
    good = tmp_path / "good"
    assert main([*args[:4], "--out", str(good), "--quiet"]) == 0  # the experiment's durations
    rows = list(csv.DictReader((good / "results.csv").open()))
    assert not any(r["flags"] for r in rows)
    best = min(rows, key=lambda r: float(r["ee_error_rms_m"]))["point"]
    assert f"among the unflagged complete points: `{best}`" in (good / "sweep.md").read_text()


def test_bad_sweep_input_leaves_no_empty_output_folder(tmp_path, capsys):
    """Red team 33.15: a bad key or robot created an empty --out folder; an existing one
    is left as it was."""
    new = tmp_path / "new"
    assert main(["sweep", "impedance", "--grid", "nope.key=[1]", "--out", str(new)]) == 2
    assert main(["sweep", "impedance", "--grid", "controller.stiffness=[1.0]", "--robot", "nope",
                 "--out", str(new)]) == 2  # fmt: skip
    assert not new.exists()
    old = tmp_path / "old"
    old.mkdir()
    (old / "keep.txt").write_text("mine")
    assert main(["sweep", "impedance", "--grid", "nope.key=[1]", "--out", str(old)]) == 2
    assert (old / "keep.txt").read_text() == "mine"  # the user's file untouched; at most the
    assert {p.name for p in old.iterdir()} <= {"keep.txt", ".sweep.lock"}  # sweep's lock added


def test_a_ray_that_does_not_start_writes_no_table_of_missing_points(tmp_path, monkeypatch, capsys):
    """Red team 33.15: a Ray that did not start left an empty table and page (every point
    "missing"). Now: one line, exit 2, nothing written; a resumed sweep keeps its table."""
    from kinodyn.errors import BackendError
    from kinodyn.study import execution

    def no_ray(*args, **kwargs):
        raise BackendError("Ray did not start: no cluster at that address")
        yield  # a generator, as the real one

    monkeypatch.setattr(execution, "execute_ray", no_ray)
    out = tmp_path / "sweep"
    args = ["sweep", "impedance", "--grid", "controller.stiffness=[300.0]", *SHORT]
    assert main([*args, "--backend", "ray", "--out", str(out)]) == 2
    assert "Ray did not start" in capsys.readouterr().err
    assert not out.exists()
    assert main([*args, "--out", str(out)]) == 0  # locally, then Ray fails on the resume:
    before = json.loads((out / "results.json").read_text())["points"]
    assert main([*args, "--backend", "ray", "--out", str(out)]) in (0, 2)
    after = json.loads((out / "results.json").read_text())["points"]
    assert after == before and after[0]["state"] == "complete"  # the table: the disk still

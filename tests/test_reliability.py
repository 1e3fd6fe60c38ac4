"""No input loses data, every failure is one line, every stop is honest (exit status, folder)."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from kinodyn.errors import KinodynError
from kinodyn.study.cli import main

pytestmark = pytest.mark.slow  # kills, signals and full disks in subprocesses

SHORT = ["--quiet", "--set", "trajectory.segment_duration=0.2", "--set", "trajectory.hold=0.0"]


def _one_line_error(capsys, status: int, code: int = 2) -> str:
    err = capsys.readouterr().err.strip()
    assert status == code, err
    assert "\n" not in err and "Traceback" not in err, err
    return err


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()
    }


@pytest.fixture(scope="module")
def earlier_runs(tmp_path_factory):
    """A runs folder with an ik run, made once for the module (each test gets its own copy)."""
    out = tmp_path_factory.mktemp("earlier") / "runs"
    assert main(["run", "ik", "--out", str(out), "--quiet"]) == 0
    return out


@pytest.fixture
def runs(tmp_path, earlier_runs):
    """A runs folder with an earlier ik run (a copy of the module's), and a precious sibling
    folder."""
    import shutil

    out = tmp_path / "runs"
    shutil.copytree(earlier_runs, out)
    assert _snapshot(out) == _snapshot(earlier_runs)  # an exact copy, byte for byte
    (tmp_path / "precious").mkdir()
    (tmp_path / "precious" / "thesis.tex").write_text("years of work")
    return out


@pytest.mark.parametrize("name", ['""', '"../precious"', '"/tmp/elsewhere"', '".hidden"', '"a/b"'])
def test_a_name_is_never_a_path(runs, capsys, name):
    before, sibling = _snapshot(runs), _snapshot(runs.parent / "precious")
    status = main(["run", "ik", "--out", str(runs), "--quiet", "--set", f"name={name}"])
    assert "name: expected a plain folder name" in _one_line_error(capsys, status)
    assert _snapshot(runs) == before and _snapshot(runs.parent / "precious") == sibling
    assert not Path("/tmp/elsewhere").exists()


def test_a_config_file_name_that_is_not_a_plain_name_is_refused(tmp_path, capsys):
    cfg = tmp_path / "my run.toml"
    cfg.write_text('kind = "ik"\n')
    status = main(["run", "--config", str(cfg), "--out", str(tmp_path / "runs"), "--quiet"])
    assert "is not a plain run folder name" in _one_line_error(capsys, status)
    assert not (tmp_path / "runs").exists()


def test_a_run_that_goes_non_finite_exits_1_and_keeps_its_partial_folder(
    tmp_path, capsys, monkeypatch
):
    from kinodyn.control.impedance import ImpedanceController

    original = ImpedanceController.torque

    def breaks_at_tick_50(self, state, reference):
        tau = original(self, state, reference)
        return tau * np.nan if state.t >= 0.05 else tau

    monkeypatch.setattr(ImpedanceController, "torque", breaks_at_tick_50)
    status = main(["run", "impedance", "--out", str(tmp_path), *SHORT])
    err = _one_line_error(capsys, status, code=1)
    assert "non-finite torque or state at t = 0.050 s" in err
    metrics = json.loads((tmp_path / "impedance" / "metrics.json").read_text())
    assert metrics["complete"] is False and metrics["ticks"] == 50


@pytest.mark.parametrize(
    "override, message",
    [
        ("video.width=-5", "video.width: expected 16 to 3840, received -5"),
        ("video.height=0", "video.height: expected 16 to 2160, received 0"),
        ("video.fps=0", "video.fps: expected 1 to 240"),
    ],
)
def test_bad_video_sizes_are_refused_before_anything_runs(runs, capsys, override, message):
    (runs / "impedance").mkdir()
    (runs / "impedance" / "metrics.json").write_text('{"complete": true}')
    before = _snapshot(runs)
    status = main(["run", "impedance", "--video", "--out", str(runs), *SHORT, "--set", override])
    assert message in _one_line_error(capsys, status)
    assert _snapshot(runs) == before


def _cli_on_a_terminal(*args: str) -> tuple[subprocess.Popen, int]:
    """The CLI with its stderr on a pseudo-terminal (so it draws progress), in its own process
    group as a terminal job would be; returns the process and the terminal's reading end."""
    import pty

    master, slave = pty.openpty()
    proc = subprocess.Popen(
        [sys.executable, "-m", "kinodyn.study.cli", *args],
        stdout=subprocess.DEVNULL,
        stderr=slave,
        start_new_session=True,
        # A shell starts a foreground job with Ctrl-C's default action, whatever its own
        # (a suite started in the background, `cmd &` in a script, inherits SIGINT ignored).
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    os.close(slave)
    return proc, master


def _read_until(fd: int, text: str, timeout: float) -> str:
    """Read the terminal until ``text`` shows up (a progress bar, a message)."""
    import select

    seen, end = b"", time.monotonic() + timeout
    while time.monotonic() < end:
        ready, _, _ = select.select([fd], [], [], 0.1)
        if ready:
            try:
                seen += os.read(fd, 4096)
            except OSError:
                break
            if text.encode() in seen:
                return seen.decode(errors="replace")
    raise AssertionError(f"{text!r} not shown within {timeout} s; saw {seen[-300:]!r}")


def _finish(proc: subprocess.Popen, fd: int, timeout: float) -> str:
    import select

    seen, end = b"", time.monotonic() + timeout
    while proc.poll() is None and time.monotonic() < end:
        if select.select([fd], [], [], 0.1)[0]:
            try:
                seen += os.read(fd, 4096)
            except OSError:
                break
    try:
        proc.wait(max(0.1, end - time.monotonic()))
    except subprocess.TimeoutExpired:  # still running: stop it, and show what it said
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        seen += b"\n[killed: still running after the timeout]"
    os.close(fd)
    return seen.decode(errors="replace")


def test_ctrl_c_under_jobs_stops_within_seconds_and_starts_nothing_new(tmp_path):
    out = tmp_path / "runs"
    (out / "resolved-rate").mkdir(parents=True)
    (out / "resolved-rate" / "earlier.txt").write_text("an earlier result")
    names = ["joint-space", "impedance", "resolved-rate"]
    long = ["--set", "trajectory.segment_duration=20.0"]  # ~2 min of simulation each: both
    proc, fd = _cli_on_a_terminal("run", *names, "--jobs", "2", "--out", str(out), *long)
    seen = _read_until(fd, "running impedance", timeout=60)
    if "running joint-space" not in seen:
        _read_until(fd, "running joint-space", timeout=60)
    time.sleep(3.0)  # both workers are simulating (each run has ~2 min to go)
    os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal does
    # the event checked is the exit itself; the timeout only guards against a hang (a wall
    # clock bound fails whenever the host is busy): that the workers stopped at once rather
    # than finishing is what their partial traces show below (each had ~2 min to go)
    err = _finish(proc, fd, timeout=120)
    assert proc.returncode == 130, err[-1500:]
    assert (out / "resolved-rate" / "earlier.txt").read_text() == "an earlier result"
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]
    for name in ("joint-space", "impedance"):  # interrupted like a serial run: partial kept
        if (out / name).exists():
            metrics = json.loads((out / name / "metrics.json").read_text())
            assert metrics["complete"] is False and metrics["ticks"] < 100_000, metrics["ticks"]


def test_sigterm_stops_a_run_like_ctrl_c(tmp_path):
    out = tmp_path / "runs"
    proc, fd = _cli_on_a_terminal("run", "impedance", "--out", str(out))
    _read_until(fd, "%", timeout=60)  # the progress bar: the loop is running
    proc.send_signal(signal.SIGTERM)
    err = _finish(proc, fd, timeout=30)
    assert proc.returncode == 143, err
    assert "interrupted after" in err
    metrics = json.loads((out / "impedance" / "metrics.json").read_text())
    assert metrics["complete"] is False and 0 < metrics["ticks"] < 31_000


def test_stale_partial_folders_of_dead_processes_are_removed(tmp_path):
    out = tmp_path / "runs"
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()  # fmt: skip
    stale = out / f".ik.partial-{dead}"
    stale.mkdir(parents=True)
    (stale / "trace.npz").write_bytes(b"x" * 1000)
    mine = out / f".ik.partial-{os.getppid()}"  # a live process's folder is left alone
    mine.mkdir()
    assert main(["run", "ik", "--out", str(out), "--quiet"]) == 0
    assert not stale.exists() and mine.exists()


_SLOW_WRITER = """
import signal, time
from dataclasses import dataclass
from pathlib import Path

from kinodyn.study.config import COMMON_TABLES
from kinodyn.errors import ConfigError
from kinodyn.study.experiments import ExperimentKind
from kinodyn.study.rundir import RunFolder


def stuck(cfg, out, opts):  # a partial folder that takes for ever to write (C code, a hang)
    with RunFolder(out) as folder:
        folder.write_json("config.json", cfg.to_dict())
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        time.sleep(120)


def fails(cfg, out, opts):  # fails once the other worker is writing
    end = time.monotonic() + 60
    while not list(out.parent.glob(".stuck.partial-*")) and time.monotonic() < end:
        time.sleep(0.05)
    raise ConfigError("failed on purpose")


def kind(name, run):
    return ExperimentKind(name=name, tables={"robot": COMMON_TABLES["robot"]}, run=run,
                          plot=lambda run_dir, figures: [], headline=lambda m: "",
                          report=lambda r, runs: None, description=name)

STUCK, FAILS = kind("stuck", stuck), kind("fails", fails)
"""


def test_a_worker_killed_while_writing_leaves_no_half_written_folder(tmp_path, monkeypatch, capsys):
    """A worker that does not stop within the grace is killed; its staging folder goes too."""
    from kinodyn.study import execution

    (tmp_path / "slow_writer.py").write_text(_SLOW_WRITER)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(execution, "_WORKER_GRACE", 1.0)
    configs = []
    for name in ("stuck", "fails"):
        (tmp_path / f"{name}.toml").write_text(f'kind = "slow_writer:{name.upper()}"\n')
        configs += ["--config", str(tmp_path / f"{name}.toml")]
    out = tmp_path / "runs"
    t0 = time.monotonic()
    status = main(["run", *configs, "--jobs", "2", "--out", str(out), "--no-figures"])
    assert time.monotonic() - t0 < 60  # the stuck worker did not hold the command
    err = capsys.readouterr().err
    assert status == 2 and "failed on purpose" in err, err
    assert "stuck: its worker was killed after 1 s" in err
    assert list(out.iterdir()) == []


def _commit_many(folder: str, tag: int) -> None:
    from kinodyn.study.rundir import RunFolder

    for i in range(15):
        with RunFolder(Path(folder) / "same") as f:
            (f.path / "who.txt").write_text(f"{tag}-{i}")
            f.commit()


def test_concurrent_commits_to_one_name_are_serialised(tmp_path):
    import multiprocessing

    ctx = multiprocessing.get_context("fork")
    procs = [ctx.Process(target=_commit_many, args=(str(tmp_path), k)) for k in range(3)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(60)
    assert [p.exitcode for p in procs] == [0, 0, 0]
    assert (tmp_path / "same" / "who.txt").read_text().endswith("-14")
    assert [p.name for p in tmp_path.iterdir()] == ["same"]


def test_ik_with_no_reachable_goal_and_run_all_check_everything_first(tmp_path, capsys):
    far = tmp_path / "far.csv"
    far.write_text("3.0,0.0,0.0\n")
    out = tmp_path / "runs"
    assert main(["run", "ik", "--goals", str(far), "--out", str(out), "--quiet"]) == 0
    assert "0 reachable, 1 not; rest distance n/a" in capsys.readouterr().out
    status = main(["run", "all", "--goals", str(far), "--out", str(tmp_path / "all"), "--quiet"])
    assert "none of the 1 goals is reachable" in _one_line_error(capsys, status)
    assert not (tmp_path / "all").exists()  # found before the first run: nothing written


@pytest.mark.parametrize(
    "text, message",
    [
        (
            "O.2,0,0.5\n0.4,0,0.5\n",
            ":1: expected numbers x,y,z (or x,y,z,qx,qy,qz,qw), received 'O.2,0,0.5'",
        ),
        ('"0.5","0","0.4"\n', ":1: expected numbers x,y,z"),
        ("0.5,0.0,0.4\n0.4,0.1\n", ":2: expected 3 numbers like the file's first goal, received 2"),
        ("x,y,z\n", "qz, qw), received shape (0,)"),
    ],
)
def test_a_goal_line_that_does_not_parse_is_never_dropped(tmp_path, text, message):
    from kinodyn.study.goals import load_goals

    path = tmp_path / "goals.csv"
    path.write_text(text)
    with pytest.raises(KinodynError) as err:
        load_goals(path)
    assert message in str(err.value)


def test_a_byte_order_mark_and_a_header_are_fine(tmp_path):
    from kinodyn.study.goals import load_goals

    path = tmp_path / "goals.csv"
    path.write_bytes("\ufeffx, y, z [m]\n0.5,0.0,0.4\n".encode())
    assert load_goals(path) == [[0.5, 0.0, 0.4]]
    path.write_bytes("\ufeff0.5,0.0,0.4\n".encode())
    assert load_goals(path) == [[0.5, 0.0, 0.4]]


def test_special_files_are_refused_without_blocking(tmp_path, capsys):
    fifo = tmp_path / "config.toml"
    os.mkfifo(fifo)
    status = main(["run", "--config", str(fifo), "--quiet", "--out", str(tmp_path / "r")])
    assert "is not a regular file" in _one_line_error(capsys, status)
    status = main(["run", "ik", "--goals", "/dev/zero", "--quiet", "--out", str(tmp_path / "r")])
    assert "is not a regular file" in _one_line_error(capsys, status)
    bad = tmp_path / "latin1.toml"
    bad.write_bytes(b'kind = "ik"\ndescription = "caf\xe9"\n')
    status = main(["run", "--config", str(bad), "--quiet", "--out", str(tmp_path / "r")])
    assert "is not UTF-8 text" in _one_line_error(capsys, status)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["impedance", "--set", "trajectory.segment_duration=1e9"], "GiB of memory"),
        (["impedance", "--set", "plant.time_step=0.5"], "plant.time_step: at most 0.01 s"),
        (
            [
                "impedance",
                "--set",
                "plant.time_step=0.01",
                "--set",
                "trajectory.segment_duration=0.05",
            ],
            "at least 10 time steps",
        ),
        (["ik", "--set", "ik.restarts=1000000000"], "at most 100000"),
        (
            ["impedance-push", "--set", "push.stiffnesses=[]"],
            "push.stiffnesses: expected at least one",
        ),
        (["impedance-push", "--set", "push.forces=[[0,0,0]]"], "must not be zero"),
        (["impedance-push", "--set", "push.duration=1e9"], "GiB of memory"),
    ],
)
def test_absurd_sizes_are_refused_before_any_work(tmp_path, capsys, argv, message):
    status = main(["run", *argv, "--out", str(tmp_path / "r"), "--quiet"])
    assert message in _one_line_error(capsys, status)
    assert not (tmp_path / "r").exists()


def test_out_that_is_a_file_and_two_configs_with_one_name(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("not a folder")
    status = main(["run", "ik", "--out", str(f), "--quiet"])
    assert "is a file, not a folder" in _one_line_error(capsys, status)
    for d in ("a", "b"):
        (tmp_path / d).mkdir()
        (tmp_path / d / "mine.toml").write_text('kind = "ik"\n')
    argv = ["run", "--config", str(tmp_path / "a" / "mine.toml"), "--config"]
    status = main([*argv, str(tmp_path / "b" / "mine.toml"), "--out", str(tmp_path / "r")])
    assert "two experiments are named 'mine'" in _one_line_error(capsys, status)


def test_readers_turn_malformed_folders_into_one_line_and_keep_figures(tmp_path, capsys):
    out = tmp_path / "runs"
    assert main(["run", "impedance", "--out", str(out), *SHORT]) == 0
    run = out / "impedance"
    figures = _snapshot(run / "figures")
    data = (run / "trace.npz").read_bytes()
    (run / "trace.npz").write_bytes(data[: len(data) // 2])  # truncated
    status = main(["plot", str(run)])
    assert "trace.npz is not a readable kinodyn trace" in _one_line_error(capsys, status)
    assert _snapshot(run / "figures") == figures  # replotting is atomic
    (run / "trace.npz").write_bytes(data)
    (run / "metrics.json").write_text("{not json")
    status = main(["report", str(out)])
    assert "metrics.json: not readable JSON" in _one_line_error(capsys, status)
    (run / "metrics.json").write_text('{"ee_error_rms_m": "big"}')
    status = main(["report", str(out)])
    assert "malformed" in _one_line_error(capsys, status)
    (run / "config.json").write_text('{"kind": "nonsense"}')
    status = main(["plot", str(run)])
    assert "unknown experiment kind 'nonsense'" in _one_line_error(capsys, status)


def test_metrics_are_strict_json(tmp_path, monkeypatch):
    from kinodyn.study.rundir import dumps_json

    text = dumps_json({"a": float("nan"), "b": [1.0, float("inf")], "c": np.float64(2.5)})
    assert json.loads(text, parse_constant=lambda c: pytest.fail(c)) == {
        "a": None,
        "b": [1.0, None],
        "c": 2.5,
    }


def test_library_arguments_raise_kinodyn_errors(robot):
    from kinodyn.control import ImpedanceController, JointSpaceController
    from kinodyn.model.robot import RobotModel
    from kinodyn.plants.pybullet import PyBulletPlant

    with pytest.raises(KinodynError, match="expected a path"):
        RobotModel(123)  # type: ignore[arg-type]
    with pytest.raises(KinodynError, match="at least one joint"):
        RobotModel(arm_joints=[])
    with pytest.raises(KinodynError, match="expected a number"):
        ImpedanceController(robot, stiffness="850")
    with pytest.raises(KinodynError, match="expected a numeric array"):
        JointSpaceController(robot, kp=["600"] * 7)
    for bad in (True, 1 + 2j, "5"):
        with pytest.raises(KinodynError):
            robot.gravity(np.full(7, bad))
    plant = PyBulletPlant()
    with pytest.raises(KinodynError, match="width"):
        plant.camera_image(0, 10)
    plant.close()
    with pytest.raises(KinodynError, match="the plant is closed"):
        plant.step(np.zeros(7))
    with pytest.raises(KinodynError, match="the plant is closed"):
        plant.state()


def test_gui_without_a_display_says_so(monkeypatch):
    from kinodyn.plants.pybullet import PyBulletPlant

    monkeypatch.delenv("DISPLAY", raising=False)
    with pytest.raises(KinodynError, match="needs a display and DISPLAY is not set"):
        PyBulletPlant(mode="gui")


def _figure_pixels(run: Path) -> dict[str, np.ndarray]:
    from PIL import Image

    return {p.name: np.asarray(Image.open(p)) for p in sorted((run / "figures").glob("*.png"))}


def test_a_serial_run_draws_figures_aside_the_same_as_a_run_drawing_its_own(tmp_path, capsys):
    """Several experiments: each one's figures and replay page are drawn in a second process
    while the next one simulates, and the last line says what that process cost; one
    experiment draws its own. Both give the same pixels."""
    import resource

    aside, alone = tmp_path / "aside", tmp_path / "alone"
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    assert main(["run", "joint-space", "impedance", "--out", str(aside), *SHORT]) == 0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)  # the drawing process, waited for
    waited = (after.ru_utime + after.ru_stime) - (children.ru_utime + children.ru_stime)
    done = capsys.readouterr().out.strip().splitlines()[-1]
    found = re.fullmatch(
        r"done in [\d.]+ s; ([\d.]+) s of CPU, ([\d.]+) s of it \((\d+) %\) drawing the "
        r"figures and replay pages beside the runs",
        done,
    )
    assert found, done
    total, drawing, share = float(found[1]), float(found[2]), int(found[3])
    # the drawing process's own clock at its last answer: all it spent but its exit (the
    # interpreter's teardown, which a slow host stretches: 1.3 s of 9.4 once, under CI load)
    assert waited - max(1.0, 0.2 * waited) <= drawing <= waited + 0.05, (drawing, waited)
    assert 0 < drawing < total
    # the share is of the unrounded seconds, which the printed ones (to 0.1 s) bracket
    low, high = 100 * (drawing - 0.05) / (total + 0.05), 100 * (drawing + 0.05) / (total - 0.05)
    assert low - 0.5 <= share <= high + 0.5, (share, drawing, total)
    assert main(["run", "impedance", "--out", str(alone), *SHORT]) == 0
    assert "of CPU" not in capsys.readouterr().out  # one run draws its own figures
    for name in ("joint-space", "impedance"):
        figures = _figure_pixels(aside / name)
        assert {"joint_positions.png", "hand_path.png", "torques.png"} <= set(figures)
        assert (aside / name / "replay.html").stat().st_size > 10_000
        assert not [p.name for p in (aside / name).iterdir() if p.name.startswith(".")]
    mine, theirs = _figure_pixels(alone / "impedance"), _figure_pixels(aside / "impedance")
    assert mine.keys() == theirs.keys()
    assert all(np.array_equal(mine[k], theirs[k]) for k in mine)
    page = (alone / "impedance" / "replay.html").read_bytes()
    assert page == (aside / "impedance" / "replay.html").read_bytes()


INKLESS_KIND = """
from kinodyn.study.experiments import ExperimentKind
from kinodyn.study.rundir import RunFolder


def run(cfg, out, opts):
    with RunFolder(out) as folder:
        folder.write_json("config.json", cfg.to_dict())
        folder.write_json("metrics.json", {"complete": True})
        folder.commit()
    return {"complete": True}


def plot(run_dir, figures_dir):
    raise RuntimeError("out of ink")


KIND = ExperimentKind(name="inkless", tables={}, run=run, plot=plot, headline=lambda m: "ran")
"""


def test_figures_that_fail_aside_keep_the_data_name_the_runs_and_exit_1(
    tmp_path, monkeypatch, capsys
):
    (tmp_path / "inkless_kind.py").write_text(INKLESS_KIND)
    monkeypatch.syspath_prepend(str(tmp_path))  # the drawing process sees it too
    configs = []
    for name in ("first", "second"):
        (tmp_path / f"{name}.toml").write_text('kind = "inkless_kind:KIND"\n')
        configs += ["--config", str(tmp_path / f"{name}.toml")]
    out = tmp_path / "runs"
    status = main(["run", *configs, "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert status == 1, err
    assert "figures not drawn" in err and "RuntimeError: out of ink" in err
    assert "first:" in err and "second:" in err and "kinodyn plot" in err
    for name in ("first", "second"):  # the data stay, no hidden staging folder is left
        assert json.loads((out / name / "metrics.json").read_text()) == {"complete": True}
        assert sorted(p.name for p in (out / name).iterdir()) == ["config.json", "metrics.json"]


def test_ctrl_c_in_a_serial_run_keeps_the_figures_drawn_and_names_the_rest(tmp_path):
    out = tmp_path / "runs"
    args = ["run", "ik", "impedance", "--out", str(out)]
    proc, fd = _cli_on_a_terminal(*args, "--set", "trajectory.segment_duration=20.0")
    _read_until(fd, "running impedance", timeout=120)
    end = time.monotonic() + 60
    while not (out / "ik" / "replay.html").is_file() and time.monotonic() < end:
        time.sleep(0.2)  # the first run's figures, drawn aside while the second simulates
    os.killpg(proc.pid, signal.SIGINT)
    err = _finish(proc, fd, timeout=120)  # a guard against a hang, not a wall-clock bound
    assert proc.returncode == 130, err[-1500:]
    assert len(list((out / "ik" / "figures").glob("*.png"))) >= 2
    assert json.loads((out / "impedance" / "metrics.json").read_text())["complete"] is False
    drawn = (out / "impedance" / "figures" / "joint_positions.png").is_file()
    assert drawn or "figures not drawn for impedance" in err, err[-1500:]
    assert not [p for p in out.rglob(".*")]  # no staging folder of either process is left


def test_a_script_without_a_main_guard_runs_several_experiments_with_their_figures(tmp_path):
    """The figures are drawn by a new interpreter running kinodyn's code: the calling script
    is not imported again (as a spawned worker would), so it needs no ``__main__`` guard."""
    out = tmp_path / "runs"
    script = tmp_path / "study.py"
    script.write_text(
        "import sys\n"
        "from kinodyn.study.cli import main\n"
        "print('the script ran')\n"
        f"code = main(['run', 'ik', 'impedance', '--out', {str(out)!r}, *{SHORT!r}])\n"
        "sys.exit(code)\n"
    )
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-1500:]
    assert done.stdout.count("the script ran") == 1
    for name in ("ik", "impedance"):
        assert (
            list((out / name / "figures").glob("*.png")) and (out / name / "replay.html").is_file()
        )


SCRIBBLE_KIND = """
from kinodyn.study.experiments import ExperimentKind
from kinodyn.study.rundir import RunFolder


def run(cfg, out, opts):
    with RunFolder(out) as folder:
        folder.write_json("config.json", cfg.to_dict())
        folder.write_json("metrics.json", {"complete": True})
        if opts.figures:
            plot(folder.path, folder.path / "figures")
        folder.commit()
    return {"complete": True}


def plot(run_dir, figures_dir):
    figures_dir.mkdir(parents=True, exist_ok=True)
    (figures_dir / "scribble.png").write_bytes(b"not really a png")
    return [figures_dir / "scribble.png"]


KIND = ExperimentKind(name="scribble", tables={}, run=run, plot=plot, headline=lambda m: "ok")
"""


def test_a_kind_registered_by_the_calling_process_draws_its_own_figures(tmp_path, monkeypatch):
    """A new interpreter would not know a kind registered at run time: such runs draw their
    figures themselves, as before."""
    import importlib

    from kinodyn.study.experiments import KINDS, register_kind

    (tmp_path / "scribble_kind.py").write_text(SCRIBBLE_KIND)
    monkeypatch.syspath_prepend(str(tmp_path))
    kind = importlib.import_module("scribble_kind").KIND
    register_kind(kind, replace=True)
    assert not KINDS.found_anew("scribble") and KINDS.found_anew("tracking")
    assert KINDS.found_anew("scribble_kind:KIND")
    configs = []
    for name in ("first", "second"):
        (tmp_path / f"{name}.toml").write_text('kind = "scribble"\n')
        configs += ["--config", str(tmp_path / f"{name}.toml")]
    out = tmp_path / "runs"
    assert main(["run", *configs, "--out", str(out), "--quiet"]) == 0
    for name in ("first", "second"):
        assert (out / name / "figures" / "scribble.png").read_bytes() == b"not really a png"


def test_a_drawing_process_that_dies_or_cannot_start_loses_no_run(tmp_path, monkeypatch, capsys):
    import kinodyn.study.execution as execution

    names = ["ik", "impedance"]
    monkeypatch.setattr(execution, "_DRAWING_PROCESS", "import sys; sys.exit(3)")
    out = tmp_path / "died"
    status = main(["run", *names, "--out", str(out), *SHORT])  # ends at once: no wait, exit 1
    err = capsys.readouterr().err
    assert status == 1 and "ended (exit status 3)" in err and "kinodyn plot" in err, err
    for name in names:
        assert (out / name / "metrics.json").is_file() and not (out / name / "figures").exists()
    monkeypatch.setattr(execution.sys, "executable", str(tmp_path / "no-python-here"))
    out = tmp_path / "alone"  # no second interpreter: each run draws its own figures
    assert main(["run", *names, "--out", str(out), *SHORT]) == 0
    for name in names:
        assert list((out / name / "figures").glob("*.png"))


_TICK0 = """
import numpy as np
from dataclasses import dataclass


@dataclass(frozen=True)
class Gains:
    pass


class Bad:
    Gains = Gains
    reference = "joint"

    def __init__(self, robot, gains=None, **values):
        self.robot = robot

    def torque(self, state, reference):
        return {value}
"""


@pytest.mark.parametrize(
    "value, said",
    [("np.full(self.robot.nq, np.nan)", "non-finite torque"),
     ("np.zeros(3)", "Bad.torque returned shape (3,), expected shape (7,)"),
     ("'torque'", "Bad.torque returned str 'torque', expected 7 joint torques"),
     ("[0.0] * 3", "Bad.torque returned shape (3,), expected shape (7,)")],
)  # fmt: skip
def test_case_8_a_stop_at_tick_0_keeps_its_folder_and_draws_nothing(tmp_path, monkeypatch,
                                                                     capsys, value, said):  # fmt: skip
    """Red team case 8: a controller whose first torque is NaN, of the wrong shape, a string or
    a short list stopped the run at tick 0 and crashed the figures (IndexError), leaving no
    folder. Now: exit 1, the partial folder (0 ticks, complete false), the reason named."""
    (tmp_path / "tick0_parts.py").write_text(_TICK0.replace("{value}", value))
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "tick0_parts", raising=False)
    cfg = tmp_path / "bad.toml"
    cfg.write_text('kind = "tracking"\n[goals]\npositions = [[0.45, 0.15, 0.45]]\n'
                   '[controller]\ntype = "tick0_parts:Bad"\n')  # fmt: skip
    out = tmp_path / "runs"
    code = main(["run", "--config", str(cfg), "--out", str(out), "--set",
                 "trajectory.segment_duration=0.2"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 1, err
    assert "after 0 ticks" in err and said in err, err
    metrics = json.loads((out / "bad" / "metrics.json").read_text())
    assert metrics["complete"] is False and metrics["ticks"] == 0
    assert not (out / "bad" / "figures").exists() or not list((out / "bad" / "figures").iterdir())


@pytest.mark.parametrize("raised", ["SystemExit(0)", "SystemExit('bye')"])
def test_case_4_a_controller_raising_system_exit_is_an_exception_from_user_code(
    tmp_path, monkeypatch, capsys, raised
):
    """Red team case 4: a controller calling sys.exit() mid-run made kinodyn exit 0 with
    nothing printed or written. Now: the partial folder, exit 1, the cause named."""
    body = _TICK0.replace("return {value}", "if state.t > 0.05:\n            raise " + raised
                          + "\n        return np.zeros(self.robot.nq)")  # fmt: skip
    (tmp_path / "exit_parts.py").write_text(body)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "exit_parts", raising=False)
    cfg = tmp_path / "quits.toml"
    cfg.write_text('kind = "tracking"\n[goals]\npositions = [[0.45, 0.15, 0.45]]\n'
                   '[controller]\ntype = "exit_parts:Bad"\n')  # fmt: skip
    out = tmp_path / "runs"
    code = main(["run", "--config", str(cfg), "--out", str(out), "--no-figures", "--set",
                 "trajectory.segment_duration=0.2"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 1, err
    assert "stopped by SystemExit" in err, err
    metrics = json.loads((out / "quits" / "metrics.json").read_text())
    assert metrics["complete"] is False and 40 <= metrics["ticks"] <= 60


def _edited_trace(src, dst, edit):
    import shutil

    import numpy as np

    shutil.copytree(src, dst)
    with np.load(dst / "trace.npz") as z:
        arrays = {k: z[k] for k in z.files}
    edit(arrays)
    np.savez(dst / "trace.npz", **arrays)
    return dst


@pytest.fixture(scope="module")
def a_short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("malformed")
    assert main(["run", "joint-space", "--out", str(out), "--no-figures", "--quiet",
                 "--set", "trajectory.segment_duration=0.1", "--set", "trajectory.hold=0.0",
                 "--set", "goals.positions=[[0.45, 0.15, 0.45]]"]) == 0  # fmt: skip
    return out / "joint-space"


@pytest.mark.parametrize(
    "edit, said",
    [(lambda a: a.__setitem__("t", a["t"] * float("nan")), "its time 't' is not finite"),
     (lambda a: a.__setitem__("t", a["t"] * 0.0), "its time 't' does not increase"),
     (lambda a: a.__setitem__("q", a["q"][:, :3]), "q has shape"),
     (lambda a: a.__setitem__("x", a["x"][:, :2]), "x has shape")],
    ids=["time-nan", "time-zero", "q-narrow", "x-narrow"],
)  # fmt: skip
def test_case_9_replay_and_plot_refuse_a_malformed_trace_in_one_line(
    a_short_run, tmp_path, capsys, edit, said
):
    """Red team case 9: replay and plot on a trace whose time is NaN or zero, or whose arrays
    have the wrong width, ended in tracebacks. Now one line and exit 2."""
    run = _edited_trace(a_short_run, tmp_path / "run", edit)
    for command in ("replay", "plot"):
        assert main([command, str(run)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and said in err[0], err


def test_case_9_a_decompression_bomb_is_refused_before_it_is_read(
    a_short_run, tmp_path, capsys, monkeypatch
):
    import numpy as np

    import kinodyn.loop.trace as trace_module

    run = _edited_trace(a_short_run, tmp_path / "run", lambda a: None)
    arrays = dict(np.load(run / "trace.npz"))
    arrays["w"] = np.zeros((len(arrays["t"]), 20_000))  # unpacks to ~30 MB, compresses to kB
    np.savez_compressed(run / "trace.npz", **arrays)
    assert (run / "trace.npz").stat().st_size < 200_000
    monkeypatch.setattr(trace_module, "MAX_TRACE_BYTES", 2_000_000)  # the cap, made small
    assert main(["replay", str(run)]) == 2
    err = capsys.readouterr().err
    assert "would unpack to" in err and "GiB" in err, err


def test_case_9_a_malformed_ik_table_is_one_line(tmp_path, capsys):
    out = tmp_path / "runs"
    assert main(["run", "ik", "--out", str(out), "--no-figures", "--quiet"]) == 0
    table = out / "ik" / "table.json"
    rows = json.loads(table.read_text())
    rows[0].pop("q")
    table.write_text(json.dumps(rows))
    for command in ("replay", "plot"):
        assert main([command, str(out / "ik")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "malformed" in err[0] and "'q'" in err[0], err


@pytest.mark.parametrize(
    "edit, said",
    [(('<mass value="4.970684"/>', '<mass value="-4.97"/>'), "has mass = '-4.97'"),
     (('<mass value="4.970684"/>', '<mass value="nan"/>'), "has mass = 'nan'"),
     (('ixx="0.70337"', 'ixx="9.0"'), "not a rigid body's")],
    ids=["negative-mass", "nan-mass", "triangle"],
)  # fmt: skip
def test_case_12_a_preset_whose_inertias_are_not_physical_is_refused_before_any_engine(
    tmp_path, capsys, edit, said
):
    """Red team case 12: a negative mass ended in a PyBullet traceback, a NaN mass ran and
    stopped at tick 1. Every body's mass and inertia are checked when the model loads: one
    line, exit 2, nothing written."""
    from kinodyn.model.robot import resolve_urdf

    text = resolve_urdf(None).read_text()
    assert edit[0] in text
    urdf = tmp_path / "panda.urdf"
    urdf.write_text(text.replace(edit[0], edit[1], 1))
    preset = tmp_path / "bad-arm.toml"
    preset.write_text(
        f'[robot]\nurdf = "{urdf}"\nee_frame = "panda_hand_tcp"\n'
        'arm_joints = ["panda_joint1", "panda_joint2", "panda_joint3", "panda_joint4", '
        '"panda_joint5", "panda_joint6", "panda_joint7"]\n'
    )
    out = tmp_path / "runs"
    assert main(["run", "joint-space", "--robot", str(preset), "--out", str(out)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()  # (urdfdom's own lines go to fd 2)
    err = [line for line in lines if not line.startswith("note:")]  # a compile note
    assert len(err) == 1 and said in err[0], err
    assert not out.exists() or not list(out.iterdir())


def test_case_14_a_full_disk_while_writing_the_report_keeps_the_previous_one(
    a_short_run, tmp_path, capsys, monkeypatch
):
    """Red team case 14: report wrote report.html in place, so a full disk left a truncated
    page where a complete one was. Each output is written whole or not at all: the previous
    report stays, no hidden file is left, one line and exit 1."""
    import errno
    import shutil

    import kinodyn.study.rundir as rundir

    runs = tmp_path / "runs"
    shutil.copytree(a_short_run, runs / "joint-space")
    assert main(["report", str(runs)]) == 0
    before = {name: (runs / name).read_bytes() for name in ("report.md", "report.html")}

    def half_then_full(fh, text):
        fh.write(text[: len(text) // 2])
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(rundir, "_write_all", half_then_full)
    capsys.readouterr()
    assert main(["report", str(runs)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "No space left on device" in err[0], err
    assert {name: (runs / name).read_bytes() for name in before} == before
    assert not [p.name for p in runs.iterdir() if p.name.startswith(".")]


def _sigterm_once_drawing(proc: subprocess.Popen, out: Path) -> str:
    """SIGTERM to ``proc`` as soon as its drawing has begun (the marker ``out/drawing-started``);
    its stderr. The guard is for a hang only (a cold process compiles its kernels first)."""
    end = time.monotonic() + 240
    while not (out / "drawing-started").exists() and proc.poll() is None:
        assert time.monotonic() < end, "the drawing never started"
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    return proc.communicate(timeout=60)[1]


_SLOW_DRAWER = """
import time
from pathlib import Path

from kinodyn.study.config import COMMON_TABLES
from kinodyn.study.experiments import ExperimentKind
from kinodyn.study.rundir import RunFolder


def run(cfg, out, opts):
    with RunFolder(out) as folder:
        folder.write_json("config.json", cfg.to_dict())
        folder.write_json("metrics.json", {"complete": True, "answer": 42})
        folder.commit()
    return {"complete": True, "answer": 42}


def plot(run_dir, figures):  # a slow figure: the process manager's grace ends here
    (figures / "half.png").write_bytes(b"not finished")
    Path(run_dir).parent.joinpath("drawing-started").write_text("")
    time.sleep(120)
    return []


KIND = ExperimentKind(name="slow-drawer", tables={"robot": COMMON_TABLES["robot"]}, run=run,
                      plot=plot, headline=lambda m: "", report=lambda r, runs: None,
                      description="slow figures")
"""


def test_sigterm_while_drawing_keeps_the_committed_data(tmp_path):
    """Red team 34.4: once the data are committed, a SIGTERM during the drawing leaves the
    run folder complete (no hidden partial folder only), exit 143, the drawing named."""
    (tmp_path / "slow_drawer.py").write_text(_SLOW_DRAWER)
    (tmp_path / "slow.toml").write_text('kind = "slow_drawer:KIND"\n')
    out = tmp_path / "runs"
    proc = subprocess.Popen(
        [sys.executable, "-m", "kinodyn.study.cli", "run", "--config", "slow.toml", "--out",
         str(out)],
        cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        start_new_session=True,
    )  # fmt: skip
    err = _sigterm_once_drawing(proc, out)
    assert proc.returncode == 143, err
    assert json.loads((out / "slow" / "metrics.json").read_text())["answer"] == 42
    assert "stopped while drawing its figures; the run is complete and stored" in err, err
    assert f"kinodyn plot {out / 'slow'}" in err
    assert not (out / "slow" / "figures").exists()  # nothing half-drawn
    assert not [p for p in out.rglob(".*")]  # no staging folder left


_SLOW_FIGURES = """
import sys, time
from pathlib import Path
import kinodyn.study.plots as plots

def slow(trace, figures, *args, **kwargs):
    Path(figures).mkdir(parents=True, exist_ok=True)
    (Path(figures) / "half.png").write_bytes(b"not finished")
    Path(sys.argv[1]).joinpath("drawing-started").write_text("")
    time.sleep(120)

plots.tracking_figures = slow
from kinodyn.study.cli import main

sys.exit(main(["run", "impedance", "--out", sys.argv[1], *sys.argv[2:]]))
"""


def test_sigterm_while_a_builtin_run_draws_keeps_its_data(tmp_path):
    """The same with the study's own impedance run (its figures made slow): before, it drew
    inside its uncommitted folder and a SIGTERM there left only a hidden partial folder."""
    out = tmp_path / "runs"
    out.mkdir()
    proc = subprocess.Popen(
        [sys.executable, "-c", _SLOW_FIGURES, str(out), *SHORT],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )  # fmt: skip
    err = _sigterm_once_drawing(proc, out)
    assert proc.returncode == 143, err
    metrics = json.loads((out / "impedance" / "metrics.json").read_text())
    assert metrics["complete"] is True and (out / "impedance" / "trace.npz").is_file()
    assert "stopped while drawing its figures; the run is complete and stored" in err, err
    assert not (out / "impedance" / "figures").exists()
    assert not [p for p in out.rglob(".*")]


_FULL_DISK = """
import errno
from kinodyn.study.config import COMMON_TABLES
from kinodyn.study.experiments import ExperimentKind
from kinodyn.study.rundir import RunFolder


def run(cfg, out, opts):
    with RunFolder(out) as folder:
        folder.write_json("config.json", cfg.to_dict())
        raise OSError(errno.ENOSPC, "No space left on device", str(folder.path / "trace.npz"))


KIND = ExperimentKind(name="full", tables={"robot": COMMON_TABLES["robot"]}, run=run,
                      plot=lambda r, f: [], headline=lambda m: "", report=lambda r, runs: None,
                      description="a disk that fills up")
"""


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_case_14_a_full_disk_under_jobs_is_one_line_and_exit_1(tmp_path, jobs):
    """Red team 33.14: under --jobs a full disk printed the worker's traceback and exited 2
    (as bad input); now as in a serial run: one line naming the file, exit 1, nothing left."""
    (tmp_path / "full_disk.py").write_text(_FULL_DISK)
    for name in ("a", "b"):
        (tmp_path / f"{name}.toml").write_text(f'kind = "full_disk:KIND"\nname = "{name}"\n')
    out = tmp_path / "runs"
    done = subprocess.run(
        [sys.executable, "-m", "kinodyn.study.cli", "run", "--config", "a.toml", "--config",
         "b.toml", "--jobs", jobs, "--out", str(out), "--quiet", "--no-figures"],
        cwd=tmp_path, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 1, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "No space left on device" in lines[0], done.stderr
    assert "Traceback" not in done.stderr and "trace.npz" in lines[0]
    assert not out.exists() or not list(out.rglob("*"))  # no partial folder of either run


_PEAK = """
import json, resource, sys, tempfile
from kinodyn.study.cli import main

out = tempfile.mkdtemp()


def run(seconds, name):
    assert main(["run", "impedance", "--quiet", "--no-figures", "--set", "goals.first=1",
                 "--set", f"trajectory.segment_duration={seconds}", "--set",
                 "trajectory.hold=1.0", "--set", f"name='{name}'", "--out", out]) == 0


def status(key):  # [bytes], from /proc/self/status
    for line in open("/proc/self/status"):
        if line.startswith(key + ":"):
            return int(line.split()[1]) * 1024


run(0.5, "warm")  # everything imported, compiled (a cold cache's peak) and allocated once
with open("/proc/self/clear_refs", "w") as fh:
    fh.write("5")  # Linux: the peak RSS (VmHWM) starts again from the RSS now
before = status("VmRSS")
run(int(sys.argv[1]) / 1000 - 1.0, "long")
print(status("VmHWM") - before)
"""


def test_case_16_the_memory_estimate_is_the_runs_peak_within_10_percent(tmp_path):
    """Red team 33.16: the estimate was ~1.5x low. What a 150,000-tick run adds to its
    process's peak RSS is run_bytes' estimate within 10 %; the limit is the memory this machine
    has available (not a fixed 2 GiB), and a run above it is refused with both numbers."""
    from kinodyn.study.experiments import common

    if not Path("/proc/self/clear_refs").exists():
        pytest.skip("needs Linux's /proc/self/clear_refs to measure one run's peak")
    ticks = 150_000
    done = subprocess.run([sys.executable, "-c", _PEAK, str(ticks)], capture_output=True,
                          text=True, timeout=600)  # fmt: skip
    assert done.returncode == 0, done.stderr[-1500:]
    added = int(done.stdout.strip().splitlines()[-1])
    assert added == pytest.approx(common.run_bytes(ticks, 7), rel=0.10)
    available = common.available_memory()  # Linux's MemAvailable: the cap follows the machine
    per_tick = common.run_bytes(2, 7) - common.run_bytes(1, 7)
    big = int(0.9 * (available or 2 * 1024**3) / per_tick)  # 90 % of it
    said = r"80% of the .* GiB available here" if available else "cannot be read"
    with pytest.raises(KinodynError, match=said):
        common.check_run_size("big", big, 7)
    common.check_run_size("fits", int(big * 0.5), 7)  # 45 %: accepted


def test_workers_of_a_killed_parent_start_nothing_new(tmp_path):
    """Red team 33.15: after `kill -9` of `kinodyn run --jobs 2`, its workers went on through
    the queued experiments. Now each finishes at most the run it has and exits: every process
    of the group is gone soon after, and no experiment queued behind them has a folder."""
    names = ["joint-space", "resolved-rate", "impedance", "pose-osc", "pose-impedance",
             "resolved-rate-nullspace", "impedance-no-damping", "pose-goals-impedance"]  # fmt: skip
    out = tmp_path / "runs"
    proc = subprocess.Popen(
        [sys.executable, "-m", "kinodyn.study.cli", "run", *names, "--jobs", "2", "--out",
         str(out), "--no-figures", "--set", "trajectory.segment_duration=1.0"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )  # fmt: skip
    seen = ""
    while seen.count("running ") < 2:  # both workers have taken an experiment
        line = proc.stderr.readline()
        assert line, seen
        seen += line
    proc.kill()  # SIGKILL: no handler, no cleanup, the queue still holds six experiments
    proc.wait()
    end = time.monotonic() + 120  # a guard against a hang
    while time.monotonic() < end:
        try:
            os.killpg(proc.pid, 0)  # a worker is still alive
        except ProcessLookupError:
            break
        time.sleep(0.2)
    else:
        os.killpg(proc.pid, signal.SIGKILL)
        pytest.fail("the killed parent's workers were still running after 120 s")
    made = (
        sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) if out.exists() else []
    )
    assert len(made) <= 2, made  # at most the two in flight; the queue was left alone


@pytest.mark.parametrize(
    "edit, said",
    [("nan-angles", "'q' is not finite everywhere"), ("string-goals", "goals are not [x, y, z]")],
)
def test_replay_of_a_trace_with_nan_angles_or_string_goals_is_one_line(
    a_short_run, tmp_path, capsys, edit, said
):
    """Red team 33.15: replay drew a page from NaN joint angles and string goals."""
    import shutil

    from kinodyn.loop.trace import load_trace

    run = tmp_path / "run"
    shutil.copytree(a_short_run, run)
    trace = load_trace(run)
    if edit == "nan-angles":
        trace.arrays["q"][1, 3] = np.nan
    else:
        trace.meta["goals"] = [["a", "b", "c"]]
    trace.save(run / "trace.npz")
    capsys.readouterr()
    assert main(["replay", str(run)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and said in err[0], err
    assert not (run / "replay.html").exists() and not [
        p for p in run.iterdir() if p.name.startswith(".")
    ]

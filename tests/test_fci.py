"""kinodyn on a Franka through the robot's own interface (libfranka's pylibfranka), end to end
against a protocol-level simulator (franka-sim) on a loopback address: the runs, the torque the
interface receives, the rate limit, the gates before the arm moves, and every way a run on a
robot ends (a reflex, a refusal, a lost robot, Ctrl-C).

The simulator is a separate process in an environment of its own (tests/fci_server.py),
started once for this module; the tests skip, saying so, where it cannot be installed.
"""

from __future__ import annotations

import json
import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import fci_server
import numpy as np
import pytest

from kinodyn.loop.trace import load_trace
from kinodyn.study.cli import main

pytestmark = pytest.mark.slow  # runs against the protocol simulator (installed on first use)

pytest.importorskip("pylibfranka", reason="the robot bridge: pip install -e '.[robot]'")

#: Two goals, short segments: a run of ~3.3 s on the robot.
SHORT = ["--set", "goals.positions=[[0.45, 0.15, 0.45], [0.40, -0.10, 0.35]]",
         "--set", "trajectory.segment_duration=1.5", "--set", "trajectory.hold=0.3"]  # fmt: skip


def _on(host: str, *extra: str) -> list[str]:
    """The flags that put a run on the FR3 at ``host``: the protocol simulator, which reports
    link7's pose as O_T_EE (not the flange's) and starts the arm elsewhere (moved first)."""
    return ["--robot", "fr3", "--set", 'plant.engine="fci"', "--set", f'plant.address="{host}"',
            "--set", 'plant.fci.realtime="ignore"', "--set", 'plant.fci.start="move"',
            "--set", 'plant.fci.frame="link7"', "--set", "plant.fci.move_speed=0.6", *extra]  # fmt: skip


@pytest.fixture(scope="module")
def env():
    try:
        return fci_server.environment()
    except Exception as exc:  # no network for pip, no venv module
        pytest.skip(f"franka-sim cannot be installed here: {exc}")


@pytest.fixture(scope="module")
def server(env, tmp_path_factory):
    host = fci_server.free_loopback()
    with fci_server.Server(env, host, tmp_path_factory.mktemp("fci") / "server.log") as s:
        yield s


def _kinodyn(args: list[str], cwd: Path, **kwargs):
    """The console script as a user runs it, in a new process."""
    exe = Path(sys.executable).parent / "kinodyn"
    return subprocess.Popen([str(exe), *args], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kwargs)  # fmt: skip


def _await_motions(server, n: int, before: int = 0, timeout: float = 240.0, proc=None) -> None:
    """Wait until the server has started ``n`` motions (libfranka Move commands) since
    ``before`` of them (its log's "Motion started with ID"); with ``proc`` (the kinodyn
    process), fail at once with its output if it ends first. The timeout guards a hang only
    (a cold process compiles its kernels first, slowly on a loaded host)."""
    deadline = time.monotonic() + timeout
    while server.text().count("Motion started") < before + n:
        if proc is not None and proc.poll() is not None:
            out, err = proc.communicate()
            raise AssertionError(f"kinodyn ended (exit {proc.returncode}) first: {err[-2000:]}")
        assert time.monotonic() < deadline, server.text()[-2000:]
        time.sleep(0.05)


PAGE = Path(__file__).resolve().parent.parent / "docs" / "real-robot.md"
#: The robot's address in the page's examples (Franka's default), replaced by the server's.
PAGE_ADDRESS = "172.16.0.2"


def _page_commands(host: str) -> list[list[str]]:
    """The page's ``kinodyn`` lines, with the short settings, and the simulator's flags and
    address where a line drives the robot."""
    cmds = []
    for line in PAGE.read_text().splitlines():
        if not line.startswith("$ kinodyn "):
            continue
        args = shlex.split(line[2:])[1:]
        if args[0] == "run":
            if "plant.engine=fci" in args:
                args = [a.replace(PAGE_ADDRESS, host) for a in args] + _on(host)[2:]
            args += [*SHORT, "--no-figures", "--quiet"]
        cmds.append(args)
    return cmds


def test_the_pages_runs_on_the_robot_and_in_simulation(server, tmp_path, capsys, monkeypatch):
    """The real-robot page's examples against the protocol simulator: both runs complete; the
    hand tracks its goals within the bound the simulated preflight justifies; the robot is sent
    τ − G(q), rate-limited to 1 N·m per tick from 0; compare and the page's Python block work
    on the two folders."""
    monkeypatch.chdir(tmp_path)
    cmds = _page_commands(server.host)
    assert [c[0] for c in cmds] == ["run", "run", "compare"], cmds
    for args in cmds[:2]:
        assert main(args) == 0, capsys.readouterr().err
    capsys.readouterr()
    assert main(cmds[2]) == 0
    compared = capsys.readouterr().out
    assert "joint-space" in compared and "impedance" in compared
    out, simulated = tmp_path / "runs" / "robot", tmp_path / "runs" / "sim"
    for name in ("joint-space", "impedance"):
        trace = load_trace(out / name)
        metrics = json.loads((out / name / "metrics.json").read_text())
        assert trace.complete and len(trace) == 3300
        # the interface's command: τ_d = τ − G(q), changed by at most 1 N·m per tick from the
        # τ_d the robot reports as last received (libfranka's own limiter's rule) and from the
        # last τ_d sent (franka_ros's), the first from 0
        step, base, sent = 1.0 - 1e-6, trace.tau_d_robot, trace.tau_sent
        before = np.vstack([np.zeros((1, sent.shape[1])), sent[:-1]])
        near_robot = base + np.clip(trace.tau_cmd - trace.gravity - base, -step, step)
        want = before + np.clip(near_robot - before, -step, step)
        np.testing.assert_allclose(sent, want, atol=1e-9)
        assert np.abs(sent - base).max() <= step + 1e-12
        assert np.abs(sent - before).max() <= step + 1e-12
        assert np.abs(base[0]).max() == 0.0  # a session starts from τ_d = 0
        # and the robot received what was sent: the τ_d it reports is one of the last few
        # commands (float32 on the wire), mostly the one sent a tick before; on a loaded host
        # a state can be a cycle or two older
        recent = [np.vstack([np.zeros((k, sent.shape[1])), sent[:-k]]) for k in range(1, 6)]
        echoes = np.array([np.abs(base - r).max(axis=1) < 1e-5 for r in recent])
        assert echoes.any(axis=0)[1:].mean() > 0.99, echoes.any(axis=0).mean()
        assert echoes[0].mean() > 0.5, echoes[0].mean()
        assert np.abs(trace.gravity).max() > 10.0  # G is real here, and it is not sent
        # the robot's own measurements are recorded beside the loop's
        assert np.isfinite(trace.tau_robot).all() and np.isfinite(trace.x_robot).all()
        # tracking: the protocol simulator's arm (MuJoCo Menagerie's FR3 and hand, the robot
        # compensating its own gravity) is not kinodyn's model; the realistic simulated FR3 of
        # the preflight bounds what the controller does on a plant unlike its model: within
        # three times its RMS hand error and 2 mm more
        sim = metrics["preflight"]["ee_error_rms_m"]
        assert metrics["ee_error_rms_m"] < 3 * sim + 2e-3, (metrics["ee_error_rms_m"], sim)
        assert metrics["robot"]["model_check"]["position_m"] < 1e-4
        assert metrics["robot"]["model_check"]["mass_matrix_kgm2"] < 1e-9
        # the preflight is the page's simulated run: the same experiment on the same plant
        pre = load_trace(out / name / "preflight")
        assert np.array_equal(pre.q, load_trace(simulated / name).q)
    # the report's section for runs on a robot: each beside its simulated preflight
    assert main(["report", str(out)]) == 0
    text = (out / "report.md").read_text()
    assert "### Runs on a robot" in text
    section = text.split("### Runs on a robot")[1]
    for name in ("joint-space", "impedance"):
        row = next(line for line in section.splitlines() if line.startswith(f"| {name} "))
        m = json.loads((out / name / "metrics.json").read_text())
        rms, pre = 1e3 * m["ee_error_rms_m"], 1e3 * m["preflight"]["ee_error_rms_m"]
        assert f"{rms:.2f} / {pre:.2f}" in row, row
        assert f"shaped {m['robot']['rate_limited_ticks']:,} of 3,300" in row or "unshaped" in row
    # the page's Python block reads the robot run
    block = PAGE.read_text().split("```python\n")[1].split("```")[0]
    exec(compile(block, str(PAGE), "exec"), {})  # noqa: S102
    printed = capsys.readouterr().out
    assert f"{server.host}: 3300 ticks" in printed and "received on the next tick" in printed
    largest = float(printed.split("largest change of τ_d in a tick: ")[1].split()[0])
    assert 0.0 < largest <= 1.0


def test_a_run_the_interface_would_refuse_is_refused_before_anything_is_sent(server, tmp_path):
    """The preflight on the realistic simulated FR3: a law whose first tick jumps τ_d by more
    than 1 N·m (resolved-rate's nullspace term at twice the shipped gain k, the preset's
    D = 2: stable, but too abrupt for the interface) is refused; the robot receives no
    session."""
    before = server.text().count("Motion started")
    out = tmp_path / "runs"
    proc = _kinodyn(["run", "resolved-rate-nullspace", *_on(server.host), *SHORT, "--set",
                     "controller.nullspace_gain=2.0", "--out", str(out), "--no-figures"],
                    tmp_path)  # fmt: skip
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 1, err
    assert "refused before anything was sent to the robot" in err and "torque rate" in err
    metrics = json.loads((out / "resolved-rate-nullspace" / "metrics.json").read_text())
    assert metrics["complete"] is False and metrics["stop_reason"].startswith("refused")
    assert not (out / "resolved-rate-nullspace" / "trace.npz").exists()
    assert (out / "resolved-rate-nullspace" / "preflight" / "trace.npz").is_file()
    assert server.text().count("Motion started") == before  # nothing reached the robot


def test_gains_the_loop_cannot_damp_are_refused_before_the_preflight(server, tmp_path):
    """The Panda's resolved-rate D = 4 on the FR3's lighter wrist: the damping number is over
    2, refused at once (exit 2, nothing written, no simulation, no session)."""
    before = server.text().count("Motion started")
    out = tmp_path / "runs"
    proc = _kinodyn(["run", "resolved-rate-nullspace", *_on(server.host), *SHORT, "--set",
                     "controller.d_gain=4.0", "--out", str(out), "--no-figures"],
                    tmp_path)  # fmt: skip
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 2, err
    assert "damping is unstable in the 1000 Hz loop" in err and "joint7" in err, err
    assert not out.exists() or not list(out.iterdir())
    assert server.text().count("Motion started") == before


def test_a_motion_too_fast_for_the_arm_trips_its_reflex_and_the_run_ends_incomplete(
    server, tmp_path
):
    """Without the preflight, goals 0.6 m apart in 0.3 s: the arm passes the robot's joint
    velocity envelope (or, on a loaded host where ticks bunch, its torque range first), the
    robot stops with a reflex, named on the last line as the robot named it; exit 1, the
    partial run written."""
    import re

    out = tmp_path / "runs"
    fast = ["--set", "goals.positions=[[0.45, 0.25, 0.45], [0.35, -0.35, 0.30]]",
            "--set", "trajectory.segment_duration=0.3", "--set", "plant.fci.preflight=false"]  # fmt: skip
    proc = _kinodyn(["run", "joint-space", *_on(server.host), *fast, "--out", str(out),
                     "--no-figures"], tmp_path)  # fmt: skip
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 1, err
    last = err.strip().splitlines()[-1]
    said = re.match(r"kinodyn: joint-space ended: the robot stopped with a reflex \((\w+);", last)
    assert said and said.group(1) in ("joint_velocity_violation", "tau_J_range_violation"), err
    ended = re.findall(r"Control session ended \((\w+)", server.text())
    assert ended and ended[-1] == said.group(1)  # the reflex the robot itself reported
    assert "Traceback" not in err, err
    trace = load_trace(out / "joint-space")
    assert not trace.complete and 0 < len(trace) < 1000
    assert "reflex" in trace.meta["stop_reason"]
    # it stopped because the arm moved too fast, not before: some joint near its envelope
    assert np.abs(trace.dq).max() > 1.5


def test_a_robot_that_vanishes_mid_run_ends_it_with_exit_1_not_a_hang(env, tmp_path):
    """The robot (its own server here) killed while a run streams to it: libfranka's receive
    times out, the run ends incomplete within seconds, its folder written."""
    host = fci_server.free_loopback()
    with fci_server.Server(env, host, tmp_path / "server.log") as robot:
        out = tmp_path / "runs"
        proc = _kinodyn(["run", "joint-space", *_on(host, "--set", "plant.fci.preflight=false"),
                         *SHORT, "--out", str(out), "--no-figures"], tmp_path)  # fmt: skip
        _await_motions(robot, 2, proc=proc)  # the move to the start, then the run
        time.sleep(0.5)
        robot.kill()
        t0 = time.monotonic()
        _, err = proc.communicate(timeout=60)
    assert proc.returncode == 1, err
    assert time.monotonic() - t0 < 30
    assert "the robot stopped" in err and "Traceback" not in err, err
    trace = load_trace(out / "joint-space")
    assert not trace.complete


def test_ctrl_c_stops_the_robot_cleanly_and_keeps_the_folder(server, tmp_path):
    """Ctrl-C while the arm moves: the session ends with motion finished, the partial run is
    written, exit 130."""
    out = tmp_path / "runs"
    started, ended = (
        server.text().count(w)
        for w in ("Motion started", "Control session ended (motion finished)")
    )
    proc = _kinodyn(["run", "joint-space", *_on(server.host, "--set", "plant.fci.preflight=false"),
                     *SHORT, "--out", str(out), "--no-figures"], tmp_path,
                    start_new_session=True)  # fmt: skip
    _await_motions(server, 2, started, proc=proc)  # the move to the start, then the run
    time.sleep(0.5)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    trace = load_trace(out / "joint-space")
    assert not trace.complete and len(trace) > 0
    time.sleep(0.5)
    assert server.text().count("Control session ended (motion finished)") > ended  # not abandoned


def test_a_start_far_from_the_robot_is_refused_when_moving_is_not_allowed(server, tmp_path, capsys):
    out = tmp_path / "runs"
    args = ["run", "joint-space", *_on(server.host), "--set", 'plant.fci.start="refuse"',
            "--set", "plant.fci.preflight=false", "--set",
            "robot.ready=[0.3, -0.5, 0.2, -2.0, 0.1, 1.6, 0.5]", *SHORT, "--no-figures",
            "--out", str(out), "--quiet"]  # fmt: skip
    assert main(args) in (1, 2)
    err = capsys.readouterr().err
    assert "from the plan's start" in err and "plant.fci.start = 'move'" in err


def test_an_fci_run_needs_an_address_and_refuses_what_a_robot_cannot_do(tmp_path, capsys):
    for extra, message in (
        ([], "plant.address: plant.engine = 'fci' drives a real robot"),
        (["--set", 'plant.address="127.0.0.1"', "--set", 'plant.model="franka"'],
         "plant.model: a real robot is its own model"),
    ):  # fmt: skip
        args = ["run", "joint-space", "--robot", "fr3", "--set", 'plant.engine="fci"', *extra,
                "--out", str(tmp_path / "x")]  # fmt: skip
        assert main(args) == 2
        assert message in capsys.readouterr().err
    args = ["run", "impedance-push", "--robot", "fr3", "--set", 'plant.engine="fci"',
            "--set", 'plant.address="127.0.0.1"', "--out", str(tmp_path / "x")]  # fmt: skip
    assert main(args) == 2
    assert "a real robot ('fci') is pushed by hand" in capsys.readouterr().err

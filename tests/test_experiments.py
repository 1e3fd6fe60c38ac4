"""The experiments as a user runs them: the numbers each issue asks them to show.

Each experiment runs once per test session (module fixtures) with its shipped config.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from kinodyn.loop.trace import load_trace
from kinodyn.study.config import find_experiment, load_config
from kinodyn.study.experiments import RunOptions, replot, run_experiment

pytestmark = pytest.mark.slow  # the study's experiments at full length

QUIET = RunOptions(progress=False)
#: For runs whose numbers are checked, not their pictures (figures cost ~2 s a run).
DATA = RunOptions(progress=False, figures=False)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    return tmp_path_factory.mktemp("runs")


def _run(name, runs, *overrides, out_name=None, options=QUIET):
    cfg = load_config(find_experiment(name), list(overrides))
    if out_name:
        import dataclasses

        cfg = dataclasses.replace(cfg, name=out_name)
    metrics = run_experiment(cfg, runs, options)
    return metrics, runs / cfg.name


@pytest.fixture(scope="module")
def ik_run(runs):
    return _run("ik", runs)


def test_ik_study_table(ik_run):
    metrics, folder = ik_run
    rows = json.loads((folder / "table.json").read_text())
    assert len(rows) == 20  # 10 goals x 2 variants
    for variant in ("plain", "nullspace"):
        m = metrics[variant]
        assert m["reachable_goals"] == [2, 3, 4, 5, 9, 10]
        assert m["unreachable_goals"] == [1, 6, 7, 8]
        assert m["max_error_reachable_m"] <= 1e-5
        assert all(e > 0.05 for e in m["errors_unreachable_m"].values())
    assert (
        metrics["nullspace"]["mean_rest_distance_reachable_rad"]
        < metrics["plain"]["mean_rest_distance_reachable_rad"]
    )
    for name in (
        "table.md",
        "table.csv",
        "figures/ik_reachable_goal2.png",
        "figures/ik_unreachable_goal1.png",
    ):
        assert (folder / name).stat().st_size > 100
    md = (folder / "table.md").read_text()
    assert md.count("\n") == 12 and "| 1 | 1.10, 0.10, 0.45 |" in md


@pytest.fixture(scope="module")
def joint_space_ff(runs):
    return _run("joint-space", runs, "controller.feedforward=true", out_name="joint-space-ff")


def test_joint_space_tracking_with_feedforward_is_tight(joint_space_ff):
    m, folder = joint_space_ff
    assert m["complete"] and m["goals_reached"] == m["goals_total"] == 6
    assert m["joint_error_max_rad"] <= 1e-3
    assert m["torque_saturated_fraction"] == 0.0
    trace = load_trace(folder)
    assert trace.meta["space"] == "joint" and trace.meta["goal_numbers"] == [2, 3, 4, 5, 9, 10]
    # IK goals inside the limits and angles in [-pi, pi] (the seed's normalisation)
    goals_q = trace.q_d[[int(round(t / 1e-3)) - 1 for t in (5.0, 10.0, 15.0)]]
    assert np.all(np.abs(np.delete(goals_q, 5, axis=1)) <= np.pi)


def test_figures_regenerate_from_the_folder_alone(joint_space_ff):
    _, folder = joint_space_ff
    for png in (folder / "figures").glob("*.png"):
        png.unlink()
    paths = replot(folder)
    assert {p.name for p in paths} == {
        "joint_positions.png",
        "joint_velocities.png",
        "ee_positions.png",
        "ee_velocities.png",
        "hand_path.png",
        "errors.png",
        "torques.png",
        "orientation.png",
    }
    assert all(p.stat().st_size > 10_000 for p in paths)


@pytest.fixture(scope="module")
def rr_runs(runs):
    return {
        "plain": _run("resolved-rate", runs, options=DATA)[0],
        "nullspace": _run("resolved-rate-nullspace", runs, options=DATA)[0],
        "seed": _run("resolved-rate-no-gravity", runs, options=DATA)[0],
    }


def test_resolved_rate_tracks_within_2mm_and_sags_without_gravity(rr_runs):
    plain, seed = rr_runs["plain"], rr_runs["seed"]
    assert plain["ee_error_rms_m"] <= 2e-3
    assert plain["straight_line_deviation_max_m"] <= 5e-3  # straight hand lines
    assert seed["ee_error_rms_m"] >= 0.05  # the seed's law sags by centimetres


def test_resolved_rate_nullspace_keeps_tracking_and_nears_the_posture(rr_runs):
    plain, null = rr_runs["plain"], rr_runs["nullspace"]
    assert null["ee_error_rms_m"] <= 1.2 * plain["ee_error_rms_m"]
    assert null["posture_distance_mean_rad"] < 0.95 * plain["posture_distance_mean_rad"]


def test_resolved_rate_near_an_unreachable_goal_stays_bounded(runs):
    m, folder = _run(
        "resolved-rate",
        runs,
        "goals.positions=[[0.45, 0.25, 0.45], [1.10, 0.10, 0.45]]",
        "goals.select='all'",
        out_name="rr-edge",
        options=DATA,
    )
    trace = load_trace(folder)
    assert m["complete"] and np.all(np.isfinite(trace.q)) and np.all(np.isfinite(trace.tau_cmd))
    assert np.all(np.abs(trace.tau_motor) <= np.array([87] * 4 + [12] * 3) + 1e-9)
    assert [g["reached"] for g in m["goals"]] == [True, False]
    assert m["goals"][1]["final_error_m"] > 0.1


@pytest.fixture(scope="module")
def impedance_runs(runs, impedance_study):
    import shutil

    metrics, folder = impedance_study  # the same run the MuJoCo comparison uses
    shutil.copytree(folder, runs / "impedance", dirs_exist_ok=True)
    return {"damped": metrics, "undamped": _run("impedance-no-damping", runs, options=DATA)[0]}


def test_impedance_tracks_within_1mm_with_joint_damping(impedance_runs):
    m = impedance_runs["damped"]
    assert m["ee_error_rms_m"] <= 1e-3 and m["goals_reached"] == 6
    assert m["torque_max_ratio_to_limit"] <= 1.0
    assert m["readiness"]["accepted"], m["readiness"]["first_violation"]  # a real Panda takes it
    assert m["position_limit_ticks_any"] == 0


def test_impedance_without_damping_wanders_in_the_nullspace(impedance_runs):
    d, u = impedance_runs["damped"], impedance_runs["undamped"]
    assert u["joint_path_length_rad"] > 1.5 * d["joint_path_length_rad"]
    assert u["position_limit_ticks_any"] > 1000  # it wanders onto the joint stops
    assert u["posture_distance_mean_rad"] > d["posture_distance_mean_rad"]


@pytest.mark.parametrize("nullspace_damping", [0.0, 2.0])
def test_impedance_at_an_unreachable_goal_settles_at_the_workspace_edge(
    runs, robot, nullspace_damping
):
    goal = [1.10, 0.10, 0.45]
    m, folder = _run(
        "impedance",
        runs,
        f"goals.positions=[{goal}]",
        "goals.select='all'",
        "trajectory.segment_duration=3.0",
        "trajectory.hold=4.0",
        f"controller.nullspace_damping={nullspace_damping}",
        out_name=f"imp-edge-{nullspace_damping}",
        options=DATA,
    )
    trace = load_trace(folder)
    assert m["complete"] and not m["goals"][0]["reached"]
    assert np.all(np.isfinite(trace.q))
    assert np.all(np.abs(trace.tau_motor) <= np.array([87] * 4 + [12] * 3) + 1e-9)
    from kinodyn.ik.solver import IKSolver

    edge = IKSolver(robot).solve(goal).error  # the closest the hand can get
    last = trace.t >= trace.t[-1] - 2.0
    dist = np.linalg.norm(trace.x[last] - goal, axis=1)
    assert np.abs(dist - edge).max() <= 1e-3  # at the edge, not oscillating about it
    if nullspace_damping > 0:  # with the posture damping the self-motion comes to rest too
        assert np.linalg.norm(trace.dq[-1]) <= 1e-3


@pytest.fixture(scope="module")
def push_run(runs):
    return _run("impedance-push", runs)


def test_push_deflection_matches_the_commanded_compliance(push_run):
    m, folder = push_run
    imp = [c for c in m["cases"] if c["controller"] == "impedance"]
    assert len({c["stiffness_N_per_m"] for c in imp}) >= 3 and len({c["force"] for c in imp}) >= 2
    for c in imp:
        assert c["relative_error"] <= 0.01, c["label"]
    for c in (c for c in m["cases"] if c["controller"] == "resolved-rate"):
        assert c["relative_error"] <= 0.01, c["label"]  # its predicted stiffness D·P·(JJᵀ+λI)⁻¹
    assert (folder / "figures" / "push_deflection.png").is_file()


def _md_rows(text: str, header_start: str) -> list[list[str]]:
    """Rows of the Markdown table whose header starts with ``header_start``."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(header_start))
    rows = []
    for line in lines[start + 2 :]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip("|").split("|")])
    return rows


def test_report_numbers_are_the_runs_metrics(
    runs, ik_run, rr_runs, impedance_runs, joint_space_ff, push_run, docs_claims
):
    from kinodyn.study.document import collect_runs
    from kinodyn.study.report import write_report

    _run("joint-space", runs)
    md, page = write_report(runs)
    text = md.read_text()
    summary = _md_rows(text, "| experiment |")
    tracking = [x.name for x in collect_runs(runs) if x.kind == "tracking"]
    shipped = ["joint-space", "resolved-rate", "resolved-rate-nullspace"]
    shipped += ["resolved-rate-no-gravity", "impedance", "impedance-no-damping"]
    assert tracking[:6] == shipped  # the shipped experiments first, in run order
    assert "joint-space-ff" in tracking  # and every other run folder too
    assert [r[0] for r in summary] == tracking
    for row in summary:
        m = json.loads((runs / row[0] / "metrics.json").read_text())
        assert float(row[1]) == pytest.approx(1e3 * m["ee_error_rms_m"], abs=6e-4)
        assert float(row[2]) == pytest.approx(1e3 * m["ee_error_max_m"], abs=6e-4)
        assert float(row[3]) == pytest.approx(1e3 * m["orientation_error_rms_rad"], abs=6e-3)
        assert row[5] == f"{m['goals_reached']}/{m['goals_total']}"
    table = json.loads((runs / "ik" / "table.json").read_text())
    plain = {r["goal"]: r for r in table if r["variant"] == "plain"}
    for row in _md_rows(text, "| goal |"):
        assert float(row[2]) == pytest.approx(plain[int(row[0])]["error_m"], rel=1e-3, abs=1e-12)
    push = json.loads((runs / "impedance-push" / "metrics.json").read_text())
    for row, case in zip(_md_rows(text, "| case |"), push["cases"], strict=True):
        assert row[0] == case["label"]
        assert float(row[1]) == pytest.approx(1e3 * case["deflection_m"], abs=6e-4)
    assert docs_claims.unbacked_report_numbers(runs) == []  # every number, not only tables
    (runs / "report.md").write_text(text.replace("RMS hand error", "RMS hand error 987.65 mm", 1))
    assert len(docs_claims.unbacked_report_numbers(runs)) == 1  # a number no run gives
    (runs / "report.md").write_text(text)
    seed = rr_runs["seed"]["limits"]  # the no-gravity run lies on its stops, and says so
    assert seed["position_limit_ticks_any"] > 25_000
    assert (
        f"{seed['position_limit_ticks_any']:,} of {seed['ticks']:,} ticks had a joint there" in text
    )
    html = page.read_text()  # light: the figures linked from the run folders, and there
    linked = re.findall(r"<img alt='[^']*' src='([^']+)' loading='lazy'>", html)
    assert len(linked) >= 20 and "data:image" not in html
    assert all((runs / src).is_file() for src in linked)
    _, page = write_report(runs, embed=True)  # one file to send: figures inside
    html = page.read_text()
    assert html.count("data:image/png;base64,") >= 20 and "src='ik/" not in html


@pytest.mark.parametrize("mode", ["error", "ctrl-c"])
def test_a_run_that_fails_midway_keeps_its_partial_trace(tmp_path, monkeypatch, capsys, mode):
    from kinodyn.study.cli import main

    error = KeyboardInterrupt() if mode == "ctrl-c" else RuntimeError("solver exploded")
    _break_controllers(monkeypatch, 700, error)
    code = main(["run", "impedance", "--out", str(tmp_path), "--quiet"])
    assert code == (130 if mode == "ctrl-c" else 1)
    err = capsys.readouterr().err
    assert "partial trace is kept" in err and "\n" == err[-1] and err.count("\n") == 1
    trace = load_trace(tmp_path / "impedance")
    assert len(trace) == 700 and not trace.complete
    metrics = json.loads((tmp_path / "impedance" / "metrics.json").read_text())
    assert metrics["complete"] is False and metrics["ticks"] == 700
    assert (tmp_path / "impedance" / "figures" / "ee_positions.png").is_file()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
    from kinodyn.study.report import write_report

    md, _ = write_report(tmp_path)  # a report over an incomplete run says so, it does not crash
    assert "| impedance |" in md.read_text() and "| NO |" in md.read_text()


def test_same_config_and_seed_give_a_bit_identical_trace(tmp_path):
    short = ("trajectory.segment_duration=0.5", "trajectory.hold=0.0")
    data_only = RunOptions(progress=False, figures=False)  # the traces are compared
    _, a = _run("resolved-rate-nullspace", tmp_path / "a", *short, options=data_only)
    _, b = _run("resolved-rate-nullspace", tmp_path / "b", *short, options=data_only)
    ta, tb = load_trace(a), load_trace(b)
    assert ta.arrays.keys() == tb.arrays.keys()
    for name in ta.arrays:
        assert np.array_equal(ta.arrays[name], tb.arrays[name]), name


def test_one_run_stopping_midway_does_not_stop_the_others(tmp_path, monkeypatch, capsys):
    from kinodyn.study.cli import main

    _break_controllers(monkeypatch, 100, RuntimeError("solver exploded"), only="impedance")
    short = ["--set", "trajectory.segment_duration=0.3", "--set", "trajectory.hold=0.0"]
    code = main(["run", "impedance", "joint-space", "--out", str(tmp_path), "--quiet", *short])
    assert code == 1
    assert "going on with the others" in capsys.readouterr().err
    assert load_trace(tmp_path / "impedance").meta["complete"] is False
    assert load_trace(tmp_path / "joint-space").meta["complete"] is True


def test_ik_and_push_figures_regenerate_from_their_folders(ik_run, runs):
    _, ik_folder = ik_run
    names = {p.name for p in replot(ik_folder)}
    assert names == {"ik_reachable_goal2.png", "ik_unreachable_goal1.png"}
    _, push_folder = _run(
        "impedance-push",
        runs,
        "push.duration=0.3",
        "push.average=0.1",
        "push.settle=0.1",
        "push.release=0.1",
        "push.stiffnesses=[850.0]",
        "push.forces=[[0.0, 0.0, -5.0]]",
        out_name="push-short",
    )
    for png in (push_folder / "figures").glob("*.png"):
        png.unlink()
    paths = replot(push_folder)
    assert "push_deflection.png" in {p.name for p in paths}
    assert all(p.is_file() for p in paths)


class _BreaksAfter:
    """Wraps a real controller and raises ``error`` from tick ``ticks + 1`` on."""

    def __init__(self, inner, ticks, error):
        self.inner, self.robot, self.ticks, self.error, self.n = inner, inner.robot, ticks, error, 0

    def torque(self, state, ref):
        self.n += 1
        if self.n > self.ticks:
            raise self.error
        return self.inner.torque(state, ref)


def _break_controllers(monkeypatch, ticks, error, only=None):
    """Make ControllerConfig.build wrap controllers (of type ``only``, or all) in _BreaksAfter."""
    from kinodyn.study.config import ControllerConfig

    real_build = ControllerConfig.build

    def build(self, robot):
        ctrl = real_build(self, robot)
        return _BreaksAfter(ctrl, ticks, error) if only in (None, self.type) else ctrl

    monkeypatch.setattr(ControllerConfig, "build", build)


def _flat(x, path=""):
    """The numbers of a metrics.json by path (its "meta", the configuration, left out)."""
    if isinstance(x, dict):
        return {
            k: v
            for key, item in x.items()
            if key != "meta"
            for k, v in _flat(item, f"{path}.{key}").items()
        }
    if isinstance(x, list):
        return {k: v for i, item in enumerate(x) for k, v in _flat(item, f"{path}.{i}").items()}
    return {path: x} if isinstance(x, int | float) and not isinstance(x, bool) else {}


def test_the_docs_stored_runs_are_what_the_study_gives_today(
    runs, ik_run, rr_runs, impedance_runs, joint_space_ff, push_run, docs_claims
):
    """docs/measured/study.json (the runs the docs' numbers are checked against) is what this
    code gives: every number of every run this module made, to 1e-6. A changed default fails
    here until `python docs/claims.py measure study` is rerun, and then the pages' check names
    every sentence that went stale."""
    stored = json.loads((docs_claims.MEASURED / "study.json").read_text())
    sources = docs_claims.tomllib.loads(docs_claims.SOURCES.read_text())
    chaotic = set(sources["study"].get("host_sensitive", []))
    compared = []
    for name, metrics in stored["runs"].items():
        here = runs / name / "metrics.json"
        if not here.is_file() or (name in chaotic and stored["host"] != docs_claims.host()):
            continue
        ours, theirs = (_flat(m) for m in (json.loads(here.read_text()), metrics))
        assert ours.keys() == theirs.keys(), name
        for key, value in theirs.items():
            assert ours[key] == pytest.approx(value, rel=1e-6, abs=1e-12), f"{name}: {key}"
        compared.append(name)
    assert {"ik", "resolved-rate", "resolved-rate-no-gravity", "impedance"} <= set(compared)

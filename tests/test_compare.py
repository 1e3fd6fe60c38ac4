"""`kinodyn compare`: completeness first, then the largest difference between two numbers."""

from __future__ import annotations

import json
import shutil

import pytest

from kinodyn.study.cli import main
from kinodyn.study.compare import compare


@pytest.fixture(scope="module")
def one_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare") / "runs"
    assert main(["run", "joint-space", "--out", str(out), "--no-figures", "--quiet",
                 "--set", "trajectory.segment_duration=0.2", "--set", "trajectory.hold=0.0",
                 "--set", "goals.positions=[[0.45, 0.15, 0.45]]"]) == 0  # fmt: skip
    return out


def _copy(src, dst, edit):
    shutil.copytree(src, dst)
    path = dst / "joint-space" / "metrics.json"
    metrics = json.loads(path.read_text())
    edit(metrics)
    path.write_text(json.dumps(metrics))
    return dst


def test_a_complete_and_an_incomplete_run_differ_whatever_their_numbers(one_run, tmp_path):
    def cut(m):
        m["complete"] = False
        m["stop_reason"] = (
            "RobotStopped: the robot stopped with a reflex (joint_velocity_violation)"
        )

    b = _copy(one_run, tmp_path / "b", cut)
    run = compare(one_run, b)["runs"]["joint-space"]
    assert run["verdict"] == "differ"
    assert run["why"].startswith("A is complete, B stopped (RobotStopped: the robot stopped")


def test_a_metric_given_on_one_side_only_is_not_the_largest_difference(one_run, tmp_path):
    def robot_like(m):  # a run on a robot has no readiness verdict, and tracks worse
        m.pop("readiness", None)
        m["ee_error_rms_m"] *= 3.0

    b = _copy(one_run, tmp_path / "b", robot_like)
    run = compare(one_run, b)["runs"]["joint-space"]
    assert run["verdict"] == "differ" and run["why"].startswith("RMS hand error"), run["why"]
    # alone, it still makes them differ, and says why
    c = _copy(one_run, tmp_path / "c", lambda m: m.pop("readiness", None))
    run = compare(one_run, c)["runs"]["joint-space"]
    assert run["verdict"] == "differ" and "given for one side only" in run["why"], run["why"]
    assert compare(one_run, one_run)["runs"]["joint-space"]["verdict"] == "agree"


def test_the_sim_to_real_section_computes_each_effects_share_from_ablation_runs(one_run, tmp_path):
    """Runs that differ from a realistic run only in [plant.franka]: the report tables the
    share of the ideal → realistic gap each closes, from their metrics, and names the largest
    single cause (issue 32: the friction, not the delay or the noise)."""
    from kinodyn.study.report import write_report

    runs = tmp_path / "runs"
    runs.mkdir()
    rms = {"ideal": 0.6e-3, "real": 1.1e-3, "no-friction": 0.75e-3, "clean-signals": 1.11e-3}
    franka_off = {"no-friction": {"friction": False},
                  "clean-signals": {"delay_ticks": 0, "noise_q": 0.0, "noise_dq": 0.0}}  # fmt: skip
    for name, value in rms.items():
        folder = runs / name
        shutil.copytree(one_run / "joint-space", folder)
        config = json.loads((folder / "config.json").read_text())
        config["name"] = name
        if name != "ideal":
            config["plant"]["model"] = "franka"
            config["plant"]["franka"] = {**config["plant"]["franka"], **franka_off.get(name, {})}
        (folder / "config.json").write_text(json.dumps(config))
        metrics = json.loads((folder / "metrics.json").read_text())
        (folder / "metrics.json").write_text(json.dumps({**metrics, "ee_error_rms_m": value}))
    md, _ = write_report(runs)
    text = md.read_text()
    section = text.split("#### What makes real differ from ideal")[1].split("###")[0]
    gap = rms["real"] - rms["ideal"]
    for name, label in (("no-friction", "friction"), ("clean-signals", "delay")):
        share = (rms["real"] - rms[name]) / gap
        row = next(line for line in section.splitlines() if line.startswith(f"| {name} "))
        assert label in row and f"{100 * share:.0f} %" in row, row
    assert "The largest single cause measured is the friction: 70 % of the gap." in section


def test_runs_with_no_partner_are_named(one_run, tmp_path):
    """Red team 34.16: compare did not say which runs had no partner on the other side."""
    import shutil

    from kinodyn.study.compare import compare, markdown

    b = tmp_path / "b"
    shutil.copytree(one_run / "joint-space", b / "joint-space")
    shutil.copytree(one_run / "joint-space", b / "extra")
    cfg = json.loads((b / "extra" / "config.json").read_text())
    (b / "extra" / "config.json").write_text(json.dumps({**cfg, "name": "extra"}))
    result = compare(one_run, b)
    assert result["only_in_b"] == ["extra"] and result["only_in_a"] == []
    assert "No partner on the other side (not compared): only in B: `extra`." in markdown(
        result, "A vs B"
    )

"""Grid sweeps: a run folder per point, a table read from them, resume, failures recorded."""

from __future__ import annotations

import csv
import json

import pytest

from kinodyn.cli import main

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
    assert main(["report", str(out)]) == 0  # the points are ordinary run folders


def test_a_failing_point_is_recorded_and_the_others_go_on(tmp_path, capsys, monkeypatch):
    import numpy as np

    from kinodyn.controllers.impedance import ImpedanceController

    original = ImpedanceController.torque

    def breaks_when_soft(self, state, reference):
        tau = original(self, state, reference)
        soft = self.stiffness[0, 0] < 400.0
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
    from kinodyn.sweep import parse_grid, points

    grid = parse_grid(["a.x=[1, 2]", "b.y=[0.1, 0.2, 0.3]"])
    got = points(grid)
    assert len(got) == 6 and got[0] == {"a.x": 1, "b.y": 0.1} and got[-1] == {"a.x": 2, "b.y": 0.3}
    assert len({tuple(p.values()) for p in got}) == 6

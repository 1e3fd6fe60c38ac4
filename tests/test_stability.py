"""Shipped gains are stable on every shipped arm in the explicit 1 kHz loop, an unstable
damping is refused before a run starts (or run and named, on request), and a run at its
limits says so in its headline."""

from __future__ import annotations

import json

import numpy as np
import pytest

from kinodyn.control.base import QUANTITIES, ArmState
from kinodyn.control.stability import STABLE_BELOW, damping_number, joint_damping
from kinodyn.study.cli import main
from kinodyn.study.config import experiment_names, find_experiment, load_config
from kinodyn.study.experiments.tracking import _plan, headline
from kinodyn.study.kinds import RunOptions
from kinodyn.study.presets import preset_names

SHORT = ["--set", "trajectory.segment_duration=0.3", "--set", "trajectory.hold=0.0",
         "--set", "goals.positions=[[0.45, 0.15, 0.45]]", "--no-figures", "--quiet"]  # fmt: skip


def _tracking(name: str, robot: str | None, overrides: tuple[str, ...] = ()):
    cfg = load_config(find_experiment(name), overrides, robot=robot, skip_foreign=True)
    return cfg if cfg.kind == "tracking" else None


@pytest.mark.slow
@pytest.mark.parametrize("preset", preset_names())
def test_every_shipped_tracking_experiment_is_stable_on_every_shipped_arm(preset):
    """The damping number Δt·μ_max(M⁻¹(B + b)) of each experiment's gains (with the preset's
    own) along its plan stays below 2 — the bound the xArm7's resolved-rate broke 15 times
    over with the Panda's D = 4."""
    robot_name = None if preset == "panda" else preset
    checked = {}
    for name in experiment_names():
        try:
            cfg = _tracking(name, robot_name)
        except Exception:  # an experiment that does not apply to this arm (a Panda-only plant)
            continue
        if cfg is None:
            continue
        robot = cfg.build_robot()
        planned = _plan(cfg, robot, RunOptions())
        found = damping_number(cfg.controller.build(robot), robot, planned.plan,
                               cfg.plant.time_step, plant_damping=cfg.plant.joint_damping)  # fmt: skip
        checked[name] = round(found.value, 3)
        assert planned.limits.within, f"{name}: {planned.limits.describe()}"  # red team 34.6
    assert len(checked) >= 8, checked
    unstable = {k: v for k, v in checked.items() if v >= STABLE_BELOW}
    assert unstable == {}, unstable


def test_the_damping_is_read_from_the_law(robot):
    """B = −∂τ/∂q̇ by differences equals the laws' own: resolved-rate D·I, joint-space K_d."""
    from kinodyn.control import JointSpaceController, ResolvedRateController
    from kinodyn.loop.plan import Plan

    q = robot.q_ready + 0.1
    state = ArmState.measure(robot, 0.0, q, np.full(robot.nq, 0.2), QUANTITIES)
    plan = Plan.build(robot, robot.q_ready, q[None], robot.position(q)[None], space="joint",
                      time_step=1e-3, segment_duration=0.5, hold=0.0)  # fmt: skip
    rr = ResolvedRateController(robot, d_gain=3.0)
    np.testing.assert_allclose(joint_damping(rr, robot, state, plan.at(100)),
                               3.0 * np.eye(robot.nq), atol=1e-6)  # fmt: skip
    kd = np.linspace(1.0, 7.0, robot.nq)
    js = JointSpaceController(robot, kp=np.full(robot.nq, 100.0), kd=kd)
    np.testing.assert_allclose(joint_damping(js, robot, state, plan.at(100)), np.diag(kd),
                               atol=1e-6)  # fmt: skip
    # and the number is Δt·λ_max(M⁻¹(D + b)): for D·I, the largest eigenvalue of M⁻¹ scaled
    found = damping_number(rr, robot, plan, 1e-3, ticks=[0], plant_damping=0.5)
    lam = np.linalg.eigvals(np.linalg.inv(robot.mass_matrix(plan.q[0]))).real.max()
    assert found.value == pytest.approx(1e-3 * 3.5 * lam, rel=1e-6)


def test_an_unstable_damping_is_refused_before_anything_is_written(tmp_path, capsys):
    out = tmp_path / "runs"
    code = main(["run", "resolved-rate", "--robot", "xarm7", "--set", "controller.d_gain=4.0",
                 "--out", str(out), *SHORT])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2, err
    line = err.strip().splitlines()[-1]
    assert "unstable in the 1000 Hz loop" in line and "joint7 dominates" in line, line
    assert not (out / "resolved-rate").exists()


def test_warn_runs_it_and_the_headline_names_it(tmp_path, capsys):
    out = tmp_path / "runs"
    code = main(["run", "resolved-rate", "--robot", "xarm7", "--set", "controller.d_gain=4.0",
                 "--set", 'plant.stability="warn"', "--out", str(out), *SHORT[:-1]])  # fmt: skip
    printed = capsys.readouterr().out
    assert code == 0, printed
    metrics = json.loads((out / "resolved-rate" / "metrics.json").read_text())
    assert metrics["stability"]["stable"] is False and metrics["stability"]["joint"] == "joint7"
    assert metrics["stability"]["damping_number"] > 20
    assert "unstable in the 1 kHz loop" in printed


def test_the_headline_names_limits_the_run_sat_at():
    calm = {"ee_error_rms_m": 1e-3, "goals_reached": 6, "goals_total": 6, "complete": True,
            "torque_saturated_fraction": 0.0, "velocity_peak_ratio_to_limit": 0.5}  # fmt: skip
    assert headline(calm) == "RMS hand error 1.00 mm, goals reached 6/6"
    pinned = {**calm, "torque_saturated_fraction": 0.998, "velocity_peak_ratio_to_limit": 45.0}
    assert "torque at its effort limit on 100% of the ticks" in headline(pinned)
    assert "a joint at 4500% of its velocity limit" in headline(pinned)
    # below 1 % of the ticks the headline stays quiet
    assert headline({**calm, "torque_saturated_fraction": 0.005}) == headline(calm)

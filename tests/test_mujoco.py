"""MuJoCo as a second plant: the model agrees with it, it agrees with PyBullet open loop, and
the study's numbers agree across engines."""

from __future__ import annotations

import json

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from kinodyn.model.robot import RobotModel  # noqa: E402
from kinodyn.plants import check_plant_matches_model  # noqa: E402
from kinodyn.plants.mujoco import MuJoCoPlant  # noqa: E402
from kinodyn.plants.pybullet import PyBulletPlant  # noqa: E402

pytestmark = pytest.mark.slow  # the second engine against the first

ARMS = {
    "panda": (None, None),
    "ur5": ("package://ur_description/urdf/ur5_joint_limited_robot.urdf", "tool0"),
    "xarm7": ("package://xarm_description/urdf/xarm7.urdf", "link_eef"),
}


@pytest.mark.parametrize("arm", list(ARMS))
def test_the_model_agrees_with_the_mujoco_plant(arm):
    urdf, ee = ARMS[arm]
    robot = RobotModel(urdf, ee_frame=ee)
    with MuJoCoPlant(urdf, ee_frame=ee) as plant:
        worst = check_plant_matches_model(plant, robot, samples=20, seed=7)
    assert max(worst.values()) <= 1e-9, worst


@pytest.mark.parametrize("b", [0.0, 0.1])
@pytest.mark.parametrize("case", ["hold", "coast", "excite"])
def test_pybullet_and_mujoco_agree_open_loop_over_2_s(robot, b, case):
    """Limits off; hold with τ = G, coast from a velocity with τ = G, excite with τ = G + sines."""
    q0 = robot.q_ready.copy()
    q0[1] = -0.3
    dq0 = np.full(7, 0.3) if case == "coast" else None
    final = []
    for plant in (
        PyBulletPlant(joint_damping=b, joint_limits="off"),
        MuJoCoPlant(joint_damping=b, joint_limits="off"),
    ):
        with plant:
            plant.reset(q0, dq0)
            for i in range(2000):
                s = plant.state()
                tau = robot.gravity(s.q)
                if case == "excite":
                    tau = tau + 2.0 * np.sin(2 * np.pi * 0.3 * np.arange(1, 8) * i * 1e-3)
                plant.step(tau)
            final.append(plant.state().q)
    assert np.abs(final[0] - final[1]).max() <= 1e-6


def test_mujoco_limits_and_stop_torques(robot):
    with MuJoCoPlant(joint_damping=0.1) as plant:
        q = robot.q_ready.copy()
        q[0] = robot.limits.upper[0] - 0.05
        plant.reset(q)
        limit = []
        for _ in range(600):
            s = plant.state()
            tau = robot.gravity(s.q)
            tau[0] += 5.0
            limit.append(plant.step(tau).tau_limit)
        assert abs(plant.state().q[0] - robot.limits.upper[0]) < 0.02  # held near its stop
        assert np.mean(np.array(limit)[-100:, 0]) == pytest.approx(-5.0, abs=0.05)
    with MuJoCoPlant(joint_damping=0.1, joint_limits="off") as plant:
        plant.reset(q)
        for _ in range(600):
            s = plant.state()
            tau = robot.gravity(s.q)
            tau[0] += 5.0
            plant.step(tau)
        assert plant.state().q[0] > robot.limits.upper[0] + 0.05


def test_the_study_agrees_on_both_engines(tmp_path, capsys, impedance_study):
    """The impedance study (b = 0.1): RMS within 1 % across engines; `kinodyn compare` says so."""
    import shutil

    from kinodyn.study.cli import main

    a, b = tmp_path / "pybullet", tmp_path / "mujoco"
    shutil.copytree(impedance_study[1], a / "impedance")  # `kinodyn run impedance`, full length
    mujoco = ["run", "impedance", "--set", "plant.engine=mujoco", "--out", str(b), "--quiet"]
    assert main([*mujoco, "--no-figures"]) == 0  # its numbers are compared, not its figures
    ma = json.loads((a / "impedance" / "metrics.json").read_text())
    mb = json.loads((b / "impedance" / "metrics.json").read_text())
    assert mb["ee_error_rms_m"] == pytest.approx(ma["ee_error_rms_m"], rel=0.01)
    capsys.readouterr()
    assert main(["compare", str(a), str(b), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    run = result["runs"]["impedance"]
    assert run["verdict"] == "agree", run["why"]
    assert run["config_differences"] == {"plant.engine": ["pybullet", "mujoco"]}
    assert main(["report", str(a), "--compare", str(b)]) == 0
    text = (a / "report.md").read_text()
    assert f"## Compared with {b}" in text and "| impedance | agree |" in text

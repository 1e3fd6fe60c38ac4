"""RobotModel: kinematics against the Franka DH table and finite differences; validation."""

from __future__ import annotations

import numpy as np
import pytest

from kinodyn.errors import FrameNotFoundError, InvalidInputError, URDFNotFoundError
from kinodyn.model.robot import PANDA_READY_Q, RobotModel


def _mdh(a: float, d: float, alpha: float, theta: float) -> np.ndarray:
    """Craig's modified DH: Rx(alpha) Tx(a) Rz(theta) Tz(d)."""
    ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
    return np.array(
        [
            [ct, -st, 0.0, a],
            [st * ca, ct * ca, -sa, -d * sa],
            [st * sa, ct * sa, ca, d * ca],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


# Published Franka Emika parameters (modified DH): a [m], d [m], alpha [rad].
DH = [
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -np.pi / 2),
    (0.0, 0.316, np.pi / 2),
    (0.0825, 0.0, np.pi / 2),
    (-0.0825, 0.384, -np.pi / 2),
    (0.0, 0.0, np.pi / 2),
    (0.088, 0.0, np.pi / 2),
]


def dh_tcp(q: np.ndarray) -> np.ndarray:
    X = np.eye(4)
    for (a, d, alpha), qi in zip(DH, q):
        X = X @ _mdh(a, d, alpha, qi)
    X = X @ _mdh(0.0, 0.107, 0.0, 0.0)  # flange
    return X @ _mdh(0.0, 0.1034, 0.0, -np.pi / 4)  # TCP: 0.1034 m out, -pi/4 about z


def test_arm_is_seven_dof_with_urdf_limits(robot):
    assert robot.nq == 7
    assert robot.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
    np.testing.assert_allclose(robot.limits.effort, [87, 87, 87, 87, 12, 12, 12])
    np.testing.assert_allclose(robot.limits.velocity, [2.175] * 4 + [2.61] * 3)
    assert robot.limits.lower[3] == pytest.approx(-3.0718)
    assert robot.limits.upper[5] == pytest.approx(3.7525)
    assert robot.limits.contains(PANDA_READY_Q)
    with pytest.raises(ValueError):
        robot.limits.lower[0] = 0.0  # read-only


def test_fk_matches_franka_dh_table(robot, rng):
    for q in robot.random_configurations(rng, 300):
        X_WE = robot.pose(q)
        X_dh = dh_tcp(q)
        assert np.abs(X_WE[:3, 3] - X_dh[:3, 3]).max() <= 1e-9
        assert np.abs(X_WE[:3, :3] - X_dh[:3, :3]).max() <= 1e-9


def test_jacobian_matches_finite_differences(robot, rng):
    import pinocchio as pin

    h = 1e-6
    for q in robot.random_configurations(rng, 50):
        J = robot.jacobian(q)
        X0 = robot.pose(q)
        J_fd = np.zeros((6, 7))
        for i in range(7):
            dq = np.zeros(7)
            dq[i] = h
            Xp, Xm = robot.pose(q + dq), robot.pose(q - dq)
            J_fd[:3, i] = (Xp[:3, 3] - Xm[:3, 3]) / (2 * h)
            # angular velocity in world axes: log(R+ R-^T) / 2h
            J_fd[3:, i] = pin.log3(Xp[:3, :3] @ Xm[:3, :3].T) / (2 * h)
        assert np.abs(J - J_fd).max() <= 1e-6
        np.testing.assert_allclose(robot.translational_jacobian(q), J[:3])
        p, J3 = robot.position_and_jacobian(q)
        np.testing.assert_allclose(p, X0[:3, 3])
        np.testing.assert_allclose(J3, J[:3])


def test_the_mass_matrix_is_mirrored_from_crbas_upper_triangle_bit_for_bit(robot, rng):
    """M(q) (RobotModel and the state a law reads) is numpy's triu formula's matrix to the bit,
    signed zeros included, whatever crba leaves below the diagonal."""
    import pinocchio as pin

    from kinodyn.control import ArmState
    from kinodyn.model.linalg import symmetric_from_upper

    n = robot.nq
    for k, q in enumerate(robot.random_configurations(rng, 10)):
        M = robot.mass_matrix(q)
        upper = pin.crba(robot.model, robot.data, q).copy()
        want = np.triu(upper) + np.triu(upper, 1).T
        measured = ArmState.measure(robot, 0.0, q, np.zeros(n), ("M",)).M
        assert M.tobytes() == want.tobytes() == measured.tobytes()
        below = np.tril_indices(n, -1)
        upper[below] = rng.normal(size=len(below[0]))  # below the diagonal: not read
        upper[k % n, n - 1] = -0.0  # numpy's formula turns it into +0.0 (x + 0.0)
        want = np.triu(upper) + np.triu(upper, 1).T
        assert symmetric_from_upper(upper).tobytes() == want.tobytes()


def test_dynamics_terms_are_consistent(robot, rng):
    for q in robot.random_configurations(rng, 20):
        dq = rng.normal(size=7)
        ddq = rng.normal(size=7)
        M = robot.mass_matrix(q)
        np.testing.assert_allclose(M, M.T)
        assert np.linalg.eigvalsh(M).min() > 0
        G = robot.gravity(q)
        np.testing.assert_allclose(robot.inverse_dynamics(q, np.zeros(7), np.zeros(7)), G)
        np.testing.assert_allclose(
            robot.inverse_dynamics(q, dq, ddq), M @ ddq + robot.nonlinear_effects(q, dq), atol=1e-9
        )


def test_any_frame_by_name_and_unknown_frame_lists_valid(robot):
    q = PANDA_READY_Q
    assert robot.position(q, "panda_link0")[2] == pytest.approx(0.0)
    assert robot.position(q, "panda_joint2")[2] == pytest.approx(0.333)
    with pytest.raises(FrameNotFoundError) as err:
        robot.position(q, "panda_hnd")
    assert "panda_hand_tcp" in str(err.value) and "panda_hnd" in str(err.value)
    with pytest.raises(FrameNotFoundError):
        RobotModel(ee_frame="gripper")


@pytest.mark.parametrize(
    "bad",
    [np.zeros(6), np.zeros((7, 1)), [0, 0, 0, np.nan, 0, 0, 0], [np.inf] * 7, "seven", None],
)
def test_bad_configuration_is_rejected_with_shape_or_value(robot, bad):
    with pytest.raises(InvalidInputError) as err:
        robot.gravity(bad)
    assert "q:" in str(err.value)


def test_missing_urdf_is_a_clear_error(tmp_path):
    with pytest.raises(URDFNotFoundError) as err:
        RobotModel(tmp_path / "nope.urdf")
    assert "nope.urdf" in str(err.value)


def test_model_from_another_urdf_path(robot, tmp_path):
    """A user URDF is accepted (here a copy of the Panda with the meshes path intact)."""
    copy = tmp_path / "my_panda.urdf"
    copy.write_text(robot.urdf_path.read_text())
    other = RobotModel(copy)
    np.testing.assert_allclose(other.position(PANDA_READY_Q), robot.position(PANDA_READY_Q))
    with pytest.raises(InvalidInputError, match="arm joints"):
        RobotModel(copy, arm_joints=["panda_joint1", "elbow"])


def test_import_kinodyn_does_not_load_pybullet_or_matplotlib():
    import subprocess
    import sys

    code = (
        "import sys, kinodyn; kinodyn.RobotModel; "
        "print(any(m.startswith(('pybullet', 'matplotlib')) for m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_a_non_finite_locked_position_is_refused_by_name():
    """Red team 33.15: a NaN in locked_positions was accepted by the library."""
    import math

    from kinodyn import RobotModel
    from kinodyn.errors import InvalidInputError

    with pytest.raises(InvalidInputError, match=r"locked_positions\['panda_finger_joint1'\]"):
        RobotModel(locked_positions={"panda_finger_joint1": math.nan})


def test_a_presets_gains_are_checked_even_for_controllers_the_run_does_not_use(tmp_path, capsys):
    """Red team 33.15: a misspelt gain in a preset's [controllers.resolved-rate] went unseen
    until a resolved-rate run; now any run with the preset refuses it, by file and table."""
    from kinodyn.study.cli import main
    from kinodyn.study.presets import ROBOTS_DIR

    text = (ROBOTS_DIR / "xarm7.toml").read_text()
    assert "\nd_gain = " in text
    bad = tmp_path / "xarm7-typo.toml"
    bad.write_text(text.replace("\nd_gain = ", "\nd_gian = ").replace(
        'file = "xarm7-goals.csv"', f'file = "{ROBOTS_DIR / "xarm7-goals.csv"}"'))  # fmt: skip
    out = tmp_path / "runs"
    assert main(["run", "joint-space", "--robot", str(bad), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "[controllers.resolved-rate]" in err and "unknown key 'd_gian'" in err, err
    assert not out.exists()

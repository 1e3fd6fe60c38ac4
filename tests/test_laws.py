"""Every law and plant formula of the package, written once as a compiled function, against its
independent oracle (tests/oracles.py: plain numpy on Pinocchio, from the papers and franka_ros)
on random states of every shipped arm; and the list of where each one lives."""

from __future__ import annotations

import numpy as np
import oracles
import pytest

from kinodyn.control import (
    ArmState,
    ImpedanceController,
    JointSpaceController,
    OperationalSpaceController,
    PoseImpedanceController,
    Reference,
    ResolvedRateController,
)
from kinodyn.model.robot import RobotModel
from kinodyn.model.signals import measured, rate_limited
from kinodyn.plants.torque_path import (
    armature_engine_torque,
    friction_torque,
    joint_torque,
    motor_torque,
)
from kinodyn.study.presets import load_preset

PRESETS = ("panda", "ur5", "xarm7")
#: States per arm and case: enough to cover the workspace, cheap (a law is a few µs).
SAMPLES = 40


def _robot(preset: str) -> RobotModel:
    r = load_preset(preset).robot
    return RobotModel(
        r.get("urdf") or None,
        ee_frame=r.get("ee_frame") or None,
        arm_joints=tuple(r.get("arm_joints", ())) or None,
        ready=tuple(r.get("ready", ())) or None,
    )


@pytest.fixture(scope="module", params=PRESETS)
def arm(request) -> RobotModel:
    return _robot(request.param)


def _cases(robot, rng):
    """Random (state, reference, reference as a dict) near and far from the goal."""
    n = robot.nq
    for q in robot.random_configurations(rng, SAMPLES, margin=0.1):
        dq = rng.normal(scale=0.5, size=n)
        q_d = q + rng.normal(scale=0.2, size=n)
        X_d = robot.pose(q_d)
        ref = {
            "q": q_d, "dq": rng.normal(size=n), "ddq": rng.normal(size=n),
            "p": X_d[:3, 3].copy(), "dp": rng.normal(scale=0.1, size=3),
            "ddp": rng.normal(size=3), "R": X_d[:3, :3].copy(),
            "w": rng.normal(scale=0.2, size=3), "dw": rng.normal(size=3),
        }  # fmt: skip
        yield q, dq, Reference(**ref), ref


def _close(got, want, scale=1.0):
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * scale)


def _state(robot, controller, q, dq):
    return ArmState.measure(robot, 0.0, q, dq, controller.reads, robot.model.createData())


def test_joint_space_law(arm, rng):
    n = arm.nq
    kp, kd = rng.uniform(10, 300, n), rng.uniform(1, 20, n)
    for feedforward in (False, True):
        ctrl = JointSpaceController(arm, kp=kp, kd=kd, feedforward=feedforward)
        for q, dq, ref, r in _cases(arm, rng):
            want = oracles.joint_space(arm, q, dq, r["q"], r["dq"], r["ddq"], kp, kd, feedforward)
            _close(ctrl.torque(_state(arm, ctrl, q, dq), ref), want, 100)


def test_resolved_rate_law(arm, rng):
    per_joint = tuple(rng.uniform(0.1, 5.0, arm.nq))
    for k, D in ((0.0, 3.0), (2.0, 3.0), (2.0, per_joint)):
        rest = arm.q_ready + 0.1
        ctrl = ResolvedRateController(arm, p_gain=25.0, d_gain=D, damping=1e-3,
                                      nullspace_gain=k, rest_posture=rest)  # fmt: skip
        for q, dq, ref, r in _cases(arm, rng):
            want = oracles.resolved_rate(arm, q, dq, r["p"], r["dp"], 25.0, np.asarray(D),
                                         1e-3, True, k, rest)  # fmt: skip
            _close(ctrl.torque(_state(arm, ctrl, q, dq), ref), want, 100)


def test_impedance_law(arm, rng):
    P = np.diag([800.0, 900.0, 1000.0])
    P[0, 1] = P[1, 0] = 50.0
    for kn, dn in ((0.0, 0.0), (10.0, 1.0)):
        rest = arm.q_ready
        ctrl = ImpedanceController(arm, stiffness=P, damping=12.0, nullspace_stiffness=kn,
                                   nullspace_damping=dn, pinv_damping=1e-3)  # fmt: skip
        for q, dq, ref, r in _cases(arm, rng):
            want = oracles.impedance(arm, q, dq, r["p"], r["dp"], P, 12.0 * np.eye(3), True,
                                     kn, dn, rest, 1e-3)  # fmt: skip
            _close(ctrl.torque(_state(arm, ctrl, q, dq), ref), want, 100)


@pytest.mark.parametrize(
    ("quaternion", "coriolis", "gravity"),
    [(True, True, True), (False, True, True), (True, False, True), (True, True, False)],
)
def test_pose_impedance_law(arm, rng, quaternion, coriolis, gravity):
    ctrl = PoseImpedanceController(
        arm, translational_stiffness=(300.0, 200.0, 250.0), rotational_stiffness=15.0,
        nullspace_stiffness=2.0, orientation_error="quaternion" if quaternion else "log",
        coriolis_compensation=coriolis, gravity_compensation=gravity,
    )  # fmt: skip
    g = ctrl.packed
    for q, dq, ref, r in _cases(arm, rng):
        want = oracles.pose_impedance(arm, q, dq, r, g.K, g.D, 2.0, 2.0 * np.sqrt(2.0), arm.q_ready,
                                      0.04, quaternion, coriolis, gravity)  # fmt: skip
        _close(ctrl.torque(_state(arm, ctrl, q, dq), ref), want, 100)


def test_pose_impedance_is_franka_ros_update_with_the_quaternion_error(arm, rng):
    """franka_ros's cartesian_impedance_example_controller (0.7.0 on), transcribed in the
    oracle from its update(): a set point (no reference velocity), D = 2√K, D_n = 2√K_n and
    the SVD-damped pseudo-inverse with λ = 0.2; the simulated arm adds G, as the robot does."""
    ctrl = PoseImpedanceController(arm, translational_stiffness=200.0, rotational_stiffness=10.0,
                                   nullspace_stiffness=0.5, orientation_error="quaternion")  # fmt: skip
    K, D = ctrl.packed.K, ctrl.packed.D
    for q, dq, ref, r in _cases(arm, rng):
        still = ref._replace(dp=np.zeros(3), w=np.zeros(3))
        want = oracles.franka_ros_impedance(arm, q, dq, r["p"], r["R"], K, D, 0.5, arm.q_ready)
        np.testing.assert_allclose(D, 2.0 * np.diag(np.sqrt(np.diag(K))), rtol=1e-12)
        _close(ctrl.torque(_state(arm, ctrl, q, dq), still), want, 100)


@pytest.mark.parametrize("task", ["pose", "position"])
def test_operational_space_law(arm, rng, task):
    ctrl = OperationalSpaceController(arm, position_gain=150.0, orientation_gain=100.0,
                                      task=task, nullspace_gain=10.0)  # fmt: skip
    g = ctrl.packed
    for q, dq, ref, r in _cases(arm, rng):
        want = oracles.osc(arm, q, dq, r, g.K_p, g.K_d, g.m, 10.0, 2.0 * np.sqrt(10.0),
                           arm.q_ready, True)  # fmt: skip
        _close(ctrl.torque(_state(arm, ctrl, q, dq), ref), want, 1e4)


def test_torque_path_formulas(arm, rng):
    n = arm.nq
    effort = rng.uniform(5, 100, n)
    b = rng.uniform(0, 1, n)
    phi = np.vstack([rng.uniform(0.2, 1.3, n), rng.uniform(5, 17, n), rng.uniform(-0.05, 0.05, n)])
    for q, dq, _, _ in _cases(arm, rng):
        cmd = rng.normal(scale=80.0, size=n)
        motor, applied = oracles.torque_path(cmd, effort, b, dq, phi)
        np.testing.assert_array_equal(motor_torque(cmd, effort), motor)
        _close(joint_torque(motor, b, dq, phi), applied)
        _close(friction_torque(dq, phi), oracles.friction(dq, *phi))
        no_friction = joint_torque(motor, b, dq, np.zeros((0, n)))
        np.testing.assert_array_equal(no_friction, oracles.torque_path(cmd, effort, b, dq)[1])
        M, h = oracles.mass(arm, q), oracles.nonlinear(arm, q, dq)
        J = oracles.kinematics(arm, q, dq)[2][:3]
        f, a = rng.normal(scale=10, size=3), np.full(n, 0.1)
        want = oracles.armature_engine_torque(applied, h, M, J.T @ f, a)
        _close(armature_engine_torque(applied, h, M, J, f, a), want, 100)


def test_signal_path_formulas(arm, rng):
    n = arm.nq
    for _ in range(SAMPLES):
        tau, last = rng.normal(scale=20, size=n), rng.normal(scale=20, size=n)
        step = rng.uniform(0.1, 5.0)
        np.testing.assert_array_equal(rate_limited(tau, last, step),
                                      oracles.rate_limited(tau, last, step))  # fmt: skip
        x, z = rng.normal(size=n), rng.normal(size=n)
        np.testing.assert_array_equal(measured(x, 1e-3, z), x + 1e-3 * z)


#: Where each law and formula lives: one place each (the table docs/reference.md shows).
ONE_PLACE = {
    "joint-space PD + G (+ feedforward)": "kinodyn.control.joint_space:joint_space_law",
    "resolved rate": "kinodyn.control.resolved_rate:resolved_rate_law",
    "Cartesian impedance": "kinodyn.control.impedance:impedance_law",
    "6D impedance (franka_ros)": "kinodyn.control.pose_impedance:pose_impedance_law",
    "operational-space control": "kinodyn.control.osc:osc_law",
    "projected posture torque": "kinodyn.control.terms:projected_posture",
    "orientation error": "kinodyn.control.terms:orientation_error",
    "damped pseudo-inverse": "kinodyn.model.linalg:damped_pinv",
    "torque-rate limit": "kinodyn.model.signals:rate_limited",
    "encoder noise": "kinodyn.model.signals:measured",
    "effort limits": "kinodyn.plants.torque_path:motor_torque",
    "damping and friction": "kinodyn.plants.torque_path:joint_torque",
    "Gaz et al. friction": "kinodyn.plants.torque_path:friction_torque",
    "armature correction": "kinodyn.plants.torque_path:armature_engine_torque",
    "PyBullet step": "kinodyn.plants.c_api.bullet:step_engine",
    "MuJoCo step": "kinodyn.plants.c_api.mujoco:step_engine",
}


def test_the_reference_page_lists_each_law_where_it_lives():
    import re
    from pathlib import Path

    page = (Path(__file__).resolve().parents[1] / "docs" / "reference.md").read_text()
    rows = dict(re.findall(r"^\| ([^|]+?) \| `([\w.:]+)` \|$", page, re.M))
    assert rows == ONE_PLACE


def test_each_law_and_formula_lives_in_one_place():
    """Each is a compiled function of its module, and its defining line occurs once in the
    package (no second implementation under another name: the old numpy mirrors are gone)."""
    import importlib
    import inspect
    from pathlib import Path

    import kinodyn

    package = Path(kinodyn.__file__).parent
    sources = {p: p.read_text() for p in package.rglob("*.py")}
    for what, where in ONE_PLACE.items():
        module, name = where.split(":")
        fn = getattr(importlib.import_module(module), name)
        assert callable(getattr(fn, "py_func", None)), f"{what}: {where} is not compiled"
        body = inspect.getsource(fn.py_func)
        key = next(
            line.strip() for line in body.splitlines()[1:] if "=" in line or "return" in line
        )
        holders = [str(p.relative_to(package)) for p, s in sources.items() if key in s]
        assert len(holders) == 1, (what, key, holders)
    for old in ("compiled_torque", "motor_and_joint_torques", "add_projected_posture_into",
                "orientation_error_into", "add_coriolis_gravity_into"):  # fmt: skip
        assert not [p for p, s in sources.items() if f"def {old}" in s], old

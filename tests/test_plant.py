"""PyBulletPlant: agreement with the Pinocchio model, energy bookkeeping, saturation, errors."""

from __future__ import annotations

import numpy as np
import pytest

from kinodyn.errors import FrameNotFoundError, InvalidInputError, URDFNotFoundError
from kinodyn.model.robot import PANDA_READY_Q
from kinodyn.plants.pybullet import PyBulletPlant


def test_model_and_plant_agree_at_200_configurations(robot, plant, rng):
    zero = np.zeros(7)
    worst = np.zeros(4)
    for q in robot.random_configurations(rng, 200):
        plant.reset(q)
        errors = [
            np.abs(plant.frame_position() - robot.position(q)).max(),
            np.abs(plant.translational_jacobian(q) - robot.translational_jacobian(q)).max(),
            np.abs(plant.inverse_dynamics(q, zero, zero) - robot.gravity(q)).max(),
            np.abs(plant.mass_matrix(q) - robot.mass_matrix(q)).max(),
        ]
        worst = np.maximum(worst, errors)
    assert worst[0] <= 1e-6, f"FK differs by {worst[0]:.3g} m"
    assert worst[1] <= 1e-6, f"Jacobian differs by {worst[1]:.3g}"
    assert worst[2] <= 1e-6, f"gravity differs by {worst[2]:.3g} N·m"
    assert worst[3] <= 1e-6, f"mass matrix differs by {worst[3]:.3g} kg·m²"


def _simulate_gravity_compensated(robot, plant, q0, dq0, seconds):
    plant.reset(q0, dq0)
    steps = round(seconds / plant.time_step)
    dissipated = 0.0
    for _ in range(steps):
        s = plant.state()
        plant.step(robot.gravity(s.q), s.dq)
        dissipated += float(plant.joint_damping @ (s.dq * s.dq)) * plant.time_step
    return plant.state(), dissipated


def _kinetic(robot, s):
    return 0.5 * s.dq @ robot.mass_matrix(s.q) @ s.dq


@pytest.mark.parametrize(
    "q0",
    [
        PANDA_READY_Q,
        np.array([0.5, 0.3, -0.4, -1.8, 0.6, 2.2, -0.3]),
        np.array([-1, -1, 1, -2.5, -1, 1, 1.0]),
    ],
)
def test_gravity_compensation_holds_the_arm_still(robot, plant, q0):
    plant.joint_damping = 0.0
    s, _ = _simulate_gravity_compensated(robot, plant, q0, None, 5.0)
    assert s.t == pytest.approx(5.0)
    assert np.abs(s.q - q0).max() <= 1e-6


def test_no_hidden_damping_kinetic_energy_is_preserved(robot, plant):
    plant.joint_damping = 0.0
    dq0 = np.array([0.3, -0.2, 0.25, 0.2, -0.3, 0.3, 0.4])
    s0 = plant.reset(PANDA_READY_Q, dq0)
    s, _ = _simulate_gravity_compensated(robot, plant, PANDA_READY_Q, dq0, 1.0)
    assert abs(_kinetic(robot, s) / _kinetic(robot, s0) - 1.0) <= 5e-3


def test_joint_damping_dissipates_exactly_b_dq_squared(robot, plant):
    plant.joint_damping = 0.5
    try:
        dq0 = np.array([0.3, -0.2, 0.25, 0.2, -0.3, 0.3, 0.4])
        s0 = plant.reset(PANDA_READY_Q, dq0)
        s, dissipated = _simulate_gravity_compensated(robot, plant, PANDA_READY_Q, dq0, 1.0)
        lost = _kinetic(robot, s0) - _kinetic(robot, s)
        assert lost > 0.1 * _kinetic(robot, s0)  # the damping really acts
        assert lost == pytest.approx(dissipated, rel=0.01)
    finally:
        plant.joint_damping = 0.0


def test_commanded_torque_saturates_at_effort_limits(plant):
    plant.joint_damping = 0.0
    plant.reset(PANDA_READY_Q)
    tau = np.zeros(7)
    tau[0], tau[6] = 1000.0, -50.0
    plant.step(tau)
    assert plant.last_tau_cmd[0] == 1000.0
    assert plant.last_tau_motor[0] == 87.0 and plant.last_tau_applied[0] == 87.0
    assert plant.last_tau_motor[6] == -12.0


def test_external_force_pushes_the_hand(robot, plant):
    plant.joint_damping = 0.0
    plant.reset(PANDA_READY_Q)
    plant.set_external_force([0.0, 0.0, -20.0])
    for _ in range(50):
        s = plant.state()
        plant.step(robot.gravity(s.q), s.dq)
    plant.set_external_force(None)
    assert plant.frame_position()[2] < robot.position(PANDA_READY_Q)[2] - 1e-4


def test_camera_image_is_headless_rgb(plant):
    plant.reset(PANDA_READY_Q)
    img = plant.camera_image(80, 60)
    assert img.shape == (60, 80, 3) and img.dtype == np.uint8
    assert img.std() > 5  # the arm is in the picture, not a blank frame


def test_pictures_show_the_simulated_pose_and_never_change_the_simulation(robot):
    """Headless, pictures come from a drawn-only copy of the arm: a run that takes a picture
    every 10 ticks is bit-identical to one that takes none, and each picture shows the pose
    the arm has at that tick (as a fresh plant reset to it draws it)."""
    q0 = np.array(PANDA_READY_Q)

    def swing(take_pictures: bool) -> tuple[np.ndarray, list[np.ndarray]]:
        with PyBulletPlant(joint_damping=0.1) as p:
            p.reset(q0)
            pictures, qs = [], []
            for i in range(100):  # falls under 20 % of gravity compensation
                s = p.state()
                p.step(0.2 * robot.gravity(s.q))
                qs.append(p.state().q)
                if take_pictures and i % 10 == 9:
                    pictures.append((p.state().q, p.camera_image(96, 72)))
            return np.array(qs), pictures

    plain, _ = swing(False)
    pictured, pictures = swing(True)
    assert np.array_equal(plain, pictured)
    assert np.abs(pictures[-1][0] - q0).max() > 0.05  # the arm moved between pictures
    with PyBulletPlant() as fresh:
        for q, image in (pictures[0], pictures[-1]):
            fresh.reset(q)
            assert np.array_equal(fresh.camera_image(96, 72), image)
    assert not np.array_equal(pictures[0][1], pictures[-1][1])


def test_bad_plant_input_is_rejected(plant, tmp_path):
    with pytest.raises(InvalidInputError, match="joint_damping"):
        PyBulletPlant(joint_damping=-0.1)
    with pytest.raises(InvalidInputError, match="time_step"):
        PyBulletPlant(time_step=0.0)
    with pytest.raises(InvalidInputError, match="mode"):
        PyBulletPlant(mode="headless")  # type: ignore[arg-type]
    with pytest.raises(URDFNotFoundError):
        PyBulletPlant(tmp_path / "missing.urdf")
    with pytest.raises(InvalidInputError, match=r"tau: expected shape \(7,\)"):
        plant.step(np.zeros(9))
    with pytest.raises(InvalidInputError, match="finite"):
        plant.step([0, 0, np.nan, 0, 0, 0, 0])
    with pytest.raises(FrameNotFoundError, match="panda_hand_tcp"):
        plant.set_external_force([1, 0, 0], frame="wrist")


def test_plant_from_another_urdf_path(robot, tmp_path):
    copy = tmp_path / "my_panda.urdf"
    copy.write_text(robot.urdf_path.read_text())
    with PyBulletPlant(copy) as other:
        other.reset(PANDA_READY_Q)
        np.testing.assert_allclose(other.frame_position(), robot.position(PANDA_READY_Q), atol=1e-6)
    with pytest.raises(InvalidInputError, match="arm joints"):
        PyBulletPlant(copy, arm_joints=["panda_joint1", "elbow"])


def _drive_into_the_stops(robot, plant, rng, ticks=1200):
    """Steps with gravity compensation, joint 4 pushed towards a stop and back, joint 6
    shaken, and an external force on the hand for a while (that step takes pybullet's Python
    API): every state and step result, in order."""
    plant.joint_damping = 0.2
    plant.reset(PANDA_READY_Q)
    out = []
    for i in range(ticks):
        s = plant.state()
        tau = robot.gravity(s.q) + rng.normal(0.0, 2.0, 7)
        tau[3] += 40.0 if i < ticks // 2 else -40.0
        tau[5] += 8.0 * np.sin(0.05 * i)
        if 100 <= i < 160:
            tau[6] += 30.0  # beyond its 12 N·m: saturated
        plant.set_external_force([0.0, 15.0, -10.0] if 300 <= i < 340 else None)
        res = plant.step(tau)
        out.append((s.t, s.q, s.dq, res.tau_cmd, res.tau_motor, res.tau_applied, res.tau_limit))
    return out


@pytest.mark.parametrize("joints", ["rigid", "armature and friction"])
def test_c_api_steps_give_the_python_apis_numbers_bit_for_bit(robot, joints):
    """The compiled engine step against pybullet's Python calls, on the rigid arm and on one
    with a joint model (Gaz et al.'s friction, and armature: its correction changes the
    torque the engine receives)."""
    from kinodyn.plants.franka import GAZ_2019_FRICTION, MENAGERIE_ARMATURE, JointModel
    from kinodyn.plants.pybullet import PyBulletPlant

    def Plant():
        if joints == "rigid":
            return PyBulletPlant()
        return PyBulletPlant(joint_model=JointModel(MENAGERIE_ARMATURE, GAZ_2019_FRICTION))

    with Plant() as through_c, Plant() as through_python:
        through_python.C_API_STEPS = False
        if through_c.stepping != "C API":
            pytest.skip(through_c.stepping)
        assert through_python.stepping == "Python API: C_API_STEPS is off"
        a = _drive_into_the_stops(robot, through_c, np.random.default_rng(7))
        b = _drive_into_the_stops(robot, through_python, np.random.default_rng(7))
    stops = 0
    for tick_a, tick_b in zip(a, b):
        assert tick_a[0] == tick_b[0]
        for x, y in zip(tick_a[1:], tick_b[1:]):
            assert np.array_equal(x, y)
        stops += bool(np.any(tick_a[-1]))
    assert len(a) == len(b) == 1200
    assert stops > 100  # the stops' torque path was taken, on both sides of a stop
    assert sum(t[4][6] == 12.0 for t in a) == 60  # and the saturation
    assert a[-1][1][3] != a[0][1][3]  # and the arm moved


def test_a_closed_plant_does_not_step_through_a_stale_handle(robot):
    from kinodyn.errors import BackendError

    p = PyBulletPlant()
    p.reset(PANDA_READY_Q)
    p.step(robot.gravity(PANDA_READY_Q))  # the engine access is set up on the first step
    assert p.state().t == p.time_step
    p.close()
    assert p.stepping == "Python API: the plant is closed"
    with pytest.raises(BackendError, match="closed"):
        p.step(np.zeros(7))


class _LateStartRobot:
    """A robot session that judges torque commands as franka-sim does (``controller_torque_
    discontinuity`` over 1,000 N·m/s): against the last command it *recorded*, over the cycles
    since; a command that misses its cycle is applied (the state's ``tau_J_d`` follows it) but
    not recorded, and until one is recorded the reference is the session's start (0) over one
    cycle. Here the first ``late`` commands of every session miss their cycle."""

    def __init__(self, q: np.ndarray, late: int) -> None:
        from types import SimpleNamespace

        self.q, self.late = q, late
        self._state = SimpleNamespace(q=q.tolist(), dq=[0.0] * 7, tau_J=[0.0] * 7,
                                      tau_J_d=[0.0] * 7, O_T_EE=np.eye(4).reshape(-1).tolist(),
                                      time=None, robot_mode="kIdle")  # fmt: skip

    def read_once(self):
        return self._state

    def start_torque_control(self):
        self._ref, self._recorded_at, self._id, self._commands = np.zeros(7), None, 0, 0
        return self

    def readOnce(self):  # noqa: N802 (pylibfranka's name)
        self._id += 1
        return self._state, None

    def writeOnce(self, torques):  # noqa: N802 (pylibfranka's name)
        tau = np.asarray(torques.tau_J, dtype=float)
        cycles = 1 if self._recorded_at is None else self._id - self._recorded_at
        rate = np.abs(tau - self._ref).max() / (cycles * 1e-3)
        if rate > 1000.0:
            raise RuntimeError(
                f'Move command aborted: motion aborted by reflex! ["controller_torque_'
                f'discontinuity"] ({rate:.1f} N·m/s)'
            )
        self._commands += 1
        self._state.tau_J_d = tau.tolist()  # applied, whether in time or not
        if self._commands > self.late:  # in time: the robot's reference from now on
            self._ref, self._recorded_at = tau, self._id


def test_an_fci_session_whose_first_commands_miss_their_cycle_is_not_stopped(monkeypatch):
    """The law asks for 1.5 N·m more than gravity at once (the rate limit spreads it over two
    ticks); the session's first two commands miss their cycle. The plant's opening zeros make
    the robot's reference 0 before the law speaks: no reflex. Without them (PRIME_TICKS = 0)
    the robot judges the second tick's command against the start: the reflex the CI saw."""
    pytest.importorskip("pylibfranka", reason="the robot bridge: pip install -e '.[robot]'")
    from kinodyn.plants import fci
    from kinodyn.study.presets import load_preset

    arm = load_preset("fr3").robot
    ready = np.asarray(arm["ready"], dtype=float)

    def run() -> np.ndarray:
        plant = fci.FciPlant(arm["urdf"], address="fake", ee_frame=arm["ee_frame"],
                             arm_joints=arm["arm_joints"])  # fmt: skip
        plant._robot = _LateStartRobot(ready, late=2)
        plant.reset(ready)
        offset = np.array([0.0, 1.5, 0.0, 0.0, 0.0, 0.0, 0.0])
        for _ in range(4):
            plant.step(plant.model.gravity(ready) + offset)
        sent = plant.records()["tau_sent"]
        plant._robot = None
        return sent

    sent = run()
    np.testing.assert_allclose(sent[-1, 1], 1.5, atol=1e-9)  # the law's torque reached
    monkeypatch.setattr(fci, "PRIME_TICKS", 0)
    with pytest.raises(fci.RobotStopped, match="controller_torque_discontinuity"):
        run()

"""The compiled closed loop: its controller mirrors equal torque(), its runs equal the Python
loop's to rounding, its joint-stop torques are the plant's, and it refuses what it cannot run."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from kinodyn.control import (
    ImpedanceController,
    JointSpaceController,
    OperationalSpaceController,
    PoseImpedanceController,
    ResolvedRateController,
)
from kinodyn.control.base import ArmState, Reference, TorqueRateLimited
from kinodyn.errors import SimulationError
from kinodyn.loop.compiled import _reads, chain_state, why_not_compiled, work_arrays
from kinodyn.loop.plan import Plan
from kinodyn.loop.runner import run_closed_loop
from kinodyn.model.chain import KinematicChain
from kinodyn.model.robot import RobotModel
from kinodyn.model.rotations import exp_so3
from kinodyn.study.presets import load_preset

pytestmark = pytest.mark.slow  # compiles every law's loop

MIRRORED = [
    lambda r: JointSpaceController(r, kp=np.linspace(50, 120, r.nq), kd=np.linspace(2, 9, r.nq)),
    lambda r: ResolvedRateController(r),
    lambda r: ResolvedRateController(r, p_gain=12.0, gravity_compensation=False, damping=0.02),
    lambda r: ResolvedRateController(r, nullspace_gain=3.0, rest_posture=r.q_ready + 0.2),
    lambda r: ImpedanceController(r),
    lambda r: ImpedanceController(
        r,
        stiffness=[[800, 50, 0], [50, 600, 20], [0, 20, 900]],
        damping=[5.0, 7.0, 9.0],
        gravity_compensation=False,
    ),
    lambda r: ImpedanceController(
        r, nullspace_stiffness=4.0, nullspace_damping=0.5, pinv_damping=0.01
    ),
    lambda r: ImpedanceController(r, nullspace_damping=1.0),
    lambda r: JointSpaceController(r, kp=80.0, kd=3.0, feedforward=True),
    lambda r: PoseImpedanceController(r),
    lambda r: PoseImpedanceController(
        r, orientation_error="quaternion", coriolis_compensation=False, nullspace_stiffness=0.0
    ),
    lambda r: PoseImpedanceController(
        r, rotational_stiffness=[10, 20, 30], gravity_compensation=False, pinv_damping=0.01
    ),
    lambda r: OperationalSpaceController(r),
    lambda r: OperationalSpaceController(r, task="position", nullspace_gain=0.0),
    lambda r: OperationalSpaceController(r, gravity_compensation=False, nullspace_gain=4.0),
]


@pytest.mark.parametrize("preset", ["panda", "ur5", "xarm7"])
@pytest.mark.parametrize("make", MIRRORED)
def test_each_law_on_the_compiled_chains_state_equals_it_on_pinocchios(rng, make, preset):
    """The two loops call the same law; what differs is where the state comes from: Pinocchio
    (the default loop, ArmState.measure) or the arm's compiled chain (the compiled loop,
    chain_state). Fed each, the law gives the same torque to rounding, on every shipped arm."""
    robot = _arm(preset)
    ctrl = make(robot)
    reads = _reads(ctrl.reads)
    lo, hi = robot.limits.lower, robot.limits.upper
    chain = KinematicChain.from_model(robot)
    for _ in range(10):
        q = rng.uniform(lo, hi)
        dq = rng.normal(0, 0.5, robot.nq)
        s = ArmState.measure(robot, 0.0, q, dq, ctrl.reads, robot.model.createData())
        ref_q, ref_dq, ref_ddq = (rng.uniform(lo, hi), *rng.normal(0, 0.5, (2, robot.nq)))
        ref_p, ref_dp, ref_ddp = s.p_WE + rng.normal(0, 0.05, 3), *rng.normal(0, 0.2, (2, 3))
        ref_R = s.R_WE @ exp_so3(rng.normal(0, 0.3, 3))
        ref_w, ref_dw = rng.normal(0, 0.3, (2, 3))
        ref = Reference(ref_q, ref_dq, ref_ddq, ref_p, ref_dp, ref_ddp, ref_R, ref_w, ref_dw)
        x = chain_state(0.0, q, dq, chain.dynamics, reads, *work_arrays(robot.nq))
        expected = ctrl.torque(s, ref)
        np.testing.assert_allclose(type(ctrl).law(ctrl.packed, x, ref), expected,
                                   rtol=1e-9, atol=1e-9)  # fmt: skip


@functools.lru_cache(maxsize=3)
def _arm(preset):
    r = load_preset(preset).robot
    return RobotModel(r.get("urdf") or None, ee_frame=r.get("ee_frame") or None,
                      arm_joints=tuple(r.get("arm_joints", ())) or None,
                      ready=tuple(r.get("ready", ())) or None)  # fmt: skip


def _plan(robot, space, offsets, duration=0.4):
    q_goals = np.array([robot.q_ready + d for d in offsets])
    p_goals = np.array([robot.position(q) for q in q_goals])
    return Plan.build(robot, robot.q_ready, q_goals, p_goals, space=space, time_step=1e-3,
                      segment_duration=duration, hold=0.1)  # fmt: skip


@pytest.mark.parametrize(
    "make",
    [
        lambda r: JointSpaceController(r, kp=100.0, kd=10.0),
        lambda r: ResolvedRateController(r, nullspace_gain=2.0),
        lambda r: ImpedanceController(r, nullspace_stiffness=2.0, nullspace_damping=0.5),
        lambda r: JointSpaceController(r, kp=100.0, kd=10.0, feedforward=True),
        lambda r: TorqueRateLimited(PoseImpedanceController(r), 1000.0, 1e-3),
        lambda r: OperationalSpaceController(r),
    ],
)
def test_a_compiled_run_equals_the_python_run_to_rounding(robot, plant, make):
    """Rounding-level differences (1e-15) stay small over the run; they grow for a few ticks
    (to ~1e-7 rad/s here) when the fingers, held at their stops, switch contact a tick apart."""
    ctrl = make(robot)
    plan = _plan(
        robot,
        getattr(ctrl, "inner", ctrl).reference,
        [0.15 * np.ones(robot.nq), -0.1 * np.ones(robot.nq)],
    )
    python = run_closed_loop(plant, ctrl, plan)
    end_python = plant.state()
    compiled = run_closed_loop(plant, ctrl, plan, compiled=True)
    end_compiled = plant.state()
    again = run_closed_loop(plant, ctrl, plan, compiled=True)
    assert compiled.complete and len(compiled) == len(plan) == len(python)
    for name in ("q", "x", "quat"):
        np.testing.assert_allclose(compiled.arrays[name], python.arrays[name], atol=1e-9)
    for name in ("dq", "dx", "w"):
        np.testing.assert_allclose(compiled.arrays[name], python.arrays[name], atol=1e-5)
    for name in ("tau_cmd", "tau_motor", "tau_applied"):
        np.testing.assert_allclose(compiled.arrays[name], python.arrays[name], atol=1e-4)
    assert np.abs(python.dq).max() > 0.1  # it moved
    for name in compiled.arrays:  # deterministic, run to run
        np.testing.assert_array_equal(compiled.arrays[name], again.arrays[name])
    # the plant knows where the compiled loop left it, and when
    assert end_compiled.t == end_python.t
    np.testing.assert_allclose(end_compiled.q, end_python.q, atol=1e-9)
    np.testing.assert_array_equal(plant.last_tau_cmd, again.tau_cmd[-1])


def test_joint_stop_torques_of_a_compiled_run_are_the_plants(robot, plant):
    """A run that drives joints into their stops: τ_limit is measured as step() measures it."""
    ctrl = JointSpaceController(robot, kp=100.0, kd=10.0)
    offset = np.zeros(robot.nq)
    offset[3] = robot.limits.upper[3] - robot.q_ready[3] + 0.2  # 0.2 rad past joint 4's stop
    plan = _plan(robot, "joint", [offset], duration=0.3)
    python = run_closed_loop(plant, ctrl, plan)
    compiled = run_closed_loop(plant, ctrl, plan, compiled=True)
    at_stop = np.abs(python.tau_limit).max(axis=1) > 0
    assert at_stop.sum() > 50  # the case is what it claims
    np.testing.assert_array_equal(np.abs(compiled.tau_limit).max(axis=1) > 0, at_stop)
    np.testing.assert_allclose(compiled.tau_limit, python.tau_limit, atol=1e-4)


def test_the_realistic_panda_runs_compiled_with_the_same_noise_delay_and_joints(robot):
    """Armature, friction, delay, encoder noise and the torque-rate limit: the compiled run
    equals the Python run to rounding (the noise draws included), and a second plant run
    continues from where the first left its signal path."""
    from kinodyn.plants.franka import (
        GAZ_2019_FRICTION,
        MENAGERIE_ARMATURE,
        FrankaPlant,
        JointModel,
    )
    from kinodyn.plants.pybullet import PyBulletPlant

    ctrl = ImpedanceController(robot)
    plan = _plan(robot, "cartesian", [0.15 * np.ones(robot.nq)], duration=0.4)
    joints = JointModel(MENAGERIE_ARMATURE, GAZ_2019_FRICTION)
    with PyBulletPlant(joint_model=joints, joint_damping=0.05) as inner:
        franka = FrankaPlant(inner, delay_ticks=2, noise_q=1e-5, noise_dq=1e-3,
                             max_torque_rate=1000.0, seed=7)  # fmt: skip
        python = run_closed_loop(franka, ctrl, plan)
        after_python = (franka.state(), inner.last_tau_applied)
        compiled = run_closed_loop(franka, ctrl, plan, compiled=True)
        after_compiled = (franka.state(), inner.last_tau_applied)
    for name in ("q", "x"):
        np.testing.assert_allclose(compiled.arrays[name], python.arrays[name], atol=1e-9)
    for name in ("dq", "tau_cmd", "tau_motor", "tau_applied"):
        np.testing.assert_allclose(compiled.arrays[name], python.arrays[name], atol=1e-4)
    noise = python.q - np.vstack([python.q[1:], python.q[-1:]])  # it is noisy ...
    assert np.abs(np.diff(noise, axis=0)).max() > 1e-6
    # ... and the plant's state after either run is drawn with the same next noise
    np.testing.assert_allclose(after_compiled[0].q, after_python[0].q, atol=1e-9)
    np.testing.assert_allclose(after_compiled[1], after_python[1], atol=1e-4)
    # the acting command lags the commanded one by the delay (first one held)
    assert not np.allclose(python.tau_motor[3:], python.tau_cmd[3:], atol=1e-3)


def test_a_push_on_the_realistic_panda_enters_its_armature_correction_where_the_hand_is(robot):
    """With armature the engine torque carries Jᵀf, J at the arm's true configuration (not the
    noisy measured one the controller sees)."""
    from kinodyn.plants.franka import MENAGERIE_ARMATURE, FrankaPlant, JointModel
    from kinodyn.plants.pybullet import PyBulletPlant

    ctrl = ImpedanceController(robot)
    plan = Plan.hold_position(robot, robot.q_ready, time_step=1e-3, duration=0.3)

    def push(t: float) -> np.ndarray | None:
        return np.array([20.0, 0.0, -20.0]) if t >= 0.05 else None

    with PyBulletPlant(joint_model=JointModel(MENAGERIE_ARMATURE, None)) as inner:
        plant = FrankaPlant(inner, delay_ticks=0, noise_q=2e-3, seed=3)
        python = run_closed_loop(plant, ctrl, plan, external_force=push)
        compiled = run_closed_loop(plant, ctrl, plan, external_force=push, compiled=True)
    np.testing.assert_allclose(compiled.tau_applied, python.tau_applied, atol=1e-5)
    np.testing.assert_allclose(compiled.x, python.x, atol=1e-9)


def test_a_non_finite_reference_stops_both_loops_at_the_same_tick(robot, plant):
    ctrl = ImpedanceController(robot)
    plan = _plan(robot, "cartesian", [0.1 * np.ones(robot.nq)], duration=0.3)
    plan.p[123] = np.nan
    a = run_closed_loop(plant, ctrl, plan)
    b = run_closed_loop(plant, ctrl, plan, compiled=True)
    assert not a.complete and not b.complete and len(a) == len(b) == 123
    assert a.meta["stop_reason"] == b.meta["stop_reason"] and "0.123 s" in b.meta["stop_reason"]


def test_runs_the_compiled_loop_cannot_take_are_refused_with_the_reason(robot, plant):
    from kinodyn.plants.franka import FrankaPlant

    plan = _plan(robot, "cartesian", [0.1 * np.ones(robot.nq)], duration=0.1)
    assert why_not_compiled(plant, ImpedanceController(robot)) is None
    for ctrl in (
        JointSpaceController(robot, feedforward=True),
        OperationalSpaceController(robot),
        TorqueRateLimited(PoseImpedanceController(robot), 1000.0, 1e-3),
    ):
        assert why_not_compiled(plant, ctrl) is None

    class Mine:  # a user's plain-Python controller: its own torque, no declared law
        def __init__(self, robot):
            self.robot = robot

        def torque(self, state, reference):
            return np.zeros(self.robot.nq)

    mine = Mine(robot)
    assert why_not_compiled(plant, mine).startswith("Mine declares no compiled law")

    class Engine:  # a user's plant: the protocol only
        nq, time_step = robot.nq, 1e-3

    assert "Engine offers no engine access" in why_not_compiled(
        FrankaPlant(Engine()), ImpedanceController(robot)
    )
    plant.set_external_force([0.0, 0.0, 1.0])
    try:
        assert "set_external_force" in why_not_compiled(plant, ImpedanceController(robot))
    finally:
        plant.set_external_force(None)
    with pytest.raises(SimulationError, match="Python every tick"):
        run_closed_loop(
            plant, ImpedanceController(robot), plan, compiled=True, on_tick=lambda i, p: None
        )
    with pytest.raises(SimulationError, match="Mine declares no compiled law"):
        run_closed_loop(plant, mine, plan, compiled=True)


def test_the_cli_runs_compiled_and_says_which_loop_ran(tmp_path):
    import json

    from kinodyn.loop.trace import load_trace
    from kinodyn.study.cli import main

    short = ["--set", "trajectory.segment_duration=0.3", "--set", "trajectory.hold=0.0"]
    for name, flags in (("fast", ["--compiled"]), ("slow", [])):
        args = ["run", "impedance", "--no-figures", "--out", str(tmp_path / name), "--quiet"]
        assert main(args + short + flags) == 0
    fast, slow = (load_trace(tmp_path / n / "impedance") for n in ("fast", "slow"))
    assert fast.meta["loop"] == "compiled" and slow.meta["loop"] == "python"
    np.testing.assert_allclose(fast.x, slow.x, atol=1e-9)
    m_fast, m_slow = (
        json.loads((tmp_path / n / "impedance" / "metrics.json").read_text())
        for n in ("fast", "slow")
    )
    assert m_fast["ee_error_rms_m"] == pytest.approx(m_slow["ee_error_rms_m"], rel=1e-9)
    # comparing the two folders names the loop; the report says which loop made a run
    from kinodyn.study.compare import compare

    result = compare(tmp_path / "slow", tmp_path / "fast")
    run = result["runs"]["impedance"]
    assert run["verdict"] == "agree" and run["config_differences"] == {
        "loop": ["python", "compiled"]
    }
    assert main(["report", str(tmp_path / "fast")]) == 0
    assert main(["report", str(tmp_path / "slow")]) == 0
    assert "compiled loop" in (tmp_path / "fast" / "report.md").read_text()
    assert "compiled loop" not in (tmp_path / "slow" / "report.md").read_text()


def test_an_external_force_schedule_acts_as_in_the_python_loop(robot, plant):
    """The push experiment's schedule: the compiled loop applies it where PyBullet says the
    hand is, recorded in f_ext, to rounding the Python loop's run."""
    ctrl = ImpedanceController(robot)
    plan = Plan.hold_position(robot, robot.q_ready, time_step=1e-3, duration=0.3)

    def push(t: float) -> np.ndarray | None:
        return np.array([15.0, 0.0, -5.0]) if 0.05 <= t < 0.2 else None

    python = run_closed_loop(plant, ctrl, plan, external_force=push)
    compiled = run_closed_loop(plant, ctrl, plan, external_force=push, compiled=True)
    np.testing.assert_array_equal(compiled.f_ext, python.f_ext)
    assert np.abs(python.f_ext).max(axis=1).astype(bool).sum() == 150
    moved = np.abs(python.x - python.x[0]).max()
    assert moved > 5e-3  # the push moved the hand
    np.testing.assert_allclose(compiled.x, python.x, atol=1e-9)
    np.testing.assert_allclose(compiled.tau_cmd, python.tau_cmd, atol=1e-5)


def test_the_mujoco_plant_runs_compiled_too(robot):
    """MuJoCo through its C API on the plant's own model and data: the same run to rounding,
    with a push, the realistic Panda's signal path and the stop torques MuJoCo reports."""
    pytest.importorskip("mujoco")
    from kinodyn.plants.franka import GAZ_2019_FRICTION, MENAGERIE_ARMATURE, FrankaPlant, JointModel
    from kinodyn.plants.mujoco import MuJoCoPlant

    ctrl = JointSpaceController(robot, kp=100.0, kd=10.0)
    offset = np.zeros(robot.nq)
    offset[3] = robot.limits.upper[3] - robot.q_ready[3] + 0.2  # 0.2 rad past joint 4's stop
    plan = _plan(robot, "joint", [offset], duration=0.3)

    def push(t: float) -> np.ndarray | None:
        return np.array([0.0, 8.0, 0.0]) if t >= 0.1 else None

    joints = JointModel(MENAGERIE_ARMATURE, GAZ_2019_FRICTION)
    with MuJoCoPlant(joint_model=joints) as inner:
        plant = FrankaPlant(inner, noise_q=1e-5, noise_dq=1e-3, max_torque_rate=1000.0)
        assert why_not_compiled(plant, ctrl) is None
        python = run_closed_loop(plant, ctrl, plan, external_force=push)
        compiled = run_closed_loop(plant, ctrl, plan, external_force=push, compiled=True)
        assert plant.state().t == pytest.approx(len(plan) * 1e-3)
    assert np.abs(python.tau_limit).max() > 1.0  # the stop pushed back
    for name in ("q", "x", "dq"):
        np.testing.assert_allclose(compiled.arrays[name], python.arrays[name], atol=1e-10)
    for name in ("tau_cmd", "tau_applied", "tau_limit"):
        np.testing.assert_allclose(compiled.arrays[name], python.arrays[name], atol=1e-8)


def test_a_binding_torque_rate_limit_limits_both_loops_alike(robot, plant):
    """Started 0.2 rad off its set point, a stiff PD commands steps the rate limit cuts, up
    and down, to 1 N·m per tick; the compiled loop cuts them identically."""

    def limited():
        return TorqueRateLimited(JointSpaceController(robot, kp=300.0, kd=20.0), 1000.0, 1e-3)

    plan = Plan.hold_position(robot, robot.q_ready, time_step=1e-3, duration=0.3)
    q0 = robot.q_ready + 0.2
    python = run_closed_loop(plant, limited(), plan, q0=q0)
    compiled = run_closed_loop(plant, limited(), plan, q0=q0, compiled=True)
    steps = np.diff(python.tau_cmd, axis=0)
    assert np.isclose(steps, 1.0).sum() > 100 and np.isclose(steps, -1.0).sum() > 100
    assert np.abs(steps).max() <= 1.0 + 1e-12
    np.testing.assert_allclose(compiled.tau_cmd, python.tau_cmd, atol=1e-9)


def test_ctrl_c_between_chunks_keeps_the_completed_ticks(robot, plant, monkeypatch):
    """Ctrl-C reaches Python between the compiled loop's chunks: the run stops there with the
    ticks done, and the plant knows how far it got."""
    from kinodyn.loop import compiled as compiled_loop
    from kinodyn.loop.runner import RunInterrupted

    calls = []
    real = compiled_loop.CompiledRun.run

    def run(self, start, stop):
        calls.append(start)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(self, start, stop)

    monkeypatch.setattr(compiled_loop.CompiledRun, "run", run)
    plan = Plan.hold_position(robot, robot.q_ready, time_step=1e-3, duration=2.0)
    with pytest.raises(RunInterrupted) as stop:
        run_closed_loop(plant, ImpedanceController(robot), plan, compiled=True)
    done = 2 * compiled_loop.CHUNK_TICKS
    partial = stop.value.trace
    assert isinstance(stop.value.cause, KeyboardInterrupt) and len(partial) == done
    assert partial.meta["complete"] is False and partial.meta["ticks"] == done
    assert plant.state().t == pytest.approx(done * 1e-3)
    assert np.abs(partial.q - robot.q_ready).max() < 1e-3 and np.all(partial.tau_cmd[-1] != 0)

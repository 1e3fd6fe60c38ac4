"""The closed loop and traces: determinism, round trip, failures that keep what they had."""

from __future__ import annotations

import numpy as np
import pytest

from kinodyn.control import ImpedanceController, JointSpaceController
from kinodyn.errors import InvalidInputError
from kinodyn.loop.plan import Plan
from kinodyn.loop.runner import RunInterrupted, run_closed_loop
from kinodyn.loop.trace import load_trace


@pytest.fixture(scope="module")
def short_plan(robot):
    goals = np.array([[0.45, 0.25, 0.45], [0.55, -0.2, 0.3]])
    from kinodyn.ik.solver import IKSolver

    q = IKSolver(robot).solve_batch(goals).q
    return Plan.build(
        robot,
        robot.q_ready,
        q,
        goals,
        space="cartesian",
        time_step=1e-3,
        segment_duration=0.6,
        hold=0.1,
    )


def test_same_inputs_give_a_bit_identical_trace(robot, plant, short_plan):
    ctrl = ImpedanceController(robot)
    a = run_closed_loop(plant, ctrl, short_plan, meta={"seed": 0})
    b = run_closed_loop(plant, ctrl, short_plan, meta={"seed": 0})
    assert a.complete and len(a) == len(short_plan)
    for name in a.arrays:
        np.testing.assert_array_equal(a.arrays[name], b.arrays[name])


def test_trace_round_trips_through_npz(robot, plant, short_plan, tmp_path):
    trace = run_closed_loop(plant, ImpedanceController(robot), short_plan, meta={"experiment": "x"})
    path = trace.save(tmp_path / "run" / "trace.npz")
    back = load_trace(path.parent)
    assert back.meta["experiment"] == "x" and back.meta["complete"] is True
    assert back.meta["units"]["tau_applied"] == "N·m" and back.meta["units"]["x"] == "m"
    for name in trace.arrays:
        np.testing.assert_array_equal(back.arrays[name], trace.arrays[name])
    with np.load(path) as plain:  # a standard .npz: numpy alone reads it
        np.testing.assert_array_equal(plain["q"], trace.q)
    import zipfile

    with zipfile.ZipFile(path) as z:  # stored compressed where that pays (red team 34.3)
        sizes = {i.filename: (i.compress_size, i.file_size) for i in z.infolist()}
    packed, raw = sizes["tau_limit.npy"]  # no joint on a stop: zeros, deflated to nothing
    assert packed < 0.05 * raw
    assert path.stat().st_size < sum(a.nbytes for a in trace.arrays.values())
    assert not list(tmp_path.glob("run/.trace-*"))  # no temporary file left behind
    with pytest.raises(InvalidInputError):
        load_trace(tmp_path / "nothing")


class _Faulty:
    """Delegates to a real controller, then misbehaves at tick ``at``."""

    def __init__(self, robot, at, mode):
        self.robot, self.inner, self.at, self.mode, self.n = (
            robot,
            JointSpaceController(robot),
            at,
            mode,
            0,
        )

    def torque(self, state, ref):
        self.n += 1
        if self.n > self.at:
            if self.mode == "nan":
                return np.full(7, np.nan)
            raise KeyboardInterrupt if self.mode == "ctrl-c" else RuntimeError("boom")
        return self.inner.torque(state, ref)


def test_non_finite_torque_stops_the_run_and_marks_it_incomplete(robot, plant, short_plan):
    trace = run_closed_loop(plant, _Faulty(robot, 250, "nan"), short_plan)
    assert not trace.complete and len(trace) == 250
    assert "non-finite torque or state" in trace.meta["stop_reason"]
    assert np.all(np.isfinite(trace.q))


@pytest.mark.parametrize("mode", ["error", "ctrl-c"])
def test_exceptions_keep_the_partial_trace(robot, plant, short_plan, mode):
    with pytest.raises(RunInterrupted) as info:
        run_closed_loop(plant, _Faulty(robot, 300, mode), short_plan)
    trace = info.value.trace
    assert len(trace) == 300 and not trace.complete
    assert ("KeyboardInterrupt" if mode == "ctrl-c" else "boom") in trace.meta["stop_reason"]


def test_plan_must_match_the_plant_time_step(robot, plant):
    from kinodyn.errors import SimulationError

    plan = Plan.hold_position(robot, robot.q_ready, time_step=2e-3, duration=0.1)
    with pytest.raises(SimulationError, match="time step"):
        run_closed_loop(plant, ImpedanceController(robot), plan)


def _runs_three_ways(robot, make_plant, make_controller, plan):
    """One run taken three ways, each on a new plant: the default loop's compiled tick that
    also steps an ideal plant (kinodyn.loop.law_tick), the compiled tick with the plant's own
    ``step`` (an on_tick hook keeps the plant in Python), and the Python tick (a controller
    overriding ``torque``, which keeps its law)."""
    from kinodyn.control.base import TorqueRateLimited

    def python_tick(controller):
        inner = controller.inner if isinstance(controller, TorqueRateLimited) else controller

        class Overriding(type(inner)):
            def torque(self, state, reference):
                return super().torque(state, reference)

        inner.__class__ = Overriding
        return controller

    traces = []
    for way in ("compiled tick and plant", "compiled tick", "python tick"):
        with make_plant() as plant:
            controller = make_controller()
            if way == "python tick":
                controller = python_tick(controller)
            hook = (lambda i, p: None) if way == "compiled tick" else None
            traces.append(run_closed_loop(plant, controller, plan, on_tick=hook))
    return traces


@pytest.mark.parametrize(
    "case", ["impedance-pybullet", "osc-mujoco", "sagging-onto-stops-rate-limited-pybullet",
             "resolved-rate-mujoco"],
)  # fmt: skip
def test_the_default_loops_compiled_tick_gives_the_python_ticks_numbers_bit_for_bit(
    robot, short_plan, case
):
    """The compiled tick (with and without the plant's step in it) against the Python tick,
    every array byte for byte: on both engines, on an arm sagging onto its stops without
    gravity compensation (the stop torques, measured after the run from the steps taken, as
    the plant's step measures them) and through a torque-rate limit."""
    from kinodyn.control import OperationalSpaceController, ResolvedRateController
    from kinodyn.control.base import TorqueRateLimited
    from kinodyn.plants.mujoco import MuJoCoPlant
    from kinodyn.plants.pybullet import PyBulletPlant

    engine = MuJoCoPlant if case.endswith("mujoco") else PyBulletPlant
    make_controller = {
        "impedance-pybullet": lambda: ImpedanceController(robot),
        "osc-mujoco": lambda: OperationalSpaceController(robot),
        "sagging-onto-stops-rate-limited-pybullet": lambda: TorqueRateLimited(
            ResolvedRateController(robot, gravity_compensation=False, d_gain=0.5), 1000.0, 1e-3
        ),
        "resolved-rate-mujoco": lambda: ResolvedRateController(robot),
    }[case]
    a, b, c = _runs_three_ways(robot, lambda: engine(joint_damping=0.1), make_controller,
                               short_plan)  # fmt: skip
    assert a.complete and b.complete and c.complete
    for name in a.arrays:
        assert a.arrays[name].tobytes() == b.arrays[name].tobytes() == c.arrays[name].tobytes(), (
            name
        )
    if case.startswith("sagging"):
        assert np.abs(a.arrays["tau_limit"]).max() > 1.0  # the stops held the arm


def test_a_plant_that_overrides_step_is_stepped_by_its_own_step(robot, short_plan):
    """The compiled tick steps a plant itself only where the plant's class declares that its
    ``step`` is its engine's (``LOOP_STEP``): a subclass's own ``step`` is called every tick."""
    from kinodyn.plants.pybullet import PyBulletPlant

    class Counting(PyBulletPlant):
        calls = 0

        def step(self, tau, dq=None):
            Counting.calls += 1
            return super().step(tau, dq)

    with Counting() as plant:
        trace = run_closed_loop(plant, ImpedanceController(robot), short_plan)
    assert trace.complete and Counting.calls == len(short_plan)


@pytest.mark.parametrize("failure", ["ctrl-c", "nan"])
def test_the_compiled_tick_keeps_what_a_failed_run_had_and_the_plant_where_it_is(
    robot, short_plan, failure, monkeypatch
):
    """Ctrl-C, or a non-finite state, at tick 300 of a run whose ticks step the plant in
    compiled code: the 300 ticks are kept, and the plant knows where its engine is (its state
    is the last tick's step, its clock 300 ticks on)."""
    import kinodyn.loop.runner as runner
    from kinodyn.plants.pybullet import PyBulletPlant

    real, calls = runner.measured_terms, [0]

    def terms(robot_, q, dq, reads, data):
        calls[0] += 1
        if calls[0] == 301:
            if failure == "ctrl-c":
                raise KeyboardInterrupt
            q = np.full_like(q, np.nan)
        return real(robot_, q, dq, reads, data)

    monkeypatch.setattr(runner, "measured_terms", terms)
    with PyBulletPlant(joint_damping=0.1) as plant:
        if failure == "ctrl-c":
            with pytest.raises(RunInterrupted) as info:
                run_closed_loop(plant, ImpedanceController(robot), short_plan)
            trace = info.value.trace
            assert "KeyboardInterrupt" in trace.meta["stop_reason"]
        else:
            trace = run_closed_loop(plant, ImpedanceController(robot), short_plan)
            assert "non-finite torque or state at t = 0.300 s" in trace.meta["stop_reason"]
        assert len(trace) == 300 and not trace.complete
        state = plant.state()
        assert state.t == pytest.approx(0.300)
        # the state the 300th step ended in: the state the 301st tick would have measured
        assert np.isfinite(state.q).all() and not np.array_equal(state.q, trace.q[-1])
        np.testing.assert_allclose(state.q, trace.q[-1] + 1e-3 * trace.dq[-1], atol=1e-4)


def test_cpu_stamps_take_each_ticks_end_on_the_threads_clock(robot, plant, short_plan):
    stamps = np.zeros(len(short_plan), dtype=np.int64)
    trace = run_closed_loop(plant, ImpedanceController(robot), short_plan, cpu_stamps=stamps)
    assert trace.complete and np.all(np.diff(stamps) > 0)

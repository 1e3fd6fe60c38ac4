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

"""The one closed loop, shared by every controller experiment:

    plant state → reference at t → controller → torque → plant step → trace

A run that fails midway (non-finite state, an exception, Ctrl-C) returns — or attaches to the
exception — the trace of the ticks it completed, marked incomplete with the reason.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ..control.base import ArmState, Controller, measured_terms
from ..errors import InvalidInputError, SimulationError
from ..model.rotations import matrix_to_quaternion
from ..plants.base import Plant, StepsTaken
from .plan import Plan
from .progress import Progress
from .trace import Trace

#: Schedules an external force: tick time [s] -> force on the hand [N] (world axes) or None.
ForceSchedule = Callable[[float], "np.ndarray | None"]


class RunInterrupted(Exception):
    """Raised when a run stops early on an exception or Ctrl-C; carries the partial trace."""

    def __init__(self, trace: Trace, cause: BaseException) -> None:
        super().__init__(str(cause))
        self.trace, self.cause = trace, cause


def run_closed_loop(
    plant: Plant,
    controller: Controller,
    plan: Plan,
    *,
    q0: np.ndarray | None = None,
    external_force: ForceSchedule | None = None,
    meta: dict[str, Any] | None = None,
    progress: bool = False,
    label: str = "run",
    on_tick: Callable[[int, Plant], None] | None = None,
    compiled: bool = False,
    cpu_stamps: np.ndarray | None = None,
) -> Trace:
    """Run ``controller`` on ``plant`` along ``plan`` and record every tick.

    Args:
        plant: the simulated arm (any :class:`~kinodyn.plants.Plant`); reset to ``q0`` (the
            plan's first q_d when ``None``), at rest.
        controller: any object with ``torque(state, reference)``.
        plan: the references, one per tick; the plant's time step must match its grid.
        external_force: optional schedule of a force on the end-effector frame.
        meta: metadata stored with the trace.
        progress: show a progress bar (only on a terminal).
        on_tick: called after each step with (tick index, plant), e.g. to grab video frames.
        cpu_stamps: for benchmarks, an int64 array of at least the plan's length that
            receives this thread's CPU time [ns] (``time.thread_time_ns``) at the end of each
            tick; the run is otherwise as without it (unlike ``on_tick``, which is Python per
            tick by design). Not with ``compiled``.
        compiled: run the whole loop compiled (:mod:`kinodyn.loop.compiled`): several times
            faster, numbers equal to the Python loop's to rounding (not bit for bit). For the
            built-in controllers on a PyBullet or MuJoCo plant (realistic or not), without
            ``on_tick``; ``external_force`` is then evaluated for every tick before the run.

    Returns:
        The trace; ``trace.meta["complete"]`` is False if the state became non-finite.

    Raises:
        RunInterrupted: an exception or KeyboardInterrupt stopped the run; ``.trace`` holds
            the ticks completed.
        SimulationError: ``compiled`` was asked for a run it cannot take (the message says
            why).
    """
    robot = controller.robot
    n_ticks = len(plan)
    if n_ticks > 1 and abs((plan.t[1] - plan.t[0]) - plant.time_step) > 1e-12:
        raise SimulationError(
            f"plan grid {plan.t[1] - plan.t[0]} s differs from the plant time step {plant.time_step} s"
        )
    if compiled:
        from .compiled import why_not_compiled

        why = why_not_compiled(plant, controller, on_tick)
        if why is not None:
            raise SimulationError(f"{label}: the compiled loop cannot take this run: {why}")
    trace = Trace.allocate(n_ticks, robot.nq, meta)
    a = trace.arrays
    a["t"][:] = plan.t
    a["q_d"][:] = plan.q
    a["dq_d"][:] = plan.dq
    a["x_d"][:] = plan.p
    a["dx_d"][:] = plan.dp
    if plan.R is not None:
        a["quat_d"][:] = matrix_to_quaternion(plan.R)
        a["w_d"][:] = plan.w
    state = plant.reset(plan.q[0] if q0 is None else q0)
    q_arr, dq_arr, x_arr, dx_arr = a["q"], a["dq"], a["x"], a["dx"]
    R_arr, w_arr = np.empty((n_ticks, 3, 3)), a["w"]
    cmd, mot, app, fext = a["tau_cmd"], a["tau_motor"], a["tau_applied"], a["f_ext"]
    lim = a["tau_limit"]
    done, reason = 0, ""
    bar = Progress(label, n_ticks, enabled=progress)
    if compiled:
        forces = None
        if external_force is not None:  # a schedule of time alone: evaluated up front
            forces = np.zeros((n_ticks, 3))
            for i in range(n_ticks):
                f = external_force(float(plan.t[i]))
                if f is not None:
                    forces[i] = fext[i] = f
        return _run_compiled(plant, controller, plan, trace, R_arr, state, bar, forces)
    reads = frozenset(getattr(controller, "reads", ()))  # the dynamics terms its law reads
    data = robot.model.createData() if reads else None
    law: Any = None  # the controller's law bound to this loop's states (LawController.for_loop)
    # a declared law's tick past Pinocchio in one compiled call (kinodyn.loop.law_tick)
    from .law_tick import law_tick_for

    # the plant stepped by that call too where its step is its engine's (no Python per tick)
    steps_plant = on_tick is None and external_force is None
    fused = law_tick_for(controller, plan, (q_arr, dq_arr, x_arr, dx_arr, R_arr, w_arr, cmd),
                         plant if steps_plant else None, (mot, app, lim))  # fmt: skip
    if fused is not None and fused.steps_plant:
        return _run_law_ticks(plant, fused, plan, trace, R_arr, state, bar, reads, data,
                              cpu_stamps)  # fmt: skip
    times = plan.t
    try:
        with bar:
            for i in range(n_ticks):
                if fused is not None and _as_bound(state.q) and _as_bound(state.dq):
                    terms = measured_terms(robot, state.q, state.dq, reads, data)
                    if not math.isfinite(fused(i, times[i], state.q, state.dq, terms)):
                        reason = f"non-finite torque or state at t = {plan.t[i]:.3f} s"
                        break
                    tau = cmd[i]
                    if external_force is not None:
                        f = external_force(float(plan.t[i]))
                        plant.set_external_force(f)
                        if f is not None:
                            fext[i] = f
                    res = plant.step(tau)
                    mot[i], app[i] = res.tau_motor, res.tau_applied
                    if res.tau_limit is not None:
                        lim[i] = res.tau_limit
                    done = i + 1
                    if on_tick is not None:
                        on_tick(i, plant)
                        state = plant.state()
                    else:
                        after = getattr(res, "state", None)
                        state = after if after is not None else plant.state()
                    if i % 200 == 0:
                        bar.update(i)
                    if cpu_stamps is not None:
                        cpu_stamps[i] = _cpu_clock()
                    continue
                s = ArmState.measure(robot, plan.t[i], state.q, state.dq, reads, data)
                q_arr[i], dq_arr[i], x_arr[i], dx_arr[i] = s.q, s.dq, s.p_WE, s.v_WE
                R_arr[i], w_arr[i] = s.R_WE, s.w_WE
                ref = plan.at(i)
                if i == 0 and hasattr(controller, "for_loop") and all(p is not None for p in ref):
                    law = controller.for_loop(s, ref)  # (a plan's references are complete)
                    if law is None:
                        law = False  # a torque() of its own: call it
                if law and _as_bound(s.q) and _as_bound(s.dq):
                    tau = law(s, ref)
                else:  # a plant's state of other types (or no law): the safe call
                    tau = controller.torque(s, ref)
                    if type(tau) is not np.ndarray or tau.shape != s.q.shape:
                        tau = _torque_array(controller, tau, s.q.shape)
                if not math.isfinite(_sum(tau)):  # NaN in the state shows up here too
                    reason = f"non-finite torque or state at t = {plan.t[i]:.3f} s"
                    break
                if external_force is not None:
                    f = external_force(float(plan.t[i]))
                    plant.set_external_force(f)
                    if f is not None:
                        fext[i] = f
                res = plant.step(tau)
                cmd[i], mot[i], app[i] = res.tau_cmd, res.tau_motor, res.tau_applied
                if res.tau_limit is not None:
                    lim[i] = res.tau_limit
                done = i + 1
                if on_tick is not None:
                    on_tick(i, plant)
                    state = plant.state()  # (on_tick may have changed the plant)
                else:  # the state the step read, where the plant gives it (StepResult.state)
                    after = getattr(res, "state", None)
                    state = after if after is not None else plant.state()
                if i % 200 == 0:
                    bar.update(i)
                if cpu_stamps is not None:
                    cpu_stamps[i] = _cpu_clock()
    except (Exception, KeyboardInterrupt, SystemExit) as exc:  # SystemExit: from a user's code
        if fused is not None:
            fused.finish(done)
        a["quat"][:done] = matrix_to_quaternion(R_arr[:done])
        _add_records(trace, plant)
        partial = trace.truncated(done)
        partial.meta.update(complete=False, stop_reason=f"{type(exc).__name__}: {exc}", ticks=done)
        raise RunInterrupted(partial, exc) from exc
    finally:
        plant.set_external_force(None)
    if fused is not None:
        fused.finish(done)
    a["quat"][:done] = matrix_to_quaternion(R_arr[:done])
    _add_records(trace, plant)
    if reason:
        trace = trace.truncated(done)
    trace.meta.update(complete=not reason, stop_reason=reason, ticks=done)
    return trace


def _add_records(trace: Trace, plant: Plant) -> None:
    """The arrays a plant records per tick beside the loop's (a real robot's measured torques
    and pose: ``plant.records()``), padded with NaN to the trace's length."""
    records = getattr(plant, "records", None)
    if not callable(records):
        return
    n = len(trace)
    for name, values in records().items():
        full = np.full((n, *values.shape[1:]), np.nan)
        full[: min(n, len(values))] = values[:n]
        trace.arrays[name] = full


#: ``ndarray.sum`` without its Python wrapper (the same reduction, bit for bit).
_sum = np.add.reduce
#: The clock of ``cpu_stamps``: this thread's CPU time [ns].
_cpu_clock = time.thread_time_ns


def _as_bound(x: Any) -> bool:
    """Whether a plant's state vector has the types a bound law was compiled for (a float64,
    C-contiguous array: every built-in plant's)."""
    return type(x) is np.ndarray and x.dtype == np.float64 and x.flags.c_contiguous


def _run_law_ticks(
    plant: Any,
    tick: Any,
    plan: Plan,
    trace: Trace,
    R_arr: np.ndarray,
    state: Any,
    bar: Progress,
    reads: frozenset[str],
    data: Any,
    cpu_stamps: np.ndarray | None,
) -> Trace:
    """:func:`run_closed_loop`'s default loop where one compiled call per tick
    (:class:`~kinodyn.loop.law_tick.LawTick`) takes the controller's side and the plant's step
    (checked applicable by :func:`~kinodyn.loop.law_tick.law_tick_for`): per tick, Pinocchio's
    terms at the engine's state, then that call, which updates the state in place; the plant
    is told of its steps after the run, as after the compiled loop."""
    robot = tick.robot
    a, n_ticks, times = trace.arrays, len(plan), plan.t
    q, dq = state.q.copy(), state.dq.copy()  # the engine's state, stepped in place
    done, reason, failure = 0, "", None
    try:
        with bar:
            for i in range(n_ticks):
                terms = measured_terms(robot, q, dq, reads, data)
                if not math.isfinite(tick(i, times[i], q, dq, terms)):  # NaN in q shows here
                    reason = f"non-finite torque or state at t = {plan.t[i]:.3f} s"
                    break
                done = i + 1
                if i % 200 == 0:
                    bar.update(i)
                if cpu_stamps is not None:
                    cpu_stamps[i] = _cpu_clock()
    except (Exception, KeyboardInterrupt, SystemExit) as exc:  # SystemExit: from a user's code
        failure = exc
    tick.finish(done)
    steps = StepsTaken(a["q"][:done], a["dq"][:done], a["tau_cmd"][:done], a["tau_motor"][:done],
                       a["tau_applied"][:done])  # fmt: skip
    _, lim = plant.advanced_by(steps)
    if lim is not None:  # else the tick recorded them
        a["tau_limit"][:done] = lim
    a["quat"][:done] = matrix_to_quaternion(R_arr[:done])
    _add_records(trace, plant)
    if failure is not None:
        partial = trace.truncated(done)
        stop_reason = f"{type(failure).__name__}: {failure}"
        partial.meta.update(complete=False, stop_reason=stop_reason, ticks=done)
        raise RunInterrupted(partial, failure) from failure
    if reason:
        trace = trace.truncated(done)
    trace.meta.update(complete=not reason, stop_reason=reason, ticks=done)
    return trace


def _run_compiled(
    plant: Any,
    controller: Controller,
    plan: Plan,
    trace: Trace,
    R_arr: np.ndarray,
    state: Any,
    bar: Progress,
    forces: np.ndarray | None,
) -> Trace:
    """:func:`run_closed_loop`'s compiled path (checked applicable by the caller); ``forces``
    [N] (n_ticks, 3) on the end-effector frame, or ``None``."""
    from .compiled import CHUNK_TICKS, CompiledRun

    a, n_ticks = trace.arrays, len(plan)
    run = CompiledRun(plant, controller, plan, a, R_arr, state.q, state.dq, forces)
    done, reason, failure = 0, "", None
    try:
        with bar:
            while done < n_ticks:
                done, bad = run.run(done, min(done + CHUNK_TICKS, n_ticks))
                bar.update(done)
                if bad:
                    reason = f"non-finite torque or state at t = {plan.t[done]:.3f} s"
                    break
    except (Exception, KeyboardInterrupt, SystemExit) as exc:  # SystemExit: from a user's code
        failure = exc
    _, lim = plant.advanced_by(run.steps(done))
    if lim is not None:  # else the loop recorded them
        a["tau_limit"][:done] = lim
    a["quat"][:done] = matrix_to_quaternion(R_arr[:done])
    if failure is not None:
        partial = trace.truncated(done)
        stop_reason = f"{type(failure).__name__}: {failure}"
        partial.meta.update(complete=False, stop_reason=stop_reason, ticks=done)
        raise RunInterrupted(partial, failure) from failure
    if reason:
        trace = trace.truncated(done)
    trace.meta.update(complete=not reason, stop_reason=reason, ticks=done)
    return trace


def _torque_array(controller: Any, tau: Any, shape: tuple[int, ...]) -> np.ndarray:
    """A controller's torque as a float array of ``shape`` [N·m] (a list or tuple of numbers
    is one), or the error that names what it returned."""
    name = f"{type(controller).__name__}.torque"
    try:
        arr = np.asarray(tau, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(
            f"{name} returned {type(tau).__name__} {str(tau)[:40]!r}, expected {shape[0]} "
            "joint torques [N·m]"
        ) from None
    if arr.shape != shape:
        raise InvalidInputError(
            f"{name} returned shape {arr.shape}, expected shape {shape} (one torque per joint)"
        )
    return arr

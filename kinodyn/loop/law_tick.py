"""The default loop's tick around a controller that declares its law, past Pinocchio: one
compiled call per tick.

:func:`kinodyn.loop.runner.run_closed_loop` computes, every tick, what Pinocchio gives
(:func:`~kinodyn.control.base.measured_terms`: the hand's pose and Jacobian, V = J q̇ and the
dynamics terms the law reads) and hands it to :func:`law_tick`, which does the rest of the
controller's side of the tick in compiled code: the state assembled exactly as
:meth:`~kinodyn.control.base.ArmState.measure` assembles it (the same arrays, the same types),
the plan's reference at the tick (:func:`~kinodyn.loop.compiled.reference_at`), the law (the
one function both loops call, resolved by its packed gains' type), the controller's torque-rate
limit, and the tick's rows of the trace. The numbers are the Python path's bit for bit: only
the Python between those calls is gone (a state and a reference built object by object, the
law's arguments boxed and unboxed; ``kinodyn bench control``). The plant's step stays the
plant's own: any :class:`~kinodyn.plants.Plant` runs under it.

A built-in law's tick is cached on disk with kinodyn's kernels; a user's law gets a tick of
its own, cached against its source file (:func:`~kinodyn.loop.compiled.for_law`), as its
compiled loop is.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._numba_cache import entry_point, jit
from ..control.base import ArmState
from ..model.signals import rate_limited
from ..plants.c_api.bullet import step_engine as bullet_step
from ..plants.c_api.mujoco import step_engine as mujoco_step
from ..plants.torque_path import joint_torque, motor_torque
from .compiled import (
    BUILTIN_LAWS,
    _unwrapped,
    control_law,
    declare_law,
    engine_handles,
    for_law,
    reference_at,
)


def _law_tick(
    packed, t, q, dq, X, J, V, G, M, h, bias, plan, i, rate_step, last, primed, out, plant
):  # type: ignore[no-untyped-def]
    """Tick ``i`` of the controller's side: the state at (q [rad], q̇ [rad/s]) from
    Pinocchio's X_WE (4, 4), J_WE_W (6, n), V_WE = J q̇ and the dynamics terms, the law at the
    plan's reference, the torque-rate limit (``rate_step`` [N·m] per tick, 0: none; ``last``
    keeps the last command; the first tick passes unchanged unless ``primed``: ``last`` holds
    a command from before the run), written with the state into row ``i`` of ``out`` = the
    trace's (q, q̇, x, ẋ, R, ω, τ_cmd); returns Σ τ (non-finite: the torque or the state is).

    With ``plant`` (not ``None``): an ideal plant whose step is its engine's, taken here as
    its own ``step`` takes it (:mod:`kinodyn.plants.torque_path`, then the engine's C-API step
    of :mod:`kinodyn.plants.c_api`; q and q̇ updated in place), τ_motor, τ_applied and
    (MuJoCo) τ_limit into row ``i`` of the trace's arrays; ``plant`` = (engine: 0 PyBullet or
    1 MuJoCo, its handles ``bullet`` and ``mj``, τ_max, b, friction rows, a zero force, τ_motor,
    τ_applied, τ_limit). Not taken when τ is non-finite."""
    out_q, out_dq, out_x, out_dx, out_R, out_w, out_cmd = out
    p = X[:3, 3].copy()
    R = X[:3, :3].copy()
    x = ArmState(t, q, dq, p, V[:3], J[:3], R, V[3:], J, G, M, h, bias)
    tau = control_law(packed, x, reference_at(plan, i))
    if rate_step > 0.0:
        if i > 0 or primed:
            tau = rate_limited(tau, last, rate_step)
        last[:] = tau
    out_q[i] = q
    out_dq[i] = dq
    out_x[i] = p
    out_dx[i] = x.v_WE
    out_R[i] = R
    out_w[i] = x.w_WE
    out_cmd[i] = tau
    total = tau.sum()
    if plant is not None and np.isfinite(total):
        engine, bullet, mj, effort, b, friction, no_force, out_mot, out_app, out_lim = plant
        motor = motor_torque(tau, effort)
        applied = joint_torque(motor, b, dq, friction)
        out_mot[i] = motor
        out_app[i] = applied
        if engine == 0:
            bullet_step(bullet, applied, no_force, False, q, dq)
        else:
            mujoco_step(mj, applied, no_force, False, q, dq, out_lim[i])
    return total


#: The tick for the built-in laws, cached on disk; a user's law gets its own (:func:`tick_for`).
_tick = jit(_law_tick)


def tick_for(law: Any) -> Any:
    """The compiled tick to run ``law`` in (the cached one for a built-in)."""
    return _tick if law in BUILTIN_LAWS else for_law(_law_tick, law, "_law_tick")


class LawTick:
    """The default loop's compiled tick for one run: ``controller`` (a law-declaring
    controller, possibly inside a :class:`~kinodyn.control.base.TorqueRateLimited`), its
    inputs bound once, the entry point bound to their types on the first call.

    Args:
        controller: the run's controller.
        plan_rows: the plan as :func:`~kinodyn.loop.compiled.reference_at` reads it.
        out: the trace's (q, q̇, x, ẋ, R, ω, τ_cmd) arrays to fill.
        plant: the plant side (:func:`_plant_side`), or ``None``: the loop calls the plant.
    """

    def __init__(
        self,
        controller: Any,
        plan_rows: tuple[np.ndarray, ...],
        out: tuple[np.ndarray, ...],
        plant: tuple[Any, ...] | None = None,
    ) -> None:
        inner, rate_step = _unwrapped(controller)
        law = type(inner).law
        declare_law(type(inner.packed), law)
        self.robot = inner.robot
        self._tick = tick_for(law)
        self._packed, self._plan, self._out, self._plant = inner.packed, plan_rows, out, plant
        #: whether the tick also steps the plant (then the loop tells it afterwards)
        self.steps_plant = plant is not None
        self._limiter = controller if rate_step > 0.0 else None
        before = getattr(self._limiter, "_last", None)  # a command from an earlier run
        self._primed = before is not None
        self._last = np.zeros(out[0].shape[1]) if before is None else np.array(before, float)
        self._rate_step = float(rate_step)
        self._call: Any = None

    def __call__(
        self, i: int, t: float, q: np.ndarray, dq: np.ndarray, terms: tuple[np.ndarray, ...]
    ) -> float:
        """Tick ``i`` at time ``t`` [s] from (q, q̇) and :func:`measured_terms`' ``terms``;
        Σ τ of the command it wrote into the trace's ``tau_cmd[i]`` (with the plant side,
        (q, q̇) are then the state after the step)."""
        args = (self._packed, t, q, dq, *terms, self._plan, i, self._rate_step, self._last,
                self._primed, self._out, self._plant)  # fmt: skip
        if self._call is None:  # the first tick through the dispatcher (it compiles or loads)
            total = self._tick(*args)
            self._call = entry_point(self._tick, *args)
            return float(total)
        return float(self._call(*args))

    def finish(self, done: int) -> None:
        """After ``done`` ticks: a torque-rate limit remembers the last command, as the
        Python path's does (:class:`~kinodyn.control.base.TorqueRateLimited`)."""
        if self._limiter is not None and (done > 0 or self._primed):
            self._limiter._last = self._last.copy()


def law_tick_for(
    controller: Any,
    plan: Any,
    out: tuple[np.ndarray, ...],
    plant: Any = None,
    plant_out: tuple[np.ndarray, ...] = (),
) -> LawTick | None:
    """The compiled tick for a run of ``controller`` along ``plan`` (the trace's ``out``
    arrays), or ``None`` where the tick is the Python one: a controller without a declared law
    (or with a ``torque`` of its own), or a plan missing a part of the reference. With
    ``plant``, the tick also steps it where :func:`_plant_side` allows (``plant_out``: the
    trace's τ_motor, τ_applied, τ_limit)."""
    inner, _ = _unwrapped(controller)
    law = getattr(type(inner), "law", None)
    if law is None or getattr(inner, "packed", None) is None:
        return None
    from ..control.base import LawController

    if type(inner).torque is not LawController.torque:  # a torque() of its own
        return None
    parts = (plan.q, plan.dq, plan.ddq, plan.p, plan.dp, plan.ddp, plan.R, plan.w, plan.dw)
    if any(part is None for part in parts):
        return None
    rows = tuple(np.ascontiguousarray(part, dtype=np.float64) for part in parts)
    side = None if plant is None else _plant_side(plant, inner.robot, plant_out)
    return LawTick(controller, rows, out, side)


def _plant_side(
    plant: Any, robot: Any, plant_out: tuple[np.ndarray, ...]
) -> tuple[Any, ...] | None:
    """The plant side of the compiled tick, or ``None`` (the loop calls ``plant.step``): only
    for a plant that declares its step is its engine's step as the compiled loop takes it
    (``LOOP_STEP``, its class's own ``step``: a subclass that overrides ``step`` is called),
    whose :class:`~kinodyn.plants.base.LoopAccess` has no armature mirror and no signal path
    (those the plant computes in Python, with Pinocchio or NumPy, which the compiled loop
    computes with its chain: equal to rounding only)."""
    declared = getattr(type(plant), "LOOP_STEP", None)
    if declared is None or declared is not type(plant).step:
        return None
    if getattr(plant, "C_API_STEPS", True) is False:  # asked to step through the Python API
        return None
    access = plant.compiled_engine()
    if isinstance(access, str):
        return None
    if access.armature.shape[0] or access.delay_ticks or access.noise_q or access.noise_dq:
        return None
    if access.max_command_step or access.last_acting is not None:
        return None
    return (
        *engine_handles(access),
        np.ascontiguousarray(access.effort_limit, dtype=np.float64),
        np.ascontiguousarray(access.joint_damping, dtype=np.float64),
        np.ascontiguousarray(access.friction, dtype=np.float64),
        np.zeros(3),
        *plant_out,
    )

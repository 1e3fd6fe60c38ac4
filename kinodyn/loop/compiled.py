"""The closed loop compiled end to end: a controller that declares its law, on a PyBullet or
MuJoCo plant, without Python between ticks.

:func:`kinodyn.loop.runner.run_closed_loop` with ``compiled=True`` hands the whole run to one
numba-compiled loop that, every tick, computes the hand's kinematics and the dynamics terms the
law reads with the arm's compiled chain (:mod:`kinodyn.model.chain`, read from the Pinocchio
model), calls the controller's law — the same function the default loop calls — takes the
command through the torque-rate limit and the plant's torque path (:mod:`kinodyn.plants.torque_path`;
on the realistic Panda its signal path too, :mod:`kinodyn.model.signals`) and steps the engine
through the same C-API function as the plant's own ``step`` (:mod:`kinodyn.plants.c_api`).

The dispatch to the law is built from the declaration, not a table: :func:`control_law` is
resolved at compile time by the type of the packed gains (numba's ``overload``, its extension
point for exactly this), from the laws of the runs it was handed (:func:`declare_law`). So a
new built-in controller needs no line here, and a user's controller that declares a law runs
compiled like a built-in: the loop is then built in that process, not cached (its law's module
is not kinodyn's to keep fresh); the built-ins' loops are cached on disk (:mod:`kinodyn._numba_cache`).

What it gives up, and why it is opt-in: its kinematics and dynamics are the compiled chain's,
not Pinocchio's, so its numbers agree with the default loop's to rounding, not bit for bit.
Runs with it are deterministic run to run. :func:`why_not_compiled` says when it cannot run.
"""

from __future__ import annotations

import inspect
import types
from typing import Any

import numba as nb
import numpy as np
from numba.extending import overload

from .._numba_cache import file_digest, is_cached, jit
from ..control import BUILTINS, ArmState, Reference, TorqueRateLimited
from ..errors import SimulationError
from ..model.chain import (
    KinematicChain,
    fk_jacobian,
    gravity_torque,
    mass_matrix,
    mass_matrix_rnea_and_tip_bias,
    rnea,
)
from ..model.signals import measured, rate_limited
from ..plants.base import StepsTaken
from ..plants.c_api.bullet import engine_tuple
from ..plants.c_api.bullet import step_engine as bullet_step
from ..plants.c_api.mujoco import MuJoCoEngine
from ..plants.c_api.mujoco import step_engine as mujoco_step
from ..plants.torque_path import armature_engine_torque, joint_torque, motor_torque

#: Ticks per call into the compiled loop: progress and Ctrl-C are seen between calls.
CHUNK_TICKS = 500

#: The law of each packed-gains type the loop has been handed (see :func:`declare_law`).
LAWS: dict[type, Any] = {}
#: The built-in controllers' laws: their loops are cached on disk.
BUILTIN_LAWS = frozenset(cls.law for cls in BUILTINS)


def declare_law(packed_type: type, law: Any) -> None:
    """Make ``law`` the one :func:`control_law` calls for packed gains of ``packed_type``.

    Raises:
        SimulationError: another law was declared for the same packed type.
    """
    known = LAWS.setdefault(packed_type, law)
    if known is not law:
        raise SimulationError(
            f"two laws read gains packed as {packed_type.__qualname__}: {known.__name__} and "
            f"{law.__name__}; give each law a packed type of its own"
        )


def control_law(g: Any, x: ArmState, r: Reference) -> np.ndarray:
    """τ = the law declared for ``type(g)`` at (x, r) [N·m] (compiled code: resolved at compile
    time by :func:`_control_law`)."""
    return LAWS[type(g)](g, x, r)  # type: ignore[no-any-return]


@overload(control_law)
def _control_law(g, x, r):  # type: ignore[no-untyped-def]  # (numba compares the signatures)
    law = LAWS.get(getattr(g, "instance_class", None))  # type: ignore[call-overload]
    if law is None:
        return None

    def impl(g, x, r):  # type: ignore[no-untyped-def]
        return law(g, x, r)

    return impl


def _unwrapped(controller: Any) -> tuple[Any, float]:
    """(the controller inside a :class:`~kinodyn.control.base.TorqueRateLimited`, its largest
    change per tick [N·m]), or (``controller``, 0)."""
    if isinstance(controller, TorqueRateLimited):
        return controller.inner, controller.max_rate * controller.time_step
    return controller, 0.0


def why_not_compiled(plant: Any, controller: Any, on_tick: Any = None) -> str | None:
    """Why the compiled loop cannot run ``controller`` on ``plant`` (``None``: it can); with
    an ``on_tick`` hook (a video, the live view) it never can."""
    if on_tick is not None:
        return "the run calls Python every tick (on_tick: a video or the live view)"
    inner, _ = _unwrapped(controller)
    law = getattr(type(inner), "law", None)
    if law is None or getattr(inner, "packed", None) is None:
        return (
            f"{type(inner).__name__} declares no compiled law (a plain-Python controller runs "
            "in the default loop)"
        )
    access = getattr(plant, "compiled_engine", None)
    engine = access() if callable(access) else f"{type(plant).__name__} offers no engine access"
    if isinstance(engine, str):
        return engine
    try:
        KinematicChain.from_model(inner.robot)
    except Exception as exc:  # not a serial revolute chain
        return f"the arm has no compiled chain: {exc}"
    return None


def loop_cached(law: Any) -> bool:
    """Whether numba's on-disk cache holds the compiled loop for ``law`` (a built-in's: else
    its first run compiles it, ~30 s of CPU); a user's law is always built in-process."""
    if law not in BUILTIN_LAWS:
        return False
    module = law.py_func.__module__

    def for_this_law(signature: tuple[Any, ...]) -> bool:
        packed = getattr(signature[0], "instance_class", None) if signature else None
        return getattr(packed, "__module__", None) == module

    return is_cached(_loop, for_this_law)


def compile_note(spec: Any) -> str:
    """What ``--compiled`` does with the controller of ``spec`` (a
    :class:`~kinodyn.control.base.ControllerSpec`), in one line; empty when its loop is cached."""
    if spec.law is None:
        return (
            f"{spec.name}: declares no compiled law, so it runs in the default (Python) loop; "
            "its trace says loop: python"
        )
    if spec.law not in BUILTIN_LAWS:
        if user_loop_cached(spec.law):
            return ""
        return (
            f"{spec.name}: building the compiled loop around its law (~30 s of CPU, cached "
            "while its file is unchanged) ..."
        )
    if loop_cached(spec.law):
        return ""
    return (
        f"{spec.name}: compiling the closed loop (first use after an install: ~30 s of CPU, "
        "cached for the next runs) ..."
    )


def _reads(names: Any) -> tuple[bool, bool, bool, bool]:
    """The law's dynamics terms (:data:`~kinodyn.control.base.QUANTITIES`) as flags."""
    names = frozenset(names)
    return ("G" in names, "M" in names, "h" in names, "a_WE_bias" in names)


@jit
def chain_state(t, q, dq, dynamics, reads, X, J, G, M, h, bias):  # type: ignore[no-untyped-def]
    """The measured state as the compiled loop gives it to a law: the hand's kinematics and the
    dynamics terms ``reads`` asks for (:func:`_reads`), from the arm's compiled chain
    (``dynamics``: :attr:`~kinodyn.model.chain.KinematicChain.dynamics`), written into the
    work arrays X (4, 4), J (6, n) and G, M, h, bias (the terms not read are left as they are:
    NaN); the compiled twin of :meth:`~kinodyn.control.base.ArmState.measure`."""
    placements, axes, tip, masses, coms, g_W = (
        dynamics[0], dynamics[1], dynamics[2], dynamics[3], dynamics[4], dynamics[6],
    )  # fmt: skip
    reads_G, reads_M, reads_h, reads_bias = reads
    fk_jacobian(q, placements, axes, tip, X, J)
    p = X[:3, 3].copy()
    R = X[:3, :3].copy()
    v = J[:3] @ dq
    w = J[3:] @ dq
    if reads_G:
        gravity_torque(q, placements, axes, masses, coms, g_W, G)
    if reads_M or reads_h or reads_bias:
        mass_matrix_rnea_and_tip_bias(q, dq, dynamics, g_W, M, h, bias)
    return ArmState(t, q, dq, p, v, J[:3], R, w, J, G, M, h, bias)


@jit
def plant_work(n):  # type: ignore[no-untyped-def]
    """:func:`plant_tick`'s ``work`` arrays (f, X, J, h, M) for an n-joint arm."""
    return (np.zeros(3), np.empty((4, 4)), np.zeros((6, n)), np.empty(n), np.empty((n, n)))


@jit
def work_arrays(n):  # type: ignore[no-untyped-def]
    """The work arrays of :func:`chain_state` for an n-joint arm: X, J, G, M, h, bias (J and M
    column-major, as Pinocchio gives them to the default loop: the law then runs on the same
    array types, one compiled law for both loops, and the same BLAS calls); the dynamics terms
    start NaN (as the default loop's :func:`~kinodyn.control.base.unread`)."""
    return (np.empty((4, 4)), np.empty((n, 6)).T, np.full(n, np.nan), np.full((n, n), np.nan).T,
            np.full(n, np.nan), np.full(6, np.nan))  # fmt: skip


@jit
def reference_at(plan, i):  # type: ignore[no-untyped-def]
    """The plan's reference at tick ``i`` (``plan`` as :func:`_tick_loop` takes it; a p̈_d or
    ω̇_d without rows is NaN)."""
    plan_q, plan_dq, plan_ddq, plan_p, plan_dp, plan_ddp, plan_R, plan_w, plan_dw = plan
    ddp = plan_ddp[i] if plan_ddp.shape[0] > i else np.full(3, np.nan)
    dw = plan_dw[i] if plan_dw.shape[0] > i else np.full(3, np.nan)
    return Reference(plan_q[i], plan_dq[i], plan_ddq[i], plan_p[i], plan_dp[i], ddp, plan_R[i],
                     plan_w[i], dw)  # fmt: skip


@jit
def plant_tick(i, plant, work, forces, out_cmd, out_mot, out_app, out_lim, q, dq, qm, dqm, J):  # type: ignore[no-untyped-def]
    """Tick ``i`` of the plant, after the command ``out_cmd[i]``: the realistic Panda's signal
    path (the command of tick i − delay acts, the first one until then, changing by at most
    its largest step per tick), the torque path at the engine's true state (q, dq), the engine
    step, and the measured state (qm, dqm) for the next tick (with the encoder noise).

    ``plant`` = (engine: 0 PyBullet or 1 MuJoCo, its handles ``bullet`` and ``mj``, τ_max,
    b, armature, friction rows, the engine's gravity, ``signals`` = (delay ticks, noise_q
    [rad], noise_dq [rad/s], the largest command change per tick [N·m], the last command that
    acted), the noise generator, the chain's ``dynamics``); ``work`` = (f, X, J, h, M) work
    arrays; ``J`` the hand's Jacobian at the measured state; ``forces`` (n_ticks, 3) the force
    [N] on the end-effector frame in each tick (world axes; no rows: none)."""
    engine, bullet, mj, effort, b, armature, friction, g_engine, signals, rng, dynamics = plant
    f, X_true, J_true, h_true, M_true = work
    delay, noise_q, noise_dq, plant_step, acting_last = signals
    n = q.shape[0]
    noisy = noise_q != 0.0 or noise_dq != 0.0
    pushed = forces.shape[0] > 0
    has_armature = armature.shape[0] == n
    acting = out_cmd[max(i - delay, 0)].copy()
    if plant_step > 0.0:
        if i > 0:
            acting = rate_limited(acting, acting_last, plant_step)
        acting_last[:] = acting
    if pushed:
        f[:] = forces[i]
    motor = motor_torque(acting, effort)
    applied = joint_torque(motor, b, dq, friction)
    out_mot[i] = motor
    out_app[i] = applied
    tau_engine = applied
    if has_armature or pushed:
        if noisy:  # the force acts where the hand is, not where it is measured
            fk_jacobian(q, dynamics[0], dynamics[1], dynamics[2], X_true, J_true)
        else:
            J_true[:] = J
    if has_armature:
        rnea(q, dq, np.zeros(n), dynamics, g_engine, h_true)
        mass_matrix(q, dynamics, M_true)
        tau_engine = armature_engine_torque(applied, h_true, M_true, J_true[:3], f, armature)
    push = pushed and (f[0] != 0.0 or f[1] != 0.0 or f[2] != 0.0)
    if engine == 0:
        bullet_step(bullet, tau_engine, f, push, q, dq)
    else:
        mujoco_step(mj, tau_engine, f, push, q, dq, out_lim[i])
    if noisy:  # as the realistic plant's state(): q's noise, then q̇'s
        z_q = rng.standard_normal(n)
        z_dq = rng.standard_normal(n)
        qm[:] = measured(q, noise_q, z_q)
        dqm[:] = measured(dq, noise_dq, z_dq)
    else:
        qm[:] = q
        dqm[:] = dq


def _tick_loop(  # type: ignore[no-untyped-def]
    packed, reads, rate_step, last, plant, forces, times, plan, q, dq, qm, dqm, outputs,
    start, stop,
):  # fmt: skip
    """Ticks ``start`` to ``stop`` of a run (see the module docstring); returns (ticks done,
    1 if the torque or state became non-finite at the last one else 0).

    Each tick: the measured state (qm, dqm) from the chain (:func:`chain_state`, the terms
    ``reads`` asks for), the reference (:func:`reference_at`), the law (:func:`control_law`),
    the controller's torque-rate limit (``rate_step`` [N·m] per tick; the first tick passes
    unchanged; ``last`` keeps the last command), then the plant (:func:`plant_tick`, which
    steps the engine's state (q, dq)). ``outputs`` = the trace's arrays (q, q̇, x, ẋ, R, ω,
    τ_cmd, τ_motor, τ_applied, τ_limit) and the engine's true q, q̇."""
    (
        out_q,
        out_dq,
        out_x,
        out_dx,
        out_R,
        out_w,
        out_cmd,
        out_mot,
        out_app,
        out_lim,
        out_qt,
        out_dqt,
    ) = outputs
    n = q.shape[0]
    X, J, G, M, h, bias = work_arrays(n)
    work = plant_work(n)
    dynamics = plant[10]
    for i in range(start, stop):
        x = chain_state(times[i], qm, dqm, dynamics, reads, X, J, G, M, h, bias)
        out_q[i] = qm
        out_dq[i] = dqm
        out_qt[i] = q
        out_dqt[i] = dq
        out_x[i] = x.p_WE
        out_dx[i] = x.v_WE
        out_R[i] = x.R_WE
        out_w[i] = x.w_WE
        tau = control_law(packed, x, reference_at(plan, i))
        if rate_step > 0.0:
            if i > 0:
                tau = rate_limited(tau, last, rate_step)
            last[:] = tau
        if not np.isfinite(tau.sum()):  # NaN in the state shows up here too
            return i, 1
        out_cmd[i] = tau
        plant_tick(i, plant, work, forces, out_cmd, out_mot, out_app, out_lim, q, dq, qm, dqm, J)
    return stop, 0


#: The loop for the built-in laws, cached on disk; a user's law gets :func:`_loop_for` its own.
_loop = jit(_tick_loop)


def _loop_for(law: Any) -> Any:
    """The compiled loop to run ``law`` in: the cached one for a built-in; for a user's law a
    loop of its own, cached on disk with the law's source file in its freshness stamp (the
    built-ins' loop is fresh against kinodyn's sources only). Without a source file (a law
    typed into a shell) the loop is built in this process, uncached."""
    if law in BUILTIN_LAWS:
        return _loop
    return for_law(_tick_loop, law, "_tick_loop")


def for_law(template: Any, law: Any, name: str) -> Any:
    """A compiled copy of the Python function ``template`` (whose calls of
    :func:`control_law` reach a user's ``law``), cached on disk with the law's source file in
    its freshness stamp (kinodyn's own kernels are fresh against kinodyn's sources only: numba
    does not check what a cached function calls); without a source file (a law typed into a
    shell) built in this process, uncached. One per template and law file."""
    try:
        source = inspect.getsourcefile(law.py_func)
        also = file_digest(source) if source else None
    except (OSError, TypeError):
        also = None
    key = (name, also or f"uncached-{id(law)}")
    if key not in _user_loops:
        fn = types.FunctionType(template.__code__, template.__globals__, name)
        fn.__qualname__ = f"{name}_for_{key[1][:12]}"  # its own cache files
        fn.__doc__ = template.__doc__
        _user_loops[key] = jit(fn, also=also) if also else nb.njit(fastmath=False)(fn)
    return _user_loops[key]


#: The compiled functions built for users' laws in this process, by template name and their
#: laws' file digest.
_user_loops: dict[tuple[str, str], Any] = {}


def user_loop_cached(law: Any) -> bool:
    """Whether numba's disk cache holds the loop for a user's ``law`` (see :func:`_loop_for`)."""
    return is_cached(_loop_for(law))


def engine_handles(e: Any) -> tuple[int, tuple[Any, ...], tuple[Any, ...]]:
    """(0 for PyBullet or 1 for MuJoCo, the PyBullet handles, the MuJoCo handles) of a
    :class:`~kinodyn.plants.base.LoopAccess` ``e``, as compiled code takes them: the other
    engine's slot holds a typed dummy."""
    bullet = (np.zeros(10, np.int64), 0, 0, np.zeros(0, np.int32), np.zeros(0, np.int32),
              np.zeros(16), 0)  # fmt: skip
    mj = (np.zeros(3, np.int64), 0, 0, np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0),
          np.zeros((0, 3)), np.zeros(0, np.int64), np.zeros(0, np.int64), 0)  # fmt: skip
    h = e.engine
    if isinstance(h, MuJoCoEngine):
        return 1, bullet, tuple(h)
    return 0, engine_tuple(h), mj


def plant_arguments(e: Any, chain: KinematicChain) -> tuple[Any, ...]:
    """:func:`plant_tick`'s ``plant`` from a plant's :class:`~kinodyn.plants.base.LoopAccess`
    ``e`` and the arm's compiled chain (see :func:`plant_tick`)."""
    nq = len(e.q)
    acting = e.last_acting if e.last_acting is not None else np.zeros(nq)
    signals = (int(e.delay_ticks), float(e.noise_q), float(e.noise_dq),
               float(e.max_command_step), acting)  # fmt: skip
    rng = e.rng if e.rng is not None else np.random.default_rng(0)
    return (
        *engine_handles(e),
        np.ascontiguousarray(e.effort_limit, dtype=np.float64),
        np.ascontiguousarray(e.joint_damping, dtype=np.float64),
        np.ascontiguousarray(e.armature, dtype=np.float64),
        np.ascontiguousarray(e.friction, dtype=np.float64),
        np.ascontiguousarray(e.gravity_W, dtype=np.float64),
        signals,
        rng,
        chain.dynamics,
    )


class CompiledRun:
    """One run of the compiled loop: its inputs bound once, stepped chunk by chunk.

    Args:
        plant: a plant whose ``compiled_engine()`` gives a
            :class:`~kinodyn.plants.base.LoopAccess`.
        controller: a controller that declares its law (``law``, ``packed``, ``reads``),
            possibly inside a torque-rate limit.
        plan: the references.
        arrays: the trace's arrays to fill (``q``, ``dq``, ``x``, ``dx``, ``w``, ``tau_*``).
        R_out: (n_ticks, 3, 3) for the hand's orientation.
        q0, dq0: the state at tick 0 [rad, rad/s].
        forces_W: the force on the end-effector frame in each tick [N], world axes,
            (n_ticks, 3); ``None``: none.
    """

    def __init__(
        self,
        plant: Any,
        controller: Any,
        plan: Any,
        arrays: dict[str, np.ndarray],
        R_out: np.ndarray,
        q0: np.ndarray,
        dq0: np.ndarray,
        forces_W: np.ndarray | None = None,
    ) -> None:
        engine = plant.compiled_engine()
        if isinstance(engine, str):
            raise ValueError(engine)
        inner, rate_step = _unwrapped(controller)
        law = type(inner).law
        declare_law(type(inner.packed), law)
        self._loop = _loop_for(law)
        chain = KinematicChain.from_model(inner.robot)
        n_ticks, nq = len(plan), plant.nq
        self._q, self._dq = engine.q.copy(), engine.dq.copy()  # the engine's
        self._qm, self._dqm = np.array(q0, dtype=float), np.array(dq0, dtype=float)  # measured
        #: the engine's true (q, q̇) at each tick (the trace has the measured ones)
        self.q_true, self.dq_true = np.empty((n_ticks, nq)), np.empty((n_ticks, nq))
        a = arrays
        self._arrays, self._forces = arrays, forces_W

        def rows(x: np.ndarray | None, shape: tuple[int, ...]) -> np.ndarray:
            return np.empty((0, *shape)) if x is None else np.ascontiguousarray(x, np.float64)

        plant_args = plant_arguments(engine, chain)
        self._args = (
            inner.packed,
            _reads(getattr(inner, "reads", ())),
            rate_step,
            np.zeros(nq),  # the last command, kept between calls (torque-rate limit)
            plant_args,
            np.zeros((0, 3)) if forces_W is None else np.ascontiguousarray(forces_W, np.float64),
            np.ascontiguousarray(plan.t, dtype=np.float64),
            (
                rows(plan.q, (nq,)),
                rows(plan.dq, (nq,)),
                rows(plan.ddq, (nq,)),
                rows(plan.p, (3,)),
                rows(plan.dp, (3,)),
                rows(plan.ddp, (3,)),
                rows(plan.R, (3, 3)),
                rows(plan.w, (3,)),
                rows(plan.dw, (3,)),
            ),
            self._q,
            self._dq,
            self._qm,
            self._dqm,
            (a["q"], a["dq"], a["x"], a["dx"], R_out, a["w"], a["tau_cmd"], a["tau_motor"],
             a["tau_applied"], a["tau_limit"], self.q_true, self.dq_true),
        )  # fmt: skip

    def run(self, start: int, stop: int) -> tuple[int, bool]:
        """Ticks ``start`` to ``stop`` (exclusive); (ticks done in all, whether the torque or
        state became non-finite at the last one)."""
        done, status = self._loop(*self._args, start, stop)
        return int(done), bool(status)

    def steps(self, done: int) -> StepsTaken:
        """The first ``done`` ticks as the plant's ``advanced_by`` takes them."""
        a, f = self._arrays, self._forces
        return StepsTaken(
            self.q_true[:done], self.dq_true[:done], a["tau_cmd"][:done], a["tau_motor"][:done],
            a["tau_applied"][:done], None if f is None else f[:done],
        )  # fmt: skip

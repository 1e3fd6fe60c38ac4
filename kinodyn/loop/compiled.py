"""The closed loop compiled end to end: a built-in controller on a PyBullet or MuJoCo plant
without Python between ticks.

:func:`kinodyn.loop.runner.run_closed_loop` with ``compiled=True`` hands the whole run to one
numba-compiled loop that, every tick, computes the hand's kinematics and (for the controllers
that read it) G(q) with the arm's compiled chain (:mod:`kinodyn.model.chain`, read from the Pinocchio model), calls the
controller's compiled mirror of ``torque(state, reference)``, takes the command through the
plant's torque path (:mod:`kinodyn.plants.torque_path`; on the realistic Panda also its friction,
armature, delay, noise and rate limit) and steps the engine through its C API
(:mod:`kinodyn.plants.c_api.bullet`, :mod:`kinodyn.plants.c_api.mujoco`): the same plant, client
and physics as the Python loop.

What it gives up, and why it is opt-in: its numbers agree with the Python loop's (Pinocchio's
kinematics and gravity, numpy's products) to rounding, not bit for bit. Runs with it are
deterministic run to run.

It applies when the controller has a compiled mirror (``controller.compiled()`` returns one
the loop knows: the built-ins'), the plant offers engine access (``plant.compiled_engine()``),
and the run has no per-tick Python hook (``on_tick``); :func:`why_not_compiled` says what is
missing.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .._numba_cache import is_cached, jit
from ..control.impedance import compiled_torque as impedance_torque
from ..control.joint_space import compiled_torque as joint_space_torque
from ..control.osc import compiled_torque as osc_torque
from ..control.pose_impedance import compiled_torque as pose_impedance_torque
from ..control.resolved_rate import compiled_torque as resolved_rate_torque
from ..model.chain import KinematicChain, fk_jacobian, gravity_torque, mass_matrix, rnea
from ..plants.base import StepsTaken
from ..plants.c_api.bullet import engine_tuple, step_engine
from ..plants.c_api.ccall import (
    call_v_pp,
    call_v_pppppip,
)
from ..plants.c_api.mujoco import MJ_APPLY_FT, MJ_KINEMATICS, MJ_STEP

#: Ticks per call into the compiled loop: progress and Ctrl-C are seen between calls.
CHUNK_TICKS = 500

#: ``kernel(gains, i, q, dq, p_WE, R_WE, v_WE, w_WE, J_WE_W, G, dynamics, plan, tau_out)``: a
#: controller's compiled mirror of ``torque``. ``dynamics`` is the arm's
#: :attr:`~kinodyn.model.chain.KinematicChain.dynamics` (for M, C q̇, J̇ q̇), ``plan`` the
#: tuple (q_d, dq_d, ddq_d, p_d, dp_d, ddp_d, R_d, w_d, dw_d) of the plan's arrays, whose row
#: ``i`` is this tick's reference (ddp_d, R_d, w_d, dw_d have no rows where the plan has none);
#: it writes τ [N·m] to ``tau_out`` (n,); ``gains`` is the float64 vector its controller packs.
Kernel = Callable[..., None]


def _unwrapped(controller: Any) -> tuple[Any, float]:
    """(the controller inside a :class:`~kinodyn.control.base.TorqueRateLimited`, its
    largest change per tick [N·m]), or (``controller``, 0)."""
    from ..control.base import TorqueRateLimited

    if isinstance(controller, TorqueRateLimited):
        return controller.inner, controller.max_rate * controller.time_step
    return controller, 0.0


def why_not_compiled(plant: Any, controller: Any, on_tick: Any = None) -> str | None:
    """Why the compiled loop cannot run ``controller`` on ``plant`` (``None``: it can); with
    an ``on_tick`` hook (a video, the live view) it never can."""
    if on_tick is not None:
        return "the run calls Python every tick (on_tick: a video or the live view)"
    controller, _ = _unwrapped(controller)
    compiled = getattr(controller, "compiled", None)
    mirror = compiled() if callable(compiled) else None
    if mirror is None or mirror[0] not in KERNELS:
        return f"{type(controller).__name__} with these settings has no compiled torque"
    access = getattr(plant, "compiled_engine", None)
    engine = access() if callable(access) else f"{type(plant).__name__} offers no engine access"
    if isinstance(engine, str):
        return engine
    try:
        KinematicChain.from_model(controller.robot)
    except Exception as exc:  # not a serial revolute chain
        return f"the arm has no compiled chain: {exc}"
    return None


#: The compiled mirrors the loop dispatches to, by index (see :func:`_torque`): the built-in
#: controllers' ``compiled_torque`` functions.
KERNELS: tuple[Kernel, ...] = (
    joint_space_torque,
    resolved_rate_torque,
    impedance_torque,
    pose_impedance_torque,
    osc_torque,
)
#: The kernels that read G(q) (the loop computes it for those only; the operational-space
#: mirror takes gravity from its own Newton-Euler pass).
READS_G: frozenset[Kernel] = frozenset(KERNELS) - {osc_torque}


@jit
def _torque(kind, gains, i, q, dq, p, R, v, w, J, G, dynamics, plan, tau):  # type: ignore[no-untyped-def]
    """Dispatch to the compiled mirror number ``kind`` of :data:`KERNELS` (a static table, so
    that the loop compiles once and is cached on disk)."""
    if kind == 0:
        joint_space_torque(gains, i, q, dq, p, R, v, w, J, G, dynamics, plan, tau)
    elif kind == 1:
        resolved_rate_torque(gains, i, q, dq, p, R, v, w, J, G, dynamics, plan, tau)
    elif kind == 2:
        impedance_torque(gains, i, q, dq, p, R, v, w, J, G, dynamics, plan, tau)
    elif kind == 3:
        pose_impedance_torque(gains, i, q, dq, p, R, v, w, J, G, dynamics, plan, tau)
    else:
        osc_torque(gains, i, q, dq, p, R, v, w, J, G, dynamics, plan, tau)


@jit
def _engine_torque(  # type: ignore[no-untyped-def]
    i, q, dq, motor_cmd, effort, b, joint_model, dynamics, J, f, out_mot, out_app, tau_engine
):
    """The plant's torque path (:mod:`kinodyn.plants.torque_path`) at the true state (q, q̇): τ_motor
    and τ_applied into row ``i`` of the trace, and the torque the engine receives (with
    armature, τ − A(M + A)⁻¹(τ − h + Jᵀf), J the hand's Jacobian at q and f the force on it)."""
    armature, phi, g_engine = joint_model
    n = q.shape[0]
    for k in range(n):
        motor = min(max(motor_cmd[k], -effort[k]), effort[k])
        applied = motor - b[k] * dq[k]
        if phi.shape[0] == 3:  # Gaz et al.'s friction
            f1, f2, f3 = phi[0, k], phi[1, k], phi[2, k]
            applied -= f1 / (1.0 + np.exp(-f2 * (dq[k] + f3))) - f1 / (1.0 + np.exp(-f2 * f3))
        out_mot[i, k] = motor
        out_app[i, k] = applied
        tau_engine[k] = applied
    if armature.shape[0] == n:
        h = np.empty(n)
        rnea(q, dq, np.zeros(n), dynamics, g_engine, h)
        M = np.empty((n, n))
        mass_matrix(q, dynamics, M)
        rhs = np.empty(n)
        for k in range(n):
            M[k, k] += armature[k]
            rhs[k] = tau_engine[k] - h[k] + J[0, k] * f[0] + J[1, k] * f[1] + J[2, k] * f[2]
        x = np.linalg.solve(M, rhs)
        for k in range(n):
            tau_engine[k] -= armature[k] * x[k]


@jit
def _mujoco_step(mj, tau_engine, f, push, q, dq, tau_limit):  # type: ignore[no-untyped-def]
    """One MuJoCo step as :meth:`MuJoCoPlant.step` takes it: ``tau_engine`` [N·m] into
    qfrc_applied, the force ``f`` [N] at the end-effector body's origin if ``push``,
    ``mj_step``, then the state into (q, dq) and the stop torques (qfrc_constraint) into
    ``tau_limit``. ``mj`` = (addresses, model, data, qpos, qvel, qfrc_applied,
    qfrc_constraint, xpos, qadr, dadr, end-effector body)."""
    fns, m, d, qpos, qvel, qfrc_applied, qfrc_constraint, xpos, qadr, dadr, ee_body = mj
    n = q.shape[0]
    qfrc_applied[:] = 0.0
    for k in range(n):
        qfrc_applied[dadr[k]] = tau_engine[k]
    if push:
        call_v_pp(fns[MJ_KINEMATICS], m, d)
        point = xpos[ee_body].copy()
        zero = np.zeros(3)
        call_v_pppppip(
            fns[MJ_APPLY_FT], m, d, f.ctypes.data, zero.ctypes.data, point.ctypes.data,
            ee_body, qfrc_applied.ctypes.data,
        )  # fmt: skip
    call_v_pp(fns[MJ_STEP], m, d)
    for k in range(n):
        q[k] = qpos[qadr[k]]
        dq[k] = qvel[dadr[k]]
        tau_limit[k] = qfrc_constraint[dadr[k]]


@jit
def _loop(  # type: ignore[no-untyped-def]
    engine, bullet, mj,
    kind, reads_g, gains, rate_step, last,
    q, dq, qm, dqm,
    dynamics,
    effort, b, joint_model, signals, rng,
    forces,
    plan,
    out_q, out_dq, out_x, out_dx, out_R, out_w, out_cmd, out_mot, out_app, out_lim,
    out_qt, out_dqt,
    start, stop,
):  # fmt: skip
    """Ticks ``start`` to ``stop`` of a run (see the module docstring); returns (ticks done,
    1 if the torque or state became non-finite at the last one else 0).

    (q, dq) is the engine's state, (qm, dqm) the measured one the controller sees (with the
    signal path's noise). ``signals`` = (delay ticks, noise_q [rad], noise_dq [rad/s], the
    plant's largest command change per tick [N·m], the last command that acted). ``forces``
    (n_ticks, 3) holds the force [N] on the end-effector frame in each tick (world axes, at
    its origin; no rows: none). ``engine`` is 0 for PyBullet (``bullet``, see
    :func:`~kinodyn.plants.c_api.bullet.step_engine`) or 1 for MuJoCo (``mj``,
    :func:`_mujoco_step`; it writes the stop torques to ``out_lim``)."""
    placements, axes, tip, masses, coms, g_W = (
        dynamics[0],
        dynamics[1],
        dynamics[2],
        dynamics[3],
        dynamics[4],
        dynamics[6],
    )
    delay, noise_q, noise_dq, plant_step, acting_last = signals
    noisy = noise_q != 0.0 or noise_dq != 0.0
    n = q.shape[0]
    X = np.empty((4, 4))
    J = np.empty((6, n))
    G = np.full(n, np.nan)  # stays NaN for a kernel that does not read it
    tau = np.empty(n)
    acting = np.empty(n)
    tau_engine = np.empty(n)
    f = np.zeros(3)
    X_true = np.empty((4, 4))
    J_true = np.zeros((6, n))
    pushed = forces.shape[0] > 0
    p = np.empty(3)
    R = np.empty((3, 3))
    v = np.empty(3)
    w = np.empty(3)
    for i in range(start, stop):
        fk_jacobian(qm, placements, axes, tip, X, J)
        for r in range(3):
            p[r] = X[r, 3]
            for c in range(3):
                R[r, c] = X[r, c]
            vr = 0.0
            wr = 0.0
            for k in range(n):
                vr += J[r, k] * dqm[k]
                wr += J[3 + r, k] * dqm[k]
            v[r] = vr
            w[r] = wr
        out_q[i] = qm
        out_dq[i] = dqm
        out_qt[i] = q
        out_dqt[i] = dq
        out_x[i] = p
        out_dx[i] = v
        out_R[i] = R
        out_w[i] = w
        if reads_g:
            gravity_torque(qm, placements, axes, masses, coms, g_W, G)
        _torque(kind, gains, i, qm, dqm, p, R, v, w, J, G, dynamics, plan, tau)
        if rate_step > 0.0:  # TorqueRateLimited: the first tick of a run passes unchanged
            for k in range(n):
                if i > 0:
                    tau[k] = last[k] + min(max(tau[k] - last[k], -rate_step), rate_step)
                last[k] = tau[k]
        total = 0.0
        for k in range(n):
            total += tau[k]
        if not np.isfinite(total):  # NaN in the state shows up here too
            return i, 1
        out_cmd[i] = tau
        # the signal path: the command of tick i − delay acts (the first one until then),
        # changing by at most plant_step per tick
        acting[:] = out_cmd[max(i - delay, 0)]
        if plant_step > 0.0:
            for k in range(n):
                if i > 0:
                    acting[k] = acting_last[k] + min(
                        max(acting[k] - acting_last[k], -plant_step), plant_step
                    )
                acting_last[k] = acting[k]
        if pushed:
            for r in range(3):
                f[r] = forces[i, r]
            if noisy:  # the force acts where the hand is, not where it is measured
                fk_jacobian(q, placements, axes, tip, X_true, J_true)
            else:
                X_true[:] = X
                J_true[:] = J
        _engine_torque(
            i, q, dq, acting, effort, b, joint_model, dynamics, J_true, f, out_mot, out_app,
            tau_engine,
        )  # fmt: skip
        push = pushed and (f[0] != 0.0 or f[1] != 0.0 or f[2] != 0.0)
        if engine == 0:
            step_engine(bullet, tau_engine, f, push, q, dq)
        else:
            _mujoco_step(mj, tau_engine, f, push, q, dq, out_lim[i])
        if noisy:  # as the realistic plant's state(): q's noise, then q̇'s
            zq = rng.standard_normal(n)
            zdq = rng.standard_normal(n)
            for k in range(n):
                qm[k] = q[k] + noise_q * zq[k]
                dqm[k] = dq[k] + noise_dq * zdq[k]
        else:
            qm[:] = q
            dqm[:] = dq
    return stop, 0


def loop_cached() -> bool:
    """Whether numba's on-disk cache holds the compiled loop (else its first run compiles it,
    ~30 s of CPU)."""
    return is_cached(_loop)


class CompiledRun:
    """One run of the compiled loop: its inputs bound once, stepped chunk by chunk.

    Args:
        plant: a plant whose ``compiled_engine()`` gives a
            :class:`~kinodyn.plants.base.LoopAccess`.
        controller: a controller whose ``compiled()`` gives (kernel, gains).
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
        kernel, gains = inner.compiled()
        chain = KinematicChain.from_model(controller.robot)
        n_ticks, nq = len(plan), plant.nq
        self._q, self._dq = engine.q.copy(), engine.dq.copy()  # the engine's
        self._qm, self._dqm = np.array(q0, dtype=float), np.array(dq0, dtype=float)  # measured
        #: the engine's true (q, q̇) at each tick (the trace has the measured ones)
        self.q_true, self.dq_true = np.empty((n_ticks, nq)), np.empty((n_ticks, nq))
        a = arrays
        e = engine
        self._arrays, self._forces = arrays, forces_W
        acting = e.last_acting if e.last_acting is not None else np.zeros(nq)
        signals = (int(e.delay_ticks), float(e.noise_q), float(e.noise_dq),
                   float(e.max_command_step), acting)  # fmt: skip
        rng = e.rng if e.rng is not None else np.random.default_rng(0)

        def rows(x: np.ndarray | None, shape: tuple[int, ...]) -> np.ndarray:
            return np.empty((0, *shape)) if x is None else np.ascontiguousarray(x, np.float64)

        from ..plants.c_api.mujoco import MuJoCoEngine

        bullet = (np.zeros(10, np.int64), 0, 0, np.zeros(0, np.int32), np.zeros(0, np.int32),
                  np.zeros(16), 0)  # fmt: skip
        mj = (np.zeros(3, np.int64), 0, 0, np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0),
              np.zeros((0, 3)), np.zeros(0, np.int64), np.zeros(0, np.int64), 0)  # fmt: skip
        h = e.engine  # the engine's handles; the other engine's slot keeps its typed dummy
        if isinstance(h, MuJoCoEngine):
            kind_of_engine = 1
            mj = (h.addresses, int(h.model), int(h.data), h.qpos, h.qvel, h.qfrc_applied,
                  h.qfrc_constraint, h.xpos, h.qadr, h.dadr, int(h.ee_body))  # fmt: skip
        else:
            kind_of_engine = 0
            bullet = engine_tuple(h)
        self._args = (
            kind_of_engine,
            bullet,
            mj,
            KERNELS.index(kernel),
            kernel in READS_G,
            np.ascontiguousarray(gains, dtype=np.float64),
            rate_step,
            np.zeros(plant.nq),  # the last command, kept between calls (torque-rate limit)
            self._q,
            self._dq,
            self._qm,
            self._dqm,
            chain.dynamics,
            np.ascontiguousarray(e.effort_limit, dtype=np.float64),
            np.ascontiguousarray(e.joint_damping, dtype=np.float64),
            (
                np.ascontiguousarray(e.armature, dtype=np.float64),
                np.ascontiguousarray(e.friction, dtype=np.float64),
                np.ascontiguousarray(e.gravity_W, dtype=np.float64),
            ),
            signals,
            rng,
            np.zeros((0, 3)) if forces_W is None else np.ascontiguousarray(forces_W, np.float64),
            (
                rows(plan.q, (plant.nq,)),
                rows(plan.dq, (plant.nq,)),
                rows(plan.ddq, (plant.nq,)),
                rows(plan.p, (3,)),
                rows(plan.dp, (3,)),
                rows(plan.ddp, (3,)),
                rows(plan.R, (3, 3)),
                rows(plan.w, (3,)),
                rows(plan.dw, (3,)),
            ),
            a["q"],
            a["dq"],
            a["x"],
            a["dx"],
            R_out,
            a["w"],
            a["tau_cmd"],
            a["tau_motor"],
            a["tau_applied"],
            a["tau_limit"],
            self.q_true,
            self.dq_true,
        )

    def run(self, start: int, stop: int) -> tuple[int, bool]:
        """Ticks ``start`` to ``stop`` (exclusive); (ticks done in all, whether the torque or
        state became non-finite at the last one)."""
        done, status = _loop(*self._args, start, stop)  # type: ignore[call-arg]
        return int(done), bool(status)

    def steps(self, done: int) -> StepsTaken:
        """The first ``done`` ticks as the plant's ``advanced_by`` takes them."""
        a, f = self._arrays, self._forces
        return StepsTaken(
            self.q_true[:done], self.dq_true[:done], a["tau_cmd"][:done], a["tau_motor"][:done],
            a["tau_applied"][:done], None if f is None else f[:done],
        )  # fmt: skip

"""Benchmarks: ``kinodyn bench model | ik | control | fci | sweep | outputs``.

Every speed is reported next to a peer measured in the same run, as a ratio, and both sides of
a ratio are taken on **one clock**: the CPU time of the measuring thread
(``time.thread_time_ns``), which another process's time slices do not inflate, as **per-call
medians** on both sides (a tick is the interval between two ticks of a run, a bare engine step
one call; the compiled loop, which cannot be stopped per tick, is timed in blocks of 100 ticks
against blocks of 100 bare steps). Wall-clock time appears only where it is the point (a real
robot's 1 ms cycle, a sweep's points per minute) and says so in its name (``_wall``). Each
result carries the machine's load beside it (:func:`machine_load`).
"""

from __future__ import annotations

import dataclasses
import functools
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..model.robot import RobotModel

#: The clock of every ratio: this thread's CPU time [ns].
_clock = time.thread_time_ns


def machine_load() -> dict[str, Any]:
    """The machine's load beside a measurement: the 1-minute load average over the CPUs this
    process may use (above 1, runnable processes waited for a CPU: wall-clock times would be
    inflated; the CPU-time ratios are what to quote then)."""
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return {"loadavg_1min": load, "cpus": int(cpus or 1), "load_per_cpu": load / (cpus or 1)}


def _cpu_call_us(fn: Callable[[], Any], calls: int) -> float:
    """The median CPU time of one call of ``fn`` [µs] on this thread, each call timed alone
    (the clock read once per call, as a tick is)."""
    fn()  # warm up (compilation, caches)
    times = np.empty(calls)
    for i in range(calls):
        t0 = _clock()
        fn()
        times[i] = _clock() - t0
    return float(np.median(times)) / 1e3


def _bare_steps_us(
    plant: Any, bare_step: Callable[[], Any], trace: Any, calls: int, block: int = 1
) -> float:
    """The engine's bare step in the states a run went through: ``plant`` set (untimed) to
    ``calls`` states of ``trace`` (q, q̇, evenly spaced), then ``block`` bare steps from each
    timed on this thread's CPU clock; the median CPU per step [µs]. A step's cost depends on
    the state (moving joints, a joint near its stop), so the peer of a tick is a step of the
    states the ticks stepped, not of an arm at rest."""
    picks = np.linspace(0, len(trace) - 1, min(calls, len(trace))).astype(int)
    times = np.empty(len(picks))
    bare_step()  # warm up
    for j, k in enumerate(picks):
        plant.reset(trace.q[k], trace.dq[k])
        t0 = _clock()
        for _ in range(block):
            bare_step()
        times[j] = (_clock() - t0) / block
    return float(np.median(times)) / 1e3


def _tick_cpu_us(run: Callable[..., Any], n_ticks: int) -> tuple[np.ndarray, Any]:
    """The CPU time of each tick [µs] (this thread) of ``run(cpu_stamps=...)``, the interval
    between two consecutive stamps the loop takes (one clock read included), and the run's
    trace. (A kinodyn whose loop takes no stamps, measured by ``tools/loop_overhead.py``, is
    stamped through ``on_tick`` instead, which costs a Python call a tick more.)"""
    stamps = np.zeros(n_ticks, dtype=np.int64)
    try:
        trace = run(cpu_stamps=stamps)
    except TypeError as exc:
        if "cpu_stamps" not in str(exc):
            raise

        def on_tick(i: int, _plant: Any) -> None:
            stamps[i] = _clock()

        trace = run(on_tick=on_tick)
    return np.diff(stamps[: len(trace)]) / 1e3, trace


def _compiled_tick_cpu_us(
    plant: Any, controller: Any, plan: Any, block: int = 100
) -> tuple[float, Any]:
    """The median over blocks of ``block`` ticks of the CPU time per tick [µs] (this thread)
    of one compiled run, the plant reset to the plan's start, and the run's trace."""
    from ..loop.compiled import CompiledRun
    from ..loop.trace import Trace

    n = len(plan)
    trace = Trace.allocate(n, plant.nq)
    state = plant.reset(plan.q[0])
    run = CompiledRun(plant, controller, plan, trace.arrays, np.empty((n, 3, 3)), state.q, state.dq)
    times = []
    for start in range(0, n - block + 1, block):
        t0 = _clock()
        done, bad = run.run(start, start + block)
        times.append((_clock() - t0) / block)
        if bad:
            raise RuntimeError(f"the benchmark run became non-finite at tick {done}")
    done = len(times) * block
    plant.advanced_by(run.steps(done))
    return float(np.median(times)) / 1e3, trace.truncated(done)


def loop_vs_bare_step(
    plant: Any, controller: Any, plan: Any, bare_step: Callable[[], Any], rounds: int = 3
) -> dict[str, Any]:
    """The default loop's tick against the bare engine step it contains, on one clock (this
    thread's CPU time, per-call medians on both sides), ``rounds`` runs, each beside a
    measurement of bare steps from that run's own states (:func:`_bare_steps_us`): the median
    tick, the median bare step, their difference (kinodyn's own work per tick: everything but
    the engine's step) and ratio, and each round's ratio. A tick contains a step, so under any
    load the ratio stays above 1."""
    from ..loop.runner import run_closed_loop

    run = functools.partial(run_closed_loop, plant, controller, plan)
    run()  # warm-up (the law bound, caches)
    ticks, bares = [], []
    for _ in range(rounds):
        per_tick, trace = _tick_cpu_us(run, len(plan))
        ticks.append(float(np.median(per_tick)))
        bares.append(_bare_steps_us(plant, bare_step, trace, 2000))
    tick, bare = float(np.median(ticks)), float(np.median(bares))
    return {
        "tick_cpu_us": tick,
        "bare_step_cpu_us": bare,
        "own_cpu_us": tick - bare,
        "tick_vs_bare_step": tick / bare,
        "tick_vs_bare_step_rounds": (np.array(ticks) / np.array(bares)).tolist(),
    }


def _bare_at_rest(plant: Any, bare_step: Callable[[], Any], calls: int, q: np.ndarray) -> float:
    """The bare step of ``plant``'s engine [µs CPU per call] with its arm at rest at ``q``
    [rad] and gravity off (so that it neither falls nor lands on its stops), as a plant step
    at rest is timed; the plant is left at ``q`` under gravity."""
    with _weightless(plant, q):
        return _cpu_call_us(bare_step, calls)


class _weightless:
    """``with _weightless(plant, q)``: the plant at rest at ``q`` without gravity inside."""

    def __init__(self, plant: Any, q: np.ndarray) -> None:
        self.plant, self.q = plant, q

    def __enter__(self) -> None:
        self.plant.reset(self.q)
        _set_gravity(self.plant, 0.0)

    def __exit__(self, *exc: object) -> None:
        _set_gravity(self.plant, None)
        self.plant.reset(self.q)


def _set_gravity(plant: Any, g: float | None) -> None:
    """Set the engine's gravity along z [m/s²] (``None``: the plant's own)."""
    g_z = plant.gravity_z if g is None else g
    client = getattr(plant, "client", None)
    if client is not None:  # PyBullet
        client.setGravity(0.0, 0.0, g_z)
    else:  # MuJoCo
        plant.model.opt.gravity[:] = (0.0, 0.0, g_z)


def _unit(key: str) -> str:
    """The unit a result's key names (its ``_wall`` suffix, the clock, aside): ``_us`` µs,
    ``_per_s`` /s, ``_per_min`` /min, ``_s`` s, ``_mb`` MB, ``_m`` m; a ratio has none."""
    key = key.removesuffix("_wall")
    for suffix, unit in (("_us", "µs"), ("_per_s", "/s"), ("_per_min", "/min"), ("_s", "s"),
                         ("_mb", "MB"), ("_m", "m")):  # fmt: skip
        if key.endswith(suffix):
            return unit
    if "_per_min_" in key:
        return "/min"
    return ""


def table(result: dict[str, Any], prefix: str = "") -> str:
    """A benchmark result as aligned ``name  value`` lines, numbers to 3 significant figures,
    units from the key names (:func:`_unit`; a ``rate`` in [0, 1] as %, ratios bare)."""
    lines = []
    for raw_key, value in result.items():
        key = str(raw_key)
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            lines.append(table(value, prefix=f"{name}."))
        elif isinstance(value, bool) or value is None:
            lines.append(f"{name:<56} {value}")
        elif isinstance(value, int):
            lines.append(f"{name:<56} {value}")
        elif isinstance(value, float):
            unit = _unit(key)
            if "rate" in key and 0 <= value <= 1 and not unit.startswith("/"):
                lines.append(f"{name:<56} {100 * value:.3g} %")
            else:
                lines.append(f"{name:<56} {value:.3g} {unit}".rstrip())
        elif isinstance(value, list):
            lines.append(
                f"{name:<56} "
                + ", ".join(f"{v:.3g}" if isinstance(v, float) else str(v) for v in value)
            )
        else:
            lines.append(f"{name:<56} {value}")
    return "\n".join(line for line in lines if line)


def summary(what: str, result: dict[str, Any]) -> str:
    """The one line a benchmark's table ends with: the ratios it is run for ("" for a result
    without them)."""
    try:
        return _summary(what, result)
    except (KeyError, TypeError, ValueError):  # a partial result: no line
        return ""


def _summary(what: str, result: dict[str, Any]) -> str:
    r = result.get("ratios", {})
    if what == "ik" and "pose_mean_vs_roboticstoolbox" in r:
        pose, peer = result["kinodyn_pose"], result["peer_roboticstoolbox_ik_LM_pose"]
        return (
            f"summary: pose IK {r['pose_mean_vs_roboticstoolbox']:.2f}x roboticstoolbox ik_LM's "
            f"mean CPU time, {r['pose_median_vs_roboticstoolbox']:.2f}x its median (solved "
            f"{100 * pose['success_rate']:.2f} % / {100 * peer['success_rate']:.2f} %); "
            f"position IK {r['position_median_vs_roboticstoolbox']:.2f}x its median"
        )
    if what == "ik":
        return (
            f"summary: position IK {r['position_median_vs_pybullet']:.3f}x PyBullet's median "
            '(roboticstoolbox not installed: pip install -e ".[peers]")'
        )
    if what == "control":
        parts = []
        for engine in ("pybullet", "mujoco"):
            per = result.get(engine, {})
            ticks = ", ".join(f"{k} {v['tick_vs_bare_step']:.2f}" for k, v in per.items())
            if ticks:
                parts.append(f"{engine}: {ticks}")
        return "summary: default-loop tick / bare step, " + "; ".join(parts)
    if what == "model":
        return f"summary: a plant step is {r['plant_step_vs_bare_step']:.2f} bare PyBullet steps"
    if what == "fci":
        worst = max(
            (v for v in result.values() if isinstance(v, dict) and "median_vs_budget" in v),
            key=lambda v: v["median_vs_budget"],
        )
        return f"summary: the dearest controller's median tick is {worst['median_vs_budget']:.2f} of the 1 ms cycle"
    if what == "sweep":
        return (
            f"summary: {result['points_per_min_1_worker']:.1f} points/min on 1 worker, "
            f"{r['two_workers_vs_one_wall']:.2f}x that on 2"
        )
    if what == "outputs":
        return f"summary: figures and replay pages are {100 * result['python_loop']['outputs_share']:.1f} % of the CPU"
    return ""


def run(what: str, quick: bool = False) -> dict[str, Any]:
    """The benchmark ``what`` (``model``, ``ik``, ``control``, ``fci``, ``sweep`` or
    ``outputs``), its result headed by the machine's load (:func:`machine_load`, and the CPU
    time this process got per second of wall-clock time while it ran: below 1 for a
    one-thread benchmark, the machine was busy).

    Raises:
        InvalidInputError: an unknown benchmark.
    """
    from ..errors import InvalidInputError

    benches = {
        "model": bench_model,
        "ik": bench_ik,
        "control": bench_control,
        "fci": bench_fci,
        "sweep": bench_sweep,
        "outputs": bench_outputs,
    }
    if what not in benches:
        raise InvalidInputError(f"unknown benchmark {what!r}; known: {', '.join(benches)}")
    load = machine_load()
    cpu0, wall0 = time.process_time(), time.perf_counter()
    result = benches[what](quick)
    load["process_cpu_per_wall"] = (time.process_time() - cpu0) / (time.perf_counter() - wall0)
    return {"machine_load": load, **result}


def bench_model(quick: bool = False) -> dict[str, Any]:
    """Pinocchio model calls and one plant step, against PyBullet's equivalents."""
    import pinocchio as pin

    from ..plants.pybullet import PyBulletPlant

    calls = 1000 if quick else 10_000
    robot = RobotModel()
    rng = np.random.default_rng(0)
    q = robot.random_configurations(rng, 1)[0]
    plant = PyBulletPlant()
    plant.reset(q)
    p, body = plant.client, plant.body
    full = plant.full_joint_vector(q)
    zero = [0.0] * len(full)
    link = plant.link_index(robot.ee_frame)
    out: dict[str, Any] = {"calls": calls, "unit": "µs of CPU per call (median, each timed alone)"}
    m, d = robot.model, robot.data
    out["fk_jacobian"] = _cpu_call_us(lambda: robot.ee_position_jacobian(q), calls)
    out["gravity"] = _cpu_call_us(lambda: pin.computeGeneralizedGravity(m, d, q), calls)
    out["mass_matrix"] = _cpu_call_us(lambda: pin.crba(m, d, q), calls)
    tau = robot.gravity(q)

    def step() -> None:
        plant.state()
        plant.step(tau)

    plant.reset(q)
    out["plant_step"] = _cpu_call_us(step, calls)
    out["peer_pybullet"] = {
        "fk_link_state": _cpu_call_us(
            lambda: p.getLinkState(body, link, computeForwardKinematics=True), calls
        ),
        "jacobian": _cpu_call_us(
            lambda: p.calculateJacobian(body, link, [0, 0, 0], full, zero, zero), calls
        ),
        "gravity": _cpu_call_us(lambda: p.calculateInverseDynamics(body, full, zero, zero), calls),
        "mass_matrix": _cpu_call_us(lambda: p.calculateMassMatrix(body, full), calls),
        "bare_step": _bare_at_rest(plant, p.stepSimulation, calls, q),
    }
    peer = out["peer_pybullet"]
    out["ratios"] = {
        "fk_jacobian_vs_pybullet_jacobian": out["fk_jacobian"] / peer["jacobian"],
        "gravity_vs_pybullet": out["gravity"] / peer["gravity"],
        "mass_matrix_vs_pybullet": out["mass_matrix"] / peer["mass_matrix"],
        "plant_step_vs_bare_step": out["plant_step"] / peer["bare_step"],
    }
    plant.close()
    return out


def bench_ik(quick: bool = False) -> dict[str, Any]:
    """IK on seeded reachable targets (FK of random in-limit configurations), one solve each
    from the ready pose, judged alike for every solver (within ε = 1e-5 m, and 1e-4 rad for
    poses, and inside the joint limits, re-measured with kinodyn's FK): kinodyn against
    roboticstoolbox's ``ik_LM`` (when installed), target by target in interleaved rounds
    (the order alternating), on this thread's CPU clock; positions also against PyBullet's
    IK; the batch solver's threads against one (wall-clock: a parallel speed-up)."""
    from ..ik.solver import PARALLEL_MIN_TARGETS, IKSolver

    n = 300 if quick else 2000
    n_batch = 2000 if quick else 20_000
    rounds = 1 if quick else 3
    robot = RobotModel()
    rng = np.random.default_rng(2026)
    targets = np.array([robot.position(q) for q in robot.random_configurations(rng, n_batch)])
    poses = np.array([robot.pose(q) for q in robot.random_configurations(rng, n)])
    solver = IKSolver(robot)
    eps, eps_rot = solver.options.epsilon, solver.options.epsilon_rotation
    solver.solve(targets[0])
    solver.solve(poses[0])
    solver.solve_batch(targets[:PARALLEL_MIN_TARGETS])  # both kernels loaded before timing
    solver.solve_batch(targets[:8], parallel=False)
    rtb = _rtb_solver(robot)

    def kinodyn(target: np.ndarray) -> np.ndarray | None:
        r = solver.solve(target)
        return r.q if r.converged else None

    out: dict[str, Any] = {"targets": n, "rounds": rounds, "epsilon_m": eps, "epsilon_rad": eps_rot}
    ratios: dict[str, Any] = {}
    for kind, goals in (("position", targets[:n]), ("pose", poses)):
        solvers: dict[str, Callable[[np.ndarray], np.ndarray | None]] = {"kinodyn": kinodyn}
        if rtb:
            solvers["roboticstoolbox_ik_LM"] = rtb
        stats = _ik_rounds(robot, solvers, goals, rounds, eps, eps_rot)
        out[f"kinodyn_{kind}"] = stats["kinodyn"]
        if rtb:
            peer = out[f"peer_roboticstoolbox_ik_LM_{kind}"] = stats["roboticstoolbox_ik_LM"]
            for stat in ("mean", "median", "p95"):
                per_round = np.array(stats["kinodyn"][f"{stat}_us_rounds"]) / np.array(
                    peer[f"{stat}_us_rounds"]
                )
                ratios[f"{kind}_{stat}_vs_roboticstoolbox"] = float(np.median(per_round))
                ratios[f"{kind}_{stat}_vs_roboticstoolbox_rounds"] = per_round.tolist()
    t0 = time.perf_counter()
    batch = solver.solve_batch(targets)
    t_par = time.perf_counter() - t0
    t0 = time.perf_counter()
    solver.solve_batch(targets, parallel=False)
    t_ser = time.perf_counter() - t0
    out["kinodyn_batch"] = {
        "targets": n_batch,
        "success_rate": float((batch.converged & robot.limits.contains(batch.q)).mean()),
        "solves_per_s_wall": n_batch / t_par,
        "serial_solves_per_s_wall": n_batch / t_ser,
    }
    out["peer_pybullet_position"] = _bench_pybullet_ik(robot, targets[:n], eps)
    out["solve_ik"] = _solve_ik_vs_solver(robot, solver, targets[: min(n, 500)])
    out["batch_scaling"] = _batch_scaling(solver, targets, (10, 100, 1000) if quick else
                                          (10, 100, 1000, 10_000))  # fmt: skip
    out["ratios"] = {
        **ratios,
        "position_median_vs_pybullet": out["kinodyn_position"]["median_us"]
        / out["peer_pybullet_position"]["with_limits"]["median_us"],
        "solve_ik_vs_IKSolver_solve": out["solve_ik"]["ratio"],
        "batch_parallel_vs_serial_wall": t_ser / t_par,
    }
    return out


def _ik_rounds(
    robot: RobotModel,
    solvers: dict[str, Callable[[np.ndarray], np.ndarray | None]],
    goals: np.ndarray,
    rounds: int,
    eps: float,
    eps_rot: float,
) -> dict[str, dict[str, Any]]:
    """Each solver on each goal (a position (3,) or pose (4, 4)), target by target, the
    solvers' order alternating between targets and rounds, each solve timed alone on this
    thread's CPU clock; per solver the success rate (judged by :func:`_ik_solved`) and the
    mean, median and 95th percentile [µs], each the median of the rounds' (and each round's)."""
    names = list(solvers)
    times = {k: np.empty((rounds, len(goals))) for k in names}
    ok = {k: np.empty((rounds, len(goals)), bool) for k in names}
    for r in range(rounds):
        for i, goal in enumerate(goals):
            order = names if (i + r) % 2 == 0 else names[::-1]
            for k in order:
                t0 = _clock()
                q = solvers[k](goal)
                times[k][r, i] = (_clock() - t0) / 1e3
                ok[k][r, i] = q is not None and _ik_solved(robot, q, goal, eps, eps_rot)
    out = {}
    for k in names:
        t = times[k]
        per = {
            "mean_us": t.mean(axis=1),
            "median_us": np.median(t, axis=1),
            "p95_us": np.percentile(t, 95, axis=1),
        }
        out[k] = {"success_rate": float(ok[k].mean())}
        for stat, values in per.items():
            out[k][stat] = float(np.median(values))
            out[k][f"{stat}_rounds"] = values.tolist()
    return out


def _ik_solved(
    robot: RobotModel, q: np.ndarray, goal: np.ndarray, eps: float, eps_rot: float
) -> bool:
    """The one success criterion of every solver: kinodyn's FK of ``q`` within ``eps`` [m] of
    the goal's position (and ``eps_rot`` [rad] of a pose's rotation), ``q`` inside the
    limits."""
    from ..model.rotations import rotation_angle

    X = robot.pose(q)
    p_goal = goal if goal.shape == (3,) else goal[:3, 3]
    good = float(np.linalg.norm(X[:3, 3] - p_goal)) <= eps and bool(robot.limits.contains(q))
    if goal.shape == (4, 4):
        good = good and float(rotation_angle(X[:3, :3], goal[:3, :3])) <= eps_rot
    return good


def _bench_pybullet_ik(robot: RobotModel, targets: np.ndarray, eps: float) -> dict[str, Any]:
    """PyBullet's damped least-squares IK (its null-space variant with the URDF limits, and
    without), from the ready pose, on this thread's CPU clock."""
    from ..plants.pybullet import PyBulletPlant

    n = len(targets)
    peers = {}
    with PyBulletPlant() as plant:
        p, body = plant.client, plant.body
        link = plant.link_index(robot.ee_frame)
        movable = plant.movable_joint_count
        lo = list(plant.full_joint_vector(robot.limits.lower))
        hi = list(plant.full_joint_vector(robot.limits.upper))
        ranges = [h - lo_ for h, lo_ in zip(hi, lo)]
        rest = plant.full_joint_vector(robot.q_ready)
        for variant, limits in (("with_limits", True), ("without_limits", False)):
            kwargs = (
                {"lowerLimits": lo, "upperLimits": hi, "jointRanges": ranges, "restPoses": rest}
                if limits
                else {}
            )
            times, ok, err = np.empty(n), np.empty(n, bool), np.empty(n)
            for i in range(n):
                plant.reset(robot.q_ready)
                t0 = _clock()
                sol = p.calculateInverseKinematics(
                    body, link, targets[i].tolist(), maxNumIterations=200,
                    residualThreshold=eps, **kwargs,
                )  # fmt: skip
                times[i] = (_clock() - t0) / 1e3
                q = np.array(sol[:movable])[plant.arm_in_movable]
                err[i] = np.linalg.norm(robot.position(q) - targets[i])
                ok[i] = err[i] <= eps and bool(robot.limits.contains(q))
            peers[variant] = {
                "success_rate": float(ok.mean()),
                "success_rate_within_1mm": float((err <= 1e-3).mean()),
                "median_error_m": float(np.median(err)),
                "median_us": float(np.median(times)),
                "p95_us": float(np.percentile(times, 95)),
            }
    return peers


def _solve_ik_vs_solver(robot: RobotModel, solver: Any, targets: np.ndarray) -> dict[str, float]:
    """Median CPU per call [µs] of the one-shot ``solve_ik`` and of ``IKSolver.solve`` on the
    same targets, alternating call by call."""
    from ..ik.solver import solve_ik

    a, b = np.empty(len(targets)), np.empty(len(targets))
    solve_ik(robot, targets[0])
    for i, target in enumerate(targets):
        t0 = _clock()
        solve_ik(robot, target)
        t1 = _clock()
        solver.solve(target)
        a[i], b[i] = t1 - t0, _clock() - t1
    return {
        "solve_ik_median_us": float(np.median(a)) / 1e3,
        "IKSolver_solve_median_us": float(np.median(b)) / 1e3,
        "ratio": float(np.median(a) / np.median(b)),
    }


def _batch_scaling(solver: Any, targets: np.ndarray, sizes: tuple[int, ...]) -> dict[str, Any]:
    """Solves per second (wall-clock) of ``solve_batch`` with its threads and with one
    (``parallel=False``) at each size, best of three alternating repeats each; ``threads`` is
    numba's count."""
    import numba

    out: dict[Any, Any] = {"threads": int(numba.get_num_threads())}
    for size in sizes:
        chunk = targets[:size]
        best = {True: np.inf, False: np.inf}
        for _ in range(3):
            for parallel in (False, True):
                t0 = time.perf_counter()
                solver.solve_batch(chunk, parallel=parallel)
                best[parallel] = min(best[parallel], time.perf_counter() - t0)
        out[size] = {
            "serial_solves_per_s_wall": size / best[False],
            "batch_solves_per_s_wall": size / best[True],
            "batch_vs_serial_wall": best[False] / best[True],
        }
    return out


def _rtb_solver(robot: RobotModel) -> Callable[[np.ndarray], np.ndarray] | None:
    """roboticstoolbox-python's C++ ``ets().ik_LM`` on the same URDF and frame, as a solve of
    one position (3,) or pose (4, 4) from the ready pose (its own tolerance far below ours;
    judged by kinodyn's criteria), when it is installed (``pip install -e ".[peers]"``); None
    otherwise."""
    try:
        import warnings

        import xacrodoc.packages

        from ..model.robot import find_share_dir

        xacrodoc.packages.update_package_cache(
            {"example-robot-data": str(find_share_dir() / "example-robot-data")}
        )
        import roboticstoolbox as rtb

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            ets = rtb.Robot.URDF(str(robot.urdf_path)).ets(end=robot.ee_frame)
    except Exception:  # not installed, or a version whose loaders differ
        return None
    position_mask, pose_mask = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0]), np.ones(6)
    X = np.eye(4)
    q0 = robot.q_ready

    def solve(goal: np.ndarray) -> np.ndarray:
        if goal.shape == (3,):
            X[:3, 3] = goal
            sol = ets.ik_LM(X, q0=q0, mask=position_mask, joint_limits=True, tol=1e-12)
        else:
            sol = ets.ik_LM(goal, q0=q0, mask=pose_mask, joint_limits=True, tol=1e-12)
        return np.asarray(sol.q, dtype=float)

    solve(robot.position(q0))  # loaded before timing
    return solve


#: The built-in controllers :func:`bench_control` and :func:`bench_fci` time, with the space
#: their plans are in.
_CONTROLLERS = (
    ("joint-space", "JointSpaceController", "joint"),
    ("resolved-rate", "ResolvedRateController", "cartesian"),
    ("impedance", "ImpedanceController", "cartesian"),
    ("pose-impedance", "PoseImpedanceController", "cartesian"),
    ("osc", "OperationalSpaceController", "cartesian"),
)


def bench_control(quick: bool = False) -> dict[str, Any]:
    """Every built-in controller's closed-loop tick on both engines, against the bare engine
    step it contains (:func:`loop_vs_bare_step`): the default loop per tick, the compiled loop
    in blocks of 100 ticks against blocks of bare steps, the law alone per call; kinodyn's own
    CPU per tick (``own_cpu_us``) is the tick less the bare step."""
    from ..control import (
        ImpedanceController,
        JointSpaceController,
        OperationalSpaceController,
        PoseImpedanceController,
        ResolvedRateController,
    )
    from ..control.base import ArmState
    from ..ik.solver import IKSolver
    from ..loop.plan import Plan
    from ..plants.pybullet import PyBulletPlant

    seconds = 1.0 if quick else 5.0
    robot = RobotModel()
    goals = np.array([[0.45, 0.25, 0.45], [0.55, -0.2, 0.3]])
    q_goals = IKSolver(robot).solve_batch(goals).q
    out: dict[str, Any] = {
        "unit": "µs of CPU per tick (median; this thread); bare step: µs of CPU per call",
        "simulated_s": seconds,
    }
    engines: list[tuple[str, Callable[[], Any]]] = [
        ("pybullet", lambda: PyBulletPlant(joint_damping=0.1))
    ]
    try:
        from ..plants.mujoco import MuJoCoPlant

        engines.append(("mujoco", lambda: MuJoCoPlant(joint_damping=0.1)))
    except ImportError:  # pragma: no cover - mujoco is a dependency
        pass
    classes = {
        c.__name__: c
        for c in (JointSpaceController, ResolvedRateController, ImpedanceController,
                  PoseImpedanceController, OperationalSpaceController)
    }  # fmt: skip
    for engine, make in engines:
        plant = make()
        bare = _bare_step_of(plant)
        per: dict[str, Any] = {}
        for name, cls, space in _CONTROLLERS:
            ctrl = classes[cls](robot)
            plan = Plan.build(robot, robot.q_ready, q_goals, goals, space=space, time_step=1e-3,
                              segment_duration=seconds / 2, hold=0.0)  # fmt: skip
            state = ArmState.measure(robot, 0.0, robot.q_ready, np.zeros(robot.nq),
                                     getattr(ctrl, "reads", ()))  # fmt: skip
            ref = plan.at(len(plan) // 2)
            per[name] = {
                "controller_cpu_us": _cpu_call_us(functools.partial(ctrl.torque, state, ref), 5000),
                **loop_vs_bare_step(plant, ctrl, plan, bare),
                **_bench_compiled(plant, ctrl, plan, bare),
            }
        plant.close()
        out[engine] = per
    return out


def _bare_step_of(plant: Any) -> Callable[[], Any]:
    """The engine's own step of ``plant``, called as a user of the engine would: PyBullet's
    ``stepSimulation``, MuJoCo's ``mj_step``."""
    client = getattr(plant, "client", None)
    if client is not None:
        return client.stepSimulation
    import mujoco

    return functools.partial(mujoco.mj_step, plant.model, plant.data)


class _ReplayRobot:
    """The part of pylibfranka's ``Robot`` and its torque-control session that the FCI plant
    calls, answered in process from a simulated run's states: the plant's own tick (state
    read, G(q), the two rate limits, the command built, the records) runs as on a robot, with
    no network between the ticks. A benchmark harness, not a robot: it accepts every command."""

    def __init__(self, q: np.ndarray, dq: np.ndarray, O_T_EE: np.ndarray) -> None:
        from types import SimpleNamespace

        self._tick = 0
        self._sent = [0.0] * q.shape[1]
        pose = O_T_EE.T.reshape(-1).tolist()  # libfranka's column-major 4×4
        clock = SimpleNamespace(to_sec=lambda: 0.0)
        self._states = [
            SimpleNamespace(q=q[i].tolist(), dq=dq[i].tolist(), tau_J=[0.0] * q.shape[1],
                            O_T_EE=pose, time=clock, robot_mode="kMove", tau_J_d=None)
            for i in range(len(q))
        ]  # fmt: skip

    def read_once(self) -> Any:
        return self._at(0)

    def start_torque_control(self) -> _ReplayRobot:
        from ..plants.fci import PRIME_TICKS

        self._tick = -PRIME_TICKS  # the session's zero commands are answered from its start
        return self

    def _at(self, i: int) -> Any:
        state = self._states[min(max(i, 0), len(self._states) - 1)]
        state.tau_J_d = self._sent
        return state

    def readOnce(self) -> tuple[Any, Any]:  # noqa: N802 (pylibfranka's name)
        """The next state: the session's first read gives the run's first state."""
        self._tick += 1
        return self._at(self._tick - 1), None

    def writeOnce(self, torques: Any) -> None:  # noqa: N802 (pylibfranka's name)
        self._sent = list(torques.tau_J)


def bench_fci(quick: bool = False) -> dict[str, Any]:
    """What one tick of a run on a real FR3 computes on this host, against the robot's 1 ms
    cycle: the Python loop with the FCI plant (state read, law on Pinocchio's quantities,
    τ_d = τ − G(q), two rate limits, the records) for each controller, its session answered
    in process by :class:`_ReplayRobot` from a simulated run's states (the network is not
    timed). Per tick, in wall-clock time (the robot's cycle is): median, 99th and 99.9th
    percentile, the largest and the share of ticks over the budget; and in CPU time against
    the peer, a bare PyBullet step measured in the same run on the same clock. The compiled
    loop cannot drive a robot (the plant is outside it): the default loop is the robot's."""
    import warnings

    from ..control import (
        ImpedanceController,
        JointSpaceController,
        OperationalSpaceController,
        PoseImpedanceController,
        ResolvedRateController,
    )
    from ..ik.solver import IKSolver
    from ..loop.plan import Plan
    from ..loop.runner import run_closed_loop
    from ..plants.pybullet import PyBulletPlant
    from .presets import load_preset

    try:
        from ..plants.fci import FciOptions, FciPlant
    except ImportError as exc:  # pragma: no cover - the robot extra
        return {"unavailable": f"the FCI plant needs pylibfranka ({exc})"}
    arm = load_preset("fr3")
    urdf, ee, joints = arm.robot["urdf"], arm.robot["ee_frame"], arm.robot["arm_joints"]
    robot = RobotModel(urdf, ee_frame=ee, arm_joints=joints)
    ready = np.asarray(arm.robot["ready"], dtype=float)
    gains = arm.controllers  # the preset's own (the FR3's lighter wrist)
    seconds = 1.0 if quick else 10.0
    goals = np.array([[0.45, 0.25, 0.45], [0.55, -0.2, 0.3]])
    q_goals = IKSolver(robot).solve_batch(goals, q0=ready).q
    sim = PyBulletPlant(urdf, ee_frame=ee, arm_joints=joints, joint_damping=0.1)
    step = sim.client.stepSimulation
    budget_us = 1000.0
    out: dict[str, Any] = {
        "unit": "µs of computation per tick of a run on an FR3 (the network not included)",
        "robot_cycle_us": budget_us,
        "simulated_s": seconds,
    }
    bare = []
    for name, ctrl, space in (
        ("joint-space", JointSpaceController(robot, **gains["joint-space"]), "joint"),
        ("resolved-rate", ResolvedRateController(robot, **gains["resolved-rate"]), "cartesian"),
        ("impedance", ImpedanceController(robot), "cartesian"),
        ("pose-impedance", PoseImpedanceController(robot), "cartesian"),
        ("osc", OperationalSpaceController(robot), "cartesian"),
    ):
        plan = Plan.build(robot, ready, q_goals, goals, space=space, time_step=1e-3,
                          segment_duration=seconds / 2, hold=0.0)  # fmt: skip
        simulated = run_closed_loop(sim, ctrl, plan)  # the states the robot replays
        replay = _ReplayRobot(simulated.q, simulated.dq, robot.pose(simulated.q[0]))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            plant = FciPlant(urdf, address="replay", ee_frame=ee, arm_joints=joints,
                             options=FciOptions())  # fmt: skip
        plant._robot = replay  # connected: the model check is the robot's, not timed here
        ticks, cpus = [], []
        for _ in range(3):
            stamps = np.empty(len(plan))
            cpu = np.empty(len(plan), dtype=np.int64)

            def on_tick(
                i: int, _plant: Any, stamps: np.ndarray = stamps, cpu: np.ndarray = cpu
            ) -> None:
                stamps[i], cpu[i] = time.perf_counter(), _clock()

            run_closed_loop(plant, ctrl, plan, on_tick=on_tick)
            ticks.append(np.diff(stamps) * 1e6)
            cpus.append(np.diff(cpu) / 1e3)
            bare.append(_bare_steps_us(sim, step, simulated, 2000))
        plant._robot = None
        t = np.concatenate(ticks)
        out[name] = {
            "tick_median_us": float(np.median(t)),
            "tick_p99_us": float(np.percentile(t, 99)),
            "tick_p99.9_us": float(np.percentile(t, 99.9)),
            "tick_max_us": float(t.max()),
            "ticks_over_budget_rate": float(np.mean(t > budget_us)),
            "median_vs_budget": float(np.median(t)) / budget_us,
            "tick_cpu_us": float(np.median(np.concatenate(cpus))),
            "tick_cpu_vs_bare_step": float(np.median(np.concatenate(cpus)))
            / float(np.median(bare[-3:])),
        }
    out["bare_pybullet_step_cpu_us"] = float(np.median(bare))
    sim.close()
    return out


def _bench_compiled(plant: Any, ctrl: Any, plan: Any, step: Callable[[], Any]) -> dict[str, Any]:
    """The compiled loop's tick against the bare step, both in blocks of 100 on this thread's
    CPU clock, three runs each beside a bare-step measurement of its own (``{}`` but the reason
    when the compiled loop cannot take the run)."""
    from ..loop.compiled import why_not_compiled

    why = why_not_compiled(plant, ctrl)
    if why is not None:
        return {"compiled_unavailable": why}
    _compiled_tick_cpu_us(plant, ctrl, plan)  # warm-up (loads or compiles the loop)
    ticks, steps = [], []
    for _ in range(3):
        tick, trace = _compiled_tick_cpu_us(plant, ctrl, plan)
        ticks.append(tick)
        steps.append(_bare_steps_us(plant, step, trace, 20, block=100))
    ratios = np.array(ticks) / np.array(steps)
    return {
        "compiled_tick_cpu_us": float(np.median(ticks)),
        "compiled_tick_vs_bare_step": float(np.median(ratios)),
        "compiled_tick_vs_bare_step_rounds": ratios.tolist(),
    }


def bench_sweep(quick: bool = False) -> dict[str, Any]:
    """A small impedance sweep: points per minute with 1 and 2 local workers (and with the
    compiled loop on 1), and the sweep
    machinery's overhead per point against plain in-process runs of the same configurations
    with the same outputs (data only, as sweep points keep by default; the sweep's table,
    figures and page included in its time)."""
    import tempfile

    from .config import find_experiment, load_config
    from .experiments import RunOptions, run_experiment
    from .sweep import SweepSpec, run_sweep, sweep_points

    n = 2 if quick else 8
    seconds = 0.1 if quick else 2.0
    sets = (f"trajectory.segment_duration={seconds}", "trajectory.hold=0.0")
    grid = {"controller.stiffness": [300.0 + 100.0 * i for i in range(n)]}
    opts = RunOptions(progress=False, figures=False)  # as the sweep's points (data only)
    with tempfile.TemporaryDirectory(prefix="kinodyn-bench-sweep-") as tmp:
        root = Path(tmp)
        if not quick:  # imports, kernels, first plant out of the timed runs
            warm = load_config(find_experiment("impedance"), [*sets, 'name="warm-up"'])
            run_experiment(warm, root / "warm", opts)
        spec = SweepSpec(("impedance",), grid=grid, overrides=sets, jobs=1)
        configs = [p.config for p in sweep_points(spec, root / "names")]
        t0 = time.perf_counter()
        for cfg in configs:
            run_experiment(cfg, root / "plain", opts)
        t_plain = time.perf_counter() - t0
        t0 = time.perf_counter()
        run_sweep(spec, root / "sweep1", quiet=True)
        t_one = time.perf_counter() - t0
        t0 = time.perf_counter()  # the same sweep again: every point resumed, so what is left
        run_sweep(spec, root / "sweep1", quiet=True)  # is the fixed cost (configs, table, page)
        t_fixed = time.perf_counter() - t0
        t0 = time.perf_counter()
        run_sweep(dataclasses.replace(spec, jobs=2), root / "sweep2", quiet=True)
        t_two = time.perf_counter() - t0
        compiled = dataclasses.replace(spec, compiled=True)
        if not quick:  # the compiled loop loaded (or compiled) out of the timed run
            run_experiment(warm, root / "warm-compiled", dataclasses.replace(opts, compiled=True))
        t0 = time.perf_counter()
        run_sweep(compiled, root / "sweep1c", quiet=True)
        t_compiled = time.perf_counter() - t0
    return {
        "points": n,
        "simulated_s_per_point": seconds,
        "plain_runs_s": t_plain,
        "sweep_fixed_s": t_fixed,
        "points_per_min_1_worker": 60.0 * n / t_one,
        "points_per_min_2_workers": 60.0 * n / t_two,
        "points_per_min_1_worker_compiled": 60.0 * n / t_compiled,
        "ratios": {
            # everything the sweep adds, per point, for this small sweep
            "sweep_overhead_all_in_wall": t_one / t_plain - 1.0,
            # what it adds per point beyond its fixed cost (which a larger sweep spreads out)
            "sweep_overhead_per_point_wall": (t_one - t_fixed) / t_plain - 1.0,
            "two_workers_vs_one_wall": t_one / t_two,
            "compiled_vs_python_1_worker_wall": t_one / t_compiled,
        },
    }


#: The runs :func:`bench_outputs` measures: the reference study's three tracking controllers.
OUTPUT_RUNS = ("joint-space", "resolved-rate", "impedance")


def bench_outputs(quick: bool = False) -> dict[str, Any]:
    """What a run's outputs cost against the run: for each of :data:`OUTPUT_RUNS`, the CPU time
    of the run storing its data only (simulation, trace, metrics) and then of drawing its figures
    and writing its replay page from the stored folder (``kinodyn plot`` and ``kinodyn replay``
    do the same), in one process after a warm-up run (imports, kernels, first figures).

    ``trace_write_cpu_s`` is the stored trace written again (its share of the data run:
    ``trace_share``; ``trace_mb`` / ``trace_raw_mb`` its size on disk / in memory).
    ``outputs_share`` is figures and replay over all three; ``kinodyn run all`` also draws the
    push, ik and pose runs' figures, so its share differs somewhat (docs/benchmarks.md). Both
    loops are measured (``python_loop``, ``compiled_loop``): the outputs are the same, the
    simulation is not.
    """
    import tempfile

    from ..loop.trace import load_trace
    from .config import find_experiment, load_config
    from .experiments import RunOptions, replot, run_experiment
    from .replay import write_replay

    short = ["trajectory.segment_duration=0.2", "trajectory.hold=0.0"]
    sets = short if quick else []
    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="kinodyn-bench-outputs-") as tmp:
        root = Path(tmp)
        warm = load_config(find_experiment(OUTPUT_RUNS[-1]), [*short, 'name="warm-up"'])
        for compiled in (False,) if quick else (False, True):  # imports, kernels, figures
            run_experiment(warm, root, RunOptions(progress=False, compiled=compiled))
        for compiled, key in ((False, "python_loop"), (True, "compiled_loop")):
            data_only = RunOptions(progress=False, figures=False, compiled=compiled)
            runs: dict[str, dict[str, float]] = {}
            for name in OUTPUT_RUNS:
                cfg = load_config(find_experiment(name), sets)
                t0 = time.process_time()
                run_experiment(cfg, root / key, data_only)
                t1 = time.process_time()
                replot(root / key / name)
                t2 = time.process_time()
                write_replay(root / key / name)
                t3 = time.process_time()
                trace = load_trace(root / key / name)
                t4 = time.process_time()
                written = trace.save(root / "rewritten" / "trace.npz")
                t5 = time.process_time()
                runs[name] = {
                    "trace_write_cpu_s": t5 - t4,
                    "trace_share": (t5 - t4) / (t1 - t0),
                    "trace_mb": written.stat().st_size / 1e6,
                    "trace_raw_mb": sum(a.nbytes for a in trace.arrays.values()) / 1e6,
                    "data_run_cpu_s": t1 - t0,
                    "figures_cpu_s": t2 - t1,
                    "replay_cpu_s": t3 - t2,
                    "outputs_share": (t3 - t1) / (t3 - t0),
                }
            data = sum(r["data_run_cpu_s"] for r in runs.values())
            outputs = sum(r["figures_cpu_s"] + r["replay_cpu_s"] for r in runs.values())
            out[key] = {**runs, "outputs_share": outputs / (data + outputs)}
    return out

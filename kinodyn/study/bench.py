"""Benchmarks: ``kinodyn bench model | ik | control | fci | sweep | outputs``.

Speeds are medians of blocks of calls (µs per call) and are always reported next to a peer
measured in the same run (PyBullet's own routines), as ratios: shared machines are noisy, and a
ratio survives the noise better than an absolute figure.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..model.robot import RobotModel


def _median_us(fn: Callable[[], Any], calls: int, block: int = 100) -> float:
    """Median over blocks of the mean time per call [µs]."""
    fn()  # warm up (compilation, caches)
    blocks = max(calls // block, 5)
    times = np.empty(blocks)
    for b in range(blocks):
        t0 = time.perf_counter()
        for _ in range(block):
            fn()
        times[b] = (time.perf_counter() - t0) / block
    return float(np.median(times) * 1e6)


def _cpu_us(fn: Callable[[], Any], calls: int) -> float:
    """CPU time of this process per call [µs] (what the machine's other load cannot inflate as
    much as wall-clock time)."""
    fn()
    t0 = time.process_time()
    for _ in range(calls):
        fn()
    return (time.process_time() - t0) / calls * 1e6


def _tick_times(run: Callable[..., Any], n_ticks: int) -> tuple[float, float]:
    """(median wall-clock [µs] of one tick, CPU [µs] per tick) of ``run(on_tick=...)``: the
    tick is the time between two consecutive ``on_tick`` calls (the call itself, ~0.1 µs,
    included); the CPU time is the whole run's divided by its ticks."""
    stamps = np.empty(n_ticks)
    clock = time.perf_counter

    def on_tick(i: int, _plant: Any) -> None:
        stamps[i] = clock()

    cpu0 = time.process_time()
    run(on_tick=on_tick)
    cpu = (time.process_time() - cpu0) / n_ticks * 1e6
    return float(np.median(np.diff(stamps)) * 1e6), cpu


def _compiled_tick_times(
    plant: Any, controller: Any, plan: Any, block: int = 100
) -> tuple[float, float]:
    """(median over blocks of ``block`` ticks of the mean wall-clock time per tick [µs], CPU
    [µs] per tick of the whole run) of one compiled run (as :func:`_median_us` times a bare
    step), the plant reset to the plan's start."""
    from ..loop.compiled import CompiledRun
    from ..loop.trace import Trace

    n = len(plan)
    trace = Trace.allocate(n, plant.nq)
    state = plant.reset(plan.q[0])
    run = CompiledRun(plant, controller, plan, trace.arrays, np.empty((n, 3, 3)), state.q, state.dq)
    times = []
    cpu0 = time.process_time()
    for start in range(0, n - block + 1, block):
        t0 = time.perf_counter()
        done, bad = run.run(start, start + block)
        times.append((time.perf_counter() - t0) / block)
        if bad:
            raise RuntimeError(f"the benchmark run became non-finite at tick {done}")
    cpu = (time.process_time() - cpu0) / (len(times) * block) * 1e6
    plant.advanced_by(run.steps(len(times) * block))
    return float(np.median(times) * 1e6), cpu


def table(result: dict[str, Any], prefix: str = "") -> str:
    """A benchmark result as aligned ``name  value`` lines, numbers to 3 significant figures,
    units from the key names (``_us`` µs, ``_s`` s, ``_rate`` fraction, ratios bare)."""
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
            unit = "µs" if key.endswith("_us") else "s" if key.endswith("_s") else ""
            if "rate" in key and 0 <= value <= 1 and not key.endswith("_per_s"):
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


def run(what: str, quick: bool = False) -> dict[str, Any]:
    """The benchmark ``what`` (``model``, ``ik``, ``control``, ``fci``, ``sweep`` or ``outputs``).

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
    return benches[what](quick)


def bench_model(quick: bool = False) -> dict[str, Any]:
    """Pinocchio model calls and one plant step, against PyBullet's equivalents."""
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
    out: dict[str, Any] = {"calls": calls, "unit": "µs per call (median)"}
    import pinocchio as pin

    m, d = robot.model, robot.data
    out["fk_jacobian"] = _median_us(lambda: robot.ee_position_jacobian(q), calls)
    out["gravity"] = _median_us(lambda: pin.computeGeneralizedGravity(m, d, q), calls)
    out["mass_matrix"] = _median_us(lambda: pin.crba(m, d, q), calls)
    tau = robot.gravity(q)

    def step() -> None:
        plant.state()
        plant.step(tau)

    out["plant_step"] = _median_us(step, calls)
    out["peer_pybullet"] = {
        "fk_link_state": _median_us(
            lambda: p.getLinkState(body, link, computeForwardKinematics=True), calls
        ),
        "jacobian": _median_us(
            lambda: p.calculateJacobian(body, link, [0, 0, 0], full, zero, zero), calls
        ),
        "gravity": _median_us(lambda: p.calculateInverseDynamics(body, full, zero, zero), calls),
        "mass_matrix": _median_us(lambda: p.calculateMassMatrix(body, full), calls),
        "bare_step": _bare_step_at_rest(plant, q, calls),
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
    """IK on random reachable targets: kinodyn single and batch vs PyBullet's IK."""
    from ..ik.solver import PARALLEL_MIN_TARGETS, IKSolver
    from ..plants.pybullet import PyBulletPlant

    n = 300 if quick else 2000
    n_batch = 2000 if quick else 20_000
    robot = RobotModel()
    rng = np.random.default_rng(2026)
    targets = np.array([robot.position(q) for q in robot.random_configurations(rng, n_batch)])
    solver = IKSolver(robot)
    eps = solver.options.epsilon
    solver.solve(targets[0])
    solver.solve_batch(targets[:PARALLEL_MIN_TARGETS])  # both kernels loaded before timing
    solver.solve_batch(targets[:8], parallel=False)
    ok, times = _solve_one_by_one(solver, targets[:n])
    t0 = time.perf_counter()
    batch = solver.solve_batch(targets)
    t_par = time.perf_counter() - t0
    t0 = time.perf_counter()
    solver.solve_batch(targets, parallel=False)
    t_ser = time.perf_counter() - t0
    batch_ok = batch.converged & robot.limits.contains(batch.q)
    # Full-pose targets (position + orientation) from other random configurations, solved from
    # the ready pose one at a time: success within ε and ε_rotation and inside the limits.
    poses = np.array([robot.pose(q) for q in robot.random_configurations(rng, n)])
    pose_ok, pose_times = _solve_one_by_one(solver, poses)
    out: dict[str, Any] = {
        "targets": n,
        "epsilon_m": eps,
        "kinodyn": {
            "success_rate": float(ok.mean()),
            "median_us": float(np.median(times) * 1e6),
            "p95_us": float(np.percentile(times, 95) * 1e6),
            "batch_targets": n_batch,
            "batch_success_rate": float(batch_ok.mean()),
            "batch_solves_per_s": n_batch / t_par,
            "batch_serial_solves_per_s": n_batch / t_ser,
        },
        "kinodyn_pose": _timing_summary(pose_ok, pose_times),
    }
    # Peer: PyBullet's damped least-squares IK (null-space variant, with the URDF limits).
    with PyBulletPlant() as plant:
        p, body = plant.client, plant.body
        link = plant.link_index(robot.ee_frame)
        movable = plant.movable_joint_count
        lo = list(plant.full_joint_vector(robot.limits.lower))
        hi = list(plant.full_joint_vector(robot.limits.upper))
        ranges = [h - lo_ for h, lo_ in zip(hi, lo)]
        rest = plant.full_joint_vector(robot.q_ready)
        peers = {}
        for variant, limits in (("with_limits", True), ("without_limits", False)):
            kwargs = (
                {"lowerLimits": lo, "upperLimits": hi, "jointRanges": ranges, "restPoses": rest}
                if limits
                else {}
            )
            pb_times = np.empty(n)
            pb_ok = np.empty(n, bool)
            pb_err = np.empty(n)
            for i in range(n):
                plant.reset(robot.q_ready)
                t0 = time.perf_counter()
                sol = p.calculateInverseKinematics(
                    body,
                    link,
                    targets[i].tolist(),
                    maxNumIterations=200,
                    residualThreshold=eps,
                    **kwargs,
                )
                pb_times[i] = time.perf_counter() - t0
                q = np.array(sol[:movable])[plant.arm_in_movable]
                pb_err[i] = np.linalg.norm(robot.position(q) - targets[i])
                pb_ok[i] = pb_err[i] <= eps and bool(robot.limits.contains(q))
            peers[variant] = {
                "success_rate": float(pb_ok.mean()),
                "success_rate_within_1mm": float((pb_err <= 1e-3).mean()),
                "median_error_m": float(np.median(pb_err)),
                "median_us": float(np.median(pb_times) * 1e6),
                "p95_us": float(np.percentile(pb_times, 95) * 1e6),
            }
    out["peer_pybullet"] = peers
    rtb = _bench_rtb(robot, targets[:n], eps)
    rtb_pose = _bench_rtb(robot, poses, eps, solver.options.epsilon_rotation)
    if rtb is not None and rtb_pose is not None:
        out["peer_roboticstoolbox_ik_LM"] = rtb
        out["peer_roboticstoolbox_ik_LM_pose"] = rtb_pose
    out["solve_ik"] = _solve_ik_vs_solver(robot, solver, targets[: min(n, 500)])
    out["batch_scaling"] = _batch_scaling(solver, targets, (10, 100, 1000) if quick else
                                          (10, 100, 1000, 10_000))  # fmt: skip
    out["ratios"] = {
        "median_time_vs_pybullet": out["kinodyn"]["median_us"] / peers["with_limits"]["median_us"],
        "batch_parallel_vs_serial": t_ser / t_par,
        "solve_ik_vs_IKSolver_solve": out["solve_ik"]["ratio"],
    }
    if rtb is not None and rtb_pose is not None:
        out["ratios"]["median_time_vs_roboticstoolbox"] = (
            out["kinodyn"]["median_us"] / rtb["median_us"]
        )
        kp = out["kinodyn_pose"]
        out["ratios"]["pose_mean_time_vs_roboticstoolbox"] = kp["mean_us"] / rtb_pose["mean_us"]
        out["ratios"]["pose_p95_time_vs_roboticstoolbox"] = kp["p95_us"] / rtb_pose["p95_us"]
    return out


def _solve_ik_vs_solver(robot: RobotModel, solver: Any, targets: np.ndarray) -> dict[str, float]:
    """Median per call [µs] of the one-shot ``solve_ik`` and of ``IKSolver.solve`` on the same
    targets, alternating call by call (so both see the same machine load)."""
    from ..ik.solver import solve_ik

    a, b = np.empty(len(targets)), np.empty(len(targets))
    solve_ik(robot, targets[0])
    for i, target in enumerate(targets):
        t0 = time.perf_counter()
        solve_ik(robot, target)
        t1 = time.perf_counter()
        solver.solve(target)
        a[i], b[i] = t1 - t0, time.perf_counter() - t1
    return {
        "solve_ik_median_us": float(np.median(a) * 1e6),
        "IKSolver_solve_median_us": float(np.median(b) * 1e6),
        "ratio": float(np.median(a) / np.median(b)),
    }


def _batch_scaling(solver: Any, targets: np.ndarray, sizes: tuple[int, ...]) -> dict[str, Any]:
    """Solves per second of ``solve_batch`` with its threads and with one (``parallel=False``)
    at each size, best of three alternating repeats each; ``threads`` is numba's count."""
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
            "serial_solves_per_s": size / best[False],
            "batch_solves_per_s": size / best[True],
            "batch_vs_serial": best[False] / best[True],
        }
    return out


def _solve_one_by_one(solver: Any, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each target solved alone from the ready pose: (converged inside the limits, seconds)."""
    limits = solver.robot.limits
    times = np.empty(len(targets))
    ok = np.empty(len(targets), bool)
    for i, target in enumerate(targets):
        t0 = time.perf_counter()
        r = solver.solve(target)
        times[i] = time.perf_counter() - t0
        ok[i] = r.converged and bool(limits.contains(r.q))
    return ok, times


def _timing_summary(ok: np.ndarray, times: np.ndarray) -> dict[str, float]:
    return {
        "success_rate": float(ok.mean()),
        "mean_us": float(times.mean() * 1e6),
        "median_us": float(np.median(times) * 1e6),
        "p95_us": float(np.percentile(times, 95) * 1e6),
    }


def _bench_rtb(
    robot: RobotModel, targets: np.ndarray, eps: float, eps_rotation: float | None = None
) -> dict[str, Any] | None:
    """roboticstoolbox-python's C++ ``ets().ik_LM`` on the same URDF and targets (positions
    (N, 3), or poses (N, 4, 4) with ``eps_rotation``), judged by kinodyn's criteria, when it is
    installed (``pip install -e ".[peers]"``); None otherwise."""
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
    from ..model.rotations import rotation_angle

    pose = targets.ndim == 3
    mask = np.ones(6) if pose else np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0])
    times = np.empty(len(targets))
    ok = np.empty(len(targets), bool)
    X = np.eye(4)
    for i, target in enumerate(targets):
        if pose:
            X = target
        else:
            X[:3, 3] = target
        t0 = time.perf_counter()
        sol = ets.ik_LM(X, q0=robot.q_ready, mask=mask, joint_limits=True, tol=1e-12)
        times[i] = time.perf_counter() - t0
        q = np.asarray(sol.q, dtype=float)
        X_got = robot.pose(q)
        good = bool(np.linalg.norm(X_got[:3, 3] - X[:3, 3]) <= eps) and bool(
            robot.limits.contains(q)
        )
        if pose and eps_rotation is not None:
            good = good and bool(rotation_angle(X_got[:3, :3], X[:3, :3]) <= eps_rotation)
        ok[i] = good
    return _timing_summary(ok, times)


def bench_control(quick: bool = False) -> dict[str, Any]:
    """Control ticks: controller alone and the whole closed-loop tick, vs a bare PyBullet step."""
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
    from ..loop.runner import run_closed_loop
    from ..plants.pybullet import PyBulletPlant

    seconds = 1.0 if quick else 5.0
    robot = RobotModel()
    goals = np.array([[0.45, 0.25, 0.45], [0.55, -0.2, 0.3]])
    q_goals = IKSolver(robot).solve_batch(goals).q
    plant = PyBulletPlant(joint_damping=0.1)
    out: dict[str, Any] = {
        "unit": "µs per tick: median of the ticks of three runs; CPU µs per tick of those runs",
        "simulated_s": seconds,
    }
    step = plant.client.stepSimulation
    bare, bare_cpu = [], []
    for name, ctrl, space in (
        ("joint-space", JointSpaceController(robot), "joint"),
        ("resolved-rate", ResolvedRateController(robot), "cartesian"),
        ("impedance", ImpedanceController(robot), "cartesian"),
        ("pose-impedance", PoseImpedanceController(robot), "cartesian"),
        ("osc", OperationalSpaceController(robot), "cartesian"),
    ):
        plan = Plan.build(
            robot,
            robot.q_ready,
            q_goals,
            goals,
            space=space,
            time_step=1e-3,
            segment_duration=seconds / 2,
            hold=0.0,
        )
        state = ArmState.measure(robot, 0.0, robot.q_ready, np.zeros(robot.nq))
        ref = plan.at(len(plan) // 2)
        controller_us = _median_us(functools.partial(ctrl.torque, state, ref), 10_000)
        run = functools.partial(run_closed_loop, plant, ctrl, plan)
        run()  # warm-up
        ticks, cpus, steps, step_cpus = [], [], [], []
        for _ in range(3):  # each run next to a bare-step measurement: the same machine load
            steps.append(_median_us(step, 2000))
            step_cpus.append(_cpu_us(step, 2000))
            tick, cpu = _tick_times(run, len(plan))
            ticks.append(tick)
            cpus.append(cpu)
        bare += steps
        bare_cpu += step_cpus
        tick_us, cpu_us = float(np.median(ticks)), float(np.median(cpus))
        out[name] = {
            "controller_us": controller_us,
            "tick_us": tick_us,
            "tick_cpu_us": cpu_us,
            "bare_step_us": float(np.median(steps)),
            "real_time_factor_1kHz": 1e3 / tick_us,
            # per run against the bare step measured just before it, then the median
            "tick_vs_bare_step": float(np.median(np.array(ticks) / np.array(steps))),
            "tick_vs_bare_step_runs": (np.array(ticks) / np.array(steps)).tolist(),
            "tick_cpu_vs_bare_step_cpu": float(np.median(np.array(cpus) / np.array(step_cpus))),
        }
        out[name] |= _bench_compiled(plant, ctrl, plan, step)
    out["bare_pybullet_step"] = float(np.median(bare))
    out["bare_pybullet_step_cpu"] = float(np.median(bare_cpu))
    plant.close()
    out["mujoco"] = _bench_mujoco(robot, q_goals, goals, seconds)
    if out["mujoco"] is not None:
        m = out["mujoco"]
        m["plant_step_vs_pybullet_plant_step"] = m["plant_step_us"] / _plant_step_us(robot)
        m["impedance_tick_vs_pybullet_tick"] = m["impedance_tick_us"] / out["impedance"]["tick_us"]
    return out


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
    timed). Per tick: median, 99th and 99.9th percentile, the largest and the share of ticks
    over the budget; the peer is a bare PyBullet step measured in the same run. The compiled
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
        ticks = []
        for _ in range(3):
            stamps = np.empty(len(plan))

            def on_tick(i: int, _plant: Any, stamps: np.ndarray = stamps) -> None:
                stamps[i] = time.perf_counter()

            run_closed_loop(plant, ctrl, plan, on_tick=on_tick)
            ticks.append(np.diff(stamps) * 1e6)
            bare.append(_median_us(step, 2000))
        plant._robot = None
        t = np.concatenate(ticks)
        out[name] = {
            "tick_median_us": float(np.median(t)),
            "tick_p99_us": float(np.percentile(t, 99)),
            "tick_p99.9_us": float(np.percentile(t, 99.9)),
            "tick_max_us": float(t.max()),
            "ticks_over_budget_rate": float(np.mean(t > budget_us)),
            "median_vs_budget": float(np.median(t)) / budget_us,
            "median_vs_bare_step": float(np.median(t)) / float(np.median(bare[-3:])),
        }
    out["bare_pybullet_step_us"] = float(np.median(bare))
    sim.close()
    return out


def _bench_compiled(plant: Any, ctrl: Any, plan: Any, step: Callable[[], Any]) -> dict[str, Any]:
    """The compiled loop's tick against the bare step, three runs, each next to a bare-step
    measurement (``{}`` when the compiled loop cannot take the run, with the reason)."""
    from ..loop.compiled import why_not_compiled

    why = why_not_compiled(plant, ctrl)
    if why is not None:
        return {"compiled_unavailable": why}
    _compiled_tick_times(plant, ctrl, plan)  # warm-up (loads or compiles the loop)
    ticks, cpus, steps, step_cpus = [], [], [], []
    for _ in range(3):
        steps.append(_median_us(step, 2000))
        step_cpus.append(_cpu_us(step, 2000))
        tick, cpu = _compiled_tick_times(plant, ctrl, plan)
        ticks.append(tick)
        cpus.append(cpu)
    ratios = np.array(ticks) / np.array(steps)
    return {
        "compiled_tick_us": float(np.median(ticks)),
        "compiled_tick_cpu_us": float(np.median(cpus)),
        "compiled_tick_vs_bare_step": float(np.median(ratios)),
        "compiled_tick_vs_bare_step_runs": ratios.tolist(),
        "compiled_tick_cpu_vs_bare_step_cpu": float(
            np.median(np.array(cpus) / np.array(step_cpus))
        ),
    }


def _bare_step_at_rest(plant: Any, q: np.ndarray, calls: int) -> float:
    """The median bare ``stepSimulation`` [µs] of ``plant``'s arm at rest at ``q``, as the
    plant step is timed (held by gravity compensation there): here without gravity, so that
    the arm neither falls nor lands on its stops, which would make the steps dearer."""
    p = plant.client
    plant.reset(q)
    p.setGravity(0.0, 0.0, 0.0)
    try:
        return _median_us(p.stepSimulation, calls)
    finally:
        p.setGravity(0.0, 0.0, plant.gravity_z)
        plant.reset(q)


def _plant_step_us(robot: RobotModel) -> float:
    """One PyBullet plant step (state read + torque path + step), median [µs]."""
    from ..plants.pybullet import PyBulletPlant

    with PyBulletPlant(joint_damping=0.1) as plant:
        plant.reset(robot.q_ready)
        tau = robot.gravity(robot.q_ready)

        def step() -> None:
            plant.state()
            plant.step(tau)

        return _median_us(step, 3000)


def _bench_mujoco(
    robot: RobotModel, q_goals: np.ndarray, goals: np.ndarray, seconds: float
) -> dict[str, Any] | None:
    """The MuJoCo plant: its bare mj_step, its plant step and an impedance tick [µs], in the
    Python loop and compiled."""
    try:
        import mujoco
    except ImportError:
        return None
    from ..control import ImpedanceController
    from ..loop.plan import Plan
    from ..loop.runner import run_closed_loop
    from ..plants.mujoco import MuJoCoPlant

    with MuJoCoPlant(joint_damping=0.1) as plant:
        plant.reset(robot.q_ready)
        tau = robot.gravity(robot.q_ready)
        bare = _median_us(lambda: mujoco.mj_step(plant.model, plant.data), 3000)

        def step() -> None:
            plant.state()
            plant.step(tau)

        step_us = _median_us(step, 3000)
        plan = Plan.build(robot, robot.q_ready, q_goals, goals, space="cartesian",
                          time_step=1e-3, segment_duration=seconds / 2, hold=0.0)  # fmt: skip
        ctrl = ImpedanceController(robot)
        run = functools.partial(run_closed_loop, plant, ctrl, plan)
        run()  # warm-up
        ticks = [_tick_times(run, len(plan))[0] for _ in range(3)]
        compiled = _bench_compiled(
            plant, ctrl, plan, lambda: mujoco.mj_step(plant.model, plant.data)
        )
    return {
        "bare_mj_step_us": bare,
        "plant_step_us": step_us,
        "impedance_tick_us": float(np.median(ticks)),
        "impedance_tick_vs_bare_mj_step": float(np.median(ticks)) / bare,
        **{f"impedance_{k}": v for k, v in compiled.items()},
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
            "sweep_overhead_all_in": t_one / t_plain - 1.0,
            # what it adds per point beyond its fixed cost (which a larger sweep spreads out)
            "sweep_overhead_per_point": (t_one - t_fixed) / t_plain - 1.0,
            "two_workers_vs_one": t_one / t_two,
            "compiled_vs_python_1_worker": t_one / t_compiled,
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

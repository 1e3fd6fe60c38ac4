"""Pieces every experiment kind shares: goals, IK of a goal sequence, the plant, metadata."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ...errors import ConfigError, NotApplicableError, RunStoppedError
from ...ik.solver import IKBatchResult, IKSolver
from ...loop.compiled import why_not_compiled
from ...model.arms import arm_kind
from ...model.robot import RobotModel
from ...plants import PLANTS, check_plant_matches_model
from ...plants.franka import GAZ_2019_FRICTION, MENAGERIE_ARMATURE, FrankaPlant, JointModel
from ..config import ExperimentConfig
from ..goals import load_goals, split_goals
from ..rundir import versions


def goals_of(cfg: ExperimentConfig, goals_file: str | None = None) -> np.ndarray:
    """The configured goals: positions [m] (k, 3), or poses as position and xyzw quaternion
    (k, 7) (see :mod:`kinodyn.study.goals`)."""
    if goals_file:
        return np.array(load_goals(Path(goals_file)))
    if cfg.goals.positions:
        return np.array(cfg.goals.positions, dtype=float)
    return np.array(load_goals(cfg.resolve(cfg.goals.file)))


def ik_targets(goals: np.ndarray) -> np.ndarray:
    """IK targets of goal rows: the positions (k, 3), or the poses X_WE (k, 4, 4) of pose goals."""
    p, R = split_goals(goals)
    if R is None:
        return p
    X = np.tile(np.eye(4), (len(p), 1, 1))
    X[:, :3, :3], X[:, :3, 3] = R, p
    return X


def solve_goals(robot: RobotModel, cfg: ExperimentConfig, goals: np.ndarray) -> IKBatchResult:
    """IK of every goal (position or full pose) from the ready pose, as in the ik study (so
    both use the same θ_goal)."""
    solver = IKSolver(robot, cfg.ik.options(cfg.seed, cfg.ik.use_nullspace))
    return solver.solve_batch(ik_targets(goals), robot.q_ready, parallel=False)


def check_plant_applies(cfg: ExperimentConfig, robot: RobotModel) -> None:
    """Raise :class:`~kinodyn.errors.NotApplicableError` for a realistic-Franka plant on an arm
    that is not a Franka (the Panda or the FR3)."""
    kind = arm_kind(robot.joint_names, robot.urdf_path.name)
    if cfg.plant.model == "franka" and kind is None:
        raise NotApplicableError(
            f"{cfg.name}: plant.model = 'franka' is the realistic Franka arm (its armature, "
            f"friction and interface limits); this arm ({robot.urdf_path.name}) is neither a "
            "Panda nor an FR3"
        )


def make_plant(cfg: ExperimentConfig, robot: RobotModel, **kwargs: Any) -> Any:
    """The plant of ``cfg`` for ``robot`` (the same URDF, joints and end-effector frame),
    checked against the model before it is used.

    Raises:
        BackendError: the plant's FK, G or M differ from the model's (the numbers are quoted).
    """
    pc = cfg.plant
    engine = PLANTS.get(pc.engine)
    if engine.real:  # a robot: it checks kinodyn's model against itself when it starts
        return engine.build(
            robot.urdf_path,
            arm_joints=robot.joint_names,
            ee_frame=robot.ee_frame,
            time_step=pc.time_step,
            gravity=pc.gravity,
            address=pc.address,
            options=pc.fci,
        )
    realistic = pc.model == "franka"
    if realistic:
        check_plant_applies(cfg, robot)
        kwargs["joint_model"] = JointModel(
            MENAGERIE_ARMATURE if pc.franka.armature else None,
            GAZ_2019_FRICTION if pc.franka.friction else None,
        )
    plant: Any = engine.build(
        robot.urdf_path,
        arm_joints=robot.joint_names,
        ee_frame=robot.ee_frame,
        time_step=cfg.plant.time_step,
        joint_damping=cfg.plant.joint_damping,
        gravity=cfg.plant.gravity,
        joint_limits=cfg.plant.joint_limits,
        **kwargs,
    )
    try:
        if cfg.plant.gravity == -9.81:  # the model's gravity; other values skip the G check
            check_plant_matches_model(plant, robot, seed=cfg.seed)
    except BaseException:
        plant.close()
        raise
    if realistic:
        f = pc.franka
        plant = FrankaPlant(
            plant,
            delay_ticks=f.delay_ticks,
            noise_q=f.noise_q,
            noise_dq=f.noise_dq,
            max_torque_rate=f.max_torque_rate,
            seed=cfg.seed,
        )
    return plant


def loop_choice(
    opts: Any, plant: Any, controller: Any, on_tick: Any = None
) -> tuple[bool, dict[str, str]]:
    """Whether a run takes the compiled loop (asked for with ``opts.compiled`` and possible),
    and the metadata that says which loop ran and, if the compiled one was asked for and could
    not, why."""
    if not getattr(opts, "compiled", False):
        return False, {"loop": "python"}
    why = why_not_compiled(plant, controller, on_tick)
    if why is None:
        return True, {"loop": "compiled", "loop_note": ""}
    return False, {"loop": "python", "loop_note": f"the Python loop: {why}"}


def base_meta(cfg: ExperimentConfig, robot: RobotModel | None = None) -> dict[str, Any]:
    meta = {
        "experiment": cfg.name,
        "kind": cfg.kind,
        "seed": cfg.seed,
        "config": cfg.to_dict(),
        "versions": versions(),
    }
    if robot is not None:
        meta |= {
            "joints": robot.nq,
            "joint_names": list(robot.joint_names),
            "ee_frame": robot.ee_frame,
            "urdf": str(robot.urdf_path),
        }
    return meta


#: Peak memory of a run per byte of its arrays' own size (:func:`run_bytes`): the copies made
#: while its trace is measured and stored. Fitted to what runs of 100,000 and 300,000 ticks
#: add to a warm process's peak RSS (Linux's VmHWM, reset before the run; impedance,
#: joint-space, pose-osc; 7 joints): 213–215 MB and 541–567 MB, i.e. ~48 MiB for the run's
#: plant and model plus 1,640–1,760 B a tick, against the arrays' 1,120.
MEMORY_FACTOR = 1.55

#: What a run adds to its process's peak memory whatever its length [bytes] (its plant, model
#: and buffers; see :data:`MEMORY_FACTOR`).
RUN_BASE_BYTES = 48 * 1024**2

#: Share of the machine's available memory one run may take.
MAX_RUN_SHARE = 0.8

#: The limit when the available memory cannot be read [bytes].
FALLBACK_RUN_BYTES = 2 * 1024**3


def run_bytes(n_ticks: int, nq: int, runs: int = 1) -> int:
    """What a run of ``n_ticks`` adds to its process's peak memory [bytes]: its arrays —
    trace (t, 8 joint arrays, 7 of 3, 2 quaternions), plan (3 joint, p/ṗ/p̈, R, ω, ω̇) and the
    loop's R_WE buffer, float64 — times :data:`MEMORY_FACTOR`, plus :data:`RUN_BASE_BYTES`."""
    per_tick = 8 * ((1 + 8 * nq + 7 * 3 + 2 * 4) + (3 * nq + 3 * 3 + 9 + 6) + 9)
    return int(RUN_BASE_BYTES + MEMORY_FACTOR * per_tick * n_ticks * runs)


def available_memory() -> int | None:
    """The memory available to new work on this machine [bytes] (Linux's ``MemAvailable``), or
    ``None`` where it cannot be read."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def check_run_size(name: str, n_ticks: int, nq: int, runs: int = 1) -> None:
    """Refuse, before anything runs, a run that would not fit in memory: :func:`run_bytes`
    against :data:`MAX_RUN_SHARE` of the memory available now (2 GiB where that is unknown).

    Raises:
        ConfigError: it would not fit; the message gives the numbers.
    """
    need = run_bytes(n_ticks, nq, runs)
    available = available_memory()
    limit = FALLBACK_RUN_BYTES if available is None else int(MAX_RUN_SHARE * available)
    if need > limit:
        where = (
            f"{MAX_RUN_SHARE:.0%} of the {available / 1024**3:.1f} GiB available here"
            if available is not None
            else f"{limit / 1024**3:.0f} GiB: this machine's free memory cannot be read"
        )
        raise ConfigError(
            f"{name}: {runs} x {n_ticks:,} ticks would take {need / 1024**3:.1f} GiB of memory "
            f"(limit {where}); shorten the durations or use fewer goals"
        )


def require(condition: bool, message: str) -> None:
    if not condition:
        raise ConfigError(message)


def stopped(name: str, failure: Any, ticks: int, folder: Path) -> RunStoppedError:
    """The error that tells the user a run stopped and where its partial results are.

    ``failure`` is the :class:`~kinodyn.loop.runner.RunInterrupted` that stopped the loop, or the
    stop reason (a string) of a trace that ended early on a non-finite torque or state.
    """
    if isinstance(failure, str):
        interrupted, why = False, f"stopped: {failure}"
    else:
        interrupted = isinstance(failure.cause, KeyboardInterrupt)
        cause = failure.cause
        if interrupted:
            why = "interrupted"
        elif str(cause).startswith("the robot stopped"):  # a robot's own words (plants.fci)
            why = f"ended: {cause}"
        else:
            why = f"stopped by {type(cause).__name__}: {cause}"

    return RunStoppedError(
        f"{name} {why} after {ticks} ticks; the partial trace is kept in {folder} (complete: false)",
        interrupted=interrupted,
        folder=str(folder),
    )


def fmt(value: Any, spec: str, scale: float = 1.0) -> str:
    """A number for a headline or a sentence, or "n/a" when the run did not produce it."""
    try:
        x = float(value) * scale
    except (TypeError, ValueError):
        return "n/a"
    return "n/a" if x != x else format(x, spec)


def replay_page(run_dir: Path) -> list[Path]:
    """The run folder's replay page (``replay.html``), drawn from the folder alone: the
    ``pages`` of the kinds the replay shows."""
    from ..replay import write_replay

    trace = Path(run_dir) / "trace.npz"
    if trace.is_file():
        from ...loop.trace import load_trace

        if len(load_trace(run_dir)) == 0:  # stopped at tick 0: nothing to replay
            return []
    return [write_replay(run_dir)]

"""Inverse kinematics by damped least squares (Tikhonov), with a nullspace posture term.

The seed's iteration, for a target position x_d of the end-effector frame E::

    Δθ = J†(x_d − p_WE(θ)) + (I − J†J)·k·(θ̄ − θ)        J† = Jᵀ(JJᵀ + λI)⁻¹
    θ ← clip(θ + α·Δθ, θ_min, θ_max)

with J = J_WE_W[:3] (translational rows of the LOCAL_WORLD_ALIGNED Jacobian). It stops when
‖x_d − p_WE‖ <= ε (converged), or when progress stalls; then it restarts from seeded random
configurations and keeps the best configuration found. Full-pose targets add the orientation
error log(R_d R_WEᵀ) (world axes) weighted by ``orientation_weight`` [m/rad].

The loop runs in numba-compiled code (:mod:`kinodyn.ik.kernels`) on :class:`~kinodyn.model.chain.KinematicChain`,
a copy of the Pinocchio chain checked against Pinocchio in the tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .._validation import check_array, check_positive_int, check_scalar
from ..errors import InvalidInputError
from ..model.chain import KinematicChain
from ..model.robot import RobotModel
from .kernels import solve_many, solve_many_parallel, solve_one, split_pose

LAMBDA_RANGE = (1e-8, 1e-4)


#: Bounds that keep a solve's time and memory sane (1e5 restarts is 5.6 MB of starts and
#: minutes of work per unreachable goal; no real problem needs more).
MAX_ITERATIONS = 100_000
MAX_RESTARTS = 100_000
#: Batches smaller than this are solved on one thread: below it, starting and joining the
#: threads costs more than they save (``kinodyn bench ik``, ``batch_scaling``).
PARALLEL_MIN_TARGETS = 256


@dataclass(frozen=True)
class IKOptions:
    """Parameters of the damped least-squares IK, validated on construction.

    Attributes:
        alpha: step size α in (0, 1]. 1 takes the full Gauss-Newton step: fastest where the
            linearisation holds, and the joint-limit clip keeps large steps safe.
        epsilon: position tolerance ε [m] (converged when ‖x_d − p‖ <= ε); 1e-5 m matches the
            seed's reported errors (~9.5e-6 m) and is far below the Panda's repeatability.
        epsilon_rotation: orientation tolerance [rad] for pose targets.
        damping: Tikhonov λ [m²] in [1e-8, 1e-4] (the seed's range). 1e-6 keeps steps bounded
            near singularities (σ < 1e-3 m/rad) while costing nothing elsewhere.
        max_iterations: iteration limit per attempt for position targets.
        pose_max_iterations: iteration limit per attempt for full-pose targets. Pose descents
            that have not converged in 20 iterations rarely do later (a stalled attempt took
            up to 2,600 iterations); a fresh start is cheaper than grinding on.
        nullspace_gain: k in the posture term [1/iteration]; 0 switches it off. With k > 0 the
            descent goes on after reaching ε while ‖θ − θ̄‖ still falls by 0.1 % between
            converged iterates: the solution slides along the self-motion toward θ̄.
        rest_posture: θ̄ [rad], shape (nq,); the robot's ready pose when ``None``.
        restarts: how many seeded random restarts after a stalled attempt at a position
            target (position targets rarely need one).
        pose_restarts: the same for full-pose targets, which need one some 30 % of the time
            from the ready pose; with 20-iteration attempts, 300 restarts solved all of 2,000
            random reachable poses here, in 0.12 ms on average (``kinodyn bench ik``).
        seed: seed of the restart configurations (same seed, same answers).
        stall_iterations: an attempt stalls when the best error improved by less than
            ``stall_ratio`` over this many iterations.
        stall_ratio: relative improvement below which an attempt counts as stalled.
        orientation_weight: weight of the orientation error for pose targets [m/rad]
            (0.1: a radian of orientation error counts like 10 cm of position error).
    """

    alpha: float = 1.0
    epsilon: float = 1e-5
    epsilon_rotation: float = 1e-4
    damping: float = 1e-6
    max_iterations: int = 200
    pose_max_iterations: int = 20
    nullspace_gain: float = 0.0
    rest_posture: np.ndarray | None = None
    restarts: int = 30
    pose_restarts: int = 300
    seed: int = 0
    stall_iterations: int = 20
    stall_ratio: float = 1e-4
    orientation_weight: float = 0.1

    def __post_init__(self) -> None:
        check_scalar("alpha", self.alpha, low=0.0, high=1.0, low_inclusive=False)
        check_scalar("epsilon", self.epsilon, low=0.0, low_inclusive=False, unit="m")
        check_scalar(
            "epsilon_rotation", self.epsilon_rotation, low=0.0, low_inclusive=False, unit="rad"
        )
        check_scalar("damping", self.damping, low=LAMBDA_RANGE[0], high=LAMBDA_RANGE[1], unit="m^2")
        check_positive_int("max_iterations", self.max_iterations)
        check_positive_int("pose_max_iterations", self.pose_max_iterations)
        check_positive_int("pose_restarts", self.pose_restarts, minimum=0)
        if (
            max(self.max_iterations, self.pose_max_iterations) > MAX_ITERATIONS
            or max(self.restarts, self.pose_restarts) > MAX_RESTARTS
        ):
            raise InvalidInputError(
                f"max_iterations and restarts (position and pose): at most {MAX_ITERATIONS} and "
                f"{MAX_RESTARTS}, received {self.max_iterations}/{self.pose_max_iterations} and "
                f"{self.restarts}/{self.pose_restarts}"
            )
        check_scalar("nullspace_gain", self.nullspace_gain, low=0.0, high=1.0)
        check_positive_int("restarts", self.restarts, minimum=0)
        check_positive_int("seed", self.seed, minimum=0)
        check_positive_int("stall_iterations", self.stall_iterations)
        check_scalar("stall_ratio", self.stall_ratio, low=0.0, high=1.0)
        check_scalar("orientation_weight", self.orientation_weight, low=0.0, low_inclusive=False)
        if self.rest_posture is not None:
            rest = check_array("rest_posture", self.rest_posture, (None,))
            rest.setflags(write=False)
            object.__setattr__(self, "rest_posture", rest)


@dataclass(frozen=True)
class IKResult:
    """Outcome of one IK solve.

    Attributes:
        q: best joint configuration found [rad], shape (nq,), inside the joint limits.
        error: position residual ‖x_d − p_WE(q)‖ [m] at ``q`` (the true residual).
        orientation_error: rotation residual [rad] (0 for position targets).
        iterations: iterations over all attempts.
        converged: whether the residual met the tolerance(s).
        restarts: restarts used (0 when the first descent converged).
    """

    q: np.ndarray
    error: float
    orientation_error: float
    iterations: int
    converged: bool
    restarts: int


@dataclass(frozen=True)
class IKBatchResult:
    """Outcomes of a batch of solves, as arrays over targets (N = number of targets)."""

    q: np.ndarray  # (N, nq)
    error: np.ndarray  # (N,)
    orientation_error: np.ndarray  # (N,)
    iterations: np.ndarray  # (N,)
    converged: np.ndarray  # (N,) bool
    restarts: np.ndarray  # (N,)

    def __len__(self) -> int:
        return len(self.error)

    def __getitem__(self, i: int) -> IKResult:
        return IKResult(
            self.q[i].copy(),
            float(self.error[i]),
            float(self.orientation_error[i]),
            int(self.iterations[i]),
            bool(self.converged[i]),
            int(self.restarts[i]),
        )


@dataclass
class IKSolver:
    """Damped least-squares IK for one robot and frame; reuse it across many targets.

    Args:
        robot: the model (its limits and chain are read once).
        options: :class:`IKOptions`.
        frame: target frame (the robot's end-effector frame when ``None``).

    Example:
        >>> solver = IKSolver(RobotModel())
        >>> result = solver.solve([0.5, 0.2, 0.4])
        >>> result.converged, result.error <= 1e-5
        (True, True)
    """

    robot: RobotModel
    options: IKOptions = field(default_factory=IKOptions)
    frame: str | None = None

    def __post_init__(self) -> None:
        self.chain = KinematicChain.from_model(self.robot, self.frame)
        n = self.robot.nq
        rest = self.options.rest_posture
        if rest is None:
            rest = self.robot.q_ready
        elif rest.shape != (n,):
            raise InvalidInputError(f"rest_posture: expected shape ({n},), received {rest.shape}")
        self._rest = np.ascontiguousarray(rest, dtype=np.float64)
        lo, hi = self.robot.limits.lower, self.robot.limits.upper
        rng = np.random.default_rng(self.options.seed)
        most = max(self.options.restarts, self.options.pose_restarts)
        starts = np.ascontiguousarray(rng.uniform(lo, hi, size=(most, n)))
        # the same seeded sequence for both target kinds; each uses its first `restarts` rows
        self._starts_pos = starts[: self.options.restarts]
        self._starts_pose = starts[: self.options.pose_restarts]
        self._lo, self._hi = lo.copy(), hi.copy()
        self._ready = np.ascontiguousarray(np.clip(self.robot.q_ready, lo, hi))
        self._eye = np.eye(3)
        self._prm_pos, self._prm_pose = self._params(False), self._params(True)

    def with_options(self, **changes: Any) -> IKSolver:
        """A solver with some options changed (``solver.with_options(nullspace_gain=0.5)``)."""
        return IKSolver(self.robot, replace(self.options, **changes), self.frame)

    # ------------------------------------------------------------------ inputs
    def _targets(self, target: object, batch: bool) -> tuple[np.ndarray, np.ndarray, bool]:
        """Return (positions (N, 3), rotations (N, 3, 3), is_pose)."""
        arr = np.asarray(target, dtype=object if isinstance(target, str) else None)
        shape = arr.shape
        lead = (None,) if batch else ()
        if shape[-1:] == (3,) and len(shape) == len(lead) + 1:
            p = check_array("target", target, (*lead, 3)).reshape(-1, 3)
            return p, np.tile(np.eye(3), (len(p), 1, 1)), False
        if shape[-2:] == (4, 4) and len(shape) == len(lead) + 2:
            X = check_array("target", target, (*lead, 4, 4)).reshape(-1, 4, 4)
            R = X[:, :3, :3]
            if np.abs(R @ R.transpose(0, 2, 1) - np.eye(3)).max() > 1e-6 or np.any(
                np.linalg.det(R) < 0
            ):
                raise InvalidInputError("target: the rotation block of a pose must be a rotation")
            return np.ascontiguousarray(X[:, :3, 3]), np.ascontiguousarray(R), True
        want = "(N, 3) positions or (N, 4, 4) poses" if batch else "(3,) position or (4, 4) pose"
        raise InvalidInputError(f"target: expected a {want} [m], received shape {shape}")

    def _starts_for(self, q0: object | None, n_targets: int) -> np.ndarray:
        n = self.robot.nq
        if q0 is None:
            q = np.tile(self.robot.q_ready, (n_targets, 1))
        else:
            q = check_array("q0", q0, (n,) if np.ndim(q0) == 1 else (n_targets, n))  # type: ignore[arg-type]
            q = np.tile(q, (n_targets, 1)) if q.ndim == 1 else q
        return np.ascontiguousarray(np.clip(q, self._lo, self._hi))

    def _params(self, is_pose: bool) -> np.ndarray:
        o = self.options
        return np.array(
            [
                o.alpha,
                o.epsilon,
                o.epsilon_rotation,
                o.damping,
                o.pose_max_iterations if is_pose else o.max_iterations,
                o.nullspace_gain,
                o.stall_iterations,
                o.stall_ratio,
                o.orientation_weight,
                1.0 if is_pose else 0.0,
            ]
        )

    def _shared(self, is_pose: bool) -> tuple[np.ndarray, ...]:
        """The kernel arguments common to every target: restarts, limits, θ̄, options, chain."""
        c = self.chain
        prm, starts = (
            (self._prm_pose, self._starts_pose) if is_pose else (self._prm_pos, self._starts_pos)
        )
        return (starts, self._lo, self._hi, self._rest, prm, c.placements, c.axes, c.tip)

    # ------------------------------------------------------------------ solving
    def solve(self, target: object, q0: object | None = None) -> IKResult:
        """Solve for one target: a position p_WE [m] (3,) or a pose X_WE (4, 4).

        Args:
            target: desired position or pose of the frame in the world.
            q0: start configuration [rad] (the ready pose when ``None``).
        """
        if (
            type(target) is np.ndarray
            and target.shape == (3,)
            and target.dtype == np.float64
            and math.isfinite(target.sum())
        ):
            p, R, is_pose = target, self._eye, False  # fast path: a valid position array
        elif (
            type(target) is np.ndarray
            and target.shape == (4, 4)
            and target.dtype == np.float64
            and split_pose(target, p := np.empty(3), R := np.empty((3, 3)))
        ):
            is_pose = True  # fast path: a plainly valid pose array
        else:
            P, Rs, is_pose = self._targets(target, batch=False)
            p, R = P[0], Rs[0]
        q = self._ready if q0 is None else self._starts_for(q0, 1)[0]
        q_out = np.empty(self.robot.nq)
        st = np.empty(5)
        solve_one(p, R, q, *self._shared(is_pose), q_out, st)  # type: ignore[call-arg]
        return IKResult(
            q_out, float(st[0]), float(st[1]), int(st[2]), bool(st[3] > 0.5), int(st[4])
        )

    def solve_batch(
        self, targets: object, q0: object | None = None, *, parallel: bool = True
    ) -> IKBatchResult:
        """Solve many targets at once, (N, 3) positions or (N, 4, 4) poses, in parallel threads
        (numba's, when ``parallel`` and N >= :data:`PARALLEL_MIN_TARGETS`).

        Gives the same answers as :meth:`solve` target by target. ``q0`` is one start (nq,) for
        all targets or one per target (N, nq).
        """
        p, R, is_pose = self._targets(targets, batch=True)
        return self._solve(p, R, self._starts_for(q0, len(p)), is_pose, parallel=parallel)

    def _solve(self, p, R, q0, is_pose, parallel) -> IKBatchResult:  # type: ignore[no-untyped-def]
        n_t, n = len(p), self.robot.nq
        q_out = np.empty((n_t, n))
        stats = np.empty((n_t, 5))
        kernel = solve_many_parallel if parallel and n_t >= PARALLEL_MIN_TARGETS else solve_many
        kernel(p, R, q0, *self._shared(is_pose), q_out, stats)  # type: ignore[call-arg]
        return IKBatchResult(
            q=q_out,
            error=stats[:, 0].copy(),
            orientation_error=stats[:, 1].copy(),
            iterations=stats[:, 2].astype(np.int64),
            converged=stats[:, 3] > 0.5,
            restarts=stats[:, 4].astype(np.int64),
        )


def solve_ik(
    robot: RobotModel, target: object, q0: object | None = None, **options: Any
) -> IKResult:
    """One-shot IK: ``solve_ik(robot, [0.5, 0.2, 0.4], nullspace_gain=0.5)``.

    ``options`` are :class:`IKOptions` fields; an unknown name raises an error listing them.
    The solver built for a robot and a set of options is kept (a few per robot, released with
    the robot), so repeated calls cost what :meth:`IKSolver.solve` costs; the answers are the
    same as with a new solver (its random restarts come from ``options.seed``).
    """
    global _SOLVERS
    try:  # the fast path: the same robot and options as an earlier call
        key = tuple(sorted(options.items()))
        solver = _SOLVERS.get(robot, {}).get(key) if _SOLVERS is not None else None
    except TypeError:  # an unhashable option value (an array)
        key, solver = None, None
    if solver is None:
        valid = set(IKOptions.__dataclass_fields__)
        unknown = sorted(set(options) - valid)
        if unknown:
            raise InvalidInputError(f"unknown IK options {unknown}; valid options: {sorted(valid)}")
        solver = _cached_solver(robot, IKOptions(**options), key)
    return solver.solve(target, q0)


_SOLVERS: Any = None  # weakref.WeakKeyDictionary: robot -> {options: IKSolver}


def _cached_solver(robot: RobotModel, options: IKOptions, key: Any = None) -> IKSolver:
    """The solver of ``robot`` and ``options`` (kept under ``key``, by default the options)."""
    import weakref

    global _SOLVERS
    if _SOLVERS is None:
        _SOLVERS = weakref.WeakKeyDictionary()
    if key is None:
        try:
            key = hash(options)
        except TypeError:  # an array-valued option: no cache
            return IKSolver(robot, options)
    per_robot = _SOLVERS.setdefault(robot, {})
    solver = per_robot.get(key)
    if solver is None or solver.options != options:
        if len(per_robot) >= 8:
            per_robot.pop(next(iter(per_robot)))
        solver = per_robot[key] = IKSolver(robot, options)
    return solver

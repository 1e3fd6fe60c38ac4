"""IK: convergence on reachable targets, true residuals on unreachable ones, nullspace, batch."""

from __future__ import annotations

import numpy as np
import pytest

from kinodyn.errors import FrameNotFoundError, InvalidInputError
from kinodyn.ik.solver import IKOptions, IKSolver, solve_ik
from kinodyn.model.chain import KinematicChain

UNREACHABLE = np.array([[1.2, 0.0, 0.5], [0.0, 0.0, 1.5], [0.0, 0.0, -0.5], [0.6, -0.6, 1.0]])


@pytest.fixture(scope="module")
def solver(robot):
    return IKSolver(robot)


@pytest.fixture(scope="module")
def reachable(robot):
    q = robot.random_configurations(np.random.default_rng(7), 10_000)
    return np.array([robot.position(qi) for qi in q])


def test_reachable_targets_converge_inside_limits(robot, solver, reachable):
    res = solver.solve_batch(reachable)
    eps = solver.options.epsilon
    ok = res.converged & (res.error <= eps) & robot.limits.contains(res.q)
    assert ok.mean() >= 0.999, f"only {ok.mean():.2%} solved"
    # the reported error is the true residual of the returned q
    for i in range(0, len(reachable), 997):
        assert np.linalg.norm(robot.position(res.q[i]) - reachable[i]) == pytest.approx(
            res.error[i], abs=1e-12
        )


def test_batch_equals_one_by_one(solver, reachable):
    targets = reachable[:200]
    batch = solver.solve_batch(targets)
    for i in range(0, 200, 7):
        single = solver.solve(targets[i])
        np.testing.assert_array_equal(single.q, batch.q[i])
        assert single.iterations == batch[i].iterations


def _true_min_distance(robot, goal, starts=120):
    """Independent answer: L-BFGS-B on the squared distance from many random starts."""
    from scipy.optimize import minimize

    chain = KinematicChain.from_model(robot)

    def f(q):
        X, J = chain.pose_jacobian(q)
        d = X[:3, 3] - goal
        return d @ d, 2 * J[:3].T @ d

    bounds = list(zip(robot.limits.lower, robot.limits.upper))
    best = np.inf
    for q0 in robot.random_configurations(np.random.default_rng(11), starts):
        out = minimize(
            f,
            q0,
            jac=True,
            bounds=bounds,
            method="L-BFGS-B",
            options={"ftol": 1e-15, "gtol": 1e-12},
        )
        best = min(best, float(np.sqrt(out.fun)))
    return best


@pytest.mark.parametrize("goal", UNREACHABLE.tolist())
def test_unreachable_targets_report_the_minimal_distance(robot, solver, goal):
    res = solver.solve(goal)
    assert not res.converged and res.restarts == solver.options.restarts
    assert robot.limits.contains(res.q)
    assert np.linalg.norm(robot.position(res.q) - goal) == pytest.approx(res.error, abs=1e-12)
    truth = _true_min_distance(robot, np.array(goal))
    assert res.error - truth <= 1e-4, f"reported {res.error:.6f} m, reachable {truth:.6f} m"


def test_nullspace_keeps_the_arm_nearer_the_rest_posture(robot, solver, reachable):
    targets = reachable[:2000]
    plain = solver.solve_batch(targets)
    null = solver.with_options(nullspace_gain=0.1).solve_batch(targets)
    assert null.converged.mean() >= 0.999
    d_plain = np.linalg.norm(plain.q - robot.q_ready, axis=1)
    d_null = np.linalg.norm(null.q - robot.q_ready, axis=1)
    assert d_null.mean() < 0.9 * d_plain.mean()


def test_full_pose_targets(robot, solver):
    rng = np.random.default_rng(3)
    q = robot.random_configurations(rng, 50, margin=0.2)
    poses = np.array([robot.pose(qi) for qi in q])
    res = solver.solve_batch(poses)
    assert res.converged.mean() >= 0.98
    for i in np.flatnonzero(res.converged):
        X = robot.pose(res.q[i])
        assert np.linalg.norm(X[:3, 3] - poses[i][:3, 3]) <= solver.options.epsilon
        cos = (np.trace(X[:3, :3].T @ poses[i][:3, :3]) - 1) / 2
        assert np.arccos(np.clip(cos, -1, 1)) <= 2 * solver.options.epsilon_rotation


def test_angles_are_reported_in_minus_pi_pi_where_limits_allow(robot, solver, reachable):
    res = solver.solve_batch(reachable[:500])
    wrappable = np.delete(res.q, 5, axis=1)  # joint 6's range [−0.0175, 3.7525] crosses π
    assert np.all(np.abs(wrappable) <= np.pi)


def test_same_seed_same_answer_and_solve_ik_shortcut(robot):
    goal = UNREACHABLE[0]
    a = solve_ik(robot, goal, seed=4)
    b = solve_ik(robot, goal, seed=4)
    np.testing.assert_array_equal(a.q, b.q)
    with pytest.raises(InvalidInputError, match="valid options"):
        solve_ik(robot, goal, lamda=1e-6)


@pytest.mark.parametrize(
    "options, match",
    [
        ({"damping": 1e-2}, "damping"),
        ({"damping": 0.0}, "damping"),
        ({"alpha": 0.0}, "alpha"),
        ({"alpha": 1.5}, "alpha"),
        ({"epsilon": 0.0}, "epsilon"),
        ({"epsilon": -1e-5}, "epsilon"),
        ({"max_iterations": 0}, "max_iterations"),
        ({"rest_posture": [0.0] * 6}, "rest_posture"),
    ],
)
def test_bad_options_are_rejected(robot, options, match):
    with pytest.raises(InvalidInputError, match=match):
        IKSolver(robot, IKOptions(**options))


@pytest.mark.parametrize("target", [[np.nan, 0, 0.5], [0.5, 0.2], np.eye(3), "here"])
def test_bad_targets_are_rejected(solver, target):
    with pytest.raises(InvalidInputError, match="target"):
        solver.solve(target)


def test_unknown_frame(robot):
    with pytest.raises(FrameNotFoundError):
        IKSolver(robot, frame="tool0")


def test_solve_ik_reuses_its_solver_and_answers_as_a_new_one(robot):
    from kinodyn.ik.solver import IKOptions, IKSolver, _cached_solver, solve_ik

    a = solve_ik(robot, [0.5, 0.2, 0.4], nullspace_gain=0.1)
    b = IKSolver(robot, IKOptions(nullspace_gain=0.1)).solve([0.5, 0.2, 0.4])
    assert np.array_equal(a.q, b.q) and a.iterations == b.iterations
    s1 = _cached_solver(robot, IKOptions(nullspace_gain=0.1))
    assert _cached_solver(robot, IKOptions(nullspace_gain=0.1)) is s1  # built once
    assert _cached_solver(robot, IKOptions(nullspace_gain=0.2)) is not s1


def _same_result(a, b):
    assert np.array_equal(a.q, b.q)
    for name, kind in (("error", float), ("orientation_error", float), ("iterations", int),
                       ("converged", bool), ("restarts", int)):  # fmt: skip
        x, y = getattr(a, name), getattr(b, name)
        assert type(x) is kind and type(y) is kind and x == y, name


def test_one_solve_equals_its_row_of_a_batch_on_every_path(robot):
    """Positions as arrays (the fast path) and as lists, poses, from the ready pose and from a
    given start: solve(target) is the batch's row, field by field and type by type."""
    from kinodyn.ik.solver import IKSolver

    rng = np.random.default_rng(11)
    qs = robot.random_configurations(rng, 6)
    positions = np.array([robot.position(q) for q in qs])
    positions[-1] = [0.0, 0.0, 2.0]  # unreachable: not converged, restarts used
    poses = np.array([robot.pose(q) for q in qs[:3]])
    solver = IKSolver(robot)
    q0 = robot.q_ready + 0.05
    for targets in (positions, poses):
        for start in (None, q0):
            batch = solver.solve_batch(targets, start)
            serial = solver.solve_batch(targets, start, parallel=False)
            for i, target in enumerate(targets):
                one = solver.solve(target, start)
                _same_result(one, batch[i])
                _same_result(one, serial[i])
                _same_result(one, solver.solve(target.tolist(), start))
            assert batch[0].q is not batch.q[0]  # a row is a copy
    far = solver.solve(positions[-1])
    assert not far.converged and far.restarts > 0 and far.error > 0.5
    assert solver.solve(poses[0]).orientation_error <= solver.options.epsilon_rotation
    assert solver.solve(positions[0]).orientation_error == 0.0


def test_solve_ik_answers_as_a_new_solver_whatever_it_keeps(robot):
    from kinodyn.errors import InvalidInputError
    from kinodyn.ik.solver import IKOptions, IKSolver, solve_ik

    target = robot.position(robot.q_ready) + [0.05, -0.1, 0.02]
    option_sets = [{}, {"nullspace_gain": 0.5}, {"seed": 3, "restarts": 4}]
    option_sets += [{"max_iterations": 5 + k} for k in range(9)]  # more than it keeps per robot
    for options in option_sets + option_sets[::-1]:
        fresh = IKSolver(robot, IKOptions(**options)).solve(target)
        _same_result(solve_ik(robot, target, **options), fresh)
        _same_result(solve_ik(robot, target.tolist(), robot.q_ready, **options), fresh)
    rest = robot.q_ready + 0.2  # an array-valued option (unhashable): solved without the cache
    _same_result(
        solve_ik(robot, target, rest_posture=rest),
        IKSolver(robot, IKOptions(rest_posture=rest)).solve(target),
    )
    with pytest.raises(InvalidInputError, match=r"unknown IK options \['gain'\]; valid options: "
                       r"\[.*'nullspace_gain'.*\]"):  # fmt: skip
        solve_ik(robot, target, gain=1.0)


_M, _R = 100_000, 100_000  # kinodyn.ik.solver.MAX_ITERATIONS, MAX_RESTARTS as documented
OPTION_BOUNDS = [
    # option, accepted (edges), refused, message of the first refused
    ("alpha", [1.0, 1e-9], [0.0, 1.0 + 1e-9, float("nan")], r"^alpha: expected > 0\.0, received 0\.0$"),
    ("epsilon", [1e-12], [0.0, -1e-5], r"^epsilon: expected > 0\.0 m, received 0\.0 m$"),
    ("epsilon_rotation", [1e-12], [0.0], r"^epsilon_rotation: expected > 0\.0 rad, received 0\.0 rad$"),
    ("damping", [1e-8, 1e-4], [0.99e-8, 1.01e-4], r"^damping: expected >= 1e-08 m\^2, received 9\.9e-09 m\^2$"),
    ("max_iterations", [1, _M], [0, _M + 1], r"^max_iterations: expected an integer >= 1, received 0$"),
    ("pose_max_iterations", [1, _M], [0, _M + 1], r"^pose_max_iterations: expected an integer >= 1"),
    ("restarts", [0, _R], [-1, _R + 1], r"^restarts: expected an integer >= 0, received -1$"),
    ("pose_restarts", [0, _R], [-1, _R + 1], r"^pose_restarts: expected an integer >= 0"),
    ("nullspace_gain", [0.0, 1.0], [-0.01, 1.01], r"^nullspace_gain: expected >= 0\.0, received -0\.01$"),
    ("seed", [0, 2**31], [-1], r"^seed: expected an integer >= 0, received -1$"),
    ("stall_iterations", [1], [0], r"^stall_iterations: expected an integer >= 1, received 0$"),
    ("stall_ratio", [0.0, 1.0], [-0.1, 1.01], r"^stall_ratio: expected >= 0\.0, received -0\.1$"),
    ("orientation_weight", [1e-9, 10.0], [0.0], r"^orientation_weight: expected > 0\.0, received 0\.0$"),
]  # fmt: skip


@pytest.mark.parametrize(("name", "good", "bad", "message"), OPTION_BOUNDS)
def test_every_ik_option_has_its_documented_range(name, good, bad, message):
    from kinodyn.errors import InvalidInputError
    from kinodyn.ik.solver import MAX_ITERATIONS, MAX_RESTARTS, IKOptions

    assert (MAX_ITERATIONS, MAX_RESTARTS) == (_M, _R)
    for value in good:
        assert getattr(IKOptions(**{name: value}), name) == value
    with pytest.raises(InvalidInputError, match=message):
        IKOptions(**{name: bad[0]})
    for value in bad[1:]:
        with pytest.raises(InvalidInputError, match=rf"^{name}\b|max_iterations and restarts"):
            IKOptions(**{name: value})


def test_too_many_iterations_or_restarts_are_refused_together():
    from kinodyn.errors import InvalidInputError
    from kinodyn.ik.solver import IKOptions

    with pytest.raises(InvalidInputError, match=r"^max_iterations and restarts \(position and "
                       r"pose\): at most 100000 and 100000, received 100001/20 and 30/300$"):  # fmt: skip
        IKOptions(max_iterations=100_001)
    with pytest.raises(InvalidInputError, match=r"received 200/20 and 30/100001$"):
        IKOptions(pose_restarts=100_001)
    rest = IKOptions(rest_posture=[0.1] * 7).rest_posture
    assert isinstance(rest, np.ndarray) and not rest.flags.writeable
    with pytest.raises(InvalidInputError, match=r"^rest_posture\b"):
        IKOptions(rest_posture=np.zeros((2, 7)))


def test_ik_inputs_are_checked_with_messages_that_say_what_was_expected(robot):
    from kinodyn.errors import InvalidInputError
    from kinodyn.ik.solver import IKSolver

    solver = IKSolver(robot)
    with pytest.raises(InvalidInputError, match=r"^target: expected a \(3,\) position or "
                       r"\(4, 4\) pose \[m\], received shape \(2,\)$"):  # fmt: skip
        solver.solve([0.1, 0.2])
    with pytest.raises(InvalidInputError, match=r"^target: expected a \(3,\) position or "
                       r"\(4, 4\) pose \[m\], received shape \(2, 3\)$"):  # fmt: skip
        solver.solve(np.zeros((2, 3)))  # a batch given to the single solve
    with pytest.raises(InvalidInputError, match=r"^target: expected a \(N, 3\) positions or "
                       r"\(N, 4, 4\) poses \[m\], received shape \(3,\)$"):  # fmt: skip
        solver.solve_batch([0.1, 0.2, 0.3])
    with pytest.raises(InvalidInputError, match=r"^target\b"):
        solver.solve([0.1, np.nan, 0.3])
    X = robot.pose(robot.q_ready)
    for bad in (np.diag([1.0, 1.0, -1.0]), 1.01 * np.eye(3)):  # a reflection, a scaling
        Y = X.copy()
        Y[:3, :3] = bad
        with pytest.raises(InvalidInputError, match=r"^target: the rotation block of a pose "
                           r"must be a rotation$"):  # fmt: skip
            solver.solve(Y)
    Y = X.copy()
    Y[:3, :3] += 1e-8  # within the 1e-6 tolerance: accepted as a rotation
    r = solver.solve(Y)
    assert r.converged and r.orientation_error <= solver.options.epsilon_rotation
    # past the fast path's 5e-7 but within the 1e-6 tolerance: the full check accepts it, and
    # the single solve answers as the batch does (which always takes the full check)
    Y = X.copy()
    Y[0, :3] *= 1 + 4e-7
    assert 5e-7 < np.abs(Y[:3, :3] @ Y[:3, :3].T - np.eye(3)).max() <= 1e-6
    np.testing.assert_array_equal(solver.solve(Y).q, solver.solve_batch(Y[None]).q[0])
    Y[1, 1] = np.nan
    with pytest.raises(InvalidInputError, match=r"^target: every entry must be finite"):
        solver.solve(Y)
    batch = solver.solve_batch(np.stack([X, X]))
    assert batch.q.shape == (2, robot.nq) and batch.converged.all()


def test_starts_are_checked_clipped_into_the_limits_and_one_per_target(robot):
    from kinodyn.errors import InvalidInputError
    from kinodyn.ik.solver import IKSolver

    solver = IKSolver(robot)
    target = robot.position(robot.q_ready) + [0.1, 0.05, -0.05]
    beyond = robot.limits.upper + 0.5
    _same_result(solver.solve(target, beyond), solver.solve(target, robot.limits.upper.copy()))
    below = robot.limits.lower - 0.5
    _same_result(solver.solve(target, below), solver.solve(target, robot.limits.lower.copy()))
    targets = np.stack([target, target + [0.0, -0.2, 0.0]])
    starts = np.stack([robot.q_ready, robot.q_ready + 0.2])
    batch = solver.solve_batch(targets, starts)
    for i in range(2):
        _same_result(batch[i], solver.solve(targets[i], starts[i]))
    with pytest.raises(InvalidInputError, match=r"^q0\b"):
        solver.solve(target, np.zeros(3))
    with pytest.raises(InvalidInputError, match=r"^q0\b"):
        solver.solve_batch(targets, np.zeros((3, robot.nq)))


def test_restarts_follow_the_seed(robot):
    """An unreachable target uses every restart: the same seed gives the same attempts, another
    seed other attempts (the same stretched-out minimum here, reached in other iterations)."""
    from kinodyn.ik.solver import IKOptions, IKSolver

    far = np.array([0.0, 0.0, 2.0])
    a = IKSolver(robot, IKOptions(restarts=5)).solve(far)
    b = IKSolver(robot, IKOptions(restarts=5)).solve(far)
    c = IKSolver(robot, IKOptions(restarts=5, seed=1)).solve(far)
    _same_result(a, b)
    assert a.restarts == c.restarts == 5 and a.iterations != c.iterations


def test_an_integer_rest_posture_and_another_frame_are_kept(robot):
    from kinodyn.ik.solver import IKOptions, IKSolver

    target = robot.position(robot.q_ready) + [0.05, 0.05, 0.0]
    ints = [0, 0, 0, -2, 0, 2, 1]
    a = IKSolver(robot, IKOptions(rest_posture=ints, nullspace_gain=0.5)).solve(target)
    b = IKSolver(robot, IKOptions(rest_posture=np.array(ints, float), nullspace_gain=0.5)).solve(
        target
    )
    _same_result(a, b)
    other = IKSolver(robot, frame="panda_link7")
    assert other.with_options(nullspace_gain=0.3).frame == "panda_link7"
    assert other.with_options(nullspace_gain=0.3).options.nullspace_gain == 0.3


def test_pose_attempts_stop_at_their_own_iteration_limit(robot):
    from kinodyn.ik.solver import IKOptions, IKSolver

    X = robot.pose(robot.random_configurations(np.random.default_rng(8), 1)[0])
    short = IKSolver(robot, IKOptions(pose_max_iterations=3, pose_restarts=0, max_iterations=500))
    r = short.solve(X)
    assert r.iterations <= 3 and r.restarts == 0
    batch = short.solve_batch(np.stack([X, X]))
    assert batch.iterations.dtype == np.int64 and batch.restarts.dtype == np.int64
    assert batch.converged.dtype == bool and (batch.iterations <= 3).all()


def test_solve_ik_starts_where_it_is_told_and_names_a_bad_pose(robot):
    from kinodyn.errors import InvalidInputError
    from kinodyn.ik.solver import IKSolver, solve_ik

    target = robot.position(robot.q_ready) + [0.1, -0.1, 0.05]
    start = robot.q_ready + np.array([0.4, -0.3, 0.3, 0.3, -0.4, 0.3, 0.5])
    _same_result(solve_ik(robot, target, start), IKSolver(robot).solve(target, start))
    assert not np.array_equal(solve_ik(robot, target, start).q, solve_ik(robot, target).q)
    X = robot.pose(robot.q_ready)
    X[0, 3] = np.nan
    with pytest.raises(InvalidInputError, match=r"^target\b"):
        IKSolver(robot).solve(X)

"""Controllers on the model alone: laws, zero gains, nullspace properties, stability margins."""

from __future__ import annotations

import numpy as np
import pytest

from kinodyn.control import (
    ArmState,
    ImpedanceController,
    JointSpaceController,
    Reference,
    ResolvedRateController,
)
from kinodyn.errors import InvalidInputError
from kinodyn.model.arms import FRANKA_KD, PANDA_KD
from kinodyn.model.linalg import damped_pinv, nullspace_projector


def _state(robot, q, dq):
    return ArmState.measure(robot, 0.0, np.asarray(q, float), np.asarray(dq, float))


def _ref(robot, q, dq=None, p=None, dp=None):
    n = robot.nq
    dq = np.zeros(n) if dq is None else dq
    return Reference(
        q, dq, np.zeros(n), robot.position(q) if p is None else p, np.zeros(3) if dp is None else dp
    )


def test_impedance_with_zero_gains_is_exactly_gravity(robot, rng):
    ctrl = ImpedanceController(robot, stiffness=0.0, damping=0.0)
    for q in robot.random_configurations(rng, 20):
        dq = rng.normal(size=7)
        s = _state(robot, q, dq)
        ref = _ref(robot, robot.q_ready, p=np.array([0.5, 0.1, 0.3]), dp=np.ones(3))
        np.testing.assert_array_equal(ctrl.torque(s, ref), robot.gravity(q))


def test_impedance_law_is_jt_force_plus_gravity(robot, rng):
    ctrl = ImpedanceController(robot, stiffness=[800, 900, 1000], damping=12.0)
    q = robot.random_configurations(rng, 1)[0]
    dq = rng.normal(size=7)
    s = _state(robot, q, dq)
    p_d, dp_d = s.p_WE + [0.01, -0.02, 0.005], np.array([0.1, 0.0, -0.1])
    J = robot.translational_jacobian(q)
    F = np.diag([800, 900, 1000]) @ (p_d - s.p_WE) + 12.0 * (dp_d - J @ dq)
    tau = ctrl.torque(s, _ref(robot, q, p=p_d, dp=dp_d))
    np.testing.assert_allclose(tau, J.T @ F + robot.gravity(q), atol=1e-10)


def test_impedance_nullspace_torque_exerts_no_hand_force(robot, rng):
    """The posture torque lies in the range of I − JᵀJ^{T†}: J M⁻¹-free check via J^{T†}."""
    base = ImpedanceController(robot)
    null = ImpedanceController(
        robot, nullspace_stiffness=20.0, nullspace_damping=2.0, pinv_damping=1e-12
    )
    for q in robot.random_configurations(rng, 20, margin=0.3):
        s = _state(robot, q, rng.normal(size=7))
        ref = _ref(robot, robot.q_ready)
        extra = null.torque(s, ref) - base.torque(s, ref)
        assert np.linalg.norm(extra) > 1e-3
        # the force at the hand that the extra torque would balance: J^{T†} τ = J†ᵀ τ
        J = s.J_WE
        force = damped_pinv(J, 1e-12).T @ extra
        assert np.abs(force).max() <= 1e-6 * np.linalg.norm(extra)


def test_resolved_rate_nullspace_leaves_the_hand_still(robot, rng):
    for q in robot.random_configurations(rng, 50, margin=0.2):
        J = robot.translational_jacobian(q)
        N = nullspace_projector(J, damped_pinv(J, 1e-10))
        v = rng.normal(size=7)
        assert np.linalg.norm(J @ N @ v) <= 1e-6 * np.linalg.norm(v)
        assert np.linalg.norm(N @ v) > 0.1 * np.linalg.norm(v)  # and it is not a zero map


def test_resolved_rate_joint_velocity_realises_the_cartesian_command(robot, rng):
    ctrl = ResolvedRateController(robot, damping=1e-10)
    q = robot.random_configurations(rng, 1, margin=0.3)[0]
    s = _state(robot, q, np.zeros(7))
    p_d = s.p_WE + np.array([0.01, 0.0, -0.01])
    dp_d = np.array([0.05, 0.02, 0.0])
    dq_des = ctrl.joint_velocity(s, _ref(robot, q, p=p_d, dp=dp_d))
    np.testing.assert_allclose(s.J_WE @ dq_des, 30.0 * (p_d - s.p_WE) + dp_d, atol=1e-8)
    seed = ResolvedRateController(robot, gravity_compensation=False)
    tau_seed = seed.torque(s, _ref(robot, q, p=p_d, dp=dp_d))
    tau = ResolvedRateController(robot).torque(s, _ref(robot, q, p=p_d, dp=dp_d))
    np.testing.assert_allclose(tau - tau_seed, robot.gravity(q), atol=1e-12)


def test_joint_space_law_and_feedforward(robot, rng):
    q = robot.random_configurations(rng, 1)[0]
    dq, q_d, dq_d = rng.normal(size=7), q + 0.01, rng.normal(size=7)
    ddq_d = rng.normal(size=7)
    s = _state(robot, q, dq)
    ref = Reference(q_d, dq_d, ddq_d, robot.position(q_d), np.zeros(3))
    pd = JointSpaceController(robot)
    expected = pd.packed.kp * (q_d - q) + pd.packed.kd * (dq_d - dq)
    np.testing.assert_allclose(pd.torque(s, ref), expected + robot.gravity(q), atol=1e-10)
    ff = JointSpaceController(robot, feedforward=True)
    np.testing.assert_allclose(
        ff.torque(s, ref), expected + robot.inverse_dynamics(q, dq, ddq_d), atol=1e-9
    )


def test_default_joint_damping_is_inside_the_discrete_stability_margin(robot, rng):
    """dt·λ_max(M⁻¹Kd) at 1 kHz: < 1 everywhere for the Panda's shipped Kd, beyond the bound of
    2 for Franka's own Kd near θ2 = 0 (the claims made in kinodyn/model/arms.py and the docs)."""

    def worst(kd, configurations):
        Kd = np.diag(kd)
        return 1e-3 * max(
            np.linalg.eigvals(np.linalg.solve(robot.mass_matrix(q), Kd)).real.max()
            for q in configurations
        )

    assert worst(PANDA_KD, robot.random_configurations(rng, 1500)) < 1.0
    shoulder_aligned = robot.q_ready.copy()
    shoulder_aligned[1] = 0.0  # θ2 = 0: joints 1 and 3 collinear
    assert worst(FRANKA_KD, [shoulder_aligned]) > 2.0


@pytest.mark.parametrize(
    "build, match",
    [
        (
            lambda r: ImpedanceController(r, stiffness=[[1, 2, 0], [0, 1, 0], [0, 0, 1]]),
            "symmetric",
        ),
        (lambda r: ImpedanceController(r, stiffness=-5.0), "semi-definite"),
        (lambda r: ImpedanceController(r, damping=[1.0, np.nan, 1.0]), "finite"),
        (lambda r: JointSpaceController(r, kp=[1.0] * 6), "kp"),
        (lambda r: JointSpaceController(r, kd=-1.0), "kd"),
        (lambda r: ResolvedRateController(r, p_gain=-30.0), "p_gain"),
        (lambda r: ResolvedRateController(r, rest_posture=[0.0] * 3), "rest_posture"),
    ],
)
def test_bad_gains_are_rejected(robot, build, match):
    with pytest.raises(InvalidInputError, match=match):
        build(robot)


def test_posture_and_critical_damping_terms(rng):
    from kinodyn.control.terms import critical_damping

    B = rng.normal(size=(3, 3))
    K = B @ B.T
    D = critical_damping(K, 0.7)
    # D = 2ζ K^½: D is symmetric and (D / 2ζ)² = K
    np.testing.assert_allclose(D, D.T, atol=1e-12)
    np.testing.assert_allclose((D / 1.4) @ (D / 1.4), K, atol=1e-10)
    np.testing.assert_allclose(critical_damping(np.diag([4.0, 9.0, 0.0]), 1.0),
                               np.diag([4.0, 6.0, 0.0]), atol=1e-12)  # fmt: skip
    # a (numerically) slightly negative eigenvalue is clipped, never a NaN
    assert np.isfinite(critical_damping(np.diag([1.0, -1e-18, 1.0]), 1.0)).all()


def _pinv(J, lam):
    """Jᵀ(JJᵀ + λI)⁻¹ by numpy's solve (independent of kinodyn.model.linalg's kernel)."""
    return J.T @ np.linalg.solve(J @ J.T + lam * np.eye(len(J)), np.eye(len(J)))


@pytest.mark.parametrize("k_n", [0.0, 0.5, 3.0])
def test_resolved_rate_law_on_random_states(robot, rng, k_n):
    """τ = D (J†(K (p_d − p) + ṗ_d) + N K_n (θ̄ − θ) − θ̇) + G, N = I − J†J: term by term."""
    rest = robot.q_ready + 0.3
    ctrl = ResolvedRateController(robot, p_gain=7.0, d_gain=3.0, damping=1e-3, nullspace_gain=k_n,
                                  rest_posture=rest)  # fmt: skip
    for q in robot.random_configurations(rng, 5, margin=0.2):
        dq = rng.normal(size=7)
        s = _state(robot, q, dq)
        p_d, dp_d = s.p_WE + rng.normal(0, 0.02, 3), rng.normal(0, 0.1, 3)
        J = robot.translational_jacobian(q)
        Jp = _pinv(J, 1e-3)
        want = Jp @ (7.0 * (p_d - s.p_WE) + dp_d) + (np.eye(7) - Jp @ J) @ (k_n * (rest - q))
        ref = _ref(robot, q, p=p_d, dp=dp_d)
        np.testing.assert_allclose(ctrl.joint_velocity(s, ref), want, atol=1e-9)
        np.testing.assert_allclose(ctrl.torque(s, ref), 3.0 * (want - dq) + robot.gravity(q),
                                   atol=1e-8)  # fmt: skip


@pytest.mark.parametrize(("k_n", "d_n"), [(0.0, 0.0), (0.0, 1.5), (0.5, 0.0), (4.0, 0.7)])
def test_impedance_law_with_each_posture_term(robot, rng, k_n, d_n):
    """τ = Jᵀ F + G + (I − Jᵀ J†ᵀ)(K_n (θ̄ − θ) − D_n θ̇), each posture gain on its own."""
    rest = robot.q_ready - 0.2
    ctrl = ImpedanceController(robot, stiffness=600.0, damping=(8.0, 9.0, 10.0),
                               nullspace_stiffness=k_n, nullspace_damping=d_n,
                               rest_posture=rest, pinv_damping=1e-3)  # fmt: skip
    for q in robot.random_configurations(rng, 5, margin=0.2):
        dq = rng.normal(size=7)
        s = _state(robot, q, dq)
        p_d, dp_d = s.p_WE + rng.normal(0, 0.02, 3), rng.normal(0, 0.1, 3)
        J = robot.translational_jacobian(q)
        F = 600.0 * (p_d - s.p_WE) + np.diag([8.0, 9.0, 10.0]) @ (dp_d - J @ dq)
        tau0 = k_n * (rest - q) - d_n * dq
        want = J.T @ F + robot.gravity(q) + (np.eye(7) - J.T @ _pinv(J, 1e-3).T) @ tau0
        got = ctrl.torque(s, _ref(robot, q, p=p_d, dp=dp_d))
        np.testing.assert_allclose(got, want, atol=1e-8)


@pytest.mark.parametrize(("task", "k_n", "nan_ff"), [("pose", 0.0, False), ("pose", 0.5, True),
                                                     ("position", 2.0, False)])  # fmt: skip
def test_osc_law_on_random_states(robot, rng, task, k_n, nan_ff):
    """τ = Jᵀ Λ (a − J̇q̇) + (I − Jᵀ J̄ᵀ) M (K_n (θ̄ − θ) − 2ζ√K_n θ̇) + C q̇ + G, with
    a = p̈_d/ω̇_d + K_p e + K_d ė, K_d = 2ζ√K_p, e_o = log(R_d Rᵀ), J̇q̇ by central differences
    of J along q̇ and Λ, J̄ from numpy (independent of the controller's Pinocchio calls)."""
    from scipy.spatial.transform import Rotation

    from kinodyn.control import OperationalSpaceController

    zeta, rest = 0.8, robot.q_ready + 0.25
    ctrl = OperationalSpaceController(robot, position_gain=(100.0, 120.0, 140.0),
                                      orientation_gain=60.0, damping_ratio=zeta, task=task,
                                      nullspace_gain=k_n, rest_posture=rest)  # fmt: skip
    m = 6 if task == "pose" else 3
    Kp = np.diag([100.0, 120.0, 140.0, 60.0, 60.0, 60.0])[:m, :m]
    Kd = 2 * zeta * np.sqrt(Kp)
    for q in robot.random_configurations(rng, 3, margin=0.3):
        dq = rng.normal(0, 0.5, 7)
        s = ArmState.measure(robot, 0.0, q, dq)
        X = robot.pose(q)
        R_d = Rotation.from_rotvec(rng.normal(0, 0.1, 3)).as_matrix() @ X[:3, :3]
        p_d = X[:3, 3] + rng.normal(0, 0.01, 3)
        dp_d, w_d = rng.normal(0, 0.1, 3), rng.normal(0, 0.1, 3)
        ddp_d = np.full(3, np.nan) if nan_ff else rng.normal(0, 0.5, 3)
        dw_d = np.full(3, np.nan) if nan_ff else rng.normal(0, 0.5, 3)
        ref = Reference(q, dq, np.zeros(7), p_d, dp_d, ddp_d, R_d, w_d, dw_d)
        J6 = robot.jacobian(q)
        J = J6[:m]
        h = 1e-6
        Jdot_dq = ((robot.jacobian(q + h * dq) - robot.jacobian(q - h * dq)) / (2 * h) @ dq)[:m]
        e = np.concatenate([p_d - X[:3, 3], Rotation.from_matrix(R_d @ X[:3, :3].T).as_rotvec()])
        de = np.concatenate([dp_d, w_d]) - J6 @ dq
        ff = np.zeros(6) if nan_ff else np.concatenate([ddp_d, dw_d])
        a = ff[:m] + Kp @ e[:m] + Kd @ de[:m]
        M = robot.mass_matrix(q)
        M_inv = np.linalg.inv(M)
        Lam = np.linalg.inv(J @ M_inv @ J.T)
        tau = J.T @ Lam @ (a - Jdot_dq)
        ddq0 = k_n * (rest - q) - 2 * zeta * np.sqrt(k_n) * dq
        J_bar = M_inv @ J.T @ Lam
        tau += (np.eye(7) - J.T @ J_bar.T) @ (M @ ddq0)
        tau += robot.nonlinear_effects(q, dq)
        np.testing.assert_allclose(ctrl.torque(s, ref), tau, rtol=1e-6, atol=1e-5)


@pytest.mark.parametrize(("coriolis", "gravity"), [(True, False), (False, True), (False, False)])
def test_pose_impedance_compensation_switches_and_posture_damping(robot, rng, coriolis, gravity):
    """Each compensation on its own adds exactly its RNEA piece; the posture damping is
    2ζ√K_n; given damping blocks replace the 2ζ√K rule in their block only."""
    from kinodyn.control import PoseImpedanceController

    kw = {"nullspace_stiffness": 0.0, "damping_ratio": 0.6}
    bare = PoseImpedanceController(robot, coriolis_compensation=False, gravity_compensation=False,
                                   **kw)  # fmt: skip
    ctrl = PoseImpedanceController(robot, coriolis_compensation=coriolis,
                                   gravity_compensation=gravity, **kw)  # fmt: skip
    q = robot.random_configurations(rng, 1, margin=0.3)[0]
    dq = rng.normal(size=7)
    s = ArmState.measure(robot, 0.0, q, dq)
    X = robot.pose(q)
    ref = Reference(q, dq, np.zeros(7), X[:3, 3] + 0.01, np.zeros(3), None, X[:3, :3],
                    np.zeros(3), None)  # fmt: skip
    G = robot.gravity(q)
    extra = (robot.nonlinear_effects(q, dq) - G if coriolis else 0.0) + (G if gravity else 0.0)
    np.testing.assert_allclose(ctrl.torque(s, ref) - bare.torque(s, ref), extra + 0 * q,
                               atol=1e-9)  # fmt: skip
    posture = PoseImpedanceController(robot, nullspace_stiffness=9.0, damping_ratio=0.6,
                                      translational_damping=(1.0, 2.0, 3.0))  # fmt: skip
    assert posture.packed.D_n == pytest.approx(2 * 0.6 * 3.0)
    D = posture.packed.D
    np.testing.assert_array_equal(np.diag(D)[:3], [1.0, 2.0, 3.0])
    np.testing.assert_allclose(np.diag(D)[3:], 2 * 0.6 * np.sqrt(10.0), rtol=1e-12)
    assert not np.any(D - np.diag(np.diag(D)))
    for empty in (None, [], ()):  # "not given", as a config or a caller may spell it
        c = PoseImpedanceController(robot, translational_damping=empty, rotational_damping=empty)
        np.testing.assert_allclose(np.diag(c.packed.D), 2 * np.sqrt([200.0] * 3 + [10.0] * 3))
    with pytest.raises(InvalidInputError, match="translational_damping"):
        PoseImpedanceController(robot, translational_damping=(5.0,))  # not 1, 3 or 3 × 3 values
    with pytest.raises(Exception, match="orientation R_d; build the plan with Plan.build"):
        ctrl.torque(s, ref._replace(R=None))


def test_small_remaining_edges_of_the_controllers(robot, rng):
    """The orientation error is the rotation vector or sin(θ/2)·u; OSC takes three orientation gains
    and says what a pose task lacks; a damping-only posture term below 1 N·m·s/rad acts."""
    from scipy.spatial.transform import Rotation

    from kinodyn.control import OperationalSpaceController
    from kinodyn.control.terms import orientation_error
    from kinodyn.errors import ConfigError

    R_d = Rotation.from_rotvec([0.1, -0.2, 0.3]).as_matrix()
    R = Rotation.from_rotvec([0.0, 0.1, 0.0]).as_matrix() @ R_d
    np.testing.assert_allclose(orientation_error(R, R_d, False), [0.0, 0.1, 0.0], atol=1e-12)
    np.testing.assert_allclose(
        orientation_error(R, R_d, True), [0.0, np.sin(0.05), 0.0], atol=1e-12
    )
    osc = OperationalSpaceController(robot, orientation_gain=(10.0, 20.0, 30.0))
    np.testing.assert_allclose(np.diag(osc.packed.K_p)[3:], [10.0, 20.0, 30.0])
    s = ArmState.measure(robot, 0.0, robot.q_ready, np.zeros(7))
    ref = _ref(robot, robot.q_ready)  # no R_d
    with pytest.raises(ConfigError, match=r"^osc: task 'pose' needs a reference orientation R_d$"):
        osc.torque(s, ref)
    q, dq = robot.q_ready, rng.normal(size=7)
    s = ArmState.measure(robot, 0.0, q, dq)
    base = ImpedanceController(robot)
    damped = ImpedanceController(robot, nullspace_damping=0.5)
    assert np.linalg.norm(damped.torque(s, ref) - base.torque(s, ref)) > 1e-3

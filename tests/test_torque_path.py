"""The torque path from command to joints, against independent computations: saturation,
damping and friction; the armature correction through the equations of motion; the realistic
plant's delay, rate limit and noise around a recording stand-in engine."""

from __future__ import annotations

import numpy as np
import pytest

from kinodyn.errors import InvalidInputError
from kinodyn.plants.base import PlantProbe, PlantState, StepResult
from kinodyn.plants.franka import GAZ_2019_FRICTION, FrankaPlant, JointModel
from kinodyn.plants.torque_path import armature_engine_torque, joint_torque, motor_torque

PHI = JointModel(friction=GAZ_2019_FRICTION).loop_arrays(7)[1]  # φ1, φ2, φ3 as rows
NO_FRICTION = np.zeros((0, 7))


def test_the_command_saturates_then_loses_damping_and_friction():
    rng = np.random.default_rng(0)
    limit = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])
    tau = rng.uniform(-150, 150, 7)
    tau[0], tau[4] = 87.0, -12.0  # exactly at a limit: passes unchanged
    b, dq = rng.uniform(0, 1, 7), rng.normal(0, 1, 7)
    motor = motor_torque(tau, limit)
    applied = joint_torque(motor, b, dq, NO_FRICTION)
    expected = [min(max(t, -m), m) for t, m in zip(tau, limit, strict=True)]
    assert motor.tolist() == expected
    np.testing.assert_allclose(applied, np.array(expected) - b * dq, rtol=0, atol=1e-12)
    joints = JointModel(friction=GAZ_2019_FRICTION)
    applied_f = joint_torque(motor, b, dq, PHI)
    np.testing.assert_allclose(applied_f, applied - joints.joint_friction(dq), rtol=0, atol=1e-12)
    assert np.array_equal(JointModel().joint_friction(dq), np.zeros(7))


def test_the_armature_correction_makes_the_rigid_bodies_accelerate_as_with_armature():
    """Engine: M q̈ = τ_engine − h + Jᵀf; wanted: (M + A) q̈ = τ − h + Jᵀf; M is not changed."""
    rng = np.random.default_rng(1)
    for n in (2, 7):
        B = rng.normal(size=(n, n))
        M = B @ B.T + n * np.eye(n)
        kept = M.copy()
        a = rng.uniform(0.05, 0.5, n)
        tau, h = rng.normal(size=n), rng.normal(size=n)
        J, f = rng.normal(size=(3, n)), rng.normal(size=3)
        tau_engine = armature_engine_torque(tau, h, M, J, f, a)
        ddq_engine = np.linalg.solve(M, tau_engine - h + J.T @ f)
        want = np.linalg.solve(M + np.diag(a), tau - h + J.T @ f)
        np.testing.assert_allclose(ddq_engine, want, atol=1e-12)
        assert np.array_equal(M, kept)  # not modified
    assert np.array_equal(armature_engine_torque(tau, h, M, J, f, np.zeros(n)), tau)


def test_joint_models_are_checked_against_the_arm():
    JointModel(
        armature=(0.1,) * 3, friction={k: v[:3] for k, v in GAZ_2019_FRICTION.items()}
    ).check(3)
    with pytest.raises(
        InvalidInputError, match=r"armature: expected >= 0 kg·m², received \[0.1, -0.1\]"
    ):
        JointModel(armature=(0.1, -0.1)).check(2)
    with pytest.raises(InvalidInputError, match="armature"):
        JointModel(armature=(0.1,) * 3).check(2)
    bad = {k: v[:3] for k, v in GAZ_2019_FRICTION.items()}
    bad["phi3"] = (0.0, 0.0)
    with pytest.raises(InvalidInputError, match=r"friction\.phi3"):
        JointModel(friction=bad).check(3)


class _Recorder:
    """A stand-in engine: records the torques it receives, reports a fixed state."""

    def __init__(self, n=3, dt=1e-3):
        self.nq, self.time_step, self.received = n, dt, []
        self.q, self.dq = np.arange(n) * 0.1, np.arange(n) * -0.2
        self.resets, self.forces, self.closed = [], [], False

    def reset(self, q, dq=None):
        self.resets.append((np.array(q), dq))
        return self.state()

    def state(self):
        return PlantState(0.5, self.q.copy(), self.dq.copy())

    def step(self, tau):
        self.received.append(np.array(tau))
        return StepResult(
            np.array(tau), np.array(tau) * 0.5, np.array(tau) * 0.25, np.ones(self.nq)
        )

    def set_external_force(self, force_W):
        self.forces.append(force_W)

    def probe(self, q):
        return PlantProbe(np.zeros(3), np.ones(self.nq), np.eye(self.nq))

    def close(self):
        self.closed = True


def test_the_command_acts_delay_ticks_late_holding_the_first_until_then():
    for d in (0, 1, 3):
        inner = _Recorder()
        plant = FrankaPlant(inner, delay_ticks=d)
        assert plant.nq == 3 and plant.time_step == 1e-3
        commands = [np.full(3, float(k + 1)) for k in range(6)]
        results = [plant.step(c) for c in commands]
        acting = [c.tolist() for c in inner.received]
        assert acting == [commands[max(k - d, 0)].tolist() for k in range(6)], d
        for c, r, a in zip(commands, results, inner.received, strict=True):
            assert np.array_equal(r.tau_cmd, c)  # the result keeps what was commanded
            assert np.array_equal(r.tau_motor, a * 0.5) and np.array_equal(r.tau_applied, a * 0.25)
            assert np.array_equal(r.tau_limit, np.ones(3))
        plant.reset(np.zeros(3))  # a reset empties the queue
        plant.step(np.full(3, 9.0))
        assert inner.received[-1].tolist() == [9.0] * 3


def test_the_torque_rate_limit_moves_the_acting_command_by_at_most_rate_times_dt():
    inner = _Recorder(dt=2e-3)
    plant = FrankaPlant(inner, delay_ticks=0, max_torque_rate=500.0)  # 1 N·m per 2 ms tick
    targets = [0.0, 5.0, 5.0, -0.5, -0.5, -0.5, 2.0]
    for v in targets:
        plant.step(np.array([v, -v, 0.0]))
    got = [a[0] for a in inner.received]
    expected, last = [], None
    for v in targets:
        last = v if last is None else last + min(max(v - last, -1.0), 1.0)
        expected.append(last)
    np.testing.assert_allclose(got, expected, atol=1e-12)
    assert [a[1] for a in inner.received] == pytest.approx([-e for e in expected])
    plant.reset(np.zeros(3))  # after a reset the first command acts unlimited
    plant.step(np.array([40.0, 0.0, 0.0]))
    assert inner.received[-1][0] == 40.0
    free = _Recorder()
    FrankaPlant(free, delay_ticks=0, max_torque_rate=0.0).step(np.array([50.0, 0, 0]))
    assert free.received[-1][0] == 50.0


def test_noise_is_seeded_gaussian_on_the_measurement_only():
    inner = _Recorder(n=4)
    plant = FrankaPlant(inner, delay_ticks=0, noise_q=1e-3, noise_dq=2e-2, seed=7)
    s = plant.reset(np.ones(4), dq=None)
    assert np.array_equal(inner.resets[-1][0], np.ones(4))
    rng = np.random.default_rng(7)
    np.testing.assert_array_equal(s.q, inner.q + 1e-3 * rng.standard_normal(4))
    np.testing.assert_array_equal(s.dq, inner.dq + 2e-2 * rng.standard_normal(4))
    assert s.t == 0.5
    samples = np.array([plant.state().q - inner.q for _ in range(2000)])
    assert samples.std() == pytest.approx(1e-3, rel=0.05) and abs(samples.mean()) < 1e-4
    clean = FrankaPlant(_Recorder(n=4), delay_ticks=0)
    assert np.array_equal(clean.state().q, inner.q)
    plant.set_external_force([1.0, 2.0, 3.0])
    assert inner.forces == [[1.0, 2.0, 3.0]]
    assert np.array_equal(plant.probe(np.zeros(4)).gravity, np.ones(4))
    with plant:
        pass
    assert inner.closed


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"delay_ticks": -1}, "delay_ticks"),
        ({"noise_q": -1e-3}, "noise_q"),
        ({"noise_dq": float("nan")}, "noise_dq"),
        ({"max_torque_rate": -5.0}, "max_torque_rate"),
    ],
)
def test_bad_realistic_plant_settings_are_named(kwargs, match):
    with pytest.raises(InvalidInputError, match=match):
        FrankaPlant(_Recorder(), **kwargs)


def test_a_wrongly_shaped_command_is_refused_before_it_reaches_the_engine():
    inner = _Recorder()
    with pytest.raises(InvalidInputError, match=r"^tau\b"):
        FrankaPlant(inner).step(np.zeros(4))
    with pytest.raises(InvalidInputError, match=r"^tau: every entry must be finite"):
        FrankaPlant(inner).step(np.array([0.0, np.nan, 0.0]))
    assert inner.received == []


def test_a_command_is_taken_as_a_copy_from_a_list_ints_or_a_reused_buffer():
    inner = _Recorder()
    plant = FrankaPlant(inner, delay_ticks=1)
    buffer = np.array([1.0, 2.0, 3.0])
    plant.step(buffer)  # waits one tick in the queue
    buffer[:] = -9.0  # a controller reusing its output array must not change what waits
    plant.step([4, 5, 6])
    plant.step(np.array([7, 8, 9]))  # integers
    assert np.array_equal(np.array(inner.received), [[1, 2, 3], [1, 2, 3], [4, 5, 6]])
    plant.step(np.array([0.5, 0.5, 0.5]))  # the integers arrive, as float64
    assert [r.dtype for r in inner.received] == [np.float64] * 4
    assert np.array_equal(inner.received[-1], [7, 8, 9])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"delay_ticks": -1}, r"^delay_ticks\b"),
        ({"noise_q": -1e-3}, r"^noise_q: expected >= 0(\.0)? rad, "),
        ({"noise_dq": -1e-3}, r"^noise_dq: expected >= 0(\.0)? rad/s, "),
        ({"max_torque_rate": -5.0}, r"^max_torque_rate\b"),
    ],
)
def test_realistic_plant_messages_name_the_setting_and_its_unit(kwargs, message):
    with pytest.raises(InvalidInputError, match=message):
        FrankaPlant(_Recorder(), **kwargs)


def test_realistic_plant_defaults_and_what_it_passes_through():
    """Defaults: one tick of delay, no noise, no rate limit, seed 0 (two plants alike); the
    start velocity, probes and camera calls reach the engine unchanged."""
    inner = _Recorder()
    plant = FrankaPlant(inner)
    assert (plant.delay_ticks, plant.noise_q, plant.noise_dq, plant.max_torque_rate, plant.seed) == (
        1, 0.0, 0.0, 0.0, 0)  # fmt: skip
    plant.reset(np.ones(3), dq=np.full(3, 0.5))
    assert np.array_equal(inner.resets[-1][1], np.full(3, 0.5))
    for k in range(4):  # small steps pass unlimited (no rate limit): 0.5 N·m per tick
        plant.step(np.full(3, 0.5 * k))
    assert [a[0] for a in inner.received] == [0.0, 0.0, 0.5, 1.0]  # one tick late
    calls = []
    inner.probe = lambda q: calls.append(("probe", np.array(q))) or "probed"
    inner.camera_image = lambda *a, **kw: calls.append(("camera", a, kw)) or "image"
    assert plant.probe(np.full(3, 0.2)) == "probed" and np.array_equal(calls[0][1], [0.2] * 3)
    assert plant.camera_image(320, 240, fov=50) == "image"
    assert calls[1] == ("camera", (320, 240), {"fov": 50})
    noisy = [FrankaPlant(_Recorder(), delay_ticks=0, noise_dq=0.1) for _ in range(2)]
    a, b = (p.state().dq for p in noisy)
    assert np.array_equal(a, b) and not np.array_equal(a, _Recorder().dq)  # dq noise alone
    only_q = FrankaPlant(_Recorder(), delay_ticks=0, noise_q=0.1).state()
    assert np.array_equal(only_q.dq, _Recorder().dq) and not np.array_equal(only_q.q, _Recorder().q)


def test_the_rate_limit_applies_below_one_newton_metre_per_second_too():
    inner = _Recorder()
    plant = FrankaPlant(inner, delay_ticks=0, max_torque_rate=0.5)  # 0.5 N·m/s: 5e-4 per tick
    plant.step(np.zeros(3))
    plant.step(np.ones(3))
    assert inner.received[-1][0] == pytest.approx(5e-4)


def test_joint_models_name_a_negative_armature_and_accept_zero():
    JointModel(armature=(0.0, 0.1)).check(2)
    with pytest.raises(InvalidInputError, match=r"^armature\b"):
        JointModel(armature=(0.1, 0.2, 0.3)).check(2)
    # integer φ from a TOML still give float torques
    friction = {"phi1": (1, 2), "phi2": (5, 10), "phi3": (0, 0)}
    ints = JointModel(friction=friction).check(2).joint_friction(np.array([1.0, -1.0]))
    assert ints.dtype == np.float64
    np.testing.assert_allclose(ints, [1 / (1 + np.exp(-5)) - 0.5, 2 / (1 + np.exp(10)) - 1.0])

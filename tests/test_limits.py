"""Joint limits made explicit (stops on/off, stop torques recorded, limit events), the
real-robot readiness check, and the torque-rate limit."""

from __future__ import annotations

import numpy as np
import pytest

from kinodyn.loop.trace import Trace
from kinodyn.model.arms import PANDA_INTERFACE_LIMITS
from kinodyn.study.readiness import CHECKS, check_readiness


def _push_joint1_to_its_stop(robot, mode, ticks=400):
    from kinodyn.plants.pybullet import PyBulletPlant

    with PyBulletPlant(joint_damping=0.1, joint_limits=mode) as plant:
        q = robot.q_ready.copy()
        q[0] = robot.limits.upper[0] - 0.05
        plant.reset(q)
        qs, limit = [], []
        for _ in range(ticks):
            s = plant.state()
            tau = robot.gravity(s.q)
            tau[0] += 5.0  # push joint 1 up against its limit [N·m]
            res = plant.step(tau)
            qs.append(s.q)
            limit.append(res.tau_limit)
        return np.array(qs), np.array(limit)


def test_stop_torques_are_recorded_exactly_when_a_joint_is_at_its_stop(robot):
    q, tau_limit = _push_joint1_to_its_stop(robot, "hard")
    at = q[:, 0] >= robot.limits.upper[0] - 1e-6  # at the stop at the start of the tick
    assert 50 < at.sum() < len(q)  # it reached the stop and stayed there
    during = at | np.append(at[1:], at[-1])  # ... or at its end: the stop acted in that step
    assert np.all(tau_limit[~during] == 0.0)  # nothing away from the stop
    assert tau_limit[during, 0].min() < -100.0  # the impact: a large impulse, pushing back
    assert np.mean(tau_limit[during, 0] < -4.9) > 0.9  # then it holds the 5 N·m push
    assert np.all(tau_limit[:, 1:] == 0.0)  # nothing on the joints that are not at a limit
    settled = at & (np.arange(len(q)) > np.argmax(at) + 50)
    np.testing.assert_allclose(tau_limit[settled, 0], -5.0, atol=0.05)  # it balances the push
    assert q[:, 0].max() <= robot.limits.upper[0] + 2e-3  # a stop: it overshoots by ~1 mrad at most


def test_without_stops_a_joint_passes_its_limit(robot):
    q, tau_limit = _push_joint1_to_its_stop(robot, "off")
    assert q[-1, 0] > robot.limits.upper[0] + 0.05
    assert np.all(tau_limit == 0.0)


def _trace(n=100, dt=1e-3):
    tr = Trace.allocate(n, 7, {"complete": True})
    tr.arrays["t"][:] = np.arange(n) * dt
    tr.arrays["q"][:] = [0.0, 0.0, 0.0, -1.5, 0.0, 1.5, 0.0]  # inside every limit
    return tr


def test_readiness_flags_a_torque_step_at_its_tick():
    tr = _trace()
    tr.arrays["tau_cmd"][60:, 3] = 2.0  # 2 N·m in one 1 ms tick: 2000 N·m/s > 1000 N·m/s
    r = check_readiness(tr, PANDA_INTERFACE_LIMITS)
    assert not r["accepted"]
    v = r["first_violation"]
    assert (v["limit"], v["joint"], v["tick"]) == ("dtau_max", 4, 60)
    assert v["t"] == pytest.approx(0.060) and v["value"] == pytest.approx(2000.0)
    assert r["violating_ticks"]["dtau_max"] == 1
    tr.arrays["tau_cmd"][60:, 3] = np.linspace(0.0, 0.039, 40)  # a ramp at 1000 N·m/s is fine
    assert check_readiness(tr, PANDA_INTERFACE_LIMITS)["accepted"]


def test_readiness_flags_a_velocity_overrun_at_its_tick():
    tr = _trace()
    tr.arrays["dq"][:, 5] = 2.0 + 0.01 * np.arange(100)  # past 2.61 rad/s at tick 62
    r = check_readiness(tr, PANDA_INTERFACE_LIMITS)
    v = r["first_violation"]
    over = int(np.argmax(tr.dq[:, 5] > 2.61))
    assert (v["limit"], v["joint"], v["tick"]) == ("dq_max", 6, over)
    assert v["bound"] == 2.61


def test_the_torque_rate_limit_caps_the_command(robot):
    from kinodyn.control import ArmState, ImpedanceController, Reference, TorqueRateLimited

    ctrl = TorqueRateLimited(ImpedanceController(robot), 1000.0, 1e-3)
    q = robot.q_ready
    s = ArmState.measure(robot, 0.0, q, np.zeros(7))
    near = Reference(q, np.zeros(7), np.zeros(7), robot.position(q), np.zeros(3))
    far = near._replace(p=robot.position(q) + [0.05, 0.0, 0.0])  # a 42 N step of the set point
    first = ctrl.torque(s, near)
    second = ctrl.torque(s, far)
    unlimited = ImpedanceController(robot).torque(s, far)
    assert np.abs(second - first).max() == pytest.approx(1.0)  # 1 N·m per 1 ms tick
    assert np.abs(unlimited - first).max() > 5.0
    for _ in range(40):
        last = ctrl.torque(s, far)
    np.testing.assert_allclose(last, unlimited, atol=1e-12)  # it gets there, rate-limited


def test_a_run_reports_limit_events_and_readiness_and_keeps_the_torque_rate(tmp_path):
    import json

    from kinodyn.study.cli import main

    args = ["run", "impedance", "--out", str(tmp_path), "--quiet"]
    args += ["--set", "trajectory.segment_duration=2.0", "--set", "trajectory.hold=0.2"]
    args += ["--set", "controller.max_torque_rate=1000.0"]
    assert main(args) == 0
    m = json.loads((tmp_path / "impedance" / "metrics.json").read_text())
    assert m["readiness"]["peak"]["dtau_max"] <= 1.0 + 1e-9  # 1000 N·m/s at most
    assert m["readiness"]["violating_ticks"]["dtau_max"] == 0
    ev = m["limits"]
    assert len(ev["velocity_peak_rad_s"]) == 7 and ev["ticks"] == m["ticks"]
    from kinodyn.loop.trace import load_trace

    trace = load_trace(tmp_path / "impedance")  # the events are the trace's, recounted here
    at = (trace.q <= np.array(trace.meta["joint_limits"]["lower"]) + 1e-6) | (
        trace.q >= np.array(trace.meta["joint_limits"]["upper"]) - 1e-6
    )
    assert ev["position_limit_ticks"] == at.sum(axis=0).tolist()
    assert (np.abs(trace.tau_limit).max(axis=0) > 0).tolist() == (at.sum(axis=0) > 0).tolist()


# ---------------------------------------------------------------------- the realistic Panda
def test_friction_is_the_published_sigmoid(rng):
    from kinodyn.plants.franka import GAZ_2019_FRICTION, JointModel

    friction = JointModel(None, GAZ_2019_FRICTION).joint_friction
    # Gaz et al. 2019, their franka_model.h: φ1, φ2, φ3 of joints 1-7, written out again here
    phi1 = [0.54615, 0.87224, 0.64068, 1.2794, 0.83904, 0.30301, 0.56489]
    phi2 = [5.1181, 9.0657, 10.136, 5.5903, 8.3469, 17.133, 10.336]
    phi3 = [0.039533, 0.025882, -0.04607, 0.036194, 0.026226, -0.021047, 0.0035526]
    for dq in rng.uniform(-2.0, 2.0, size=(20, 7)):
        expected = [
            phi1[i] / (1 + np.exp(-phi2[i] * (dq[i] + phi3[i])))
            - phi1[i] / (1 + np.exp(-phi2[i] * phi3[i]))
            for i in range(7)
        ]
        np.testing.assert_allclose(friction(dq), expected, rtol=1e-12)
    assert np.all(friction(np.zeros(7)) == 0.0)
    fast = friction(np.full(7, 2.0))
    np.testing.assert_allclose(
        fast, np.array(phi1) * (1 - 1 / (1 + np.exp(-np.array(phi2) * phi3))), rtol=1e-3
    )


def test_the_plant_applies_the_friction_torque(robot, rng):
    from kinodyn.plants.franka import GAZ_2019_FRICTION, JointModel
    from kinodyn.plants.pybullet import PyBulletPlant

    friction_of = JointModel(None, GAZ_2019_FRICTION).joint_friction

    with PyBulletPlant(joint_damping=0.1, joint_model=JointModel(None, GAZ_2019_FRICTION)) as p:
        for _ in range(5):
            q = robot.random_configurations(rng, 1, margin=0.3)[0]
            s = p.reset(q, rng.uniform(-1.5, 1.5, 7))
            res = p.step(robot.gravity(s.q))
            expected = robot.gravity(s.q) - 0.1 * s.dq - friction_of(s.dq)
            np.testing.assert_allclose(res.tau_applied, expected, atol=1e-12)


def test_armature_adds_exactly_its_diagonal_to_the_mass_matrix(robot, rng):
    from kinodyn.plants.franka import MENAGERIE_ARMATURE, JointModel
    from kinodyn.plants.pybullet import PyBulletPlant

    def effective_mass_matrix(plant, q):
        """M_eff from the response to unit torques at rest, gravity off: q̈ = M_eff⁻¹ τ."""
        M_inv = np.zeros((7, 7))
        for k in range(7):
            plant.reset(q)
            tau = np.zeros(7)
            tau[k] = 1.0
            plant.step(tau)
            M_inv[:, k] = plant.state().dq / plant.time_step
        return np.linalg.inv(M_inv)

    a = np.array([0.1, 0.2, 0.1, 0.3, 0.05, 0.05, 0.02])  # [kg·m²], distinct per joint
    kw = {"joint_damping": 0.0, "gravity": 0.0}
    with PyBulletPlant(**kw) as rigid, PyBulletPlant(joint_model=JointModel(tuple(a)), **kw) as arm:
        for q in robot.random_configurations(rng, 3, margin=0.3):
            M = robot.mass_matrix(q)
            np.testing.assert_allclose(effective_mass_matrix(rigid, q), M, atol=1e-4)
            np.testing.assert_allclose(effective_mass_matrix(arm, q), M + np.diag(a), atol=1e-4)
    assert MENAGERIE_ARMATURE == (0.1,) * 7


def test_the_realistic_plant_delays_and_rate_limits_the_command(robot):
    from kinodyn.plants.franka import FrankaPlant
    from kinodyn.plants.pybullet import PyBulletPlant

    with FrankaPlant(PyBulletPlant(), delay_ticks=1, max_torque_rate=1000.0) as plant:
        plant.reset(robot.q_ready)
        g = robot.gravity(robot.q_ready)
        first = plant.step(g)
        second = plant.step(g + 5.0)  # a 5 N·m step: acts one tick late, at 1 N·m per tick
        third = plant.step(g + 5.0)
        np.testing.assert_allclose(first.tau_motor, g)
        np.testing.assert_allclose(second.tau_motor, g)  # the delay: still the first command
        np.testing.assert_allclose(third.tau_motor, g + 1.0)  # then rate-limited
        assert np.array_equal(second.tau_cmd, g + 5.0)  # what was commanded is kept
    noisy = FrankaPlant(PyBulletPlant(), delay_ticks=0, noise_q=1e-4, seed=3)
    a = noisy.reset(robot.q_ready).q
    b = noisy.reset(robot.q_ready).q
    assert np.array_equal(a, b) and 0 < np.abs(a - robot.q_ready).max() < 1e-3  # seeded noise
    noisy.close()


def test_acceleration_and_jerk_are_reported_but_do_not_decide_a_torque_run():
    tr = _trace()
    tr.arrays["dq"][50:, 1] = (
        0.05  # a 50 rad/s² step on joint 2 (limit 7.5): a motion-generator limit
    )
    r = check_readiness(tr, PANDA_INTERFACE_LIMITS)
    assert r["accepted"] and r["violating_ticks"]["ddq_max"] == 1
    assert r["peak"]["ddq_max"] == pytest.approx(50.0 / 7.5)


def _readiness_by_loops(tr, limits, gravity=None):
    """check_readiness written again tick by tick (its definitions, not its code): τ_d =
    τ_cmd − G, its rate from τ_d = 0 before tick 0; the first violation among the necessary
    limits, the first excess of each advisory one."""
    import math

    n, nq = tr.q.shape
    dt = float(np.median(np.diff(tr.t)))
    tau = tr.tau_cmd if gravity is None else tr.tau_cmd - gravity
    sig = {"q": tr.q, "dq": tr.dq, "tau": tau}
    sig["ddq"] = np.array([[math.nan] * nq] + [(tr.dq[k] - tr.dq[k - 1]) / dt for k in range(1, n)])
    dd = sig["ddq"]
    sig["dddq"] = np.array([[math.nan] * nq] + [(dd[k] - dd[k - 1]) / dt for k in range(1, n)])
    sig["dtau"] = np.array([(tau[k] - (tau[k - 1] if k else 0.0)) / dt for k in range(n)])
    counts, peaks, first, advisory = {}, {}, None, {}
    for key, name, _unit, _what in CHECKS:
        b = limits[key]
        ticks, peak = 0, -math.inf
        for k in range(n):
            hit = False
            for j in range(nq):
                x = sig[name][k, j]
                if math.isnan(x):
                    continue
                if key == "q_min":
                    over, excess = x < b[j], b[j] - x
                elif key == "q_max":
                    over, excess = x > b[j], x - b[j]
                else:
                    over, excess = abs(x) > b[j], abs(x) / b[j]
                peak = max(peak, excess)
                if over and not hit:
                    hit = True
                    signed = -b[j] if key == "dq_max" and x < 0 else b[j]  # the side crossed
                    event = (key, k, j + 1, float(x), float(signed))
                    if key in ("q_min", "q_max", "dq_max", "dtau_max"):
                        if first is None or k < first[1]:
                            first = event
                    elif key not in advisory:
                        advisory[key] = event
            ticks += hit
        counts[key], peaks[key] = ticks, (peak if peak > -math.inf else 0.0)
    hand = {"v": [math.hypot(*v) for v in tr.dx], "w": [math.hypot(*w) for w in tr.w]}
    for key, b in limits.get("cartesian", {}).items():
        if key in ("v_max", "w_max"):  # the velocities (their derivatives are left out here)
            xs = hand[key[0]]
            counts[f"cartesian_{key}"] = sum(x > b for x in xs)
            peaks[f"cartesian_{key}"] = max(x / b for x in xs)
    return counts, peaks, first, advisory


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_readiness_agrees_with_a_tick_by_tick_check(seed):
    from kinodyn.study.readiness import NECESSARY, describe

    rng = np.random.default_rng(seed)
    tr = _trace()
    lim = PANDA_INTERFACE_LIMITS
    n = len(tr.t)
    for name, scale in (("q", 0.2), ("dq", 0.5), ("tau_cmd", 1.0)):
        tr.arrays[name][:] = tr.arrays[name] + rng.normal(0, scale * 1e-3, tr.arrays[name].shape)
    gravity = np.tile(rng.normal(0, 5.0, 7), (n, 1))  # G(q) of an arm that hardly moves
    tr.arrays["tau_cmd"][:] += gravity  # a gravity-compensating law: τ_cmd = τ_d + G
    k1, k2, k3 = rng.choice(np.arange(5, n), 3, replace=False)
    j1, j2, j3 = rng.integers(0, 7, 3)
    tr.arrays["q"][k1:, j1] = lim["q_max"][j1] + 0.01  # above the upper limit from k1 on
    tr.arrays["dq"][k2, j2] = -1.5 * lim["dq_max"][j2]  # a velocity spike (either sign)
    tr.arrays["tau_cmd"][k3:, j3] = gravity[0, j3] + 1.2 * lim["tau_max"][j3]  # a big τ_d step
    tr.arrays["dx"][:, 0] = 0.5 * np.sin(np.arange(n))  # the hand at up to 0.5 m/s
    r = check_readiness(tr, lim, gravity)
    counts, peaks, first, advisory = _readiness_by_loops(tr, lim, gravity)
    joints = {k: v for k, v in r["violating_ticks"].items() if k in counts}
    assert joints == counts
    assert {k: r["peak"][k] for k in peaks} == pytest.approx(peaks, rel=1e-12)
    v = r["first_violation"]
    assert (v["limit"], v["tick"], v["joint"]) == first[:3]
    assert v["value"] == pytest.approx(first[3], rel=1e-12) and v["bound"] == first[4]
    assert v["t"] == tr.t[v["tick"]] and not r["accepted"]
    joint_advisories = {k: a for k, a in r["advisories"].items() if not k.startswith("cartesian")}
    assert {k: (a["tick"], a["joint"]) for k, a in joint_advisories.items()} == {
        k: (a[1], a[2]) for k, a in advisory.items()
    }
    assert "tau_max" in r["advisories"]  # the magnitude is advisory, its jump is not
    assert r["necessary"] == list(NECESSARY) == ["q_min", "q_max", "dq_max", "dtau_max"]
    assert r["torque"] == "τ_d = τ_cmd − G(q)" and r["source"] == lim.get("source", "")
    unit = {k: u for k, _, u, _ in CHECKS}[v["limit"]]
    what = {k: w for k, _, _, w in CHECKS}[v["limit"]]
    assert v["unit"] == unit and v["what"] == what
    assert describe(r) == (
        f"a real arm would stop: {what} of joint {v['joint']} at t = {v['t']:.3f} s "
        f"({v['value']:.4g} {unit} against {v['bound']:.4g})"
    )
    assert describe({"accepted": True}) == "a real arm would accept it"
    # judged without G, the same command starts with a jump of G(q) in its first tick
    raw = check_readiness(tr, lim)
    assert raw["torque"] == "τ_cmd"
    jump = np.abs(tr.tau_cmd[0]).max() > lim["dtau_max"][0] * 1e-3
    assert (raw["first_violation"]["tick"] == 0) == jump


def test_a_run_exactly_at_its_limits_is_accepted():
    tr = _trace()
    lim = PANDA_INTERFACE_LIMITS
    tr.arrays["q"][10] = lim["q_max"]
    tr.arrays["q"][11] = lim["q_min"]
    tr.arrays["dq"][:] = lim["dq_max"]  # constant: no acceleration either
    r = check_readiness(tr, lim)
    assert r["accepted"] and r["first_violation"] is None
    assert r["peak"]["q_max"] == 0.0 and r["peak"]["dq_max"] == 1.0
    assert all(v == 0 for k, v in r["violating_ticks"].items() if k in r["deciding"])


def test_readiness_of_one_and_two_tick_runs_and_ties():
    import warnings

    from kinodyn.study.readiness import describe

    lim = {k: v for k, v in PANDA_INTERFACE_LIMITS.items() if k != "source"}
    one = _trace(n=1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no rate exists: no division by an empty median
        r = check_readiness(one, lim)
    assert r["accepted"] and r["source"] == ""
    assert r["peak"]["dtau_max"] == 0.0 and r["peak"]["dddq_max"] == 0.0
    two = _trace(n=2, dt=2e-3)
    two.arrays["tau_cmd"][1, 0] = 3.0  # 1500 N·m/s over 2 ms: above 1000 N·m/s
    r = check_readiness(two, lim)
    assert r["first_violation"]["limit"] == "dtau_max"
    assert r["first_violation"]["value"] == pytest.approx(1500.0)
    tie = _trace()
    tie.arrays["q"][40, 2] = lim["q_max"][2] + 0.1
    tie.arrays["tau_cmd"][40:, 5] = 1.5 * lim["tau_max"][5]  # the same tick: the first check wins
    v = check_readiness(tie, lim)["first_violation"]
    assert (v["limit"], v["tick"], v["joint"]) == ("q_max", 40, 3)
    assert describe({"accepted": False}) == "a real arm would stop (the verdict names no violation)"

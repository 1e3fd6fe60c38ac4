"""The benchmarks run and report what they promise (speeds are not asserted: shared machines)."""

from __future__ import annotations

import numpy as np
import pytest

from kinodyn.errors import KinodynError
from kinodyn.study import bench

pytestmark = pytest.mark.slow  # the benchmarks, short


def test_bench_model_reports_model_and_peer_figures():
    out = bench.run("model", quick=True)
    peer, ratios = out["peer_pybullet"], out["ratios"]
    # each ratio is the quotient of the two figures measured in the same run
    assert ratios["gravity_vs_pybullet"] == pytest.approx(out["gravity"] / peer["gravity"])
    assert ratios["plant_step_vs_bare_step"] == pytest.approx(out["plant_step"] / peer["bare_step"])
    assert set(out["ratios"]) == {
        "fk_jacobian_vs_pybullet_jacobian",
        "gravity_vs_pybullet",
        "mass_matrix_vs_pybullet",
        "plant_step_vs_bare_step",
    }
    assert bench.summary("model", out) == (
        f"summary: a plant step is {ratios['plant_step_vs_bare_step']:.2f} bare PyBullet steps"
    )
    load = out["machine_load"]  # every benchmark is headed by the machine's load
    assert load["cpus"] >= 1 and load["loadavg_1min"] >= 0.0 and load["process_cpu_per_wall"] > 0


def test_the_bare_step_is_timed_at_rest_and_gravity_comes_back():
    """bench model times the bare step where the plant step is timed: the arm at rest at q
    (no fall onto the stops); the plant is left at q, under gravity again."""
    from kinodyn.model.robot import PANDA_READY_Q
    from kinodyn.plants.pybullet import PyBulletPlant

    with PyBulletPlant() as plant:
        assert bench._bare_at_rest(plant, plant.client.stepSimulation, 200, PANDA_READY_Q) > 0.0
        assert np.array_equal(plant.state().q, PANDA_READY_Q)
        plant.step(np.zeros(7))
        assert np.abs(plant.state().dq).max() > 1e-3  # unheld, it falls again


def test_bench_ik_solves_and_compares_with_its_peers_on_one_clock():
    out = bench.run("ik", quick=True)
    assert out["kinodyn_position"]["success_rate"] >= 0.99
    assert out["kinodyn_batch"]["success_rate"] >= 0.999
    assert set(out["peer_pybullet_position"]) == {"with_limits", "without_limits"}
    pose = out["kinodyn_pose"]
    assert pose["success_rate"] >= 0.995  # full poses, one solve each
    assert pose["median_us"] <= pose["p95_us"] and len(pose["mean_us_rounds"]) == out["rounds"]
    if "peer_roboticstoolbox_ik_LM_pose" in out:  # the peers extra: both judged alike
        rtb = out["peer_roboticstoolbox_ik_LM_pose"]
        for stat in ("mean", "median", "p95"):
            per_round = out["ratios"][f"pose_{stat}_vs_roboticstoolbox_rounds"]
            assert per_round == pytest.approx(
                [k / r for k, r in zip(pose[f"{stat}_us_rounds"], rtb[f"{stat}_us_rounds"])]
            )
    s = out["solve_ik"]  # the one-shot call against the solver it keeps, call by call
    assert s["ratio"] == pytest.approx(s["solve_ik_median_us"] / s["IKSolver_solve_median_us"])
    assert out["ratios"]["solve_ik_vs_IKSolver_solve"] == s["ratio"]
    scaling = out["batch_scaling"]
    assert scaling["threads"] >= 1 and [k for k in scaling if k != "threads"] == [10, 100, 1000]
    for row in (scaling[k] for k in (10, 100, 1000)):
        assert row["batch_vs_serial_wall"] == pytest.approx(
            row["batch_solves_per_s_wall"] / row["serial_solves_per_s_wall"]
        )
    printed = bench.table(out)  # rates per second, not seconds; a summary line names the ratios
    assert "solves_per_s_wall" in printed and " /s" in printed and not printed.count(" s\n")
    line = bench.summary("ik", out)
    assert line.startswith("summary: ") and ("ik_LM" in line or "PyBullet" in line)
    # PyBullet's IK with limits rarely meets 1e-5 m (the comparison the page states)
    pb = out["peer_pybullet_position"]["with_limits"]
    assert pb["success_rate"] < out["kinodyn_position"]["success_rate"]


def test_every_ik_solver_is_judged_by_one_criterion(robot):
    """Within ε of the goal's position (and rotation, for a pose) by kinodyn's FK, and inside
    the limits: a q off by 2ε, or rotated by 2ε_rot, or out of the limits, is not solved."""
    q = robot.q_ready.copy()
    X = robot.pose(q)
    assert bench._ik_solved(robot, q, X, 1e-5, 1e-4)
    assert bench._ik_solved(robot, q, X[:3, 3], 1e-5, 1e-4)
    assert not bench._ik_solved(robot, q, X[:3, 3] + [2e-5, 0.0, 0.0], 1e-5, 1e-4)
    from kinodyn.model.rotations import exp_so3

    Y = X.copy()
    Y[:3, :3] = exp_so3(np.array([0.0, 0.0, 2e-4])) @ X[:3, :3]
    assert not bench._ik_solved(robot, q, Y, 1e-5, 1e-4)
    assert bench._ik_solved(robot, q, Y[:3, 3], 1e-5, 1e-4)  # a position goal: no rotation
    out = q.copy()
    out[0] = robot.limits.upper[0] + 0.01
    assert not bench._ik_solved(robot, out, robot.pose(out), 1e-5, 1e-4)


def test_bench_control_times_every_controller_on_both_engines():
    out = bench.run("control", quick=True)
    for engine in ("pybullet", "mujoco"):
        for name in ("joint-space", "resolved-rate", "impedance", "pose-impedance", "osc"):
            r = out[engine][name]
            assert r["tick_cpu_us"] > r["bare_step_cpu_us"] > 0.0  # a tick contains a step
            assert r["own_cpu_us"] == pytest.approx(r["tick_cpu_us"] - r["bare_step_cpu_us"])
            assert r["tick_vs_bare_step"] == pytest.approx(r["tick_cpu_us"] / r["bare_step_cpu_us"])
            assert len(r["tick_vs_bare_step_rounds"]) == 3  # (each > 1: the load test below)
            # the built-in controllers' compiled loop is measured the same way, in blocks
            assert "compiled_unavailable" not in r
            assert (
                r["compiled_tick_vs_bare_step"] == sorted(r["compiled_tick_vs_bare_step_rounds"])[1]
            )
            assert f"{name} {r['tick_vs_bare_step']:.2f}" in bench.summary("control", out)


def test_a_tick_is_never_reported_cheaper_than_its_bare_step_under_a_competing_load():
    """The bench's methodology (:func:`kinodyn.study.bench.loop_vs_bare_step`) with a busy
    process pinned to the same CPU as this one: both clocks are this thread's CPU time, so
    the other process's time slices count on neither side, and a tick, which contains a bare
    step of the same states, is never reported cheaper than it (the wall-clock methodology
    before read 0.14–0.71 under load)."""
    import os
    import subprocess
    import sys
    import time

    from kinodyn.control import ImpedanceController
    from kinodyn.loop.plan import Plan
    from kinodyn.model.robot import RobotModel
    from kinodyn.plants.pybullet import PyBulletPlant

    if not hasattr(os, "sched_setaffinity"):
        pytest.skip("no CPU affinity on this platform")
    mine = os.sched_getaffinity(0)
    cpu = min(mine)
    busy = subprocess.Popen(
        [sys.executable, "-c", f"import os\nos.sched_setaffinity(0, {{{cpu}}})\nwhile True: pass"]
    )
    robot = RobotModel()
    goal = robot.position(robot.q_ready) + [0.05, 0.05, -0.05]
    plan = Plan.build(robot, robot.q_ready, robot.q_ready[None], goal[None], space="cartesian",
                      time_step=1e-3, segment_duration=0.4, hold=0.0)  # fmt: skip
    try:
        os.sched_setaffinity(0, {cpu})
        with PyBulletPlant(joint_damping=0.1) as plant:
            wall0, cpu0 = time.perf_counter(), time.process_time()
            r = bench.loop_vs_bare_step(
                plant, ImpedanceController(robot), plan, plant.client.stepSimulation
            )
            share = (time.process_time() - cpu0) / (time.perf_counter() - wall0)
    finally:
        os.sched_setaffinity(0, mine)
        busy.kill()
        busy.wait()
    assert share < 0.9  # the load was there: this process got a share of its CPU only
    assert min(r["tick_vs_bare_step_rounds"]) > 1.0, r
    assert r["own_cpu_us"] > 0.0


def test_bench_fci_times_the_robots_tick_of_every_controller_against_the_cycle():
    pytest.importorskip("pylibfranka")
    out = bench.run("fci", quick=True)
    assert out["robot_cycle_us"] == 1000.0
    for name in ("joint-space", "resolved-rate", "impedance", "pose-impedance", "osc"):
        r = out[name]
        assert 0 < r["tick_median_us"] <= r["tick_p99_us"] <= r["tick_p99.9_us"] <= r["tick_max_us"]
        assert 0.0 <= r["ticks_over_budget_rate"] <= 1.0
        assert r["median_vs_budget"] == pytest.approx(r["tick_median_us"] / 1000.0)
        assert r["tick_cpu_vs_bare_step"] > 1.0  # CPU on both sides: a tick contains a step


def test_the_replayed_robot_receives_what_the_fci_plant_computes():
    """The benchmark's stand-in session: the plant's tick runs as on a robot, every command
    rate-limited against what the replay reports as received (the last command)."""
    pytest.importorskip("pylibfranka")
    from kinodyn.control import JointSpaceController
    from kinodyn.loop.plan import Plan
    from kinodyn.loop.runner import run_closed_loop
    from kinodyn.model.robot import RobotModel
    from kinodyn.plants.fci import FciPlant
    from kinodyn.study.presets import load_preset

    arm = load_preset("fr3").robot
    robot = RobotModel(arm["urdf"], ee_frame=arm["ee_frame"], arm_joints=arm["arm_joints"])
    ready = np.asarray(arm["ready"])
    goal = robot.position(ready) + [0.0, 0.05, 0.0]
    plan = Plan.build(robot, ready, ready[None] + 0.2, goal[None], space="joint",
                      time_step=1e-3, segment_duration=0.2, hold=0.0)  # fmt: skip
    n = len(plan)
    q = plan.q + 0.01  # states away from the plan, so that the law's torques are not small
    replay = bench._ReplayRobot(q, np.zeros_like(q), robot.pose(q[0]))
    plant = FciPlant(arm["urdf"], address="replay", ee_frame=arm["ee_frame"],
                     arm_joints=arm["arm_joints"])  # fmt: skip
    plant._robot = replay
    trace = run_closed_loop(plant, JointSpaceController(robot), plan)
    plant._robot = None
    assert trace.complete and len(trace) == n
    np.testing.assert_allclose(trace.q[1:], q[1:n])  # the states replayed, tick by tick
    records = plant.records()
    np.testing.assert_array_equal(records["tau_d_robot"][1:], records["tau_sent"][:-1])
    assert np.abs(np.diff(records["tau_sent"], axis=0)).max() <= 1.0


def test_unknown_benchmark_is_a_kinodyn_error():
    from kinodyn.errors import KinodynError

    with pytest.raises(
        KinodynError, match="unknown benchmark 'nothing'; known: model, ik, control"
    ):
        bench.run("nothing")


def test_the_cli_offers_exactly_the_benchmarks_there_are(capsys):
    """The CLI lists the names itself (importing kinodyn.study.bench would slow every start): both
    lists must stay the same."""
    from kinodyn.study.cli import main

    with pytest.raises(KinodynError) as known:
        bench.run("nothing")
    with pytest.raises(SystemExit):
        main(["bench", "nothing"])
    offered = capsys.readouterr().err.split("choose from ")[1].split(")")[0]
    assert offered.replace("'", "") == str(known.value).split("known: ")[1]


def test_bench_sweep_reports_throughput_and_overhead():
    out = bench.run("sweep", quick=True)
    assert out["points"] == 2
    r = out["ratios"]
    # the ratios are the throughputs' own quotients (one timing each, no second clock)
    assert r["two_workers_vs_one_wall"] == pytest.approx(
        out["points_per_min_2_workers"] / out["points_per_min_1_worker"], rel=1e-9
    )
    assert r["sweep_overhead_all_in_wall"] > -0.5  # a sweep cannot run its points in half the time
    assert r["sweep_overhead_all_in_wall"] >= r["sweep_overhead_per_point_wall"]  # less a cost >= 0


def test_bench_outputs_reports_each_runs_outputs_against_its_data_run():
    both = bench.run("outputs", quick=True)
    assert both.pop("machine_load")["cpus"] >= 1
    assert set(both) == {"python_loop", "compiled_loop"}
    for out in both.values():
        assert set(out) == {*bench.OUTPUT_RUNS, "outputs_share"}
        data = outputs = 0.0
        for name in bench.OUTPUT_RUNS:
            r = out[name]
            assert r["data_run_cpu_s"] > 0 and r["figures_cpu_s"] > 0 and r["replay_cpu_s"] > 0
            spent = r["figures_cpu_s"] + r["replay_cpu_s"]
            assert r["outputs_share"] == pytest.approx(spent / (spent + r["data_run_cpu_s"]))
            assert 0 < r["trace_mb"] < r["trace_raw_mb"]  # stored compressed where that pays
            assert r["trace_share"] == pytest.approx(r["trace_write_cpu_s"] / r["data_run_cpu_s"])
            data, outputs = data + r["data_run_cpu_s"], outputs + spent
        assert out["outputs_share"] == pytest.approx(outputs / (data + outputs))

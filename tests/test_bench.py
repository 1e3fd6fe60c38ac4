"""The benchmarks run and report what they promise (speeds are not asserted: shared machines)."""

from __future__ import annotations

import pytest

from kinodyn import bench


def test_bench_model_reports_model_and_peer_figures():
    out = bench.run("model", quick=True)
    for key in ("fk_jacobian", "gravity", "mass_matrix", "plant_step"):
        assert out[key] > 0
    assert set(out["ratios"]) == {
        "fk_jacobian_vs_pybullet_jacobian",
        "gravity_vs_pybullet",
        "mass_matrix_vs_pybullet",
        "plant_step_vs_bare_step",
    }


def test_bench_ik_solves_and_compares_with_pybullet():
    out = bench.run("ik", quick=True)
    assert out["kinodyn"]["success_rate"] >= 0.99 and out["kinodyn"]["batch_success_rate"] >= 0.999
    assert set(out["peer_pybullet"]) == {"with_limits", "without_limits"}
    rates = out["kinodyn"]["pose_success_rate_by_restarts"]
    assert rates[30] >= rates[10] >= 0.9
    assert 0.0 <= out["peer_pybullet"]["with_limits"]["success_rate"] <= 1.0


def test_bench_control_times_every_controller():
    out = bench.run("control", quick=True)
    for name in ("joint-space", "resolved-rate", "impedance"):
        assert out[name]["tick_us"] > out[name]["controller_us"] > 0
        assert out[name]["tick_vs_bare_step"] > 1.0  # a tick includes a step


def test_unknown_benchmark():
    with pytest.raises(KeyError):
        bench.run("nothing")

"""Shared fixtures: one model and one plant per test session (loading meshes takes ~0.5 s)."""

from __future__ import annotations

import numpy as np
import pytest

from kinodyn.robot import RobotModel


@pytest.fixture(scope="session")
def robot() -> RobotModel:
    return RobotModel()


@pytest.fixture(scope="session")
def plant():
    from kinodyn.plant import PyBulletPlant

    with PyBulletPlant() as p:
        yield p


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261212)


@pytest.fixture(scope="session")
def impedance_study(tmp_path_factory):
    """The shipped impedance experiment, full length on PyBullet, run once per session:
    (metrics, run folder). Several modules check its numbers."""
    import json

    from kinodyn.cli import main

    out = tmp_path_factory.mktemp("impedance-study")
    assert main(["run", "impedance", "--out", str(out), "--quiet"]) == 0
    return json.loads((out / "impedance" / "metrics.json").read_text()), out / "impedance"

"""Shared fixtures: one model and one plant per test session (loading meshes takes ~0.5 s)."""

from __future__ import annotations

import numpy as np
import pytest

from kinodyn.model.robot import RobotModel


@pytest.fixture(scope="session")
def robot() -> RobotModel:
    return RobotModel()


@pytest.fixture(scope="session")
def plant():
    from kinodyn.plants.pybullet import PyBulletPlant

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

    from kinodyn.study.cli import main

    out = tmp_path_factory.mktemp("impedance-study")
    assert main(["run", "impedance", "--out", str(out), "--quiet"]) == 0
    return json.loads((out / "impedance" / "metrics.json").read_text()), out / "impedance"


# ---------------------------------------------------------------------- a real browser
def _chromium():
    import shutil

    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


@pytest.fixture(scope="session")
def browser():
    """Headless Chromium (the distribution's, driven by Playwright) with software WebGL; the
    tests that need it are skipped, saying why, where there is none."""
    sync = pytest.importorskip("playwright.sync_api")
    exe = _chromium()
    if exe is None:
        pytest.skip("no Chromium here (apt-get install chromium)")
    with sync.sync_playwright() as p:
        b = p.chromium.launch(
            executable_path=exe,
            args=["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox"],
        )
        yield b
        b.close()


@pytest.fixture(scope="session")
def docs_claims():
    """``docs/claims.py``, the documentation's number check (a script beside the pages, not a
    part of the library)."""
    import importlib.util
    import sys
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "docs" / "claims.py"
    spec = importlib.util.spec_from_file_location("docs_claims", path)
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    sys.modules["docs_claims"] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def artifacts():
    """Where tests leave pictures for people to look at: $KINODYN_TEST_ARTIFACTS, else
    test-artifacts/ in the checkout."""
    import os
    from pathlib import Path

    root = Path(
        os.environ.get("KINODYN_TEST_ARTIFACTS") or Path(__file__).parents[1] / "test-artifacts"
    )
    root.mkdir(parents=True, exist_ok=True)
    return root


@pytest.fixture(scope="session")
def not_blank():
    """``not_blank(png) -> (bool, pixel spread)``: see :func:`screenshot_is_not_blank`."""
    return screenshot_is_not_blank


def screenshot_is_not_blank(png: bytes) -> tuple[bool, float]:
    """Whether a screenshot shows something: its pixels vary (std over the image) and hold
    more than a handful of colours."""
    from io import BytesIO

    from PIL import Image

    img = np.asarray(Image.open(BytesIO(png)).convert("RGB"), dtype=float)
    spread = float(img.std())
    colours = len(np.unique(img.reshape(-1, 3)[::7], axis=0))
    return spread > 10.0 and colours > 50, spread


@pytest.fixture(autouse=True)
def _serial_ik_batches_under_mutation(monkeypatch):
    """Under mutmut (which sets MUTANT_UNDER_TEST), every test runs in a process forked from
    one that has already started numba's worker threads, which a fork does not carry over: a
    parallel batch there never returns and mutmut ends it with SIGTERM. The parallel kernel is
    compiled code that mutmut cannot mutate anyway, so mutation runs solve batches serially."""
    import os

    if "MUTANT_UNDER_TEST" in os.environ:
        import kinodyn.ik.solver

        monkeypatch.setattr(kinodyn.ik.solver, "PARALLEL_MIN_TARGETS", 1 << 62)

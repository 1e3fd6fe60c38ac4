"""The compiled chain reproduces Pinocchio's FK and LOCAL_WORLD_ALIGNED Jacobian."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from kinodyn.errors import FrameNotFoundError
from kinodyn.kinematic_chain import KinematicChain


def test_chain_matches_pinocchio(robot, rng):
    chain = KinematicChain.from_model(robot)
    for q in robot.random_configurations(rng, 500):
        X, J = chain.pose_jacobian(q)
        assert np.abs(X - robot.pose(q)).max() <= 1e-12
        assert np.abs(J - robot.jacobian(q)).max() <= 1e-12


def test_chain_for_another_frame(robot, rng):
    chain = KinematicChain.from_model(robot, "panda_link8")
    q = robot.random_configurations(rng, 1)[0]
    np.testing.assert_allclose(chain.pose_jacobian(q)[0], robot.pose(q, "panda_link8"), atol=1e-12)
    with pytest.raises(FrameNotFoundError):
        KinematicChain.from_model(robot, "nope")


def test_compiled_dynamics_equal_pinocchios(robot, rng):
    """RNEA, G, M and the tip's J̇q̇ of the compiled chain (the compiled loop's dynamics)."""
    import pinocchio as pin

    from kinodyn.kinematic_chain import (
        mass_matrix,
        mass_matrix_rnea_and_tip_bias,
        rnea_and_tip_bias,
        tip_bias_acceleration,
    )

    chain = KinematicChain.from_model(robot)
    model, data, fid = robot.model, robot.model.createData(), robot.frame_id()
    M, bias = np.empty((robot.nq, robot.nq)), np.empty(6)
    for q in robot.random_configurations(rng, 30):
        dq, ddq = rng.normal(0, 1.5, robot.nq), rng.normal(0, 3.0, robot.nq)
        tau = pin.rnea(model, data, q, dq, ddq)
        np.testing.assert_allclose(chain.inverse_dynamics(q, dq, ddq), tau, atol=1e-11)
        np.testing.assert_allclose(chain.gravity_torque(q), robot.gravity(q), atol=1e-11)
        mass_matrix(q, chain.dynamics, M)
        np.testing.assert_allclose(M, robot.mass_matrix(q), atol=1e-12)
        tip_bias_acceleration(q, dq, chain.dynamics, bias)
        pin.forwardKinematics(model, data, q, dq, np.zeros(robot.nq))
        a = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(bias, np.concatenate([a.linear, a.angular]), atol=1e-11)
        h, bias_too = np.empty(robot.nq), np.empty(6)  # both from one pass, with gravity
        rnea_and_tip_bias(q, dq, chain.dynamics, chain.gravity, h, bias_too)
        np.testing.assert_allclose(h, pin.nonLinearEffects(model, data, q, dq), atol=1e-11)
        np.testing.assert_allclose(bias_too, bias, atol=1e-11)
        M3, h3, bias3 = np.empty_like(M), np.empty(robot.nq), np.empty(6)  # all three at once
        mass_matrix_rnea_and_tip_bias(q, dq, chain.dynamics, chain.gravity, M3, h3, bias3)
        np.testing.assert_array_equal(M3, M)
        np.testing.assert_array_equal(h3, h)
        np.testing.assert_array_equal(bias3, bias_too)


def test_a_changed_compiled_source_drops_every_cached_kernel(tmp_path, monkeypatch):
    """numba checks a cached kernel against its own file only; kinodyn drops all its cached
    kernels when any compiled module's source changed (a kernel inlines the others)."""
    import shutil

    from kinodyn import compile_cache

    package = tmp_path / "kinodyn"
    for name in compile_cache.COMPILED_MODULES:
        (package / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(compile_cache.PACKAGE / name, package / name)
    monkeypatch.setattr(compile_cache, "PACKAGE", package)
    monkeypatch.setattr(compile_cache, "_cache_folders", lambda: [package])
    cached = [package / "__pycache__" / "compiled_loop._loop-200.py311.nbi",
              package / "controllers" / "__pycache__" / "impedance.compiled_torque-1.py311.1.nbc"]  # fmt: skip
    unrelated = package / "__pycache__" / "plots.something-3.py311.nbi"

    def cache_files():
        for path in [*cached, unrelated]:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text("x")

    refresh = compile_cache.refresh.__wrapped__
    cache_files()
    assert refresh() and not any(p.exists() for p in cached)  # no stamp yet: dropped
    assert unrelated.exists()  # not a compiled module's
    cache_files()
    assert not refresh() and all(p.exists() for p in cached)  # same sources: kept
    chain = package / "kinematic_chain.py"
    chain.write_text(chain.read_text() + "\n# an edit\n")
    assert refresh() and not any(p.exists() for p in cached)  # a dependency changed: dropped
    assert compile_cache.is_cached(str(package / "compiled_loop.py"), "_loop") is False


def test_with_numba_cache_dir_set_kinodyn_finds_its_own_cache_files_there(tmp_path):
    """With NUMBA_CACHE_DIR numba writes each source folder's files to a folder of its own there
    (``controllers_<sha1 of the path>`` for the controllers): kinodyn finds them (to announce a
    first build, and to drop stale ones), and nothing of the package's __pycache__ or of another
    checkout's folders (in a fresh process, as a user's would be)."""
    cache = tmp_path / "numba-cache"
    (cache / "controllers_0123456789abcdef").mkdir(parents=True)  # another checkout's
    (cache / "controllers_0123456789abcdef" / "terms.orientation_error_into-1.py311.nbi").touch()
    code = """
import numpy as np
from kinodyn import compile_cache
from kinodyn.compiled_loop import loop_cached
from kinodyn.controllers.terms import orientation_error_into

pattern = "terms.orientation_error_into-*.nbi"
before = len(compile_cache._cache_files(pattern))
orientation_error_into(np.eye(3), np.eye(3), False, np.empty(3))  # numba compiles and caches it
after = compile_cache._cache_files(pattern)
print(before, len(after), after[0].parent.name.split("_")[0], loop_cached())
"""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    # none before (the package's own cache holds it, but numba does not read that one now),
    # numba's new file found after; the loop, never built in this cache, is not cached
    assert out.stdout.split() == ["0", "1", "controllers", "False"]


def test_under_numba_cache_dir_a_changed_source_drops_the_kernels_cached_there(
    tmp_path, monkeypatch
):
    """The stamp of the sources lives beside the cache numba reads: NUMBA_CACHE_DIR's cached
    controller kernels (in ``controllers_<sha1 of the folder>``) go when a source changes."""
    import hashlib
    import shutil

    import numba as nb

    from kinodyn import compile_cache

    package = tmp_path / "kinodyn"
    for name in compile_cache.COMPILED_MODULES:
        (package / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(compile_cache.PACKAGE / name, package / name)
    cache = tmp_path / "numba-cache"
    monkeypatch.setattr(compile_cache, "PACKAGE", package)
    monkeypatch.setattr(nb.config, "CACHE_DIR", str(cache))
    folder = package / "controllers"
    kept = cache / f"controllers_{hashlib.sha1(str(folder).encode()).hexdigest()}"
    kernel = kept / "impedance.compiled_torque-1.py311.nbi"

    def cache_it():
        kernel.parent.mkdir(parents=True, exist_ok=True)
        kernel.write_text("x")

    refresh = compile_cache.refresh.__wrapped__
    cache_it()
    assert refresh() and not kernel.exists()  # no stamp yet: dropped
    assert (cache / compile_cache._STAMP).is_file() and not (package / "__pycache__").exists()
    cache_it()
    assert not refresh() and kernel.exists()  # same sources: kept
    terms = package / "controllers" / "terms.py"
    terms.write_text(terms.read_text() + "\n# an edit\n")
    assert refresh() and not kernel.exists()  # a source changed: dropped


def test_a_read_only_install_keeps_its_stamp_in_numbas_user_cache(tmp_path, monkeypatch):
    """numba caches a package it cannot write in its per-user folder; the stamp goes there too,
    or every process would find none and drop the cache (a recompilation per run)."""
    from kinodyn import compile_cache

    package, user = tmp_path / "site-packages" / "kinodyn", tmp_path / "user-cache"
    package.mkdir(parents=True)
    user.mkdir()
    monkeypatch.setattr(compile_cache, "PACKAGE", package)
    monkeypatch.setattr(compile_cache, "_user_cache_dir", lambda: user)
    monkeypatch.setattr(compile_cache, "sources_digest", lambda: "the sources")
    monkeypatch.setattr(compile_cache.nb.config, "CACHE_DIR", "")
    writable = {package: False}
    monkeypatch.setattr(
        compile_cache.os, "access", lambda path, mode: writable.get(Path(path), True)
    )
    refresh = compile_cache.refresh.__wrapped__
    refresh()
    assert (user / compile_cache._STAMP).read_text() == "the sources"
    assert not (package / "__pycache__").exists()
    kernel = user / f"controllers_{'0' * 40}" / "impedance.compiled_torque-1.py311.nbi"
    monkeypatch.setattr(compile_cache, "_own_subfolders", lambda root: [kernel.parent])
    kernel.parent.mkdir()
    kernel.write_text("x")
    assert not refresh() and kernel.exists()  # the next process keeps the cache
    writable[package] = True  # a writable install: the stamp in the package, as numba's cache
    assert compile_cache._stamp_path() == package / "__pycache__" / compile_cache._STAMP


def test_every_module_with_compiled_code_is_in_the_cache_unit():
    """A module that compiles with numba (or that compiled code reads constants from) and is
    missing from COMPILED_MODULES would keep stale cached code after it changed."""
    from kinodyn import compile_cache

    package = compile_cache.PACKAGE
    compiled = {
        str(path.relative_to(package))
        for path in package.rglob("*.py")
        if any(mark in path.read_text() for mark in ("nb.njit(", "numba.njit(", "intrinsic("))
    }
    assert compiled <= set(compile_cache.COMPILED_MODULES), compiled - set(
        compile_cache.COMPILED_MODULES
    )

"""numba's disk cache kept fresh by kinodyn's cache locator (kinodyn._numba_cache), each case
in a fresh process on a copy of the package, as a user's installation would run it."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import kinodyn
from kinodyn import _numba_cache

pytestmark = pytest.mark.slow  # recompiles kernels in fresh processes

PACKAGE = Path(kinodyn.__file__).resolve().parent

#: Compiles (or loads) ``cholesky_into`` and says whether it was cached before and after.
PROBE = """
import numpy as np
from kinodyn import _numba_cache
from kinodyn.model.linalg import cholesky_into
before = _numba_cache.is_cached(cholesky_into)
L = np.zeros((2, 2))
cholesky_into(np.array([[4.0, 2.0], [2.0, 5.0]]), L)
assert np.allclose(L, [[2.0, 0.0], [1.0, 2.0]]), L
print(before, _numba_cache.is_cached(cholesky_into), _numba_cache.FRESHNESS)
"""


def _copy_package(tmp_path: Path) -> Path:
    root = tmp_path / "site"
    shutil.copytree(PACKAGE, root / "kinodyn", ignore=shutil.ignore_patterns("__pycache__"))
    return root


def _run(code: str, root: Path, cache: Path) -> list[str]:
    env = {**os.environ, "PYTHONPATH": str(root), "NUMBA_CACHE_DIR": str(cache)}
    out = subprocess.run(  # from the copy's folder: `python -c` puts the working folder first
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300, cwd=root
    )
    assert out.returncode == 0, out.stderr[-2000:]
    return out.stdout.split()


def test_a_change_anywhere_in_the_library_makes_its_cached_kernels_stale(tmp_path: Path) -> None:
    """numba checks a cached function against its own file only; with kinodyn's locator an edit
    of another library module (rotations.py, which linalg's kernel does not even call) makes
    the kernel stale, while an edit of the application layer (study/) does not."""
    root, cache = _copy_package(tmp_path), tmp_path / "cache"
    assert _run(PROBE, root, cache)[:2] == ["False", "True"]  # first build, then cached
    assert _run(PROBE, root, cache)[:2] == ["True", "True"]  # a new process finds it
    rotations = root / "kinodyn" / "model" / "rotations.py"
    rotations.write_text(rotations.read_text() + "\n# an edit\n")
    assert _run(PROBE, root, cache)[:2] == ["False", "True"]  # stale: compiled again
    plots = root / "kinodyn" / "study" / "plots.py"
    plots.write_text(plots.read_text() + "\n# an edit\n")
    assert _run(PROBE, root, cache)[:2] == ["True", "True"]  # the application holds no kernel


def test_a_users_kernel_counts_the_library_sources_for_its_freshness(tmp_path: Path) -> None:
    """A kernel of a user's module declared with ``kinodyn._numba_cache.jit`` may call
    kinodyn's kernels: its stamp holds the library's digest beside its own file's."""
    (tmp_path / "my_kernels.py").write_text(
        "from kinodyn._numba_cache import jit\n\n@jit\ndef twice(x):\n    return 2.0 * x\n"
    )
    code = """
from kinodyn import _numba_cache
import my_kernels

assert my_kernels.twice(2.0) == 4.0
stamp = my_kernels.twice._cache._impl.locator.get_source_stamp()
print(stamp[0] == _numba_cache.LIBRARY_DIGEST, _numba_cache.is_cached(my_kernels.twice))
"""
    env = {**os.environ, "PYTHONPATH": str(tmp_path), "NUMBA_CACHE_DIR": str(tmp_path / "c")}
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, cwd=tmp_path
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["True", "True"]


def test_without_numbas_locator_list_kernels_run_uncached(tmp_path: Path) -> None:
    """The fallback: a numba whose caching has no locator list to extend. kinodyn then compiles
    in every process (correct, slower) and says why; it writes nothing to the cache."""
    code = "import numba.core.caching as c\nc.CacheImpl._locator_classes = ()\n" + PROBE
    cache = tmp_path / "cache"
    out = _run(code, _copy_package(tmp_path), cache)
    assert out[:3] == ["False", "False", "none:"], out
    assert not any(cache.rglob("*.nbi")) if cache.exists() else True


def test_the_application_layer_holds_no_compiled_code() -> None:
    """The digest covers every layer but study/: a kernel there would escape it."""
    study = PACKAGE / "study"
    offenders = [
        str(p.relative_to(PACKAGE))
        for p in study.rglob("*.py")
        if any(
            mark in p.read_text() for mark in ("njit", "_numba_cache import", "@jit", "intrinsic")
        )
    ]
    assert not offenders, offenders
    sources = {p.relative_to(PACKAGE).parts[0] for p in _numba_cache.library_sources()}
    assert "study" not in sources and {"model", "control", "plants", "loop", "ik"} <= sources


@pytest.mark.parametrize("part", ["model/chain.py", "control/impedance.py", "loop/compiled.py"])
def test_the_digest_changes_with_each_library_source(tmp_path: Path, part: str) -> None:
    root = _copy_package(tmp_path) / "kinodyn"
    before = _numba_cache.library_digest(root)
    (root / part).write_text((root / part).read_text() + "\n")
    assert _numba_cache.library_digest(root) != before

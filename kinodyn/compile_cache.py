"""numba's on-disk cache of kinodyn's compiled code: whether a function is in it (so callers can
announce a first compilation, which takes seconds of CPU), and keeping it honest.

numba checks a cached function against its own source file only: a kernel that inlines a
function from another module (the compiled loop inlines the arm's chain and the controllers'
mirrors; the IK kernels the chain and the damped pseudo-inverse) would keep running the old
code of that module after it changed — after an upgrade, or an edit. :func:`refresh` treats
kinodyn's compiled modules as one unit: when any of their sources differ from the ones the
cache was written for, every cached kinodyn function is dropped, and recompiled on first use.
"""

from __future__ import annotations

import functools
import hashlib
import os
from pathlib import Path

import numba as nb

PACKAGE = Path(os.path.abspath(__file__)).parent  # as numba names its cache folders: unresolved

#: The modules holding kinodyn's cached compiled functions (and what those inline).
COMPILED_MODULES = (
    "ccall.py", "compiled_loop.py", "ik_kernels.py", "kinematic_chain.py", "linalg.py",
    "rotations.py", "controllers/impedance.py", "controllers/joint_space.py",
    "controllers/osc.py", "controllers/pose_impedance.py", "controllers/resolved_rate.py",
    "controllers/terms.py", "plants/bullet_api.py", "plants/mujoco_api.py",
)  # fmt: skip

_STAMP = "kinodyn-compiled-sources.sha256"


def _cache_folders() -> list[Path]:
    """Where numba keeps kinodyn's cache files: ``NUMBA_CACHE_DIR`` alone when it is set (numba
    then reads and writes nowhere else), else the package's ``__pycache__`` folders and numba's
    per-user cache (for a package folder it cannot write)."""
    cache_dir = getattr(nb.config, "CACHE_DIR", "")
    if cache_dir:
        return [Path(cache_dir)] if Path(cache_dir).is_dir() else []
    user = _user_cache_dir()
    folders = [PACKAGE] if user is None else [PACKAGE, user]
    return [f for f in folders if f.is_dir()]


def _user_cache_dir() -> Path | None:
    """numba's per-user cache root (where it writes for a package folder it cannot write)."""
    try:
        from numba.misc.appdirs import AppDirs

        return Path(AppDirs(appname="numba", appauthor=False).user_cache_dir)
    except Exception:  # an older or newer numba without it
        return None


def _stamp_path() -> Path:
    """Where the sources' stamp lives: beside the cache numba uses — ``NUMBA_CACHE_DIR`` when
    set, else the package's ``__pycache__`` where it can be written, else numba's per-user
    cache (a read-only install: without a stamp there every process would drop the cache)."""
    cache_dir = getattr(nb.config, "CACHE_DIR", "")
    if cache_dir:
        return Path(cache_dir) / _STAMP
    in_tree = PACKAGE / "__pycache__"
    user = _user_cache_dir()
    if user is None or os.access(in_tree if in_tree.is_dir() else PACKAGE, os.W_OK):
        return in_tree / _STAMP
    return user / _STAMP


def _own_subfolders(root: Path) -> list[Path]:
    """Where numba keeps this installation's cache files under a cache root (``NUMBA_CACHE_DIR``,
    the per-user cache): a folder per source folder, named after it and the SHA-1 of its
    absolute path (``kinodyn_<sha1>``, ``controllers_<sha1>``, ``plants_<sha1>``), as numba's
    ``get_suitable_cache_subpath`` names them. Another checkout's folders are not ours."""
    sources = sorted({os.path.dirname(PACKAGE / name) for name in COMPILED_MODULES})
    return [root / f"{os.path.basename(d)}_{hashlib.sha1(d.encode()).hexdigest()}" for d in sources]


def _cache_files(pattern: str) -> list[Path]:
    """kinodyn's cache files matching ``pattern`` (a glob of file names)."""
    found: list[Path] = []
    for folder in _cache_folders():
        for root in [folder] if folder == PACKAGE else _own_subfolders(folder):
            found += root.rglob(pattern)
    return found


def sources_digest(package: Path | None = None) -> str:
    """SHA-256 of the sources of :data:`COMPILED_MODULES` (in ``package``, kinodyn's own by
    default)."""
    package = PACKAGE if package is None else package
    digest = hashlib.sha256()
    for name in COMPILED_MODULES:
        path = package / name
        digest.update(name.encode() + b"\0")
        digest.update(path.read_bytes() if path.is_file() else b"(missing)")
    return digest.hexdigest()


@functools.lru_cache(maxsize=1)
def refresh() -> bool:
    """Drop kinodyn's cached compiled functions if their sources changed since the cache was
    written (see the module docstring); once per process. Returns whether it dropped any."""
    digest = sources_digest()
    stamp = _stamp_path()
    try:
        if stamp.read_text() == digest:
            return False
    except OSError:
        pass
    dropped = False
    for path in _cache_files("*.nb[ic]"):
        if path.name.split(".")[0] + ".py" in {Path(m).name for m in COMPILED_MODULES}:
            try:
                path.unlink()
                dropped = True
            except OSError:  # another process's, or read-only: numba then recompiles anyway
                pass
    try:
        stamp.parent.mkdir(parents=True, exist_ok=True)
        tmp = stamp.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(digest)
        tmp.replace(stamp)
    except OSError:  # a read-only install: nothing was cached there either
        pass
    return dropped


def is_cached(module_file: str, function: str) -> bool:
    """Whether numba's cache holds ``function`` of the module at ``module_file`` (after
    :func:`refresh`)."""
    refresh()
    return bool(_cache_files(f"{Path(module_file).stem}.{function}-*.nbi"))

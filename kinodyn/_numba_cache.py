"""numba's on-disk cache of kinodyn's compiled code, kept honest through numba's own extension
point, a *cache locator*.

numba checks a cached function against its own source file only (numba issue 1833): a kernel
that inlines a function of another module — the compiled loop inlines the arm's chain, the
laws and the torque path; the IK kernels the chain and the damped pseudo-inverse — would keep
running the old code of that module after it changed. numba chooses where a function's cache
lives and how fresh it is with a locator (``numba.core.caching``: its ``CacheImpl`` tries each
of its ``_locator_classes`` in turn; ``NUMBA_CACHE_LOCATOR_CLASSES`` names them from the
environment). :class:`_LibraryLocator` goes first: for a function of kinodyn's library (every
layer below :mod:`kinodyn.study`, which holds no compiled code) or one declared through
:func:`jit` by a user's module, it keeps the place numba would have chosen and adds to the
freshness stamp a digest of the library's sources (:data:`LIBRARY_DIGEST`). When any of them
changes, numba finds every kinodyn cache entry stale and recompiles it on first use, writing
over the stale files itself: kinodyn never deletes a cache file.

This is the one module that reaches into numba's caching; should a numba release move it,
:data:`FRESHNESS` says so and :func:`jit` stops caching on disk (correct, but every
process compiles again) — tested by pretending the locator list is gone.
"""

from __future__ import annotations

import hashlib
import os
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numba as nb

#: The package folder, unresolved (numba names its cache folders after the path it was given).
PACKAGE = Path(os.path.abspath(__file__)).parent
#: The part of the package that may hold compiled code: everything but the application layer.
LIBRARY_EXCLUDES = ("study",)


def library_sources(package: Path = PACKAGE) -> list[Path]:
    """The library's source files, in a fixed order (every ``*.py`` outside ``study/``)."""
    return sorted(
        p
        for p in package.rglob("*.py")
        if p.relative_to(package).parts[0] not in LIBRARY_EXCLUDES and "__pycache__" not in p.parts
    )


def library_digest(package: Path = PACKAGE) -> str:
    """SHA-256 of the library's sources (names and contents)."""
    digest = hashlib.sha256()
    for path in library_sources(package):
        digest.update(path.relative_to(package).as_posix().encode() + b"\0")
        digest.update(path.read_bytes())
    return digest.hexdigest()


# The laws read Pinocchio's arrays as Pinocchio gives them (column-major J and M, and slices of
# them): numba then makes the same BLAS calls as numpy would, which keeps the default loop's
# numbers, and says once per compilation that contiguous arrays would be faster. Not news here.
warnings.filterwarnings("ignore", message=r"('@'|np\.dot\(\)) is faster on contiguous arrays")

#: The digest of this installation's library sources, taken once per process.
LIBRARY_DIGEST = library_digest()

#: Functions of a user's module declared through :func:`jit` (their code may call
#: kinodyn's kernels, so kinodyn's sources count for their freshness too).
_FOLLOWERS: set[Any] = set()
#: Functions whose compiled code holds code of other files (a loop built around a user's law):
#: function -> a digest of those files, added to its freshness stamp (:func:`jit`'s ``also``).
_ALSO: dict[Any, str] = {}


def _caching() -> Any:
    """numba's caching module and its ``CacheImpl`` (its name in numba 0.58–0.60 was
    ``_CacheImpl``), or ``None`` when this numba has no locator list to extend."""
    try:
        from numba.core import caching
    except ImportError:
        return None
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    if impl is None or not isinstance(getattr(impl, "_locator_classes", None), list):
        return None
    base = getattr(caching, "_CacheLocator", None)
    return (caching, impl, base) if base is not None else None


def _in_library(py_file: str) -> bool:
    try:
        rel = Path(os.path.abspath(py_file)).relative_to(PACKAGE)
    except ValueError:
        return False
    return rel.parts[0] not in LIBRARY_EXCLUDES


def _make_locator(caching: Any, impl: Any, base: Any) -> type:
    class _LibraryLocator(base):  # type: ignore[misc,valid-type]
        """numba's own choice of place, with the library's digest in the freshness stamp."""

        def __init__(self, inner: Any, also: str | None) -> None:
            self._inner = inner
            self._also = also

        def ensure_cache_path(self) -> None:
            self._inner.ensure_cache_path()

        def get_cache_path(self) -> str:
            return str(self._inner.get_cache_path())

        def get_source_stamp(self) -> Any:
            stamp = (LIBRARY_DIGEST, self._inner.get_source_stamp())
            return stamp if self._also is None else (*stamp, self._also)

        def get_disambiguator(self) -> str:
            # (a loop built around a user's law has cache files of its own: its qualname
            # carries the law file's digest, kinodyn.loop.compiled._loop_for)
            return str(self._inner.get_disambiguator())

        @classmethod
        def from_function(cls, py_func: Any, py_file: str) -> Any:
            if not (_in_library(py_file) or py_func in _FOLLOWERS):
                return None
            for other in impl._locator_classes:
                if other is cls:
                    continue
                inner = other.from_function(py_func, py_file)
                if inner is not None:
                    return cls(inner, _ALSO.get(py_func))
            return None

    return _LibraryLocator


def _install() -> str:
    """Put the locator first in numba's list; what freshness kinodyn's cache has."""
    found = _caching()
    if found is None:
        return "none: this numba has no cache locator list; kinodyn's kernels are not cached"
    caching, impl, base = found
    if not any(getattr(c, "__name__", "") == "_LibraryLocator" for c in impl._locator_classes):
        impl._locator_classes.insert(0, _make_locator(caching, impl, base))
    return "library digest"


#: How kinodyn's cached kernels are kept fresh ("library digest", or why they are not cached).
FRESHNESS = _install()


def file_digest(*paths: Any) -> str:
    """SHA-256 of the contents of the files at ``paths`` (for :func:`jit`'s ``also``): a
    copy of a file elsewhere is the same code, so it finds the same cache entry."""
    digest = hashlib.sha256()
    for path in paths:
        data = Path(path).read_bytes()
        digest.update(len(data).to_bytes(8, "little") + data)
    return digest.hexdigest()


def jit(fn: Callable[..., Any] | None = None, *, also: str | None = None, **options: Any) -> Any:
    """``numba.njit`` with kinodyn's cache: on disk, fresh against the library's sources.

    Use it as ``@jit`` (or ``@jit(parallel=True)``) on any kernel, a user's
    included: a kernel of a user's module then counts kinodyn's sources as well as its own file
    for its freshness. ``also`` (a :func:`file_digest`) adds other files that the compiled
    code holds (a loop built around a user's law: that law's file). ``fastmath`` stays off
    (the numbers follow IEEE arithmetic).
    """

    def wrap(f: Callable[..., Any]) -> Any:
        if also is not None:
            _ALSO[f] = also
        if not _in_library(getattr(f, "__code__", None) and f.__code__.co_filename or ""):
            _FOLLOWERS.add(f)
        cache = FRESHNESS == "library digest"
        return nb.njit(cache=cache, fastmath=False, **options)(f)

    return wrap if fn is None else wrap(fn)


def is_cached(dispatcher: Any, matches: Callable[[tuple[Any, ...]], bool] | None = None) -> bool:
    """Whether numba's disk cache holds a current entry for ``dispatcher`` (a compiled
    function), so that calling it will not compile (for the "compiling …" notices); with
    ``matches``, an entry whose argument types (a tuple of numba types) it accepts."""
    cache = getattr(dispatcher, "_cache", None)
    load = getattr(getattr(cache, "_cache_file", None), "_load_index", None)
    if load is None:
        return False
    try:
        index = load()
    except Exception:  # a corrupt or foreign index: numba will compile
        return False
    if matches is None:
        return bool(index)
    return any(matches(tuple(key[0])) for key in index)


def bound(dispatcher: Any, *args: Any) -> Callable[..., Any]:
    """``dispatcher`` (a compiled function) bound to the types of ``args``: its compiled entry
    point for exactly those types (numba's ``overloads[signature].entry_point``), which skips
    the type dispatch of every call (~6 µs for a law's named tuples). Only for callers whose
    later arguments have the same types (a loop's own states); else, or where this numba has
    no such entry point, the dispatcher itself (the fallback, tested)."""
    dispatcher(*args)  # compiled (or loaded) for these types
    return entry_point(dispatcher, *args)


def entry_point(dispatcher: Any, *args: Any) -> Callable[..., Any]:
    """:func:`bound` for a dispatcher already called with ``args``' types (a caller whose
    call has effects, so that it is not made twice): its entry point for them, else the
    dispatcher."""
    try:
        signature = tuple(nb.typeof(a) for a in args)
        entry = dispatcher.overloads[signature].entry_point
    except Exception:  # another numba, or types the dispatcher saw differently
        return dispatcher  # type: ignore[no-any-return]
    return entry if callable(entry) else dispatcher  # type: ignore[no-any-return]

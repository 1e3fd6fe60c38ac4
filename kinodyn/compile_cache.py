"""Whether numba's on-disk cache already holds a compiled function (so callers can announce a
first compilation, which takes seconds of CPU, before it happens)."""

from __future__ import annotations

from pathlib import Path

import numba as nb


def is_cached(module_file: str, function: str) -> bool:
    """Whether numba's cache holds ``function`` of the module at ``module_file`` (in the
    module's ``__pycache__`` or ``NUMBA_CACHE_DIR``)."""
    here = Path(module_file).resolve()
    folders = [here.parent / "__pycache__"]
    cache_dir = getattr(nb.config, "CACHE_DIR", "")  # NUMBA_CACHE_DIR, if set
    if cache_dir:
        folders.append(Path(cache_dir))
    pattern = f"{here.stem}.{function}-*.nbi"
    return any(any(f.rglob(pattern)) for f in folders if f.is_dir())

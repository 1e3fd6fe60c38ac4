"""Run folders that are never half-written.

A run writes into a hidden sibling ``.<name>.partial-<pid>``; :meth:`RunFolder.commit` swaps it
into place, so ``runs/<name>/`` is always either the previous complete folder or the new one.
If the run fails before committing, the partial folder is removed and earlier results survive.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np


class RunFolder:
    """``with RunFolder(runs / "ik") as folder: write into folder.path; folder.commit()``."""

    def __init__(self, final: str | Path) -> None:
        self.final = Path(final)
        self.final.parent.mkdir(parents=True, exist_ok=True)
        self.path = self.final.parent / f".{self.final.name}.partial-{os.getpid()}"
        if self.path.exists():
            shutil.rmtree(self.path)
        self.path.mkdir()
        self.committed = False

    def write_json(self, name: str, data: Any) -> Path:
        path = self.path / name
        path.write_text(json.dumps(data, indent=2, default=_jsonable) + "\n")
        return path

    def commit(self) -> Path:
        """Move the finished folder into place (replacing an earlier run of the same name)."""
        old = self.final.parent / f".{self.final.name}.old-{os.getpid()}"
        if self.final.exists():
            os.replace(self.final, old)
        os.replace(self.path, self.final)
        if old.exists():
            shutil.rmtree(old, ignore_errors=True)
        self.committed = True
        return self.final

    def __enter__(self) -> RunFolder:
        return self

    def __exit__(self, *exc: object) -> None:
        if not self.committed:
            shutil.rmtree(self.path, ignore_errors=True)


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def versions() -> dict[str, str]:
    """Versions of Python, the platform and the packages a result depends on."""
    out = {"python": platform.python_version(), "platform": platform.platform()}
    for dist in (
        "kinodyn",
        "pin",
        "pybullet",
        "numpy",
        "numba",
        "example-robot-data",
        "matplotlib",
    ):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return out

"""Goal positions from files: CSV (x, y, z rows, optional header, # comments) or JSON."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .errors import InvalidInputError


def load_goals(path: Path) -> list[list[float]]:
    """Goal positions [m] from CSV (x,y,z rows; a header line is allowed) or JSON.

    Raises:
        InvalidInputError: unreadable file, wrong columns, or non-finite values.
    """
    try:
        text = path.read_text()
    except OSError as exc:
        raise InvalidInputError(
            f"cannot read goals file {str(path)!r}: {exc.strerror or exc}"
        ) from None
    rows: list[list[float]]
    try:
        if path.suffix.lower() == ".json":
            rows = json.loads(text)
            if isinstance(rows, dict):
                rows = rows.get("goals", rows.get("positions"))  # type: ignore[assignment]
        else:
            rows = []
            seen_line = False
            for n, line in enumerate(text.splitlines(), 1):
                line = line.split("#", 1)[0].strip()
                if not line:
                    continue
                first, seen_line = not seen_line, True
                try:
                    rows.append([float(c) for c in line.split(",")])
                except ValueError:
                    if first:
                        continue  # a header line such as "x,y,z"
                    raise InvalidInputError(
                        f"{path}:{n}: expected numbers x,y,z, received {line!r}"
                    ) from None
        arr = np.array(rows, dtype=float)
    except (ValueError, TypeError, json.JSONDecodeError) as exc:
        raise InvalidInputError(f"{path}: expected rows of x, y, z in metres: {exc}") from None
    if arr.ndim != 2 or arr.shape[1] != 3 or len(arr) == 0:
        raise InvalidInputError(f"{path}: expected N rows of x, y, z, received shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{path}: every goal coordinate must be finite")
    return arr.tolist()

"""Goal positions from files: CSV (x, y, z rows, optional header, # comments) or JSON.

CSV: one goal per line, ``x,y,z`` in metres, world frame. The first line may be a header of
names (``x,y,z``); any other line that does not parse is an error naming the line, never
skipped. JSON: a list of ``[x, y, z]`` or ``{"goals": [...]}``. A byte-order mark is allowed.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from ._validation import read_text_file
from .errors import InvalidInputError

#: Most goals a file may hold (each is an IK solve and a trajectory segment).
MAX_GOALS = 10_000
_HEADER_CELL = re.compile(r"[A-Za-z_][A-Za-z0-9_ \[\]()./-]*")


def _is_header(cells: list[str]) -> bool:
    """A header is a line of names (``x, y, z [m]``): every cell a word, none a number."""
    return all(_HEADER_CELL.fullmatch(c.strip()) and not _number(c) for c in cells)


def _number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def load_goals(path: Path) -> list[list[float]]:
    """Goal positions [m] from CSV (x,y,z rows; a header line is allowed) or JSON.

    Raises:
        InvalidInputError: unreadable or special file, wrong columns, or non-finite values.
    """
    path = Path(path)
    text = read_text_file(path, "goals file")
    rows: list[list[float]]
    try:
        if path.suffix.lower() == ".json":
            rows = json.loads(text)
            if isinstance(rows, dict):
                rows = rows.get("goals", rows.get("positions"))  # type: ignore[assignment]
            if not isinstance(rows, list) or not all(
                isinstance(r, list)
                and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in r)
                for r in rows
            ):
                raise InvalidInputError(
                    f'{path}: expected a JSON list of [x, y, z] numbers (or {{"goals": [...]}})'
                )
        else:
            rows = []
            seen_line = False
            for n, line in enumerate(text.splitlines(), 1):
                line = line.split("#", 1)[0].strip()
                if not line:
                    continue
                first, seen_line = not seen_line, True
                cells = line.split(",")
                if first and _is_header(cells):
                    continue  # a header line such as "x,y,z"
                try:
                    row = [float(c) for c in cells]
                except ValueError:
                    raise InvalidInputError(
                        f"{path}:{n}: expected numbers x,y,z, received {line[:80]!r}"
                    ) from None
                if len(row) != 3:
                    raise InvalidInputError(
                        f"{path}:{n}: expected 3 numbers x,y,z, received {len(row)}"
                    )
                rows.append(row)
        if len(rows) > MAX_GOALS:
            raise InvalidInputError(f"{path}: {len(rows)} goals; at most {MAX_GOALS} are allowed")
        arr = np.array(rows, dtype=float)
    except (ValueError, TypeError, RecursionError) as exc:
        if isinstance(exc, InvalidInputError):
            raise
        raise InvalidInputError(
            f"{path}: expected rows of x, y, z in metres: {str(exc)[:120]}"
        ) from None
    if arr.ndim != 2 or arr.shape[1] != 3 or len(arr) == 0:
        raise InvalidInputError(f"{path}: expected N rows of x, y, z, received shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{path}: every goal coordinate must be finite")
    return arr.tolist()

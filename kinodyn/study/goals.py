"""Goals from files: CSV (rows, optional header, # comments) or JSON; positions or full poses.

CSV: one goal per line, world frame: ``x,y,z`` [m] (a position goal) or
``x,y,z,qx,qy,qz,qw`` (a pose goal: the position and the hand orientation R_WE as a unit
quaternion in **xyzw** order, Pinocchio's, Eigen's and ROS's; normalised on reading, refused
when its norm is off by more than 1e-3). Every row of a file has the same width. The first
line may be a header of names (``x,y,z`` or ``x,y,z,qx,qy,qz,qw``); any other line that does
not parse is an error naming the line, never skipped. JSON: a list of rows (3 or 7 numbers)
or ``{"goals": [...]}``. A byte-order mark is allowed.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from .._validation import read_text_file
from ..errors import InvalidInputError
from ..model.rotations import normalize_quaternion, quaternion_to_matrix

#: Most goals a file may hold (each is an IK solve and a trajectory segment).
MAX_GOALS = 10_000
#: Numbers per goal: a position, or a position and an xyzw quaternion.
POSITION_WIDTH, POSE_WIDTH = 3, 7  # numbers per goal row
GOAL_WIDTHS = (POSITION_WIDTH, POSE_WIDTH)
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
    """Goals from CSV or JSON: rows of x, y, z [m], or x, y, z, qx, qy, qz, qw (see above).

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
                    f"{path}: expected a JSON list of [x, y, z] (or [x, y, z, qx, qy, qz, qw]) "
                    'numbers (or {"goals": [...]})'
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
                        f"{path}:{n}: expected numbers x,y,z (or x,y,z,qx,qy,qz,qw), "
                        f"received {line[:80]!r}"
                    ) from None
                if not rows and len(row) not in GOAL_WIDTHS:
                    raise InvalidInputError(
                        f"{path}:{n}: expected 3 numbers x,y,z or 7 x,y,z,qx,qy,qz,qw, "
                        f"received {len(row)}"
                    )
                if rows and len(row) != len(rows[0]):
                    raise InvalidInputError(
                        f"{path}:{n}: expected {len(rows[0])} numbers like the file's first "
                        f"goal, received {len(row)}"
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
    if arr.ndim != 2 or arr.shape[1] not in GOAL_WIDTHS or len(arr) == 0:
        raise InvalidInputError(
            f"{path}: expected N rows of x, y, z (or x, y, z, qx, qy, qz, qw), received shape "
            f"{arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{path}: every goal coordinate must be finite")
    if are_pose_goals(arr):
        arr[:, 3:] = normalize_quaternion(arr[:, 3:], f"{path}: goal orientation")
    return arr.tolist()


def are_pose_goals(goals: np.ndarray | list[list[float]]) -> bool:
    """Whether goal rows (as :func:`load_goals` returns them) are full poses (x, y, z, qx, qy,
    qz, qw) rather than positions (x, y, z)."""
    return int(np.asarray(goals).shape[-1]) == POSE_WIDTH


def split_goals(goals: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """(p_WE goals [m] (k, 3), R_WE goals (k, 3, 3) or ``None`` for position goals) from rows
    of 3 or 7 numbers as :func:`load_goals` returns them."""
    goals = np.asarray(goals, dtype=np.float64)
    if goals.ndim != 2 or goals.shape[1] not in GOAL_WIDTHS:
        raise InvalidInputError(f"goals: expected (k, 3) or (k, 7) rows, received {goals.shape}")
    if not are_pose_goals(goals):
        return goals, None
    q = normalize_quaternion(goals[:, 3:], "goal orientation")
    return np.ascontiguousarray(goals[:, :3]), quaternion_to_matrix(q)

"""Validators for user input at the public boundary (``check_<thing>`` in pytransform3d style).

Each returns a float64 *copy* of what it accepted, so the caller never aliases user memory, and
raises :class:`~kinodyn.errors.InvalidInputError` quoting what it received.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .errors import InvalidInputError


def _describe(value: Any) -> str:
    if isinstance(value, np.ndarray):
        return f"array of shape {value.shape} and dtype {value.dtype}"
    return f"{type(value).__name__} {value!r}"[:120]


def check_array(name: str, value: Any, shape: tuple[int | None, ...]) -> np.ndarray:
    """Return ``value`` as a finite float64 array of ``shape`` (``None`` = any length).

    Raises:
        InvalidInputError: wrong shape, not numeric, or containing NaN / inf.
    """
    bad = InvalidInputError(
        f"{name}: expected a numeric array of shape {_shape_str(shape)}, "
        f"received {_describe(value)}"
    )
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):  # ragged nested lists
        raise bad from None
    if raw.dtype.kind not in "fiu":  # no strings, bools, complex numbers or objects
        raise bad
    arr = np.array(raw, dtype=np.float64)
    if arr.ndim != len(shape) or any(
        want is not None and got != want for got, want in zip(arr.shape, shape)
    ):
        raise InvalidInputError(
            f"{name}: expected shape {_shape_str(shape)}, received shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0].tolist()
        raise InvalidInputError(
            f"{name}: every entry must be finite, received {arr.reshape(-1)[_flat(arr, bad)]} "
            f"at index {tuple(bad)}"
        )
    return arr


def is_finite_vector(value: Any, n: int) -> bool:
    """Whether ``value`` is already what :func:`check_array` would make of it for shape
    ``(n,)``: a float64 ndarray of that shape with finite entries. The per-tick shortcut of the
    plants (a few µs less than the full check); a ``False`` still goes through the full check,
    which also accepts what only overflows when summed."""
    return (
        type(value) is np.ndarray
        and value.shape == (n,)
        and value.dtype == np.float64
        and math.isfinite(np.add.reduce(value))  # ndarray.sum without its Python wrapper
    )


def _flat(arr: np.ndarray, index: list[int]) -> int:
    return int(np.ravel_multi_index(tuple(index), arr.shape)) if index else 0


def _shape_str(shape: tuple[int | None, ...]) -> str:
    inner = ", ".join("N" if s is None else str(s) for s in shape)
    return f"({inner},)" if len(shape) == 1 else f"({inner})"


def check_scalar(
    name: str,
    value: Any,
    *,
    low: float | None = None,
    high: float | None = None,
    low_inclusive: bool = True,
    high_inclusive: bool = True,
    unit: str = "",
) -> float:
    """Return ``value`` as a finite float inside the given bounds.

    Raises:
        InvalidInputError: not a real number, not finite, or out of bounds.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise InvalidInputError(f"{name}: expected a real number, received {_describe(value)}")
    x = float(value)
    suffix = f" {unit}" if unit else ""
    if not np.isfinite(x):
        raise InvalidInputError(f"{name}: expected a finite number, received {x}")
    if low is not None and (x < low or (x == low and not low_inclusive)):
        op = ">=" if low_inclusive else ">"
        raise InvalidInputError(f"{name}: expected {op} {low}{suffix}, received {x}{suffix}")
    if high is not None and (x > high or (x == high and not high_inclusive)):
        op = "<=" if high_inclusive else "<"
        raise InvalidInputError(f"{name}: expected {op} {high}{suffix}, received {x}{suffix}")
    return x


def check_positive_int(name: str, value: Any, *, minimum: int = 1) -> int:
    """Return ``value`` as an int >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InvalidInputError(f"{name}: expected an integer, received {_describe(value)}")
    if value < minimum:
        raise InvalidInputError(f"{name}: expected an integer >= {minimum}, received {value}")
    return int(value)


def check_joint_gain(name: str, value: Any, *, unit: str) -> np.ndarray:
    """A joint gain as declared: one number for every joint, or one per joint; finite, >= 0.

    Raises:
        InvalidInputError: not a number or a flat list of numbers, non-finite, or negative.
    """
    arr = check_array(name, value, (None,) if np.ndim(value) else ())
    if np.any(arr < 0):
        raise InvalidInputError(f"{name}: expected >= 0 {unit}, received {arr.tolist()}")
    return arr


def joint_gain(name: str, value: Any, n: int) -> np.ndarray:
    """A joint gain for an ``n``-joint arm, (n,): a scalar spread over the joints, a list checked
    against them.

    Raises:
        InvalidInputError: a list whose length is not ``n``.
    """
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 1 and len(arr) != n:
        raise InvalidInputError(
            f"{name}: expected one gain or {n} gains (one per joint of the "
            f"{n}-joint arm), received {len(arr)}"
        )
    return np.full(n, float(arr)) if arr.ndim == 0 else arr.copy()


def check_gain(name: str, value: Any, size: int, *, unit: str = "") -> np.ndarray:
    """Return a gain as a (size, size) symmetric positive semi-definite matrix.

    Accepts a scalar (times identity), a vector of ``size`` diagonal entries, or a full matrix.

    Raises:
        InvalidInputError: wrong shape, non-finite, asymmetric or with a negative eigenvalue.
    """
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):
        raw = np.asarray(None)
    if raw.dtype.kind not in "fiu":
        raise InvalidInputError(
            f"{name}: expected a number, vector or matrix, received {_describe(value)}"
        )
    arr = np.array(raw, dtype=np.float64)
    if arr.ndim == 0:
        arr = np.full(size, float(arr))
    if arr.ndim == 1:
        arr = check_array(name, arr, (size,))
        mat = np.diag(arr)
    else:
        mat = check_array(name, arr, (size, size))
    if not np.allclose(mat, mat.T, atol=1e-12, rtol=0.0):
        raise InvalidInputError(f"{name}: a gain matrix must be symmetric, received\n{mat}")
    eig_min = float(np.linalg.eigvalsh(mat).min())
    if eig_min < -1e-12:
        suffix = f" [{unit}]" if unit else ""
        raise InvalidInputError(
            f"{name}{suffix}: must be positive semi-definite, smallest eigenvalue is {eig_min:.6g}"
        )
    return mat


#: Largest config or goal file read [bytes]: far above any real one, far below a mistake.
MAX_INPUT_FILE_BYTES = 16 * 1024 * 1024


def read_text_file(path: Any, what: str, *, limit: int = MAX_INPUT_FILE_BYTES) -> str:
    """The text of a small, regular, UTF-8 file (a byte-order mark is allowed).

    Devices, FIFOs and folders are refused without being opened (reading them could block
    forever), and so is a file larger than ``limit`` bytes.

    Raises:
        InvalidInputError: missing, not a regular file, too large, unreadable or not UTF-8.
    """
    import os
    import stat
    from pathlib import Path

    path = Path(path)
    try:
        info = os.stat(path)
    except OSError as exc:
        raise InvalidInputError(
            f"cannot read {what} {str(path)!r}: {exc.strerror or exc}"
        ) from None
    if not stat.S_ISREG(info.st_mode):
        raise InvalidInputError(f"{what} {str(path)!r} is not a regular file")
    if info.st_size > limit:
        raise InvalidInputError(
            f"{what} {str(path)!r} is {info.st_size} bytes; the limit is {limit} bytes"
        )
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InvalidInputError(
            f"cannot read {what} {str(path)!r}: {exc.strerror or exc}"
        ) from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InvalidInputError(
            f"{what} {str(path)!r} is not UTF-8 text (byte {exc.start}: {data[exc.start : exc.start + 1]!r})"
        ) from None

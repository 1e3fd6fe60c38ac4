"""Validators for user input at the public boundary (``check_<thing>`` in pytransform3d style).

Each returns a float64 *copy* of what it accepted, so the caller never aliases user memory, and
raises :class:`~kinodyn.errors.InvalidInputError` quoting what it received.
"""

from __future__ import annotations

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
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidInputError(
            f"{name}: expected a numeric array of shape {_shape_str(shape)}, "
            f"received {_describe(value)}"
        ) from None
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


def check_gain(name: str, value: Any, size: int, *, unit: str = "") -> np.ndarray:
    """Return a gain as a (size, size) symmetric positive semi-definite matrix.

    Accepts a scalar (times identity), a vector of ``size`` diagonal entries, or a full matrix.

    Raises:
        InvalidInputError: wrong shape, non-finite, asymmetric or with a negative eigenvalue.
    """
    arr = np.array(value, dtype=np.float64) if not isinstance(value, str) else None
    if arr is None:
        raise InvalidInputError(f"{name}: expected a number, vector or matrix, received {value!r}")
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

"""Strict JSON (RFC 8259) for every file kinodyn writes: numpy values as plain ones, every
non-finite number as ``null`` (a run that stopped early may not have produced it)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np


def finite_or_none(value: Any) -> Any:
    """``value`` with every non-finite float (NaN, ±inf) replaced by ``None``, recursively."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite_or_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_or_none(v) for v in value]
    return value


def dumps_json(data: Any) -> str:
    """Strict JSON (RFC 8259): arrays and numpy scalars as plain values, NaN and ±inf as
    ``null`` (a run that stopped early may not have produced a number)."""
    plain = json.loads(json.dumps(data, default=_jsonable))  # numpy -> plain, NaN kept
    return json.dumps(finite_or_none(plain), indent=2, allow_nan=False)


#: What a JSON text inside an HTML ``<script>`` must not contain as itself: ``<`` and ``>``
#: (``</script>``, ``<!--``), ``&`` and the two line separators JavaScript once read as line
#: ends; each becomes the JSON escape of the same character, so the value parsed is unchanged.
_SCRIPT_UNSAFE = {"<": "\\u003c", ">": "\\u003e", "&": "\\u0026", "\u2028": "\\u2028",
                  "\u2029": "\\u2029"}  # fmt: skip


def script_json(data: Any) -> str:
    """``data`` as strict JSON that is safe to place inside an HTML ``<script>`` element: no
    text in it (a run's name, a label) can end the script or open markup."""
    text = json.dumps(finite_or_none(json.loads(json.dumps(data, default=_jsonable))),
                      allow_nan=False)  # fmt: skip
    for char, escaped in _SCRIPT_UNSAFE.items():
        text = text.replace(char, escaped)
    return text


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")

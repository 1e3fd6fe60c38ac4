"""PNG files from RGBA pixel arrays: the one format kinodyn's figures are stored in.

Rows are stored unfiltered and deflated at zlib level 1. For plots (large flat areas, thin
lines) that is both faster than Pillow's encoder at the same level, which also chooses a
filter per row (~2.4× here), and no larger (docs/benchmarks.md).
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def encode_png(rgba: np.ndarray, level: int = 1) -> bytes:
    """The PNG file of an 8-bit image, shape (height, width, 4) RGBA or (height, width, 3) RGB,
    deflated at zlib ``level`` (0-9)."""
    if rgba.dtype != np.uint8 or rgba.ndim != 3 or rgba.shape[2] not in (3, 4):
        raise ValueError(
            f"expected uint8 (h, w, 3 or 4) pixels, received {rgba.dtype} {rgba.shape}"
        )
    h, w, c = rgba.shape
    rows = np.empty((h, w * c + 1), dtype=np.uint8)
    rows[:, 0] = 0  # filter type 0 (none) for every row
    rows[:, 1:] = rgba.reshape(h, w * c)
    header = struct.pack(">IIBBBBB", w, h, 8, 6 if c == 4 else 2, 0, 0, 0)
    return (
        _SIGNATURE
        + _chunk(b"IHDR", header)
        + _chunk(b"IDAT", zlib.compress(rows.tobytes(), level))
        + _chunk(b"IEND", b"")
    )


def write_png(path: str | Path, rgba: np.ndarray, level: int = 1) -> Path:
    """Write :func:`encode_png` of ``rgba`` to ``path``; returns the path."""
    path = Path(path)
    path.write_bytes(encode_png(rgba, level))
    return path

"""PyBullet, imported once and quietly: its extension prints a build banner to the C
streams when it loads (and a client when it connects), which would break a terminal's
progress lines and a test's captured output. Deferred: only the PyBullet plant and its C-API
bridge import this module, so ``import kinodyn`` does not load PyBullet."""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator


def _flush_c_streams() -> None:
    with contextlib.suppress(Exception):
        import ctypes

        ctypes.CDLL(None).fflush(None)


@contextlib.contextmanager
def quiet_c_output() -> Iterator[None]:
    """Silence what C code writes to fds 1 and 2 (PyBullet's start-up banner goes to stderr)."""
    try:
        saved = [os.dup(1), os.dup(2)]
    except OSError:  # no such descriptors
        yield
        return
    try:
        with open(os.devnull, "w") as null:
            _flush_c_streams()  # what was printed before goes where it was going
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(null.fileno(), 1)
            os.dup2(null.fileno(), 2)
            yield
            _flush_c_streams()
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved:
            os.close(fd)


with quiet_c_output():
    import pybullet
    from pybullet_utils import bullet_client

__all__ = ["bullet_client", "pybullet", "quiet_c_output"]

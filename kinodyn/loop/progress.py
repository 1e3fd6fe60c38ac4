"""A small progress bar for long runs: on stderr, only when it is a terminal and not quiet."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    """``with Progress("impedance", total=20000) as bar: bar.update(i)``.

    Draws at most ~10 times a second; silent when ``enabled`` is False or the stream is not a
    terminal (CI logs, pipes), so it never clutters captured output.
    """

    def __init__(
        self, label: str, total: int, *, enabled: bool = True, stream: TextIO | None = None
    ):
        self.label, self.total = label, max(int(total), 1)
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self._start = time.perf_counter()
        self._last = 0.0

    def update(self, done: int) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self._last < 0.1 and done < self.total:
            return
        self._last = now
        frac = min(done / self.total, 1.0)
        width = 28
        bar = "█" * int(frac * width) + "·" * (width - int(frac * width))
        elapsed = now - self._start
        eta = elapsed / frac - elapsed if frac > 0 else 0.0
        self.stream.write(f"\r{self.label:<24} {bar} {frac:6.1%}  {elapsed:5.1f}s  eta {eta:4.1f}s")
        self.stream.flush()

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.enabled:
            self.stream.write("\r" + " " * 80 + "\r")
            self.stream.flush()

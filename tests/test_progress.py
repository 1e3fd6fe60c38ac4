"""The progress bar draws on a terminal only."""

from __future__ import annotations

import io

from kinodyn.loop.progress import Progress


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_draws_on_a_terminal_and_clears():
    out = _Tty()
    with Progress("impedance", 100, stream=out) as bar:
        bar.update(100)
    text = out.getvalue()
    assert "impedance" in text and "100.0%" in text and text.endswith("\r")


def test_progress_is_silent_when_not_a_terminal_or_quiet():
    for stream, enabled in ((io.StringIO(), True), (_Tty(), False)):
        with Progress("x", 10, stream=stream, enabled=enabled) as bar:
            bar.update(10)
        assert stream.getvalue() == ""

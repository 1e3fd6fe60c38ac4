"""Run folders that are never half-written, and never written outside their parent.

A run writes into a hidden sibling ``.<name>.partial-<pid>``; :meth:`RunFolder.commit` swaps it
into place under a lock, so ``runs/<name>/`` is always either the previous complete folder or
the new one, and two processes committing the same name one after the other both succeed (the
later one wins). If the run fails before committing, the partial folder is removed and earlier
results survive; partial folders left by processes that died (SIGKILL, power loss) are removed
the next time a run of that name starts, and a process that died between commit's two moves
has its commit finished then (or the earlier run put back), so the name never stays empty.
"""

from __future__ import annotations

import contextlib
import os
import platform
import re
import shutil
from collections.abc import Iterator
from importlib import metadata
from pathlib import Path
from typing import Any

from .._json import dumps_json
from ..errors import InvalidInputError

#: What a run name may look like: a plain folder name (no separators, not hidden, no "..").
RUN_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._+-]{0,99}")


def check_run_name(name: object, what: str = "name") -> str:
    """Return ``name`` if it is a plain folder name (letters, digits, ``. _ + -``; 1-100 chars,
    not starting with a dot or dash), else raise :class:`~kinodyn.errors.InvalidInputError`."""
    if not isinstance(name, str) or not RUN_NAME.fullmatch(name) or ".." in name:
        raise InvalidInputError(
            f"{what}: expected a plain folder name (letters, digits, '.', '_', '+', '-'; "
            f"starting with a letter or digit; at most 100 characters), received {name!r}"
        )
    return name


def check_output_dir(out: str | Path, *, create: bool = True) -> Path:
    """``out`` as a folder that exists or can be made (made when ``create``), and can be
    written.

    Raises:
        InvalidInputError: ``out`` is a file, or cannot be created or written.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InvalidInputError(f"--out {str(out)!r} is a file, not a folder")
    if not create:
        return out
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InvalidInputError(
            f"cannot create the output folder {str(out)!r}: {exc.strerror or exc}"
        ) from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise InvalidInputError(f"the output folder {str(out)!r} is not writable")
    return out


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, someone else's
        return True
    return True


def remove_stale(parent: Path, name: str) -> list[Path]:
    """Remove ``.<name>.partial-<pid>`` / ``.<name>.old-<pid>`` folders whose process is gone.

    A process that died inside :meth:`RunFolder.commit`, between moving the earlier run aside
    and moving its own into place, left no ``<name>`` at all: its commit is finished (its
    partial folder was complete; that is when commit runs), or, if that is gone, the earlier
    run is moved back. Either way ``<name>`` is never lost to a crash.
    """
    removed: list[Path] = []
    pattern = re.compile(rf"\.{re.escape(name)}\.(partial|old)-(\d+)")
    if not parent.is_dir():
        return removed
    final = parent / name
    stale = sorted(  # each pid's old folder first: it decides what <name> becomes
        (m.group(2), m.group(1) == "partial", path)
        for path in parent.iterdir()
        if (m := pattern.fullmatch(path.name)) and path.is_dir()
    )
    for pid, partial, path in stale:
        if _pid_alive(int(pid)) or not path.exists():
            continue
        if not partial and not final.exists():  # died mid-commit
            with _locked(parent):  # as commit does: two processes may be looking
                done = parent / f".{name}.partial-{pid}"
                if path.exists() and not final.exists():
                    os.replace(done if done.is_dir() else path, final)
            if not path.exists():
                continue  # the earlier run is back in place (or another process put it)
        shutil.rmtree(path, ignore_errors=True)
        removed.append(path)
    return removed


@contextlib.contextmanager
def _locked(folder: Path) -> Iterator[None]:
    """An exclusive advisory lock on the folder itself (POSIX ``flock`` on its descriptor, so
    no lock file is left behind; a no-op where ``fcntl`` does not exist)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover (Windows)
        yield
        return
    fd = os.open(folder, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the lock


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` whole or not at all: into a hidden file beside it, then
    renamed over it, so that a full disk or a kill mid-write leaves the previous complete file
    (and no partial one) where it was.

    Raises:
        OSError: the write failed (the hidden file is removed; ``path`` is untouched).
    """
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with open(tmp, "w", encoding="utf-8") as fh:
            _write_all(fh, text)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def _write_all(fh: Any, text: str) -> None:
    fh.write(text)
    fh.flush()


#: The file a sweep holds locked while it writes into its folder (left in place, empty but
#: for the holder's process id: removing it would let a waiting process lock a dead file).
SWEEP_LOCK = ".sweep.lock"


@contextlib.contextmanager
def sweep_lock(folder: Path) -> Iterator[None]:
    """Hold ``folder``'s sweep lock for the block, or refuse at once when another process
    holds it (two sweeps into one folder would each keep only their own points).

    Raises:
        InvalidInputError: another sweep writes into ``folder`` (its process id named).
    """
    try:
        import fcntl
    except ImportError:  # pragma: no cover (Windows)
        yield
        return
    fd = os.open(folder / SWEEP_LOCK, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
        os.close(fd)
        raise InvalidInputError(
            f"{folder}: another sweep (process {holder}) is writing into this folder; wait "
            "for it to finish (rerunning then resumes it) or give another --out"
        ) from None
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield
    finally:
        os.close(fd)  # releases the lock


class RunFolder:
    """``with RunFolder(runs / "ik") as folder: write into folder.path; folder.commit()``.

    Inside the block a Ctrl-C or SIGTERM is held until the block ends (then raised as usual;
    a second one is raised at once): a run whose data are being written is committed whole,
    never lost to a stop landing between its last write and its commit (red team 33.5). Keep
    only the writes in the block.

    Raises:
        InvalidInputError: the folder name is not a plain name (see :func:`check_run_name`).
    """

    def __init__(self, final: str | Path) -> None:
        self.final = Path(final)
        check_run_name(self.final.name, "run folder name")
        self.final.parent.mkdir(parents=True, exist_ok=True)
        remove_stale(self.final.parent, self.final.name)
        self.path = self.final.parent / f".{self.final.name}.partial-{os.getpid()}"
        if self.path.exists():
            shutil.rmtree(self.path)
        self.path.mkdir()
        self.committed = False

    def write_json(self, name: str, data: Any) -> Path:
        path = self.path / name
        path.write_text(dumps_json(data) + "\n")
        return path

    def commit(self) -> Path:
        """Move the finished folder into place (replacing an earlier run of the same name)."""
        old = self.final.parent / f".{self.final.name}.old-{os.getpid()}"
        with _locked(self.final.parent):
            if self.final.exists():
                os.replace(self.final, old)
            os.replace(self.path, self.final)
        if old.exists():
            shutil.rmtree(old, ignore_errors=True)
        self.committed = True
        return self.final

    def __enter__(self) -> RunFolder:
        self._held = _HeldSignals()
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            if not self.committed:
                shutil.rmtree(self.path, ignore_errors=True)
        finally:
            self._held.release(raising=exc[0] is None)


class _HeldSignals:
    """SIGINT and SIGTERM recorded instead of handled until :meth:`release` (main thread
    only; elsewhere nothing is held); a second signal meanwhile is handled at once."""

    def __init__(self) -> None:
        import signal
        import threading

        self.got: list[int] = []
        self.previous: dict[int, Any] = {}
        if threading.current_thread() is not threading.main_thread():
            return
        for signum in (signal.SIGINT, signal.SIGTERM):
            handler = signal.getsignal(signum)
            if handler in (signal.SIG_IGN, None):
                continue  # ignored (a worker's Ctrl-C) or not set from Python: left alone
            self.previous[signum] = handler
            signal.signal(signum, self._hold)

    def _hold(self, signum: int, frame: Any) -> None:
        if self.got:  # asked twice: stop now
            previous = dict(self.previous)
            self.release(raising=False)
            _handle(previous, signum, frame)
        self.got.append(signum)

    def release(self, *, raising: bool) -> None:
        """Restore the handlers; with ``raising``, handle a signal that came meanwhile."""
        import signal

        previous, self.previous = self.previous, {}
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        if raising and self.got and previous:
            signum, self.got = self.got[0], []
            _handle(previous, signum, None)


def _handle(handlers: dict[int, Any], signum: int, frame: Any) -> None:
    """What ``handlers`` (the handlers before holding) do with ``signum``."""
    import signal

    handler = handlers.get(signum, signal.SIG_DFL)
    if callable(handler):
        handler(signum, frame)
    elif handler == signal.SIG_DFL:
        signal.signal(signum, signal.SIG_DFL)
        signal.raise_signal(signum)


def versions() -> dict[str, str]:
    """Versions of Python, the platform and the packages a result depends on."""
    out = {"python": platform.python_version(), "platform": platform.platform()}
    for dist in (
        "kinodyn",
        "pin",
        "pybullet",
        "mujoco",
        "numpy",
        "numba",
        "example-robot-data",
        "matplotlib",
    ):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return out

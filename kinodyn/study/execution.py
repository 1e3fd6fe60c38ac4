"""Where experiments run: one by one in this process, in local worker processes, or on Ray.

:func:`execute` is the local machinery of ``kinodyn run --jobs N`` and ``kinodyn sweep``:
spawned workers fed from a queue (each imports the stack once), Ctrl-C and SIGTERM starting
nothing new and stopping the running experiments with their partial folders kept.
:func:`execute_ray` runs the same experiments as Ray tasks, on a local Ray started on demand or
an existing cluster; the numbers are the same (same configs, same seeds).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import sys
import time
from collections.abc import Generator, Iterator
from pathlib import Path
from typing import Any

from ..errors import BackendError, KinodynError, OutputError, RunStoppedError


def execute(
    configs: list[Any],
    out: Path,
    opts: Any,
    jobs: int,
    quiet: bool,
    usage: dict[str, float] | None = None,
) -> Generator[tuple[Any, Any, float], None, None]:
    """Run the experiments, one by one or in ``jobs`` local processes; yield (config, metrics or
    the RunStoppedError, seconds) as each finishes. Other errors propagate.

    ``usage``, if given, receives ``"drawing_cpu_s"``: the CPU time [s] of the process that drew
    the runs' figures and pages beside a serial run (from its start, imports included), once
    it has drawn them; nothing when there was none (one run, ``jobs`` > 1, no figures)."""
    from .experiments import KINDS, run_experiment

    if jobs > 1 and len(configs) > 1:
        yield from _execute_parallel(configs, out, opts, jobs, quiet)
        return
    drawer = None
    if opts.figures and len(configs) > 1 and all(KINDS.found_anew(c.kind) for c in configs):
        with contextlib.suppress(OSError):  # no second interpreter: each run draws its own
            drawer = _Drawer(out, quiet)  # (a kind registered by this process: the same)
    run_opts = dataclasses.replace(opts, figures=False) if drawer is not None else opts
    try:
        for cfg in configs:
            t0 = time.perf_counter()
            if not quiet:
                print(f"running {cfg.name} ...", file=sys.stderr, flush=True)
            try:
                outcome: Any = run_experiment(cfg, out, run_opts)
            except RunStoppedError as exc:
                outcome = exc
            if drawer is not None:
                drawer.submit(cfg.name)
            yield cfg, outcome, time.perf_counter() - t0
        if drawer is not None:
            drawer.finish()
            if usage is not None:
                usage["drawing_cpu_s"] = drawer.cpu_s
    finally:
        if drawer is not None:
            drawer.close()


#: What the drawing process runs (``python -c``).
_DRAWING_PROCESS = "from kinodyn.study.execution import _drawing_process; _drawing_process()"


class _Drawer:
    """A second Python process drawing each finished run's figures and pages from its folder
    (:func:`~kinodyn.study.experiments.draw_outputs`) while this process simulates the next run: a
    serial ``kinodyn run`` keeps the second core busy with what its runs show, and a run's
    figures are the same pixels as when the run draws them itself.

    The process is a new interpreter running kinodyn's own code (it never imports the calling
    script, so a script without a ``__main__`` guard is safe), fed one run folder at a time.
    A run folder is written with its data first and gets its figures (swapped in whole) a
    moment later; when the command stops early (Ctrl-C, an error), the runs still waiting for
    their figures are named, with the command that draws them.
    """

    def __init__(self, out: Path, quiet: bool = True) -> None:
        import os
        import subprocess
        import threading

        self.out, self.quiet = out, quiet
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
        self.proc = subprocess.Popen(
            [sys.executable, "-c", _DRAWING_PROCESS],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            env=env,
            text=True,
            bufsize=1,
        )
        self.lock = threading.Condition()
        self.queue: list[str] = []  # waiting, not yet sent
        self.busy: str | None = None  # being drawn
        self.results: dict[str, str | None] = {}  # name -> None (drawn) or what went wrong
        self.told: set[str] = set()  # results already reported by finish()
        self.gone: str | None = None  # why the process ended, once it has
        self.cpu_s = 0.0  # the process's CPU time [s] at its last answer
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def submit(self, name: str) -> None:
        """Draw the figures of run folder ``out/name`` (when it was written)."""
        if (self.out / name / "config.json").is_file():
            with self.lock:
                if self.gone is not None:  # the process has ended: nothing more is drawn
                    self.results[name] = self.gone
                    return
                self.queue.append(name)
                self._send_next()

    def _send_next(self) -> None:  # with the lock held
        if self.busy is None and self.queue and self.proc.poll() is None:
            self.busy = self.queue.pop(0)
            try:
                assert self.proc.stdin is not None
                self.proc.stdin.write(json.dumps(str(self.out / self.busy)) + "\n")
                self.proc.stdin.flush()
            except OSError:  # the process has gone; _read says so
                pass

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            with self.lock:
                if self.busy is not None:
                    answer = json.loads(line)
                    self.results[self.busy] = answer["error"]
                    self.cpu_s = float(answer["cpu_s"])
                    self.busy = None
                self._send_next()
                self.lock.notify_all()
        code = self.proc.wait()
        with self.lock:  # ended: what was not drawn stays undrawn
            self.gone = f"the process drawing the figures ended (exit status {code})"
            for name in [self.busy, *self.queue] if self.busy else self.queue:
                self.results.setdefault(name, self.gone)
            self.busy, self.queue = None, []
            self.lock.notify_all()

    def finish(self) -> None:
        """Wait for every run's figures.

        Raises:
            OutputError: a run's figures could not be drawn (its data are kept).
        """
        with self.lock:
            waiting = [n for n in (self.busy, *self.queue) if n]
            if waiting and not self.quiet:
                print(
                    f"drawing the figures of {', '.join(waiting)} ...", file=sys.stderr, flush=True
                )
            while self.busy is not None or self.queue:
                self.lock.wait(0.5)
        failed = [f"{name}: {error}" for name, error in self.results.items() if error]
        self.told.update(self.results)
        if failed:
            raise OutputError(
                "figures not drawn (the runs' data are stored): "
                + "; ".join(failed)[:600]
                + f"; `kinodyn plot {self.out}/NAME` draws them"
            )

    def close(self, grace: float = 30.0) -> None:
        """Stop: the run being drawn is finished (within ``grace`` seconds), those waiting
        are dropped and named."""
        import subprocess

        with self.lock:
            dropped, self.queue = self.queue, []
            deadline = time.monotonic() + grace
            while self.busy is not None and time.monotonic() < deadline:
                self.lock.wait(0.2)
            if self.busy is not None:
                dropped.append(self.busy)
        with contextlib.suppress(OSError):
            assert self.proc.stdin is not None
            self.proc.stdin.close()  # the process ends when its input does
        try:
            self.proc.wait(5.0)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.reader.join(5.0)
        undrawn = dropped + [n for n, error in self.results.items() if error and n not in self.told]
        if undrawn:
            folders = " ".join(str(self.out / n) for n in undrawn)
            print(
                f"kinodyn: figures not drawn for {', '.join(undrawn)} (their data are stored): "
                f"kinodyn plot {folders}",
                file=sys.stderr,
            )


def _drawing_process() -> None:
    """The drawing process of :class:`_Drawer`: reads run folders (JSON strings, a line
    each) until its input ends and answers each with a line ``{"error": ..., "cpu_s": ...}``:
    ``error`` null (drawn) or what went wrong (errors may not pickle; a kind's own plot failing
    is said and the next run drawn), ``cpu_s`` the process's CPU time so far [s]."""
    import os
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    # the answers keep the original standard output; anything else printed there (by Python
    # or by an engine's C code) goes to standard error instead
    answers = os.fdopen(os.dup(1), "w", buffering=1)
    os.dup2(2, 1)
    from .experiments import draw_outputs
    from .plots import warm_up

    warm_up()
    for line in sys.stdin:
        error: str | None = None
        try:
            draw_outputs(json.loads(line))
        except KinodynError as exc:
            error = str(exc)
        except Exception as exc:
            error = f"{type(exc).__name__}: {exc}"
        answers.write(json.dumps({"error": error, "cpu_s": time.process_time()}) + "\n")
        answers.flush()


#: How long [s] the workers get, after Ctrl-C or SIGTERM, to write their partial folders.
_WORKER_GRACE = 10.0


def _execute_parallel(
    configs: list[Any], out: Path, opts: Any, jobs: int, quiet: bool
) -> Iterator[tuple[Any, Any, float]]:
    """:func:`execute` in ``jobs`` spawned worker processes that take experiments from a queue
    (each worker imports the stack once and runs several experiments).

    On Ctrl-C or SIGTERM no further experiment starts; the running ones are asked to stop
    (they keep their partial folders, as a serial run does) and are killed if they have not
    within ``_WORKER_GRACE`` seconds, what they had half-written removed; then the interruption
    propagates.
    """
    import multiprocessing
    import queue

    quiet_opts = dataclasses.replace(opts, progress=False)  # bars would interleave
    context = multiprocessing.get_context("spawn")  # no fork after PyBullet and numba loaded
    tasks: Any = context.Queue()
    results: Any = context.Queue()
    for item in enumerate(configs):
        tasks.put(item)
    n_workers = min(jobs, len(configs))
    for _ in range(n_workers):
        tasks.put(None)  # one stop sign per worker
    workers = [
        context.Process(target=_worker, args=(tasks, results, out, quiet_opts), daemon=True)
        for _ in range(n_workers)
    ]
    for w in workers:
        w.start()
    done, running = 0, 0
    on_worker: dict[int, int] = {}  # worker pid -> the experiment it is running
    try:
        while done < len(configs):
            try:
                msg = results.get(timeout=0.2)
            except queue.Empty:
                dead = [w for w in workers if not w.is_alive() and w.exitcode not in (0, None)]
                if dead:
                    raise KinodynError(
                        f"a worker process died (exit code {dead[0].exitcode})"
                    ) from None
                continue
            if msg[0] == "started":
                running += 1
                on_worker[msg[2]] = msg[1]
                if not quiet:
                    print(f"running {configs[msg[1]].name} ...", file=sys.stderr, flush=True)
                continue
            _, i, kind, payload, seconds = msg
            done, running = done + 1, running - 1
            on_worker = {pid: j for pid, j in on_worker.items() if j != i}
            if not quiet:
                waiting = len(configs) - done - running
                print(
                    f"[{done}/{len(configs)} done, {running} running, {waiting} waiting]",
                    file=sys.stderr,
                    flush=True,
                )
            _raise_failure(kind, payload)
            if kind == "stopped":
                message, interrupted, folder = payload
                payload = RunStoppedError(message, interrupted=interrupted, folder=folder)
            yield configs[i], payload, seconds
    finally:
        if done == len(configs):  # all finished: the workers are exiting on their stop signs
            for w in workers:
                w.join(5.0)
        for w in workers:  # interrupted (or an error): stop the others cleanly
            if w.is_alive():
                with contextlib.suppress(OSError):
                    w.terminate()  # SIGTERM: the worker stops as on Ctrl-C
        deadline = time.perf_counter() + _WORKER_GRACE
        for w in workers:
            w.join(max(0.0, deadline - time.perf_counter()))
            if w.is_alive():
                w.kill()
                w.join()
                if w.pid in on_worker:  # killed mid-run: clear what it left half-written
                    from .rundir import remove_stale

                    name = configs[on_worker[w.pid]].name
                    removed: list[Path] = []
                    with contextlib.suppress(OSError):  # the interruption goes on regardless
                        removed = remove_stale(out, name)
                    if removed:
                        print(
                            f"{name}: its worker was killed after {_WORKER_GRACE:.0f} s, before "
                            "it had written its partial folder; what it had written is removed",
                            file=sys.stderr,
                            flush=True,
                        )


def _worker(tasks: Any, results: Any, out: Path, opts: Any) -> None:
    """A worker process: run experiments from ``tasks`` until a stop sign or SIGTERM; outcomes
    go back as data (errors may not pickle)."""
    import multiprocessing
    import signal

    from .experiments import run_experiment

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the parent, which tells us
    terminate_as_interrupt()
    parent = multiprocessing.parent_process()
    try:
        while True:
            try:
                item = tasks.get()
            except (EOFError, OSError):  # the parent stopped and closed the queue: nothing left
                return
            if item is None:
                return
            if parent is not None and not parent.is_alive():  # killed (SIGKILL): its queue
                return  # still holds the tasks it put; nobody would read their outcomes
            i, cfg = item
            results.put(("started", i, os.getpid()))
            t0 = time.perf_counter()
            try:
                outcome: tuple[str, Any] = ("ok", run_experiment(cfg, out, opts))
            except RunStoppedError as exc:
                outcome = ("stopped", (str(exc), exc.interrupted, exc.folder))
            except KinodynError as exc:
                outcome = ("error", str(exc))
            except OSError as exc:  # a full disk, a folder gone read-only: said as in a serial run
                outcome = ("oserror", (exc.errno, exc.strerror or str(exc), exc.filename))
            except KeyboardInterrupt:  # stopped before the run loop: nothing was written
                results.put(("done", i, "error", f"{cfg.name} interrupted",
                             time.perf_counter() - t0))  # fmt: skip
                return  # and take nothing new (this was what let queued points run on)
            results.put(("done", i, *outcome, time.perf_counter() - t0))
            if (outcome[0] == "stopped" and outcome[1][1]) or _TERMINATED:  # take nothing new
                return
    except KeyboardInterrupt:  # SIGTERM while waiting for a task
        return
    finally:  # exiting: a late SIGTERM from the parent has nothing left to stop
        signal.signal(signal.SIGTERM, signal.SIG_IGN)


_TERMINATED = False  # set when SIGTERM arrived: exit 143 instead of 130


def terminated() -> bool:
    """Whether SIGTERM stopped this process (the command line then exits with 143, not 130)."""
    return _TERMINATED


class Terminated(KeyboardInterrupt):
    """SIGTERM (``timeout``, CI cancellation, container stops), handled like Ctrl-C."""


def terminate_as_interrupt() -> None:
    """Make SIGTERM raise :class:`Terminated` in the main thread, so it stops a run as Ctrl-C
    does: the partial folder is kept and the exit status says so."""
    import signal

    def handler(signum: int, frame: Any) -> None:
        global _TERMINATED
        _TERMINATED = True
        raise Terminated()

    with contextlib.suppress(ValueError):  # not the main thread: leave the default
        signal.signal(signal.SIGTERM, handler)


def _run_one(cfg: Any, out: str, opts: Any) -> tuple[str, Any, float]:
    """One experiment as data (errors may not pickle): ("ok", metrics) / ("stopped", (message,
    interrupted, folder)) / ("error", message), and its seconds."""
    from .experiments import run_experiment

    t0 = time.perf_counter()
    try:
        outcome: tuple[str, Any] = ("ok", run_experiment(cfg, Path(out), opts))
    except RunStoppedError as exc:
        outcome = ("stopped", (str(exc), exc.interrupted, exc.folder))
    except KinodynError as exc:
        outcome = ("error", str(exc))
    except OSError as exc:
        outcome = ("oserror", (exc.errno, exc.strerror or str(exc), exc.filename))
    return (*outcome, time.perf_counter() - t0)


def _raise_failure(kind: str, payload: Any) -> None:
    """Raise what a worker's outcome says went wrong (bad input, or the disk), if anything:
    the same exceptions, and so the same one line and exit status, as a serial run's."""
    if kind == "error":
        raise KinodynError(payload)
    if kind == "oserror":
        code, message, filename = payload
        raise OSError(code, message, filename)


def execute_ray(
    configs: list[Any], out: Path, opts: Any, *, cpus: int = 2, address: str | None = None,
    quiet: bool = True,
) -> Iterator[tuple[Any, Any, float]]:  # fmt: skip
    """:func:`execute` on Ray: one task per experiment (1 CPU each), yielded as they finish.

    Args:
        cpus: CPUs of the local Ray started here when ``address`` is None.
        address: an existing cluster (``"ray://host:10001"`` or ``"auto"``); its workers write
            the run folders under ``out``, which must then be a path every node sees.

    A Ray started here is shut down at the end; on Ctrl-C the pending tasks are cancelled.

    Raises:
        BackendError: Ray is not installed or does not start.
    """
    try:
        import ray
    except ImportError:
        raise BackendError(
            "the Ray backend needs Ray: pip install 'ray>=2.9' (or pip install -e '.[dev]')"
        ) from None
    import os

    started_here = not ray.is_initialized()
    if started_here:
        try:
            kwargs: dict[str, Any] = dict(
                include_dashboard=False, log_to_driver=not quiet, configure_logging=False
            )
            if address is None:
                kwargs["num_cpus"] = cpus
                # workers import kinodyn from the same environment and folder as this process
                kwargs["runtime_env"] = {"env_vars": {"PYTHONPATH": os.pathsep.join(sys.path)}}
            ray.init(address=address, **kwargs)
        except Exception as exc:  # Ray raises many kinds; say it in one line
            raise BackendError(f"Ray did not start: {str(exc)[:200]}") from None
        import atexit
        import signal

        # Ray's exit handlers stop its processes, and a SIGTERM can reach this one then: at
        # exit there is nothing left to interrupt (atexit runs this before Ray's handlers)
        atexit.register(signal.signal, signal.SIGTERM, signal.SIG_IGN)
        # ray.init puts its own SIGTERM handler in place (it exits at once): a SIGTERM stops a
        # Ray sweep as Ctrl-C does, its table written from what is on disk (red team 33.5)
        terminate_as_interrupt()
    quiet_opts = dataclasses.replace(opts, progress=False)
    task = ray.remote(num_cpus=1, max_retries=0)(_run_one)
    refs = {task.remote(cfg, str(out), quiet_opts): cfg for cfg in configs}
    pending = list(refs)
    try:
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            try:
                kind, payload, seconds = ray.get(ready[0])
            except Exception as exc:  # the task's process died
                raise KinodynError(f"a Ray task failed: {str(exc)[:200]}") from None
            _raise_failure(kind, payload)
            if kind == "stopped":
                message, interrupted, folder = payload
                payload = RunStoppedError(message, interrupted=interrupted, folder=folder)
            yield refs[ready[0]], payload, seconds
    finally:
        for ref in pending:
            with contextlib.suppress(Exception):
                ray.cancel(ref)
        if started_here:
            import signal

            # while Ray stops its processes a SIGTERM can come back to this one (its own
            # handler, or one the stopping raylet sends; seen as exit -15 under a process
            # group's SIGTERM): we are stopping already
            previous = signal.signal(signal.SIGTERM, signal.SIG_IGN)
            try:
                ray.shutdown()
            finally:
                signal.signal(signal.SIGTERM, previous)

"""Run folders, unit by unit: names that are never paths, folders never half-written, a crash
that loses no run, and strict JSON (fast; the whole-command behaviour is in test_reliability)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from kinodyn._json import dumps_json, finite_or_none
from kinodyn.errors import InvalidInputError
from kinodyn.study import rundir
from kinodyn.study.rundir import (
    RunFolder,
    check_output_dir,
    check_run_name,
    remove_stale,
)


def _dead_pid() -> int:
    """The pid of a process that has exited (pids are not reused this quickly)."""
    out = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                         capture_output=True, text=True, check=True)  # fmt: skip
    return int(out.stdout)


@pytest.fixture
def live_pid():
    """The pid of a process of ours that is alive for the test (and dies of any signal)."""
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    yield child
    child.kill()
    child.wait()


def _tree(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): p.read_text() for p in sorted(folder.rglob("*")) if p.is_file()
    }


@pytest.mark.parametrize("name", ["ik", "A1", "pose-osc", "kp_4.0+x", "9", "a" * 100])
def test_plain_names_are_accepted_as_they_are(name):
    assert check_run_name(name) == name


@pytest.mark.parametrize(
    "name",
    ["", ".hidden", "-x", "_x", "+x", "a/b", "a\\b", "..", "a..b", "a b", "é", "a" * 101,
     "ik\n", None, 3, Path("ik")],
)  # fmt: skip
def test_anything_else_is_refused_naming_what_and_the_value(name):
    with pytest.raises(InvalidInputError) as err:
        check_run_name(name, "experiment name")
    text = str(err.value)
    assert text.startswith("experiment name: expected a plain folder name")
    assert "at most 100 characters" in text and text.endswith(f"received {name!r}")
    with pytest.raises(InvalidInputError, match=r"^name: expected a plain folder name"):
        check_run_name(name)


def test_an_output_folder_is_made_checked_or_refused(tmp_path, monkeypatch):
    deep = tmp_path / "a" / "b" / "runs"
    assert check_output_dir(deep, create=False) == deep and not deep.exists()
    assert check_output_dir(str(deep)) == deep and deep.is_dir()  # made, parents too
    assert check_output_dir(deep) == deep  # exists already: fine
    file = tmp_path / "file"
    file.write_text("not a folder")
    with pytest.raises(InvalidInputError) as err:
        check_output_dir(file, create=False)
    assert str(err.value) == f"--out {str(file)!r} is a file, not a folder"
    with pytest.raises(InvalidInputError) as err:
        check_output_dir(file / "runs")
    assert (
        str(err.value) == f"cannot create the output folder {str(file / 'runs')!r}: Not a directory"
    )
    monkeypatch.setattr(rundir.os, "access", lambda path, mode: mode != os.W_OK | os.X_OK)
    with pytest.raises(InvalidInputError) as err:
        check_output_dir(deep)
    assert str(err.value) == f"the output folder {str(deep)!r} is not writable"


def test_a_run_folder_is_written_aside_and_swapped_in_whole(tmp_path):
    final = tmp_path / "ik"
    final.mkdir()
    (final / "who.txt").write_text("the earlier run")
    with RunFolder(final) as folder:
        assert folder.path == tmp_path / f".ik.partial-{os.getpid()}" and folder.path.is_dir()
        written = folder.write_json("metrics.json", {"rms": np.float64(0.5), "n": np.int64(3)})
        assert written == folder.path / "metrics.json"
        (folder.path / "who.txt").write_text("the new run")
        assert (final / "who.txt").read_text() == "the earlier run"  # untouched until commit
        assert folder.commit() == final and folder.committed
    assert _tree(tmp_path) == {
        "ik/metrics.json": '{\n  "rms": 0.5,\n  "n": 3\n}\n',
        "ik/who.txt": "the new run",
    }


def test_a_run_that_fails_before_commit_leaves_the_earlier_one_and_nothing_else(tmp_path):
    final = tmp_path / "ik"
    final.mkdir()
    (final / "who.txt").write_text("the earlier run")
    with pytest.raises(RuntimeError), RunFolder(final) as folder:
        (folder.path / "who.txt").write_text("half of a new run")
        raise RuntimeError("the simulation failed")
    assert _tree(tmp_path) == {"ik/who.txt": "the earlier run"}
    with RunFolder(tmp_path / "new"):  # no earlier run, never committed: no folder at all
        pass
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ik"]


def test_a_first_commit_makes_the_parents_and_a_bad_name_writes_nothing(tmp_path):
    with RunFolder(tmp_path / "a" / "runs" / "ik") as folder:
        folder.write_json("config.json", {"kind": "ik"})
        folder.commit()
    saved = tmp_path / "a" / "runs" / "ik" / "config.json"
    assert json.loads(saved.read_text()) == {"kind": "ik"}
    with pytest.raises(InvalidInputError, match=r"^run folder name: expected a plain"):
        RunFolder(tmp_path / "elsewhere" / "..")
    with pytest.raises(InvalidInputError, match=r"^run folder name: expected a plain"):
        RunFolder(tmp_path / "elsewhere" / ".hidden")
    assert not (tmp_path / "elsewhere").exists()


def test_a_leftover_of_this_process_is_replaced_not_mixed_in(tmp_path):
    leftover = tmp_path / f".ik.partial-{os.getpid()}"
    leftover.mkdir()
    (leftover / "stale.txt").write_text("from an earlier RunFolder of this process")
    with RunFolder(tmp_path / "ik") as folder:
        assert list(folder.path.iterdir()) == []
        folder.commit()
    assert _tree(tmp_path) == {}  # an empty committed folder: ik/ with nothing in it
    assert (tmp_path / "ik").is_dir()


def test_only_the_dead_processes_leftovers_of_that_name_are_removed(tmp_path, live_pid):
    dead, alive = _dead_pid(), live_pid.pid
    gone = [tmp_path / f".ik.partial-{dead}", tmp_path / f".ik.old-{dead}"]
    kept = [
        tmp_path / "ik",  # the run itself
        tmp_path / f".ik.partial-{alive}",  # a live process is still writing it
        tmp_path / f".ik2.partial-{dead}",  # another name
        tmp_path / f".xik.partial-{dead}",
        tmp_path / f".ik.partial-{dead}x",  # not the pattern
        tmp_path / f".ik.other-{dead}",
    ]
    for path in gone + kept:
        path.mkdir()
        (path / "f").write_text(path.name)
    (tmp_path / f".ik.old-{dead}0").write_text("named as a leftover, but a file")
    kept.append(tmp_path / f".ik.old-{dead}0")
    assert sorted(remove_stale(tmp_path, "ik")) == sorted(gone)
    assert all(not p.exists() for p in gone) and all(p.exists() for p in kept)
    assert remove_stale(tmp_path / "missing", "ik") == []
    assert remove_stale(tmp_path, "ik") == []  # nothing left to remove


def test_a_name_with_pattern_characters_matches_only_itself(tmp_path):
    dead = _dead_pid()
    other = tmp_path / f".a+b.partial-{dead}"  # '+' would be a regex quantifier
    mine = tmp_path / f".a.b.partial-{dead}"
    for path in (other, mine):
        path.mkdir()
    assert remove_stale(tmp_path, "a.b") == [mine]
    assert other.is_dir()


@pytest.mark.parametrize("partial_too", [False, True])
def test_a_death_inside_commit_keeps_a_run_under_the_name(tmp_path, partial_too):
    """Between commit's two moves the name is empty: the next look finishes the commit (the
    partial folder was complete) or puts the earlier run back."""
    dead = _dead_pid()
    old = tmp_path / f".ik.old-{dead}"
    old.mkdir()
    (old / "who.txt").write_text("the earlier run")
    if partial_too:
        new = tmp_path / f".ik.partial-{dead}"
        new.mkdir()
        (new / "who.txt").write_text("the new run")
    with RunFolder(tmp_path / "ik"):  # the next run of that name, failing before its commit
        pass
    assert _tree(tmp_path) == {"ik/who.txt": "the new run" if partial_too else "the earlier run"}


def test_an_earlier_run_in_place_wins_over_an_old_copy(tmp_path):
    """A death after commit's second move: the old copy is only debris."""
    dead = _dead_pid()
    (tmp_path / "ik").mkdir()
    (tmp_path / "ik" / "who.txt").write_text("the committed run")
    old = tmp_path / f".ik.old-{dead}"
    old.mkdir()
    (old / "who.txt").write_text("the run it replaced")
    assert remove_stale(tmp_path, "ik") == [old]
    assert _tree(tmp_path) == {"ik/who.txt": "the committed run"}


def test_non_finite_numbers_become_null_at_any_depth():
    nan, inf = float("nan"), float("inf")
    data = {"a": nan, "b": [1.0, -inf, (inf, 2.0)], "c": {"d": nan, "e": "text", "f": 3}}
    assert finite_or_none(data) == {
        "a": None, "b": [1.0, None, [None, 2.0]], "c": {"d": None, "e": "text", "f": 3},
    }  # fmt: skip
    assert finite_or_none(1e308) == 1e308 and finite_or_none(-0.0) == 0.0
    assert finite_or_none(True) is True and finite_or_none(None) is None


def test_json_is_strict_and_takes_numpy_and_paths():
    text = dumps_json(
        {
            "x": np.array([[1.0, np.nan], [np.inf, 2.0]]),
            "k": np.int32(7),
            "ok": np.bool_(True),
            "v": np.float32(0.5),
            "where": Path("runs") / "ik",
            "plain": [1, "a"],
        }
    )
    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text) == {
        "x": [[1.0, None], [None, 2.0]],
        "k": 7,
        "ok": True,
        "v": 0.5,
        "where": str(Path("runs") / "ik"),
        "plain": [1, "a"],
    }
    assert text.startswith('{\n  "x": [\n    [\n      1.0,')  # indented by two
    with pytest.raises(TypeError, match="not JSON serialisable: set"):
        dumps_json({"s": {1, 2}})


def test_versions_name_every_package_a_result_depends_on(monkeypatch):
    import platform

    found = rundir.versions()
    assert found["python"] == platform.python_version()
    assert found["platform"] == platform.platform()
    assert found["numpy"] == np.__version__ and found["pin"] != "not installed"
    assert set(found) == {"python", "platform", "kinodyn", "pin", "pybullet", "mujoco",
                          "numpy", "numba", "example-robot-data", "matplotlib"}  # fmt: skip

    def missing(dist: str) -> str:
        if dist == "mujoco":
            raise rundir.metadata.PackageNotFoundError(dist)
        return "1.0"

    monkeypatch.setattr(rundir.metadata, "version", missing)
    found = rundir.versions()
    assert found["mujoco"] == "not installed" and found["numpy"] == "1.0"


def test_looking_at_a_pid_does_not_signal_it_and_someone_elses_counts_as_alive(
    tmp_path,
    live_pid,
    monkeypatch,  # monkeypatch undone first: the child is killed for real
):
    """A live process, even one that dies of any signal, survives the check; a pid we may not
    signal (another user's) is alive, and its folder is kept."""
    assert rundir._pid_alive(live_pid.pid) is True
    with pytest.raises(subprocess.TimeoutExpired):  # still running: the check sent no signal
        live_pid.wait(timeout=0.3)
    dead = _dead_pid()
    assert rundir._pid_alive(dead) is False
    theirs = tmp_path / f".ik.partial-{dead}"
    theirs.mkdir()

    def not_permitted(pid: int, sig: int) -> None:
        raise PermissionError(1, "Operation not permitted")

    with monkeypatch.context() as patch:  # undone before the child is killed
        patch.setattr(rundir.os, "kill", not_permitted)
        assert remove_stale(tmp_path, "ik") == [] and theirs.is_dir()


def test_a_run_committed_while_a_crash_is_mended_is_kept(tmp_path, monkeypatch):
    """Another process commits the name between the look and the lock: the dead process's
    earlier run must not replace it."""
    import contextlib

    dead = _dead_pid()
    old = tmp_path / f".ik.old-{dead}"
    old.mkdir()
    (old / "who.txt").write_text("the dead process's earlier run")
    real_lock = rundir._locked

    @contextlib.contextmanager
    def someone_commits_first(folder):
        with real_lock(folder):
            (tmp_path / "ik").mkdir()
            (tmp_path / "ik" / "who.txt").write_text("a run committed meanwhile")
            yield

    monkeypatch.setattr(rundir, "_locked", someone_commits_first)
    assert remove_stale(tmp_path, "ik") == [old]
    assert _tree(tmp_path) == {"ik/who.txt": "a run committed meanwhile"}


def test_mending_one_crash_does_not_stop_the_cleanup_of_the_others(tmp_path):
    a, b = sorted((_dead_pid(), _dead_pid()), key=str)
    (tmp_path / f".ik.old-{a}").mkdir()  # died mid-commit: put back
    (tmp_path / f".ik.old-{a}" / "who.txt").write_text("the earlier run")
    (tmp_path / f".ik.partial-{b}").mkdir()  # died while writing: removed
    assert remove_stale(tmp_path, "ik") == [tmp_path / f".ik.partial-{b}"]
    assert _tree(tmp_path) == {"ik/who.txt": "the earlier run"}

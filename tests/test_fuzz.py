"""Property-based fuzzing of the readers of user input: whatever the bytes, the config loader,
the goal-file reader and the trace reader raise nothing but KinodynError, and write nothing."""

from __future__ import annotations

import io
import zipfile

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from kinodyn.errors import KinodynError
from kinodyn.loop.trace import Trace, load_trace
from kinodyn.study.config import load_config
from kinodyn.study.goals import load_goals

FUZZ = settings(
    max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)

# TOML-ish text: real keys and tables of the config, values of every type, some garbage.
_KEYS = st.sampled_from(
    ["name", "kind", "seed", "description", "plant.time_step", "plant.joint_damping",
     "controller.type", "controller.stiffness", "controller.kp", "goals.positions",
     "push.forces", "push.stiffnesses", "trajectory.segment_duration", "video.width",
     "ik.restarts", "robot.arm_joints", "nope.key", "ik"]
)  # fmt: skip
_VALUES = st.one_of(
    st.integers(-(10**20), 10**20).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(lambda f: repr(f).replace("inf", "inf")),
    st.sampled_from(
        [
            '"tracking"',
            '"ik"',
            '"push"',
            '"impedance"',
            '"joint-space"',
            "true",
            "[]",
            "[1, 2]",
            "[[0, 0, 1]]",
            '"../x"',
            '""',
            "{a = 1}",
            "nan",
            "-inf",
            '"package.module:Name"',
        ]
    ),  # fmt: skip
    st.text(max_size=12).map(lambda t: '"' + t.replace("\\", "").replace('"', "") + '"'),
)


def _toml(pairs):
    return "\n".join(f"{k} = {v}" for k, v in pairs)


@FUZZ
@given(
    pairs=st.lists(st.tuples(_KEYS, _VALUES), max_size=8),
    garbage=st.binary(max_size=40),
    use_garbage=st.booleans(),
)
def test_the_config_loader_raises_only_kinodyn_errors(tmp_path, pairs, garbage, use_garbage):
    path = tmp_path / "fuzz.toml"
    path.write_bytes(garbage if use_garbage else _toml(pairs).encode())
    try:
        load_config(path)
    except KinodynError:
        pass
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fuzz.toml"]


@FUZZ
@given(
    rows=st.lists(
        st.lists(
            st.one_of(
                st.floats(allow_nan=True, allow_infinity=True).map(repr), st.text(max_size=5)
            ),
            max_size=4,
        ),
        max_size=6,
    ),
    raw=st.binary(max_size=60),
    form=st.sampled_from(["csv", "json", "raw-csv", "raw-json"]),
)
def test_the_goal_reader_raises_only_kinodyn_errors(tmp_path, rows, raw, form):
    import json

    suffix = ".json" if "json" in form else ".csv"
    path = tmp_path / f"goals{suffix}"
    if form == "csv":
        path.write_text("\n".join(",".join(r) for r in rows))
    elif form == "json":
        path.write_text(json.dumps(rows))
    else:
        path.write_bytes(raw)
    try:
        goals = load_goals(path)
    except KinodynError:
        return
    arr = np.array(goals)  # whatever is accepted is a finite (N, 3) array
    assert arr.ndim == 2 and arr.shape[1] == 3 and np.isfinite(arr).all()


@pytest.fixture(scope="module")
def trace_bytes(tmp_path_factory):
    path = tmp_path_factory.mktemp("trace") / "trace.npz"
    tr = Trace.allocate(20, 7, {"complete": True, "switch_times": [0.0]})
    tr.arrays["t"][:] = np.arange(20) * 1e-3
    tr.save(path)
    return path.read_bytes()


@FUZZ
@given(
    cut=st.integers(0, 10_000),
    flips=st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 255)), max_size=4),
    member=st.sampled_from(["none", "pickle", "bad-meta", "ragged"]),
)
@example(cut=0, flips=[(6642, 64)], member="none")  # a central directory claiming zip 6.4
def test_the_trace_reader_raises_only_kinodyn_errors(tmp_path, trace_bytes, cut, flips, member):
    data = bytearray(trace_bytes)
    if member == "none":
        data = data[: cut % (len(data) + 1)] if cut % 3 else data
        for pos, value in flips:
            if data:
                data[pos % len(data)] = value
    else:
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w") as z:
            with z.open("t.npy", "w") as fh:
                np.save(fh, np.zeros(3))
            if member == "pickle":
                with z.open("__meta__.npy", "w") as fh:
                    np.save(fh, np.array([{"x": 1}], dtype=object), allow_pickle=True)
            elif member == "bad-meta":
                with z.open("__meta__.npy", "w") as fh:
                    np.save(fh, np.array("[1, 2"))
            else:
                with z.open("__meta__.npy", "w") as fh:
                    np.save(fh, np.array("{}"))
                with z.open("q.npy", "w") as fh:
                    np.save(fh, np.zeros((5, 7)))
        data = bytearray(buf.getvalue())
    path = tmp_path / "trace.npz"
    path.write_bytes(bytes(data))
    try:
        trace = load_trace(path)
    except KinodynError:
        return
    assert len(trace.q) == len(trace.t)

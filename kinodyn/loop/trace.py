"""Trace: the arrays of one closed-loop run, with metadata, saved atomically as ``trace.npz``.

Array names and units (N ticks, n joints):

=============  ===========  =========================================
``t``          s            (N,) tick times
``q``          rad          (N, n) measured joint positions
``dq``         rad/s        (N, n) measured joint velocities
``q_d``        rad          (N, n) desired joint positions
``dq_d``       rad/s        (N, n) desired joint velocities
``tau_cmd``    N·m          (N, n) torque the controller commanded
``tau_motor``  N·m          (N, n) after saturation at the effort limits
``tau_applied`` N·m         (N, n) what the joints received from the motors (minus b·q̇)
``tau_limit``  N·m          (N, n) what the joint stops applied (0 away from the limits)
``x``          m            (N, 3) end-effector position p_WE
``dx``         m/s          (N, 3) end-effector linear velocity
``x_d``        m            (N, 3) desired end-effector position
``dx_d``       m/s          (N, 3) desired end-effector velocity
``f_ext``      N            (N, 3) external force on the hand (world axes)
``quat``       —            (N, 4) hand orientation R_WE, unit quaternion xyzw
``quat_d``     —            (N, 4) desired hand orientation, xyzw
``w``          rad/s        (N, 3) hand angular velocity ω_WE (world axes)
``w_d``        rad/s        (N, 3) desired hand angular velocity
=============  ===========  =========================================

A run on a real robot (``plant.engine = "fci"``) also records ``tau_sent`` (N·m, (N, n): τ_d
sent, the command without gravity), ``tau_d_robot`` (N·m, (N, n): the τ_d the robot reported
as last received, from which the sent one is rate-limited), ``gravity`` (N·m, (N, n): the model's G(q) subtracted),
``tau_robot`` (N·m, (N, n): the robot's measured joint torques τ_J), ``x_robot`` (m, (N, 3):
the position of the robot's O_T_EE) and ``t_robot`` (s, (N, 1): the robot's clock).

Traces written before orientations were recorded have no ``quat``/``quat_d``/``w``/``w_d``;
readers treat those as absent (:meth:`Trace.has_orientation`).
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._json import dumps_json
from ..errors import InvalidInputError

UNITS: dict[str, str] = {
    "t": "s",
    "q": "rad",
    "dq": "rad/s",
    "q_d": "rad",
    "dq_d": "rad/s",
    "tau_cmd": "N·m",
    "tau_motor": "N·m",
    "tau_applied": "N·m",
    "tau_limit": "N·m",
    "x": "m",
    "dx": "m/s",
    "x_d": "m",
    "dx_d": "m/s",
    "f_ext": "N",
    "quat": "",
    "quat_d": "",
    "w": "rad/s",
    "w_d": "rad/s",
    # recorded by a real robot's plant (kinodyn.plants.fci)
    "tau_sent": "N·m",
    "tau_d_robot": "N·m",
    "gravity": "N·m",
    "tau_robot": "N·m",
    "x_robot": "m",
    "t_robot": "s",
}
JOINT_ARRAYS = ("q", "dq", "q_d", "dq_d", "tau_cmd", "tau_motor", "tau_applied", "tau_limit")
CARTESIAN_ARRAYS = ("x", "dx", "x_d", "dx_d", "f_ext", "w", "w_d")
QUATERNION_ARRAYS = ("quat", "quat_d")


@dataclass
class Trace:
    """Arrays of a run (see the module table) and its metadata.

    Attributes:
        arrays: name -> array, first axis = tick.
        meta: JSON-serialisable description: config, versions, seed, units, switch times,
            goals, ``complete`` (False when the run stopped early) and ``stop_reason``.
    """

    arrays: dict[str, np.ndarray]
    meta: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def allocate(cls, n_ticks: int, n_joints: int, meta: dict[str, Any] | None = None) -> Trace:
        arrays = {"t": np.zeros(n_ticks)}
        arrays |= {k: np.zeros((n_ticks, n_joints)) for k in JOINT_ARRAYS}
        arrays |= {k: np.zeros((n_ticks, 3)) for k in CARTESIAN_ARRAYS}
        arrays |= {k: np.zeros((n_ticks, 4)) for k in QUATERNION_ARRAYS}
        return cls(arrays, dict(meta or {}))

    @property
    def has_orientation(self) -> bool:
        """Whether the trace records the hand's actual and desired orientation."""
        return all(k in self.arrays for k in ("quat", "quat_d"))

    def __getattr__(self, name: str) -> np.ndarray:
        arrays = self.__dict__.get("arrays", {})
        if name in arrays:
            return arrays[name]
        raise AttributeError(f"Trace has no array {name!r}; arrays: {sorted(arrays)}")

    def __len__(self) -> int:
        return len(self.arrays["t"])

    @property
    def complete(self) -> bool:
        return bool(self.meta.get("complete", False))

    def truncated(self, n: int) -> Trace:
        """The first ``n`` ticks (used to keep what a failed run had)."""
        return Trace({k: v[:n].copy() for k, v in self.arrays.items()}, dict(self.meta))

    def save(self, path: str | Path) -> Path:
        """Write ``path`` (``.npz``) atomically: a reader sees the old file or the new one."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        meta = dict(self.meta)
        meta["units"] = {k: UNITS.get(k, "") for k in self.arrays}
        fd, tmp = tempfile.mkstemp(prefix=".trace-", suffix=".npz", dir=path.parent)
        try:
            with os.fdopen(fd, "wb") as fh:
                _write_npz(fh, {"__meta__": np.array(_strict_json(meta)), **self.arrays})
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it 0600; give it a normal file's mode
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return path


#: zlib level of the members that are deflated (:func:`_deflates`).
COMPRESSION_LEVEL = 1


def _deflates(raw: bytes) -> bool:
    """Whether deflating a member pays: 16 slices of 4 kB across it deflate to under half.

    Measured on a 31 s Panda run (21.3 MB of arrays): the signals themselves (q, τ, x, ...:
    simulated doubles with noisy low bits) deflate by only 5–25 % at ~30 ms a MB, while the
    arrays that are zero or constant on most ticks (joint-stop torques, external force, a
    constant desired orientation: ~4 MB) vanish. Deflating everything writes 14.7 MB in ~0.55 s
    of CPU, 12–25 % of the run; deflating what pays writes ~17 MB in a few tens of ms."""
    import zlib

    n, size = len(raw), 4096
    sample = raw if n <= 16 * size else b"".join(raw[i : i + size] for i in range(0, n, n // 16))
    return len(zlib.compress(sample, 1)) < 0.5 * len(sample)


def _write_npz(fh: Any, arrays: dict[str, np.ndarray]) -> None:
    """An ``.npz`` (a zip of ``.npy`` members, as ``np.savez`` writes; ``np.load`` reads it)
    whose members are deflated where that pays (:func:`_deflates`) and stored otherwise."""
    import io
    import zipfile

    with zipfile.ZipFile(fh, "w", zipfile.ZIP_STORED) as z:
        for name, array in arrays.items():
            member = io.BytesIO()
            np.lib.format.write_array(member, np.asanyarray(array), allow_pickle=False)
            raw = member.getvalue()
            how = zipfile.ZIP_DEFLATED if _deflates(raw) else zipfile.ZIP_STORED
            z.writestr(f"{name}.npy", raw, compress_type=how, compresslevel=COMPRESSION_LEVEL)


def _strict_json(meta: dict[str, Any]) -> str:
    return dumps_json(meta)


def load_trace(path: str | Path) -> Trace:
    """Read a ``trace.npz`` (or the one inside a run folder), trusting nothing in it.

    Raises:
        InvalidInputError: the file is missing, truncated, not a kinodyn trace, or its arrays
            disagree in length; the message names the file.
    """
    path = Path(path)
    if path.is_dir():
        path = path / "trace.npz"
    if not path.is_file():
        raise InvalidInputError(f"no trace at {str(path)!r}: expected a run folder or trace.npz")
    _check_size(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            if not hasattr(data, "files"):
                raise ValueError("a single array, not an .npz archive")
            meta = json.loads(str(data["__meta__"]))
            arrays = {k: np.asarray(data[k]) for k in data.files if k != "__meta__"}
    except Exception as exc:  # untrusted bytes: zipfile, zlib, numpy and json all raise their own
        if isinstance(exc, MemoryError):
            raise
        raise InvalidInputError(
            f"{path} is not a readable kinodyn trace: {str(exc)[:160]}"
        ) from None
    if not isinstance(meta, dict):
        raise InvalidInputError(f"{path} is not a kinodyn trace: its metadata is not a table")
    t = arrays.get("t")
    if t is None or t.ndim != 1:
        raise InvalidInputError(f"{path} is not a kinodyn trace: no 1-D time array 't'")
    for name, arr in arrays.items():
        if arr.dtype.kind not in "fiub" or arr.ndim == 0 or len(arr) != len(t):
            raise InvalidInputError(
                f"{path} is not a consistent kinodyn trace: array {name!r} has shape "
                f"{arr.shape} and dtype {arr.dtype}, the trace has {len(t)} ticks"
            )
    missing = [k for k in ("q", "dq", "x", "x_d") if k not in arrays]
    if missing:
        raise InvalidInputError(f"{path} is not a kinodyn trace: missing arrays {missing}")
    _check_shapes(path, arrays, meta)
    return Trace(arrays, meta)


#: The largest trace kinodyn reads [bytes, uncompressed]: a 2 GiB run is ~20 M ticks of a 7-joint
#: arm, far past the memory cap of a run; more is a malformed or hostile archive.
MAX_TRACE_BYTES = 8 << 30


def _check_size(path: Path) -> None:
    """Refuse an archive whose members unpack to more than :data:`MAX_TRACE_BYTES` (a
    decompression bomb: a few kB that would unpack to many GB), before reading any of it."""
    import zipfile

    try:
        with zipfile.ZipFile(path) as z:
            total = sum(info.file_size for info in z.infolist())
    except (zipfile.BadZipFile, OSError, ValueError, NotImplementedError) as exc:
        # (NotImplementedError: a damaged header claiming a zip version or method zipfile lacks)
        raise InvalidInputError(f"{path} is not a readable kinodyn trace: {exc}") from None
    if total > MAX_TRACE_BYTES:
        raise InvalidInputError(
            f"{path} is not a readable kinodyn trace: it would unpack to {total / 2**30:.1f} GiB "
            f"(more than {MAX_TRACE_BYTES / 2**30:.0f} GiB)"
        )


def _check_shapes(path: Path, arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
    """Time finite and increasing, joint arrays one column per joint, hand arrays 3 wide."""
    t = arrays["t"]
    if t.size and not np.isfinite(t).all():
        raise InvalidInputError(
            f"{path} is not a consistent kinodyn trace: its time 't' is not finite"
        )
    if t.size > 1 and not (np.diff(t) > 0).all():
        raise InvalidInputError(
            f"{path} is not a consistent kinodyn trace: its time 't' does not increase"
        )
    joints = meta.get("joints")
    n = arrays["q"].shape[1] if arrays["q"].ndim == 2 else -1
    if n < 1 or (isinstance(joints, int) and n != joints):
        raise InvalidInputError(
            f"{path} is not a consistent kinodyn trace: q has shape {arrays['q'].shape} for "
            f"{joints} joints"
        )
    for name, width in (("dq", n), ("q_d", n), ("dq_d", n), ("tau_cmd", n), ("x", 3),
                        ("x_d", 3), ("dx", 3), ("dx_d", 3)):  # fmt: skip
        arr = arrays.get(name)
        if arr is not None and (arr.ndim != 2 or arr.shape[1] != width):
            raise InvalidInputError(
                f"{path} is not a consistent kinodyn trace: {name} has shape {arr.shape}, "
                f"expected ({len(t)}, {width})"
            )

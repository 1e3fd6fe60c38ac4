"""MuJoCo's C API, for loops compiled with numba that drive a MuJoCo plant without Python.

The mujoco package ships ``libmujoco``; its ``mj_step``, ``mj_kinematics`` and ``mj_applyFT``
are called with the plant's own ``mjModel*`` and ``mjData*`` (the bindings' ``_address``), and
the state is read and the applied forces written through the bindings' arrays, which are views
of that ``mjData``: the same model, data and physics as the bindings' calls. :func:`step_engine`
is the one MuJoCo step, which :class:`~kinodyn.plants.mujoco.MuJoCoPlant` and
:mod:`kinodyn.loop.compiled` both call.
"""

from __future__ import annotations

import ctypes
import functools
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..._numba_cache import jit
from .ccall import call_v_pp, call_v_pppppip

#: Indices into :func:`addresses`.
MJ_STEP, MJ_KINEMATICS, MJ_APPLY_FT = range(3)


class MuJoCoEngine(NamedTuple):
    """A MuJoCo plant's handles for the compiled loop (``LoopAccess.engine``).

    Attributes:
        addresses: ``mj_step``, ``mj_kinematics``, ``mj_applyFT``, (3,) int64.
        model, data: the plant's ``mjModel*`` and ``mjData*``.
        qpos, qvel, qfrc_applied, qfrc_constraint, xpos: views of the plant's ``mjData``.
        qadr, dadr: the arm joints' addresses in qpos and in the dof vectors, (nq,).
        ee_body: the end-effector body (external forces act at its origin).
    """

    addresses: np.ndarray
    model: int
    data: int
    qpos: np.ndarray
    qvel: np.ndarray
    qfrc_applied: np.ndarray
    qfrc_constraint: np.ndarray
    xpos: np.ndarray
    qadr: np.ndarray
    dadr: np.ndarray
    ee_body: int


@functools.lru_cache(maxsize=1)
def addresses() -> np.ndarray | str:
    """The addresses of ``mj_step``, ``mj_kinematics`` and ``mj_applyFT`` in the mujoco
    package's ``libmujoco`` (int64, (3,)), or why they cannot be had."""
    import mujoco

    folder = Path(mujoco.__file__).parent
    libraries = sorted(folder.glob("libmujoco.so*")) + sorted(folder.glob("libmujoco*.dylib"))
    if not libraries:
        return f"no libmujoco next to {mujoco.__file__}"
    try:
        lib = ctypes.CDLL(str(libraries[0]))
        found = [ctypes.cast(getattr(lib, n), ctypes.c_void_p).value
                 for n in ("mj_step", "mj_kinematics", "mj_applyFT")]  # fmt: skip
    except (OSError, AttributeError) as exc:
        return f"could not load {libraries[0]}: {exc}"
    return np.array(found, dtype=np.int64)


@jit
def step_engine(mj, tau_engine, f, push, q, dq, tau_limit):  # type: ignore[no-untyped-def]
    """One MuJoCo step (:meth:`~kinodyn.plants.mujoco.MuJoCoPlant.step` and the compiled loop): ``tau_engine`` [N·m] into
    qfrc_applied, the force ``f`` [N] at the end-effector body's origin if ``push``,
    ``mj_step``, then the state into (q, dq) and the stop torques (qfrc_constraint) into
    ``tau_limit``. ``mj`` = (addresses, model, data, qpos, qvel, qfrc_applied,
    qfrc_constraint, xpos, qadr, dadr, end-effector body)."""
    fns, m, d, qpos, qvel, qfrc_applied, qfrc_constraint, xpos, qadr, dadr, ee_body = mj
    n = q.shape[0]
    qfrc_applied[:] = 0.0
    for k in range(n):
        qfrc_applied[dadr[k]] = tau_engine[k]
    if push:
        call_v_pp(fns[MJ_KINEMATICS], m, d)
        point = xpos[ee_body].copy()
        zero = np.zeros(3)
        call_v_pppppip(
            fns[MJ_APPLY_FT], m, d, f.ctypes.data, zero.ctypes.data, point.ctypes.data,
            ee_body, qfrc_applied.ctypes.data,
        )  # fmt: skip
    call_v_pp(fns[MJ_STEP], m, d)
    for k in range(n):
        q[k] = qpos[qadr[k]]
        dq[k] = qvel[dadr[k]]
        tau_limit[k] = qfrc_constraint[dadr[k]]

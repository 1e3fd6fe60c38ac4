"""PyBullet's C API, for loops compiled with numba that drive a PyBullet plant without Python.

pybullet's extension module exports the Bullet client C API (``b3SubmitClientCommandAndWaitStatus``,
``b3JointControlSetDesiredForceTorque``, ``b3GetJointState``, ...). A compiled loop that calls it
talks to the *same* physics client as the Python calls of :class:`~kinodyn.plants.PyBulletPlant`:
the module keeps each client's C handle in a table that only its internal function
``getPhysicsClient(id)`` reads. That function is not exported, so :func:`client_handle` finds it
in the extension's ELF symbol table and checks what it returns against the Python API before
anything uses it. A build without that symbol (stripped, another platform) gets ``None`` and a
reason: callers then keep the Python path.

Compiled code calls the functions through :mod:`kinodyn.plants.c_api.ccall` with their addresses
(:attr:`Api.addresses`, indexed by the constants below): :func:`step_engine` is one engine step
as the plant's Python calls make it (``setJointMotorControlArray`` in torque mode,
``stepSimulation``, ``getJointStates``), the same C calls in the same order, so the same numbers
bit for bit (tested), without pybullet's argument parsing and tuples.

Everything here is unchecked raw access. Its users: :mod:`kinodyn.loop.compiled` (a whole run)
and :class:`~kinodyn.plants.PyBulletPlant` (each step of the Python loop, see
:attr:`~kinodyn.plants.PyBulletPlant.C_API_STEPS`).
"""

from __future__ import annotations

import ctypes
import functools
import mmap
import struct
import sys
from typing import Any, NamedTuple

import numpy as np

from ..._numba_cache import jit
from ..quiet import pybullet
from .ccall import (
    call_i_pi,
    call_i_pid,
    call_i_ppip,
    call_p_p,
    call_p_pi,
    call_p_pii,
    call_p_pp,
    call_v_piippi,
)

_P, _I, _D = ctypes.c_void_p, ctypes.c_int, ctypes.c_double

#: pybullet's control modes (``CONTROL_MODE_TORQUE`` of the C API).
TORQUE_MODE = 1
#: doubles in ``struct b3JointSensorState`` (q, q̇, 6 reaction wrench values, motor torque).
JOINT_SENSOR_DOUBLES = 9


class Api:
    """The C functions a compiled tick calls, typed for ctypes (and so for numba)."""

    def __init__(self, lib: ctypes.CDLL) -> None:
        def c(name: str, restype: Any, *argtypes: Any) -> Any:
            fn = getattr(lib, name)
            fn.restype, fn.argtypes = restype, list(argtypes)
            return fn

        self.submit = c("b3SubmitClientCommandAndWaitStatus", _P, _P, _P)
        self.control_init = c("b3JointControlCommandInit2", _P, _P, _I, _I)
        self.set_torque = c("b3JointControlSetDesiredForceTorque", _I, _P, _I, _D)
        self.step_init = c("b3InitStepSimulationCommand", _P, _P)
        self.state_init = c("b3RequestActualStateCommandInit", _P, _P, _I)
        self.joint_state = c("b3GetJointState", _I, _P, _P, _I, _P)
        self.num_joints = c("b3GetNumJoints", _I, _P, _I)
        self.force_init = c("b3ApplyExternalForceCommandInit", _P, _P)
        self.apply_force = c("b3ApplyExternalForce", None, _P, _I, _I, _P, _P, _I)
        self.state_fk = c("b3RequestActualStateCommandComputeForwardKinematics", _I, _P, _I)
        self.link_state = c("b3GetLinkState", _I, _P, _P, _I, _P)
        #: the addresses of the functions in :data:`CALLS`'s order, for compiled code
        self.addresses = np.array(
            [
                ctypes.cast(getattr(self, name), ctypes.c_void_p).value
                for name in ("submit", "control_init", "set_torque", "step_init")
                + ("state_init", "joint_state", "force_init", "apply_force", "state_fk")
                + ("link_state",)
            ],
            dtype=np.int64,
        )


#: Indices into :attr:`Api.addresses`.
(
    SUBMIT, CONTROL_INIT, SET_TORQUE, STEP_INIT, STATE_INIT, JOINT_STATE, FORCE_INIT, APPLY_FORCE,
    STATE_FK, LINK_STATE,
) = range(10)  # fmt: skip
#: doubles in ``struct b3LinkState`` before ``m_worldLinkFramePosition`` (getLinkState's [4])
LINK_FRAME_POSITION = 14
#: ``b3ApplyExternalForce``'s flag for a force and point in world coordinates (pybullet's
#: ``WORLD_FRAME``).
WORLD_FRAME = 2


class BulletEngine(NamedTuple):
    """A PyBullet plant's handles for the compiled loop (``LoopAccess.engine``).

    Attributes:
        api: the typed C functions.
        handle: the plant's client, as a C pointer value.
        body: the arm's body id.
        joints: PyBullet joint indices of the arm joints, base to tip, (nq,).
        dofs: their degree-of-freedom indices (``getJointInfo``'s u index), (nq,).
        ee_link: the link external forces push (at its frame origin).
    """

    api: Api
    handle: int
    body: int
    joints: tuple[int, ...]
    dofs: tuple[int, ...]
    ee_link: int


def _elf_symbols(path: str, names: tuple[str, ...]) -> dict[str, int]:
    """The values (addresses relative to the load base) of ``names`` in an ELF64 little-endian
    file's ``.symtab``; names not found are absent."""
    with open(path, "rb") as f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as data:
        if data[:4] != b"\x7fELF" or data[4] != 2 or data[5] != 1:
            return {}
        (shoff,) = struct.unpack_from("<Q", data, 0x28)
        shentsize, shnum = struct.unpack_from("<HH", data, 0x3A)
        sections = [
            struct.unpack_from("<IIQQQQIIQQ", data, shoff + i * shentsize) for i in range(shnum)
        ]
        wanted = {n.encode() for n in names}
        found: dict[str, int] = {}
        for sec in sections:
            if sec[1] != 2:  # SHT_SYMTAB
                continue
            strings = sections[sec[6]][4]  # the linked string table's file offset
            offset, size, entsize = sec[4], sec[5], sec[9]
            for k in range(size // entsize):
                name, _, _, _, value, _ = struct.unpack_from("<IBBHQQ", data, offset + k * entsize)
                start = strings + name
                end = data.find(b"\0", start)
                if data[start:end] in wanted:
                    found[data[start:end].decode()] = value
        return found


@functools.lru_cache(maxsize=1)
def _bridge() -> tuple[Api, Any] | str:
    """(the typed API, pybullet's ``getPhysicsClient``) or why there are none."""
    if not sys.platform.startswith("linux"):
        return f"the compiled loop reads pybullet's ELF symbols; {sys.platform} is not Linux"
    path = pybullet.__file__
    try:
        lib = ctypes.CDLL(path)
        symbols = _elf_symbols(path, ("b3ConnectPhysicsDirect", "getPhysicsClient"))
    except (OSError, ValueError, struct.error) as exc:
        return f"could not read {path}: {exc}"
    if len(symbols) < 2:
        return f"{path} has no symbol table entry for pybullet's getPhysicsClient (stripped build)"
    exported = ctypes.cast(lib.b3ConnectPhysicsDirect, ctypes.c_void_p).value
    if exported is None:
        return "pybullet exports no b3ConnectPhysicsDirect"
    base = exported - symbols["b3ConnectPhysicsDirect"]
    get = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_int)(base + symbols["getPhysicsClient"])
    return Api(lib), get


def client_handle(client_id: int, body: int) -> tuple[Api, int] | str:
    """(the API, the C handle of pybullet client ``client_id``), checked: the handle must see
    ``body`` with as many joints as the Python API does. Else the reason, as a string."""
    bridge = _bridge()
    if isinstance(bridge, str):
        return bridge
    api, get = bridge
    handle = get(int(client_id))
    if not handle:
        return f"pybullet has no client {client_id}"
    expected = pybullet.getNumJoints(body, physicsClientId=client_id)
    if api.num_joints(handle, body) != expected:
        return "pybullet's getPhysicsClient returned a handle that does not see the plant's arm"
    return api, int(handle)


def engine_tuple(engine: BulletEngine) -> tuple[Any, ...]:
    """The ``bullet`` argument of :func:`step_engine` for a plant's
    :class:`BulletEngine`: (function addresses, client handle, body, joint indices (int32),
    their dof indices (int32), a sensor buffer, the end-effector link)."""
    return (
        engine.api.addresses,
        int(engine.handle),
        int(engine.body),
        np.ascontiguousarray(engine.joints, dtype=np.int32),
        np.ascontiguousarray(engine.dofs, dtype=np.int32),
        np.zeros(16),  # struct b3JointSensorState (9 doubles), with room
        int(engine.ee_link),
    )


@jit
def step_engine(bullet, tau_engine, f, push, q, dq):  # type: ignore[no-untyped-def]
    """One PyBullet step through its C API: the joint torques ``tau_engine`` [N·m], (n,), the
    force ``f`` [N] (world axes, (3,)) on the end-effector link if ``push``, then the joint
    state read into ``q`` [rad] and ``dq`` [rad/s], (n,) each.

    ``bullet`` = (addresses, client, body, joints, dofs, sensor buffer, end-effector link): see
    :func:`engine_tuple`."""
    fns, h, body, joints, dofs, sensor, ee_link = bullet
    n = q.shape[0]
    cmd = call_p_pii(fns[CONTROL_INIT], h, body, TORQUE_MODE)
    for k in range(n):
        call_i_pid(fns[SET_TORQUE], cmd, dofs[k], tau_engine[k])
    call_p_pp(fns[SUBMIT], h, cmd)
    if push:
        # where the link is, as the Python plant asks it (getLinkState with forward
        # kinematics, which also updates the link transforms the force is applied about)
        link = np.zeros(64)  # struct b3LinkState (33 doubles), with room
        cmd = call_p_pi(fns[STATE_INIT], h, body)
        call_i_pi(fns[STATE_FK], cmd, 1)
        status = call_p_pp(fns[SUBMIT], h, cmd)
        call_i_ppip(fns[LINK_STATE], h, status, ee_link, link.ctypes.data)
        where = link[LINK_FRAME_POSITION : LINK_FRAME_POSITION + 3].copy()
        cmd = call_p_p(fns[FORCE_INIT], h)
        call_v_piippi(
            fns[APPLY_FORCE], cmd, body, ee_link, f.ctypes.data, where.ctypes.data, WORLD_FRAME
        )
        call_p_pp(fns[SUBMIT], h, cmd)
    call_p_pp(fns[SUBMIT], h, call_p_p(fns[STEP_INIT], h))
    status = call_p_pp(fns[SUBMIT], h, call_p_pi(fns[STATE_INIT], h, body))
    out = sensor.ctypes.data
    for k in range(n):
        call_i_ppip(fns[JOINT_STATE], h, status, joints[k], out)
        q[k] = sensor[0]
        dq[k] = sensor[1]


@jit
def step_and_find_stops(bullet, tau_engine, f, push, q, dq, lower, upper):  # type: ignore[no-untyped-def]
    """:func:`step_engine` (the force ``f`` [N] on the end-effector link if ``push``), then
    whether any joint ends the step at or beyond ``lower`` or ``upper`` [rad], (n,) each (the
    plant's stop thresholds)."""
    step_engine(bullet, tau_engine, f, push, q, dq)
    for k in range(q.shape[0]):
        if q[k] <= lower[k] or q[k] >= upper[k]:
            return True
    return False

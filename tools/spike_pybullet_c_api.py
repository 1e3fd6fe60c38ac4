"""Feasibility measurement (not part of kinodyn): PyBullet's C API called from a numba loop.

Question for the performance issue's "control tick <= 1.5x the bare step": how much of a tick
is the engine round trip itself (torque write, step, state read), from Python as the plant does
it, and from compiled code calling the C API that pybullet's extension module exports
(``b3ConnectPhysicsDirect``, ``b3SubmitClientCommandAndWaitStatus``, ``b3GetJointState``, ...)?

Both sides load the same URDF with the plant's flags, gravity and 1 ms step, no damping, torque
mode, in one process; medians of 7 blocks of 2,000 ticks each, interleaved:

    python tools/spike_pybullet_c_api.py

prints the round trip over the bare step on each side, and then what a compiled tick's
kinematics would cost: kinodyn's compiled FK + Jacobian (``kinematic_chain.fk_jacobian``, the
IK's kernel) called inside a numba loop, against Pinocchio's ``ee_kinematics`` called from
Python, on 2,000 random configurations, with their largest difference.
"""

from __future__ import annotations

import ctypes
import statistics
import tempfile
import time
from pathlib import Path

import numba
import numpy as np
import pybullet

from kinodyn.model.chain import KinematicChain, fk_jacobian
from kinodyn.plants.pybullet import _with_absolute_mesh_paths, resolve_urdf

_lib = ctypes.CDLL(pybullet.__file__)
_P, _I, _D = ctypes.c_void_p, ctypes.c_int, ctypes.c_double


def _c(name: str, restype: object, *argtypes: object) -> ctypes._CFuncPtr:
    fn = getattr(_lib, name)
    fn.restype, fn.argtypes = restype, list(argtypes)
    return fn


connect = _c("b3ConnectPhysicsDirect", _P)
disconnect = _c("b3DisconnectSharedMemory", None, _P)
submit = _c("b3SubmitClientCommandAndWaitStatus", _P, _P, _P)
load_init = _c("b3LoadUrdfCommandInit", _P, _P, ctypes.c_char_p)
load_fixed = _c("b3LoadUrdfCommandSetUseFixedBase", _I, _P, _I)
load_flags = _c("b3LoadUrdfCommandSetFlags", _I, _P, _I)
body_index = _c("b3GetStatusBodyIndex", _I, _P)
params_init = _c("b3InitPhysicsParamCommand", _P, _P)
set_gravity = _c("b3PhysicsParamSetGravity", _I, _P, _D, _D, _D)
set_time_step = _c("b3PhysicsParamSetTimeStep", _I, _P, _D)
control_init = _c("b3JointControlCommandInit2", _P, _P, _I, _I)
set_torque = _c("b3JointControlSetDesiredForceTorque", _I, _P, _I, _D)
set_max_force = _c("b3JointControlSetMaximumForce", _I, _P, _I, _D)
set_velocity = _c("b3JointControlSetDesiredVelocity", _I, _P, _I, _D)
step_init = _c("b3InitStepSimulationCommand", _P, _P)
state_init = _c("b3RequestActualStateCommandInit", _P, _P, _I)
joint_state = _c("b3GetJointState", _I, _P, _P, _I, _P)  # writes struct b3JointSensorState
dynamics_init = _c("b3InitChangeDynamicsInfo", _P, _P)
set_linear_damping = _c("b3ChangeDynamicsInfoSetLinearDamping", _I, _P, _I, _D)
set_angular_damping = _c("b3ChangeDynamicsInfoSetAngularDamping", _I, _P, _I, _D)
set_joint_damping = _c("b3ChangeDynamicsInfoSetJointDamping", _I, _P, _I, _I, _D)
VELOCITY, TORQUE = 0, 1  # CONTROL_MODE_VELOCITY, CONTROL_MODE_TORQUE


@numba.njit
def compiled_ticks(h, body, n, u_index, tau, sensor, q, dq):  # type: ignore[no-untyped-def]
    """n ticks: torque write, step, state read (q, dq of the arm joints) in C API calls."""
    for _ in range(n):
        cmd = control_init(h, body, TORQUE)
        for k in range(len(u_index)):
            set_torque(cmd, u_index[k], tau[k])
        submit(h, cmd)
        submit(h, step_init(h))
        status = submit(h, state_init(h, body))
        for k in range(len(u_index)):
            joint_state(h, status, k, sensor.ctypes.data)
            q[k], dq[k] = sensor[0], sensor[1]


@numba.njit
def compiled_bare(h, n):  # type: ignore[no-untyped-def]
    for _ in range(n):
        submit(h, step_init(h))


def main() -> None:
    urdf = _with_absolute_mesh_paths(resolve_urdf(None), Path(tempfile.mkdtemp()))
    flags = pybullet.URDF_USE_INERTIA_FROM_FILE | pybullet.URDF_IGNORE_VISUAL_SHAPES
    arm = list(range(7))

    cid = pybullet.connect(pybullet.DIRECT)
    kw = {"physicsClientId": cid}
    pybullet.setGravity(0, 0, -9.81, **kw)
    pybullet.setTimeStep(1e-3, **kw)
    pb = pybullet.loadURDF(str(urdf), useFixedBase=True, flags=flags, **kw)
    for link in range(-1, pybullet.getNumJoints(pb, **kw)):
        pybullet.changeDynamics(pb, link, linearDamping=0, angularDamping=0, jointDamping=0, **kw)
    info = [pybullet.getJointInfo(pb, j, **kw) for j in arm]
    u_index = np.array([i[4] for i in info], np.int32)
    pybullet.setJointMotorControlArray(pb, arm, pybullet.VELOCITY_CONTROL, forces=[0.0] * 7, **kw)

    h = connect()
    cmd = params_init(h)
    set_gravity(cmd, 0.0, 0.0, -9.81)
    set_time_step(cmd, 1e-3)
    submit(h, cmd)
    cmd = load_init(h, str(urdf).encode())
    load_fixed(cmd, 1)
    load_flags(cmd, flags)
    body = body_index(submit(h, cmd))
    for link in range(-1, pybullet.getNumJoints(pb, **kw)):
        cmd = dynamics_init(h)
        set_joint_damping(cmd, body, link, 0.0)
        submit(h, cmd)
    for setter in (set_linear_damping, set_angular_damping):
        cmd = dynamics_init(h)
        setter(cmd, body, 0.0)
        submit(h, cmd)
    cmd = control_init(h, body, VELOCITY)
    for k in range(7):
        set_velocity(cmd, int(u_index[k]), 0.0)
        set_max_force(cmd, int(u_index[k]), 0.0)
    submit(h, cmd)

    tau, sensor = np.zeros(7), np.zeros(16)  # b3JointSensorState: 9 doubles
    q, dq = np.zeros(7), np.zeros(7)
    compiled_ticks(h, body, 1, u_index, tau, sensor, q, dq)  # compile
    compiled_bare(h, 1)

    def python_ticks(n: int) -> None:  # as PyBulletPlant does it
        for _ in range(n):
            pybullet.setJointMotorControlArray(
                pb, arm, pybullet.TORQUE_CONTROL, forces=tau.tolist(), **kw
            )
            pybullet.stepSimulation(**kw)
            s = pybullet.getJointStates(pb, arm, **kw)
            np.fromiter((x[0] for x in s), float, 7)
            np.fromiter((x[1] for x in s), float, 7)

    def python_bare(n: int) -> None:
        for _ in range(n):
            pybullet.stepSimulation(**kw)

    n = 2000
    runs = {
        "python bare step": lambda: python_bare(n),
        "python round trip": lambda: python_ticks(n),
        "compiled bare step": lambda: compiled_bare(h, n),
        "compiled round trip": lambda: compiled_ticks(h, body, n, u_index, tau, sensor, q, dq),
    }
    times: dict[str, list[float]] = {k: [] for k in runs}
    for _ in range(7):
        for name, fn in runs.items():
            t0 = time.perf_counter()
            fn()
            times[name].append((time.perf_counter() - t0) / n * 1e6)
    med = {k: statistics.median(v) for k, v in times.items()}
    for k, v in med.items():
        print(f"{k:22s} {v:6.2f} µs")
    py = med["python round trip"] / med["python bare step"]
    c = med["compiled round trip"] / med["compiled bare step"]
    print(f"round trip / bare step: python {py:.2f}, compiled {c:.2f}")
    assert np.abs(dq).max() > 0, "the compiled state read returned nothing"
    disconnect(h)
    pybullet.disconnect(cid)


@numba.njit
def _fk_loop(Q, placements, axes, tip, X, J, reps):  # type: ignore[no-untyped-def]
    acc = 0.0
    for _ in range(reps):
        for k in range(Q.shape[0]):
            fk_jacobian(Q[k], placements, axes, tip, X, J)
            acc += X[0, 3]
    return acc


def kinematics() -> None:
    import kinodyn

    robot = kinodyn.RobotModel()
    chain = KinematicChain.from_model(robot)
    Q = np.array(robot.random_configurations(np.random.default_rng(0), 2000))
    X, J = np.empty((4, 4)), np.empty((6, robot.nq))
    _fk_loop(Q[:2], chain.placements, chain.axes, chain.tip, X, J, 1)  # compile
    worst = 0.0
    for q in Q:
        p, R, Jp = robot.ee_kinematics(q)
        fk_jacobian(q, chain.placements, chain.axes, chain.tip, X, J)
        worst = max(worst, *(float(np.abs(a - b).max()) for a, b in
                             ((X[:3, 3], p), (X[:3, :3], R), (J, Jp))))  # fmt: skip
    compiled, python = [], []
    for _ in range(5):
        t0 = time.perf_counter()
        _fk_loop(Q, chain.placements, chain.axes, chain.tip, X, J, 5)
        compiled.append((time.perf_counter() - t0) / (5 * len(Q)) * 1e6)
        t0 = time.perf_counter()
        for q in Q:
            robot.ee_kinematics(q)
        python.append((time.perf_counter() - t0) / len(Q) * 1e6)
    print(f"FK + Jacobian: compiled in a numba loop {statistics.median(compiled):.2f} µs, "
          f"Pinocchio from Python {statistics.median(python):.2f} µs, "
          f"largest difference {worst:.1e}")  # fmt: skip


if __name__ == "__main__":
    main()
    kinematics()

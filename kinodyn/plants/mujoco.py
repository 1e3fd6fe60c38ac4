"""An arm simulated by MuJoCo, driven by joint torques: the second engine behind the Plant
protocol. The only module that imports mujoco.

The plant compiles the *same* URDF the model reads with MuJoCo's own URDF compiler, after a
copy of it is prepared so that the two describe one robot:

- ``<visual>`` and ``<collision>`` geometry is stripped (MuJoCo cannot read the Panda's COLLADA
  meshes, and contacts are off: the arm moves in free space, as on PyBullet);
- joints that are not arm joints (the Panda's fingers) become fixed at 0, as the model locks
  them (a ``finger_position`` other than 0 is not supported here);
- bodies are not fused (``fusestatic="false"``), so the end-effector frame stays a body;
  inertias come from the URDF (``inertiafromgeom="false"``).

Then every hidden default is set by the project: the URDF's joint damping, friction loss and
armature are zeroed (the only dissipation is the explicit b, τ_applied = τ_motor − b q̇, as on
PyBullet), contacts are disabled, the time step is ``time_step`` and the integrator MuJoCo's
semi-implicit Euler (``mjINT_EULER``, the default). Joint position limits are MuJoCo's soft
limit constraints (``joint_limits="hard"``, default solver parameters) or removed (``"off"``);
the stop torques are MuJoCo's ``qfrc_constraint``. A :class:`~kinodyn.plants.franka.JointModel`
adds armature natively (``dof_armature``) and friction in the torque path.

MuJoCo renders headless with ``MUJOCO_GL=egl``, but this plant strips the geometry (MuJoCo
cannot read the Panda's COLLADA meshes), so there is nothing to draw: pictures and videos come
from the PyBullet plant.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np

from .._numba_cache import entry_point, jit
from .._validation import check_array, check_scalar, is_finite_vector
from ..errors import BackendError, FrameNotFoundError, InvalidInputError
from ..model.robot import RobotModel, resolve_urdf
from .base import (
    LoopAccess,
    PlantProbe,
    PlantState,
    StepResult,
    StepsTaken,
    joint_damping_property,
    plain_vector,
)
from .c_api.mujoco import MuJoCoEngine, addresses, step_engine
from .torque_path import joint_torque, motor_torque


def mujoco_urdf(urdf: Path, arm_joints: Sequence[str]) -> str:
    """The URDF text MuJoCo compiles: geometry stripped, other joints fixed, bodies unfused."""
    try:
        root = ET.fromstring(urdf.read_text())
    except (ET.ParseError, OSError) as exc:
        raise BackendError(f"cannot read {urdf} as URDF XML: {exc}") from None
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for child in list(link.findall(tag)):
                link.remove(child)
    for tag in ("transmission", "gazebo"):
        for child in list(root.findall(tag)):
            root.remove(child)
    for joint in root.iter("joint"):
        if joint.get("name") not in arm_joints and joint.get("type") != "fixed":
            joint.set("type", "fixed")
            for tag in ("limit", "axis", "dynamics", "mimic", "safety_controller"):
                for child in list(joint.findall(tag)):
                    joint.remove(child)
    for extra in list(root.findall("mujoco")):
        root.remove(extra)
    mj = ET.SubElement(root, "mujoco")
    ET.SubElement(
        mj,
        "compiler",
        fusestatic="false",
        discardvisual="true",
        inertiafromgeom="false",
        balanceinertia="false",
        autolimits="true",
    )
    return ET.tostring(root, encoding="unicode")


class MuJoCoPlant:
    """An arm simulated by MuJoCo, driven by joint torques (a :class:`~kinodyn.plants.Plant`).

    Args:
        urdf_path: URDF file (the default robot when ``None``).
        time_step: integration step [s], default 1 ms.
        joint_damping: viscous joint damping b [N·m·s/rad], scalar or one per joint, >= 0.
        gravity: gravitational acceleration along world z [m/s²].
        arm_joints: the actuated joints; ``None``: those :class:`~kinodyn.model.robot.RobotModel`
            picks for this URDF and ``ee_frame``.
        ee_frame: the end-effector frame (a URDF link); ``None``: the model's default.
        joint_limits: ``"hard"`` (MuJoCo's limit constraints) or ``"off"``.
        joint_model: armature (native) and friction beyond the URDF, or ``None``.

    Raises:
        BackendError: MuJoCo cannot compile the URDF.
        InvalidInputError: bad damping, time step or joint names.
    """

    def __init__(
        self,
        urdf_path: str | Path | None = None,
        *,
        time_step: float = 1e-3,
        joint_damping: float | Sequence[float] = 0.0,
        gravity: float = -9.81,
        arm_joints: Sequence[str] | None = None,
        ee_frame: str | None = None,
        joint_limits: Literal["hard", "off"] = "hard",
        joint_model: Any = None,
        floor: bool = False,
    ) -> None:
        import mujoco

        self._mj = mujoco
        self.urdf_path = resolve_urdf(urdf_path)
        if arm_joints is None or ee_frame is None:
            m = RobotModel(self.urdf_path, ee_frame=ee_frame, arm_joints=arm_joints)
            arm_joints, ee_frame = m.joint_names, m.ee_frame
        if joint_limits not in ("hard", "off"):
            raise InvalidInputError(
                f"joint_limits: expected 'hard' or 'off', received {joint_limits!r}"
            )
        self.joint_names = tuple(arm_joints)
        self.ee_frame = ee_frame
        self.nq = len(self.joint_names)
        self.joint_limits = joint_limits
        self.time_step = check_scalar(
            "time_step", time_step, low=0.0, low_inclusive=False, unit="s"
        )
        self.gravity_z = check_scalar("gravity", gravity, unit="m/s^2")
        try:
            model = mujoco.MjModel.from_xml_string(mujoco_urdf(self.urdf_path, self.joint_names))
        except ValueError as exc:
            raise BackendError(f"MuJoCo could not compile {self.urdf_path}: {exc}") from None
        self.model, self.data = model, mujoco.MjData(model)
        model.opt.timestep = self.time_step
        model.opt.gravity[:] = (0.0, 0.0, self.gravity_z)
        model.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
        model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        model.dof_damping[:] = 0.0
        model.dof_frictionloss[:] = 0.0
        model.dof_armature[:] = 0.0
        try:
            jids = [model.joint(n).id for n in self.joint_names]
        except KeyError as exc:
            raise InvalidInputError(f"arm joints not in the MuJoCo model: {exc}") from None
        if model.nv != self.nq:
            raise BackendError(
                f"MuJoCo's model of {self.urdf_path.name} has {model.nv} degrees of freedom, "
                f"the arm {self.nq}"
            )
        self._qadr = np.array([model.jnt_qposadr[j] for j in jids])
        self._dadr = np.array([model.jnt_dofadr[j] for j in jids])
        # the arm's entries of qpos and qvel as slices where they are consecutive (an arm's
        # joints usually are): a slice reads and writes without numpy's fancy indexing
        self._q_at: Any = _as_slice(self._qadr)
        self._dq_at: Any = _as_slice(self._dadr)
        if joint_limits == "off":
            model.jnt_limited[:] = 0
        lower = np.array([model.jnt_range[j][0] for j in jids])
        upper = np.array([model.jnt_range[j][1] for j in jids])
        self.position_limits = (lower, upper)
        try:
            self._ee_body = model.body(ee_frame).id
        except KeyError:
            names = [model.body(i).name for i in range(model.nbody)]
            raise FrameNotFoundError(str(ee_frame), names) from None
        self.effort_limit = _effort_limits(self.urdf_path, self.joint_names)
        self.effort_limit.setflags(write=False)
        self._neg_limit = -self.effort_limit
        self.joints = joint_model.check(self.nq) if joint_model is not None else None
        if self.joints is not None and self.joints.armature is not None:
            model.dof_armature[self._dadr] = np.asarray(self.joints.armature, dtype=float)
        self.joint_damping = joint_damping  # validated by the setter
        self._force: np.ndarray | None = None
        self._friction = (
            self.joints.loop_arrays(self.nq)[1]
            if self.joints is not None
            else np.zeros((0, self.nq))
        )  # Gaz et al.'s φ rows for the torque path, or none
        self._no_force = np.zeros(3)
        self._mj_engine: MuJoCoEngine | str | None = None
        #: (torque_path_and_step's entry point, the effort limits and damping it was bound with)
        self._bound_step: tuple[Any, np.ndarray, np.ndarray] | None = None
        self._mj_tuple: tuple[Any, ...] = ()
        self._closed = False
        self.reset(np.clip(np.zeros(self.nq), lower, np.maximum(lower, upper)))

    joint_damping = joint_damping_property()
    _b: np.ndarray  # b [N·m·s/rad], set through joint_damping

    def _check_open(self) -> None:
        if self._closed:
            raise BackendError("the plant is closed; make a new MuJoCoPlant")

    # ------------------------------------------------------------------ the Plant protocol
    def reset(self, q: object, dq: object | None = None) -> PlantState:
        """Put the arm at ``q`` [rad] with velocity ``dq`` [rad/s] (0 when ``None``); t = 0."""
        self._check_open()
        q = check_array("q", q, (self.nq,))
        dq = np.zeros(self.nq) if dq is None else check_array("dq", dq, (self.nq,))
        d = self.data
        self._mj.mj_resetData(self.model, d)
        d.qpos[self._qadr] = q
        d.qvel[self._dadr] = dq
        self._mj.mj_forward(self.model, d)
        self._force = None
        return self.state()

    def state(self) -> PlantState:
        """The measured state (t, q, q̇)."""
        self._check_open()
        d = self.data
        return PlantState(float(d.time), d.qpos[self._q_at].copy(), d.qvel[self._dq_at].copy())

    def step(self, tau: object, dq: np.ndarray | None = None) -> StepResult:
        """Apply the commanded torque ``tau`` [N·m] for one time step (see PyBulletPlant.step)."""
        self._check_open()
        tau_cmd: np.ndarray = (
            tau  # type: ignore[assignment]
            if is_finite_vector(tau, self.nq)
            else check_array("tau", tau, (self.nq,))
        )
        model, d = self.model, self.data
        given_dq = dq is not None
        dq = d.qvel[self._dq_at] if dq is None else dq  # read before the step changes it
        engine = self._engine()
        if not isinstance(engine, str):  # the torque path and the MuJoCo step, compiled
            q, dq_after, tau_limit = np.empty(self.nq), np.empty(self.nq), np.empty(self.nq)
            force = self._no_force if self._force is None else self._force
            args = (self._mj_tuple, tau_cmd, self.effort_limit, self._b, self._friction, dq,
                    force, self._force is not None, q, dq_after, tau_limit)  # fmt: skip
            # the loop's own call (no q̇ given, no force, a fresh C-contiguous command) has the
            # argument types the entry point was bound to: no type dispatch; any other goes
            # through numba's dispatcher, which checks them
            usual = not given_dq and self._force is None and plain_vector(tau_cmd)
            bound = self._bound_step
            if (
                usual
                and bound is not None
                and bound[1] is self.effort_limit
                and bound[2] is self._b
            ):
                tau_motor, tau_applied = bound[0](*args)
            else:
                tau_motor, tau_applied = torque_path_and_step(*args)
                if usual:
                    self._bound_step = (
                        entry_point(torque_path_and_step, *args),
                        self.effort_limit,
                        self._b,
                    )
            after = PlantState(float(d.time), q, dq_after)  # what state() would read now
            return StepResult(tau_cmd, tau_motor, tau_applied, tau_limit, after)
        tau_motor = motor_torque(tau_cmd, self.effort_limit)
        tau_applied = joint_torque(tau_motor, self._b, dq, self._friction)
        d.qfrc_applied[:] = 0.0
        d.qfrc_applied[self._dq_at] = tau_applied
        if self._force is not None:
            self._mj.mj_kinematics(model, d)
            point = d.xpos[self._ee_body].copy()
            self._mj.mj_applyFT(
                model, d, self._force, np.zeros(3), point, self._ee_body, d.qfrc_applied
            )
        self._mj.mj_step(model, d)
        tau_limit = d.qfrc_constraint[self._dq_at].copy()
        return StepResult(tau_cmd, tau_motor, tau_applied, tau_limit)

    #: As :attr:`PyBulletPlant.LOOP_STEP <kinodyn.plants.pybullet.PyBulletPlant.LOOP_STEP>`:
    #: :meth:`step` is the engine's step as the compiled loop takes it.
    LOOP_STEP = step

    def set_external_force(self, force_W: object | None, frame: str | None = None) -> None:
        """Push the end-effector frame's origin with ``force_W`` [N] (world axes); ``None``
        removes it. Only the end-effector frame is supported here."""
        if frame not in (None, self.ee_frame):
            raise InvalidInputError(
                f"MuJoCoPlant pushes the end-effector frame only, received {frame!r}"
            )
        self._force = None if force_W is None else check_array("force_W", force_W, (3,))

    # ------------------------------------------------------------------ compiled loops
    def compiled_engine(self) -> LoopAccess | str:
        """What :mod:`kinodyn.loop.compiled` needs to step this plant (its ``engine`` a
        :class:`~kinodyn.plants.c_api.mujoco.MuJoCoEngine`), or why it cannot."""
        if self._closed:
            return "the plant is closed"
        if self._force is not None:
            return (
                "a force set with set_external_force is applied (the compiled loop takes "
                "forces as a schedule: run_closed_loop's external_force)"
            )
        engine = self._engine()
        if isinstance(engine, str):
            return engine
        state = self.state()
        return LoopAccess(
            engine,
            np.array(self.effort_limit),
            self._b.copy(),
            self.time_step,
            state.q,
            state.dq,
            np.array([0.0, 0.0, self.gravity_z]),
            np.zeros(0),  # its armature is MuJoCo's own dof_armature
            self._friction,
        )

    def _engine(self) -> MuJoCoEngine | str:
        """This plant's handles for :func:`~kinodyn.plants.c_api.mujoco.step_engine` (made
        once), or why there are none (then :meth:`step` calls the bindings)."""
        if self._mj_engine is None:
            found = addresses()
            if isinstance(found, str) or not self.C_API_STEPS:
                self._mj_engine = found if isinstance(found, str) else "C_API_STEPS is off"
            else:
                d = self.data
                self._mj_engine = MuJoCoEngine(
                    found, self.model._address, d._address, d.qpos, d.qvel, d.qfrc_applied,
                    d.qfrc_constraint, d.xpos, self._qadr.astype(np.int64),
                    self._dadr.astype(np.int64), int(self._ee_body),
                )  # fmt: skip
                self._mj_tuple = tuple(self._mj_engine)
        return self._mj_engine

    #: Step through MuJoCo's C functions from compiled code (:func:`step_engine`: the same calls
    #: as the bindings' ``mj_kinematics``, ``mj_applyFT`` and ``mj_step``); ``False``: the
    #: bindings (the fallback where ``libmujoco`` cannot be found).
    C_API_STEPS = True

    def advanced_by(self, steps: StepsTaken) -> tuple[PlantState, None]:
        """After a compiled loop stepped this plant's data: the state it is in, and ``None``
        for the stop torques (the loop read MuJoCo's ``qfrc_constraint`` every step)."""
        self._check_open()
        return self.state(), None

    def probe(self, q: object) -> PlantProbe:
        """End-effector position, G(q) and M(q) as MuJoCo computes them (resets to ``q``)."""
        q = check_array("q", q, (self.nq,))
        self.reset(q)
        model, d = self.model, self.data
        M = np.zeros((model.nv, model.nv))
        try:  # MuJoCo >= 3.5: mj_fullM(m, d, dst); earlier: mj_fullM(m, dst, d.qM)
            self._mj.mj_fullM(model, d, M)
        except TypeError:
            self._mj.mj_fullM(model, M, d.qM)
        idx = self._dadr
        armature = model.dof_armature[idx]
        return PlantProbe(
            d.xpos[self._ee_body].copy(),
            d.qfrc_bias[idx].copy(),
            M[np.ix_(idx, idx)] - np.diag(armature),  # the rigid bodies: what the URDF says
        )

    def camera_image(self, width: int = 640, height: int = 480, **kwargs: Any) -> np.ndarray:
        """A picture from MuJoCo's renderer, (height, width, 3).

        Raises:
            BackendError: no OpenGL context (set MUJOCO_GL=egl or osmesa where available).
        """
        try:
            renderer = self._mj.Renderer(self.model, height, width)
            renderer.update_scene(self.data)
            return np.asarray(renderer.render())
        except Exception as exc:
            raise BackendError(
                f"MuJoCo cannot render here ({type(exc).__name__}: {exc}); it needs an OpenGL "
                "context (MUJOCO_GL=egl or osmesa); use plant.engine = 'pybullet' for videos"
            ) from None

    def close(self) -> None:
        """Release the model (idempotent)."""
        self._closed = True

    def __enter__(self) -> MuJoCoPlant:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _effort_limits(urdf: Path, names: Sequence[str]) -> np.ndarray:
    """The URDF's ``<limit effort=...>`` of each joint [N·m] (inf where none), one parse."""
    root = ET.fromstring(urdf.read_text())
    effort = {}
    for joint in root.iter("joint"):
        limit = joint.find("limit")
        if limit is not None:
            effort[joint.get("name")] = float(limit.get("effort", "inf"))
    return np.array([effort.get(n, np.inf) for n in names])


def _as_slice(index: np.ndarray) -> slice | np.ndarray:
    """``index`` (ascending consecutive integers) as the equal slice, else unchanged."""
    if len(index) and np.array_equal(index, np.arange(index[0], index[0] + len(index))):
        return slice(int(index[0]), int(index[0]) + len(index))
    return index


@jit
def torque_path_and_step(
    mj, tau_cmd, effort_limit, damping, phi, dq, f, push, q, dq_after, tau_limit
):  # type: ignore[no-untyped-def]
    """A MuJoCo plant's step in one compiled call: the torque path
    (:mod:`kinodyn.plants.torque_path`: τ_motor, then τ_applied at the velocity ``dq`` [rad/s]
    before the step), then :func:`~kinodyn.plants.c_api.mujoco.step_engine` (the state after
    it into ``q``, ``dq_after``, the stop torques into ``tau_limit``); returns (τ_motor,
    τ_applied) [N·m]."""
    tau_motor = motor_torque(tau_cmd, effort_limit)
    tau_applied = joint_torque(tau_motor, damping, dq, phi)
    step_engine(mj, tau_applied, f, push, q, dq_after, tau_limit)
    return tau_motor, tau_applied

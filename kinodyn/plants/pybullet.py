"""A simulated arm: PyBullet in torque mode. The only module that imports pybullet.

The plant loads the *same* URDF file as :class:`~kinodyn.model.robot.RobotModel` (with the URDF's
inertias, ``URDF_USE_INERTIA_FROM_FILE``) so that model and plant describe one robot. All of
PyBullet's hidden damping is removed; the only dissipation is an explicit viscous joint damping
``b`` [N·m·s/rad]:

    τ_motor   = clip(τ_cmd, −τ_max, τ_max)        (URDF effort limits)
    τ_applied = τ_motor − b·q̇                      (what the joints receive from the motors)

Joint position limits (``joint_limits``): ``"hard"`` (PyBullet's default, and the study's) makes
the URDF limits stops that PyBullet enforces with a constraint impulse; ``"off"`` removes them.
With stops, the torque a stop applied in a step is measured from the motion:

    τ_limit = ID(q_k, q̇_k, (q̇_{k+1} − q̇_k)/dt) − τ_applied − Jᵀ f_ext

on the joints at or past a limit (0 on the others), and returned in the step result. Velocity
limits are not enforced by PyBullet, on either setting.

A link the URDF gives no ``<inertial>`` is massless (the URDF convention, and Pinocchio's);
PyBullet would give it 1 kg, so the plant's copy of the URDF states mass 0 for such links.
"""

from __future__ import annotations

import contextlib
import functools
import os
import re
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pinocchio as pin

from .._numba_cache import entry_point, jit
from .._paths import DATA_DIR
from .._validation import check_array, check_positive_int, check_scalar, is_finite_vector
from ..errors import BackendError, FrameNotFoundError, InvalidInputError
from ..model.linalg import symmetric_from_upper
from ..model.robot import RobotModel, find_share_dir, resolve_urdf
from .base import (
    LoopAccess,
    PlantProbe,
    PlantState,
    StepResult,
    StepsTaken,
    joint_damping_property,
    plain_vector,
)
from .c_api.bullet import (
    BulletEngine,
    client_handle,
    engine_tuple,
    step_and_find_stops,
)
from .quiet import bullet_client, pybullet, quiet_c_output
from .torque_path import armature_engine_torque, joint_torque, motor_torque

#: Folder of the URDFs this project owns (floor, goal marker).
URDF_DIR = DATA_DIR / "urdf"


_MESH = re.compile(r'filename="([^"]+)"')


def _with_absolute_mesh_paths(urdf: Path, tmp: Path) -> Path:
    """A copy of ``urdf`` in ``tmp`` whose mesh paths are absolute.

    PyBullet finds ``package://NAME/...`` meshes only by walking up from the URDF's own folder,
    so a URDF copied elsewhere loses them. Here ``package://NAME`` resolves to the nearest
    ancestor folder called NAME, else to ``NAME`` in example-robot-data's share folder; relative
    paths resolve against the URDF's folder. Unresolvable paths are left as they are.
    """
    text = urdf.read_text()
    try:
        share: Path | None = find_share_dir()
    except Exception:  # a user URDF may not need example-robot-data
        share = None

    def absolute(match: re.Match[str]) -> str:
        name = match.group(1)
        if name.startswith("package://"):
            package, _, rest = name[len("package://") :].partition("/")
            roots = [a for a in urdf.parents if a.name == package]
            if share is not None:
                roots.append(share / package)
            for root in roots:
                if (root / rest).exists():
                    return f'filename="{root / rest}"'
            return match.group(0)
        path = Path(name)
        return f'filename="{path if path.is_absolute() else urdf.parent / path}"'

    out = tmp / urdf.name
    out.write_text(_massless_links_explicit(_MESH.sub(absolute, text)))
    return out


_EMPTY_LINK = re.compile(r"<link\s+name=\"([^\"]*)\"\s*/>")
_LINK_BODY = re.compile(r"(<link\s+name=\"[^\"]*\"\s*>)(.*?)(</link>)", re.S)
_ZERO_INERTIAL = (
    '<inertial><mass value="0"/>'
    '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>'
)


def _massless_links_explicit(text: str) -> str:
    """Give every link without ``<inertial>`` an explicit zero mass (PyBullet's default is 1 kg,
    the URDF's and Pinocchio's is none)."""
    text = _EMPTY_LINK.sub(lambda m: f'<link name="{m.group(1)}">{_ZERO_INERTIAL}</link>', text)

    def body(m: re.Match[str]) -> str:
        if "<inertial" in m.group(2):
            return m.group(0)
        return m.group(1) + _ZERO_INERTIAL + m.group(2) + m.group(3)

    return _LINK_BODY.sub(body, text)


class _Client(bullet_client.BulletClient):  # type: ignore[misc]
    """pybullet_utils' ``BulletClient``, not connected until its ``__init__`` says so: its
    ``__del__`` reads ``self._client``, which a connection interrupted by Ctrl-C never set, and
    printed an AttributeError traceback at exit."""

    _client = -1


class PyBulletPlant:
    """An arm simulated by PyBullet, driven by joint torques (a :class:`~kinodyn.plants.Plant`).

    Args:
        urdf_path: URDF file (the default robot, the Panda of example-robot-data, when ``None``).
        mode: ``"direct"`` (headless, default) or ``"gui"``.
        time_step: integration step [s], default 1 ms.
        joint_damping: viscous joint damping b [N·m·s/rad], scalar or one per joint, >= 0.
        gravity: gravitational acceleration along world z [m/s²].
        arm_joints: names of the actuated joints, base to tip; ``None``: the joints
            :class:`~kinodyn.model.robot.RobotModel` picks for this URDF and ``ee_frame``.
        ee_frame: the end-effector frame (external forces act at its origin, :meth:`probe`
            reports its position); ``None``: the model's default for this URDF.
        finger_position: where the other movable joints are held [m or rad] (0 = closed).
        joint_limits: ``"hard"`` (the URDF position limits are stops) or ``"off"``.
        joint_model: a :class:`~kinodyn.plants.franka.JointModel` (armature, friction) of the joints
            beyond the URDF; ``None``: the URDF's rigid bodies only. PyBullet has no armature:
            it is added exactly by a torque correction, τ_engine = τ − A(M + A)⁻¹(τ − h + Jᵀf),
            with M, h of this URDF (Pinocchio), so that the arm moves as (M + A)q̈ = τ − h + Jᵀf.
        floor: load ``urdf/floor.urdf`` under the robot (visual only; no contact with the arm).

    Raises:
        InvalidInputError: negative damping or non-positive time step, unknown mode or joint.
        URDFNotFoundError: the URDF does not exist.
    """

    def __init__(
        self,
        urdf_path: str | Path | None = None,
        *,
        mode: Literal["direct", "gui"] = "direct",
        time_step: float = 1e-3,
        joint_damping: float | Sequence[float] = 0.0,
        gravity: float = -9.81,
        arm_joints: Sequence[str] | None = None,
        ee_frame: str | None = None,
        finger_position: float = 0.0,
        floor: bool = False,
        joint_limits: Literal["hard", "off"] = "hard",
        joint_model: Any = None,
    ) -> None:
        self.urdf_path = resolve_urdf(urdf_path)
        if arm_joints is None or ee_frame is None:
            model = RobotModel(self.urdf_path, ee_frame=ee_frame, arm_joints=arm_joints)
            arm_joints, ee_frame = model.joint_names, model.ee_frame
        self.ee_frame = ee_frame
        if joint_limits not in ("hard", "off"):
            raise InvalidInputError(
                f"joint_limits: expected 'hard' or 'off', received {joint_limits!r}"
            )
        self.joint_limits = joint_limits
        if mode not in ("direct", "gui"):
            raise InvalidInputError(f"mode: expected 'direct' or 'gui', received {mode!r}")
        self.time_step = check_scalar(
            "time_step", time_step, low=0.0, low_inclusive=False, unit="s"
        )
        self.gravity_z = check_scalar("gravity", gravity, unit="m/s^2")
        if isinstance(arm_joints, str) or len(arm_joints) == 0:
            raise InvalidInputError(f"arm_joints: expected joint names, received {arm_joints!r}")
        if mode == "gui" and sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
            raise BackendError(
                "PyBullet's window needs a display and DISPLAY is not set; run on a desktop, "
                "under a virtual display (xvfb-run kinodyn ...), or use mode='direct'"
            )
        self.nq = len(arm_joints)
        self.joint_damping = joint_damping  # validated by the setter
        with quiet_c_output():
            self._p = _Client(connection_mode=pybullet.GUI if mode == "gui" else pybullet.DIRECT)
        p = self._p
        p.setGravity(0.0, 0.0, self.gravity_z)
        p.setTimeStep(self.time_step)
        # Pictures: in a window the physics client shows the arm itself; headless, the arm is
        # simulated without its visual shapes (loading them is ~0.3 s of every plant, and they
        # take no part in the dynamics) and pictures come from a second client holding a copy
        # of the arm that is only drawn (see _scene), made on the first picture.
        self._gui = mode == "gui"
        self._floor = floor
        self._view: tuple[Any, int] | None = None  # (client, body) for pictures
        self.body = self._load_arm(p, 0 if self._gui else pybullet.URDF_IGNORE_VISUAL_SHAPES)
        self._links: dict[str, int] = {p.getBodyInfo(self.body)[0].decode(): -1}
        joints: dict[str, int] = {}
        movable: list[int] = []
        for j in range(p.getNumJoints(self.body)):
            info = p.getJointInfo(self.body, j)
            joints[info[1].decode()] = j
            self._links[info[12].decode()] = j
            if info[2] != pybullet.JOINT_FIXED:
                movable.append(j)
        missing = [n for n in arm_joints if n not in joints]
        if missing:
            raise InvalidInputError(f"arm joints {missing} not in the URDF; joints: {list(joints)}")
        self.joint_names = tuple(arm_joints)
        self._arm = [joints[n] for n in arm_joints]
        self._other = [j for j in movable if j not in self._arm]
        self._movable = movable  # PyBullet's dynamics calls want every movable joint
        self._arm_in_movable = [movable.index(j) for j in self._arm]
        self.effort_limit = np.array([p.getJointInfo(self.body, j)[10] for j in self._arm])
        self.effort_limit.setflags(write=False)
        self._neg_limit = -self.effort_limit
        self.finger_position = check_scalar("finger_position", finger_position, unit="m")
        # No hidden damping: PyBullet's link damping (0.04) and the URDF's joint damping go.
        for link in [-1, *range(p.getNumJoints(self.body))]:
            p.changeDynamics(
                self.body, link, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0
            )
        # Torque mode: the default velocity motors of the arm are disabled (force 0).
        p.setJointMotorControlArray(
            self.body, self._arm, pybullet.VELOCITY_CONTROL, forces=[0.0] * self.nq
        )
        self._hold_other_joints()
        if floor and self._gui:
            p.loadURDF(str(URDF_DIR / "floor.urdf"), useFixedBase=True)
        if self._gui:
            self._view = (p, self.body)
        # The hot-loop calls, bound once: BulletClient wraps every attribute access in a new
        # functools.partial (~1 µs each, a tenth of a step).
        cid = p._client
        self._get_states = functools.partial(
            pybullet.getJointStates, self.body, self._arm, physicsClientId=cid
        )
        self._set_torques = functools.partial(
            pybullet.setJointMotorControlArray,
            self.body,
            self._arm,
            pybullet.TORQUE_CONTROL,
            physicsClientId=cid,
        )
        self._step_simulation = functools.partial(pybullet.stepSimulation, physicsClientId=cid)
        self._marker: int | None = None
        self._t = 0.0
        self._force: tuple[int, np.ndarray] | None = None
        self._dq: np.ndarray | None = None  # the velocity of the last state() read
        self.last_tau_cmd = np.zeros(self.nq)
        self.last_tau_motor = np.zeros(self.nq)
        self.last_tau_applied = np.zeros(self.nq)
        lower = np.array([p.getJointInfo(self.body, j)[8] for j in self._arm])
        upper = np.array([p.getJointInfo(self.body, j)[9] for j in self._arm])
        self.position_limits = (lower, upper)
        if joint_limits == "off":  # PyBullet keeps limits unless they are pushed out of reach
            for j in self._arm:
                p.changeDynamics(self.body, j, jointLowerLimit=-1e9, jointUpperLimit=1e9)
        self._limited = (lower < upper) & (joint_limits == "hard")  # joints with stops
        self._q: np.ndarray | None = None  # the position of the last state read
        self._lo_tol: np.ndarray | None = None
        self._hi_tol: np.ndarray = np.zeros(0)
        #: which joints ended the last step at a limit; None when none did
        self._was_at: np.ndarray | None = None
        self._zeros = np.zeros(len(arm_joints))
        self._zeros.setflags(write=False)
        self._fresh: PlantState | None = None  # the state read at the end of the last step
        #: the engine tuple of bullet_api.step_engine once set up; a str: why steps keep
        #: pybullet's Python API; None: not asked yet (see C_API_STEPS)
        self._c_engine: tuple[Any, ...] | str | None = None
        self._c_step: Any = None
        #: (torque_path_and_step's entry point, the effort limits and damping it was bound with)
        self._bound_step: tuple[Any, np.ndarray, np.ndarray] | None = None
        self._ee_link = self.link_index(self.ee_frame)
        self.joints = joint_model.check(self.nq) if joint_model is not None else None
        self._rigid: Any = None  # the Pinocchio model of the armature correction
        self._friction = (
            self.joints.loop_arrays(self.nq)[1]
            if self.joints is not None
            else np.zeros((0, self.nq))
        )  # Gaz et al.'s φ rows for the torque path, (3, nq), or none
        self._no_force = np.zeros(3)
        self._no_jacobian = np.zeros((3, self.nq))
        self._link_names = {index: name for name, index in self._links.items()}
        if self.joints is not None and self.joints.armature is not None:
            self._rigid = RobotModel(
                self.urdf_path, ee_frame=self.ee_frame, arm_joints=self.joint_names
            )
            self._rigid.model.gravity.linear[:] = (0.0, 0.0, self.gravity_z)
            self._rigid_data = self._rigid.model.createData()
            self._armature = np.asarray(self.joints.armature, dtype=float)
        self.reset(np.clip(np.zeros(self.nq), lower, np.maximum(lower, upper)))  # inside limits

    def _load_arm(self, client: Any, flags: int) -> int:
        """Load this plant's URDF (with its inertias, fixed base) into ``client``; its body id."""
        with tempfile.TemporaryDirectory(prefix="kinodyn-urdf-") as tmp:
            resolved = _with_absolute_mesh_paths(self.urdf_path, Path(tmp))
            try:
                return int(
                    client.loadURDF(
                        str(resolved),
                        useFixedBase=True,
                        flags=pybullet.URDF_USE_INERTIA_FROM_FILE | flags,
                    )
                )
            except pybullet.error as exc:
                raise BackendError(f"PyBullet could not load {self.urdf_path}: {exc}") from exc

    #: Step through PyBullet's C API from compiled code (:func:`~kinodyn.plants.c_api.bullet.step_engine`)
    #: where the bridge to it works (Linux builds with pybullet's symbol table): the same engine
    #: calls as ``setJointMotorControlArray``, ``stepSimulation`` and ``getJointStates``, so the
    #: same numbers bit for bit (tested), without their Python argument handling (a quarter of
    #: an impedance tick of the Python loop: docs/benchmarks.md, sixth stop). ``False`` (on the
    #: class or a plant): always the Python API — the fallback where the bridge is missing, and
    #: for a force on a link other than the end-effector's. The compiled loop steps the engine
    #: with the same function.
    C_API_STEPS = True

    @property
    def stepping(self) -> str:
        """How :meth:`step` reaches the engine: ``"C API"``, or ``"Python API"`` and why."""
        engine = self._c_engine_access()
        return "C API" if not isinstance(engine, str) else f"Python API: {engine}"

    def _c_engine_access(self) -> tuple[Any, ...] | str:
        if not self.C_API_STEPS:
            return "C_API_STEPS is off"
        if self._c_engine is None:
            engine = self._bullet_engine()
            self._c_engine = engine if isinstance(engine, str) else engine_tuple(engine)
            self._c_step = step_and_find_stops
        return self._c_engine

    def _bullet_engine(self) -> Any:
        """This plant's :class:`~kinodyn.plants.c_api.bullet.BulletEngine`, or why there is none."""
        access = client_handle(self._p._client, self.body)
        if isinstance(access, str):
            return access
        api, handle = access
        dofs = tuple(int(self._p.getJointInfo(self.body, j)[4]) for j in self._arm)
        return BulletEngine(api, handle, self.body, tuple(self._arm), dofs, self._ee_link)

    # ------------------------------------------------------------------ configuration
    joint_damping = joint_damping_property()
    _b: np.ndarray  # b [N·m·s/rad], set through joint_damping

    def _hold_other_joints(self) -> None:
        p = self._p
        for j in self._other:
            p.resetJointState(self.body, j, self.finger_position, 0.0)
        if self._other:
            p.setJointMotorControlArray(
                self.body,
                self._other,
                pybullet.POSITION_CONTROL,
                targetPositions=[self.finger_position] * len(self._other),
                forces=[1e4] * len(self._other),
                positionGains=[1.0] * len(self._other),
            )

    def link_index(self, frame: str) -> int:
        """PyBullet link index of the link called ``frame`` (-1 for the base)."""
        try:
            return self._links[frame]
        except KeyError:
            raise FrameNotFoundError(frame, self._links) from None

    # ------------------------------------------------------------------ state and stepping
    def reset(self, q: object, dq: object | None = None) -> PlantState:
        """Teleport the arm to ``q`` [rad] with velocity ``dq`` [rad/s] (0 when ``None``); t = 0."""
        self._check_open()
        q = check_array("q", q, (self.nq,))
        dq = np.zeros(self.nq) if dq is None else check_array("dq", dq, (self.nq,))
        for j, qi, vi in zip(self._arm, q, dq):
            self._p.resetJointState(self.body, j, float(qi), float(vi))
        self._hold_other_joints()
        self._t = 0.0
        self._force = None
        self._fresh = None
        self._was_at = None
        state = self.state()
        if self._lo_tol is not None:
            at = (state.q <= self._lo_tol) | (state.q >= self._hi_tol)
            self._was_at = at if at.any() else None
        return state

    def _check_open(self) -> None:
        if self._p is None:
            raise BackendError("the plant is closed; make a new PyBulletPlant")

    def state(self) -> PlantState:
        """The measured state (t, q, q̇)."""
        self._check_open()
        if self._fresh is not None:  # read by the last step already
            return self._fresh
        states = self._get_states()
        q = np.fromiter((s[0] for s in states), float, self.nq)
        dq = np.fromiter((s[1] for s in states), float, self.nq)
        self._q, self._dq = q, dq
        return PlantState(self._t, q, dq)

    def step(self, tau: object, dq: np.ndarray | None = None) -> StepResult:
        """Apply the commanded torque ``tau`` [N·m] (shape (nq,)) for one time step.

        The command saturates at the effort limits; the damping uses ``dq`` (the velocity of
        the last :meth:`state` read when ``None`` and nothing has moved since, else a fresh
        read). Returns the commanded, motor and applied torques (also kept in
        ``last_tau_*``).

        Raises:
            InvalidInputError: wrong shape or non-finite torque.
            BackendError: the plant is closed.
        """
        self._check_open()
        if not is_finite_vector(tau, self.nq):
            tau = check_array("tau", tau, (self.nq,))
        if dq is None:
            dq = self._dq if self._dq is not None else self.state().dq
        return self._step(tau, dq)  # type: ignore[arg-type]

    #: This class's :meth:`step` is its engine's step through :meth:`compiled_engine` as the
    #: compiled loop takes it (the torque path, the C-API step; the stop torques from
    #: :meth:`advanced_by`), so the default loop may take it in its compiled tick where that
    #: access has no armature mirror (:mod:`kinodyn.loop.law_tick`). A subclass that
    #: overrides ``step`` is called instead.
    LOOP_STEP = step

    def _step(self, tau_cmd: np.ndarray, dq: np.ndarray) -> StepResult:
        if (
            self._rigid is None
            and self._force is None
            and not isinstance(self._c_engine_access(), str)
            and plain_vector(tau_cmd)
            and plain_vector(dq)
        ):
            return self._step_compiled(tau_cmd, dq)
        tau_motor = motor_torque(tau_cmd, self.effort_limit)
        tau_applied = joint_torque(tau_motor, self._b, dq, self._friction)
        q_before = self._q if self._q is not None else self.state().q
        tau_engine = tau_applied
        if self._rigid is not None:
            tau_engine = self._with_armature(q_before, dq, tau_applied)
        self._limit_thresholds()  # for the stop check of either path
        engine = self._c_engine_access()
        pushes_hand = self._force is None or self._force[0] == self._ee_link
        if not isinstance(engine, str) and pushes_hand:  # the engine calls, compiled
            q, dq_after = np.empty(self.nq), np.empty(self.nq)
            force = self._no_force if self._force is None else self._force[1]
            at_stop = bool(
                self._c_step(engine, tau_engine, force, self._force is not None, q, dq_after,
                             self._lo_tol, self._hi_tol)
            )  # fmt: skip
            self._t += self.time_step
            self._q, self._dq = q, dq_after
            after = PlantState(self._t, q, dq_after)
        else:
            self._set_torques(forces=tau_engine.tolist())
            if self._force is not None:
                p = self._p
                link, force = self._force
                pos = p.getLinkState(self.body, link, computeForwardKinematics=True)[4]
                p.applyExternalForce(self.body, link, force.tolist(), pos, pybullet.WORLD_FRAME)
            self._step_simulation()
            self._t += self.time_step
            self._fresh = None
            after = self.state()
            at_stop = None
        self._fresh = after  # one read per tick: the caller's next state() returns it
        tau_limit = self._limit_torque(q_before, dq, after, tau_applied, at_stop)
        self.last_tau_cmd, self.last_tau_motor, self.last_tau_applied = (
            tau_cmd,
            tau_motor,
            tau_applied,
        )
        return StepResult(tau_cmd, tau_motor, tau_applied, tau_limit, after)

    def _step_compiled(self, tau_cmd: np.ndarray, dq: np.ndarray) -> StepResult:
        """:meth:`_step` of the usual tick (no armature mirror, no force, plain arrays) in one
        compiled call (:func:`torque_path_and_step`), through its entry point bound to these
        argument types once they are known (no type dispatch); the same numbers."""
        q_before = self._q if self._q is not None else self.state().q
        self._limit_thresholds()
        q, dq_after = np.empty(self.nq), np.empty(self.nq)
        args = (self._c_engine, tau_cmd, self.effort_limit, self._b, dq, self._friction,
                self._no_force, q, dq_after, self._lo_tol, self._hi_tol)  # fmt: skip
        bound = self._bound_step
        if bound is not None and bound[1] is self.effort_limit and bound[2] is self._b:
            tau_motor, tau_applied, at_stop = bound[0](*args)
        else:
            tau_motor, tau_applied, at_stop = torque_path_and_step(*args)
            self._bound_step = (entry_point(torque_path_and_step, *args), self.effort_limit,
                                self._b)  # fmt: skip
        self._t += self.time_step
        self._q, self._dq = q, dq_after
        after = self._fresh = PlantState(self._t, q, dq_after)
        tau_limit = self._limit_torque(q_before, dq, after, tau_applied, bool(at_stop))
        self.last_tau_cmd, self.last_tau_motor, self.last_tau_applied = (
            tau_cmd,
            tau_motor,
            tau_applied,
        )
        return StepResult(tau_cmd, tau_motor, tau_applied, tau_limit, after)

    def _with_armature(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """The engine torque that makes the rigid bodies move as if the joints had armature
        (:func:`~kinodyn.plants.torque_path.armature_engine_torque`, with this URDF's M and h
        from Pinocchio)."""
        model, data, A = self._rigid.model, self._rigid_data, self._armature
        h = pin.nonLinearEffects(model, data, q, dq).copy()
        M = symmetric_from_upper(pin.crba(model, data, q))
        if self._force is None:
            J, force = self._no_jacobian, self._no_force
        else:
            link, force = self._force
            J = (
                self._rigid.ee_position_jacobian(q)[1]
                if link == self._ee_link
                else self._rigid.translational_jacobian(q, self._link_names[link])
            )
        return armature_engine_torque(tau, h, M, J, force, A)  # type: ignore[no-any-return]

    #: A joint within this distance of a limit [rad or m] counts as at its stop.
    LIMIT_TOLERANCE = 1e-6

    def _limit_thresholds(self) -> None:
        if self._lo_tol is None:  # the thresholds, once
            lower, upper = self.position_limits
            self._lo_tol = np.where(self._limited, lower + self.LIMIT_TOLERANCE, -np.inf)
            self._hi_tol = np.where(self._limited, upper - self.LIMIT_TOLERANCE, np.inf)

    def _limit_torque(
        self,
        q: np.ndarray,
        dq: np.ndarray,
        after: PlantState,
        tau_applied: np.ndarray,
        at_stop: bool | None = None,
    ) -> np.ndarray:
        """τ_limit [N·m] of the step from (q, dq) to ``after`` (see the module docstring);
        ``at_stop``: whether any joint ends the step at a stop, when the step found out.
        The thresholds are set (:meth:`_limit_thresholds`)."""
        lo, hi = self._lo_tol, self._hi_tol
        was_at = self._was_at  # None: no joint was at a stop
        if at_stop is False:
            self._was_at = None
            if was_at is None:
                return self._zeros
            at = was_at
        else:
            at_after = (after.q <= lo) | (after.q >= hi)
            self._was_at = at_after if at_after.any() else None
            if self._was_at is None and was_at is None:
                return self._zeros
            at = at_after if was_at is None else at_after | was_at
        return self._stop_torque(q, dq, after.dq, tau_applied, at)

    def _stop_torque(
        self,
        q: np.ndarray,
        dq: np.ndarray,
        dq_after: np.ndarray,
        tau_applied: np.ndarray,
        at: np.ndarray,
        force_W: np.ndarray | None = None,
    ) -> np.ndarray:
        """ID(q, q̇, (q̇_after − q̇)/dt) − τ_applied − Jᵀ f_ext on the joints ``at`` a stop
        (f_ext: ``force_W`` [N] on the end-effector frame if given, else the plant's force)."""
        ddq = (dq_after - dq) / self.time_step
        zero = [0.0] * len(self._movable)
        full_dq, full_ddq = list(zero), list(zero)
        for k, i in enumerate(self._arm_in_movable):
            full_dq[i], full_ddq[i] = float(dq[k]), float(ddq[k])
        tau = np.array(
            self._p.calculateInverseDynamics(self.body, self._full(q), full_dq, full_ddq)
        )[self._arm_in_movable]
        residual = tau - tau_applied
        if force_W is not None and not force_W.any():
            force_W = None  # no force in this step: Jᵀ·0 changes nothing
        pushed = self._force if force_W is None else (self._ee_link, force_W)
        if pushed is not None:
            link, force = pushed
            lin, _ = self._p.calculateJacobian(
                self.body, link, [0.0, 0.0, 0.0], self._full(q), zero, zero
            )
            residual = residual - np.array(lin)[:, self._arm_in_movable].T @ force
        return np.where(at, residual, 0.0)

    # ------------------------------------------------------------------ compiled loops
    def compiled_engine(self) -> LoopAccess | str:
        """What :mod:`kinodyn.loop.compiled` needs to step this plant (its ``engine`` a
        :class:`~kinodyn.plants.c_api.bullet.BulletEngine`), or why it cannot.

        A loop that uses it steps this plant's engine directly and must then call
        :meth:`advanced_by`.
        """
        if self._p is None:
            return "the plant is closed"
        if self._force is not None:
            return (
                "a force set with set_external_force is applied (the compiled loop takes "
                "forces as a schedule: run_closed_loop's external_force)"
            )
        engine = self._bullet_engine()
        if isinstance(engine, str):
            return engine
        armature, friction = (
            self.joints.loop_arrays(self.nq)
            if self.joints is not None
            else (np.zeros(0), np.zeros((0, self.nq)))
        )
        state = self.state()
        return LoopAccess(
            engine,
            self.effort_limit.copy(),
            self._b.copy(),
            self.time_step,
            state.q.copy(),
            state.dq.copy(),
            np.array([0.0, 0.0, self.gravity_z]),
            armature,
            friction,
        )

    def advanced_by(self, steps: StepsTaken) -> tuple[PlantState, np.ndarray]:
        """Account for the steps a compiled loop took on this plant's engine: time moves on,
        cached reads are dropped, the last torques are kept in ``last_tau_*``.

        Returns the state the engine is now in and τ_limit [N·m] of each step, (steps, nq), as
        :meth:`step` would have measured it (see the module docstring)."""
        self._check_open()
        q, dq, forces_W = steps.q, steps.dq, steps.forces_W
        n_steps = len(q)
        for _ in range(n_steps):  # as the Python loop adds it, tick by tick
            self._t += self.time_step
        self._fresh, self._q, self._dq = None, None, None
        state = self.state()
        tau_limit = np.zeros((n_steps, self.nq))
        if n_steps == 0:
            return state, tau_limit
        self.last_tau_cmd = steps.tau_cmd[-1].copy()
        self.last_tau_motor = steps.tau_motor[-1].copy()
        self.last_tau_applied = steps.tau_applied[-1].copy()
        q_after = np.vstack([q[1:], state.q[None]])
        dq_after = np.vstack([dq[1:], state.dq[None]])
        self._limit_thresholds()
        lo, hi = self._lo_tol, self._hi_tol
        at_after: np.ndarray = (q_after <= lo) | (q_after >= hi)  # (steps, nq)
        any_after = np.asarray(at_after.any(axis=1))
        first = self._was_at is not None and bool(self._was_at.any())
        any_before = np.concatenate([[first], any_after[:-1]])
        for k in np.flatnonzero(any_after | any_before):
            was_at = self._was_at if k == 0 else at_after[k - 1]
            at = at_after[k] if was_at is None else at_after[k] | was_at
            if at.any():
                f = None if forces_W is None else forces_W[k]
                tau_limit[k] = self._stop_torque(
                    q[k], dq[k], dq_after[k], steps.tau_applied[k], at, f
                )
        self._was_at = at_after[-1] if at_after[-1].any() else None
        return state, tau_limit

    def set_external_force(self, force_W: object | None, frame: str | None = None) -> None:
        """Push the origin of ``frame`` (the end-effector frame when ``None``) with ``force_W``
        [N] (world axes), shape (3,).

        The force is held for every following step until changed; ``None`` removes it.
        """
        if force_W is None:
            self._force = None
            return
        link = self._ee_link if frame is None else self.link_index(frame)
        self._force = (link, check_array("force_W", force_W, (3,)))

    # ------------------------------------------------------------------ queries for tests
    def frame_position(self, frame: str | None = None) -> np.ndarray:
        """p_WF as PyBullet computes it [m], shape (3,) (the end-effector frame when ``None``)."""
        link = self._ee_link if frame is None else self.link_index(frame)
        return np.array(self._p.getLinkState(self.body, link, computeForwardKinematics=True)[4])

    @property
    def movable_joint_count(self) -> int:
        """How many movable joints PyBullet's whole-body calls take (arm and others)."""
        return len(self._movable)

    @property
    def arm_in_movable(self) -> list[int]:
        """Positions of the arm joints among PyBullet's movable joints."""
        return list(self._arm_in_movable)

    def full_joint_vector(self, x: object) -> list[float]:
        """An arm vector (nq,) extended to every movable joint (the others at their held
        position), as PyBullet's whole-body calls take it."""
        return self._full(check_array("x", x, (self.nq,)))

    def _full(self, x: np.ndarray) -> list[float]:
        full = np.full(len(self._movable), self.finger_position)
        full[self._arm_in_movable] = x
        return full.tolist()

    def translational_jacobian(self, q: object, frame: str | None = None) -> np.ndarray:
        """PyBullet's ``calculateJacobian``, arm columns, (3, nq); resets the plant to ``q``.

        PyBullet takes the point in the link's centre-of-mass frame: this is the Jacobian of the
        link frame origin only for links whose inertial origin is the frame origin, such as the
        massless ``panda_hand_tcp`` (what the tests compare).
        """
        q = check_array("q", q, (self.nq,))
        self.reset(q)
        zero = [0.0] * len(self._movable)
        link = self._ee_link if frame is None else self.link_index(frame)
        lin, _ = self._p.calculateJacobian(
            self.body, link, [0.0, 0.0, 0.0], self._full(q), zero, zero
        )
        return np.array(lin)[:, self._arm_in_movable]

    def inverse_dynamics(self, q: object, dq: object, ddq: object) -> np.ndarray:
        """PyBullet's ``calculateInverseDynamics``, arm joints [N·m], shape (nq,)."""
        args = [
            self._full(check_array(n, v, (self.nq,)))
            for n, v in (("q", q), ("dq", dq), ("ddq", ddq))
        ]
        args[1] = [0.0 if i not in self._arm_in_movable else v for i, v in enumerate(args[1])]
        args[2] = [0.0 if i not in self._arm_in_movable else v for i, v in enumerate(args[2])]
        tau = self._p.calculateInverseDynamics(self.body, *args)
        return np.array(tau)[self._arm_in_movable]

    def mass_matrix(self, q: object) -> np.ndarray:
        """PyBullet's ``calculateMassMatrix``, arm block [kg·m²], shape (nq, nq)."""
        q = check_array("q", q, (self.nq,))
        M = np.array(self._p.calculateMassMatrix(self.body, self._full(q)))
        idx = np.array(self._arm_in_movable)
        return M[np.ix_(idx, idx)]

    def probe(self, q: object) -> PlantProbe:
        """End-effector position, G(q) and M(q) as PyBullet computes them; resets the plant to
        ``q`` at rest (for :func:`~kinodyn.plants.check_plant_matches_model`)."""
        q = check_array("q", q, (self.nq,))
        self.reset(q)
        zero = np.zeros(self.nq)
        return PlantProbe(
            self.frame_position(), self.inverse_dynamics(q, zero, zero), self.mass_matrix(q)
        )

    # ------------------------------------------------------------------ pictures
    def _scene(self) -> tuple[Any, int]:
        """(client, body) that pictures are drawn from, the arm posed as the simulated one.

        In a window that is the physics client. Headless it is a second client, made on the
        first call, with the arm's visual shapes only (no collision shapes, never stepped; the
        floor if the plant has one): the simulation never sees it, so taking pictures cannot
        change a run.
        """
        self._check_open()
        if self._view is None:
            with quiet_c_output():
                view = _Client(connection_mode=pybullet.DIRECT)
            body = self._load_arm(view, pybullet.URDF_IGNORE_COLLISION_SHAPES)
            if self._floor:
                view.loadURDF(str(URDF_DIR / "floor.urdf"), useFixedBase=True)
            self._view = (view, body)
        view, body = self._view
        if view is not self._p:
            for j, s in zip(self._movable, self._p.getJointStates(self.body, self._movable)):
                view.resetJointState(body, j, s[0], 0.0)
        return view, body

    def set_arm_color(self, rgba: Sequence[float]) -> None:
        """Colour every link of the robot ``rgba`` (0-1 each) in pictures."""
        color = check_array("rgba", rgba, (4,)).tolist()
        view, body = self._scene()
        for link in [-1, *range(view.getNumJoints(body))]:
            view.changeVisualShape(body, link, rgbaColor=color)

    def show_marker(self, p_W: object, color: Sequence[float] = (0.9, 0.1, 0.1, 0.8)) -> None:
        """Place the goal marker (``urdf/goal_marker.urdf``, visual only) at ``p_W`` [m]."""
        pos = check_array("p_W", p_W, (3,)).tolist()
        view, _ = self._scene()
        if self._marker is None:
            self._marker = view.loadURDF(str(URDF_DIR / "goal_marker.urdf"), pos, useFixedBase=True)
        view.resetBasePositionAndOrientation(self._marker, pos, [0, 0, 0, 1])
        view.changeVisualShape(self._marker, -1, rgbaColor=list(color))

    def camera_image(
        self,
        width: int = 640,
        height: int = 480,
        *,
        target: Sequence[float] = (0.3, 0.0, 0.4),
        distance: float = 1.6,
        yaw: float = 50.0,
        pitch: float = -25.0,
        fov: float = 45.0,
    ) -> np.ndarray:
        """An RGB picture from a virtual camera (TinyRenderer, works headless), (height, width, 3).

        ``yaw`` and ``pitch`` are in degrees, ``distance`` in metres, ``target`` in world axes.
        """
        self._check_open()
        width = check_positive_int("width", width)
        height = check_positive_int("height", height)
        if width > 4096 or height > 4096:
            raise InvalidInputError(
                f"camera image: at most 4096 x 4096 pixels, received {width} x {height}"
            )
        for name, value in (("distance", distance), ("fov", fov)):
            check_scalar(name, value, low=0.0, low_inclusive=False)
        p, _ = self._scene()
        view = p.computeViewMatrixFromYawPitchRoll(list(target), distance, yaw, pitch, 0.0, 2)
        proj = p.computeProjectionMatrixFOV(fov, width / height, 0.05, 10.0)
        _, _, rgba, _, _ = p.getCameraImage(
            width,
            height,
            view,
            proj,
            renderer=pybullet.ER_TINY_RENDERER,
            lightDirection=[1.0, 1.0, 2.0],
            shadow=0,
        )
        return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()

    # ------------------------------------------------------------------ lifetime
    @property
    def client(self) -> Any:
        """The underlying ``BulletClient`` (for users who need raw PyBullet). Headless
        (``mode="direct"``) its arm has no visual shapes: pictures come from a separate client
        (:meth:`camera_image`)."""
        return self._p

    def close(self) -> None:
        """Disconnect from the physics server (idempotent)."""
        view = getattr(self, "_view", None)
        if view is not None and view[0] is not getattr(self, "_p", None):
            with contextlib.suppress(Exception):
                view[0].disconnect()
        self._view = None
        self._c_engine = "the plant is closed"
        if getattr(self, "_p", None) is not None:
            with contextlib.suppress(Exception):
                self._p.disconnect()
            self._p = None  # type: ignore[assignment]

    def __enter__(self) -> PyBulletPlant:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        # a Ctrl-C or SIGTERM arriving while the collector runs this would be printed as
        # "Exception ignored in __del__" and lost; the handler has already recorded it
        with contextlib.suppress(Exception, KeyboardInterrupt):
            self.close()


@jit
def torque_path_and_step(
    bullet, tau_cmd, effort_limit, damping, dq, phi, f, q, dq_after, lower, upper
):  # type: ignore[no-untyped-def]
    """A PyBullet plant's usual step in one compiled call: the torque path
    (:mod:`kinodyn.plants.torque_path`: τ_motor, then τ_applied at the velocity ``dq``
    [rad/s] before the step), then :func:`~kinodyn.plants.c_api.bullet.step_and_find_stops`
    without a force (``f`` unused) (the state after it into ``q``, ``dq_after``); returns
    (τ_motor, τ_applied [N·m], whether a joint ends the step at or beyond ``lower`` or
    ``upper``)."""
    tau_motor = motor_torque(tau_cmd, effort_limit)
    tau_applied = joint_torque(tau_motor, damping, dq, phi)
    at_stop = step_and_find_stops(bullet, tau_applied, f, False, q, dq_after, lower, upper)
    return tau_motor, tau_applied, at_stop

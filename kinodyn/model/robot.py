"""The robot model: a URDF read by Pinocchio, reduced to the arm's joints.

Pure kinematics and dynamics, no simulator. Frames follow the monogram notation: ``X_WF`` is
the pose of frame F in the world W, ``p_WF`` its origin in W [m], and ``J_WF_W`` the Jacobian
of F's spatial velocity expressed in W axes at F's origin (Pinocchio's LOCAL_WORLD_ALIGNED):
rows 0-2 linear velocity [m/s per rad/s], rows 3-5 angular velocity [rad/s per rad/s].
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from .._validation import check_array, check_scalar
from ..errors import FrameNotFoundError, InvalidInputError, URDFNotFoundError
from .arms import PANDA_ARM_JOINTS, PANDA_EE_FRAME, PANDA_READY_Q

#: Default end-effector frame (the default robot's).
DEFAULT_EE_FRAME = PANDA_EE_FRAME
_ROBOTS_REL = Path("example-robot-data/robots")
_PANDA_URDF_REL = _ROBOTS_REL / "panda_description/urdf/panda.urdf"

__all__ = ["PANDA_ARM_JOINTS", "PANDA_READY_Q", "JointLimits", "RobotModel", "resolve_urdf"]


def find_share_dir() -> Path:
    """The ``share`` folder holding ``example-robot-data`` (package:// paths resolve from it).

    Raises:
        URDFNotFoundError: example-robot-data is not installed.
    """
    candidates: list[Path] = []
    try:
        dist = metadata.distribution("example-robot-data")
        candidates.append(Path(str(dist.locate_file("cmeel.prefix/share"))))
    except metadata.PackageNotFoundError:
        pass
    candidates += [Path(p) / "cmeel.prefix" / "share" for p in sys.path if p]
    candidates += [Path(sys.prefix) / "share", Path("/opt/openrobots/share")]
    for share in candidates:
        if (share / _PANDA_URDF_REL).is_file():
            return share
    raise URDFNotFoundError(
        "the Panda URDF of example-robot-data was not found (looked for "
        f"{_PANDA_URDF_REL} under {len(candidates)} folders); install it with "
        "`pip install example-robot-data` or pass urdf_path= explicitly"
    )


def panda_urdf_path() -> Path:
    """Path of the Panda URDF shipped by example-robot-data (no network needed)."""
    return find_share_dir() / _PANDA_URDF_REL


def resolve_urdf(urdf_path: str | Path | None) -> Path:
    """Return an existing URDF path (the Panda's when ``None``).

    Raises:
        URDFNotFoundError: the file does not exist or is not a file.
    """
    if urdf_path is None:
        return panda_urdf_path()
    import os

    if isinstance(urdf_path, str) and urdf_path.startswith("package://"):
        rest = urdf_path[len("package://") :]
        path = find_share_dir() / _ROBOTS_REL / rest
        if not path.is_file():
            raise URDFNotFoundError(
                f"{urdf_path!r}: no {rest} in example-robot-data's robots folder "
                f"({find_share_dir() / _ROBOTS_REL})"
            )
        return path.resolve()

    if not isinstance(urdf_path, (str, os.PathLike)):
        raise InvalidInputError(
            f"urdf_path: expected a path (str or pathlib.Path) or None, received "
            f"{type(urdf_path).__name__} {urdf_path!r}"[:200]
        )
    path = Path(urdf_path).expanduser()
    if not path.is_file():
        raise URDFNotFoundError(
            f"URDF file {str(path)!r} does not exist (received urdf_path={str(urdf_path)!r}); "
            "pass the path of a readable .urdf file, or None for the Panda"
        )
    return path.resolve()


@dataclass(frozen=True)
class JointLimits:
    """Joint limits read from the URDF, each of shape (nq,).

    Attributes:
        lower: lower position limits [rad].
        upper: upper position limits [rad].
        velocity: velocity limits [rad/s].
        effort: torque limits [N·m].
    """

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray

    def __post_init__(self) -> None:
        for name in ("lower", "upper", "velocity", "effort"):
            arr = np.array(getattr(self, name), dtype=np.float64)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    def contains(self, q: np.ndarray, tol: float = 0.0) -> bool | np.ndarray:
        """Whether ``q`` (shape (nq,) or (N, nq)) is inside [lower - tol, upper + tol]."""
        q = np.asarray(q)
        inside = (q >= self.lower - tol) & (q <= self.upper + tol)
        return bool(inside.all()) if q.ndim == 1 else np.asarray(inside.all(axis=-1))


def _chain_joints(model: pin.Model, frame: str) -> tuple[str, ...]:
    """Names of the movable joints from the root to ``frame``, base to tip."""
    jid = model.frames[model.getFrameId(frame)].parentJoint
    chain = []
    while jid > 0:
        if model.joints[jid].nv > 0:
            chain.append(model.names[jid])
        jid = model.parents[jid]
    return tuple(reversed(chain))


class RobotModel:
    """A fixed-base arm built from a URDF with Pinocchio; joints not in the arm are locked.

    Args:
        urdf_path: URDF file (``package://NAME/...`` resolves in example-robot-data); ``None``
            for the default robot (the Panda of example-robot-data).
        ee_frame: default frame for end-effector queries. ``None``: the default robot's
            (``panda_hand_tcp``) when the URDF has it, else the URDF's last frame.
        arm_joints: names of the actuated joints, base to tip. ``None``: every movable joint
            on the chain from the root to ``ee_frame`` (other joints, such as fingers, are
            locked).
        locked_positions: positions of the other joints [rad or m], 0 where not given.
        ready: the ready posture [rad], (nq,). ``None``: the Panda's for the Panda's joints,
            else mid-range of the limits.

    Raises:
        URDFNotFoundError: the URDF does not exist.
        FrameNotFoundError: ``ee_frame`` is not a frame of the model.
        InvalidInputError: an arm joint is missing from the URDF.

    Example:
        >>> robot = RobotModel()
        >>> p_WE = robot.position(robot.q_ready)  # [m]
        >>> p_WE[[0, 2]].round(3).tolist()  # x and z; y is 0 (to rounding, -0.0)
        [0.307, 0.487]
    """

    def __init__(
        self,
        urdf_path: str | Path | None = None,
        *,
        ee_frame: str | None = None,
        arm_joints: Sequence[str] | None = None,
        locked_positions: Mapping[str, float] | None = None,
        ready: object | None = None,
    ) -> None:
        self.urdf_path = resolve_urdf(urdf_path)
        try:
            full = pin.buildModelFromUrdf(str(self.urdf_path))
        except Exception as exc:  # Pinocchio raises plain RuntimeError / ValueError
            # a URDF that does not parse is bad input (urdfdom also prints its reasons, such
            # as a mass that is not a number, on stderr above this line)
            raise InvalidInputError(
                f"Pinocchio could not parse {self.urdf_path}: {str(exc).strip()[:200]}"
            ) from None
        _check_inertias(full, self.urdf_path)
        if ee_frame is None:
            ee_frame = (
                DEFAULT_EE_FRAME if full.existFrame(DEFAULT_EE_FRAME) else full.frames[-1].name
            )
        if not isinstance(ee_frame, str) or not full.existFrame(ee_frame):
            raise FrameNotFoundError(str(ee_frame), [f.name for f in full.frames])
        if arm_joints is None:
            arm_joints = _chain_joints(full, ee_frame)
        if isinstance(arm_joints, str) or not all(isinstance(j, str) for j in arm_joints):
            raise InvalidInputError(
                f"arm_joints: expected a list of joint names, received {arm_joints!r}"[:200]
            )
        if len(arm_joints) == 0:
            raise InvalidInputError("arm_joints: expected at least one joint name, received []")
        names = list(full.names)[1:]
        missing = [j for j in arm_joints if j not in names]
        if missing:
            raise InvalidInputError(
                f"arm joints {missing} are not in {self.urdf_path.name}; its joints are {names}"
            )
        locked_positions = dict(locked_positions or {})
        unknown = sorted(set(locked_positions) - set(names))
        if unknown:
            raise InvalidInputError(
                f"locked_positions names unknown joints {unknown}; joints: {names}"
            )
        for name, value in locked_positions.items():
            check_scalar(f"locked_positions[{name!r}]", value, unit="rad or m")  # finite
        q_full = pin.neutral(full)
        lock_ids = []
        for name in names:
            if name in arm_joints:
                continue
            jid = full.getJointId(name)
            lock_ids.append(jid)
            if name in locked_positions:
                q_full[full.joints[jid].idx_q] = float(locked_positions[name])
        self.locked_positions = {
            n: float(q_full[full.joints[full.getJointId(n)].idx_q])
            for n in names
            if n not in arm_joints
        }
        self.model = pin.buildReducedModel(full, lock_ids, q_full) if lock_ids else full
        if list(self.model.names)[1:] != list(arm_joints):
            raise InvalidInputError(
                f"arm_joints must be listed base to tip as in the URDF; the model orders them "
                f"{list(self.model.names)[1:]}"
            )
        if self.model.nq != self.model.nv:
            odd = [
                self.model.names[j]
                for j in range(1, self.model.njoints)
                if self.model.joints[j].nq != self.model.joints[j].nv
            ]
            raise InvalidInputError(
                f"{self.urdf_path.name}: joints {odd} are continuous (angle stored as cos/sin, "
                "nq != nv); kinodyn supports revolute and prismatic joints with limits: give "
                'them <limit lower=... upper=...> and type="revolute" in a copy of the URDF'
            )
        self.data = self.model.createData()
        self.joint_names: tuple[str, ...] = tuple(arm_joints)
        self.nq: int = self.model.nq
        self.limits = JointLimits(
            lower=self.model.lowerPositionLimit.copy(),
            upper=self.model.upperPositionLimit.copy(),
            velocity=self.model.velocityLimit.copy(),
            effort=self.model.effortLimit.copy(),
        )
        self._frame_ids: dict[str, int] = {}
        self.ee_frame = ee_frame
        self._ee_id = self.frame_id(ee_frame)
        self._zero = np.zeros(self.nq)
        if ready is None:
            ready = (
                PANDA_READY_Q
                if self.joint_names == PANDA_ARM_JOINTS
                else 0.5 * (self.limits.lower + self.limits.upper)
            )
        self._ready = check_array("ready", ready, (self.nq,))
        self._ready.setflags(write=False)

    # ------------------------------------------------------------------ frames and postures
    @cached_property
    def frame_names(self) -> tuple[str, ...]:
        """Names of every frame in the model."""
        return tuple(f.name for f in self.model.frames)

    def frame_id(self, name: str | None = None) -> int:
        """Pinocchio index of frame ``name`` (the end-effector frame when ``None``).

        Raises:
            FrameNotFoundError: the name is not a frame; the message lists the valid names.
        """
        if name is None:
            return self._ee_id
        fid = self._frame_ids.get(name)
        if fid is None:
            if not isinstance(name, str) or not self.model.existFrame(name):
                raise FrameNotFoundError(str(name), self.frame_names)
            fid = self._frame_ids[name] = self.model.getFrameId(name)
        return fid

    @property
    def q_ready(self) -> np.ndarray:
        """The ready posture [rad], shape (nq,) (a copy): as given, the Panda's for the Panda,
        or mid-range of the limits."""
        return self._ready.copy()

    def check_q(self, q: object, name: str = "q") -> np.ndarray:
        """Validate a joint vector: finite, shape (nq,). Returns a float64 copy."""
        return check_array(name, q, (self.nq,))

    def random_configurations(
        self, rng: np.random.Generator, n: int, margin: float = 0.0
    ) -> np.ndarray:
        """``n`` configurations uniform inside the limits shrunk by ``margin`` [rad], (n, nq)."""
        check_scalar("margin", margin, low=0.0, unit="rad")
        low, high = self.limits.lower + margin, self.limits.upper - margin
        return rng.uniform(low, high, size=(n, self.nq))

    # ------------------------------------------------------------------ kinematics
    def pose(self, q: object, frame: str | None = None) -> np.ndarray:
        """X_WF: homogeneous pose of ``frame`` in the world, shape (4, 4), metres."""
        q = self.check_q(q)
        fid = self.frame_id(frame)
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[fid].homogeneous.copy()

    def position(self, q: object, frame: str | None = None) -> np.ndarray:
        """p_WF: position of ``frame``'s origin in the world [m], shape (3,)."""
        q = self.check_q(q)
        fid = self.frame_id(frame)
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[fid].translation.copy()

    def jacobian(self, q: object, frame: str | None = None) -> np.ndarray:
        """J_WF_W: frame Jacobian in LOCAL_WORLD_ALIGNED, shape (6, nq), linear rows first."""
        q = self.check_q(q)
        fid = self.frame_id(frame)
        return pin.computeFrameJacobian(self.model, self.data, q, fid, pin.LOCAL_WORLD_ALIGNED)

    def translational_jacobian(self, q: object, frame: str | None = None) -> np.ndarray:
        """Rows 0-2 of :meth:`jacobian`: d p_WF / d q [m/rad], shape (3, nq)."""
        return self.jacobian(q, frame)[:3].copy()

    def position_and_jacobian(
        self, q: object, frame: str | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """(p_WF, J_WF_W[:3]) from one kinematics pass, shapes (3,) and (3, nq)."""
        q = self.check_q(q)
        return self._position_jacobian(q, self.frame_id(frame))

    def ee_position_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(p_WE [m], the first three rows of J_WE_W [m/rad]) of the end-effector frame, shapes (3,) and (3, nq).

        The closed loop's per-tick call: ``q`` is trusted (float64, shape (nq,)), not checked.
        """
        return self._position_jacobian(q, self._ee_id)

    def ee_kinematics(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(p_WE [m] (3,), R_WE (3, 3), J_WE_W [m/rad; rad/rad] (6, nq), linear rows first) of
        the end-effector frame from one kinematics pass; ``q`` trusted as in
        :meth:`ee_position_jacobian`."""
        fid = self._ee_id
        J = pin.computeFrameJacobian(self.model, self.data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        pin.updateFramePlacement(self.model, self.data, fid)
        X = self.data.oMf[fid]
        return X.translation.copy(), X.rotation.copy(), J

    def ee_pose_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(X_WE [m] (4, 4), J_WE_W [m/rad; rad/rad] (6, nq), linear rows first) of the
        end-effector frame from one kinematics pass, the default loop's per-tick call; ``q``
        trusted as in :meth:`ee_position_jacobian`."""
        fid = self._ee_id
        J = pin.computeFrameJacobian(self.model, self.data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        return pin.updateFramePlacement(self.model, self.data, fid).homogeneous, J

    def _position_jacobian(self, q: np.ndarray, fid: int) -> tuple[np.ndarray, np.ndarray]:
        """Unchecked fast path for controllers and IK (``q`` already validated)."""
        J = pin.computeFrameJacobian(self.model, self.data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        pin.updateFramePlacement(self.model, self.data, fid)
        return self.data.oMf[fid].translation.copy(), J[:3]

    def _pose_jacobian(self, q: np.ndarray, fid: int) -> tuple[np.ndarray, np.ndarray]:
        """Unchecked (X_WF (4, 4), J_WF_W (6, nq)) from one pass."""
        J = pin.computeFrameJacobian(self.model, self.data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        pin.updateFramePlacement(self.model, self.data, fid)
        return self.data.oMf[fid].homogeneous.copy(), J

    # ------------------------------------------------------------------ dynamics
    def gravity(self, q: object) -> np.ndarray:
        """G(q) = RNEA(q, 0, 0): joint torques that hold the arm still [N·m], shape (nq,)."""
        q = self.check_q(q)
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def mass_matrix(self, q: object) -> np.ndarray:
        """M(q): joint-space inertia [kg·m²], shape (nq, nq), symmetric positive definite."""
        q = self.check_q(q)
        from .linalg import symmetric_from_upper  # (numba loads only if M is asked for)

        return symmetric_from_upper(pin.crba(self.model, self.data, q))

    def nonlinear_effects(self, q: object, dq: object) -> np.ndarray:
        """C(q, q̇)q̇ + G(q): Coriolis, centrifugal and gravity torques [N·m], shape (nq,)."""
        q = self.check_q(q)
        dq = self.check_q(dq, "dq")
        return pin.nonLinearEffects(self.model, self.data, q, dq).copy()

    def inverse_dynamics(self, q: object, dq: object, ddq: object) -> np.ndarray:
        """RNEA: τ = M(q)q̈ + C(q, q̇)q̇ + G(q) [N·m], shape (nq,)."""
        q = self.check_q(q)
        dq = self.check_q(dq, "dq")
        ddq = self.check_q(ddq, "ddq")
        return pin.rnea(self.model, self.data, q, dq, ddq).copy()

    def __repr__(self) -> str:
        return f"RobotModel({self.urdf_path.name!r}, nq={self.nq}, ee_frame={self.ee_frame!r})"


def _check_inertias(model: Any, urdf: Path) -> None:
    """Every body a physical one before any engine sees it: a finite mass ≥ 0 [kg] and, for a
    body with mass, a finite rotational inertia about its centre of mass [kg·m²] that is
    positive definite with principal moments obeying the triangle inequality (I₁ ≤ I₂ + I₃).
    A merged body's inertia (Pinocchio merges fixed links) is checked as merged.

    Raises:
        InvalidInputError: the first body that is not, named with its numbers.
    """
    _check_urdf_numbers(urdf)
    for joint_id in range(1, model.njoints):
        inertia = model.inertias[joint_id]
        name = model.names[joint_id]
        # (finite masses >= 0 and finite entries: checked in the file above, so the merged
        # bodies' sums are too)
        if float(inertia.mass) == 0.0:
            continue
        I_c = np.asarray(inertia.inertia, dtype=float)
        moments = np.linalg.eigvalsh((I_c + I_c.T) / 2.0)
        scale = max(float(np.abs(moments).max()), 1e-12)
        if moments[0] <= -1e-9 * scale or moments[2] > moments[0] + moments[1] + 1e-9 * scale:
            raise InvalidInputError(
                f"{urdf}: the body moved by joint {name!r} has principal moments "
                f"{np.round(moments, 9).tolist()} kg·m²: not a rigid body's (each must be >= 0 "
                "and at most the sum of the other two)"
            )


def _check_urdf_numbers(urdf: Path) -> None:
    """The URDF's own ``<inertial>`` numbers, as an engine reads them: urdfdom drops an inertial
    it cannot parse (a mass of "nan": Pinocchio then sees a massless link) where PyBullet reads
    NaN, so the text is checked too: every mass and inertia entry a finite number, masses ≥ 0."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(urdf).getroot()
    except (ET.ParseError, OSError) as exc:
        raise InvalidInputError(f"{urdf}: not a readable URDF ({exc})") from None
    for link in root.iter("link"):
        for inertial in link.findall("inertial"):
            entries = [("mass", m.get("value")) for m in inertial.findall("mass")]
            for tensor in inertial.findall("inertia"):
                entries += [(k, tensor.get(k)) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")]
            for key, text in entries:
                try:
                    value = float(text or "")
                except ValueError:
                    value = math.nan
                if not math.isfinite(value) or (key == "mass" and value < 0.0):
                    raise InvalidInputError(
                        f"{urdf}: link {link.get('name')!r} has {key} = {text!r} (expected a "
                        f"finite number{', >= 0' if key == 'mass' else ''})"
                    )

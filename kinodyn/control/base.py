"""What every controller reads and declares: the measured arm state, the reference at one tick,
and the spec by which a controller is found by name in a config.

Controllers are small pure objects: ``torque(state, reference) -> τ [N·m]``. They hold a
:class:`~kinodyn.model.robot.RobotModel` (for G(q), M(q), Jacobians) but never a simulator handle.

A controller **declares** (as class attributes):

- ``Gains``: a frozen dataclass of its gains, fields with units in the docstring, validated in
  ``__post_init__``. It is the controller's config schema: the ``[controller]`` table of an
  experiment is read into it strictly (a misspelt key is an error naming the valid keys).
- ``reference``: ``"joint"`` (it follows q_d, q̇_d, q̈_d) or ``"cartesian"`` (it follows
  the hand's p_d, ṗ_d, p̈_d and, if it controls the full pose, R_d, ω_d, ω̇_d): which plan a
  tracking experiment builds for it.
- optionally ``from_gains(robot, gains)`` (a classmethod); otherwise ``cls(robot, gains)``
  builds it.

A class that declares these can be named in a TOML as ``type = "package.module:Name"`` or
registered with :func:`register_controller`, and is then treated exactly like a built-in.

The built-ins also have ``compiled() -> (kernel, gains)``: a numba-compiled mirror of their
``torque`` for :mod:`kinodyn.loop.compiled` (tested equal to it); a controller without one runs
in the Python loop.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, NamedTuple, Protocol

import numpy as np

from ..errors import ConfigError
from ..model.robot import RobotModel
from ..registry import Registry

ReferenceSpace = Literal["joint", "cartesian"]


class ArmState(NamedTuple):
    """Measured state, with the end-effector kinematics computed once per tick.

    Attributes:
        t: time [s].
        q: joint positions [rad], (n,).
        dq: joint velocities [rad/s], (n,).
        p_WE: end-effector position in world [m], (3,).
        v_WE: end-effector linear velocity in world [m/s], (3,) = J_WE q̇.
        J_WE: translational rows of J_WE_W [m/rad], (3, n).
        R_WE: end-effector orientation (hand axes → world axes), (3, 3).
        w_WE: end-effector angular velocity, world axes [rad/s], (3,).
        J_WE_W: the frame Jacobian in LOCAL_WORLD_ALIGNED, (6, n): rows 0-2 map q̇ to
            v_WE [m/rad], rows 3-5 to w_WE [rad/rad].
    """

    t: float
    q: np.ndarray
    dq: np.ndarray
    p_WE: np.ndarray
    v_WE: np.ndarray
    J_WE: np.ndarray
    R_WE: np.ndarray | None = None
    w_WE: np.ndarray | None = None
    J_WE_W: np.ndarray | None = None

    @classmethod
    def measure(cls, robot: RobotModel, t: float, q: np.ndarray, dq: np.ndarray) -> ArmState:
        """Build the state from joint measurements (q, q̇ assumed validated, float64)."""
        p, R, J = robot.ee_kinematics(q)
        V = J @ dq
        return cls(t, q, dq, p, V[:3], J[:3], R, V[3:], J)

    @property
    def X_WE(self) -> np.ndarray:
        """The hand pose as a homogeneous transform [m], (4, 4)."""
        X = np.eye(4)
        X[:3, :3], X[:3, 3] = self.R_WE, self.p_WE
        return X

    @property
    def V_WE_W(self) -> np.ndarray:
        """The hand's spatial velocity (v_WE, w_WE) [m/s and rad/s], world axes, (6,)."""
        return np.concatenate([self.v_WE, self.w_WE])  # type: ignore[list-item]


class Reference(NamedTuple):
    """Desired motion at one tick (joint and Cartesian parts; a controller uses what it needs).

    Attributes:
        q: desired joint positions [rad], (n,).
        dq: desired joint velocities [rad/s], (n,).
        ddq: desired joint accelerations [rad/s²], (n,).
        p: desired end-effector position p_WE [m], (3,).
        dp: desired end-effector velocity [m/s], (3,).
        ddp: desired end-effector acceleration [m/s²], (3,) (``None`` where not planned, NaN
            on a joint plan).
        R: desired end-effector orientation R_WE, (3, 3) (``None`` where not planned).
        w: desired angular velocity ω_WE [rad/s], world axes, (3,).
        dw: desired angular acceleration ω̇_WE [rad/s²], world axes, (3,) (NaN on a joint
            plan).
    """

    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    p: np.ndarray
    dp: np.ndarray
    ddp: np.ndarray | None = None
    R: np.ndarray | None = None
    w: np.ndarray | None = None
    dw: np.ndarray | None = None


class Controller(Protocol):
    """The one interface the runner calls."""

    @property
    def robot(self) -> RobotModel:
        """The model the controller computes with."""
        ...

    def torque(self, state: ArmState, reference: Reference) -> np.ndarray:
        """Joint torques to command [N·m], shape (n,)."""
        ...


@dataclass(frozen=True)
class ControllerSpec:
    """A controller as the registry knows it.

    Attributes:
        name: the name configs use (``"impedance"``, or ``"package.module:Name"``).
        gains: the frozen gains dataclass (the ``[controller]`` table's schema).
        reference: ``"joint"`` or ``"cartesian"``: the plan a tracking run builds for it.
        factory: ``(robot, gains) -> controller``.
        description: one line for ``kinodyn list``.
    """

    name: str
    gains: type
    reference: ReferenceSpace
    factory: Callable[[RobotModel, Any], Controller]
    description: str = ""

    def build(self, robot: RobotModel, gains: Any = None) -> Controller:
        """The controller for ``robot`` with ``gains`` (the defaults when ``None``)."""
        return self.factory(robot, self.gains() if gains is None else gains)


def controller_spec(name: str, obj: Any) -> ControllerSpec:
    """Turn what a name points at (a :class:`ControllerSpec`, or a controller class declaring
    ``Gains`` and ``reference``) into a spec, checking the declaration.

    Raises:
        ConfigError: ``obj`` does not declare what a controller must.
    """
    if isinstance(obj, ControllerSpec):
        return obj
    where = f"controller {name!r}"
    gains = getattr(obj, "Gains", None)
    if not (isinstance(gains, type) and dataclasses.is_dataclass(gains)):
        raise ConfigError(
            f"{where}: expected a class with a 'Gains' dataclass attribute (its config schema), "
            f"received {obj!r}"[:300]
        )
    if not gains.__dataclass_params__.frozen:  # type: ignore[attr-defined]
        raise ConfigError(f"{where}: its Gains dataclass must be frozen (@dataclass(frozen=True))")
    reference = getattr(obj, "reference", None)
    if reference not in ("joint", "cartesian"):
        raise ConfigError(
            f"{where}: 'reference' must be 'joint' or 'cartesian' (the plan it follows), "
            f"received {reference!r}"
        )
    if not callable(getattr(obj, "torque", None)):
        raise ConfigError(f"{where}: has no torque(state, reference) method")
    factory = getattr(obj, "from_gains", None) or obj
    doc = (obj.__doc__ or "").strip().splitlines()
    return ControllerSpec(name, gains, reference, factory, doc[0] if doc else "")


def gains_kwargs(gains: Any) -> dict[str, Any]:
    """A gains dataclass as constructor arguments; an empty ``rest_posture`` (the config's
    "the ready pose") becomes ``None`` (the constructors' "the ready pose")."""
    kwargs = dataclasses.asdict(gains)
    if "rest_posture" in kwargs:
        kwargs["rest_posture"] = kwargs["rest_posture"] or None
    return kwargs


#: The controllers by name. Built-ins, anything passed to :func:`register_controller`,
#: ``"package.module:Name"`` and the ``kinodyn.controllers`` entry-point group. The built-ins
#: are registered by :mod:`kinodyn.control`.
CONTROLLERS: Registry[ControllerSpec] = Registry(
    "controller", "kinodyn.controllers", controller_spec
)


def register_controller(name: str, cls: Any, *, replace: bool = False) -> ControllerSpec:
    """Make ``cls`` available as ``type = "<name>"`` in experiment configs."""
    return CONTROLLERS.register(name, cls, replace=replace)


class TorqueRateLimited:
    """A controller whose command changes by at most ``max_rate`` [N·m/s] per tick of
    ``time_step`` [s] (franka_ros's ``saturateTorqueRate``: 1 N·m per 1 ms tick).

    The one stateful piece of the control path: it remembers the last command, so use one
    instance per run. The first tick passes unchanged.
    """

    def __init__(self, inner: Controller, max_rate: float, time_step: float) -> None:
        from .._validation import check_scalar

        self.inner = inner
        self.max_rate = check_scalar("max_torque_rate", max_rate, low=0.0, low_inclusive=False)
        self.time_step = check_scalar("time_step", time_step, low=0.0, low_inclusive=False)
        self._last: np.ndarray | None = None

    @property
    def robot(self) -> RobotModel:
        return self.inner.robot

    def torque(self, state: ArmState, reference: Reference) -> np.ndarray:
        tau = self.inner.torque(state, reference)
        if self._last is not None:
            step = self.max_rate * self.time_step
            tau = self._last + np.clip(tau - self._last, -step, step)
        self._last = tau
        return tau

"""What every controller reads and declares: the measured arm state, the reference at one tick,
the spec by which a controller is found by name in a config, and the thin class that turns a
law into a controller.

A controller is a small pure object: ``torque(state, reference) -> τ [N·m]``. It holds a
:class:`~kinodyn.model.robot.RobotModel` but never a simulator handle. It **declares** (as
class attributes):

- ``Gains``: a frozen dataclass of its gains, fields with units in the docstring, validated in
  ``__post_init__``. It is the controller's config schema: the ``[controller]`` table of an
  experiment is read into it strictly (a misspelt key is an error naming the valid keys).
- ``reference``: ``"joint"`` (it follows q_d, q̇_d, q̈_d) or ``"cartesian"`` (it follows the
  hand's p_d, ṗ_d, p̈_d and, for the full pose, R_d, ω_d, ω̇_d): the plan a tracking run builds.
- optionally ``law``: its **fast path, declared** — a compiled function
  ``law(gains.pack(robot), state, reference) -> τ`` (``kinodyn._numba_cache.jit``), the one
  implementation of its control law. Both loops call it: the default loop with the
  quantities Pinocchio computed (:meth:`ArmState.measure`), the compiled loop
  (:mod:`kinodyn.loop.compiled`) with the arm's compiled chain's. :class:`LawController`
  gives such a class its ``torque`` adapter; the built-ins are all written so.
- optionally ``from_gains(robot, gains)`` (a classmethod); otherwise ``cls(robot, gains)``.

A class that declares these can be named in a TOML as ``type = "package.module:Name"`` or
registered with :func:`register_controller`, and is then treated exactly like a built-in.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar, Literal, NamedTuple, Protocol

import numpy as np
import pinocchio as pin

from .._numba_cache import bound
from .._validation import check_scalar
from ..errors import ConfigError
from ..model.linalg import symmetric_from_upper
from ..model.robot import RobotModel
from ..model.signals import rate_limited
from ..registry import Registry

ReferenceSpace = Literal["joint", "cartesian"]

#: The dynamics terms a law may read beyond the kinematics (the loops compute those it reads):
#: ``"G"`` G(q) [N·m] (n,); ``"M"`` M(q) [kg·m²] (n, n); ``"h"`` C(q, q̇)q̇ + G(q) [N·m] (n,);
#: ``"a_WE_bias"`` J̇q̇ of the hand, [p̈; ω̇] at q̈ = 0 [m/s²; rad/s²], world axes (6,).
QUANTITIES = ("G", "M", "h", "a_WE_bias")


def measured_terms(
    robot: RobotModel,
    q: np.ndarray,
    dq: np.ndarray,
    reads: frozenset[str] | tuple[str, ...] = (),
    data: Any = None,
) -> tuple[np.ndarray, ...]:
    """What Pinocchio gives a tick of the default loop, before the state is assembled: the
    hand pose X_WE (4, 4) and Jacobian J_WE_W (6, n, column-major) from one kinematics pass,
    V_WE = J q̇ (6,) [m/s; rad/s], and G, M, h, a_WE_bias where ``reads`` names them (in
    ``data``, a workspace of ``robot.model``, the robot's own when ``None``), else
    :func:`unread`'s NaN arrays. :meth:`ArmState.measure` and the default loop's compiled tick
    (:mod:`kinodyn.loop.law_tick`) assemble the state from these, so both are this one
    computation."""
    X, J = robot.ee_pose_jacobian(q)
    V = J @ dq
    G, M, h, bias = unread(robot.nq)
    if not reads:
        return X, J, V, G, M, h, bias
    model = robot.model
    data = robot.data if data is None else data
    if "G" in reads:
        G = pin.computeGeneralizedGravity(model, data, q).copy()
    if "M" in reads:
        M = symmetric_from_upper(pin.crba(model, data, q))
    if "h" in reads:
        h = pin.nonLinearEffects(model, data, q, dq).copy()
    if "a_WE_bias" in reads:
        pin.forwardKinematics(model, data, q, dq, _zeros(model.nv))
        a = pin.getFrameClassicalAcceleration(
            model, data, robot.frame_id(), pin.LOCAL_WORLD_ALIGNED
        )
        bias = a.vector  # [linear; angular], a new array
    return X, J, V, G, M, h, bias


@functools.lru_cache(maxsize=8)
def _zeros(n: int) -> np.ndarray:
    """q̈ = 0 for Pinocchio's kinematics with accelerations (read-only, made once per n)."""
    z = np.zeros(n)
    z.setflags(write=False)
    return z


@functools.lru_cache(maxsize=8)
def unread(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """What stands for the dynamics terms a law does not read, for an n-joint arm: NaN arrays
    of their shapes (G, M, h, a_WE_bias), so that a law reading one by mistake gives a
    non-finite torque, which stops the run. M is column-major, as Pinocchio gives it, so that a
    law sees the same array types in both loops."""
    return (
        np.full(n, np.nan),
        np.full((n, n), np.nan, order="F"),
        np.full(n, np.nan),
        np.full(6, np.nan),
    )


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
        G, M, h, a_WE_bias: the dynamics terms of :data:`QUANTITIES`, where the controller
            reads them (``None`` when not computed; NaN arrays, :func:`unread`, inside the
            loops).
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
    G: np.ndarray | None = None
    M: np.ndarray | None = None
    h: np.ndarray | None = None
    a_WE_bias: np.ndarray | None = None

    @classmethod
    def measure(
        cls,
        robot: RobotModel,
        t: float,
        q: np.ndarray,
        dq: np.ndarray,
        reads: frozenset[str] | tuple[str, ...] = (),
        data: Any = None,
    ) -> ArmState:
        """The state from joint measurements (q, q̇ assumed validated, float64): the hand's
        kinematics, and the dynamics terms in ``reads`` (Pinocchio, in ``data``: a workspace of
        ``robot.model``, the robot's own when ``None``); unread terms are NaN (:func:`unread`)."""
        X_WE, J, V, G, M, h, bias = measured_terms(robot, q, dq, reads, data)
        p, R = X_WE[:3, 3].copy(), X_WE[:3, :3].copy()
        return cls(t, q, dq, p, V[:3], J[:3], R, V[3:], J, G, M, h, bias)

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

    def complete(self) -> Reference:
        """This reference with every part present: what was not planned is NaN (a law that
        reads it then gives a non-finite torque, which stops a run with its reason)."""
        nan3 = np.full(3, np.nan)
        return Reference(
            self.q, self.dq, self.ddq, self.p, self.dp,
            nan3 if self.ddp is None else self.ddp,
            np.full((3, 3), np.nan) if self.R is None else self.R,
            nan3 if self.w is None else self.w,
            nan3 if self.dw is None else self.dw,
        )  # fmt: skip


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
        law: its declared fast path (a compiled ``law(packed, state, reference) -> τ``), or
            ``None``: a plain-Python controller, which runs in the default loop only.
    """

    name: str
    gains: type
    reference: ReferenceSpace
    factory: Callable[[RobotModel, Any], Controller]
    description: str = ""
    law: Any = None

    def build(self, robot: RobotModel, gains: Any = None) -> Controller:
        """The controller for ``robot`` with ``gains`` (the defaults when ``None``)."""
        return self.factory(robot, self.gains() if gains is None else gains)


def _is_compiled(fn: Any) -> bool:
    """Whether ``fn`` is a numba-compiled function (a dispatcher: it has ``py_func``)."""
    return callable(fn) and callable(getattr(fn, "py_func", None))


def controller_spec(name: str, obj: Any) -> ControllerSpec:
    """Turn what a name points at (a :class:`ControllerSpec`, or a controller class declaring
    ``Gains`` and ``reference``, and optionally ``law``) into a spec, checking the declaration.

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
    law = getattr(obj, "law", None)
    if law is not None:
        if not _is_compiled(law):
            raise ConfigError(
                f"{where}: its 'law' must be a compiled function (decorate it with "
                f"kinodyn._numba_cache.jit or numba.njit), received {law!r}"[:300]
            )
        if not callable(getattr(gains, "pack", None)):
            raise ConfigError(
                f"{where}: declares a law, so its Gains must have pack(robot) -> the values "
                "the law reads"
            )
    factory = getattr(obj, "from_gains", None) or obj
    doc = (obj.__doc__ or "").strip().splitlines()
    return ControllerSpec(name, gains, reference, factory, doc[0] if doc else "", law)


def plain(value: Any) -> Any:
    """A gain as a frozen dataclass can hold it: arrays and lists become (nested) tuples of
    floats, ``None`` for "not given" becomes ``()``; everything else is kept."""
    if value is None:
        return ()
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return tuple(plain(v) if isinstance(v, (list, tuple, np.ndarray)) else v for v in value)
    return value


class LawController:
    """A controller written as one law: the thin adapter from ``torque(state, reference)`` to
    the declared compiled ``law(packed, state, reference)``.

    A subclass declares ``name``, ``reference``, ``Gains`` (with ``pack(robot)`` and, when the
    law reads dynamics terms, ``reads`` — a subset of :data:`QUANTITIES`) and ``law``.

    Args:
        robot: the model.
        gains: the gains (an instance of ``Gains``); ``None``: the defaults, with ``values``.
        values: gains by name (``ImpedanceController(robot, stiffness=800.0)``), over
            ``gains``; arrays are taken as tuples.

    Attributes:
        gains: the validated gains.
        packed: ``gains.pack(robot)``, the values the law reads (robot-specific: per-joint
            gains, the posture, matrices).
        reads: the dynamics terms the law reads.
    """

    name: ClassVar[str]
    reference: ClassVar[str]
    Gains: ClassVar[type]
    law: ClassVar[Any]

    def __init__(self, robot: RobotModel, gains: Any = None, /, **values: Any) -> None:
        values = {k: plain(v) for k, v in values.items()}
        if gains is None:
            gains = self.Gains(**values)
        elif values:
            gains = dataclasses.replace(gains, **values)
        self.robot = robot
        self.gains = gains
        self.packed = gains.pack(robot)
        self.reads: frozenset[str] = frozenset(getattr(gains, "reads", ()))
        self._data = robot.model.createData()  # its own workspace for the dynamics terms

    @classmethod
    def from_gains(cls, robot: RobotModel, gains: Any) -> LawController:
        return cls(robot, gains)

    def check_reference(self, reference: Reference) -> None:
        """Refuse a reference the law cannot follow (a subclass's hook; nothing by default)."""

    def for_loop(
        self, state: ArmState, reference: Reference
    ) -> Callable[[ArmState, Reference], np.ndarray] | None:
        """``(state, reference) -> τ`` for a loop whose states and references are built as
        ``state`` and ``reference`` are (complete, the same array types every tick): the law
        bound to those types (:func:`kinodyn._numba_cache.bound`), what the default loop
        calls every tick; ``None`` for a subclass with a ``torque`` of its own (which the
        loop then calls)."""
        if type(self).torque is not LawController.torque:
            return None
        law, packed = bound(type(self).law, self.packed, state, reference), self.packed
        return lambda x, r: law(packed, x, r)  # type: ignore[no-any-return]

    def torque(self, state: ArmState, reference: Reference) -> np.ndarray:
        """τ [N·m], (n,): the law at ``state`` (its missing dynamics terms computed here with
        Pinocchio) and ``reference`` (its unplanned parts NaN)."""
        self.check_reference(reference)
        if not _complete(state, self.reads):
            state = ArmState.measure(self.robot, state.t, state.q, state.dq, self.reads,
                                     self._data)  # fmt: skip
        if any(part is None for part in reference):
            reference = reference.complete()
        return type(self).law(self.packed, state, reference)  # type: ignore[no-any-return]


def _complete(state: ArmState, reads: frozenset[str]) -> bool:
    """Whether ``state`` has every part a law reads (a loop's states do; one built by hand may
    lack the orientation, the 6-row Jacobian or a dynamics term, or hold :func:`unread`'s)."""
    if any(part is None for part in state):
        return False
    placeholders = dict(zip(QUANTITIES, unread(len(state.q)), strict=True))
    return not any(getattr(state, k) is placeholders[k] for k in reads)


def gains_kwargs(gains: Any) -> dict[str, Any]:
    """A gains dataclass as keyword arguments for a plain-Python controller's constructor; an
    empty ``rest_posture`` (the config's "the ready pose") becomes ``None``."""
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
    ``time_step`` [s] (franka_ros's ``saturateTorqueRate``: 1 N·m per 1 ms tick), by
    :func:`~kinodyn.model.signals.rate_limited`.

    The one stateful piece of the control path: it remembers the last command, so use one
    instance per run. The first tick passes unchanged.
    """

    def __init__(self, inner: Controller, max_rate: float, time_step: float) -> None:
        self.inner = inner
        self.max_rate = check_scalar("max_torque_rate", max_rate, low=0.0, low_inclusive=False)
        self.time_step = check_scalar("time_step", time_step, low=0.0, low_inclusive=False)
        self._last: np.ndarray | None = None

    @property
    def robot(self) -> RobotModel:
        return self.inner.robot

    @property
    def reads(self) -> frozenset[str]:
        return frozenset(getattr(self.inner, "reads", ()))

    def torque(self, state: ArmState, reference: Reference) -> np.ndarray:
        tau = self.inner.torque(state, reference)
        if self._last is not None:
            tau = rate_limited(tau, self._last, self.max_rate * self.time_step)
        self._last = tau
        return tau

    def for_loop(
        self, state: ArmState, reference: Reference
    ) -> Callable[[ArmState, Reference], np.ndarray] | None:
        """The inner controller's :meth:`LawController.for_loop`, rate-limited (``None`` when
        the inner controller has none)."""
        inner = getattr(self.inner, "for_loop", None)
        if inner is None:
            return None
        law = inner(state, reference)
        if law is None:  # the inner controller's own torque(): the loop calls self.torque
            return None
        step = self.max_rate * self.time_step

        def limited(x: ArmState, r: Reference) -> np.ndarray:
            tau = law(x, r)
            if self._last is not None:
                tau = rate_limited(tau, self._last, step)
            self._last = tau
            return tau

        return limited

"""Joint-space PD with gravity compensation, optionally with inverse-dynamics feedforward.

τ = Kp(θ_d − θ) + Kd(θ̇_d − θ̇) + G(θ)                         (default)
τ = Kp(θ_d − θ) + Kd(θ̇_d − θ̇) + M(θ)θ̈_d + C(θ, θ̇)θ̇ + G(θ)     (feedforward=True)

Gains are a scalar (every joint) or one value per joint. The defaults are generic; the robot
presets (:mod:`kinodyn.model.arms`) and the shipped experiment files give each arm its own, with
the stability margin dt·λ_max(M(q)⁻¹Kd) < 2 of a 1 kHz torque loop in mind.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, ClassVar

import numpy as np
import pinocchio as pin

from .._numba_cache import jit
from .._validation import check_array
from ..errors import InvalidInputError
from ..model.chain import rnea
from ..model.robot import RobotModel
from .base import ArmState, Reference
from .terms import gravity_torque

#: Generic default gains: stiffness [N·m/rad] and damping [N·m·s/rad] of every joint.
DEFAULT_KP = 100.0
DEFAULT_KD = 5.0


@dataclass(frozen=True)
class JointSpaceGains:
    """Gains of :class:`JointSpaceController` (``type = "joint-space"``).

    Attributes:
        kp: stiffness [N·m/rad]: one value for every joint, or one per joint.
        kd: damping [N·m·s/rad]: one value, or one per joint.
        feedforward: add the inverse-dynamics feedforward M q̈_d + C q̇ (else G only).
    """

    kp: float | tuple[float, ...] = DEFAULT_KP
    kd: float | tuple[float, ...] = DEFAULT_KD
    feedforward: bool = False

    def __post_init__(self) -> None:
        for name in ("kp", "kd"):
            value = getattr(self, name)
            arr = check_array(name, value, (None,) if np.ndim(value) else ())
            if np.any(arr < 0):
                raise InvalidInputError(_negative(name, arr))


#: The units of the joint gains, for messages.
_UNITS = {"kp": "N·m/rad", "kd": "N·m·s/rad"}


def _negative(name: str, arr: np.ndarray) -> str:
    """The message refusing a negative joint gain ``name``."""
    return f"{name}: expected >= 0 {_UNITS[name]}, received {arr.tolist()}"


@dataclass(frozen=True, eq=False)
class JointSpaceController:
    """Joint-space PD + G(θ) tracking of q_d (the reference study's question 2).

    Args:
        robot: the model (gravity, and M and C for the feedforward).
        kp: stiffness per joint [N·m/rad], scalar or (n,), >= 0.
        kd: damping per joint [N·m·s/rad], scalar or (n,), >= 0.
        feedforward: add the inverse-dynamics feedforward for tight tracking.
    """

    name: ClassVar[str] = "joint-space"
    reference: ClassVar[str] = "joint"
    Gains: ClassVar[type] = JointSpaceGains

    robot: RobotModel
    kp: Any = DEFAULT_KP
    kd: Any = DEFAULT_KD
    feedforward: bool = False

    def __post_init__(self) -> None:
        n = self.robot.nq
        for name in ("kp", "kd"):
            value = getattr(self, name)
            arr = check_array(name, value, ()) if np.ndim(value) == 0 else value
            arr = np.full(n, float(arr)) if np.ndim(arr) == 0 else arr
            arr = check_array(name, arr, (n,))
            if np.any(arr < 0):
                raise InvalidInputError(_negative(name, arr))
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "_data", self.robot.model.createData())

    @classmethod
    def from_gains(cls, robot: RobotModel, gains: JointSpaceGains) -> JointSpaceController:
        n = robot.nq
        for name in ("kp", "kd"):
            value = getattr(gains, name)
            if np.ndim(value) == 1 and len(value) != n:
                raise InvalidInputError(
                    f"{name}: expected one gain or {n} gains (one per joint of the "
                    f"{n}-joint arm), received {len(value)}"
                )
        return cls(robot, **asdict(gains))

    def compiled(self) -> tuple[Any, np.ndarray]:
        """(:func:`compiled_torque`, its gains vector) for :mod:`kinodyn.loop.compiled`."""
        return compiled_torque, np.concatenate([self.kp, self.kd, [float(self.feedforward)]])

    def torque(self, state: ArmState, reference: Reference) -> np.ndarray:
        m, d = self.robot.model, self._data  # type: ignore[attr-defined]
        if self.feedforward:
            ff = pin.rnea(m, d, state.q, state.dq, reference.ddq)
        else:
            ff = gravity_torque(m, d, state.q)
        return self.kp * (reference.q - state.q) + self.kd * (reference.dq - state.dq) + ff


@jit
def compiled_torque(gains, i, q, dq, p, R, v, w, J, G, dynamics, plan, tau):  # type: ignore[no-untyped-def]
    """:meth:`JointSpaceController.torque` for the compiled loop (a
    :data:`~kinodyn.loop.compiled.Kernel`); ``gains`` are K_p (n), K_d (n), the feedforward
    flag."""
    n = q.shape[0]
    q_d, dq_d, ddq_d = plan[0], plan[1], plan[2]
    ff = G
    if gains[2 * n] != 0.0:  # M q̈_d + C q̇ + G
        ff = np.empty(n)
        rnea(q, dq, np.ascontiguousarray(ddq_d[i]), dynamics, dynamics[6], ff)
    for k in range(n):
        tau[k] = gains[k] * (q_d[i, k] - q[k]) + gains[n + k] * (dq_d[i, k] - dq[k]) + ff[k]

"""What every controller reads: the measured arm state and the reference at one tick.

Controllers are small pure objects: ``torque(state, reference) -> τ [N·m]``. They hold a
:class:`~kinodyn.robot.RobotModel` (for G(q), M(q), Jacobians) but never a simulator handle.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np

from ..robot import RobotModel


class ArmState(NamedTuple):
    """Measured state, with the end-effector kinematics computed once per tick.

    Attributes:
        t: time [s].
        q: joint positions [rad], (n,).
        dq: joint velocities [rad/s], (n,).
        p_WE: end-effector position in world [m], (3,).
        v_WE: end-effector linear velocity in world [m/s], (3,) = J_WE_W q̇.
        J_WE: translational LOCAL_WORLD_ALIGNED Jacobian [m/rad], (3, n).
    """

    t: float
    q: np.ndarray
    dq: np.ndarray
    p_WE: np.ndarray
    v_WE: np.ndarray
    J_WE: np.ndarray

    @classmethod
    def measure(cls, robot: RobotModel, t: float, q: np.ndarray, dq: np.ndarray) -> ArmState:
        """Build the state from joint measurements (q, q̇ assumed validated, float64)."""
        p, J = robot._position_jacobian(q, robot._ee_id)
        return cls(t, q, dq, p, J @ dq, J)


class Reference(NamedTuple):
    """Desired motion at one tick (joint and Cartesian parts; a controller uses what it needs).

    Attributes:
        q: desired joint positions [rad], (n,).
        dq: desired joint velocities [rad/s], (n,).
        ddq: desired joint accelerations [rad/s²], (n,).
        p: desired end-effector position p_WE [m], (3,).
        dp: desired end-effector velocity [m/s], (3,).
    """

    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    p: np.ndarray
    dp: np.ndarray


class Controller(Protocol):
    """The one interface the runner calls."""

    robot: RobotModel

    def torque(self, state: ArmState, reference: Reference) -> np.ndarray:
        """Joint torques to command [N·m], shape (n,)."""
        ...

"""Joint-space PD with gravity compensation, optionally with inverse-dynamics feedforward
(the reference study's question 2):

    τ = K_p(θ_d − θ) + K_d(θ̇_d − θ̇) + G(θ)                          (default)
    τ = K_p(θ_d − θ) + K_d(θ̇_d − θ̇) + M(θ)θ̈_d + C(θ, θ̇)θ̇ + G(θ)      (feedforward)

Gains are a scalar (every joint) or one value per joint. The defaults are generic; the robot
presets (:mod:`kinodyn.study.presets`) and the shipped experiment files give each arm its own,
with the stability margin Δt·λ_max(M(q)⁻¹K_d) < 2 of a 1 kHz torque loop in mind.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .._numba_cache import jit
from .._validation import check_joint_gain, joint_gain
from ..model.robot import RobotModel
from .base import ArmState, LawController, Reference

#: Generic default gains: stiffness [N·m/rad] and damping [N·m·s/rad] of every joint.
DEFAULT_KP = 100.0
DEFAULT_KD = 5.0

#: The units of the joint gains, for messages.
_UNITS = {"kp": "N·m/rad", "kd": "N·m·s/rad"}


class JointSpacePacked(NamedTuple):
    """What :func:`joint_space_law` reads: K_p [N·m/rad] and K_d [N·m·s/rad], (n,) each, and
    whether to add the feedforward."""

    kp: np.ndarray
    kd: np.ndarray
    feedforward: bool


@dataclass(frozen=True)
class JointSpaceGains:
    """Gains of :class:`JointSpaceController` (``type = "joint-space"``).

    Attributes:
        kp: stiffness [N·m/rad]: one value for every joint, or one per joint (>= 0).
        kd: damping [N·m·s/rad]: one value, or one per joint (>= 0).
        feedforward: add the inverse-dynamics feedforward M q̈_d + C q̇ (else G only).
    """

    kp: float | tuple[float, ...] = DEFAULT_KP
    kd: float | tuple[float, ...] = DEFAULT_KD
    feedforward: bool = False

    def __post_init__(self) -> None:
        for name in ("kp", "kd"):
            check_joint_gain(name, getattr(self, name), unit=_UNITS[name])

    @property
    def reads(self) -> tuple[str, ...]:
        """The dynamics terms the law reads: G, or M and h for the feedforward."""
        return ("M", "h") if self.feedforward else ("G",)

    def pack(self, robot: RobotModel) -> JointSpacePacked:
        """The gains for ``robot``: a scalar spread over its joints, a list checked against them.

        Raises:
            InvalidInputError: a list whose length is not the robot's joint count.
        """
        return JointSpacePacked(
            joint_gain("kp", self.kp, robot.nq),
            joint_gain("kd", self.kd, robot.nq),
            bool(self.feedforward),
        )


@jit
def joint_space_law(g: JointSpacePacked, x: ArmState, r: Reference) -> np.ndarray:
    """τ = K_p(θ_d − θ) + K_d(θ̇_d − θ̇) + G(θ), or + M θ̈_d + h with the feedforward [N·m]."""
    tau = g.kp * (r.q - x.q) + g.kd * (r.dq - x.dq)
    if g.feedforward:
        return tau + (x.M @ r.ddq + x.h)
    return tau + x.G


class JointSpaceController(LawController):
    """Joint-space PD + G(θ) tracking of q_d (the reference study's question 2).

    Args:
        robot: the model.
        gains: :class:`JointSpaceGains`, or the gains by name (``kp``, ``kd``,
            ``feedforward``).
    """

    name = "joint-space"
    reference = "joint"
    Gains = JointSpaceGains
    law = joint_space_law

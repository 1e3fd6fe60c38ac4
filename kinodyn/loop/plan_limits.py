"""What a plan asks of the arm before anything runs: joint velocities and torques against the
arm's limits, per segment, and the segment duration that would keep them.

The joint plan of a :class:`~kinodyn.loop.plan.Plan` (for a Cartesian plan, the quintic
through the goals' IK solutions with the same timing: what the hand's straight lines need, to
first order) gives per tick the joint velocity θ̇_d [rad/s] and, by inverse dynamics, the torque

    τ_d = M(θ_d) θ̈_d + C(θ_d, θ̇_d) θ̇_d + G(θ_d)    [N·m]

A quintic segment stretched from T to s·T has θ̇ / s and θ̈ / s² at the same phase, so the
velocity needs s ≥ max |θ̇_j| / v_j and the torque s² ≥ |τ_d,j − G_j| / (τ_j − |G_j|) (gravity
does not change with the timing; a joint whose gravity alone exceeds its limit cannot be
helped by time). :func:`check_plan` reports the largest ratios and the stretch that removes
them; the tracking kind warns, refuses or stretches every segment by it
(``trajectory.limits``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.robot import RobotModel
from .plan import Plan

#: Ticks between two inverse-dynamics samples of the plan (1 kHz plans: every 5 ms).
SAMPLE_EVERY = 5


@dataclass(frozen=True)
class PlanLimits:
    """The plan's largest demands on the arm.

    Attributes:
        velocity_ratio: max over ticks and joints of |θ̇_d| / the joint's velocity limit.
        velocity_joint: the joint (name) and ``velocity_segment`` the segment (1-based) of it.
        torque_ratio: max of |τ_d| / the joint's effort limit (inverse dynamics along the plan).
        torque_joint, torque_segment: where.
        stretch: the factor ≥ 1 every segment's duration needs for both ratios to be ≤ 1
            (``inf``: gravity alone exceeds a joint's effort limit somewhere).
    """

    velocity_ratio: float
    velocity_joint: str
    velocity_segment: int
    torque_ratio: float
    torque_joint: str
    torque_segment: int
    stretch: float

    @property
    def within(self) -> bool:
        return self.velocity_ratio <= 1.0 and self.torque_ratio <= 1.0

    def describe(self) -> str:
        """One sentence: what exceeds which limit, by how much, where."""
        parts = []
        if self.velocity_ratio > 1.0:
            parts.append(
                f"segment {self.velocity_segment} needs {self.velocity_ratio:.2g}× "
                f"{self.velocity_joint}'s velocity limit"
            )
        if self.torque_ratio > 1.0:
            parts.append(
                f"segment {self.torque_segment} needs {self.torque_ratio:.2g}× "
                f"{self.torque_joint}'s effort limit (inverse dynamics along the plan)"
            )
        return "; ".join(parts) or "the plan is within the arm's velocity and effort limits"

    def as_dict(self) -> dict[str, float | str | int]:
        return {
            "velocity_ratio": self.velocity_ratio,
            "velocity_joint": self.velocity_joint,
            "velocity_segment": self.velocity_segment,
            "torque_ratio": self.torque_ratio,
            "torque_joint": self.torque_joint,
            "torque_segment": self.torque_segment,
            "stretch": self.stretch,
        }


def check_plan(robot: RobotModel, plan: Plan) -> PlanLimits:
    """The plan's demands against ``robot.limits`` (velocity [rad/s], effort [N·m])."""
    v_lim, e_lim = robot.limits.velocity, robot.limits.effort
    seg = np.clip(np.searchsorted(plan.switch_times, plan.t, side="right") - 1, 0, None)
    v = np.abs(plan.dq) / v_lim
    iv = np.unravel_index(int(np.argmax(v)), v.shape)
    ticks = np.arange(0, len(plan.t), SAMPLE_EVERY)
    tau = np.empty((len(ticks), robot.nq))
    grav = np.empty_like(tau)
    for row, i in enumerate(ticks):
        tau[row] = robot.inverse_dynamics(plan.q[i], plan.dq[i], plan.ddq[i])
        grav[row] = robot.gravity(plan.q[i])
    e = np.abs(tau) / e_lim
    ie = np.unravel_index(int(np.argmax(e)), e.shape)
    room = e_lim - np.abs(grav)
    dyn = np.abs(tau - grav)
    with np.errstate(divide="ignore", invalid="ignore"):
        need = np.where(room > 0, dyn / room, np.where(dyn > 0, np.inf, 0.0))
    stretch = max(1.0, float(v.max()), float(np.sqrt(need.max())))
    names = robot.joint_names
    return PlanLimits(
        velocity_ratio=float(v[iv]),
        velocity_joint=names[iv[1]],
        velocity_segment=int(seg[iv[0]]) + 1,
        torque_ratio=float(e[ie]),
        torque_joint=names[ie[1]],
        torque_segment=int(seg[ticks[ie[0]]]) + 1,
        stretch=stretch,
    )

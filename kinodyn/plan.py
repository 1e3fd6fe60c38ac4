"""A Plan: the reference of every tick of a run, computed before the loop starts.

A plan holds joint references (q_d, q̇_d, q̈_d) and end-effector references (p_d, ṗ_d) on the
tick grid. Joint-space experiments follow the joint part; Cartesian controllers follow the
Cartesian part, while the joint part (the quintic between IK solutions) is kept as the plan a
joint-space controller would have followed, for comparison in the figures.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .controllers.base import Reference
from .errors import InvalidInputError
from .robot import RobotModel
from .trajectory import GoalSequence


@dataclass(frozen=True)
class Plan:
    """References on a grid of ``N`` ticks.

    Attributes:
        t: tick times [s], (N,).
        q, dq, ddq: joint references [rad, rad/s, rad/s²], (N, n).
        p, dp: end-effector references p_WE [m] and ṗ_WE [m/s], (N, 3).
        ddp: end-effector acceleration p̈_WE [m/s²], (N, 3), for Cartesian plans (NaN for a
            joint plan, whose hand path is FK of q_d; ``None`` for a hold).
        switch_times: start time of each goal's segment [s], (k,).
        goals: the goal positions [m], (k, 3).
        space: ``"joint"`` or ``"cartesian"``: which part defines the hand path.
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    p: np.ndarray
    dp: np.ndarray
    switch_times: np.ndarray
    goals: np.ndarray
    space: str
    ddp: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.t)

    def at(self, i: int) -> Reference:
        """The reference at tick ``i``."""
        ddp = None if self.ddp is None else self.ddp[i]
        return Reference(self.q[i], self.dq[i], self.ddq[i], self.p[i], self.dp[i], ddp)

    @classmethod
    def build(
        cls,
        robot: RobotModel,
        q_start: np.ndarray,
        q_goals: np.ndarray,
        p_goals: np.ndarray,
        *,
        space: str,
        time_step: float,
        segment_duration: float,
        hold: float,
    ) -> Plan:
        """Quintic segments through the goals, sampled every ``time_step`` [s].

        ``space="joint"``: the hand reference is FK of the joint reference (p_d = p_WE(q_d),
        ṗ_d = J(q_d) q̇_d). ``space="cartesian"``: the hand moves on straight lines from its
        start position through ``p_goals``.
        """
        if space not in ("joint", "cartesian"):
            raise InvalidInputError(f"space: expected 'joint' or 'cartesian', received {space!r}")
        joint = GoalSequence(q_start, q_goals, segment_duration, hold)
        n_ticks = int(round(joint.duration / time_step))
        t = np.arange(n_ticks) * time_step
        q, dq, ddq = joint.sample(t)
        if space == "joint":
            p = np.empty((n_ticks, 3))
            dp = np.empty((n_ticks, 3))
            ddp = np.full((n_ticks, 3), np.nan)  # not planned: the hand follows FK of q_d
            for i in range(n_ticks):
                p[i], J = robot.ee_position_jacobian(q[i])
                dp[i] = J @ dq[i]
        else:
            cart = GoalSequence(robot.position(q_start), p_goals, segment_duration, hold)
            p, dp, ddp = cart.sample(t)
        goals = np.asarray(p_goals, float)
        return cls(t, q, dq, ddq, p, dp, joint.switch_times, goals, space, ddp)

    @classmethod
    def hold_position(
        cls, robot: RobotModel, q: np.ndarray, *, time_step: float, duration: float
    ) -> Plan:
        """Stand still at ``q`` for ``duration`` [s] (set-point experiments)."""
        n_ticks = int(round(duration / time_step))
        t = np.arange(n_ticks) * time_step
        p0 = robot.position(q)
        zeros_q = np.zeros((n_ticks, robot.nq))
        return cls(
            t,
            np.tile(q, (n_ticks, 1)),
            zeros_q,
            zeros_q.copy(),
            np.tile(p0, (n_ticks, 1)),
            np.zeros((n_ticks, 3)),
            np.zeros(1),
            p0[None, :],
            "cartesian",
        )

"""A Plan: the reference of every tick of a run, computed before the loop starts.

A plan holds joint references (q_d, q̇_d, q̈_d) and end-effector references — position p_d,
ṗ_d, p̈_d and orientation R_d, ω_d, ω̇_d — on the tick grid. Joint-space experiments follow the joint part; Cartesian controllers follow the
Cartesian part, while the joint part (the quintic between IK solutions) is kept as the plan a
joint-space controller would have followed, for comparison in the figures.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control.base import Reference
from ..errors import InvalidInputError
from ..model.robot import RobotModel
from ..model.rotations import exp_so3, log_so3
from ..model.trajectory import GoalSequence, quintic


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
        R: desired hand orientation R_WE, (N, 3, 3): for a Cartesian plan the geodesic to each
            goal's orientation with the quintic timing (the start orientation held when the
            goals are positions only); for a joint plan FK of q_d.
        w: desired hand angular velocity ω_WE [rad/s], world axes, (N, 3).
        dw: desired angular acceleration ω̇_WE [rad/s²], (N, 3) (NaN for a joint plan).
        goal_orientations: R_WE of each goal, (k, 3, 3), or ``None`` for position goals.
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
    R: np.ndarray | None = None
    w: np.ndarray | None = None
    dw: np.ndarray | None = None
    goal_orientations: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.t)

    def at(self, i: int) -> Reference:
        """The reference at tick ``i``."""
        ddp = None if self.ddp is None else self.ddp[i]
        if self.R is None:
            return Reference(self.q[i], self.dq[i], self.ddq[i], self.p[i], self.dp[i], ddp)
        return Reference(
            self.q[i],
            self.dq[i],
            self.ddq[i],
            self.p[i],
            self.dp[i],
            ddp,
            self.R[i],
            self.w[i],  # type: ignore[index]
            self.dw[i],  # type: ignore[index]
        )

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
        R_goals: np.ndarray | None = None,
    ) -> Plan:
        """Quintic segments through the goals, sampled every ``time_step`` [s].

        ``space="joint"``: the hand reference is FK of the joint reference (p_d = p_WE(q_d),
        ṗ_d = J(q_d) q̇_d, R_d = R_WE(q_d), ω_d = J_ω(q_d) q̇_d). ``space="cartesian"``: the hand
        moves on straight lines from its start position through ``p_goals`` while its
        orientation turns on the geodesic (fixed world axis) from its start orientation to each
        goal's ``R_goals`` [(k, 3, 3)], both with the same quintic timing; with no ``R_goals``
        the start orientation is held.
        """
        if space not in ("joint", "cartesian"):
            raise InvalidInputError(f"space: expected 'joint' or 'cartesian', received {space!r}")
        joint = GoalSequence(q_start, q_goals, segment_duration, hold)
        n_ticks = int(round(joint.duration / time_step))
        t = np.arange(n_ticks) * time_step
        q, dq, ddq = joint.sample(t)
        if space == "joint":
            p = np.empty((n_ticks, 3))
            R = np.empty((n_ticks, 3, 3))
            V = np.empty((n_ticks, 6))
            ddp = np.full((n_ticks, 3), np.nan)  # not planned: the hand follows FK of q_d
            dw = np.full((n_ticks, 3), np.nan)
            for i in range(n_ticks):
                p[i], R[i], J = robot.ee_kinematics(q[i])
                V[i] = J @ dq[i]
            dp, w = V[:, :3], V[:, 3:]
        else:
            cart = GoalSequence(robot.position(q_start), p_goals, segment_duration, hold)
            p, dp, ddp = cart.sample(t)
            R, w, dw = _orientation_path(
                robot.pose(q_start)[:3, :3], R_goals, len(p_goals), cart, t
            )
        goals = np.asarray(p_goals, float)
        return cls(
            t,
            q,
            dq,
            ddq,
            p,
            dp,
            joint.switch_times,
            goals,
            space,
            ddp,
            R,
            w,
            dw,
            None if R_goals is None else np.asarray(R_goals, float),
        )

    @classmethod
    def hold_position(
        cls, robot: RobotModel, q: np.ndarray, *, time_step: float, duration: float
    ) -> Plan:
        """Stand still at ``q`` for ``duration`` [s] (set-point experiments)."""
        n_ticks = int(round(duration / time_step))
        t = np.arange(n_ticks) * time_step
        X0 = robot.pose(q)
        p0 = X0[:3, 3]
        zeros_q = np.zeros((n_ticks, robot.nq))
        zeros_3 = np.zeros((n_ticks, 3))
        return cls(
            t,
            np.tile(q, (n_ticks, 1)),
            zeros_q,
            zeros_q.copy(),
            np.tile(p0, (n_ticks, 1)),
            zeros_3,
            np.zeros(1),
            p0[None, :],
            "cartesian",
            zeros_3.copy(),
            np.tile(X0[:3, :3], (n_ticks, 1, 1)),
            zeros_3.copy(),
            zeros_3.copy(),
        )


def _orientation_path(
    R_start: np.ndarray, R_goals: np.ndarray | None, k: int, timing: GoalSequence, t: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(R_d (N, 3, 3), ω_d (N, 3), ω̇_d (N, 3)) along the geodesics through ``R_goals`` with
    the quintic timing of ``timing``'s segments (its start orientation held when ``None``)."""
    n = len(t)
    if R_goals is None:
        return np.tile(R_start, (n, 1, 1)), np.zeros((n, 3)), np.zeros((n, 3))
    R_goals = np.asarray(R_goals, dtype=np.float64)
    if R_goals.shape != (k, 3, 3):
        raise InvalidInputError(
            f"R_goals: expected one orientation per goal, ({k}, 3, 3), received {R_goals.shape}"
        )
    starts = np.concatenate([R_start[None], R_goals[:-1]])
    axes = log_so3(R_goals @ np.swapaxes(starts, -1, -2))  # r_k: rotation of segment k [rad]
    seg = timing.segment_index(t)
    s, ds, dds = quintic(t - seg * timing.segment_duration, timing.segment_duration)
    r = axes[seg]
    R = exp_so3(s[:, None] * r) @ starts[seg]
    return R, ds[:, None] * r, dds[:, None] * r

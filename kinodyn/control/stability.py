"""Whether a controller's gains are stable in kinodyn's explicit 1 kHz loop, from the law itself.

A law's joint damping is B = −∂τ/∂q̇ (N·m·s/rad, (n, n)): a resolved-rate law's D·I, a
joint-space PD's diag(K_d), an impedance law's Jᵀ D_x J plus its posture damping. The loop
applies τ computed from the q̇ of the tick before (both engines integrate with semi-implicit
Euler), so the joint velocities follow

    q̇_{k+1} = q̇_k − Δt M(q)⁻¹ B q̇_k + …

which decays only if every eigenvalue μ of M⁻¹B satisfies |1 − Δt μ| < 1: for the real,
positive μ of a damping, **Δt·μ_max < 2**. A plant's own viscous joint damping b is applied the
same way (τ_applied = τ − b q̇, explicit in q̇): it adds diag(b) to B. The bound is necessary,
not sufficient: the law's stiffness narrows it further (Δt²k + 2Δt·b/m < 4 for one joint). Light links make μ large (M⁻¹ grows as a wrist's
inertia shrinks): a damping the Panda carries (resolved-rate's D = 4 N·m·s/rad, Δt·μ ≈ 0.9)
makes an xArm7's last joint chatter at its effort limit (Δt·μ ≈ 29).

:func:`damping_number` measures Δt·max|μ| along a plan, with B taken from the law by central
differences, so it holds for every controller — a user's as a built-in — without a formula
of its own.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..model.robot import RobotModel
from .base import QUANTITIES, ArmState

#: The bound: the explicit loop damps q̇ only while Δt·μ_max(M⁻¹B) < 2.
STABLE_BELOW = 2.0


@dataclass(frozen=True)
class DampingNumber:
    """Δt·max|μ(M⁻¹B)| along a plan (dimensionless; stable below :data:`STABLE_BELOW`).

    Attributes:
        value: the largest over the ticks checked.
        tick: the plan's tick where it is largest.
        joint: the joint that dominates that eigenvector (its name).
        margin: how many times larger the damping could be at that tick before the bound
            (``STABLE_BELOW / value``; < 1: unstable by that factor).
    """

    value: float
    tick: int
    joint: str
    margin: float

    @property
    def stable(self) -> bool:
        return bool(self.value < STABLE_BELOW)


def _reads(controller: Any) -> tuple[str, ...]:
    """The dynamics terms the law reads (all of them for a controller that does not say)."""
    return tuple(getattr(controller, "reads", ()) or QUANTITIES)


def joint_damping(
    controller: Any, robot: RobotModel, state: ArmState, reference: Any, step: float = 1e-6
) -> np.ndarray:
    """B = −∂τ/∂q̇ [N·m·s/rad], (n, n), of ``controller``'s torque at ``state`` and
    ``reference``, by central differences of ``step`` [rad/s] in each joint's velocity."""
    reads = _reads(controller)
    n = robot.nq
    B = np.empty((n, n))
    for j in range(n):
        cols = []
        for sign in (1.0, -1.0):
            dq = state.dq.copy()
            dq[j] += sign * step
            s = ArmState.measure(robot, state.t, state.q, dq, reads)
            cols.append(np.asarray(controller.torque(s, reference), dtype=float))
        B[:, j] = -(cols[0] - cols[1]) / (2.0 * step)
    return B


def damping_number(
    controller: Any,
    robot: RobotModel,
    plan: Any,
    time_step: float,
    ticks: Sequence[int] | None = None,
    plant_damping: Any = 0.0,
) -> DampingNumber:
    """Δt·max|μ(M(q)⁻¹(B + diag(b)))| over ``ticks`` of ``plan`` (default: 25 evenly
    spread), at the plan's own q and q̇ (the state a tracking run is near); ``plant_damping``
    is the plant's viscous joint damping b [N·m·s/rad], a scalar or one per joint."""
    b = np.broadcast_to(np.asarray(plant_damping, dtype=float), (robot.nq,))
    n_ticks = len(plan)
    picks = (
        list(ticks)
        if ticks is not None
        else sorted({int(i) for i in np.linspace(0, n_ticks - 1, min(25, n_ticks))})
    )
    reads = _reads(controller)
    worst = (-1.0, 0, 0)
    for i in picks:
        q, dq = np.array(plan.q[i], dtype=float), np.array(plan.dq[i], dtype=float)
        state = ArmState.measure(robot, float(plan.t[i]), q, dq, reads)
        B = joint_damping(controller, robot, state, plan.at(i)) + np.diag(b)
        if not np.isfinite(B).all():
            return DampingNumber(value=float("nan"), tick=i, joint="", margin=float("nan"))
        mu, vectors = np.linalg.eig(np.linalg.solve(robot.mass_matrix(q), B))
        k = int(np.argmax(np.abs(mu)))
        value = time_step * float(np.abs(mu[k]))
        if value > worst[0]:
            worst = (value, i, int(np.argmax(np.abs(vectors[:, k]))))
    value, tick, joint = worst
    return DampingNumber(
        value=value,
        tick=tick,
        joint=robot.joint_names[joint],
        margin=STABLE_BELOW / value if value > 0 else float("inf"),
    )

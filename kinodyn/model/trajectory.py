"""Quintic time scaling, joint and Cartesian segments, and goal sequences.

The quintic s(τ) = 10τ³ − 15τ⁴ + 6τ⁵, τ = t/T ∈ [0, 1], has s(0) = 0, s(1) = 1 and zero first
and second derivatives at both ends: a segment built on it starts and stops with zero velocity
and acceleration (the seed's question 2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import check_array, check_scalar
from ..errors import InvalidInputError


def quintic(t: np.ndarray | float, duration: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The quintic profile and its derivatives at times ``t`` [s] for a segment of ``duration``.

    Returns:
        (s, ṡ [1/s], s̈ [1/s²]), each shaped like ``t``; t is clipped to [0, duration].
    """
    T = check_scalar("duration", duration, low=0.0, low_inclusive=False, unit="s")
    tau = np.clip(np.asarray(t, dtype=np.float64) / T, 0.0, 1.0)
    s = tau**3 * (10.0 + tau * (-15.0 + 6.0 * tau))
    ds = 30.0 * tau**2 * (1.0 - tau) ** 2 / T
    dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / T**2
    return s, ds, dds


def _interpolate(
    start: np.ndarray, goal: np.ndarray, t: np.ndarray, duration: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x = start + s·(goal − start) and its derivatives at local times ``t``; ``start`` and
    ``goal`` are (n,) or one row per time, (N, n). Returns three (N, n) arrays."""
    s, ds, dds = quintic(t, duration)
    d = goal - start
    return start + s[:, None] * d, ds[:, None] * d, dds[:, None] * d


@dataclass(frozen=True)
class JointSegment:
    """θ(t) = θ_s + s(t/T)(θ_g − θ_s): a rest-to-rest joint motion.

    Attributes:
        q_start: start configuration [rad], shape (n,).
        q_goal: goal configuration [rad], shape (n,).
        duration: T [s] > 0.
    """

    q_start: np.ndarray
    q_goal: np.ndarray
    duration: float

    def __post_init__(self) -> None:
        a = check_array("q_start", self.q_start, (None,))
        b = check_array("q_goal", self.q_goal, (len(a),))
        check_scalar("duration", self.duration, low=0.0, low_inclusive=False, unit="s")
        object.__setattr__(self, "q_start", a)
        object.__setattr__(self, "q_goal", b)

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(θ, θ̇, θ̈) at times ``t`` [s] (shape (N,)), each (N, n)."""
        return _interpolate(self.q_start, self.q_goal, np.atleast_1d(t), self.duration)


@dataclass(frozen=True)
class CartesianSegment:
    """p(t) = p_s + s(t/T)(p_g − p_s): a straight line of the hand, rest to rest.

    Attributes:
        p_start: start position p_WE [m], shape (3,).
        p_goal: goal position p_WE [m], shape (3,).
        duration: T [s] > 0.
    """

    p_start: np.ndarray
    p_goal: np.ndarray
    duration: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "p_start", check_array("p_start", self.p_start, (3,)))
        object.__setattr__(self, "p_goal", check_array("p_goal", self.p_goal, (3,)))
        check_scalar("duration", self.duration, low=0.0, low_inclusive=False, unit="s")

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(p [m], ṗ [m/s], p̈ [m/s²]) at times ``t`` [s], each (N, 3)."""
        return _interpolate(self.p_start, self.p_goal, np.atleast_1d(t), self.duration)


@dataclass(frozen=True)
class GoalSequence:
    """Visit waypoints in turn, one quintic segment of ``segment_duration`` each, then hold.

    Works for joint waypoints (n,) and Cartesian waypoints (3,) alike: ``start`` and every row of
    ``waypoints`` must have the same length.

    Attributes:
        start: where the motion starts, shape (n,).
        waypoints: goals in order, shape (k, n).
        segment_duration: T of each segment [s] (default 5 s as in the seed).
        hold: time spent at the last goal [s] (>= 0).
    """

    start: np.ndarray
    waypoints: np.ndarray
    segment_duration: float = 5.0
    hold: float = 0.0

    def __post_init__(self) -> None:
        start = check_array("start", self.start, (None,))
        wp = check_array("waypoints", self.waypoints, (None, len(start)))
        if len(wp) == 0:
            raise InvalidInputError("waypoints: expected at least one goal, received none")
        check_scalar(
            "segment_duration", self.segment_duration, low=0.0, low_inclusive=False, unit="s"
        )
        check_scalar("hold", self.hold, low=0.0, unit="s")
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "waypoints", wp)

    @property
    def duration(self) -> float:
        """Total time [s]: segments plus hold."""
        return len(self.waypoints) * self.segment_duration + self.hold

    @property
    def switch_times(self) -> np.ndarray:
        """Start time of each segment [s], shape (k,)."""
        return np.arange(len(self.waypoints)) * self.segment_duration

    def segment_index(self, t: np.ndarray) -> np.ndarray:
        """Index of the segment active at each time ``t`` (the last one during the hold)."""
        k = np.floor(np.asarray(t) / self.segment_duration + 1e-9).astype(int)
        return np.clip(k, 0, len(self.waypoints) - 1)

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x, ẋ, ẍ) at times ``t`` [s] (shape (N,)), each (N, n)."""
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        starts = np.vstack([self.start, self.waypoints[:-1]])
        k = self.segment_index(t)
        local = t - k * self.segment_duration
        return _interpolate(starts[k], self.waypoints[k], local, self.segment_duration)

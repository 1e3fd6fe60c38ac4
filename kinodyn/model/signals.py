"""Operations on command and measurement signals, written once for every caller: the
controllers' torque-rate limit (:class:`~kinodyn.control.base.TorqueRateLimited`), the
realistic Panda's signal path (:class:`~kinodyn.plants.franka.FrankaPlant`) and the compiled
loop (:mod:`kinodyn.loop.compiled`), which all call these same compiled functions.
"""

from __future__ import annotations

import numpy as np

from .._numba_cache import jit


@jit
def rate_limited(tau: np.ndarray, last: np.ndarray, max_step: float) -> np.ndarray:
    """τ changed from ``last`` by at most ``max_step`` [N·m] per joint:

        τ_out = τ_last + clip(τ − τ_last, −Δ, Δ),   Δ = max rate [N·m/s] × Δt [s]

    (franka_ros's ``saturateTorqueRate``). Shapes (n,); a new array.
    """
    return last + np.minimum(np.maximum(tau - last, -max_step), max_step)


@jit
def measured(x: np.ndarray, sigma: float, z: np.ndarray) -> np.ndarray:
    """A noisy measurement x + σ·z of ``x`` (q [rad] or q̇ [rad/s], (n,)), with ``z`` standard
    normal draws (n,) of the caller's generator (drawn q first, then q̇, every tick)."""
    return x + sigma * z

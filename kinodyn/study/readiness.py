"""Would the real robot accept this run? A trace checked against an arm's interface limits.

libfranka stops the Panda with a reflex when a joint leaves its position range or exceeds its
velocity limit, or when the commanded torque exceeds its range or changes faster than its rate
limit. :func:`check_readiness` checks every tick of a trace against such a set of limits
(:data:`kinodyn.model.arms.PANDA_INTERFACE_LIMITS` for the Panda) and reports whether the run
would have been accepted, and if not the first violation: which limit, which joint, when, by
how much.

The joint acceleration and jerk limits bound what a *motion generator* commands; a torque
controller commands torques, so for the runs here they are reported (peak ratio, ticks over)
but do not decide the verdict — and measured through finite differences of a noisy q̇ (the
realistic plant's encoder noise) the jerk is dominated by the noise.

Signals (N ticks, time step dt): the measured q and q̇; q̈ and the jerk as finite differences of
q̇ (q̈_k = (q̇_k − q̇_{k−1})/dt); the commanded torque τ_cmd (what libfranka receives) and its rate
(τ_k − τ_{k−1})/dt. The first tick has no predecessor and is not rate-checked.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..loop.trace import Trace

#: The limits checked, in order: key in the limits table -> (signal, unit, description).
CHECKS = (
    ("q_min", "q", "rad", "joint position below its lower limit"),
    ("q_max", "q", "rad", "joint position above its upper limit"),
    ("dq_max", "dq", "rad/s", "joint velocity"),
    ("ddq_max", "ddq", "rad/s²", "joint acceleration"),
    ("dddq_max", "dddq", "rad/s³", "joint jerk"),
    ("tau_max", "tau", "N·m", "commanded torque"),
    ("dtau_max", "dtau", "N·m/s", "commanded torque rate"),
)
#: The limits that decide whether a torque-controlled run is accepted (the others bound motion
#: generators and are reported only).
DECIDING = ("q_min", "q_max", "dq_max", "tau_max", "dtau_max")


def signals(trace: Trace) -> dict[str, np.ndarray]:
    """The signals the limits apply to, each (N, n); rate signals are NaN where undefined."""
    t = trace.t
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 1e-3
    nan_row = np.full((1, trace.q.shape[1]), np.nan)
    ddq = np.vstack([nan_row, np.diff(trace.dq, axis=0) / dt])
    dddq = np.vstack([nan_row, np.diff(ddq, axis=0) / dt])
    dtau = np.vstack([nan_row, np.diff(trace.tau_cmd, axis=0) / dt])
    return {
        "q": trace.q,
        "dq": trace.dq,
        "ddq": ddq,
        "dddq": dddq,
        "tau": trace.tau_cmd,
        "dtau": dtau,
    }


def check_readiness(trace: Trace, limits: dict[str, Any]) -> dict[str, Any]:
    """Check ``trace`` against ``limits`` (a table like
    :data:`~kinodyn.model.arms.PANDA_INTERFACE_LIMITS`).

    Returns:
        ``accepted`` (no violation of a :data:`DECIDING` limit), ``first_violation`` (``limit``, ``what``, ``joint``
        (1-based), ``t`` [s], ``tick``, ``value``, ``bound``, ``unit``; ``None`` when
        accepted), ``violating_ticks`` (per limit, ticks with any joint over it),
        ``peak_ratio`` (per limit, the largest |value| / bound over joints and ticks), and
        ``source`` (where the limits come from).
    """
    sig = signals(trace)
    first: dict[str, Any] | None = None
    counts: dict[str, int] = {}
    peaks: dict[str, float] = {}
    for key, name, unit, what in CHECKS:
        x = sig[name]
        bound = np.asarray(limits[key], dtype=float)
        with np.errstate(invalid="ignore"):
            if key == "q_min":
                over = x < bound
                excess = bound - x  # [rad] past the limit (< 0 inside)
            elif key == "q_max":
                over = x > bound
                excess = x - bound
            else:
                over = np.abs(x) > bound
                excess = np.abs(x) / bound  # as a fraction of the limit
        over &= np.isfinite(x)
        counts[key] = int(over.any(axis=1).sum())
        finite = excess[np.isfinite(excess)]
        peaks[key] = float(finite.max()) if finite.size else 0.0
        if over.any() and key in DECIDING:
            tick = int(np.argmax(over.any(axis=1)))
            joint = int(np.argmax(over[tick]))
            if first is None or tick < first["tick"]:
                first = {
                    "limit": key,
                    "what": what,
                    "joint": joint + 1,
                    "tick": tick,
                    "t": float(trace.t[tick]),
                    "value": float(x[tick, joint]),
                    "bound": float(bound[joint]),
                    "unit": unit,
                }
    return {
        "accepted": first is None,
        "first_violation": first,
        "violating_ticks": counts,
        "peak": peaks,
        "source": limits.get("source", ""),
        "deciding": list(DECIDING),
    }


def describe(readiness: dict[str, Any]) -> str:
    """One line: accepted, or the first violation."""
    if readiness.get("accepted"):
        return "a real arm would accept it"
    v = readiness.get("first_violation") or {}
    return (
        f"a real arm would stop: {v.get('what')} of joint {v.get('joint')} at t = "
        f"{v.get('t', float('nan')):.3f} s ({v.get('value', float('nan')):.4g} {v.get('unit')} "
        f"against {v.get('bound', float('nan')):.4g})"
    )

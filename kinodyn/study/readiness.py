"""Would the real robot accept this run? A trace checked against an arm's interface limits, on
the signal the interface receives.

libfranka's torque interface takes τ_d, "joint-level torque commands without gravity and
friction": the robot adds its own gravity and friction compensation, τ_c = τ_d + τ_f + τ_g. So
the torque judged here is the controller's command less G(q) at the measured q (the model's
G: ``gravity``), and a torque controller starts from τ_d = 0, so the rate of its first tick is
judged from 0. A law that does not compensate gravity cannot be sent at all — the robot always
adds τ_g — and is reported as not applicable, not judged.

Which limits decide (:data:`NECESSARY`) and which are advisory:

- **necessary** (a violation stops the robot with a reflex in torque control): the torque
  *rate* of τ_d (1000 N·m/s), the joint position range and the joint velocity (the robot
  monitors both in every mode; the FR3's velocity limit shrinks near the ends of each range,
  :func:`~kinodyn.model.arms.fr3_velocity_limits`);
- **advisory**: the torque magnitude (Franka "recommends" τ_d within τ_max), and the joint
  acceleration and jerk and the Cartesian velocity, acceleration and jerk of the hand (they
  bound what a *motion generator* commands; a torque controller commands torques). Measured
  through finite differences of a noisy q̇ (the realistic plant's encoder noise) the jerks are
  dominated by the noise.

The verdict names the interface it assumes (``interface`` in the limits table): the Panda's
libfranka 0.8–0.9.2 low-pass filters commands at 100 Hz and clips the rate by default, while
libfranka ≥ 0.10 (FR3) does neither: a command over a limit stops the robot.

Signals (N ticks, time step dt): the measured q and q̇; q̈ and the jerk as finite differences of
q̇; τ_d = τ_cmd − G(q) and its rate (τ_d,k − τ_d,k−1)/dt with τ_d,−1 = 0; the hand's ṗ, p̈, p⃛
and ω, ω̇, ω̈ from the trace (``dx``, ``w``) the same way.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..loop.trace import Trace
from ..model.arms import fr3_velocity_limits

#: The joint limits checked, in order: key in the limits table -> (signal, unit, description).
CHECKS = (
    ("q_min", "q", "rad", "joint position below its lower limit"),
    ("q_max", "q", "rad", "joint position above its upper limit"),
    ("dq_max", "dq", "rad/s", "joint velocity"),
    ("ddq_max", "ddq", "rad/s²", "joint acceleration"),
    ("dddq_max", "dddq", "rad/s³", "joint jerk"),
    ("tau_max", "tau", "N·m", "commanded torque τ_d (without gravity)"),
    ("dtau_max", "dtau", "N·m/s", "commanded torque rate of τ_d"),
)
#: The Cartesian limits checked (advisory): key in ``limits["cartesian"]`` -> (signal, unit,
#: description).
CARTESIAN_CHECKS = (
    ("v_max", "v", "m/s", "hand velocity"),
    ("a_max", "a", "m/s²", "hand acceleration"),
    ("j_max", "j", "m/s³", "hand jerk"),
    ("w_max", "w", "rad/s", "hand angular velocity"),
    ("dw_max", "dw", "rad/s²", "hand angular acceleration"),
    ("ddw_max", "ddw", "rad/s³", "hand angular jerk"),
)
#: The limits whose violation stops a torque-controlled robot (the others are advisory).
NECESSARY = ("q_min", "q_max", "dq_max", "dtau_max")
#: Kept for readers of earlier metrics: the limits that decided a verdict then.
DECIDING = NECESSARY


def _diff(x: np.ndarray, dt: float, first: np.ndarray | None = None) -> np.ndarray:
    """(x_k − x_{k−1})/dt along the first axis; the first row from ``first`` (NaN if None)."""
    head = np.full((1, x.shape[1]), np.nan) if first is None else (x[:1] - first) / dt
    return np.vstack([head, np.diff(x, axis=0) / dt])


def signals(trace: Trace, gravity: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The signals the limits apply to, each (N, n) or (N,); rate signals are NaN where
    undefined. ``gravity``: G(q) at each tick [N·m], (N, n), subtracted from the command (τ_d);
    without it the command is judged as it is (a plant without gravity)."""
    t = trace.t
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 1e-3
    tau_d = trace.tau_cmd if gravity is None else trace.tau_cmd - gravity
    ddq = _diff(trace.dq, dt)
    out = {
        "q": trace.q,
        "dq": trace.dq,
        "ddq": ddq,
        "dddq": _diff(ddq, dt),
        "tau": tau_d,
        "dtau": _diff(tau_d, dt, np.zeros((1, tau_d.shape[1]))),  # from τ_d = 0 at the start
    }
    a = _diff(trace.dx, dt)
    out |= {"v": np.linalg.norm(trace.dx, axis=1), "a": np.linalg.norm(a, axis=1),
            "j": np.linalg.norm(_diff(a, dt), axis=1)}  # fmt: skip
    if "w" in trace.arrays:
        dw = _diff(trace.w, dt)
        out |= {"w": np.linalg.norm(trace.w, axis=1), "dw": np.linalg.norm(dw, axis=1),
                "ddw": np.linalg.norm(_diff(dw, dt), axis=1)}  # fmt: skip
    return out


def _velocity_bounds(limits: dict[str, Any], q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) joint velocity limits at each tick (N, n): position-based where the
    limits table says so (the FR3), else ±dq_max."""
    bound = np.asarray(limits["dq_max"], dtype=float)
    if limits.get("position_based_velocity"):
        return fr3_velocity_limits(q)
    return np.broadcast_to(-bound, q.shape), np.broadcast_to(bound, q.shape)


def check_readiness(
    trace: Trace, limits: dict[str, Any], gravity: np.ndarray | None = None
) -> dict[str, Any]:
    """Check ``trace`` against ``limits`` (a table like
    :data:`~kinodyn.model.arms.PANDA_INTERFACE_LIMITS`), the command taken as τ_d = τ_cmd −
    ``gravity`` (G(q) per tick, (N, n)).

    Returns:
        ``accepted`` (no violation of a :data:`NECESSARY` limit), ``first_violation``
        (``limit``, ``what``, ``joint`` (1-based; 0 for a Cartesian limit), ``t`` [s],
        ``tick``, ``value``, ``bound``, ``unit``; ``None`` when accepted), ``advisories``
        (the advisory limits exceeded, each with its first excess), ``violating_ticks`` (per
        limit, ticks over it), ``peak`` (per limit, the largest |value| / bound; for positions
        the largest excess [rad]), ``necessary`` (the deciding limits), ``torque``
        (``"τ_d = τ_cmd − G(q)"`` or ``"τ_cmd"``), ``interface`` and ``source``.
    """
    sig = signals(trace, gravity)
    first: dict[str, Any] | None = None
    advisories: dict[str, dict[str, Any]] = {}
    counts: dict[str, int] = {}
    peaks: dict[str, float] = {}
    lower_v, upper_v = _velocity_bounds(limits, trace.q)

    def record(key: str, what: str, unit: str, over: np.ndarray, x: np.ndarray,
               excess: np.ndarray, bound: np.ndarray) -> None:  # fmt: skip
        nonlocal first
        over = over & np.isfinite(x)
        per_tick = over.any(axis=1) if over.ndim == 2 else over
        counts[key] = int(per_tick.sum())
        finite = excess[np.isfinite(excess)]
        peaks[key] = float(finite.max()) if finite.size else 0.0
        if not over.any():
            return
        tick = int(np.argmax(per_tick))
        joint = int(np.argmax(over[tick])) if over.ndim == 2 else -1
        value = float(x[tick, joint] if over.ndim == 2 else x[tick])
        b = bound[tick, joint] if bound.ndim == 2 else (bound[joint] if bound.ndim else bound)
        event = {"limit": key, "what": what, "joint": joint + 1, "tick": tick,
                 "t": float(trace.t[tick]), "value": value, "bound": float(b), "unit": unit}  # fmt: skip
        if key in NECESSARY:
            if first is None or tick < first["tick"]:
                first = event
        else:
            advisories[key] = event

    for key, name, unit, what in CHECKS:
        x = sig[name]
        with np.errstate(invalid="ignore", divide="ignore"):
            if key == "q_min":
                bound = np.asarray(limits[key], dtype=float)
                over, excess = x < bound, bound - x
            elif key == "q_max":
                bound = np.asarray(limits[key], dtype=float)
                over, excess = x > bound, x - bound
            elif key == "dq_max":
                bound = np.where(x < 0, lower_v, upper_v)
                over = (x > upper_v) | (x < lower_v)
                excess = np.abs(x) / np.abs(np.where(bound == 0, np.nan, bound))
            else:
                bound = np.asarray(limits[key], dtype=float)
                over, excess = np.abs(x) > bound, np.abs(x) / bound
        record(key, what, unit, over, x, excess, np.asarray(bound))
    cartesian = limits.get("cartesian", {})
    for key, name, unit, what in CARTESIAN_CHECKS:
        if key in cartesian and name in sig:
            x, b = sig[name], float(cartesian[key])
            with np.errstate(invalid="ignore"):
                record(f"cartesian_{key}", what, unit, x > b, x, x / b, np.asarray(b))
    return {
        "accepted": first is None,
        "applicable": True,
        "first_violation": first,
        "advisories": advisories,
        "violating_ticks": counts,
        "peak": peaks,
        "necessary": list(NECESSARY),
        "deciding": list(NECESSARY),
        "torque": "τ_cmd" if gravity is None else "τ_d = τ_cmd − G(q)",
        "interface": limits.get("interface", ""),
        "source": limits.get("source", ""),
    }


def not_applicable(reason: str, limits: dict[str, Any]) -> dict[str, Any]:
    """The verdict of a run the interface cannot produce (a law without gravity compensation:
    the robot always adds τ_g)."""
    return {"accepted": None, "applicable": False, "reason": reason, "first_violation": None,
            "advisories": {}, "violating_ticks": {}, "peak": {}, "necessary": list(NECESSARY),
            "deciding": list(NECESSARY), "torque": "", "interface": limits.get("interface", ""),
            "source": limits.get("source", "")}  # fmt: skip


def describe(readiness: dict[str, Any]) -> str:
    """One line: accepted, not applicable (and why), or the first violation."""
    if readiness.get("applicable") is False:
        return f"not judged for a real arm: {readiness.get('reason', '')}"
    if readiness.get("accepted"):
        advisory = sorted(readiness.get("advisories") or {})
        note = f" (advisory limits exceeded: {', '.join(advisory)})" if advisory else ""
        return f"a real arm would accept it{note}"
    v = readiness.get("first_violation") or {}
    if not v:
        return "a real arm would stop (the verdict names no violation)"
    where = f"joint {v.get('joint')}" if v.get("joint") else "the hand"
    return (
        f"a real arm would stop: {v.get('what')} of {where} at t = "
        f"{v.get('t', float('nan')):.3f} s ({v.get('value', float('nan')):.4g} {v.get('unit')} "
        f"against {v.get('bound', float('nan')):.4g})"
    )

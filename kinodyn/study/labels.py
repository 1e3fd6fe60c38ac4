"""Words and units for what tables and figures name: a run's metrics (from their keys' unit
suffixes, shown in the unit people read them in: a hand error in mm, not 0.0005 m) and the
config keys a sweep varies (a controller gain's unit from its gains dataclass's docstring, where
it is declared once: ``stiffness: P [N/m]: ...``).
"""

from __future__ import annotations

import re
from typing import Any

#: Metrics' names in words (the unit follows from the key's suffix).
METRIC_WORDS = {
    "ee_error_rms_m": "RMS hand-position error",
    "ee_error_max_m": "largest hand-position error",
    "joint_error_rms_rad": "RMS joint error",
    "joint_error_max_rad": "largest joint error",
    "orientation_error_rms_rad": "RMS hand-orientation error",
    "orientation_error_max_rad": "largest hand-orientation error",
    "straight_line_deviation_max_m": "largest deviation from the straight line",
    "posture_distance_mean_rad": "mean distance from the rest posture",
    "posture_distance_final_rad": "final distance from the rest posture",
    "joint_path_length_rad": "joint path length",
    "torque_saturated_fraction": "share of ticks at an effort limit",
    "torque_max_ratio_to_limit": "largest torque / effort limit",
    "velocity_peak_ratio_to_limit": "peak joint speed / its limit",
    "goals_reached": "goals reached",
    "goals_total": "goals",
    "position_limit_ticks_any": "ticks at a joint stop",
}

#: (suffix, unit shown, scale from the stored SI value) of small quantities.
_SMALL = (("_m", "mm", 1e3), ("_rad", "mrad", 1e3))


def metric_label(key: str) -> tuple[str, float]:
    """(the metric ``key`` in words with its unit, the factor from its stored value to that
    unit): errors, deviations and distances in mm and mrad, a fraction in %, counts bare."""
    words = METRIC_WORDS.get(key, key.replace("_", " "))
    small = any(w in key for w in ("error", "deviation", "distance"))
    for suffix, unit, scale in _SMALL:
        if key.endswith(suffix):
            if small:
                return f"{words} [{unit}]", scale
            return f"{words} [{suffix[1:]}]", 1.0
    if key.endswith("_fraction"):
        return f"{words} [%]", 100.0
    return words, 1.0


def gain_unit(gains: type, name: str) -> str:
    """The unit a gains dataclass declares for field ``name`` in its docstring's Attributes
    (``name: symbol [unit]: text``), or "" where it declares none."""
    doc = gains.__doc__ or ""
    found = re.search(rf"^\s*{re.escape(name)}:[^\n\[]*\[([^\]]+)\]", doc, re.MULTILINE)
    return found.group(1) if found else ""


def config_key_label(key: str, controllers: list[Any]) -> str:
    """A config key in words with its unit: ``controller.stiffness`` → ``stiffness [N/m]``
    (the unit from the experiments' controllers' gains, ``controllers`` their specs, when they
    agree on one), other keys as written."""
    if key.startswith("controller.") and controllers:
        field = key.split(".", 1)[1]
        units = {gain_unit(c.gains, field) for c in controllers} - {""}
        if len(units) == 1:
            return f"{field.replace('_', ' ')} [{units.pop()}]"
    return key

"""Words and units for what tables and figures name: a run's metrics (from their keys' unit
suffixes, shown in the unit people read them in: a hand error in mm, not 0.0005 m) and the
config keys a sweep varies (a controller gain's unit from its gains dataclass's docstring, where
it is declared once: ``stiffness: P [N/m]: ...``).
"""

from __future__ import annotations

import re
from typing import Any

#: Each metric as tables and figures show it: key -> (its name in words, the factor from its
#: stored SI value to the unit shown, that unit). The report's comparisons and the sweep pages
#: read it here; a metric not listed is shown by :func:`metric_label`'s suffix rule.
METRICS: dict[str, tuple[str, float, str]] = {
    "ee_error_rms_m": ("RMS hand error", 1e3, "mm"),
    "ee_error_max_m": ("largest hand error", 1e3, "mm"),
    "straight_line_deviation_max_m": ("largest deviation from the straight line", 1e3, "mm"),
    "joint_error_rms_rad": ("RMS joint error", 1e3, "mrad"),
    "joint_error_max_rad": ("largest joint error", 1e3, "mrad"),
    "orientation_error_rms_rad": ("RMS hand-orientation error", 1e3, "mrad"),
    "orientation_error_max_rad": ("largest hand-orientation error", 1e3, "mrad"),
    "joint_path_length_rad": ("joint path length", 1.0, "rad"),
    "posture_distance_mean_rad": ("mean distance to the rest posture θ̄", 1.0, "rad"),
    "posture_distance_final_rad": ("final distance to the rest posture θ̄", 1.0, "rad"),
    "torque_max_ratio_to_limit": ("largest torque", 100.0, "% of its limit"),
    "torque_saturated_fraction": ("share of ticks at an effort limit", 100.0, "%"),
    "velocity_peak_ratio_to_limit": ("peak joint velocity", 100.0, "% of its limit"),
    "position_limit_ticks_any": ("ticks at a joint position limit", 1.0, ""),
    "goals_reached": ("goals reached", 1.0, ""),
    "goals_total": ("goals", 1.0, ""),
}

#: (suffix, unit shown, scale from the stored SI value) of an unlisted metric's small
#: quantities (an error or a deviation).
_SMALL = (("_m", "mm", 1e3), ("_rad", "mrad", 1e3))


def metric_label(key: str) -> tuple[str, float]:
    """(the metric ``key`` in words with its unit in brackets, the factor from its stored
    value to that unit), from :data:`METRICS`; an unlisted key by its suffix: an error or a
    deviation in mm or mrad, any other length or angle in m or rad, a fraction in %."""
    if key in METRICS:
        words, scale, unit = METRICS[key]
        return (f"{words} [{unit}]" if unit else words), scale
    words = key.replace("_", " ")
    small = any(w in key for w in ("error", "deviation"))
    for suffix, unit, scale in _SMALL:
        if key.endswith(suffix):
            return (f"{words} [{unit}]", scale) if small else (f"{words} [{suffix[1:]}]", 1.0)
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

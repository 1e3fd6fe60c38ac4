"""The arms kinodyn knows by name, and their own numbers: joint names, ready pose, the
joint-space gains that suit them, and the real robot's published interface limits.

This module is the one place where the Panda's names and numbers live; everything else reads
them from here or from the model. Preset files (which URDF, goals and gains make an arm in each
experiment) are read by :mod:`kinodyn.study.presets`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

# ------------------------------------------------------------------ the Panda's own numbers
#: The Panda's arm joints, base to flange.
PANDA_ARM_JOINTS: tuple[str, ...] = tuple(f"panda_joint{i}" for i in range(1, 8))
#: The Panda's "ready" posture [rad] (franka_ros / the SRDF's default state).
PANDA_READY_Q = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])
#: The Panda's tool centre point between the fingertips.
PANDA_EE_FRAME = "panda_hand_tcp"
#: Joint-space gains for the Panda. Kp is Franka's joint-impedance stiffness (franka_ros
#: ``joint_impedance_example``): stiff on the heavy shoulder and elbow, soft on the light wrist.
#: Kd is *not* Franka's (``FRANKA_KD``): the real robot's motors add rotor inertia that the URDF
#: lacks, and on the URDF alone a torque loop at 1 kHz is stable only while
#: dt·λ_max(M(q)⁻¹Kd) < 2. Near θ2 = 0 joints 1 and 3 are collinear and the mode q1 − q3 has
#: ~0.04 kg·m² of inertia, so Franka's Kd gives dt·λ_max = 2.7 (ready pose with θ2 = 0) and the
#: shoulder chatters into saturation. These Kd keep dt·λ_max ≈ 0.9 at worst over random
#: configurations; ``tests/test_controllers.py`` checks both margins.
PANDA_KP = (600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0)
PANDA_KD = (15.0, 40.0, 10.0, 30.0, 5.0, 5.0, 1.0)
FRANKA_KD = (50.0, 50.0, 50.0, 20.0, 20.0, 20.0, 10.0)


#: Franka's published interface limits of the Panda (Franka Control Interface documentation,
#: "Robot and interface specifications", limits for the joint space): what libfranka accepts
#: before it stops the robot with a reflex.
PANDA_INTERFACE_LIMITS = {
    "source": "Franka Control Interface documentation, Robot and interface specifications",
    "q_min": (-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973),  # [rad]
    "q_max": (2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973),  # [rad]
    "dq_max": (2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100),  # [rad/s]
    "ddq_max": (15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0),  # [rad/s²]
    "dddq_max": (7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0),  # [rad/s³]
    "tau_max": (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0),  # [N·m]
    "dtau_max": (1000.0,) * 7,  # [N·m/s]
}


def interface_limits_for(joint_names: tuple[str, ...]) -> dict[str, Any] | None:
    """The published interface limits of the real arm with these joints (the Panda's), or
    ``None`` when kinodyn knows none."""
    return PANDA_INTERFACE_LIMITS if tuple(joint_names) == PANDA_ARM_JOINTS else None

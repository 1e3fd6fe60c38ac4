"""The arms kinodyn knows by name, and their own numbers: joint names, ready pose, the
joint-space gains that suit them, and the real robot's published interface limits.

This module is the one place where the Panda's names and numbers live; everything else reads
them from here or from the model. Preset files (which URDF, goals and gains make an arm in each
experiment) are read by :mod:`kinodyn.study.presets`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._paths import DATA_DIR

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
#: The joint PD with which a real Franka is moved to a run's start (kinodyn.plants.fci), in the
#: robot's torque mode (it compensates gravity itself): the Panda's joint-space gains, whose
#: damping keeps dt·λ_max(M⁻¹Kd) below 0.9 on the Panda and the FR3 with its hand.
MOVE_KP = PANDA_KP
MOVE_KD = PANDA_KD


#: Franka's published interface limits of the Panda (Franka Control Interface documentation,
#: "Robot and interface specifications", limits for the joint space): what libfranka accepts
#: before it stops the robot with a reflex.
PANDA_INTERFACE_LIMITS = {
    "source": "Franka Control Interface documentation, Robot and interface specifications",
    "interface": "libfranka 0.8-0.9.2 (Panda): commands low-pass filtered at 100 Hz and "
    "rate-limited by default; a command over a limit stops the robot with a reflex",
    "q_min": (-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973),  # [rad]
    "q_max": (2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973),  # [rad]
    "dq_max": (2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100),  # [rad/s]
    "ddq_max": (15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0),  # [rad/s²]
    "dddq_max": (7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0),  # [rad/s³]
    "tau_max": (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0),  # [N·m]
    "dtau_max": (1000.0,) * 7,  # [N·m/s]
    # Cartesian (the same specification page): translation [m/s, m/s², m/s³], rotation, elbow
    "cartesian": {
        "v_max": 1.7,
        "a_max": 13.0,
        "j_max": 6500.0,
        "w_max": 2.5,
        "dw_max": 25.0,
        "ddw_max": 12500.0,
        "elbow_v_max": 2.175,
        "elbow_a_max": 10.0,
        "elbow_j_max": 5000.0,
    },  # fmt: skip
}


# ------------------------------------------------------------------ the FR3's own numbers
#: The FR3's arm joints (franka_description, as libfranka ships it), base to flange.
FR3_ARM_JOINTS: tuple[str, ...] = tuple(f"joint{i}" for i in range(1, 8))

#: The FR3's interface limits, from libfranka >= 0.10 (``include/franka/rate_limiting.h`` of
#: libfranka 0.15.0; the robot reads its joint ranges from the URDF it serves, the same numbers):
#: what the robot's reflexes and libfranka's checks enforce. The joint velocity limits are the
#: FR3's largest; near the ends of a joint's range libfranka lowers them (position-based
#: velocity limits, :func:`fr3_velocity_limits`). Joint accelerations, jerks and the Cartesian
#: limits bound motion generators.
FR3_INTERFACE_LIMITS = {
    "source": "libfranka >= 0.10 (0.15.0: include/franka/rate_limiting.h), Franka Research 3",
    "interface": "libfranka >= 0.10 (FR3): commands are neither filtered nor rate-limited by "
    "default; a command over a limit stops the robot with a reflex",
    "position_based_velocity": True,  # dq_max is lowered near each range's ends
    "q_min": (-2.7501, -1.7918, -2.9065, -3.0481, -2.8101, 0.54092, -3.0196),  # [rad]
    "q_max": (2.7501, 1.7918, 2.9065, -0.1458, 2.8101, 4.5205, 3.0196),  # [rad]
    "dq_max": (2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26),  # [rad/s]
    "ddq_max": (10.0,) * 7,  # [rad/s²]
    "dddq_max": (5000.0,) * 7,  # [rad/s³]
    "tau_max": (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0),  # [N·m]
    "dtau_max": (1000.0,) * 7,  # [N·m/s]
    # Cartesian: translation [m/s, m/s², m/s³], rotation [rad/s, rad/s², rad/s³], elbow
    "cartesian": {
        "v_max": 3.0,
        "a_max": 9.0,
        "j_max": 4500.0,
        "w_max": 2.5,
        "dw_max": 17.0,
        "ddw_max": 8500.0,
        "elbow_v_max": 1.5,
        "elbow_a_max": 10.0,
        "elbow_j_max": 5000.0,
    },  # fmt: skip
}

#: libfranka's position-based velocity limits of the FR3 (its ``computeUpperLimitsJointVelocity``):
#: per joint (largest velocity [rad/s], offset [rad/s], deceleration [rad/s²]); the limit
#: toward the upper end of the range is min(v_max, max(0, −offset + sqrt(2·decel·(q_max − q)))).
FR3_POSITION_BASED_VELOCITY = (
    (2.62, 0.30, 6.000), (2.62, 0.20, 2.585), (2.62, 0.20, 3.500), (2.62, 0.30, 4.000),
    (5.26, 0.35, 17.000), (4.18, 0.35, 5.500), (5.26, 0.35, 17.000),
)  # fmt: skip


def fr3_velocity_limits(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) joint velocity limits [rad/s] of the FR3 at positions ``q`` (..., 7): the
    largest velocities, lowered near the ends of each joint's range as libfranka does."""
    q = np.asarray(q, dtype=float)
    v, off, dec = (np.array(c) for c in zip(*FR3_POSITION_BASED_VELOCITY, strict=True))
    lo, hi = np.array(FR3_INTERFACE_LIMITS["q_min"]), np.array(FR3_INTERFACE_LIMITS["q_max"])
    upper = np.minimum(v, np.maximum(0.0, -off + np.sqrt(np.maximum(0.0, 2 * dec * (hi - q)))))
    lower = np.maximum(-v, np.minimum(0.0, off - np.sqrt(np.maximum(0.0, 2 * dec * (q - lo)))))
    return lower, upper


#: The URDF files of the FR3 kinodyn ships (``kinodyn/data/robots/fr3/``).
FR3_URDFS = ("fr3.urdf", "fr3_hand.urdf")


def arm_kind(joint_names: tuple[str, ...], urdf_name: str) -> str | None:
    """``"panda"``, ``"fr3"`` or ``None``: which real Franka arm these joints of this URDF file
    are (the FR3's joint names are generic, so its URDF's name decides too)."""
    names = tuple(joint_names)
    if names == PANDA_ARM_JOINTS:
        return "panda"
    if names == FR3_ARM_JOINTS and urdf_name in FR3_URDFS:
        return "fr3"
    return None


def bare_arm(joint_names: tuple[str, ...], urdf_name: str) -> tuple[Any, str] | None:
    """(the URDF of the arm alone, its flange frame) for a Franka arm kinodyn ships with an end
    effector, or ``None``: what a robot that reports no end-effector load models (libfranka's
    mass matrix is then the bare arm's)."""
    if arm_kind(joint_names, urdf_name) == "fr3":
        return DATA_DIR / "robots" / "fr3" / "fr3.urdf", "link8"
    return None


def interface_limits_for(
    joint_names: tuple[str, ...], urdf_name: str = ""
) -> dict[str, Any] | None:
    """The published interface limits of the real arm with these joints and URDF (the Panda's
    or the FR3's), or ``None`` when kinodyn knows none."""
    tables: dict[str, dict[str, Any]] = {
        "panda": PANDA_INTERFACE_LIMITS,
        "fr3": FR3_INTERFACE_LIMITS,
    }
    return tables.get(arm_kind(joint_names, urdf_name) or "")

"""Robot presets: which URDF, end-effector frame, arm joints and ready pose make an arm, and
the goals and gains that suit it in each experiment.

A preset is a TOML file (``kinodyn/data/robots/<name>.toml``, or any path given to
``kinodyn run --robot FILE``)::

    description = "Universal Robots UR5, 6 DoF"
    [robot]                    # the experiment's [robot] table
    urdf = "package://ur_description/urdf/ur5_joint_limited_robot.urdf"
    ee_frame = "tool0"
    arm_joints = ["shoulder_pan_joint", ...]
    ready = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]
    [goals]                    # replaces the experiments' goals
    file = "ur5-goals.csv"     # relative to the preset file
    [controllers.joint-space]  # values for every experiment with this controller type
    kp = [300.0, 300.0, 300.0, 40.0, 40.0, 20.0]
    [experiments.resolved-rate-nullspace.controller]   # values for one experiment
    rest_posture = [0.0, -1.57, 1.57, -0.97, -1.57, 0.0]

``package://NAME/...`` URDF paths resolve in example-robot-data's ``robots`` folder. This
module is the one place where the Panda's names and numbers live; everything else reads them
from here or from the model.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ConfigError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: Folder of the shipped presets.
ROBOTS_DIR = Path(__file__).resolve().parent / "data" / "robots"
#: The robot an experiment runs on when its config names none.
DEFAULT_ROBOT = "panda"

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


@dataclass(frozen=True)
class RobotPreset:
    """A preset read from its TOML.

    Attributes:
        name: the preset's name (the file stem).
        description: one line.
        robot: the ``[robot]`` table (urdf made absolute unless ``package://``).
        goals: the ``[goals]`` table (file made absolute), or empty.
        experiments: per-experiment tables, ``{experiment name: {table: {key: value}}}``.
        controllers: per-controller-type gains, ``{controller type: {key: value}}``, for every
            experiment with that controller; they replace the experiment file's values (which
            are the default robot's), and ``experiments`` tables replace them in turn.
        source: the preset file.
    """

    name: str
    description: str
    robot: dict[str, Any]
    goals: dict[str, Any]
    experiments: dict[str, dict[str, Any]]
    source: Path
    controllers: dict[str, dict[str, Any]] = field(default_factory=dict)

    def apply(self, data: dict[str, Any], experiment: str, tables: tuple[str, ...]) -> None:
        """Merge this preset into an experiment's parsed TOML ``data`` (in place), for the
        tables its kind reads: the robot, the goals (replacing the experiment's own) and the
        values for ``experiment``."""
        if "robot" in tables:
            data["robot"] = {**data.get("robot", {}), **self.robot}
        if self.goals and "goals" in tables:
            old = data.get("goals", {})
            data["goals"] = {**({"select": old["select"]} if "select" in old else {}), **self.goals}
        if "controller" in tables and isinstance(data.get("controller"), dict):
            from .config import DEFAULT_CONTROLLER

            ctype = data["controller"].get("type", DEFAULT_CONTROLLER)
            data["controller"] = {**data["controller"], **self.controllers.get(ctype, {})}
        for table, values in self.experiments.get(experiment, {}).items():
            if table in tables and isinstance(values, dict):
                data[table] = {**data.get(table, {}), **values}


def preset_names() -> list[str]:
    """The shipped presets."""
    return sorted(p.stem for p in ROBOTS_DIR.glob("*.toml"))


def load_preset(name_or_path: str | Path) -> RobotPreset:
    """A shipped preset by name (``"ur5"``) or a preset file by path.

    Raises:
        ConfigError: unknown name, unreadable file, or a malformed preset.
    """
    from ._validation import read_text_file
    from .errors import InvalidInputError

    text_path = Path(name_or_path)
    path = text_path if text_path.suffix == ".toml" else ROBOTS_DIR / f"{name_or_path}.toml"
    if not path.is_file():
        raise ConfigError(
            f"unknown robot {str(name_or_path)!r}; shipped: {', '.join(preset_names())} "
            "(or give the path of a preset .toml)"
        )
    try:
        data = tomllib.loads(read_text_file(path, "robot preset"))
    except InvalidInputError as exc:
        raise ConfigError(str(exc)) from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    unknown = sorted(set(data) - {"description", "robot", "goals", "experiments", "controllers"})
    if unknown:
        raise ConfigError(
            f"{path}: unknown key(s) {unknown}; valid: controllers, description, experiments, "
            "goals, robot"
        )
    robot = dict(data.get("robot", {}))
    if not isinstance(robot.get("urdf", ""), str):
        raise ConfigError(f"{path}: robot.urdf must be a path")
    urdf = robot.get("urdf", "")
    if urdf and not urdf.startswith("package://"):
        robot["urdf"] = str((path.parent / urdf).resolve())
    goals = dict(data.get("goals", {}))
    if isinstance(goals.get("file"), str):
        goals["file"] = str((path.parent / goals["file"]).resolve())
    experiments = data.get("experiments", {})
    if not isinstance(experiments, dict) or not all(
        isinstance(v, dict) for v in experiments.values()
    ):
        raise ConfigError(f"{path}: [experiments.NAME] tables expected")
    controllers = data.get("controllers", {})
    if not isinstance(controllers, dict) or not all(
        isinstance(v, dict) for v in controllers.values()
    ):
        raise ConfigError(f"{path}: [controllers.TYPE] tables expected")
    return RobotPreset(
        path.stem, str(data.get("description", "")), robot, goals, experiments, path, controllers
    )

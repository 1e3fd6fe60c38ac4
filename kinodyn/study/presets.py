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
arm's own numbers (joint names, ready pose, interface limits) are in :mod:`kinodyn.model.arms`.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .._paths import DATA_DIR
from .._validation import read_text_file
from ..errors import ConfigError, InvalidInputError
from .schema import build_table

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: Folder of the shipped presets.
ROBOTS_DIR = DATA_DIR / "robots"
#: The robot an experiment runs on when its config names none.
DEFAULT_ROBOT = "panda"


@dataclass(frozen=True)
class PresetFile:
    """The schema of a preset file (:func:`~kinodyn.study.schema.build_table`): each table is
    merged into the experiments' own, whose strict loading then checks its keys and values.

    Attributes:
        description: one line for ``kinodyn list``.
        robot: the experiments' ``[robot]`` table (urdf, ee_frame, arm_joints, ready).
        goals: their ``[goals]`` table.
        experiments: per experiment, per table, values: ``[experiments.NAME.TABLE]``.
        controllers: per controller type, gains: ``[controllers.TYPE]``.
    """

    description: str = ""
    robot: dict[str, Any] = field(default_factory=dict)
    goals: dict[str, Any] = field(default_factory=dict)
    experiments: dict[str, dict[str, dict[str, Any]]] = field(default_factory=dict)
    controllers: dict[str, dict[str, Any]] = field(default_factory=dict)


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

    def apply(
        self,
        data: dict[str, Any],
        experiment: str,
        tables: tuple[str, ...],
        default_controller: str,
    ) -> None:
        """Merge this preset into an experiment's parsed TOML ``data`` (in place), for the
        tables its kind reads: the robot, the goals (replacing the experiment's own) and the
        values for ``experiment``; ``default_controller`` is the controller type of a
        ``[controller]`` table that names none."""
        if "robot" in tables:
            data["robot"] = {**data.get("robot", {}), **self.robot}
        if self.goals and "goals" in tables:
            old = data.get("goals", {})
            data["goals"] = {**({"select": old["select"]} if "select" in old else {}), **self.goals}
        if "controller" in tables and isinstance(data.get("controller"), dict):
            ctype = data["controller"].get("type", default_controller)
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
    try:
        f = build_table(PresetFile, data)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    robot = dict(f.robot)
    urdf = robot.get("urdf", "")
    if not isinstance(urdf, str):
        raise ConfigError(f"{path}: robot.urdf must be a path, received {urdf!r}")
    if urdf and not urdf.startswith("package://"):
        robot["urdf"] = str((path.parent / urdf).resolve())
    goals = dict(f.goals)
    if isinstance(goals.get("file"), str):
        goals["file"] = str((path.parent / goals["file"]).resolve())
    experiments, controllers, description = f.experiments, f.controllers, f.description
    return RobotPreset(path.stem, description, robot, goals, experiments, path, controllers)

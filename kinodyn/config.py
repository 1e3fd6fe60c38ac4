"""Typed experiment configurations, loaded strictly from TOML.

Every table maps onto a frozen dataclass; an unknown key, a wrong type or a bad value raises
:class:`~kinodyn.errors.ConfigError` naming the key, what was received, and the valid keys.
``--set a.b=value`` overrides use the same checks.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from .errors import ConfigError, InvalidInputError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: Folder of the shipped experiment TOMLs (``experiments/`` at the top of the repository is a
#: link to it, so that a wheel carries them too).
EXPERIMENTS_DIR = Path(__file__).resolve().parent / "data" / "experiments"

Vector3 = tuple[float, float, float]


@dataclass(frozen=True)
class RobotConfig:
    """Which robot: a URDF (empty: the Panda of example-robot-data; a relative path is relative
    to the config file), the end-effector frame, and the arm joints (empty: the Panda's 7)."""

    urdf: str = ""
    ee_frame: str = "panda_hand_tcp"
    arm_joints: tuple[str, ...] = ()


@dataclass(frozen=True)
class GoalsConfig:
    """Goal positions of the end-effector (world frame, metres).

    Attributes:
        file: CSV (x,y,z rows, optional header) or JSON (list of [x, y, z]) of goals, relative
            to the config file; used when ``positions`` is empty.
        positions: goals given inline [m].
        select: ``"reachable"`` keeps the goals IK reaches (tracking), ``"all"`` keeps all.
    """

    file: str = "goals.csv"
    positions: tuple[Vector3, ...] = ()
    select: Literal["reachable", "all"] = "reachable"


@dataclass(frozen=True)
class IKConfig:
    """IK parameters (see :class:`~kinodyn.ik.IKOptions`); ``nullspace_gain`` is the gain of the
    "with nullspace" variant, and of tracking experiments' IK when ``use_nullspace``."""

    alpha: float = 1.0
    epsilon: float = 1e-5
    damping: float = 1e-6
    max_iterations: int = 200
    restarts: int = 30
    nullspace_gain: float = 0.1
    use_nullspace: bool = False

    def options(self, seed: int, nullspace: bool) -> Any:
        """The :class:`~kinodyn.ik.IKOptions` (posture term on when ``nullspace``)."""
        from .ik import IKOptions

        return IKOptions(
            alpha=self.alpha,
            epsilon=self.epsilon,
            damping=self.damping,
            max_iterations=self.max_iterations,
            restarts=self.restarts,
            seed=seed,
            nullspace_gain=self.nullspace_gain if nullspace else 0.0,
        )


@dataclass(frozen=True)
class PlantConfig:
    """The simulated arm: time step [s], viscous joint damping b [N·m·s/rad], gravity [m/s²]."""

    time_step: float = 1e-3
    joint_damping: float = 0.1
    gravity: float = -9.81


@dataclass(frozen=True)
class TrajectoryConfig:
    """Quintic goal sequence: duration of each segment [s] and final hold [s]."""

    segment_duration: float = 5.0
    hold: float = 1.0


@dataclass(frozen=True)
class JointSpaceConfig:
    """Gains of :class:`~kinodyn.controllers.JointSpaceController`."""

    kp: tuple[float, ...] = (600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0)
    kd: tuple[float, ...] = (15.0, 40.0, 10.0, 30.0, 5.0, 5.0, 1.0)
    feedforward: bool = False


@dataclass(frozen=True)
class ResolvedRateConfig:
    """Gains of :class:`~kinodyn.controllers.ResolvedRateController`."""

    p_gain: float = 30.0
    d_gain: float = 4.0
    damping: float = 1e-4
    gravity_compensation: bool = True
    nullspace_gain: float = 0.0
    rest_posture: tuple[float, ...] = ()  # θ̄ [rad]; empty = the ready pose


@dataclass(frozen=True)
class ImpedanceConfig:
    """Gains of :class:`~kinodyn.controllers.ImpedanceController` (diagonal, per axis or scalar)."""

    stiffness: float = 850.0
    damping: float = 10.0
    gravity_compensation: bool = True
    nullspace_stiffness: float = 0.0
    nullspace_damping: float = 0.0
    rest_posture: tuple[float, ...] = ()  # θ̄ [rad]; empty = the ready pose


CONTROLLER_CONFIGS: dict[str, type] = {
    "joint-space": JointSpaceConfig,
    "resolved-rate": ResolvedRateConfig,
    "impedance": ImpedanceConfig,
}


@dataclass(frozen=True)
class ControllerConfig:
    """Which controller (``type``) and its gains (the keys of that controller's table)."""

    type: Literal["joint-space", "resolved-rate", "impedance"] = "impedance"
    gains: Any = None  # one of CONTROLLER_CONFIGS, filled by the loader

    def build(self, robot: Any) -> Any:
        from .controllers import CONTROLLERS

        return CONTROLLERS[self.type](robot, **controller_kwargs(self.gains, robot))

    def rest_posture(self, robot: Any) -> Any:
        """θ̄ [rad] of the controller's posture term (the ready pose when not configured)."""
        return _rest(self.gains, robot)


def _rest(gains: Any, robot: Any) -> Any:
    import numpy as np

    rest = getattr(gains, "rest_posture", ())
    return np.array(rest, dtype=float) if rest else robot.q_ready


def controller_kwargs(gains: Any, robot: Any) -> dict[str, Any]:
    """Constructor arguments of a controller from its gains config (θ̄ resolved)."""
    kwargs = dataclasses.asdict(gains)
    if "rest_posture" in kwargs:
        kwargs["rest_posture"] = _rest(gains, robot)
    return kwargs


@dataclass(frozen=True)
class PushConfig:
    """The compliance experiment: hold a set point, push the hand, release.

    Attributes:
        stiffnesses: impedance stiffnesses P to test [N/m].
        forces: push forces on the hand, world axes [N].
        settle: time before the push [s].
        duration: push duration [s].
        release: time after the push [s].
        average: window at the end of the push over which the deflection is averaged [s].
    """

    stiffnesses: tuple[float, ...] = (500.0, 850.0, 1500.0)
    forces: tuple[Vector3, ...] = ((0.0, 0.0, -10.0), (15.0, 0.0, 0.0))
    settle: float = 0.5
    duration: float = 6.0
    release: float = 1.0
    average: float = 1.0


@dataclass(frozen=True)
class VideoConfig:
    """Video of a tracking run from the plant's camera (``enabled`` or ``--video``)."""

    enabled: bool = False
    fps: int = 25
    width: int = 480
    height: int = 360


@dataclass(frozen=True)
class ExperimentConfig:
    """One experiment, as in ``experiments/<name>.toml``."""

    name: str
    kind: Literal["ik", "tracking", "push"]
    description: str = ""
    seed: int = 0
    robot: RobotConfig = field(default_factory=RobotConfig)
    goals: GoalsConfig = field(default_factory=GoalsConfig)
    ik: IKConfig = field(default_factory=IKConfig)
    plant: PlantConfig = field(default_factory=PlantConfig)
    trajectory: TrajectoryConfig = field(default_factory=TrajectoryConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    push: PushConfig = field(default_factory=PushConfig)
    video: VideoConfig = field(default_factory=VideoConfig)
    source: str = ""  # the file it was loaded from (set by the loader)

    def to_dict(self) -> dict[str, Any]:
        """The resolved config as plain data (paths made absolute), as stored in run folders."""
        d = dataclasses.asdict(self)
        if self.robot.urdf:
            d["robot"]["urdf"] = str(self.resolve(self.robot.urdf).resolve())
        d["controller"] = {
            "type": self.controller.type,
            **dataclasses.asdict(self.controller.gains),
        }
        return d

    def build_robot(self) -> Any:
        """The :class:`~kinodyn.robot.RobotModel` this experiment runs on."""
        from .robot import PANDA_ARM_JOINTS, RobotModel

        r = self.robot
        return RobotModel(
            self.resolve(r.urdf) if r.urdf else None,
            ee_frame=r.ee_frame,
            arm_joints=r.arm_joints or PANDA_ARM_JOINTS,
        )

    def resolve(self, relative: str) -> Path:
        """A path in the config, relative to the config file's folder."""
        base = Path(self.source).parent if self.source else EXPERIMENTS_DIR
        return (base / relative).expanduser()


# ---------------------------------------------------------------------- strict loading
def _check_values(cfg: ExperimentConfig) -> None:
    """Value ranges the types cannot say."""

    def positive(key: str, value: float) -> None:
        if not value > 0:
            raise ConfigError(f"{key}: must be > 0, received {value}")

    def non_negative(key: str, value: float) -> None:
        if not value >= 0:
            raise ConfigError(f"{key}: must be >= 0, received {value}")

    from .rundir import check_run_name

    check_run_name(cfg.name, "name")  # it names the run folder: never a path
    positive("plant.time_step", cfg.plant.time_step)
    non_negative("plant.joint_damping", cfg.plant.joint_damping)
    positive("trajectory.segment_duration", cfg.trajectory.segment_duration)
    non_negative("trajectory.hold", cfg.trajectory.hold)
    positive("ik.epsilon", cfg.ik.epsilon)
    dt = cfg.plant.time_step
    if dt > 0.01:
        raise ConfigError(f"plant.time_step: at most 0.01 s for a torque loop, received {dt} s")
    if cfg.kind == "tracking" and dt * 10 > cfg.trajectory.segment_duration:
        raise ConfigError(
            f"trajectory.segment_duration: at least 10 time steps ({10 * dt:g} s), "
            f"received {cfg.trajectory.segment_duration} s"
        )
    try:  # the IK options' own checks (λ range, α in (0, 1], ...), before anything runs
        cfg.ik.options(cfg.seed, nullspace=True)
    except InvalidInputError as exc:
        raise ConfigError(f"ik.{exc}") from None
    for key in ("settle", "duration", "release", "average"):
        positive(f"push.{key}", getattr(cfg.push, key))
    if cfg.push.average > cfg.push.duration:
        raise ConfigError("push.average: must not exceed push.duration")
    if not cfg.push.stiffnesses:
        raise ConfigError("push.stiffnesses: expected at least one stiffness [N/m], received []")
    if not cfg.push.forces:
        raise ConfigError("push.forces: expected at least one force [N], received []")
    for k in cfg.push.stiffnesses:
        positive("push.stiffnesses", k)
    for f in cfg.push.forces:
        if not any(f):
            raise ConfigError("push.forces: a push force must not be zero, received [0, 0, 0]")
    for key, low, high in (("fps", 1, 240), ("width", 16, 3840), ("height", 16, 2160)):
        value = getattr(cfg.video, key)
        if not low <= value <= high:
            raise ConfigError(f"video.{key}: expected {low} to {high}, received {value}")
    g = cfg.controller.gains
    for name in (
        "p_gain",
        "d_gain",
        "stiffness",
        "damping",
        "nullspace_gain",
        "nullspace_stiffness",
        "nullspace_damping",
    ):
        if hasattr(g, name):
            non_negative(f"controller.{name}", getattr(g, name))
    rest = getattr(g, "rest_posture", ())
    if rest and len(rest) != 7:
        raise ConfigError(f"controller.rest_posture: expected 7 angles [rad], received {len(rest)}")
    if isinstance(g, JointSpaceConfig):
        for name in ("kp", "kd"):
            if len(getattr(g, name)) != 7:
                raise ConfigError(
                    f"controller.{name}: expected 7 gains, received {len(getattr(g, name))}"
                )
            for v in getattr(g, name):
                non_negative(f"controller.{name}", v)


def _type_name(tp: Any) -> str:
    origin = typing.get_origin(tp)
    if origin is Literal:
        return " | ".join(repr(a) for a in typing.get_args(tp))
    if origin is tuple:
        args = typing.get_args(tp)
        inner = _type_name(args[0])
        return f"list of {inner}" if args[-1] is Ellipsis else f"list of {len(args)} {inner}"
    return getattr(tp, "__name__", str(tp))


def _coerce(key: str, value: Any, tp: Any) -> Any:
    origin = typing.get_origin(tp)
    bad = ConfigError(f"{key}: expected {_type_name(tp)}, received {value!r}"[:300])
    if origin is Literal:
        if value not in typing.get_args(tp):
            raise bad
        return value
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise bad
        args = typing.get_args(tp)
        if args[-1] is Ellipsis:
            return tuple(_coerce(f"{key}[{i}]", v, args[0]) for i, v in enumerate(value))
        if len(value) != len(args):
            raise bad
        return tuple(_coerce(f"{key}[{i}]", v, a) for i, (v, a) in enumerate(zip(value, args)))
    if origin in (typing.Union, types.UnionType):
        for a in typing.get_args(tp):
            try:
                return _coerce(key, value, a)
            except ConfigError:
                continue
        raise bad
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad
        if value != value or value in (float("inf"), float("-inf")):
            raise ConfigError(f"{key}: expected a finite number, received {value}")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise bad
        return value
    if tp is str:
        if not isinstance(value, str):
            raise bad
        return value
    if dataclasses.is_dataclass(tp):
        return _build(tp, value, key)
    return value


def _build(cls: Any, data: Any, prefix: str = "") -> Any:
    where = prefix or "config"
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a table, received {data!r}"[:300])
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.name not in ("source", "gains")}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(
            f"{where}: unknown key{'s' if len(unknown) > 1 else ''} {', '.join(map(repr, unknown))}; "
            f"valid keys: {', '.join(sorted(fields))}"
        )
    kwargs = {}
    for name, value in data.items():
        kwargs[name] = _coerce(f"{prefix}.{name}" if prefix else name, value, hints[name])
    missing = [
        n
        for n, f in fields.items()
        if n not in kwargs
        and f.default is dataclasses.MISSING
        and f.default_factory is dataclasses.MISSING
    ]
    if missing:
        raise ConfigError(f"{where}: missing required key(s) {missing}")
    return cls(**kwargs)


def config_from_dict(data: dict[str, Any], source: str = "") -> ExperimentConfig:
    """Build and check an :class:`ExperimentConfig` from a parsed TOML table."""
    data = json.loads(json.dumps(data))  # deep copy, plain types
    ctrl = data.pop("controller", {})
    if not isinstance(ctrl, dict):
        raise ConfigError(f"controller: expected a table, received {ctrl!r}")
    ctype = ctrl.pop("type", "impedance")
    if ctype not in CONTROLLER_CONFIGS:
        raise ConfigError(
            f"controller.type: expected one of {sorted(CONTROLLER_CONFIGS)}, received {ctype!r}"
        )
    gains = _build(CONTROLLER_CONFIGS[ctype], ctrl, "controller")
    cfg = _build(ExperimentConfig, data)
    cfg = dataclasses.replace(cfg, controller=ControllerConfig(ctype, gains), source=source)
    _check_values(cfg)
    return cfg


def load_config(path: str | Path, overrides: typing.Sequence[str] = ()) -> ExperimentConfig:
    """Read an experiment TOML and apply ``key=value`` overrides (values in TOML syntax).

    Raises:
        ConfigError: unreadable file, bad TOML, unknown key or bad value.
    """
    from ._validation import read_text_file

    path = Path(path)
    try:
        text = read_text_file(path, "config")
    except InvalidInputError as exc:
        raise ConfigError(str(exc)) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    if "name" not in data:
        from .rundir import RUN_NAME

        if not RUN_NAME.fullmatch(path.stem):
            raise ConfigError(
                f"{path}: the file name {path.stem!r} is not a plain run folder name; "
                'rename the file or set name = "..." in it'
            )
        data["name"] = path.stem
    for item in overrides:
        apply_override(data, item)
    return config_from_dict(data, str(path.resolve()))


def apply_override(data: dict[str, Any], item: str) -> None:
    """Apply one ``a.b.c=value`` to a nested dict; the value is parsed as TOML, else a string."""
    if "=" not in item:
        raise ConfigError(
            f"--set {item!r}: expected key=value, for example plant.joint_damping=0.2"
        )
    key, raw = item.split("=", 1)
    key = key.strip()
    if not key or any(not part for part in key.split(".")):
        raise ConfigError(f"--set {item!r}: the key must be dotted names like plant.time_step")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    node = data
    parts = key.split(".")
    for part in parts[:-1]:
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            raise ConfigError(f"--set {item!r}: {part!r} is a value, not a table")
        node = child
    node[parts[-1]] = value


def experiment_names(folder: Path = EXPERIMENTS_DIR) -> list[str]:
    """Names of the experiments in ``folder`` (TOML file stems), in run order."""
    if not folder.is_dir():
        return []
    order = {n: i for i, n in enumerate(RUN_ORDER)}
    names = [p.stem for p in folder.glob("*.toml")]
    return sorted(names, key=lambda n: (order.get(n, len(order)), n))


RUN_ORDER = (
    "ik",
    "joint-space",
    "resolved-rate",
    "resolved-rate-nullspace",
    "resolved-rate-no-gravity",
    "impedance",
    "impedance-no-damping",
    "impedance-push",
)


def find_experiment(name: str, folder: Path = EXPERIMENTS_DIR) -> Path:
    """The TOML of experiment ``name``.

    Raises:
        ConfigError: no such experiment; the message lists the known ones.
    """
    if not folder.is_dir():
        raise ConfigError(
            f"the experiments folder {folder} does not exist (an incomplete install? "
            "reinstall kinodyn), or run your own file with `kinodyn run --config FILE`"
        )
    path = folder / f"{name}.toml"
    if not path.is_file():
        known = experiment_names(folder)
        raise ConfigError(
            f"unknown experiment {name!r}; known experiments: {', '.join(known) or '(none)'}"
        )
    return path

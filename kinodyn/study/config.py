"""Typed experiment configurations, loaded strictly from TOML.

Every table maps onto a frozen dataclass; an unknown key, a wrong type or a bad value raises
:class:`~kinodyn.errors.ConfigError` naming the key, what was received, and the valid keys.
``--set a.b=value`` overrides use the same checks.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from .._paths import DATA_DIR
from ..errors import ConfigError, InvalidInputError
from ..plants import PLANTS
from ..plants.fci import FciOptions
from .presets import load_preset
from .schema import build_table, coerce

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: Folder of the shipped experiment TOMLs (``experiments/`` at the top of the repository is a
#: link to it, so that a wheel carries them too).
EXPERIMENTS_DIR = DATA_DIR / "experiments"

Vector3 = tuple[float, float, float]


@dataclass(frozen=True)
class RobotConfig:
    """Which robot.

    Attributes:
        urdf: URDF path (relative to the config file; ``package://NAME/...`` in
            example-robot-data); empty: the default robot (the Panda of example-robot-data).
        ee_frame: the end-effector frame; empty: the default robot's if the URDF has it.
        arm_joints: the arm joints, base to tip; empty: the movable joints from the root to
            the end-effector frame.
        ready: the ready posture [rad] (start of every run, IK start); empty: the robot's.
    """

    urdf: str = ""
    ee_frame: str = ""
    arm_joints: tuple[str, ...] = ()
    ready: tuple[float, ...] = ()


@dataclass(frozen=True)
class GoalsConfig:
    """Goal positions of the end-effector (world frame, metres).

    Attributes:
        file: CSV (x,y,z rows, optional header) or JSON (list of [x, y, z]) of goals, relative
            to the config file; used when ``positions`` is empty.
        positions: goals given inline [m].
        select: ``"reachable"`` keeps the goals IK reaches (tracking), ``"all"`` keeps all.
        first: a tracking run follows only the first N goals ``select`` keeps (0: all of
            them) — the same motions, a shorter run (``kinodyn run --quick``).
        orientation_tolerance: a pose goal counts as reached when its segment ends within
            1 mm of its position and within this angle of its orientation [rad] (10 mrad: the
            1 mm at a 0.1 m lever arm).
    """

    file: str = "goals.csv"
    positions: tuple[Vector3, ...] = ()
    select: Literal["reachable", "all"] = "reachable"
    first: int = 0
    orientation_tolerance: float = 0.01

    def __post_init__(self) -> None:
        if isinstance(self.first, bool) or not isinstance(self.first, int) or self.first < 0:
            raise ConfigError(
                f"goals.first: expected an integer >= 0 (0: every goal), received {self.first!r}"
            )
        tol = self.orientation_tolerance
        if isinstance(tol, bool) or not isinstance(tol, int | float) or not 0 < tol < 3.1416:
            raise ConfigError(
                f"goals.orientation_tolerance: expected an angle in (0, π) [rad], received {tol!r}"
            )


@dataclass(frozen=True)
class IKConfig:
    """IK parameters (see :class:`~kinodyn.ik.solver.IKOptions`); ``nullspace_gain`` is the gain of the
    "with nullspace" variant, and of tracking experiments' IK when ``use_nullspace``."""

    alpha: float = 1.0
    epsilon: float = 1e-5
    damping: float = 1e-6
    max_iterations: int = 200
    restarts: int = 30
    nullspace_gain: float = 0.1
    use_nullspace: bool = False

    def options(self, seed: int, nullspace: bool) -> Any:
        """The :class:`~kinodyn.ik.solver.IKOptions` (posture term on when ``nullspace``)."""
        from ..ik.solver import IKOptions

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
class FrankaConfig:
    """``[plant.franka]``: the realistic Panda's effects (used when ``plant.model = "franka"``).

    Attributes:
        armature: add the reflected rotor inertia (0.1 kg·m² per joint, MuJoCo Menagerie's).
        friction: add the joint friction identified by Gaz et al. (IEEE RA-L 2019).
        delay_ticks: ticks between a command and its action.
        noise_q: encoder noise on q, standard deviation [rad].
        noise_dq: noise on q̇, standard deviation [rad/s].
        max_torque_rate: the command reaching the joints changes by at most this [N·m/s]
            (0: no limit).
    """

    armature: bool = True
    friction: bool = True
    delay_ticks: int = 1
    noise_q: float = 1e-5
    noise_dq: float = 1e-3
    max_torque_rate: float = 1000.0


@dataclass(frozen=True)
class PlantConfig:
    """The simulated arm.

    Attributes:
        time_step: integration step [s].
        joint_damping: viscous joint damping b [N·m·s/rad].
        gravity: gravitational acceleration along world z [m/s²].
        joint_limits: ``"hard"``: the URDF position limits are stops (the engine holds the
            joints there, and the trace records the stop torques); ``"off"``: no stops.
        model: ``"ideal"`` (the URDF's rigid bodies) or ``"franka"`` (a realistic Panda:
            armature, friction, delay, encoder noise, torque-rate limit, as ``franka`` says;
            the controllers keep the URDF model, so the mismatch is real).
        franka: the realistic Panda's effects (``[plant.franka]``).
        address: the robot's IP address, for ``engine = "fci"`` (a real Franka).
        fci: how a run talks to a real robot (``[plant.fci]``,
            :class:`~kinodyn.plants.fci.FciOptions`: real-time scheduling, the start, the
            checks, the preflight simulation).
        engine: the plant engine: ``"pybullet"`` (default), ``"mujoco"``, or a registered or
            ``"package.module:Name"`` engine (:data:`~kinodyn.plants.base.PLANTS`).
        stability: what a tracking run does when the controller's damping is unstable in the
            explicit loop at this time step (Δt·μ_max(M⁻¹B) ≥ 2 along the plan,
            :mod:`kinodyn.control.stability`): ``"refuse"`` it before it starts (exit 2),
            ``"warn"`` and run it (the headline says so), or ``"off"`` (not checked).
    """

    time_step: float = 1e-3
    joint_damping: float = 0.1
    gravity: float = -9.81
    joint_limits: Literal["hard", "off"] = "hard"
    model: Literal["ideal", "franka"] = "ideal"
    engine: str = "pybullet"
    franka: FrankaConfig = field(default_factory=FrankaConfig)
    address: str = ""
    fci: FciOptions = field(default_factory=FciOptions)
    stability: Literal["refuse", "warn", "off"] = "refuse"


@dataclass(frozen=True)
class TrajectoryConfig:
    """Quintic goal sequence: duration of each segment [s] and final hold [s].

    ``limits``: what to do when the plan (its joint plan, by inverse dynamics) needs more than a
    joint's velocity or effort limit (:mod:`kinodyn.loop.plan_limits`): ``"warn"`` (a note
    with the numbers before the run, and ``metrics.json``'s ``plan``), ``"refuse"`` (exit 2,
    nothing runs), ``"stretch"`` (every segment lengthened by the factor that keeps the plan
    within them; the duration used is in ``metrics.json``) or ``"off"``.
    """

    segment_duration: float = 5.0
    hold: float = 1.0
    limits: Literal["warn", "refuse", "stretch", "off"] = "warn"


@dataclass(frozen=True)
class VideoConfig:
    """Video of a tracking run from the plant's camera (``enabled`` or ``--video``)."""

    enabled: bool = False
    fps: int = 25
    width: int = 480
    height: int = 360


#: The controller type of a ``[controller]`` table that names none.
DEFAULT_CONTROLLER = "impedance"


@dataclass(frozen=True)
class ControllerConfig:
    """Which controller (``type``: a registered name or ``"package.module:Name"``), its gains
    (an instance of that controller's ``Gains`` dataclass, read from the rest of the
    ``[controller]`` table), and ``max_torque_rate`` [N·m/s]: when > 0 the commanded torque
    changes by at most this rate (franka_ros's example controllers saturate at 1 N·m per 1 ms
    tick, i.e. 1000 N·m/s); 0 leaves the command as the controller gives it."""

    type: str = DEFAULT_CONTROLLER
    gains: Any = None
    max_torque_rate: float = 0.0

    def build_for_loop(self, robot: Any, time_step: float) -> Any:
        """The controller, wrapped in a torque-rate limit when ``max_torque_rate`` > 0."""
        controller = self.build(robot)
        if self.max_torque_rate > 0:
            from ..control import TorqueRateLimited

            return TorqueRateLimited(controller, self.max_torque_rate, time_step)
        return controller

    @property
    def spec(self) -> Any:
        """The :class:`~kinodyn.control.base.ControllerSpec` of ``type``."""
        from ..control import CONTROLLERS

        return CONTROLLERS.get(self.type)

    @property
    def reference(self) -> str:
        """``"joint"`` or ``"cartesian"``: the plan the controller follows."""
        return str(self.spec.reference)

    def build(self, robot: Any) -> Any:
        """The controller for ``robot``.

        Raises:
            ConfigError: the gains do not fit the robot (e.g. 7 gains for a 6-joint arm).
        """
        try:
            return self.spec.build(robot, self.gains)
        except InvalidInputError as exc:
            if isinstance(exc, ConfigError):
                raise
            raise ConfigError(f"controller.{exc}") from None

    def rest_posture(self, robot: Any) -> Any:
        """θ̄ [rad] of the controller's posture term (the ready pose when not configured)."""
        import numpy as np

        rest = getattr(self.gains, "rest_posture", ())
        return np.array(rest, dtype=float) if rest else robot.q_ready


#: The tables any experiment kind may read, with their types. A kind names the ones it reads
#: (:attr:`~kinodyn.study.kinds.ExperimentKind.tables`) and may add its own.
COMMON_TABLES: dict[str, type] = {
    "robot": RobotConfig,
    "goals": GoalsConfig,
    "ik": IKConfig,
    "plant": PlantConfig,
    "trajectory": TrajectoryConfig,
    "controller": ControllerConfig,
    "video": VideoConfig,
}
#: Top-level keys of every experiment.
TOP_LEVEL = ("name", "kind", "description", "seed")


@dataclass(frozen=True)
class ExperimentConfig:
    """One experiment, as in ``experiments/<name>.toml``: a name, its kind, and the tables that
    kind reads (``cfg.plant``, ``cfg.controller``, ...; see ``cfg.tables``).

    Attributes:
        name: the run folder's name (a plain folder name).
        kind: the experiment kind (``kinodyn list`` shows them).
        description: one line.
        seed: the seed of every random choice in the run.
        tables: table name -> its typed config (only the tables the kind reads).
        overrides: the ``--set`` items and robot preset applied on top of the file.
        source: the file it was loaded from (set by the loader).
    """

    name: str
    kind: str
    description: str = ""
    seed: int = 0
    tables: Mapping[str, Any] = field(default_factory=dict)
    overrides: tuple[str, ...] = ()
    source: str = ""

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__") or name == "tables":
            raise AttributeError(name)
        tables = self.__dict__.get("tables", {})
        if name in tables:
            return tables[name]
        raise AttributeError(
            f"an experiment of kind {self.__dict__.get('kind')!r} has no table {name!r}; "
            f"its tables: {', '.join(sorted(tables)) or '(none)'}"
        )

    def to_dict(self) -> dict[str, Any]:
        """The resolved config as plain data (paths made absolute), as stored in run folders."""
        d: dict[str, Any] = {k: getattr(self, k) for k in TOP_LEVEL}
        for name, value in self.tables.items():
            if isinstance(value, ControllerConfig):
                d[name] = {"type": value.type, **dataclasses.asdict(value.gains)}
                if value.max_torque_rate:
                    d[name]["max_torque_rate"] = value.max_torque_rate
            else:
                d[name] = dataclasses.asdict(value)
        if "robot" in self.tables and self.robot.urdf:
            d["robot"]["urdf"] = str(self.robot_urdf())
        if "goals" in self.tables and self.goals.file:
            d["goals"]["file"] = str(self.resolve(self.goals.file).resolve())
        d["overrides"] = list(self.overrides)
        d["source"] = self.source
        return d

    def robot_urdf(self) -> Any:
        """The URDF path (absolute, or ``package://...``), ``None`` for the default robot."""
        if "robot" not in self.tables or not self.robot.urdf:
            return None
        urdf = self.robot.urdf
        return urdf if urdf.startswith("package://") else self.resolve(urdf).resolve()

    def build_robot(self) -> Any:
        """The :class:`~kinodyn.model.robot.RobotModel` this experiment runs on."""
        from ..model.robot import RobotModel

        r = self.robot if "robot" in self.tables else RobotConfig()
        return RobotModel(
            self.robot_urdf(),
            ee_frame=r.ee_frame or None,
            arm_joints=r.arm_joints or None,
            ready=r.ready or None,
        )

    def resolve(self, relative: str) -> Path:
        """A path in the config, relative to the config file's folder."""
        base = Path(self.source).parent if self.source else EXPERIMENTS_DIR
        return (base / relative).expanduser()


# ---------------------------------------------------------------------- strict loading
def positive(key: str, value: float) -> None:
    """Raise :class:`ConfigError` unless ``value`` > 0."""
    if not value > 0:
        raise ConfigError(f"{key}: must be > 0, received {value}")


def non_negative(key: str, value: float) -> None:
    """Raise :class:`ConfigError` unless ``value`` >= 0."""
    if not value >= 0:
        raise ConfigError(f"{key}: must be >= 0, received {value}")


def _check_values(cfg: ExperimentConfig) -> None:
    """Value ranges the types cannot say, for the common tables the experiment has."""
    from .rundir import check_run_name

    check_run_name(cfg.name, "name")  # it names the run folder: never a path
    t = cfg.tables
    if "plant" in t:
        dt = cfg.plant.time_step
        positive("plant.time_step", dt)
        if dt > 0.01:
            raise ConfigError(f"plant.time_step: at most 0.01 s for a torque loop, received {dt} s")
        non_negative("plant.joint_damping", cfg.plant.joint_damping)
        try:
            engine = PLANTS.get(cfg.plant.engine)
        except ConfigError as exc:
            raise ConfigError(f"plant.engine: {exc}") from None
        if engine.real:
            if not cfg.plant.address:
                raise ConfigError(
                    f"plant.address: plant.engine = {engine.name!r} drives a real robot and "
                    'needs its address, e.g. --set plant.address="172.16.0.2"'
                )
            if cfg.plant.model != "ideal":
                raise ConfigError(
                    f"plant.model: a real robot is its own model; plant.engine = "
                    f"{engine.name!r} takes plant.model = 'ideal', received {cfg.plant.model!r}"
                )
            fo = cfg.plant.fci
            for key in ("start_tolerance", "move_speed", "max_torque_rate", "position_tolerance",
                        "mass_tolerance"):  # fmt: skip
                positive(f"plant.fci.{key}", getattr(fo, key))
        fr = cfg.plant.franka
        for key in ("noise_q", "noise_dq", "max_torque_rate"):
            non_negative(f"plant.franka.{key}", getattr(fr, key))
        if not 0 <= fr.delay_ticks <= 1000:
            raise ConfigError(
                f"plant.franka.delay_ticks: expected 0 to 1000, received {fr.delay_ticks}"
            )
    if "trajectory" in t:
        positive("trajectory.segment_duration", cfg.trajectory.segment_duration)
        non_negative("trajectory.hold", cfg.trajectory.hold)
        if "plant" in t and cfg.plant.time_step * 10 > cfg.trajectory.segment_duration:
            raise ConfigError(
                f"trajectory.segment_duration: at least 10 time steps "
                f"({10 * cfg.plant.time_step:g} s), received {cfg.trajectory.segment_duration} s"
            )
    if "ik" in t:
        positive("ik.epsilon", cfg.ik.epsilon)
        try:  # the IK options' own checks (λ range, α in (0, 1], ...), before anything runs
            cfg.ik.options(cfg.seed, nullspace=True)
        except InvalidInputError as exc:
            raise ConfigError(f"ik.{exc}") from None
    if "video" in t:
        for key, low, high in (("fps", 1, 240), ("width", 16, 3840), ("height", 16, 2160)):
            value = getattr(cfg.video, key)
            if not low <= value <= high:
                raise ConfigError(f"video.{key}: expected {low} to {high}, received {value}")


def _controller(table: Any) -> ControllerConfig:
    """The ``[controller]`` table: ``type`` picks the controller, the rest are its gains."""
    from ..control import CONTROLLERS

    if not isinstance(table, dict):
        raise ConfigError(f"controller: expected a table, received {table!r}"[:300])
    table = dict(table)
    ctype = table.pop("type", DEFAULT_CONTROLLER)
    rate = coerce("controller.max_torque_rate", table.pop("max_torque_rate", 0.0), float)
    non_negative("controller.max_torque_rate", rate)
    if not isinstance(ctype, str):
        raise ConfigError(f"controller.type: expected a name, received {ctype!r}")
    try:
        spec = CONTROLLERS.get(ctype)
    except ConfigError as exc:
        raise ConfigError(f"controller.type: {exc}") from None
    try:
        gains = build_table(spec.gains, table, "controller")
    except InvalidInputError as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(f"controller.{exc}") from None
    return ControllerConfig(ctype, gains, rate)


def kind_tables(kind: str) -> dict[str, type]:
    """The tables an experiment of ``kind`` reads, with their types.

    Raises:
        ConfigError: unknown kind (the message lists the known ones).
    """
    from .kinds import KINDS

    try:
        return dict(KINDS.get(kind).tables)
    except ConfigError as exc:
        raise ConfigError(f"kind: {exc}") from None


def config_from_dict(
    data: dict[str, Any], source: str = "", overrides: typing.Sequence[str] = ()
) -> ExperimentConfig:
    """Build and check an :class:`ExperimentConfig` from a parsed TOML table: the kind's
    tables only (a table or key the kind does not read is an error naming the valid ones)."""
    data = json.loads(json.dumps(data))  # deep copy, plain types
    for key in ("name", "kind"):
        if key not in data:
            raise ConfigError(f"config: missing required key {key!r}")
    kind = data["kind"]
    if not isinstance(kind, str):
        raise ConfigError(f"kind: expected a name, received {kind!r}")
    tables = kind_tables(kind)
    unknown = sorted(set(data) - set(TOP_LEVEL) - set(tables))
    if unknown:
        raise ConfigError(
            f"unknown key{'s' if len(unknown) > 1 else ''} {', '.join(map(repr, unknown))} "
            f"for an experiment of kind {kind!r}; valid keys: "
            f"{', '.join(sorted([*TOP_LEVEL, *tables]))}"
        )
    top = {k: data[k] for k in TOP_LEVEL if k in data}
    top_types: dict[str, Any] = {"name": str, "description": str, "seed": int}
    for key, tp in top_types.items():
        if key in top:
            top[key] = coerce(key, top[key], tp)
    built: dict[str, Any] = {}
    for name, tp in tables.items():
        value = data.get(name, {})
        built[name] = _controller(value) if tp is ControllerConfig else build_table(tp, value, name)
    cfg = ExperimentConfig(**top, tables=built, overrides=tuple(overrides), source=source)
    _check_values(cfg)
    from .kinds import KINDS

    KINDS.get(kind).check_config(cfg)
    return cfg


def override_applies(data: dict[str, Any], item: str) -> bool:
    """Whether ``--set item`` names a key an experiment with parsed TOML ``data`` reads (its
    kind has the table, and the table — or the chosen controller's gains — has the key).
    ``kinodyn run all --set trajectory.hold=0`` applies such an item to the experiments that
    read it and leaves the others alone."""
    key = item.split("=", 1)[0].strip()
    parts = key.split(".")
    if len(parts) == 1:
        return parts[0] in TOP_LEVEL
    try:
        tables = kind_tables(str(data.get("kind")))
    except ConfigError:
        return True  # the kind error itself will be reported
    if parts[0] not in tables:
        return False
    tp = tables[parts[0]]
    if tp is ControllerConfig:
        if parts[1] in ("type", "max_torque_rate"):
            return True
        from ..control import CONTROLLERS

        ctype = data.get("controller", {}).get("type", DEFAULT_CONTROLLER)
        try:
            tp = CONTROLLERS.get(ctype).gains
        except ConfigError:
            return True
    if dataclasses.is_dataclass(tp):
        return parts[1] in {f.name for f in dataclasses.fields(tp)}
    return True


def load_config(
    path: str | Path,
    overrides: typing.Sequence[str] = (),
    *,
    robot: str | Path | None = None,
    notices: list[str] | None = None,
    skip_foreign: bool = False,
    skipped: list[str] | None = None,
) -> ExperimentConfig:
    """Read an experiment TOML, apply a robot preset and ``key=value`` overrides (values in
    TOML syntax).

    Args:
        path: the experiment file.
        overrides: ``--set`` items, applied last.
        robot: a robot preset name or file (:mod:`kinodyn.study.presets`), applied before overrides.
        notices: if given, receives a line for every override that replaces a value the file
            sets explicitly.
        skip_foreign: leave out overrides of keys this experiment does not read (see
            :func:`override_applies`) instead of refusing them; they go to ``skipped``.

    Raises:
        ConfigError: unreadable file, bad TOML, unknown key or bad value.
    """
    from .._validation import read_text_file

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
    applied: list[str] = []
    if robot is not None:
        preset = load_preset(robot)
        for ctype, table in preset.controllers.items():  # every gain table, used here or not
            try:
                _controller({"type": ctype, **table})
            except ConfigError as exc:
                raise ConfigError(f"{preset.source}: [controllers.{ctype}]: {exc}") from None
        if isinstance(data.get("kind"), str):
            preset.apply(data, path.stem, tuple(kind_tables(data["kind"])), DEFAULT_CONTROLLER)
        applied.append(f"robot={preset.name}")
    for item in overrides:
        if skip_foreign and "=" in item and not override_applies(data, item):
            if skipped is not None:
                skipped.append(item)
            continue
        replaced = apply_override(data, item)
        if replaced is not None and notices is not None:
            notices.append(f"{data.get('name', path.stem)}: --set {item} replaces {replaced}")
        applied.append(item)
    return config_from_dict(data, str(path.resolve()), applied)


def apply_override(data: dict[str, Any], item: str) -> str | None:
    """Apply one ``a.b.c=value`` to a nested dict; the value is parsed as TOML, else a string.

    Returns ``"key = old value"`` when the key already had a value (else ``None``)."""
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
    old = node.get(parts[-1], _MISSING)
    node[parts[-1]] = value
    return None if old is _MISSING else f"{key} = {json.dumps(old)}"


_MISSING = object()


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
    "joint-space-franka",
    "resolved-rate",
    "resolved-rate-franka",
    "resolved-rate-nullspace",
    "resolved-rate-no-gravity",
    "resolved-rate-no-gravity-no-stops",
    "impedance",
    "impedance-franka",
    "impedance-franka-no-friction",
    "impedance-franka-no-friction-no-armature",
    "impedance-franka-ideal-signals",
    "impedance-no-damping",
    "impedance-no-damping-no-stops",
    "impedance-push",
    "pose-impedance",
    "pose-impedance-example-gains",
    "pose-osc",
    "pose-goals-impedance",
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

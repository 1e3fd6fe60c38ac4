"""The Plant protocol: what the closed loop needs from a simulated (or real) arm.

A plant is anything with::

    nq: int                  # actuated joints
    time_step: float         # [s] per step
    reset(q, dq=None) -> PlantState
    state() -> PlantState
    step(tau) -> StepResult  # apply τ_cmd [N·m] for one time step
    set_external_force(force_W) -> None   # push the end-effector frame [N], world axes
    close() -> None

and, so that every experiment can check its model against it before running,
``probe(q) -> PlantProbe`` (the end-effector position, gravity torques and mass matrix the
engine computes at ``q``). :func:`check_plant_matches_model` compares those with the model and
refuses a silently different simulation with the numbers.

A plant the compiled loop (:mod:`kinodyn.loop.compiled`) can step also has
``compiled_engine() -> LoopAccess | str`` (what the loop needs, or why it cannot) and
``advanced_by(StepsTaken) -> (PlantState, τ_limit or None)`` (the loop stepped its engine).

The runner (:mod:`kinodyn.loop.runner`) talks to plants only through this protocol. Engines are
found by name in :data:`PLANTS`, as controllers are: a user's engine named in a config as
``plant.engine = "package.module:Name"`` is built like a built-in.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np

from ..errors import BackendError, ConfigError
from ..registry import Registry


class PlantState(NamedTuple):
    """Measured state of the arm at time ``t``.

    Attributes:
        t: simulation time [s].
        q: joint positions [rad], shape (nq,).
        dq: joint velocities [rad/s], shape (nq,).
    """

    t: float
    q: np.ndarray
    dq: np.ndarray


class StepResult(NamedTuple):
    """The torques of one step [N·m], each shape (nq,).

    Attributes:
        tau_cmd: what the controller commanded.
        tau_motor: after saturation at the effort limits.
        tau_applied: what the joints received from the motors (τ_motor − b·q̇).
        tau_limit: what the joint stops applied (0 on joints away from their position
            limits; ``None`` if the plant cannot tell).
        state: the state the step ended in, when the step read it anyway (a plant's
            declared fast path: the loop then takes it instead of calling ``state()``);
            ``None``: the loop calls ``state()``.
    """

    tau_cmd: np.ndarray
    tau_motor: np.ndarray
    tau_applied: np.ndarray
    tau_limit: np.ndarray | None = None
    state: PlantState | None = None


class PlantProbe(NamedTuple):
    """What the engine computes at one configuration (for the model check).

    Attributes:
        p_WE: end-effector position [m], (3,).
        gravity: G(q) [N·m], (nq,).
        mass_matrix: M(q) [kg·m²], (nq, nq).
    """

    p_WE: np.ndarray
    gravity: np.ndarray
    mass_matrix: np.ndarray


class LoopAccess(NamedTuple):
    """What the compiled loop needs from a plant (``plant.compiled_engine()``).

    Attributes:
        engine: the engine's handles (``plants.bullet_api.BulletEngine`` or
            ``plants.mujoco_api.MuJoCoEngine``).
        effort_limit: τ_max [N·m], (nq,): the motors saturate there.
        joint_damping: b [N·m·s/rad], (nq,): τ_applied = τ_motor − b·q̇.
        time_step: [s].
        q, dq: the engine's state now [rad, rad/s], (nq,) each.
        gravity_W: the engine's gravity [m/s²], world axes, (3,).
        armature: a [kg·m²] the torque path corrects for, (nq,), or shape (0,) for none.
        friction: Gaz et al.'s φ1, φ2, φ3 as rows, (3, nq), or shape (0, nq) for none.
        delay_ticks, noise_q, noise_dq, max_command_step, rng, last_acting: the signal path of
            a :class:`~kinodyn.plants.franka.FrankaPlant` around the engine (delay [ticks],
            noise standard deviations [rad, rad/s], the largest change of the acting command
            per tick [N·m], the noise generator, and the buffer where the loop keeps the last
            acting command); none by default.
    """

    engine: Any
    effort_limit: np.ndarray
    joint_damping: np.ndarray
    time_step: float
    q: np.ndarray
    dq: np.ndarray
    gravity_W: np.ndarray
    armature: np.ndarray
    friction: np.ndarray
    delay_ticks: int = 0
    noise_q: float = 0.0
    noise_dq: float = 0.0
    max_command_step: float = 0.0
    rng: np.random.Generator | None = None
    last_acting: np.ndarray | None = None


class StepsTaken(NamedTuple):
    """The steps a compiled loop took on a plant's engine (``plant.advanced_by``).

    Attributes:
        q, dq: the engine's true state each step started from [rad, rad/s], (steps, nq).
        tau_cmd, tau_motor, tau_applied: the torques of each step [N·m], (steps, nq).
        forces_W: the force on the end-effector frame in each step [N], world axes,
            (steps, 3), or ``None`` for none.
    """

    q: np.ndarray
    dq: np.ndarray
    tau_cmd: np.ndarray
    tau_motor: np.ndarray
    tau_applied: np.ndarray
    forces_W: np.ndarray | None = None


@runtime_checkable
class Plant(Protocol):
    """A simulated arm driven by joint torques (see the module docstring)."""

    nq: int
    time_step: float

    def reset(self, q: object, dq: object | None = None) -> PlantState: ...

    def state(self) -> PlantState: ...

    def step(self, tau: np.ndarray) -> StepResult: ...

    def set_external_force(self, force_W: object | None) -> None: ...

    def close(self) -> None: ...


@dataclass(frozen=True)
class PlantSpec:
    """A plant engine as the registry knows it (``plant.engine = "<name>"`` in a config).

    Attributes:
        name: the name configs use (``"pybullet"``, or ``"package.module:Name"``).
        factory: ``(urdf_path, *, arm_joints, ee_frame, time_step, joint_damping, gravity,
            joint_limits, joint_model, **options) -> Plant``: a :class:`Plant` of that URDF
            (the model's), its joints and end-effector frame; ``options`` those below.
        description: one line for ``kinodyn list``.
        window: it takes ``mode="gui"`` (a live window) and ``floor``.
        pictures: its plants have ``camera_image`` (videos).
        real: a real robot (the factory also takes ``address`` and ``options``; it has no
            engine to probe, and checks the model against the robot itself).
    """

    name: str
    factory: Callable[..., Any]
    description: str = ""
    window: bool = False
    pictures: bool = False
    real: bool = False

    def build(self, urdf_path: Any, **kwargs: Any) -> Any:
        """The plant of ``urdf_path`` (the keyword arguments as :attr:`factory` takes them)."""
        return self.factory(urdf_path, **kwargs)


def plant_spec(name: str, obj: Any) -> PlantSpec:
    """Turn what an engine name points at (a :class:`PlantSpec`, or a plant class or factory
    taking the arguments of :attr:`PlantSpec.factory`) into a spec.

    Raises:
        ConfigError: ``obj`` is not callable.
    """
    if isinstance(obj, PlantSpec):
        return obj
    if not callable(obj):
        raise ConfigError(
            f"plant engine {name!r}: expected a plant class or factory, received {obj!r}"[:300]
        )
    doc = (getattr(obj, "__doc__", None) or "").strip().splitlines()
    return PlantSpec(name, obj, doc[0] if doc else "",
                     window=bool(getattr(obj, "window", False)),
                     pictures=callable(getattr(obj, "camera_image", None)))  # fmt: skip


#: The plant engines by name: the built-ins (registered by :mod:`kinodyn.plants`), anything
#: passed to :func:`register_plant`, ``"package.module:Name"`` and the ``kinodyn.plants``
#: entry-point group.
PLANTS: Registry[PlantSpec] = Registry("plant engine", "kinodyn.plants", plant_spec)


def register_plant(name: str, obj: Any, *, replace: bool = False) -> PlantSpec:
    """Make ``obj`` (a plant class or factory, or a :class:`PlantSpec`) available as
    ``plant.engine = "<name>"`` in experiment configs."""
    return PLANTS.register(name, obj, replace=replace)


def check_joint_damping(value: Any, nq: int) -> np.ndarray:
    """Viscous joint damping b [N·m·s/rad] as a (nq,) array >= 0 (a scalar serves every joint).

    Raises:
        InvalidInputError: wrong shape, non-finite or negative.
    """
    from .._validation import check_array
    from ..errors import InvalidInputError

    b = np.full(nq, value, dtype=float) if np.ndim(value) == 0 else value
    b = check_array("joint_damping", b, (nq,))
    if np.any(b < 0):
        raise InvalidInputError(
            f"joint_damping: expected >= 0 N·m·s/rad, received {b.tolist()} "
            "(the reference study's 'damping factor -0.1' is b = 0.1 here)"
        )
    return b


def plain_vector(a: np.ndarray) -> bool:
    """Whether a float64 vector has the layout a plant's step bound to its argument types
    takes (C-contiguous and writeable: numba types read-only and strided arrays apart, and an
    entry point bound to one type must not be handed another)."""
    flags = a.flags
    return bool(flags.c_contiguous and flags.writeable)


def joint_damping_property() -> property:
    """The ``joint_damping`` property every engine plant has: b [N·m·s/rad], shape (nq,),
    validated by :func:`check_joint_damping` on assignment (stored in ``_b``)."""

    def get(self: Any) -> np.ndarray:
        return np.array(self._b, copy=True)

    def set_(self: Any, value: Any) -> None:
        self._b = check_joint_damping(value, self.nq)

    return property(get, set_, doc="Viscous joint damping b [N·m·s/rad], shape (nq,).")


#: Largest model/plant disagreement accepted by :func:`check_plant_matches_model`.
MODEL_TOLERANCE = {"position [m]": 1e-6, "gravity [N·m]": 1e-6, "mass matrix [kg·m²]": 1e-6}


def check_plant_matches_model(
    plant: object, robot: object, *, samples: int = 3, seed: int = 0
) -> dict[str, float]:
    """Compare the plant's FK, G and M with the model's at ``samples`` random configurations
    (and the ready pose); returns the largest differences.

    Raises:
        BackendError: a difference exceeds :data:`MODEL_TOLERANCE`; the message quotes it and
            the configuration, so a silently different simulation never runs.
    """
    rng = np.random.default_rng(seed)
    configurations = [robot.q_ready, *robot.random_configurations(rng, samples, margin=0.1)]  # type: ignore[attr-defined]
    worst = dict.fromkeys(MODEL_TOLERANCE, 0.0)
    where: dict[str, np.ndarray] = {}
    for q in configurations:
        probe = plant.probe(q)  # type: ignore[attr-defined]
        diffs = {
            "position [m]": np.abs(probe.p_WE - robot.position(q)).max(),  # type: ignore[attr-defined]
            "gravity [N·m]": np.abs(probe.gravity - robot.gravity(q)).max(),  # type: ignore[attr-defined]
            "mass matrix [kg·m²]": np.abs(probe.mass_matrix - robot.mass_matrix(q)).max(),  # type: ignore[attr-defined]
        }
        for key, value in diffs.items():
            if value > worst[key]:
                worst[key], where[key] = float(value), q
    bad = {k: v for k, v in worst.items() if v > MODEL_TOLERANCE[k]}
    if bad:
        key = next(iter(bad))
        raise BackendError(
            f"the plant and the model disagree: {key} differs by {bad[key]:.3g} "
            f"(tolerance {MODEL_TOLERANCE[key]:g}) at q = {np.round(where[key], 3).tolist()}; "
            + "; ".join(f"{k} {v:.3g}" for k, v in worst.items())
            + ". Check the URDF's inertias, masses and joint axes"
        )
    return worst

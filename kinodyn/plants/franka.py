"""A more realistic Panda: what the real arm has and the URDF lacks, on top of any engine.

Each effect is switchable and documented with its source (``docs/experiments/impedance.md``,
"A realistic Panda"):

- **Reflected rotor inertia (armature)** ``a`` [kg·m²] per joint: the joint-space inertia
  becomes M(q) + diag(a). No value is published by Franka; 0.1 kg·m² on every joint is the
  modelling choice of MuJoCo Menagerie's Panda (``<joint armature="0.1">``).
- **Joint friction** identified by Gaz, Cognetti, Oliva, Robuffo Giordano and De Luca,
  "Dynamic Identification of the Franka Emika Panda Robot With Retrieval of Feasible
  Parameters Using Penalty-Based Optimization", IEEE RA-L 2019, per joint i:

      τ_f,i(q̇_i) = φ1,i / (1 + exp(−φ2,i (q̇_i + φ3,i))) − φ1,i / (1 + exp(−φ2,i φ3,i))

  with their published φ (:data:`GAZ_2019_FRICTION`): the torque friction takes from the
  motor, so the joint receives τ_motor − b q̇ − τ_f(q̇). τ_f(0) = 0.
- **Actuation delay**: the command of tick k acts during tick k + d (d = 1: one 1 ms tick, the
  real control loop's round trip).
- **Encoder noise**: seeded Gaussian noise on the measured q [rad] and q̇ [rad/s].
- **Torque-rate limit** [N·m/s]: the command reaching the joints changes by at most this rate.

Armature and friction act inside the engine's torque path (:mod:`kinodyn.plants.torque_path`,
which calls :meth:`JointModel.joint_friction`); delay, noise and the rate limit act on the signals, in
:class:`FrankaPlant`, which wraps any :class:`~kinodyn.plants.Plant`.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validation import check_array, check_positive_int, check_scalar, is_finite_vector
from ..errors import InvalidInputError
from ..model.signals import measured, rate_limited
from .base import LoopAccess, PlantProbe, PlantState, StepResult, StepsTaken
from .torque_path import friction_torque

#: Gaz et al. (IEEE RA-L 2019) friction coefficients of the Panda's joints 1-7: φ1 [N·m],
#: φ2 [s/rad], φ3 [rad/s] (their code repository, ``franka_model.h``).
GAZ_2019_FRICTION: dict[str, tuple[float, ...]] = {
    "phi1": (0.54615, 0.87224, 0.64068, 1.2794, 0.83904, 0.30301, 0.56489),
    "phi2": (5.1181, 9.0657, 10.136, 5.5903, 8.3469, 17.133, 10.336),
    "phi3": (0.039533, 0.025882, -0.04607, 0.036194, 0.026226, -0.021047, 0.0035526),
}
#: Reflected rotor inertia of each joint [kg·m²] (MuJoCo Menagerie's Panda; not identified).
MENAGERIE_ARMATURE = (0.1,) * 7


@dataclass(frozen=True)
class JointModel:
    """What the joints add to the rigid bodies: armature [kg·m²] and friction (φ per joint).

    ``None`` switches an effect off.
    """

    armature: tuple[float, ...] | None = None
    friction: dict[str, tuple[float, ...]] | None = None

    def check(self, nq: int) -> JointModel:
        """Validate against ``nq`` joints; returns self."""
        if self.armature is not None:
            a = check_array("armature", self.armature, (nq,))
            if np.any(a < 0):
                raise InvalidInputError(f"armature: expected >= 0 kg·m², received {a.tolist()}")
        if self.friction is not None:
            for key in ("phi1", "phi2", "phi3"):
                check_array(f"friction.{key}", self.friction[key], (nq,))
        return self

    def loop_arrays(self, nq: int) -> tuple[np.ndarray, np.ndarray]:
        """(armature (nq,) or (0,), friction φ1, φ2, φ3 as rows (3, nq) or (0, nq)): this
        model as the torque path (:mod:`kinodyn.plants.torque_path`) takes it."""
        armature = np.zeros(0) if self.armature is None else np.asarray(self.armature, float)
        friction = np.zeros((0, nq))
        if self.friction is not None:
            friction = np.array([self.friction[k] for k in ("phi1", "phi2", "phi3")], float)
        return armature, friction

    def joint_friction(self, dq: np.ndarray) -> np.ndarray:
        """τ_f(q̇) [N·m] (zeros without friction), by :func:`~kinodyn.plants.torque_path.friction_torque`."""
        if self.friction is None:
            return np.zeros_like(dq)
        return friction_torque(np.asarray(dq, float), self.loop_arrays(len(dq))[1])  # type: ignore[no-any-return]


class FrankaPlant:
    """Delay, encoder noise and a torque-rate limit around any plant (see the module docstring).

    Args:
        inner: the engine plant (with armature and friction set on it, if wanted).
        delay_ticks: ticks between a command and its action (0: none).
        noise_q: standard deviation of the position noise [rad] (0: none).
        noise_dq: standard deviation of the velocity noise [rad/s] (0: none).
        max_torque_rate: largest rate of the command reaching the joints [N·m/s] (0: none).
        seed: the noise's seed (same seed, same noise).
    """

    def __init__(
        self,
        inner: Any,
        *,
        delay_ticks: int = 1,
        noise_q: float = 0.0,
        noise_dq: float = 0.0,
        max_torque_rate: float = 0.0,
        seed: int = 0,
    ) -> None:
        self.inner = inner
        self.nq: int = inner.nq
        self.time_step: float = inner.time_step
        self.delay_ticks = check_positive_int("delay_ticks", delay_ticks, minimum=0)
        self.noise_q = check_scalar("noise_q", noise_q, low=0.0, unit="rad")
        self.noise_dq = check_scalar("noise_dq", noise_dq, low=0.0, unit="rad/s")
        self.max_torque_rate = check_scalar("max_torque_rate", max_torque_rate, low=0.0)
        self.seed = int(seed)
        self._rng = np.random.default_rng(self.seed)
        self._queue: deque[np.ndarray] = deque()
        self._last: np.ndarray | None = None
        self._acting = np.zeros(self.nq)  # the compiled loop's last acting command

    # the Plant protocol
    def reset(self, q: object, dq: object | None = None) -> PlantState:
        self._queue.clear()
        self._last = None
        self._rng = np.random.default_rng(self.seed)
        self.inner.reset(q, dq)
        return self.state()

    def state(self) -> PlantState:
        s = self.inner.state()
        if self.noise_q == 0.0 and self.noise_dq == 0.0:
            return s
        z_q = self._rng.standard_normal(self.nq)  # q's noise, then q̇'s, as the compiled loop
        z_dq = self._rng.standard_normal(self.nq)
        return PlantState(
            s.t, measured(s.q, self.noise_q, z_q), measured(s.dq, self.noise_dq, z_dq)
        )

    def step(self, tau: np.ndarray) -> StepResult:
        # a copy either way: the command waits in the queue while the caller may reuse its array
        tau = tau.copy() if is_finite_vector(tau, self.nq) else check_array("tau", tau, (self.nq,))
        if self.delay_ticks:
            if not self._queue:  # before the first command arrives the joints hold the first
                self._queue.extend([tau] * self.delay_ticks)
            self._queue.append(tau)
            acting = self._queue.popleft()
        else:
            acting = tau
        if self.max_torque_rate > 0 and self._last is not None:
            acting = rate_limited(acting, self._last, self.max_torque_rate * self.time_step)
        self._last = acting
        res = self.inner.step(acting)
        return StepResult(tau, res.tau_motor, res.tau_applied, res.tau_limit)

    def set_external_force(self, force_W: object | None) -> None:
        self.inner.set_external_force(force_W)

    # compiled loops (kinodyn.loop.compiled)
    def compiled_engine(self) -> LoopAccess | str:
        """The inner plant's :class:`~kinodyn.plants.base.LoopAccess` with this signal path, or
        why there is none."""
        access = getattr(self.inner, "compiled_engine", None)
        if not callable(access):
            return f"{type(self.inner).__name__} offers no engine access"
        engine = access()
        if isinstance(engine, str):
            return engine
        return engine._replace(  # type: ignore[no-any-return]
            delay_ticks=self.delay_ticks,
            noise_q=self.noise_q,
            noise_dq=self.noise_dq,
            max_command_step=self.max_torque_rate * self.time_step,
            rng=self._rng,
            last_acting=self._acting,  # the loop keeps the last acting command here
        )

    def advanced_by(self, steps: StepsTaken) -> tuple[PlantState, np.ndarray | None]:
        """Account for the steps a compiled loop took (see ``PyBulletPlant.advanced_by``; q, q̇
        are the engine's true states): the queue holds the last commands, the rate limit
        continues from the last acting command, and the noise generator has moved on."""
        if len(steps.q):
            if self.delay_ticks:
                history = [steps.tau_cmd[0]] * self.delay_ticks + list(steps.tau_cmd)
                self._queue = deque(c.copy() for c in history[-self.delay_ticks :])
            self._last = self._acting.copy()
        return self.inner.advanced_by(steps)  # type: ignore[no-any-return]

    def probe(self, q: object) -> PlantProbe:
        return self.inner.probe(q)  # the engine's rigid bodies: the URDF the model reads

    def close(self) -> None:
        self.inner.close()

    def __enter__(self) -> FrankaPlant:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def camera_image(self, *args: Any, **kwargs: Any) -> Any:
        """The engine's camera (videos)."""
        return self.inner.camera_image(*args, **kwargs)

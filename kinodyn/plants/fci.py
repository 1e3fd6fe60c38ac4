"""A real Franka (FR3) through the robot's own interface: the Franka Control Interface, spoken by
libfranka through Franka's Python bindings, ``pylibfranka`` (``pip install -e ".[robot]"``).
``plant.engine = "fci"`` with ``plant.address``; deferred: this module imports pylibfranka, and
only a plant of this engine imports this module.

The interface's rules, which this plant keeps:

- libfranka's torques are "joint-level torque commands without gravity and friction": the robot
  adds its own, τ_c = τ_d + τ_f + τ_g. The controller's law computes τ with G(q) of kinodyn's
  model (every law compensates gravity on a simulated arm); this plant sends
  τ_d = τ − G(q) at the measured q, so that the arm receives the law's other terms plus the
  robot's own gravity compensation. Both τ_d and G are recorded (``records``).
- A command every 1 ms tick: the loop calls :meth:`step` once per tick, which writes the
  command and blocks until the robot's next state.
- Torque rate ≤ 1000 N·m/s: τ_d changes by at most 1 N·m per tick (aimed one libfranka
  ``kLimitEps`` inside the limit, as ``franka::limitRate`` aims) against both the τ_d the
  robot reports as last received (``tau_J_d``, what libfranka's own limiter starts from) and
  the last command sent (franka_ros's ``saturateTorqueRate``), from τ_d = 0 at the start of
  the session. Either alone was seen to trip the robot's check on a loaded host: a state a
  cycle old names a reference the robot has already moved past; a command that never arrived
  is not the robot's reference.
- Every session opens with :data:`PRIME_TICKS` commands of τ_d = 0 answered at once, before the
  law's first torque. A command that misses its cycle is applied but is not the robot's
  reference; when the *first* commands of a session miss theirs (a loaded host, the loop's
  first tick), the robot still judges the next one against its start, over one cycle, while
  its reported τ_d has followed the applied commands: seen on franka-sim as
  ``controller_torque_discontinuity`` (1008 N·m/s) two ticks into 5 of 15 runs, on a run
  whose law asked for a 1 N·m step at once. After zeros the reference is 0 whichever of them
  counted, and a late command is judged over the cycles that really passed.
- On a reflex (a limit violated), a collision, a late packet or a lost connection the robot
  stops the motion: :meth:`step` raises :class:`RobotStopped` with the robot's error named;
  the run ends incomplete, its folder written. The robot is then in its reflex mode: recover it
  in Desk, or with ``pylibfranka.Robot.automatic_error_recovery()``; the next run of this plant
  tries that recovery first (:attr:`FciOptions.recover`).

At connection (:meth:`reset`) the plant checks kinodyn's model against the robot: the pose of
the frame the robot's ``O_T_EE`` describes (FK at the robot's q) and, for an arm without an
end-effector load, the mass matrix against libfranka's model; a mismatch refuses the start with
the numbers. A real arm cannot be teleported: ``reset(q)`` refuses to start far from ``q``, or
first moves the arm there with a slow joint motion (:attr:`FciOptions.start`).
"""

from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from .._validation import check_array
from ..errors import BackendError, InvalidInputError, RunStoppedError
from ..model.arms import MOVE_KD, MOVE_KP, bare_arm
from ..model.robot import RobotModel
from ..model.signals import rate_limited
from .base import PlantState, StepResult

#: libfranka's ``kLimitEps`` (``rate_limiting.h``): its rate limiter's margin inside a limit.
LIMIT_EPS = 1e-3
#: Commands of τ_d = 0 that open every torque session (:meth:`FciPlant._prime`), 5 ms.
PRIME_TICKS = 5
#: What a session records per tick (see :meth:`FciPlant.records`).
RECORDS = ("tau_sent", "tau_d_robot", "gravity", "tau_robot", "x_robot", "t_robot")


class RobotStopped(RunStoppedError):
    """The robot stopped the motion (a reflex, a collision, a late or lost packet); the message
    names its errors. A stopped run, not bad input: raised inside a run it ends the run with
    its partial folder; raised while moving to the plan's start, before any tick, it ends the
    command with exit 1 and no folder."""

    def __init__(self, message: str) -> None:
        super().__init__(message, interrupted=False, folder="")


@dataclass(frozen=True)
class FciOptions:
    """How the plant talks to the robot (``[plant.fci]`` of an experiment).

    Attributes:
        realtime: ``"enforce"`` (libfranka's default: the process must get real-time
            scheduling, as Franka asks of a real robot's host) or ``"ignore"`` (a kernel without
            the real-time patch; the protocol simulator's tests).
        start: ``"refuse"`` a start more than ``start_tolerance`` from the plan's first q, or
            ``"move"`` the arm there first with a slow joint-position motion.
        start_tolerance: [rad], the largest joint offset accepted as "at the start".
        move_speed: [rad/s], the largest joint speed of that motion (a quintic in time).
        max_torque_rate: [N·m/s], the rate limit of τ_d (libfranka's, 1000).
        frame: the model frame the robot's ``O_T_EE`` describes; empty: the end-effector frame.
        position_tolerance: [m], the largest FK mismatch of that frame accepted at connection.
        mass_tolerance: [kg·m²], the largest mass-matrix mismatch accepted (checked when the
            robot reports no end-effector load: against kinodyn's bare arm, without its hand).
        recover: try libfranka's automatic error recovery when the robot is in a reflex.
        preflight: first run the same experiment on the realistic simulated arm (the same
            preset, ``plant.model = "franka"``) and start the robot only if the interface would
            accept that run (its readiness verdict); the simulated run is stored beside the
            real one (``preflight/`` in the run folder).
    """

    realtime: Literal["enforce", "ignore"] = "enforce"
    start: Literal["refuse", "move"] = "refuse"
    start_tolerance: float = 0.02
    move_speed: float = 0.3
    max_torque_rate: float = 1000.0
    frame: str = ""
    position_tolerance: float = 2e-3
    mass_tolerance: float = 1e-3
    recover: bool = True
    preflight: bool = True


def _pylibfranka() -> Any:
    try:
        import pylibfranka  # deferred: the robot extra
    except ImportError as exc:
        raise BackendError(
            f"plant.engine = 'fci' needs Franka's pylibfranka: pip install -e \".[robot]\" ({exc})"
        ) from None
    return pylibfranka


def _pose(column_major: Any) -> np.ndarray:
    """libfranka's column-major 4×4 as a (4, 4) array."""
    return np.asarray(column_major, dtype=float).reshape(4, 4).T


def _seconds(duration: Any) -> float:
    """A libfranka Duration in seconds (NaN where the bindings give none)."""
    for name in ("to_sec", "toSec"):
        if callable(getattr(duration, name, None)):
            return float(getattr(duration, name)())
    return math.nan


def _near_both(tau_d: np.ndarray, robot: np.ndarray, sent: np.ndarray, step: float) -> np.ndarray:
    """``tau_d`` [N·m] within ``step`` of both the τ_d the robot reports as last received
    (``robot``, libfranka's limiter's reference) and the last command ``sent``: clamped into
    each interval in turn, which is the clamp into their intersection whenever they meet."""
    return rate_limited(rate_limited(tau_d, robot, step), sent, step)


def _errors(state: Any) -> str:
    """The robot's errors in a state, as libfranka names them."""
    text = str(getattr(state, "last_motion_errors", "") or getattr(state, "current_errors", ""))
    return text if text not in ("", "[]") else ""


class FciPlant:
    """A Franka arm driven through libfranka's torque interface (a
    :class:`~kinodyn.plants.Plant`); see the module docstring.

    Args:
        urdf_path: kinodyn's description of the arm (its G(q) is subtracted from each command).
        address: the robot's (or the protocol simulator's) IP address.
        arm_joints, ee_frame: as the model's.
        time_step: must be libfranka's 1 ms.
        options: :class:`FciOptions`.
        joint_damping, gravity, joint_limits, joint_model: a simulated plant's settings; a real
            arm has its own: ``joint_damping`` and ``joint_model`` are ignored (and recorded as
            such in the trace's metadata by the caller), ``gravity`` must be Earth's.

    Raises:
        BackendError: pylibfranka is missing, the robot is unreachable or refuses, or the model
            does not match it (at :meth:`reset`).
    """

    #: No window and no pictures: a real robot is watched in the room.
    window = False

    def __init__(
        self,
        urdf_path: Any,
        *,
        address: str,
        arm_joints: Any = None,
        ee_frame: str | None = None,
        time_step: float = 1e-3,
        options: FciOptions | None = None,
        joint_damping: Any = 0.0,
        gravity: float = -9.81,
        joint_limits: str = "hard",
        joint_model: Any = None,
        **ignored: Any,
    ) -> None:
        if not address:
            raise InvalidInputError(
                "plant.address: the robot's address is needed for plant.engine = 'fci' "
                '(e.g. --set plant.address="172.16.0.2")'
            )
        if abs(time_step - 1e-3) > 1e-12:
            raise InvalidInputError(
                f"plant.time_step: the FCI runs at 1 ms, received {time_step} s"
            )
        if abs(gravity + 9.81) > 1e-9:
            raise InvalidInputError(f"plant.gravity: a real arm has Earth's, received {gravity}")
        self.address = str(address)
        self.options = options or FciOptions()
        self.model = RobotModel(urdf_path, ee_frame=ee_frame, arm_joints=arm_joints)
        self.nq = self.model.nq
        self.time_step = 1e-3
        self.effort_limit = self.model.limits.effort.copy()
        self._pf = _pylibfranka()
        # the limiter compiled (or loaded from numba's cache) now, not inside a session's tick
        rate_limited(np.zeros(self.nq), np.zeros(self.nq), 1.0)
        self._robot: Any = None
        self._ctrl: Any = None
        self._state: Any = None
        self._q = np.zeros(self.nq)
        self._dq = np.zeros(self.nq)
        self._t = 0.0
        self._sent = np.zeros(self.nq)  # the last τ_d sent in this session [N·m]
        self._records: dict[str, list[np.ndarray]] = {}
        #: the largest change of τ_d per tick [N·m]: libfranka's limiter aims one kLimitEps
        #: (1e-3) inside the robot's limit, so that a limited command never trips it on rounding
        self._rate_step = (self.options.max_torque_rate - LIMIT_EPS) * self.time_step
        #: what the connection check found (FK and mass differences), once it ran
        self.model_check: dict[str, Any] = {}

    # ------------------------------------------------------------------ connection
    def _connect(self) -> None:
        if self._robot is not None:
            return
        pf = self._pf
        realtime = (
            pf.RealtimeConfig.kIgnore
            if self.options.realtime == "ignore"
            else pf.RealtimeConfig.kEnforce
        )
        try:
            self._robot = pf.Robot(self.address, realtime)
        except Exception as exc:  # NetworkException, RealtimeException, IncompatibleVersion
            hint = ""
            if "realtime" in str(exc).lower() or "real-time" in str(exc).lower():
                hint = (
                    "; run on a real-time kernel, or (not on a real robot) set "
                    "plant.fci.realtime = 'ignore'"
                )
            raise BackendError(
                f"cannot connect to the robot at {self.address}: {type(exc).__name__}: {exc}{hint}"
            ) from None
        state = self._robot.read_once()
        if str(state.robot_mode).endswith("Reflex") and self.options.recover:
            self._robot.automatic_error_recovery()
            state = self._robot.read_once()
        self._state = state
        self._check_model(state)

    def _check_model(self, state: Any) -> None:
        """FK of the frame ``O_T_EE`` describes, and M(q), against the robot's own."""
        q = np.asarray(state.q, dtype=float)
        frame = self.options.frame or self.model.ee_frame
        X = self.model.pose(q, frame)
        X_robot = _pose(state.O_T_EE)
        dp = float(np.linalg.norm(X[:3, 3] - X_robot[:3, 3]))
        dR = float(np.linalg.norm(X[:3, :3] - X_robot[:3, :3]))
        check: dict[str, Any] = {"frame": frame, "position_m": dp, "rotation": dR}
        if dp > self.options.position_tolerance or dR > 0.01:
            raise BackendError(
                f"the robot and kinodyn's model disagree: frame {frame!r} at the robot's q = "
                f"{np.round(q, 3).tolist()} is {dp * 1e3:.1f} mm (rotation {dR:.3f}) from its "
                f"O_T_EE (tolerance {self.options.position_tolerance * 1e3:g} mm); name the frame "
                "the robot's end effector is (plant.fci.frame) or fix the preset's URDF"
            )
        load = float(getattr(state, "m_ee", 0.0)) + float(getattr(state, "m_load", 0.0))
        check["robot_load_kg"] = load
        # libfranka's M is the bare arm's plus the load the robot reports: with no load, compare
        # with kinodyn's bare arm (the model without its hand) where kinodyn has one
        bare = bare_arm(self.model.joint_names, self.model.urdf_path.name)
        model = self.model
        if load == 0.0 and bare is not None:
            model = RobotModel(bare[0], ee_frame=bare[1], arm_joints=self.model.joint_names)
            check["mass_model"] = str(bare[0].name)
        elif load != 0.0:
            check["mass"] = f"not compared: the robot reports a {load:.3g} kg end-effector load"
            self.model_check = check
            return
        try:
            M_robot = np.asarray(self._robot.load_model().mass(state), dtype=float)
        except Exception as exc:  # a robot or version without the model library
            check["mass"] = f"not compared: libfranka's model is not available ({exc})"
        else:
            dM = float(np.abs(model.mass_matrix(q) - M_robot.reshape(self.nq, self.nq).T).max())
            check["mass_matrix_kgm2"] = dM
            if dM > self.options.mass_tolerance:
                raise BackendError(
                    f"the robot's mass matrix and kinodyn's model ({model.urdf_path.name}) differ "
                    f"by {dM:.3g} kg·m² at q = {np.round(q, 3).tolist()} (tolerance "
                    f"{self.options.mass_tolerance:g}); the URDF's inertias are not the robot's"
                )
        self.model_check = check

    # ------------------------------------------------------------------ the Plant protocol
    def reset(self, q: object, dq: object | None = None) -> PlantState:
        """Start a torque-control session with the arm at ``q`` [rad]: refuse when it is
        farther than ``start_tolerance``, or (``start = "move"``) move it there first."""
        q_start = check_array("q", q, (self.nq,))
        self._connect()
        self._stop_session()
        q_now = np.asarray(self._robot.read_once().q, dtype=float)
        far = float(np.abs(q_now - q_start).max())
        if far > self.options.start_tolerance:
            if self.options.start != "move":
                raise BackendError(
                    f"the robot is at q = {np.round(q_now, 3).tolist()}, {far:.3f} rad from the "
                    f"plan's start {np.round(q_start, 3).tolist()}; move it there, or let kinodyn "
                    "move it (plant.fci.start = 'move')"
                )
            self._move_to(q_now, q_start)
        try:
            self._ctrl = self._robot.start_torque_control()
            self._prime(self._ctrl)
            self._read()
        except Exception as exc:
            raise self._stopped(exc) from None
        self._t = 0.0
        self._sent = np.zeros(self.nq)  # a session starts from τ_d = 0
        self._records = {k: [] for k in RECORDS}
        return self.state()

    def _move_to(self, q_from: np.ndarray, q_to: np.ndarray) -> None:
        """Move the arm from ``q_from`` to ``q_to`` [rad] along a quintic at most ``move_speed``
        fast, then hold it until it is within ``start_tolerance``: a joint PD in the robot's
        own torque mode (the robot adds gravity; the command rate-limited as every command
        here), with the joint-space gains of :data:`~kinodyn.model.arms.MOVE_KP` and
        :data:`~kinodyn.model.arms.MOVE_KD` (torque mode has no motion-generator jerk check to
        trip on a late tick, as a position motion on a busy host does)."""
        pf = self._pf
        dist = float(np.abs(q_to - q_from).max())
        duration = max(1.0, 1.875 * dist / self.options.move_speed)  # quintic peak = 1.875 mean
        kp, kd = np.asarray(MOVE_KP, dtype=float), np.asarray(MOVE_KD, dtype=float)
        step = self._rate_step / 2  # half the rate: this motion is ours and need not be quick
        last, elapsed, settled, released = np.zeros(self.nq), 0.0, 0, False
        try:
            ctrl = self._robot.start_torque_control()
            self._prime(ctrl)
            while True:
                state, period = ctrl.readOnce()
                elapsed += _seconds(period)  # the robot's clock
                s = min(elapsed / duration, 1.0)
                target = q_from + (q_to - q_from) * (10 * s**3 - 15 * s**4 + 6 * s**5)
                q, dq = np.asarray(state.q, dtype=float), np.asarray(state.dq, dtype=float)
                base = np.asarray(state.tau_J_d, dtype=float)  # what the robot last received
                # once settled, τ_d goes back to 0 (the robot holds the arm against gravity
                # itself): the run's session then starts where this one ended, at τ_d = 0
                wanted = kp * (target - q) - kd * dq if settled < 200 else np.zeros(self.nq)
                last = _near_both(wanted, base, last, step)
                close = (
                    s >= 1.0 and float(np.abs(q - q_to).max()) < self.options.start_tolerance / 2
                )
                settled = settled + 1 if close or settled >= 200 else 0
                released = settled >= 200 and not last.any()
                done = released or elapsed > duration + 5.0
                cmd = pf.Torques(last.tolist())
                cmd.motion_finished = done
                ctrl.writeOnce(cmd)
                if done:
                    break
        except Exception as exc:
            raise self._stopped(exc, "moving to the plan's start") from None
        if not released:
            raise BackendError(
                f"the robot did not settle at the plan's start within 5 s of the motion's end: "
                f"q = {np.round(np.asarray(state.q), 3).tolist()}"
            )
        time.sleep(0.05)  # the motion's end acknowledged before the next one starts

    def _prime(self, ctrl: Any) -> None:
        """Open a session with :data:`PRIME_TICKS` commands of τ_d = 0, each written as soon
        as its state is read (the robot holds the arm against gravity itself meanwhile): the
        robot's torque reference is 0 before any law speaks, whichever of them arrived in
        time (see the module docstring)."""
        zero = self._pf.Torques([0.0] * self.nq)
        for _ in range(PRIME_TICKS):
            ctrl.readOnce()
            ctrl.writeOnce(zero)

    def _read(self) -> None:
        state, _ = self._ctrl.readOnce()
        self._state = state
        self._q = np.asarray(state.q, dtype=float)
        self._dq = np.asarray(state.dq, dtype=float)

    def state(self) -> PlantState:
        """The robot's last measured state (t [s] since the session started, q, q̇)."""
        return PlantState(self._t, self._q, self._dq)

    def step(self, tau: np.ndarray) -> StepResult:
        """Send τ_d = ``tau`` − G(q) (rate-limited), then read the robot's next state.

        Raises:
            RobotStopped: the robot stopped the motion (its error named).
        """
        if self._ctrl is None:
            raise BackendError("no torque-control session: reset the plant first")
        tau = check_array("tau", tau, (self.nq,))
        G = self.model.gravity(self._q)
        # libfranka's own limiter's reference is the state's tau_J_d (src/control_loop.cpp:
        # limitRate(kMaxTorqueRate, tau, tau_J_d)); see _near_both
        base = np.asarray(self._state.tau_J_d, dtype=float)
        tau_d = _near_both(tau - G, base, self._sent, self._rate_step)
        self._sent = tau_d
        try:
            self._ctrl.writeOnce(self._pf.Torques(tau_d.tolist()))
            self._read()
        except Exception as exc:
            raise self._stopped(exc) from None
        self._t += self.time_step
        s = self._state
        r = self._records
        r["tau_sent"].append(tau_d)
        r["tau_d_robot"].append(base)
        r["gravity"].append(G)
        r["tau_robot"].append(np.asarray(s.tau_J, dtype=float))
        r["x_robot"].append(_pose(s.O_T_EE)[:3, 3])
        r["t_robot"].append(np.array([_seconds(s.time)]))
        # what the joints are asked for: τ_d plus the gravity the robot adds (its model's,
        # approximated by ours); what they receive: the robot's measured joint torque
        return StepResult(tau, tau_d + G, np.asarray(s.tau_J, dtype=float), None)

    def _stopped(self, exc: Exception, doing: str = "") -> RobotStopped:
        """The robot's stop as a :class:`RobotStopped` naming its errors."""
        errors = ""
        try:
            errors = _errors(self._robot.read_once())
        except Exception:  # the connection itself is gone
            pass
        self._ctrl = None
        where = f" while {doing}" if doing else ""
        said = str(exc).removeprefix("libfranka: ")
        reflex = re.search(r"\[([^\]]*)\]", said) if "reflex" in said else None
        if reflex:  # ControlException: "... aborted by reflex! ["joint_velocity_violation"]"
            names = reflex.group(1).replace('"', "")
            said = f" with a reflex ({names}; libfranka: {said})"
        else:
            said = f": {type(exc).__name__}: {said}"
        named = f"; the robot's errors: {errors}" if errors and errors not in said else ""
        return RobotStopped(f"the robot stopped{where}{said}{named}"[:500])

    def records(self) -> dict[str, np.ndarray]:
        """Per tick of the session: τ_d sent [N·m], the τ_d the robot reported as last received
        (``tau_J_d``, the limiter's starting point) [N·m], the model's G(q) subtracted [N·m],
        the robot's measured joint torques τ_J [N·m], its O_T_EE position [m] and time [s]."""
        return {k: np.array(v).reshape(len(v), -1) for k, v in self._records.items()}

    def set_external_force(self, force_W: object | None) -> None:
        if force_W is not None:
            raise InvalidInputError("a real arm is pushed by hand, not by plant.set_external_force")

    def _stop_session(self) -> None:
        """End a torque-control session cleanly: a last τ_d with ``motion_finished``, one
        rate-limited step from the last one towards 0 (what libfranka's own control loop sends
        when a callback finishes with zero torques: its output goes through ``limitRate``
        too); the robot's own controller holds the arm from there."""
        if self._ctrl is None:
            return
        try:
            state, _ = self._ctrl.readOnce()
            base = np.asarray(state.tau_J_d, dtype=float)
            towards_zero = _near_both(np.zeros(self.nq), base, self._sent, self._rate_step)
            last = self._pf.Torques(towards_zero.tolist())
            last.motion_finished = True
            self._ctrl.writeOnce(last)
        except Exception:  # the session had ended (a reflex, the connection)
            pass
        self._ctrl = None

    def close(self) -> None:
        """Finish the session (motion finished) and disconnect (idempotent)."""
        if getattr(self, "_robot", None) is not None:
            self._stop_session()
            self._robot = None

    def __enter__(self) -> FciPlant:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        self.close()

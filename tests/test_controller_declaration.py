"""How a controller is declared and found: the reader of a declaration refuses what a
controller must not lack with a message naming it, and a user's class registered under a name
is built exactly like a built-in (fast: no simulation)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from kinodyn.control import CONTROLLERS
from kinodyn.control.base import (
    ArmState,
    ControllerSpec,
    Reference,
    TorqueRateLimited,
    controller_spec,
    gains_kwargs,
    register_controller,
)
from kinodyn.errors import ConfigError, InvalidInputError


@dataclass(frozen=True)
class _Gains:
    k: float = 2.0
    rest_posture: tuple[float, ...] = ()


class _Hold:
    """Hold still with a spring of stiffness k (a user's controller)."""

    Gains = _Gains
    reference = "joint"

    def __init__(self, robot, gains):  # built as cls(robot, gains) without from_gains
        self.robot, self.k = robot, gains.k

    def torque(self, state, reference):
        return self.k * (reference.q - state.q)


def test_a_declared_class_becomes_a_spec_with_its_first_doc_line():
    spec = controller_spec("hold", _Hold)
    assert (spec.name, spec.gains, spec.reference, spec.factory) == ("hold", _Gains, "joint", _Hold)
    assert spec.description == "Hold still with a spring of stiffness k (a user's controller)."
    assert controller_spec("again", spec) is spec  # a spec passes through

    class NoDoc(_Hold):
        pass

    NoDoc.__doc__ = None
    assert controller_spec("nodoc", NoDoc).description == ""

    class WithFactory(_Hold):
        @classmethod
        def from_gains(cls, robot, gains):
            return cls(robot, _Gains(k=10 * gains.k))

    robot = object()  # what the spec is given is what the controller gets
    assert controller_spec("f", WithFactory).build(robot).k == 20.0  # defaults when no gains
    built = controller_spec("f", WithFactory).build(robot, _Gains(k=0.5))
    assert built.k == 5.0 and built.robot is robot

    class Cartesian(_Hold):
        reference = "cartesian"

    assert controller_spec("c", Cartesian).reference == "cartesian"


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"Gains": None}, r"^controller 'bad': expected a class with a 'Gains' dataclass attribute "
                          r"\(its config schema\), received "),
        ({"Gains": dict}, r"^controller 'bad': expected a class with a 'Gains' dataclass"),
        ({"Gains": dataclass(type("Loose", (), {"__annotations__": {"k": float}, "k": 1.0}))},
         r"^controller 'bad': its Gains dataclass must be frozen \(@dataclass\(frozen=True\)\)$"),
        ({"reference": "task"}, r"^controller 'bad': 'reference' must be 'joint' or 'cartesian' "
                                r"\(the plan it follows\), received 'task'$"),
        ({"reference": None}, r"received None$"),
        ({"torque": None}, r"^controller 'bad': has no torque\(state, reference\) method$"),
        ({"torque": 3.0}, r"has no torque"),
    ],
)  # fmt: skip
def test_a_declaration_missing_a_part_is_refused_by_name(change, message):
    bad = type("Bad", (_Hold,), dict(change))
    with pytest.raises(ConfigError, match=message):
        controller_spec("bad", bad)


def test_a_class_lacking_an_attribute_entirely_is_refused_by_name():
    @dataclass(frozen=True)
    class G:
        k: float = 1.0

    no_reference = type("NoReference", (), {"Gains": G, "torque": lambda self, s, r: 0})
    with pytest.raises(ConfigError, match=r"'reference' must be 'joint' or 'cartesian'.*None$"):
        controller_spec("x", no_reference)
    no_torque = type("NoTorque", (), {"Gains": G, "reference": "joint"})
    with pytest.raises(ConfigError, match=r"has no torque\(state, reference\) method$"):
        controller_spec("x", no_torque)


def test_a_long_refusal_is_cut_at_300_characters():
    class Huge:
        def __repr__(self):
            return "x" * 1000

    with pytest.raises(ConfigError) as err:
        controller_spec("huge", Huge())
    assert len(str(err.value)) == 300


def test_a_registered_class_is_found_like_a_built_in(robot):
    spec = register_controller("test-hold", _Hold, replace=True)
    assert isinstance(spec, ControllerSpec) and CONTROLLERS.get("test-hold") is spec
    with pytest.raises(ConfigError, match="^a controller named .test-hold. is already registered$"):
        register_controller("test-hold", _Hold)  # taken, unless replace=True
    assert register_controller("test-hold", _Hold, replace=True).name == "test-hold"
    ctrl = spec.build(robot, _Gains(k=3.0))
    s = ArmState.measure(robot, 0.0, robot.q_ready, np.zeros(robot.nq))
    ref = Reference(robot.q_ready + 0.1, *(np.zeros(robot.nq),) * 2, np.zeros(3), np.zeros(3))
    np.testing.assert_allclose(ctrl.torque(s, ref), 0.3 * np.ones(robot.nq))
    for name in ("joint-space", "resolved-rate", "impedance", "pose-impedance", "osc"):
        assert CONTROLLERS.get(name).name == name  # every built-in under its name


def test_gains_become_constructor_arguments_with_the_ready_pose_as_none():
    assert gains_kwargs(_Gains()) == {"k": 2.0, "rest_posture": None}
    assert gains_kwargs(_Gains(rest_posture=(0.1, 0.2))) == {"k": 2.0, "rest_posture": (0.1, 0.2)}

    @dataclass(frozen=True)
    class NoPosture:
        a: float = 1.0

    assert gains_kwargs(NoPosture()) == {"a": 1.0}


class _Steps:
    """Commands 0, 10, 10, −10, 0.2 (a stand-in controller)."""

    robot = "the robot"

    def __init__(self):
        self.values = iter([0.0, 10.0, 10.0, -10.0, 0.2])

    def torque(self, state, reference):
        return np.full(2, next(self.values))


def test_a_measured_state_keeps_its_time(robot):
    s = ArmState.measure(robot, 1.25, robot.q_ready, np.zeros(robot.nq))
    assert s.t == 1.25


def test_the_torque_rate_limit_moves_by_at_most_rate_times_dt():
    limited = TorqueRateLimited(_Steps(), max_rate=1000.0, time_step=2e-3)  # 2 N·m per tick
    assert limited.robot == "the robot" and limited.max_rate == 1000.0
    got = [limited.torque(None, None)[0] for _ in range(5)]
    assert got == pytest.approx([0.0, 2.0, 4.0, 2.0, 0.2])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"max_rate": 0.0, "time_step": 1e-3}, r"^max_torque_rate: expected > 0"),
        ({"max_rate": -1.0, "time_step": 1e-3}, r"^max_torque_rate\b"),
        ({"max_rate": 1.0, "time_step": 0.0}, r"^time_step: expected > 0"),
    ],
)
def test_the_torque_rate_limit_needs_positive_settings(kwargs, message):
    with pytest.raises(InvalidInputError, match=message):
        TorqueRateLimited(_Steps(), **kwargs)

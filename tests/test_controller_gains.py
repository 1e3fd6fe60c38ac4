"""Every built-in controller's declared gains, checked from the declaration itself: a bad value
of any gain is refused with a message naming the gain and the unit its docstring states, by the
gains table (what a config is read into) and by the controller class alike; a good value is what
the controller then uses."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

from kinodyn.control import CONTROLLERS
from kinodyn.errors import InvalidInputError

BUILTINS = ("joint-space", "resolved-rate", "impedance", "pose-impedance", "osc")


def _float_fields(gains):
    return [f.name for f in dataclasses.fields(gains) if type(f.default) is float]


def _doc_unit(gains, name):
    """The unit in brackets after ``name:`` in the gains docstring, or None."""
    m = re.search(rf"^\s*{name}: [^\n\[]*\[([^\]]+)\]", gains.__doc__ or "", re.MULTILINE)
    return m.group(1) if m else None


def _controller_class(robot, spec):
    return type(spec.factory(robot, spec.gains()))


def _packed_values(ctrl):
    """The controller's packed gains by field, as float arrays (what its law reads)."""
    return {k: np.asarray(v, dtype=float) for k, v in ctrl.packed._asdict().items()}


CASES = [(c, f) for c in BUILTINS for f in _float_fields(CONTROLLERS.get(c).gains)]


@pytest.mark.parametrize(("controller", "field"), CASES)
@pytest.mark.parametrize("bad", [-1.0, math.nan, math.inf])
def test_a_bad_gain_is_refused_by_name_and_unit(robot, controller, field, bad):
    spec = CONTROLLERS.get(controller)
    unit = _doc_unit(spec.gains, field)
    with pytest.raises(InvalidInputError) as table_error:
        spec.gains(**{field: bad})
    _names(table_error.value, field, unit if bad == -1.0 else None)
    cls = _controller_class(robot, spec)  # the class takes its gains by name, checked once
    with pytest.raises(InvalidInputError) as class_error:
        cls(robot, **{field: bad})
    _names(class_error.value, field, unit if bad == -1.0 else None)


def _names(error, field, unit):
    """The message starts with the gain's name and states ``unit`` as a whole word."""
    message = str(error).replace("^2", "²")
    assert re.match(rf"{field}\b", message), message
    if unit is not None:
        unit = re.escape(unit.replace("^2", "²"))
        assert re.search(rf"(?<![\w·/]){unit}(?![\w·/])", message), (unit, message)


@pytest.mark.parametrize(("controller", "field"), CASES)
@pytest.mark.parametrize("value", [0.0, 0.5])
def test_zero_and_small_gains_are_accepted(robot, controller, field, value):
    """Every float gain is bounded below by 0 inclusive (0 switches a term off)."""
    spec = CONTROLLERS.get(controller)
    gains = spec.gains(**{field: value})  # 0.5 is the case that tells "< 1" from "< 0"
    assert getattr(gains, field) == value
    spec.factory(robot, gains)
    _controller_class(robot, spec)(robot, **{field: value})


@pytest.mark.parametrize(("controller", "field"), CASES)
def test_a_good_gain_is_the_one_the_controller_uses(robot, controller, field):
    spec = CONTROLLERS.get(controller)
    default = getattr(spec.gains(), field)
    value = 2.5 * default + 0.75  # positive, different from the default
    ctrl = spec.factory(robot, spec.gains(**{field: value}))
    assert getattr(ctrl.gains, field) == value
    packed, base = _packed_values(ctrl), _packed_values(spec.factory(robot, spec.gains()))
    changed = [k for k, v in packed.items() if not np.array_equal(v, base[k])]
    assert changed, f"{controller}.{field} = {value} changed nothing the law reads"
    for k in changed:  # a scalar is used as itself, the matrix of it, or one value per joint
        used = packed[k]
        if used.ndim == 0 and float(used) == value:
            return
        if used.ndim == 2 and np.array_equal(np.diag(used)[:3], np.full(3, value)):
            return
        if used.ndim == 1 and np.array_equal(used, np.full(robot.nq, value)):
            return
    if controller in ("pose-impedance", "osc"):  # folded into D = 2ζ√K or D_n: changed is enough
        return
    raise AssertionError(f"{controller}.{field} = {value}: {changed} hold no {value}")


@pytest.mark.parametrize("controller", BUILTINS)
def test_rest_postures_must_fit_the_arm(robot, controller):
    spec = CONTROLLERS.get(controller)
    if "rest_posture" not in {f.name for f in dataclasses.fields(spec.gains)}:
        pytest.skip("no posture")
    q = tuple(robot.q_ready + 0.1)
    ctrl = spec.factory(robot, spec.gains(rest_posture=q))
    np.testing.assert_array_equal(ctrl.packed.rest, q)
    default = spec.factory(robot, spec.gains())
    np.testing.assert_array_equal(default.packed.rest, robot.q_ready)
    with pytest.raises(InvalidInputError, match=r"^rest_posture\b"):
        spec.factory(robot, spec.gains(rest_posture=q[:3]))
    cls = _controller_class(robot, spec)
    with pytest.raises(InvalidInputError, match=r"^rest_posture\b"):
        cls(robot, rest_posture=np.zeros(3))


@pytest.mark.parametrize(
    ("controller", "field", "value", "match"),
    [
        ("impedance", "stiffness", (1.0, 2.0), r"stiffness"),
        ("impedance", "damping", ((1.0, 2.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)), "symmetric"),
        ("pose-impedance", "orientation_error", "euler", r"orientation_error: expected one of "
         r"\('log', 'quaternion'\), received 'euler'"),
        ("osc", "task", "wrench", "task"),
        ("pose-impedance", "rotational_damping", (-1.0, 1.0, 1.0), r"rotational_damping \[N·m·s/rad\]"),
        ("pose-impedance", "translational_damping", (-1.0, 1.0, 1.0), r"translational_damping \[N·s/m\]"),
    ],
)  # fmt: skip
def test_shaped_and_named_gains_are_checked(controller, field, value, match):
    with pytest.raises(InvalidInputError, match=match):
        CONTROLLERS.get(controller).gains(**{field: value})


def test_matrix_gains_keep_their_shape(robot):
    spec = CONTROLLERS.get("impedance")
    K = ((900.0, 10.0, 0.0), (10.0, 800.0, 0.0), (0.0, 0.0, 700.0))
    ctrl = spec.factory(robot, spec.gains(stiffness=K, damping=(1.0, 2.0, 3.0)))
    np.testing.assert_array_equal(ctrl.packed.P, K)
    np.testing.assert_array_equal(ctrl.packed.D, np.diag([1.0, 2.0, 3.0]))
    pose = CONTROLLERS.get("pose-impedance")
    c = pose.factory(robot, pose.gains(translational_stiffness=(100.0, 200.0, 300.0),
                                       rotational_stiffness=4.0, damping_ratio=0.5,
                                       rotational_damping=(1.0, 2.0, 3.0)))  # fmt: skip
    np.testing.assert_array_equal(np.diag(c.packed.K), [100, 200, 300, 4, 4, 4])
    np.testing.assert_allclose(np.diag(c.packed.D)[:3], np.sqrt([100, 200, 300]), rtol=1e-12)
    np.testing.assert_array_equal(np.diag(c.packed.D)[3:], [1.0, 2.0, 3.0])
    assert not np.any(c.packed.D - np.diag(np.diag(c.packed.D)))


def test_joint_gains_one_per_joint(robot):
    spec = CONTROLLERS.get("joint-space")
    kp = tuple(float(k) for k in range(1, robot.nq + 1))
    ctrl = spec.factory(robot, spec.gains(kp=kp, kd=0.0))
    np.testing.assert_array_equal(ctrl.packed.kp, kp)
    np.testing.assert_array_equal(ctrl.packed.kd, np.zeros(robot.nq))
    direct = _controller_class(robot, spec)(robot, kp=np.array(kp), kd=2.0)
    np.testing.assert_array_equal(direct.packed.kp, kp)
    np.testing.assert_array_equal(direct.packed.kd, np.full(robot.nq, 2.0))
    with pytest.raises(InvalidInputError, match=rf"^kp: expected one gain or {robot.nq} gains"):
        spec.factory(robot, spec.gains(kp=(1.0, 2.0)))
    with pytest.raises(InvalidInputError, match=r"^kd\b"):
        _controller_class(robot, spec)(robot, kd=np.ones(3))
    with pytest.raises(InvalidInputError, match=r"^kp: expected >= 0 N·m/rad, received \[-1.0"):
        _controller_class(robot, spec)(robot, kp=-np.ones(robot.nq))

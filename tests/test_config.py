"""Strict config loading: every shipped experiment loads; typos and bad values are refused."""

from __future__ import annotations

import numpy as np
import pytest

from kinodyn.errors import ConfigError, InvalidInputError
from kinodyn.study.config import (
    EXPERIMENTS_DIR,
    RUN_ORDER,
    apply_override,
    config_from_dict,
    experiment_names,
    load_config,
)
from kinodyn.study.goals import load_goals


@pytest.mark.parametrize("name", RUN_ORDER)
def test_every_shipped_experiment_loads(name):
    cfg = load_config(EXPERIMENTS_DIR / f"{name}.toml")
    assert cfg.name == name and cfg.description
    assert set(cfg.to_dict()) >= set(cfg.tables)  # config.json records every table it read
    if "controller" in cfg.tables:
        assert cfg.to_dict()["controller"]["type"] == cfg.controller.type


def test_experiment_names_are_in_run_order():
    assert experiment_names() == list(RUN_ORDER)


@pytest.mark.parametrize(
    "data, message",
    [
        (
            {"kind": "tracking", "plant": {"dt": 0.001}},
            "plant: unknown key 'dt'; valid keys: address, engine, fci, franka, gravity, joint_damping, joint_limits, model",
        ),
        ({"kind": "tracking", "seeed": 1}, "unknown key 'seeed'"),
        (
            {"kind": "simulate"},
            "kind: unknown experiment kind 'simulate'; known: ik, tracking, push",
        ),
        ({"kind": "tracking", "seed": 1.5}, "seed: expected int"),
        ({"kind": "tracking", "ik": {"restarts": True}}, "ik.restarts: expected int"),
        (
            {"kind": "tracking", "plant": {"joint_damping": "0.1"}},
            "plant.joint_damping: expected float",
        ),
        (
            {"kind": "tracking", "plant": {"joint_damping": -0.1}},
            "plant.joint_damping: must be >= 0",
        ),
        ({"kind": "tracking", "plant": {"time_step": float("nan")}}, "expected a finite number"),
        (
            {"kind": "tracking", "goals": {"positions": [[0.1, 0.2]]}},
            "goals.positions[0]: expected list of 3 float",
        ),
        (
            {"kind": "tracking", "controller": {"type": "joint-space", "kp": [-1.0] * 6}},
            "controller.kp: expected >= 0 N·m/rad",
        ),
        (
            {"kind": "ik", "controller": {"stiffness": 5.0}},
            "unknown key 'controller' for an experiment of kind 'ik'",
        ),
        (
            {"kind": "ik", "push": {"duration": 99.0}},
            "unknown key 'push' for an experiment of kind 'ik'",
        ),
        ({"kind": "tracking", "push": {}}, "valid keys: controller, description, goals, ik, kind"),
        (
            {"kind": "push", "controller": {"type": "resolved-rate", "p_gain": 60.0}},
            "needs type = 'impedance', received 'resolved-rate'",
        ),
        (
            {"kind": "tracking", "controller": {"type": "impedance", "kp": [1.0] * 7}},
            "controller: unknown key 'kp'",
        ),
        (
            {"kind": "push", "push": {"average": 5.0, "duration": 1.0}},
            "push.average: must not exceed",
        ),
        (
            {"kind": "tracking", "controller": {"type": "no.such.module:Thing"}},
            "cannot import module 'no.such.module'",
        ),
        (
            {"kind": "tracking", "controller": {"type": "json:dumps"}},
            "expected a class with a 'Gains' dataclass attribute",
        ),
    ],
)
def test_bad_configs_name_the_key(data, message):
    with pytest.raises(ConfigError) as err:
        config_from_dict({"name": "x", **data})
    assert message in str(err.value)


def test_overrides_parse_toml_values_and_create_tables():
    data: dict = {"plant": {"joint_damping": 0.1}}
    apply_override(data, "plant.joint_damping=0.2")
    apply_override(data, "goals.positions=[[0.5, 0.0, 0.4]]")
    apply_override(data, "controller.type=impedance")  # a bare word stays a string
    assert data == {
        "plant": {"joint_damping": 0.2},
        "goals": {"positions": [[0.5, 0.0, 0.4]]},
        "controller": {"type": "impedance"},
    }
    with pytest.raises(ConfigError, match="is a value, not a table"):
        apply_override(data, "plant.joint_damping.x=1")
    with pytest.raises(ConfigError, match="dotted names"):
        apply_override(data, "plant..x=1")


def test_goals_from_csv_and_json(tmp_path):
    csv = tmp_path / "g.csv"
    csv.write_text("# my goals\nx,y,z\n0.5, 0.0, 0.4\n\n0.3,0.1,0.6  # second\n")
    assert load_goals(csv) == [[0.5, 0.0, 0.4], [0.3, 0.1, 0.6]]
    js = tmp_path / "g.json"
    js.write_text('{"goals": [[0.5, 0.0, 0.4]]}')
    assert load_goals(js) == [[0.5, 0.0, 0.4]]
    shipped = np.array(load_goals(EXPERIMENTS_DIR / "goals.csv"))
    assert shipped.shape == (10, 3)
    for text, match in [
        ("0.5,0.1,0.2\nfoo,1,2\n", "expected numbers"),
        ("1,2,nan\n", "finite"),
        ("", "N rows"),
    ]:
        csv.write_text(text)
        with pytest.raises(InvalidInputError, match=match):
            load_goals(csv)


def test_a_missing_experiments_folder_is_a_clear_error(tmp_path):
    from kinodyn.study.config import find_experiment

    with pytest.raises(ConfigError, match="does not exist.*--config FILE"):
        find_experiment("ik", tmp_path / "nowhere")
    with pytest.raises(ConfigError, match="known experiments: ik"):
        (tmp_path / "ik.toml").write_text('kind = "ik"\n')
        find_experiment("nope", tmp_path)

"""An open toolkit: users' controllers and experiment kinds are first-class, configs are typed
per kind, the report says what ran, and other arms run every experiment kind."""

from __future__ import annotations

import json
import sys
import textwrap

import numpy as np
import pytest

from kinodyn.errors import BackendError, ConfigError, InvalidInputError, KinodynError
from kinodyn.study.cli import main

pytestmark = pytest.mark.slow  # users' components end to end, on the UR5 too

SHORT = ["--quiet", "--set", "trajectory.segment_duration=0.4", "--set", "trajectory.hold=0.1"]

USER_MODULE = '''
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar, NamedTuple
import json

import numpy as np

from kinodyn import LawController, jit
from kinodyn.plants.pybullet import PyBulletPlant
from kinodyn.study.config import COMMON_TABLES
from kinodyn.study.experiments import ExperimentKind
from kinodyn.study.rundir import RunFolder


@dataclass(frozen=True)
class CTGains:
    """kp [1/s²], kd [1/s]."""
    kp: float = 400.0
    kd: float = 40.0


@dataclass(frozen=True)
class ComputedTorque:
    """Computed-torque joint control τ = M(q̈_d + kp e + kd ė) + h."""
    reference: ClassVar[str] = "joint"
    Gains: ClassVar[type] = CTGains
    robot: object
    gains: CTGains = field(default_factory=CTGains)

    def torque(self, state, ref):
        M = self.robot.mass_matrix(state.q)
        h = self.robot.nonlinear_effects(state.q, state.dq)
        e, de = ref.q - state.q, ref.dq - state.dq
        return M @ (ref.ddq + self.gains.kp * e + self.gains.kd * de) + h


class PDPacked(NamedTuple):
    kp: float
    kd: float


@dataclass(frozen=True)
class PDGains:
    """kp [N·m/rad], kd [N·m·s/rad] (stable on the Panda's light wrist: Δt·kd/I < 2)."""
    kp: float = 50.0
    kd: float = 1.0
    reads = ("G",)

    def pack(self, robot):
        return PDPacked(float(self.kp), float(self.kd))


@jit
def pd_law(g, x, r):
    return g.kp * (r.q - x.q) + g.kd * (r.dq - x.dq) + x.G


class JointPD(LawController):
    """A user's joint PD with its law declared: it runs compiled."""
    reference = "joint"
    Gains = PDGains
    law = pd_law


class CountingBullet(PyBulletPlant):
    """PyBullet, counting its steps: a user's engine."""
    steps = 0

    def step(self, tau, dq=None):
        type(self).steps += 1
        return super().step(tau, dq)


@dataclass(frozen=True)
class ReachConfig:
    """[reach] table: how many random configurations to sample."""
    samples: int = 50


def run(cfg, out, opts):
    robot = cfg.build_robot()
    rng = np.random.default_rng(cfg.seed)
    qs = robot.random_configurations(rng, cfg.reach.samples)
    radius = float(max(np.linalg.norm(robot.position(q)) for q in qs))
    metrics = {"complete": True, "max_reach_m": radius}
    with RunFolder(out) as folder:
        folder.write_json("config.json", cfg.to_dict())
        folder.write_json("metrics.json", metrics)
        folder.commit()
    return metrics


def report(r, runs):
    for x in runs:
        r.h(2, f"Reach: {x.name}")
        r.p(f"The hand reached {r.num(x.name, x.metrics['max_reach_m'], '.3f')} m from the origin.")


KIND = ExperimentKind(
    name="reach",
    tables={"robot": COMMON_TABLES["robot"], "reach": ReachConfig},
    run=run,
    plot=lambda run_dir, figures: [],
    headline=lambda m: f"reach {m['max_reach_m']:.3f} m",
    report=report,
    description="the farthest hand position over random configurations",
)
'''


@pytest.fixture
def user_module(tmp_path, monkeypatch):
    # a file of its own per test: a loop built around its law is cached by the file's content,
    # so another test's (or session's) build must not be found here
    (tmp_path / "my_kinodyn_parts.py").write_text(f"{USER_MODULE}\n# {tmp_path}\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "my_kinodyn_parts", raising=False)  # this test's own file
    return "my_kinodyn_parts"


def test_a_users_controller_named_in_a_toml_is_a_first_class_run(tmp_path, user_module, capsys):
    cfg = tmp_path / "my-ct.toml"
    cfg.write_text(
        textwrap.dedent(
            f"""
            kind = "tracking"
            description = "computed torque, a user's controller"
            [goals]
            positions = [[0.45, 0.25, 0.45]]
            [controller]
            type = "{user_module}:ComputedTorque"
            kp = 900.0
            kd = 60.0
            """
        )
    )
    out = tmp_path / "runs"
    assert main(["run", "--config", str(cfg), "--out", str(out), *SHORT]) == 0
    run = out / "my-ct"
    saved = json.loads((run / "config.json").read_text())
    assert saved["controller"] == {"type": f"{user_module}:ComputedTorque", "kp": 900.0, "kd": 60.0}
    from kinodyn.loop.trace import load_trace

    trace = load_trace(run)
    assert trace.meta["space"] == "joint"  # its declared reference picks the plan
    assert np.abs(trace.q - trace.q_d).max() < 1e-2  # and it tracks it (a 0.4 s segment)
    assert {p.name for p in (run / "figures").iterdir()} >= {"joint_positions.png", "hand_path.png"}
    assert main(["report", str(out)]) == 0
    text = (out / "report.md").read_text()
    assert "### my-ct: computed torque, a user's controller" in text
    assert f"| controller.type | {user_module}:ComputedTorque |" in text
    cfg.write_text(cfg.read_text().replace("kd = 60.0", "kdd = 60.0"))
    assert main(["run", "--config", str(cfg), "--out", str(out), *SHORT]) == 2
    assert "controller: unknown key 'kdd'; valid keys: kd, kp" in capsys.readouterr().err


def test_a_users_law_runs_compiled_and_a_plain_controller_says_it_keeps_the_default_loop(
    tmp_path, user_module, capsys
):
    """--compiled: a user's controller that declares its law runs in the compiled loop (built
    around its law, announced, cached while its file is unchanged), equal to its default-loop
    run to rounding; one without a law keeps the default loop, and the terminal says so in one
    line."""
    from kinodyn.loop.trace import load_trace

    for name, ctype in (("mine-law", "JointPD"), ("mine-plain", "ComputedTorque")):
        (tmp_path / f"{name}.toml").write_text(
            f'kind = "tracking"\n[goals]\npositions = [[0.45, 0.25, 0.45]]\n'
            f'[controller]\ntype = "{user_module}:{ctype}"\n'
        )
    configs = [
        "--config",
        str(tmp_path / "mine-law.toml"),
        "--config",
        str(tmp_path / "mine-plain.toml"),
    ]
    short = SHORT[1:]  # the notes are printed without --quiet
    assert (
        main(["run", *configs, "--compiled", "--no-figures", "--out", str(tmp_path / "c"), *short])
        == 0
    )
    err = capsys.readouterr().err
    law_note = [line for line in err.splitlines() if f"{user_module}:JointPD" in line]
    plain_note = [line for line in err.splitlines() if f"{user_module}:ComputedTorque" in line]
    assert len(law_note) == 1 and "building the compiled loop around its law" in law_note[0]
    assert len(plain_note) == 1 and "declares no compiled law" in plain_note[0]
    assert "compiling the closed loop" not in err  # nothing cached is being compiled for them
    assert main(["run", "--config", str(tmp_path / "mine-law.toml"), "--no-figures",
                 "--out", str(tmp_path / "p"), "--quiet", *short]) == 0  # fmt: skip
    fast, slow = load_trace(tmp_path / "c" / "mine-law"), load_trace(tmp_path / "p" / "mine-law")
    assert fast.meta["loop"] == "compiled" and slow.meta["loop"] == "python"
    assert fast.complete and np.abs(fast.q - slow.q).max() < 1e-9
    plain = load_trace(tmp_path / "c" / "mine-plain")
    assert plain.meta["loop"] == "python" and "declares no compiled law" in plain.meta["loop_note"]
    # the loop built around the law is cached with the law's file in its stamp: the next
    # process finds it (and says nothing), an edit of the file makes it stale again
    again = ["run", "--config", str(tmp_path / "mine-law.toml"), "--compiled", "--no-figures",
             "--out", str(tmp_path / "c2"), *short]  # fmt: skip
    code = f"import sys; from kinodyn.study.cli import main; sys.exit(main({again!r}))"
    import subprocess
    import sys

    env = {**__import__("os").environ, "PYTHONPATH": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "building the compiled loop" not in out.stderr
    import importlib

    from kinodyn._numba_cache import file_digest
    from kinodyn.loop.compiled import _loop_for

    law = importlib.import_module(user_module).pd_law
    stamp = _loop_for(law)._cache._impl.locator.get_source_stamp()
    assert stamp[-1] == file_digest(tmp_path / f"{user_module}.py")  # an edit: stale


def test_a_users_plant_engine_named_in_a_config_runs(tmp_path, user_module):
    import importlib

    from kinodyn.loop.trace import load_trace

    out = tmp_path / "runs"
    args = ["run", "joint-space", "--set", f'plant.engine="{user_module}:CountingBullet"',
            "--no-figures", "--out", str(out), *SHORT]  # fmt: skip
    assert main(args) == 0
    trace = load_trace(out / "joint-space")
    assert trace.complete and len(trace) > 100
    assert importlib.import_module(user_module).CountingBullet.steps == len(trace)
    with pytest.raises(
        ConfigError,
        match=r"plant.engine: unknown plant engine 'bullet'; known: pybullet, mujoco, fci",
    ):
        from kinodyn.study.config import find_experiment, load_config

        load_config(find_experiment("joint-space"), ["plant.engine='bullet'"])


def test_a_users_experiment_kind_runs_and_reports(tmp_path, user_module, capsys):
    cfg = tmp_path / "reach.toml"
    cfg.write_text(f'kind = "{user_module}:KIND"\n[reach]\nsamples = 20\n')
    out = tmp_path / "runs"
    assert main(["run", "--config", str(cfg), "--out", str(out), "--quiet"]) == 0
    metrics = json.loads((out / "reach" / "metrics.json").read_text())
    assert f"reach {metrics['max_reach_m']:.3f} m" in capsys.readouterr().out  # its headline
    assert 0.8 < metrics["max_reach_m"] < 1.4  # the Panda: 0.333 m base + 0.855 m reach
    assert main(["report", str(out)]) == 0
    assert "## Reach: reach" in (out / "report.md").read_text()
    assert main(["plot", str(out / "reach")]) == 0
    cfg.write_text(f'kind = "{user_module}:KIND"\n[plant]\njoint_damping = 0.1\n')
    assert main(["run", "--config", str(cfg), "--out", str(out), "--quiet"]) == 2
    assert "unknown key 'plant'" in capsys.readouterr().err


def test_a_registered_name_and_bad_declarations(robot, user_module):
    import importlib

    from kinodyn.control import CONTROLLERS, register_controller

    mod = importlib.import_module(user_module)
    spec = register_controller("computed-torque-test", mod.ComputedTorque, replace=True)
    assert CONTROLLERS.get("computed-torque-test") is spec and spec.reference == "joint"
    assert "computed-torque-test" in CONTROLLERS.names()
    with pytest.raises(ConfigError, match="already registered"):
        register_controller("computed-torque-test", mod.ComputedTorque)

    class NoGains:
        reference = "joint"

        def torque(self, s, r):
            return s.q

    with pytest.raises(ConfigError, match="'Gains' dataclass"):
        register_controller("bad", NoGains)


def test_plan_space_is_checked(robot):
    from kinodyn.loop.plan import Plan

    with pytest.raises(InvalidInputError, match="space: expected 'joint' or 'cartesian'"):
        Plan.build(robot, robot.q_ready, robot.q_ready[None], [[0.4, 0, 0.4]], space="Joint",
                   time_step=1e-3, segment_duration=0.1, hold=0.0)  # fmt: skip


def test_the_report_describes_what_ran_after_overrides(tmp_path):
    out = tmp_path / "runs"
    short = [*SHORT, "--out", str(out)]
    assert main(["run", "impedance", *short]) == 0
    soft = ["--set", "plant.joint_damping=0.0", "--set", "controller.stiffness=500.0"]
    assert (
        main(["run", "--config", str(_renamed(tmp_path, "impedance", "soft")), *soft, *short]) == 0
    )
    assert main(["report", str(out)]) == 0
    text = (out / "report.md").read_text()
    a = json.loads((out / "impedance" / "metrics.json").read_text())
    b = json.loads((out / "soft" / "metrics.json").read_text())
    section = text[text.index("### soft") :]
    assert "| plant.joint_damping | 0 |" in section and "| controller.stiffness | 500 |" in section
    assert "**Overridden** on top of the experiment file: `plant.joint_damping=0.0`" in section
    assert "joint damping b = 0.1" not in text  # no fixed text about the damping
    line = next(x for x in text.splitlines() if x.startswith("**impedance → soft**"))
    assert "`controller.stiffness` 850 → 500" in line and "`plant.joint_damping` 0.1 → 0" in line
    rms = f"RMS hand error {1e3 * a['ee_error_rms_m']:.3f} → {1e3 * b['ee_error_rms_m']:.3f} mm"
    direction = "(up)" if b["ee_error_rms_m"] > a["ee_error_rms_m"] else "(down)"
    assert f"{rms} {direction}" in line


def _renamed(tmp_path, experiment, name):
    from kinodyn.study.config import find_experiment

    text = find_experiment(experiment).read_text().replace('file = "goals.csv"', "")
    path = tmp_path / f"{name}.toml"
    goals = find_experiment(experiment).parent / "goals.csv"
    path.write_text(text.replace("[goals]", f'[goals]\nfile = "{goals}"'))
    return path


# ---------------------------------------------------------------------- other arms
@pytest.mark.parametrize("preset", ["ur5", "xarm7"])
def test_shipped_arms_agree_with_their_plants(preset):
    from kinodyn.plants import check_plant_matches_model
    from kinodyn.study.config import find_experiment, load_config
    from kinodyn.study.experiments.common import make_plant

    cfg = load_config(find_experiment("impedance"), robot=preset)
    robot = cfg.build_robot()
    assert robot.nq == {"ur5": 6, "xarm7": 7}[preset]
    with make_plant(cfg, robot) as plant:
        worst = check_plant_matches_model(plant, robot, samples=10)
    assert max(worst.values()) <= 1e-6, worst


def test_a_plant_that_disagrees_with_the_model_is_refused(monkeypatch):
    """xArm7's link_eef has no <inertial>: without the explicit zero mass PyBullet makes it 1 kg."""
    from kinodyn.plants import pybullet as engine
    from kinodyn.study.config import find_experiment, load_config
    from kinodyn.study.experiments.common import make_plant

    monkeypatch.setattr(engine, "_massless_links_explicit", lambda text: text)
    cfg = load_config(find_experiment("impedance"), robot="xarm7")
    with pytest.raises(BackendError, match=r"gravity \[N·m\] differs by [1-9]"):
        make_plant(cfg, cfg.build_robot())


def test_continuous_joints_are_refused_with_a_clear_message():
    from kinodyn.model.robot import RobotModel

    with pytest.raises(KinodynError, match="are continuous .* nq != nv"):
        RobotModel("package://kinova_description/robots/kinova.urdf")


def test_every_experiment_kind_runs_on_the_ur5(tmp_path, capsys):
    out = tmp_path / "runs-ur5"
    args = ["run", "ik", "joint-space", "impedance-push", "--robot", "ur5", "--out", str(out)]
    args += SHORT
    args += ["--set", "push.settle=0.1", "--set", "push.duration=0.3", "--set", "push.average=0.1"]
    args += ["--set", "push.release=0.1"]
    assert main(args) == 0
    kinds = set()
    for folder in out.iterdir():
        if folder.is_dir():
            cfg = json.loads((folder / "config.json").read_text())
            assert cfg["robot"]["ee_frame"] == "tool0" and "robot=ur5" in cfg["overrides"]
            assert json.loads((folder / "metrics.json").read_text())["complete"]
            kinds.add(cfg["kind"])
    assert kinds == {"ik", "tracking", "push"}
    assert main(["report", str(out)]) == 0
    text = (out / "report.md").read_text()
    assert "Robot: `ur5_joint_limited_robot.urdf`, end-effector `tool0`, 6 joints" in text
    from kinodyn.loop.trace import load_trace

    assert load_trace(out / "joint-space").q.shape[1] == 6


def test_gains_must_fit_the_arm(tmp_path, capsys):
    status = main(["run", "joint-space", "--robot", "ur5", "--set", "controller.kp=[1.0, 2.0]",
                   "--out", str(tmp_path), "--quiet"])  # fmt: skip
    assert status == 2
    assert "kp: expected one gain or 6 gains (one per joint of the 6-joint arm), received 2" in (
        capsys.readouterr().err
    )
    status = main(["run", "joint-space", "--robot", "ur5", "--set", "controller.kp=300.0",
                   "--set", "controller.kd=20.0", "--out", str(tmp_path), *SHORT])  # fmt: skip
    assert status == 0  # a scalar gain serves every joint


def test_a_module_imported_again_gives_its_own_component_not_the_first_one(tmp_path, monkeypatch):
    """``module:Name`` is looked up each time: a module re-imported in this process (edited in
    a notebook and reloaded, or another test's file of the same name) is not shadowed by the
    class first found under that name."""
    from kinodyn.control import CONTROLLERS

    monkeypatch.syspath_prepend(str(tmp_path))
    found = []
    for kp in (1.0, 2.0):
        (tmp_path / "my_edited_parts.py").write_text(USER_MODULE + f"\nVERSION = {kp}\n")
        monkeypatch.delitem(sys.modules, "my_edited_parts", raising=False)
        spec = CONTROLLERS.get("my_edited_parts:ComputedTorque")
        found.append(sys.modules[spec.gains.__module__].VERSION)  # the spec's own module
        assert spec is CONTROLLERS.get("my_edited_parts:ComputedTorque")  # same module: reused
    assert found == [1.0, 2.0]

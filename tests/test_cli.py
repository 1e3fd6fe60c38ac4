"""The command line: listing, running, bad input as one line and exit 2, earlier runs intact."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from kinodyn.study.cli import main
from kinodyn.study.config import RUN_ORDER, experiment_names


def test_list_shows_every_experiment(capsys):
    from kinodyn.study.config import EXPERIMENTS_DIR, load_config

    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in RUN_ORDER:
        assert name in out
    assert experiment_names() == list(RUN_ORDER)
    lines = out.splitlines()  # red team 34.16: descriptions whole, in one column
    flat = " ".join(" ".join(lines).split())
    for name in RUN_ORDER:
        assert " ".join(load_config(EXPERIMENTS_DIR / f"{name}.toml").description.split()) in flat
    first = [x for x in lines if x.startswith("  ") and not x.startswith("   ")]
    column = {x.index(x.split()[1], len(x.split()[0]) + 2) for x in first[: len(RUN_ORDER)]}
    assert len(column) == 1, column  # long names do not push their description out of line


@pytest.fixture(scope="module")
def ik_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli")
    assert main(["run", "ik", "--out", str(out), "--quiet"]) == 0
    return out


@pytest.mark.parametrize(
    "argv, message",
    [
        (["run", "nope"], "unknown experiment 'nope'; known experiments: ik, joint-space"),
        (["run", "ik", "--set", "ik.lambda=1e-6"], "unknown key 'lambda'; valid keys: alpha"),
        (
            ["run", "ik", "--set", "ik.epsilon=small"],
            "ik.epsilon: expected float, received 'small'",
        ),
        (["run", "ik", "--set", "ik.epsilon=0"], "ik.epsilon: must be > 0"),
        (
            ["run", "joint-space", "--set", "trajectory.segment_duration=0"],
            "segment_duration: must be > 0",
        ),
        (
            ["run", "joint-space", "--set", "trajectory.segment_duration=-5"],
            "segment_duration: must be > 0",
        ),
        (["run", "ik", "--set", "plantjoint_damping"], "expected key=value"),
        (["run", "ik", "--set", "ik.damping=1.0"], "ik.damping: expected <= 0.0001"),
        (["run", "all", "--set", "ik.alpha=2"], "ik.alpha: expected <= 1.0"),
        (["run", "--config", "/does/not/exist.toml"], "cannot read config '/does/not/exist.toml'"),
        (["run", "ik", "--goals", "/no/goals.csv"], "cannot read goals file '/no/goals.csv'"),
        (["run", "impedance", "--set", "controller.stiffnes=800"], "unknown key 'stiffnes'"),
        (
            ["run", "impedance", "--set", "controller.type='pid'"],
            "controller.type: unknown controller 'pid'; known: joint-space, resolved-rate",
        ),
        (["plot", "/tmp"], "is not a run folder"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_keeps_earlier_runs(ik_out, capsys, argv, message):
    before = (ik_out / "ik" / "metrics.json").read_text()
    if argv[0] == "run":
        argv = [*argv, "--out", str(ik_out), "--quiet"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("kinodyn: error: ") and "\n" not in err and "Traceback" not in err
    assert message in err
    assert (ik_out / "ik" / "metrics.json").read_text() == before
    assert not [p for p in ik_out.iterdir() if p.name.startswith(".")]  # no partial folders


def test_unreadable_config_is_a_clean_error(tmp_path, capsys):
    bad = tmp_path / "broken.toml"
    bad.write_text("kind = 'tracking\n")
    assert main(["run", "--config", str(bad), "--out", str(tmp_path), "--quiet"]) == 2
    assert "not valid TOML" in capsys.readouterr().err


def test_goals_from_a_file(tmp_path, capsys):
    goals = tmp_path / "goals.json"
    goals.write_text(json.dumps([[0.5, 0.0, 0.4], [2.0, 0.0, 0.0]]))
    assert main(["run", "ik", "--goals", str(goals), "--out", str(tmp_path), "--quiet"]) == 0
    rows = json.loads((tmp_path / "ik" / "table.json").read_text())
    assert [r["converged"] for r in rows if r["variant"] == "plain"] == [True, False]
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y,z\n0.5,0.1\n")
    assert main(["run", "ik", "--goals", str(bad), "--out", str(tmp_path), "--quiet"]) == 2
    assert (
        "bad.csv:2: expected 3 numbers x,y,z or 7 x,y,z,qx,qy,qz,qw, received 2"
        in capsys.readouterr().err
    )


def test_console_script_runs_as_a_subprocess(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "kinodyn.study.cli", "run", "nope"], capture_output=True, text=True
    )
    assert out.returncode == 2 and out.stderr.count("\n") == 1


@pytest.mark.slow
def test_video_of_a_short_run(tmp_path):
    args = [
        "run",
        "impedance",
        "--video",
        "--out",
        str(tmp_path),
        "--quiet",
        "--set",
        "trajectory.segment_duration=0.2",
        "--set",
        "trajectory.hold=0.0",
        "--set",
        "video.width=96",
        "--set",
        "video.height=72",
    ]
    assert main(args) == 0
    video = next((tmp_path / "impedance").glob("video.*"))
    assert video.suffix in (".mp4", ".gif") and video.stat().st_size > 1000


def test_no_figures_stores_the_data_and_plot_and_replay_draw_them_later(tmp_path):
    args = ["run", "joint-space", "--no-figures", "--out", str(tmp_path), "--quiet"]
    args += ["--set", "trajectory.segment_duration=0.2", "--set", "trajectory.hold=0.0"]
    assert main(args) == 0
    run = tmp_path / "joint-space"
    assert {p.name for p in run.iterdir()} == {"config.json", "metrics.json", "trace.npz"}
    assert main(["report", str(tmp_path)]) == 0
    report = (tmp_path / "report.md").read_text()
    assert "joint-space" in report and ".png" not in report
    assert main(["plot", str(run)]) == 0 and main(["replay", str(run)]) == 0
    assert (run / "figures" / "joint_positions.png").is_file() and (run / "replay.html").is_file()


def test_video_frames_are_streamed_and_carry_the_overlays(tmp_path):
    """Frames go to the encoder as they are drawn (none are held); each shows the arm in blue
    apart from the floor, the goals, the paths and the clock."""
    import numpy as np

    pytest.importorskip("imageio_ffmpeg")
    from kinodyn import RobotModel
    from kinodyn.loop.plan import Plan
    from kinodyn.plants.pybullet import PyBulletPlant
    from kinodyn.study.video import VideoRecorder

    robot = RobotModel()
    goals = robot.position(robot.q_ready) + np.array([[0.1, 0.1, 0.0], [0.0, -0.1, 0.1]])
    plan = Plan.build(robot, robot.q_ready, np.tile(robot.q_ready, (2, 1)), goals,
                      space="cartesian", time_step=1e-3, segment_duration=0.2, hold=0.0)  # fmt: skip
    rec = VideoRecorder(25, 160, 120, 1e-3, plan, title="test")
    with PyBulletPlant(floor=True) as plant:
        plant.reset(robot.q_ready)
        for i in range(len(plan)):
            rec(i, plant)
            assert rec.held_frames == 0  # streamed: no frame is held
            plant.step(robot.gravity(plant.state().q))
    assert rec.frames == 10
    path = rec.save(tmp_path / "v")
    assert path.suffix == ".mp4" and path.stat().st_size > 2000
    frame = rec.last_frame.astype(int)
    blue = (frame[..., 2] > frame[..., 0] + 60) & (frame[..., 2] > 120)
    assert blue.mean() > 0.01  # the arm, in blue
    green = (frame[..., 1] > 120) & (frame[..., 0] < 80) & (frame[..., 2] < 150)
    assert green.any()  # a goal marker
    assert (frame[:18] > 240).all(axis=2).mean() > 0.5  # the caption band with the clock


def test_a_users_own_experiment_file(tmp_path, capsys):
    (tmp_path / "mine.csv").write_text("0.5,0.0,0.4\n0.4,0.2,0.5\n")
    cfg = tmp_path / "my-impedance.toml"
    cfg.write_text(
        'kind = "tracking"\ndescription = "mine"\n'
        '[goals]\nfile = "mine.csv"\n'  # relative to the config file
        "[trajectory]\nsegment_duration = 1.0\nhold = 0.5\n"
        '[controller]\ntype = "impedance"\nstiffness = 1200.0\n'
        f'[robot]\nurdf = "{tmp_path / "panda_copy.urdf"}"\nee_frame = "panda_hand_tcp"\n'
    )
    from kinodyn.model.robot import panda_urdf_path

    (tmp_path / "panda_copy.urdf").write_text(panda_urdf_path().read_text())
    assert main(["run", "--config", str(cfg), "--out", str(tmp_path / "runs"), "--quiet"]) == 0
    metrics = json.loads((tmp_path / "runs" / "my-impedance" / "metrics.json").read_text())
    assert metrics["complete"] and metrics["goals_total"] == 2
    saved = json.loads((tmp_path / "runs" / "my-impedance" / "config.json").read_text())
    assert saved["controller"]["stiffness"] == 1200.0 and saved["name"] == "my-impedance"
    assert saved["robot"]["urdf"] == str(tmp_path / "panda_copy.urdf")
    bad = cfg.read_text().replace("panda_hand_tcp", "gripper")
    cfg.write_text(bad)
    assert main(["run", "--config", str(cfg), "--out", str(tmp_path / "runs"), "--quiet"]) == 2
    assert "frame 'gripper' is not in the model" in capsys.readouterr().err


def test_version(capsys):
    import kinodyn

    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert (
        exit_.value.code == 0
        and capsys.readouterr().out.strip() == f"kinodyn {kinodyn.__version__}"
    )


def test_version_agrees_with_the_package_metadata():
    from importlib import metadata

    import kinodyn

    assert metadata.version("kinodyn") == kinodyn.__version__


def test_parallel_runs_give_the_same_results_as_sequential(tmp_path):
    from kinodyn.loop.trace import load_trace

    short = ["--quiet", "--set", "trajectory.segment_duration=0.4", "--set", "trajectory.hold=0.0"]
    short += ["--no-figures"]  # the traces are compared; `run all --jobs 2` draws in test_docs
    names = ["joint-space", "impedance"]
    assert main(["run", *names, "--out", str(tmp_path / "seq"), *short]) == 0
    assert main(["run", *names, "--jobs", "2", "--out", str(tmp_path / "par"), *short]) == 0
    for name in names:
        a, b = load_trace(tmp_path / "seq" / name), load_trace(tmp_path / "par" / name)
        for key in a.arrays:
            assert np.array_equal(a.arrays[key], b.arrays[key]), (name, key)


def test_jobs_must_be_positive(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["run", "ik", "--jobs", "0"])
    assert exit_.value.code == 2 and "expected a whole number >= 1" in capsys.readouterr().err


def test_quick_runs_each_kind_short_with_its_own_settings_and_the_report_says_so(tmp_path, capsys):
    """Red team 34.3: `--quick` is each kind's declared quick settings (tracking: the study's
    first goal only; push: short phases), before the user's own --set; the report opens by
    saying it is the quick version."""
    from kinodyn.study.cli import default_out
    from kinodyn.study.report import write_report

    out = tmp_path / "q"
    args = ["run", "impedance", "impedance-push", "--quick", "--no-figures", "--quiet"]
    assert main([*args, "--set", "push.release=0.2", "--out", str(out)]) == 0
    imp = json.loads((out / "impedance" / "metrics.json").read_text())
    assert imp["complete"] and imp["goals_total"] == 1 and imp["ticks"] == 6_000  # 5 s + 1 s
    push = json.loads((out / "impedance-push" / "config.json").read_text())
    assert push["push"]["duration"] == 1.5 and push["push"]["release"] == 0.2  # the user's wins
    md, _ = write_report(out)
    text = md.read_text()
    assert "**The quick version** (`kinodyn run --quick`): 2 of 2 runs" in text
    assert "`goals.first=1`" in text and "not the study's results" in text
    assert default_out(None, ["quick"]) == "runs-quick"
    full = tmp_path / "full"
    assert main(["run", "ik", "--quiet", "--no-figures", "--out", str(full)]) == 0
    assert "quick version" not in write_report(full)[0].read_text()


def test_report_takes_nested_run_folders_and_titles_say_what_overrode_the_file(tmp_path):
    """Red team 34.7: the README's `--out runs/undamped` is in `kinodyn report runs` (named
    by its path), a sweep below is left to its own report and said so, and a run's title says
    what overrode the experiment file's description."""
    runs = tmp_path / "runs"
    short = ["--quiet", "--no-figures", "--set", "trajectory.segment_duration=0.3"]
    assert main(["run", "impedance", *short, "--out", str(runs)]) == 0
    assert main(["run", "impedance", *short, "--set", "plant.joint_damping=0.0",
                 "--out", str(runs / "undamped")]) == 0  # fmt: skip
    sweep = runs / "sweeps" / "d"
    assert main(["sweep", "impedance", "--grid", "plant.joint_damping=[0.0,0.1]", "--set",
                 "trajectory.segment_duration=0.3", "--out", str(sweep), "--quiet"]) in (0, 1)  # fmt: skip
    assert main(["report", str(runs)]) == 0
    text = (runs / "report.md").read_text()
    assert "### undamped/impedance: " in text
    assert (
        "on a damped plant — with trajectory.segment_duration=0.3, plant.joint_damping=0.0" in text
    )
    assert f"`kinodyn report {sweep}`" in text and "p000" not in text


def test_a_plan_beyond_the_arm_s_limits_is_said_refused_or_stretched(tmp_path, capsys):
    """Red team 34.6: before anything runs, with the numbers (warn, the default), exit 2 and
    nothing written (refuse), or every segment lengthened (stretch; the duration it ran with
    in metrics.json)."""
    short = ["--quiet", "--no-figures", "--set", "trajectory.segment_duration=0.3",
             "--set", "trajectory.hold=0.0"]  # fmt: skip
    assert main(["run", "joint-space", *short[1:], "--out", str(tmp_path / "w")]) == 0
    err = capsys.readouterr().err  # (not --quiet: the note is one of the notes it silences)
    assert "note: joint-space: segment " in err and "× panda_joint" in err, err
    assert "longer segments (trajectory.segment_duration >= " in err
    plan = json.loads((tmp_path / "w" / "joint-space" / "metrics.json").read_text())["plan"]
    assert not plan["within_limits"] and plan["segment_duration_s"] == 0.3
    refused = main(["run", "joint-space", *short, "--set", "trajectory.limits='refuse'",
                    "--out", str(tmp_path / "r")])  # fmt: skip
    assert refused == 2 and not (tmp_path / "r").exists()
    assert "velocity limit" in capsys.readouterr().err
    assert main(["run", "joint-space", *short, "--set", "trajectory.limits='stretch'",
                 "--out", str(tmp_path / "s")]) == 0  # fmt: skip
    m = json.loads((tmp_path / "s" / "joint-space" / "metrics.json").read_text())
    assert m["plan"]["stretched"] and m["plan"]["segment_duration_s"] == pytest.approx(
        0.3 * m["plan"]["stretch"], abs=1e-3
    )
    assert m["ticks"] == round(m["plan"]["segment_duration_s"] * m["goals_total"] / 1e-3)
    assert "note: joint-space: segment" not in capsys.readouterr().err


def test_a_run_that_is_not_a_result_is_flagged_where_it_is_shown(tmp_path, capsys):
    """Red team 34.5: the one-line result, the report's summary and compare mark a run that
    reached no goal, rested on a joint stop, ran at a limit or would be stopped by the robot."""
    from kinodyn.study.report import write_report

    out = tmp_path / "runs"
    fast = [
        "--no-figures",
        "--set",
        "trajectory.segment_duration=0.3",
        "--set",
        "trajectory.hold=0.0",
    ]
    assert main(["run", "impedance", *fast, "--out", str(out)]) == 0
    line = [x for x in capsys.readouterr().out.splitlines() if x.startswith("impedance ")][0]
    assert "⚠ RMS hand error" in line, line
    assert main(["run", "ik", "--no-figures", "--quiet", "--out", str(out)]) == 0
    assert "⚠" not in capsys.readouterr().out
    text = write_report(out)[0].read_text()
    row = [x for x in text.splitlines() if x.startswith("| impedance |")][0]
    assert row.count("⚠") == 2 and "no goal reached" in row, row  # the result and the flags
    assert [x for x in text.splitlines() if x.startswith("| ik |")][0].endswith("| — |")
    assert "⚠ marks the 1 of 2 runs" in text
    from kinodyn.study.compare import compare

    result = compare(out, out)
    assert result["runs"]["impedance"]["flags_a"] and not result["runs"]["ik"]["flags_a"]

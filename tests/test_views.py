"""Figures that carry the result, a report to read, and a CLI without rough edges."""

from __future__ import annotations

import re

import numpy as np
import pytest

from kinodyn.study.cli import main


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("views")
    args = ["run", "impedance", "--out", str(out), "--quiet"]
    args += ["--set", "trajectory.segment_duration=0.3", "--set", "trajectory.hold=0.1"]
    assert main(args) == 0
    return out


def test_every_figure_kind_is_drawn_from_a_stored_trace(short_run, tmp_path):
    from kinodyn.loop.trace import load_trace
    from kinodyn.study.plots import (
        error_figure,
        hand_path_figure,
        orientation_figure,
        torque_figure,
        tracking_figures,
    )

    trace = load_trace(short_run / "impedance")
    names = {p.name for p in tracking_figures(trace, tmp_path / "all")}
    assert np.any(trace.tau_limit)  # 0.3 s segments: the arm reaches its stops
    assert names == {
        "joint_positions.png",
        "joint_velocities.png",
        "ee_positions.png",
        "ee_velocities.png",
        "hand_path.png",
        "errors.png",
        "torques.png",
        "orientation.png",
        "stop_torques.png",  # red team 34.8: the stops' torques on axes of their own
    }
    trace.arrays["tau_limit"][:] = 0.0  # no stop reached: no such figure
    assert "stop_torques.png" not in {p.name for p in tracking_figures(trace, tmp_path / "n")}
    trace = load_trace(short_run / "impedance")
    for path in (
        error_figure(trace, tmp_path / "e.png"),
        orientation_figure(trace, tmp_path / "o.png"),
        torque_figure(trace, np.full(7, 87.0), tmp_path / "t.png"),
        hand_path_figure(trace, tmp_path / "h.png"),
    ):
        assert path.stat().st_size > 10_000
    # a trace written before orientations were recorded still draws, without that figure
    old = type(trace)(
        {k: v for k, v in trace.arrays.items() if k not in ("quat", "quat_d")}, trace.meta
    )
    assert "orientation.png" not in {p.name for p in tracking_figures(old, tmp_path / "old")}


@pytest.mark.slow
def test_figures_drawn_on_reused_figure_objects_match_new_figures_pixel_for_pixel(
    short_run, tmp_path
):
    """The figure pool keeps no trace of the figure drawn before: two runs that differ in
    what is drawn conditionally (limit lines and shading, joint-stop lines, goal switches,
    goals, incompleteness) drawn alternately on reused figures give the same PNG pixels as each
    drawn on new figures."""
    from PIL import Image

    import kinodyn.study.plots as plots
    from kinodyn.loop.trace import load_trace

    a = load_trace(short_run / "impedance")
    arrays = {k: v.copy() for k, v in a.arrays.items()}
    arrays["q"] = arrays["q"] + 0.4 * np.sin(np.linspace(0, 9, len(a)))[:, None]
    arrays["tau_cmd"] = 30.0 * arrays["tau_cmd"]
    assert np.abs(arrays["tau_limit"]).max() > 0  # the short run rests on a stop at times
    arrays["tau_limit"][:] = 0.0  # b never does, nor shows limits: its legends are shorter
    meta = {**a.meta, "experiment": "other", "switch_times": [0.0], "goals": a.meta["goals"][:1]}
    meta["goal_numbers"] = [4]
    del meta["joint_limits"]
    b = type(a)(arrays, {**meta, "complete": False})

    def draw(trace, folder):
        return {p.name: np.asarray(Image.open(p)) for p in plots.tracking_figures(trace, folder)}

    plots._POOL.clear()
    fresh_b = draw(b, tmp_path / "fb")
    plots._POOL.clear()
    fresh_a = draw(a, tmp_path / "fa")  # and the pool now holds a's figures
    held = {id(fig) for free in plots._POOL.values() for fig, _ in free}
    assert held  # figures to reuse (figures of one layout are reused within a set too)
    assert set(fresh_a) - set(fresh_b) == {"stop_torques.png"}  # only a rests on a stop
    assert all(not np.array_equal(fresh_a[n], fresh_b[n]) for n in fresh_b)
    # b on the figures a was drawn on, then a on those b was drawn on (used twice by then)
    for label, trace, fresh in [("b", b, fresh_b), ("a", a, fresh_a)]:
        reused = draw(trace, tmp_path / label)
        assert {id(fig) for free in plots._POOL.values() for fig, _ in free} == held
        for name, pixels in fresh.items():
            assert np.array_equal(reused[name], pixels), f"{name} of run {label} differs"


@pytest.mark.slow
def test_text_from_cached_glyphs_is_matplotlibs_text_pixel_for_pixel(
    short_run, tmp_path, monkeypatch
):
    """kinodyn's figures draw their text from cached layouts and glyph bitmaps
    (kinodyn.study.agg_text): a run's figures, a sweep's and the IK images' tiles give the same PNG
    pixels as matplotlib's own text path, and the caches were used."""
    from PIL import Image

    import kinodyn.study.agg_text as agg_text
    import kinodyn.study.plots as plots
    from kinodyn.loop.trace import load_trace

    trace = load_trace(short_run / "impedance")
    rows = [{"experiment": "impedance", "controller.stiffness": k, "plant.joint_damping": b,
             "state": "complete", "ee_error_rms_m": 1e-3 * (k / 300 + b)}
            for k in (300.0, 850.0) for b in (0.0, 0.1)]  # fmt: skip
    grid = {"controller.stiffness": [300.0, 850.0], "plant.joint_damping": [0.0, 0.1]}

    def draw(folder):
        plots._POOL.clear()
        paths = plots.tracking_figures(trace, folder)
        paths += plots.sweep_figures(rows, grid, False, ["ee_error_rms_m"], folder)
        one = {"controller.stiffness": grid["controller.stiffness"]}  # a line, distributions
        paths += plots.sweep_figures(rows, one, True, ["ee_error_rms_m"], folder / "sampled")
        images = [np.full((60, 80, 3), 40 * k, np.uint8) for k in range(4)]
        paths.append(
            plots.image_grid(images, ["a 1", "b −2", "c 3e-3", "d"], folder / "g.png", "t")
        )
        return {str(p.relative_to(folder)): np.asarray(Image.open(p)) for p in paths}

    assert agg_text.why_not_cached() is None  # this matplotlib's text path is mirrored
    agg_text.clear()
    cached = draw(tmp_path / "cached")
    assert len(agg_text._GLYPHS) > 100 and len(agg_text._LAYOUTS) > 20
    again = draw(tmp_path / "again")  # now every glyph comes from the cache
    monkeypatch.setattr(agg_text, "why_not_cached", lambda: "matplotlib's own text")
    own = draw(tmp_path / "own")
    assert len(own) >= 12 and own.keys() == cached.keys() == again.keys()  # all kinds
    for name, pixels in own.items():
        assert np.array_equal(cached[name], pixels), name
        assert np.array_equal(again[name], pixels), name


def test_the_text_caches_check_themselves_and_step_aside_when_they_differ(monkeypatch):
    """A cache that misplaced its glyphs by a pixel fails the self-check, and text is then drawn
    by matplotlib's own path."""
    import kinodyn.study.agg_text as agg_text

    real = agg_text._draw_glyphs

    def one_pixel_off(r, gc, x, y, *args):
        return real(r, gc, x + 1.0, y, *args)

    assert agg_text._self_check() is None
    monkeypatch.setattr(agg_text, "_draw_glyphs", one_pixel_off)
    assert "differs from matplotlib's by pixels" in agg_text._self_check()
    monkeypatch.setattr(agg_text, "_CHECKED", [])
    assert agg_text.why_not_cached() is not None
    calls = []
    monkeypatch.setattr(agg_text, "_draw_cached", lambda *a: calls.append(a))
    fig = agg_text.new_figure((2, 1))
    fig.text(0.1, 0.5, "drawn by matplotlib")
    fig.canvas.draw()
    assert calls == []


def test_the_palette_has_a_distinct_style_for_every_case():
    from kinodyn.study.plots import styles

    for n in (1, 7, 8, 9, 20, 40):
        got = styles(n)
        keys = {(s["color"], s["linestyle"], s["marker"]) for s in got}
        assert len(keys) == n  # no two cases share colour, line style and marker
    assert styles(8)[0]["color"] != styles(8)[7]["color"]  # the push figure's 8 cases


def test_the_error_plot_does_not_magnify_noise(tmp_path):
    """A nanoradian error is drawn on an axis at least MIN_SPAN tall, not blown up to fill it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from kinodyn.loop.trace import Trace
    from kinodyn.study.plots import MIN_SPAN, _min_span, error_figure

    tr = Trace.allocate(500, 7, {"experiment": "x", "switch_times": [0.0]})
    tr.arrays["t"][:] = np.arange(500) * 1e-3
    tr.arrays["q"][:, 6] = 1e-9 * np.sin(np.arange(500))  # nanoradian noise
    assert error_figure(tr, tmp_path / "e.png").stat().st_size > 10_000  # it draws
    fig, ax = plt.subplots()  # the rule error_figure applies to each of its axes
    ax.plot(tr.t, tr.q[:, 6])
    _min_span(ax, MIN_SPAN["rad"])
    lo, hi = ax.get_ylim()
    assert hi - lo >= 1e-4
    plt.close(fig)


def test_the_html_report_has_a_table_of_contents_whose_anchors_resolve(short_run):
    assert main(["report", str(short_run)]) == 0
    page = (short_run / "report.html").read_text()
    links = re.findall(r"<a href='#([^']+)'>", page)
    ids = set(re.findall(r" id='([^']+)'", page))
    assert len(links) >= 3 and set(links) <= ids
    assert page.index("<nav id='contents'>") < page.index("<h2 id='summary'>")
    assert "<nav id='contents'><details><summary>Contents (" in page  # folded: summary first
    robot = re.search(r"<p>Robot: (.*?)</p>", page).group(1)
    assert robot.count("panda.urdf") == 1, robot  # each robot once (red team 34.16)
    assert "<td class='num'>" in page and "td.num{text-align:right" in page  # text left
    if "⚠" in page:  # a run that is not a result: its summary row shaded too (red team 34.13)
        assert "<tr class='flagged'>" in page
    md = (short_run / "report.md").read_text()
    assert "## Contents" in md and "- [Summary](#summary)" in md


def test_top_level_help_is_for_users(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    assert "thin —" not in out and "parse, build" not in out  # not the module docstring
    assert "kinodyn run all" in out and "examples:" in out


def test_bench_prints_a_table_or_json(capsys, monkeypatch):
    from kinodyn.study import bench

    fake = {
        "unit": "µs",
        "fk_jacobian_us": 2.0123456,
        "success_rate": 0.99875,
        "peer": {"x_us": 15.55},
    }
    monkeypatch.setattr(bench, "run", lambda what, quick=False: fake)
    assert main(["bench", "model"]) == 0
    out = capsys.readouterr()
    assert "fk_jacobian_us" in out.out and "2.01 µs" in out.out and "99.9 %" in out.out
    assert "peer.x_us" in out.out and "15.6 µs" in out.out and "measuring" in out.err
    assert main(["bench", "model", "--json"]) == 0
    import json

    assert json.loads(capsys.readouterr().out)["fk_jacobian_us"] == pytest.approx(2.0123456)


def test_the_first_compilation_is_announced(tmp_path, capsys, monkeypatch):
    import kinodyn.ik.kernels as kernels

    real_check = kernels.kernels_cached
    monkeypatch.setattr(kernels, "kernels_cached", lambda: False)
    run = ["run", "ik", "--out", str(tmp_path), "--no-figures"]  # what it says is checked
    assert main(run) == 0
    assert "compiling the IK kernels" in capsys.readouterr().err
    monkeypatch.setattr(kernels, "kernels_cached", lambda: True)
    assert main(run) == 0
    assert "compiling" not in capsys.readouterr().err
    assert real_check() is True  # the kernels have run here, so numba's cache holds them


def test_a_set_that_replaces_a_file_value_says_so_and_overrides_get_their_own_folder(
    tmp_path, capsys, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    args = ["run", "impedance", "--set", "plant.joint_damping=0.3"]
    args += ["--set", "trajectory.segment_duration=0.2", "--set", "trajectory.hold=0.0"]
    assert main(args) == 0
    err = capsys.readouterr().err
    assert "--set plant.joint_damping=0.3 replaces plant.joint_damping = 0.1" in err
    folder = "runs-plant.joint_damping=0.3+trajectory.segment_duration=0.2+trajectory.hold=0.0"
    assert (tmp_path / folder / "impedance" / "metrics.json").is_file()
    assert not (tmp_path / "runs").exists()  # the default folder is left alone
    assert f"the runs go to {folder}/" in err


def test_run_all_with_a_set_names_the_experiments_it_does_not_apply_to(tmp_path, capsys):
    args = ["run", "impedance", "ik", "--set", "trajectory.hold=0.0", "--set"]
    args += ["trajectory.segment_duration=0.2", "--out", str(tmp_path), "--no-figures"]
    assert main(args) == 0
    assert "--set trajectory.hold=0.0 does not apply to ik" in capsys.readouterr().err
    assert main(["run", "impedance", "ik", "--set", "nope.key=1", "--out", str(tmp_path)]) == 2
    assert "none of the experiments reads this key" in capsys.readouterr().err


def test_long_series_are_thinned_to_their_bucket_extremes():
    """A 31,000-sample line (with spikes) is drawn through at most MAX_POINTS + 2 samples in
    time order, first and last kept, and every bucket of consecutive samples keeps its lowest
    and highest value — so no spike or extreme disappears from the figure."""
    from kinodyn.study.plots import MAX_POINTS, thin_for_drawing

    rng = np.random.default_rng(4)
    n = 31_001
    t = np.arange(n) * 1e-3
    y = np.cumsum(rng.normal(size=n))
    y[[5, 12_345, 30_999]] += [80.0, -95.0, 70.0]  # one-sample spikes
    tt, yy = thin_for_drawing(t, y)
    assert len(tt) <= MAX_POINTS + 2 and np.all(np.diff(tt) > 0)
    assert (tt[0], tt[-1]) == (t[0], t[-1])
    assert np.array_equal(yy, y[np.searchsorted(t, tt)])  # samples of the series, not new ones
    per = -(-n // (MAX_POINTS // 2))
    for start in range(0, n, per):
        window = slice(start, start + per)
        inside = (tt >= t[window][0]) & (tt <= t[window][-1])
        assert yy[inside].max() == y[window].max() and yy[inside].min() == y[window].min()
    assert yy.max() == y.max() and yy.min() == y.min()
    short_t, short_y = t[:MAX_POINTS], y[:MAX_POINTS]
    same_t, same_y = thin_for_drawing(short_t, short_y)
    assert same_t is short_t and same_y is short_y  # short series are drawn as they are
    gappy = y.copy()
    gappy[100] = np.nan  # a series with gaps is drawn as it is
    assert len(thin_for_drawing(t, gappy)[0]) == n


def test_the_png_writer_round_trips_pixels_and_refuses_what_is_not_an_image(tmp_path, rng):
    """kinodyn's PNG files decode (Pillow) to exactly the pixels written, RGBA and RGB; and a
    figure written through it is pixel for pixel what matplotlib's own savefig writes."""
    from PIL import Image

    from kinodyn.study.png import encode_png, write_png

    for channels in (4, 3):
        pixels = rng.integers(0, 256, (37, 53, channels), dtype=np.uint8)
        pixels[:10] = 255  # a flat band, as plots have
        back = np.asarray(Image.open(write_png(tmp_path / f"x{channels}.png", pixels)))
        np.testing.assert_array_equal(back, pixels)
    for bad in (np.zeros((4, 4, 4)), np.zeros((4, 4), np.uint8), np.zeros((4, 4, 2), np.uint8)):
        with pytest.raises(ValueError, match="expected uint8"):
            encode_png(bad)

    import matplotlib

    matplotlib.use("Agg")
    import kinodyn.study.plots as plots
    from kinodyn.study.plots import _figure, _save

    def draw(path):
        fig, axes = _figure("png-check", 2, 1, (6.0, 4.0), True)
        for k, ax in enumerate(axes.flat):
            ax.plot(np.linspace(0, 1, 50), np.sin(np.linspace(0, 6 + k, 50)), label="a line")
            ax.set_title(f"panel {k}")
            ax.set_ylabel(f"θ{k} [rad]")  # placed by kinodyn: where matplotlib puts it
            ax.legend()
        axes[-1][0].set_xlabel("time [s]")
        layout = {"left": 0.14, "right": 0.97, "bottom": 0.12, "top": 0.9}
        if path is None:  # a new figure (the pooled one has kinodyn's label positions)
            fig.subplots_adjust(**layout)
            fig.savefig(tmp_path / "matplotlib.png", dpi=110)
            return tmp_path / "matplotlib.png"
        return _save(fig, path, layout=layout)

    ours = np.asarray(Image.open(draw(tmp_path / "ours.png")).convert("RGBA"))
    plots._POOL.clear()
    theirs = np.asarray(Image.open(draw(None)).convert("RGBA"))
    np.testing.assert_array_equal(ours, theirs)


def test_the_compiled_loops_first_compilation_is_announced(tmp_path, capsys, monkeypatch):
    """``--compiled`` on run and sweep says when the loop will be compiled, and only then."""
    import kinodyn.loop.compiled as compiled_loop

    short = ["--set", "trajectory.segment_duration=0.1", "--set", "trajectory.hold=0.0"]
    run = ["run", "impedance", "--no-figures", "--compiled", *short]
    sweep = ["sweep", "impedance", "--grid", "controller.damping=[5.0]", "--compiled", *short]
    for cached in (False, True):
        monkeypatch.setattr(compiled_loop, "loop_cached", lambda law, cached=cached: cached)
        for args in (run, sweep):
            assert main([*args, "--out", str(tmp_path / f"{cached}-{args[0]}")]) == 0
            said = "compiling the closed loop" in capsys.readouterr().err
            assert said is not cached, (args[0], cached)
    monkeypatch.undo()
    from kinodyn.control import impedance_law

    assert compiled_loop.loop_cached(impedance_law) is True  # it ran here: numba's cache has it


def test_axis_labels_sit_where_matplotlib_would_put_them(tmp_path):
    """kinodyn places axis labels once per draw (plots.place_axis_labels) instead of letting
    matplotlib measure every tick label twice: the pixels equal matplotlib's own placement for
    wide and narrow tick labels, an equal-aspect panel whose limits change at the draw, a panel
    with hidden tick labels, and labels on the right and top (left to matplotlib)."""
    import matplotlib
    from PIL import Image

    matplotlib.use("Agg")
    import kinodyn.study.plots as plots
    from kinodyn.study.plots import _figure, _save

    def draw(path):
        fig, axes = _figure("label-check", 2, 2, (8.0, 6.0), False)
        (a, b), (c, d) = axes
        a.plot([0.0, 1.0], [0.30412, 0.31037])  # the y limits widen at the draw
        a.set_aspect("equal", adjustable="datalim")
        b.plot([-1200.0, 5.0], [1e-5, 3e-5])  # an offset text, wide labels
        b.yaxis.set_label_position("right")
        b.xaxis.set_label_position("top")
        c.plot([0, 31], [0.75, 0.79])
        c.tick_params(labelleft=False)
        d.plot([0, 1], [-87.0, 87.0])
        for ax in axes.flat:
            ax.set_xlabel("x [m]")
            ax.set_ylabel("y [m]")
        if path is None:  # a new figure (the pooled one has kinodyn's label positions)
            fig.subplots_adjust(left=0.12, right=0.9, bottom=0.1, top=0.9)
            fig.savefig(tmp_path / "matplotlib.png", dpi=110)
            return tmp_path / "matplotlib.png"
        return _save(fig, path, layout={"left": 0.12, "right": 0.9, "bottom": 0.1, "top": 0.9})

    ours = np.asarray(Image.open(draw(tmp_path / "ours.png")).convert("RGBA"))
    plots._POOL.clear()
    theirs = np.asarray(Image.open(draw(None)).convert("RGBA"))
    np.testing.assert_array_equal(ours, theirs)


def test_no_axis_or_tick_label_of_a_run_figure_is_cut_by_the_edge(short_run, monkeypatch):
    """Every axis label, title and drawn tick label of a tracking run's figures lies inside
    its figure, also when the tick labels are wide ("−0.0030", "−0.0004"): the margin grows by
    what they lack."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    import kinodyn.study.plots as plots
    from kinodyn.loop.trace import load_trace

    trace = load_trace(short_run / "impedance")
    arrays = {k: v.copy() for k, v in trace.arrays.items()}
    wiggle = np.sin(np.linspace(0, 9, len(trace)))
    arrays["x"][:, :2] = 0.3 + 0.003 * wiggle[:, None]
    arrays["dq"][:, 6] = 4e-4 * wiggle
    wide = type(trace)(arrays, trace.meta)
    draw, cut, seen = FigureCanvasAgg.draw, [], []

    def checked(canvas):
        draw(canvas)
        fig, renderer = canvas.figure, canvas.get_renderer()
        for ax in fig.axes:
            if not ax.axison:
                continue
            texts = [ax.xaxis.label, ax.yaxis.label, ax.title]
            for axis in (ax.xaxis, ax.yaxis):  # the tick labels drawn: those within the view
                lo, hi = sorted(axis.get_view_interval())
                ticks = zip(axis.get_majorticklocs(), axis.get_majorticklabels())
                texts += [label for loc, label in ticks if lo <= loc <= hi]
            for text in texts:
                if text.get_text() and text.get_visible():
                    box, edge = text.get_window_extent(renderer), fig.bbox
                    seen.append(text.get_text())
                    if not (edge.x0 - 0.5 <= box.x0 and box.x1 <= edge.x1 + 0.5) or not (
                        edge.y0 - 0.5 <= box.y0 and box.y1 <= edge.y1 + 0.5
                    ):
                        cut.append((text.get_text(), box.bounds))

    monkeypatch.setattr(FigureCanvasAgg, "draw", checked)
    plots.tracking_figures(wide, short_run / "wide-figures")
    plots.tracking_figures(trace, short_run / "plain-figures")
    assert "y [m]" in seen and "time [s]" in seen and "−0.0004" in seen
    assert not cut, cut


def test_goal_switch_lines_are_matplotlibs_vlines_also_past_a_stopped_runs_end(
    short_run, tmp_path, monkeypatch
):
    """The dotted switch lines (one collection per panel, built directly) give the pixels and
    the axis range ax.vlines gives, for a run that stopped before its later switches."""
    from PIL import Image

    import kinodyn.study.plots as plots
    from kinodyn.loop.trace import load_trace

    a = load_trace(short_run / "impedance")
    n = len(a) // 3
    stopped = type(a)({k: v[:n].copy() for k, v in a.arrays.items()}, {**a.meta, "complete": False})
    assert stopped.t[-1] < max(a.meta["switch_times"])  # switches past the end of the data

    def draw(folder):
        plots._POOL.clear()
        return {p.name: np.asarray(Image.open(p)) for p in plots.tracking_figures(stopped, folder)}

    ours = draw(tmp_path / "ours")

    def vlines(ax, switch_times):
        if len(switch_times) > 1:
            ax.vlines(switch_times[1:], 0.0, 1.0, transform=ax.get_xaxis_transform(),
                      colors="0.6", linestyles=":", linewidth=0.9)  # fmt: skip

    monkeypatch.setattr(plots, "_mark_switches", vlines)
    theirs = draw(tmp_path / "theirs")
    for name in ours:
        assert np.array_equal(ours[name], theirs[name]), name


def test_sweep_figures_name_what_they_show_in_words_and_units(tmp_path):
    """A metric in the unit people read it in (a hand error in mm, a share in %), a gain with
    the unit its gains dataclass declares, and each figure's caption in words (red team 34.11)."""
    import kinodyn.study.plots as plots
    from kinodyn.control import CONTROLLERS
    from kinodyn.study.labels import config_key_label, metric_label

    assert metric_label("ee_error_rms_m") == ("RMS hand-position error [mm]", 1e3)
    assert metric_label("orientation_error_max_rad") == (
        "largest hand-orientation error [mrad]",
        1e3,
    )
    assert metric_label("joint_path_length_rad") == ("joint path length [rad]", 1.0)
    assert metric_label("torque_saturated_fraction")[1] == 100.0
    from types import SimpleNamespace

    impedance = CONTROLLERS.get("impedance")
    assert config_key_label("controller.stiffness", [impedance]) == "stiffness [N/m]"
    assert config_key_label("controller.damping", [impedance]) == "damping [N·s/m]"
    assert config_key_label("plant.joint_damping", [impedance]) == "plant.joint_damping"

    class Joints:
        """Attributes:
        damping: D [N·m·s/rad]: per joint."""

    # two controllers that disagree on the unit: the key as written, no unit guessed
    other = SimpleNamespace(gains=Joints)
    assert config_key_label("controller.damping", [impedance, other]) == "controller.damping"
    rows = [{"controller.stiffness": k, "state": "complete", "ee_error_rms_m": 1e-3 * k / 300}
            for k in (300.0, 850.0)]  # fmt: skip
    captions: dict = {}
    paths = plots.sweep_figures(rows, {"controller.stiffness": [300.0, 850.0]}, True,
                                ["ee_error_rms_m"], tmp_path,
                                {"controller.stiffness": "stiffness [N/m]"}, captions)  # fmt: skip
    assert [captions[p] for p in paths] == [
        "RMS hand-position error [mm] against stiffness [N/m]",
        "RMS hand-position error [mm] of every point, per group",
    ]

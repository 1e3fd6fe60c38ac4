"""replay.html: written for every tracking and ik run, self-contained, and — in a real headless
Chromium — loads without errors or network, draws the arm where the model puts it, and moves it
with the scrubber."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from kinodyn.study.cli import main

pytestmark = pytest.mark.slow  # pages in headless Chromium

SHORT = ["--set", "trajectory.segment_duration=0.5", "--set", "trajectory.hold=0.2", "--quiet"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("replay")
    assert main(["run", "pose-osc", "--out", str(out), *SHORT]) == 0
    assert main(["run", "ik", "--out", str(out), "--quiet"]) == 0
    return out


def _open(browser, url, *, replay=True, viewport=(900, 650)):
    """A page with its console errors and requests recorded; for a replay, once it is ready."""
    page = browser.new_page(viewport={"width": viewport[0], "height": viewport[1]})
    log = {"errors": [], "requests": []}
    page.on("console", lambda m: log["errors"].append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: log["errors"].append(str(e)))
    page.on("request", lambda r: log["requests"].append(r.url))
    page.goto(url)
    if replay:
        page.wait_for_function("window.replay && window.replay.ready")
    page.wait_for_timeout(300)  # a frame or two rendered
    return page, log


def _pixels(page):
    from io import BytesIO

    from PIL import Image

    img = Image.open(BytesIO(page.screenshot())).convert("RGB")
    return np.asarray(img, dtype=np.int16)[:-60]  # without the control bar


def test_every_run_has_a_replay_and_the_report_links_it(runs):
    for name in ("pose-osc", "ik"):
        page = (runs / name / "replay.html").read_text()
        assert "MeshCat" in page and len(page) < 3_000_000  # the viewer bundle, a bounded size
    assert main(["report", str(runs)]) == 0
    assert "(pose-osc/replay.html)" in (runs / "report.md").read_text()
    assert "href='pose-osc/replay.html'" in (runs / "report.html").read_text()


def test_the_report_in_a_browser(runs, browser, artifacts, not_blank):
    """report.html, opened in headless Chromium: not blank, no errors, its table of contents
    links to anchors that exist; a screenshot is kept as a test artefact."""
    assert main(["report", str(runs)]) == 0
    page, log = _open(
        browser, (runs / "report.html").resolve().as_uri(), replay=False, viewport=(1000, 800)
    )
    png = page.screenshot(full_page=False)
    (artifacts / "report.png").write_bytes(png)
    ok, spread = not_blank(png)
    assert ok, f"report.html looks blank (pixel spread {spread:.1f})"
    assert log["errors"] == []
    hrefs = page.eval_on_selector_all(
        "nav a[href^='#'], a[href^='#']", "els => els.map(e => e.getAttribute('href'))"
    )
    assert hrefs and all(page.query_selector(f"[id='{h[1:]}']") for h in hrefs)
    page.close()


def test_the_replay_command_remakes_it_and_refuses_what_is_not_a_run(runs, tmp_path, capsys):
    target = runs / "pose-osc" / "replay.html"
    target.unlink()
    assert main(["replay", str(runs / "pose-osc")]) == 0
    assert target.is_file() and str(target) in capsys.readouterr().out
    (tmp_path / "empty").mkdir()
    assert main(["replay", str(tmp_path / "empty")]) == 2
    assert "not a run folder" in capsys.readouterr().err


def test_the_page_loads_offline_and_draws_the_arm_where_the_model_puts_it(runs, browser, artifacts):
    from kinodyn import RobotModel
    from kinodyn.loop.trace import load_trace

    url = (runs / "pose-osc" / "replay.html").resolve().as_uri()
    page, log = _open(browser, url + "#t=0")
    assert log["errors"] == []
    assert all(u.startswith("file://") for u in log["requests"]), log["requests"]
    names = page.evaluate("S.objects.map(o => o.name)")
    hand = names.index("panda_hand_0")
    trace = load_trace(runs / "pose-osc")
    robot = RobotModel()
    start = _pixels(page)
    (artifacts / "replay-start.png").write_bytes(page.screenshot())
    n = page.evaluate("replay.frames")
    for frame in (0, n // 2, n - 1):  # the scrubber moves the arm to the trace's configuration
        page.evaluate(f"(() => {{ const s = document.getElementById('scrub'); s.value = '{frame}';"
                      " s.dispatchEvent(new Event('input')); })()")  # fmt: skip
        assert page.evaluate("replay.frame") == frame
        t = page.evaluate(f"S.t[{frame}]")
        tick = int(np.argmin(np.abs(trace.t - t)))
        drawn = np.array(page.evaluate(f"replay.position(0, {hand})"))
        np.testing.assert_allclose(drawn, robot.position(trace.q[tick], "panda_hand"), atol=1e-5)
    page.wait_for_timeout(200)
    end = _pixels(page)
    (artifacts / "replay-end.png").write_bytes(page.screenshot())
    assert np.abs(end - start).sum(axis=2).astype(bool).mean() > 0.002  # the arm moved on screen
    # the arm is drawn: hiding it changes the pixels around the base of the arm
    page.evaluate(
        "arms.forEach(a => a.meshes.forEach(m => { m.visible = false; })); viewer.set_dirty()"
    )
    page.wait_for_timeout(200)
    hidden = _pixels(page)
    changed = np.abs(end - hidden).sum(axis=2) > 30
    assert changed.mean() > 0.01
    ys, xs = np.nonzero(changed)
    h, w = changed.shape
    assert 0.2 * w < xs.mean() < 0.8 * w and 0.15 * h < ys.mean() < 0.9 * h  # in the view's middle
    page.close()


def test_playing_advances_time_and_the_ik_page_toggles_goals(runs, browser):
    page, log = _open(browser, (runs / "pose-osc" / "replay.html").resolve().as_uri())
    page.select_option("#speed", "4")
    page.click("#play")
    page.wait_for_timeout(600)
    assert page.evaluate("replay.frame") > 0 and log["errors"] == []
    page.click("#play")  # pause
    page.close()
    page, log = _open(browser, (runs / "ik" / "replay.html").resolve().as_uri() + "#goal=3")
    assert log["errors"] == [] and page.evaluate("S.arms.length") == 2
    rows = json.loads((runs / "ik" / "table.json").read_text())
    goals = [r["goal"] for r in rows if r["variant"] == "plain"]
    assert page.evaluate("replay.frame") == goals.index(3)
    assert "goal 3:" in page.inner_text("#clock")
    page.close()


# ---------------------------------------------------------------------- the live view
def test_gui_runs_under_a_virtual_display_and_says_so_without_one(tmp_path, monkeypatch, capsys):
    """``--gui`` under xvfb: the run completes (paced, with goals and trails drawn); without
    a display it is one line and status 2, before anything runs."""
    import os
    import subprocess
    import sys

    xvfb = shutil.which("xvfb-run")
    short = ["--set", "trajectory.segment_duration=0.05", "--set", "trajectory.hold=0.0"]
    cmd = [sys.executable, "-m", "kinodyn.study.cli", "run", "impedance", "--gui", "--gui-speed", "50",
           "--out", str(tmp_path), "--quiet", "--no-figures", *short]  # fmt: skip
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    monkeypatch.delenv("DISPLAY", raising=False)
    assert main(cmd[3:]) == 2  # no display: one line, before anything loads
    errors = capsys.readouterr().err.strip().splitlines()
    assert len(errors) == 1 and "needs a display" in errors[0]
    assert not (tmp_path / "impedance").exists()
    if xvfb is None:
        pytest.skip("no xvfb-run here (apt-get install xvfb)")
    live = subprocess.run([xvfb, "-a", *cmd], env=env, capture_output=True, text=True, timeout=300)
    assert live.returncode == 0, live.stderr[-2000:]
    metrics = json.loads((tmp_path / "impedance" / "metrics.json").read_text())
    assert metrics["complete"] and metrics["ticks"] == 300

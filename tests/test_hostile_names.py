"""A run folder received from someone else runs no script when its pages are made and opened.
Run names are plain by construction (a file name with markup is refused), but an experiment's
``description`` is free text, and a received folder's ``config.json`` and trace metadata can
say anything: markup placed there reaches replay.html, report.html and sweep.html, and each
page, opened in headless Chromium, shows it as text — no dialog, no script, its own title."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from kinodyn.study.cli import main

pytestmark = pytest.mark.slow  # hostile pages in headless Chromium

ROOT = Path(__file__).resolve().parent.parent
#: An element with a handler, a script end tag, an HTML comment opener and a script tag (which
#: inside a <script> would change how the rest of it is parsed), an entity.
HOSTILE = "x<img src=q onerror=\"alert(1);document.title='pwned'\"></script><!--<script>&amp;"
SHORT = ["--set", "trajectory.segment_duration=0.2", "--set", "trajectory.hold=0.0",
         "--set", "goals.positions=[[0.45, 0.15, 0.45]]", "--quiet"]  # fmt: skip


def _set_meta(run: Path, **values) -> None:
    """Edit a run folder's trace metadata, as a received folder may have been."""
    with np.load(run / "trace.npz") as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays["__meta__"]))
    arrays["__meta__"] = np.array(json.dumps({**meta, **values}))
    np.savez(run / "trace.npz", **arrays)


@pytest.fixture(scope="module")
def hostile_pages(tmp_path_factory):
    """An experiment with the hostile description, run, its folder edited to carry the hostile
    text in its name fields, replayed, reported and swept."""
    root = tmp_path_factory.mktemp("hostile")
    experiment = root / "mine.toml"
    text = (ROOT / "experiments" / "joint-space.toml").read_text()
    experiment.write_text(f"description = {json.dumps(HOSTILE)}\n" + "\n".join(
        line for line in text.splitlines() if not line.startswith("description")))  # fmt: skip
    runs = root / "runs"
    assert main(["run", "--config", str(experiment), "--no-figures", "--out", str(runs),
                 *SHORT]) == 0  # fmt: skip
    run = runs / "mine"
    _set_meta(run, experiment=HOSTILE)
    config = json.loads((run / "config.json").read_text())
    (run / "config.json").write_text(json.dumps({**config, "name": HOSTILE}))
    assert main(["replay", str(run)]) == 0
    assert main(["report", str(runs)]) == 0
    sweep = root / "sweep"
    assert main(["sweep", str(experiment), "--grid", "plant.joint_damping=[0.1]", "--out",
                 str(sweep), *SHORT]) == 0  # fmt: skip
    return {"replay": run / "replay.html", "report": runs / "report.html",
            "sweep": sweep / "sweep.html"}  # fmt: skip


def test_the_name_reaches_every_page_escaped(hostile_pages):
    for kind, page in hostile_pages.items():
        text = page.read_text()
        assert "<img src=q" not in text, kind  # never as markup
        assert "</script><!--" not in text, kind


@pytest.mark.parametrize("kind", ["replay", "report", "sweep"])
def test_a_hostile_name_runs_no_script_in_the_browser(hostile_pages, browser, kind):
    page = browser.new_page()
    dialogs, errors = [], []
    page.on("dialog", lambda d: (dialogs.append(d.message), d.dismiss()))
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.route("**/*", lambda route: route.continue_() if route.request.url.startswith("file:")
               else route.abort())  # fmt: skip
    page.goto(hostile_pages[kind].as_uri())
    page.wait_for_timeout(300)
    title = page.title()
    body = page.inner_text("body")
    page.close()
    assert dialogs == [] and title != "pwned", (dialogs, title)
    assert errors == [], errors  # the page's own script still ran to its end
    if kind == "replay":
        assert title == f"{HOSTILE}: replay"  # the name, shown as the text it is
    if kind != "sweep":  # (a sweep's page shows no description)
        assert HOSTILE in body or HOSTILE in title
    if kind == "replay":  # the scene's JSON parsed whole: the clock was drawn from it
        assert "t = 0.00 s" in body, body[-300:]


def test_script_json_keeps_the_value_and_cannot_close_a_script():
    from kinodyn._json import script_json

    value = {"name": "</script><script>alert(1)</script> <!-- & \u2028 \u2029", "x": [1.5, None]}
    text = script_json(value)
    assert "<" not in text and ">" not in text and "&" not in text
    assert "\u2028" not in text and "\u2029" not in text
    assert json.loads(text) == value


def test_embed_reads_no_link_and_no_oversized_file_into_the_page(tmp_path, monkeypatch):
    """Red team 33.15: `report --embed` followed a figure that is a symbolic link (anywhere on
    the machine) and had no size cap; such a figure is now linked, not read into the page."""
    import base64

    from kinodyn.study import document
    from kinodyn.study.cli import main

    runs = tmp_path / "runs"
    assert main(["run", "joint-space", "--quiet", "--set", "trajectory.segment_duration=0.3",
                 "--set", "trajectory.hold=0.0", "--out", str(runs)]) == 0  # fmt: skip
    figures = sorted((runs / "joint-space" / "figures").glob("*.png"))
    secret = tmp_path / "secret.txt"
    secret.write_text("SECRET-CONTENT-" * 10)
    figures[0].unlink()
    figures[0].symlink_to(secret)
    assert main(["report", str(runs), "--embed"]) == 0
    page = (runs / "report.html").read_text()
    assert base64.b64encode(secret.read_bytes()).decode()[:40] not in page
    assert f"src='joint-space/figures/{figures[0].name}'" in page  # linked instead
    assert "data:image/png;base64," in page  # the others embedded
    monkeypatch.setattr(document, "MAX_EMBEDDED_BYTES", 1)  # every figure over the cap
    assert main(["report", str(runs), "--embed"]) == 0
    assert "data:image/png;base64," not in (runs / "report.html").read_text()

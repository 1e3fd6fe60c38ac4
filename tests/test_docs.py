"""Every example in the README and docs runs: Python blocks executed, CLI lines with short settings,
and the documentation builds in strict mode."""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
import types
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # every page's examples, the site build and a browser

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
BLOCK = re.compile(r"^```(\w+)\n(.*?)^```", re.S | re.M)
#: A code block right after ``<!-- file: NAME -->`` is the content of file NAME (written into
#: the example's folder before the other blocks run), not code to execute.
FILE_BLOCK = re.compile(r"^<!-- file: ([\w.-]+) -->\n```\w+\n(.*?)^```", re.S | re.M)
SHORT = [  # short settings so that CLI examples run in seconds
    "--quiet",
    "--set",
    "trajectory.segment_duration=0.4",
    "--set",
    "trajectory.hold=0.0",
    "--set",
    "push.settle=0.1",
    "--set",
    "push.duration=0.3",
    "--set",
    "push.average=0.1",
    "--set",
    "push.release=0.1",
]
#: Pages whose examples drive a robot: run against the protocol simulator in tests/test_fci.py.
ROBOT_PAGES = {ROOT / "docs" / "real-robot.md"}
SKIP = ("pip ", "python -m pytest", "mkdocs ", "python3 -m venv", ". .venv")


def _blocks(page: Path, lang: str) -> list[str]:
    text = FILE_BLOCK.sub("", page.read_text())
    return [body for kind, body in BLOCK.findall(text) if kind == lang]


def _write_files(page: Path, folder: Path, monkeypatch) -> None:
    """The page's file blocks, written into ``folder``, which goes on ``sys.path`` (as the
    current folder is for a user who runs ``python`` or ``kinodyn`` there)."""
    for name, body in FILE_BLOCK.findall(page.read_text()):
        (folder / name).write_text(body)
    monkeypatch.syspath_prepend(str(folder))


def _ids(pages: list[Path]) -> list[str]:
    return [str(p.relative_to(ROOT)) for p in pages]


@pytest.mark.parametrize("page", PAGES, ids=_ids(PAGES))
def test_python_examples_run(page, tmp_path, monkeypatch):
    if page in ROBOT_PAGES:
        pytest.skip("runs against franka-sim in tests/test_fci.py")
    blocks = _blocks(page, "python")
    if not blocks:
        pytest.skip("no Python examples")
    monkeypatch.chdir(tmp_path)
    _write_files(page, tmp_path, monkeypatch)
    module = types.ModuleType("kinodyn_docs_example")  # a real module: dataclasses need one
    monkeypatch.setitem(sys.modules, module.__name__, module)
    for code in blocks:
        exec(compile(code, str(page), "exec"), module.__dict__)  # noqa: S102


def test_own_components_page_blocks_run_each_on_its_own(tmp_path, monkeypatch):
    """Each Python block of the extension page runs in a fresh namespace: a reader can paste
    any one of them into a clean shell (after writing the page's files)."""
    page = ROOT / "docs" / "own-components.md"
    monkeypatch.chdir(tmp_path)
    _write_files(page, tmp_path, monkeypatch)
    blocks = _blocks(page, "python")
    assert blocks and FILE_BLOCK.findall(page.read_text())
    for i, code in enumerate(blocks):
        module = types.ModuleType(f"kinodyn_docs_block{i}")
        monkeypatch.setitem(sys.modules, module.__name__, module)
        exec(compile(code, str(page), "exec"), module.__dict__)  # noqa: S102


def _commands(page: Path) -> list[list[str]]:
    cmds = []
    for body in _blocks(page, "console"):
        for line in body.splitlines():
            if not line.startswith("$ "):
                continue
            for part in line[2:].split("&&"):
                part = part.strip()
                if part and not part.startswith(SKIP):
                    cmds.append(shlex.split(part))
    return cmds


def _short_for(args: list[str]) -> list[str]:
    """SHORT, keeping only the --set items the named experiments read (a single experiment
    refuses keys it does not read)."""
    from kinodyn.study.config import find_experiment, override_applies

    names, configs, rest = [], [], iter(args[1:])
    for a in rest:
        if a == "--config":
            configs.append(next(rest))
        elif a in ("--out", "--set", "--goals", "--jobs", "--robot"):
            next(rest, None)  # its value
        elif not a.startswith("-"):
            names.append(a)
    if names == ["all"]:
        return SHORT  # serial, as the README runs it (its figures drawn beside the runs)
    import tomllib

    datas = [tomllib.loads(find_experiment(n).read_text()) for n in names]
    datas += [tomllib.loads(Path(c).read_text()) for c in configs]
    out = ["--quiet"]
    for flag, item in zip(SHORT[1::2], SHORT[2::2]):
        if any(override_applies(d, item) for d in datas):
            out += [flag, item]
    return out


#: ``kinodyn`` lines that ran (and exited 0) in this session and need not run again on another
#: page: ``run all`` (-> its runs folder, copied) and ``bench`` lines (-> None: a benchmark
#: prints and writes nothing).
_DONE: dict[tuple[str, ...], Path | None] = {}


@pytest.mark.parametrize("page", PAGES, ids=_ids(PAGES))
def test_cli_examples_run(page, tmp_path, monkeypatch, capsys):
    """``kinodyn`` lines run in-process (the console script is ``kinodyn.study.cli:main``, tested as a
    subprocess in test_cli.py); other lines such as ``cat`` run in a shell."""
    from kinodyn.study.cli import main

    if page in ROBOT_PAGES:
        pytest.skip("runs against franka-sim in tests/test_fci.py")
    cmds = _commands(page)
    if not cmds:
        pytest.skip("no CLI examples")
    (tmp_path / "experiments").symlink_to(ROOT / "experiments")
    (tmp_path / "my_goals.csv").write_text("x,y,z\n0.5,0.0,0.4\n")
    monkeypatch.chdir(tmp_path)
    _write_files(page, tmp_path, monkeypatch)
    for cmd in cmds:
        if cmd[0] == "kinodyn":
            args = cmd[1:]
            if args[0] == "run":
                if "--out" not in args:  # the short settings must not move the output folder
                    args += ["--out", "runs"]
                args += _short_for(args)
            if args[0] == "bench":
                args += ["--quick"]
            if tuple(args) in _DONE:
                # the same line on another page: it ran (and was checked) once already in this
                # session; reuse a `run all`'s folder rather than simulate everything again
                import shutil

                folder = _DONE[tuple(args)]
                if folder is not None:
                    shutil.copytree(folder, tmp_path / "runs")
                continue
            code = main(args)
            assert code == 0, f"{' '.join(cmd)}: exit {code}\n{capsys.readouterr().err}"
            if args[:2] == ["run", "all"] and args[2:4] == ["--out", "runs"]:
                _DONE[tuple(args)] = tmp_path / "runs"
            elif args[0] == "bench":
                _DONE[tuple(args)] = None
        else:
            out = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=600)
            assert out.returncode == 0, f"{' '.join(cmd)}\n{out.stderr}"


@pytest.fixture(scope="module")
def built_site(tmp_path_factory):
    """The documentation built strictly once for this module: (site folder, mkdocs' stderr)."""
    pytest.importorskip("mkdocs")
    site = tmp_path_factory.mktemp("docs") / "site"
    out = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(site)],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stderr
    return site, out.stderr


def test_documentation_builds_strictly(built_site):
    site, stderr = built_site
    assert "WARNING" not in stderr, stderr
    assert (site / "experiments" / "ik" / "index.html").is_file()
    pose = (site / "experiments" / "pose-control" / "index.html").read_text()
    assert pose.count('class="arithmatex"') >= 4  # the formulas, typeset by MathJax
    assert "<!--@ pose-osc" in pose and "&lt;!--" not in pose  # claims kept, never shown
    reference = (site / "reference" / "index.html").read_text()
    for name in (
        "kinodyn.model.robot.RobotModel",
        "kinodyn.control.osc.OperationalSpaceController",
    ):
        assert f'id="{name}"' in reference  # generated from the docstrings
    assert "Parameters:" in reference and "Raises:" in reference


def test_documentation_pages_in_a_browser(built_site, browser, artifacts, not_blank):
    """Three built pages in headless Chromium, kept as screenshots: not blank, no page errors."""
    site, _ = built_site
    import functools
    import http.server
    import threading

    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(site))
    handler.log_message = lambda *a: None  # type: ignore[attr-defined]
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)  # as `mkdocs serve`
    threading.Thread(target=server.serve_forever, daemon=True).start()
    base = f"http://127.0.0.1:{server.server_address[1]}/"
    for name, page_path in (("docs-index", "index.html"),
                            ("docs-pose-control", "experiments/pose-control/index.html"),
                            ("docs-reference", "reference/index.html")):  # fmt: skip
        page = browser.new_page(viewport={"width": 1100, "height": 900})
        errors = []
        page.on("pageerror", lambda e, errors=errors: errors.append(str(e)))
        page.route(  # offline, as on a train: only the local server answers
            "**/*",
            lambda route: (
                route.continue_() if route.request.url.startswith(base) else route.abort()
            ),
        )
        page.goto(base + page_path)
        page.wait_for_timeout(300)
        png = page.screenshot()
        (artifacts / f"{name}.png").write_bytes(png)
        ok, spread = not_blank(png)
        assert ok, f"{page_path} looks blank (pixel spread {spread:.1f})"
        assert errors == [], errors
        page.close()
    server.shutdown()


def test_every_number_the_docs_state_about_a_run_is_the_run_s(docs_claims):
    """Every result a page states (mm, mrad, k/n goals, tick counts, and whatever carries a
    claim) equals, to its printed digits, the stored run it names (docs/measured/)."""
    claims = docs_claims
    assert set(claims.PAGES) == set(PAGES)
    problems = claims.check()
    assert problems == [], "\n".join(map(str, problems))
    stated = sum(p.read_text().count("<!--@") for p in PAGES)
    assert stated >= 60  # the pages' results are claims, not prose


def test_the_number_check_fails_on_an_edited_or_unbacked_number(docs_claims):
    claims = docs_claims
    page = ROOT / "docs" / "experiments" / "impedance.md"
    text = page.read_text()
    claim = re.search(r"(\d+\.\d+)( mm<!--@ impedance-no-damping ee_error_rms_m -->)", text)
    assert claim, "the page states the undamped run's RMS error"
    stated = claim.group(1)
    edited = f"{float(stated) + 0.1:.2f}"
    problems = claims.check_page(page, text.replace(claim.group(0), edited + claim.group(2), 1))
    assert len(problems) == 1 and f"not {edited}" in problems[0].why
    assert problems[0].line == text[: claim.start()].count("\n") + 1
    bare = claims.check_page(page, text.replace(claim.group(0), stated + " mm", 1))
    assert len(bare) == 1 and "no run behind it" in bare[0].why
    wrong = claims.check_page(page, text.replace(claim.group(0), stated + " mm<!--@ nope x -->", 1))
    assert len(wrong) == 1 and "no run 'nope'" in wrong[0].why
    added = claims.check_page(page, text + "\nA run gave 3.7 and 2.0 mm, 4/6 goals, 12 ticks.\n")
    assert sorted(p.why.split()[0] for p in added) == ["12", "2.0", "3.7", "4/6"]

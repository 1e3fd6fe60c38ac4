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

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
BLOCK = re.compile(r"^```(\w+)\n(.*?)^```", re.S | re.M)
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
SKIP = ("pip ", "python -m pytest", "mkdocs ", "python3 -m venv", ". .venv")


def _blocks(page: Path, lang: str) -> list[str]:
    return [body for kind, body in BLOCK.findall(page.read_text()) if kind == lang]


def _ids(pages: list[Path]) -> list[str]:
    return [str(p.relative_to(ROOT)) for p in pages]


@pytest.mark.parametrize("page", PAGES, ids=_ids(PAGES))
def test_python_examples_run(page, tmp_path, monkeypatch):
    blocks = _blocks(page, "python")
    if not blocks:
        pytest.skip("no Python examples")
    monkeypatch.chdir(tmp_path)
    module = types.ModuleType("kinodyn_docs_example")  # a real module: dataclasses need one
    monkeypatch.setitem(sys.modules, module.__name__, module)
    for code in blocks:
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


@pytest.mark.parametrize("page", PAGES, ids=_ids(PAGES))
def test_cli_examples_run(page, tmp_path, monkeypatch, capsys):
    """``kinodyn`` lines run in-process (the console script is ``kinodyn.cli:main``, tested as a
    subprocess in test_cli.py); other lines such as ``cat`` run in a shell."""
    from kinodyn.cli import main

    cmds = _commands(page)
    if not cmds:
        pytest.skip("no CLI examples")
    (tmp_path / "experiments").symlink_to(ROOT / "experiments")
    (tmp_path / "my_goals.csv").write_text("x,y,z\n0.5,0.0,0.4\n")
    monkeypatch.chdir(tmp_path)
    for cmd in cmds:
        if cmd[0] == "kinodyn":
            args = cmd[1:]
            if args[0] == "run":
                args += SHORT
            if args[0] == "bench":
                args += ["--quick"]
            code = main(args)
            assert code == 0, f"{' '.join(cmd)}: exit {code}\n{capsys.readouterr().err}"
        else:
            out = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=600)
            assert out.returncode == 0, f"{' '.join(cmd)}\n{out.stderr}"


def test_documentation_builds_strictly(tmp_path):
    pytest.importorskip("mkdocs")
    out = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(tmp_path / "site")],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stderr
    assert "WARNING" not in out.stderr, out.stderr
    assert (tmp_path / "site" / "experiments" / "ik" / "index.html").is_file()

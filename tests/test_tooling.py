"""The package passes its own lint and type checks (ruff and mypy, configured in pyproject.toml)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # ruff and mypy over the code

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize(
    "tool, args",
    [
        ("ruff", ["check", "kinodyn", "tests"]),
        ("ruff", ["format", "--check", "kinodyn", "tests"]),
        ("mypy", []),
    ],
)
def test_tool_passes(tool, args):
    pytest.importorskip(tool)
    out = subprocess.run(
        [sys.executable, "-m", tool, *args], cwd=ROOT, capture_output=True, text=True
    )
    assert out.returncode == 0, out.stdout + out.stderr

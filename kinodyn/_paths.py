"""Where the files kinodyn ships live (``kinodyn/data/``: experiments, robot presets, sweeps,
URDFs), found from this module's own location so that no path depends on the working folder."""

from __future__ import annotations

from pathlib import Path

#: ``kinodyn/data``, the package data folder.
DATA_DIR = Path(__file__).resolve().parent / "data"

"""The application on top of the library: experiment configs and kinds, run folders, sweeps,
figures, replay pages, the report, benchmarks and the ``kinodyn`` command.

Importing this package registers the built-in experiment kinds (:mod:`.experiments`), so that
every module of it finds them in :data:`~kinodyn.study.kinds.KINDS`.
"""

from __future__ import annotations

from . import experiments

__all__ = ["experiments"]

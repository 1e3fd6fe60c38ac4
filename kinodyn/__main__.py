"""``python -m kinodyn ...``: the command line (:mod:`kinodyn.study.cli`)."""

import sys

from .study.cli import main

sys.exit(main())

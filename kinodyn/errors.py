"""The kinodyn error family.

Every error raised for bad input derives from :class:`KinodynError`, so a user can catch the
whole family at once. Messages say what was received, what was expected and, where it helps,
what to do.
"""

from __future__ import annotations

from collections.abc import Iterable


class KinodynError(Exception):
    """Base class of every error raised by kinodyn."""


class InvalidInputError(KinodynError, ValueError):
    """An argument has the wrong shape, type or value (NaN, inf, out of range)."""


class FrameNotFoundError(InvalidInputError, KeyError):
    """A frame name is not in the model; the message lists the valid names."""

    def __init__(self, name: str, valid: Iterable[str]) -> None:
        self.name = name
        self.valid = sorted(valid)
        super().__init__(
            f"frame {name!r} is not in the model; valid frames are: {', '.join(self.valid)}"
        )

    def __str__(self) -> str:  # KeyError would quote the message otherwise
        return str(self.args[0])


class URDFNotFoundError(KinodynError, FileNotFoundError):
    """A robot description file does not exist or cannot be read."""


class ConfigError(InvalidInputError):
    """An experiment configuration is malformed: unknown key, wrong type or bad value."""


class NotApplicableError(ConfigError):
    """An experiment does not apply to this robot (e.g. the realistic Panda plant on a UR5);
    ``kinodyn run all`` skips such experiments with a note."""


class SimulationError(KinodynError, RuntimeError):
    """The closed loop could not continue (non-finite state or torque)."""


class BackendError(KinodynError, RuntimeError):
    """A robotics backend (Pinocchio or PyBullet) failed or is unsupported for a model."""


class RunStoppedError(KinodynError, RuntimeError):
    """A run stopped midway; what it completed was kept, marked incomplete.

    Attributes:
        interrupted: True when the user pressed Ctrl-C.
        folder: the run folder holding the partial results.
    """

    def __init__(self, message: str, *, interrupted: bool, folder: str) -> None:
        super().__init__(message)
        self.interrupted, self.folder = interrupted, folder


class PlanWarning(UserWarning):
    """A plan that needs more of the arm than its limits give (``trajectory.limits =
    "warn"``): ``kinodyn run`` prints it as a note before anything runs."""


class OutputError(KinodynError, RuntimeError):
    """A run's figures or pages could not be drawn; its data (config, trace, metrics) are
    stored, and ``kinodyn plot`` / ``kinodyn replay`` draw them again from the folder."""

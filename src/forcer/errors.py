"""One exception tree for Forcer.

Every error Forcer raises on purpose derives from :class:`ForcerError`, so a caller can catch
them all in one place. Errors about bad input also derive from :class:`ValueError`.
"""

from __future__ import annotations

__all__ = [
    "ForcerError",
    "ConfigError",
    "SetError",
    "ModelInputError",
    "ReachError",
    "SingularityError",
    "SafetyStop",
    "Interrupted",
    "ChannelError",
    "SensorFault",
    "SensorTimeout",
    "CalibrationError",
    "OutputDirError",
    "RenderingUnavailable",
]


class ForcerError(Exception):
    """Base class of every error Forcer raises on purpose."""


class ConfigError(ForcerError, ValueError):
    """A configuration or parameter file is missing, malformed or out of range.

    The message names the file, the key path and what is allowed.
    """


class SetError(ConfigError):
    """A ``--set key.path=value`` item refused: ``item`` the item, ``reason`` what is wrong
    with it and what is allowed; the message is "--set ITEM: REASON"."""

    def __init__(self, item: str, reason: str) -> None:
        super().__init__(f"--set {item}: {reason}")
        self.item, self.reason = item, reason


class ModelInputError(ForcerError, ValueError):
    """A model function was called with an argument of the wrong shape or a non-finite value."""


class ReachError(ForcerError, ValueError):
    """A requested tool position lies outside the arm's reach."""


class SingularityError(ForcerError, ValueError):
    """A Jacobian inverse was asked for too close to a kinematic singularity."""


class SafetyStop(ForcerError):
    """A safety condition stopped the arm (over-force, joint range, timeout, non-finite value)."""


class Interrupted(SafetyStop):
    """The run was stopped from outside (Ctrl-C, SIGTERM): the arm stopped at a cycle
    boundary and the history was saved. ``signal`` is the signal number, if any."""

    def __init__(self, reason: str, signal: int | None = None) -> None:
        super().__init__(reason)
        self.signal = signal


class ChannelError(ForcerError, KeyError):
    """A history channel that does not exist was asked for (the message lists those that do)."""


class SensorFault(ForcerError):
    """The force sensor delivered something unusable (malformed packet, non-finite value)."""


class SensorTimeout(SensorFault):
    """The force sensor had no new sample when it was read (GFORCE's timeout error)."""


class CalibrationError(ForcerError, ValueError):
    """A calibration cannot be trusted: too few or degenerate poses, or a poor fit."""


class OutputDirError(ForcerError):
    """An output folder (``--out``) cannot be used: a file is in the way, it is not writable,
    or it holds results that may not be replaced.

    The message names the folder, what is wrong and what to do.
    """


class RenderingUnavailable(ForcerError):
    """No offscreen OpenGL on this machine (MuJoCo's renderer did not start). A figure that
    needs it is left out with this message as its note; nothing else depends on it."""

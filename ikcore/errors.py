"""One exception family for everything `ikcore` rejects.

Every error raised for bad user input derives from :class:`IkError`, so a host (the viewer, the
CLI, a student's script) can catch one type, show the message and keep running. Messages name the
offending place (body, joint, site, argument, file location) and say what would be valid.
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = [
    "FileFormatError",
    "IkError",
    "InputError",
    "MissingExtraError",
    "ModelError",
    "SaveError",
    "ShapeError",
    "SolverError",
    "UnknownNameError",
    "unknown_name",
]


class IkError(Exception):
    """Base class of every error `ikcore` raises on purpose."""


class ModelError(IkError, ValueError):
    """A kinematic model cannot be built as described (cycle, bad axis, bad limits, ...)."""


class UnknownNameError(IkError, LookupError):
    """A body, joint, site, solver or other name was not found. The message lists valid names."""

    def __str__(self) -> str:  # LookupError would otherwise repr-quote the message
        return str(self.args[0]) if self.args else ""


class InputError(IkError, ValueError):
    """A value passed to a function is not acceptable (NaN target, negative tolerance, ...)."""


class ShapeError(InputError):
    """An array has the wrong shape for the model (e.g. q with the wrong number of entries)."""


class SolverError(IkError, RuntimeError):
    """A solver was misconfigured or a user-supplied solver misbehaved."""


class FileFormatError(IkError, ValueError):
    """A scene, URDF, DH or session file is malformed. ``location`` names file and place."""

    def __init__(self, message: str, location: str = "") -> None:
        self.location = location
        super().__init__(f"{location}: {message}" if location else message)


class MissingExtraError(IkError, LookupError):
    """An optional part of ikplay is not installed (e.g. the robot gallery). The message names
    what is missing and the one command that installs it."""

    def __str__(self) -> str:  # LookupError would otherwise repr-quote the message
        return str(self.args[0]) if self.args else ""


class SaveError(IkError, OSError):
    """A file cannot be written (missing folder, no permission, disk full). The message names the
    file or folder and the fix; the previous file, if any, is untouched."""


def unknown_name(kind: str, name: object, valid: Iterable[str]) -> UnknownNameError:
    """Build an :class:`UnknownNameError` whose message lists the valid choices."""
    names = list(valid)
    shown = ", ".join(repr(n) for n in names[:30])
    if len(names) > 30:
        shown += f", ... ({len(names)} in all)"
    return UnknownNameError(f"unknown {kind} {name!r}; valid {kind} names: {shown or '(none)'}")

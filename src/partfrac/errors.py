"""The base of every error partfrac raises on purpose.

Each partfrac error subclasses :class:`PartfracError` and keeps its built-in base, so that
``except PartfracError`` catches partfrac's own errors and ``except ValueError`` still catches
bad input (e.g. ``ConfigError(PartfracError, ValueError)``,
``PackingError(PartfracError, RuntimeError)``). This module imports nothing of partfrac.
"""

from __future__ import annotations

__all__ = ["OutputPathError", "OutputWriteError", "PartfracError", "InputFileError"]


class PartfracError(Exception):
    """Base class of the errors partfrac raises on purpose."""


class OutputPathError(PartfracError, ValueError):
    """A path partfrac was asked to write or delete that it must not touch: outside the
    output directory once links are resolved, or an existing entry that is not a regular
    file (a device, a FIFO, a socket, a symbolic link) or a folder."""


class InputFileError(PartfracError, ValueError):
    """An input file partfrac refuses to read: not a regular file, or larger than the bound
    for its kind."""


class OutputWriteError(PartfracError, OSError):
    """An output file that could not be written (disk full, no permission, an I/O error).

    ``filename`` is the file partfrac was writing (the target, not its temporary name),
    ``errno`` and ``strerror`` those of the operating system's error.
    """

    def __str__(self) -> str:
        return f"could not write {self.filename}: {self.strerror}"

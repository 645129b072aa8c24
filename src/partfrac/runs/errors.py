"""Bad input found while a configuration is turned into a run, named as the user wrote it.

A configuration from the command line names its keys by their flags (``--g-f``); one from a
run file by its file and dotted key (``case.toml: material.G_f``). :class:`InputError` is
reported by ``partfrac`` as one line ``partfrac: error: ...`` and exit code 2.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, TypeVar

from partfrac.config import flag_of
from partfrac.errors import PartfracError

if TYPE_CHECKING:
    from partfrac.config import RunConfig

__all__ = ["InputError", "driver_checked", "input_error"]

T = TypeVar("T")


class InputError(PartfracError, ValueError):
    """Bad command-line or run-file input, reported as one line and exit code 2."""


def input_error(cfg: RunConfig, key: str, text: str) -> InputError:
    """Bad input about ``key``, named by its flag (command line) or its dotted key and file
    (run file)."""
    if cfg.source is None:
        return InputError(f"{flag_of(key)}: {text}")
    return InputError(f"{cfg.source}: {key}: {text}")


def driver_checked(cfg: RunConfig, check: Callable[[], T]) -> T:
    """``check()``, a driver that cannot run the configuration reported as bad input naming
    ``--driver`` (command line) or ``control.driver`` and the file (run file)."""
    from partfrac.solvers.driver_check import DriverChoiceError

    try:
        return check()
    except DriverChoiceError as exc:
        text = str(exc).removeprefix("driver: ")
        raise input_error(cfg, "control.driver", text) from None

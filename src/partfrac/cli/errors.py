"""How ``partfrac`` reports a failure: one line on stderr and an exit code.

Bad input (a flag, a run file, an output directory that cannot be used) is
``partfrac: error: ...`` and exit code 2, naming the flag for a command line (``--g-f``) and
the file and dotted key for a run file; an output file that could not be written is exit
code 3, naming the file and the system's error.
"""

from __future__ import annotations

import sys

from partfrac.config import ConfigError, flag_of
from partfrac.config.schema import flagged
from partfrac.errors import PartfracError
from partfrac.runs.errors import InputError

__all__ = ["InputError", "report_error", "write_failed"]


def report_error(exc: BaseException) -> int:
    """Report bad input as one line on stderr; exit code 2."""
    if isinstance(exc, ConfigError) and exc.source is None and exc.key:
        message = f"{flag_of(exc.key)}: {exc.describe(with_source=False).partition(': ')[2]}"
    else:
        message = str(exc)
    message = " ".join(message.split()) or type(exc).__name__
    if isinstance(exc, OSError) and exc.filename is not None and exc.strerror:
        message = f"{exc.filename}: {exc.strerror}"
    print(f"partfrac: error: {flagged(message)}", file=sys.stderr)
    return 2


def write_failed(exc: OSError) -> int:
    """Report an output that could not be written as one line on stderr; exit code 3."""
    if isinstance(exc, PartfracError) or exc.filename is None:
        message = " ".join(str(exc).split())
    else:
        message = f"could not write {exc.filename}: {exc.strerror or exc}"
    print(f"partfrac: error: {message}", file=sys.stderr)
    return 3

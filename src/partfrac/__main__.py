"""``python -m partfrac`` and the ``partfrac`` console script (see :mod:`partfrac.cli`)."""

from __future__ import annotations

import os
import signal
import sys

_returned = False  # main() has returned: the command's files are written


def _late(signum: int, frame: object) -> None:
    """A signal outside :func:`partfrac.cli.main` (which installs its own handlers for the
    command): before it (while partfrac is imported) or after it has returned (its files
    are written; interpreter shutdown): one line, and exit with ``128 + signum`` at once, no
    traceback."""
    name = signal.Signals(signum).name
    if _returned:
        line = f"partfrac: {name}: after the command had returned\n"
    else:
        line = f"partfrac: {name}: before the first step: nothing was started\n"
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError, RuntimeError):
            pass
    try:
        os.write(2, line.encode())
    except OSError:
        pass
    os._exit(128 + signum)


def console() -> int:
    """The ``partfrac`` command as a process: :func:`partfrac.cli.main` with SIGINT and
    SIGTERM handled before and after it too."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _late)
    from partfrac.cli import main

    global _returned
    try:
        return main()
    finally:
        _returned = True


if __name__ == "__main__":
    raise SystemExit(console())

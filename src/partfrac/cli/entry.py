"""The entry point of the ``partfrac`` command: parse, prepare, run, report.

:func:`main` parses the command line (:func:`partfrac.cli.parser.build_parser`), prepares
the command's job (:func:`prepare`: every input checked, the specimen built) and runs it,
turning failures into one line on stderr and an exit code (:mod:`partfrac.cli.errors`).
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import warnings
from collections.abc import Iterator, Sequence
from typing import Any

from partfrac.cli.errors import report_error, write_failed
from partfrac.cli.parser import build_parser
from partfrac.config import ConfigDeprecationWarning
from partfrac.errors import PartfracError
from partfrac.runs.recording import Job

__all__ = ["deprecations_shown", "main", "prepare"]


def prepare(args: argparse.Namespace) -> Job:
    """The job of the parsed command line ``args`` (its input checked)."""
    from partfrac.cli import ensemble_command, file_commands, run_commands, study_commands

    commands = {
        "generate": run_commands.generate,
        "tension": run_commands.tension,
        "bend": run_commands.bend,
        "elastic": run_commands.elastic,
        "size-effect": study_commands.size_effect,
        "ensemble": ensemble_command.prepare,
        "paper": study_commands.paper,
        "run": file_commands.run,
    }
    return commands[args.command](args)


@contextlib.contextmanager
def deprecations_shown() -> Iterator[None]:
    """Within: each :class:`~partfrac.config.ConfigDeprecationWarning` (a flag or a key of a
    former name) is shown once as one line on stderr, ``partfrac: --Gf is deprecated, use
    --g-f``, whatever the warning filters (Python hides a ``DeprecationWarning`` by
    default); other warnings as usual."""
    shown = warnings.showwarning

    def show(message: Any, category: type[Warning], *args: Any, **kwargs: Any) -> None:
        if issubclass(category, ConfigDeprecationWarning):
            print(f"partfrac: {message}", file=sys.stderr)
        else:
            shown(message, category, *args, **kwargs)

    with warnings.catch_warnings():
        warnings.simplefilter("default", ConfigDeprecationWarning)
        warnings.showwarning = show
        yield


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``partfrac`` command with ``argv`` (default ``sys.argv[1:]``).

    Returns the exit code: 0 for a completed run, 1 for a run that stopped before its stop
    rule (its files are written), 2 for bad input or an output directory that cannot be used
    (reported as one line ``partfrac: error: ...`` on stderr), 3 if an output file could not
    be written (one line naming the file and the system's error), 128 + the signal number if
    stopped by a signal (130 for SIGINT, 143 for SIGTERM; a tension run stops at the end of a
    step and leaves a checkpoint, see :mod:`partfrac.runs.signals`). Input is checked, and the
    specimen built, before the run starts; an exception raised during the run itself is a
    bug and propagates with its traceback. The handlers of SIGINT and SIGTERM are installed
    for the call and restored afterwards.
    """
    from partfrac.runs.signals import SignalGuard, signum_of

    started = False
    with SignalGuard():
        try:
            try:
                with deprecations_shown():
                    args = build_parser().parse_args(list(sys.argv[1:] if argv is None else argv))
                    job = prepare(args)
            except SystemExit as exc:  # --help, --version
                return exc.code if isinstance(exc.code, int) else 0
            except (ValueError, RuntimeError, OSError) as exc:  # PackingError is a RuntimeError
                return report_error(exc)
            try:
                started = True
                return int(job())
            except OSError as exc:  # writing the output files: disk full, no permission
                return write_failed(exc)
            except PartfracError as exc:  # e.g. a run directory locked by another run
                return report_error(exc)
        except KeyboardInterrupt as exc:  # SIGINT, SIGTERM (runs.signals.Interrupted)
            import signal

            name = signal.Signals(signum_of(exc)).name
            what = "stopped" if started else "before the first step: nothing was started"
            print(f"partfrac: {name}: {what}", file=sys.stderr)
            return 128 + signum_of(exc)

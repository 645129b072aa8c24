"""The pure command-line switches of ``partfrac``: arguments that set no configuration key.

Every other flag is a key's (:attr:`partfrac.config.Key.flag`): ``--g-f`` sets
``material.G_f``. The switches here say how to run (``--quiet``, ``--workers``), what to do
instead of a run (``--resume``, ``--dump-config``, ``--version``) or name a file that is no
run setting (the run file of ``partfrac run``, the CSV file of ``partfrac generate --out``).
Each is declared once, with its help text (a command may show another, ``helps``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

from partfrac.validation import ascii_int_argument
from partfrac.version import __version__

__all__ = ["SWITCHES", "Switch"]


@dataclass(frozen=True)
class Switch:
    """A command-line argument that sets no configuration key.

    Attributes
    ----------
    names
        Its option strings (``("--quiet",)``), or the name of a positional argument.
    help
        Its help text; ``helps`` by command name where a command shows another.
    kwargs
        The other keyword arguments of :meth:`argparse.ArgumentParser.add_argument`.
    """

    names: tuple[str, ...]
    help: str
    kwargs: Mapping[str, Any] = field(default_factory=dict)
    helps: Mapping[str, str] = field(default_factory=dict)

    def kwargs_of(self, command: str) -> dict[str, Any]:
        """The keyword arguments of ``add_argument`` for ``command``."""
        return {**self.kwargs, "help": self.helps.get(command, self.help)}


_QUIET_RUN = "no progress display and no summary after the run"
_QUIET_STUDY = "print nothing on success"

#: Every pure command-line switch, by name.
SWITCHES: Mapping[str, Switch] = MappingProxyType(
    {
        "version": Switch(
            ("--version",),
            "show program's version number and exit",
            {"action": "version", "version": f"partfrac {__version__}"},
        ),
        "quiet": Switch(
            ("--quiet",),
            _QUIET_RUN,
            {"action": "store_true"},
            helps={
                "generate": _QUIET_STUDY,
                "elastic": _QUIET_STUDY,
                "size-effect": _QUIET_STUDY,
                "paper": _QUIET_STUDY,
                "ensemble": "print nothing but errors",
            },
        ),
        "csv_out": Switch(
            ("--out",),
            "CSV file to write, header x,y,r, mm (replaced if it exists)",
            {"required": True},
        ),
        "run_file": Switch(
            ("case",), "the TOML run file", {"nargs": "?", "type": Path, "default": None}
        ),
        "resume": Switch(
            ("--resume",),
            "go on with the stopped run in DIR (its config.toml and checkpoint.npz)",
            {"type": Path, "default": None, "metavar": "DIR"},
        ),
        "dump_config": Switch(
            ("--dump-config",),
            "print the resolved configuration (every key, with its default) as TOML and exit",
            {"action": "store_true"},
        ),
        "workers": Switch(
            ("--workers",),
            "processes of the local pool (default: the number of CPUs); 1 runs in this process",
            {"type": ascii_int_argument, "default": None, "metavar": "N"},
        ),
        "scheduler": Switch(
            ("--scheduler",),
            "run on an existing Dask distributed cluster, e.g. tcp://HOST:8786 (the output "
            "folder must be visible to every worker at the same path)",
            {"default": None, "metavar": "ADDRESS"},
        ),
        "retries": Switch(
            ("--retries",),
            "reruns of a realisation whose worker died or that raised (default 1)",
            {"type": ascii_int_argument, "default": 1, "metavar": "N"},
        ),
        "case_file": Switch(
            ("case",), "ensemble case, a TOML file", {"type": Path, "metavar": "CASE"}
        ),
        "ensemble_out": Switch(
            ("--out",),
            "output folder (a rerun skips completed runs)",
            {"required": True, "type": Path},
        ),
    }
)

"""The schema of a run file: its sections, the keys each command uses, and the flags.

:data:`SCHEMA` maps each section to its keys (:class:`~partfrac.config.keys.Key`, declared in
:mod:`~partfrac.config.sections_specimen`, :mod:`~partfrac.config.sections_model` and
:mod:`~partfrac.config.sections_study`); :data:`COMMANDS` names the sections (and keys) each
command uses. The same table drives the checks, the defaults, the dump, the README table and
the command-line flags (:func:`flag_of`, :data:`FLAG_OF`).
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

from partfrac.config.ensemble_case import CASE_SCHEMA
from partfrac.config.keys import Key
from partfrac.config.sections_model import CONTROL, LOADING, MATERIAL
from partfrac.config.sections_specimen import BEAM, COMMAND_NAMES, RUN, SPECIMEN
from partfrac.config.sections_study import OUTPUT, PAPER, SIZE_EFFECT

__all__ = [
    "COMMANDS",
    "COMMAND_NAMES",
    "FLAG_OF",
    "MAX_BYTES",
    "SCHEMA",
    "flag_of",
    "flagged",
    "key_of",
    "used_keys",
]

#: Largest run file read, bytes (1 MiB): a run file is a few hundred bytes of settings; the
#: bound refuses ``/dev/zero``-like or runaway inputs before they are read into memory.
MAX_BYTES = 1024 * 1024

#: Every section and key of a run file.
SCHEMA: Mapping[str, Mapping[str, Key]] = MappingProxyType(
    {
        "run": RUN,
        "beam": BEAM,
        "specimen": SPECIMEN,
        "material": MATERIAL,
        "loading": LOADING,
        "control": CONTROL,
        "output": OUTPUT,
        "size_effect": SIZE_EFFECT,
        "paper": PAPER,
    }
)

_ALL = None  # every key of the section
_OUT_DIR = frozenset({"dir"})

#: The sections (and keys, None for all) each command uses.
COMMANDS: Mapping[str, Mapping[str, frozenset[str] | None]] = MappingProxyType(
    {
        "tension": {
            "run": _ALL,
            "specimen": _ALL,
            "material": _ALL,
            "loading": _ALL,
            "control": _ALL,
            "output": _ALL,
        },
        "elastic": {
            "run": _ALL,
            "specimen": _ALL,
            "material": _ALL,
            "loading": _ALL,
            "control": frozenset({"max_displacement"}),
            "output": _OUT_DIR,
        },
        "size-effect": {
            "run": _ALL,
            "size_effect": _ALL,
            "material": _ALL,
            "loading": _ALL,
            "control": _ALL,
            "output": _OUT_DIR,
        },
        "paper": {"run": _ALL, "paper": _ALL, "output": _OUT_DIR},
        "bend": {
            "run": _ALL,
            "specimen": frozenset({"seed", "particles"}),
            "beam": _ALL,
            "material": _ALL,
            "control": _ALL,
            "output": frozenset({"dir", "history", "vtk", "vtk_steps", "figure_format"}),
        },
        "generate": {
            "run": _ALL,
            "specimen": frozenset(
                {"name", "seed", "dim", "depth", "length", "diameters", "fractions", "counts"}
            ),
            "output": _OUT_DIR,
        },
    }
)
assert set(COMMANDS) == set(COMMAND_NAMES)


def key_of(dotted: str) -> Key:
    """The key of a dotted name: a run file's (``material.G_f``) or an ensemble case's
    (``ensemble.seeds``, ``ensemble.control.tol``).

    Raises
    ------
    KeyError
        No such key.
    """
    section, _, name = dotted.rpartition(".")
    tables = CASE_SCHEMA if section.startswith("ensemble") else SCHEMA
    return tables[section][name]


def used_keys(command: str, section: str) -> list[str]:
    """The keys of ``section`` that ``command`` uses, in the schema's order."""
    keys = COMMANDS[command][section]
    return [k for k in SCHEMA[section] if keys is None or k in keys]


#: Names that messages of the lower layers put first (``grip_width: expected ...``,
#: ``depth/length: ...``) and that are no key of a run file, with the flags that set them.
_MESSAGE_NAMES = {
    "specimen": "--specimen",
    "out_dir": "--out",
    "out": "--out",
    "depth/length": "--depth/--length",
    "lengths": "--length/--depth",
    "workers": "--workers",
    "scheduler": "--scheduler",
    "retries": "--retries",
}


def _flags_by_name() -> dict[str, str]:
    names: dict[str, str] = {}
    for section in SCHEMA.values():
        for name, spec in section.items():
            if spec.flag is None or spec.flag.invert:  # --no-vtk does not name output.vtk
                continue
            assert names.get(name, spec.flag.name) == spec.flag.name, name
            names[name] = spec.flag.name
    return {**names, **_MESSAGE_NAMES}


#: Key names (the last part of a dotted key) and the message names above, with the flag
#: that sets them: ``G_f`` -> ``--g-f``; a name means the same flag in every section.
FLAG_OF: Mapping[str, str] = MappingProxyType(_flags_by_name())


def flag_of(key: str) -> str:
    """The flag of a run-file key or a message name (``material.G_f`` -> ``--g-f``); the key
    itself if no flag sets it."""
    if key in FLAG_OF:
        return FLAG_OF[key]
    return FLAG_OF.get(key.rpartition(".")[2], key)


def flagged(message: str) -> str:
    """``message`` with a leading key name (``G_f: ...``) replaced by its flag."""
    head, sep, rest = message.partition(":")
    if sep and head in FLAG_OF:
        return f"{FLAG_OF[head]}:{rest}"
    return message

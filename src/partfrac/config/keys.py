"""A key of a configuration section and the command-line flag that sets it.

Every key of a run file (:data:`partfrac.config.SCHEMA`) is declared once, by :func:`key`:
its parser (:mod:`partfrac.config.values`), its default, its meaning and unit, and either its
:class:`Flag` (``--g-f`` sets ``material.G_f``) or ``file_only=True`` (set in a run file only,
such as ``output.history``). The ``partfrac`` parser (:mod:`partfrac.cli.parser`) generates
each command's arguments from these flags, so that a flag and its key cannot disagree; a
flag's help text, default or choices may differ between commands (:class:`FlagVariant`),
never its name or its key.

A flag is named after its key: the key's last part in lower case, underscores as hyphens
(``G_f``: ``--g-f``, ``checkpoint_every``: ``--checkpoint-every``), but for ``--out``
(``output.dir``), ``--specimen`` (``specimen.name``) and ``--no-vtk`` (``output.vtk``,
inverted). A flag's former names (``aliases``: ``--Gf``) are still accepted for one release,
each with a :class:`~partfrac.config.values.ConfigDeprecationWarning` naming the new one.

The functions ending in ``_text`` read a flag's text (ASCII digits only: ``float`` would also
take ``'١٢'`` and ``'1_0'``); the range of the value is checked with the run configuration.
"""

from __future__ import annotations

import argparse
import builtins
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from partfrac.validation import SEED_EXPECTED, ascii_natural, is_seed

__all__ = [
    "UNSET",
    "Flag",
    "FlagUse",
    "FlagVariant",
    "Key",
    "count_text",
    "key",
    "positive_text",
    "real_text",
    "seed_text",
]


class _Unset:
    """The marker of a variant that keeps the key's default."""

    def __repr__(self) -> str:
        return "UNSET"


#: A :class:`FlagVariant` field left as the flag's own.
UNSET: Any = _Unset()


# ---------------------------------------------------------------------------- flag text
def seed_text(text: str) -> int:
    """A packing seed: ASCII digits, an integer in [0, 2**64)."""
    try:
        value = ascii_natural(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected {SEED_EXPECTED} in ASCII digits, got {text!r}"
        ) from None
    if not is_seed(value):
        raise argparse.ArgumentTypeError(f"expected {SEED_EXPECTED}, got {text!r}")
    return value


def count_text(text: str) -> int:
    """A positive integer in ASCII digits."""
    try:
        value = ascii_natural(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a positive integer in ASCII digits, got {text!r}"
        ) from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def real_text(text: str) -> float:
    """A number written in ASCII (``float`` would also take ``'١٢'`` and ``'1_0'``); its range
    is checked with the run configuration."""
    if not text.isascii() or "_" in text:
        raise argparse.ArgumentTypeError(f"expected a number in ASCII digits, got {text!r}")
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


def positive_text(text: str) -> float:
    """A positive finite number."""
    try:
        value = real_text(text)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


# ---------------------------------------------------------------------------- flags
@dataclass(frozen=True)
class FlagVariant:
    """How one command shows a flag, where it differs from the flag's own declaration.

    ``help`` (the text after the flag in ``--help``), ``default`` (the value argparse gives
    when the flag is absent) and ``choices``; :data:`UNSET` keeps the flag's own.
    """

    help: str = UNSET
    default: Any = UNSET
    choices: tuple[Any, ...] | None = UNSET


@dataclass(frozen=True)
class FlagUse:
    """A flag as one command declares it: the keyword arguments of ``add_argument``, and
    its former names."""

    name: str
    kwargs: Mapping[str, Any]
    aliases: tuple[str, ...] = ()


@dataclass(frozen=True)
class Flag:
    """The command-line flag of a key.

    Attributes
    ----------
    name
        The flag as typed (``--g-f``): the key's last part in lower case, underscores as
        hyphens (see the module doc).
    help
        Its help text (commands may show another, see ``variants``).
    type
        Reads the flag's text (``real_text``, ``seed_text``, ...; None: the text itself).
    choices, metavar, nargs, action
        As :meth:`argparse.ArgumentParser.add_argument`.
    invert
        The key is the negation of the flag (``--no-vtk`` sets ``output.vtk = false``).
    as_value
        Turns the parsed flag into the key's value (``str`` of a path, ``list`` of a pair);
        None is always passed on as unset.
    default
        The value argparse gives when the flag is absent (:data:`UNSET`: the key's default;
        None leaves the key's default to the configuration).
    variants
        By command name: the help, default or choices shown by that command.
    aliases
        Former names of the flag (``--Gf``), still accepted with a deprecation warning and
        hidden from the help; only for a flag that stores a value (no ``action``).
    """

    name: str
    help: str
    type: Callable[[str], Any] | None = None
    choices: tuple[Any, ...] | None = None
    metavar: str | tuple[str, ...] | None = None
    nargs: int | str | None = None
    action: str | builtins.type[argparse.Action] | None = None
    invert: bool = False
    as_value: Callable[[Any], Any] | None = None
    default: Any = UNSET
    variants: Mapping[str, FlagVariant] = field(default_factory=dict)
    aliases: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.aliases and self.action is not None:
            raise ValueError(f"{self.name}: only a flag that stores a value takes aliases")

    @property
    def dest(self) -> str:
        """The attribute of the parsed arguments that holds the flag (``--grip-width``:
        ``grip_width``; its aliases fill the same)."""
        return self.name.lstrip("-").replace("-", "_")

    def use(self, command: str, default: Any) -> FlagUse:
        """The flag as ``command`` declares it, ``default`` being the key's default."""
        variant = self.variants.get(command, FlagVariant())
        kwargs: dict[str, Any] = {}
        if self.type is not None:
            kwargs["type"] = self.type
        if self.nargs is not None:
            kwargs["nargs"] = self.nargs
        choices = self.choices if variant.choices is UNSET else variant.choices
        if choices is not None:
            kwargs["choices"] = list(choices)
        if self.action is not None:
            kwargs["action"] = self.action
        if self.action != "store_true":
            own = default if self.default is UNSET else self.default
            kwargs["default"] = own if variant.default is UNSET else variant.default
        if self.metavar is not None:
            kwargs["metavar"] = self.metavar
        kwargs["help"] = self.help if variant.help is UNSET else variant.help
        return FlagUse(self.name, MappingProxyType(kwargs), self.aliases)

    def value(self, parsed: Any) -> Any:
        """The key's value given the flag's parsed value (None: unset)."""
        if self.invert:
            return not parsed
        if parsed is None or self.as_value is None:
            return parsed
        return self.as_value(parsed)


# ---------------------------------------------------------------------------- keys
@dataclass(frozen=True)
class Key:
    """One key of a section: how to parse it, its default, its unit and meaning, and the
    flag that sets it (or ``file_only``: a run file's key only)."""

    parse: Callable[[Any], Any]
    default: Any
    doc: str
    optional: bool = False  # may be unset (None); written as a comment by the dump
    unset: str = ""  # what an unset optional key means
    flag: Flag | None = None
    file_only: bool = False


def key(
    parse: Callable[[Any], Any],
    default: Any,
    doc: str,
    *,
    unset: str | None = None,
    flag: Flag | None = None,
    file_only: bool = False,
) -> Key:
    """A :class:`Key`; ``unset`` (what leaving it unset means) makes it optional."""
    return Key(
        parse,
        default,
        doc,
        optional=unset is not None,
        unset=unset or "",
        flag=flag,
        file_only=file_only,
    )

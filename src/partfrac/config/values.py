"""The values of a configuration: the error naming a key, and the parsers of single values.

A parser takes a value as read from TOML (or given in a mapping) and returns it checked and
normalised, or raises :class:`BadValue` carrying what was expected; the loader
(:mod:`partfrac.config.loading`) turns that into a :class:`ConfigError` naming the key by its
dotted path, what was expected and what was received (``material.G_f: expected a positive
finite number in N/mm, got -1``); an ensemble case's (:mod:`partfrac.config.ensemble_case`)
into an :class:`EnsembleCaseError` of the same form (``ensemble.d_a: expected a positive
number in mm, got -1``).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping
from typing import Any

from partfrac.errors import PartfracError
from partfrac.paper import PAPER_SPECIMENS, PROPERTY_SETS
from partfrac.validation import MAGNITUDE_TEXT, SEED_EXPECTED, carried, is_seed

__all__ = [
    "BEAM_PROPERTY_SETS",
    "POS_MM",
    "BadValue",
    "ConfigDeprecationWarning",
    "ConfigError",
    "EnsembleCaseError",
    "Said",
    "boolean",
    "choice",
    "choice_int",
    "integer",
    "is_number",
    "listed",
    "nonblank_text",
    "nonneg_mm",
    "number",
    "paper_name",
    "paper_names",
    "positive",
    "positive_mm",
    "props_set",
    "ratio",
    "seed_value",
    "size_value",
    "warn_renamed",
]


class ConfigError(PartfracError, ValueError):
    """A run configuration that cannot be used.

    Attributes
    ----------
    key
        Dotted path of the offending key (``material.G_f``), or None for the whole file.
    expected, received
        What the key should hold and what it held (``received`` is the value's ``repr``).
    source
        The file (or ``<string>``) the configuration came from, or None.
    """

    def __init__(
        self,
        key: str | None,
        expected: str,
        received: str | None = None,
        source: str | None = None,
        hint: str = "",
    ) -> None:
        self.key = key
        self.expected = expected
        self.received = received
        self.source = source
        self.hint = hint
        super().__init__(self.describe(with_source=True))

    def describe(self, *, with_source: bool = True) -> str:
        """The message: ``source: key: expected ..., got ...`` (parts that are known)."""
        text = self.expected
        if self.received is not None:
            text = f"expected {self.expected}, got {self.received}"
        if self.hint:
            text += f"; {self.hint}"
        if self.key:
            text = f"{self.key}: {text}"
        if with_source and self.source:
            text = f"{self.source}: {text}"
        return text


class Said(str):
    """A description of what was received, shown as is (other values are shown by repr)."""


class EnsembleCaseError(PartfracError, ValueError):
    """An ensemble case (or an argument of :func:`partfrac.studies.ensemble.run_ensemble`) that
    cannot be used.

    Attributes
    ----------
    key
        The offending key (``ensemble.sizes``, ``seeds``, ``workers``, ...).
    expected, received
        What the key should hold, and the ``repr`` of what it held.
    source
        The case file, or None.
    """

    def __init__(
        self, key: str, expected: str, received: Any, source: str | None = None, note: str = ""
    ) -> None:
        self.key = key
        self.expected = expected
        if isinstance(received, Said):
            self.received = str(received)
        else:  # a value of a case file: a short excerpt at most
            text = repr(received)
            self.received = text if len(text) <= 80 else text[:77] + "..."
        self.source = source
        where = f"{source}: " if source else ""
        tail = f" ({note})" if note else ""
        super().__init__(f"{where}{key}: expected {expected}, got {self.received}{tail}")


class BadValue(Exception):
    """Raised by a key's parser: the value does not fit; carries what was expected (the
    loader turns it into a :class:`ConfigError` naming the key and the value received).

    ``hint`` says more (``repeated: 2``); ``part`` is the part of the value at fault (the
    range ``'3-1'`` of the seeds ``'0-9,3-1'``), shown instead of the whole value.
    """

    def __init__(self, expected: str, hint: str = "", part: Any = None) -> None:
        super().__init__(expected)
        self.expected = expected
        self.hint = hint
        self.part = part


class ConfigDeprecationWarning(DeprecationWarning):
    """A flag or a key written with its former name: still accepted, and this warning names
    the new one (``--Gf is deprecated, use --g-f``). The ``partfrac`` command shows it as one
    line on stderr."""


def warn_renamed(old: str, new: str, *, where: str | None = None, stacklevel: int = 3) -> None:
    """Warn (:class:`ConfigDeprecationWarning`) that ``old`` is now called ``new``; ``where``
    (a file) is named first."""
    head = f"{where}: " if where else ""
    warnings.warn(
        f"{head}{old} is deprecated, use {new}", ConfigDeprecationWarning, stacklevel=stacklevel
    )


def is_number(value: Any) -> bool:
    """Whether ``value`` is an int or a float (not a bool)."""
    return isinstance(value, int | float) and not isinstance(value, bool)


def number(expected: str, ok: Callable[[float], bool]) -> Callable[[Any], float]:
    """A parser of a finite number for which ``ok`` holds, of the magnitudes the model
    carries (:func:`partfrac.validation.carried`); ``expected`` says what it takes."""

    def parse(value: Any) -> float:
        if not is_number(value):
            raise BadValue(expected)
        try:
            x = float(value)
        except OverflowError:  # an integer beyond the float range
            raise BadValue(expected) from None
        if not (math.isfinite(x) and ok(x)):
            raise BadValue(expected)
        if not carried(x):  # e.g. a subnormal 1e-320, or 1e308 whose products overflow
            raise BadValue(f"{expected}, of {MAGNITUDE_TEXT}")
        return x

    return parse


def integer(expected: str, ok: Callable[[int], bool]) -> Callable[[Any], int]:
    """A parser of an integer (not a bool) for which ``ok`` holds."""

    def parse(value: Any) -> int:
        if not (isinstance(value, int) and not isinstance(value, bool) and ok(value)):
            raise BadValue(expected)
        return int(value)

    return parse


def boolean(value: Any) -> bool:
    """``true`` or ``false``."""
    if not isinstance(value, bool):
        raise BadValue("true or false")
    return value


def choice(options: tuple[str, ...]) -> Callable[[Any], str]:
    """A parser of one of ``options`` (case-insensitive), returned as spelled there."""
    expected = "one of " + ", ".join(repr(o) for o in options)

    def parse(value: Any) -> str:
        if not isinstance(value, str):
            raise BadValue(expected)
        key = value.strip().lower()
        for option in options:
            if option.lower() == key:
                return option
        raise BadValue(expected)

    return parse


def choice_int(options: tuple[int, ...]) -> Callable[[Any], int]:
    """A parser of one of the integers ``options``."""
    expected = "one of " + ", ".join(map(str, options))

    def parse(value: Any) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or value not in options:
            raise BadValue(expected)
        return int(value)

    return parse


def nonblank_text(expected: str) -> Callable[[Any], str]:
    """A parser of a non-blank string without NUL (a file or folder name)."""

    def parse(value: Any) -> str:
        if not (isinstance(value, str) and value.strip() and "\x00" not in value):
            raise BadValue(expected)
        return value

    return parse


def listed(item: Callable[[Any], Any], expected: str) -> Callable[[Any], tuple[Any, ...]]:
    """A parser of a non-empty list of ``item`` values, returned as a tuple."""

    def parse(value: Any) -> tuple[Any, ...]:
        if not isinstance(value, list | tuple) or not value:
            raise BadValue(expected)
        try:
            return tuple(item(v) for v in value)
        except BadValue:
            raise BadValue(expected) from None

    return parse


def paper_names() -> tuple[str, ...]:
    """The paper's specimen names, 1A-1D, 2A-2B, 3A."""
    return PAPER_SPECIMENS


def paper_name(value: Any) -> str:
    """A paper specimen name (case-insensitive), returned in upper case."""
    names = paper_names()
    expected = f"one of {', '.join(names)} (case-insensitive)"
    if not isinstance(value, str) or value.strip().upper() not in names:
        raise BadValue(expected)
    return value.strip().upper()


POS_MM = "a positive finite number in mm"
positive_mm = number(POS_MM, lambda x: x > 0)
seed_value = integer(SEED_EXPECTED, is_seed)


#: The paper's matrix property sets of the notched beams: (G_f N/mm, f_t MPa), those of
#: :mod:`partfrac.paper`.
BEAM_PROPERTY_SETS: Mapping[int, tuple[float, float]] = PROPERTY_SETS
props_set = integer("1, 2 or 3 (the paper's property sets)", lambda n: n in BEAM_PROPERTY_SETS)
nonneg_mm = number("a finite number >= 0 in mm", lambda x: x >= 0)
ratio = number("a number in the open interval (0, 1)", lambda x: 0 < x < 1)
positive = number("a positive finite number (dimensionless)", lambda x: x > 0)


def size_value(value: Any) -> str | float:
    """A size of a size-effect study: a paper specimen name (tension) or a depth in mm
    (bend)."""
    if is_number(value):
        return positive_mm(value)
    return paper_name(value)

"""The range of a single input value that partfrac accepts: seeds, counts and numbers.

One rule per kind of value, shared by the command line, the run files, the ensemble cases
and the Python API, so that every entry point refuses the same values:

- a *seed* is an integer in ``[0, 2**64)`` (:data:`SEED_BOUND`): what a packing seed, a
  root seed or a bootstrap seed can be written as in every output (``history.h5`` stores
  it as an unsigned 64-bit integer); written on the command line or in a seed list it is
  ASCII digits only (:func:`ascii_natural`): no sign, no underscores, no other script's
  digits;
- a *physical number* (a length in mm, a modulus or strength in MPa, an energy in N/mm, a
  dimensionless factor) is finite and either 0 (where 0 is allowed at all) or of magnitude
  in ``[1e-30, 1e30]`` (:data:`MAGNITUDE_MIN`, :data:`MAGNITUDE_MAX`). The bound is about the
  arithmetic, not about concrete: the model forms products and quotients of a handful of
  inputs (a strut's stiffness ``E A / L``, its strength ``f_t A``, its fracture energy
  ``G_f A``, the softening length ``2 G_f / f_t``, energies ``k u²``, squared residual norms),
  at most about ten factors deep; inputs within ``1e±30`` keep every such quantity within
  ``1e±300``, inside the range of a double with no subnormal numbers, whatever the material
  (concrete, rock, ceramics, composites, metals all lie many decades inside).

This module imports nothing of partfrac, and numpy only where a Generator is checked, so that
reading a run file stays light.
"""

from __future__ import annotations

import math
import numbers
import re
from collections.abc import Iterable
from typing import Any

__all__ = [
    "MAGNITUDE_MAX",
    "MAGNITUDE_MIN",
    "MAGNITUDE_TEXT",
    "SEED_BOUND",
    "SEED_EXPECTED",
    "ascii_int",
    "ascii_natural",
    "carried",
    "check_seed_argument",
    "distinct_seeds",
    "duplicates",
    "is_seed",
]

#: Seeds lie in ``[0, SEED_BOUND)``.
SEED_BOUND = 2**64
#: How a message names a seed.
SEED_EXPECTED = "an integer in [0, 2**64)"

#: Smallest magnitude of a non-zero physical number accepted.
MAGNITUDE_MIN = 1e-30
#: Largest magnitude of a physical number accepted.
MAGNITUDE_MAX = 1e30
#: How a message names the bound.
MAGNITUDE_TEXT = "magnitude in [1e-30, 1e30]"

_ASCII_DIGITS = re.compile(r"[0-9]+", re.ASCII)
_ASCII_INTEGER = re.compile(r"-?[0-9]+", re.ASCII)


def is_seed(value: Any) -> bool:
    """Whether ``value`` is a seed: an integer (not a bool) in ``[0, 2**64)``."""
    return (
        isinstance(value, numbers.Integral)  # int and numpy's integers, not numpy's bool
        and not isinstance(value, bool)
        and 0 <= int(value) < SEED_BOUND
    )


def ascii_natural(text: str) -> int:
    """The non-negative integer written in ``text`` with ASCII digits only.

    Raises
    ------
    ValueError
        If ``text`` is anything else: empty, a sign, spaces, underscores, or digits of
        another script (``int`` would accept ``'١٢'`` and ``'1_000'``).
    """
    if not isinstance(text, str) or _ASCII_DIGITS.fullmatch(text) is None:
        raise ValueError(f"expected ASCII digits 0-9, got {text!r}")
    return int(text)


def ascii_int(text: str) -> int:
    """The integer written in ``text`` as an optional ``-`` and ASCII digits.

    Raises
    ------
    ValueError
        If ``text`` is anything else (see :func:`ascii_natural`).
    """
    if not isinstance(text, str) or _ASCII_INTEGER.fullmatch(text) is None:
        raise ValueError(f"expected an integer in ASCII digits, got {text!r}")
    return int(text)


def ascii_int_argument(text: str) -> int:
    """:func:`ascii_int` as an :mod:`argparse` type: an integer flag in ASCII digits (its range
    is checked by the command)."""
    import argparse

    try:
        return ascii_int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected an integer in ASCII digits, got {text!r}"
        ) from None


def carried(x: float) -> bool:
    """Whether the finite number ``x`` is 0 or of magnitude in ``[1e-30, 1e30]``."""
    return math.isfinite(x) and (x == 0 or MAGNITUDE_MIN <= abs(x) <= MAGNITUDE_MAX)


def duplicates(values: Iterable[Any]) -> list[Any]:
    """The values that occur more than once, each listed once, in order of first repeat."""
    seen: set[Any] = set()
    out: list[Any] = []
    for v in values:
        if v in seen and v not in out:
            out.append(v)
        seen.add(v)
    return out


def distinct_seeds(seeds: Iterable[Any], name: str = "seeds") -> list[int]:
    """``seeds`` as a list of distinct seeds, in their order.

    A study runs every size with every seed; a seed given twice would run the same
    realisation twice and weigh it double in the fit, so it is refused.

    Raises
    ------
    ValueError
        Naming ``name``: an item that is not a seed (:func:`is_seed`), or seeds repeated.
    """
    out: list[int] = []
    for s in seeds:
        if not is_seed(s):
            raise ValueError(f"{name}: expected seeds, each {SEED_EXPECTED}, got {s!r}")
        out.append(int(s))
    repeated = duplicates(out)
    if repeated:
        raise ValueError(
            f"{name}: expected each seed once (a repeated seed repeats the same realisation), "
            f"got {out} (repeated: {', '.join(map(str, repeated))})"
        )
    return out


def check_seed_argument(seed: Any) -> None:
    """Refuse a ``seed`` argument of a specimen builder that is neither a seed
    (:func:`is_seed`), a :class:`numpy.random.Generator` nor None.

    Raises
    ------
    ValueError
        ``seed: expected ...``, naming the value received.
    """
    import numpy as np

    if seed is None or isinstance(seed, np.random.Generator) or is_seed(seed):
        return
    raise ValueError(f"seed: expected {SEED_EXPECTED}, a numpy Generator or None, got {seed!r}")

"""Seed lists and the realisations of an ensemble.

One syntax for every list of seeds, on the command line (``--seeds``), in a run file
(``size_effect.seeds``) and in an ensemble case (``ensemble.seeds``): seeds (``0 1 2``),
ranges that include both ends (``0-9``), or both, separated by white space or commas
(``0-9,20-29``, ``0-9 20-29``), or a list of integers and such strings. :func:`seed_items`
reads one in the order written, :func:`read_seeds` and :func:`parse_seeds` (sorted) name
the argument in their errors.

:func:`realisations` lists the (size, property set, seed) of a case. By default
(``seed_mode = "direct"``) realisation seed N packs with ``default_rng(N)``, the packing of
``partfrac tension --seed N``; with ``seed_mode = "spawn"`` with the
:class:`numpy.random.SeedSequence` spawned from the case's ``root_seed`` and the realisation's
index.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from partfrac.config.values import BadValue, EnsembleCaseError, Said, warn_renamed
from partfrac.validation import SEED_EXPECTED, duplicates, is_seed

__all__ = [
    "MAX_SEEDS",
    "SEEDS_EXPECTED",
    "SEED_MODES",
    "Realisation",
    "SeededCase",
    "parse_seeds",
    "read_seeds",
    "realisations",
    "seed_items",
    "seeds_of",
]


class SeededCase(Protocol):
    """What the realisations of a case depend on (an
    :class:`~partfrac.config.EnsembleCase`)."""

    @property
    def sizes(self) -> tuple[str, ...]: ...
    @property
    def props(self) -> tuple[Mapping[str, Any], ...]: ...
    @property
    def root_seed(self) -> int: ...
    @property
    def seed_mode(self) -> str: ...
    @property
    def seeds(self) -> tuple[int, ...] | None: ...
    @property
    def source(self) -> str | None: ...


#: Most seeds of one list.
MAX_SEEDS = 1_000_000
#: How a message names a seed list.
SEEDS_EXPECTED = "seeds like '0 1 2', '0-9' or '0-9,20-29'"
#: How the realisations of an ensemble are seeded: ``direct`` (``default_rng(seed)``, the
#: packings of ``partfrac tension --seed``; the default) or ``spawn`` (children of the case's
#: ``root_seed``).
SEED_MODES = ("direct", "spawn")

_SEED_TOKEN = re.compile(r"([0-9]+)(?:-([0-9]+))?", re.ASCII)
#: What separates the tokens of a seed list: ASCII white space (one comma may also stand
#: between two tokens, with white space around it).
_SEED_SPACE = re.compile(r"[ \t\r\n]+", re.ASCII)
_SEED_COMMA = re.compile(r"[ \t\r\n]*,[ \t\r\n]*", re.ASCII)
_EACH = f"each seed {SEED_EXPECTED}"


def _seed_tokens(text: str) -> list[str]:
    """The tokens of ``"0-9,20-29 40"``; an empty token (``"1,,2"``, ``",1"``) is refused
    by the caller's token check, since it matches no seed."""
    out: list[str] = []
    text = _SEED_COMMA.sub(",", text.strip(" \t\r\n"))
    for word in _SEED_SPACE.split(text):
        if word:
            out.extend(word.split(","))
    return out


def _bad(hint: str, part: Any = None) -> BadValue:
    return BadValue(SEEDS_EXPECTED, hint, None if part is None else Said(part))


def seed_items(value: Any) -> tuple[int, ...]:
    """The seeds of a seed list, in the order written (a range from its start to its end).

    ``value`` is a string (``"0-9,20-29"``, ``"0 1 2"``), an integer, or a list of integers
    and such strings. Every seed is an integer in ``[0, 2**64)`` written in ASCII digits
    (:data:`partfrac.validation.SEED_BOUND`).

    Raises
    ------
    BadValue
        Expecting :data:`SEEDS_EXPECTED`, with a hint and the part at fault: not a seed or a
        range of seeds (an empty token between two commas, a sign, a digit of another
        script, a seed of 2**64 or more), a range that runs backwards, a seed given twice,
        none at all, or more than 1,000,000.
    """
    if isinstance(value, list | tuple) and value and all(isinstance(v, str) for v in value):
        value = " ".join(value)  # the words of a command line: "0-9," "20-29"
    if isinstance(value, str):
        tokens: list[Any] = _seed_tokens(value)
    elif isinstance(value, Iterable) and not isinstance(value, bytes | Mapping):
        tokens = []
        for item in value:
            tokens.extend(_seed_tokens(item) if isinstance(item, str) else [item])
    elif is_seed(value):
        tokens = [value]
    else:
        raise _bad("a string or a list of seeds")
    out: list[int] = []
    for t in tokens:
        if not isinstance(t, str):
            if not is_seed(t):
                integral = isinstance(t, int | np.integer) and not isinstance(t, bool)
                raise _bad(_EACH, repr(int(t)) if integral else repr(t))
            out.append(int(t))
            continue
        m = _SEED_TOKEN.fullmatch(t)
        if m is None:
            if t == "":
                raise _bad("no empty seed", "an empty seed between commas")
            raise _bad("a seed is ASCII digits 0-9, a range two seeds joined by '-'", repr(t))
        lo = int(m.group(1))
        hi = lo if m.group(2) is None else int(m.group(2))
        if not is_seed(hi):
            raise _bad(_EACH, repr(t))
        if hi < lo:
            raise _bad(f"a range runs upwards, as '{hi}-{lo}'", repr(t))
        if hi - lo + len(out) >= MAX_SEEDS:
            raise _bad(f"at most {MAX_SEEDS} seeds", repr(t))
        out.extend(range(lo, hi + 1))
    whole = repr(value) if isinstance(value, str) else None  # else shown as the caller shows it
    if not out:
        raise _bad("at least one seed", whole)
    repeated = duplicates(out)
    if repeated:
        shown = ", ".join(map(str, repeated[:10])) + (", ..." if len(repeated) > 10 else "")
        once = "each seed once (a repeated seed repeats the same realisation)"
        raise _bad(f"{once}; repeated: {shown}", whole)
    return tuple(out)


def read_seeds(seeds: Any, *, key: str = "seeds", source: str | None = None) -> tuple[int, ...]:
    """:func:`seed_items` of ``seeds``, in the order written; errors name ``key`` (and the
    file ``source``).

    Raises
    ------
    EnsembleCaseError
        ``key: expected seeds like '0 1 2', '0-9' or '0-9,20-29', got '3-1' (a range runs
        upwards, as '1-3')``.
    """
    try:
        return seed_items(seeds)
    except BadValue as bad:
        got = seeds if bad.part is None else bad.part
        raise EnsembleCaseError(key, bad.expected, got, source, bad.hint) from None


def parse_seeds(
    seeds: str | Iterable[int | str], *, key: str = "seeds", source: str | None = None
) -> tuple[int, ...]:
    """Seed indices from ``"0-99"``, ``"0 1 2"``, ``"0-9,20-29"`` or a list of integers
    (:func:`read_seeds`), sorted ascending.

    Raises
    ------
    EnsembleCaseError
        Naming ``key``, the expected form and the part of ``seeds`` at fault.
    """
    return tuple(sorted(read_seeds(seeds, key=key, source=source)))


# ---------------------------------------------------------------------------- realisations
@dataclass(frozen=True, init=False)
class Realisation:
    """One (size, property set, seed index) of an ensemble.

    Attributes
    ----------
    index
        Realisation index ``k = seed · n_sizes · n_props + i_size · n_props + i_props``.
    name
        Its folder name, ``<size>_p<props_index>_seed<seed>``.
    size, props_index, seed
        Paper specimen name, index into :attr:`EnsembleCase.props`, seed index.
    root_seed, seed_mode
        As :class:`EnsembleCase` (``seeding``, the former name of ``seed_mode``, is still
        accepted and read, with a :class:`~partfrac.config.values.ConfigDeprecationWarning`).
    """

    index: int
    name: str
    size: str
    props_index: int
    seed: int
    root_seed: int
    seed_mode: str = "direct"

    def __init__(
        self,
        index: int,
        name: str,
        size: str,
        props_index: int,
        seed: int,
        root_seed: int,
        seed_mode: str = "direct",
        *,
        seeding: str | None = None,
    ) -> None:
        if seeding is not None:
            warn_renamed("Realisation(seeding=...)", "seed_mode")
            seed_mode = seeding
        given = (index, name, size, props_index, seed, root_seed, seed_mode)
        for field_name, value in zip(self.__dataclass_fields__, given, strict=True):
            object.__setattr__(self, field_name, value)

    @property
    def seeding(self) -> str:
        """The former name of :attr:`seed_mode` (deprecated)."""
        warn_renamed("Realisation.seeding", "seed_mode")
        return self.seed_mode

    @property
    def seed_sequence(self) -> np.random.SeedSequence:
        """``SeedSequence(seed)`` (``seed_mode = "direct"``), or
        ``SeedSequence(root_seed).spawn(index + 1)[index]`` (``"spawn"``)."""
        if self.seed_mode == "spawn":
            return np.random.SeedSequence(self.root_seed, spawn_key=(self.index,))
        return np.random.SeedSequence(self.seed)

    def rng(self) -> np.random.Generator:
        """The Generator of this realisation's packing: ``default_rng(seed)``, as
        ``partfrac tension --seed`` (or ``default_rng(seed_sequence)`` when spawned)."""
        if self.seed_mode == "spawn":
            return np.random.default_rng(self.seed_sequence)
        return np.random.default_rng(self.seed)


def realisations(
    case: SeededCase, seeds: str | Iterable[int | str] | None = None
) -> tuple[Realisation, ...]:
    """The realisations of ``case`` for ``seeds`` (default ``case.seeds``).

    Ordered by property set, then size (as listed), then seed.
    """
    seed_list = seeds_of(case, seeds)
    n_sizes, n_props = len(case.sizes), len(case.props)
    return tuple(
        Realisation(
            index=s * n_sizes * n_props + i * n_props + j,
            name=f"{size}_p{j}_seed{s}",
            size=size,
            props_index=j,
            seed=s,
            root_seed=case.root_seed,
            seed_mode=case.seed_mode,
        )
        for j in range(n_props)
        for i, size in enumerate(case.sizes)
        for s in seed_list
    )


def seeds_of(case: SeededCase, seeds: str | Iterable[int | str] | None) -> tuple[int, ...]:
    """``seeds`` parsed, or the case's own seeds if None (an error if it has none)."""
    if seeds is not None:
        return parse_seeds(seeds)
    if case.seeds is None:
        raise EnsembleCaseError(
            "seeds", f"{SEEDS_EXPECTED} (--seeds, or seeds = ... in the case)", None, case.source
        )
    return case.seeds

"""The ensemble case: its TOML file and the checks of its keys.

The case is a TOML file with one ``[ensemble]`` table (read with :mod:`tomllib`, checked once
by :func:`load_case`; every error names the key, what was expected and what was given, as a
run file's do); see :mod:`partfrac.studies.ensemble` for what the keys mean,
:mod:`partfrac.config.case_keys` for their declarations and :mod:`partfrac.config.seeds` for
the seeds and realisations. Units: mm, MPa, N/mm.
"""

from __future__ import annotations

import dataclasses
import inspect
import os
import tomllib
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from partfrac.config.case_keys import (
    BOOTSTRAP,
    CASE_SCHEMA,
    CONTROL,
    CONTROL_KEYS,
    ENSEMBLE,
    NOT_YET,
    PROPS,
    PROPS_KEYS,
    RENAMED,
    parsed,
)
from partfrac.config.seeds import parse_seeds
from partfrac.config.values import BadValue, EnsembleCaseError, Said, warn_renamed
from partfrac.paper import AGGREGATE_TO_MATRIX, MAX_AGGREGATE
from partfrac.validation import MAGNITUDE_TEXT, carried

__all__ = [
    "BOOTSTRAP",
    "CASE_MAX_BYTES",
    "CASE_SCHEMA",
    "CONTROL",
    "CONTROL_KEYS",
    "ENSEMBLE",
    "PROPS",
    "PROPS_KEYS",
    "EnsembleCase",
    "load_case",
    "parsed",
]

#: Largest ensemble case file read, bytes (1 MiB): a case is a few hundred bytes; the bound
#: refuses ``/dev/zero``-like or runaway inputs before they are read into memory.
CASE_MAX_BYTES = 1024 * 1024


# ---------------------------------------------------------------------------- the case
def _defaults_of(func: Callable[..., Any], keys: Iterable[str]) -> dict[str, Any]:
    params = inspect.signature(func).parameters
    return {k: params[k].default for k in keys}


def _props_defaults() -> dict[str, Any]:
    from partfrac.specimens.tension import direct_tension

    return _defaults_of(direct_tension, PROPS_KEYS)


def _control_defaults() -> dict[str, Any]:
    from partfrac.solvers.events import SolverOptions

    fields = {f.name: f.default for f in dataclasses.fields(SolverOptions)}
    return {k: fields[k] for k in CONTROL_KEYS}


def _table(
    given: Any, key: str, expected: str, keys: Iterable[str], source: str | None
) -> Mapping[str, Any]:
    """``given`` checked to be a table (``expected`` says what kind) of only ``keys``: the
    error names ``key``, or its first unknown key."""
    if not isinstance(given, Mapping):
        raise EnsembleCaseError(key, expected, given, source)
    allowed = list(keys)
    unknown = sorted(set(given) - set(allowed))
    if unknown:
        raise EnsembleCaseError(
            f"{key}.{unknown[0]}", f"one of the keys {', '.join(allowed)}", unknown[0], source
        )
    return given


def _check_props(j: int, given: Any, source: str | None) -> dict[str, Any]:
    key = f"ensemble.props[{j}]"
    given = _table(given, key, "a table such as {G_f = 0.024, f_t = 3.0}", PROPS_KEYS, source)
    props = _props_defaults()
    for k, v in given.items():
        if not (v is None and props[k] is None):
            v = parsed(PROPS[k], f"{key}.{k}", v, source)
        props[k] = v
    if given.get("E_a") is None and not carried(AGGREGATE_TO_MATRIX * props["E_m"]):
        raise EnsembleCaseError(
            f"{key}.E_m",
            f"a modulus whose default E_a = 6 E_m is of {MAGNITUDE_TEXT} (or give E_a)",
            props["E_m"],
            source,
        )
    return props


def _check_control(given: Any, source: str | None) -> dict[str, Any]:
    from partfrac.solvers.events import SolverOptions

    given = _table(
        given, "ensemble.control", "a table of partfrac.run options", CONTROL_KEYS, source
    )
    control = _control_defaults()
    for k, v in given.items():
        if not (v is None and control[k] is None):
            v = parsed(CONTROL[k], f"ensemble.control.{k}", v, source)
        control[k] = v
    try:
        SolverOptions(**control)
    except ValueError as exc:  # "<key>: expected ..., got ..."
        head, _, rest = str(exc).partition(": ")
        expected, sep, _ = rest.removeprefix("expected ").rpartition(", got ")
        key = head if head in CONTROL_KEYS else None
        raise EnsembleCaseError(
            "ensemble.control" if key is None else f"ensemble.control.{key}",
            expected if sep else rest,
            dict(control) if key is None else control[key],
            source,
        ) from None
    return control


def _renamed(table: Any, source: str | None) -> Any:
    """``table`` (``[ensemble]``) with its keys of former names (:data:`RENAMED`) renamed,
    each with a warning; both names of one key are refused."""
    if not isinstance(table, Mapping) or not set(table) & set(RENAMED):
        return table
    out = dict(table)
    for old, new in RENAMED.items():
        if old in out:
            if new in out:
                raise EnsembleCaseError(
                    f"ensemble.{old}", f"ensemble.{new} alone (its new name)", out[old], source
                )
            warn_renamed(f"ensemble.{old}", f"ensemble.{new}", where=source, stacklevel=4)
            out[new] = out.pop(old)
    return out


@dataclass(frozen=True, init=False)
class EnsembleCase:
    """What an ensemble runs: sizes × property sets × seeds of one test, and how it is fitted.

    Build it with :func:`load_case` (a TOML file), :meth:`from_mapping` (its parsed content),
    or directly; the constructor checks every field and fills the defaults in.

    Attributes
    ----------
    sizes
        Paper specimen names (``"1A"``–``"1D"``, ``"2A"``, ``"2B"``, ``"3A"``), upper case.
    props
        Property sets, each the full keywords of :func:`partfrac.specimens.direct_tension`
        (``G_f`` N/mm, ``f_t`` MPa, ``E_m`` MPa, ``E_a`` MPa, ``unloading``, ``beta``,
        ``gamma``, ``thickness`` mm, ``grip_width`` mm); ``({},)`` means the paper's material.
    root_seed
        Non-negative integer: the :class:`numpy.random.SeedSequence` every packing is
        spawned from with ``seed_mode = "spawn"``.
    control
        Keywords of :func:`partfrac.run` (``stop_fraction``, ``max_displacement`` mm,
        ``max_step`` mm, ``tol``, ``allow_snapback``, ``max_steps``), defaults filled in.
    test
        ``"tension"`` (direct tension; ``"bend"`` is not implemented yet).
    seeds
        Default seed indices (None: they must be given to :func:`run_ensemble`).
    seed_mode
        ``"direct"`` (the default: realisation seed N packs with ``default_rng(N)``, the
        packing of ``partfrac tension --seed N``) or ``"spawn"`` (children of
        ``root_seed``, see :class:`~partfrac.config.seeds.Realisation`). The keyword
        ``seeding``, its former name, is still accepted, with a
        :class:`~partfrac.config.values.ConfigDeprecationWarning`.
    d_a
        Maximum aggregate size of the size effect law's X = d/d_a, mm.
    f_u
        Reference strength of the law, MPa (None: each property set's f_t).
    figures
        Also draw ``curve.png`` and ``cracks.png`` in every realisation's folder (slow:
        about 0.3 s each).
    n_resamples
        Number of bootstrap resamples of the size effect fit.
    bootstrap_seed
        Seed of the bootstrap (None: ``root_seed``); property set j uses
        ``np.random.default_rng([bootstrap_seed, j])``.
    source
        The file the case came from, for messages (or None).
    """

    sizes: tuple[str, ...] = ("1A",)
    props: tuple[Mapping[str, Any], ...] = ({},)
    root_seed: int = 0
    control: Mapping[str, Any] = field(default_factory=dict)
    test: str = "tension"
    seeds: tuple[int, ...] | None = None
    seed_mode: str = "direct"
    d_a: float = MAX_AGGREGATE
    f_u: float | None = None
    figures: bool = False
    n_resamples: int = 1000
    bootstrap_seed: int | None = None
    source: str | None = None

    def __init__(
        self,
        sizes: tuple[str, ...] = ("1A",),
        props: tuple[Mapping[str, Any], ...] = ({},),
        root_seed: int = 0,
        control: Mapping[str, Any] | None = None,
        test: str = "tension",
        seeds: tuple[int, ...] | None = None,
        seed_mode: str = "direct",
        d_a: float = MAX_AGGREGATE,
        f_u: float | None = None,
        figures: bool = False,
        n_resamples: int = 1000,
        bootstrap_seed: int | None = None,
        source: str | None = None,
        *,
        seeding: str | None = None,
    ) -> None:
        if seeding is not None:
            warn_renamed("EnsembleCase(seeding=...)", "seed_mode")
            seed_mode = seeding
        control = {} if control is None else control
        given: tuple[Any, ...] = (sizes, props, root_seed, control, test, seeds, seed_mode)
        given += (d_a, f_u, figures, n_resamples, bootstrap_seed, source)
        for name, value in zip(self.__dataclass_fields__, given, strict=True):
            object.__setattr__(self, name, value)
        self._check()

    @property
    def seeding(self) -> str:
        """The former name of :attr:`seed_mode` (deprecated)."""
        warn_renamed("EnsembleCase.seeding", "seed_mode")
        return self.seed_mode

    def _check(self) -> None:
        src = self.source
        try:
            ENSEMBLE["test"].parse(self.test)
        except BadValue as bad:
            note = ""
            if isinstance(self.test, str) and self.test in NOT_YET:
                note = f"{NOT_YET[self.test]} tests are not implemented yet"
            raise EnsembleCaseError("ensemble.test", bad.expected, self.test, src, note) from None
        sizes = self.sizes
        if isinstance(sizes, str) or not isinstance(sizes, Sequence) or not sizes:
            raise EnsembleCaseError(
                "ensemble.sizes", "a non-empty list of paper specimen names", sizes, src
            )
        from partfrac.paper import PAPER_SPECIMENS

        names = []
        for i, s in enumerate(sizes):
            name = s.strip().upper() if isinstance(s, str) else s
            if name not in PAPER_SPECIMENS:
                raise EnsembleCaseError(
                    f"ensemble.sizes[{i}]", f"one of {', '.join(PAPER_SPECIMENS)}", s, src
                )
            if name in names:
                raise EnsembleCaseError(f"ensemble.sizes[{i}]", "each size once", s, src)
            names.append(name)
        object.__setattr__(self, "sizes", tuple(names))
        props = self.props
        if isinstance(props, Mapping) or not isinstance(props, Sequence) or not props:
            raise EnsembleCaseError(
                "ensemble.props", "a non-empty list of tables such as [{G_f = 0.024}]", props, src
            )
        object.__setattr__(
            self, "props", tuple(_check_props(j, p, src) for j, p in enumerate(props))
        )
        object.__setattr__(self, "control", _check_control(self.control, src))
        parsed(ENSEMBLE["root_seed"], "ensemble.root_seed", self.root_seed, src)
        if self.bootstrap_seed is not None:
            parsed(BOOTSTRAP["seed"], "ensemble.bootstrap.seed", self.bootstrap_seed, src)
        if self.seeds is not None:
            object.__setattr__(
                self, "seeds", parse_seeds(self.seeds, key="ensemble.seeds", source=src)
            )
        parsed(ENSEMBLE["seed_mode"], "ensemble.seed_mode", self.seed_mode, src)
        object.__setattr__(self, "d_a", parsed(ENSEMBLE["d_a"], "ensemble.d_a", self.d_a, src))
        if self.f_u is not None:
            object.__setattr__(self, "f_u", parsed(ENSEMBLE["f_u"], "ensemble.f_u", self.f_u, src))
        parsed(ENSEMBLE["figures"], "ensemble.figures", self.figures, src)
        key = "ensemble.bootstrap.n_resamples"
        parsed(BOOTSTRAP["n_resamples"], key, self.n_resamples, src)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], source: str | None = None) -> EnsembleCase:
        """The case of a parsed TOML document (``{"ensemble": {...}}``)."""
        if not isinstance(data, Mapping) or "ensemble" not in data:
            raise EnsembleCaseError(
                "ensemble", "an [ensemble] table", Said("no such table"), source
            )
        extra = sorted(set(data) - {"ensemble"})
        if extra:
            raise EnsembleCaseError(
                extra[0], "only the [ensemble] table", Said(f"[{extra[0]}]"), source
            )
        table = _table(_renamed(data["ensemble"], source), "ensemble", "a table", ENSEMBLE, source)
        boot = _table(
            table.get("bootstrap", {}), "ensemble.bootstrap", "a table", BOOTSTRAP, source
        )
        kwargs: dict[str, Any] = {
            k: table[k]
            for k in ("test", "sizes", "root_seed", "seeds", "seed_mode", "d_a", "f_u", "figures")
            if k in table
        }
        if "props" in table:
            kwargs["props"] = table["props"]
        kwargs["control"] = table.get("control", {})
        if "n_resamples" in boot:
            kwargs["n_resamples"] = boot["n_resamples"]
        if "seed" in boot:
            kwargs["bootstrap_seed"] = boot["seed"]
        return cls(source=source, **kwargs)

    def f_u_of(self, j: int) -> float:
        """Reference strength of the law for property set ``j``, MPa."""
        return float(self.props[j]["f_t"]) if self.f_u is None else float(self.f_u)

    def as_dict(self) -> dict[str, Any]:
        """Every field as plain JSON-ready values (the resolved case)."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["props"] = [dict(p) for p in self.props]
        out["control"] = dict(self.control)
        out["sizes"] = list(self.sizes)
        out["seeds"] = None if self.seeds is None else list(self.seeds)
        out["seeding"] = self.seed_mode  # its former name, for the readers of summary.json
        return out


def load_case(path: str | os.PathLike[str]) -> EnsembleCase:
    """Read and check an ensemble case from a TOML file (see the module doc).

    Only a regular file of at most :data:`CASE_MAX_BYTES` (1 MiB) is read
    (:func:`partfrac.io.files.read_bytes`): a FIFO, a device or a larger file is refused at
    once. A UTF-8 byte order mark is skipped.

    Raises
    ------
    EnsembleCaseError
        (a ``ValueError``) naming the file and the key: a missing file, one that is not a
        regular file or too large, malformed TOML, an unknown key, or a value of the wrong
        kind or out of range.
    """
    from partfrac.errors import InputFileError
    from partfrac.io.files import read_bytes

    p = Path(path)
    try:
        raw = read_bytes(p, max_bytes=CASE_MAX_BYTES, what="ensemble case")
    except FileNotFoundError:
        raise EnsembleCaseError("case", "an existing TOML file", str(p)) from None
    except InputFileError as exc:  # not a regular file, or too large
        raise EnsembleCaseError(
            "case", "a regular TOML file", Said(str(exc).removeprefix(f"{p}: ")), str(p)
        ) from None
    except OSError as exc:
        raise EnsembleCaseError(
            "case", "a readable TOML file", Said(exc.strerror or type(exc).__name__), str(p)
        ) from None
    try:
        data = tomllib.loads(raw.decode("utf-8-sig"))  # a byte order mark is skipped
    except UnicodeDecodeError as exc:
        raise EnsembleCaseError("case", "UTF-8 TOML text", Said(exc.reason), str(p)) from None
    except tomllib.TOMLDecodeError as exc:
        raise EnsembleCaseError("case", "valid TOML", Said(str(exc)), str(p)) from None
    except RecursionError:
        raise EnsembleCaseError("case", "valid TOML", Said("nested too deeply"), str(p)) from None
    return EnsembleCase.from_mapping(data, source=str(p))

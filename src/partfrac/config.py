"""Run files: a TOML file that drives any ``partfrac`` command, checked once on load.

::

    [run]
    command = "tension"          # tension | bend | elastic | size-effect | paper | generate

    [specimen]
    name = "1A"                  # a paper specimen, packed with `seed` ...
    seed = 0
    # particles = "mine.csv"     # ... or your particles (CSV x,y,r, mm), with depth/length
    # diameters = [12.0, 5.0]    # ... or a gradation packed in depth x length, with
    # fractions = [0.3, 0.2]     #     area fractions (or `counts`)

    [material]
    G_f = 0.024                  # N/mm
    f_t = 3.0                    # MPa

    [output]
    dir = "runs/1A"              # relative to this file's folder, and inside it

:func:`load_config` reads a file, :func:`loads_config` a string and :func:`config_from_dict`
a mapping; each returns a frozen :class:`RunConfig` with every default filled in, or raises
:class:`ConfigError` (a ``ValueError``) naming the key by its dotted path
(``material.G_f``), what was expected and what was received. Unknown sections and keys are
errors, with the nearest valid name suggested; so are keys that the chosen command does not
use. :meth:`RunConfig.to_toml` writes the resolved configuration back (every key, unset
optional ones as comments): ``partfrac run --dump-config``.

Why the standard library (``tomllib`` plus the explicit checks below) rather than pydantic:
the core dependencies stay numpy and scipy (matplotlib for the figures), the schema is small
and flat, and the checks are written so that each message names the key, the unit and the
value received, in the project's style (``key: expected ..., got ...``). The same table of
keys (:data:`SCHEMA`) drives validation, defaults, the dump and the README table.

Paths. ``specimen.particles`` and ``size_effect.table`` are read relative to the folder of
the TOML file. ``output.dir`` is resolved relative to that folder too and must stay inside it
(checked with :meth:`pathlib.Path.resolve` and :meth:`~pathlib.PurePath.is_relative_to`, so
neither ``..`` nor an absolute path nor a symbolic link can take the output elsewhere),
unless the caller overrides it (``partfrac run case.toml --out DIR``). A leading ``~`` in
either is the user's home folder; ``output.dir = "~/x"`` must still lie inside the TOML
file's folder (a run file from elsewhere cannot write into the home folder by naming it).
"""

from __future__ import annotations

import difflib
import math
import os
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

from partfrac.errors import PartfracError
from partfrac.paper import (
    AGGREGATE_TO_MATRIX,
    BETA,
    E_M,
    F_T,
    G_F,
    G_FACTOR,
    G_PRIME_FACTOR,
    GAMMA,
    NOTCH_RATIO,
    PAPER_DEPTHS,
    PAPER_SPECIMENS,
    PROPERTY_SETS,
    SIZE_EFFECT_SPECIMENS,
    SPAN_TO_DEPTH,
)
from partfrac.validation import MAGNITUDE_TEXT, SEED_EXPECTED, carried, duplicates, is_seed

__all__ = [
    "COMMANDS",
    "SCHEMA",
    "ConfigError",
    "RunConfig",
    "config_from_dict",
    "load_config",
    "loads_config",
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


class _Bad(Exception):
    """Raised by a key's parser: the value does not fit; carries what was expected."""

    def __init__(self, expected: str) -> None:
        super().__init__(expected)
        self.expected = expected


# ---------------------------------------------------------------------------- parsers
def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _number(expected: str, ok: Callable[[float], bool]) -> Callable[[Any], float]:
    def parse(value: Any) -> float:
        if not _is_number(value):
            raise _Bad(expected)
        try:
            x = float(value)
        except OverflowError:  # an integer beyond the float range
            raise _Bad(expected) from None
        if not (math.isfinite(x) and ok(x)):
            raise _Bad(expected)
        if not carried(x):  # e.g. a subnormal 1e-320, or 1e308 whose products overflow
            raise _Bad(f"{expected}, of {MAGNITUDE_TEXT}")
        return x

    return parse


def _integer(expected: str, ok: Callable[[int], bool]) -> Callable[[Any], int]:
    def parse(value: Any) -> int:
        if not (isinstance(value, int) and not isinstance(value, bool) and ok(value)):
            raise _Bad(expected)
        return int(value)

    return parse


def _boolean(value: Any) -> bool:
    if not isinstance(value, bool):
        raise _Bad("true or false")
    return value


def _choice(options: tuple[str, ...]) -> Callable[[Any], str]:
    expected = "one of " + ", ".join(repr(o) for o in options)

    def parse(value: Any) -> str:
        if not isinstance(value, str):
            raise _Bad(expected)
        key = value.strip().lower()
        for option in options:
            if option.lower() == key:
                return option
        raise _Bad(expected)

    return parse


def _choice_int(options: tuple[int, ...]) -> Callable[[Any], int]:
    expected = "one of " + ", ".join(map(str, options))

    def parse(value: Any) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or value not in options:
            raise _Bad(expected)
        return int(value)

    return parse


def _text(expected: str) -> Callable[[Any], str]:
    def parse(value: Any) -> str:
        if not (isinstance(value, str) and value.strip() and "\x00" not in value):
            raise _Bad(expected)
        return value

    return parse


def _listed(item: Callable[[Any], Any], expected: str) -> Callable[[Any], tuple[Any, ...]]:
    def parse(value: Any) -> tuple[Any, ...]:
        if not isinstance(value, list | tuple) or not value:
            raise _Bad(expected)
        try:
            return tuple(item(v) for v in value)
        except _Bad:
            raise _Bad(expected) from None

    return parse


def _paper_names() -> tuple[str, ...]:
    return PAPER_SPECIMENS


def _paper_name(value: Any) -> str:
    names = _paper_names()
    expected = f"one of {', '.join(names)} (case-insensitive)"
    if not isinstance(value, str) or value.strip().upper() not in names:
        raise _Bad(expected)
    return value.strip().upper()


_POS_MM = "a positive finite number in mm"
_positive_mm = _number(_POS_MM, lambda x: x > 0)
_seed = _integer(SEED_EXPECTED, is_seed)


@dataclass(frozen=True)
class Key:
    """One key of a section: how to parse it, its default, its unit and meaning."""

    parse: Callable[[Any], Any]
    default: Any
    doc: str
    optional: bool = False  # may be unset (None); written as a comment by the dump
    unset: str = ""  # what an unset optional key means


def _key(parse: Callable[[Any], Any], default: Any, doc: str, *, unset: str | None = None) -> Key:
    return Key(parse, default, doc, optional=unset is not None, unset=unset or "")


#: Largest run file read, bytes (1 MiB): a run file is a few hundred bytes of settings; the
#: bound refuses ``/dev/zero``-like or runaway inputs before they are read into memory.
MAX_BYTES = 1024 * 1024

COMMAND_NAMES = ("tension", "elastic", "size-effect", "paper", "generate", "bend")

#: The paper's matrix property sets of the notched beams: (G_f N/mm, f_t MPa), those of
#: :mod:`partfrac.paper`.
BEAM_PROPERTY_SETS: Mapping[int, tuple[float, float]] = PROPERTY_SETS
_props = _integer("1, 2 or 3 (the paper's property sets)", lambda n: n in BEAM_PROPERTY_SETS)
_nonneg_mm = _number("a finite number >= 0 in mm", lambda x: x >= 0)
_ratio = _number("a number in the open interval (0, 1)", lambda x: 0 < x < 1)
_positive = _number("a positive finite number (dimensionless)", lambda x: x > 0)


def _size(value: Any) -> str | float:
    """A size of a size-effect study: a paper specimen name (tension) or a depth in mm
    (bend)."""
    if _is_number(value):
        return _positive_mm(value)
    return _paper_name(value)


#: Every section and key of a run file.
SCHEMA: Mapping[str, Mapping[str, Key]] = MappingProxyType(
    {
        "run": {
            "command": _key(_choice(COMMAND_NAMES), "tension", "what to run"),
            "max_memory": _key(
                _number("a positive finite number of GB", lambda x: x > 0),
                None,
                "memory the run may take, GB: a run estimated to need more is refused before "
                "packing (partfrac.geometry.work_estimate)",
                unset="the memory available when the run starts (MemAvailable)",
            ),
        },
        "beam": {
            "depth": _key(_positive_mm, 36.0, "beam depth d, mm (the paper: 36, 72, 144)"),
            "props": _key(
                _props,
                1,
                "the paper's matrix property set 1, 2 or 3 (G_f N/mm, f_t MPa: 0.024, 3; "
                "0.024, 1.5; 0.24, 3); material.G_f and material.f_t default to it",
            ),
            "span": _key(_positive_mm, None, "support span S, mm", unset="8 d / 3"),
            "overhang": _key(
                _nonneg_mm, None, "length of the beam beyond each support, mm", unset="d / 12"
            ),
            "notch_depth": _key(
                _nonneg_mm, None, "notch depth a0 at mid-span, mm (0: unnotched)", unset="d / 6"
            ),
            "pad_width": _key(
                _positive_mm,
                None,
                "radius around each pad's point within which particles act as one rigid pad, mm",
                unset="beta r_max (9.9 mm for the paper's gradation)",
            ),
            "hybrid": _key(
                _boolean,
                None,
                "random particles only in the central region_width, an elastic truss outside",
                unset="when the span exceeds region_width",
            ),
            "region_width": _key(
                _positive_mm, 96.0, "width of the random region of a hybrid beam, mm (8 d_a)"
            ),
            "truss_spacing": _key(
                _positive_mm, None, "spacing of the elastic truss of a hybrid beam, mm", unset="3"
            ),
        },
        "specimen": {
            "name": _key(
                _paper_name,
                None,
                "paper specimen 1A-1D (36 x 96 mm), 2A-2B (72 x 192 mm), 3A (144 x 384 mm)",
                unset="1A, unless particles or diameters are given",
            ),
            "seed": _key(_seed, 0, "seed of the random packing"),
            "dim": _key(
                _choice_int((2, 3)),
                None,
                "2 (circles in L x d) or 3 (spheres in an L x d x d prism; a paper specimen "
                "with 0.85 x the 2D area fractions as volume fractions)",
                unset="2, or that of the particle file",
            ),
            "particles": _key(
                _text("a CSV file name (header x,y,r, mm)"),
                None,
                "CSV file of particles (x,y,r, mm), relative to the TOML file's folder",
                unset="none: a packed specimen",
            ),
            "depth": _key(
                _positive_mm,
                None,
                "specimen depth d, mm (with particles or diameters)",
                unset="the particles' extent max(y + r)",
            ),
            "length": _key(
                _positive_mm,
                None,
                "specimen length L, mm (with particles or diameters)",
                unset="the particles' extent max(x + r)",
            ),
            "diameters": _key(
                _listed(_positive_mm, "a non-empty list of positive diameters in mm"),
                None,
                "diameters of a gradation packed in depth x length, mm (largest first)",
                unset="none",
            ),
            "fractions": _key(
                _listed(
                    _number("", lambda x: 0 <= x < 1),
                    "a non-empty list of area fractions in [0, 1)",
                ),
                None,
                "area fraction of the specimen taken by each diameter",
                unset="none (or counts)",
            ),
            "counts": _key(
                _listed(
                    _integer("", lambda n: n >= 0), "a non-empty list of non-negative integers"
                ),
                None,
                "number of particles of each diameter",
                unset="none (or fractions)",
            ),
        },
        "material": {
            "G_f": _key(
                _number("a positive finite number in N/mm", lambda x: x > 0),
                G_F,
                "fracture energy of the matrix layer G_f, N/mm",
            ),
            "f_t": _key(
                _number("a positive finite number in MPa", lambda x: x > 0),
                F_T,
                "tensile strength of the matrix f_t, MPa",
            ),
            "E_m": _key(
                _number("a positive finite number in MPa", lambda x: x > 0),
                E_M,
                "Young's modulus of the matrix E_m, MPa",
            ),
            "E_a": _key(
                _number("a positive finite number in MPa", lambda x: x > 0),
                None,
                "Young's modulus of the particles E_a, MPa",
                unset="6 E_m",
            ),
            "unloading": _key(
                _choice(("parallel", "secant")),
                "parallel",
                "unloading of a softened strut: parallel (paper) or secant",
            ),
            "beta": _key(
                _number("a number > 1 (influence-zone factor)", lambda x: x > 1),
                BETA,
                "influence-zone factor beta: struts where L < beta (r_i + r_j)",
            ),
            "gamma": _key(
                _number("a number in (0, 1] (particle-segment factor)", lambda x: 0 < x <= 1),
                GAMMA,
                "particle-segment factor gamma: L_i = gamma r_i",
            ),
            "thickness": _key(
                _number("a positive thickness in mm", lambda x: x > 0),
                1.0,
                "thickness b, mm",
            ),
        },
        "loading": {
            "grip_width": _key(
                _positive_mm,
                None,
                "width w of each rigid grip band, mm",
                unset="beta r_max (9.9 mm for the paper's gradation)",
            ),
            "gauge": _key(
                _listed(
                    _number("a position >= 0 in mm", lambda x: x >= 0),
                    "two positions x_a < x_b in mm",
                ),
                None,
                "planes x_a, x_b of the tension gauge 'opening' (its elongation), mm",
                unset="L/2 -+ d/2 when control.control = 'opening', else none",
            ),
        },
        "control": {
            "stop_fraction": _key(
                _number("a fraction in (0, 1)", lambda x: 0 < x < 1),
                0.1,
                "stop after the peak once the load has fallen to this fraction of it",
            ),
            "max_displacement": _key(
                _number("a positive displacement in mm", lambda x: x > 0),
                None,
                "or stop at this load-point displacement, mm",
                unset="no limit (elastic: the paper's strain, 0.004 mm x L / 384 mm)",
            ),
            "max_step": _key(
                _number("a positive increment in mm", lambda x: x > 0),
                None,
                "largest load-point displacement increment of one step, mm",
                unset="steps end at strut events",
            ),
            "tol": _key(
                _number("a relative tolerance in (0, 1e-2)", lambda x: 0 < x < 1e-2),
                1e-10,
                "relative equilibrium residual accepted at the end of a step",
            ),
            "control": _key(
                _choice(("path", "displacement", "cmod", "opening")),
                "path",
                "driver: path (load-point displacement, following snapbacks), displacement "
                "(load-point only: stops at a snapback), cmod (the beam's crack-mouth "
                "opening, increasing) or opening (tension: the gauge's elongation, increasing)",
            ),
            "driver": _key(
                _choice(("events", "steps")),
                "events",
                "events (exact, one step per strut event) or steps (finite steps of "
                "prescribed dissipation, Newton's method at each: for large 3D networks)",
            ),
            "steps_per_crack": _key(
                _number("a step count >= 1", lambda x: x >= 1),
                50.0,
                "steps driver: steps to dissipate the fracture energy of one cross-section",
            ),
        },
        "output": {
            "dir": _key(
                _text("a directory name"),
                None,
                "output directory, relative to the TOML file's folder and inside it",
                unset="runs/<name of the TOML file>",
            ),
            "history": _key(_boolean, True, "write history.h5"),
            "vtk": _key(_boolean, True, "write vtk/run.pvd and vtk/step_*.vtu for ParaView"),
            "vtk_steps": _key(
                _integer("a positive integer", lambda n: n >= 1),
                20,
                "evenly spaced steps written for ParaView (besides the peak and the last)",
            ),
            "checkpoint_every": _key(
                _integer("a positive integer", lambda n: n >= 1),
                100,
                "write checkpoint.npz every this many steps (for --resume)",
            ),
            "keep_checkpoint": _key(
                _boolean,
                False,
                "keep checkpoint.npz (and checkpoint.snapshots/) after the run has finished",
            ),
        },
        "size_effect": {
            "test": _key(_choice(("tension", "bend")), "tension", "test of the size-effect study"),
            "sizes": _key(
                _listed(
                    _size,
                    "a non-empty list of paper specimen names (tension) or beam depths in mm "
                    "(bend)",
                ),
                None,
                "the sizes, each run with every seed: paper specimens (tension) or beam "
                "depths in mm (bend)",
                unset="1A, 2A, 3A (tension); 36, 72, 144 mm (bend)",
            ),
            "seeds": _key(
                _listed(_seed, f"a non-empty list of seeds, each {SEED_EXPECTED}"),
                (0, 1, 2, 3),
                "packing seeds",
            ),
            "table": _key(
                _text("a CSV file name (columns d, sigma_N)"),
                None,
                "fit a table of (d mm, sigma_N MPa) instead of running, relative to the TOML",
                unset="none: run the sizes",
            ),
            "d_a": _key(
                _positive_mm, 12.0, "maximum aggregate size d_a of the law's X = d/d_a, mm"
            ),
            "f_u": _key(
                _number("a positive finite number in MPa", lambda x: x > 0),
                None,
                "reference strength f_u of the law, MPa",
                unset="material.f_t",
            ),
            "props": _key(
                _props,
                1,
                "bend: the paper's matrix property set 1, 2 or 3; material.G_f and "
                "material.f_t default to it",
            ),
            "span_to_depth": _key(
                _positive, SPAN_TO_DEPTH, "bend: span over depth S/d of every beam (the paper: 8/3)"
            ),
            "notch_ratio": _key(
                _ratio, NOTCH_RATIO, "bend: notch depth over beam depth a0/d (the paper: 1/6)"
            ),
            "g": _key(
                _positive,
                None,
                "bend: LEFM geometry factor g(a0/d) of Eq. 11 (dimensionless), with g_prime",
                unset=f"{G_FACTOR} for the paper's geometry, else computed (Guinea et al. 1998)",
            ),
            "g_prime": _key(
                _positive,
                None,
                "bend: its derivative g'(a0/d) of Eq. 12 (dimensionless), with g",
                unset=f"{G_PRIME_FACTOR} for the paper's geometry, else computed",
            ),
            "E": _key(
                _number("a positive finite number in MPa", lambda x: x > 0),
                None,
                "bend: macroscopic Young's modulus E of Eq. 11, MPa",
                unset="measured by the paper's elastic regression on specimen 3A (seed 0) "
                "with the same E_m, E_a, beta, gamma",
            ),
        },
        "paper": {
            "quick": _key(_boolean, False, "the quick set (1A, 1B, 2A, 3A) instead of Table 1"),
        },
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
            "output": frozenset({"dir", "history", "vtk", "vtk_steps"}),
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


def _used_keys(command: str, section: str) -> list[str]:
    keys = COMMANDS[command][section]
    return [k for k in SCHEMA[section] if keys is None or k in keys]


# ---------------------------------------------------------------------------- the config
@dataclass(frozen=True)
class RunConfig:
    """A checked run configuration with every default filled in.

    ``values`` maps each section the command uses to its keys' values (None: an optional key
    left unset). Paths (``specimen.particles``, ``size_effect.table``, ``output.dir``) are
    absolute. ``source`` is the file it came from (None for a mapping or the command line).
    """

    command: str
    values: Mapping[str, Mapping[str, Any]]
    source: Path | None = None
    out_overridden: bool = False

    def __getitem__(self, section: str) -> Mapping[str, Any]:
        return self.values[section]

    @property
    def out_dir(self) -> Path:
        """The output directory (absolute)."""
        return Path(self.values["output"]["dir"])

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Plain nested dict (lists for tuples, strings for paths, None for unset keys)."""
        return {
            section: {k: (list(v) if isinstance(v, tuple) else v) for k, v in keys.items()}
            for section, keys in self.values.items()
        }

    def to_toml(self) -> str:
        """The configuration as TOML, every key of the command with its value, unset
        optional keys as comments, each with its meaning; :func:`loads_config` reads it back
        to an equal configuration."""
        lines = [
            "# partfrac run configuration (resolved: every key, with its default if not given)",
        ]
        for section, keys in self.to_dict().items():
            lines.append("")
            lines.append(f"[{section}]")
            for key, value in keys.items():
                spec = SCHEMA[section][key]
                if value is None:
                    lines.append(f"# {key} = ...  # {spec.doc}; unset: {spec.unset}")
                else:
                    lines.append(f"{key} = {_toml_value(value)}  # {spec.doc}")
        return "\n".join(lines) + "\n"

    def updated(self, section: str, **values: Any) -> RunConfig:
        """A copy with ``values`` set in ``section``, each checked like a run file's."""
        data = {s: dict(k) for s, k in self.values.items()}
        for key, value in values.items():
            if key not in data.get(section, {}):
                raise ConfigError(f"{section}.{key}", "a key of this configuration", key)
            try:
                data[section][key] = SCHEMA[section][key].parse(value)
            except _Bad as bad:
                raise ConfigError(f"{section}.{key}", bad.expected, _shown(value)) from None
        return RunConfig(self.command, _frozen_values(data), self.source, self.out_overridden)

    def with_out(self, out: str | os.PathLike[str]) -> RunConfig:
        """A copy writing into ``out`` (no containment check: the caller chose it)."""
        values = {s: dict(k) for s, k in self.values.items()}
        values["output"]["dir"] = str(Path(out).expanduser().absolute())
        return RunConfig(self.command, _frozen_values(values), self.source, True)


def _frozen_values(values: Mapping[str, Mapping[str, Any]]) -> Mapping[str, Mapping[str, Any]]:
    return MappingProxyType({s: MappingProxyType(dict(k)) for s, k in values.items()})


def _toml_string(text: str) -> str:
    out = ['"']
    escapes = {'"': '\\"', "\\": "\\\\", "\n": "\\n", "\t": "\\t", "\r": "\\r"}
    for ch in text:
        if ch in escapes:
            out.append(escapes[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    out.append('"')
    return "".join(out)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)  # shortest round trip; TOML reads 1e-10, inf, nan
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"value: cannot write {type(value).__name__} to TOML")


# ---------------------------------------------------------------------------- loading
def _suggest(name: str, options: list[str]) -> str:
    near = difflib.get_close_matches(name, options, n=1, cutoff=0.5)
    if not near:
        lowered = {o.lower(): o for o in options}
        near = [lowered[name.lower()]] if name.lower() in lowered else []
    return f"did you mean {near[0]!r}?" if near else ""


def _shown(value: Any) -> str:
    """``value`` as written in TOML where it can be (``true``, ``"x"``, ``[1, 2]``)."""
    try:
        text = _toml_value(value)
    except (TypeError, RecursionError):
        text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def config_from_dict(
    data: Mapping[str, Any],
    *,
    base_dir: str | os.PathLike[str] | None = None,
    out: str | os.PathLike[str] | None = None,
    source: str | os.PathLike[str] | None = None,
    name: str | None = None,
) -> RunConfig:
    """Check a configuration given as nested mappings (as parsed from TOML).

    Parameters
    ----------
    data
        ``{section: {key: value}}``; None as a value means "unset" (the default).
    base_dir
        Folder that relative paths are read from and that ``output.dir`` must stay inside
        (default: the current directory).
    out
        Output directory chosen by the caller: replaces ``output.dir``, no containment check.
    source
        Name of the file shown in error messages.
    name
        Stem of the default output directory ``runs/<name>`` (default: the command).

    Raises
    ------
    ConfigError
        Naming the key (dotted path), what was expected and what was received.
    """
    src = None if source is None else os.fspath(source)

    def fail(key: str | None, expected: str, got: Any, hint: str = "") -> ConfigError:
        return ConfigError(key, expected, "nothing" if got is None else _shown(got), src, hint)

    if not isinstance(data, Mapping):
        raise fail(None, "a table of sections such as [run], [specimen]", data)
    sections = list(SCHEMA)
    for section in data:
        if not isinstance(section, str) or section not in SCHEMA:
            raise fail(
                str(section),
                f"a known section ({', '.join(sections)})",
                section,
                _suggest(str(section), sections),
            )
    run_table = data.get("run", {})
    if run_table is None:
        run_table = {}
    if not isinstance(run_table, Mapping):
        raise fail("run", "a table [run]", run_table)
    command = "tension"
    if run_table.get("command") is not None:
        try:
            command = SCHEMA["run"]["command"].parse(run_table["command"])
        except _Bad as bad:
            raise fail("run.command", bad.expected, run_table["command"]) from None
    used = COMMANDS[command]
    values: dict[str, dict[str, Any]] = {}
    for section in used:
        table = data.get(section, {})
        if table is None:
            table = {}
        if not isinstance(table, Mapping):
            raise fail(section, f"a table [{section}] of keys", table)
        known = list(SCHEMA[section])
        allowed = _used_keys(command, section)
        for key in table:
            if not isinstance(key, str) or key not in SCHEMA[section]:
                raise fail(
                    f"{section}.{key}",
                    f"a key of [{section}] ({', '.join(known)})",
                    key,
                    _suggest(str(key), known),
                )
            if key not in allowed:
                raise fail(
                    f"{section}.{key}",
                    f"a key that command {command!r} uses ([{section}]: {', '.join(allowed)})",
                    key,
                )
        parsed: dict[str, Any] = {}
        for key in allowed:
            spec = SCHEMA[section][key]
            raw = table.get(key)
            if raw is None:
                parsed[key] = spec.default
                continue
            try:
                parsed[key] = spec.parse(raw)
            except _Bad as bad:
                raise fail(f"{section}.{key}", bad.expected, raw) from None
        values[section] = parsed
    for section in data:
        if section not in used and data[section] not in (None, {}):
            raise fail(
                section,
                f"a section that command {command!r} uses ({', '.join(used)})",
                section,
            )
    base = Path.cwd() if base_dir is None else Path(base_dir)
    base = base.absolute()
    _cross_checks(command, values, fail)
    _test_defaults(command, data, values, fail)
    _resolve_paths(values, base, out, name or command, fail)
    return RunConfig(
        command, _frozen_values(values), None if src is None else Path(src), out is not None
    )


def _cross_checks(
    command: str, values: dict[str, dict[str, Any]], fail: Callable[..., ConfigError]
) -> None:
    spec = values.get("specimen")
    if spec is not None:
        given = [k for k in ("particles", "diameters") if spec.get(k) is not None]
        if len(given) > 1:
            raise fail(
                "specimen.particles",
                "either particles (a file) or diameters (a gradation), not both",
                spec["particles"],
            )
        if spec.get("particles") is not None and spec.get("name") is not None:
            raise fail("specimen.name", "no paper name together with particles", spec["name"])
        if spec.get("diameters") is not None:
            if spec.get("name") is not None:
                raise fail("specimen.name", "no paper name together with diameters", spec["name"])
            for key in ("depth", "length"):
                if spec.get(key) is None:
                    raise fail(
                        f"specimen.{key}",
                        f"the specimen {key} in mm (a gradation is packed in depth x length)",
                        None,
                    )
            f, c = spec.get("fractions"), spec.get("counts")
            if (f is None) == (c is None):
                raise fail(
                    "specimen.fractions",
                    "exactly one of fractions or counts with diameters",
                    f if f is not None else c,
                )
            n = len(spec["diameters"])
            which, got = ("fractions", f) if f is not None else ("counts", c)
            assert got is not None
            if len(got) != n:
                raise fail(f"specimen.{which}", f"{n} values, one per diameter", list(got))
            if f is not None and sum(f) >= 1:
                raise fail("specimen.fractions", "fractions summing to less than 1", list(f))
        else:
            for key in ("fractions", "counts"):
                if spec.get(key) is not None:
                    raise fail(f"specimen.{key}", "only with diameters", list(spec[key]))
            if spec.get("particles") is None:
                for key in ("depth", "length"):
                    if spec.get(key) is not None:
                        raise fail(
                            f"specimen.{key}",
                            "no size for a paper specimen (it has its own); "
                            "depth and length go with particles or diameters",
                            spec[key],
                        )
                if "name" in spec and spec["name"] is None:
                    spec["name"] = "1A"
    material = values.get("material")
    if material is not None and material.get("E_a") is None and "E_m" in material:
        if not carried(AGGREGATE_TO_MATRIX * material["E_m"]):
            raise fail(
                "material.E_m",
                f"a modulus in MPa whose default E_a = 6 E_m is of {MAGNITUDE_TEXT} (or give E_a)",
                material["E_m"],
            )
    control = values.get("control")
    loading = values.get("loading") or {}
    gauge = loading.get("gauge")
    if gauge is not None and not (len(gauge) == 2 and gauge[0] < gauge[1]):
        raise fail("loading.gauge", "two positions x_a < x_b in mm", list(gauge))
    if control is not None and control.get("control") == "opening" and command != "tension":
        raise fail(
            "control.control", "'opening' only for tension (the beams have 'cmod')", "opening"
        )
    if control is not None and control.get("control") == "cmod" and command == "tension":
        raise fail(
            "control.control", "'cmod' only for notched beams (tension has 'opening')", "cmod"
        )
    if control is not None and control.get("max_step") is not None:
        limit = control.get("max_displacement")
        if limit is not None and control["max_step"] > limit:
            raise fail(
                "control.max_step",
                f"an increment no larger than control.max_displacement = {limit!r} mm",
                control["max_step"],
            )


#: Keys of [size_effect] that only a study of notched beams (test = "bend") uses.
_BEND_ONLY = ("props", "span_to_depth", "notch_ratio", "g", "g_prime", "E")


def _test_defaults(
    command: str,
    data: Mapping[str, Any],
    values: dict[str, dict[str, Any]],
    fail: Callable[..., ConfigError],
) -> None:
    """Defaults that depend on the test: the sizes of a size-effect study, and the matrix of
    a beam (``material.G_f`` and ``material.f_t`` from the paper's property set unless
    given)."""
    props: int | None = None
    if command == "bend":
        props = values["beam"]["props"]
    se = values.get("size_effect")
    if command == "size-effect" and se is not None:
        raw = data.get("size_effect") or {}
        bend = se["test"] == "bend"
        if not bend:
            for key in _BEND_ONLY:  # a default value written back by the dump is fine
                if raw.get(key) is not None and se[key] != SCHEMA["size_effect"][key].default:
                    raise fail(f"size_effect.{key}", "a key of test = 'bend' only", raw[key])
        if se["sizes"] is None:
            se["sizes"] = PAPER_DEPTHS if bend else SIZE_EFFECT_SPECIMENS
        else:
            kind = float if bend else str
            wrong = [v for v in se["sizes"] if not isinstance(v, kind)]
            if wrong:
                what = "beam depths in mm" if bend else "paper specimen names"
                raise fail("size_effect.sizes", f"{what} for test = {se['test']!r}", wrong[0])
            if len(set(se["sizes"])) != len(se["sizes"]):
                raise fail("size_effect.sizes", "each size once", list(se["sizes"]))
        repeated = duplicates(se["seeds"])
        if repeated:  # a realisation counted twice would weigh double in the fit
            raise fail(
                "size_effect.seeds",
                "each seed once (a repeated seed repeats the same realisation)",
                list(se["seeds"]),
                f"repeated: {', '.join(map(str, repeated))}",
            )
        if (se["g"] is None) != (se["g_prime"] is None):
            missing = "g_prime" if se["g_prime"] is None else "g"
            raise fail(f"size_effect.{missing}", "g and g_prime together", None)
        if bend:
            props = se["props"]
    if props is not None and "material" in values:
        raw_m = data.get("material") or {}
        G_f, f_t = BEAM_PROPERTY_SETS[props]
        if raw_m.get("G_f") is None:
            values["material"]["G_f"] = G_f
        if raw_m.get("f_t") is None:
            values["material"]["f_t"] = f_t


def _resolve_paths(
    values: dict[str, dict[str, Any]],
    base: Path,
    out: str | os.PathLike[str] | None,
    name: str,
    fail: Callable[..., ConfigError],
) -> None:
    for section, key in (("specimen", "particles"), ("size_effect", "table")):
        if section in values and values[section].get(key) is not None:
            values[section][key] = str(base / Path(values[section][key]).expanduser())
    output = values["output"]
    if out is not None:
        output["dir"] = str(Path(out).expanduser().absolute())
        return
    given = output.get("dir")
    rel = Path(given).expanduser() if given is not None else Path("runs") / name  # ~: home
    target = (base / rel).resolve()
    root = base.resolve()
    if not target.is_relative_to(root):
        raise fail(
            "output.dir",
            f"a directory inside {root} (the TOML file's folder; no '..', absolute path or "
            "link leading out of it; pass --out to write elsewhere)",
            given,
        )
    output["dir"] = str(target)


def loads_config(
    text: str,
    *,
    base_dir: str | os.PathLike[str] | None = None,
    out: str | os.PathLike[str] | None = None,
    source: str = "<string>",
    name: str | None = None,
) -> RunConfig:
    """Parse and check a TOML string (see :func:`config_from_dict`)."""
    if not isinstance(text, str):
        raise ConfigError(None, "TOML text", _shown(text), source)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(None, f"invalid TOML: {exc}", None, source) from None
    except RecursionError:
        raise ConfigError(None, "invalid TOML: nested too deeply", None, source) from None
    return config_from_dict(data, base_dir=base_dir, out=out, source=source, name=name)


def load_config(
    path: str | os.PathLike[str], *, out: str | os.PathLike[str] | None = None
) -> RunConfig:
    """Read and check a TOML run file. Relative paths in it are read from its folder, and
    ``output.dir`` (default ``runs/<file name>``) must stay inside that folder unless ``out``
    overrides it.

    Only a regular file of at most :data:`MAX_BYTES` (1 MiB) is read
    (:func:`partfrac.io.files.read_bytes`): a FIFO, a device or a larger file is refused at
    once. A UTF-8 byte order mark is skipped.

    Raises
    ------
    ConfigError
        The file is missing, not a regular file, too large, or not UTF-8 TOML, or a key is
        unknown, of the wrong type or out of range (naming the key, the expected and the
        received value).
    """
    from partfrac.errors import InputFileError
    from partfrac.io.files import read_bytes

    p = Path(path)
    try:
        raw = read_bytes(p, max_bytes=MAX_BYTES, what="run file")
    except FileNotFoundError:
        raise ConfigError(None, "no such run file", None, str(p)) from None
    except IsADirectoryError:
        raise ConfigError(None, "expected a TOML run file, got a directory", None, str(p)) from None
    except InputFileError as exc:  # not a regular file, or too large
        raise ConfigError(None, str(exc).removeprefix(f"{p}: "), None, str(p)) from None
    except OSError as exc:
        raise ConfigError(None, f"cannot be read ({exc.strerror})", None, str(p)) from None
    try:
        text = raw.decode("utf-8-sig")  # a byte order mark is skipped
    except UnicodeDecodeError as exc:
        raise ConfigError(None, f"expected UTF-8 TOML text ({exc.reason})", None, str(p)) from None
    return loads_config(text, base_dir=p.parent, out=out, source=str(p), name=p.stem)

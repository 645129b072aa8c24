"""The keys of an ensemble case file, declared as a run file's are.

:data:`ENSEMBLE` (``[ensemble]``), :data:`CONTROL` (``[ensemble.control]``),
:data:`BOOTSTRAP` (``[ensemble.bootstrap]``) and :data:`PROPS` (each table of
``ensemble.props``), each key with its parser (:mod:`partfrac.config.values`) and its flag or
``file_only``; ``--seeds``, ``--seed-mode`` and ``--figures`` of ``partfrac ensemble`` are the
flags of ``ensemble.seeds``, ``ensemble.seed_mode`` and ``ensemble.figures``. The case itself
is :mod:`partfrac.config.ensemble_case`. Units: mm, MPa, N/mm.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Any

from partfrac.config.keys import Flag, Key, key
from partfrac.config.seeds import SEED_MODES, seed_items
from partfrac.config.values import (
    BadValue,
    EnsembleCaseError,
    boolean,
    integer,
    is_number,
    number,
)
from partfrac.paper import MAX_AGGREGATE
from partfrac.validation import MAGNITUDE_TEXT, SEED_EXPECTED, carried, is_seed

__all__ = [
    "BOOTSTRAP",
    "CASE_SCHEMA",
    "CONTROL",
    "CONTROL_KEYS",
    "ENSEMBLE",
    "NOT_YET",
    "PROPS",
    "PROPS_KEYS",
    "RENAMED",
    "parsed",
]


# ---------------------------------------------------------------------------- parsers
def _exactly(options: tuple[Any, ...], expected: str) -> Callable[[Any], Any]:
    """One of ``options``, exactly as written (no case folding)."""

    def parse(value: Any) -> Any:
        if not (isinstance(value, str) and value in options):
            raise BadValue(expected)
        return value

    return parse


def _seed_number(value: Any) -> Any:
    """A seed, an integer in [0, 2**64) (numpy's integers too), returned as given."""
    if not is_seed(value):
        raise BadValue(SEED_EXPECTED)
    return value


def _positive(expected: str) -> Callable[[Any], float]:
    """A positive finite number (of any magnitude)."""

    def parse(value: Any) -> float:
        if not (is_number(value) and math.isfinite(value) and value > 0):
            raise BadValue(expected)
        return float(value)

    return parse


def _finite(value: Any) -> float:
    """A finite number of the magnitudes the model carries (its range is SolverOptions')."""
    try:
        ok = is_number(value) and math.isfinite(value)
    except OverflowError:  # an integer beyond the float range
        ok = False
    if not ok:
        raise BadValue("a finite number")
    if not carried(float(value)):
        raise BadValue(f"a finite number of {MAGNITUDE_TEXT}")
    return float(value)


def _in_case(value: Any) -> Any:
    """A value checked by :class:`EnsembleCase` itself (a list, a table of tables)."""
    return value


def parsed(spec: Key, name: str, value: Any, source: str | None) -> Any:
    """``value`` parsed by the key ``spec`` (dotted ``name``), or an
    :class:`EnsembleCaseError` naming the key, what was expected and what was received."""
    try:
        return spec.parse(value)
    except BadValue as bad:
        raise EnsembleCaseError(name, bad.expected, value, source) from None


# ---------------------------------------------------------------------------- the keys
_PROPS_DEFAULT = "that of partfrac.specimens.direct_tension"
_CONTROL_DEFAULT = "that of partfrac.solvers.events.SolverOptions"


def _props_key(unit: str, doc: str, unset: str = _PROPS_DEFAULT) -> Key:
    return key(
        number(f"a positive finite number in {unit}", lambda x: x > 0),
        None,
        doc,
        unset=unset,
        file_only=True,
    )


#: Each table of ``ensemble.props``: keywords of :func:`partfrac.specimens.direct_tension`
#: (their defaults are its own).
PROPS: Mapping[str, Key] = MappingProxyType(
    {
        "G_f": _props_key("N/mm", "fracture energy of the matrix layer G_f, N/mm"),
        "f_t": _props_key("MPa", "tensile strength of the matrix f_t, MPa"),
        "E_m": _props_key("MPa", "Young's modulus of the matrix E_m, MPa"),
        "E_a": _props_key(
            "MPa (default 6 E_m)", "Young's modulus of the particles E_a, MPa", "6 E_m"
        ),
        "unloading": key(
            _exactly(("parallel", "secant"), "'parallel' or 'secant'"),
            None,
            "unloading of a softened strut: parallel (paper) or secant",
            unset=_PROPS_DEFAULT,
            file_only=True,
        ),
        "beta": _props_key("dimensionless", "influence-zone factor beta"),
        "gamma": _props_key("dimensionless", "particle-segment factor gamma"),
        "thickness": _props_key("mm", "thickness b, mm"),
        "grip_width": _props_key(
            "mm (default beta r_max)", "width of each rigid grip band, mm", "beta r_max"
        ),
    }
)


def _control_key(doc: str) -> Key:
    return key(_finite, None, doc, unset=_CONTROL_DEFAULT, file_only=True)


#: ``[ensemble.control]``: keywords of :func:`partfrac.run` (their defaults are
#: :class:`~partfrac.solvers.events.SolverOptions`').
CONTROL: Mapping[str, Key] = MappingProxyType(
    {
        "stop_fraction": _control_key("stop once the load has fallen to this fraction of the peak"),
        "max_displacement": _control_key("or stop at this load-point displacement, mm"),
        "max_step": _control_key("largest load-point displacement increment of a step, mm"),
        "tol": _control_key("relative equilibrium residual accepted at the end of a step"),
        "allow_snapback": key(
            boolean,
            None,
            "follow the equilibrium path through snapbacks",
            unset=_CONTROL_DEFAULT,
            file_only=True,
        ),
        "max_steps": key(
            integer("a positive integer", lambda n: n >= 1),
            None,
            "most steps of one run",
            unset=_CONTROL_DEFAULT,
            file_only=True,
        ),
        "driver": key(
            _exactly(("auto", "events", "steps"), "'auto', 'events' or 'steps'"),
            None,
            "auto (events for 2D and 3D up to 3000 particles, steps above), events (exact, one "
            "step per strut event) or steps (finite steps)",
            unset=_CONTROL_DEFAULT,
            file_only=True,
        ),
        "steps_per_crack": _control_key(
            "steps driver: steps to dissipate the fracture energy of one cross-section"
        ),
    }
)

#: ``[ensemble.bootstrap]``: the resamples of the size effect fit.
BOOTSTRAP: Mapping[str, Key] = MappingProxyType(
    {
        "n_resamples": key(
            integer("an integer in [1, 100000]", lambda n: 1 <= n <= 100_000),
            1000,
            "number of bootstrap resamples of the size effect fit",
            file_only=True,
        ),
        "seed": key(
            _seed_number,
            None,
            "seed of the bootstrap; property set j uses default_rng([seed, j])",
            unset="root_seed",
            file_only=True,
        ),
    }
)

#: ``[ensemble]``, in the order of its messages.
ENSEMBLE: Mapping[str, Key] = MappingProxyType(
    {
        "test": key(
            _exactly(("tension",), "'tension'"),
            "tension",
            "the test: tension (direct tension; bend is not implemented yet)",
            file_only=True,
        ),
        "sizes": key(
            _in_case, ("1A",), "paper specimen names 1A-1D, 2A, 2B, 3A, each once", file_only=True
        ),
        "root_seed": key(
            _seed_number,
            0,
            "the SeedSequence every packing is spawned from with seed_mode = 'spawn'",
            file_only=True,
        ),
        "seeds": key(
            seed_items,
            None,
            "seeds: '0-99', '0 1 2', '0-9,20-29', '0-9 20-29' or a list of integers",
            unset="given to run_ensemble (--seeds)",
            flag=Flag(
                "--seeds",
                "seeds: 0 1 2, 0-99, 0-9,20-29 or 0-9 20-29 (ranges include both ends; "
                "default: seeds in the case)",
                nargs="+",
                metavar="SEEDS",
            ),
        ),
        "seed_mode": key(
            _exactly(SEED_MODES, "'direct' or 'spawn'"),
            "direct",
            "direct (realisation seed N packs with default_rng(N), as partfrac tension --seed "
            "N) or spawn (children of root_seed)",
            flag=Flag(
                "--seed-mode",
                "direct: realisation seed N is the packing of partfrac tension --seed N; spawn: "
                "packings from the children of the case's root_seed (default: the case's "
                "seed_mode, else direct)",
                choices=SEED_MODES,
                default=None,
            ),
        ),
        "props": key(
            _in_case,
            ({},),
            "property sets: tables of the keys of PROPS ({} is the paper's material)",
            file_only=True,
        ),
        "d_a": key(
            _positive("a positive number in mm"),
            MAX_AGGREGATE,
            "maximum aggregate size d_a of the law's X = d/d_a, mm",
            file_only=True,
        ),
        "f_u": key(
            _positive("a positive number in MPa"),
            None,
            "reference strength f_u of the law, MPa",
            unset="each property set's f_t",
            file_only=True,
        ),
        "figures": key(
            boolean,
            False,
            "also draw curve.png and cracks.png of every realisation",
            flag=Flag(
                "--figures",
                "also draw curve.png and cracks.png of every realisation (about 0.3 s each)",
                action="store_true",
            ),
        ),
        "control": key(_in_case, {}, "the table [ensemble.control] (CONTROL)", file_only=True),
        "bootstrap": key(
            _in_case, {}, "the table [ensemble.bootstrap] (BOOTSTRAP)", file_only=True
        ),
    }
)

#: The tables of a case file, by their dotted names (``ensemble.props`` is a list of
#: :data:`PROPS` tables).
CASE_SCHEMA: Mapping[str, Mapping[str, Key]] = MappingProxyType(
    {
        "ensemble": ENSEMBLE,
        "ensemble.control": CONTROL,
        "ensemble.bootstrap": BOOTSTRAP,
        "ensemble.props": PROPS,
    }
)

#: Keys of a property set (keywords of :func:`partfrac.specimens.direct_tension`).
PROPS_KEYS: tuple[str, ...] = tuple(PROPS)
#: Keys of ``[ensemble.control]`` (keywords of :func:`partfrac.run`).
CONTROL_KEYS: tuple[str, ...] = tuple(CONTROL)
#: Tests named in ``ensemble.test`` that are not implemented yet, with what they are.
NOT_YET = {"bend": "notched three-point bend"}
#: Keys of ``[ensemble]`` under their former names: still read, with a warning.
RENAMED = {"seeding": "seed_mode"}

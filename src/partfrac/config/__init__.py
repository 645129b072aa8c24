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
keys (:data:`SCHEMA`) drives validation, defaults, the dump, the README table and the
command-line flags: each key declares the flag that sets it (or that it is file-only).

Paths. ``specimen.particles`` and ``size_effect.table`` are read relative to the folder of
the TOML file. ``output.dir`` is resolved relative to that folder too and must stay inside it
(checked with :meth:`pathlib.Path.resolve` and :meth:`~pathlib.PurePath.is_relative_to`, so
neither ``..`` nor an absolute path nor a symbolic link can take the output elsewhere),
unless the caller overrides it (``partfrac run case.toml --out DIR``). A leading ``~`` in
either is the user's home folder; ``output.dir = "~/x"`` must still lie inside the TOML
file's folder (a run file from elsewhere cannot write into the home folder by naming it).

The package: :mod:`~partfrac.config.values` (the error and the value parsers),
:mod:`~partfrac.config.keys` (a key and its flag), the key tables
:mod:`~partfrac.config.sections_specimen`, :mod:`~partfrac.config.sections_model`,
:mod:`~partfrac.config.sections_study`, :mod:`~partfrac.config.schema` (the sections and the
commands), :mod:`~partfrac.config.run_config` (:class:`RunConfig` and its TOML),
:mod:`~partfrac.config.loading` (reading and checking), and the ensemble case file
(:mod:`~partfrac.config.ensemble_case`, its keys :mod:`~partfrac.config.case_keys`, and
:mod:`~partfrac.config.seeds`: the one syntax of every seed list, ``0 1 2``, ``0-9``,
``0-9,20-29``, and the realisations).
"""

from partfrac.config.ensemble_case import (
    CASE_MAX_BYTES,
    CASE_SCHEMA,
    CONTROL_KEYS,
    PROPS_KEYS,
    EnsembleCase,
    load_case,
)
from partfrac.config.keys import Flag, FlagVariant, Key
from partfrac.config.loading import config_from_dict, load_config, loads_config
from partfrac.config.run_config import RunConfig
from partfrac.config.schema import (
    COMMAND_NAMES,
    COMMANDS,
    FLAG_OF,
    MAX_BYTES,
    SCHEMA,
    flag_of,
    key_of,
    used_keys,
)
from partfrac.config.seeds import (
    SEED_MODES,
    SEEDS_EXPECTED,
    Realisation,
    parse_seeds,
    read_seeds,
    realisations,
    seed_items,
    seeds_of,
)
from partfrac.config.values import (
    BEAM_PROPERTY_SETS,
    ConfigDeprecationWarning,
    ConfigError,
    EnsembleCaseError,
    Said,
)

__all__ = [
    "BEAM_PROPERTY_SETS",
    "CASE_MAX_BYTES",
    "CASE_SCHEMA",
    "COMMANDS",
    "COMMAND_NAMES",
    "CONTROL_KEYS",
    "FLAG_OF",
    "MAX_BYTES",
    "PROPS_KEYS",
    "SCHEMA",
    "SEEDS_EXPECTED",
    "SEED_MODES",
    "ConfigDeprecationWarning",
    "ConfigError",
    "EnsembleCase",
    "EnsembleCaseError",
    "Flag",
    "FlagVariant",
    "Key",
    "Realisation",
    "RunConfig",
    "Said",
    "config_from_dict",
    "flag_of",
    "key_of",
    "load_case",
    "load_config",
    "loads_config",
    "parse_seeds",
    "read_seeds",
    "realisations",
    "seed_items",
    "seeds_of",
    "used_keys",
]

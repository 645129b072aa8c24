"""The ``partfrac`` argument parser, generated from the configuration schema.

Each command lists its arguments in order (:data:`LAYOUTS`): a dotted configuration key
(``"material.G_f"``, or an ensemble case's ``"ensemble.seeds"``), whose flag, type, choices
and help come from the key's :class:`~partfrac.config.Flag`, or the name of a pure
command-line switch (:data:`~partfrac.cli.switches.SWITCHES`). The parsed arguments carry
``flag_keys``, the (attribute, dotted key) pairs of the command's flags, and
:func:`flag_values` turns them into the ``{section: {key: value}}`` mapping of
:func:`partfrac.config.config_from_dict`: a flag and its key cannot disagree.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

from partfrac.cli.switches import SWITCHES
from partfrac.config import Flag, key_of
from partfrac.config.values import warn_renamed
from partfrac.runs.errors import InputError

if TYPE_CHECKING:
    from partfrac.config import RunConfig

__all__ = [
    "COMMAND_TEXTS",
    "LAYOUTS",
    "Arg",
    "DeprecatedFlag",
    "OneOf",
    "Parser",
    "add_layout",
    "build_parser",
    "config_from_flags",
    "flag_of_key",
    "flag_values",
]


class Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors raise :class:`InputError` instead of exiting,
    and that takes flags only as written in full (no abbreviations: ``--thick`` is not
    ``--thickness``, so a flag added later never changes what an old command line means)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs["allow_abbrev"] = False
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        raise InputError(f"{message} (see {self.prog} --help)")


@dataclass(frozen=True)
class Arg:
    """One argument of a command: a dotted key (``material.G_f``) or a switch's name
    (``quiet``), in the argument group ``group`` (None: the command's options)."""

    ref: str
    group: str | None = None
    required: bool = False


@dataclass(frozen=True)
class OneOf:
    """Arguments of which a command line may give one at most."""

    args: tuple[Arg, ...]


Item = Arg | OneOf

_MATERIAL = "material and model"
_SOLVER = "solver"
_OUTPUT = "output"
_BEAM = "beam (defaults: the paper's geometry)"
_BEND_STUDY = "notched beams (--test bend)"
_ENGINE = "parallel runs"


def _group(group: str, *refs: str) -> tuple[Arg, ...]:
    return tuple(Arg(ref, group) for ref in refs)


_MATERIAL_ARGS = _group(
    _MATERIAL,
    "material.G_f",
    "material.f_t",
    "material.E_m",
    "material.E_a",
    "material.unloading",
    "material.beta",
    "material.gamma",
    "material.thickness",
)
_SOLVER_ARGS = _group(
    _SOLVER,
    "control.stop_fraction",
    "control.max_displacement",
    "control.max_step",
    "control.tol",
    "control.driver",
    "control.steps_per_crack",
)
_SPECIMEN_ARGS = (
    Arg("specimen.dim"),
    OneOf((Arg("specimen.name"), Arg("specimen.particles"))),
    Arg("specimen.seed"),
    Arg("specimen.depth"),
    Arg("specimen.length"),
)
_OUT = Arg("output.dir", required=True)
_ENGINE_ARGS = _group(_ENGINE, "workers", "scheduler", "retries")

#: The arguments of each command, in the order of ``--help``.
LAYOUTS: Mapping[str, tuple[Item, ...]] = {
    "generate": (
        Arg("specimen.name"),
        Arg("specimen.seed"),
        Arg("specimen.dim"),
        Arg("csv_out"),
        Arg("quiet"),
    ),
    "tension": (
        *_SPECIMEN_ARGS,
        _OUT,
        *_MATERIAL_ARGS,
        Arg("loading.grip_width", _MATERIAL),
        *_SOLVER_ARGS,
        Arg("control.control"),
        Arg("loading.gauge"),
        *_group(
            _OUTPUT,
            "output.vtk",
            "output.vtk_steps",
            "output.figure_format",
            "output.checkpoint_every",
        ),
        Arg("quiet"),
        Arg("run.max_memory"),
    ),
    "bend": (
        *_group(
            _BEAM,
            "beam.depth",
            "beam.props",
            "specimen.seed",
            "specimen.particles",
            "beam.span",
            "beam.overhang",
            "beam.notch_depth",
            "beam.pad_width",
            "beam.hybrid",
            "beam.region_width",
            "beam.truss_spacing",
        ),
        _OUT,
        *_MATERIAL_ARGS,
        *_SOLVER_ARGS,
        Arg("control.control"),
        *_group(_OUTPUT, "output.vtk", "output.vtk_steps", "output.figure_format"),
        Arg("quiet"),
        Arg("run.max_memory"),
    ),
    "elastic": (
        *_SPECIMEN_ARGS,
        _OUT,
        *_MATERIAL_ARGS,
        Arg("loading.grip_width", _MATERIAL),
        Arg("control.max_displacement", _SOLVER),
        Arg("quiet"),
        Arg("run.max_memory"),
    ),
    "size-effect": (
        Arg("size_effect.test"),
        Arg("size_effect.sizes"),
        Arg("size_effect.seeds"),
        Arg("size_effect.table"),
        Arg("size_effect.d_a"),
        Arg("size_effect.f_u"),
        _OUT,
        *_MATERIAL_ARGS,
        Arg("loading.grip_width", _MATERIAL),
        *_SOLVER_ARGS,
        Arg("control.control"),
        *_group(
            _BEND_STUDY,
            "size_effect.props",
            "size_effect.span_to_depth",
            "size_effect.notch_ratio",
            "size_effect.g",
            "size_effect.g_prime",
            "size_effect.E",
        ),
        Arg("quiet"),
        *_ENGINE_ARGS,
        Arg("run.max_memory"),
    ),
    "ensemble": (
        Arg("case_file"),
        Arg("ensemble.seeds"),
        Arg("ensemble.seed_mode"),
        Arg("ensemble_out"),
        *_ENGINE_ARGS,
        Arg("ensemble.figures"),
        Arg("quiet"),
    ),
    "paper": (_OUT, Arg("paper.quick"), Arg("quiet")),
    "run": (
        Arg("run_file"),
        Arg("output.dir"),
        Arg("resume"),
        Arg("dump_config"),
        Arg("output.vtk"),
        Arg("quiet"),
        Arg("run.max_memory"),
    ),
}

#: The one-line help and the description of each command.
COMMAND_TEXTS: Mapping[str, tuple[str, str]] = {
    "generate": (
        "pack a paper specimen's particles and write them to a CSV file (x,y,r in mm)",
        "Random sequential addition of the paper's Table 1 gradation.",
    ),
    "tension": (
        "direct tension between rigid grips; writes curve.csv, summary.json, "
        "particles.csv, history.h5, curve.png, cracks.png, vtk/",
        "Load an unnotched specimen in direct tension under displacement control until the "
        "load falls to --stop-fraction of the peak. Units: mm, N, MPa, N/mm. A stopped run "
        "goes on with: partfrac run --resume DIR.",
    ),
    "bend": (
        "notched three-point bend through rigid pads; writes curve.csv (u, cmod, P), "
        "summary.json, particles.csv, history.h5, curve.png, cracks.png, vtk/",
        "Load a notched beam (span 8d/3, notch d/6 as a line, overhang d/12 by default) in "
        "three-point bending through short rigid pads until the load falls to "
        "--stop-fraction of the peak. Units: mm, N, MPa, N/mm.",
    ),
    "elastic": (
        "E and nu by the paper's regression (Fig. 11); writes summary.json, elastic_regression.png",
        "Load a specimen in direct tension by a small displacement (elastic range) and "
        "regress the nodal displacements: E = sigma_x / eps_x, nu = -eps_y / eps_x. "
        "Units: mm, N, MPa.",
    ),
    "size-effect": (
        "run sizes x seeds and fit Bažant's size effect law (Fig. 4), or fit a table "
        "of (d, sigma_N); writes fit.json, regression.png, size_effect.png",
        "Run every paper size with every seed and fit sigma_N = B f_u / sqrt(1 + d/d0) "
        "by the regression Y = A X + C (X = d/d_a, Y = (f_u/sigma_N)^2); or, with "
        "--table, fit your own (d, sigma_N) table. Units: mm, MPa.",
    ),
    "ensemble": (
        "sizes x property sets x seeds on a process pool or a Dask cluster: statistics and "
        "the size effect fit with bootstrap intervals",
        "Run the realisations of a study described by a TOML case file ([ensemble] table) "
        "on a local process pool (--workers) or an existing Dask cluster (--scheduler). "
        "Realisation seed N packs as partfrac tension --seed N (--seed-mode spawn: children "
        "of the case's root_seed); the results do not depend on the engine or the number of "
        "workers. Units: mm, N, MPa, N/mm.",
    ),
    "paper": (
        "regenerate the paper's direct-tension study (Table 1, Figs. 3-11) and write report.md",
        "Runs 1A-1D, 2A-2B, 3A (or, with --quick, 1A, 1B, 2A, 3A) with the paper's "
        "material, fits the size effect law, measures E and nu on 3A, draws the figures "
        "and writes report.md beside the paper's numbers.",
    ),
    "run": (
        "run any command from a TOML run file; --resume a stopped run; --dump-config",
        "Run the command of a TOML run file ([run] command = ...). Relative paths are "
        "read from the file's folder; the output directory ([output] dir) must lie inside "
        "that folder unless --out is given.",
    ),
}


def flag_of_key(dotted: str) -> Flag:
    """The flag of a dotted key (``material.G_f``: ``--g-f``).

    Raises
    ------
    KeyError
        ``dotted`` is no key of the schema, or a file-only one.
    """
    flag = key_of(dotted).flag
    if flag is None:
        raise KeyError(f"{dotted}: a file-only key has no flag")
    return flag


class DeprecatedFlag(argparse.Action):
    """A former name of a flag (``--Gf``): stores its value where the flag does (``--g-f``),
    with a :class:`~partfrac.config.ConfigDeprecationWarning` naming the new name (shown by
    ``partfrac`` as one line on stderr). Hidden from the help."""

    def __init__(self, option_strings: Sequence[str], dest: str, *, new: str, **kwargs: Any):
        super().__init__(option_strings, dest, **kwargs)
        self.new = new

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: Any,
        option_string: str | None = None,
    ) -> None:
        warn_renamed(option_string or self.option_strings[0], self.new)
        setattr(namespace, self.dest, values)


def _add(
    target: Any, parser: Any, command: str, arg: Arg, keyed: list[tuple[str, str]]
) -> argparse.Action:
    if arg.ref in SWITCHES:
        switch = SWITCHES[arg.ref]
        kwargs = switch.kwargs_of(command)
        if arg.required:
            kwargs["required"] = True
        return target.add_argument(*switch.names, **kwargs)  # type: ignore[no-any-return]
    use = flag_of_key(arg.ref).use(command, key_of(arg.ref).default)
    kwargs = dict(use.kwargs)
    if arg.required:
        kwargs["required"] = True
    action = target.add_argument(use.name, **kwargs)
    keyed.append((action.dest, arg.ref))
    for alias in use.aliases:  # on the parser: hidden, and in no group of the help
        same = {k: v for k, v in use.kwargs.items() if k in ("type", "nargs", "choices")}
        parser.add_argument(
            alias,
            action=DeprecatedFlag,
            new=use.name,
            dest=action.dest,
            default=argparse.SUPPRESS,
            help=argparse.SUPPRESS,
            **same,
        )
    return action  # type: ignore[no-any-return]


def add_layout(parser: argparse.ArgumentParser, command: str, items: Sequence[Item]) -> None:
    """Add the arguments ``items`` of ``command`` to ``parser`` (argument groups made in the
    order first named), and the ``flag_keys`` default: the (attribute, dotted key) pairs."""
    groups: dict[str | None, Any] = {None: parser}
    keyed: list[tuple[str, str]] = []

    def group(title: str | None) -> Any:
        if title not in groups:
            groups[title] = parser.add_argument_group(title)
        return groups[title]

    for item in items:
        if isinstance(item, OneOf):
            exclusive = group(item.args[0].group).add_mutually_exclusive_group()
            for arg in item.args:
                _add(exclusive, parser, command, arg, keyed)
        else:
            _add(group(item.group), parser, command, item, keyed)
    parser.set_defaults(flag_keys=tuple(keyed))


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``partfrac`` and its commands (each parsed namespace has ``command``
    and ``flag_keys``)."""
    parser = Parser(
        prog="partfrac",
        description=(
            "Random particle model of fracture of concrete (Bažant et al. 1990). "
            "Units: mm, N, MPa, N/mm."
        ),
    )
    version = SWITCHES["version"]
    parser.add_argument(*version.names, **version.kwargs)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for command, items in LAYOUTS.items():
        help_text, description = COMMAND_TEXTS[command]
        add_layout(sub.add_parser(command, help=help_text, description=description), command, items)
    return parser


def flag_values(args: argparse.Namespace) -> dict[str, dict[str, Any]]:
    """``{section: {key: value}}`` of the command's flags (None: not given, the key's
    default), for :func:`partfrac.config.config_from_dict`."""
    data: dict[str, dict[str, Any]] = {}
    for dest, dotted in args.flag_keys:
        section, _, name = dotted.rpartition(".")
        data.setdefault(section, {})[name] = flag_of_key(dotted).value(getattr(args, dest))
    return data


def config_from_flags(
    args: argparse.Namespace, command: str, values: Mapping[str, Mapping[str, Any]] | None = None
) -> RunConfig:
    """A checked configuration of ``command`` from its flags (:func:`flag_values`; ``values``
    replaces some), refused before packing if it would need more memory than it may take;
    errors name the flags."""
    from partfrac.config import config_from_dict
    from partfrac.runs.options import size_checked

    data = flag_values(args)
    for section, keys in (values or {}).items():
        data[section] = {**data.get(section, {}), **keys}
    data["run"] = {"command": command, **data.get("run", {})}
    clean = {
        section: {k: v for k, v in keys.items() if v is not None} for section, keys in data.items()
    }
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(
            f"--out: expected a directory for the run files, got the existing file {out}"
        )
    return size_checked(config_from_dict(clean, out=out))

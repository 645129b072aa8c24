"""The keys of ``[run]``, ``[beam]`` and ``[specimen]``, each with its flag (or file-only).

Lengths in mm; see :mod:`partfrac.config.keys` for how a key declares its flag.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from partfrac.config.keys import (
    Flag,
    FlagVariant,
    Key,
    key,
    positive_text,
    real_text,
    seed_text,
)
from partfrac.config.values import (
    boolean,
    choice,
    choice_int,
    integer,
    listed,
    nonblank_text,
    nonneg_mm,
    number,
    paper_name,
    positive_mm,
    props_set,
    seed_value,
)
from partfrac.validation import ascii_int_argument

__all__ = ["BEAM", "COMMAND_NAMES", "RUN", "SPECIMEN"]

COMMAND_NAMES = ("tension", "elastic", "size-effect", "paper", "generate", "bend")

_PAPER_SIZES = "paper specimen 1A-1D (36 x 96 mm), 2A-2B (72 x 192 mm) or 3A (144 x 384 mm)"
_SPECIMEN_HELP = f"{_PAPER_SIZES}, packed with --seed; default "
_DIM_HELP = (
    "2 (circles in an L x d rectangle) or 3 (spheres in an L x d x d prism, the 2D "
    "area fractions x 0.85 as volume fractions); default "
)

#: ``[run]``: the command and the memory it may take (GB).
RUN: dict[str, Key] = {
    "command": key(choice(COMMAND_NAMES), "tension", "what to run", file_only=True),
    "max_memory": key(
        number("a positive finite number of GB", lambda x: x > 0),
        None,
        "memory the run may take, GB: a run estimated to need more is refused before "
        "packing (partfrac.geometry.work_estimate)",
        unset="the memory available when the run starts (MemAvailable)",
        flag=Flag(
            "--max-memory",
            "memory the run may take, GB: a run estimated to need more is refused before "
            "packing (default: the memory available, MemAvailable)",
            type=positive_text,
            metavar="GB",
        ),
    ),
}

#: ``[beam]``: the notched beam of ``bend`` (mm).
BEAM: dict[str, Key] = {
    "depth": key(
        positive_mm,
        36.0,
        "beam depth d, mm (the paper: 36, 72, 144)",
        flag=Flag("--depth", "beam depth d, mm (the paper: 36, 72, 144)", type=real_text),
    ),
    "props": key(
        props_set,
        1,
        "the paper's matrix property set 1, 2 or 3 (G_f N/mm, f_t MPa: 0.024, 3; "
        "0.024, 1.5; 0.24, 3); material.G_f and material.f_t default to it",
        flag=Flag(
            "--props",
            "the paper's matrix property set: 1 (G_f = 0.024 N/mm, f_t = 3 MPa), 2 (0.024, "
            "1.5), 3 (0.24, 3); --g-f/--f-t override it (default 1)",
            type=ascii_int_argument,
            choices=(1, 2, 3),
        ),
    ),
    "span": key(
        positive_mm,
        None,
        "support span S, mm",
        unset="8 d / 3",
        flag=Flag("--span", "support span S, mm (8 d / 3)", type=real_text),
    ),
    "overhang": key(
        nonneg_mm,
        None,
        "length of the beam beyond each support, mm",
        unset="d / 12",
        flag=Flag("--overhang", "length beyond each support, mm (default d / 12)", type=real_text),
    ),
    "notch_depth": key(
        nonneg_mm,
        None,
        "notch depth a0 at mid-span, mm (0: unnotched)",
        unset="d / 6",
        flag=Flag(
            "--notch-depth",
            "notch depth a0 at mid-span, a line severing the struts crossing it, mm "
            "(default d / 6; 0: unnotched)",
            type=real_text,
        ),
    ),
    "pad_width": key(
        positive_mm,
        None,
        "radius around each pad's point within which particles act as one rigid pad, mm",
        unset="beta r_max (9.9 mm for the paper's gradation)",
        flag=Flag(
            "--pad-width",
            "radius around the load and support points within which particles form one "
            "rigid pad, free to rotate, mm (default beta r_max, 9.9 mm)",
            type=real_text,
        ),
    ),
    "hybrid": key(
        boolean,
        None,
        "random particles only in the central region_width, an elastic truss outside",
        unset="when the span exceeds region_width",
        flag=Flag(
            "--hybrid",
            "random particles only in the central --region-width, a regular elastic truss "
            "outside (default: when the span exceeds the region, i.e. d = 72, 144)",
            action=argparse.BooleanOptionalAction,
        ),
    ),
    "region_width": key(
        positive_mm,
        96.0,
        "width of the random region of a hybrid beam, mm (8 d_a)",
        flag=Flag(
            "--region-width",
            "width of the random region of a hybrid beam, mm (default 96 = 8 d_a)",
            type=real_text,
            default=None,
        ),
    ),
    "truss_spacing": key(
        positive_mm,
        None,
        "spacing of the elastic truss of a hybrid beam, mm",
        unset="3",
        flag=Flag(
            "--truss-spacing",
            "spacing of the elastic truss of a hybrid beam, mm (default 3)",
            type=real_text,
        ),
    ),
}

#: ``[specimen]``: a paper specimen, a particle file or a packed gradation (mm).
SPECIMEN: dict[str, Key] = {
    "name": key(
        paper_name,
        None,
        "paper specimen 1A-1D (36 x 96 mm), 2A-2B (72 x 192 mm), 3A (144 x 384 mm)",
        unset="1A, unless particles or diameters are given",
        flag=Flag(
            "--specimen",
            _SPECIMEN_HELP + "1A",
            variants={
                "elastic": FlagVariant(help=_SPECIMEN_HELP + "3A (the paper's)"),
                "generate": FlagVariant(help=f"{_PAPER_SIZES}; default 1A", default="1A"),
            },
        ),
    ),
    "seed": key(
        seed_value,
        0,
        "seed of the random packing",
        flag=Flag(
            "--seed",
            "seed of the packing of --specimen (default 0)",
            type=seed_text,
            variants={
                "generate": FlagVariant(help="seed of the packing (default 0)"),
                "bend": FlagVariant(help="seed of the random packing (default 0)"),
            },
        ),
    ),
    "dim": key(
        choice_int((2, 3)),
        None,
        "2 (circles in L x d) or 3 (spheres in an L x d x d prism; a paper specimen "
        "with 0.85 x the 2D area fractions as volume fractions)",
        unset="2, or that of the particle file",
        flag=Flag(
            "--dim",
            _DIM_HELP + "2, or that of --particles",
            type=ascii_int_argument,
            choices=(2, 3),
            variants={"generate": FlagVariant(help=_DIM_HELP + "2")},
        ),
    ),
    "particles": key(
        nonblank_text("a CSV file name (header x,y,r, mm)"),
        None,
        "CSV file of particles (x,y,r, mm), relative to the TOML file's folder",
        unset="none: a packed specimen",
        flag=Flag(
            "--particles",
            "CSV file of particles (header x,y,r, mm) instead of a paper specimen",
            type=Path,
            as_value=str,
            variants={
                "bend": FlagVariant(
                    help="CSV file of particles (header x,y,r, mm) instead of a packing; the "
                    "beam is S + 2 overhang long and --depth deep (hybrid: the particles "
                    "wholly inside the central region are kept)"
                )
            },
        ),
    ),
    "depth": key(
        positive_mm,
        None,
        "specimen depth d, mm (with particles or diameters)",
        unset="the particles' extent max(y + r)",
        flag=Flag(
            "--depth",
            "specimen depth d, mm, with --particles (default: the particles' extent in y)",
            type=real_text,
        ),
    ),
    "length": key(
        positive_mm,
        None,
        "specimen length L, mm (with particles or diameters)",
        unset="the particles' extent max(x + r)",
        flag=Flag(
            "--length",
            "specimen length L, mm, with --particles (default: the particles' extent in x)",
            type=real_text,
        ),
    ),
    "diameters": key(
        listed(positive_mm, "a non-empty list of positive diameters in mm"),
        None,
        "diameters of a gradation packed in depth x length, mm (largest first)",
        unset="none",
        file_only=True,
    ),
    "fractions": key(
        listed(
            number("", lambda x: 0 <= x < 1),
            "a non-empty list of area fractions in [0, 1)",
        ),
        None,
        "area fraction of the specimen taken by each diameter",
        unset="none (or counts)",
        file_only=True,
    ),
    "counts": key(
        listed(integer("", lambda n: n >= 0), "a non-empty list of non-negative integers"),
        None,
        "number of particles of each diameter",
        unset="none (or fractions)",
        file_only=True,
    ),
}

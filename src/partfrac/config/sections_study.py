"""The keys of ``[output]``, ``[size_effect]`` and ``[paper]``, each with its flag (or
file-only).

Units: mm (sizes, d_a), MPa (f_u, E); see :mod:`partfrac.config.keys` for how a key declares
its flag.
"""

from __future__ import annotations

from pathlib import Path

from partfrac.config.keys import (
    Flag,
    FlagVariant,
    Key,
    count_text,
    key,
    positive_text,
    real_text,
)
from partfrac.config.seeds import seed_items
from partfrac.config.values import (
    boolean,
    choice,
    integer,
    listed,
    nonblank_text,
    number,
    positive,
    positive_mm,
    props_set,
    ratio,
    size_value,
)
from partfrac.paper import G_FACTOR, G_PRIME_FACTOR, NOTCH_RATIO, SPAN_TO_DEPTH
from partfrac.plots.figures import FIGURE_FORMATS
from partfrac.validation import ascii_int_argument

__all__ = ["OUTPUT", "PAPER", "SIZE_EFFECT"]

#: ``[output]``: where the run's files go and which are written.
OUTPUT: dict[str, Key] = {
    "dir": key(
        nonblank_text("a directory name"),
        None,
        "output directory, relative to the TOML file's folder and inside it",
        unset="runs/<name of the TOML file>",
        flag=Flag(
            "--out",
            "output directory (created if needed)",
            variants={
                "run": FlagVariant(help="output directory, instead of the file's [output] dir")
            },
        ),
    ),
    "history": key(boolean, True, "write history.h5", file_only=True),
    "vtk": key(
        boolean,
        True,
        "write vtk/run.pvd and vtk/step_*.vtu for ParaView",
        flag=Flag(
            "--no-vtk",
            "write no ParaView files (vtk/run.pvd, *.vtu)",
            action="store_true",
            invert=True,
            variants={"run": FlagVariant(help="write no ParaView files (overrides [output] vtk)")},
        ),
    ),
    "vtk_steps": key(
        integer("a positive integer", lambda n: n >= 1),
        20,
        "evenly spaced steps written for ParaView (besides the peak and the last)",
        flag=Flag(
            "--vtk-steps",
            "evenly spaced steps written for ParaView, besides the peak and the last (default 20)",
            type=count_text,
        ),
    ),
    "figure_format": key(
        choice(FIGURE_FORMATS),
        "png",
        "format of the run's figures (curve, cracks): png, pdf or svg",
        flag=Flag(
            "--figure-format",
            "format of the run's figures: png (default), or pdf or svg (vector)",
            choices=FIGURE_FORMATS,
        ),
    ),
    "checkpoint_every": key(
        integer("a positive integer", lambda n: n >= 1),
        100,
        "write checkpoint.npz every this many steps (for --resume)",
        flag=Flag(
            "--checkpoint-every",
            "write checkpoint.npz every this many steps, for partfrac run --resume (default 100)",
            type=count_text,
        ),
    ),
    "keep_checkpoint": key(
        boolean,
        False,
        "keep checkpoint.npz (and checkpoint.snapshots/) after the run has finished",
        file_only=True,
    ),
}

#: ``[size_effect]``: the sizes and seeds of a study, and the fit of the size effect law.
SIZE_EFFECT: dict[str, Key] = {
    "test": key(
        choice(("tension", "bend")),
        "tension",
        "test of the size-effect study",
        flag=Flag(
            "--test",
            "test of the study: tension (direct tension, default) or bend (notched "
            "three-point bend: also G_f and c_f, Eqs. 11-12)",
            choices=("tension", "bend"),
        ),
    ),
    "sizes": key(
        listed(
            size_value,
            "a non-empty list of paper specimen names (tension) or beam depths in mm (bend)",
        ),
        None,
        "the sizes, each run with every seed: paper specimens (tension) or beam "
        "depths in mm (bend)",
        unset="1A, 2A, 3A (tension); 36, 72, 144 mm (bend)",
        flag=Flag(
            "--sizes",
            "the sizes: paper specimens for tension (default 1A 2A 3A), beam depths in mm "
            "for bend (default 36 72 144)",
            nargs="+",
            metavar="SIZE",
        ),
    ),
    "seeds": key(
        seed_items,
        (0, 1, 2, 3),
        'packing seeds, each size run with each: [0, 1, 2], "0-9" or "0-9,20-29"',
        flag=Flag(
            "--seeds",
            "packing seeds, each size run with each: 0 1 2, 0-9, 0-9,20-29 or 0-9 20-29 "
            "(ranges include both ends; default 0 1 2 3)",
            nargs="+",
            metavar="SEEDS",
            default=None,
            as_value=" ".join,
        ),
    ),
    "table": key(
        nonblank_text("a CSV file name (columns d, sigma_N)"),
        None,
        "fit a table of (d mm, sigma_N MPa) instead of running, relative to the TOML",
        unset="none: run the sizes",
        flag=Flag(
            "--table",
            "CSV with columns d (mm) and sigma_N (MPa) to fit instead of running",
            type=Path,
            as_value=str,
        ),
    ),
    "d_a": key(
        positive_mm,
        12.0,
        "maximum aggregate size d_a of the law's X = d/d_a, mm",
        flag=Flag(
            "--d-a",
            "maximum aggregate size d_a of X = d/d_a, mm (default 12)",
            type=real_text,
        ),
    ),
    "f_u": key(
        number("a positive finite number in MPa", lambda x: x > 0),
        None,
        "reference strength f_u of the law, MPa",
        unset="material.f_t",
        flag=Flag(
            "--f-u", "reference strength f_u of the law, MPa (default --f-t, 3)", type=real_text
        ),
    ),
    "props": key(
        props_set,
        1,
        "bend: the paper's matrix property set 1, 2 or 3; material.G_f and "
        "material.f_t default to it",
        flag=Flag(
            "--props",
            "the paper's matrix property set 1, 2 or 3 (default 1); --g-f/--f-t override it",
            type=ascii_int_argument,
            choices=(1, 2, 3),
            default=None,
        ),
    ),
    "span_to_depth": key(
        positive,
        SPAN_TO_DEPTH,
        "bend: span over depth S/d of every beam (the paper: 8/3)",
        flag=Flag(
            "--span-to-depth",
            "span over depth S/d of every beam (default 8/3, the paper's)",
            type=positive_text,
            default=None,
        ),
    ),
    "notch_ratio": key(
        ratio,
        NOTCH_RATIO,
        "bend: notch depth over beam depth a0/d (the paper: 1/6)",
        flag=Flag(
            "--notch-ratio",
            "notch depth over beam depth a0/d (default 1/6, the paper's)",
            type=positive_text,
            default=None,
        ),
    ),
    "g": key(
        positive,
        None,
        "bend: LEFM geometry factor g(a0/d) of Eq. 11 (dimensionless), with g_prime",
        unset=f"{G_FACTOR} for the paper's geometry, else computed (Guinea et al. 1998)",
        flag=Flag(
            "--g",
            "LEFM geometry factor g(a0/d) of Eq. 11, with --g-prime (default: "
            f"{G_FACTOR} for the paper's geometry, else computed)",
            type=positive_text,
        ),
    ),
    "g_prime": key(
        positive,
        None,
        "bend: its derivative g'(a0/d) of Eq. 12 (dimensionless), with g",
        unset=f"{G_PRIME_FACTOR} for the paper's geometry, else computed",
        flag=Flag(
            "--g-prime",
            f"its derivative g'(a0/d) of Eq. 12, with --g (default: {G_PRIME_FACTOR} for the "
            "paper's geometry, else computed)",
            type=positive_text,
        ),
    ),
    "E": key(
        number("a positive finite number in MPa", lambda x: x > 0),
        None,
        "bend: macroscopic Young's modulus E of Eq. 11, MPa",
        unset="measured by the paper's elastic regression on specimen 3A (seed 0) "
        "with the same E_m, E_a, beta, gamma",
        flag=Flag(
            "--e",
            "macroscopic Young's modulus E of Eq. 11, MPa (default: measured by the paper's "
            "elastic regression on specimen 3A, seed 0, with the same E_m, E_a)",
            type=positive_text,
            aliases=("--E",),
        ),
    ),
}

#: ``[paper]``: the paper's direct-tension and bending studies.
PAPER: dict[str, Key] = {
    "quick": key(
        boolean,
        False,
        "the quick set (1A, 1B, 2A, 3A) instead of Table 1",
        flag=Flag("--quick", "the quick set: 1A, 1B, 2A, 3A", action="store_true"),
    ),
}

"""The keys of ``[material]``, ``[loading]`` and ``[control]``, each with its flag.

Units: N/mm (fracture energy), MPa (strength, moduli), mm (lengths, displacements); see
:mod:`partfrac.config.keys` for how a key declares its flag.
"""

from __future__ import annotations

from partfrac.config.keys import Flag, FlagVariant, Key, key, real_text
from partfrac.config.values import choice, listed, number, positive_mm
from partfrac.paper import BETA, E_M, F_T, G_F, GAMMA

__all__ = ["CONTROL", "LOADING", "MATERIAL"]

_POSITIVE_MPA = "a positive finite number in MPa"

#: ``[material]``: the matrix and the particles of the model.
MATERIAL: dict[str, Key] = {
    "G_f": key(
        number("a positive finite number in N/mm", lambda x: x > 0),
        G_F,
        "fracture energy of the matrix layer G_f, N/mm",
        flag=Flag(
            "--g-f",
            f"fracture energy of the matrix layer G_f, N/mm (default {G_F} = 24 N/m)",
            type=real_text,
            aliases=("--Gf",),
            variants={
                "bend": FlagVariant(
                    help="fracture energy of the matrix layer G_f, N/mm (default: from --props)",
                    default=None,
                ),
                "size-effect": FlagVariant(default=None),  # or from --props with --test bend
            },
        ),
    ),
    "f_t": key(
        number(_POSITIVE_MPA, lambda x: x > 0),
        F_T,
        "tensile strength of the matrix f_t, MPa",
        flag=Flag(
            "--f-t",
            f"tensile strength of the matrix f_t, MPa (default {F_T:g})",
            type=real_text,
            aliases=("--ft",),
            variants={
                "bend": FlagVariant(
                    help="tensile strength of the matrix f_t, MPa (default: from --props)",
                    default=None,
                ),
                "size-effect": FlagVariant(default=None),
            },
        ),
    ),
    "E_m": key(
        number(_POSITIVE_MPA, lambda x: x > 0),
        E_M,
        "Young's modulus of the matrix E_m, MPa",
        flag=Flag(
            "--e-m",
            f"Young's modulus of the matrix E_m, MPa (default {E_M:g})",
            type=real_text,
            aliases=("--Em",),
            variants={
                "bend": FlagVariant(
                    help="Young's modulus of the matrix E_m, MPa (30000)", default=None
                )
            },
        ),
    ),
    "E_a": key(
        number(_POSITIVE_MPA, lambda x: x > 0),
        None,
        "Young's modulus of the particles E_a, MPa",
        unset="6 E_m",
        flag=Flag(
            "--e-a",
            "Young's modulus of the particles E_a, MPa (default 6 E_m)",
            type=real_text,
            aliases=("--Ea",),
        ),
    ),
    "unloading": key(
        choice(("parallel", "secant")),
        "parallel",
        "unloading of a softened strut: parallel (paper) or secant",
        flag=Flag(
            "--unloading",
            "unloading of a softened strut: parallel to the elastic line (paper) or secant "
            "(back to the origin); default parallel",
            choices=("parallel", "secant"),
            variants={
                "bend": FlagVariant(
                    help="unloading of a softened strut: parallel (paper, default) or secant",
                    default=None,
                )
            },
        ),
    ),
    "beta": key(
        number("a number > 1 (influence-zone factor)", lambda x: x > 1),
        BETA,
        "influence-zone factor beta: struts where L < beta (r_i + r_j)",
        flag=Flag(
            "--beta",
            "influence-zone factor: struts join particles with L < beta (r_i + r_j) "
            f"(dimensionless, default {BETA})",
            type=real_text,
            variants={
                "bend": FlagVariant(
                    help=f"influence-zone factor (dimensionless, default {BETA})", default=None
                )
            },
        ),
    ),
    "gamma": key(
        number("a number in (0, 1] (particle-segment factor)", lambda x: 0 < x <= 1),
        GAMMA,
        "particle-segment factor gamma: L_i = gamma r_i",
        flag=Flag(
            "--gamma",
            f"particle-segment factor L_i = gamma r_i (dimensionless, default {GAMMA})",
            type=real_text,
            variants={
                "bend": FlagVariant(
                    help=f"particle-segment factor (dimensionless, default {GAMMA})",
                    default=None,
                )
            },
        ),
    ),
    "thickness": key(
        number("a positive thickness in mm", lambda x: x > 0),
        1.0,
        "thickness b, mm",
        flag=Flag(
            "--thickness",
            "specimen thickness b, mm (default 1)",
            type=real_text,
            variants={"bend": FlagVariant(help="thickness b, mm (default 1)", default=None)},
        ),
    ),
}

#: ``[loading]``: the grips and the gauge of direct tension (mm).
LOADING: dict[str, Key] = {
    "grip_width": key(
        positive_mm,
        None,
        "width w of each rigid grip band, mm",
        unset="beta r_max (9.9 mm for the paper's gradation)",
        flag=Flag(
            "--grip-width",
            "width w of each rigid grip band at the ends, mm (default beta r_max, 9.9 mm for "
            "the paper's gradation)",
            type=real_text,
        ),
    ),
    "gauge": key(
        listed(
            number("a position >= 0 in mm", lambda x: x >= 0),
            "two positions x_a < x_b in mm",
        ),
        None,
        "planes x_a, x_b of the tension gauge 'opening' (its elongation), mm",
        unset="L/2 -+ d/2 when control.control = 'opening', else none",
        flag=Flag(
            "--gauge",
            "planes of the gauge 'opening', mm (default with --control opening: L/2 -+ d/2); "
            "its elongation is written as the column 'opening' of curve.csv",
            type=real_text,
            nargs=2,
            metavar=("X_A", "X_B"),
            as_value=list,
        ),
    ),
}

_NOTCHED_CONTROL = FlagVariant(
    help="driver: path (load-point displacement, following snapbacks; default), "
    "displacement (load-point only: stops where the path snaps back) or cmod (the "
    "beam's crack-mouth opening, increasing)",
    choices=("path", "displacement", "cmod"),
)

#: ``[control]``: the stop rule and the driver of the solver (mm).
CONTROL: dict[str, Key] = {
    "stop_fraction": key(
        number("a fraction in (0, 1)", lambda x: 0 < x < 1),
        0.1,
        "stop after the peak once the load has fallen to this fraction of it",
        flag=Flag(
            "--stop-fraction",
            "stop after the peak once the load has fallen to this fraction of it, in (0, 1) "
            "(default 0.1)",
            type=real_text,
        ),
    ),
    "max_displacement": key(
        number("a positive displacement in mm", lambda x: x > 0),
        None,
        "or stop at this load-point displacement, mm",
        unset="no limit (elastic: the paper's strain, 0.004 mm x L / 384 mm)",
        flag=Flag(
            "--max-displacement",
            "or stop at this load-point displacement, mm (default: no limit)",
            type=real_text,
            variants={
                "elastic": FlagVariant(
                    help="end displacement of the elastic run, mm (default the paper's strain: "
                    "0.004 mm x L / 384 mm, exactly 0.004 mm on 3A)"
                )
            },
        ),
    ),
    "max_step": key(
        number("a positive increment in mm", lambda x: x > 0),
        None,
        "largest load-point displacement increment of one step, mm",
        unset="steps end at strut events",
        flag=Flag(
            "--max-step",
            "largest load-point displacement increment of one step, mm "
            "(default: steps end at strut events)",
            type=real_text,
        ),
    ),
    "tol": key(
        number("a relative tolerance in (0, 1e-2)", lambda x: 0 < x < 1e-2),
        1e-10,
        "relative equilibrium residual accepted at the end of a step",
        flag=Flag(
            "--tol",
            "relative equilibrium residual accepted at the end of a step (default 1e-10)",
            type=real_text,
        ),
    ),
    "control": key(
        choice(("path", "displacement", "cmod", "opening")),
        "path",
        "driver: path (load-point displacement, following snapbacks), displacement "
        "(load-point only: stops at a snapback), cmod (the beam's crack-mouth "
        "opening, increasing) or opening (tension: the gauge's elongation, increasing)",
        flag=Flag(
            "--control",
            "driver: path (load-point displacement, following snapbacks; default), "
            "displacement (load-point only: stops where the path snaps back) or opening (the "
            "elongation of the gauge --gauge, increasing: follows the path as long as the crack "
            "forms between its planes)",
            choices=("path", "displacement", "opening"),
            default=None,
            variants={"bend": _NOTCHED_CONTROL, "size-effect": _NOTCHED_CONTROL},
        ),
    ),
    "driver": key(
        choice(("auto", "events", "steps")),
        "auto",
        "auto (events for 2D and 3D up to 3000 particles, steps above), events (exact, one "
        "step per strut event) or steps (finite steps, each the minimum of the step's "
        "potential, sized by what they dissipate: for large 3D networks)",
        flag=Flag(
            "--driver",
            "auto (default: events for 2D and for 3D up to 3000 particles, steps above; "
            "summary.json says which ran and why), events (exact: one step per strut event) or "
            "steps (finite steps, each the minimum of the step's potential, sized by what they "
            "dissipate, many strut changes per step; energy balance = discretisation error; "
            "snapbacks taken as jumps)",
            choices=("auto", "events", "steps"),
        ),
    ),
    "steps_per_crack": key(
        number("a step count >= 1", lambda x: x >= 1),
        50.0,
        "steps driver: steps to dissipate the fracture energy of one cross-section",
        flag=Flag(
            "--steps-per-crack",
            "steps driver: steps to dissipate the fracture energy of one cross-section "
            "(default 50; more steps, smaller error)",
            type=real_text,
        ),
    ),
}

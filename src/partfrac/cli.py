"""The ``partfrac`` command: generate particle configurations and run direct-tension tests.

::

    partfrac generate --specimen 1A --seed 0 --out particles.csv
    partfrac tension --specimen 1A --seed 0 --out runs/1A
    partfrac tension --particles particles.csv --depth 36 --length 96 --out runs/mine

Units: mm, N, MPa, N/mm. Exit codes: 0 for a completed run, 1 for a run that stopped
before its stop rule (the files are still written), 2 for bad input (one line on stderr).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

__all__ = ["main"]

#: Core argument names and the command-line flags that set them, for error messages.
FLAG_OF: dict[str, str] = {
    "G_f": "--Gf",
    "f_t": "--ft",
    "E_m": "--Em",
    "E_a": "--Ea",
    "beta": "--beta",
    "gamma": "--gamma",
    "thickness": "--thickness",
    "grip_width": "--grip-width",
    "stop_fraction": "--stop-fraction",
    "max_displacement": "--max-displacement",
    "max_step": "--max-step",
    "tol": "--tol",
    "unloading": "--unloading",
    "name": "--specimen",
    "specimen": "--specimen",
    "depth": "--depth",
    "length": "--length",
    "depth/length": "--depth/--length",
    "lengths": "--length/--depth",
    "out": "--out",
}


class InputError(ValueError):
    """Bad command-line input, reported as one line and exit code 2."""


class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors raise :class:`InputError` instead of exiting."""

    def error(self, message: str) -> NoReturn:
        raise InputError(f"{message} (see {self.prog} --help)")


def _seed(text: str) -> int:
    """A packing seed: a non-negative integer."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}")
    return value


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="partfrac",
        description=(
            "Random particle model of fracture of concrete (Bažant et al. 1990). "
            "Units: mm, N, MPa, N/mm."
        ),
    )
    from partfrac import __version__

    parser.add_argument("--version", action="version", version=f"partfrac {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    gen = sub.add_parser(
        "generate",
        help="pack a paper specimen's particles and write them to a CSV file (x,y,r in mm)",
        description="Random sequential addition of the paper's Table 1 gradation.",
    )
    gen.add_argument(
        "--specimen",
        default="1A",
        help="paper specimen 1A-1D (36 x 96 mm), 2A-2B (72 x 192 mm) or 3A (144 x 384 mm); "
        "default 1A",
    )
    gen.add_argument("--seed", type=_seed, default=0, help="seed of the packing (default 0)")
    gen.add_argument(
        "--out", required=True, help="CSV file to write, header x,y,r, mm (replaced if it exists)"
    )
    gen.add_argument("--quiet", action="store_true", help="print nothing on success")
    gen.set_defaults(prepare=_generate)

    ten = sub.add_parser(
        "tension",
        help="direct tension between rigid grips; writes curve.csv, summary.json, particles.csv, "
        "curve.png, cracks.png",
        description=(
            "Load an unnotched specimen in direct tension under displacement control until the "
            "load falls to --stop-fraction of the peak. Units: mm, N, MPa, N/mm."
        ),
    )
    src = ten.add_mutually_exclusive_group()
    src.add_argument(
        "--specimen",
        default=None,
        help="paper specimen 1A-1D, 2A-2B or 3A (particles packed with --seed); default 1A",
    )
    src.add_argument(
        "--particles",
        type=Path,
        default=None,
        help="CSV file of particles (header x,y,r, mm) instead of a paper specimen",
    )
    ten.add_argument(
        "--seed", type=_seed, default=0, help="seed of the packing of --specimen (default 0)"
    )
    ten.add_argument(
        "--depth",
        type=float,
        default=None,
        help="specimen depth d, mm, with --particles (default: the particles' extent in y)",
    )
    ten.add_argument(
        "--length",
        type=float,
        default=None,
        help="specimen length L, mm, with --particles (default: the particles' extent in x)",
    )
    ten.add_argument("--out", required=True, help="output directory (created if needed)")
    mat = ten.add_argument_group("material and model")
    mat.add_argument(
        "--Gf",
        type=float,
        default=0.024,
        help="fracture energy of the matrix layer G_f, N/mm (default 0.024 = 24 N/m)",
    )
    mat.add_argument(
        "--ft", type=float, default=3.0, help="tensile strength of the matrix f_t, MPa (default 3)"
    )
    mat.add_argument(
        "--Em",
        type=float,
        default=30000.0,
        help="Young's modulus of the matrix E_m, MPa (default 30000)",
    )
    mat.add_argument(
        "--Ea",
        type=float,
        default=None,
        help="Young's modulus of the particles E_a, MPa (default 6 E_m)",
    )
    mat.add_argument(
        "--unloading",
        choices=["parallel", "secant"],
        default="parallel",
        help="unloading of a softened strut: parallel to the elastic line (paper) or secant "
        "(back to the origin); default parallel",
    )
    mat.add_argument(
        "--beta",
        type=float,
        default=1.65,
        help="influence-zone factor: struts join particles with L < beta (r_i + r_j) "
        "(dimensionless, default 1.65)",
    )
    mat.add_argument(
        "--gamma",
        type=float,
        default=0.9,
        help="particle-segment factor L_i = gamma r_i (dimensionless, default 0.9)",
    )
    mat.add_argument(
        "--thickness", type=float, default=1.0, help="specimen thickness b, mm (default 1)"
    )
    mat.add_argument(
        "--grip-width",
        type=float,
        default=None,
        help="width w of each rigid grip band at the ends, mm (default beta r_max, 9.9 mm for "
        "the paper's gradation)",
    )
    run = ten.add_argument_group("solver")
    run.add_argument(
        "--stop-fraction",
        type=float,
        default=0.1,
        help="stop after the peak once the load has fallen to this fraction of it, in (0, 1) "
        "(default 0.1)",
    )
    run.add_argument(
        "--max-displacement",
        type=float,
        default=None,
        help="or stop at this load-point displacement, mm (default: no limit)",
    )
    run.add_argument(
        "--max-step",
        type=float,
        default=None,
        help="largest load-point displacement increment of one step, mm "
        "(default: steps end at strut events)",
    )
    run.add_argument(
        "--tol",
        type=float,
        default=1e-10,
        help="relative equilibrium residual accepted at the end of a step (default 1e-10)",
    )
    ten.add_argument("--quiet", action="store_true", help="print no summary after the run")
    ten.set_defaults(prepare=_tension)
    return parser


def _flagged(message: str) -> str:
    """``message`` with a leading core argument name (``G_f: ...``) replaced by its flag."""
    head, sep, rest = message.partition(":")
    if sep and head in FLAG_OF:
        return f"{FLAG_OF[head]}:{rest}"
    return message


#: What a command does once its input is checked: returns the exit code.
Job = Callable[[], int]


def _generate(args: argparse.Namespace) -> Job:
    """Check the input and pack the particles; the job writes the file."""
    import numpy as np

    from partfrac.geometry import pack_random, paper_box, paper_gradation
    from partfrac.io.particles_csv import write_particles_csv
    from partfrac.io.run_files import atomic_path

    out = Path(args.out)
    if out.is_dir():
        raise InputError(f"--out: expected a CSV file name, got the existing directory {out}")
    if not out.parent.is_dir():
        raise InputError(f"--out: the directory {out.parent} does not exist")
    box = paper_box(args.specimen)
    particles = pack_random(box, paper_gradation(args.specimen), np.random.default_rng(args.seed))

    def job() -> int:
        with atomic_path(out) as tmp:
            write_particles_csv(tmp, particles)
        if not args.quiet:
            print(
                f"partfrac generate: {particles.n_particles} particles of specimen "
                f"{args.specimen.upper()} (seed {args.seed}, {box.length:g} x {box.depth:g} mm, "
                f"area fraction {particles.volume_fraction:.3f}) -> {out}"
            )
        return 0

    return job


def _tension(args: argparse.Namespace) -> Job:
    """Check the input and build the specimen; the job runs it and writes the files."""
    import dataclasses

    import numpy as np

    import partfrac
    from partfrac.geometry import Box
    from partfrac.io.particles_csv import read_particles_csv
    from partfrac.io.run_files import write_run
    from partfrac.solvers.events import SolverOptions

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(
            f"--out: expected a directory for the run files, got the existing file {out}"
        )
    solver = {
        "stop_fraction": args.stop_fraction,
        "max_displacement": args.max_displacement,
        "max_step": args.max_step,
        "tol": args.tol,
    }
    SolverOptions(**solver)  # validate before the (possibly long) packing
    material: dict[str, Any] = {
        "G_f": args.Gf,
        "f_t": args.ft,
        "E_m": args.Em,
        "E_a": args.Ea,
        "unloading": args.unloading,
        "beta": args.beta,
        "gamma": args.gamma,
        "thickness": args.thickness,
        "grip_width": args.grip_width,
    }
    if args.particles is None:
        if args.depth is not None or args.length is not None:
            raise InputError(
                "--depth/--length: only with --particles; a paper specimen has its own size"
            )
        specimen = partfrac.direct_tension(args.specimen or "1A", seed=args.seed, **material)
    else:
        box = None
        if args.depth is not None and args.length is not None:
            box = Box(np.array([args.length, args.depth], dtype=np.float64))
        particles = read_particles_csv(args.particles, box)
        specimen = partfrac.direct_tension(
            None,
            seed=None,
            particles=particles,
            depth=args.depth,
            length=args.length,
            **material,
        )
        specimen = dataclasses.replace(
            specimen,
            parameters={**specimen.parameters, "particles_file": str(args.particles)},
        )

    def job() -> int:
        result = partfrac.run(specimen, **solver)
        write_run(out, result, specimen.particles)
        if not args.quiet:
            print(_run_report(result, out))
        if result.status != "completed":
            print(
                f"partfrac: run stopped early: {result.status}: {result.message}",
                file=sys.stderr,
            )
            return 1
        return 0

    return job


def _run_report(result: Any, out: Path) -> str:
    """The few lines printed after a run."""
    s = result.summary()
    return (
        f"partfrac tension {s['parameters']['specimen']}: {s['status']} ({s['message']})\n"
        f"  particles       {s['n_particles']} ({s['n_active_particles']} active, "
        f"{s['n_removed']} removed), {s['n_struts']} struts\n"
        f"  peak load       {s['peak_load']:.6g} N at u = {s['u_at_peak']:.6g} mm\n"
        f"  sigma_N         {s['sigma_N']:.6g} MPa\n"
        f"  steps           {s['n_steps']}\n"
        f"  energy balance  {s['energy_balance_error']:.3g} (relative error, last step)\n"
        f"  wall time       {s['wall_time_s']:.3g} s\n"
        f"  output          {out}"
    )


def _error(exc: BaseException) -> int:
    """Report bad input as one line on stderr; exit code 2."""
    message = " ".join(str(exc).split()) or type(exc).__name__
    if isinstance(exc, OSError) and exc.filename is not None and exc.strerror:
        message = f"{exc.filename}: {exc.strerror}"
    print(f"partfrac: error: {_flagged(message)}", file=sys.stderr)
    return 2


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``partfrac`` command with ``argv`` (default ``sys.argv[1:]``).

    Returns the exit code: 0 for a completed run, 1 for a run that stopped before its stop
    rule (its files are written), 2 for bad input (reported as one line
    ``partfrac: error: ...`` on stderr), 130 if interrupted. Input is checked, and the
    specimen built, before the run starts; an exception raised during the run itself is a
    bug and propagates with its traceback.
    """
    from partfrac.geometry import PackingError

    try:
        try:
            args = _build_parser().parse_args(list(sys.argv[1:] if argv is None else argv))
            job = args.prepare(args)
        except SystemExit as exc:  # --help, --version
            return exc.code if isinstance(exc.code, int) else 0
        except (ValueError, PackingError, OSError) as exc:
            return _error(exc)
        try:
            return int(job())
        except OSError as exc:  # writing the output files
            return _error(exc)
    except KeyboardInterrupt:
        print("partfrac: interrupted", file=sys.stderr)
        return 130

"""The command ``partfrac ensemble``: its flags, its report and its entry point.

The study itself is :func:`partfrac.studies.ensemble.run_ensemble`; this module turns the
parsed flags into a call of it and its summary into the lines printed.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Callable
from pathlib import Path

from partfrac.cli.switches import SWITCHES
from partfrac.config import EnsembleCaseError, Said, load_case, realisations
from partfrac.errors import PartfracError
from partfrac.studies.campaign import check_engine
from partfrac.studies.ensemble import EnsembleSummary, run_ensemble

# ---------------------------------------------------------------------------- command line


def add_engine_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--workers``, ``--scheduler`` and ``--retries`` (for ``partfrac size-effect`` too)."""
    eng = parser.add_argument_group("parallel runs")
    for name in ("workers", "scheduler", "retries"):
        switch = SWITCHES[name]
        eng.add_argument(*switch.names, **switch.kwargs_of("ensemble"))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the flags of ``partfrac ensemble`` to an argparse (sub)parser.

    ``CASE`` (TOML file), ``--seeds``, ``--seed-mode``, ``--out``, ``--workers``,
    ``--scheduler``, ``--retries``, ``--figures``, ``--quiet``; run them with
    :func:`main_from_args` (or :func:`prepare`, which returns the job). The flags are those of
    :data:`partfrac.cli.parser.LAYOUTS` (``ensemble``).
    """
    from partfrac.cli.parser import LAYOUTS, add_layout

    add_layout(parser, "ensemble", LAYOUTS["ensemble"])


def _report_text(s: EnsembleSummary) -> str:
    eng = dict(s.engine)
    how = {
        "serial": "in this process",
        "local": f"local pool, {eng.get('workers')} workers",
        "dask": f"Dask at {eng.get('scheduler')}, {eng.get('workers')} workers",
        "none": "nothing to run",
    }.get(str(eng.get("kind")), str(eng))
    lines = [
        f"partfrac ensemble: {s.status}: {s.n_completed} of {s.n_realisations} realisations "
        f"complete ({s.n_skipped} already done), {s.n_failed} failed, {s.n_retried} retried",
        f"  engine  {how}" + (f", {eng['restarts']} pool restarts" if eng.get("restarts") else ""),
    ]
    for g in s.groups:
        p = g["props"]
        lines.append(f"  p{g['props_index']}  G_f = {p['G_f']:g} N/mm, f_t = {p['f_t']:g} MPa")
        for size, st in g["statistics"].items():
            sig = st["sigma_N"]
            if st["n"]:
                lines.append(
                    f"    {size:3s} n = {st['n']:<4d} sigma_N = {sig['mean']:.4g} MPa "
                    f"(std {sig['std']:.3g}, CV {sig['cv']:.3g})"
                )
        f = g["fit"]
        if f["error"] is None:
            b, lam = f["B_ci95"], f["lambda0_ci95"]
            lines.append(
                f"    fit B = {f['B']:.4g} ± {f['B_stderr']:.3g} (95 % bootstrap "
                f"{b[0]:.4g}..{b[1]:.4g}), lambda0 = {f['lambda0']:.4g} ± "
                f"{f['lambda0_stderr']:.3g} ({lam[0]:.4g}..{lam[1]:.4g})"
            )
        else:
            lines.append(f"    fit: {f['error']}")
    for f in s.failed:
        lines.append(f"  failed  {f['name']}: {f['error']}")
    lines.append(f"  output  {s.out_dir}")
    return "\n".join(lines)


_FLAGS = {
    "seeds": "--seeds",
    "workers": "--workers",
    "scheduler": "--scheduler",
    "retries": "--retries",
    "out_dir": "--out",
}


def _error_line(exc: BaseException) -> str:
    message = " ".join(str(exc).split())
    head, sep, rest = message.partition(":")
    if sep and head in _FLAGS:
        message = f"{_FLAGS[head]}:{rest}"
    return f"partfrac: error: {message}"


def prepare(args: argparse.Namespace) -> Callable[[], int]:
    """Check the input of ``partfrac ensemble`` (parsed by :func:`add_arguments`); returns the
    job, which runs the ensemble and returns the exit code (0 all complete, 1 some failed,
    2 an unreachable scheduler or an out folder of another case).

    Raises
    ------
    EnsembleCaseError
        (a ``ValueError``) for a bad case file, seeds or engine flags.
    """
    case = load_case(args.case)
    if args.figures:
        case = dataclasses.replace(case, figures=True)
    if args.seed_mode is not None:
        case = dataclasses.replace(case, seed_mode=args.seed_mode)
    seeds = None if args.seeds is None else " ".join(args.seeds)
    realisations(case, seeds)  # checks the seeds
    check_engine(args.workers, args.scheduler, args.retries)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise EnsembleCaseError("out_dir", "a folder", Said(f"the existing file {out}"))
    from partfrac.runs.directory import RunDirectory

    # the top folder, locked while the ensemble runs (its realisations' folders are its own)
    run_dir = RunDirectory(out, outputs=(), command="ensemble", study=True)
    run_dir.preflight()

    def job() -> int:
        say = None if args.quiet else print
        try:
            s = run_ensemble(
                case,
                seeds,
                out,
                workers=args.workers,
                scheduler=args.scheduler,
                retries=args.retries,
                progress=say,
            )
        except EnsembleCaseError as exc:
            print(_error_line(exc), file=sys.stderr)
            return 2
        if not args.quiet:
            print(_report_text(s))
        return 0 if s.status == "completed" else 1

    return run_dir.guarded(job)


def main_from_args(args: argparse.Namespace) -> int:
    """Run ``partfrac ensemble`` from parsed arguments; returns the exit code (0 every
    realisation complete, 1 some failed, 2 bad input reported as one line on stderr)."""
    try:
        job = prepare(args)
    except (ValueError, OSError, PartfracError) as exc:
        print(_error_line(exc), file=sys.stderr)
        return 2
    try:
        return job()
    except OSError as exc:  # an output that could not be written (disk full)
        print(_error_line(exc), file=sys.stderr)
        return 3
    except PartfracError as exc:  # the folder locked by another run
        print(_error_line(exc), file=sys.stderr)
        return 2

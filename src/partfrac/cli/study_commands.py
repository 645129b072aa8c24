"""The commands of a study: ``size-effect`` (tension or notched beams, or a table) and
``paper``.

As in :mod:`partfrac.cli.run_commands`, each command has an entry from its flags and one from
a checked configuration; the studies themselves are :mod:`partfrac.studies`,
on the campaign engine of :mod:`partfrac.studies.campaign`. Units: mm, MPa.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from partfrac.cli import report
from partfrac.cli.errors import report_error
from partfrac.cli.parser import config_from_flags, flag_of_key
from partfrac.config import flag_of
from partfrac.config.keys import real_text
from partfrac.paper import AGGREGATE_TO_MATRIX
from partfrac.runs.errors import InputError, input_error
from partfrac.runs.recording import Job, out_dir_of, study_job

if TYPE_CHECKING:
    from partfrac.config import RunConfig

__all__ = ["paper", "paper_job", "size_effect", "size_effect_job"]

#: Keys of ``[size_effect]`` that only a study of notched beams (``--test bend``) takes.
_BEND_KEYS = ("props", "span_to_depth", "notch_ratio", "g", "g_prime", "E")


# ---------------------------------------------------------------------------- size effect
def size_effect(args: argparse.Namespace) -> Job:
    """Check the flags (and the engine of ``--workers``/``--scheduler``); the job runs the
    study and fits the law."""
    if args.table is not None and (args.sizes is not None or args.seeds is not None):
        raise InputError("--table: fits the given table; no --sizes or --seeds with it")
    bend = args.test == "bend"
    values: dict[str, dict[str, Any]] = {}
    if bend and args.sizes is not None:
        values["size_effect"] = {"sizes": [_depth_of(text) for text in args.sizes]}
    if not bend:
        dests = {k: flag_of_key(f"size_effect.{k}").dest for k in _BEND_KEYS}
        given = [k for k in _BEND_KEYS if getattr(args, dests[k]) is not None]
        if given:
            raise InputError(f"{flag_of(given[0])}: only with --test bend")
    from partfrac.studies.campaign import check_engine

    engine = check_engine(args.workers, args.scheduler, args.retries)
    engine_args = None
    if args.workers is not None or args.scheduler is not None:
        engine_args = {"workers": engine[0], "scheduler": engine[1], "retries": args.retries}
    cfg = config_from_flags(args, "size-effect", values)
    return size_effect_job(cfg, quiet=args.quiet, engine=engine_args)


def _depth_of(text: str) -> float:
    """A beam depth of ``--sizes`` with ``--test bend``."""
    try:
        value = real_text(text)
    except argparse.ArgumentTypeError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"--sizes: expected beam depths in mm with --test bend, got {text!r}")
    return value


def _check_matrix(m: Mapping[str, Any]) -> None:
    from partfrac.material.law import Matrix

    Matrix(
        m["G_f"],
        m["f_t"],
        m["E_m"],
        AGGREGATE_TO_MATRIX * m["E_m"] if m["E_a"] is None else m["E_a"],
    )


def size_effect_job(cfg: RunConfig, *, quiet: bool, engine: Mapping[str, Any] | None = None) -> Job:
    """A size-effect configuration checked; the job runs every size with every seed (or
    fits the table) and writes ``fit.json`` and the figures."""
    from partfrac.runs.specimens import material_kwargs
    from partfrac.solvers.events import SolverOptions

    se = cfg["size_effect"]
    if se["test"] == "bend" and se["table"] is None:
        return _bend_size_effect_job(cfg, quiet=quiet, engine=engine)
    out = out_dir_of(cfg)
    f_u = cfg["material"]["f_t"] if se["f_u"] is None else se["f_u"]
    if se["table"] is not None:
        table_job = _fit_table_job(Path(se["table"]), out, d_a=se["d_a"], f_u=f_u, quiet=quiet)
        return study_job(cfg, table_job)
    control = dict(cfg["control"])
    if control.get("control") == "cmod":
        raise input_error(
            cfg, "control.control", "cmod needs a notched beam (test = bend); tension has no CMOD"
        )
    if control.get("control") == "path":
        control.pop("control")  # the default (the ensemble's cases do not carry it)
    elif engine is not None:
        raise input_error(
            cfg,
            "control.control",
            "only the default path control with --workers/--scheduler for tension",
        )
    SolverOptions(**control)
    _check_matrix(cfg["material"])

    def job() -> int:
        if engine is None:
            from partfrac.studies import tension_size_effect

            data = tension_size_effect(
                se["sizes"],
                se["seeds"],
                out,
                specimen_kwargs=material_kwargs(cfg),
                d_a=se["d_a"],
                f_u=f_u,
                **control,
            )
        else:  # the same realisations on a pool or a Dask cluster (an ensemble)
            from partfrac.config import EnsembleCaseError
            from partfrac.studies import run_size_effect

            try:
                data = run_size_effect(
                    se["sizes"],
                    se["seeds"],
                    out,
                    specimen_kwargs=material_kwargs(cfg),
                    d_a=se["d_a"],
                    f_u=f_u,
                    **engine,
                    **control,
                )
            except EnsembleCaseError as exc:  # e.g. no scheduler at that address
                return report_error(exc)
        if not quiet:
            print(report.fit_report(data, out, len(data["runs"])))
        return _fitted(data)

    return study_job(cfg, job)


def _fitted(data: Mapping[str, Any]) -> int:
    """0 if the law was fitted; 1, with one line on stderr, if not."""
    if data["error"] is not None:
        print(f"partfrac: size effect law not fitted: {data['error']}", file=sys.stderr)
        return 1
    return 0


def _bend_size_effect_job(
    cfg: RunConfig, *, quiet: bool, engine: Mapping[str, Any] | None = None
) -> Job:
    """``size-effect`` with ``test = "bend"``: similar notched beams, the law, G_f and c_f."""
    from partfrac.solvers.events import SolverOptions

    se = cfg["size_effect"]
    out = out_dir_of(cfg)
    control = dict(cfg["control"])
    SolverOptions(**control)
    m = cfg["material"]
    _check_matrix(m)
    if engine is None:  # in this process
        engine = {"workers": 1, "scheduler": None, "retries": 1}
    f_u = m["f_t"] if se["f_u"] is None else se["f_u"]
    from partfrac.studies import check_beams

    try:  # the shallowest beam, before any run: a depth too small for its particles
        check_beams(
            se["sizes"],
            se["seeds"][0],
            props=se["props"],
            specimen_kwargs=dict(m),
            span_to_depth=se["span_to_depth"],
            notch_ratio=se["notch_ratio"],
        )
    except ValueError as exc:
        head, _, rest = str(exc).partition(": ")
        raise input_error(cfg, f"size_effect.{head}", rest) from None

    def job() -> int:
        from partfrac.config import EnsembleCaseError
        from partfrac.studies import bend_size_effect

        try:
            data = bend_size_effect(
                se["sizes"],
                se["seeds"],
                out,
                props=se["props"],
                specimen_kwargs=dict(m),
                span_to_depth=se["span_to_depth"],
                notch_ratio=se["notch_ratio"],
                d_a=se["d_a"],
                f_u=f_u,
                E=se["E"],
                g=se["g"],
                g_prime=se["g_prime"],
                **engine,
                **control,
            )
        except EnsembleCaseError as exc:  # e.g. no scheduler at that address
            return report_error(exc)
        if not quiet:
            print(report.bend_fit_report(data, out))
        return _fitted(data)

    return study_job(cfg, job)


def _fit_table_job(table: Path, out: Path, *, d_a: float, f_u: float, quiet: bool) -> Job:
    import json

    from partfrac.analysis.size_effect import fit_size_effect
    from partfrac.io.files import atomic_path, inside, jsonable
    from partfrac.io.size_table import read_size_table

    d, sigma_N = read_size_table(table)
    fit = fit_size_effect(d, sigma_N, d_a=d_a, f_u=f_u)  # SizeEffectFitError: a ValueError

    def job() -> int:
        from partfrac.plots import analysis_plots as aplots
        from partfrac.runs.writer import installed, report_skipped

        out.mkdir(parents=True, exist_ok=True)
        data = {
            **fit.as_dict(),
            "table": str(table),
            "error": None,
            "units": {"d": "mm", "d0": "mm", "d_a": "mm", "f_u": "MPa", "sigma_N": "MPa"},
        }
        with atomic_path(inside(out, "fit.json")) as tmp:
            tmp.write_text(json.dumps(jsonable(data), indent=2, allow_nan=False) + "\n")
        if installed("matplotlib"):
            with atomic_path(inside(out, "regression.png")) as tmp:
                aplots.plot_size_effect_regression(fit, tmp)
            with atomic_path(inside(out, "size_effect.png")) as tmp:
                aplots.plot_size_effect(fit, tmp)
        else:
            report_skipped({"figures": ["regression.png", "size_effect.png"]})
        if not quiet:
            print(report.fit_report(data, out))
        return 0

    return job


# ---------------------------------------------------------------------------- paper
def paper(args: argparse.Namespace) -> Job:
    """Check the flags; the job runs the paper's studies and writes ``report.md``."""
    return paper_job(config_from_flags(args, "paper"), quiet=args.quiet)


def paper_job(cfg: RunConfig, *, quiet: bool) -> Job:
    """The paper's direct-tension and bending studies of a configuration."""
    out = out_dir_of(cfg)
    quick = cfg["paper"]["quick"]

    def job() -> int:
        import time

        from partfrac.studies import paper_bending_study, paper_tension_study, table2_markdown

        t0 = time.perf_counter()
        study = paper_tension_study(out, quick=quick)
        el = study["elastic"]
        modulus = {  # the tension study's E of 3A: the beams' E_m, E_a are the paper's too
            "E": el["E"],
            "E_stderr": el["E_stderr"],
            "source": f"measured: the paper's elastic regression (Fig. 11) on direct-tension "
            f"specimen {el['specimen']}, seed {el['seed']} (elastic/summary.json)",
        }
        bending = paper_bending_study(out / "bending", quick=quick, E=modulus)
        from partfrac.io.files import atomic_path, inside, read_bytes

        path = inside(out, "report.md")  # the tension study's report, Table 2 added
        text = read_bytes(path, max_bytes=16 * 2**20, what="report").decode("utf-8")
        with atomic_path(path) as tmp:  # never appended through a FIFO or a link
            tmp.write_text(text + "\n" + "\n".join(table2_markdown(bending)) + "\n", "utf-8")
        if not quiet:
            seconds = time.perf_counter() - t0
            print(report.paper_report(study, bending, quick, seconds, path, out))
        return 0

    return study_job(cfg, job)

"""The direct-tension size effect and elastic constants (composition: runs on the campaign
engine, records, files and figures).

* :func:`tension_size_effect` runs every (size, seed) on :mod:`partfrac.studies.campaign`
  (this process, a local pool or a Dask cluster), fits the size effect law and writes
  ``fit.json``, ``regression.png``, ``size_effect.png`` and ``normalized_curves.png``;
* :func:`run_size_effect` runs the same runs as an ensemble (its folders, ``summary.json``,
  ``realisations.csv`` and bootstrap intervals beside the same ``fit.json``);
* :func:`elastic_study` measures E and ν by the paper's regression (Fig. 11).

Every run's files are written as soon as it finishes, so a crash later keeps earlier runs;
every run packs its particles with ``default_rng(seed)``, so the numbers do not depend on
the engine or the number of workers.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

import partfrac.studies.campaign as campaign
from partfrac.analysis.statistics import by_depth_table
from partfrac.paper import ELASTIC_STRAIN, MAX_AGGREGATE, TENSION_RESULTS
from partfrac.studies.campaign import Attempt, RunOne, Task
from partfrac.studies.records import (
    SizeEffectFile,
    fit_fields,
    run_record,
    write_fit,
    write_json,
)

if TYPE_CHECKING:
    from partfrac.geometry.particles import Particles

__all__ = [
    "TensionRun",
    "elastic_study",
    "fit_and_write",
    "run_size_effect",
    "tension_size_effect",
    "write_run_files",
]

#: The paper's numbers for the direct-tension study (text of Bažant et al. 1990).
PAPER = TENSION_RESULTS


def write_run_files(run_dir: Path, result: Any, particles: Any) -> list[str]:
    """The run's files (:func:`partfrac.runs.writer.write_run_files`), by name."""
    from partfrac.runs.writer import write_run_files as write_all

    run_dir.mkdir(parents=True, exist_ok=True)
    return sorted(p.name for p in write_all(run_dir, result, particles).values())


def fit_and_write(
    records: Sequence[Mapping[str, Any]],
    curves: Mapping[str, tuple[np.ndarray, np.ndarray]],
    out: Path,
    *,
    d_a: float,
    f_u: float,
) -> SizeEffectFile:
    """Fit the size effect law to the runs, write ``fit.json`` and the three figures.

    Parameters
    ----------
    records
        The runs' records (:func:`partfrac.studies.records.run_record`): ``depth`` (mm) and
        ``sigma_N`` (MPa) are fitted.
    curves
        Each run's load-displacement curve by name, ``(u, P)`` in mm and N.
    out
        Folder of ``fit.json`` and the figures.
    d_a
        Maximum aggregate size of the fit (mm).
    f_u
        Strength of the fit (MPa).

    Returns
    -------
    SizeEffectFile
        The content of ``fit.json`` (``data``) and the fit (``fit`` is None when it failed:
        ``fit.json`` then says why in ``error``).
    """
    record = fit_fields(records, d_a=d_a, f_u=f_u)
    data: dict[str, Any] = record.as_dict()
    if record.fit is not None:
        data["cov_AC"] = record.fit.cov_AC
    data["sigma_N_by_size"] = by_depth_table(
        records, "sigma_N", ("n", "mean", "std"), finite_only=True
    )
    data["post_peak_slope_by_size"] = by_depth_table(
        records, "post_peak_slope", ("n", "mean", "std"), finite_only=True
    )
    data["units"] = {"d0": "mm", "d_a": "mm", "f_u": "MPa", "sigma_N": "MPa", "depth": "mm"}
    data["runs"] = list(records)
    return write_fit(out, data, record, curves)


@dataclass(frozen=True)
class TensionRun:
    """One direct-tension run of :func:`tension_size_effect` (picklable: a campaign's
    :class:`~partfrac.studies.campaign.RunOne`).

    Attributes
    ----------
    size
        Paper specimen name (``"1A"``, ...).
    seed
        Packing seed (``default_rng(seed)``).
    specimen_kwargs
        Keywords of :func:`partfrac.specimens.direct_tension` (``G_f`` N/mm, ``f_t`` MPa, ...).
    run_kwargs
        Keywords of :func:`partfrac.run`.
    """

    size: str
    seed: int
    specimen_kwargs: Mapping[str, Any] = field(default_factory=dict)
    run_kwargs: Mapping[str, Any] = field(default_factory=dict)

    @property
    def name(self) -> str:
        return f"{self.size}_seed{self.seed}"

    def __call__(self, folder: Path, attempt: Attempt) -> dict[str, Any]:
        """Run, write the run's files into ``folder``; returns its record."""
        from partfrac.api import run
        from partfrac.specimens.tension import direct_tension

        spec = direct_tension(self.size, seed=self.seed, **dict(self.specimen_kwargs))
        result = run(spec, **dict(self.run_kwargs))
        rec = run_record(self.name, str(self.size), int(self.seed), spec, result)
        rec["dir"] = self.name
        rec["files"] = write_run_files(folder, result, spec.particles)
        return rec


def _first_curves(
    out: Path, records: Sequence[Mapping[str, Any]], sizes: Sequence[str], folder: str
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The normalised curve of the first record of each size (read from its ``curve.csv``),
    by label, for those that carried load."""
    from partfrac.analysis.peak import normalized_curve
    from partfrac.io.run_files import read_curve_csv

    curves: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for size in sizes:
        first = next((r for r in records if r["size"] == size), None)
        if first is None or not first["peak_load"] > 0:
            continue
        columns = read_curve_csv(out / first[folder] / "curve.csv")
        label = f"{size} (seed {first['seed']}), d = {first['depth']:g} mm"
        curves[label] = normalized_curve(columns["u"], columns["P"])
    return curves


def tension_size_effect(
    sizes: Iterable[str],
    seeds: Iterable[int],
    out_dir: str | os.PathLike[str],
    *,
    specimen_kwargs: Mapping[str, Any] | None = None,
    d_a: float = MAX_AGGREGATE,
    f_u: float | None = None,
    workers: int | None = 1,
    scheduler: str | None = None,
    retries: int = 1,
    wrap_run_one: Callable[[RunOne], RunOne] | None = None,
    **run_kwargs: Any,
) -> dict[str, Any]:
    """Run every (size, seed) in direct tension and fit the size effect law (Fig. 4).

    Parameters
    ----------
    sizes
        Paper specimen names giving the size and gradation (``"1A"``, ``"2A"``, ``"3A"``; the
        letter does not matter, the seed makes the configuration).
    seeds
        Packing seeds, each once (a repeated seed raises ValueError); every size is run with
        every seed.
    out_dir
        Directory for the results: one sub-directory per run (``<size>_seed<seed>``, files
        written as each run finishes, with ``done.json``), ``runs.json``, ``fit.json``,
        ``regression.png``, ``size_effect.png`` and ``normalized_curves.png`` (first seed of
        each size). With a Dask scheduler it must be visible to every worker.
    specimen_kwargs
        Passed to :func:`partfrac.specimens.direct_tension` (material: ``G_f`` N/mm, ``f_t``
        MPa, ...).
    d_a
        Maximum aggregate size of the law's X = d/d_a, mm.
    f_u
        Reference strength of the law, MPa (default the matrix strength f_t, 3 MPa).
    workers
        Processes running the runs (1: in this process; None: ``os.cpu_count()``).
    scheduler
        Address of a running Dask scheduler (``tcp://HOST:PORT``) to run on instead
        (``workers`` then None or 1).
    retries
        Reruns of a run whose attempt failed (its process died, or it raised); a run that
        still fails raises what it raised.
    wrap_run_one
        Replaces each run's work by ``wrap_run_one(work)`` (a picklable
        :class:`~partfrac.studies.campaign.RunOne`; tests inject faults with it).
    run_kwargs
        Passed to :func:`partfrac.run` (``stop_fraction``, ``max_step``, ...).

    Returns
    -------
    dict
        The content of ``fit.json``: ``A``, ``C``, ``B``, ``lambda0``, ``d0`` and their
        ``*_stderr`` (None with an ``error`` message if the law cannot be fitted), ``r2``,
        ``sigma_N_by_size`` and ``post_peak_slope_by_size`` (per depth: n, mean, std), ``runs``.
    """
    from partfrac.validation import distinct_seeds

    seed_list = distinct_seeds(seeds)
    workers, scheduler = campaign.check_engine(
        None if scheduler is not None and workers == 1 else workers, scheduler, retries
    )
    skw = dict(specimen_kwargs or {})
    f_u = float(skw.get("f_t", 3.0)) if f_u is None else float(f_u)
    size_list = [str(s) for s in sizes]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    runs = [
        TensionRun(size, int(seed), skw, dict(run_kwargs))
        for size in size_list
        for seed in seed_list
    ]
    tasks = [
        Task(
            name=r.name,
            out_dir=str(out.resolve()),
            run_one=r if wrap_run_one is None else wrap_run_one(r),
        )
        for r in runs
    ]
    records = campaign.run_all(tasks, out, workers=workers, scheduler=scheduler, retries=retries)
    curves = _first_curves(out, records, size_list, "dir")
    return fit_and_write(records, curves, out, d_a=d_a, f_u=f_u).data


def run_size_effect(
    sizes: Iterable[str],
    seeds: Iterable[int],
    out_dir: str | os.PathLike[str],
    *,
    specimen_kwargs: Mapping[str, Any] | None = None,
    d_a: float = MAX_AGGREGATE,
    f_u: float | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    retries: int = 1,
    progress: Callable[[str], None] | None = None,
    **run_kwargs: Any,
) -> dict[str, Any]:
    """:func:`tension_size_effect` as an ensemble (:func:`partfrac.studies.ensemble.run_ensemble`).

    The same runs (every size with every seed, packed with ``default_rng(seed)``: the case's
    ``seed_mode = "direct"``), so the same numbers, and the same ``fit.json``,
    ``regression.png``, ``size_effect.png`` and ``normalized_curves.png``; the runs are the
    ensemble's realisation folders (``<size>_p0_seed<seed>``), beside the ensemble's own
    ``summary.json``, ``realisations.csv`` and ``ensemble.png`` (with bootstrap intervals);
    a rerun skips the complete ones.

    Parameters
    ----------
    sizes, seeds, out_dir, specimen_kwargs, d_a, f_u, run_kwargs
        As :func:`tension_size_effect` (``d_a`` mm, ``f_u`` MPa, default the matrix
        strength f_t; material in N/mm and MPa).
    workers, scheduler, retries, progress
        As :func:`partfrac.studies.ensemble.run_ensemble`.

    Returns
    -------
    dict
        The content of ``fit.json`` (as :func:`tension_size_effect`), plus ``n_failed`` and
        ``failed`` (name, error, attempts) of the runs that failed: they are left out of the
        fit.
    """
    from partfrac.config import EnsembleCase
    from partfrac.studies.ensemble import run_ensemble

    props = dict(specimen_kwargs or {})
    case = EnsembleCase(
        sizes=tuple(sizes),
        props=(props,),
        control=dict(run_kwargs),
        seed_mode="direct",
        d_a=d_a,
        f_u=f_u,
    )
    summary = run_ensemble(
        case,
        list(seeds),
        out_dir,
        workers=workers,
        scheduler=scheduler,
        retries=retries,
        progress=progress,
    )
    records = [{**r, "dir": r["name"]} for r in summary.records]
    curves = _first_curves(summary.out_dir, records, case.sizes, "name")
    data = fit_and_write(records, curves, summary.out_dir, d_a=case.d_a, f_u=case.f_u_of(0)).data
    data["n_failed"] = summary.n_failed
    data["failed"] = [dict(f) for f in summary.failed]
    return data


def elastic_study(
    specimen: str | None,
    seed: int,
    out_dir: str | os.PathLike[str],
    particles: Particles | None = None,
    depth: float | None = None,
    length: float | None = None,
    *,
    max_displacement: float | None = None,
    **specimen_kwargs: Any,
) -> dict[str, Any]:
    """E and ν of a direct-tension specimen by the paper's regression (Fig. 11).

    Parameters
    ----------
    specimen, seed, particles, depth, length
        As :func:`partfrac.specimens.direct_tension` (a paper specimen, or your particles;
        ``depth`` and ``length`` in mm).
    out_dir
        Writes ``summary.json`` and ``elastic_regression.png`` there.
    max_displacement
        End displacement of the elastic run, mm. Default: the paper's strain,
        0.004 mm × L / 384 mm (exactly 0.004 mm on specimen 3A).

    Returns
    -------
    dict
        :func:`partfrac.analysis.elastic.elastic_summary` (``E``, ``nu``, ``E_all``, ``nu_all``,
        ``eps_x``, ``eps_y``, ``sigma_x``, r² values, counts), plus ``specimen``, ``seed``,
        ``max_displacement`` and the paper's values under ``paper``.
    """
    from partfrac.analysis.elastic import elastic_constants, elastic_summary
    from partfrac.api import run
    from partfrac.io.files import atomic_path
    from partfrac.plots import analysis_plots as aplots
    from partfrac.runs.writer import installed, report_skipped
    from partfrac.specimens.tension import direct_tension

    spec = direct_tension(
        specimen, seed=seed, particles=particles, depth=depth, length=length, **specimen_kwargs
    )
    L = float(spec.problem.description["length"])  # type: ignore[arg-type]
    u_max = ELASTIC_STRAIN * L if max_displacement is None else float(max_displacement)
    result = run(spec, max_displacement=u_max)
    summary = elastic_summary(result)
    summary.update(
        {
            "specimen": spec.name,
            "seed": seed,
            "max_displacement": u_max,
            "status": result.status,
            "mean_coordination": 2.0
            * result.problem.network.n_struts
            / result.problem.network.n_nodes,
            "paper": dict(PAPER),
        }
    )
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "summary.json", summary)
    if not installed("matplotlib"):
        report_skipped({"figures": ["elastic_regression.png"]})
        return summary
    with atomic_path(out / "elastic_regression.png") as tmp:
        aplots.plot_elastic_regression(elastic_constants(result), tmp)
    return summary

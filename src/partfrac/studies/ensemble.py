"""Ensembles of random realisations: sizes × property sets × seeds, run in parallel.

::

    partfrac ensemble case.toml --seeds 0-99 --out runs/ens            # local process pool
    partfrac ensemble case.toml --seeds 0-99 --out /shared/ens --scheduler tcp://host:8786

    from partfrac.studies import run_ensemble
    summary = run_ensemble("case.toml", "0-99", "runs/ens", workers=2)

The case is a TOML file with one ``[ensemble]`` table (read with :mod:`tomllib`, checked once
by :func:`partfrac.config.load_case`; every error names the key, what was expected and
what was given)::

    [ensemble]
    test = "tension"               # direct tension (the only test so far)
    sizes = ["1A", "2A", "3A"]     # paper specimens: size and gradation
    # seed_mode = "direct"         # seed N packs as partfrac tension --seed N; or "spawn"
    root_seed = 0                  # spawn: the SeedSequence every packing is spawned from
    props = [{G_f = 0.024, f_t = 3.0}, {G_f = 0.048, f_t = 3.0}]   # N/mm, MPa, ...
    # seeds = "0-99"               # default seed indices (--seeds overrides)
    # d_a = 12.0                   # mm, X = d/d_a of the size effect law
    # f_u = 3.0                    # MPa, default each property set's f_t
    # figures = false              # curve.png and cracks.png of every realisation

    [ensemble.control]             # partfrac.run options
    stop_fraction = 0.1

    [ensemble.bootstrap]
    n_resamples = 1000
    # seed = 0                     # default root_seed

Realisations and seeds
    A realisation is one (size, property set, seed). Its *realisation index* is
    ``k = seed · n_sizes · n_props + i_size · n_props + i_props`` (seed slowest, so adding
    seeds never changes the index of the others). By default (``seed_mode = "direct"``) the
    realisation of seed N packs with ``np.random.default_rng(N)``: the packing of
    ``partfrac tension --seed N`` and of :func:`partfrac.studies.tension_size_effect`. With
    ``seed_mode = "spawn"`` (``--seed-mode spawn``) it packs with
    ``default_rng(SeedSequence(root_seed).spawn(k + 1)[k])`` (built as
    ``SeedSequence(root_seed, spawn_key=(k,))``). Every realisation is computed alone from
    its own seed, so the numbers are identical whatever the number of workers or the engine;
    ``summary.json`` records the ``seed_mode``.

Engines
    ``workers=1`` runs in this process, one realisation after the other; ``workers=N`` on a
    local :class:`concurrent.futures.ProcessPoolExecutor` (default ``os.cpu_count()``);
    ``scheduler="tcp://HOST:PORT"`` on an existing Dask distributed cluster through
    :class:`distributed.Client` (``pip install "dask[distributed]"``). With Dask the workers
    write the realisation folders themselves, so ``out_dir`` must be on a file system that
    every worker sees at the same (absolute) path.

Nothing lost
    Every realisation runs on :mod:`partfrac.studies.campaign`: written into a ``.tmp-``
    folder, moved into place and sealed by ``done.json``; a killed worker or an attempt that
    raises is retried up to ``retries`` times (see there). A rerun skips a realisation only
    if its ``done.json`` is readable and its files agree with it: every file there with the
    bytes recorded, the record's numbers those of its ``summary.json``; a realisation whose
    files are missing, truncated or altered is run again, with one line saying so (and a
    folder written for a different case is refused, naming it). ``summary.json`` says how
    many realisations completed, failed (with the error text) and were retried (with each
    attempt's error).

The size-effect study on these engines
    :func:`partfrac.studies.run_size_effect`: the runs of ``tension_size_effect`` through
    :func:`run_ensemble`, the same ``fit.json`` and figures (``size-effect --workers N``).

Statistics (``summary.json``, ``realisations.csv``, ``ensemble.png``)
    Per property set and size: n, mean, standard deviation (ddof = 1) and coefficient of
    variation of σ_N (MPa), of the load-point displacement at the peak (mm) and of the energy
    dissipated when the run stopped (N·mm), over the realisations whose run reached its stop
    rule (status ``completed``). Per property set, the size effect law fitted to all of them
    (:func:`partfrac.analysis.size_effect.fit_size_effect`) with the regression's standard
    errors of B and λ₀ and, beside them, 95 % percentile bootstrap intervals
    (:func:`partfrac.analysis.bootstrap.bootstrap_size_effect`: realisations resampled with
    replacement within each size, the law refitted, the 2.5 and 97.5 percentiles of B and
    λ₀ taken).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

import partfrac.studies.campaign as campaign
from partfrac.analysis.bootstrap import BOOTSTRAP_METHOD, bootstrap_size_effect
from partfrac.config import (
    EnsembleCase,
    EnsembleCaseError,
    Realisation,
    Said,
    load_case,
    realisations,
)
from partfrac.studies.campaign import Attempt, Outcome, RunOne, Task

if TYPE_CHECKING:
    from partfrac.plots.ensemble_plots import SizeEffectSeries

__all__ = ["QUANTITIES", "EnsembleSummary", "RealisationRun", "run_ensemble"]

FloatArray = NDArray[np.float64]

#: The quantities summarised per size and property set, with their units.
QUANTITIES: dict[str, str] = {"sigma_N": "MPa", "u_at_peak": "mm", "dissipated_energy": "N·mm"}


def _identity(case: EnsembleCase, r: Realisation) -> dict[str, Any]:
    """What makes a realisation's numbers: a rerun skips it only if this is unchanged."""
    from partfrac.io.files import jsonable

    data = {  # "seeding": the record's key keeps the former name of seed_mode
        "test": case.test,
        "size": r.size,
        "seeding": case.seed_mode,
        "root_seed": case.root_seed,
        "seed": r.seed,
        "spawn_key": list(r.seed_sequence.spawn_key),
        "props": dict(case.props[r.props_index]),
        "control": dict(case.control),
    }
    return json.loads(json.dumps(jsonable(data)))  # as read back from JSON


@dataclass(frozen=True)
class RealisationRun:
    """One realisation of an ensemble (picklable: a campaign's
    :class:`~partfrac.studies.campaign.RunOne`).

    Attributes
    ----------
    realisation
        Its size, property set, seed and packing seed sequence.
    props
        The property set (keywords of :func:`partfrac.specimens.direct_tension`).
    control
        Keywords of :func:`partfrac.run`.
    identity
        What makes its numbers (written as the record's ``case``).
    figures
        Draw ``curve.png`` and ``cracks.png``.
    """

    realisation: Realisation
    props: Mapping[str, Any]
    control: Mapping[str, Any]
    identity: Mapping[str, Any]
    figures: bool

    def __call__(self, folder: Path, attempt: Attempt) -> dict[str, Any]:
        """Run the realisation and write its files into ``folder``; returns its record."""
        from partfrac.api import run
        from partfrac.io.particles_csv import write_particles_csv
        from partfrac.io.run_files import write_curve_csv, write_summary_json
        from partfrac.runs.writer import write_run_files
        from partfrac.specimens.tension import direct_tension
        from partfrac.studies.records import run_record

        r = self.realisation
        tmp = folder
        spec = direct_tension(r.size, seed=r.rng(), **self.props)
        spec = dataclasses.replace(
            spec,
            parameters={**spec.parameters, "seed": r.seed, "realisation": dict(self.identity)},
        )
        result = run(spec, **self.control)
        summary = result.summary()
        if self.figures:
            files = sorted(p.name for p in write_run_files(tmp, result, spec.particles).values())
        else:
            write_curve_csv(tmp / "curve.csv", result)
            write_summary_json(tmp / "summary.json", result)
            write_particles_csv(tmp / "particles.csv", spec.particles)
            files = ["curve.csv", "particles.csv", "summary.json"]
        record = run_record(r.name, r.size, r.seed, spec, result)  # as the studies
        record.update(
            {
                "index": r.index,
                "props_index": r.props_index,
                "message": summary["message"],
                "dissipated_energy": float(summary["dissipated_energy"]),
                "external_work": float(summary["external_work"]),
                "attempt": attempt.number,
                "previous_errors": attempt.previous_errors,
                "host": attempt.host,
                "pid": attempt.pid,
                "attempt_wall_time_s": time.perf_counter() - attempt.started,
                "files": [*files, "done.json"],
                "case": dict(self.identity),
                "units": {
                    "depth": "mm",
                    "length": "mm",
                    "peak_load": "N",
                    "sigma_N": "MPa",
                    "u_at_peak": "mm",
                    "dissipated_energy": "N·mm",
                    "external_work": "N·mm",
                    "wall_time_s": "s (solver)",
                    "attempt_wall_time_s": "s (packing, solving and writing)",
                },
            }
        )
        return record


@dataclass(frozen=True)
class EnsembleSummary:
    """What :func:`run_ensemble` did and found (also written to ``summary.json``).

    Attributes
    ----------
    status
        ``"completed"`` if every realisation is complete, else ``"incomplete"``.
    out_dir
        The ensemble's folder.
    engine
        How it ran: ``kind`` (``serial``, ``local`` or ``dask``), ``workers`` and the engine's
        details (``restarts`` of the local pool, ``scheduler`` address).
    n_realisations, n_completed, n_skipped, n_failed, n_retried
        Realisations of the ensemble; complete at the end (including skipped ones); skipped
        because a previous run had completed them; failed; completed or failed after more
        than one attempt.
    records
        The record (``done.json``) of every complete realisation, in realisation order
        (property set, size, seed): ``sigma_N`` MPa, ``u_at_peak`` mm, ``dissipated_energy``
        N·mm, ``depth`` mm, ``status``, ``attempt``, ...
    failed
        ``{"name", "error", "attempts"}`` of every failed realisation.
    retried
        ``{"name", "attempts", "errors"}`` of every realisation that needed more than one
        attempt (``errors``: those of the failed attempts).
    groups
        Per property set: ``props``, ``statistics`` (per size: n, depth, and n/mean/std/cv
        of ``sigma_N``, ``u_at_peak``, ``dissipated_energy``), ``fit`` (A, C, B, lambda0, d0,
        their ``*_stderr``, ``B_ci95``/``lambda0_ci95``/``d0_ci95`` by bootstrap, ``error``).
    files
        ``summary``, ``realisations`` (CSV), ``figure`` (``ensemble.png``, with matplotlib).
    wall_time_s
        Wall time of the call, s.
    """

    status: str
    out_dir: Path
    engine: Mapping[str, Any]
    n_realisations: int
    n_completed: int
    n_skipped: int
    n_failed: int
    n_retried: int
    records: tuple[Mapping[str, Any], ...]
    failed: tuple[Mapping[str, Any], ...]
    retried: tuple[Mapping[str, Any], ...]
    groups: tuple[Mapping[str, Any], ...]
    files: Mapping[str, Path]
    wall_time_s: float

    def column(
        self, key: str, *, size: str | None = None, props_index: int | None = None
    ) -> FloatArray:
        """``key`` (e.g. ``"sigma_N"``) of the complete realisations, in realisation order,
        optionally of one size and/or property set, as float64."""
        return np.array(
            [
                r[key]
                for r in self.records
                if (size is None or r["size"] == size.upper())
                and (props_index is None or r["props_index"] == props_index)
            ],
            dtype=np.float64,
        )

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready content of ``summary.json`` (without the records)."""
        return {
            "status": self.status,
            "out_dir": str(self.out_dir),
            "engine": dict(self.engine),
            "n_realisations": self.n_realisations,
            "n_completed": self.n_completed,
            "n_skipped": self.n_skipped,
            "n_failed": self.n_failed,
            "n_retried": self.n_retried,
            "failed": [dict(f) for f in self.failed],
            "retried": [dict(r) for r in self.retried],
            "groups": [dict(g) for g in self.groups],
            "wall_time_s": self.wall_time_s,
        }


def _as_case(case: EnsembleCase | Mapping[str, Any] | str | os.PathLike[str]) -> EnsembleCase:
    if isinstance(case, EnsembleCase):
        return case
    if isinstance(case, Mapping):
        return EnsembleCase.from_mapping(case)
    return load_case(case)


def _write_csv(path: Path, records: Sequence[Mapping[str, Any]]) -> Path:
    from partfrac.io.files import atomic_path

    cols = [
        "name",
        "size",
        "props_index",
        "seed",
        "index",
        "depth",
        "status",
        "peak_load",
        "sigma_N",
        "u_at_peak",
        "dissipated_energy",
        "n_steps",
        "post_peak_slope",
        "attempt",
        "wall_time_s",
    ]
    with atomic_path(path) as tmp, tmp.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for r in records:
            w.writerow([repr(v) if isinstance(v, float) else v for v in (r[c] for c in cols)])
    return path


def run_ensemble(
    case: EnsembleCase | Mapping[str, Any] | str | os.PathLike[str],
    seeds: str | Iterable[int | str] | None,
    out_dir: str | os.PathLike[str],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    retries: int = 1,
    progress: Callable[[str], None] | None = None,
    wrap_run_one: Callable[[RunOne], RunOne] | None = None,
) -> EnsembleSummary:
    """Run every realisation of ``case`` for ``seeds``, then summarise and fit.

    Parameters
    ----------
    case
        An :class:`EnsembleCase`, a TOML file (see the module doc) or its parsed content.
    seeds
        Seed indices: ``"0-99"``, ``"0 1 2"``, ``"0-9,20-29"`` or integers (None: the case's
        ``seeds``).
    out_dir
        The ensemble's folder (created): one folder per realisation
        (``<size>_p<j>_seed<seed>``: ``curve.csv``, ``summary.json``, ``particles.csv``,
        ``done.json``), ``summary.json``, ``realisations.csv`` and ``ensemble.png``. With a
        Dask scheduler, it must be visible to every worker at the same absolute path.
    workers
        Processes of the local pool (default ``os.cpu_count()``); 1 runs in this process.
    scheduler
        Address of a running Dask distributed scheduler (``tcp://HOST:PORT``) to run on
        instead (not with ``workers``).
    retries
        Reruns of a realisation whose attempt failed (its process died, or it raised).
    progress
        Called with one line of text as each realisation completes or fails.
    wrap_run_one
        Replaces each realisation's work by ``wrap_run_one(work)`` (a picklable
        :class:`~partfrac.studies.campaign.RunOne`; tests inject faults with it).

    Returns
    -------
    EnsembleSummary
        Counts, records, statistics and fits (see the class); ``status`` is ``"incomplete"``
        if a realisation failed, which is reported there, not raised.

    Raises
    ------
    EnsembleCaseError
        (a ``ValueError``) for a bad case, seeds, engine argument, an unreachable scheduler,
        or an ``out_dir`` holding realisations of a different case.

    Notes
    -----
    Run one ensemble at a time in a folder: a call removes the leftovers (``.tmp-*``) of
    the realisations it is about to run.
    """
    t0 = time.perf_counter()
    case = _as_case(case)
    reals = realisations(case, seeds)
    workers, scheduler = campaign.check_engine(workers, scheduler, retries)
    out = Path(out_dir).resolve()
    if out.exists() and not out.is_dir():
        raise EnsembleCaseError("out_dir", "a folder", Said(f"the existing file {out}"))
    out.mkdir(parents=True, exist_ok=True)

    def task_of(r: Realisation) -> Task:
        identity = _identity(case, r)
        work: RunOne = RealisationRun(
            realisation=r,
            props=case.props[r.props_index],
            control=case.control,
            identity=identity,
            figures=case.figures,
        )
        return Task(
            name=r.name,
            out_dir=str(out),
            run_one=work if wrap_run_one is None else wrap_run_one(work),
            identity=identity,
            own={"index": r.index, "props_index": r.props_index, "size": r.size, "seed": r.seed},
        )

    all_tasks = {r.name: task_of(r) for r in reals}
    done: dict[str, dict[str, Any]] = {}
    for r in reals:
        rec = campaign.read_complete(all_tasks[r.name], progress)
        if rec is not None:
            done[r.name] = rec
    skipped = set(done)
    todo = [r for r in reals if r.name not in done]
    campaign.clean_leftovers(out, (r.name for r in todo))
    tasks = [
        all_tasks[r.name]
        for r in sorted(todo, key=lambda r: (-_depth(r.size), r.index))  # largest first
    ]
    failed: dict[str, dict[str, Any]] = {}
    n_total = len(reals)

    def report(name: str, outcome: Outcome) -> None:
        if outcome.record is not None:
            done[name] = outcome.record
            line = f"sigma_N {outcome.record['sigma_N']:.6g} MPa ({outcome.record['status']})"
        else:
            earlier = campaign.earlier_attempts(out, name)
            failed[name] = {
                "name": name,
                "error": outcome.error,
                "attempts": max(len(earlier), 1),
                "errors": earlier,
            }
            line = f"FAILED: {outcome.error}"
        if progress is not None:
            progress(f"[{len(done) + len(failed)}/{n_total}] {name}: {line}")

    engine = campaign.run_tasks(
        tasks, workers=workers, scheduler=scheduler, retries=retries, report=report
    )
    campaign.clean_leftovers(out, (t.name for t in tasks))

    records = tuple(done[r.name] for r in reals if r.name in done)
    retried = tuple(
        {"name": r["name"], "attempts": r["attempt"], "errors": r["previous_errors"]}
        for r in records
        if r["attempt"] > 1 and r["name"] not in skipped
    ) + tuple(
        {"name": f["name"], "attempts": f["attempts"], "errors": f["errors"]}
        for f in failed.values()
        if f["attempts"] > 1
    )
    groups_series = [_group(case, j, records) for j in range(len(case.props))]
    from partfrac.runs.writer import can_draw

    files = {
        "summary": out / "summary.json",
        "realisations": out / "realisations.csv",
        **({"figure": out / "ensemble.png"} if can_draw(["ensemble.png"]) else {}),
    }
    summary = EnsembleSummary(
        status="completed" if len(records) == n_total else "incomplete",
        out_dir=out,
        engine=engine,
        n_realisations=n_total,
        n_completed=len(records),
        n_skipped=len(skipped),
        n_failed=len(failed),
        n_retried=len(retried),
        records=records,
        failed=tuple(
            {"name": f["name"], "error": f["error"], "attempts": f["attempts"]}
            for r in reals
            if (f := failed.get(r.name)) is not None
        ),
        retried=retried,
        groups=tuple(g for g, _ in groups_series),
        files=files,
        wall_time_s=time.perf_counter() - t0,
    )
    _write_summary(summary, case, reals, [sr for _, sr in groups_series])
    return summary


def _depth(size: str) -> float:
    from partfrac.geometry.gradation import paper_box

    return float(paper_box(size).depth)


def _group(
    case: EnsembleCase, j: int, records: Sequence[Mapping[str, Any]]
) -> tuple[dict[str, Any], SizeEffectSeries]:
    """Statistics by size and the fit of property set ``j``; also the plot series."""
    from partfrac.analysis.size_effect import size_effect_record
    from partfrac.analysis.statistics import moments
    from partfrac.plots.ensemble_plots import SizeEffectSeries

    mine = [r for r in records if r["props_index"] == j and r["status"] == "completed"]
    stats: dict[str, Any] = {}
    for size in case.sizes:
        of_size = [r for r in mine if r["size"] == size]
        entry: dict[str, Any] = {"n": len(of_size)}
        if of_size:
            entry["depth"] = float(of_size[0]["depth"])
        for q in QUANTITIES:
            values = [float(r[q]) for r in of_size]
            entry[q] = moments(values).as_dict(("n", "mean", "std", "cv"))
        stats[size] = entry
    d = np.array([r["depth"] for r in mine], dtype=np.float64)
    s = np.array([r["sigma_N"] for r in mine], dtype=np.float64)
    f_u = case.f_u_of(j)
    record = size_effect_record(d, s, d_a=case.d_a, f_u=f_u)
    fit_out: dict[str, Any] = record.as_dict()
    fit_out.update({"B_ci95": None, "lambda0_ci95": None, "d0_ci95": None, "bootstrap": None})
    label = ", ".join(
        f"{k} = {case.props[j][k]:g}" for k in ("G_f", "f_t") if case.props[j][k] is not None
    )
    series = SizeEffectSeries(label=f"p{j} ({label})", d=d, sigma_N=s)
    fit = record.fit
    if fit is not None:
        seed = case.root_seed if case.bootstrap_seed is None else case.bootstrap_seed
        boot = bootstrap_size_effect(
            d,
            s,
            d_a=case.d_a,
            f_u=f_u,
            n_resamples=case.n_resamples,
            rng=np.random.default_rng([seed, j]),
        )
        fit_out["B_ci95"] = list(boot.B_ci)
        fit_out["lambda0_ci95"] = list(boot.lambda0_ci)
        fit_out["d0_ci95"] = list(boot.d0_ci)
        fit_out["bootstrap"] = {**boot.as_dict(), "seed": [seed, j]}
        grid = np.geomspace(d.min() / 1.5, d.max() * 1.5, 60)
        lo, hi = boot.band(grid)
        series = dataclasses.replace(
            series, d_law=grid, sigma_law=fit.predict(grid), band_low=lo, band_high=hi
        )
    group = {
        "props_index": j,
        "props": dict(case.props[j]),
        "n_used": len(mine),
        "excluded": [
            {"name": r["name"], "status": r["status"]}
            for r in records
            if r["props_index"] == j and r["status"] != "completed"
        ],
        "statistics": stats,
        "fit": fit_out,
    }
    return group, series


def _write_summary(
    summary: EnsembleSummary,
    case: EnsembleCase,
    reals: Sequence[Realisation],
    series: Sequence[SizeEffectSeries],
) -> None:
    from partfrac.io.files import atomic_path, jsonable
    from partfrac.plots.ensemble_plots import plot_ensemble

    data = summary.as_dict()
    data["case"] = case.as_dict()
    data["seeds"] = sorted({r.seed for r in reals})
    data["seed_mode"] = case.seed_mode
    data["ci_method"] = BOOTSTRAP_METHOD
    data["units"] = {
        **QUANTITIES,
        "depth": "mm",
        "d_a": "mm",
        "d0": "mm",
        "f_u": "MPa",
        "B": "1",
        "lambda0": "1",
        "wall_time_s": "s",
    }
    files = summary.files
    data["files"] = {k: p.name for k, p in files.items()}
    _write_csv(files["realisations"], summary.records)
    if "figure" in files:  # not without matplotlib (run_ensemble)
        band = "; band: 95 % percentile bootstrap"
        if not any(x.band_low is not None for x in series):
            band = ""
        with atomic_path(files["figure"]) as tmp:  # the temporary name keeps the .png suffix
            plot_ensemble(series, tmp, title=f"{summary.n_completed} realisations{band}")
    with atomic_path(files["summary"]) as tmp:
        tmp.write_text(json.dumps(jsonable(data), indent=2, allow_nan=False) + "\n", "utf-8")

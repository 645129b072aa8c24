"""Per-event savings in 3D of columns solved ahead, and of the unbounded descent's stop.

Runs a whole 3D direct-tension run twice (or more) in one process, by default 3D 1A seed 0
to 10 % of the peak; with ``--csv FILE --box L d d --stop 0.2`` the count-matched packing of
``tension_3d.py --yade`` (the spheres it writes) to 20 % of the peak:

* ``baseline``: the face tangent solves a strut's Woodbury column when the strut joins the
  tangent's changes, one multi-column solve per increment for those struts only
  (``Tuning(face_prefetch=0)``), and the kink-space QP descent runs to L-BFGS-B's own stop
  where it is unbounded (``Tuning(unbounded_qp=inf)``);
* ``ahead N``: the same solve also takes the columns of the N struts with the nearest events
  (``FaceTangent.expect``), held until a strut among them joins (``face_prefetch = N``); the
  descent stops once it is below ``−unbounded_qp · |q|²``.

Related paths that change no bit (the drive's force and the load from the grip struts'
columns, the kinks' branches on the kinks only, ``StrutRows``, the record's incremental
dissipation) are in both variants.

It prints, per variant: steps, status, CPU time, sparse solves (columns), multi-column
solve calls of the face tangent and the CPU time in them, columns solved ahead and used,
factorizations, the final load and its difference from the baseline's; then the ratio of
the CPU times. The machine's other load shows in both variants alike only if nothing else
changes during the run: compare rows of one invocation, not across invocations.

Run::

    OPENBLAS_NUM_THREADS=1 python benchmarks/columns_ahead_3d.py               # 3D 1A, ≈ 2 min
    OPENBLAS_NUM_THREADS=1 python benchmarks/columns_ahead_3d.py --ahead 8 16 32
    OPENBLAS_NUM_THREADS=1 python benchmarks/columns_ahead_3d.py --max-rank 192
    OPENBLAS_NUM_THREADS=1 python benchmarks/columns_ahead_3d.py --csv spheres_7996.csv \\
        --box 135.01176085317442 50.62941031994041 50.62941031994041 --stop 0.2
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

import partfrac
from partfrac.solvers import face_tangent
from partfrac.solvers.options import DEFAULT_TUNING, Tuning
from partfrac.specimens.tension import direct_tension


def add_specimen_arguments(ap: argparse.ArgumentParser) -> None:
    """The options that choose the 3D model (shared with ``split_law_3d.py``)."""
    ap.add_argument("--size", default="1A", help="3D paper specimen (default 1A)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--csv", default=None, help="spheres x,y,z,r (mm) instead of --size")
    ap.add_argument("--box", type=float, nargs=3, default=None, help="box of --csv, mm")
    ap.add_argument("--stop", type=float, default=0.1, help="stop at this fraction of the peak")


def spec_of(args: argparse.Namespace) -> Any:
    """The direct-tension spec the options of :func:`add_specimen_arguments` name."""
    if args.csv is None:
        return direct_tension(args.size, dim=3, seed=args.seed)
    from partfrac.geometry import Box
    from partfrac.io.particles_csv import read_particles_csv

    box = Box(np.array(args.box)) if args.box else None
    parts = read_particles_csv(args.csv, box) if box else read_particles_csv(args.csv)
    return direct_tension(particles=parts, dim=3)


def print_specimen(args: argparse.Namespace, spec: Any) -> None:
    """The header line of a same-process comparison: the model's struts and free DOFs."""
    print(
        f"# {args.csv or '3D ' + args.size}: {spec.problem.law.n_struts} struts, "
        f"{spec.problem.free.size} free DOF"
    )


def same_bits(row: dict[str, Any], base: dict[str, Any]) -> bool:
    """Whether two runs' recorded columns (``row["cols"]``) are equal bit for bit."""
    pairs = zip(row["cols"], base["cols"], strict=True)
    return all(x.shape == y.shape and np.array_equal(x, y) for x, y in pairs)


def run_row(variant: str, res: Any, cpu: float) -> dict[str, Any]:
    """The row of one run for :func:`print_runs`: steps, status, CPU time (s), the final
    load (N) and the columns :func:`same_bits` compares."""
    h = res.history
    return {
        "variant": variant,
        "steps": h.n_steps,
        "status": res.status,
        "cpu_s": cpu,
        "final_N": float(h.column("P")[-1]),
        "cols": [h.column(c).copy() for c in ("P", "u", "energy_balance_error")],
    }


def print_runs(rows: list[dict[str, Any]], extra: dict[str, Any] | None = None) -> None:
    """The table of a same-process comparison: variant, steps, status, CPU time, final load,
    the columns of ``extra`` (header → a function of the row giving its cell) and whether
    the run has the first row's bits (:func:`same_bits`)."""
    extra = extra or {}
    heads = ["variant", "steps", "status", "CPU [s]", "final load [N]", *extra, "same bits"]
    print("| " + " | ".join(heads) + " |")
    print("|" + "---|" * len(heads))
    for r in rows:
        cells = [r["variant"], r["steps"], r["status"], f"{r['cpu_s']:.1f}", f"{r['final_N']:.10g}"]
        cells += [f(r) for f in extra.values()]
        cells.append("yes" if same_bits(r, rows[0]) else "NO")
        print("| " + " | ".join(str(c) for c in cells) + " |")


def tuning_of(ahead: int, max_rank: int | None) -> Tuning:
    """The tuning of the variant ``ahead`` (0: the baseline, which also lets the descent run
    to L-BFGS-B's own stop), with the face tangent's ``max_rank`` where given."""
    return Tuning(
        face_prefetch=ahead,
        unbounded_qp=np.inf if ahead == 0 else DEFAULT_TUNING.unbounded_qp,
        face_max_rank=DEFAULT_TUNING.face_max_rank if max_rank is None else max_rank,
    )


def _run(spec: Any, ahead: int, stop: float, max_rank: int | None = None) -> dict[str, Any]:
    calls = [0, 0.0]
    columns = face_tangent.FaceTangent._columns

    def timed(self: Any, new: Any) -> Any:
        c = time.process_time()
        n = self.counters.n_solves
        try:
            return columns(self, new)
        finally:
            calls[0] += self.counters.n_solves > n
            calls[1] += time.process_time() - c

    face_tangent.FaceTangent._columns = timed  # type: ignore[method-assign]
    try:
        c0 = time.process_time()
        res = partfrac.run(
            spec, driver="events", stop_fraction=stop, tuning=tuning_of(ahead, max_rank)
        )
        cpu = time.process_time() - c0
    finally:
        face_tangent.FaceTangent._columns = columns  # type: ignore[method-assign]
    return {
        "variant": "baseline" if ahead == 0 else f"ahead {ahead}",
        "steps": res.history.n_steps,
        "status": res.status,
        "cpu_s": cpu,
        "solves": res.counters["n_solves"],
        "column_calls": calls[0],
        "column_cpu_s": calls[1],
        "ahead": int(res.counters.get("face_columns_ahead", 0)),
        "ahead_used": int(res.counters.get("face_columns_ahead_used", 0)),
        "factorizations": res.counters["n_factorizations"],
        "final_N": float(res.P[-1]),
        "balance": float(res.summary()["max_energy_balance_error"]),
    }


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    add_specimen_arguments(ap)
    ap.add_argument("--ahead", type=int, nargs="+", default=[DEFAULT_TUNING.face_prefetch])
    ap.add_argument(
        "--max-rank", type=int, default=None, help="the face tangent's max_rank (all variants)"
    )
    args = ap.parse_args(argv)
    spec = spec_of(args)
    mr = args.max_rank
    rows = [_run(spec, 0, args.stop, mr)]
    rows += [_run(spec, a, args.stop, mr) for a in args.ahead if a > 0]
    cols = [
        ("variant", "{}"),
        ("steps", "{}"),
        ("status", "{}"),
        ("cpu_s", "{:.1f}"),
        ("solves", "{}"),
        ("column_calls", "{}"),
        ("column_cpu_s", "{:.1f}"),
        ("ahead", "{}"),
        ("ahead_used", "{}"),
        ("factorizations", "{}"),
        ("final_N", "{:.10g}"),
        ("balance", "{:.1e}"),
    ]
    print("| " + " | ".join(c for c, _ in cols) + " | final vs baseline |")
    print("|" + "---|" * (len(cols) + 1))
    base = rows[0]
    for r in rows:
        diff = abs(r["final_N"] - base["final_N"]) / abs(base["final_N"])
        cells = [f.format(r[c]) for c, f in cols]
        print("| " + " | ".join(cells) + f" | {diff:.1e} |")
    for r in rows[1:]:
        print(f"baseline / {r['variant']} CPU: {base['cpu_s'] / r['cpu_s']:.2f}")


if __name__ == "__main__":
    main()

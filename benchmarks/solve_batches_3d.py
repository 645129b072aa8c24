"""What a CHOLMOD solve costs per call by the number of columns, and what a run's calls would save
if small batches used the simplicial form of the same factor.

The face tangent solves the Woodbury columns of the struts that join its changes in one
multi-column solve per increment, together with the columns solved ahead
(``FaceTangent._columns``); the drive, the refinements and the jump solve one column at a
time. On the 8 000 spheres those solves are a quarter of the run (BENCHMARKS.md), and
CHOLMOD's supernodal solve of a few columns is dominated by per-supernode BLAS calls, not by
the factor's entries: measured on a 2-core machine, two columns cost twice one, and sixteen
only five times one.

This script factors the specimen's first reference stiffness (the elastic ``K``, as the
driver's first face tangent does) and times, per number of columns ``q``:

* ``supernodal``: the solve partfrac makes (``Factor.solve`` on CHOLMOD's supernodal
  factor), the baseline;
* ``simplicial``: the same factor converted in place to CHOLMOD's simplicial LDLᵀ
  (``cholmod_change_factor``, through scikit-sparse's private ``_ensure_L_or_LD_inplace``;
  nothing in partfrac does this), and the conversion's cost;
* ``q × 1``: ``q`` one-column supernodal solves;

and prints each as ms per call and as a ratio to the baseline. With ``--run`` it then runs
the whole specimen once, counting ``Factor.solve``'s calls by their number of columns and the
time in them, and prints what taking the cheaper form at each ``q`` would have saved in that
run, net of one conversion per factorization and before any change of bits (the two forms
agree to round-off, not bit for bit). A lower bound of nothing: it assumes the timings of the
first reference hold for every reference of the run.

Run::

    OPENBLAS_NUM_THREADS=1 python benchmarks/solve_batches_3d.py                 # 3D 1A
    OPENBLAS_NUM_THREADS=1 python benchmarks/solve_batches_3d.py --csv spheres_7996.csv \\
        --box 135.01176085317442 50.62941031994041 50.62941031994041 --stop 0.2 --run
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict
from typing import Any

import numpy as np
from column_reach_3d import _best_ms  # sibling scripts: the fastest of n calls, ms
from columns_ahead_3d import add_specimen_arguments, spec_of

BATCHES = (1, 2, 3, 4, 5, 6, 8, 12, 16, 17, 24, 32, 64)


def per_call(K: Any, Bf: Any) -> tuple[dict[int, dict[str, float]], float, float]:
    """Per ``q`` of :data:`BATCHES`: ms per call in each form; the supernodal factorization's
    and the conversion's ms."""
    from sksparse.cholmod import analyze

    from partfrac.solvers.linear import Factorizer

    fz = Factorizer("cholmod")
    F = fz.factor(K)  # partfrac's factor and solve: the baseline
    t_factor = _best_ms(lambda: fz.factor(K), 5)
    sym = analyze(K)

    def convert() -> Any:
        G = sym.cholesky(K)
        G._ensure_L_or_LD_inplace(False)  # supernodal → simplicial LDLᵀ, in place
        return G

    t_both = _best_ms(convert, 5)
    t_convert = t_both - _best_ms(lambda: sym.cholesky(K), 5)
    G = convert()
    rows: dict[int, dict[str, float]] = {}
    for q in BATCHES:
        if q > Bf.shape[0]:
            break
        b = np.asfortranarray(Bf[:q].T.toarray())
        one = np.asfortranarray(b[:, :1])
        x, y = F.solve(b), np.asarray(G(b))
        rows[q] = {
            "supernodal": _best_ms(lambda: F.solve(b)),  # noqa: B023 - called at once
            "simplicial": _best_ms(lambda: G(b)),  # noqa: B023
            "q x 1": q * _best_ms(lambda: F.solve(one)),  # noqa: B023
            "rel_diff": float(np.abs(x - y).max() / np.abs(x).max()),
        }
    return rows, t_factor, t_convert


def run_histogram(spec: Any, stop: float) -> tuple[dict[int, int], dict[int, float], int, float]:
    """One whole run: ``Factor.solve`` calls and seconds by number of columns, the
    factorizations, and the run's wall time, s."""
    import partfrac
    from partfrac.solvers import linear

    calls: dict[int, int] = defaultdict(int)
    secs: dict[int, float] = defaultdict(float)
    orig = linear.Factor.solve

    def counted(self: Any, b: Any, *blocks: int) -> Any:
        q = 1 if b.ndim == 1 else int(b.shape[1])
        t0 = time.perf_counter()
        out = orig(self, b, *blocks)
        secs[q] += time.perf_counter() - t0
        calls[q] += 1
        return out

    seen: dict[str, Any] = {}
    linear.Factor.solve = counted  # type: ignore[method-assign]
    try:
        t0 = time.perf_counter()
        partfrac.run(
            spec, driver="events", stop_fraction=stop, on_step=lambda st: seen.update(h=st.history)
        )
        wall = time.perf_counter() - t0
    finally:
        linear.Factor.solve = orig  # type: ignore[method-assign]
    n_fact = int(seen["h"].column("n_factorizations")[-1])
    return dict(calls), dict(secs), n_fact, wall


def main(argv: list[str] | None = None) -> None:
    from partfrac.solvers.events import EventDriver

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    add_specimen_arguments(ap)
    ap.add_argument("--run", action="store_true", help="also count a whole run's solve calls")
    a = ap.parse_args(argv)
    spec = spec_of(a)
    drv = EventDriver(spec.problem)
    K = drv.tangent.assembler.assemble(drv.law.S).tocsc()
    rows, t_factor, t_convert = per_call(K, drv.Bf.tocsr())
    print(
        f"# {K.shape[0]} free DOF; supernodal factorization {t_factor:.1f} ms, "
        f"conversion to simplicial LDLᵀ {t_convert:.1f} ms"
    )
    print(
        "| q | supernodal [ms/call] | simplicial [ms/call] | / supernodal | q × 1 [ms] "
        "| / supernodal | max rel. difference |"
    )
    print("|---|---|---|---|---|---|---|")
    for q, r in rows.items():
        s = r["supernodal"]
        print(
            f"| {q} | {s:.2f} | {r['simplicial']:.2f} | {r['simplicial'] / s:.2f} "
            f"| {r['q x 1']:.2f} | {r['q x 1'] / s:.2f} | {r['rel_diff']:.1e} |"
        )
    if not a.run:
        return
    calls, secs, n_fact, wall = run_histogram(spec, a.stop)
    known = sorted(rows)

    def nearest(q: int) -> dict[str, float]:  # the timed q closest to this one
        return rows[min(known, key=lambda k: abs(k - q))]

    total = sum(secs.values())
    saved = 0.0
    for q, n in calls.items():
        r = nearest(q)
        saved += n * 1e-3 * max(0.0, r["supernodal"] - r["simplicial"])
    cost = n_fact * 1e-3 * t_convert
    print(
        f"\n# whole run: {wall:.1f} s wall, {total:.1f} s in {sum(calls.values())} solve calls, "
        f"{n_fact} factorizations"
    )
    print("| q | calls | s | ms/call |")
    print("|---|---|---|---|")
    for q in sorted(calls):
        print(f"| {q} | {calls[q]} | {secs[q]:.2f} | {1e3 * secs[q] / calls[q]:.2f} |")
    print(
        f"\nthe cheaper form at each q would save {saved:.2f} s, the conversions cost "
        f"{cost:.2f} s: net {saved - cost:.2f} s of the run's {wall:.1f} s "
        f"({100 * (saved - cost) / wall:.1f} %)"
    )


if __name__ == "__main__":
    main()

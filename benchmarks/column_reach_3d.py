"""How much of the factor a Woodbury column's forward solve needs, if it used ``B_eᵀ``'s sparsity.

The face tangent's columns ``K_ref⁻¹ B_eᵀ`` (one per strut that joins its changes) are 20 %
of the 8 000-sphere run (BENCHMARKS.md), and CHOLMOD's solve costs the same per
column however many are solved at once. Each right-hand side ``B_eᵀ`` has six entries (the
two particles' three DOFs), so the forward solve ``L⁻¹ P B_eᵀ`` is nonzero only on the rows
the elimination tree reaches from those six: their paths to the root. This script measures
that reach on the driver's first reference stiffness: for a sample of struts, the fraction
of the rows on it and of the factor's entries in their columns (the work of a sparse forward
solve), and, from one-column timings of the full solve, of ``solve_L`` and of ``solve_Lt``,
what a column would cost with a sparse forward solve and a dense back solve, as a ratio to
the full solve (the baseline, measured in the same run). That ratio is a lower bound: it
counts the forward solve's entries only; a prototype's column measured 0.84× on the 8 000
spheres where this prints 0.67× (BENCHMARKS.md). Nothing in partfrac does this
yet: it sizes the next step (docs/three_dimensional.md, "Left").

Run::

    OPENBLAS_NUM_THREADS=1 python benchmarks/column_reach_3d.py                 # 3D 1A
    OPENBLAS_NUM_THREADS=1 python benchmarks/column_reach_3d.py --csv spheres_7996.csv \\
        --box 135.01176085317442 50.62941031994041 50.62941031994041
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from columns_ahead_3d import add_specimen_arguments, spec_of  # a sibling script


def _best_ms(f, reps: int = 15) -> float:  # noqa: ANN001 - a callable
    t = []
    for _ in range(reps):
        t0 = time.perf_counter()
        f()
        t.append(time.perf_counter() - t0)
    return 1e3 * min(t)


def main(argv: list[str] | None = None) -> None:
    from sksparse.cholmod import cholesky

    from partfrac.solvers.events import EventDriver

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    add_specimen_arguments(ap)
    ap.add_argument("--struts", type=int, default=200, help="struts sampled (seed 0)")
    a = ap.parse_args(argv)
    drv = EventDriver(spec_of(a).problem)
    K = drv.tangent.assembler.assemble(drv.law.S).tocsc()
    Bf = drv.Bf.tocsr()
    F = cholesky(K)  # supernodal, as the driver's: time its solves before L() converts it
    b = np.asfortranarray(Bf[:1].T.toarray())
    t_full = _best_ms(lambda: F(b))
    t_fwd = _best_ms(lambda: F.solve_L(b, use_LDLt_decomposition=True))
    t_back = _best_ms(lambda: F.solve_Lt(b, use_LDLt_decomposition=True))
    inv = np.empty(K.shape[0], dtype=np.int64)
    inv[F.P()] = np.arange(K.shape[0])  # DOF → row of the factor
    L = F.L().tocsc()  # (simplicial now)
    L.sort_indices()
    n = L.shape[0]
    colnnz = np.diff(L.indptr)
    # elimination tree: the parent of column j is its first row below the diagonal
    parent = np.full(n, -1, dtype=np.int64)
    has = colnnz > 1
    parent[has] = L.indices[L.indptr[:-1][has] + 1]
    rng = np.random.default_rng(0)
    picks = rng.choice(Bf.shape[0], min(a.struts, Bf.shape[0]), replace=False)
    rows_f, nnz_f = [], []
    for s in picks:  # a benchmark's loop over a sample, not a hot path
        seen = np.zeros(n, dtype=bool)
        for j in inv[Bf.indices[Bf.indptr[s] : Bf.indptr[s + 1]]]:
            while j != -1 and not seen[j]:
                seen[j] = True
                j = parent[j]
        rows_f.append(seen.mean())
        nnz_f.append(colnnz[seen].sum() / L.nnz)
    f = float(np.median(nnz_f))
    sparse_col = f * t_fwd + t_back
    print(f"{n} free DOF, nnz(L) {L.nnz}, {picks.size} struts sampled")
    print(
        "| rows reached (median, p90) | entries of L in them (median, p90) | full solve [ms] "
        "| solve_L [ms] | solve_Lt [ms] | sparse forward + dense back [ms] | / full solve |"
    )
    print("|---|---|---|---|---|---|---|")
    print(
        f"| {np.median(rows_f):.3f}, {np.quantile(rows_f, 0.9):.3f} "
        f"| {f:.3f}, {np.quantile(nnz_f, 0.9):.3f} | {t_full:.2f} | {t_fwd:.2f} "
        f"| {t_back:.2f} | {sparse_col:.2f} | {sparse_col / t_full:.2f} |"
    )


if __name__ == "__main__":
    main()

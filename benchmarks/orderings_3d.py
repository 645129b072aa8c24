"""CHOLMOD's fill-reducing orderings on the reference stiffness of a 3D tension specimen.

For each ordering it prints the factor's entries nnz(L), the analysis and two numeric
factorizations (the second reuses the first's memory), and the best of repeated solves of one
column and of 17 columns (the face tangent's batch: one strut and 16 solved ahead), with the
relative residual of one solve. The first row is CHOLMOD's own choice (``default``: AMD, and
METIS where AMD's fill is high), which is what partfrac's :class:`Factorizer` uses. The
ratios are to that row, measured in the same process.

Run::

    OPENBLAS_NUM_THREADS=1 python benchmarks/orderings_3d.py --size 2A
    OPENBLAS_NUM_THREADS=1 python benchmarks/orderings_3d.py --csv spheres_7996.csv \
        --box 135.01176085317442 50.62941031994041 50.62941031994041
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from columns_ahead_3d import add_specimen_arguments, spec_of

ORDERINGS = ("default", "amd", "metis", "nesdis")


def _best(f, reps: int) -> float:  # noqa: ANN001 - a callable
    out = np.inf
    for _ in range(reps):
        t = time.perf_counter()
        f()
        out = min(out, time.perf_counter() - t)
    return out


def main(argv: list[str] | None = None) -> None:
    from sksparse.cholmod import analyze

    from partfrac.solvers.events import EventDriver

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_specimen_arguments(ap)
    ap.add_argument("--reps", type=int, default=10, help="solves timed per ordering (best)")
    a = ap.parse_args(argv)
    spec = spec_of(a)
    drv = EventDriver(spec.problem)
    # the reference the driver's tangent factors, assembled by its own Assembler
    K = drv.tangent.assembler.assemble(drv.law.S)
    b = np.random.default_rng(0).standard_normal(K.shape[0])
    B17 = np.asarray(drv.Bf[:17].T.toarray())
    print(f"{K.shape[0]} free DOF, nnz(K) {K.nnz}")
    print(
        "| ordering | nnz(L) | / default | analyze [s] | factor [s] (1st, 2nd) | solve 1 [ms] "
        "| / default | solve 17 [ms] | / default | residual |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    ref: tuple[int, float, float] | None = None
    for name in ORDERINGS:
        t = time.perf_counter()
        sym = analyze(K, ordering_method=name)
        t_an = time.perf_counter() - t
        t = time.perf_counter()
        F = sym.cholesky(K)
        t_f1 = time.perf_counter() - t
        t = time.perf_counter()
        F = sym.cholesky(K)
        t_f2 = time.perf_counter() - t
        nnz = int(F.L().nnz)
        s1 = _best(lambda F=F: F(b), a.reps)
        s17 = _best(lambda F=F: F(B17), max(a.reps // 2, 1))
        res = float(np.linalg.norm(K @ F(b) - b) / np.linalg.norm(b))
        ref = ref or (nnz, s1, s17)
        print(
            f"| {name} | {nnz} | {nnz / ref[0]:.3f} | {t_an:.2f} | {t_f1:.3f}, {t_f2:.3f} "
            f"| {s1 * 1e3:.2f} | {s1 / ref[1]:.2f} | {s17 * 1e3:.2f} | {s17 / ref[2]:.2f} "
            f"| {res:.1e} |",
            flush=True,
        )


if __name__ == "__main__":
    main()

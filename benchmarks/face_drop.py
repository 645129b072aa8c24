"""Removing an index from a kept LCP face factor (``face_cholesky.packed_drop``) against
factoring the smaller face afresh, the baseline.

A snapback's kink-space LCP walks along negative curvature: each step removes one index from
a face of several hundred rows and tries the next (on the 8 000 spheres of
``tension_3d.py --yade 8000``, 504 faces of median 720 rows in one event). For random
positive-definite faces of n rows and the index removed first, in the middle or last, this
times (best of 7):

- ``fresh``: what the face factor cache does below ``Tuning.drop_min`` rows, the block
  gathered, LAPACK ``potrf`` (``scipy.linalg.cho_factor``) and the factor packed;
- ``product form``: the trailing block unpacked and updated by ``chol_rank1`` (the product
  form, a few vectorised n² passes);
- ``numpy``: :func:`partfrac.solvers.face_cholesky.packed_drop`, rotations column by column;
- ``compiled``: its numba form (``partfrac.solvers.fused.packed_drop``), where numba is
  installed;

checks that the numpy and the compiled forms give the same bits and that the result is the
factor of the smaller matrix, and prints a table with the ratios to the fresh factor.

Run::

    OPENBLAS_NUM_THREADS=1 python benchmarks/face_drop.py
    OPENBLAS_NUM_THREADS=1 python benchmarks/face_drop.py --sizes 500 720 2000
"""

from __future__ import annotations

import argparse

import numpy as np
import scipy.linalg as sla
from fused_kernels import _best_us, _same  # a sibling: the same timing and bit comparison

from partfrac.solvers import fused
from partfrac.solvers.face_cholesky import chol_rank1, pack, packed_drop, unpack


def _best_ms(f) -> float:  # noqa: ANN001 - a callable
    """The best of 7 single calls, ms (``fused_kernels._best_us`` with one call a batch)."""
    return 1e-3 * _best_us(f, 1)


def _fresh(M: np.ndarray, keep: np.ndarray) -> np.ndarray:
    U, _ = sla.cho_factor(M[np.ix_(keep, keep)], check_finite=False)
    return pack(np.triu(U).T)


def _product_form(ap: np.ndarray, n: int, k: int) -> np.ndarray:
    """The product form's drop of one index (chol_rank1 on the trailing rows)."""
    start, end = k * (k + 1) // 2, n * (n + 1) // 2
    R = np.zeros((n - k - 1, n))
    R[np.tri(n, dtype=bool)[k + 1 :]] = ap[start + k + 1 : end]
    T = chol_rank1(R[:, k + 1 :], R[:, k].copy(), 1.0)
    assert T is not None
    R[:, k:-1] = T
    return np.concatenate([ap[:start], R[:, :-1][np.tri(n - 1, dtype=bool)[k:]]])


def main(argv: list[str] | None = None) -> None:
    ap_ = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap_.add_argument("--sizes", type=int, nargs="+", default=[200, 500, 720, 1000, 2000])
    args = ap_.parse_args(argv)
    compiled = fused.packed_drop()
    if compiled is None:
        print("numba is not installed: the compiled column is left out")
    rng = np.random.default_rng(0)
    print(
        "| rows | index removed | fresh [ms] | product form [ms] | numpy [ms] | compiled [ms] "
        "| fresh / numpy | fresh / compiled | same bits | error vs fresh |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for n in args.sizes:
        A = rng.standard_normal((n, n))
        M = A @ A.T / n + np.eye(n)  # eigenvalues in [1, ~5]
        ap = pack(np.linalg.cholesky(M))
        for where, k in (("first", 0), ("middle", n // 2), ("last", n - 1)):
            keep = np.r_[0:k, k + 1 : n]
            t_fresh = _best_ms(lambda: _fresh(M, keep))  # noqa: B023 - called at once
            t_prod = _best_ms(lambda: _product_form(ap, n, k))  # noqa: B023
            t_np = _best_ms(lambda: packed_drop(ap, n, k))  # noqa: B023
            out = packed_drop(ap, n, k)
            ref = unpack(_fresh(M, keep), n - 1)
            err = float(np.abs(unpack(out, n - 1) - ref).max() / np.abs(ref).max())
            if compiled is not None:
                t_c = _best_ms(lambda: compiled(ap, n, k))  # noqa: B023
                same = str(_same(out, compiled(ap, n, k)))
                c_cols = f"{t_c:.3f} | {t_fresh / t_np:.2f}× | {t_fresh / t_c:.1f}× | {same}"
            else:
                c_cols = f"– | {t_fresh / t_np:.2f}× | – | –"
            print(
                f"| {n} | {where} | {t_fresh:.3f} | {t_prod:.3f} | {t_np:.3f} | {c_cols} "
                f"| {err:.1e} |"
            )


if __name__ == "__main__":
    main()

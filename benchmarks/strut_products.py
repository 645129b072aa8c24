"""The products with the compatibility matrix as compiled strut loops
(``partfrac.solvers.fused.StrutProducts``) against scipy's CSR products they replace.

Builds the event driver of a 3D direct-tension specimen (3D 1A seed 0 by default, or the
count-matched spheres of ``tension_3d.py --yade`` with ``--csv FILE --box L d d``) with the
compiled passes, and times, on random vectors, ``B u`` (every DOF), ``Bf v`` (the free DOFs)
and ``Bfᵀ p`` with scipy's CSR product (the baseline) and with the strut loops (best of 7
batches), checks that both give the same bits and prints a table with the ratio.

Needs numba (``pip install 'partfrac[fast]'``); without it it says so and stops.

Run::

    OPENBLAS_NUM_THREADS=1 python benchmarks/strut_products.py
    OPENBLAS_NUM_THREADS=1 python benchmarks/strut_products.py --csv spheres_7996.csv \\
        --box 135.01176085317442 50.62941031994041 50.62941031994041
"""

from __future__ import annotations

import argparse

import numpy as np
from fused_kernels import _best_us, _same, compiled_case  # a sibling: the same timing

from partfrac.solvers import events


def main(argv: list[str] | None = None) -> None:
    case = compiled_case(argparse.ArgumentParser(description=__doc__.split("\n\n")[0]), argv)
    if case is None:
        return
    spec = case[1]
    drv = events.EventDriver(spec.problem, events.SolverOptions(compiled="on"))
    if drv._pB is None or drv._pBf is None:
        print("the strut loops were refused for this problem (not a plain B): nothing to time")
        return
    rng = np.random.default_rng(0)
    u = rng.standard_normal(drv.B.shape[1])
    v = rng.standard_normal(drv.Bf.shape[1])
    p = rng.standard_normal(drv.Bf.shape[0])
    cases = [
        ("B u", lambda: drv.B @ u, lambda: drv._pB.dot(u)),
        ("Bf v", lambda: drv.Bf @ v, lambda: drv._pBf.dot(v)),
        ("Bfᵀ p", lambda: drv.BfT @ p, lambda: drv._pBf.tdot(p)),
    ]
    print("| product | scipy CSR [µs] | strut loops [µs] | scipy / loops | same bits |")
    print("|---|---|---|---|---|")
    for name, base, new in cases:
        t_base, t_new = _best_us(base, 200), _best_us(new, 200)
        same = _same(np.asarray(base()), new())
        print(f"| {name} | {t_base:.1f} | {t_new:.1f} | {t_base / t_new:.2f}× | {same} |")


if __name__ == "__main__":
    main()

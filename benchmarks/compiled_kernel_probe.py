"""How much a compiled, fused kernel saves on one of the event driver's per-strut passes.

About half of an event's time before the peak goes to selections over every strut
(BENCHMARKS.md, session 12). Fusing them into compiled loops (e.g. numba) is the next step
named there; this probe measures what it buys on one of them before any code is written:
the event parameters of every strut and their minimum (``_event_times`` and ``min``, the
driver's numpy form and its oracle) against two numba loops (one with branches, one with
conditional selects and the minimum after), on arrays of the size of the count-matched
8 000-sphere run (36 631 struts), with the bits compared. numba is not a
dependency of partfrac; where it is not installed the probe says so and stops.

Run::

    OPENBLAS_NUM_THREADS=1 python benchmarks/compiled_kernel_probe.py [--struts M]
"""

from __future__ import annotations

import argparse
import importlib.util
import time
from collections.abc import Callable

import numpy as np

from partfrac.solvers.events import _event_times


def _best_us(f: Callable[[], object], reps: int) -> float:
    best = np.inf
    for _ in range(5):
        t = time.perf_counter()
        for _ in range(reps):
            f()
        best = min(best, (time.perf_counter() - t) / reps)
    return best * 1e6


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--struts", type=int, default=36631, help="array length (struts)")
    ap.add_argument("--reps", type=int, default=400, help="calls per timing (best of 5)")
    a = ap.parse_args(argv)
    if importlib.util.find_spec("numba") is None:
        print("numba is not installed (pip install numba): probe skipped")
        return
    import numba

    @numba.njit(error_model="numpy")  # IEEE division, as numpy: no ZeroDivisionError
    def fused(r, ztol, lo, hi, d_ref):  # noqa: ANN001, ANN202 - a numba kernel
        out = np.empty(r.size)
        best = np.inf
        for i in range(r.size):
            ri = r[i]
            if not abs(ri) > ztol:  # at rest, or a NaN rate
                t = np.inf
            else:
                t = ((hi[i] if ri > 0.0 else lo[i]) - d_ref[i]) / ri
                if t < 0.0:
                    t = 0.0
            out[i] = t
            best = min(best, t)
        return out, best

    @numba.njit(error_model="numpy")  # IEEE division, as numpy: no ZeroDivisionError
    def branchless(r, ztol, lo, hi, d_ref):  # noqa: ANN001, ANN202 - a numba kernel
        out = np.empty(r.size)
        for i in range(r.size):  # conditional selects, no early exit (LLVM may vectorise)
            ri = r[i]
            t = ((hi[i] if ri > 0.0 else lo[i]) - d_ref[i]) / ri
            t = t if abs(ri) > ztol else np.inf
            out[i] = 0.0 if t < 0.0 else t
        return out, out.min()

    rng = np.random.default_rng(0)
    m = a.struts
    r = rng.standard_normal(m)
    r[rng.random(m) < 0.3] = 0.0  # struts at rest
    lo, hi = rng.standard_normal(m) - 2.0, rng.standard_normal(m) + 2.0
    lo[::7], hi[::11] = -np.inf, np.inf  # unbounded sides, as elastic and softening struts
    d_ref = 0.1 * rng.standard_normal(m)
    ztol = 1e-10 * float(np.abs(r).max())
    ref = _event_times(r, ztol, lo, hi, d_ref)
    t_np = _best_us(lambda: _event_times(r, ztol, lo, hi, d_ref).min(), a.reps)
    print(f"numba {numba.__version__}, {m} struts")
    print("| kernel | µs per call | numpy / this | the same bits |")
    print("|---|---|---|---|")
    print(f"| numpy (_event_times + min) | {t_np:.1f} | 1.00 | — |")
    for name, k in (
        ("numba, one fused loop", fused),
        ("numba, selects, then the minimum", branchless),
    ):
        out, best = k(r, ztol, lo, hi, d_ref)
        same = bool(np.array_equal(ref.view(np.int64), out.view(np.int64)) and ref.min() == best)
        t = _best_us(lambda k=k: k(r, ztol, lo, hi, d_ref), a.reps)
        print(f"| {name} | {t:.1f} | {t_np / t:.2f} | {same} |")


if __name__ == "__main__":
    main()

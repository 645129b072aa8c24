"""Per-event saving in 3D of the per-strut passes fused into compiled loops.

Runs a whole 3D direct-tension run with ``SolverOptions.compiled`` ``off`` (the numpy array
passes: the baseline) and ``on`` (:mod:`partfrac.solvers.fused`, numba), alternating, in one
process, by default 3D 1A seed 0 to 10 % of the peak; with ``--csv FILE --box L d d --stop
0.2`` the count-matched packing of ``tension_3d.py --yade`` (the spheres it writes) to 20 %
of the peak. ``--repeat N`` runs each N times (off, on, off, on, …): the machine's speed
drifts, so the ratio is taken from the sums of the alternating runs.

Every run must give the first's bits (the column ``same bits``: every step's load, control
and energy-balance error equal). The compiled kernels are compiled (or loaded from numba's
cache) by a short warm-up run before the first timed one. It prints steps, status, CPU time
and the final load of each run, then the ratio of the CPU times, off over on. Compare rows
of one invocation, not across invocations.

Needs numba (``pip install 'partfrac[fast]'``); without it it says so and stops.

Run::

    OPENBLAS_NUM_THREADS=1 python benchmarks/fused_3d.py                 # 3D 1A, ≈ 2 min
    OPENBLAS_NUM_THREADS=1 python benchmarks/fused_3d.py --csv spheres_7996.csv \\
        --box 135.01176085317442 50.62941031994041 50.62941031994041 --stop 0.2
"""

from __future__ import annotations

import argparse
import time
from typing import Any

from columns_ahead_3d import (  # a sibling script
    add_specimen_arguments,
    print_runs,
    print_specimen,
    run_row,
    spec_of,
)

import partfrac
from partfrac.solvers.fused import available


def _run(spec: Any, compiled: str, stop: float, max_steps: int | None = None) -> dict[str, Any]:
    kw: dict[str, Any] = {} if max_steps is None else {"max_steps": max_steps}
    c0 = time.process_time()
    res = partfrac.run(spec, driver="events", stop_fraction=stop, compiled=compiled, **kw)
    return run_row(compiled, res, time.process_time() - c0)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    add_specimen_arguments(ap)
    ap.add_argument("--repeat", type=int, default=1, help="runs of each variant, alternating")
    a = ap.parse_args(argv)
    if not available():
        print("numba is not installed (pip install 'partfrac[fast]'): nothing to compare")
        return
    spec = spec_of(a)
    print_specimen(a, spec)
    _run(spec, "on", a.stop, max_steps=20)  # compile (or load the cache) outside the timing
    rows = []
    for _ in range(max(a.repeat, 1)):
        rows += [_run(spec, "off", a.stop), _run(spec, "on", a.stop)]
    print_runs(rows)
    off = sum(r["cpu_s"] for r in rows if r["variant"] == "off")
    on = sum(r["cpu_s"] for r in rows if r["variant"] == "on")
    print(f"off / on CPU: {off / on:.3f}")


if __name__ == "__main__":
    main()

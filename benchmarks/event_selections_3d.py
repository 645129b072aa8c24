"""Per-event savings in 3D of three selections of the event driver, each against a plain
form of the same selection, in one process.

* ``EventDriver._branches`` (side, branch and tangent of every strut for an increment): the
  plain form selects over every strut with full masks; the new one writes the kinks' sides
  and gathers the left branch on the flagged struts only.
* ``EventDriver._refined_enough`` (may an increment's refinement be skipped?): the plain form
  compares the residual with ``|Bᵀ| |k_t (B v + μ b_c)| + |μ f|`` at the worst DOF, one
  product with ``|Bᵀ|`` per increment; the new one with the largest single term, a lower
  bound of that sum, one pass over the struts (never looser: it skips only where the plain
  one does).
* ``_event_times`` (each strut's parameter to its next event): the plain form divides both
  bounds and selects; the new one selects the bound and divides once.

The plain forms are those of the tests (``tests/unit/test_branches_refine.py``), patched in
for the ``plain`` rows. The variants run alternately (plain, new, plain, new, …) so that a
drift of the machine's speed reaches both; each row is one whole run, by default 3D 1A seed
0 to 10 % of the peak (``--csv FILE --box L d d --stop 0.2``: the count-matched packing of
``tension_3d.py --yade``). The runs must be the same bit for bit (column ``same bits``:
every step's load, control and energy-balance error equal to the first row's). It prints
steps, status, CPU time and the final load per row, then the ratio of the variants' least
CPU times. Compare rows of one invocation only.

Run::

    OPENBLAS_NUM_THREADS=1 python benchmarks/event_selections_3d.py               # ≈ 2 min
    OPENBLAS_NUM_THREADS=1 python benchmarks/event_selections_3d.py --csv spheres_7996.csv \\
        --box 135.01176085317442 50.62941031994041 50.62941031994041 --stop 0.2 --repeat 1
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np
from columns_ahead_3d import (  # a sibling script
    add_specimen_arguments,
    print_runs,
    print_specimen,
    run_row,
    spec_of,
)

import partfrac
from partfrac.solvers import events


def plain_branches(self: Any, r: Any, kinks: Any, act: Any, sides: Any) -> Any:
    flag, br_p, br_m, k_p, k_m, soft_side = sides
    side = np.where(r >= 0, 1, -1).astype(np.int8)
    active = np.zeros(r.size, dtype=bool)
    active[kinks] = act
    on_kink = np.zeros(r.size, dtype=bool)
    on_kink[kinks] = True
    side = np.where(active, soft_side, np.where(on_kink, -soft_side, side)).astype(np.int8)
    left = flag & (side < 0)
    return side, np.where(left, br_m, br_p).astype(np.int8), np.where(left, k_m, k_p)


def plain_refined_enough(
    self: Any, exact: bool, res: Any, mu: float, k_t: Any, Bv: Any, bc: Any, f_drive: Any
) -> bool:
    if not exact:
        return False
    if not hasattr(self, "_plain_absBfT"):
        self._plain_absBfT = abs(self.BfT)
    terms = self._plain_absBfT @ np.abs(k_t * (Bv + mu * bc)) + abs(mu) * np.abs(f_drive)
    return bool(np.abs(res).max() <= self.tuning.refine_skip * float(terms.max(initial=0.0)))


def plain_event_times(r: Any, ztol: float, lo: Any, hi: Any, d_ref: Any) -> Any:
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = np.where(r > ztol, (hi - d_ref) / r, np.where(r < -ztol, (lo - d_ref) / r, np.inf))
    return np.maximum(tau, 0.0)


PLAIN = {
    (events.EventDriver, "_branches"): plain_branches,
    (events.EventDriver, "_refined_enough"): plain_refined_enough,
    (events, "_event_times"): plain_event_times,
}


def _run(spec: Any, plain: bool, stop: float) -> dict[str, Any]:
    saved = {key: getattr(*key) for key in PLAIN}
    try:
        if plain:
            for (owner, name), f in PLAIN.items():
                setattr(owner, name, f)
        c0 = time.process_time()
        res = partfrac.run(spec, driver="events", stop_fraction=stop)
        cpu = time.process_time() - c0
    finally:
        for (owner, name), f in saved.items():
            setattr(owner, name, f)
    return run_row("plain" if plain else "new", res, cpu)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    add_specimen_arguments(ap)
    ap.add_argument("--repeat", type=int, default=2, help="runs of each variant (alternating)")
    a = ap.parse_args(argv)
    spec = spec_of(a)
    print_specimen(a, spec)
    rows = [_run(spec, plain, a.stop) for _ in range(a.repeat) for plain in (True, False)]
    print_runs(rows)
    best = {v: min(r["cpu_s"] for r in rows if r["variant"] == v) for v in ("plain", "new")}
    print(f"plain / new CPU (least of each): {best['plain'] / best['new']:.3f}")


if __name__ == "__main__":
    main()

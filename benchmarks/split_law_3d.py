"""Per-event saving in 3D of the strut law split between virgin and damaged struts.

Runs a whole 3D direct-tension run twice in one process, by default 3D 1A seed 0 to 10 % of
the peak; with ``--csv FILE --box L d d --stop 0.2`` the count-matched packing of
``tension_3d.py --yade`` (the spheres it writes) to 20 % of the peak:

* ``whole law``: the event driver evaluates the law's force, branch, bounds, kinks and
  states on every strut by the law's general selections (an adapter with
  :class:`partfrac.material.law.SplitLaw`'s methods that calls the whole ``StrutLaw``: the
  baseline);
* ``split``: the driver's own :class:`SplitLaw`: virgin struts by their closed forms, the
  damaged (and brittle) ones by the law on their subset.

The two must give the same run bit for bit (the column ``same bits``: every step's load,
control and energy-balance error equal). It prints steps, status, CPU time, the final load,
the largest damaged fraction, then the ratio of the CPU times. Compare rows of one
invocation, not across invocations (the machine's other load changes both).

Run::

    OPENBLAS_NUM_THREADS=1 python benchmarks/split_law_3d.py               # 3D 1A, ≈ 1 min
    OPENBLAS_NUM_THREADS=1 python benchmarks/split_law_3d.py --csv spheres_7996.csv \\
        --box 135.01176085317442 50.62941031994041 50.62941031994041 --stop 0.2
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
from partfrac.material.law import SplitLaw, StrutLaw
from partfrac.solvers import events


class WholeLaw(SplitLaw):
    """The baseline: :class:`SplitLaw`'s methods on the whole law, every strut the "rest"."""

    def rest(self, kappa: Any) -> tuple[Any, StrutLaw]:
        return np.arange(self.law.n_struts), self.law

    def force(self, delta: Any, kappa: Any) -> Any:
        return self.law.force(delta, kappa)

    def branch(self, delta: Any, kappa: Any) -> Any:
        return self.law.branch(delta, kappa)

    def bounds(self, branch: Any, kappa: Any) -> Any:
        return self.law.bounds(branch, kappa)


def _run(spec: Any, whole: bool, stop: float) -> dict[str, Any]:
    original = events.EventDriver.__init__

    def init(self: events.EventDriver, *a: Any, **k: Any) -> None:
        original(self, *a, **k)
        if whole:
            self.split = WholeLaw(self.law)

    events.EventDriver.__init__ = init  # type: ignore[method-assign]
    try:
        c0 = time.process_time()
        res = partfrac.run(spec, driver="events", stop_fraction=stop)
        cpu = time.process_time() - c0
    finally:
        events.EventDriver.__init__ = original  # type: ignore[method-assign]
    h = res.history
    damaged = (h.column("n_softening") + h.column("n_unloading") + h.column("n_open")).max()
    row = run_row("whole law" if whole else "split", res, cpu)
    row["damaged"] = float(damaged) / spec.problem.law.n_struts
    return row


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    add_specimen_arguments(ap)
    a = ap.parse_args(argv)
    spec = spec_of(a)
    print_specimen(a, spec)
    rows = [_run(spec, True, a.stop), _run(spec, False, a.stop)]
    print_runs(rows, {"most damaged": lambda r: f"{100 * r['damaged']:.1f} %"})
    print(f"whole law / split CPU: {rows[0]['cpu_s'] / rows[1]['cpu_s']:.2f}")


if __name__ == "__main__":
    main()

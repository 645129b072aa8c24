"""Each compiled per-strut pass (``partfrac.solvers.fused``) against the numpy form it
replaces, on the arguments of a real event.

Runs the event driver on a 3D direct-tension specimen (3D 1A seed 0 by default, or the
count-matched spheres of ``tension_3d.py --yade`` with ``--csv FILE --box L d d``) for
``--steps`` events with the compiled passes, keeping the arguments of the last call of
each kernel. Then, for each kernel, it times the numpy form (the baseline: ``SplitLaw``'s
branch, tangent, bounds and force, ``_event_times``, ``_update_kappa``, ``_kinks``,
``_classify`` and ``_rate_signs``, the law's subset for the ``_at`` passes) and the compiled
loop on those arguments (the best of 7
batches), checks that both give the same bits, and prints a table with the ratio.

Needs numba (``pip install 'partfrac[fast]'``); without it it says so and stops.

Run::

    OPENBLAS_NUM_THREADS=1 python benchmarks/fused_kernels.py
    OPENBLAS_NUM_THREADS=1 python benchmarks/fused_kernels.py --csv spheres_7996.csv \\
        --box 135.01176085317442 50.62941031994041 50.62941031994041 --steps 6000
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from columns_ahead_3d import add_specimen_arguments, print_specimen, spec_of  # a sibling

from partfrac.solvers import events, fused


def _best_us(f: Callable[[], Any], n: int = 50) -> float:
    f()
    best = np.inf
    for _ in range(7):
        t = time.perf_counter()
        for _ in range(n):
            f()
        best = min(best, (time.perf_counter() - t) / n)
    return 1e6 * best


def _bits(x: Any) -> list[np.ndarray]:
    xs = x if isinstance(x, tuple) else (x,)
    return [np.ascontiguousarray(a) for a in xs]


def _same(a: Any, b: Any) -> bool:
    pa, pb = _bits(a), _bits(b)
    return len(pa) == len(pb) and all(
        x.dtype == y.dtype
        and x.shape == y.shape
        and np.array_equal(
            x.view(np.int64) if x.dtype == np.float64 else x,
            y.view(np.int64) if y.dtype == np.float64 else y,
        )
        for x, y in zip(pa, pb, strict=True)
    )


def _capture(spec: Any, steps: int) -> tuple[events.EventDriver, dict[str, tuple[Any, ...]]]:
    """A driver run for ``steps`` events and the last arguments of each compiled pass."""
    seen: dict[str, tuple[Any, ...]] = {}
    names = (
        "branch_tangent",
        "branch_tangent_at",
        "event_times",
        "history_force",
        "kinks",
        "states_signs",
        "dissipation_at",
    )
    originals = {n: getattr(fused.FusedPasses, n) for n in names}

    def keep(name: str) -> Callable[..., Any]:
        def wrapped(self: fused.FusedPasses, *args: Any) -> Any:
            seen[name] = tuple(
                np.array(a, copy=True) if isinstance(a, np.ndarray) else a for a in args
            )
            return originals[name](self, *args)

        return wrapped

    for n in names:
        setattr(fused.FusedPasses, n, keep(n))
    try:
        drv = events.EventDriver(
            spec.problem, events.SolverOptions(compiled="on", max_steps=steps, stop_fraction=0.2)
        )
        drv.run()
    finally:
        for n, f in originals.items():
            setattr(fused.FusedPasses, n, f)
    return drv, seen


def _numpy_forms(drv: events.EventDriver) -> dict[str, Callable[..., Any]]:
    split = drv.split

    def branch_tangent(delta: Any, kappa: Any) -> Any:
        br = split.branch(delta, kappa)
        return br, split.tangent(br, kappa)

    def branch_tangent_at(at: Any, d_at: Any, kappa: Any) -> Any:
        sub = drv.law.subset(at)
        br = sub.branch(d_at, kappa[at])
        return br, sub.tangent(br, kappa[at])

    def dissipation_at(at: Any, kappa: Any, D: Any) -> Any:
        D[at] = drv.law.subset(at).dissipated_energy(kappa[at])
        return D

    def event_times(r: Any, branch: Any, kappa: Any, flag: Any, kv: Any, delta: Any) -> Any:
        lo, hi = split.bounds(branch, kappa)
        ztol = 1e-10 * float(np.abs(r).max())
        tau = events._event_times(r, ztol, lo, hi, np.where(flag, kv, delta))
        return tau, np.array(float(tau.min())), np.array(ztol)

    def history_force(delta: Any, kappa: Any) -> Any:
        kap = drv._update_kappa(delta, kappa)
        return kap, split.force(delta, kap)

    def kinks(delta: Any, kappa: Any) -> Any:
        fp, drv.fused = drv.fused, None
        try:
            return drv._kinks(delta, kappa)
        finally:
            drv.fused = fp

    def states_signs(r: Any, ztol: Any, kappa: Any, branch: Any, rate_sign: Any) -> Any:
        return drv._classify(kappa, branch), events._rate_signs(r, ztol, rate_sign)

    return {
        "branch_tangent": branch_tangent,
        "event_times": event_times,
        "history_force": history_force,
        "kinks": kinks,
        "states_signs": states_signs,
        "branch_tangent_at": branch_tangent_at,
        "dissipation_at": dissipation_at,
    }


def compiled_case(
    ap: argparse.ArgumentParser, argv: list[str] | None
) -> tuple[argparse.Namespace, Any] | None:
    """The options (with :func:`add_specimen_arguments`) and the spec they name, its header
    printed; None, said so, where numba is not installed (shared with strut_products.py)."""
    add_specimen_arguments(ap)
    a = ap.parse_args(argv)
    if not fused.available():
        print("numba is not installed (pip install 'partfrac[fast]'): nothing to compare")
        return None
    spec = spec_of(a)
    print_specimen(a, spec)
    return a, spec


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--steps", type=int, default=2000, help="events before the state is taken")
    case = compiled_case(ap, argv)
    if case is None:
        return
    a, spec = case
    drv, seen = _capture(spec, a.steps)
    assert drv.fused is not None
    law = drv.law
    damaged = int(np.count_nonzero(seen["history_force"][1] > law.d_p))
    print(f"# the arguments of event {a.steps}: {damaged} of {law.n_struts} struts damaged")
    forms = _numpy_forms(drv)
    print("| pass | numpy [µs] | compiled [µs] | numpy / compiled | same bits |")
    print("|---|---|---|---|---|")
    tot_np = tot_c = 0.0
    for name, args in seen.items():
        mine = getattr(drv.fused, name)

        def compiled(mine: Callable[..., Any] = mine, args: tuple[Any, ...] = args) -> Any:
            out = mine(*args)
            if out is None:  # dissipation_at: in place, into its last argument
                return args[-1]
            return tuple(np.asarray(o) for o in out)

        def plain(f: Callable[..., Any] = forms[name], args: tuple[Any, ...] = args) -> Any:
            return f(*args)

        same = _same(compiled(), plain())
        t_np, t_c = _best_us(plain), _best_us(compiled)
        tot_np, tot_c = tot_np + t_np, tot_c + t_c
        print(f"| {name} | {t_np:.0f} | {t_c:.0f} | {t_np / t_c:.2f} | {'yes' if same else 'NO'} |")
    print(f"| all | {tot_np:.0f} | {tot_c:.0f} | {tot_np / tot_c:.2f} | |")


if __name__ == "__main__":
    main()

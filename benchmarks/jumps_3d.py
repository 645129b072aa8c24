"""Where a 3D run's time goes: jumps, the indirect search, refinements, the law.

Runs a whole 3D direct-tension run (default 3D 1A seed 0, to 10 % of the peak) twice in one
process:

* ``baseline``: the plain code paths, restored by switches:
  - the jump's L-BFGS on the displacements themselves (``events.whitening`` returning None);
  - the jump's eigensolve and Newton polish factored by SuperLU up to 30 000 free DOF
    (``events.factorize_indefinite`` replaced; the plain polish calls ``splu`` directly,
    here ``linear.factorize(K, "superlu")``);
  - the best-first indirect search evaluating each neighbour set by its own dense solve
    (``lcp_indirect._neighbour_violations`` returning None);
  - the fast path refining every increment once a strut is open
    (``events.EventDriver._refined_enough`` told the face tangent is inexact there);
* ``current``: the code as it is (L-BFGS in the variables whitened by the Cholesky factor of
  the tangent with the soft struts made elastic; CHOLMOD's LDLᵀ; neighbour violations from
  one inverse by bordering and deletion; the face path's refinement on its residual test).

The law's selections (``branch``, ``tangent``, ``bounds``, the nearest kink) are the same
code in both (they were rewritten without a change of a bit, see the tests); their gain is
in the rows of BENCHMARKS.md measured before and after.

It prints, per variant: steps, CPU time of the run, CPU time in jumps and in the indirect
search, sparse solves, the final load, the jumps' released energy, the worst energy-balance
error; then the ratio baseline / current of the CPU times.

Run::

    OPENBLAS_NUM_THREADS=1 python benchmarks/jumps_3d.py              # 3D 1A, ≈ 3 min
    OPENBLAS_NUM_THREADS=1 python benchmarks/jumps_3d.py --size 2A    # ≈ 1–2 h
"""

from __future__ import annotations

import argparse
import contextlib
import time
from collections.abc import Iterator
from typing import Any

import numpy as np

import partfrac
import partfrac.solvers.complementarity as complementarity
import partfrac.solvers.events as events
import partfrac.solvers.lcp_indirect as lcp_indirect
from partfrac.solvers import linear
from partfrac.specimens.tension import direct_tension


@contextlib.contextmanager
def _patched(obj: Any, name: str, value: Any) -> Iterator[None]:
    old = getattr(obj, name)
    setattr(obj, name, value)
    try:
        yield
    finally:
        setattr(obj, name, old)


def _timed(obj: Any, name: str, into: list[float]) -> contextlib.AbstractContextManager[None]:
    f = getattr(obj, name)

    def g(*a: Any, **k: Any) -> Any:
        c = time.process_time()
        try:
            return f(*a, **k)
        finally:
            into.append(time.process_time() - c)

    return _patched(obj, name, g)


def _old_jump_factor(K: Any) -> linear.Factor:
    """The jump's factorization of the baseline: SuperLU up to 30 000 free DOF (then
    ``JUMP_LDL_MIN_DOF``), CHOLMOD's LDLᵀ above."""
    if K.shape[0] <= 30_000:
        return linear.factorize(K, "superlu")
    return linear.factorize_indefinite(K)


def _run(size: str, seed: int, variant: str) -> dict[str, float]:
    jumps: list[float] = []
    indirect: list[float] = []
    refined = events.EventDriver._refined_enough
    with contextlib.ExitStack() as stack:
        if variant == "baseline":
            stack.enter_context(_patched(events, "whitening", lambda K: None))
            stack.enter_context(_patched(events, "factorize_indefinite", _old_jump_factor))
            stack.enter_context(
                _patched(lcp_indirect, "_neighbour_violations", lambda M, b, A: None)
            )

            def old_refined(self: Any, exact: bool, *a: Any) -> bool:
                # the baseline's face path passes the base operator's exactness
                face = getattr(self, "_face_exact", None)
                return bool(refined(self, exact if face is None else face, *a))

            face_result = events.EventDriver._face_result

            def fr(self: Any, ft: Any, exact: bool, *a: Any, **k: Any) -> Any:
                self._face_exact = exact
                try:
                    return face_result(self, ft, exact, *a, **k)
                finally:
                    self._face_exact = None

            stack.enter_context(_patched(events.EventDriver, "_refined_enough", old_refined))
            stack.enter_context(_patched(events.EventDriver, "_face_result", fr))
        stack.enter_context(_timed(events.EventDriver, "_jump", jumps))
        stack.enter_context(_timed(complementarity, "solve_indirect", indirect))
        spec = direct_tension(size, dim=3, seed=seed)
        c0, t0 = time.process_time(), time.perf_counter()
        out = partfrac.run(spec, driver="events")
        cpu, wall = time.process_time() - c0, time.perf_counter() - t0
    h = out.history
    return {
        "steps": h.n_steps,
        "cpu": cpu,
        "wall": wall,
        "jumps": len(jumps),
        "jump_cpu": sum(jumps),
        "indirect_cpu": sum(indirect),
        "solves": int(out.counters["n_solves"]),
        "final": float(h.column("P")[-1]),
        "jump_energy": float(h.column("jump_energy")[-1]),
        "balance": float(np.abs(h.column("energy_balance_error")).max()),
        "status": out.status,  # type: ignore[dict-item]
    }


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="1A")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    rows = {v: _run(args.size, args.seed, v) for v in ("baseline", "current")}
    print(f"3D {args.size} seed {args.seed}, whole run to 10 % of the peak")
    print(
        "| variant | steps | status | CPU [s] | jumps | jump CPU [s] | indirect CPU [s] | solves "
        "| final load [N] | jump energy [N·mm] | max balance error |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for v, r in rows.items():
        print(
            f"| {v} | {r['steps']} | {r['status']} | {r['cpu']:.1f} | {r['jumps']} "
            f"| {r['jump_cpu']:.1f} | {r['indirect_cpu']:.1f} | {r['solves']} "
            f"| {r['final']:.10g} | {r['jump_energy']:.4g} | {r['balance']:.2g} |"
        )
    b, c = rows["baseline"], rows["current"]
    print(
        f"baseline / current CPU: whole run {b['cpu'] / c['cpu']:.2f}, jumps "
        f"{b['jump_cpu'] / max(c['jump_cpu'], 1e-9):.1f}, indirect search "
        f"{b['indirect_cpu'] / max(c['indirect_cpu'], 1e-9):.1f}"
    )


if __name__ == "__main__":
    main()

"""Per-event cost of the event driver in 3D: its savings against the plain path.

Runs the first ``--events`` events of a 3D direct-tension specimen twice in one process:

* ``plain``: every increment refined (two solves with the factor), every LCP face block
  ``M_AA`` Cholesky-factored afresh (LAPACK ``potrf``, O(q³) per event), and at every
  refactor of the low-rank reference every known strut's column solved again;
* ``current``: the refinement skipped where no strut is open (the factored operator is then
  the true tangent, see ``EventDriver._refined_enough``), the face factor kept across
  increments and grown by bordering (``complementarity.FaceFactors``, O(q²) per event), and
  ``H`` carried over a refactor by Woodbury (``LowRankTangent._rebase``) only with
  ``--rebase`` (off by default, see ``Tuning.rebase``), and the kink matrix ``M`` applied
  from a member-space ``G`` kept across events (``Tuning.member_g``; plain forms the q × q
  ``G`` and ``M`` per event).

Each variant is a :class:`~partfrac.solvers.options.Tuning` passed in its ``SolverOptions``.

``current`` also takes the fast path of an increment (``SolverOptions.face_guess``): the face
guessed from the way each kink strut was moving, one solve with that face's tangent
(``tangent.FaceTangent``), the kink-space LCP only where the guess cannot be made consistent.
``LCP`` is ``current`` without it, every increment solved as a kink-space LCP.

With ``--dense-m`` another variant, ``dense M``, is ``LCP`` with the kink matrix formed as a
q × q array per event, to show what the member-space ``G`` saves. ``--skip-plain`` leaves
``plain`` out (late in a 2A run it takes minutes per 30 events); ratios are then against
``LCP``.

It prints, per variant: events, CPU and wall time, sparse solves, face factorizations
(fresh / grown / reused), increments taken by the fast path and by the LCP, the final load
and its relative difference from the first variant, the worst energy-balance error; then
the ratios of CPU time.

Run::

    OPENBLAS_NUM_THREADS=1 python benchmarks/event_cost_3d.py                      # 1A, 1500 events
    OPENBLAS_NUM_THREADS=1 python benchmarks/event_cost_3d.py --size 2A --events 800
    OPENBLAS_NUM_THREADS=1 python benchmarks/event_cost_3d.py --size 2A --events 100 \
        --resume run2A/checkpoint.npz --skip-plain   # late events, thousands of kinks
"""

from __future__ import annotations

import argparse
import copy
import time

import partfrac.solvers.events as events
from partfrac.results.run import solve
from partfrac.solvers.options import SolverOptions, Tuning
from partfrac.specimens.tension import direct_tension


def tuning_of(variant: str, rebase: bool) -> Tuning:
    """The tuning of ``variant`` (``rebase``: carry ``H`` over refactors where allowed)."""
    if variant == "plain":
        # refine every increment, every face factored afresh, every known column solved
        # again at a refactor, the kinks' G and M formed as q × q arrays per event
        return Tuning(refine_skip=0.0, grow_max=-1, rebase=False, member_g=False)
    if variant == "dense M":
        return Tuning(rebase=rebase, member_g=False)
    return Tuning(rebase=rebase)


def _run(
    problem: object, n: int, variant: str, resume: object = None, *, rebase: bool = False
) -> dict[str, float]:
    counts: dict[str, int] = {}
    orig = events.EventDriver.run

    def run(self: events.EventDriver, **kw: object) -> object:
        try:
            return orig(self, **kw)  # type: ignore[arg-type]
        finally:
            f = self.faces
            counts.update(fresh=f.n_fresh, grown=f.n_grown, reused=f.n_reused)

    events.EventDriver.run = run  # type: ignore[method-assign]
    try:
        start = 0
        state = None
        if resume is not None:
            state = copy.deepcopy(resume)
            start = state.history.n_steps - 1  # type: ignore[attr-defined]
        t0, c0 = time.perf_counter(), time.process_time()
        face = "auto" if variant == "current" else "off"
        opts = SolverOptions(
            max_steps=start + n, face_guess=face, tuning=tuning_of(variant, rebase)
        )
        res = solve(problem, opts, resume=state)  # type: ignore[arg-type]
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    finally:
        events.EventDriver.run = orig  # type: ignore[method-assign]
    s = res.summary()
    return {
        "events": s["n_steps"] - 1 - start,
        "cpu": cpu,
        "wall": wall,
        "solves": s["n_solves"],
        "load": s["final_load"],
        "balance": s["max_energy_balance_error"],
        "softening": float(res.history.table()["n_softening"][-1]),
        "factorizations": s["n_factorizations"],
        "status": s["status"],
        "fast": int(res.counters.get("face_increments", 0)),
        "lcp": int(res.counters.get("lcp_increments", 0)),
        **counts,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size", default="1A", help="3D paper specimen (1A, 2A, 3A)")
    ap.add_argument("--events", type=int, default=1500)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rebase", action="store_true", help="current: carry H over refactors")
    ap.add_argument(
        "--dense-m",
        action="store_true",
        help="also run current with the q × q kink matrix formed per event (member_g off)",
    )
    ap.add_argument("--skip-plain", action="store_true", help="leave the slow plain variant out")
    ap.add_argument(
        "--resume",
        default=None,
        help="a checkpoint of the same specimen (the checkpoint.npz that `partfrac tension "
        "--dim 3 --specimen 2A` keeps in its output directory): time the next --events "
        "events from it",
    )
    args = ap.parse_args()
    problem = direct_tension(args.size, dim=3, seed=args.seed).problem
    state = None
    where = "first"
    if args.resume is not None:
        from partfrac.io.checkpoint import read_checkpoint

        state = read_checkpoint(args.resume, problem).state
        where = f"from step {state.history.n_steps - 1} ({args.resume}), next"
    names = [n for n in ("plain", "dense M", "LCP", "current") if n != "dense M" or args.dense_m]
    if args.skip_plain:
        names.remove("plain")
    rows = {name: _run(problem, args.events, name, state, rebase=args.rebase) for name in names}
    ref = rows[names[0]]
    print(f"3D {args.size} seed {args.seed}, {where} {args.events} events")
    print(
        "| variant | status | events | softening at end | CPU [s] | wall [s] | factorizations "
        "| solves | faces fresh / grown / reused | fast / LCP increments | final load [N] "
        f"| vs {names[0]} | max balance error |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name, r in rows.items():
        rel = abs(r["load"] - ref["load"]) / abs(ref["load"])
        print(
            f"| {name} | {r['status']} | {r['events']} | {r['softening']:.0f} | {r['cpu']:.1f} "
            f"| {r['wall']:.1f} | {r['factorizations']} | {r['solves']} "
            f"| {r['fresh']} / {r['grown']} / {r['reused']} | {r['fast']} / {r['lcp']} "
            f"| {r['load']:.6f} "
            f"| {rel:.1e} | {r['balance']:.1e} |"
        )
    for base in names[:-1]:
        for name in names[names.index(base) + 1 :]:
            print(f"CPU time {base} / {name} = {rows[base]['cpu'] / rows[name]['cpu']:.2f}")


if __name__ == "__main__":
    main()

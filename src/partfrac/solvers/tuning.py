"""The drivers' tuning: every choice of the solution path that is not a model parameter.

:class:`Tuning` holds the thresholds and switches that decide *how* a run gets its answer
(when a factor is reused or refactored, how many columns a solve takes at once, when the fast
path gives way to the complementarity problem, the step driver's Newton budget). Their
defaults are the values every run uses unless told otherwise, and are the only place these
values are written down: the drivers, tangents, complementarity solvers and linear solves read
them from the :class:`Tuning` on :class:`~partfrac.solvers.options.SolverOptions` passed to
them. A run records its tuning in ``summary.json`` (``parameters.tuning``) and in
``history.h5`` (root attribute ``tuning``, JSON).

Most fields only change the path (the same equilibrium states to round-off, other costs);
some change where round-off leads near-simultaneous events, and so the last bits of a run
(``rebase``, ``solve_block_bytes``, the face and LCP factor rules). The defaults reproduce
the results partfrac has always given.

This module is a leaf (it imports nothing of partfrac), so that every solver module can take
its defaults from it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

from partfrac.errors import PartfracError


class TuningError(PartfracError, ValueError):
    """A :class:`Tuning` field of the wrong type or out of range."""


#: Fields that are switches (bool); every other field is a count (int) or a float.
_BOOLS = ("rebase", "member_g")
#: Float fields and the least value each may take (inclusive) — ``inf`` allowed where noted.
_FLOATS = {
    "refine_skip": 0.0,
    "face_rate_tol": 0.0,
    "face_max_cond": 1.0,
    "unbounded_qp": 1.0,
    "step_tol": 0.0,
    "post_peak_step": 1.0,
    "least_step": 0.0,
}
#: Integer fields whose least value is not 0.
_INT_MIN = {
    "grow_max": -1,
    "face_pivots": 1,
    "face_backoff_max": 1,
    "face_max_rank": 1,
    "face_grow": 1,
    "rank1_block_bytes": 8,
    "ensure_block_bytes": 8,
    "solve_block_bytes": 8,
    "chatter_jump": 1,
    "max_newton": 1,
    "burst_events": 1,
    "max_krylov": 1,
    "stagnation": 1,
    "step_iterations": 1,
}


@dataclass(frozen=True)
class Tuning:
    """The solution path's thresholds and switches (see the module doc); frozen.

    Every field has the value partfrac uses by default; counts are numbers of struts, kinks,
    columns, increments or iterations, memory is in bytes. Pass a changed copy as
    ``SolverOptions(tuning=Tuning(rebase=True))`` or ``partfrac.run(..., tuning=...)``.
    """

    # ---------------------------------------------------------------- event driver
    #: Where no strut is open, an increment's refinement is skipped if its residual is below
    #: this share of the forces it sums (``EventDriver._refined_enough``; 0: always refine).
    refine_skip: float = 1e-11
    #: After this many empty pieces in a row (kinks chattering at one point) the driver looks
    #: for a jump (as where no increment exists); after 200 it stops with status ``stalled``.
    chatter_jump: int = 50
    #: The fast path of an increment (``EventDriver._face_increment``): solves with guessed
    #: faces before it leaves the increment to the kink-space complementarity problem.
    face_pivots: int = 8
    #: Where the guessed faces fail, the fast path's inertia-controlled active-set search
    #: changes the face at most this many times (3D 2A after its peak needs more than 64:
    #: hundreds of softening struts unload in one increment).
    face_active_max: int = 1024
    #: ... and where no stable face exists, its indirect search tries every side of at most
    #: this many kinks in dispute (``EventDriver._unstable_branch``; 2⁸ solves at most).
    face_disputed_max: int = 8
    #: The kink-space search for a snapback or an unstable branch
    #: (:func:`~partfrac.solvers.complementarity.solve_indirect`) is only run up to this many
    #: kinks; beyond, where neither the fast path nor the LCP finds an increment, the driver
    #: jumps at fixed control to a stable equilibrium of lower energy (on 3D 2A after its
    #: peak, at q ≈ 2 700, that search had not returned after many minutes).
    indirect_max_kinks: int = 1000
    #: A kink strut's rate contradicts its side beyond this share of the largest strut rate
    #: (the same threshold below which the driver counts a strut as not moving).
    face_rate_tol: float = 1e-10
    #: After a miss of the fast path the next increment goes straight to the LCP, after two
    #: misses in a row the next two, and so on, doubling up to this many (a hit resets it).
    face_backoff_max: int = 64

    # ---------------------------------------------------------------- low-rank tangent
    #: ``columns="auto"`` keeps no dense columns from this many free DOFs on (solve mode).
    solve_columns_min_dof: int = 6000
    #: Solve mode: carry ``H`` over a refactor by Woodbury (``LowRankTangent._rebase``)
    #: instead of solving for every known strut again. Off by default: exact to round-off,
    #: but on 3D 1A seed 0 the round-off it changes reorders near-simultaneous events late in
    #: the softening and the run ends in kinks chattering (BENCHMARKS.md).
    rebase: bool = False
    #: Solve mode: the kink matrix ``M`` viewed from a member-space ``G`` kept across events
    #: (``_LowRankBase.kink_system``) instead of a q × q ``G`` formed per event.
    member_g: bool = True
    #: Solve mode: up to this many kinks the kink matrix is gathered dense from the
    #: member-space ``G`` (``_LowRankBase.kink_system``).
    dense_kinks: int = 512
    #: A change of the base on at most this many struts updates the member-space ``G`` by
    #: rank-1 terms (one members² pass each) instead of recomputing it (members² · ``|O|``).
    rank1_max: int = 4
    #: Row blocks of a rank-1 update of ``G``, bytes of the temporary.
    rank1_block_bytes: int = 32 * 2**20
    #: Largest dense block of one multi-column solve in ``LowRankTangent.ensure``, bytes.
    ensure_block_bytes: int = 256 * 2**20

    # ---------------------------------------------------------------- face tangent
    #: Refactor once more than this many struts differ from the factored face (3D 2A: a
    #: factorization costs about 90 single solves, BENCHMARKS.md).
    face_max_rank: int = 128
    #: After a failed refactor (the tangent not positive definite), this many increments
    #: (``FaceTangent.cool``, once per increment) find the face tangent unavailable.
    face_cooldown: int = 10
    #: Largest condition number of the face tangent's capacitance matrix accepted.
    face_max_cond: float = 1e12
    #: The guesses of one increment may differ from a fresh reference on up to this many
    #: times ``face_max_rank`` struts, or on as many as ``face_column_bytes`` of columns hold
    #: if that is more; beyond that the increment is left to the caller.
    face_grow: int = 4
    #: ... the memory of those columns (n_free × 8 bytes each), bytes: 1 GiB holds 2 150
    #: columns on 3D 2A, 258 on 3D 3A (520 000 free DOF), where ``face_grow``'s 512 applies.
    face_column_bytes: int = 2**30
    #: Where a strut joining the face has no column yet, this many more columns are solved in
    #: the same multi-column solve, for the struts expected to join next
    #: (``FaceTangent.expect``); 0 turns it off. 16 columns cost 1.2 ms a column on the
    #: 20 600-DOF factor of 8 000 spheres against 3.9 ms for one alone.
    face_prefetch: int = 16

    # ---------------------------------------------------------------- complementarity
    #: A cached LCP face grows by bordering by at most this many indices at a time; a larger
    #: change refactors (-1: every face factored afresh).
    grow_max: int = 8
    #: A cached LCP face loses at most this many indices at a time (``packed_drop``, one
    #: index after the other); more refactors.
    drop_max: int = 4
    #: ... and only from this many rows on: below, a fresh ``potrf`` of the face is about as
    #: fast (``benchmarks/face_drop.py``).
    drop_min: int = 500
    #: A cached LCP face follows a change of ``G`` by rank-1 terms only from this many rows
    #: on (below, a fresh ``potrf`` is as fast).
    update_min: int = 1000
    #: The kink-space descent (``complementarity.solve_descent``, on the problem scaled to a
    #: unit diagonal) stops as unbounded once ``½ zᵀMz + qᵀz < −unbounded_qp · max(|q|², 1)``
    #: (``inf``: L-BFGS-B runs to its own stop).
    unbounded_qp: float = 1e30

    # ---------------------------------------------------------------- linear solves
    #: CHOLMOD's solves of many columns go in blocks of this many bytes (about the size of
    #: the last-level cache, where the per-column cost is lowest; BENCHMARKS.md).
    solve_block_bytes: int = 32 * 2**20
    #: ``compiled="auto"`` compiles the per-strut passes of networks of at least this many
    #: struts only (every 3D paper specimen, no 2D one): importing numba costs ≈ 1–1.5 s.
    fused_min_struts: int = 10_000

    # ---------------------------------------------------------------- step driver
    #: Without effect, accepted so that tunings that set it still load: the ``steps``
    #: driver's Newton iterations of one step (its steps now minimise the step's potential).
    max_newton: int = 12
    #: Without effect, as ``max_newton``: when the Newton steps gave up on a merit that had
    #: not halved over this many iterations.
    stagnation: int = 4
    #: ``steps`` driver: halvings of a step before the driver takes a burst of exact events.
    max_halvings: int = 2
    #: ``steps`` driver: exact events of one burst.
    burst_events: int = 10
    #: ``steps`` driver: reuse a factor (as a preconditioner) while at most this many struts
    #: differ from it.
    reuse_rank: int = 16
    #: ``steps`` driver: Krylov iterations with a reused factor before the tangent is
    #: refactored.
    max_krylov: int = 25
    #: ``steps`` driver: relative equilibrium tolerance of a step that minimises the step's
    #: potential (``‖Bfᵀ P‖`` over the load or the largest strut strength); 1e-3 costs
    #: accuracy on 3D 1A, 1e-6 up to twice the solves for nothing measurable
    #: (``benchmarks/potential_prototype_3d.py``).
    step_tol: float = 1e-4
    #: ``steps`` driver: iterations of one such minimisation before the step is cut.
    step_iterations: int = 200
    #: ``steps`` driver: the largest load-point displacement of a step after the peak, over
    #: the one before it (``max_step``). Larger values cost fewer steps in the tail, which
    #: dissipates little per step, but can land a step on another crack path (2D 3A, seed 0:
    #: 5 gave a dissipated energy 3.7 % off the exact one at the stop, 1 gave 0.13 %).
    post_peak_step: float = 1.0
    #: ``steps`` driver: the least load-point displacement of a step, over ``max_step``; a
    #: step that small that still dissipates more than twice the step's energy is a jump.
    least_step: float = 1e-3
    #: ``steps`` driver: the live factor is refactored, not updated, where more struts than
    #: this changed slope (``partfrac.solvers.live_factor.MAX_RANK``).
    live_max_rank: int = 400

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            key = f"tuning.{f.name}"
            if f.name in _BOOLS:
                if not isinstance(value, bool):
                    raise TuningError(f"{key}: expected true or false, got {value!r}")
            elif f.name in _FLOATS:
                least = _FLOATS[f.name]
                if (
                    isinstance(value, bool)
                    or not isinstance(value, int | float)
                    or math.isnan(value)
                    or value < least
                ):
                    raise TuningError(f"{key}: expected a number >= {least:g}, got {value!r}")
            else:
                least = _INT_MIN.get(f.name, 0)
                if isinstance(value, bool) or not isinstance(value, int) or value < least:
                    raise TuningError(f"{key}: expected an integer >= {least}, got {value!r}")

    def as_dict(self) -> dict[str, Any]:
        """Every field by name (plain bools, ints and floats), as recorded with a result."""
        return asdict(self)


#: The default tuning (the one source of the defaults of functions that take a tuning).
DEFAULT_TUNING = Tuning()

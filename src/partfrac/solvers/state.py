"""The event and finite-step drivers' state: everything a run needs to go on from a step.

:class:`DriverState` is the whole state after a step, what the drivers hand out (to the
``on_step`` and ``checkpoint`` hooks, and at the end), what a checkpoint saves and what a
resumed run starts from (:mod:`partfrac.io.checkpoint`). It is frozen, and composed of frozen
parts grouped by meaning:

- :class:`Mechanics`: displacements ``u``, strut histories ``κ``, the released forces and
  work, the struts' signs, branches and states, the control and the load;
- :class:`PeakAndStop`: the peak, the snapback bookkeeping and how the run stands;
- :class:`Energy`: the external work, the work under displacement control, the jumps;
- :class:`Counts`: the releases, factorizations and solves;
- :class:`StepControl`: the finite-step driver's step size and last increment
  (:mod:`partfrac.solvers.steps`);
- :class:`Records`: the recorded history and the kept field snapshots;
- the caches' states (:mod:`partfrac.solvers.cache_states`): :class:`LowRankState` (or None:
  no low-rank tangent saved), :class:`FaceTangentState`, :class:`FaceFactorsState`, and the
  fast path's :class:`~partfrac.solvers.fast_path.FastPathCounts`.

A checkpoint is those states and nothing else. Every name of the flat state of earlier
versions (``state.u``, ``state.P_peak``, ``state.tangent_members``, ``state.face_skip``, ...)
stays readable as a property delegating to its part; the on-disk keys of a checkpoint are
those names (:class:`~partfrac.solvers.working_state.WorkingState` flattens and rebuilds).

The arrays of the parts are shared, not copied, when a state is handed out: the drivers
never change an array in place once it is in their state (they assign new ones), so a state
taken at a step keeps that step's arrays. The :class:`Records` are the run's own live
records, which go on growing (a checkpoint writer reads them at once).

:class:`RunOutcome` is what a driver returns.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from partfrac.solvers.cache_states import (
    FaceFactorsState,
    FaceTangentState,
    LowRankState,
    bytes_array,
)
from partfrac.solvers.fast_path import FastPathCounts
from partfrac.solvers.records import History
from partfrac.solvers.snapshots import SnapshotKeeper
from partfrac.solvers.step_state import StepControl, StepFactors

__all__ = [
    "Counts",
    "DriverState",
    "Energy",
    "FaceFactorsState",
    "FaceTangentState",
    "FastPathCounts",
    "LowRankState",
    "Mechanics",
    "PeakAndStop",
    "Records",
    "RunOutcome",
    "StepControl",
    "StepFactors",
    "stop_requested",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class Mechanics:
    """The mechanical state: displacements ``u`` (mm), strut histories ``kappa`` (mm), the
    work done on released brittle struts ``extra`` (N·mm) and their remaining forces
    ``F_ext`` (N), each strut's last sign of motion, whether it softened in the last
    increment (``prev_active``) and joined the face last (``last_soft``), its SPEC §6 state,
    the control ``lam`` (mm) and the load (N)."""

    u: FloatArray
    kappa: FloatArray
    extra: FloatArray
    F_ext: FloatArray
    rate_sign: NDArray[np.int8]
    prev_active: NDArray[np.bool_]
    last_soft: NDArray[np.bool_]
    states: NDArray[np.int8]
    lam: float = 0.0
    load: float = 0.0


@dataclass(frozen=True)
class PeakAndStop:
    """The peak (load ``P_peak``, N, at control ``u_peak``, mm, step ``step_peak``), the
    snapback (``snapping``, turned back at control ``lam_max``, mm), the empty pieces in a
    row, and how the run stands (``status``, ``message``)."""

    lam_max: float = 0.0
    P_peak: float = 0.0
    u_peak: float = 0.0
    step_peak: int = 0
    snapping: bool = False
    zero_pieces: int = 0
    status: str = "running"
    message: str = ""


@dataclass(frozen=True)
class Energy:
    """The energy account, N·mm: external work along the path ``W``, the work a
    displacement-controlled machine would do ``W_dc`` (drops at snaps), the energy released
    in jumps at fixed control ``W_jump``, and the jumps taken."""

    W: float = 0.0
    W_dc: float = 0.0
    W_jump: float = 0.0
    n_jumps: int = 0


@dataclass(frozen=True)
class Counts:
    """The brittle struts released and the factorizations and solves so far."""

    n_releases: int = 0
    n_factorizations: int = 0
    n_solves: int = 0


@dataclass(frozen=True)
class Records:
    """The run's records: the step table with its strut-state changes, and the kept field
    snapshots (live objects the driver appends to)."""

    history: History
    snapshots: SnapshotKeeper


@dataclass
class RunOutcome:
    """What a driver returns: the history, the final fields and how it ended."""

    history: History
    status: str
    message: str
    u: FloatArray
    kappa: FloatArray
    extra_dissipation: FloatArray
    n_factorizations: int
    n_solves: int
    n_releases: int
    stats: dict[str, float] = field(default_factory=dict)


def stop_requested(checkpoint: Callable[[DriverState], None]) -> bool:
    """Whether the ``checkpoint`` hook asks the run to stop after this step: a hook with a
    ``stop_requested()`` method (e.g. :class:`partfrac.runs.signals.StopAtStep`) is asked
    after every step, and called at once with the state when it answers true; it is then
    up to the hook to stop the run (by raising)."""
    ask = getattr(checkpoint, "stop_requested", None)
    return bool(ask()) if callable(ask) else False


@dataclass(frozen=True)
class DriverState:
    """Everything the driver needs to go on from a step, frozen, in parts (see the module
    doc). Every field of the flat state of earlier versions is a read-only property here
    (``state.u`` is ``state.mechanics.u``, ``state.tangent_members`` is
    ``state.lowrank.members``, ...).

    A checkpoint writer saves all of it; :meth:`partfrac.solvers.events.EventDriver.run`
    resumes from it.
    """

    mechanics: Mechanics
    peak: PeakAndStop
    energy: Energy
    counts: Counts
    steps: StepControl
    factors: StepFactors
    records: Records
    lowrank: LowRankState | None
    face_tangent: FaceTangentState
    face_factors: FaceFactorsState
    fast_path: FastPathCounts

    # the caches' states, as the flat state gave them
    def lowrank_state(self) -> LowRankState:
        """The low-rank tangent's state saved here (:attr:`lowrank`, which must be set)."""
        assert self.lowrank is not None
        return self.lowrank

    def face_tangent_state(self) -> FaceTangentState:
        """The face tangent's state saved here (:attr:`face_tangent`)."""
        return self.face_tangent

    def face_factors_state(self) -> FaceFactorsState:
        """The complementarity problem's face factor saved here (:attr:`face_factors`)."""
        return self.face_factors

    def fast_path_counts(self) -> FastPathCounts:
        """The fast path's counts saved here (:attr:`fast_path`)."""
        return self.fast_path

    # the fields of the flat state, read-only
    @property
    def u(self) -> FloatArray:
        """Displacements, mm (``mechanics.u``)."""
        return self.mechanics.u

    @property
    def kappa(self) -> FloatArray:
        """Strut histories κ, mm (``mechanics.kappa``)."""
        return self.mechanics.kappa

    @property
    def extra(self) -> FloatArray:
        """Work done on released (brittle) struts, N·mm (``mechanics.extra``)."""
        return self.mechanics.extra

    @property
    def F_ext(self) -> FloatArray:
        """Remaining force of struts being released, N (``mechanics.F_ext``)."""
        return self.mechanics.F_ext

    @property
    def rate_sign(self) -> NDArray[np.int8]:
        """The sign each strut was last moving with (``mechanics.rate_sign``)."""
        return self.mechanics.rate_sign

    @property
    def prev_active(self) -> NDArray[np.bool_]:
        """Struts softening in the last increment (``mechanics.prev_active``)."""
        return self.mechanics.prev_active

    @property
    def last_soft(self) -> NDArray[np.bool_]:
        """Kink struts that joined the softening face last (``mechanics.last_soft``)."""
        return self.mechanics.last_soft

    @property
    def states(self) -> NDArray[np.int8]:
        """Each strut's SPEC §6 state (``mechanics.states``)."""
        return self.mechanics.states

    @property
    def lam(self) -> float:
        """The control (load-point displacement), mm (``mechanics.lam``)."""
        return self.mechanics.lam

    @property
    def load(self) -> float:
        """The load, N (``mechanics.load``)."""
        return self.mechanics.load

    @property
    def lam_max(self) -> float:
        """The control where the path turned back, mm (``peak.lam_max``)."""
        return self.peak.lam_max

    @property
    def P_peak(self) -> float:
        """The peak load so far, N (``peak.P_peak``)."""
        return self.peak.P_peak

    @property
    def u_peak(self) -> float:
        """The control at the peak, mm (``peak.u_peak``)."""
        return self.peak.u_peak

    @property
    def step_peak(self) -> int:
        """The step of the peak (``peak.step_peak``)."""
        return self.peak.step_peak

    @property
    def snapping(self) -> bool:
        """On a snapback branch (``peak.snapping``)."""
        return self.peak.snapping

    @property
    def zero_pieces(self) -> int:
        """Empty pieces in a row (``peak.zero_pieces``)."""
        return self.peak.zero_pieces

    @property
    def status(self) -> str:
        """How the run stands or ended (``peak.status``)."""
        return self.peak.status

    @property
    def message(self) -> str:
        """Why it ended (``peak.message``)."""
        return self.peak.message

    @property
    def W(self) -> float:
        """External work along the path, N·mm (``energy.W``)."""
        return self.energy.W

    @property
    def W_dc(self) -> float:
        """Work a displacement-controlled machine would do, N·mm (``energy.W_dc``)."""
        return self.energy.W_dc

    @property
    def W_jump(self) -> float:
        """Energy released in jumps at fixed control, N·mm (``energy.W_jump``)."""
        return self.energy.W_jump

    @property
    def n_jumps(self) -> int:
        """Jumps taken (``energy.n_jumps``)."""
        return self.energy.n_jumps

    @property
    def n_releases(self) -> int:
        """Brittle struts released (``counts.n_releases``)."""
        return self.counts.n_releases

    @property
    def n_factorizations(self) -> int:
        """Factorizations so far (``counts.n_factorizations``)."""
        return self.counts.n_factorizations

    @property
    def n_solves(self) -> int:
        """Solves so far (``counts.n_solves``)."""
        return self.counts.n_solves

    @property
    def u_first(self) -> float:
        """Finite-step driver: load-point displacement at the first strength, mm
        (``steps.u_first``)."""
        return self.steps.u_first

    @property
    def step_scale(self) -> float:
        """Finite-step driver: current step size over the nominal one (``steps.step_scale``)."""
        return self.steps.step_scale

    @property
    def n_halvings(self) -> int:
        """Finite-step driver: halvings of the current step (``steps.n_halvings``)."""
        return self.steps.n_halvings

    @property
    def dissipation_control(self) -> bool:
        """Finite-step driver: steps of prescribed dissipation from here on
        (``steps.dissipation_control``)."""
        return self.steps.dissipation_control

    @property
    def n_bursts(self) -> int:
        """Finite-step driver: bursts of exact events taken (``steps.n_bursts``)."""
        return self.steps.n_bursts

    @property
    def last_dq(self) -> FloatArray:
        """Finite-step driver: the last increment of the unknowns, mm (``steps.last_dq``)."""
        return self.steps.last_dq

    @property
    def last_dlam(self) -> float:
        """Finite-step driver: the last increment of the control, mm (``steps.last_dlam``)."""
        return self.steps.last_dlam

    @property
    def last_dD(self) -> float:
        """Finite-step driver: the last increment of dissipation, N·mm (``steps.last_dD``)."""
        return self.steps.last_dD

    @property
    def step_k(self) -> FloatArray:
        """Finite-step driver: the strut stiffnesses of its factor, N/mm, empty: none
        (``factors.step_k``)."""
        return self.factors.step_k

    @property
    def live_base(self) -> FloatArray:
        """Finite-step driver: the slopes of its live factor's last fresh factorization, N/mm,
        empty: none (``factors.live_base``)."""
        return self.factors.live_base

    @property
    def live_struts(self) -> IntArray:
        """Finite-step driver: the struts of its live factor's updates (``factors.live_struts``)."""
        return self.factors.live_struts

    @property
    def live_slopes(self) -> FloatArray:
        """Finite-step driver: the slopes of its live factor's updates, N/mm
        (``factors.live_slopes``)."""
        return self.factors.live_slopes

    @property
    def live_offsets(self) -> IntArray:
        """Finite-step driver: where each update of its live factor starts in
        ``live_struts`` (``factors.live_offsets``)."""
        return self.factors.live_offsets

    @property
    def s_ref(self) -> FloatArray | None:
        """Low-rank tangent: the factored reference stiffnesses, N/mm, or None
        (``lowrank.s_ref``)."""
        return None if self.lowrank is None else self.lowrank.s_ref

    @property
    def tangent_members(self) -> IntArray:
        """Low-rank tangent: ``lowrank.members`` (empty: none)."""
        return np.zeros(0, dtype=np.int64) if self.lowrank is None else self.lowrank.members

    @property
    def tangent_batches(self) -> IntArray:
        """Low-rank tangent: ``lowrank.batches`` (empty: none)."""
        return np.zeros(0, dtype=np.int64) if self.lowrank is None else self.lowrank.batches

    @property
    def tangent_H(self) -> FloatArray:
        """Low-rank tangent: ``lowrank.H`` (empty: none)."""
        return np.zeros((0, 0)) if self.lowrank is None else self.lowrank.H

    @property
    def tangent_digest(self) -> NDArray[np.uint8]:
        """Low-rank tangent: ``lowrank.digest`` as an array of bytes (empty: none)."""
        return bytes_array(b"" if self.lowrank is None else self.lowrank.digest)

    @property
    def tangent_G(self) -> FloatArray:
        """Low-rank tangent: ``lowrank.G`` (empty: none)."""
        return np.zeros((0, 0)) if self.lowrank is None else self.lowrank.G

    @property
    def tangent_G_key(self) -> NDArray[np.uint8]:
        """Low-rank tangent: ``lowrank.G_key`` as an array of bytes (empty: none)."""
        return bytes_array(b"" if self.lowrank is None else self.lowrank.G_key)

    @property
    def tangent_G_O(self) -> IntArray:
        """Low-rank tangent: ``lowrank.G_O`` (empty: none)."""
        return np.zeros(0, dtype=np.int64) if self.lowrank is None else self.lowrank.G_O

    @property
    def tangent_G_d(self) -> FloatArray:
        """Low-rank tangent: ``lowrank.G_d`` (empty: none)."""
        return np.zeros(0) if self.lowrank is None else self.lowrank.G_d

    @property
    def tangent_drive_rhs(self) -> FloatArray:
        """Low-rank tangent: ``lowrank.drive_rhs`` (empty: none)."""
        return np.zeros(0) if self.lowrank is None else self.lowrank.drive_rhs

    @property
    def tangent_drive_y(self) -> FloatArray:
        """Low-rank tangent: ``lowrank.drive_y`` (empty: none)."""
        return np.zeros(0) if self.lowrank is None else self.lowrank.drive_y

    @property
    def face_ref(self) -> FloatArray:
        """Face tangent: ``face_tangent.ref``."""
        return self.face_tangent.ref

    @property
    def face_members(self) -> IntArray:
        """Face tangent: ``face_tangent.members``."""
        return self.face_tangent.members

    @property
    def face_Y(self) -> FloatArray:
        """Face tangent: ``face_tangent.Y``."""
        return self.face_tangent.Y

    @property
    def face_GW(self) -> FloatArray:
        """Face tangent: ``face_tangent.GW``."""
        return self.face_tangent.GW

    @property
    def face_cooldown(self) -> int:
        """Face tangent: ``face_tangent.cooldown``."""
        return self.face_tangent.cooldown

    @property
    def face_good(self) -> FloatArray:
        """Face tangent: ``face_tangent.good``."""
        return self.face_tangent.good

    @property
    def face_ahead(self) -> IntArray:
        """Face tangent: ``face_tangent.ahead``."""
        return self.face_tangent.ahead

    @property
    def face_ahead_Y(self) -> FloatArray:
        """Face tangent: ``face_tangent.ahead_Y``."""
        return self.face_tangent.ahead_Y

    @property
    def face_score(self) -> FloatArray:
        """Face tangent: ``face_tangent.score``."""
        return self.face_tangent.score

    @property
    def face_drive_f(self) -> FloatArray:
        """Face tangent: ``face_tangent.drive_f``."""
        return self.face_tangent.drive_f

    @property
    def face_drive_bc(self) -> FloatArray:
        """Face tangent: ``face_tangent.drive_bc``."""
        return self.face_tangent.drive_bc

    @property
    def face_drive_y(self) -> FloatArray:
        """Face tangent: ``face_tangent.drive_y``."""
        return self.face_tangent.drive_y

    @property
    def face_n_ahead(self) -> int:
        """Face tangent: ``face_tangent.n_ahead``."""
        return self.face_tangent.n_ahead

    @property
    def face_n_ahead_used(self) -> int:
        """Face tangent: ``face_tangent.n_ahead_used``."""
        return self.face_tangent.n_ahead_used

    @property
    def n_face(self) -> int:
        """Fast path: ``fast_path.n_face``."""
        return self.fast_path.n_face

    @property
    def n_face_missed(self) -> int:
        """Fast path: ``fast_path.n_face_missed``."""
        return self.fast_path.n_face_missed

    @property
    def n_face_active(self) -> int:
        """Fast path: ``fast_path.n_face_active``."""
        return self.fast_path.n_face_active

    @property
    def n_face_unstable(self) -> int:
        """Fast path: ``fast_path.n_face_unstable``."""
        return self.fast_path.n_face_unstable

    @property
    def face_skip(self) -> int:
        """Fast path: ``fast_path.face_skip``."""
        return self.fast_path.face_skip

    @property
    def face_backoff(self) -> int:
        """Fast path: ``fast_path.face_backoff``."""
        return self.fast_path.face_backoff

    @property
    def face_key(self) -> NDArray[np.uint8]:
        """LCP face factor: ``face_factors.key`` as an array of bytes."""
        return bytes_array(self.face_factors.key)

    @property
    def face_ids(self) -> IntArray:
        """LCP face factor: ``face_factors.ids``."""
        return self.face_factors.ids

    @property
    def face_marks(self) -> FloatArray:
        """LCP face factor: ``face_factors.marks``."""
        return self.face_factors.marks

    @property
    def face_ap(self) -> FloatArray:
        """LCP face factor: ``face_factors.ap``."""
        return self.face_factors.ap

    @property
    def history(self) -> History:
        """The step table and state changes (``records.history``)."""
        return self.records.history

    @property
    def snapshots(self) -> SnapshotKeeper:
        """The kept field snapshots (``records.snapshots``)."""
        return self.records.snapshots

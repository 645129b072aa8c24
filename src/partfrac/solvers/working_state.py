"""The drivers' working record: the mutable, flat state the loop of a run changes in place.

Inside a run the drivers keep their state in a :class:`WorkingState`, a flat record with one
field per value (the names of the on-disk keys of a checkpoint), and assign its fields as
they go. Where they hand a state out (the ``on_step`` and ``checkpoint`` hooks, the end of a
run) they build the frozen :class:`~partfrac.solvers.state.DriverState` with
:meth:`WorkingState.freeze` (a few small objects; the arrays are shared, never copied, as the
drivers assign new arrays instead of changing them in place); a resumed run rebuilds its
working record with :meth:`WorkingState.of`. The checkpoint writer flattens a state with
:meth:`WorkingState.of` and the reader rebuilds it with :meth:`WorkingState.freeze`, so the
keys of a checkpoint are exactly these field names.
"""

from __future__ import annotations

import dataclasses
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
from partfrac.solvers.state import (
    Counts,
    DriverState,
    Energy,
    Mechanics,
    PeakAndStop,
    Records,
    StepControl,
    StepFactors,
)

__all__ = ["WorkingState"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Array fields a checkpoint holds only when they are not empty (a checkpoint without them
#: has none): the live factor of the finite-step driver's minimisations.
OPTIONAL_ARRAYS = frozenset({"live_base", "live_struts", "live_slopes", "live_offsets"})

#: The low-rank tangent's fields, in the order of :class:`LowRankState`'s (after ``s_ref``).
_LOWRANK_REST = (
    "tangent_members",
    "tangent_batches",
    "tangent_H",
    "tangent_digest",
    "tangent_G",
    "tangent_G_key",
    "tangent_G_O",
    "tangent_G_d",
    "tangent_drive_rhs",
    "tangent_drive_y",
)


@dataclass
class WorkingState:
    """The drivers' mutable working record of a run (see the module doc): the fields of
    :class:`~partfrac.solvers.state.DriverState`'s parts, flat. Arrays are per strut (m) or
    per DOF; ``history`` and ``snapshots`` hold what was recorded so far."""

    u: FloatArray
    kappa: FloatArray
    extra: FloatArray  # work done on released (brittle) struts, N·mm
    F_ext: FloatArray  # remaining force of struts being released, N
    rate_sign: NDArray[np.int8]
    prev_active: NDArray[np.bool_]
    last_soft: NDArray[np.bool_]
    states: NDArray[np.int8]
    history: History
    snapshots: SnapshotKeeper
    lam: float = 0.0
    load: float = 0.0
    W: float = 0.0  # external work along the path, N·mm
    W_dc: float = 0.0  # work a displacement-controlled machine would do (drops at snaps)
    W_jump: float = 0.0  # energy released in jumps at fixed control (no quasi-static path)
    n_jumps: int = 0
    lam_max: float = 0.0
    P_peak: float = 0.0
    u_peak: float = 0.0
    step_peak: int = 0
    n_releases: int = 0
    snapping: bool = False
    zero_pieces: int = 0
    status: str = "running"
    message: str = ""
    n_factorizations: int = 0
    n_solves: int = 0
    s_ref: FloatArray | None = None  # low-rank path: the factored reference stiffnesses
    tangent_members: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    tangent_batches: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    #: low-rank path, solve mode: ``H`` of the known struts and the reference's digest
    tangent_H: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))
    tangent_digest: NDArray[np.uint8] = field(default_factory=lambda: np.zeros(0, dtype=np.uint8))
    #: and the member-space G of the kink matrix with the key it holds for (member_G)
    tangent_G: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))
    tangent_G_key: NDArray[np.uint8] = field(default_factory=lambda: np.zeros(0, dtype=np.uint8))
    tangent_G_O: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    tangent_G_d: FloatArray = field(default_factory=lambda: np.zeros(0))
    #: the fast path's face tangent (``FaceTangent.dump``) and its counts of increments
    face_ref: FloatArray = field(default_factory=lambda: np.zeros(0))
    face_members: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    face_Y: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))
    face_GW: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))
    face_cooldown: int = 0
    face_good: FloatArray = field(default_factory=lambda: np.zeros(0))
    face_ahead: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    face_ahead_Y: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))
    face_score: FloatArray = field(default_factory=lambda: np.zeros(0))
    #: the drive's solves held at the references (``FaceTangent.dump_drive``,
    #: ``LowRankTangent.dump_drive``; empty: none)
    face_drive_f: FloatArray = field(default_factory=lambda: np.zeros(0))
    face_drive_bc: FloatArray = field(default_factory=lambda: np.zeros(0))
    face_drive_y: FloatArray = field(default_factory=lambda: np.zeros(0))
    tangent_drive_rhs: FloatArray = field(default_factory=lambda: np.zeros(0))
    tangent_drive_y: FloatArray = field(default_factory=lambda: np.zeros(0))
    face_n_ahead: int = 0  # columns the face tangent solved ahead (FaceTangent.expect)
    face_n_ahead_used: int = 0  # of those, taken by a strut joining W
    n_face: int = 0
    n_face_missed: int = 0
    n_face_active: int = 0  # of n_face, found by the active-set search
    n_face_unstable: int = 0  # of n_face, unstable forward branches
    face_skip: int = 0
    face_backoff: int = 1
    # the finite-step driver (partfrac.solvers.steps)
    u_first: float = 0.0  # load-point displacement at the first strength, mm
    step_scale: float = 1.0  # current step size over the nominal one
    n_halvings: int = 0
    dissipation_control: bool = False  # steps of prescribed dissipation from here on
    n_bursts: int = 0  # bursts of exact events the finite-step driver took
    last_dq: FloatArray = field(default_factory=lambda: np.zeros(0))  # its last increment
    last_dlam: float = 0.0
    last_dD: float = 0.0
    #: the strut stiffnesses of its factor, N/mm (empty: none); the tangent of its bursts
    #: of events is saved in ``s_ref`` and the other fields of the low-rank tangent
    step_k: FloatArray = field(default_factory=lambda: np.zeros(0))
    #: the live factor of its minimisations (``LiveFactorState``; empty: none)
    live_base: FloatArray = field(default_factory=lambda: np.zeros(0))
    live_struts: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    live_slopes: FloatArray = field(default_factory=lambda: np.zeros(0))
    live_offsets: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    #: The LCP face factor kept across increments (``complementarity.FaceFactors.dump``)
    face_key: NDArray[np.uint8] = field(default_factory=lambda: np.zeros(0, dtype=np.uint8))
    face_ids: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    face_marks: FloatArray = field(default_factory=lambda: np.zeros(0))
    face_ap: FloatArray = field(default_factory=lambda: np.zeros(0))

    # ------------------------------------------------------------------ frozen ↔ flat
    def freeze(self) -> DriverState:
        """The frozen state of this record (its arrays shared).

        Raises
        ------
        ValueError
            If the low-rank tangent's fields are set without its ``s_ref``.
        """
        if self.s_ref is None:
            if any(np.size(getattr(self, name)) for name in _LOWRANK_REST):
                raise ValueError("the low-rank tangent's fields are set but not its s_ref")
            lowrank = None
        else:
            lowrank = LowRankState(
                self.s_ref,
                self.tangent_members,
                self.tangent_batches,
                self.tangent_H,
                self.tangent_digest.tobytes(),
                self.tangent_G,
                self.tangent_G_key.tobytes(),
                self.tangent_G_O,
                self.tangent_G_d,
                self.tangent_drive_rhs,
                self.tangent_drive_y,
            )
        return DriverState(
            mechanics=Mechanics(
                self.u, self.kappa, self.extra, self.F_ext, self.rate_sign, self.prev_active,
                self.last_soft, self.states, self.lam, self.load,
            ),
            peak=PeakAndStop(
                self.lam_max, self.P_peak, self.u_peak, self.step_peak, self.snapping,
                self.zero_pieces, self.status, self.message,
            ),
            energy=Energy(self.W, self.W_dc, self.W_jump, self.n_jumps),
            counts=Counts(self.n_releases, self.n_factorizations, self.n_solves),
            steps=StepControl(
                self.u_first, self.step_scale, self.n_halvings, self.dissipation_control,
                self.n_bursts, self.last_dq, self.last_dlam, self.last_dD,
            ),
            factors=StepFactors(
                self.step_k, self.live_base, self.live_struts, self.live_slopes,
                self.live_offsets,
            ),
            records=Records(self.history, self.snapshots),
            lowrank=lowrank,
            face_tangent=FaceTangentState(
                self.face_ref, self.face_members, self.face_Y, self.face_GW, self.face_cooldown,
                self.face_good, self.face_ahead, self.face_ahead_Y, self.face_score,
                self.face_n_ahead, self.face_n_ahead_used, self.face_drive_f,
                self.face_drive_bc, self.face_drive_y,
            ),
            face_factors=FaceFactorsState(
                self.face_key.tobytes(), self.face_ids, self.face_marks, self.face_ap
            ),
            fast_path=FastPathCounts(
                self.n_face, self.n_face_missed, self.n_face_active, self.n_face_unstable,
                self.face_skip, self.face_backoff,
            ),
        )  # fmt: skip

    @classmethod
    def of(cls, state: DriverState) -> WorkingState:
        """The working record of the frozen ``state`` (its arrays shared; the byte keys and
        digests as fresh arrays of bytes)."""
        return cls(**{f.name: getattr(state, f.name) for f in dataclasses.fields(cls)})

    def set_lowrank_state(self, s: LowRankState) -> None:
        """Save the low-rank tangent's state ``s`` in the fields it flattens to."""
        self.s_ref = s.s_ref
        self.tangent_members = s.members
        self.tangent_batches = s.batches
        self.tangent_digest = bytes_array(s.digest)
        self.tangent_drive_rhs, self.tangent_drive_y = s.drive_rhs, s.drive_y
        self.tangent_H, self.tangent_G = s.H, s.G
        self.tangent_G_key = bytes_array(s.G_key)
        self.tangent_G_O, self.tangent_G_d = s.G_O, s.G_d

    def set_face_tangent_state(self, s: FaceTangentState) -> None:
        """Save the face tangent's state ``s`` in the fields it flattens to."""
        self.face_ref, self.face_members, self.face_Y, self.face_GW = s.ref, s.members, s.Y, s.GW
        self.face_cooldown, self.face_good = s.cooldown, s.good
        self.face_ahead, self.face_ahead_Y, self.face_score = s.ahead, s.ahead_Y, s.score
        self.face_n_ahead, self.face_n_ahead_used = s.n_ahead, s.n_ahead_used
        self.face_drive_f, self.face_drive_bc, self.face_drive_y = s.drive_f, s.drive_bc, s.drive_y

    def set_face_factors_state(self, s: FaceFactorsState) -> None:
        """Save the face factor's state ``s`` in the fields it flattens to."""
        self.face_key = bytes_array(s.key)
        self.face_ids, self.face_marks, self.face_ap = s.ids, s.marks, s.ap

    def set_fast_path_counts(self, c: FastPathCounts) -> None:
        """Save the fast path's counts ``c``."""
        self.n_face, self.n_face_missed = c.n_face, c.n_face_missed
        self.n_face_active, self.n_face_unstable = c.n_face_active, c.n_face_unstable
        self.face_skip, self.face_backoff = c.face_skip, c.face_backoff

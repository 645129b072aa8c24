"""Base tangent systems for the event-driven driver: refactor every step, or reuse one factor.

The driver needs, at each event, solves with the *base* tangent ``K_b = Bᵀ diag(k_b) B`` (every
kink strut on its stiff side) and the kink struts' columns ``Z = K_b⁻¹ B_Kᵀ``, ``G = B_K Z``.

* :class:`DirectTangent` assembles and factors ``K_b`` at every event: slow and obvious, the
  oracle of the fast one.
* :class:`LowRankTangent` factors a reference ``K_ref`` once and sees ``K_b`` as a low-rank
  change of it: damage is local, so only the struts ``O`` whose base tangent differs from the
  reference (open cracks) change it. With ``W = K_ref⁻¹ B_Uᵀ`` kept for every strut ``U`` that
  ever mattered (one solve per strut in its life) and ``H = B_U W``, Woodbury gives
  ``K_b⁻¹ = K_ref⁻¹ − W_O C_O⁻¹ W_Oᵀ`` with ``C_O = diag(1/δ_O) + H_OO``, and
  ``G = H_KK − H_KO C_O⁻¹ H_OK``: one sparse solve per event plus small dense algebra. When
  ``O`` outgrows ``max_rank`` the reference is refactored at the current base tangent; in
  solve mode (below) ``H`` can then be carried over by the same Woodbury formula instead of
  solved again for every known strut (:meth:`LowRankTangent._rebase`, ``tuning.rebase``,
  off by default).

Column storage. Dense columns (``W`` kept as an n_free × members array, ``Z`` copied out
per event) cost ``n_free · q`` per use and ``8 n_free · members`` bytes; in 3D, where
hundreds to thousands of softening struts are at a kink at once, that copy and that memory
dominate (3D 1A: 22 % of the run in the copies; 3D 3A: n_free ≈ 5·10⁵ × thousands of
columns would not fit). With ``columns="solve"`` nothing of size n_free × q is stored: ``H``
is built from the multi-column solves of :meth:`LowRankTangent.ensure` (their elongations on
the struts that matter only), and every product with ``Z`` or ``W_O`` is one more solve with
the factor, ``Z w = K_ref⁻¹ (B_Kᵀ w − B_Oᵀ X w)``, ``Zᵀ x = B_K y − Xᵀ B_O y`` with
``y = K_ref⁻¹ x``: about ``nnz(L)`` work (≈ 3 n^(4/3), see :mod:`partfrac.solvers.linear`)
instead of ``n q``. ``columns="auto"`` uses it from ``tuning.solve_columns_min_dof`` free DOFs
on (all 3D specimens; the 2D paper specimens keep the dense columns and their results bit
for bit).

The kink block in solve mode. The driver's LCP matrix ``M = C⁻¹ − Σ G_KK Σ`` needs ``G`` on
the kinks, thousands of softening struts in 3D. Instead of forming the q × q ``G_KK`` (and
``M``) per event, :meth:`LowRankTangent.member_G` keeps ``G = B_U K_b⁻¹ B_Uᵀ`` over every
known strut across events, keyed by the base: under an unchanged base only the rows of newly
known struts are computed; a base changed on a few struts (a strut breaks) is followed by
Sherman-Morrison terms, one members² pass each; only a larger change recomputes it
(members² · |O|). ``M`` is then applied from it
(:class:`~partfrac.solvers.complementarity.KinkMatrix`), or gathered dense where the kinks
are few. At a refactor with ``tuning.rebase`` the member-space ``G`` of the new reference *is*
its ``H``.

The tangent of a face. :class:`FaceTangent` solves with the tangent of one guessed face
(softening struts negative), for the driver's fast path that needs no kink-space matrix: a
Cholesky factor of a positive definite reference tangent and a Woodbury change on the struts
that differ, with the inertia of the changed matrix from the small capacitance matrix.

A particle left with only open struts would make the base tangent singular. The direct path
adds a tiny ghost stiffness (1e-12 of the elastic diagonal) to the factored matrix; the
low-rank path gives open struts a residual stiffness (1e-9 S) in its operator. Both refine
every solve once against the true base tangent, which removes the bias.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
from numpy.typing import NDArray

from partfrac.solvers.assembly import Assembler, StrutRows
from partfrac.solvers.complementarity import GUpdate, KinkMatrix
from partfrac.solvers.linear import Factor, Factorizer
from partfrac.solvers.tuning import DEFAULT_TUNING, Tuning

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

GHOST = 1e-12
RESIDUAL = 1e-9


def ghost_stiffness(BfT: sp.csr_matrix, S: FloatArray) -> FloatArray:
    """Per free DOF, N/mm: :data:`GHOST` times the elastic diagonal ``Σ_e S_e B_ei²``, the tiny
    stiffness that holds a particle all of whose struts carry nothing."""
    return GHOST * np.asarray(BfT.multiply(BfT) @ S).ravel()  # type: ignore[no-any-return]


def _woodbury_G(H: FloatArray, pO: IntArray, lu: tuple[FloatArray, IntArray]) -> FloatArray:
    """``H − H_UO C_O⁻¹ H_OU`` (``C_O`` factored in ``lu``), made exactly symmetric: ``H`` of
    the reference changed on the struts at positions ``pO`` (Woodbury)."""
    HUO = H[:, pO]
    G = H - HUO @ sla.lu_solve(lu, HUO.T)
    G = G + G.T
    G *= 0.5
    return G  # type: ignore[no-any-return]


@dataclass
class Counters:
    n_factorizations: int = 0
    n_solves: int = 0


class ColumnOperator(Protocol):
    """``Z = K_b⁻¹ B_Kᵀ`` (n_free × q) without forming it where that is cheaper."""

    def dot(self, w: FloatArray) -> FloatArray: ...

    def tdot(self, x: FloatArray) -> FloatArray: ...

    def columns(self, sel: NDArray[np.bool_]) -> ColumnOperator: ...


@dataclass
class DenseColumns:
    Z: FloatArray

    def dot(self, w: FloatArray) -> FloatArray:
        return self.Z @ w  # type: ignore[no-any-return]

    def tdot(self, x: FloatArray) -> FloatArray:
        return self.Z.T @ x  # type: ignore[no-any-return]

    def columns(self, sel: NDArray[np.bool_]) -> DenseColumns:
        return DenseColumns(self.Z[:, sel])


@dataclass
class WoodburyColumns:
    """``Z = W_K − W_O X`` with ``X = C_O⁻¹ H_OK``."""

    WK: FloatArray
    WO: FloatArray
    X: FloatArray

    def dot(self, w: FloatArray) -> FloatArray:
        out = self.WK @ w
        if self.X.size:
            out = out - self.WO @ (self.X @ w)
        return out  # type: ignore[no-any-return]

    def tdot(self, x: FloatArray) -> FloatArray:
        out = self.WK.T @ x
        if self.X.size:
            out = out - self.X.T @ (self.WO.T @ x)
        return out  # type: ignore[no-any-return]

    def columns(self, sel: NDArray[np.bool_]) -> WoodburyColumns:
        return WoodburyColumns(self.WK[:, sel], self.WO, self.X[:, sel])


@dataclass
class SolveColumns:
    """``Z = K_ref⁻¹ (B_Kᵀ − B_Oᵀ X)`` applied through the factor (no dense columns)."""

    owner: LowRankTangent
    BK: sp.csr_matrix
    BO: sp.csr_matrix
    X: FloatArray

    def dot(self, w: FloatArray, extra: FloatArray | None = None) -> FloatArray:
        """``Z w`` (plus ``K_ref⁻¹ extra``, in the same solve)."""
        rhs = self.BK.T @ w
        if self.X.size:
            rhs = rhs - self.BO.T @ (self.X @ w)
        if extra is not None:
            rhs = rhs + extra
        return self.owner.apply_ref(rhs)

    def tdot(self, x: FloatArray) -> FloatArray:
        return self.tdot_from(self.owner.apply_ref(x))

    def tdot_from(self, y: FloatArray) -> FloatArray:
        """``Zᵀ x`` from ``y = K_ref⁻¹ x`` (no solve)."""
        out = self.BK @ y
        if self.X.size:
            out = out - self.X.T @ (self.BO @ y)
        return np.asarray(out)

    def columns(self, sel: NDArray[np.bool_]) -> SolveColumns:
        return SolveColumns(self.owner, self.BK[np.flatnonzero(sel)], self.BO, self.X[:, sel])


class BaseSystem(Protocol):
    def solve(self, rhs: FloatArray, refine: bool = True) -> FloatArray: ...

    def kink_columns(self, kinks: IntArray) -> tuple[ColumnOperator, FloatArray]: ...


class TangentStrategy(Protocol):
    counters: Counters

    def base(self, k_base: FloatArray) -> BaseSystem: ...


def _refine(
    apply: object, Bf: sp.csr_matrix, BfT: sp.csr_matrix, k: FloatArray, rhs: FloatArray
) -> FloatArray:
    x = apply(rhs)  # type: ignore[operator]
    if rhs.ndim == 2:
        res = rhs - BfT @ (k[:, None] * (Bf @ x))
    else:
        res = rhs - BfT @ (k * (Bf @ x))
    return x + apply(res)  # type: ignore[operator, no-any-return]


@dataclass
class _DirectBase:
    F: Factor
    k: FloatArray
    Bf: sp.csr_matrix
    BfT: sp.csr_matrix
    counters: Counters
    #: CHOLMOD's multi-column solves in blocks of this many bytes (``Tuning``)
    block_bytes: int = DEFAULT_TUNING.solve_block_bytes

    def _apply(self, rhs: FloatArray) -> FloatArray:
        self.counters.n_solves += rhs.shape[1] if rhs.ndim == 2 else 1
        return self.F.solve(rhs, self.block_bytes)

    def solve(self, rhs: FloatArray, refine: bool = True) -> FloatArray:
        if not refine:
            return self._apply(rhs)
        return _refine(self._apply, self.Bf, self.BfT, self.k, rhs)

    def kink_columns(self, kinks: IntArray) -> tuple[ColumnOperator, FloatArray]:
        if kinks.size == 0:
            return DenseColumns(np.zeros((self.Bf.shape[1], 0))), np.zeros((0, 0))
        Bk = self.Bf[kinks]
        Z = self.solve(Bk.T.toarray())
        G = np.asarray(Bk @ Z)
        return DenseColumns(Z), 0.5 * (G + G.T)


class DirectTangent:
    """Assemble and factor the base tangent at every event (the reference)."""

    def __init__(
        self,
        Bf: sp.csr_matrix,
        S: FloatArray,
        method: str = "superlu",
        *,
        tuning: Tuning = DEFAULT_TUNING,
    ) -> None:
        self.tuning = tuning
        self.Bf = Bf
        self.BfT = Bf.T.tocsr()
        self.ghost = ghost_stiffness(self.BfT, S)
        self.method = method
        self.counters = Counters()
        self.assembler = Assembler(Bf)
        self.factorizer = Factorizer(method)

    def base(self, k_base: FloatArray) -> BaseSystem:
        F = self.factorizer.factor(self.assembler.assemble(k_base, self.ghost))
        self.counters.n_factorizations += 1
        return _DirectBase(
            F, k_base, self.Bf, self.BfT, self.counters, self.tuning.solve_block_bytes
        )


@dataclass
class _LowRankBase:
    owner: LowRankTangent
    k: FloatArray
    O: IntArray  # noqa: E741 - the set of changed struts
    pos_O: IntArray
    lu: tuple[FloatArray, IntArray] | None
    WO: FloatArray
    counters: Counters = field(repr=False, default_factory=Counters)
    #: bytes that fix ``G`` between any two strut ids: the reference's digest, ``O`` and the
    #: changes on it (what ``complementarity.FaceFactors`` keys its cache by)
    g_key: bytes = b""
    #: the changes ``δ_O`` of the operator stiffness from the reference on ``O``, N/mm
    d_O: FloatArray = field(default_factory=lambda: np.zeros(0))

    def _apply(self, rhs: FloatArray) -> FloatArray:
        own = self.owner
        x = own.apply_ref(rhs)
        if self.lu is not None:
            if own.dense:
                x = x - self.WO @ sla.lu_solve(self.lu, self.WO.T @ rhs)
            else:  # W_Oᵀ rhs = B_O K_ref⁻¹ rhs; W_O c = K_ref⁻¹ B_Oᵀ c
                BO = own.Bf[self.O]
                x = x - own.apply_ref(BO.T @ sla.lu_solve(self.lu, BO @ x))
        return x

    def solve(self, rhs: FloatArray, refine: bool = True) -> FloatArray:
        if not refine:
            return self._apply(rhs)
        return _refine(self._apply, self.owner.Bf, self.owner.BfT, self.k, rhs)

    def drive_parts(self, rhs: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``(y, c)`` with ``K_b⁻¹ rhs = y + K_ref⁻¹ c``: ``y = K_ref⁻¹ rhs`` (one solve) and
        the Woodbury correction's right-hand side ``c`` (no solve)."""
        own = self.owner
        memo = own.drive_memo
        if memo is not None and memo[0] is own.F and np.array_equal(memo[1], rhs):
            y = memo[2]  # the drive changes only with the stiffness of grip struts: reuse
        else:
            y = own.apply_ref(rhs)
            own.drive_memo = (own.F, rhs.copy(), y)
        if self.lu is None:
            return y, np.zeros_like(rhs)
        BO = own.Bf[self.O]
        return y, -(BO.T @ sla.lu_solve(self.lu, BO @ y))

    def solve_plus_columns(
        self, rhs: FloatArray, Z: SolveColumns, weights: Callable[[FloatArray], FloatArray]
    ) -> FloatArray:
        """``K_b⁻¹ rhs + Z w`` with ``w = weights(Zᵀ rhs)`` (the Woodbury solve with the kink
        columns' low-rank term), in two solves with the factor instead of four: ``K_ref⁻¹ rhs``
        is shared by ``K_b⁻¹ rhs`` and ``Zᵀ rhs``, and the two corrections are applied by one
        solve of their summed right-hand sides (the factor is linear)."""
        own = self.owner
        y = own.apply_ref(rhs)
        corr = np.zeros_like(rhs)
        if self.lu is not None:
            BO = own.Bf[self.O]
            corr -= BO.T @ sla.lu_solve(self.lu, BO @ y)
        zt = Z.BK @ y
        if Z.X.size:
            zt = zt - Z.X.T @ (Z.BO @ y)
        w = weights(np.asarray(zt))
        corr += Z.BK.T @ w
        if Z.X.size:
            corr -= Z.BO.T @ (Z.X @ w)
        if not corr.any():
            return y
        return y + own.apply_ref(corr)

    def kink_columns(self, kinks: IntArray) -> tuple[ColumnOperator, FloatArray]:
        own = self.owner
        if kinks.size == 0:
            return DenseColumns(np.zeros((own.Bf.shape[1], 0))), np.zeros((0, 0))
        own.ensure(kinks)
        pk = own.pos[kinks]
        H = own.H
        HKK = H[pk][:, pk]  # rows, then columns: the same entries as H[ix_(pk, pk)], faster
        if self.lu is None:
            X = np.zeros((0, kinks.size))
            G = HKK  # exactly symmetric (H is kept so)
        else:
            HOK = H[self.pos_O][:, pk]
            X = sla.lu_solve(self.lu, HOK)
            G = HKK - HOK.T @ X
            G = G + G.T
            G *= 0.5  # symmetric to round-off: made exactly so
        Z: ColumnOperator
        if own.dense:
            Z = WoodburyColumns(own.W[:, pk], self.WO, X)
        else:
            Z = SolveColumns(own, own.Bf[kinks], own.Bf[self.O], X)
        return Z, G

    def kink_system(
        self, kinks: IntArray, sig: FloatArray, c: FloatArray
    ) -> tuple[SolveColumns, KinkMatrix | FloatArray] | None:
        """Solve mode: the kink columns and ``M = diag(1/c) − Σ G Σ`` as a
        :class:`~partfrac.solvers.complementarity.KinkMatrix` on the member-space ``G`` that
        the tangent keeps (:meth:`LowRankTangent.member_G`): no q × q array per event. Where
        the kinks are few against the known struts (at most ``tuning.dense_kinks``, or at most
        half of them: late in the softening, when most known struts have unloaded), a
        product with the member-space ``G`` costs more than gathering the q × q block once,
        and ``M`` is returned dense (the same entries). None in dense mode (the 2D paper
        specimens keep the per-event ``M`` and their results bit for bit)."""
        own = self.owner
        if own.dense or not own.tuning.member_g:
            return None
        own.ensure(kinks)
        Gm = own.member_G(self)
        pk = own.pos[kinks]
        if self.lu is None:
            X = np.zeros((0, kinks.size))
        else:
            X = sla.lu_solve(self.lu, own.H[self.pos_O][:, pk])
        Z = SolveColumns(own, own.Bf[kinks], own.Bf[self.O], X)
        M = KinkMatrix(Gm, pk, sig, 1.0 / c, owner=own, version=own.G_version)
        if kinks.size <= own.tuning.dense_kinks or 2 * kinks.size <= Gm.shape[0]:
            return Z, M.dense()
        return Z, M


class LowRankTangent:
    """One factor of a reference tangent, reused through low-rank (Woodbury) changes.

    Parameters
    ----------
    Bf
        Compatibility matrix restricted to the free DOFs (m × n_free).
    S
        Elastic strut stiffnesses, N/mm: the first reference.
    max_rank
        Refactor the reference once more than this many struts differ from it.
    method
        Sparse factorization, see :func:`partfrac.solvers.linear.factorize`.
    columns
        ``dense`` (keep ``W``), ``solve`` (apply ``Z`` through the factor, store nothing of
        size n_free × q) or ``auto`` (``solve`` from ``tuning.solve_columns_min_dof`` free DOFs
        on); see the module docstring.
    near_nullspace
        Near-nullspace of the free DOFs (e.g. rigid-body modes) for the iterative method.
    tuning
        The thresholds and switches of the solve mode (``solve_columns_min_dof``,
        ``rebase``, ``member_g``, ``dense_kinks``, ``rank1_*``, ``ensure_block_bytes``) and
        the multi-column solves' blocks (``solve_block_bytes``).
    """

    def __init__(
        self,
        Bf: sp.csr_matrix,
        S: FloatArray,
        max_rank: int = 48,
        method: str = "auto",
        *,
        columns: str = "auto",
        near_nullspace: FloatArray | None = None,
        tuning: Tuning = DEFAULT_TUNING,
    ) -> None:
        if columns not in ("auto", "dense", "solve"):
            raise ValueError(f"columns: expected 'auto', 'dense' or 'solve', got {columns!r}")
        self.tuning = tuning
        self.Bf = Bf
        self.method = method
        self.dense = columns == "dense" or (
            columns == "auto" and Bf.shape[1] < tuning.solve_columns_min_dof
        )
        self.BfT = Bf.T.tocsr()
        self.S = S
        self.max_rank = int(max_rank)
        self.counters = Counters()
        self.m = Bf.shape[0]
        self.assembler = Assembler(Bf)
        self.factorizer = Factorizer(method, near_nullspace=near_nullspace)
        self.n_rebases = 0
        self.ref_digest = b""  # chained over the references of the run (see _new_factor)
        #: bumped whenever the member-space G changes values (see member_G)
        self.G_version = 0
        #: how the last member_G call changed G by rank-1 terms (for the LCP face factors)
        self.G_update: GUpdate | None = None
        self._refactor(S.copy())

    def _new_factor(self, s_ref: FloatArray) -> None:
        #: ``(factor, rhs, K_ref⁻¹ rhs)`` of the last drive (see ``drive_parts``)
        self.drive_memo: tuple[Factor, FloatArray, FloatArray] | None = None
        #: identifies the reference (and so ``H``) by its content and history: equal after a
        #: resume
        h = hashlib.blake2b(s_ref.tobytes(), digest_size=16)
        h.update(self.ref_digest)
        self.ref_digest = h.digest()
        self.s_ref = s_ref
        self.F = self.factorizer.factor(self.assembler.assemble(s_ref))
        self.counters.n_factorizations += 1

    def _refactor(self, s_ref: FloatArray) -> None:
        self._new_factor(s_ref)
        self.pos = np.full(self.m, -1, dtype=np.int64)
        self.members = np.zeros(0, dtype=np.int64)
        self._cap = 0
        self.batches: list[int] = []  # sizes of the ensure() batches, in order (for resume)
        self._W = np.zeros((self.Bf.shape[1], 0), order="F")
        self._H = np.zeros((0, 0))
        self._G = np.zeros((0, 0))
        self.G_key: bytes | None = None  # the g_key the member-space G holds for
        self._G_n = 0  # members whose rows of G are computed
        #: the changed struts and their changes that G holds for (for rank-1 updates)
        self._G_O = np.zeros(0, dtype=np.int64)
        self._G_d = np.zeros(0)
        self._G_ref = b""  # the reference's digest G was computed with
        self.n_G_full = 0  # full recomputations of G
        self.n_G_rank1 = 0  # rank-1 updates of G

    def _rebase(self, s_new: FloatArray, O: IntArray, d_O: FloatArray) -> None:  # noqa: E741
        """Solve mode: factor the new reference ``s_new = s_ref + d`` on ``O`` and carry ``H``
        over by Woodbury instead of solving for every known strut again:
        ``H' = H − H_UO C_O⁻¹ H_OU``, ``C_O = diag(1/d_O) + H_OO``, O(members² · |O|) dense
        work instead of one solve per known strut (in 3D thousands at a kink at once, each
        solve ≈ nnz(L)). The carried ``H`` equals the one solved with the new factor to
        round-off; it is saved in checkpoints (``DriverState.tangent_H``), so a resumed run
        goes on from the very same numbers."""
        self.ensure(O)
        n = self.members.size
        changes = self._changes(O, d_O)
        if changes is not None and self._G_n == n and changes[0].size <= self.tuning.rank1_max:
            # the member-space G of the driver is B_U K_b⁻¹ B_Uᵀ of a base a few rank-1 terms
            # away from the new reference: brought there, it is the new H (no product)
            self._rank1(*changes)
            self._H, self._G = self._G, self._H
        else:
            H = self._H[:n, :n]
            pO = self.pos[O]
            C = np.diag(1.0 / d_O) + H[pO][:, pO]
            self._H[:n, :n] = _woodbury_G(H, pO, sla.lu_factor(C))
        self.G_key, self._G_n = None, 0  # G is recomputed for the new reference
        self._new_factor(s_new)
        self.n_rebases += 1

    def restore(
        self,
        s_ref: FloatArray,
        members: IntArray,
        batches: list[int],
        n_factorizations: int,
        n_solves: int,
        H: FloatArray | None = None,
        ref_digest: bytes = b"",
        G: FloatArray | None = None,
        G_key: bytes = b"",
        G_base: tuple[IntArray, FloatArray] | None = None,
    ) -> None:
        """Rebuild the state of a saved run (resume): the reference factor, then ``H`` (saved,
        or else the columns solved again in the batches they were first computed in), so that
        every later result is bit for bit that of the uninterrupted run (a multi-column solve
        rounds differently from single columns)."""
        s_ref = np.asarray(s_ref, dtype=np.float64).copy()
        self._refactor(s_ref)
        members = np.asarray(members, dtype=np.int64)
        if H is not None and not self.dense and H.shape == (members.size, members.size):
            self._grow(members.size)
            self._H[: members.size, : members.size] = H
            self.pos[members] = np.arange(members.size)
            self.members = members.copy()
            self.batches = list(batches)
        else:
            start = 0
            for size in batches:
                self.ensure(members[start : start + size])
                start += size
        if ref_digest:
            self.ref_digest = bytes(ref_digest)
        if G is not None and G_key and not self.dense and G.shape[0] <= self.members.size:
            g = G.shape[0]
            self._G[:g, :g] = G
            self._G_n, self.G_key, self._G_ref = g, bytes(G_key), self.ref_digest
            if G_base is not None:
                self._G_O = np.asarray(G_base[0], dtype=np.int64).copy()
                self._G_d = np.asarray(G_base[1], dtype=np.float64).copy()
            self.G_version += 1
        self.counters.n_factorizations = n_factorizations
        self.counters.n_solves = n_solves

    def dump_drive(self) -> tuple[FloatArray, FloatArray]:
        """What a checkpoint keeps of the drive's solve at the reference (``drive_parts``):
        its right-hand side and ``K_ref⁻¹ rhs`` (both empty where none is held for the
        current factor). With them a resumed run solves when the uninterrupted one does."""
        memo = self.drive_memo
        if memo is None or memo[0] is not self.F:
            return np.zeros(0), np.zeros(0)
        return memo[1].copy(), memo[2].copy()

    def restore_drive(self, rhs: FloatArray, y: FloatArray) -> None:
        """Hold the drive's solve :meth:`dump_drive` saved, after :meth:`restore`."""
        if rhs.size:
            self.drive_memo = (self.F, np.array(rhs, dtype=np.float64), np.array(y))

    def apply_ref(self, rhs: FloatArray) -> FloatArray:
        """``K_ref⁻¹ rhs`` with the factor (counted as one solve per column)."""
        self.counters.n_solves += rhs.shape[1] if rhs.ndim == 2 else 1
        return self.F.solve(rhs, self.tuning.solve_block_bytes)

    @property
    def W(self) -> FloatArray:
        """``K_ref⁻¹ B_Uᵀ`` for the known struts (columns in ``members`` order; a view)."""
        return self._W[:, : self.members.size]

    @property
    def H(self) -> FloatArray:
        """``B_U K_ref⁻¹ B_Uᵀ`` for the known struts (a view)."""
        n = self.members.size
        return self._H[:n, :n]

    def _grow(self, need: int) -> None:
        if need <= self._cap:
            return
        # H (and G) are cap² doubles: grow by a quarter, not twice (3D 2A at 9 700 known
        # struts: 0.4 GB more per matrix instead of 2.3 GB), still amortised O(members²)
        cap = max(need, self._cap + self._cap // 4, 64)
        n = self.members.size
        W = np.zeros((self.Bf.shape[1], cap if self.dense else 0), order="F")
        if self.dense:
            W[:, :n] = self._W[:, :n]
        H = np.zeros((cap, cap))
        H[:n, :n] = self._H[:n, :n]
        if not self.dense:  # the member-space G of solve mode (see member_G)
            G = np.zeros((cap, cap))
            g = self._G_n
            G[:g, :g] = self._G[:g, :g]
            self._G = G
        self._W, self._H, self._cap = W, H, cap

    def ensure(self, struts: IntArray) -> None:
        """Compute ``W`` columns (and ``H`` entries) for the struts not yet known."""
        new = np.unique(struts[self.pos[struts] < 0])
        if new.size == 0:
            return
        if not self.dense:
            self._ensure_solved(new)
            return
        Wn = np.asfortranarray(
            self.F.solve(self.BfT[:, new].toarray(), self.tuning.solve_block_bytes)
        )
        self.counters.n_solves += new.size
        old = self.members
        n_old = old.size
        n_all = n_old + new.size
        self._grow(n_all)
        BW = self.Bf @ Wn  # every strut's elongation under the new columns: no row slicing
        H_nn = BW[new]
        self._H[:n_old, n_old:n_all] = BW[old]
        self._H[n_old:n_all, :n_old] = BW[old].T
        self._H[n_old:n_all, n_old:n_all] = 0.5 * (H_nn + H_nn.T)
        self._W[:, n_old:n_all] = Wn
        self.pos[new] = np.arange(n_old, n_all)
        self.members = np.concatenate([old, new])
        self.batches.append(int(new.size))

    def _ensure_solved(self, new: IntArray) -> None:
        """Solve mode: ``H`` rows and columns of ``new`` from multi-column solves in blocks of
        at most ``tuning.ensure_block_bytes``, keeping only their elongations on the known and
        the new struts (``B_U W_new``), never the columns."""
        old = self.members
        n_old = old.size
        n_all = n_old + new.size
        self._grow(n_all)
        U = np.concatenate([old, new])
        BU = self.Bf[U]
        block = max(1, int(self.tuning.ensure_block_bytes // (8 * max(self.Bf.shape[1], 1))))
        for start in range(0, new.size, block):
            cols = new[start : start + block]
            Wn = self.F.solve(self.BfT[:, cols].toarray(), self.tuning.solve_block_bytes)
            self.counters.n_solves += cols.size
            BW = np.asarray(BU @ Wn)  # (n_all, k): elongations of the struts that matter
            lo, hi = n_old + start, n_old + start + cols.size
            self._H[:n_all, lo:hi] = BW
        # symmetric: the lower-left block from the upper-right; the new-new block averaged
        self._H[n_old:n_all, :n_old] = self._H[:n_old, n_old:n_all].T
        Hnn = self._H[n_old:n_all, n_old:n_all]
        self._H[n_old:n_all, n_old:n_all] = 0.5 * (Hnn + Hnn.T)
        self.pos[new] = np.arange(n_old, n_all)
        self.members = U
        self.batches.append(int(new.size))

    @property
    def G(self) -> FloatArray:
        """The member-space ``G`` last computed by :meth:`member_G` (a view)."""
        return self._G[: self._G_n, : self._G_n]

    @property
    def G_base(self) -> tuple[IntArray, FloatArray]:
        """``(O, δ_O)`` of the base the member-space ``G`` holds for (copies)."""
        return self._G_O.copy(), self._G_d.copy()

    def member_G(self, base: _LowRankBase) -> FloatArray:
        """``G = B_U K_b⁻¹ B_Uᵀ`` of the base ``base`` over every known strut (solve mode), a
        view kept across events. Under the same key (``base.g_key``) only the rows of struts
        that became known since are computed; a base that differs from the one ``G`` holds
        for on at most ``tuning.rank1_max`` struts of the same reference (a strut breaks) is
        reached by Sherman-Morrison terms (:meth:`_rank1`, recorded in :attr:`G_update` for
        the LCP face factors); otherwise ``G = H − H_UO C_O⁻¹ H_OU`` is recomputed in full
        (one members² · |O| product). The kink block ``G_KK`` the driver needs is then a view
        of it: no q × q gather per event. Exactly symmetric. Saved in checkpoints
        (``DriverState.tangent_G``) with its key and base: its rows are computed in groups
        that depend on the run's history, and a resumed run must see the very same
        numbers."""
        n = self.members.size
        self.G_update = None
        if self.G_key == base.g_key and self._G_n == n:
            return self.G
        H = self.H
        pO = base.pos_O
        changes = self._changes(base.O, base.d_O) if self.G_key != base.g_key else None
        if changes is not None and self._G_n == n and changes[0].size <= self.tuning.rank1_max:
            terms = self._rank1(*changes)
            self.G_update = GUpdate(self.G_key, terms, self.pos)
        elif self.G_key != base.g_key:
            self.n_G_full += 1
            self._G[:n, :n] = H if base.lu is None else _woodbury_G(H, pO, base.lu)
        else:  # the same base: rows for the struts known since
            g = self._G_n
            R = H[g:n].copy()  # (new, n)
            if base.lu is not None:
                R -= H[g:n][:, pO] @ sla.lu_solve(base.lu, H[pO])
            Rn = R[:, g:n]
            R[:, g:n] = 0.5 * (Rn + Rn.T)
            self._G[g:n, :n] = R
            self._G[:g, g:n] = R[:, :g].T
        self.G_key, self._G_ref = base.g_key, self.ref_digest
        self._G_O, self._G_d = base.O.copy(), base.d_O.copy()
        self._G_n = n
        self.G_version += 1
        return self.G

    def _changes(self, O: IntArray, d_O: FloatArray) -> tuple[IntArray, FloatArray] | None:  # noqa: E741
        """The struts whose operator stiffness differs between the base that ``G`` holds for
        and the base ``s_ref + δ`` with ``δ = d_O`` on ``O`` (same reference), with the
        differences, N/mm; None if ``G`` holds for no base of the current reference."""
        if self.G_key is None or self._G_ref != self.ref_digest:
            return None
        ids = np.union1d(self._G_O, O)
        old = np.zeros(ids.size)
        new = np.zeros(ids.size)
        old[np.searchsorted(ids, self._G_O)] = self._G_d
        new[np.searchsorted(ids, O)] = d_O
        diff = new - old
        keep = diff != 0.0
        return ids[keep], diff[keep]

    def _rank1(self, struts: IntArray, diff: FloatArray) -> list[tuple[FloatArray, float]]:
        """``G`` of the base changed by ``diff`` on ``struts`` (all known), one
        Sherman-Morrison update each: ``G ← G − g gᵀ / (1/Δ + g_e)``, ``g = G e`` (the
        members² pass of one break instead of a full members² · |O| recomputation). Exactly
        symmetric (``g_i g_j`` and ``g_j g_i`` round alike)."""
        n = self._G_n
        G = self._G[:n, :n]
        rows = max(1, int(self.tuning.rank1_block_bytes // (8 * max(n, 1))))
        terms: list[tuple[FloatArray, float]] = []
        for e, d in zip(self.pos[struts], diff, strict=True):
            g = G[e].copy()
            gamma = 1.0 / d + g[e]
            for r0 in range(0, n, rows):  # in row blocks: no members² temporary
                G[r0 : r0 + rows] -= np.multiply.outer(g[r0 : r0 + rows], g) / gamma
            self.n_G_rank1 += 1
            terms.append((g, float(gamma)))
        return terms

    def operator_stiffness(self, k: FloatArray) -> FloatArray:
        """Strut stiffnesses of the factored operator: zero (open) ones replaced by a residual
        ``RESIDUAL · S``, so a particle left with only open struts stays held; solves are refined
        against the true tangent, which removes this bias."""
        return np.where(k > 0.0, k, RESIDUAL * self.S)

    def _g_key(self, O: IntArray, d_O: FloatArray) -> bytes:  # noqa: E741
        h = hashlib.blake2b(self.ref_digest, digest_size=16)
        h.update(O.tobytes())
        h.update(d_O.tobytes())
        return h.digest()

    def base(self, k_base: FloatArray) -> BaseSystem:
        s_op = self.operator_stiffness(k_base)
        delta = s_op - self.s_ref
        O = np.flatnonzero(delta != 0.0)  # noqa: E741
        if O.size > self.max_rank:
            if self.dense or not self.tuning.rebase:
                self._refactor(s_op)
            else:
                self._rebase(s_op, O, delta[O])
            O = np.zeros(0, dtype=np.int64)  # noqa: E741
        if O.size == 0:
            empty = np.zeros((self.Bf.shape[1], 0))
            return _LowRankBase(
                self, k_base, O, O, None, empty, g_key=self._g_key(O, np.zeros(0)), d_O=np.zeros(0)
            )
        self.ensure(O)
        pO = self.pos[O]
        C = np.diag(1.0 / delta[O]) + self.H[np.ix_(pO, pO)]
        lu = sla.lu_factor(C)
        WO = self.W[:, pO] if self.dense else np.zeros((self.Bf.shape[1], 0))
        return _LowRankBase(
            self, k_base, O, pO, lu, WO, g_key=self._g_key(O, delta[O]), d_O=delta[O]
        )


class FaceTangent:
    """Solves with the tangent of one face, ``K_t = Bfᵀ diag(k_t) Bf`` (softening struts
    negative), from a Cholesky factor of a reference ``K(k_ref)`` and a Woodbury change.

    The event driver's fast path (:meth:`partfrac.solvers.events.EventDriver._face_increment`)
    guesses the loading/unloading side of every kink strut, solves once with the tangent of
    that face and checks the guess on the rates: no kink-space matrix at all. ``K_t`` differs
    from the reference on a few struts ``W`` only (each event moves one strut to a new
    branch), so with ``Y = K_ref⁻¹ B_Wᵀ`` (one solve per strut that joins ``W``, the struts
    of one event in one multi-column solve) and ``G_W = B_W Y``,

        K_t⁻¹ = K_ref⁻¹ − Y C⁻¹ Yᵀ,    C = diag(1/δ) + G_W,    δ = k_t − k_ref on W,

    and by Haynsworth's inertia additivity (``K_ref`` positive definite) ``K_t`` has
    ``n₊(C) − n₊(δ)`` negative eigenvalues: whether the face is stable costs one eigenvalue
    decomposition of the small ``C``. The drive's ``K_ref⁻¹ rhs`` at the reference is kept
    while neither the factor nor the drive changes, and the grip struts that differ from
    the reference are carried by their columns (:meth:`solve_drive`), so an event costs
    the solve for the strut that changed branch and dense work of size n_free × |W|. Once
    ``W`` outgrows ``max_rank`` the current ``k_t`` is factored as the new reference; where
    that fails (``K_t`` is not positive definite, as on a snapback) the tangent is
    unavailable for ``tuning.face_cooldown`` increments (the driver counts them with
    :meth:`cool`).

    A reference is factored by Cholesky; where the supernodal factorization breaks down on
    a positive definite but very ill-conditioned tangent, by the simplicial LDLᵀ
    (:func:`~partfrac.solvers.linear.factorize_indefinite`, accepted if it has no negative
    pivot and solves its matrix, :func:`~partfrac.solvers.linear.solves_accurately`;
    :attr:`n_refused` counts the refusals); only where both fail and some strut carries
    nothing is it factored again with the ghost stiffness (:func:`ghost_stiffness`, a
    particle whose struts all carry nothing), and then :attr:`ghosted` tells the driver to
    refine against the true tangent. A capacitance ``C`` with condition beyond
    ``tuning.face_max_cond`` (the face at or next to a singular tangent) makes the face
    unavailable too.

    Parameters
    ----------
    Bf
        Compatibility matrix restricted to the free DOFs (m × n_free).
    S
        Elastic strut stiffnesses, N/mm (for the ghost stiffness).
    counters
        Where factorizations and solves are counted (the driver's tangent's, shared).
    max_rank
        Refactor once more than this many struts differ from the reference (None:
        ``tuning.face_max_rank``).
    method
        Sparse factorization, see :func:`partfrac.solvers.linear.factorize`.
    assembler
        The :class:`~partfrac.solvers.assembly.Assembler` of ``Bf`` to share (one is built
        where None).
    drive_struts
        The struts off which the drive's strut rates ``bc`` of :meth:`solve_drive` are zero
        (the grips' struts); all where None.
    tuning
        The face tangent's thresholds (``face_*``) and the multi-column solves' blocks
        (``solve_block_bytes``).
    """

    def __init__(
        self,
        Bf: sp.csr_matrix,
        S: FloatArray,
        counters: Counters,
        max_rank: int | None = None,
        method: str = "auto",
        assembler: Assembler | None = None,
        drive_struts: IntArray | None = None,
        *,
        tuning: Tuning = DEFAULT_TUNING,
    ) -> None:
        self.tuning = tuning
        self.Bf = Bf
        self.BfT = Bf.T.tocsr()
        self.m = Bf.shape[0]
        self.ghost = ghost_stiffness(self.BfT, S)
        #: the struts whose stiffness enters the drive's force (``bc`` nonzero; all if None)
        self.drive_struts = (
            np.arange(self.m, dtype=np.int64)
            if drive_struts is None
            else np.asarray(drive_struts, dtype=np.int64)
        )
        self._drive_BT = self.BfT[:, self.drive_struts].tocsr()
        if assembler is not None and (assembler.n, assembler.map.shape[1]) != (
            Bf.shape[1],
            Bf.shape[0],
        ):
            raise ValueError(
                f"assembler: expected one for {Bf.shape[0]} struts and {Bf.shape[1]} DOFs, "
                f"got {assembler.map.shape[1]} struts and {assembler.n} DOFs"
            )
        # the same pattern as the driver's tangent: shared where given (its construction is
        # a sort of every strut entry, ≈ 30 s on 3D 3A)
        self.assembler = Assembler(Bf) if assembler is None else assembler
        self.rows = StrutRows(Bf)
        self.factorizer = Factorizer(method)
        self.counters = counters
        self.max_rank = int(tuning.face_max_rank if max_rank is None else max_rank)
        self.cooldown = 0
        self.k_ref: FloatArray | None = None
        self.F: Factor | None = None
        self.ghosted = False  # the reference carries the ghost stiffness
        #: the last tangent the caller accepted (:meth:`accept`): the next reference
        self.k_good: FloatArray | None = None
        self.prefetch = int(tuning.face_prefetch)
        self._score: FloatArray | None = None  # per strut, how soon it joins W (expect)
        self.n_prefetched = 0  # columns solved ahead
        self.n_prefetch_hits = 0  # of those, taken by a strut joining W
        #: fallback LDLᵀ factors refused (a negative pivot, or solves off by more than
        #: :data:`~partfrac.solvers.linear.SOLVE_RESIDUAL_MAX`)
        self.n_refused = 0
        self._reset()

    def _reset(self) -> None:
        # columns solved ahead (expect): strut → slot of _pre_Y (-1: none), slot → strut
        cap = 2 * self.prefetch
        self._pre_Y = np.zeros((self.Bf.shape[1], cap), order="F")
        self._pre_pos = np.full(self.m, -1, dtype=np.int64)
        self._pre_ids = np.full(cap, -1, dtype=np.int64)
        self.pos = np.full(self.m, -1, dtype=np.int64)
        self.members = np.zeros(0, dtype=np.int64)
        n = self.Bf.shape[1]
        self._Y = np.zeros((n, self.max_rank), order="F")
        self._GW = np.zeros((self.max_rank, self.max_rank))
        self.W = np.zeros(0, dtype=np.int64)  # struts where the current k_t differs
        self._d = np.zeros(0)  # k_t − k_ref on W, N/mm
        self._lu: tuple[FloatArray, IntArray] | None = None
        #: (f_drive, bc on the drive struts, K_ref⁻¹ (f_drive − Bfᵀ (k_ref ∘ bc))): see
        #: solve_drive
        self._memo: tuple[FloatArray, FloatArray, FloatArray] | None = None

    def _refactor(self, k: FloatArray) -> bool:
        from partfrac.solvers.linear import (
            SingularStiffnessError,
            factorize_indefinite,
            solves_accurately,
        )

        F: Factor | None = None
        self.ghosted = False
        for ghost in (None, self.ghost):
            if ghost is not None and not np.any(k == 0.0):
                break
            self.counters.n_factorizations += 1
            K = self.assembler.assemble(k, ghost)
            try:
                F = self.factorizer.factor(K)
            except SingularStiffnessError:
                # positive definite but so ill-conditioned that the supernodal Cholesky
                # breaks down (seen on 3D 2A near its peak, smallest LDLᵀ pivot 3e-12 of
                # the largest)? The simplicial LDLᵀ tells, by its inertia
                try:
                    F = factorize_indefinite(K)
                except SingularStiffnessError:
                    continue
                # accepted if positive definite by its pivots and its solves hold: a factor of
                # a singular matrix can have positive pivots by round-off (session 12)
                if F.n_negative > 0 or not solves_accurately(F, K):
                    self.n_refused += 1
                    F = None
                    continue
            self.ghosted = ghost is not None
            break
        self._reset()
        if F is None or F.n_negative > 0:
            self.F, self.k_ref = None, None
            self.cooldown = self.tuning.face_cooldown
            return False
        self.F, self.k_ref = F, k.copy()
        return True

    def expect(self, score: FloatArray) -> None:
        """Note how soon each strut is expected to join ``W`` (per strut, smaller is sooner,
        ``inf`` never; the driver passes the parameter to each strut's next event): the next
        multi-column solve for struts joining ``W`` also solves for the
        ``tuning.face_prefetch`` soonest that have no column yet. Only a hint: any strut may
        join, and one without a column is solved for then."""
        self._score = score

    def _ahead(self, new: IntArray) -> IntArray:
        """The struts to hold columns for after this solve (the soonest by the last
        :meth:`expect`, not in ``W``'s members nor ``new``), soonest first."""
        score = self._score
        if self.prefetch <= 0 or score is None or score.shape != (self.m,):
            return np.zeros(0, dtype=np.int64)
        free = self.pos < 0
        free[new] = False
        s = np.where(free, score, np.inf)
        k = min(self.prefetch, self.m - 1)
        near = np.argpartition(s, k)[:k]
        near = near[np.isfinite(s[near])]
        return near[np.argsort(s[near], kind="stable")].astype(np.int64)

    def _columns(self, new: IntArray) -> FloatArray:
        """``K_ref⁻¹ B_newᵀ`` (n_free × |new|): columns solved ahead where held, the others in
        one multi-column solve together with the columns of the struts expected next."""
        assert self.F is not None
        held = self._pre_pos[new]
        hit = held >= 0
        out = np.empty((self.Bf.shape[1], new.size), order="F")
        if hit.any():
            out[:, hit] = self._pre_Y[:, held[hit]]
            self._pre_ids[held[hit]] = -1
            self._pre_pos[new[hit]] = -1
            self.n_prefetch_hits += int(hit.sum())
        miss = new[~hit]
        if miss.size == 0:
            return out
        ahead = self._ahead(new)
        # keep the held columns still expected, free the others' slots
        slots = np.flatnonzero(self._pre_ids >= 0)
        keep = np.isin(self._pre_ids[slots], ahead)
        self._pre_pos[self._pre_ids[slots[~keep]]] = -1
        self._pre_ids[slots[~keep]] = -1
        ahead = ahead[self._pre_pos[ahead] < 0]  # not held: solved now
        ids = np.concatenate([miss, ahead])
        Y = self.F.solve(
            np.asarray(self.Bf[ids].T.toarray()), self.tuning.solve_block_bytes
        ).reshape(-1, ids.size)
        self.counters.n_solves += ids.size
        self.n_prefetched += ahead.size
        out[:, ~hit] = Y[:, : miss.size]
        if ahead.size:
            free = np.flatnonzero(self._pre_ids < 0)[: ahead.size]
            self._pre_Y[:, free] = Y[:, miss.size :]
            self._pre_ids[free] = ahead
            self._pre_pos[ahead] = free
        return out

    def _add(self, new: IntArray) -> None:
        """Columns ``Y`` and rows of ``G_W`` for the struts joining ``W`` (:meth:`_columns`:
        held ones and one multi-column solve)."""
        assert self.F is not None
        if new.size == 0:
            return
        j0 = self.members.size
        j1 = j0 + new.size
        cap = self._Y.shape[1]
        if j1 > cap:  # more than max_rank for one increment's guesses (see Tuning.face_grow)
            cap = max(j1, 2 * cap)
            Yc = np.zeros((self._Y.shape[0], cap), order="F")
            Yc[:, :j0] = self._Y[:, :j0]
            GW = np.zeros((cap, cap))
            GW[:j0, :j0] = self._GW[:j0, :j0]
            self._Y, self._GW = Yc, GW
        self._Y[:, j0:j1] = self._columns(new)
        self.members = np.concatenate([self.members, new])
        self.pos[new] = np.arange(j0, j1)
        g = self.rows.dot(self.members, self._Y[:, j0:j1])  # j1 × |new|
        self._GW[:j1, j0:j1] = g
        self._GW[j0:j1, :j1] = g.T
        blk = self._GW[j0:j1, j0:j1]
        self._GW[j0:j1, j0:j1] = 0.5 * (blk + blk.T)  # exactly symmetric

    def prepare(self, k: FloatArray) -> int | None:
        """Make ``K(k)`` (``k`` N/mm per strut) the tangent solved with; its number of
        negative eigenvalues (0: positive definite), or None where it is unavailable."""
        if self.cooldown > 0:
            return None
        t = self.tuning
        limit = max(t.face_grow * self.max_rank, t.face_column_bytes // (8 * self.Bf.shape[1]))
        # a new reference: the last accepted tangent (positive definite), not this guess;
        # kept for the next refactor too (a snapback's faces, one negative eigenvalue,
        # cannot be references: through one the reference stays the last stable face)
        target = k if self.k_good is None else self.k_good
        fresh = self.k_ref is None
        if not fresh:
            assert self.k_ref is not None
            W = np.flatnonzero(k != self.k_ref)
            new = W[self.pos[W] < 0]
            if self.members.size + new.size > self.max_rank:
                # refactor, unless the reference is that tangent already: then grow
                fresh = not np.array_equal(target, self.k_ref)
                if not fresh and self.members.size + new.size > limit:
                    return None
        if fresh:
            if not self._refactor(target):
                self.k_good = None  # not again
                return None
            assert self.k_ref is not None
            W = np.flatnonzero(k != self.k_ref)
            new = W
            if new.size > limit:
                return None  # far from every factored tangent: left to the caller
        self._add(new)
        self.W = W
        if W.size == 0:
            self._lu, self._d = None, np.zeros(0)
            return 0
        assert self.k_ref is not None
        p = self.pos[W]
        d = k[W] - self.k_ref[W]
        self._d = d
        C = self._GW[np.ix_(p, p)]
        C[np.diag_indices_from(C)] += 1.0 / d
        ev = np.linalg.eigvalsh(C)
        big = float(np.abs(ev).max())
        if not np.isfinite(big) or float(np.abs(ev).min()) * self.tuning.face_max_cond < big:
            self._lu = None
            return None
        self._lu = sla.lu_factor(C, check_finite=False)
        return int(np.count_nonzero(ev > 0)) - int(np.count_nonzero(d > 0))

    def cool(self) -> bool:
        """Count one increment of the cooldown after a failed refactor: True while the
        tangent is still unavailable (before session 7 the cooldown counted calls of
        :meth:`prepare`, and the driver's back-off after each miss stretched its ten calls
        over hundreds of increments: 288 of 1 000 on 3D 2A at q ≈ 6 000)."""
        if self.cooldown > 0:
            self.cooldown -= 1
            return True
        return False

    def accept(self, k: FloatArray) -> None:
        """Note ``k`` (of the last :meth:`prepare`, positive definite) as the tangent the next
        reference is factored at, once the changes outgrow ``max_rank``."""
        self.k_good = k.copy()

    def _woodbury(self, y: FloatArray, s: FloatArray | None = None) -> FloatArray:
        """``K_t⁻¹ r`` from ``y − Y_W s = K_ref⁻¹ r`` (``s`` on ``W``, zero where None):
        ``y − Y_W (s + C⁻¹ (B_W y − G_WW s))``, one product with the columns."""
        if self._lu is None:
            return y
        p = self.pos[self.W]
        e = self.rows.dot(self.W, y)
        if s is not None:
            e = e - self._GW[np.ix_(p, p)] @ s
        t = sla.lu_solve(self._lu, e, check_finite=False)
        full = np.zeros(self.members.size)
        full[p] = t if s is None else s + t
        return y - self._Y[:, : self.members.size] @ full  # type: ignore[no-any-return]

    def solve(self, rhs: FloatArray) -> FloatArray:
        """``K(k)⁻¹ rhs`` for the ``k`` of the last :meth:`prepare` (no refinement)."""
        assert self.F is not None
        self.counters.n_solves += 1
        return self._woodbury(self.F.solve(rhs))  # one vector: no blocks

    def solve_strut(self, e: int, scale: float = 1.0) -> FloatArray:
        """``K(k)⁻¹ (scale · B_eᵀ)`` for strut ``e`` and the ``k`` of the last :meth:`prepare`:
        from ``e``'s column in ``Y`` where it has one (no solve), else one solve."""
        assert self.F is not None
        j = int(self.pos[e])
        if j >= 0:
            y = scale * self._Y[:, j]
        else:
            self.counters.n_solves += 1
            y = self.F.solve(scale * np.asarray(self.Bf[[e]].toarray()).ravel())
        return self._woodbury(y)

    def solve_drive(self, f_drive: FloatArray, bc: FloatArray | None = None) -> FloatArray:
        """``K_t⁻¹ (f_drive − Bfᵀ (k_t ∘ bc))`` (N per unit drive; ``bc`` the drive's strut
        rates, zero off :attr:`drive_struts`; none where None) for the ``k_t`` of the last
        :meth:`prepare`: the drive's response, whose right-hand side depends on the face
        through the grip struts' stiffnesses. With ``y₀ = K_ref⁻¹ (f_drive − Bfᵀ (k_ref ∘
        bc))``, kept while the reference and the drive stay the same, and the grip struts
        that differ from the reference among ``W`` (their columns are in ``Y``),
        ``K_ref⁻¹ rhs = y₀ − Y_W (δ ∘ bc_W)``: no solve where a grip strut changes branch
        (before session 17 each such change solved again: 658 of the 780 drive solves of
        the 8 000 spheres)."""
        assert self.F is not None and self.k_ref is not None
        g = self.drive_struts
        bc_g = np.zeros(g.size) if bc is None else bc[g]
        memo = self._memo
        if memo is not None and np.array_equal(memo[1], bc_g) and np.array_equal(memo[0], f_drive):
            y = memo[2]
        else:
            self.counters.n_solves += 1
            rhs = f_drive if bc is None else f_drive - self._drive_BT @ (self.k_ref[g] * bc_g)
            y = self.F.solve(rhs)  # one vector: no blocks
            self._memo = (f_drive.copy(), bc_g, y)
        if bc is None or self._lu is None:
            return self._woodbury(y)
        s = self._d * bc[self.W]
        return self._woodbury(y, s if s.any() else None)

    def dump(self) -> tuple[FloatArray, IntArray, FloatArray, FloatArray, int, FloatArray]:
        """What a checkpoint keeps: ``k_ref`` (empty if none), the members in their order,
        their columns ``Y``, ``G_W``, the cooldown left and ``k_good`` (empty if none)."""
        n = self.members.size
        k_ref = np.zeros(0) if self.k_ref is None else self.k_ref.copy()
        good = np.zeros(0) if self.k_good is None else self.k_good.copy()
        Y, GW = self._Y[:, :n].copy(), self._GW[:n, :n].copy()
        return k_ref, self.members.copy(), Y, GW, self.cooldown, good

    def restore(
        self,
        k_ref: FloatArray,
        members: IntArray,
        Y: FloatArray,
        GW: FloatArray,
        cooldown: int,
        k_good: FloatArray,
    ) -> None:
        """Rebuild a saved state (:meth:`dump`, resume): the reference factored again, the
        saved columns and ``G_W`` as they were, so that later results are bit for bit."""
        self.cooldown = 0
        if k_ref.size and self._refactor(np.asarray(k_ref, dtype=np.float64)):
            n = int(members.size)
            self.members = np.asarray(members, dtype=np.int64).copy()
            self.pos[self.members] = np.arange(n)
            if n > self._Y.shape[1]:
                self._Y = np.zeros((self._Y.shape[0], n), order="F")
                self._GW = np.zeros((n, n))
            self._Y[:, :n] = Y
            self._GW[:n, :n] = GW
        self.cooldown = int(cooldown)
        self.k_good = np.asarray(k_good, dtype=np.float64).copy() if k_good.size else None

    def dump_drive(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """What a checkpoint keeps of the drive's solve at the reference (:meth:`solve_drive`):
        ``f_drive``, ``bc`` on the drive struts and ``y₀`` (all empty where none is held).
        With them a resumed run solves when the uninterrupted one does."""
        if self._memo is None or self.F is None:
            return np.zeros(0), np.zeros(0), np.zeros(0)
        f, bc_g, y = self._memo
        return f.copy(), bc_g.copy(), np.array(y)

    def restore_drive(self, f_drive: FloatArray, bc_g: FloatArray, y: FloatArray) -> None:
        """Hold the drive's solve :meth:`dump_drive` saved, after :meth:`restore`."""
        if self.F is not None and y.size:
            self._memo = (
                np.array(f_drive, dtype=np.float64),
                np.array(bc_g, dtype=np.float64),
                np.array(y, dtype=np.float64),
            )

    def dump_ahead(self) -> tuple[IntArray, FloatArray, FloatArray, int, int]:
        """What a checkpoint keeps of the columns solved ahead: the struts held, their
        columns, the last :meth:`expect` (empty if none), and the counts of columns solved
        ahead and used. With them a resumed run solves the same batches as an uninterrupted
        one (a column's last bits depend on its batch)."""
        slots = np.flatnonzero(self._pre_ids >= 0)
        score = np.zeros(0) if self._score is None else np.array(self._score, dtype=np.float64)
        ids, Y = self._pre_ids[slots].copy(), self._pre_Y[:, slots].copy()
        return ids, Y, score, self.n_prefetched, self.n_prefetch_hits

    def restore_ahead(
        self,
        ids: IntArray,
        Y: FloatArray,
        score: FloatArray,
        n_prefetched: int = 0,
        n_prefetch_hits: int = 0,
    ) -> None:
        """Rebuild what :meth:`dump_ahead` saved, after :meth:`restore`."""
        self.n_prefetched, self.n_prefetch_hits = int(n_prefetched), int(n_prefetch_hits)
        self._score = np.asarray(score, dtype=np.float64).copy() if score.size else None
        if self.F is None or ids.size == 0:
            return
        ids = np.asarray(ids, dtype=np.int64)
        if ids.size > self._pre_ids.size:
            raise ValueError(
                f"ids: expected at most {self._pre_ids.size} columns held ahead, got {ids.size}"
            )
        slots = np.arange(ids.size)
        self._pre_Y[:, slots] = Y
        self._pre_ids[slots] = ids
        self._pre_pos[ids] = slots

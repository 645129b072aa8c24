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
  ``O`` outgrows ``max_rank`` the reference is refactored at the current base tangent.

A particle left with only open struts would make the base tangent singular. The direct path
adds a tiny ghost stiffness (1e-12 of the elastic diagonal) to the factored matrix; the
low-rank path gives open struts a residual stiffness (1e-9 S) in its operator. Both refine
every solve once against the true base tangent, which removes the bias.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
from numpy.typing import NDArray

from partfrac.solvers.assembly import Assembler
from partfrac.solvers.linear import Factor, Factorizer

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

GHOST = 1e-12
RESIDUAL = 1e-9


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

    def _apply(self, rhs: FloatArray) -> FloatArray:
        self.counters.n_solves += rhs.shape[1] if rhs.ndim == 2 else 1
        return self.F.solve(rhs)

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

    def __init__(self, Bf: sp.csr_matrix, S: FloatArray, method: str = "superlu") -> None:
        self.Bf = Bf
        self.BfT = Bf.T.tocsr()
        self.ghost = GHOST * np.asarray(self.BfT.multiply(self.BfT) @ S).ravel()
        self.method = method
        self.counters = Counters()
        self.assembler = Assembler(Bf)
        self.factorizer = Factorizer(method)

    def base(self, k_base: FloatArray) -> BaseSystem:
        F = self.factorizer.factor(self.assembler.assemble(k_base, self.ghost))
        self.counters.n_factorizations += 1
        return _DirectBase(F, k_base, self.Bf, self.BfT, self.counters)


@dataclass
class _LowRankBase:
    owner: LowRankTangent
    k: FloatArray
    O: IntArray  # noqa: E741 - the set of changed struts
    pos_O: IntArray
    lu: tuple[FloatArray, IntArray] | None
    WO: FloatArray
    counters: Counters = field(repr=False, default_factory=Counters)

    def _apply(self, rhs: FloatArray) -> FloatArray:
        own = self.owner
        own.counters.n_solves += rhs.shape[1] if rhs.ndim == 2 else 1
        x = own.F.solve(rhs)
        if self.lu is not None:
            x = x - self.WO @ sla.lu_solve(self.lu, self.WO.T @ rhs)
        return x

    def solve(self, rhs: FloatArray, refine: bool = True) -> FloatArray:
        if not refine:
            return self._apply(rhs)
        return _refine(self._apply, self.owner.Bf, self.owner.BfT, self.k, rhs)

    def kink_columns(self, kinks: IntArray) -> tuple[ColumnOperator, FloatArray]:
        own = self.owner
        if kinks.size == 0:
            return DenseColumns(np.zeros((own.Bf.shape[1], 0))), np.zeros((0, 0))
        own.ensure(kinks)
        pk = own.pos[kinks]
        WK = own.W[:, pk]
        HKK = own.H[np.ix_(pk, pk)]
        if self.lu is None:
            return WoodburyColumns(WK, self.WO, np.zeros((0, kinks.size))), 0.5 * (HKK + HKK.T)
        HOK = own.H[np.ix_(self.pos_O, pk)]
        X = sla.lu_solve(self.lu, HOK)
        G = HKK - HOK.T @ X
        return WoodburyColumns(WK, self.WO, X), 0.5 * (G + G.T)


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
    """

    def __init__(
        self, Bf: sp.csr_matrix, S: FloatArray, max_rank: int = 48, method: str = "auto"
    ) -> None:
        self.Bf = Bf
        self.method = method
        self.BfT = Bf.T.tocsr()
        self.S = S
        self.max_rank = int(max_rank)
        self.counters = Counters()
        self.m = Bf.shape[0]
        self.assembler = Assembler(Bf)
        self.factorizer = Factorizer(method)
        self._refactor(S.copy())

    def _refactor(self, s_ref: FloatArray) -> None:
        self.s_ref = s_ref
        self.F = self.factorizer.factor(self.assembler.assemble(s_ref))
        self.counters.n_factorizations += 1
        self.pos = np.full(self.m, -1, dtype=np.int64)
        self.members = np.zeros(0, dtype=np.int64)
        self._cap = 0
        self.batches: list[int] = []  # sizes of the ensure() batches, in order (for resume)
        self._W = np.zeros((self.Bf.shape[1], 0), order="F")
        self._H = np.zeros((0, 0))

    def restore(
        self,
        s_ref: FloatArray,
        members: IntArray,
        batches: list[int],
        n_factorizations: int,
        n_solves: int,
    ) -> None:
        """Rebuild the state of a saved run (resume): the reference factor, then the columns in
        the batches they were first computed in, so that every later result is bit for bit
        that of the uninterrupted run (a multi-column solve rounds differently from single
        columns)."""
        self._refactor(np.asarray(s_ref, dtype=np.float64).copy())
        start = 0
        for size in batches:
            self.ensure(np.asarray(members[start : start + size], dtype=np.int64))
            start += size
        self.counters.n_factorizations = n_factorizations
        self.counters.n_solves = n_solves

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
        cap = max(need, 2 * self._cap, 64)
        n = self.members.size
        W = np.zeros((self.Bf.shape[1], cap), order="F")
        W[:, :n] = self._W[:, :n]
        H = np.zeros((cap, cap))
        H[:n, :n] = self._H[:n, :n]
        self._W, self._H, self._cap = W, H, cap

    def ensure(self, struts: IntArray) -> None:
        """Compute ``W`` columns (and ``H`` entries) for the struts not yet known."""
        new = np.unique(struts[self.pos[struts] < 0])
        if new.size == 0:
            return
        Wn = np.asfortranarray(self.F.solve(self.BfT[:, new].toarray()))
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

    def operator_stiffness(self, k: FloatArray) -> FloatArray:
        """Strut stiffnesses of the factored operator: zero (open) ones replaced by a residual
        ``RESIDUAL · S``, so a particle left with only open struts stays held; solves are refined
        against the true tangent, which removes this bias."""
        return np.where(k > 0.0, k, RESIDUAL * self.S)

    def base(self, k_base: FloatArray) -> BaseSystem:
        delta = self.operator_stiffness(k_base) - self.s_ref
        O = np.flatnonzero(delta != 0.0)  # noqa: E741
        if O.size > self.max_rank:
            self._refactor(self.operator_stiffness(k_base))
            O = np.zeros(0, dtype=np.int64)  # noqa: E741
        if O.size == 0:
            return _LowRankBase(self, k_base, O, O, None, np.zeros((self.Bf.shape[1], 0)))
        self.ensure(O)
        pO = self.pos[O]
        C = np.diag(1.0 / delta[O]) + self.H[np.ix_(pO, pO)]
        lu = sla.lu_factor(C)
        return _LowRankBase(self, k_base, O, pO, lu, self.W[:, pO])

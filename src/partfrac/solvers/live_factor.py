"""A factor of the open-crack stiffness kept equal to the struts' slopes by rank updates.

The preconditioner of the finite steps' minimisation (:mod:`partfrac.solvers.potential_step`)
is ``K⁺ = Bfᵀ diag(k⁺) Bf + ghost``, with ``k⁺ = max(k, 0)`` the slopes of the pieces the
struts are on and the softening ones carrying nothing: the tangent of the open crack, positive
definite where the network holds together (the ghost, ``1e-12`` of each diagonal entry, keeps
a node left with no stiffness solvable). Each strut is the rank-one term ``k bbᵀ``, so when a
few struts change piece the factor is brought to the new slopes by CHOLMOD's rank updates and
downdates (``cholmod_updown`` on its LDLᵀ form) instead of a new factorization; where more
struts changed than an update is worth (:data:`MAX_RANK`) it is refactored. Without CHOLMOD
every change refactors with SuperLU: the same iterates to round-off, slower.

A factor is deterministic: the same sequence of slopes gives the same bits. Its bits depend
on the updates since its last fresh factorization, so it keeps them (:meth:`LiveFactor.state`):
a run resumed from a checkpoint refactors the slopes of that factorization and replays the
updates (:meth:`LiveFactor.restore`), and goes on with the same bits.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from partfrac.solvers.assembly import Assembler
from partfrac.solvers.base_tangent import ghost_stiffness
from partfrac.solvers.linear import SingularStiffnessError, cholmod_available

FloatArray = NDArray[np.float64]

#: The number of changed struts above which one numeric factorization costs less than their
#: rank updates: timed on 3D prisms of 2 609 to 21 549 particles, one factorization cost as
#: much as 200–590 ranks (``benchmarks/newton_updown_3d.py``), about the same at every size
#: (both grow with the factor's largest separator). A constant, not a timing, so that a run
#: gives the same bits on every machine.
MAX_RANK = 400


@dataclass(frozen=True)
class LiveFactorState:
    """What makes a :class:`LiveFactor`'s bits: the slopes of its last fresh factorization
    (N/mm, one per strut) and the updates since, in order: update ``j`` set the struts
    ``struts[offsets[j]:offsets[j + 1]]`` to ``slopes[offsets[j]:offsets[j + 1]]`` (N/mm)."""

    base: FloatArray
    struts: NDArray[np.int64]
    slopes: FloatArray
    offsets: NDArray[np.int64]


class LiveFactor:
    """The factor of ``Bfᵀ diag(max(k, 0)) Bf + ghost`` for the slopes last :meth:`set`.

    Parameters
    ----------
    Bf
        The struts' elongations per free displacement (struts × free DOFs, CSR).
    S
        The struts' elastic stiffnesses, N/mm (the first slopes, and the ghost's scale).
    method
        ``"auto"`` (CHOLMOD where installed), ``"cholmod"`` or ``"superlu"``.
    max_rank
        The number of changed struts above which the factor is refactored, not updated.
    """

    def __init__(
        self,
        Bf: sp.csr_matrix,
        S: FloatArray,
        method: str = "auto",
        max_rank: int = MAX_RANK,
    ) -> None:
        if method not in ("auto", "cholmod", "superlu"):
            raise ValueError(f"method: expected 'auto', 'cholmod' or 'superlu', got {method!r}")
        use_cholmod = cholmod_available() if method == "auto" else method == "cholmod"
        if use_cholmod and not cholmod_available():
            raise ValueError("method: 'cholmod' needs scikit-sparse, which is not installed")
        self.method = "cholmod" if use_cholmod else "superlu"
        self._BfT_cols = Bf.T.tocsc()
        self.ghost = ghost_stiffness(Bf.T.tocsr(), S)
        self._asm = Assembler(Bf)
        self.k = np.maximum(np.asarray(S, dtype=np.float64), 0.0)
        #: numeric factorizations, rank updates (calls and their total rank), solves
        self.n_factorizations = 0
        self.n_updates = 0
        self.rank = 0
        self.n_solves = 0
        self._fresh: Any = None  # CHOLMOD: the supernodal factor, refactored in place
        self._F: Any = None
        self._factor(self.k)
        #: above this many changed struts a numeric refactorization replaces the updates
        self.max_rank = int(max_rank)

    # ------------------------------------------------------------------ factorizations
    def _factor(self, k: FloatArray) -> None:
        K = self._asm.assemble(k, self.ghost)
        if self.method == "cholmod":
            from sksparse.cholmod import CholmodError, cholesky

            try:
                if self._fresh is None:
                    self._fresh = cholesky(K)
                else:
                    self._fresh.cholesky_inplace(K)
            except CholmodError as exc:
                raise SingularStiffnessError(f"the open-crack stiffness: {exc}") from exc
            self._F = self._fresh.copy()
        else:
            import scipy.sparse.linalg as spl

            try:
                self._F = spl.splu(K.tocsc())
            except RuntimeError as exc:
                raise SingularStiffnessError(f"the open-crack stiffness: {exc}") from exc
        self.k = k.copy()
        self.n_factorizations += 1
        self._base = self.k.copy()
        self._log: list[tuple[NDArray[np.int64], FloatArray]] = []

    def _updown(self, idx: NDArray[np.intp], dk: FloatArray) -> None:
        """Add ``dk`` to the slopes of struts ``idx`` in the CHOLMOD factor."""
        up, down = dk > 0, dk < 0
        if up.any():
            C = (self._BfT_cols[:, idx[up]] @ sp.diags(np.sqrt(dk[up]))).tocsc()
            self._F.update_inplace(C, subtract=False)
        if down.any():
            C = (self._BfT_cols[:, idx[down]] @ sp.diags(np.sqrt(-dk[down]))).tocsc()
            self._F.update_inplace(C, subtract=True)
        self.k[idx] += dk

    # ------------------------------------------------------------------ use
    def set(self, k: FloatArray) -> None:
        """Bring the factor to the slopes ``max(k, 0)`` (N/mm, one per strut)."""
        target = np.maximum(np.asarray(k, dtype=np.float64), 0.0)
        idx = np.flatnonzero(target != self.k)
        if idx.size == 0:
            return
        if self.method != "cholmod" or idx.size > self.max_rank:
            self._factor(target)
            return
        self._apply(idx.astype(np.int64), target[idx])

    def _apply(self, idx: NDArray[np.int64], values: FloatArray) -> None:
        self._updown(idx, values - self.k[idx])
        self.k[idx] = values  # exactly the slopes asked, whatever the round-off of +=
        self._log.append((idx, values.copy()))
        self.n_updates += 1
        self.rank += int(idx.size)

    def state(self) -> LiveFactorState:
        """The slopes of the last fresh factorization and the updates since (see the module
        doc)."""
        sizes = [i.size for i, _ in self._log]
        offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        struts = np.concatenate([i for i, _ in self._log]) if self._log else np.zeros(0)
        slopes = np.concatenate([v for _, v in self._log]) if self._log else np.zeros(0)
        return LiveFactorState(
            self._base.copy(), struts.astype(np.int64), slopes.astype(np.float64), offsets
        )

    def restore(self, state: LiveFactorState) -> None:
        """Bring the factor to the bits it had when ``state`` was taken: the fresh
        factorization, then the updates replayed. The counters count the replay too."""
        if state.base.shape != self.k.shape:
            raise ValueError(
                f"state: expected slopes of {self.k.size} struts, got {state.base.size}"
            )
        self._factor(np.asarray(state.base, dtype=np.float64))
        for j in range(state.offsets.size - 1):
            a, b = int(state.offsets[j]), int(state.offsets[j + 1])
            self._apply(state.struts[a:b].astype(np.int64), state.slopes[a:b])

    def refresh(self) -> None:
        """Factor the current slopes afresh (the bits then depend on the slopes alone)."""
        self._factor(self.k)

    def solve(self, b: FloatArray) -> FloatArray:
        """``K⁺⁻¹ b`` for the slopes last set."""
        self.n_solves += 1
        if self.method == "cholmod":
            return np.asarray(self._F(b), dtype=np.float64).ravel()
        return np.asarray(self._F.solve(b), dtype=np.float64).ravel()

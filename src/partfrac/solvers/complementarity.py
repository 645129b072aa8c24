"""The small complementarity problem of an increment: which struts at a kink load, which unload.

At a kink a strut has a stiff tangent (the *base*: unloading, reloading, closing) and a soft
one (softening, opening) that applies only if it moves to the soft side. With every kink strut
on its base tangent (factor ``K_b``) and ``Z = K_b⁻¹ B_Kᵀ``, the increment is

    du = s du₀ + Z Σ z,        z ≥ 0,   y = M z + q ≥ 0,   zᵀ y = 0,

with ``M = C⁻¹ − Σ G Σ`` (``C`` the tangent drops, ``Σ`` the soft sides, ``G = B_K Z``) and
``q = −s Σ r₀`` (``r₀`` the kink struts' rates on the base tangents). ``z_e > 0`` means strut e
is on its soft side; ``y_e > 0`` that it stays on its base side. The increment is stable
(the tangent ``K_b − B_Aᵀ C_A B_A`` positive definite) iff ``M_AA`` is (Haynsworth inertia).

:func:`solve_stable` finds a stable solution by a primal active-set method on
``min ½ zᵀ M z + qᵀ z, z ≥ 0`` that keeps ``M_AA`` positive definite (where a new index
would make it indefinite, it follows the face's negative curvature until another index
leaves); :func:`enumerate_all`
is the slow, obvious oracle (every subset) for the tests. Given a :class:`FaceFactors`, the
Cholesky factor of the face block is kept across calls, grown by a row per added index and
shrunk by a rank-1 update of its trailing block per removed one (:func:`chol_rank1`), and
carried by the same update over a change of ``G`` by rank-1 terms (a strut breaks,
:class:`GUpdate`): O(q²) instead of O(q³) for a fresh factorization; in 3D, q is the number
of softening struts, 10³ and more. ``M`` may be a dense array or a :class:`KinkMatrix`
(applied from a member-space ``G`` kept by the low-rank tangent, never formed as a q × q
array).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from partfrac.errors import PartfracError
from partfrac.solvers.tuning import DEFAULT_TUNING, Tuning

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


class StaleKinkMatrix(PartfracError, RuntimeError):
    """A :class:`KinkMatrix` used after the member-space ``G`` it views was recomputed."""


@dataclass(frozen=True)
class KinkMatrix:
    """``M = C⁻¹ − Σ G Σ`` of ``q`` kinks, with ``G`` a view of a member-space matrix ``Gm``
    (the kinks at positions ``p`` of it), applied without forming the q × q block.

    In 3D q is the number of softening struts (thousands); forming ``M`` densely at every
    event costs a q² gather and fresh q² arrays (measured 0.5 s of 0.8 s per event at
    q ≈ 6 500 on 3D 2A), while the active-set solver only needs products ``M z``, single
    columns (to border its face factor) and, rarely, a dense block. ``Gm`` is owned and kept
    by the low-rank tangent (:meth:`partfrac.solvers.tangent.LowRankTangent.member_G`);
    ``owner.G_version`` must still be ``version`` when the matrix is used.
    """

    Gm: FloatArray
    p: NDArray[np.int64]
    sig: FloatArray
    inv_c: FloatArray
    owner: Any = None
    version: int = 0

    @property
    def shape(self) -> tuple[int, int]:
        return (self.p.size, self.p.size)

    def _check(self) -> None:
        if self.owner is not None and self.owner.G_version != self.version:
            raise StaleKinkMatrix("the kink matrix's G was recomputed since it was made")

    def __matmul__(self, z: FloatArray) -> FloatArray:
        self._check()
        full = np.zeros(self.Gm.shape[0])
        full[self.p] = self.sig * z
        return self.inv_c * z - self.sig * (self.Gm @ full)[self.p]  # type: ignore[no-any-return]

    def column(self, rows: NDArray[np.int64], j: int) -> FloatArray:
        """``M[rows, j]`` (from row ``p_j`` of the symmetric ``Gm``: contiguous)."""
        self._check()
        out = -(self.sig[rows] * self.sig[j]) * self.Gm[self.p[j], self.p[rows]]
        out[rows == j] += self.inv_c[j]
        return out  # type: ignore[no-any-return]

    def entry(self, j: int) -> float:
        """``M[j, j]``."""
        self._check()
        return float(self.inv_c[j] - self.Gm[self.p[j], self.p[j]])

    def block(self, A: NDArray[np.int64]) -> FloatArray:
        """The dense block ``M[ix_(A, A)]``."""
        self._check()
        pA = self.p[A]
        out = self.Gm[pA][:, pA]
        out *= -self.sig[A][:, None]
        out *= self.sig[A][None, :]
        out.flat[:: A.size + 1] += self.inv_c[A]
        return out  # type: ignore[no-any-return]

    def dense(self) -> FloatArray:
        return self.block(np.arange(self.p.size))


Matrix = FloatArray | KinkMatrix


def block(M: Matrix, A: NDArray[np.int64]) -> FloatArray:
    """``M[ix_(A, A)]`` as a dense array, for a dense or a :class:`KinkMatrix` ``M``."""
    if isinstance(M, KinkMatrix):
        return M.block(A)
    return M[A][:, A]  # type: ignore[no-any-return]  # = M[ix_(A, A)], faster


def dense(M: Matrix) -> FloatArray:
    """``M`` as a dense array (the rare paths: descent, indirect and gauge searches)."""
    return M.dense() if isinstance(M, KinkMatrix) else M


def _column(M: Matrix, rows: NDArray[np.int64], j: int) -> FloatArray:
    if isinstance(M, KinkMatrix):
        return M.column(rows, j)
    return M[rows, j]  # type: ignore[no-any-return]


def _entry(M: Matrix, j: int) -> float:
    return M.entry(j) if isinstance(M, KinkMatrix) else float(M[j, j])


@dataclass(frozen=True)
class LCPSolution:
    z: FloatArray
    active: NDArray[np.bool_]
    status: str  # "ok", "unstable" (no positive-definite face), "max_iter"
    #: The Cholesky factor of ``M_AA`` last computed (an object with ``solve(b)``), with the
    #: indices ``A`` it belongs to (a caller solving with the same face again can reuse it).
    chol: tuple[NDArray[np.int64], Any] | None = None


def _chol_solve(M: FloatArray, b: FloatArray) -> FloatArray | None:
    """``M⁻¹ b`` by Cholesky, or None if ``M`` is not positive definite."""
    out = _chol_factor_solve(M, b)
    return None if out is None else out[0]


@dataclass(frozen=True)
class DenseFace:
    """The Cholesky factor of a face block ``M_AA`` (scipy's ``cho_factor``)."""

    c: Any

    def solve(self, b: FloatArray) -> FloatArray:
        import scipy.linalg as sla

        return sla.cho_solve(self.c, b, check_finite=False)  # type: ignore[no-any-return]


def _chol_factor_solve(M: FloatArray, b: FloatArray) -> tuple[FloatArray, Any] | None:
    """``(M⁻¹ b, factor)`` by Cholesky, or None if ``M`` is not positive definite."""
    import scipy.linalg as sla

    try:
        c = sla.cho_factor(M, check_finite=False)
    except np.linalg.LinAlgError:
        return None
    return sla.cho_solve(c, b, check_finite=False), DenseFace(c)


def chol_rank1(L: FloatArray, x: FloatArray, alpha: float) -> FloatArray | None:
    """The lower Cholesky factor of ``L Lᵀ + α x xᵀ``, or None if that is not positive
    definite (only possible for α < 0).

    The product form ``L' = L L̃``, ``L̃ L̃ᵀ = I + α p pᵀ``, ``L p = x``: ``L̃`` has diagonal
    ``d_j`` and below it ``p_i β_j``, from the scalar recurrence ``1/α_{j+1} = 1/α_j + p_j²``
    (a cumulative sum), ``d_j² = α_j / α_{j+1}``, ``β_j = α_j p_j / d_j``; so
    ``L'[:, j] = d_j L[:, j] + β_j Σ_{i>j} p_i L[:, i]``, suffix sums of the columns of
    ``L diag(p)``. Vectorised: one triangular solve and a few n² passes, no loop over the
    rows (O(n²) against O(n³) for a fresh factorization)."""
    import scipy.linalg as sla

    n = x.size
    if n == 0:
        return L.copy()
    p = sla.solve_triangular(L, x, lower=True, check_finite=False)
    inv_a = np.empty(n + 1)
    inv_a[0] = 1.0 / alpha
    inv_a[1:] = inv_a[0] + np.cumsum(p * p)
    if alpha < 0 and not np.all(inv_a < 0):
        return None  # I + α p pᵀ, and so the result, is not positive definite
    d = np.sqrt(inv_a[1:] / inv_a[:-1])
    beta = p / (inv_a[:-1] * d)
    Y = L * p[None, :]
    S = np.zeros_like(L)
    S[:, :-1] = np.cumsum(Y[:, :0:-1], axis=1)[:, ::-1]  # S[:, j] = Σ_{i>j} Y[:, i]
    out = L * d[None, :]
    out += S * beta[None, :]
    return out  # type: ignore[no-any-return]


def packed_drop(ap: FloatArray, n: int, k: int) -> FloatArray:
    """The factor ``L`` of ``M`` (``n`` rows packed one after the other, see
    :class:`PackedFace`) without row and column ``k`` of ``M``, packed likewise (a new array).

    Deleting row and column k of ``M = L Lᵀ`` leaves ``L`` unchanged above row k and, below
    it, ``L`` without column k except that the trailing block ``L₃₃`` becomes the factor of
    ``L₃₃ L₃₃ᵀ + x xᵀ``, ``x = l₃₂`` (column k below the diagonal): a positive rank-1 update,
    always definite. It is done by the rotations of the classical algorithm: column by
    column, ``r = √(l_pp² + x_p²)``, ``c = r/l_pp``, ``s = x_p/l_pp``, then below the
    diagonal ``l ← (l + s x)/c`` and ``x ← c x − s l`` (O((n − k)²) flops, against O(n³)
    for a fresh factor). This is the numpy form, a loop over the trailing columns; the
    compiled one (:func:`partfrac.solvers.fused.packed_drop`) goes row by row, with each
    entry's operations in the same order, so the two give the same bits."""
    m = n - k - 1
    start, end = k * (k + 1) // 2, n * (n + 1) // 2
    R = np.zeros((m, n))  # rows k+1 … n-1 of L
    R[np.tri(n, dtype=bool)[k + 1 :]] = ap[start + k + 1 : end]
    x = R[:, k].copy()
    T = R[:, k + 1 :]
    for p in range(m):
        d, xp = T[p, p], x[p]
        r = np.sqrt(d * d + xp * xp)
        c, s = r / d, xp / d
        T[p, p] = r
        col, xs = T[p + 1 :, p], x[p + 1 :]
        col += s * xs
        col /= c
        xs *= c
        xs -= s * col
    R[:, k:-1] = T  # the trailing columns move one left over column k
    return np.concatenate([ap[:start], R[:, :-1][np.tri(n - 1, dtype=bool)[k:]]])


def _unpack(ap: FloatArray, n: int) -> FloatArray:
    """The dense lower factor ``L`` of packed rows (see :class:`PackedFace`)."""
    L = np.zeros((n, n))
    L[np.tri(n, dtype=bool)] = ap[: n * (n + 1) // 2]
    return L


def _pack(L: FloatArray) -> FloatArray:
    return L[np.tri(L.shape[0], dtype=bool)]  # type: ignore[no-any-return]


@dataclass
class PackedFace:
    """``M_PP = L Lᵀ`` for the cached order ``P``: the rows of ``L`` packed one after the other
    (``Lᵀ`` in LAPACK's packed upper storage), solved with BLAS ``tpsv``. ``pos`` maps the
    sorted face ``A`` into ``P``."""

    ap: FloatArray
    n: int
    pos: NDArray[np.int64]

    def solve(self, b: FloatArray) -> FloatArray:
        from scipy.linalg.blas import dtpsv

        x = np.empty(self.n)
        x[self.pos] = b
        y = dtpsv(self.n, self.ap, x, lower=0, trans=1)  # L y = b  (Uᵀ y = b, U = Lᵀ)
        x = dtpsv(self.n, self.ap, y, lower=0, trans=0)  # Lᵀ x = y
        return x[self.pos]  # type: ignore[no-any-return]


@dataclass(frozen=True)
class GUpdate:
    """How ``G`` changed since the key ``key_from``: ``G ← G − g gᵀ/γ`` for each
    ``(g, γ)`` of ``terms`` in turn, ``g`` over the low-rank tangent's known struts (strut
    id ``e`` at position ``pos[e]``)."""

    key_from: bytes | None
    terms: list[tuple[FloatArray, float]]
    pos: NDArray[np.int64]


class FaceFactors:
    """The Cholesky factor of the last face block of an LCP, kept across the increments of a
    run and grown by bordering when the face gains an index.

    Successive increments solve LCPs whose matrices share most rows: an event adds a kink or
    two, and the face of the next increment is the last one plus the strut that just reached
    its strength. Refactoring ``M_AA`` costs O(q³) per event (q ≈ 10³ softening struts in
    3D); appending a row to its factor, ``l = L⁻¹ m_Pj``, ``d = √(m_jj − lᵀl)``, costs O(q²).
    A face that loses a few indices (at most ``tuning.drop_max``, from ``tuning.drop_min`` rows on)
    keeps its factor too, without them (:func:`packed_drop`, O(q²) per index); ``drop`` is a
    compiled form of it (the driver passes numba's where its compiled passes run).

    Rows are identified across increments by strut ids, and a cached row is valid while the
    caller's ``key`` (bytes that fix the entries of ``G`` between strut ids: a digest of the
    factored reference and of the changed struts of the low-rank tangent) and the row's
    ``mark`` (its tangent drop and soft side) are unchanged; otherwise the cache is dropped
    and the face factored afresh (LAPACK ``potrf`` in the sorted order). A grown factor
    differs from a fresh one by round-off, so the cache is part of a run's state: the driver
    saves it in its checkpoints (:meth:`dump`, :meth:`load`), and a resumed run equals an
    uninterrupted one bit for bit.
    """

    def __init__(
        self,
        drop: Callable[[FloatArray, int, int], FloatArray] | None = None,
        *,
        tuning: Tuning = DEFAULT_TUNING,
    ) -> None:
        #: when a face is grown, shrunk or updated rather than factored afresh
        #: (``grow_max``, ``drop_max``, ``drop_min``, ``update_min``)
        self.tuning = tuning
        #: removes one index from the packed factor (:func:`packed_drop` or its compiled
        #: form, which gives the same bits)
        self._packed_drop = packed_drop if drop is None else drop
        self.reset()
        self.n_fresh = 0
        self.n_grown = 0
        self.n_reused = 0
        self.n_dropped = 0  # indices removed from a kept factor
        self.n_updated = 0  # factors carried over a change of G by rank-1 terms

    def reset(self) -> None:
        self.key: bytes | None = None
        self.ids = np.zeros(0, dtype=np.int64)  # strut ids in the factor's order P
        self.marks = np.zeros(0)
        self.ap = np.zeros(0)
        self.rows: NDArray[np.int64] | None = None  # rows of P in the bound matrix

    def dump(self) -> tuple[bytes, NDArray[np.int64], FloatArray, FloatArray]:
        """``(key, ids, marks, packed factor)``: what :meth:`load` needs (copies)."""
        n = self.ids.size
        key = self.key or b""
        return key, self.ids.copy(), self.marks.copy(), self.ap[: n * (n + 1) // 2].copy()

    def load(self, key: bytes, ids: NDArray[np.int64], marks: FloatArray, ap: FloatArray) -> None:
        """Take the state that :meth:`dump` returned (e.g. from a checkpoint)."""
        self.reset()
        n = ids.size
        if not key or n == 0 or ap.size != n * (n + 1) // 2 or marks.size != n:
            return
        self.key = bytes(key)
        self.ids = np.asarray(ids, dtype=np.int64).copy()
        self.marks = np.asarray(marks, dtype=np.float64).copy()
        self.ap = np.asarray(ap, dtype=np.float64).copy()

    def bind(
        self,
        key: bytes | None,
        ids: NDArray[np.int64],
        marks: FloatArray,
        update: GUpdate | None = None,
    ) -> None:
        """Start an increment whose matrix has rows for the struts ``ids`` (sorted) with
        ``marks``; keep the cached factor if it is still valid for them, or can be made so
        by ``update`` (``G`` changed by rank-1 terms since the cached key, see
        :class:`GUpdate`)."""
        self._ids, self._marks = ids, marks
        if key is None or self.ids.size == 0:
            self.reset()
            self.key = key
            return
        rows = np.minimum(np.searchsorted(ids, self.ids), max(ids.size - 1, 0))
        ok = ids.size > 0 and np.array_equal(ids[rows], self.ids)
        if not ok or not np.array_equal(marks[rows], self.marks):
            self.reset()
            self.key = key
            return
        if key != self.key and not self._update(key, update):
            self.reset()
            self.key = key
            return
        self.rows = rows

    def _update(self, key: bytes, update: GUpdate | None) -> bool:
        """Follow a change of ``G`` by rank-1 terms, ``G' = G − Σ g gᵀ/γ``: the face block
        becomes ``M'_PP = M_PP + Σ (σ_P g_P)(σ_P g_P)ᵀ/γ`` (``σ`` the signs of the marks),
        one :func:`chol_rank1` of the factor per term (O(q²) instead of O(q³)). False where
        it does not apply (another starting key, a face below ``tuning.update_min`` rows) or the
        updated block is not positive definite."""
        if update is None or update.key_from != self.key or self.ids.size < self.tuning.update_min:
            return False
        n = self.ids.size
        L = _unpack(self.ap, n)
        sig = np.sign(self.marks)
        p = update.pos[self.ids]
        for g, gamma in update.terms:
            out = chol_rank1(L, sig * g[p], 1.0 / gamma)
            if out is None:
                return False
            L = out
        self.ap = _pack(L)  # a new buffer (see _drop)
        self.key = key
        self.n_updated += 1
        return True

    def _fresh(
        self, M: Matrix, A: NDArray[np.int64], b: FloatArray
    ) -> tuple[FloatArray, Any] | None:
        self.n_fresh += 1
        out = _chol_factor_solve(block(M, A), b)
        if out is None or self.key is None:
            return out
        U, lower = out[1].c
        if lower:
            U = U.T
        # the rows of L = Uᵀ one after the other: the columns of U's upper triangle
        cols = [U[: j + 1, j] for j in range(A.size)]
        self.ap = np.concatenate(cols) if cols else np.zeros(0)
        self.ids = self._ids[A].copy()
        self.marks = self._marks[A].copy()
        self.rows = A.copy()
        return out

    def _drop(self, lost: NDArray[np.int64]) -> None:
        """Remove the cached order's positions ``lost`` from the factor (:func:`packed_drop`
        or the compiled form given to the constructor, one index after the other, the last
        first: the others keep their place)."""
        assert self.rows is not None
        kept = np.ones(self.rows.size, dtype=bool)
        kept[lost] = False
        ap, n = self.ap, self.rows.size
        for k in np.sort(lost)[::-1]:
            # a new buffer each time: faces handed out before (PackedFace) keep theirs
            ap = self._packed_drop(ap, n, int(k))
            n -= 1
        self.ap = ap
        self.rows = self.rows[kept]
        self.ids = self.ids[kept]
        self.marks = self.marks[kept]
        self.n_dropped += int(lost.size)

    def factor_solve(
        self, M: Matrix, A: NDArray[np.int64], b: FloatArray
    ) -> tuple[FloatArray, Any] | None:
        """``(M_AA⁻¹ b, face)`` for the sorted face ``A`` of the bound matrix, or None if
        ``M_AA`` is not positive definite."""
        from scipy.linalg.blas import dtpsv

        if self.key is None or self.rows is None or self.rows.size == 0:
            return self._fresh(M, A, b)
        inA = np.zeros(M.shape[0], dtype=bool)
        inA[A] = True
        lost = np.flatnonzero(~inA[self.rows])
        if lost.size and (
            lost.size > self.tuning.drop_max or self.rows.size < self.tuning.drop_min
        ):
            return self._fresh(M, A, b)
        if lost.size:  # the face lost cached indices: drop them from the factor
            self._drop(lost)
            if self.rows.size == 0:
                return self._fresh(M, A, b)
        inP = np.zeros(M.shape[0], dtype=bool)
        inP[self.rows] = True
        new = np.flatnonzero(inA & ~inP)
        if new.size > self.tuning.grow_max:
            return self._fresh(M, A, b)
        rows, n = self.rows, self.rows.size
        n_final = n + new.size
        need = n_final * (n_final + 1) // 2
        if self.ap.size < need:  # grow the packed buffer geometrically (appends are O(q²))
            buf = np.empty(max(need, int(1.5 * self.ap.size)))
            buf[: n * (n + 1) // 2] = self.ap[: n * (n + 1) // 2]
            self.ap = buf
        ap = self.ap
        for j in new:
            l = dtpsv(n, ap, _column(M, rows, int(j)), lower=0, trans=1)  # noqa: E741 - L l = m_Pj
            d2 = _entry(M, int(j)) - float(l @ l)
            if not d2 > 0.0:
                return None  # M_AA is not positive definite (the cache stays as it was)
            start = n * (n + 1) // 2
            ap[start : start + n] = l
            ap[start + n] = np.sqrt(d2)
            rows = np.append(rows, j)
            n += 1
        if new.size:
            self.n_grown += 1
            self.rows = rows
            self.ids = self._ids[rows].copy()
            self.marks = self._marks[rows].copy()
        elif not lost.size:
            self.n_reused += 1
        face = PackedFace(ap, n, np.argsort(rows))  # rows[pos] == A (sorted)
        return face.solve(b), face


def _face_solve(
    M: Matrix, A: NDArray[np.int64], b: FloatArray, faces: FaceFactors | None
) -> tuple[FloatArray, Any] | None:
    if faces is not None:
        return faces.factor_solve(M, A, b)
    return _chol_factor_solve(block(M, A), b)


def _warm_start(
    M: Matrix,
    q: FloatArray,
    initial: NDArray[np.bool_],
    ztol: float,
    faces: FaceFactors | None = None,
) -> tuple[FloatArray, NDArray[np.bool_], tuple[NDArray[np.int64], Any] | None] | None:
    """A feasible face solution from a guessed active set (e.g. the previous increment's),
    with the Cholesky factor of its face."""
    n = q.shape[0]
    active = initial.copy()
    for _ in range(n + 1):
        A = np.flatnonzero(active)
        if A.size == 0:
            return np.zeros(n), active, None
        fs = _face_solve(M, A, -q[A], faces)
        if fs is None:
            return None
        zA = fs[0]
        neg = zA < -ztol
        if not neg.any():
            z = np.zeros(n)
            z[A] = np.maximum(zA, 0.0)
            return z, active, (A, fs[1])
        active[A[neg]] = False
    return None


def blocking(
    cur: FloatArray, d: FloatArray, among: NDArray[np.bool_] | None = None
) -> tuple[int, float]:
    """The ratio test of an active-set step from ``cur ≥ 0`` along ``d``: the first index
    (of ``among``, default all) whose component reaches zero, and the step length to it
    (``inf`` where none decreases; not clamped)."""
    dec = d < 0 if among is None else among & (d < 0)
    ratios = np.where(dec, cur / np.where(dec, -d, 1.0), np.inf)
    k = int(np.argmin(ratios))
    return k, float(ratios[k])


def _negative_curvature_step(
    M: Matrix,
    z: FloatArray,
    active: NDArray[np.bool_],
    j: int,
    faces: FaceFactors | None,
) -> tuple[FloatArray, tuple[NDArray[np.int64], Any] | None] | None:
    """One step of the inertia-controlling active-set method where freeing ``j`` makes the
    face ``F = P ∪ {j}`` indefinite (``M_PP`` positive definite, the gradient zero on ``P``
    and negative at ``j``).

    Along ``d`` (``d_j = 1``, ``d_P = −M_PP⁻¹ M_Pj``) the gradient on ``P`` stays zero and
    the objective ``½ zᵀMz + qᵀz`` falls as ``t g_j + ½ s t²`` with the curvature
    ``s = M_jj − M_jP M_PP⁻¹ M_Pj ≤ 0`` (the Schur complement: ``F`` is indefinite), so it
    falls without bound until a component of ``z_P`` reaches zero. That index leaves the face
    (``active`` is updated in place); by interlacing the face left has at most one negative
    eigenvalue, and the caller tries it again. Returns the new ``z`` and the factor of
    ``M_PP``, or None where nothing blocks (the descent is unbounded: no stable solution this
    way) or the curvature is not negative after all (round-off at a singular face).
    """
    A = np.flatnonzero(active)
    P = A[A != j]
    col = _column(M, P, j)
    chol: tuple[NDArray[np.int64], Any] | None = None
    if P.size:
        fs = _face_solve(M, P, col, faces)
        if fs is None:
            return None  # M_PP not positive definite either: not the case this step treats
        dP = -fs[0]
        chol = (P, fs[1])
    else:
        dP = np.zeros(0)
    s = _entry(M, j) + float(col @ dP)
    if not s <= 0.0:
        return None
    if not np.any(dP < 0):
        return None
    cur = z[P]
    k, ratio = blocking(cur, dP)
    t = max(ratio, 0.0)
    out = z.copy()
    out[P] = np.maximum(cur + t * dP, 0.0)
    out[j] = z[j] + t
    out[P[k]] = 0.0
    active[P[k]] = False
    return out, chol


def solve_stable(
    M: Matrix,
    q: FloatArray,
    *,
    tol: float = 1e-12,
    max_iter: int | None = None,
    initial: NDArray[np.bool_] | None = None,
    faces: FaceFactors | None = None,
) -> LCPSolution:
    """A solution of ``z ≥ 0, Mz + q ≥ 0, zᵀ(Mz + q) = 0`` with ``M_AA`` positive definite.

    A primal active-set method on ``min ½ zᵀMz + qᵀz, z ≥ 0`` (warm-started from the face
    ``initial``) that controls the inertia of the face: where freeing the most negative
    gradient component ``j`` makes the face indefinite, it descends along the face's
    negative curvature until another component reaches zero and leaves the face
    (:func:`_negative_curvature_step`; before session 7 it gave up there, and the caller
    restarted from ``z = 0``). ``tol`` is relative to the largest |q|. Returns status
    ``"unstable"`` when that descent is unbounded (no stable solution on this way: a snapback
    or an unstable bifurcation under this control). ``faces`` (bound to ``M``) keeps the face
    factors across calls (see :class:`FaceFactors`).
    """
    n = q.shape[0]
    z = np.zeros(n)
    active = np.zeros(n, dtype=bool)
    if n == 0:
        return LCPSolution(z, active, "ok")
    scale = max(float(np.abs(q).max()), 1e-300)
    ztol = tol * scale
    max_iter = 20 * n + 20 if max_iter is None else max_iter
    chol: tuple[NDArray[np.int64], Any] | None = None
    if initial is not None and initial.any():
        warm = _warm_start(M, q, initial, ztol, faces)
        if warm is not None:
            z, active, chol = warm
    for _ in range(max_iter):
        y = M @ z + q
        cand = np.flatnonzero(~active & (y < -ztol))
        if cand.size == 0:
            return LCPSolution(np.where(active, z, 0.0), active, "ok", chol)
        j = int(cand[np.argmin(y[cand])])
        active[j] = True
        # move to the minimiser on the face, dropping blocking constraints on the way
        for _inner in range(n + 1):
            A = np.flatnonzero(active)
            fs = _face_solve(M, A, -q[A], faces)
            if fs is None:
                # the face with j is not positive definite: descend along its negative
                # curvature until a component of the rest of it reaches zero (inertia control)
                step = _negative_curvature_step(M, z, active, j, faces)
                if step is None:
                    return LCPSolution(z, active, "unstable")
                z, chol = step
                continue
            zA, chol = fs[0], (A, fs[1])
            if np.all(zA >= -ztol):
                z = np.zeros(n)
                z[A] = np.maximum(zA, 0.0)
                break
            # ratio test: walk from the feasible z towards the face minimiser until a
            # component reaches zero, and drop it from the active set
            cur = z[A]
            d = zA - cur
            k, ratio = blocking(cur, d)
            alpha = min(max(ratio, 0.0), 1.0)
            z = np.zeros(n)
            z[A] = np.maximum(cur + alpha * d, 0.0)
            active[A[k]] = False
            z[A[k]] = 0.0
    return LCPSolution(z, active, "max_iter")


def enumerate_all(
    M: FloatArray, q: FloatArray, *, tol: float = 1e-10
) -> list[tuple[FloatArray, bool]]:
    """Every solution of the LCP, by trying every active set (oracle; n ≤ ~12).

    Returns ``(z, stable)`` pairs, ``stable`` meaning ``M_AA`` positive definite.
    """
    n = q.shape[0]
    out: list[tuple[FloatArray, bool]] = []
    scale = max(float(np.abs(q).max()), 1e-300) if n else 1.0
    for mask in itertools.product([False, True], repeat=n):
        A = np.flatnonzero(mask)
        z = np.zeros(n)
        if A.size:
            try:
                z[A] = np.linalg.solve(M[np.ix_(A, A)], -q[A])
            except np.linalg.LinAlgError:
                continue
        y = M @ z + q
        if np.all(z >= -tol * scale) and np.all(y[~np.array(mask, dtype=bool)] >= -tol * scale):
            stable = A.size == 0 or bool(np.all(np.linalg.eigvalsh(M[np.ix_(A, A)]) > 0))
            out.append((z, stable))
    return out


def _polish(
    M: FloatArray, q: FloatArray, active: NDArray[np.bool_], tol: float
) -> LCPSolution | None:
    """The exact solution on the face ``active`` if it is a stable LCP solution, else None."""
    n = q.shape[0]
    A = np.flatnonzero(active)
    z = np.zeros(n)
    if A.size:
        zA = _chol_solve(M[np.ix_(A, A)], -q[A])
        if zA is None:
            return None
        z[A] = zA
    scale = max(float(np.abs(q).max()), 1e-300)
    y = M @ z + q
    if np.all(z >= -tol * scale) and np.all(y[~active] >= -tol * scale):
        return LCPSolution(np.maximum(z, 0.0), active.copy(), "ok")
    return None


class _Unbounded(Exception):
    def __init__(self, z: FloatArray) -> None:
        super().__init__("unbounded descent")
        self.z = z


def _minimize_qp(
    minimize: object, Ms: FloatArray, qs: FloatArray, n: int, unbounded: float
) -> FloatArray:
    """The minimiser L-BFGS-B reaches, or the first point below the unbounded limit.

    The descent stops as unbounded once ``½ zᵀMz + qᵀz < −unbounded · max(|q|², 1)``
    (``Tuning.unbounded_qp``): a stable minimum that low needs ``λ_min(M_AA) < 1/unbounded``
    (the minimum is ``−½ q_Aᵀ M_AA⁻¹ q_A``), beyond what a Cholesky factor tells from zero in
    double precision. Measured on 8 000 spheres (847 kinks, no stable solution) at 1e30:
    −10²⁰ after 86 evaluations, then 28 000 more to the evaluation limit (5.7 s) before this
    stop.
    """
    floor = -unbounded * max(float(qs @ qs), 1.0)

    def fun(z: FloatArray) -> tuple[float, FloatArray]:
        g = Ms @ z + qs
        f = float(0.5 * z @ (g + qs))
        if f < floor:
            raise _Unbounded(z.copy())
        return f, g

    try:
        res = minimize(  # type: ignore[operator]
            fun,
            np.zeros(n),
            jac=True,
            bounds=[(0.0, None)] * n,
            method="L-BFGS-B",
            options={"maxiter": 50 * n + 200, "ftol": 1e-16, "gtol": 1e-12},
        )
    except _Unbounded as stop:
        return stop.z
    return np.asarray(res.x)  # type: ignore[attr-defined]


def solve_descent(
    M: FloatArray, q: FloatArray, *, tol: float = 1e-10, tuning: Tuning = DEFAULT_TUNING
) -> LCPSolution:
    """A local minimiser of ``½ zᵀMz + qᵀz`` on ``z ≥ 0`` by L-BFGS-B, polished on its face.

    Finds stable solutions that the greedy active-set order misses; an unbounded descent (no
    stable solution) gives status ``"unstable"``.
    """
    from scipy.optimize import minimize

    n = q.shape[0]
    d = np.sqrt(np.abs(np.diag(M)))
    d = np.where(d > 0, d, 1.0)
    Ms = M / np.outer(d, d)
    qs = q / d
    with np.errstate(over="ignore", invalid="ignore"):
        zs = _minimize_qp(minimize, Ms, qs, n, tuning.unbounded_qp)
    if not np.all(np.isfinite(zs)):
        return LCPSolution(np.zeros(n), np.zeros(n, dtype=bool), "unstable")
    zmax = float(zs.max()) if n else 0.0
    for thr in (1e-9, 1e-7, 1e-5):
        sol = _polish(M, q, zs > thr * max(zmax, 1e-300), tol)
        if sol is not None:
            return sol
    return LCPSolution(zs / d, zs > 0, "unstable")


def solve(
    M: Matrix,
    q: FloatArray,
    *,
    enumerate_up_to: int = 10,
    initial: NDArray[np.bool_] | None = None,
    faces: FaceFactors | None = None,
    tuning: Tuning = DEFAULT_TUNING,
) -> LCPSolution:
    """A stable solution: greedy active set (warm-started from ``initial``, a guess of the
    active set, with the face factors ``faces`` kept across calls), then descent (its stop
    as unbounded from ``tuning``), then (small problems) every subset."""
    sol = solve_stable(M, q, initial=initial, faces=faces)
    if sol.status != "ok" and initial is not None:
        sol = solve_stable(M, q, faces=faces)
    if sol.status == "ok":
        return sol
    Md = dense(M)
    sol2 = solve_descent(Md, q, tuning=tuning)
    if sol2.status == "ok" or q.shape[0] > enumerate_up_to:
        return sol2
    stable = [z for z, st in enumerate_all(Md, q) if st]
    if not stable:
        return sol2
    best = min(stable, key=lambda z: float(0.5 * z @ Md @ z + q @ z))
    return LCPSolution(best, best > 0, "ok")


@dataclass(frozen=True)
class PathSolution:
    """An increment under indirect control: ``z`` per unit |control| and its sign."""

    z: FloatArray
    sign: int
    n_negative: int


def _indirect_candidate(
    M: FloatArray,
    b: FloatArray,
    A: NDArray[np.bool_],
    tol: float,
    dissipative: NDArray[np.bool_] | None = None,
) -> PathSolution | None:
    idx = np.flatnonzero(A)
    if idx.size == 0:
        return None
    MAA = M[np.ix_(idx, idx)]
    try:
        x = np.linalg.solve(MAA, b[idx])
    except np.linalg.LinAlgError:
        return None
    total = float(x.sum())
    if not np.isfinite(total) or total == 0.0:
        return None
    sign = 1 if total > 0 else -1
    z = np.zeros(b.shape[0])
    z[idx] = sign * x
    scale = max(float(np.abs(z).max()), 1e-300)
    if np.any(z[idx] < -tol * scale):
        return None
    y = M @ z - sign * b
    yscale = max(float(np.abs(y).max()), float(np.abs(b).max()), 1e-300)
    if np.any(y[~A] < -tol * yscale):
        return None
    if sign < 0 and dissipative is not None and not np.any(z[dissipative] > 0):
        return None  # a backward step that dissipates nothing would only undo the path
    n_neg = int(np.count_nonzero(np.linalg.eigvalsh(0.5 * (MAA + MAA.T)) < 0))
    return PathSolution(np.maximum(z, 0.0), sign, n_neg)


#: :func:`_best_first` checks a set as a candidate (exactly, with its tolerance) where its
#: violation is at most this: the violations of neighbours are computed by updates
#: (:func:`_neighbour_violations`), so a consistent set's may be a round-off above zero.
VIOLATION_CANDIDATE = 1e-12


def _violation(M: FloatArray, b: FloatArray, A: NDArray[np.bool_]) -> float:
    """How far the active set ``A`` is from a consistent path increment (0 when consistent)."""
    idx = np.flatnonzero(A)
    if idx.size == 0:
        return np.inf
    try:
        x = np.linalg.solve(M[np.ix_(idx, idx)], b[idx])
    except np.linalg.LinAlgError:
        return np.inf
    total = float(x.sum())
    if not np.isfinite(total) or total == 0.0:
        return np.inf
    sign = 1.0 if total > 0 else -1.0
    z = np.zeros(b.shape[0])
    z[idx] = sign * x
    y = M @ z - sign * b
    scale = max(float(np.abs(z).max()), 1e-300)
    yscale = max(float(np.abs(y).max()), float(np.abs(b).max()), 1e-300)
    return float(np.maximum(-z[idx], 0.0).sum() / scale + np.maximum(-y[~A], 0.0).sum() / yscale)


def _neighbour_violations(M: FloatArray, b: FloatArray, A: NDArray[np.bool_]) -> FloatArray | None:
    """:func:`_violation` of every set one flip away from ``A`` (entry ``j``: ``A`` with
    ``j`` added or removed), from one inverse of ``M_AA`` by bordering (additions) and by
    deleting a row and column of the inverse (removals): O(n k²) for all of them together
    instead of O(k³) each. None where ``M_AA`` is singular or ``A`` is empty (the caller
    evaluates each neighbour on its own). Equal to :func:`_violation` to round-off."""
    idx = np.flatnonzero(A)
    n, k = b.shape[0], idx.size
    if k == 0:
        return None
    try:
        Minv = np.linalg.inv(M[np.ix_(idx, idx)])
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(Minv)):
        return None
    out = np.full(n, np.inf)
    bscale = float(np.abs(b).max())
    xA = Minv @ b[idx]
    MA = M[:, idx]
    y0 = MA @ xA - b  # unsigned rates of A's own solution
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        # additions j ∉ A: x' = (x_A − w t, t), t = (b_j − M_jA x_A) / s_j, w = M_AA⁻¹ M_Aj
        J = np.flatnonzero(~A)
        if J.size:
            MJA = M[np.ix_(J, idx)]
            W = Minv @ M[np.ix_(idx, J)]
            s = M[J, J] - np.einsum("ij,ij->j", MJA.T, W)
            t = (b[J] - MJA @ xA) / s
            XA = xA[:, None] - W * t  # k × |J|
            total = XA.sum(axis=0) + t
            Y = y0[:, None] + (M[:, J] - MA @ W) * t  # n × |J|
            out[J] = _violations_of(XA, t, Y, total, idx, J, bscale)
        # removals i ∈ A: x'' = x_A − Minv[:, i] x_i / Minv[i, i] (entry i becomes 0)
        if k > 1:
            c = xA / np.diag(Minv)
            XR = xA[:, None] - Minv * c  # column i: the solution without i (its own entry 0)
            XR[np.arange(k), np.arange(k)] = 0.0
            total = XR.sum(axis=0)
            Y = y0[:, None] - (MA @ Minv) * c
            out[idx] = _violations_of(XR, None, Y, total, idx, idx, bscale)
    return out


def _violations_of(
    X: FloatArray,
    t: FloatArray | None,
    Y: FloatArray,
    total: FloatArray,
    idx: IntArray,
    flip: IntArray,
    bscale: float,
) -> FloatArray:
    """The violation of each column of an unsigned solution ``X`` on ``idx`` (with the added
    member's ``t`` where one was added, else the flipped member removed) and its unsigned
    rates ``Y`` (n × columns), as :func:`_violation` computes it for one set."""
    sign = np.where(total > 0, 1.0, -1.0)
    Z = X * sign  # signed members of idx (a removed member's entry is 0)
    zmax = np.abs(Z).max(axis=0)
    neg_z = np.maximum(-Z, 0.0).sum(axis=0)
    if t is not None:
        zt = t * sign
        zmax = np.maximum(zmax, np.abs(zt))
        neg_z = neg_z + np.maximum(-zt, 0.0)
    Ys = Y * sign
    yscale = np.maximum(np.maximum(np.abs(Ys).max(axis=0), bscale), 1e-300)
    # the rates count outside the new set only: mask the members (idx, plus an added one;
    # a removed member is outside)
    outside = np.ones(Y.shape, dtype=bool)
    outside[idx, :] = False
    cols = np.arange(X.shape[1])
    outside[flip, cols] = t is None
    neg_y = np.where(outside, np.maximum(-Ys, 0.0), 0.0).sum(axis=0)
    v = neg_z / np.maximum(zmax, 1e-300) + neg_y / yscale
    bad = ~np.isfinite(total) | (total == 0.0) | ~np.isfinite(v)
    return np.where(bad, np.inf, v)


def _best_first(
    M: FloatArray,
    b: FloatArray,
    prefer: NDArray[np.bool_],
    tol: float,
    budget: int = 4000,
    starts: Sequence[NDArray[np.bool_]] = (),
    dissipative: NDArray[np.bool_] | None = None,
) -> list[PathSolution]:
    """Best-first search over active sets by single additions and removals, guided by the
    violation, from the given ``starts``, ``prefer`` and the single most loaded strut."""
    import heapq

    n = b.shape[0]
    starts = [np.asarray(a, dtype=bool).copy() for a in starts] + [prefer.copy()]
    one = np.zeros(n, dtype=bool)
    one[int(np.argmax(np.abs(b)))] = True
    starts.append(one)
    heap: list[tuple[float, int, bytes]] = []
    seen: set[bytes] = set()
    count = 0
    for A in starts:
        if A.any() and A.tobytes() not in seen:
            seen.add(A.tobytes())
            heapq.heappush(heap, (_violation(M, b, A), count, A.tobytes()))
            count += 1
    found: list[PathSolution] = []
    while heap and count < budget:
        v, _, key = heapq.heappop(heap)
        A = np.frombuffer(key, dtype=bool).copy()
        if v <= VIOLATION_CANDIDATE:
            sol = _indirect_candidate(M, b, A, tol, dissipative)
            if sol is not None:
                found.append(sol)
                if sol.n_negative <= 1:
                    break
        near = _neighbour_violations(M, b, A)
        for j in range(n):  # neighbours of this set: a loop over the few kink struts
            B = A.copy()
            B[j] = not B[j]
            kb = B.tobytes()
            if not B.any() or kb in seen:
                continue
            seen.add(kb)
            vj = _violation(M, b, B) if near is None else float(near[j])
            heapq.heappush(heap, (vj, count, kb))
            count += 1
    return found


def solve_indirect(
    M: FloatArray,
    b: FloatArray,
    prefer: NDArray[np.bool_],
    *,
    tol: float = 1e-10,
    enumerate_up_to: int = 8,
    starts: Sequence[NDArray[np.bool_]] = (),
    dissipative: NDArray[np.bool_] | None = None,
) -> PathSolution | None:
    """An increment when no stable one exists under the control (a snapback or an unstable
    branch): ``z ≥ 0``, ``y = M z − s b ≥ 0``, ``zᵀy = 0`` with the control's sign ``s`` free.

    ``b = Σ r₀`` (the kink struts' base-tangent rates per unit control). The active set is
    searched among every subset for small problems, else best-first from ``starts`` (e.g. the
    support of a diverging descent of the stable problem, which points at the snapback) and
    ``prefer`` (the struts that were softening), one after the other. Preference: a stable
    forward increment the stable search missed, then a snapback (``s = −1``) through a limit
    point (one negative pivot), then an unstable forward branch (``s = +1``, one negative
    pivot), then a snapback at a corner of the path (``s = −1``, stable block); among equals,
    the one that keeps most of ``prefer`` active. None if nothing consistent is found.
    """
    n = b.shape[0]
    cands: list[tuple[tuple[int, int, int], PathSolution]] = []

    def rank(sol: PathSolution) -> tuple[int, int, int]:
        # 0: a stable forward increment (missed by the stable search); 1: a snapback through
        # a limit point (one negative pivot); 2: an unstable forward branch; 3: a snapback at
        # a corner of the path (stable active block, the control turning back); 4: rejected
        order = {(1, 0): 0, (-1, 1): 1, (1, 1): 2, (-1, 0): 3}
        cls = order.get((sol.sign, min(sol.n_negative, 2)), 4)
        return (cls, -int(np.count_nonzero((sol.z > 0) & prefer)), int(np.count_nonzero(sol.z > 0)))

    if n <= enumerate_up_to:
        for mask in itertools.product([False, True], repeat=n):
            A = np.array(mask, dtype=bool)
            sol = _indirect_candidate(M, b, A, tol, dissipative)
            if sol is not None:
                cands.append((rank(sol), sol))
    else:
        one = np.zeros(n, dtype=bool)
        one[int(np.argmax(np.abs(b)))] = True
        for start in [*starts, prefer, one]:  # each start searched on its own budget
            for sol in _best_first(
                M, b, np.asarray(start, dtype=bool), tol, budget=2000, dissipative=dissipative
            ):
                cands.append((rank(sol), sol))
            if any(c[0][0] < 4 for c in cands):
                break
    good = [c for c in cands if c[0][0] < 4]
    if not good:
        return None
    return min(good, key=lambda c: c[0])[1]


@dataclass(frozen=True)
class GaugeSolution:
    """An increment per unit gauge opening: multipliers ``z``, control rate ``mu``, and the
    number of negative eigenvalues of the active block (0: stable under the load-point
    control as well)."""

    z: FloatArray
    mu: float
    n_negative: int


def _gauge_candidate(
    M: FloatArray, b: FloatArray, w: FloatArray, a: float, A: NDArray[np.bool_], tol: float
) -> GaugeSolution | None:
    idx = np.flatnonzero(A)
    k = idx.size
    S = np.zeros((k + 1, k + 1))
    S[:k, :k] = M[np.ix_(idx, idx)]
    S[:k, k] = -b[idx]
    S[k, :k] = w[idx]
    S[k, k] = a
    rhs = np.zeros(k + 1)
    rhs[k] = 1.0
    try:
        x = np.linalg.solve(S, rhs)
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(x)):
        return None
    z = np.zeros(b.shape[0])
    z[idx] = x[:k]
    mu = float(x[k])
    scale = max(float(np.abs(z).max()), abs(mu) * float(np.abs(b).max()), 1e-300)
    if np.any(z[idx] < -tol * scale):
        return None
    y = M @ z - mu * b
    if np.any(y[~A] < -tol * scale):
        return None
    MAA = S[:k, :k]
    n_neg = int(np.count_nonzero(np.linalg.eigvalsh(0.5 * (MAA + MAA.T)) < 0)) if k else 0
    return GaugeSolution(np.maximum(z, 0.0), mu, n_neg)


def solve_gauge(
    M: FloatArray,
    b: FloatArray,
    w: FloatArray,
    a: float,
    prefer: NDArray[np.bool_],
    *,
    tol: float = 1e-10,
    enumerate_up_to: int = 12,
    starts: Sequence[NDArray[np.bool_]] = (),
) -> GaugeSolution | None:
    """An increment under indirect control of a gauge ``c = hᵀ u`` opening at unit rate.

    With the load-point rate ``μ`` free: ``z ≥ 0``, ``y = M z − μ b ≥ 0``, ``zᵀ y = 0`` and
    ``μ a + wᵀ z = 1``, where ``b = Σ r₀`` (the kink struts' base rates per unit load-point
    displacement), ``a`` the gauge rate per unit load-point displacement on the base tangents
    and ``w`` the gauge rate per unit multiplier. Every subset is tried for small problems,
    else ``starts``, ``prefer``, none and all. Preference: a block stable under the
    load-point control as well (no negative eigenvalue), then the fewest negative
    eigenvalues, then most of ``prefer`` kept. None if nothing is consistent.
    """
    n = b.shape[0]
    if n <= enumerate_up_to:
        masks = [np.array(m, dtype=bool) for m in itertools.product([False, True], repeat=n)]
    else:
        masks = [np.asarray(s, dtype=bool) for s in starts]
        masks += [prefer.astype(bool), np.zeros(n, dtype=bool), np.ones(n, dtype=bool)]
    best: tuple[tuple[int, int, int], GaugeSolution] | None = None
    for A in masks:
        sol = _gauge_candidate(M, b, w, a, A, tol)
        if sol is None:
            continue
        key = (
            sol.n_negative,
            -int(np.count_nonzero((sol.z > 0) & prefer)),
            int(np.count_nonzero(sol.z > 0)),
        )
        if best is None or key < best[0]:
            best = (key, sol)
    return None if best is None else best[1]

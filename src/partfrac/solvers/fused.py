"""The event driver's per-strut passes fused into compiled loops, where numba is installed.

At every event the driver evaluates the strut law over every strut several times: the branch
and tangent of each, the bounds of its branch and its parameter to the next event, its
history and force after the step (and after each Newton correction), its nearest kink, its
state and the sign of its rate; and, on the struts that need them, the branches at the two
sides of each kink and the dissipated energy where the history changed. In numpy each of
these is a chain of array passes (10–20 selections each, and a gathered subset of the law
for the last two); here each is one loop over the struts (:mod:`._fused_numba`), with the same
arithmetic strut by strut, hence the same bits (``tests/unit/test_fused.py`` compares every
kernel with the numpy form it replaces, on random states with every branch, brittle and
broken struts and both unloading rules, and a whole 3D run with the kernels and without).

The numpy forms stay in the driver and the law: they are the oracles and the fallback where
numba is absent. ``SolverOptions.compiled`` chooses (``auto``: the kernels where numba
imports and the network has at least ``Tuning.fused_min_struts`` struts). numba is an optional
dependency, in ``partfrac[fast]`` beside CHOLMOD.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from types import ModuleType

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from partfrac.material.law import StrutLaw

FloatArray = NDArray[np.float64]

COMPILED_MODES = ("auto", "on", "off")


def _module() -> ModuleType | None:
    try:
        return importlib.import_module("partfrac.solvers._fused_numba")
    except ImportError:
        return None


def available() -> bool:
    """Whether the compiled kernels can be used (numba imports)."""
    return _module() is not None


def wanted(mode: str, n_struts: int, min_struts: int) -> bool:
    """Whether a driver with ``SolverOptions.compiled = mode`` on ``n_struts`` struts uses the
    compiled passes: ``on``, or ``auto`` from ``min_struts`` struts on
    (``Tuning.fused_min_struts``) where numba imports (numba is imported only where the size
    asks for it). Importing numba and loading its compiled kernels from the cache take
    ≈ 1–1.5 s per process, and the compiled passes save ≈ 0.1 µs per strut and event
    (``benchmarks/fused_kernels.py``: 1.2 ms per event on 3D 1A's 12 660 struts), so below
    10 000 struts a whole run rarely wins the start-up back (2D 3A: 5 000 struts, 700
    events)."""
    if mode == "on":
        return True
    return mode == "auto" and n_struts >= min_struts and available()


class FusedPasses:
    """The compiled passes for the struts of ``law`` (forces N, elongations mm).

    Parameters
    ----------
    law
        The driver's strut law.
    two_eta
        Per strut, twice the kink tolerance, mm (the driver's ``2 η``).
    d_f_band, d_p_band
        Per strut, mm: the bands below ``Δ_f`` and above ``Δ_p`` within which the driver's
        history update snaps ``κ`` to them (``Δ_f − 2η``, ``Δ_p + 2η``).
    """

    def __init__(
        self, law: StrutLaw, two_eta: FloatArray, d_f_band: FloatArray, d_p_band: FloatArray
    ) -> None:
        mod = _module()
        if mod is None:
            raise ImportError("the compiled kernels need numba (pip install 'partfrac[fast]')")
        self._k = mod
        c = np.ascontiguousarray
        self._law = tuple(c(a, dtype=np.float64) for a in (law.S, law.P_t, law.k_s, law.d_p))
        self._d_f = c(law.d_f, dtype=np.float64)
        self._snapback = c(law.snapback, dtype=np.bool_)
        self._secant = bool(law.secant)
        self._two_eta = c(two_eta, dtype=np.float64)
        self._bands = (c(d_f_band, dtype=np.float64), c(d_p_band, dtype=np.float64))
        self.m = law.n_struts

    def branch_tangent(
        self, delta: FloatArray, kappa: FloatArray
    ) -> tuple[NDArray[np.int8], FloatArray]:
        """``SplitLaw.branch`` (to the right) and ``SplitLaw.tangent`` on it, N/mm."""
        br = np.empty(self.m, dtype=np.int8)
        k = np.empty(self.m)
        self._k.branch_tangent(
            delta, kappa, *self._law, self._d_f, self._snapback, self._secant, br, k
        )
        return br, k

    def branch_tangent_at(
        self, at: NDArray[np.int64], d_at: FloatArray, kappa: FloatArray
    ) -> tuple[NDArray[np.int8], FloatArray]:
        """:meth:`branch_tangent` of the struts ``at`` at their elongations ``d_at`` (mm):
        ``law.subset(at).branch(d_at, kappa[at])`` and its tangent, without the subset."""
        br = np.empty(at.size, dtype=np.int8)
        k = np.empty(at.size)
        self._k.branch_tangent_at(
            at, d_at, kappa, *self._law, self._d_f, self._snapback, self._secant, br, k
        )
        return br, k

    def dissipation_at(self, at: NDArray[np.int64], kappa: FloatArray, D: FloatArray) -> None:
        """``D[at] = law.subset(at).dissipated_energy(kappa[at])`` (N·mm), in place."""
        self._k.dissipation_at(at, kappa, *self._law, self._d_f, self._secant, D)

    def event_times(
        self,
        r: FloatArray,
        branch: NDArray[np.int8],
        kappa: FloatArray,
        flag: NDArray[np.bool_],
        kv: FloatArray,
        delta: FloatArray,
    ) -> tuple[FloatArray, float, float]:
        """``(τ_e, min τ_e, ztol)``: each strut's parameter to its next event on ``branch``
        with rates ``r`` (``_event_times`` on ``SplitLaw.bounds``, from the kink ``kv``
        where ``flag``, else from ``delta``), its minimum (``inf`` without struts) and the
        rest tolerance ``1e-10 max|r|``."""
        # the reductions by numpy (its own NaN rules); the pass between them compiled
        ztol = 1e-10 * float(np.abs(r).max()) if r.size else 0.0
        tau = np.empty(self.m)
        self._k.event_times(
            r, branch, kappa, flag, kv, delta, *self._law, self._d_f, self._secant, ztol, tau
        )
        return tau, float(tau.min()) if tau.size else np.inf, ztol

    def history_force(self, delta: FloatArray, kappa: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``(κ', P)``: the driver's history update at ``delta`` (``_update_kappa``) and the
        struts' forces there (``SplitLaw.force``), mm and N."""
        kap = np.empty(self.m)
        P = np.empty(self.m)
        self._k.history_force(
            delta, kappa, *self._law, self._d_f, *self._bands, self._secant, kap, P
        )
        return kap, P

    def kinks(self, delta: FloatArray, kappa: FloatArray) -> tuple[NDArray[np.bool_], FloatArray]:
        """``(flag, kv)`` of the driver's ``_kinks``: each strut's nearest kink, mm, and
        whether it lies within ``2 η`` of it."""
        flag = np.empty(self.m, dtype=np.bool_)
        kv = np.empty(self.m)
        self._k.kinks(delta, kappa, *self._law, self._d_f, self._two_eta, self._secant, flag, kv)
        return flag, kv

    def states_signs(
        self,
        r: FloatArray,
        ztol: float,
        kappa: FloatArray,
        branch: NDArray[np.int8],
        rate_sign: NDArray[np.int8],
    ) -> tuple[NDArray[np.int8], NDArray[np.int8]]:
        """``(states, rate_sign')``: SPEC §6 states from ``kappa`` and ``branch`` (the
        driver's ``_classify``) and the rate signs with each moving strut's (``|r| > ztol``)
        updated (a new array)."""
        states = np.empty(self.m, dtype=np.int8)
        sign = np.array(rate_sign, dtype=np.int8, copy=True)
        self._k.states_signs(r, ztol, kappa, branch, self._law[3], self._d_f, sign, states)
        return states, sign


class StrutProducts:
    """Products with a compatibility matrix ``A`` (``B`` or its free columns ``Bf``) and its
    transpose as compiled loops over the struts, from each strut's two nodes and direction
    and its six columns (56 bytes a strut) instead of the CSR's six indices and values
    (72 bytes): on the 8 000 spheres' 36 631 struts ``B u`` 1.32×, ``Bf v`` 1.38× and
    ``Bfᵀ p`` 1.19× faster than scipy's CSR product (measured:
    ``benchmarks/strut_products.py``), about 1 % of the whole run.

    The same bits as scipy's product: each row's terms are the CSR's values (``±n``, built
    exactly so) times the same entries, summed from 0.0 in the CSR's order; the transpose
    adds each column's terms strut by strut, the order of the sorted rows of ``Aᵀ``. Use
    :meth:`build`, which returns None unless ``A`` and ``Aᵀ`` are exactly that matrix in
    that order (checked entry by entry), so that the driver falls back to scipy.
    """

    def __init__(self, cols: NDArray[np.int32], n: FloatArray, sign: FloatArray, n_cols: int):
        mod = _module()
        if mod is None:
            raise ImportError("the compiled kernels need numba (pip install 'partfrac[fast]')")
        self._k = mod
        self.cols, self.n, self.sign = cols, n, sign
        self.shape = (int(n.shape[0]), int(n_cols))

    @classmethod
    def build(
        cls,
        A: sp.csr_matrix,
        AT: sp.csr_matrix,
        pairs: NDArray[np.int64],
        direction: FloatArray,
        columns: NDArray[np.int64],
    ) -> StrutProducts | None:
        """The products of ``A`` (m × n) and ``AT`` (its transpose), whose row e is ``−nᵀ``
        at node ``pairs[e, 0]`` and ``+nᵀ`` at node ``pairs[e, 1]`` (``n = direction[e]``,
        DOF ``3·node + axis``) on the DOFs that ``columns`` maps to columns of ``A`` (per
        DOF, its column or −1); None in 2D (the 2D runs keep scipy's products: below
        ``Tuning.fused_min_struts`` struts they are a small part of a run), where ``A`` or ``AT``
        is not exactly that, in that order, or where numba is absent."""
        if _module() is None or not (
            sp.isspmatrix_csr(A) and sp.isspmatrix_csr(AT) and A.has_canonical_format
        ):
            return None
        m, d = direction.shape
        if d != 3 or A.shape[0] != m or AT.shape != (A.shape[1], m) or not AT.has_canonical_format:
            return None
        lo = np.minimum(pairs[:, 0], pairs[:, 1])
        hi = np.maximum(pairs[:, 0], pairs[:, 1])
        sign = np.where(pairs[:, 0] <= pairs[:, 1], -1.0, 1.0)  # of the lower node's block
        dofs = np.concatenate([d * lo[:, None] + np.arange(d), d * hi[:, None] + np.arange(d)], 1)
        cols = columns[dofs]
        n = np.ascontiguousarray(direction, dtype=np.float64)
        vals = np.concatenate([sign[:, None] * n, -sign[:, None] * n], axis=1)
        keep = cols >= 0
        # the CSR these tables stand for, entry by entry and in order
        same = (
            np.array_equal(np.diff(A.indptr), keep.sum(axis=1))
            and np.array_equal(A.indices, cols[keep])
            and np.array_equal(A.data, vals[keep])
            and (AT != A.T).nnz == 0
        )
        if not same:
            return None
        return cls(np.ascontiguousarray(cols, dtype=np.int32), n, sign, int(A.shape[1]))

    def dot(self, x: FloatArray) -> FloatArray:
        """``A x`` (x one value per column of ``A``)."""
        y = np.empty(self.shape[0])
        self._k.strut_dot(self.cols, self.n, self.sign, np.ascontiguousarray(x, np.float64), y)
        return y

    def tdot(self, p: FloatArray) -> FloatArray:
        """``Aᵀ p`` (p one value per strut)."""
        f = np.empty(self.shape[1])
        self._k.strut_tdot(self.cols, self.n, self.sign, np.ascontiguousarray(p, np.float64), f)
        return f


def packed_drop() -> Callable[[FloatArray, int, int], FloatArray] | None:
    """The compiled form of :func:`partfrac.solvers.complementarity.packed_drop` (the same
    bits, 5–11× faster at 500–2 000 rows: ``benchmarks/face_drop.py``), or None where
    numba is absent."""
    mod = _module()
    if mod is None:
        return None
    kernel = mod.packed_drop

    def drop(ap: FloatArray, n: int, k: int) -> FloatArray:
        if not 0 <= k < n:
            raise ValueError(f"k: expected an index in [0, {n}), got {k}")
        out = np.empty((n - 1) * n // 2)
        kernel(np.ascontiguousarray(ap, dtype=np.float64), int(n), int(k), out)
        return out

    return drop

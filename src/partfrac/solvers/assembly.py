"""Stiffness assembly with a fixed sparsity pattern: ``K.data = M @ k`` for new strut stiffnesses.

``K = Bᵀ diag(k) B`` has the same pattern for every vector of strut stiffnesses ``k`` (an open
strut keeps its slots, with a zero or residual value). The pattern and a sparse map ``M``
from strut stiffnesses to the entries of ``K.data`` are built once, vectorised (one COO pass);
after that an assembly is one sparse matrix–vector product, and a factorization can reuse the
symbolic analysis of that pattern.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


class Assembler:
    """Assemble ``Bᵀ diag(k) B`` (CSC, sorted indices) for a fixed ``B`` (m × n, CSR)."""

    def __init__(self, B: sp.csr_matrix) -> None:
        B = sp.csr_matrix(B)
        B.sort_indices()
        m, n = B.shape
        counts = np.diff(B.indptr)
        strut = np.repeat(np.arange(m), counts)
        # all pairs (a, b) of non-zeros within each row: rows have at most 2·dim entries
        start = B.indptr[:-1]
        max_c = int(counts.max()) if m else 0
        rr, cc, vv, ee = [], [], [], []
        for a in range(max_c):  # tiny fixed axis: the entries of one strut row
            for b in range(max_c):
                ok = (counts > a) & (counts > b)
                ia = start[ok] + a
                ib = start[ok] + b
                rr.append(B.indices[ia])
                cc.append(B.indices[ib])
                vv.append(B.data[ia] * B.data[ib])
                ee.append(np.flatnonzero(ok))
        rows = np.concatenate(rr) if rr else np.zeros(0, dtype=np.int64)
        cols = np.concatenate(cc) if cc else np.zeros(0, dtype=np.int64)
        vals = np.concatenate(vv) if vv else np.zeros(0)
        struts = np.concatenate(ee) if ee else np.zeros(0, dtype=np.int64)
        del strut
        pattern = sp.csc_matrix((np.ones(rows.size), (rows, cols)), shape=(n, n))
        pattern.sum_duplicates()
        pattern.sort_indices()
        # position of each (row, col) in the CSC data array
        col_of = np.repeat(np.arange(n), np.diff(pattern.indptr))
        keys = col_of.astype(np.int64) * n + pattern.indices
        pos = np.searchsorted(keys, cols.astype(np.int64) * n + rows)
        self.pattern = pattern
        self.map = sp.csr_matrix((vals, (pos, struts)), shape=(pattern.nnz, m))
        self.n = n
        diag_keys = np.arange(n, dtype=np.int64) * n + np.arange(n)
        dpos = np.searchsorted(keys, diag_keys)
        self.has_diagonal = bool(
            np.all(dpos < keys.size) and np.all(keys[np.minimum(dpos, keys.size - 1)] == diag_keys)
        )
        self.diag_pos = dpos

    def assemble(self, k: FloatArray, diagonal: FloatArray | None = None) -> sp.csc_matrix:
        """``Bᵀ diag(k) B (+ diag(diagonal))`` with the fixed pattern."""
        K = self.pattern.copy()
        K.data = self.map @ k
        if diagonal is not None:
            if not self.has_diagonal:  # a DOF without struts: fall back to a sparse sum
                return (K + sp.diags(diagonal, format="csc")).tocsc()
            K.data[self.diag_pos] += diagonal
        return K


class StrutRows:
    """Products with a few rows of ``B`` (m × n, CSR: at most 2·dim entries per strut row),
    ``B[rows] @ Y``, as gathers of ``Y``'s rows: no sparse slicing per call (scipy's row
    indexing costs ≈ 0.1 ms a call whatever the rows, more than the product on a few
    hundred rows). The rows' entries are summed in the order CSR keeps them."""

    def __init__(self, B: sp.csr_matrix) -> None:
        B = sp.csr_matrix(B)
        B.sort_indices()
        m = B.shape[0]
        counts = np.diff(B.indptr)
        width = int(counts.max()) if m else 0
        self.index = np.zeros((m, width), dtype=np.int64)
        self.value = np.zeros((m, width))
        for a in range(width):  # tiny fixed axis: the entries of one strut row
            ok = counts > a
            self.index[ok, a] = B.indices[B.indptr[:-1][ok] + a]
            self.value[ok, a] = B.data[B.indptr[:-1][ok] + a]

    def dot(self, rows: NDArray[np.int64], Y: FloatArray) -> FloatArray:
        """``B[rows] @ Y`` for ``Y`` of shape (n,) or (n, k)."""
        idx, val = self.index[rows], self.value[rows]
        if Y.ndim == 1:
            return np.asarray((val * Y[idx]).sum(axis=1))
        return np.asarray(np.einsum("ra,rak->rk", val, Y[idx]))

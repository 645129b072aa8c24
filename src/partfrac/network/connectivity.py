"""Detection of under-connected particles: nodes that would make the stiffness singular.

SPEC §2: remove particles with fewer struts than free degrees of freedom, nodes whose own
struts are (nearly) collinear (2D) or coplanar (3D), then any node left outside the largest
connected cluster, and finally any node in a remaining zero-energy mode under the actual
supports (located by its null vector, see zero_energy_nodes). Removed particles stay in the
geometry; they leave the mechanical system.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from partfrac.network.struts import Network

BoolArray = NDArray[np.bool_]


def node_blocks(
    network: Network, weights: NDArray[np.float64] | None = None
) -> NDArray[np.float64]:
    """``(n, dim, dim)`` per-node blocks ``Σ_e w_e n_e n_eᵀ`` over the struts at each node."""
    d = network.dim
    w = np.ones(network.n_struts) if weights is None else weights
    nn = network.direction[:, :, None] * network.direction[:, None, :] * w[:, None, None]
    blocks = np.zeros((network.n_nodes, d, d))
    for end in range(2):  # the two ends of each strut: a fixed, tiny axis
        np.add.at(blocks, network.pairs[:, end], nn)
    return blocks


def weak_nodes(network: Network, held: BoolArray, ratio: float = 1e-3) -> BoolArray:
    """Nodes that cannot be held by their own struts in their free directions.

    A node is weak if it has fewer struts than free DOFs, or if its block restricted to its
    free DOFs has ``λ_min / λ_max < ratio`` (collinear or coplanar struts).
    ``held`` is ``(n, dim)``: true where a DOF is prescribed.
    """
    d = network.dim
    blocks = node_blocks(network)
    free = ~held
    n_free = free.sum(axis=1)
    # Held DOFs: rows and columns cleared and a sentinel eigenvalue of −1 on the diagonal, so
    # the eigenvalues ≥ 0 are exactly those of the block restricted to the free DOFs.
    mask = free[:, :, None] & free[:, None, :]
    eye = np.eye(d, dtype=bool)[None, :, :]
    mod = np.where(mask, blocks, np.where(eye & ~free[:, :, None], -1.0, 0.0))
    eig = np.linalg.eigvalsh(mod)
    is_free = eig > -0.5
    lam_min = np.min(np.where(is_free, eig, np.inf), axis=1)
    lam_max = np.max(np.where(is_free, eig, -np.inf), axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        cond = np.where(n_free > 0, lam_min / np.where(lam_max > 0, lam_max, 1.0), 1.0)
    return (network.degree < n_free) | ((n_free > 0) & (cond < ratio)) | (network.degree == 0)


def largest_cluster(network: Network) -> BoolArray:
    """Nodes of the largest connected cluster of struts."""
    from scipy.sparse.csgraph import connected_components

    n = network.n_nodes
    if network.n_struts == 0:
        keep = np.zeros(n, dtype=bool)
        if n:
            keep[0] = True
        return keep
    adj = sp.coo_matrix(
        (np.ones(network.n_struts), (network.pairs[:, 0], network.pairs[:, 1])), shape=(n, n)
    )
    _, labels = connected_components(adj, directed=False)
    counts = np.bincount(labels)
    return labels == int(np.argmax(counts))


def prune(network: Network, held: BoolArray, ratio: float = 1e-3) -> BoolArray:
    """Keep-mask of the nodes left after repeatedly removing weak nodes, then the largest cluster.

    ``held`` is ``(n, dim)`` for the nodes of ``network``.
    """
    keep_total = np.ones(network.n_nodes, dtype=bool)
    net, h = network, held
    index = np.arange(network.n_nodes)
    for _ in range(network.n_nodes + 1):
        weak = weak_nodes(net, h, ratio)
        cluster = largest_cluster(net)
        drop = weak | ~cluster
        if not drop.any():
            break
        keep_total[index[drop]] = False
        index = index[~drop]
        net = net.subset_nodes(~drop)
        h = h[~drop]
    return keep_total


#: Relative diagonal shift of the factorization that locates zero-energy modes (see
#: :func:`zero_energy_nodes`): keeps a Cholesky factor of a singular stiffness alive, far
#: below every genuine pivot of the paper's networks (≥ 1e-8 of the largest).
MODE_SHIFT = 1e-12
#: Pivots below this fraction of the largest are examined as possible zero-energy modes.
MODE_CANDIDATE_RTOL = 1e-6
#: Candidate modes examined per multi-column triangular solve (bounds the dense block).
_MODE_BATCH = 64


def _factor_cholmod(
    Kff: sp.csc_matrix, shift: float
) -> tuple[NDArray[np.float64], Callable[[NDArray[np.float64]], NDArray[np.float64]]]:
    """Pivots ``d`` of ``Kff + shift I = Pᵀ L D Lᵀ P`` (CHOLMOD) and ``E ↦ Pᵀ L⁻ᵀ E``."""
    from sksparse.cholmod import CholmodError, cholesky

    for factor_shift in (shift, 1e2 * shift, 1e4 * shift):
        try:
            f = cholesky(Kff, beta=factor_shift)
        except CholmodError:  # round-off below −shift on a mode: a larger shift
            continue
        d = np.asarray(f.D(), dtype=np.float64)

        def back(E: NDArray[np.float64], f: Any = f) -> NDArray[np.float64]:
            return np.asarray(f.apply_Pt(f.solve_Lt(E, use_LDLt_decomposition=True)))

        return d, back
    raise CholmodError("not positive definite even with a shift of 1e-8 of the diagonal")


def _factor_superlu(
    Kff: sp.csc_matrix, shift: float
) -> tuple[NDArray[np.float64], Callable[[NDArray[np.float64]], NDArray[np.float64]]]:
    """Pivots ``d`` of ``Kff + shift I`` by SuperLU in symmetric mode without pivoting
    (``A[:, p][p, :] = L U``, ``U = D Lᵀ``) and ``E ↦ P L⁻ᵀ E`` (no division: L is unit
    lower triangular)."""
    from scipy.sparse.linalg import splu, spsolve_triangular

    shifted = (Kff + sp.identity(Kff.shape[0], format="csc") * shift).tocsc()
    lu = splu(
        shifted,
        permc_spec="MMD_AT_PLUS_A",
        diag_pivot_thresh=0.0,
        options={"SymmetricMode": True},
    )
    d = np.asarray(lu.U.diagonal(), dtype=np.float64)
    Lt = lu.L.T.tocsr()
    perm = np.asarray(lu.perm_c)

    def back(E: NDArray[np.float64]) -> NDArray[np.float64]:
        # row j of the factor is DOF inv[j] (inv = perm⁻¹), so DOF i is row perm[i]
        return np.asarray(spsolve_triangular(Lt, E, lower=False, unit_diagonal=True))[perm]

    return d, back


_FACTORS = {"cholmod": _factor_cholmod, "superlu": _factor_superlu}


def zero_energy_nodes(
    network: Network,
    held: BoolArray,
    weights: NDArray[np.float64],
    rtol: float = 1e-10,
    *,
    factorization: str = "auto",
) -> BoolArray:
    """One node per zero-energy mode of the free stiffness: the node that moves most in it.

    The free stiffness ``K_ff`` (``K = Bᵀ diag(weights) B`` without the ``held`` DOFs) is
    factored once, shifted by :data:`MODE_SHIFT` times its largest diagonal entry so that a
    Cholesky factor exists even when it is singular: ``K_ff + σI = Pᵀ L D Lᵀ P``. For each
    pivot ``d_k`` below :data:`MODE_CANDIDATE_RTOL` of the largest, ``w = Pᵀ L⁻ᵀ e_k`` is a
    candidate mode: ``wᵀ (K_ff + σI) w = d_k``, so a small pivot means a vector of small
    energy (a mode spread over many DOFs has a pivot up to ``σ |w|²/w_k²``, far above σ, which
    is why candidates are taken well above the shift). A candidate is a zero-energy mode if
    its energy in the *unshifted* stiffness, computed from the strut elongations
    ``Σ_e S_e (B w)_e² / |w|²`` (non-negative, no cancellation), is below ``rtol`` times the
    largest diagonal entry of ``K_ff``. For each such mode the node with the largest
    displacement ``|w_node|`` is marked: it is the particle the mode hangs on, whereas the
    pivot itself often lands on a well-connected neighbour whose elimination completes the
    mode. Removing the marked nodes and pruning again (:func:`prune`) is repeated by the
    caller until no mode is left.

    Parameters
    ----------
    network
        The network; DOF ``dim·node + axis``.
    held
        ``(n, dim)``, true where a DOF is prescribed.
    weights
        Strut stiffnesses, N/mm.
    rtol
        Energy threshold relative to the largest diagonal stiffness (dimensionless).
    factorization
        ``auto`` (CHOLMOD when scikit-sparse is installed, else SuperLU), ``cholmod`` or
        ``superlu``.

    Returns
    -------
    BoolArray
        ``(n,)``, true for the nodes to remove (none if the stiffness is positive definite).
    """
    if factorization == "auto":
        from importlib.util import find_spec

        factorization = "cholmod" if find_spec("sksparse") is not None else "superlu"
    if factorization not in _FACTORS:
        raise ValueError(
            f"factorization: expected one of 'auto', {', '.join(map(repr, _FACTORS))}, "
            f"got {factorization!r}"
        )
    out = np.zeros(network.n_nodes, dtype=bool)
    free = np.flatnonzero(~np.asarray(held, dtype=bool).ravel())
    if free.size == 0 or network.n_struts == 0:
        return out
    w = np.asarray(weights, dtype=np.float64)
    Bf = network.B.tocsc()[:, free].tocsr()
    Kff = (Bf.T @ sp.diags(w) @ Bf).tocsc()
    scale = float(Kff.diagonal().max())
    if not scale > 0:
        out[free // network.dim] = True
        return out
    pivots, back = _FACTORS[factorization](Kff, MODE_SHIFT * scale)
    cand = np.flatnonzero(pivots < MODE_CANDIDATE_RTOL * float(np.abs(pivots).max()))
    d = network.dim
    for start in range(0, cand.size, _MODE_BATCH):  # batches of columns, not of struts
        cols = cand[start : start + _MODE_BATCH]
        E = np.zeros((free.size, cols.size))
        E[cols, np.arange(cols.size)] = 1.0
        W = back(E)
        norm2 = np.einsum("ij,ij->j", W, W)
        elong = Bf @ W
        energy = np.einsum("e,ej,ej->j", w, elong, elong) / norm2
        modes = np.flatnonzero(energy < rtol * scale)
        if modes.size == 0:
            continue
        full = np.zeros((network.n_nodes * d, modes.size))
        full[free] = W[:, modes]
        motion = (full.reshape(network.n_nodes, d, modes.size) ** 2).sum(axis=1)
        out[np.argmax(motion, axis=0)] = True
    return out

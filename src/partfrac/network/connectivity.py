"""Detection of under-connected particles: nodes that would make the stiffness singular.

SPEC §2: remove particles with fewer struts than free degrees of freedom, nodes whose own
struts are (nearly) collinear (2D) or coplanar (3D), then any node left outside the largest
connected cluster, and finally any node in a remaining zero-energy mode under the actual
supports (found from the pivots of a factorization). Removed particles stay in the geometry;
they leave the mechanical system.
"""

from __future__ import annotations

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


def mechanism_nodes(
    network: Network, held: BoolArray, weights: NDArray[np.float64], rtol: float = 1e-10
) -> BoolArray:
    """Nodes whose DOFs give (near-)zero pivots in a factorization of the free stiffness.

    ``weights`` are strut stiffnesses (N/mm); ``held`` marks prescribed DOFs ``(n, dim)``.
    A pivot below ``rtol`` times the largest is a zero-energy mode.
    """
    from scipy.sparse.linalg import splu

    B = network.B
    K = (B.T @ sp.diags(weights) @ B).tocsc()
    free = np.flatnonzero(~held.ravel())
    out = np.zeros(network.n_nodes, dtype=bool)
    if free.size == 0:
        return out
    Kff = K[free][:, free].tocsc()
    scale = float(np.abs(Kff.diagonal()).max()) if Kff.nnz else 1.0
    opts = {"SymmetricMode": True}
    try:  # unshifted: a shift would hide a zero-energy mode spread over many DOFs
        lu = splu(Kff, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options=opts)
    except RuntimeError:  # an exactly zero pivot: a tiny shift keeps the factorization alive
        shifted = (Kff + sp.identity(free.size, format="csc") * (scale * rtol * 1e-3)).tocsc()
        lu = splu(shifted, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options=opts)
    piv = lu.U.diagonal()
    bad_pos = np.flatnonzero(np.abs(piv) < rtol * np.abs(piv).max())
    if bad_pos.size:
        # SuperLU factors A[:, inv] with inv the inverse of perm_c: pivot k is column inv[k]
        inv = np.argsort(lu.perm_c)
        dofs = free[inv[bad_pos]]
        out[dofs // network.dim] = True
    return out

"""Strain along gauge segments against the load (SPEC §6, the paper's Fig. 7).

A gauge between two points a and b (mm) reads the relative displacement of the two
particle centres nearest to them (nodes of the mechanical system, i.e. after removal of
under-connected particles), projected on the line joining those two centres:

    ε = (u_B − u_A) · t / |X_B − X_A|,   t = (X_B − X_A) / |X_B − X_A|,

with X_A, X_B the centres of the nodes nearest a and b. Using the node positions (not a and
b themselves) for t and the gauge length makes the reading exact for any affine field.
Readings are taken at every field snapshot of the run (evenly thinned steps, the peak and
the last step).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    from partfrac.results.result import Result

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

__all__ = ["GaugeReadings", "gauge_strain"]


@dataclass(frozen=True)
class GaugeReadings:
    """Readings of ``g`` gauges at ``s`` snapshot steps.

    Attributes
    ----------
    step
        ``(s,)`` step of each snapshot.
    u, P
        ``(s,)`` load-point displacement (mm) and load (N) at those steps.
    strain
        ``(s, g)`` mean strain along each gauge (dimensionless, extension positive).
    node_a, node_b
        ``(g,)`` node indices of the gauge ends.
    x_a, x_b
        ``(g, 2)`` their centres, mm.
    length
        ``(g,)`` gauge lengths |X_B − X_A|, mm.
    """

    step: IntArray
    u: FloatArray
    P: FloatArray
    strain: FloatArray
    node_a: IntArray
    node_b: IntArray
    x_a: FloatArray
    x_b: FloatArray
    length: FloatArray

    @property
    def n_gauges(self) -> int:
        return int(self.node_a.size)


def _points(name: str, value: ArrayLike, dim: int) -> FloatArray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise ValueError(
            f"{name}: expected a point ({dim},) or points (g, {dim}) in mm, got shape "
            f"{np.shape(value)}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: expected finite coordinates in mm, got {arr.tolist()}")
    return arr


def gauge_strain(result: Result, a: ArrayLike, b: ArrayLike) -> GaugeReadings:
    """Strain along gauges from ``a`` to ``b`` at every snapshot of ``result``.

    Parameters
    ----------
    result
        A finished run with field snapshots.
    a, b
        Gauge end points, mm: one point ``(dim,)`` each, or ``(g, dim)`` for ``g`` gauges.
        Each end is replaced by the nearest node (particle centre) of the network.

    Raises
    ------
    ValueError
        If the shapes do not match, or both ends of a gauge fall on the same node.
    """
    from scipy.spatial import cKDTree

    net = result.problem.network
    pa = _points("a", a, net.dim)
    pb = _points("b", b, net.dim)
    if pa.shape != pb.shape:
        raise ValueError(f"b: expected {pa.shape[0]} end points (one per a), got {pb.shape[0]}")
    tree = cKDTree(net.particles.centres)
    _, na = tree.query(pa)
    _, nb = tree.query(pb)
    na = np.asarray(na, dtype=np.int64)
    nb = np.asarray(nb, dtype=np.int64)
    same = np.flatnonzero(na == nb)
    if same.size:
        raise ValueError(
            f"a/b: gauges {same.tolist()} have both ends nearest the same node; "
            "expected end points near different particles"
        )
    xa = net.particles.centres[na]
    xb = net.particles.centres[nb]
    vec = xb - xa
    length = np.linalg.norm(vec, axis=1)
    t = vec / length[:, None]
    snaps = result.history.snapshots
    U = np.stack([s.u for s in snaps]) if snaps else np.zeros((0, net.n_nodes, net.dim))
    steps = np.array([s.step for s in snaps], dtype=np.int64)
    du = U[:, nb, :] - U[:, na, :]  # (s, g, dim)
    strain = np.einsum("sgk,gk->sg", du, t) / length[None, :]
    return GaugeReadings(
        step=steps,
        u=result.u[steps],
        P=result.P[steps],
        strain=strain,
        node_a=na,
        node_b=nb,
        x_a=xa,
        x_b=xb,
        length=length,
    )

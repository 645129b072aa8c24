"""Strut forces across a section x = x₀: their profile over y, resultant and eccentricity.

SPEC §6, the paper's Figs. 8–10. The section x = x₀ splits the nodes into those with
centre x < x₀ and those with x ≥ x₀; a strut crosses it when its ends lie on different sides.
For each crossing strut it gives

* ``y``: where the strut's centre line crosses x = x₀, mm;
* ``force_x = P |n_x|``: the longitudinal component of the strut force P (tension positive)
  acting across the section, N.

The resultant ``R = Σ force_x`` (N) is, by equilibrium of the part x ≥ x₀, the load P of a
direct-tension run when x₀ lies between the grip bands (no supported node on the wrong
side). The eccentricity is ``e = Σ force_x (y − d/2) / R`` (mm; NaN where R = 0), the offset
of the resultant from the centre line, positive towards y = d.

Forces come from the field snapshots of the run. (While the solver releases a brittle
strut's force the released part is an external pair not stored in the snapshot; sections
are exact at all other steps.)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from partfrac.analysis.states import snapshot_at

if TYPE_CHECKING:
    from partfrac.network.struts import Network
    from partfrac.results.result import Result

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

__all__ = [
    "EccentricityHistory",
    "SectionForces",
    "crossing_struts",
    "eccentricity_history",
    "section_forces",
]


@dataclass(frozen=True)
class SectionForces:
    """Forces across the section x = x₀ at one step.

    Attributes
    ----------
    x0
        Section position, mm.
    step
        Step of the snapshot used.
    P, u
        Load (N) and load-point displacement (mm) at that step.
    struts
        ``(k,)`` indices of the crossing struts.
    y
        ``(k,)`` crossing points, mm.
    force_x
        ``(k,)`` longitudinal force components, N.
    state
        ``(k,)`` their :class:`~partfrac.results.history.StrutState` codes.
    R
        Resultant Σ force_x, N.
    e
        Eccentricity Σ force_x (y − d/2) / R, mm (NaN if R = 0).
    depth
        Specimen depth d, mm.
    """

    x0: float
    step: int
    P: float
    u: float
    struts: IntArray
    y: FloatArray
    force_x: FloatArray
    state: NDArray[np.int8]
    R: float
    e: float
    depth: float


@dataclass(frozen=True)
class EccentricityHistory:
    """Resultant and eccentricity of a section at every snapshot.

    Attributes
    ----------
    x0
        Section position, mm.
    step
        ``(s,)`` snapshot steps.
    u, P
        ``(s,)`` load-point displacement (mm) and load (N).
    R
        ``(s,)`` section resultant, N.
    e
        ``(s,)`` eccentricity, mm (NaN where R = 0).
    peak_index
        Index (into these arrays) of the snapshot at the peak load.
    """

    x0: float
    step: IntArray
    u: FloatArray
    P: FloatArray
    R: FloatArray
    e: FloatArray
    peak_index: int


def crossing_struts(network: Network, x0: float) -> tuple[IntArray, FloatArray, FloatArray]:
    """Struts crossing x = x₀: ``(indices, crossing y in mm, |n_x|)``.

    Parameters
    ----------
    network
        The strut network.
    x0
        Section position, mm, strictly inside the specimen (0 < x₀ < L).
    """
    L = network.particles.box.length
    if not (isinstance(x0, int | float | np.floating) and 0.0 < x0 < L):
        raise ValueError(f"x0: expected a section position in (0, L = {L:g}) mm, got {x0!r}")
    c = network.particles.centres
    left = c[:, 0] < x0
    pi, pj = network.pairs[:, 0], network.pairs[:, 1]
    idx = np.flatnonzero(left[pi] != left[pj])
    xi, xj = c[pi[idx]], c[pj[idx]]
    t = (x0 - xi[:, 0]) / (xj[:, 0] - xi[:, 0])
    y = xi[:, 1] + t * (xj[:, 1] - xi[:, 1])
    nx = np.abs(network.direction[idx, 0])
    return idx.astype(np.int64), y, nx


def _resultant(force_x: FloatArray, y: FloatArray, depth: float) -> tuple[float, float]:
    R = float(force_x.sum())
    if R == 0.0:
        return R, float("nan")
    return R, float((force_x * (y - 0.5 * depth)).sum() / R)


def section_forces(result: Result, x0: float, step: int = -1) -> SectionForces:
    """Forces of the struts crossing x = x₀ at snapshot ``step`` (negative: from the end).

    Parameters
    ----------
    result
        A finished 2D run.
    x0
        Section position along the length, mm (0 < x₀ < L).
    step
        A step at which a field snapshot was kept (the peak and the last step always are).
    """
    net = result.problem.network
    snap = snapshot_at(result.history, step)
    idx, y, nx = crossing_struts(net, x0)
    fx = snap.force[idx] * nx
    d = net.particles.box.depth
    R, e = _resultant(fx, y, d)
    return SectionForces(
        x0=float(x0),
        step=int(snap.step),
        P=float(result.P[snap.step]),
        u=float(result.u[snap.step]),
        struts=idx,
        y=y,
        force_x=fx,
        state=snap.state[idx],
        R=R,
        e=e,
        depth=d,
    )


def eccentricity_history(result: Result, x0: float) -> EccentricityHistory:
    """Resultant R (N) and eccentricity e (mm) of the section x = x₀ at every snapshot."""
    net = result.problem.network
    idx, y, nx = crossing_struts(net, x0)
    snaps = result.history.snapshots
    steps = np.array([s.step for s in snaps], dtype=np.int64)
    F = np.stack([s.force[idx] for s in snaps]) * nx[None, :] if snaps else np.zeros((0, idx.size))
    R = F.sum(axis=1)
    d = net.particles.box.depth
    moment = F @ (y - 0.5 * d)
    with np.errstate(invalid="ignore", divide="ignore"):
        e = np.where(R != 0.0, moment / np.where(R != 0.0, R, 1.0), np.nan)
    P = result.P[steps]
    return EccentricityHistory(
        x0=float(x0),
        step=steps,
        u=result.u[steps],
        P=P,
        R=R,
        e=e,
        peak_index=int(np.argmax(P)) if P.size else 0,
    )

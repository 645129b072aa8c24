"""The wall effect: force transmitted and particle content against distance from the surface.

SPEC §6 and the paper's "Boundary Layer": the layer along the lateral surfaces y = 0 and
y = d of a cast specimen holds fewer of the stiff particles (random addition cannot place a
centre closer than r to a wall) and, on average, transmits smaller longitudinal forces.

:func:`wall_effect` bins the distance from the nearest lateral surface, min(y, d − y), into
``n_bins`` equal bins over [0, d/2] and gives per bin

* ``area_fraction``: the particle area inside the two strips of the bin (y in [a, b] and in
  [d − b, d − a]) over the strips' area 2 (b − a) L. Exact: the area of a circle of radius r
  centred at height y_c below a line at height t is
  ``r² (s √(1 − s²) + arcsin s + π/2)`` with ``s = clip((t − y_c)/r, −1, 1)``;
* ``mean_force``: the mean |longitudinal force component| |P n_x| (N) of the struts whose
  matrix-layer midpoints fall in the bin, at one snapshot step (default: the peak);
* ``force_per_depth``: the longitudinal force crossing ``n_sections`` evenly spaced
  sections x = x₀, summed by the bin of the crossing point and divided by the bins' depth
  2 (b − a), averaged over the sections (N/mm): the stress profile times the thickness.

Only struts with midpoints (and sections) between the grip bands are counted by default,
so that the grips' artificial load transfer does not enter.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from partfrac.analysis.sections import crossing_struts
from partfrac.analysis.states import snapshot_at

if TYPE_CHECKING:
    from partfrac.geometry.particles import Particles
    from partfrac.results.result import Result

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

__all__ = ["WallEffect", "circle_strip_area", "wall_effect"]


@dataclass(frozen=True)
class WallEffect:
    """Force and particle content per distance bin from the lateral surfaces.

    Attributes
    ----------
    edges
        ``(n_bins + 1,)`` bin edges, distance from the nearest lateral surface, mm.
    area_fraction
        ``(n_bins,)`` particle area fraction of each bin (dimensionless).
    n_centres
        ``(n_bins,)`` particle centres in each bin.
    mean_force
        ``(n_bins,)`` mean |P n_x| of the struts with midpoints in the bin, N (NaN if none).
    n_struts
        ``(n_bins,)`` those struts.
    force_per_depth
        ``(n_bins,)`` longitudinal force through sections per unit depth, N/mm.
    step, P
        Snapshot step used and its load, N.
    x_range
        ``(x_lo, x_hi)`` of the struts and sections counted, mm.
    boundary_area_fraction, interior_area_fraction
        Particle area fraction of the first bin and of all the others together.
    boundary_mean_force, interior_mean_force
        Mean |P n_x| over the struts of the first bin and of all the others, N.
    boundary_force_per_depth, interior_force_per_depth
        Section force per unit depth in the first bin and in all the others, N/mm.
    statement
        The comparison in words.
    """

    edges: FloatArray
    area_fraction: FloatArray
    n_centres: IntArray
    mean_force: FloatArray
    n_struts: IntArray
    force_per_depth: FloatArray
    step: int
    P: float
    x_range: tuple[float, float]
    boundary_area_fraction: float
    interior_area_fraction: float
    boundary_mean_force: float
    interior_mean_force: float
    boundary_force_per_depth: float
    interior_force_per_depth: float
    statement: str

    @property
    def centres(self) -> FloatArray:
        """Bin centres, mm."""
        return 0.5 * (self.edges[1:] + self.edges[:-1])


def circle_strip_area(yc: FloatArray, r: FloatArray, y1: FloatArray, y2: FloatArray) -> FloatArray:
    """Area (mm²) of circles (centre height ``yc``, radius ``r``) between heights y1 ≤ y2.

    Broadcasts: ``yc, r`` of shape ``(n, 1)`` against strip bounds ``(k,)`` give ``(n, k)``.
    """

    def below(t: FloatArray) -> FloatArray:
        s = np.clip((t - yc) / r, -1.0, 1.0)
        return r**2 * (s * np.sqrt(1.0 - s**2) + np.arcsin(s) + 0.5 * np.pi)

    return below(y2) - below(y1)


def _relative(a: float, b: float) -> str:
    if not (np.isfinite(a) and np.isfinite(b)) or b == 0:
        return "n/a"
    pct = 100.0 * (a - b) / abs(b)
    return f"{abs(pct):.0f} % {'less' if pct < 0 else 'more'}"


def wall_effect(
    result: Result,
    *,
    n_bins: int = 6,
    step: int | None = None,
    particles: Particles | None = None,
    x_range: tuple[float, float] | None = None,
    n_sections: int = 9,
) -> WallEffect:
    """Particle content and longitudinal force against distance from the lateral surfaces.

    Parameters
    ----------
    result
        A direct-tension run (x along L, y across d).
    n_bins
        Number of equal distance bins over [0, d/2] (at least 2).
    step
        Snapshot step of the forces (default: the peak step).
    particles
        The full generated configuration (mm) for the particle content; default the particles
        of the mechanical system (without the under-connected ones removed from it).
    x_range
        ``(x_lo, x_hi)`` in mm of the strut midpoints and sections counted; default between
        the grip bands ``(w, L − w)`` (w from the problem's description, 0 if absent).
    n_sections
        Sections evenly spaced strictly inside ``x_range`` for ``force_per_depth``.
    """
    if not (isinstance(n_bins, int | np.integer) and n_bins >= 2):
        raise ValueError(f"n_bins: expected an integer ≥ 2, got {n_bins!r}")
    if not (isinstance(n_sections, int | np.integer) and n_sections >= 1):
        raise ValueError(f"n_sections: expected an integer ≥ 1, got {n_sections!r}")
    net = result.problem.network
    box = net.particles.box
    L, d = box.length, box.depth
    if x_range is None:
        w = float(result.problem.description.get("grip_width", 0.0))  # type: ignore[arg-type]
        x_range = (w, L - w)
    x_lo, x_hi = (float(v) for v in x_range)
    if not (0.0 <= x_lo < x_hi <= L):
        raise ValueError(f"x_range: expected 0 ≤ x_lo < x_hi ≤ L = {L:g} mm, got {x_range!r}")
    step_used = result.peak_index if step is None else step
    snap = snapshot_at(result.history, step_used)
    edges = np.linspace(0.0, 0.5 * d, int(n_bins) + 1)
    width = 2.0 * np.diff(edges)  # depth of the two strips of each bin, mm

    # particle content (exact circle–strip areas)
    parts = net.particles if particles is None else particles
    yc = parts.centres[:, 1][:, None]
    r = parts.radii[:, None]
    lower = circle_strip_area(yc, r, edges[None, :-1], edges[None, 1:])
    upper = circle_strip_area(yc, r, d - edges[None, 1:], d - edges[None, :-1])
    area = (lower + upper).sum(axis=0)
    area_fraction = area / (width * L)
    dist_c = np.minimum(parts.centres[:, 1], d - parts.centres[:, 1])
    n_centres = np.bincount(
        np.clip(np.searchsorted(edges, dist_c, side="right") - 1, 0, n_bins - 1),
        minlength=n_bins,
    ).astype(np.int64)

    # strut forces by midpoint
    mid = net.midpoints
    fx = np.abs(snap.force * net.direction[:, 0])
    sel = (mid[:, 0] >= x_lo) & (mid[:, 0] <= x_hi)
    dist = np.minimum(mid[:, 1], d - mid[:, 1])
    b = np.clip(np.searchsorted(edges, dist, side="right") - 1, 0, n_bins - 1)
    n_struts = np.bincount(b[sel], minlength=n_bins).astype(np.int64)
    sum_f = np.bincount(b[sel], weights=fx[sel], minlength=n_bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_force = np.where(n_struts > 0, sum_f / np.maximum(n_struts, 1), np.nan)

    # force through sections, per unit depth
    xs = np.linspace(x_lo, x_hi, int(n_sections) + 2)[1:-1]
    per_depth = np.zeros(n_bins)
    for x0 in xs:  # a handful of sections, each vectorised over struts
        idx, y, nx = crossing_struts(net, float(x0))
        ds = np.minimum(y, d - y)
        bs = np.clip(np.searchsorted(edges, ds, side="right") - 1, 0, n_bins - 1)
        per_depth += np.bincount(bs, weights=snap.force[idx] * nx, minlength=n_bins)
    force_per_depth = per_depth / xs.size / width

    bd_af = float(area_fraction[0])
    in_af = float(area[1:].sum() / (width[1:].sum() * L))
    bd_mf = float(mean_force[0])
    in_mf = float(sum_f[1:].sum() / n_struts[1:].sum()) if n_struts[1:].sum() else float("nan")
    bd_fd = float(force_per_depth[0])
    in_fd = float((force_per_depth[1:] * width[1:]).sum() / width[1:].sum())
    less_force = bd_mf < in_mf
    less_depth = bd_fd < in_fd
    fewer = bd_af < in_af
    layer = f"{edges[1]:.3g} mm"
    verdict = {
        (True, True): "the boundary layer carries less force and holds fewer particles than "
        "the interior (the wall effect)",
        (True, False): "the boundary layer carries less force than the interior but does not "
        "hold fewer particles",
        (False, True): "the boundary layer holds fewer particles than the interior but does "
        "not carry less force",
        (False, False): "no wall effect: the boundary layer carries no less force and holds no "
        "fewer particles than the interior",
    }[(bool(less_force and less_depth), bool(fewer))]
    statement = (
        f"At step {snap.step} (P = {float(result.P[snap.step]):.4g} N), within {layer} of the "
        f"lateral surfaces struts carry a mean |F_x| of {bd_mf:.4g} N against {in_mf:.4g} N in "
        f"the interior ({_relative(bd_mf, in_mf)}); the sections transmit {bd_fd:.4g} N/mm "
        f"there against {in_fd:.4g} N/mm ({_relative(bd_fd, in_fd)}); particles cover "
        f"{100 * bd_af:.1f} % of the layer against {100 * in_af:.1f} % of the interior "
        f"({_relative(bd_af, in_af)}). So {verdict}."
    )
    return WallEffect(
        edges=edges,
        area_fraction=area_fraction,
        n_centres=n_centres,
        mean_force=mean_force,
        n_struts=n_struts,
        force_per_depth=force_per_depth,
        step=int(snap.step),
        P=float(result.P[snap.step]),
        x_range=(x_lo, x_hi),
        boundary_area_fraction=bd_af,
        interior_area_fraction=in_af,
        boundary_mean_force=bd_mf,
        interior_mean_force=in_mf,
        boundary_force_per_depth=bd_fd,
        interior_force_per_depth=in_fd,
        statement=statement,
    )

"""Regular triangular lattices: the elastic end regions of hybrid beams and verification cases."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def row_spacing_for(depth: float, spacing: float) -> tuple[float, int]:
    """The lattice spacing closest to ``spacing`` whose rows fill ``depth`` exactly.

    Rows are cell-centred: ``n`` rows at ``y = (k + ½) s``, ``s = (√3/2) h``, so that the
    lattice stands for the strip ``0 ≤ y ≤ n s = depth``. Returns ``(h, n)`` (mm, count).
    """
    if not (np.isfinite(depth) and depth > 0):
        raise ValueError(f"depth: expected a positive depth in mm, got {depth!r}")
    if not (np.isfinite(spacing) and 0 < spacing <= depth):
        raise ValueError(
            f"spacing: expected a spacing in (0, depth = {depth:g}] mm, got {spacing!r}"
        )
    n = max(int(round(depth / (0.5 * np.sqrt(3.0) * spacing))), 1)
    return depth / (n * 0.5 * np.sqrt(3.0)), n


def triangular_points(x_start: float, x_stop: float, depth: float, spacing: float) -> FloatArray:
    """Nodes of a triangular lattice (equilateral triangles of side ``h``) covering
    ``x_start ≤ x ≤ x_stop, 0 ≤ y ≤ depth`` (mm), rows along x, cell-centred in y.

    ``h`` is ``spacing`` adjusted by :func:`row_spacing_for`. Columns start half a spacing
    inside ``x_start`` on even rows (a full one on odd rows) and stop within ``x_stop``.
    Returns ``(n, 2)`` coordinates in mm.
    """
    if not (np.isfinite(x_start) and np.isfinite(x_stop) and x_stop > x_start):
        raise ValueError(
            f"x_stop: expected a position beyond x_start = {x_start!r} mm, got {x_stop!r}"
        )
    h, n_rows = row_spacing_for(depth, spacing)
    s = 0.5 * np.sqrt(3.0) * h
    width = x_stop - x_start
    n_cols = int(np.floor(width / h + 1e-9))
    if n_cols < 1:
        raise ValueError(
            f"x_stop: expected a region at least one spacing ({h:g} mm) wide, got {width:g} mm"
        )
    rows = np.arange(n_rows)
    cols = np.arange(n_cols)
    offset = np.where(rows % 2 == 1, h, 0.5 * h)
    x = x_start + offset[:, None] + h * cols[None, :]
    y = np.broadcast_to(((rows + 0.5) * s)[:, None], x.shape)
    keep = x <= x_stop + 1e-9 * h
    return np.column_stack([x[keep], y[keep]]).astype(np.float64)


def triangular_count(x_start: float, x_stop: float, depth: float, spacing: float) -> int:
    """The number of nodes :func:`triangular_points` places, counted without placing them
    (an upper bound when the odd rows are one column short); 0 for a region narrower than
    one spacing or a spacing outside ``(0, depth]`` (mm)."""
    if not (np.isfinite(depth) and depth > 0 and np.isfinite(spacing) and 0 < spacing <= depth):
        return 0
    h, n_rows = row_spacing_for(depth, spacing)
    width = x_stop - x_start
    if not np.isfinite(width) or width < h:
        return 0
    return int(n_rows) * int(np.floor(width / h + 1e-9))

"""The load–displacement curve of a run (the paper's Fig. 3 and Fig. 6a)."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from partfrac.results.result import Result

__all__ = ["plot_curve"]


def plot_curve(result: Result, path: str | os.PathLike[str]) -> None:
    """Draw the load P (N) against the load-point displacement u (mm) and save it to ``path``.

    Steps flagged ``snapping == 1`` (the path followed through a snapback, where a real
    displacement-controlled machine would drop the load at fixed u) are drawn dashed in
    another colour. The peak load P_u is marked. The title gives the specimen, the nominal
    strength σ_N = P_u / (b d) in MPa and how the run ended.

    Parameters
    ----------
    result
        A finished run.
    path
        Image file to write; the format follows its suffix (``.png``, ``.pdf``, ``.svg``).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure

    u = result.u
    P = result.P
    snapping = result.history.column("snapping") == 1
    name = result.parameters.get("specimen", "specimen")

    fig = Figure(figsize=(6.4, 4.4), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    if u.size:
        # Segment k joins step k-1 to step k and belongs to step k's snapping flag.
        segments = np.stack([np.column_stack([u[:-1], P[:-1]]), np.column_stack([u[1:], P[1:]])], 1)
        snap_seg = snapping[1:]
        n_snap = int(snapping.sum())
        ax.add_collection(
            LineCollection(segments[~snap_seg], colors="tab:blue", linewidths=1.6, label="path")
        )
        ax.add_collection(
            LineCollection(
                segments[snap_seg],
                colors="tab:orange",
                linewidths=1.6,
                linestyles="dashed",
                label=f"snapback, snapping = 1 ({n_snap} steps)",
            )
        )
        ax.plot(u, P, linestyle="none", marker=".", markersize=3, color="tab:blue", label="steps")
        k = result.peak_index
        ax.plot(
            [u[k]],
            [P[k]],
            linestyle="none",
            marker="o",
            markersize=7,
            markerfacecolor="none",
            markeredgecolor="tab:red",
            label=f"peak P_u = {P[k]:.4g} N at u = {u[k]:.4g} mm",
        )
        ax.set_xlim(min(0.0, float(u.min())), 1.05 * float(u.max()) if u.max() > 0 else 1.0)
        top = float(P.max())
        ax.set_ylim(min(0.0, 1.05 * float(P.min())), 1.08 * top if top > 0 else 1.0)
    ax.set_xlabel("load-point displacement u [mm]")
    ax.set_ylabel("load P [N]")
    ax.set_title(f"{name}: σ_N = {result.sigma_N:.4g} MPa, status {result.status}")
    ax.grid(True, linewidth=0.4, alpha=0.5)
    ax.legend(loc="best", fontsize="small")
    fig.savefig(os.fspath(path), dpi=150)

"""The figure of an ensemble of random realisations: σ_N against d with the size effect law.

:func:`plot_ensemble` draws, on log–log axes, every realisation's nominal strength against its
depth, the mean of each size, the fitted size effect law and its bootstrap band, one colour per
property set. It takes plain arrays (:class:`SizeEffectSeries`), so it does not depend on how
the ensemble was run. matplotlib is imported inside the function (Agg canvas, no display).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

__all__ = ["SizeEffectSeries", "plot_ensemble"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SizeEffectSeries:
    """One property set's realisations, and optionally its fitted law and band.

    Attributes
    ----------
    label
        Legend text (e.g. ``"G_f = 0.024 N/mm, f_t = 3 MPa"``).
    d
        Depth of each realisation, mm.
    sigma_N
        Nominal strength of each realisation, MPa.
    d_law
        Depths at which the law and the band are given, mm (None: no law drawn).
    sigma_law
        The fitted law σ_N(d_law), MPa.
    band_low, band_high
        Lower and upper ends of the band of the law at ``d_law``, MPa (None: no band).
    """

    label: str
    d: FloatArray
    sigma_N: FloatArray
    d_law: FloatArray | None = None
    sigma_law: FloatArray | None = None
    band_low: FloatArray | None = None
    band_high: FloatArray | None = None


def plot_ensemble(
    series: Sequence[SizeEffectSeries],
    path: str | os.PathLike[str],
    *,
    title: str | None = None,
    band_label: str = "95 % bootstrap band",
) -> Path:
    """σ_N (MPa) against d (mm), log–log: all realisations, size means, law and band.

    Parameters
    ----------
    series
        One entry per property set.
    path
        Image file to write (format from the suffix); its folder is created if needed.
    title
        Title of the axes (default: the number of realisations).
    band_label
        Legend text of the band.

    Returns
    -------
    Path
        The file written.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4.6), layout="constrained")
    FigureCanvasAgg(fig)
    from matplotlib.ticker import FuncFormatter, NullFormatter

    ax = fig.add_subplot()
    n_total = 0
    all_sizes: set[float] = set()
    for k, s in enumerate(series):
        colour = f"C{k % 10}"
        d = np.asarray(s.d, dtype=np.float64)
        sig = np.asarray(s.sigma_N, dtype=np.float64)
        n_total += int(d.size)
        all_sizes.update(d.tolist())
        dodge = 1.0 + 0.025 * (k - 0.5 * (len(series) - 1))  # side by side, not on top
        ax.plot(
            d * dodge, sig, "o", color=colour, alpha=0.35, markersize=4, label=f"{s.label}: runs"
        )
        if d.size:
            sizes = np.unique(d)
            means = np.array([sig[d == x].mean() for x in sizes])  # a few sizes only
            fitted = "" if s.sigma_law is not None else " (law not fitted)"
            ax.plot(
                sizes * dodge,
                means,
                "*",
                color=colour,
                markersize=12,
                label=f"{s.label}: mean{fitted}",
            )
        if s.d_law is not None and s.sigma_law is not None:
            ax.plot(s.d_law, s.sigma_law, "-", color=colour, label=f"{s.label}: size effect law")
            if s.band_low is not None and s.band_high is not None:
                ax.fill_between(
                    s.d_law,
                    s.band_low,
                    s.band_high,
                    color=colour,
                    alpha=0.15,
                    label=f"{s.label}: {band_label}",
                )
    if all_sizes:  # log axes need data
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xticks(sorted(all_sizes))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.yaxis.set_minor_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.set_xlabel("d (mm)")
    ax.set_ylabel("σ_N (MPa)")
    ax.set_title(title if title is not None else f"{n_total} realisations")
    ax.grid(alpha=0.3, which="both")
    if series:
        ax.legend(fontsize=7)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    return out

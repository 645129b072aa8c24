"""Percentile bootstrap of the size effect law over realisations.

The realisations of each size (depth d, mm) are resampled with replacement, keeping the
number per size; the law ``Y = A X + C`` (X = d/d_a, Y = (f_u/σ_N)², see
:mod:`partfrac.analysis.size_effect`) is refitted to every resample with the formulas of
:func:`~partfrac.analysis.size_effect.fit_size_effect`, vectorised over the resamples, and
the intervals of B and λ₀ (and the band of the law) are percentiles over the resamples that
could be fitted (A > 0 and C > 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from partfrac.analysis.size_effect import fit_size_effect
from partfrac.paper import F_T, MAX_AGGREGATE

__all__ = ["BOOTSTRAP_METHOD", "SizeEffectBootstrap", "bootstrap_size_effect", "resample_indices"]

FloatArray = NDArray[np.float64]

#: How the intervals are made, in words (written beside them in ``summary.json``).
BOOTSTRAP_METHOD = (
    "percentile bootstrap over realisations: the realisations of each size are resampled with "
    "replacement (a seeded numpy Generator), the size effect law is refitted to every "
    "resample, and the 2.5 and 97.5 percentiles of B and lambda0 over the resamples that "
    "could be fitted (A > 0 and C > 0) are the 95 % interval"
)


@dataclass(frozen=True)
class SizeEffectBootstrap:
    """Percentile bootstrap of the size effect fit over realisations.

    The realisations of each size are resampled with replacement (``n_resamples`` times,
    with a seeded Generator), the law ``Y = A X + C`` is refitted to each resample exactly as
    :func:`partfrac.analysis.size_effect.fit_size_effect` does, and the intervals are the
    percentiles of B and λ₀ over the resamples with A > 0 and C > 0.

    Attributes
    ----------
    n_resamples, n_valid
        Resamples drawn, and those that could be fitted (A > 0, C > 0).
    level
        Confidence level of the intervals (0.95).
    B, lambda0
        B (dimensionless) and λ₀ (dimensionless, d₀/d_a) of every valid resample.
    d_a, f_u
        Reference size (mm) and strength (MPa) of the law.
    """

    n_resamples: int
    n_valid: int
    level: float
    B: FloatArray
    lambda0: FloatArray
    d_a: float
    f_u: float

    def _ci(self, values: FloatArray) -> tuple[float, float]:
        if values.size == 0:
            return (math.nan, math.nan)
        q = 50.0 * (1.0 - self.level)
        lo, hi = np.percentile(values, [q, 100.0 - q])
        return (float(lo), float(hi))

    @property
    def B_ci(self) -> tuple[float, float]:
        """Percentile interval of B (dimensionless)."""
        return self._ci(self.B)

    @property
    def lambda0_ci(self) -> tuple[float, float]:
        """Percentile interval of λ₀ (dimensionless)."""
        return self._ci(self.lambda0)

    @property
    def d0_ci(self) -> tuple[float, float]:
        """Percentile interval of d₀ = λ₀ d_a, mm."""
        lo, hi = self.lambda0_ci
        return (lo * self.d_a, hi * self.d_a)

    def band(self, d: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Pointwise percentile band of the law σ_N(d) (MPa) at depths ``d`` (mm)."""
        dd = np.asarray(d, dtype=np.float64).reshape(-1)
        if self.B.size == 0:
            nan = np.full(dd.shape, np.nan)
            return nan, nan.copy()
        curves = (self.B * self.f_u)[:, None] / np.sqrt(
            1.0 + dd[None, :] / (self.lambda0 * self.d_a)[:, None]
        )
        q = 50.0 * (1.0 - self.level)
        lo, hi = np.percentile(curves, [q, 100.0 - q], axis=0)
        return lo, hi

    def as_dict(self) -> dict[str, Any]:
        """Plain numbers (for JSON)."""
        return {
            "method": BOOTSTRAP_METHOD,
            "level": self.level,
            "n_resamples": self.n_resamples,
            "n_valid": self.n_valid,
            "B_ci": list(self.B_ci),
            "lambda0_ci": list(self.lambda0_ci),
            "d0_ci": list(self.d0_ci),
        }


def resample_indices(d: FloatArray, n: int, rng: np.random.Generator) -> NDArray[np.int64]:
    """Indices of ``n`` resamples of the realisations, each within its size.

    Parameters
    ----------
    d
        ``(m,)`` depth of each realisation, mm.
    n
        Number of resamples.
    rng
        The Generator of the resampling; the sizes draw in increasing depth, one
        ``rng.integers`` call each.

    Returns
    -------
    ndarray
        ``(n, m)`` int64 indices into ``d``: each row holds, size by size in increasing depth,
        as many indices of that size's realisations (drawn with replacement) as it has.
    """
    order = np.argsort(d, kind="stable")
    sizes, start, count = np.unique(d[order], return_index=True, return_counts=True)
    cols = []
    for s, c in zip(start, count, strict=True):  # a few sizes
        cols.append(order[s + rng.integers(0, c, size=(n, c))])
    return np.concatenate(cols, axis=1).astype(np.int64)


def _fit_rows(X: FloatArray, Y: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Slope A and intercept C of ``Y[i] = A X + C`` for every row (the formulas of
    :func:`partfrac.analysis.size_effect.fit_size_effect`; X is the same in every row)."""
    xm = X.mean()
    sxx = ((X - xm) ** 2).sum()
    ym = Y.mean(axis=1)
    A = ((X - xm)[None, :] * (Y - ym[:, None])).sum(axis=1) / sxx
    constant = np.all(Y == Y[:, :1], axis=1)
    A = np.where(constant, 0.0, A)
    C = np.where(constant, Y[:, 0], ym - A * xm)
    return A, C


def bootstrap_size_effect(
    d: ArrayLike,
    sigma_N: ArrayLike,
    *,
    d_a: float = MAX_AGGREGATE,
    f_u: float = F_T,
    n_resamples: int = 1000,
    rng: np.random.Generator,
    level: float = 0.95,
) -> SizeEffectBootstrap:
    """Percentile bootstrap intervals of B and λ₀ of the size effect law.

    Parameters
    ----------
    d
        Depth of each realisation, mm (a depth repeated for the realisations of one size).
    sigma_N
        Nominal strength of each realisation, MPa.
    d_a
        Maximum aggregate size, mm.
    f_u
        Reference strength, MPa.
    n_resamples
        Number of resamples (each resamples the realisations of every size with replacement,
        keeping the number per size).
    rng
        The Generator of the resampling.
    level
        Confidence level in (0, 1).

    Returns
    -------
    SizeEffectBootstrap
        B and λ₀ of the resamples that could be fitted, their intervals and the band.

    Raises
    ------
    ValueError
        For inputs that :func:`partfrac.analysis.size_effect.fit_size_effect` refuses
        (lengths, non-positive values, fewer than 2 sizes), or a bad ``n_resamples``/``level``.
    """
    fit = fit_size_effect(d, sigma_N, d_a=d_a, f_u=f_u)  # checks the data (may raise)
    if not (isinstance(n_resamples, int) and n_resamples >= 1):
        raise ValueError(f"n_resamples: expected a positive integer, got {n_resamples!r}")
    if not (0.0 < level < 1.0):
        raise ValueError(f"level: expected a confidence level in (0, 1), got {level!r}")
    idx = resample_indices(fit.d, n_resamples, rng)
    X = fit.d[idx[0]] / fit.d_a  # the same multiset of depths in every row, in the same order
    Y = (fit.f_u / fit.sigma_N[idx]) ** 2
    A, C = _fit_rows(X, Y)
    ok = (A > 0) & (C > 0)
    return SizeEffectBootstrap(
        n_resamples=n_resamples,
        n_valid=int(ok.sum()),
        level=level,
        B=C[ok] ** -0.5,
        lambda0=C[ok] / A[ok],
        d_a=fit.d_a,
        f_u=fit.f_u,
    )

"""The peak of a load–displacement curve: nominal strength, normalised curves, post-peak slope.

SPEC §6 and the paper's Fig. 3e: the nominal strength is σ_N = P_u / (b d); curves scaled so
that the peak sits at (1, 1) show the post-peak decline getting steeper as the size grows.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

__all__ = ["nominal_strength", "normalized_curve", "post_peak_slope"]


def _positive(name: str, value: ArrayLike, unit: str) -> FloatArray:
    arr = np.asarray(value, dtype=np.float64)
    bad = ~np.isfinite(arr) | (arr <= 0)
    if np.any(bad):
        raise ValueError(
            f"{name}: expected positive finite values in {unit}, got "
            f"{np.atleast_1d(arr)[np.atleast_1d(bad)][:5].tolist()}"
        )
    return arr


def nominal_strength(P_u: ArrayLike, b: ArrayLike, d: ArrayLike) -> FloatArray:
    """σ_N = P_u / (b d), MPa (arrays broadcast).

    Parameters
    ----------
    P_u
        Peak load, N (non-negative).
    b
        Thickness, mm (positive).
    d
        Depth, mm (positive).
    """
    P = np.asarray(P_u, dtype=np.float64)
    if np.any(~np.isfinite(P) | (P < 0)):
        raise ValueError(f"P_u: expected non-negative finite loads in N, got {P!r}")
    return P / (_positive("b", b, "mm") * _positive("d", d, "mm"))


def _curve(u: ArrayLike, P: ArrayLike) -> tuple[FloatArray, FloatArray]:
    u_a = np.asarray(u, dtype=np.float64).reshape(-1)
    P_a = np.asarray(P, dtype=np.float64).reshape(-1)
    if u_a.shape != P_a.shape:
        raise ValueError(f"P: expected {u_a.size} loads (one per displacement), got {P_a.size}")
    if u_a.size < 2:
        raise ValueError(f"u: expected a curve of at least 2 points, got {u_a.size}")
    bad = np.flatnonzero(~np.isfinite(u_a) | ~np.isfinite(P_a))
    if bad.size:
        raise ValueError(f"u/P: expected finite numbers, got NaN/inf at points {bad[:10].tolist()}")
    return u_a, P_a


def normalized_curve(u: ArrayLike, P: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """The curve scaled so that its peak is (1, 1): ``(u / u_peak, P / P_peak)`` (Fig. 3e).

    Parameters
    ----------
    u
        Load-point displacement of each step, mm.
    P
        Load of each step, N. The peak is the first largest value.

    Raises
    ------
    ValueError
        If the peak load or the displacement at the peak is not positive.
    """
    u_a, P_a = _curve(u, P)
    k = int(np.argmax(P_a))
    if not P_a[k] > 0:
        raise ValueError(f"P: expected a positive peak load in N, got {P_a[k]!r}")
    if not u_a[k] > 0:
        raise ValueError(f"u: expected a positive displacement at the peak in mm, got {u_a[k]!r}")
    return u_a / u_a[k], P_a / P_a[k]


def post_peak_slope(u_n: ArrayLike, P_n: ArrayLike, *, level: float = 0.5) -> float:
    """Secant slope of a normalised curve from the peak to where the load first falls to ``level``.

    The measure of "how steep" the post-peak decline is (Fig. 3e): with ``(u_n, P_n)`` from
    :func:`normalized_curve` (peak at (1, 1)), it is ``(level − 1) / (u_level − 1)``, where
    ``u_level`` is the displacement at which the load first reaches ``level`` after the peak,
    interpolated linearly between steps. Negative; the larger its magnitude, the steeper.

    Displacement-control view: where the computed path snaps back (u decreasing), a
    displacement-controlled machine would drop the load at fixed u, so the displacement used
    is the running maximum of ``u_n``. A drop straight down from the peak gives ``-inf``.
    The value is scale-free: the raw curve ``(u, P)`` gives the same slope as the normalised one.

    Parameters
    ----------
    u_n, P_n
        Normalised displacement and load (dimensionless), one value per step.
    level
        Load level after the peak, as a fraction of the peak, in (0, 1).

    Raises
    ------
    ValueError
        If ``level`` is not in (0, 1), or the curve never falls to ``level`` after its peak.
    """
    if not (isinstance(level, int | float) and 0.0 < level < 1.0):
        raise ValueError(f"level: expected a fraction of the peak in (0, 1), got {level!r}")
    u_a, P_a = _curve(u_n, P_n)
    k = int(np.argmax(P_a))
    if not P_a[k] > 0:
        raise ValueError(f"P_n: expected a positive peak, got {P_a[k]!r}")
    u_dc = np.maximum.accumulate(u_a)
    after = np.flatnonzero(P_a[k:] <= level * P_a[k])
    if after.size == 0:
        raise ValueError(
            f"P_n: the curve does not fall to {level:g} of its peak after it "
            f"(lowest post-peak value {P_a[k:].min() / P_a[k]:.4g})"
        )
    j = k + int(after[0])
    # linear interpolation between step j-1 (above the level) and j (at or below it)
    P0, P1 = P_a[j - 1], P_a[j]
    t = 1.0 if P0 == P1 else (P0 - level * P_a[k]) / (P0 - P1)
    u_level = u_dc[j - 1] + t * (u_dc[j] - u_dc[j - 1])
    du = u_level - u_dc[k]
    dP = level * P_a[k] - P_a[k]
    if du <= 0.0:
        return float("-inf")
    return float(dP / du) * float(u_dc[k] / P_a[k])

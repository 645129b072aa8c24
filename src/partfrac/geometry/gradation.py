"""Gradations: the size classes of the aggregate and how many particles each one has.

A :class:`Gradation` is a list of size classes (diameter in mm, particle count), stored
largest class first because random sequential addition places the largest particles first.
Counts come either directly (the paper's Table 1, see :func:`paper_gradation`) or from an
area (2D) / volume (3D) fraction of the specimen (:meth:`Gradation.from_fractions`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from partfrac.geometry.particles import Box
from partfrac.paper import PAPER_DIAMETERS, PAPER_SPECIMENS, TABLE_1

__all__ = [
    "PAPER_3D_FRACTION_SCALE",
    "PAPER_DIAMETERS",
    "PAPER_SPECIMENS",
    "Gradation",
    "paper_area_fractions",
    "paper_box",
    "paper_gradation",
]


def _as_counts(counts: ArrayLike) -> NDArray[np.int64]:
    """``counts`` as int64, accepting integer dtypes and integral floats only."""
    arr = np.asarray(counts)
    if arr.dtype.kind == "b" or arr.dtype.kind not in "iuf":
        raise ValueError(
            f"counts: expected non-negative integers, got an array of dtype {arr.dtype}"
        )
    arr = arr.reshape(-1)
    if arr.dtype.kind == "f":
        bad = np.flatnonzero(~np.isfinite(arr) | (arr != np.round(arr)))
        if bad.size:
            raise ValueError(
                f"counts: expected non-negative integers, got {arr[bad[:10]].tolist()} "
                f"at classes {bad[:10].tolist()}"
            )
    bad = np.flatnonzero(arr < 0)
    if bad.size:
        raise ValueError(
            f"counts: expected non-negative integers, got {arr[bad[:10]].tolist()} "
            f"at classes {bad[:10].tolist()}"
        )
    return arr.astype(np.int64)


def _as_diameters(diameters: ArrayLike) -> NDArray[np.float64]:
    try:
        arr = np.asarray(diameters, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ValueError(
            f"diameters: expected positive finite numbers in mm, got {diameters!r}"
        ) from exc
    if arr.size == 0:
        raise ValueError("diameters: expected at least one size class, got none")
    bad = np.flatnonzero(~np.isfinite(arr) | (arr <= 0))
    if bad.size:
        raise ValueError(
            f"diameters: expected positive finite diameters in mm, got {arr[bad[:10]].tolist()} "
            f"at classes {bad[:10].tolist()}"
        )
    return arr


def _particle_measure(diameters: NDArray[np.float64], dim: int) -> NDArray[np.float64]:
    """Area (2D, mm²) or volume (3D, mm³) of one particle of each diameter."""
    if dim == 2:
        return np.pi * diameters**2 / 4.0
    return np.pi * diameters**3 / 6.0


#: Largest count of one class that :meth:`Gradation.from_fractions` computes (far beyond any
#: specimen that fits in memory, well inside int64).
MAX_COUNT = 2.0**53


@dataclass(frozen=True)
class Gradation:
    """Size classes of the aggregate, largest first.

    Parameters
    ----------
    diameters
        ``(k,)`` particle diameters in mm, positive, finite and distinct. Given in any order;
        stored sorted descending (the counts are reordered with them).
    counts
        ``(k,)`` number of particles of each class, non-negative integers (integral floats
        such as ``2.0`` are accepted).

    Raises
    ------
    ValueError
        If a diameter is not positive and finite, a count is not a non-negative integer,
        the lengths differ, or a diameter appears twice.
    """

    diameters: NDArray[np.float64]
    counts: NDArray[np.int64]

    def __post_init__(self) -> None:
        d = _as_diameters(self.diameters)
        c = _as_counts(self.counts)
        if c.size != d.size:
            raise ValueError(f"counts: expected {d.size} counts (one per diameter), got {c.size}")
        order = np.argsort(-d, kind="stable")
        d = np.ascontiguousarray(d[order])
        c = np.ascontiguousarray(c[order])
        dup = np.flatnonzero(d[1:] == d[:-1])
        if dup.size:
            raise ValueError(
                f"diameters: expected distinct diameters, got {np.unique(d[dup]).tolist()} mm "
                "more than once"
            )
        d.setflags(write=False)
        c.setflags(write=False)
        object.__setattr__(self, "diameters", d)
        object.__setattr__(self, "counts", c)

    @classmethod
    def from_fractions(cls, diameters: ArrayLike, fractions: ArrayLike, box: Box) -> Gradation:
        """The gradation whose classes fill given fractions of a box.

        The count of class ``i`` is ``fractions[i] * box.volume / v_i`` rounded to the nearest
        integer (halves round up), with ``v_i`` the area ``π d²/4`` (2D box) or volume
        ``π d³/6`` (3D box) of one particle.

        Parameters
        ----------
        diameters
            ``(k,)`` particle diameters in mm.
        fractions
            ``(k,)`` area (2D) or volume (3D) fraction of the box taken by each class, each
            in ``[0, 1)``, summing to less than 1.
        box
            The specimen; its dimension decides between areas and volumes.

        Returns
        -------
        Gradation
        """
        d = _as_diameters(diameters)
        try:
            f = np.asarray(fractions, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"fractions: expected numbers in [0, 1), got {fractions!r}") from exc
        if f.size != d.size:
            raise ValueError(
                f"fractions: expected {d.size} fractions (one per diameter), got {f.size}"
            )
        bad = np.flatnonzero(~np.isfinite(f) | (f < 0) | (f >= 1))
        if bad.size:
            raise ValueError(
                f"fractions: expected each fraction in [0, 1), got {f[bad[:10]].tolist()} "
                f"at classes {bad[:10].tolist()}"
            )
        total = float(f.sum())
        if total >= 1:
            raise ValueError(f"fractions: expected a sum below 1, got {total:.6g}")
        exact = f * box.volume / _particle_measure(d, box.dim)
        huge = np.flatnonzero(~(exact < MAX_COUNT))
        if huge.size:
            raise ValueError(
                f"box: the {'area' if box.dim == 2 else 'volume'} of {box.volume:.3g} "
                f"mm{'²' if box.dim == 2 else '³'} would hold about {exact[huge[0]]:.3g} "
                f"particles of diameter {d[huge[0]]:g} mm, more than the {MAX_COUNT:.3g} a "
                "gradation can count"
            )
        return cls(d, np.floor(exact + 0.5).astype(np.int64))

    @property
    def n_classes(self) -> int:
        return int(self.diameters.size)

    @property
    def n_particles(self) -> int:
        """Total number of particles over all classes."""
        return int(self.counts.sum())

    def radii(self) -> NDArray[np.float64]:
        """``(n_particles,)`` radii in mm in placement order (largest class first)."""
        return np.repeat(self.diameters / 2.0, self.counts)

    def fractions(self, box: Box) -> NDArray[np.float64]:
        """``(k,)`` area (2D) or volume (3D) fraction of ``box`` taken by each class."""
        return self.counts * _particle_measure(self.diameters, box.dim) / box.volume


# --- The paper's specimens (Bažant et al. 1990, Table 1) ---------------------------------

# PAPER_DIAMETERS (mm), PAPER_SPECIMENS and the counts of Table 1 are those of
# :mod:`partfrac.paper`.


def _paper_entry(name: str) -> tuple[float, tuple[int, ...]]:
    key = str(name).strip().upper()
    try:
        return TABLE_1[key]
    except KeyError:
        raise ValueError(
            f"name: expected one of {', '.join(PAPER_SPECIMENS)} (case-insensitive), got {name!r}"
        ) from None


PAPER_3D_FRACTION_SCALE: float = 0.85
"""Default factor on the 2D area fractions used as 3D volume fractions.

The 2D specimens' area fractions (:func:`paper_area_fractions`: 0.525, 0.544, 0.551 in total
for 1A, 2A, 3A) taken literally as volume fractions are beyond random sequential addition of
spheres in these boxes: it jams in the 3 mm class (seed 0, 20 000 attempts per particle:
1A reaches 0.504 of 0.525, placing 1111 of 1224 spheres of 3 mm; 2A, 2 000 attempts per
particle, 0.515 of 0.544, 8400 of 9828). With the fractions scaled by 0.9 every class is
placed, but close to jamming (3D 2A packs in 28 s); 0.85 places them with a margin and fast
(1A 2876 spheres in 0.7 s, 2A 23 097 in 7 s, 3A 185 666 in 81 s, volume fractions 0.449,
0.462, 0.469): the default of the 3D paper specimens. Pass ``fraction_scale=1`` for the
literal fractions (and a :class:`~partfrac.geometry.packing.PackingError`).
"""


def paper_area_fractions(name: str) -> NDArray[np.float64]:
    """Area fraction of each of :data:`PAPER_DIAMETERS` in a paper specimen's 2D box.

    Parameters
    ----------
    name
        Specimen name, one of :data:`PAPER_SPECIMENS` (case-insensitive).

    Returns
    -------
    ndarray
        ``(5,)`` fractions ``count · π D²/4 / (L d)`` of Table 1 (dimensionless).
    """
    depth, counts = _paper_entry(name)
    d = np.array(PAPER_DIAMETERS)
    return np.array(counts) * _particle_measure(d, 2) / (8.0 * depth / 3.0 * depth)


def _check_dim(dim: int) -> int:
    if isinstance(dim, bool) or not isinstance(dim, int | np.integer) or dim not in (2, 3):
        raise ValueError(f"dim: expected 2 or 3, got {dim!r}")
    return int(dim)


def paper_gradation(name: str, dim: int = 2, *, fraction_scale: float | None = None) -> Gradation:
    """The gradation of one of the paper's specimens (Table 1), in 2D or 3D.

    Parameters
    ----------
    name
        Specimen name, one of :data:`PAPER_SPECIMENS` (case-insensitive). Specimens with the
        same number (1A–1D, 2A–2B) share one gradation; they differ only in the random
        configuration.
    dim
        2: the counts of Table 1. 3: the five classes with the 2D specimen's area fractions
        (:func:`paper_area_fractions`) times ``fraction_scale`` used as volume fractions of
        the ``L × d × d`` prism (:meth:`Gradation.from_fractions`).
    fraction_scale
        3D only: factor on the fractions, in (0, 1] (dimensionless); default
        :data:`PAPER_3D_FRACTION_SCALE` (0.85; 1 is the literal fractions, which random
        sequential addition cannot reach, see there).

    Returns
    -------
    Gradation
        Diameters :data:`PAPER_DIAMETERS` (mm) with their counts.

    Raises
    ------
    ValueError
        If ``name`` is not a paper specimen, ``dim`` is not 2 or 3, or ``fraction_scale`` is
        given in 2D or is not in (0, 1].
    """
    _, counts = _paper_entry(name)
    if _check_dim(dim) == 2:
        if fraction_scale is not None:
            raise ValueError(
                f"fraction_scale: only for dim=3 (2D uses the counts of Table 1), got "
                f"{fraction_scale!r}"
            )
        return Gradation(np.array(PAPER_DIAMETERS), np.array(counts, dtype=np.int64))
    scale = PAPER_3D_FRACTION_SCALE if fraction_scale is None else fraction_scale
    if isinstance(scale, bool) or not isinstance(scale, int | float) or not 0.0 < scale <= 1.0:
        raise ValueError(f"fraction_scale: expected a factor in (0, 1], got {scale!r}")
    fractions = float(scale) * paper_area_fractions(name)
    return Gradation.from_fractions(np.array(PAPER_DIAMETERS), fractions, paper_box(name, 3))


def paper_box(name: str, dim: int = 2) -> Box:
    """The box of one of the paper's direct-tension specimens.

    Parameters
    ----------
    name
        Specimen name, one of :data:`PAPER_SPECIMENS` (case-insensitive).
    dim
        2: ``Box((L, d))``; 3: the prism ``Box((L, d, d))``.

    Returns
    -------
    Box
        Depth d = 36, 72 or 144 mm and length L = 8d/3 = 96, 192 or 384 mm.

    Raises
    ------
    ValueError
        If ``name`` is not a paper specimen or ``dim`` is not 2 or 3.
    """
    depth, _ = _paper_entry(name)
    lengths = [8.0 * depth / 3.0] + [depth] * (_check_dim(dim) - 1)
    return Box(np.array(lengths))

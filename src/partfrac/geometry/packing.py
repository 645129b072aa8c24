"""Random sequential addition of circles (2D) or spheres (3D) in a box (SPEC §1).

The paper's procedure (Bažant et al. 1990, "Random generation of particle configuration"):
candidate centres are drawn uniformly in the specimen, one after another; a candidate is
rejected if its particle overlaps an already placed one or crosses the specimen boundary.
All particles of the largest class are placed first, then the next smaller class, and so
on down to the smallest.

Implementation
--------------
* A candidate of radius r whose centre is closer than r to a face is always rejected, so
  centres are drawn uniformly in the inner box ``[r, L_k - r]`` instead of the whole box.
  The accepted configurations have exactly the same distribution (a uniform point
  conditioned on lying in the inner box is uniform in the inner box); only the count of
  wasted attempts differs: attempts are counted within the inner box.
* Placed particles live in uniform cell grids, one per size group (a class and the
  following classes down to half its diameter). A group's cells are at least its largest
  diameter wide; since every candidate is no larger than any placed particle, a placed
  particle of radius r_j that overlaps a candidate of radius r is closer than
  r + r_j <= 2 r_j, so its centre lies in one of the ``3**dim`` cells around the
  candidate's cell. (One grid sized by the largest diameter of all would do too, but
  its cells would fill with hundreds of small particles for a wide gradation.)
* Candidates are drawn in batches. A batch is first tested, fully vectorised, against the
  particles placed before it; the survivors are then accepted in draw order, each one
  checked against the survivors of the same batch accepted before it. The result is
  exactly sequential addition on the stream of candidates; the batch sizes only decide
  how many candidates of the stream a class consumes after its last particle (they are
  discarded), and they are a deterministic function of the counts of accepted candidates,
  so the configuration depends on the seed alone.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from numpy.typing import NDArray

from partfrac.geometry.gradation import Gradation
from partfrac.geometry.particles import Box, Particles

__all__ = ["PackingError", "pack_random"]

# Batch sizing. The work of one vectorised test is about batch × 3**dim × (cell fill); it is
# kept below _MAX_GATHER array elements.
_MIN_BATCH = 32
_MAX_BATCH = 8192
_MAX_GATHER = 1 << 21
_INITIAL_CAPACITY = 8
# Classes down to 1/_GROUP_RATIO of a group's largest diameter share that group's grid.
_GROUP_RATIO = 2.0
# Coordinate of the sentinel particle that fills empty grid slots: far from every candidate,
# and its square is still finite.
_FAR = 1.0e100


class PackingError(RuntimeError):
    """Random sequential addition could not place every particle of a size class.

    Attributes
    ----------
    size_class
        Diameter in mm of the class that could not be completed.
    placed
        Number of particles of that class placed before giving up.
    requested
        Number of particles of that class requested by the gradation.
    attempts
        Candidate centres tried for that class.
    fraction_reached
        Area (2D) or volume (3D) fraction of the box covered by all particles placed so
        far (all classes).
    detail
        Extra explanation appended to the message (empty if none).
    """

    def __init__(
        self,
        size_class: float,
        placed: int,
        requested: int,
        attempts: int,
        fraction_reached: float,
        detail: str = "",
    ) -> None:
        self.size_class = float(size_class)
        self.placed = int(placed)
        self.requested = int(requested)
        self.attempts = int(attempts)
        self.fraction_reached = float(fraction_reached)
        self.detail = str(detail)
        super().__init__(
            f"could not place class d={self.size_class:g} mm: placed {self.placed} of "
            f"{self.requested} after {self.attempts} attempts; fraction reached "
            f"{self.fraction_reached:.3f}" + (f"; {self.detail}" if self.detail else "")
        )

    def __reduce__(self) -> tuple[type[PackingError], tuple[float, int, int, int, float, str]]:
        # Picklable (e.g. across the worker processes of an ensemble).
        args = (self.size_class, self.placed, self.requested, self.attempts)
        return (type(self), (*args, self.fraction_reached, self.detail))


class _CellGrid:
    """Placed particles in a uniform cell grid with fixed-capacity slots per cell.

    The grid has a ring of ghost cells around the box, which stay empty, so the
    ``3**dim`` neighbours of any cell in the box are found by adding fixed offsets to its
    flat index. ``slots[c, :fill[c]]`` are the indices of the particles whose centre lies
    in cell ``c``; unused slots hold the index of a sentinel particle far away.
    Coordinates are stored one array per axis for fast gathers.
    """

    def __init__(self, lengths: NDArray[np.float64], min_cell: float, n_max: int) -> None:
        self.dim = int(lengths.size)
        self.shape = np.maximum(np.floor(lengths / min_cell).astype(np.int64), 1)
        self.cell = lengths / self.shape  # >= min_cell along every axis
        padded = self.shape + 2
        # C-order strides of the flat index in the padded grid.
        self.strides = [int(np.prod(padded[a + 1 :])) for a in range(self.dim)]
        offsets = itertools.product((-1, 0, 1), repeat=self.dim)
        self.offsets = np.array(
            [sum(o * st for o, st in zip(off, self.strides, strict=True)) for off in offsets],
            dtype=np.int64,
        )
        self.sentinel = n_max
        self.coords = [np.full(n_max + 1, _FAR) for _ in range(self.dim)]
        self.radii = np.zeros(n_max + 1)
        self.n = 0
        n_padded = int(np.prod(padded))
        self.slots = np.full((n_padded, _INITIAL_CAPACITY), self.sentinel, np.int64)
        self.fill = np.zeros(n_padded, np.int64)
        self.max_fill = 0

    def cells_of(self, points: NDArray[np.float64]) -> NDArray[np.int64]:
        """``(b,)`` flat (padded-grid) index of the cell of each point in the box."""
        flat = np.zeros(points.shape[0], dtype=np.int64)
        for a in range(self.dim):
            ia = np.floor(points[:, a] / self.cell[a]).astype(np.int64)
            np.clip(ia, 0, self.shape[a] - 1, out=ia)
            flat += (ia + 1) * self.strides[a]
        return flat

    def overlaps(self, points: NDArray[np.float64], radius: float) -> NDArray[np.bool_]:
        """``(b,)`` True where a particle of ``radius`` at ``points`` overlaps a placed one."""
        b = points.shape[0]
        if self.max_fill == 0 or b == 0:
            return np.zeros(b, dtype=bool)
        nb = self.cells_of(points)[:, None] + self.offsets[None, :]
        cand = self.slots[:, : self.max_fill][nb].reshape(b, -1)
        diff = self.coords[0][cand] - points[:, 0, None]
        d2 = diff * diff
        for a in range(1, self.dim):
            diff = self.coords[a][cand] - points[:, a, None]
            d2 += diff * diff
        reach = self.radii[cand] + radius
        return np.any(d2 < reach * reach, axis=1)

    def insert(self, points: NDArray[np.float64], radius: float) -> None:
        """Add particles of ``radius`` centred at ``points`` (in the given order)."""
        m = points.shape[0]
        if m == 0:
            return
        idx = np.arange(self.n, self.n + m)
        for a in range(self.dim):
            self.coords[a][idx] = points[:, a]
        self.radii[idx] = radius
        self.n += m
        cells = self.cells_of(points)
        order = np.argsort(cells, kind="stable")
        sorted_cells = cells[order]
        first = np.flatnonzero(np.r_[True, sorted_cells[1:] != sorted_cells[:-1]])
        group_start = np.repeat(first, np.diff(np.r_[first, m]))
        slot = self.fill[sorted_cells] + (np.arange(m) - group_start)
        need = int(slot.max()) + 1
        if need > self.slots.shape[1]:
            extra = max(self.slots.shape[1], need - self.slots.shape[1])
            pad = np.full((self.slots.shape[0], extra), self.sentinel, np.int64)
            self.slots = np.concatenate([self.slots, pad], axis=1)
        self.slots[sorted_cells, slot] = idx[order]
        np.add.at(self.fill, sorted_cells, 1)
        self.max_fill = max(self.max_fill, need)

    def centres(self) -> NDArray[np.float64]:
        return np.stack([c[: self.n] for c in self.coords], axis=1)


def _squared_distances(points: NDArray[np.float64], p: NDArray[np.float64]) -> NDArray[np.float64]:
    """Squared distances from each row of ``points`` to ``p``, summed axis by axis.

    Plain ufunc arithmetic in a fixed order (no fused or reordered reductions), so the
    accept/reject decisions are the same on every platform.
    """
    diff = points[:, 0] - p[0]
    d2 = diff * diff
    for a in range(1, points.shape[1]):
        diff = points[:, a] - p[a]
        d2 += diff * diff
    return d2


def _accept_in_order(points: NDArray[np.float64], radius: float, limit: int) -> NDArray[np.int64]:
    """Sequential addition among candidates of one radius, in order, up to ``limit`` accepted.

    Returns the indices (increasing) of the accepted candidates: each one is at least
    ``2 radius`` from every candidate accepted before it.
    """
    accepted: list[int] = []
    if limit <= 0:
        return np.zeros(0, dtype=np.int64)
    reach2 = (2.0 * radius) ** 2
    kept = np.empty_like(points)
    for k in range(points.shape[0]):
        p = points[k]
        m = len(accepted)
        if m and np.min(_squared_distances(kept[:m], p)) < reach2:
            continue
        kept[m] = p
        accepted.append(k)
        if m + 1 == limit:
            break
    return np.asarray(accepted, dtype=np.int64)


def _size_groups(diameters: list[float]) -> list[int]:
    """Group index of each class (diameters descending).

    A group starts at a class and takes the following classes down to half its diameter.
    Each group has its own cell grid, sized by its largest diameter, so a cell holds only a
    few particles even when the gradation spans a wide range of sizes.
    """
    groups: list[int] = []
    group = -1
    top = math.inf
    for d in diameters:
        if d < top / _GROUP_RATIO:
            top = d
            group += 1
        groups.append(group)
    return groups


def _as_generator(rng: np.random.Generator | int) -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, int | np.integer) and not isinstance(rng, bool):
        return np.random.default_rng(int(rng))
    raise TypeError(f"rng: expected a numpy.random.Generator or an int seed, got {type(rng)!r}")


def pack_random(
    box: Box,
    gradation: Gradation,
    rng: np.random.Generator | int,
    *,
    max_attempts_per_particle: int = 20000,
) -> Particles:
    """Place the particles of a gradation in a box by random sequential addition.

    Classes are placed largest first. Each candidate centre is uniform in the box; it is
    rejected if the particle overlaps one already placed (centre distance < r_i + r_j;
    touching is allowed) or if the centre is closer than r to a face of the box (see the
    module docstring for how this is sampled).

    Parameters
    ----------
    box
        The specimen; its dimension (2 or 3) decides circles or spheres. Lengths in mm.
    gradation
        Diameters (mm) and counts of the size classes.
    rng
        A ``numpy.random.Generator`` (advanced by the call) or an int seed for
        ``numpy.random.default_rng``. The same seed gives bit-identical arrays.
    max_attempts_per_particle
        A class of ``count`` particles may try at most ``max_attempts_per_particle * count``
        candidate centres.

    Returns
    -------
    Particles
        ``gradation.n_particles`` particles in placement order: the radii are
        ``gradation.radii()``.

    Raises
    ------
    PackingError
        If a class could not be completed within its attempt budget (also when the
        particle does not fit in the box at all).
    ValueError
        If ``max_attempts_per_particle`` is not a positive integer.
    """
    if not isinstance(box, Box):
        raise TypeError(f"box: expected a partfrac.geometry.Box, got {type(box)!r}")
    if not isinstance(gradation, Gradation):
        raise TypeError(
            f"gradation: expected a partfrac.geometry.Gradation, got {type(gradation)!r}"
        )
    if (
        isinstance(max_attempts_per_particle, bool)
        or not isinstance(max_attempts_per_particle, int | np.integer)
        or max_attempts_per_particle < 1
    ):
        raise ValueError(
            "max_attempts_per_particle: expected a positive integer, got "
            f"{max_attempts_per_particle!r}"
        )
    generator = _as_generator(rng)
    lengths = np.asarray(box.lengths, dtype=np.float64)
    dim = box.dim
    n_neighbour_cells = 3**dim
    unit = math.pi if dim == 2 else 4.0 / 3.0 * math.pi  # measure of a unit-radius particle
    covered = 0.0  # area/volume of the placed particles, mm² or mm³
    diameters = gradation.diameters.tolist()
    counts = gradation.counts.tolist()
    grids: list[_CellGrid] = []  # one per size group, in placement order
    group_of = _size_groups(diameters)

    for c, (diameter, count) in enumerate(zip(diameters, counts, strict=True)):
        if c == 0 or group_of[c] != group_of[c - 1]:
            members = [i for i, g in enumerate(group_of) if g == group_of[c]]
            n_group = sum(counts[i] for i in members)
            # Cells at least the group's largest diameter wide (so 3**dim cells suffice for
            # every candidate of this or a smaller class); coarser for a sparse group, so that
            # the grid never has many more cells than particles.
            min_cell = max(diameter, (box.volume / max(n_group, 64)) ** (1.0 / dim))
            grids.append(_CellGrid(lengths, min_cell, n_group))
        grid = grids[-1]
        if count == 0:
            continue
        radius = diameter / 2.0
        span = lengths - 2.0 * radius
        budget = int(max_attempts_per_particle) * count
        if np.any(span < 0):
            raise PackingError(
                diameter,
                0,
                count,
                0,
                covered / box.volume,
                detail=f"the particle does not fit in the box {lengths.tolist()} mm",
            )
        placed = 0
        attempts = 0
        p_est = 1.0  # estimated probability that a candidate is accepted
        while placed < count:
            if attempts >= budget:
                raise PackingError(diameter, placed, count, attempts, covered / box.volume)
            remaining = count - placed
            width = n_neighbour_cells * max(sum(g.max_fill for g in grids), 1)
            max_batch = max(_MIN_BATCH, min(_MAX_BATCH, _MAX_GATHER // width))
            batch = max(_MIN_BATCH, math.ceil(1.25 * remaining / p_est))
            batch = min(batch, max_batch, budget - attempts)
            points = radius + generator.random((batch, dim)) * span
            free = np.ones(batch, dtype=bool)
            for g in grids:
                alive = np.flatnonzero(free)
                free[alive] = ~g.overlaps(points[alive], radius)
            survivors = np.flatnonzero(free)
            chosen = survivors[_accept_in_order(points[survivors], radius, remaining)]
            n_new = int(chosen.size)
            used = int(chosen[-1]) + 1 if n_new == remaining else batch
            attempts += used
            grid.insert(points[chosen], radius)
            placed += n_new
            covered += n_new * unit * radius**dim
            p_est = n_new / used if n_new else p_est / 4.0
            p_est = max(p_est, 1.0e-6)

    centres = [g.centres() for g in grids]
    return Particles(
        np.concatenate(centres) if centres else np.zeros((0, dim)), gradation.radii(), box
    )

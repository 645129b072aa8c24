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
  so the configuration depends on the seed alone. The in-batch acceptance is vectorised: the
  conflicting pairs of survivors come from a k-d tree, and "accepted iff no earlier accepted
  candidate conflicts" is settled in rounds over that graph (each round decides at least the
  earliest undecided candidate), which gives exactly the sequential result.
* Coverage mask (exact, speed only). When a class is expected to need many candidates, its
  centre domain is tiled by voxels and every voxel lying entirely inside one exclusion ball
  ``|c − x_j| < r + r_j`` of a placed particle is marked (scattered from the particles, and
  again from each accepted batch). A candidate in a marked voxel overlaps that particle, so
  it is rejected without the neighbour test; the decisions, and so the configuration, are
  those of the plain test.
* Voxel refinement (3D packings near saturation, after Zhang & Torquato, Phys. Rev. E 88,
  053312, 2013). Once fewer than 1 in 200 of the last 20 000 candidates of a class were
  accepted, candidates are no longer drawn in the whole centre domain but uniformly in a list
  of voxels that still contain free space: each voxel of the list is split in ``2**dim``
  children, children entirely inside one exclusion ball are dropped, and the list is refined
  again whenever fewer than 1 in 20 of its candidates are accepted. All voxels of a list have
  the same size, so a candidate is uniform on the union of the listed voxels, which contains
  every point where the particle still fits: accepted particles have the distribution of
  random sequential addition (the rejected draws are fewer, that is all). If the list
  becomes empty the class cannot be completed at all (the box is saturated for it), and the
  PackingError says so. The refinement changes which candidates are drawn, so it is used only
  where the plain stream would be hopeless; in 2D it never starts for the paper's specimens
  (their classes need fewer than 13 000 candidates in all), so 2D configurations are those
  of the plain algorithm.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from partfrac.errors import PartfracError
from partfrac.geometry.gradation import Gradation
from partfrac.geometry.particles import Box, Particles

__all__ = ["PackingError", "pack_random"]

# Batch sizing. The work of one vectorised test is about batch × 3**dim × (cell fill); it is
# kept below _MAX_GATHER array elements.
_MIN_BATCH = 32
_MAX_BATCH = 8192
_MAX_GATHER = 1 << 21
# 3D: the overlap test is by k-d trees (no gather to bound), so batches may be larger; this
# saves a third of the time of 10⁵-10⁶ spheres (fewer tree rebuilds and passes). 2D keeps
# the rule above, and with it the configurations of earlier versions.
_MAX_BATCH_3D = 32768
_INITIAL_CAPACITY = 8
# A class's k-d tree is rebuilt once more than this many (or an eighth of it) came since.
_MIN_RECENT = 2048
# Queries of at least this many candidates use every core (the answers do not depend on it).
_PARALLEL_QUERY = 4096
# Classes down to 1/_GROUP_RATIO of a group's largest diameter share that group's grid.
_GROUP_RATIO = 2.0
# Coordinate of the sentinel particle that fills empty grid slots: far from every candidate,
# and its square is still finite.
_FAR = 1.0e100
# Coverage mask: built when a class is expected to need more candidates than this and
# accepts fewer than _MASK_MAX_ACCEPT of them (otherwise the mask cannot save much); at most
# this many voxels (one byte each), voxel side at least half the candidate radius.
_MASK_EXPECTED_DRAWS = 50_000
_MASK_MAX_ACCEPT = 0.2
# ... and when marking it (voxel tests, about 10 ns each) costs less than the exact tests it
# can save (a k-d tree query, about 1-2 µs per class, per expected draw).
_MASK_COST_PER_DRAW = 100.0
_MASK_MAX_VOXELS = 1 << 27
_MASK_MIN_SIDE = 0.5
# Voxel refinement: starts when fewer than _REFINE_ACCEPT of the last _REFINE_WINDOW draws of
# a class were accepted; a list is refined again when fewer than _LIST_ACCEPT of at least
# _LIST_WINDOW of its draws (and at least its length) were accepted. _MAX_LEVEL bounds the
# halvings of the voxel side; _LIST_CHUNK bounds the voxels tested at once.
_REFINE_WINDOW = 20_000
_REFINE_ACCEPT = 0.005
_LIST_ACCEPT = 0.05
_LIST_WINDOW = 2_000
_MAX_LEVEL = 12
_LIST_CHUNK = 1 << 16
# Relative safety margin of the voxel coverage tests: a voxel counts as covered only if it is
# covered with this margin, far beyond round-off, so a candidate rejected because its voxel is
# covered is one the exact test rejects too.
_MARGIN = 1.0e-9


class PackingError(PartfracError, RuntimeError):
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


class _ClassIndex:
    """The placed particles of one size class, for the overlap test of candidates.

    A k-d tree over the particles placed up to its last rebuild and a small one over those
    placed since (rebuilt at every addition); the big tree is rebuilt when the recent part
    outgrows about ``sqrt(n k)`` (k the size of an addition), which balances the two. All
    particles of a class have one radius, so a candidate overlaps the class iff its nearest
    placed centre is closer than the reach; the trees find that neighbour, and the decision
    is then taken on the squared distance summed axis by axis, as everywhere else in this
    module.
    """

    def __init__(self, dim: int, radius: float) -> None:
        self.radius = float(radius)
        self._store = np.zeros((_MIN_RECENT, dim))
        self.n = 0
        self.n_tree = 0
        self.tree: cKDTree | None = None
        self.recent: cKDTree | None = None

    @property
    def points(self) -> NDArray[np.float64]:
        """``(n, dim)`` centres in insertion order (a view)."""
        return self._store[: self.n]

    def add(self, points: NDArray[np.float64]) -> None:
        k = points.shape[0]
        if k == 0:
            return
        if self.n + k > self._store.shape[0]:
            grown = np.zeros((max(2 * self._store.shape[0], self.n + k), self._store.shape[1]))
            grown[: self.n] = self._store[: self.n]
            self._store = grown
        self._store[self.n : self.n + k] = points
        self.n += k
        # The recent part is rebuilt at every addition and the whole at every ~sqrt(n · k)
        # additions: both costs grow like sqrt(n) per addition, not like n.
        limit = max(_MIN_RECENT, int(math.sqrt(self.n_tree * max(k, 64))), self.n_tree // 64)
        if self.n - self.n_tree > limit:
            self.tree = cKDTree(self.points)
            self.n_tree = self.n
            self.recent = None
        else:
            self.recent = cKDTree(self._store[self.n_tree : self.n])

    def covers(
        self, centres: NDArray[np.float64], half: NDArray[np.float64], radius: float
    ) -> NDArray[np.bool_]:
        """``(b,)`` True where the box ``centres ± half`` lies inside the exclusion ball
        ``|c − x_j| < radius + r`` of the particle of the class nearest to its centre.

        Only the nearest particle is tried, so a box covered by another one only may be
        missed: the answer is conservative (True is always right), which is all the voxel
        refinement needs. Tested with the safety margin (see ``_MARGIN``).
        """
        reach = radius + self.radius
        out = np.zeros(centres.shape[0], dtype=bool)
        if centres.shape[0] == 0:
            return out
        for tree, offset in ((self.tree, 0), (self.recent, self.n_tree)):
            if tree is None:
                continue
            at = np.flatnonzero(~out)
            _, nearest = tree.query(
                centres[at],
                k=1,
                distance_upper_bound=reach,
                workers=-1 if at.size >= _PARALLEL_QUERY else 1,
            )
            found = nearest < tree.n
            at, j = at[found], nearest[found] + offset
            far = np.abs(self.points[j, 0] - centres[at, 0]) + half[0] * (1.0 + _MARGIN)
            f2 = far * far
            for a in range(1, centres.shape[1]):
                far = np.abs(self.points[j, a] - centres[at, a]) + half[a] * (1.0 + _MARGIN)
                f2 += far * far
            r_in = reach * (1.0 - _MARGIN)
            out[at[f2 < r_in * r_in]] = True
        return out

    def overlaps(self, points: NDArray[np.float64], radius: float) -> NDArray[np.bool_]:
        """``(b,)`` True where a particle of ``radius`` at ``points`` overlaps one of the class."""
        reach = radius + self.radius
        out = np.zeros(points.shape[0], dtype=bool)
        if points.shape[0] == 0:
            return out
        for tree, offset in ((self.tree, 0), (self.recent, self.n_tree)):
            if tree is None:
                continue
            at = np.flatnonzero(~out)
            _, nearest = tree.query(
                points[at],
                k=1,
                distance_upper_bound=reach * (1.0 + 1e-9),
                workers=-1 if at.size >= _PARALLEL_QUERY else 1,
            )
            found = nearest < tree.n
            at, j = at[found], nearest[found] + offset
            diff = self.points[j, 0] - points[at, 0]
            d2 = diff * diff
            for a in range(1, points.shape[1]):
                diff = self.points[j, a] - points[at, a]
                d2 += diff * diff
            out[at[d2 < reach * reach]] = True
        return out


def _accept_in_order(points: NDArray[np.float64], radius: float, limit: int) -> NDArray[np.int64]:
    """Sequential addition among candidates of one radius, in order, up to ``limit`` accepted.

    Returns the indices (increasing) of the accepted candidates: each one is at least
    ``2 radius`` from every candidate accepted before it, and each rejected one is closer
    than that to an accepted one before it (the result of taking them one by one).

    Vectorised: the conflicting pairs (squared centre distance below ``(2 radius)²``, summed
    axis by axis in a fixed order, so the decisions do not depend on the platform) come from
    a k-d tree; then, in rounds, a candidate with an accepted earlier neighbour is rejected
    and one whose earlier neighbours are all rejected (or who has none) is accepted.
    """
    s = points.shape[0]
    if limit <= 0 or s == 0:
        return np.zeros(0, dtype=np.int64)
    reach2 = (2.0 * radius) ** 2
    if s == 1:
        first, later = np.zeros(0, np.int64), np.zeros(0, np.int64)
    else:
        # A superset of the conflicts (the tree's own distance, a little further), then the
        # exact test.
        tree = cKDTree(points)
        pairs = tree.query_pairs(2.0 * radius * (1.0 + 1e-9), output_type="ndarray")
        pairs = pairs.astype(np.int64).reshape(-1, 2)
        first, later = pairs.min(axis=1), pairs.max(axis=1)
        diff = points[first, 0] - points[later, 0]
        d2 = diff * diff
        for a in range(1, points.shape[1]):
            diff = points[first, a] - points[later, a]
            d2 += diff * diff
        conflict = d2 < reach2
        first, later = first[conflict], later[conflict]
    state = np.zeros(s, dtype=np.int8)  # 0 undecided, 1 accepted, -1 rejected
    while True:
        st_first = state[first]
        has_undecided = np.zeros(s, dtype=bool)
        has_undecided[later[st_first == 0]] = True
        has_accepted = np.zeros(s, dtype=bool)
        has_accepted[later[st_first == 1]] = True
        undecided = state == 0
        state[undecided & has_accepted] = -1
        state[undecided & ~has_accepted & ~has_undecided] = 1
        if not np.any(state == 0):
            break
        # edges whose later end is decided no longer matter
        live = state[later] == 0
        first, later = first[live], later[live]
    return np.flatnonzero(state == 1)[:limit].astype(np.int64)


class _CoverageMask:
    """Voxels of one class's centre domain known to lie inside an exclusion ball (exact).

    The centre domain ``[r, L_a − r]`` is tiled by ``n_a`` voxels of side ``h_a`` per axis;
    a voxel is marked when it lies entirely inside one ball ``|c − x_j| < r + r_j`` (with the
    safety margin), so every candidate in it overlaps particle j.
    """

    def __init__(self, span: NDArray[np.float64], radius: float, side: float) -> None:
        self.dim = int(span.size)
        self.radius = float(radius)
        self.n = np.maximum(np.ceil(span / side).astype(np.int64), 1)
        self.h = span / self.n
        self.strides = np.array([int(np.prod(self.n[a + 1 :])) for a in range(self.dim)])
        self.covered = np.zeros(int(np.prod(self.n)), dtype=bool)

    def _index(self, points: NDArray[np.float64]) -> NDArray[np.int64]:
        idx = np.zeros(points.shape, dtype=np.int64)
        for a in range(self.dim):
            if self.h[a] > 0:
                ia = np.floor((points[:, a] - self.radius) / self.h[a]).astype(np.int64)
                idx[:, a] = np.clip(ia, 0, self.n[a] - 1)
        return idx

    def rejects(self, points: NDArray[np.float64]) -> NDArray[np.bool_]:
        """``(b,)`` True where a candidate at ``points`` lies in a marked voxel."""
        return self.covered[self._index(points) @ self.strides]

    def mark(self, centres: NDArray[np.float64], reach: float) -> None:
        """Mark the voxels inside the balls of radius ``reach`` (mm) around ``centres``.

        Voxel offsets from a centre's own voxel fall in three kinds: those covered wherever
        the centre lies in its voxel (``Σ ((|o_a| + 1) h_a)² < reach²``), marked without a
        test; those never covered (``Σ (max(|o_a|, 1/2) h_a)² ≥ reach²``), skipped; and the
        ring between, tested per particle on the farthest corner (per-axis terms gathered).
        """
        k = centres.shape[0]
        if k == 0:
            return
        d = self.dim
        h = self.h
        half = 0.5 * h * (1.0 + _MARGIN)
        r2 = (reach * (1.0 - _MARGIN)) ** 2
        ext = [int(math.ceil(reach / h[a])) + 1 if h[a] > 0 else 0 for a in range(d)]
        grids = np.meshgrid(*[np.arange(-e, e + 1) for e in ext], indexing="ij")
        off = np.stack(grids, axis=-1).reshape(-1, d)
        hh = np.where(h > 0, h, 0.0)
        inner = (((np.abs(off) + 1) * hh) ** 2).sum(axis=1) < r2
        near = ((np.maximum(np.abs(off), 0.5) * hh) ** 2).sum(axis=1) < r2
        ring = off[near & ~inner]
        inner_off = off[inner]
        base = self._index(centres)
        n_work = max(ring.shape[0], inner_off.shape[0], 1)
        chunk = max(1, (1 << 21) // n_work)
        col = ring + np.array(ext)  # column of each ring offset in the per-axis tables
        for start in range(0, k, chunk):
            b = base[start : start + chunk]
            x = centres[start : start + chunk]
            if inner_off.shape[0]:
                idx = b[:, None, :] + inner_off[None, :, :]
                ok = np.all((idx >= 0) & (idx < self.n), axis=2)
                self.covered[idx[ok] @ self.strides] = True
            if ring.shape[0] == 0:
                continue
            f2: NDArray[np.float64] | None = None
            ok_r: NDArray[np.bool_] | None = None
            flat: NDArray[np.int64] | None = None
            for a in range(d):
                o = np.arange(-ext[a], ext[a] + 1)
                ia = b[:, a, None] + o[None, :]  # (c, 2e + 1)
                far = np.abs(self.radius + (ia + 0.5) * h[a] - x[:, a, None]) + half[a]
                fa = (far * far)[:, col[:, a]]
                va = ((ia >= 0) & (ia < self.n[a]))[:, col[:, a]]
                xa = (ia * self.strides[a])[:, col[:, a]]
                f2 = fa if f2 is None else f2 + fa
                ok_r = va if ok_r is None else ok_r & va
                flat = xa if flat is None else flat + xa
            assert f2 is not None and ok_r is not None and flat is not None
            hit = ok_r & (f2 < r2)
            self.covered[flat[hit]] = True


class _VoxelList:
    """Voxels of one class's centre domain that may still hold free space (refinement).

    Starts as the unmarked voxels of a coverage mask (level 0); level ``ℓ`` voxels have side
    ``h_a / 2**ℓ``. The list holds their integer coordinates at their level.
    """

    def __init__(self, mask: _CoverageMask) -> None:
        self.dim = mask.dim
        self.radius = mask.radius
        self.h0 = mask.h
        self.level = 0
        flat = np.flatnonzero(~mask.covered)
        self.coords = np.stack(np.unravel_index(flat, tuple(mask.n)), axis=1).astype(np.int64)

    @property
    def side(self) -> NDArray[np.float64]:
        return self.h0 / (1 << self.level)

    @property
    def size(self) -> int:
        return int(self.coords.shape[0])

    def volume(self) -> float:
        """Total volume (area in 2D) of the listed voxels, mm³ (mm²)."""
        return float(self.size * np.prod(self.side))

    def drop_marked(self, mask: _CoverageMask) -> None:
        """Level 0: remove the voxels marked in ``mask`` since the list was made."""
        flat = self.coords @ mask.strides
        self.coords = self.coords[~mask.covered[flat]]

    def refine(self, indexes: list[_ClassIndex]) -> None:
        """Split every voxel in ``2**dim`` children and drop those inside one exclusion ball."""
        kids = np.array(list(itertools.product((0, 1), repeat=self.dim)), dtype=np.int64)
        self.level += 1
        h = self.side
        kept = []
        step = max(1, _LIST_CHUNK // kids.shape[0])
        for start in range(0, self.size, step):
            c = (2 * self.coords[start : start + step, None, :] + kids[None, :, :]).reshape(
                -1, self.dim
            )
            centres = self.radius + (c + 0.5) * h
            alive = np.ones(c.shape[0], dtype=bool)
            for index in indexes:
                at = np.flatnonzero(alive)
                alive[at] = ~index.covers(centres[at], 0.5 * h, self.radius)
            kept.append(c[alive])
        self.coords = np.concatenate(kept) if kept else np.zeros((0, self.dim), np.int64)

    def draw(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        """Candidates uniform on the union of the voxels from uniforms ``u`` ``(b, dim + 1)``."""
        pick = np.minimum((u[:, 0] * self.size).astype(np.int64), self.size - 1)
        return self.radius + (self.coords[pick] + u[:, 1:]) * self.side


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


def _mask_side(span: NDArray[np.float64], radius: float) -> float:
    volume = float(np.prod(np.maximum(span, 0.0)))
    return max(_MASK_MIN_SIDE * radius, (volume / _MASK_MAX_VOXELS) ** (1.0 / span.size))


def _mask_cost(span: NDArray[np.float64], radius: float, indexes: list[_ClassIndex]) -> float:
    """Voxel tests needed to mark a coverage mask from the placed particles (an estimate)."""
    side = _mask_side(span, radius)
    n = np.maximum(np.ceil(span / side), 1)
    h = np.where(span > 0, span / n, np.inf)
    cost = 0.0
    for index in indexes:
        reach = radius + index.radius
        cost += index.points.shape[0] * float(np.prod(2 * np.ceil(reach / h) + 3))
    return cost


def _coverage_mask(
    span: NDArray[np.float64], radius: float, lengths: NDArray[np.float64], grids: list[_CellGrid]
) -> _CoverageMask:
    """A coverage mask of the centre domain for candidates of ``radius``, marked from every
    particle placed so far (one scatter per placed radius)."""
    mask = _CoverageMask(span, radius, _mask_side(span, radius))
    for g in grids:
        x = g.centres()
        r = g.radii[: g.n]
        for rj in np.unique(r):
            mask.mark(x[r == rj], radius + float(rj))
    return mask


def _saturated(
    diameter: float,
    placed: int,
    count: int,
    attempts: int,
    fraction: float,
    voxels: _VoxelList,
) -> PackingError:
    side = float(voxels.side.max())
    return PackingError(
        diameter,
        placed,
        count,
        attempts,
        fraction,
        detail=(
            "the box is saturated for this class: no room is left for another particle "
            f"(every voxel of the centre domain, {side:.3g} mm, lies inside the exclusion "
            "zone of a placed particle)"
        ),
    )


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
    indexes: list[_ClassIndex] = []  # one per (non-empty) class, for the overlap tests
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
        indexes.append(_ClassIndex(dim, radius))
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
        mask: _CoverageMask | None = None
        voxels: _VoxelList | None = None
        window = [0, 0]  # draws and acceptances since the last look at the acceptance rate

        while placed < count:
            remaining = count - placed
            if attempts >= budget:
                detail = ""
                if voxels is not None:
                    detail = (
                        "the centres can still go in at most "
                        f"{100.0 * voxels.volume() / box.volume:.3g} % of the box (voxels of "
                        f"{float(voxels.side.max()):.3g} mm not yet excluded)"
                    )
                raise PackingError(
                    diameter, placed, count, attempts, covered / box.volume, detail=detail
                )
            if (
                mask is None
                and voxels is None
                and p_est < _MASK_MAX_ACCEPT
                and remaining / p_est > _MASK_EXPECTED_DRAWS
                and _mask_cost(span, radius, indexes) < _MASK_COST_PER_DRAW * remaining / p_est
            ):
                mask = _coverage_mask(span, radius, lengths, grids)
            if voxels is None and window[0] >= _REFINE_WINDOW:
                if window[1] < _REFINE_ACCEPT * window[0]:
                    if mask is None:
                        mask = _coverage_mask(span, radius, lengths, grids)
                    voxels = _VoxelList(mask)
                    p_est = 1.0
                    if voxels.size == 0:
                        raise _saturated(
                            diameter, placed, count, attempts, covered / box.volume, voxels
                        )
                window = [0, 0]
            elif voxels is not None and window[0] >= max(_LIST_WINDOW, voxels.size):
                rate = window[1] / window[0]
                if rate < _LIST_ACCEPT:
                    if voxels.level == 0 and mask is not None:
                        voxels.drop_marked(mask)
                    # refine while that costs less than the draws it saves would
                    expected_draws = remaining / max(rate, 1.0e-6)
                    if voxels.level < _MAX_LEVEL and 2**dim * voxels.size < 4 * expected_draws:
                        voxels.refine(indexes)
                        mask = None  # finer than the mask: the list is the region now
                    if voxels.size == 0:
                        raise _saturated(
                            diameter, placed, count, attempts, covered / box.volume, voxels
                        )
                    p_est = max(p_est, 1.0e-3)
                window = [0, 0]
            if dim == 2:  # the batch rule of the grid test: 2D keeps its stream
                width = n_neighbour_cells * max(sum(g.max_fill for g in grids), 1)
                max_batch = max(_MIN_BATCH, min(_MAX_BATCH, _MAX_GATHER // width))
            else:
                max_batch = _MAX_BATCH_3D
            batch = max(_MIN_BATCH, math.ceil(1.25 * remaining / p_est))
            batch = min(batch, max_batch, budget - attempts)
            if voxels is None:
                points = radius + generator.random((batch, dim)) * span
            else:
                points = voxels.draw(generator.random((batch, dim + 1)))
            free = np.ones(batch, dtype=bool) if mask is None else ~mask.rejects(points)
            # the classes with the largest exclusion volume first: they reject the most
            reach3 = [len(ix.points) * (radius + ix.radius) ** dim for ix in indexes]
            for i in np.argsort(reach3, kind="stable")[::-1]:
                index = indexes[int(i)]
                alive = np.flatnonzero(free)
                free[alive] = ~index.overlaps(points[alive], radius)
            survivors = np.flatnonzero(free)
            chosen = survivors[_accept_in_order(points[survivors], radius, remaining)]
            n_new = int(chosen.size)
            used = int(chosen[-1]) + 1 if n_new == remaining else batch
            attempts += used
            window[0] += used
            window[1] += n_new
            grid.insert(points[chosen], radius)
            indexes[-1].add(points[chosen])
            if mask is not None:
                mask.mark(points[chosen], 2.0 * radius)
            placed += n_new
            covered += n_new * unit * radius**dim
            p_est = n_new / used if n_new else p_est / 4.0
            p_est = max(p_est, 1.0e-6)

    centres = [g.centres() for g in grids]
    return Particles(
        np.concatenate(centres) if centres else np.zeros((0, dim)), gradation.radii(), box
    )

"""The memory a run will need, estimated from its counts before anything is packed.

A run's memory grows with its struts: every strut has its driver arrays, its rows of the
strain matrix, and a value in each of the up to ``snapshot_limit`` (200) kept field
snapshots; in 3D the sparse Cholesky factor of the stiffness adds its fill (``n^(4/3)``,
:func:`partfrac.solvers.linear.predicted_factor_bytes`'s model, restated here so that the
geometry layer imports no solver). The number of struts is known only once the network is
built, so it is estimated from the particles: :data:`STRUTS_PER_NODE` per particle (the
paper's gradation) and 3 per node of a hybrid beam's triangular truss.

Calibration (peak resident memory, ``/usr/bin/time -v``, seed 0, whole runs to 10 % of the
peak unless said): 2D 1A (307 struts) 134 MB, 2A (1 294) 137 MB, 3A (5 388) 180 MB: 123 MB
of interpreter and libraries and 10.6 kB per strut; 3D, 600 spheres of 5 mm (2 982 struts)
169 MB, 1A (12 660 struts, 7 252 free DOF) 448 MB, 2A (113 512 struts) 2.75 GB, 3A (962 933
struts, 520 617 free DOF) 13.6 GB over its first 3 730 steps (``BENCHMARKS.md``). The
per-strut cost of 3D runs falls with their size (28.8 kB at 1A, 23.5 kB at 2A, 14 kB at 3A:
the kink-space matrices of small specimens weigh more), so the estimate takes the cost at
3A, :data:`BYTES_PER_STRUT` ``[3] = 14 kB``: the measured peaks above are 0.9 to 1.5 times
the estimates (:data:`MEASURED_RANGE`). That is good enough for what the estimate is for:
refusing, in well under a second, a run that cannot fit at all (10⁸ particles, a beam a
kilometre long, a truss of 1 µm spacing), while 3D 3A (estimated at 15.3 GB) passes on a
machine with 24 GB.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

from partfrac.errors import PartfracError

__all__ = [
    "BASE_BYTES",
    "BYTES_PER_STRUT",
    "MEASURED_RANGE",
    "STRUTS_PER_NODE",
    "SizeError",
    "WorkEstimate",
    "check_work",
    "estimate_work",
    "memory_available",
]

#: Interpreter, numpy/scipy/matplotlib/h5py and the compiled kernels, bytes (2D 1A: 134 MB).
BASE_BYTES = 125e6
#: Peak bytes per strut of a whole run, by dimension (module doc).
BYTES_PER_STRUT = {2: 12e3, 3: 14e3}
#: Struts per particle of the paper's gradations (2D 3A: 2.45; 3D 3A: 5.19).
STRUTS_PER_NODE = {2: 2.5, 3: 5.2}
#: Struts per node of a triangular truss (6 neighbours, each strut shared by two).
STRUTS_PER_TRUSS_NODE = 3.0
#: Bytes per particle while packing (centres, cell grids, k-d trees), and of the coverage
#: mask of a class that needs it: at most 2^27 voxels of one byte, counted as at most
#: PACKING_MASK_PER_PARTICLE voxels per particle.
PACKING_BYTES_PER_PARTICLE = 300.0
PACKING_MASK_BYTES = float(1 << 27)
PACKING_MASK_PER_PARTICLE = 1000.0
#: 3D factor fill: ``BYTES_PER_ENTRY · (3 n^(4/3) + 25 n)`` bytes for n free DOF.
FACTOR_BYTES_PER_ENTRY = 8.0 * 1.4
FACTOR_FILL = (3.0, 25.0)
#: Measured peak / estimate over the calibration runs (module doc).
MEASURED_RANGE = (0.9, 1.5)

_GB = 1e9


class SizeError(PartfracError, ValueError):
    """A run whose estimated memory exceeds what it may take.

    Attributes
    ----------
    estimate
        The :class:`WorkEstimate`.
    limit
        The bytes it was compared with.
    """

    def __init__(self, message: str, estimate: WorkEstimate, limit: float) -> None:
        super().__init__(message)
        self.estimate = estimate
        self.limit = limit


@dataclass(frozen=True)
class WorkEstimate:
    """The size of a run, estimated before packing.

    Attributes
    ----------
    dim
        2 or 3.
    n_packed
        Particles packed (a beam packs its whole box even where a truss replaces them).
    n_nodes
        Nodes of the network: particles kept and truss nodes.
    n_struts
        Struts (estimated).
    n_dof
        Degrees of freedom, ``dim · n_nodes``.
    bytes
        Peak resident memory, bytes (module doc).
    """

    dim: int
    n_packed: float
    n_nodes: float
    n_struts: float
    n_dof: float
    bytes: float

    def describe(self) -> str:
        """``about 85.3 GB (1.43e+06 particles packed, ... struts, ... DOF)``."""
        return (
            f"about {_gb(self.bytes)} ({_n(self.n_packed)} particles packed, "
            f"{_n(self.n_nodes)} nodes, {_n(self.n_struts)} struts, {_n(self.n_dof)} DOF; "
            f"measured peaks were {MEASURED_RANGE[0]:g}-{MEASURED_RANGE[1]:g} x such "
            "estimates)"
        )


def _n(x: float) -> str:
    return f"{x:.0f}" if x < 1e6 else f"{x:.3g}"


def _gb(b: float) -> str:
    return f"{b / _GB:.3g} GB"


def estimate_work(
    dim: int, n_packed: float, n_particles: float | None = None, n_truss: float = 0.0
) -> WorkEstimate:
    """The memory of a run of ``n_particles`` particles and ``n_truss`` truss nodes.

    Parameters
    ----------
    dim
        2 or 3.
    n_packed
        Particles packed by random sequential addition.
    n_particles
        Particles kept in the network (default ``n_packed``).
    n_truss
        Nodes of a hybrid beam's elastic truss (2D).

    Returns
    -------
    WorkEstimate
        Counts and peak bytes: :data:`BASE_BYTES`, :data:`BYTES_PER_STRUT` per strut, in 3D
        the factor's fill, and the packing's arrays, whichever is larger of packing and run.
    """
    if dim not in (2, 3):
        raise ValueError(f"dim: expected 2 or 3, got {dim!r}")
    n_packed = float(n_packed)
    kept = n_packed if n_particles is None else float(n_particles)
    n_truss = float(n_truss)
    nodes = kept + n_truss
    struts = STRUTS_PER_NODE[dim] * kept + STRUTS_PER_TRUSS_NODE * n_truss
    dof = dim * nodes
    run = BASE_BYTES + BYTES_PER_STRUT[dim] * struts
    if dim == 3:
        a, b = FACTOR_FILL
        run += FACTOR_BYTES_PER_ENTRY * (a * dof ** (4.0 / 3.0) + b * dof)
    packing = BASE_BYTES + PACKING_BYTES_PER_PARTICLE * n_packed
    packing += min(PACKING_MASK_BYTES, PACKING_MASK_PER_PARTICLE * n_packed)
    return WorkEstimate(dim, n_packed, nodes, struts, dof, max(run, packing))


def _meminfo_available(path: Path = Path("/proc/meminfo")) -> float | None:
    try:
        with open(path, encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except (OSError, ValueError, IndexError):
        return None
    return None


def _cgroup_room(root: Path = Path("/sys/fs/cgroup")) -> float | None:
    """What a cgroup v2 memory limit leaves (``memory.max - memory.current``), or None."""
    try:
        limit = (root / "memory.max").read_text(encoding="ascii").strip()
        if limit == "max":
            return None
        used = (root / "memory.current").read_text(encoding="ascii").strip()
        return max(float(limit) - float(used), 0.0)
    except (OSError, ValueError):
        return None


def memory_available() -> float:
    """Bytes of memory available to a new run now: ``MemAvailable`` of ``/proc/meminfo``
    (elsewhere the free physical pages), less if a cgroup limit leaves less."""
    available = _meminfo_available()
    if available is None:  # pragma: no cover - not Linux
        try:
            available = float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
        except (OSError, ValueError, AttributeError):
            return math.inf
    room = _cgroup_room()
    return available if room is None else min(available, room)


def check_work(
    estimate: WorkEstimate,
    *,
    max_memory: float | None = None,
    available: float | None = None,
    setting: str = "--max-memory",
) -> float:
    """Refuse a run whose estimate exceeds the memory it may take.

    Parameters
    ----------
    estimate
        From :func:`estimate_work`.
    max_memory
        The memory the run may take, GB (the user's override, above or below what is
        available); default: the memory available.
    available
        The memory available, bytes (default :func:`memory_available`); used when
        ``max_memory`` is None.
    setting
        The flag or run-file key that sets ``max_memory`` (GB), for the message.

    Returns
    -------
    float
        The limit compared with, bytes.

    Raises
    ------
    SizeError
        (a ``ValueError``) with the estimate, the limit and the margin, if it does not fit.
    """
    if max_memory is not None:
        limit, what = float(max_memory) * _GB, f"the {max_memory:g} GB allowed by {setting}"
    else:
        limit = memory_available() if available is None else float(available)
        what = f"the {_gb(limit)} of memory available (MemAvailable)"
    if estimate.bytes > limit:
        raise SizeError(
            f"the run would need {estimate.describe()}, {_gb(estimate.bytes - limit)} more than "
            f"{what}; refused before packing ({setting} GB allows more)",
            estimate,
            limit,
        )
    return limit

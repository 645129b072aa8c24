"""The layout of ``history.h5`` that its writer (:mod:`partfrac.io.history_h5`) and its reader
(:mod:`partfrac.io.history_reader`) share: the schema version, the stored columns and arrays
with their units, the names of the snapshot groups, and :class:`SavedRun`, a run read back.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from partfrac.geometry.particles import Particles
from partfrac.material.law import StrutLaw
from partfrac.network.struts import Network
from partfrac.results.history import STEP_COLUMNS, History
from partfrac.results.result import CurveView

__all__ = [
    "COUNT_COLUMNS",
    "LAW_FLOATS",
    "SCHEMA_VERSION",
    "SNAPSHOT_DIGITS",
    "STRUT_GEOMETRY",
    "SavedRun",
    "snapshot_name",
]

#: Version of the layout above; a reader refuses files with another one.
SCHEMA_VERSION = 2

#: Step columns that count things (stored as int64).
COUNT_COLUMNS: tuple[str, ...] = tuple(
    k for k in STEP_COLUMNS if k.startswith("n_") or k == "snapping"
)
#: Fewest digits of a snapshot group's step number.
SNAPSHOT_DIGITS = 6
#: The strut law's arrays of floats, with their units.
LAW_FLOATS: dict[str, str] = {
    "S": "N/mm",
    "S_a": "N/mm",
    "L_m": "mm",
    "A": "mm^2",
    "P_t": "N",
    "d_p": "mm",
    "d_f": "mm",
    "k_s": "N/mm",
}
#: The network's per-strut arrays, with their units.
STRUT_GEOMETRY: dict[str, str] = {"L_i": "mm", "L_j": "mm", "L_m": "mm", "area": "mm^2"}
FloatArray = NDArray[np.float64]


def snapshot_name(step: int, digits: int) -> str:
    """Name of the snapshot group of ``step``: ``step_`` and the step zero-padded."""
    return f"step_{step:0{digits}d}"


@dataclass
class SavedRun(CurveView):
    """A run read back from ``history.h5``; it reads like a
    :class:`~partfrac.results.result.Result` (without the solver objects).

    Attributes
    ----------
    history
        Step table (``column``, ``table``), ``state_changes``, ``states_at(step)`` and
        ``snapshots`` (with their ``damage`` in :attr:`damage`).
    status, message, parameters, config, counters
        How the run ended, its parameters, its resolved configuration (None if none) and its
        counters (factorizations, solves, wall time s, ...).
    particles
        The full generated configuration (mm); ``removed_ids`` those not in the mechanical
        system.
    network
        The strut network: every node's centre and radius (mm), truss nodes included,
        ``pairs``, ``node_ids``.
    is_truss
        Per node: True for a truss node of a hybrid beam, False for a particle.
    law
        The struts' law (stiffnesses N/mm, strengths N, elongations mm).
    node_sets, prescribed, pattern, n_particles_total, n_removed, description
        Of the loaded problem (:class:`~partfrac.loading.problem.Problem`).
    final_u, final_kappa
        Nodal displacements (mm, ``(n_nodes, dim)``) and strut history κ (mm) at the last
        step.
    pairs, node_ids, L_i, L_j, L_m, area
        The strut network's arrays (node indices, index of each node, lengths mm, areas mm²).
    damage
        Per snapshot step: dissipated energy / (G_f A) of each strut.
    schema_version, partfrac_version, seed
        Of the file (seed -1: no seed, own particles).
    """

    history: History
    status: str
    message: str
    parameters: dict[str, Any]
    config: dict[str, Any] | None
    counters: dict[str, float]
    particles: Particles
    removed_ids: NDArray[np.int64]
    network: Network
    is_truss: NDArray[np.bool_]
    law: StrutLaw
    node_sets: dict[str, NDArray[np.int64]]
    prescribed: NDArray[np.int64]
    pattern: FloatArray
    n_particles_total: int
    n_removed: int
    description: dict[str, Any]
    final_u: FloatArray
    final_kappa: FloatArray
    L_i: FloatArray
    L_j: FloatArray
    L_m: FloatArray
    area: FloatArray
    schema_version: int
    partfrac_version: str
    seed: int
    damage: dict[int, FloatArray] = field(default_factory=dict)
    _summary: dict[str, Any] = field(default_factory=dict, repr=False)

    @property
    def pairs(self) -> NDArray[np.int64]:
        return self.network.pairs

    @property
    def node_ids(self) -> NDArray[np.int64]:
        return self.network.node_ids

    def summary(self) -> dict[str, Any]:
        """The run's summary as written (the content of ``summary.json``)."""
        return dict(self._summary)

"""A loaded mechanical system: the network, its strut law, prescribed DOFs and the control."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from partfrac.material.law import StrutLaw
from partfrac.network.struts import Network

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Problem:
    """What the solvers need: a network, its law, and displacement boundary conditions.

    Prescribed DOFs follow ``u[prescribed] = λ · pattern``, where λ is the control (the
    load-point displacement in mm). The load is ``P = patternᵀ f[prescribed]`` with ``f = Bᵀ P``
    the nodal internal forces, so ``∫ P dλ`` is the external work exactly.

    Attributes
    ----------
    network, law
        The active network (after removal of under-connected particles) and its strut law.
    prescribed
        DOF indices (``dim·node + axis``) held or driven.
    pattern
        Displacement of each prescribed DOF per unit λ (mm/mm).
    node_sets
        Named node sets (e.g. ``left_grip``, ``right_grip``, ``pin``), node indices.
    n_removed
        Particles removed as under-connected (they stay in the geometry).
    removed_ids
        Their indices in the original particle system.
    """

    network: Network
    law: StrutLaw
    prescribed: IntArray
    pattern: FloatArray
    node_sets: dict[str, IntArray] = field(default_factory=dict)
    n_removed: int = 0
    removed_ids: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    n_particles_total: int = 0
    description: dict[str, object] = field(default_factory=dict)

    @property
    def n_dof(self) -> int:
        return self.network.n_dof

    @cached_property
    def free(self) -> IntArray:
        """Free DOF indices (the complement of ``prescribed``)."""
        mask = np.ones(self.n_dof, dtype=bool)
        mask[self.prescribed] = False
        return np.flatnonzero(mask)

    def load(self, nodal_force: FloatArray) -> float:
        """The load P (N) from nodal internal forces ``f = Bᵀ P`` (N)."""
        return float(self.pattern @ nodal_force[self.prescribed])

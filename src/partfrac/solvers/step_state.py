"""The finite-step driver's parts of a driver state (:class:`~partfrac.solvers.state.DriverState`
holds them as ``steps`` and ``factors``): its step control and its factors."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class StepControl:
    """The finite-step driver's own state (:mod:`partfrac.solvers.steps`): the load-point
    displacement at the first strength (mm), the step size over the nominal one, the
    halvings of the current step, whether steps of prescribed dissipation are on, the
    bursts of exact events taken, and the last increment (``last_dq``, mm; ``last_dlam``, mm;
    ``last_dD``, N·mm)."""

    u_first: float = 0.0
    step_scale: float = 1.0
    n_halvings: int = 0
    dissipation_control: bool = False
    n_bursts: int = 0
    last_dq: FloatArray = field(default_factory=lambda: np.zeros(0))
    last_dlam: float = 0.0
    last_dD: float = 0.0


@dataclass(frozen=True)
class StepFactors:
    """The finite-step driver's factors: the strut stiffnesses of its Newton factor
    ``step_k`` (N/mm; empty: none), and the live factor of its minimisations (``live_base``,
    N/mm: the slopes of its last fresh factorization; ``live_struts``, ``live_slopes`` (N/mm)
    and ``live_offsets``: the updates since; all empty: none; see
    :class:`~partfrac.solvers.live_factor.LiveFactorState`)."""

    step_k: FloatArray = field(default_factory=lambda: np.zeros(0))
    live_base: FloatArray = field(default_factory=lambda: np.zeros(0))
    live_struts: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    live_slopes: FloatArray = field(default_factory=lambda: np.zeros(0))
    live_offsets: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

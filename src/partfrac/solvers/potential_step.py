"""One finite step under load-point displacement control: the minimum of the step's potential.

At a prescribed load-point displacement ``λ`` a backward-Euler step's equilibrium is a
stationary point of the step's potential ``Π(q) = Σ ψ_e(Δ_e)``, ``Δ = Bf q + bc λ``
(:mod:`partfrac.solvers.step_law`). The step *minimises* it, by nonlinear conjugate gradients
(Polak–Ribière+, restarted where a direction does not descend) preconditioned by the
open-crack stiffness of the iterate's pieces (:class:`~partfrac.solvers.live_factor.LiveFactor`,
brought to them by rank updates at every iteration), each direction searched exactly over the
struts' knots. ``Π`` falls at every iteration, so the pieces cannot cycle, however many struts
change piece in the step; no complementarity machinery and no indefinite factor are needed.
The variational form of an incremental constitutive update is Ortiz & Stainier (1999).

A state on a branch that snaps back is a saddle of ``Π`` at fixed ``λ``, not a minimum: a
minimisation there goes to the lower branch at the same displacement (a jump, as in a
displacement-controlled test).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from partfrac.solvers.live_factor import LiveFactor
from partfrac.solvers.step_law import StepLaw

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class StepMinimum:
    """Where a step's minimisation ended.

    Attributes
    ----------
    q
        The free displacements, mm.
    converged
        Whether the residual met the tolerance within the iterations allowed.
    iterations
        Iterations taken (one solve each).
    residual
        ``‖Bfᵀ P‖`` over the force scale at the end (dimensionless).
    crossed
        Knots crossed by the line searches.
    """

    q: FloatArray
    converged: bool
    iterations: int
    residual: float
    crossed: int


def minimise_step(
    law: StepLaw,
    Bf: sp.csr_matrix,
    BfT: sp.csr_matrix,
    bc: FloatArray,
    q0: FloatArray,
    lam: float,
    factor: LiveFactor,
    *,
    tol: float,
    max_iterations: int,
    force_scale: float,
) -> StepMinimum:
    """Minimise the step's potential over the free displacements at the load-point
    displacement ``lam``.

    Parameters
    ----------
    law
        The step's law (the history of the step's start).
    Bf, BfT
        The struts' elongations per free displacement (struts × free DOFs) and its transpose.
    bc
        The struts' elongations per unit load-point displacement, mm/mm.
    q0
        The free displacements to start from, mm.
    lam
        The load-point displacement, mm.
    factor
        The preconditioner, brought to the iterate's pieces at every iteration.
    tol
        The step ends at ``‖Bfᵀ P‖ ≤ tol · max(|load|, force_scale)``.
    max_iterations
        Iterations allowed.
    force_scale
        A force, N (the largest strut strength): the residual's floor.
    """
    q = q0.copy()
    d = Bf @ q + bc * lam
    P = law.force(d)
    g = BfT @ P
    crossed = 0
    p: FloatArray | None = None
    z_old: FloatArray | None = None
    gz_old = 0.0
    res = np.inf
    for it in range(max_iterations + 1):
        scale = max(abs(float(bc @ P)), force_scale)
        res = float(np.linalg.norm(g)) / scale
        if res <= tol:
            return StepMinimum(q, True, it, res, crossed)
        if it == max_iterations:
            break
        factor.set(law.slope(d, None if p is None else Bf @ p))
        z = factor.solve(g)
        gz = float(g @ z)
        if p is None or z_old is None or gz_old <= 0.0:
            p = -z
        else:
            beta = max(0.0, float(g @ (z - z_old)) / gz_old)
            p = -z + beta * p
        g0 = float(g @ p)
        if g0 >= 0.0:  # not a descent direction: restart
            p = -z
            g0 = -gz
        if g0 >= 0.0:  # the preconditioned gradient does not descend: a singular factor
            break
        dd = Bf @ p
        line = law.line_search(d, dd, P, g0)
        if not np.isfinite(line.t):
            break
        crossed += line.crossed
        q = q + line.t * p
        d = d + line.t * dd
        P = law.force(d)
        g = BfT @ P
        z_old, gz_old = z, gz
    return StepMinimum(q, False, min(it, max_iterations), res, crossed)

"""The one-call layer: ``partfrac.run(partfrac.direct_tension("1A", seed=0))``."""

from __future__ import annotations

from typing import Any

from partfrac.results.result import Result
from partfrac.solvers.events import SolverOptions
from partfrac.solvers.run import solve
from partfrac.specimens.tension import Specimen, direct_tension


def run(
    specimen: Specimen,
    *,
    stop_fraction: float = 0.1,
    max_displacement: float | None = None,
    max_step: float | None = None,
    tol: float = 1e-10,
    allow_snapback: bool = True,
    **solver_options: Any,
) -> Result:
    """Load ``specimen`` under displacement control until the stop rule.

    Parameters
    ----------
    stop_fraction
        Stop after the peak when the load has fallen to this fraction of it.
    max_displacement
        Or stop at this load-point displacement, mm.
    max_step
        Largest displacement increment of a step, mm (default: steps end at events).
    tol
        Relative residual tolerance.
    allow_snapback
        Follow the equilibrium path through snapbacks (recorded with ``snapping = 1``).
    """
    options = SolverOptions(
        stop_fraction=stop_fraction,
        max_displacement=max_displacement,
        max_step=max_step,
        tol=tol,
        allow_snapback=allow_snapback,
        **solver_options,
    )
    return solve(specimen.problem, options, specimen.parameters)


__all__ = ["Result", "Specimen", "direct_tension", "run"]

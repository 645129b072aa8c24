"""Run a loaded problem with the displacement-controlled event-driven driver."""

from __future__ import annotations

import time
from typing import Any

from partfrac.loading.problem import Problem
from partfrac.results.result import Result
from partfrac.solvers.events import EventDriver, SolverOptions


def solve(
    problem: Problem, options: SolverOptions | None = None, parameters: dict[str, Any] | None = None
) -> Result:
    """Solve ``problem`` to the stop rule of ``options``; return the :class:`Result`."""
    options = SolverOptions() if options is None else options
    t0 = time.perf_counter()
    out = EventDriver(problem, options).run()
    wall = time.perf_counter() - t0
    params = dict(parameters or {})
    params.setdefault("depth", problem.description.get("depth", 1.0))
    params.setdefault("thickness", problem.description.get("thickness", 1.0))
    params.update(
        {
            "solver": "event-driven",
            "stop_fraction": options.stop_fraction,
            "max_displacement": options.max_displacement,
            "max_step": options.max_step,
            "tol": options.tol,
            "allow_snapback": options.allow_snapback,
        }
    )
    return Result(
        problem=problem,
        history=out.history,
        status=out.status,
        message=out.message,
        parameters=params,
        final_u=out.u.reshape(-1, problem.network.dim),
        final_kappa=out.kappa,
        counters={
            "n_factorizations": out.n_factorizations,
            "n_solves": out.n_solves,
            "n_releases": out.n_releases,
            "wall_time": wall,
        },
    )

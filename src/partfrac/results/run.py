"""Run a loaded problem with the driver its options name, chosen in one table.

A driver is a strategy behind one signature: ``make(problem, options)`` gives an object whose
``run(resume=, on_step=, checkpoint=, checkpoint_every=)`` returns a
:class:`~partfrac.solvers.state.RunOutcome` (the history, the final fields and a status).
:data:`DRIVERS` maps each ``SolverOptions.driver`` name to its :class:`DriverEntry` (the
factory and the method recorded as ``parameters.solver``); it is the only place that knows
the drivers, and :func:`register_driver` adds one without touching the others.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

from partfrac.loading.problem import Problem
from partfrac.results.result import Result
from partfrac.solvers.driver_check import STEP_CONTROLS, DriverChoiceError
from partfrac.solvers.events import EventDriver
from partfrac.solvers.options import SolverOptions
from partfrac.solvers.state import DriverState, RunOutcome
from partfrac.solvers.steps import StepDriver
from partfrac.solvers.threads import single_blas_thread

#: Hook called with the driver's state (after a step, or at a checkpoint).
StateHook = Callable[[DriverState], None]


class Driver(Protocol):
    """What a driver's factory makes: a run of one problem with one set of options."""

    def run(
        self,
        *,
        resume: DriverState | None = None,
        on_step: StateHook | None = None,
        checkpoint: StateHook | None = None,
        checkpoint_every: int = 50,
    ) -> RunOutcome:
        """Run to the stop rule (see :meth:`partfrac.solvers.events.EventDriver.run`)."""
        ...


@dataclass(frozen=True)
class DriverEntry:
    """One driver of :data:`DRIVERS`: its factory ``make(problem, options)`` and the method
    it follows, recorded as ``parameters.solver`` beside ``parameters.driver``."""

    make: Callable[[Problem, SolverOptions], Driver]
    solver: str


#: The driver of each ``SolverOptions.driver`` name.
DRIVERS: dict[str, DriverEntry] = {
    "events": DriverEntry(EventDriver, "event-driven"),
    "steps": DriverEntry(StepDriver, "finite-step"),
}


class _SolverNames(Mapping[str, str]):
    """The method of each driver of :data:`DRIVERS`, read from the table at each look-up."""

    def __getitem__(self, name: str) -> str:
        return DRIVERS[name].solver

    def __iter__(self) -> Iterator[str]:
        return iter(DRIVERS)

    def __len__(self) -> int:
        return len(DRIVERS)


#: The method each driver follows, recorded as ``parameters.solver`` beside
#: ``parameters.driver`` (a view of :data:`DRIVERS`).
SOLVER_OF_DRIVER: Mapping[str, str] = _SolverNames()


def register_driver(
    name: str, make: Callable[[Problem, SolverOptions], Driver], solver: str
) -> None:
    """Add the driver ``name`` to :data:`DRIVERS` (or replace it): runs with
    ``SolverOptions(driver=name)`` are then made by ``make(problem, options)``, and record
    ``solver`` as the method they follow."""
    if not isinstance(name, str) or not name:
        raise DriverChoiceError(f"driver: expected a non-empty name, got {name!r}")
    DRIVERS[name] = DriverEntry(make, solver)


def driver_entry(name: str) -> DriverEntry:
    """The entry of :data:`DRIVERS` named ``name``.

    Raises
    ------
    DriverChoiceError
        No driver of that name.
    """
    entry = DRIVERS.get(name)
    if entry is None:
        names = ", ".join(repr(n) for n in DRIVERS)
        raise DriverChoiceError(f"driver: expected one of {names}, got {name!r}")
    return entry


#: Under ``driver="auto"`` a 3D network of at most this many particles runs on the exact
#: event driver, a larger one on the finite-step driver. 3D 1A has 2 609 (of 2 876 packed);
#: from there on the finite steps are the faster (3D 1A: 3.6 s against 17 s; 3D 2A: about 2
#: minutes against half an hour; BENCHMARKS.md), and up to 3D 1A's size the results stay
#: the exact driver's.
AUTO_EXACT_MAX_PARTICLES = 3000


@dataclass(frozen=True)
class DriverChoice:
    """The driver a run takes (a name of :data:`DRIVERS`) and why, in words (recorded as
    ``driver`` and ``driver_reason`` in the summary)."""

    name: str
    reason: str


def choose_driver(problem: Problem, options: SolverOptions) -> DriverChoice:
    """The driver of ``options.driver``, where ``auto`` is chosen by the network's dimension
    and size (:data:`AUTO_EXACT_MAX_PARTICLES`), and by what the finite-step driver can run
    (its controls, no brittle struts)."""
    if options.driver != "auto":
        return DriverChoice(options.driver, f"asked for: driver {options.driver!r}")
    net = problem.network
    n, limit = int(net.n_nodes), AUTO_EXACT_MAX_PARTICLES
    if net.dim == 2:
        return DriverChoice(
            "events", "auto: 2D, where the exact event driver is as fast as finite steps"
        )
    if n <= limit:
        return DriverChoice(
            "events", f"auto: 3D with {n} particles, at most {limit}: the exact event driver"
        )
    if options.control not in STEP_CONTROLS or problem.law.n_snapback:
        why = (
            f"control {options.control!r}"
            if options.control not in STEP_CONTROLS
            else f"{problem.law.n_snapback} brittle struts"
        )
        return DriverChoice(
            "events",
            f"auto: 3D with {n} particles, but the finite-step driver cannot run {why}: "
            "the exact event driver",
        )
    return DriverChoice(
        "steps",
        f"auto: 3D with {n} particles, more than {limit}: finite steps (their number does "
        "not grow with the size, the exact driver's events do)",
    )


def _finished(state: DriverState) -> RunOutcome:
    """The outcome of a state whose run had already ended (its final checkpoint): nothing is
    left to do, so the driver is not called (it would take one more step)."""
    hist = state.history
    hist.snapshots = state.snapshots.collect()
    return RunOutcome(
        history=hist,
        status=state.status,
        message=state.message,
        u=state.u,
        kappa=state.kappa,
        extra_dissipation=state.extra,
        n_factorizations=state.n_factorizations,
        n_solves=state.n_solves,
        n_releases=state.n_releases,
        stats={
            "peak_load": state.P_peak,
            "u_at_peak": state.u_peak,
            "step_at_peak": float(state.step_peak),
        },
    )


def solve(
    problem: Problem,
    options: SolverOptions | None = None,
    parameters: dict[str, Any] | None = None,
    *,
    on_step: StateHook | None = None,
    checkpoint: StateHook | None = None,
    checkpoint_every: int = 50,
    resume: DriverState | None = None,
) -> Result:
    """Solve ``problem`` to the stop rule of ``options``; return the :class:`Result`.

    Parameters
    ----------
    problem, options, parameters
        The loaded system, the driver's options and the parameters recorded in the result.
    on_step
        Called with the :class:`~partfrac.solvers.state.DriverState` after every step
        (progress display).
    checkpoint
        Called with the state every ``checkpoint_every`` steps and once at the end (a
        checkpoint writer, see :mod:`partfrac.io.checkpoint`).
    resume
        A saved state of the same problem and options: go on from it. The result equals
        that of an uninterrupted run. A state whose run had already ended (status other
        than ``running``) is turned into its result directly.
    """
    options = SolverOptions() if options is None else options
    choice = choose_driver(problem, options)
    asked = options.driver
    if choice.name != options.driver:
        options = dataclasses.replace(options, driver=choice.name)
    t0 = time.perf_counter()
    if resume is not None and resume.status != "running":
        out = _finished(resume)
    else:
        make = driver_entry(options.driver).make
        with single_blas_thread():  # the same result whatever the thread count
            out = make(problem, options).run(
                resume=resume,
                on_step=on_step,
                checkpoint=checkpoint,
                checkpoint_every=checkpoint_every,
            )
    wall = time.perf_counter() - t0
    params = dict(parameters or {})
    params.setdefault("depth", problem.description.get("depth", 1.0))
    params.setdefault("thickness", problem.description.get("thickness", 1.0))
    params.update(
        {
            # the method of the driver that ran, and its name in SolverOptions.driver
            "solver": driver_entry(options.driver).solver,
            "driver": options.driver,
            "driver_asked": asked,
            "driver_reason": choice.reason,
            "stop_fraction": options.stop_fraction,
            "max_displacement": options.max_displacement,
            "max_step": options.max_step,
            "tol": options.tol,
            "allow_snapback": options.allow_snapback,
            "control": options.control,
            # every field of the solution path's tuning (SolverOptions.tuning)
            "tuning": options.tuning.as_dict(),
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
            **{
                k: out.stats[k]
                for k in (
                    "face_increments",
                    "lcp_increments",
                    "face_active_increments",
                    "face_unstable_increments",
                    "face_columns_ahead",
                    "face_columns_ahead_used",
                )
                if k in out.stats
            },
        },
    )

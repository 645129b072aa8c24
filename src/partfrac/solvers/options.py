"""The drivers' options: :class:`SolverOptions`, and the :class:`Tuning` they carry.

``SolverOptions`` holds the choices a user makes (stop rule, tolerance, driver, control,
linear solver); its ``tuning`` field (:class:`~partfrac.solvers.tuning.Tuning`) holds the
thresholds and switches of the solution path, recorded with every result.
"""

from __future__ import annotations

from dataclasses import dataclass

from partfrac.solvers.driver_check import check_control
from partfrac.solvers.fused import COMPILED_MODES
from partfrac.solvers.fused import available as fused_available
from partfrac.solvers.linear import resolve_method
from partfrac.solvers.tuning import DEFAULT_TUNING, Tuning, TuningError


@dataclass(frozen=True)
class SolverOptions:
    """Options of the displacement-controlled event-driven driver.

    Parameters
    ----------
    stop_fraction
        Stop after the peak once the load has fallen to this fraction of it, in (0, 1).
    max_displacement
        Stop when the control reaches this displacement, mm (None: no limit).
    max_step
        Largest control increment of one step, mm (None: steps end only at events).
    tol
        Relative equilibrium residual accepted at the end of a step (residual norm over the
        larger of the load and the strongest strut's strength).
    max_steps
        Give up after this many steps (status ``max_steps``).
    snapshot_limit
        Field snapshots kept (evenly thinned), besides the peak and the last step.
    allow_snapback
        Follow the path through snapbacks (see module doc); if false, stop there.
    linear
        ``lowrank`` (one factor reused through low-rank changes, the default) or ``direct``
        (factor at every event: the slow reference), see :mod:`partfrac.solvers.low_rank_tangent`.
    max_rank
        Low-rank path: refactor once this many struts differ from the factored reference.
    factorization
        Sparse factorization: ``auto`` (CHOLMOD when installed, else SuperLU), ``cholmod``,
        ``superlu`` (see :mod:`partfrac.solvers.linear`).
    control
        The driver (see the module doc): ``path`` (the default: load-point displacement,
        event by event, following snapbacks under indirect control of the softening struts'
        opening), ``displacement`` (load-point displacement only: stops with status
        ``snapback`` where the path turns back, as a displacement-controlled machine would
        jump), or the name of one of the problem's gauges (e.g. ``cmod``): indirect control
        of that gauge's opening, which must increase along the whole path.
    driver
        ``auto`` (the default: the exact event driver for 2D and for 3D networks of at most
        ``partfrac.results.run.AUTO_EXACT_MAX_PARTICLES`` particles, the finite-step driver
        above where it can run them; the run records which and why), ``events`` (exact, one
        step per strut event) or ``steps`` (finite steps, each the minimum of the step's
        potential, many strut changes per step: for large 3D networks, see
        :mod:`partfrac.solvers.steps`; control ``path`` or ``displacement`` only, see
        :mod:`partfrac.solvers.driver_check`).
    step_energy
        ``steps`` driver: energy dissipated per step, N·mm (None: the fracture energy of the
        struts crossing the middle cross-section over ``steps_per_crack``).
    steps_per_crack
        ``steps`` driver: steps to dissipate the fracture energy of one cross-section (the
        default step size; more steps, smaller discretisation error).
    allow_jumps
        Where no quasi-static increment exists at all (the equilibrium path ends: the
        structure would snap dynamically), jump at fixed control to a stable equilibrium of
        lower energy and go on; the energy released is recorded (``jump_energy``). If false,
        stop there with status ``no_increment``.
    face_guess
        ``auto`` (the default: on where the low-rank tangent applies its kink columns through
        the factor, i.e. every 3D specimen), ``on`` or ``off``. The
        fast path of an increment (:meth:`EventDriver._face_increment`): guess each kink
        strut's side from the way it was moving, solve once with the tangent of that face
        (:class:`~partfrac.solvers.face_tangent.FaceTangent`), flip the kinks whose rates
        contradict the guess, and fall back to the kink-space complementarity problem only
        where that does not give a consistent face with a positive definite tangent (or one
        negative eigenvalue and a snapback).
    compiled
        ``auto`` (the default: where numba is installed and the network has at least
        ``tuning.fused_min_struts`` = 10 000 struts, as every 3D paper specimen), ``on`` or
        ``off``: the per-strut passes of each event (branches and tangents, event times,
        history and forces, kinks, states) as compiled loops (:mod:`partfrac.solvers.fused`)
        instead of numpy array passes. The same values bit for bit; ``on`` without numba is
        an error.
    tuning
        The solution path's thresholds and switches (:class:`~partfrac.solvers.tuning.Tuning`:
        when factors are reused, how solves are blocked, the fast path's and the step
        driver's budgets); recorded with the result. The default reproduces partfrac's
        results; a changed one may change a run's last bits or its cost, not its model.
    """

    stop_fraction: float = 0.1
    max_displacement: float | None = None
    max_step: float | None = None
    tol: float = 1e-10
    max_steps: int = 200_000
    snapshot_limit: int = 200
    allow_snapback: bool = True
    linear: str = "lowrank"
    max_rank: int = 48
    factorization: str = "auto"
    control: str = "path"
    allow_jumps: bool = True
    face_guess: str = "auto"
    driver: str = "auto"
    step_energy: float | None = None
    steps_per_crack: float = 50.0
    compiled: str = "auto"
    tuning: Tuning = DEFAULT_TUNING

    def __post_init__(self) -> None:
        if not isinstance(self.tuning, Tuning):
            raise TuningError(
                "tuning: expected a partfrac.solvers.options.Tuning, "
                f"got {type(self.tuning).__name__} {self.tuning!r}"
            )
        if not isinstance(self.driver, str) or not self.driver:
            # the names are those of partfrac.results.run.DRIVERS, checked when a run starts
            raise ValueError(f"driver: expected a driver's name, got {self.driver!r}")
        if self.step_energy is not None and not (self.step_energy > 0):
            raise ValueError(
                "step_energy: expected a positive energy per step in N·mm or None, "
                f"got {self.step_energy!r}"
            )
        if not (self.steps_per_crack >= 1):
            raise ValueError(
                f"steps_per_crack: expected a step count >= 1, got {self.steps_per_crack!r}"
            )
        if not (isinstance(self.control, str) and self.control):
            raise ValueError(
                "control: expected 'path', 'displacement' or a gauge name such as 'cmod', "
                f"got {self.control!r}"
            )
        check_control(self.driver, self.control)
        if not (0.0 < self.stop_fraction < 1.0):
            raise ValueError(
                f"stop_fraction: expected a fraction in (0, 1), got {self.stop_fraction!r}"
            )
        if self.max_displacement is not None and not (self.max_displacement > 0):
            raise ValueError(
                "max_displacement: expected a positive displacement in mm or None, "
                f"got {self.max_displacement!r}"
            )
        if self.max_step is not None and not (self.max_step > 0):
            raise ValueError(
                f"max_step: expected a positive increment in mm or None, got {self.max_step!r}"
            )
        if not (0.0 < self.tol < 1e-2):
            raise ValueError(f"tol: expected a relative tolerance in (0, 1e-2), got {self.tol!r}")
        if self.face_guess not in ("auto", "on", "off"):
            raise ValueError(f"face_guess: expected 'auto', 'on' or 'off', got {self.face_guess!r}")
        if self.compiled not in COMPILED_MODES:
            raise ValueError(
                f"compiled: expected one of {', '.join(COMPILED_MODES)}, got {self.compiled!r}"
            )
        if self.compiled == "on" and not fused_available():
            raise ValueError(
                "compiled: 'on' needs numba (pip install 'partfrac[fast]'), which is not "
                "installed; use 'auto' or 'off'"
            )
        if self.linear not in ("lowrank", "direct"):
            raise ValueError(f"linear: expected 'lowrank' or 'direct', got {self.linear!r}")
        resolve_method(self.factorization)
        if self.max_steps < 1:
            raise ValueError(f"max_steps: expected a positive count, got {self.max_steps!r}")


__all__ = ["DEFAULT_TUNING", "SolverOptions", "Tuning", "TuningError"]

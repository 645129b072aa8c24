"""Which driver can solve which problem: the refusals made before a run starts.

The event driver (:mod:`partfrac.solvers.events`) solves every problem partfrac builds. The
finite-step driver (:mod:`partfrac.solvers.steps`) controls the load-point displacement or
the dissipated energy only, so it has no gauge control (``opening``, ``cmod``), and it has
no treatment of brittle struts (whose own law snaps back, Δ_f ≤ Δ_p, see
:mod:`partfrac.material.law`). The control is known with the options
(:class:`~partfrac.solvers.events.SolverOptions` checks it); the struts' laws once the
network is built, before anything is solved (:func:`check_law`).
"""

from __future__ import annotations

from partfrac.errors import PartfracError
from partfrac.material.law import StrutLaw

__all__ = ["DriverChoiceError", "STEP_CONTROLS", "check_control", "check_law"]

#: The controls of the finite-step driver.
STEP_CONTROLS = ("path", "displacement")


class DriverChoiceError(PartfracError, ValueError):
    """A driver asked for a control or a problem it cannot solve."""


def check_control(driver: str, control: str) -> None:
    """Refuse a control the driver ``driver`` (``events`` or ``steps``) does not have.

    Raises
    ------
    DriverChoiceError
        ``steps`` with a control other than ``path`` and ``displacement``.
    """
    if driver == "steps" and control not in STEP_CONTROLS:
        raise DriverChoiceError(
            "driver: 'steps' controls the load-point displacement or the dissipation only "
            f"(control 'path' or 'displacement'), got control {control!r}; the 'events' "
            "driver controls a gauge"
        )


def check_law(driver: str, law: StrutLaw) -> None:
    """Refuse struts the driver ``driver`` cannot follow.

    Raises
    ------
    DriverChoiceError
        ``steps`` with struts whose own law snaps back (brittle struts).
    """
    if driver == "steps" and law.n_snapback:
        raise DriverChoiceError(
            f"driver: 'steps' cannot release the {law.n_snapback} of {law.n_struts} struts "
            "whose own law snaps back (Δ_f = 2 G_f / f_t not above the elastic elongation "
            "Δ_p = P_t / S: a small G_f or a compliant aggregate); the 'events' driver "
            "releases them"
        )

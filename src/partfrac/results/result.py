"""The result of a run: the history, how it ended, and the summary users and checks read.

:class:`Result` also prints as a few lines (:meth:`Result.__repr__`: specimen, counts, steps,
peak, status) and exports its step table (:meth:`Result.to_dataframe`, through pandas when
it is installed).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from partfrac.errors import PartfracError
from partfrac.loading.problem import Problem
from partfrac.results.history import History

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["CurveView", "MissingDependencyError", "Result"]

FloatArray = NDArray[np.float64]


class MissingDependencyError(PartfracError, ImportError):
    """An optional package a partfrac feature needs is not installed; the message names the
    package and the ``pip install`` line of the extra that brings it."""


class CurveView:
    """The load–displacement curve of anything with a ``history`` (a run, or one read back)."""

    history: History

    @property
    def u(self) -> FloatArray:
        """Load-point displacement of each step, mm."""
        return self.history.column("u")

    @property
    def P(self) -> FloatArray:
        """Load of each step, N."""
        return self.history.column("P")

    @property
    def peak_index(self) -> int:
        return int(np.argmax(self.P)) if self.history.n_steps else 0

    @property
    def peak_load(self) -> float:
        """Largest load P_u, N."""
        return float(self.P[self.peak_index]) if self.history.n_steps else 0.0

    @property
    def u_at_peak(self) -> float:
        """Load-point displacement at the peak load, mm."""
        return float(self.u[self.peak_index]) if self.history.n_steps else 0.0


#: Descriptors of the loaded specimen copied into the summary when the problem has them (a
#: notched beam: struts severed by the notch, under-connected particles removed within
#: 2 β r_max of the mid-span line x = L/2, whether the ends are an elastic truss).
_SPECIMEN_KEYS = ("n_severed", "n_removed_near_notch", "hybrid")


@dataclass(repr=False)
class Result(CurveView):
    """A finished (or stopped) run.

    Attributes
    ----------
    problem
        The loaded system that was solved.
    history
        Steps, strut-state changes and field snapshots.
    status
        ``completed`` (stop rule reached), or why it stopped (``no_increment``, ``max_steps``,
        ``linear``, ``stalled``).
    message
        One line saying why it stopped.
    parameters
        Every parameter of the run (specimen, seed, material, solver options).
    final_u, final_kappa
        Nodal displacements (mm, ``(n, dim)``) and strut history κ (mm) at the last step.
    counters
        Factorizations, solves, released brittle struts, wall time (s).
    """

    problem: Problem
    history: History
    status: str
    message: str
    parameters: dict[str, Any]
    final_u: FloatArray
    final_kappa: FloatArray
    counters: dict[str, float] = field(default_factory=dict)

    def __repr__(self) -> str:
        """A few lines: specimen, particle, truss-node and strut counts, steps, the peak load
        (N) and the displacement at it (mm), σ_N (MPa) and how the run ended."""
        problem = self.problem
        net = problem.network
        truss = problem.node_sets.get("truss")
        n_truss = 0 if truss is None else int(np.size(truss))
        name = self.parameters.get("specimen", "specimen")
        return (
            f"Result(specimen={name!r}, {net.dim}D, status={self.status!r}\n"
            f"  particles: {net.n_nodes - n_truss} active of {problem.n_particles_total} "
            f"({problem.n_removed} removed), truss nodes: {n_truss}, struts: {net.n_struts}\n"
            f"  steps: {self.history.n_steps}, peak load P_u = {self.peak_load:.6g} N at "
            f"u = {self.u_at_peak:.6g} mm (step {self.peak_index}), "
            f"sigma_N = {self.sigma_N:.6g} MPa\n"
            f"  message: {self.message})"
        )

    def to_dataframe(self) -> pd.DataFrame:
        """The step table as a pandas DataFrame: one row per step (index ``step``), one column
        per history column, in :attr:`History.columns` order, the values exactly those of
        ``history.rows`` (float64).

        Units (also in ``DataFrame.attrs["units"]``, by column): ``u`` and gauges such as
        ``cmod`` mm; ``P`` N; ``external_work``, ``elastic_energy``, ``dissipated_energy``,
        ``snap_energy``, ``jump_energy`` N·mm; ``energy_balance_error`` and ``residual``
        relative (1); the counts ``n_events``, ``n_factorizations``, ``n_solves``,
        ``n_elastic``, ``n_softening``, ``n_unloading``, ``n_open`` and the flag ``snapping``
        (1 on a snapback or jump) plain numbers (see
        :data:`partfrac.results.history.STEP_COLUMNS`).

        Raises
        ------
        MissingDependencyError
            If pandas is not installed (an ImportError; the message gives
            ``pip install "partfrac[dataframe]"``).
        """
        try:
            import pandas as pd
        except ImportError as exc:
            raise MissingDependencyError(
                "Result.to_dataframe needs pandas, which is not installed: "
                'pip install "partfrac[dataframe]" (or pip install "pandas>=2")'
            ) from exc
        h = self.history
        frame = pd.DataFrame(
            {name: h.column(name) for name in h.columns},
            index=pd.RangeIndex(h.n_steps, name="step"),
        )
        frame.attrs["units"] = {name: h.unit(name) for name in h.columns}
        return frame

    @property
    def sigma_N(self) -> float:
        """Nominal strength P_u / (b d) (2D) or P_u over the box's y × z section (3D, d × d
        for a paper prism), MPa."""
        box = self.problem.network.particles.box
        if box.dim == 3:
            return self.peak_load / float(box.lengths[1] * box.lengths[2])
        d = float(self.parameters["depth"])
        b = float(self.parameters.get("thickness", 1.0))
        return self.peak_load / (b * d)

    def summary(self) -> dict[str, Any]:
        """The summary written to ``summary.json``: counts, peak, energies, status, parameters.

        For each gauge of the problem (a beam's ``cmod``) also ``<gauge>_at_peak`` and
        ``final_<gauge>`` (mm); for a notched beam also ``n_severed``, ``n_removed_near_notch``
        and ``hybrid``."""
        h = self.history
        last = h.n_steps - 1
        law = self.problem.law
        err = h.column("energy_balance_error")
        k = self.peak_index
        gauges: dict[str, float] = {}
        for name in h.gauges:  # e.g. cmod_at_peak, final_cmod (mm)
            values = h.column(name)
            gauges[f"{name}_at_peak"] = float(values[k]) if h.n_steps else 0.0
            gauges[f"final_{name}"] = float(values[last]) if h.n_steps else 0.0
        desc = self.problem.description
        specimen = {key: desc[key] for key in _SPECIMEN_KEYS if key in desc}
        return {
            "status": self.status,
            "message": self.message,
            "n_particles": int(self.problem.n_particles_total),
            "n_active_particles": int(self.problem.network.n_nodes),
            "n_removed": int(self.problem.n_removed),
            "n_struts": int(self.problem.network.n_struts),
            "n_snapback_struts": int(law.n_snapback),
            "n_steps": int(h.n_steps),
            "peak_load": self.peak_load,
            "u_at_peak": self.u_at_peak,
            **gauges,
            "sigma_N": self.sigma_N,
            **specimen,
            "final_u": float(h.column("u")[last]),
            "final_load": float(h.column("P")[last]),
            "external_work": float(h.column("external_work")[last]),
            "elastic_energy": float(h.column("elastic_energy")[last]),
            "dissipated_energy": float(h.column("dissipated_energy")[last]),
            "snap_energy": float(h.column("snap_energy")[last]),
            "energy_balance_error": float(err[last]),
            "max_energy_balance_error": float(np.abs(err).max()) if err.size else 0.0,
            "max_residual": float(h.column("residual").max()),
            "n_open_struts": int(h.column("n_open")[last]),
            "n_factorizations": int(self.counters.get("n_factorizations", 0)),
            "n_solves": int(self.counters.get("n_solves", 0)),
            "n_released_struts": int(self.counters.get("n_releases", 0)),
            "wall_time_s": float(self.counters.get("wall_time", 0.0)),
            "seed": self.parameters.get("seed"),
            "driver": self.parameters.get("driver"),
            "driver_reason": self.parameters.get("driver_reason"),
            "parameters": dict(self.parameters),
            "units": {
                "length": "mm",
                "force": "N",
                "stress": "MPa",
                "energy": "N*mm",
                "fracture_energy": "N/mm",
            },
        }

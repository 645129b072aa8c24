"""The step records of a run (defined where the solvers emit them, read here downstream).

See :mod:`partfrac.solvers.records`: one row per converged step (:data:`STEP_COLUMNS`), the
strut-state changes and the field snapshots, gathered in a :class:`History`.
"""

from partfrac.solvers.records import STEP_COLUMNS, History, Snapshot, StrutState

__all__ = ["STEP_COLUMNS", "History", "Snapshot", "StrutState"]

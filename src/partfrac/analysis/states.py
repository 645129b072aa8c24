"""Strut states at any step (SPEC §6): elastic, softening, unloading, open.

Classification of a strut with elongation Δ, history κ (the largest elongation reached, mm)
and the sign of its elongation rate, against its law's peak elongation Δ_p and full
opening Δ_f (mm):

* **elastic**: κ ≤ Δ_p (never softened);
* **open**: κ ≥ Δ_f (a fully formed crack, no tension);
* **softening**: on the envelope (Δ ≥ κ) and not unloading (rate ≥ 0);
* **unloading**: otherwise (has softened, now below the envelope or moving off it).

The codes are those of :class:`partfrac.results.history.StrutState` (0, 1, 2, 3). The run's
history records the state of every strut at every step (:func:`states_at`), decided by the
solver from the branch its last increment was on; :func:`classify` is the same rule as a pure
function of raw arrays.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from partfrac.results.history import History, Snapshot, StrutState

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

__all__ = ["StateCounts", "classify", "snapshot_at", "state_counts", "states_at"]


class _Law(Protocol):
    d_p: FloatArray
    d_f: FloatArray


@dataclass(frozen=True)
class StateCounts:
    """Number of struts in each state at each step (from the history's step table).

    Attributes
    ----------
    step
        Step index.
    u, P
        Load-point displacement (mm) and load (N) of the step.
    elastic, softening, unloading, open
        Counts per state.
    """

    step: IntArray
    u: FloatArray
    P: FloatArray
    elastic: IntArray
    softening: IntArray
    unloading: IntArray
    open: IntArray

    def as_array(self) -> IntArray:
        """``(n_steps, 4)`` counts in :class:`StrutState` order."""
        return np.column_stack([self.elastic, self.softening, self.unloading, self.open])


def state_counts(history: History) -> StateCounts:
    """Per-step counts of struts in each state, read from the columns of ``history``."""
    col = history.column
    return StateCounts(
        step=np.arange(history.n_steps, dtype=np.int64),
        u=col("u"),
        P=col("P"),
        elastic=col("n_elastic").astype(np.int64),
        softening=col("n_softening").astype(np.int64),
        unloading=col("n_unloading").astype(np.int64),
        open=col("n_open").astype(np.int64),
    )


def _step_index(history: History, step: int) -> int:
    if not isinstance(step, int | np.integer) or isinstance(step, bool):
        raise TypeError(f"step: expected an integer step index, got {type(step)!r}")
    n = history.n_steps
    if not -n <= step < n:
        raise ValueError(f"step: expected a step in [{-n}, {n}), got {step}")
    return int(step) + n if step < 0 else int(step)


def states_at(history: History, step: int) -> NDArray[np.int8]:
    """Every strut's :class:`StrutState` code at ``step`` (negative counts from the end)."""
    return history.states_at(_step_index(history, step))


def snapshot_at(history: History, step: int) -> Snapshot:
    """The field snapshot recorded at ``step`` (negative counts from the end).

    Snapshots are kept at evenly thinned steps plus the peak and the last step.

    Raises
    ------
    ValueError
        If no snapshot was kept at ``step``; the message names the nearest ones.
    """
    s = _step_index(history, step)
    steps = np.array([sn.step for sn in history.snapshots], dtype=np.int64)
    hit = np.flatnonzero(steps == s)
    if hit.size == 0:
        near = steps[np.argsort(np.abs(steps - s))[:4]] if steps.size else steps
        raise ValueError(
            f"step: no field snapshot was kept at step {s}; nearest kept steps "
            f"{sorted(near.tolist())}"
        )
    return history.snapshots[int(hit[0])]


def classify(
    delta: ArrayLike,
    kappa: ArrayLike,
    rate_sign: ArrayLike,
    law: _Law,
    *,
    atol: float = 0.0,
) -> NDArray[np.int8]:
    """The SPEC §6 state of each strut from raw arrays.

    Parameters
    ----------
    delta
        ``(m,)`` elongation Δ of each strut, mm.
    kappa
        ``(m,)`` history κ (largest elongation reached, ``Δ_p`` for a virgin strut), mm.
    rate_sign
        ``(m,)`` sign of the elongation rate of the last increment (−1, 0, +1), or a scalar.
    law
        Anything with arrays ``d_p`` (peak elongation Δ_p, mm) and ``d_f`` (full opening Δ_f,
        mm), e.g. :class:`partfrac.material.law.StrutLaw`.
    atol
        Tolerance in mm of the envelope test ``Δ ≥ κ − atol`` (default exact).

    Returns
    -------
    ndarray of int8
        :class:`StrutState` codes: 0 elastic, 1 softening, 2 unloading, 3 open.
    """
    d = np.asarray(delta, dtype=np.float64)
    k = np.asarray(kappa, dtype=np.float64)
    if d.shape != k.shape:
        raise ValueError(f"kappa: expected shape {d.shape} (one per strut), got {k.shape}")
    rate = np.broadcast_to(np.asarray(rate_sign, dtype=np.float64), d.shape)
    d_p = np.broadcast_to(np.asarray(law.d_p, dtype=np.float64), d.shape)
    d_f = np.broadcast_to(np.asarray(law.d_f, dtype=np.float64), d.shape)
    if not (np.isfinite(atol) and atol >= 0):
        raise ValueError(f"atol: expected a non-negative tolerance in mm, got {atol!r}")
    out = np.full(d.shape, StrutState.UNLOADING, dtype=np.int8)
    on_env = (d >= k - atol) & (rate >= 0)
    out[on_env] = StrutState.SOFTENING
    out[k >= d_f] = StrutState.OPEN
    out[k <= d_p] = StrutState.ELASTIC
    return out

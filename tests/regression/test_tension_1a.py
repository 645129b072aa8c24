"""A small seeded run end to end: ``partfrac.run(partfrac.direct_tension("1A", seed=0))``.

Per-quantity tolerances:
* energy balance: the issue asks for ≤ 1e-6. The event-driven driver integrates ∫ P du by
  exact trapezoids on linear pieces and evaluates stored and dissipated energies in closed
  form, so the balance holds to round-off (measured ~1e-14); asserting ≤ 1e-10 keeps four
  orders of margin and catches any missed or double-counted piece long before 1e-6 would;
* residual ≤ the solver tolerance (1e-10, the default ``tol``) at every step;
* determinism: same seed, same curve bit for bit (no tolerance at all);
* state counts: integers, exactly n_struts at every step.
"""

from __future__ import annotations

import numpy as np
import pytest

import partfrac
from partfrac.results.history import STEP_COLUMNS, StrutState

BALANCE_TOL = 1e-10


@pytest.fixture(scope="module")
def run_1a():
    return partfrac.run(partfrac.direct_tension("1A", seed=0))


def check_run(result, tol: float = 1e-10) -> None:
    h = result.history
    assert result.status == "completed", result.message
    P = h.column("P")
    peak = result.peak_load
    assert peak > 0
    # the stop rule: after the peak the load fell to the default 0.1 of it
    assert P[-1] <= 0.1 * peak * (1 + 1e-9)
    assert result.peak_index < h.n_steps - 1
    err = h.column("energy_balance_error")
    assert np.all(np.isfinite(err))
    assert np.abs(err).max() <= BALANCE_TOL
    assert h.column("residual").max() <= tol
    # W = E + D, recomputed from the columns (relative to the work done so far)
    W, E, D = (h.column(k) for k in ("external_work", "elastic_energy", "dissipated_energy"))
    assert np.all(np.abs(W - E - D) <= BALANCE_TOL * np.maximum(W, 1e-300))
    assert np.all(D[1:] >= D[:-1] - 1e-12 * W.max())  # dissipation never decreases
    # every step's state counts sum to the number of struts
    n = result.problem.network.n_struts
    counts = sum(h.column(f"n_{s.name.lower()}") for s in StrutState)
    np.testing.assert_array_equal(counts, n)
    # ... and agree with the recorded state changes
    for step in (0, result.peak_index, h.n_steps - 1):
        states = h.states_at(step)
        for s in StrutState:
            assert np.count_nonzero(states == s) == h.column(f"n_{s.name.lower()}")[step]
    # something cracked: struts softened or opened by the end
    assert h.column("n_elastic")[-1] < n


def test_1a_seed0(run_1a) -> None:
    check_run(run_1a)
    s = run_1a.summary()
    assert s["status"] == "completed"
    assert s["max_energy_balance_error"] <= BALANCE_TOL
    assert s["n_struts"] == run_1a.problem.network.n_struts
    assert s["sigma_N"] == pytest.approx(run_1a.peak_load / (1.0 * 36.0), rel=1e-15)
    assert set(STEP_COLUMNS) <= set(run_1a.history.table())


def test_1a_is_deterministic(run_1a) -> None:
    again = partfrac.run(partfrac.direct_tension("1A", seed=0))
    for k in STEP_COLUMNS:
        if k in ("n_factorizations", "n_solves"):
            continue  # solver bookkeeping, not results
        np.testing.assert_array_equal(again.history.column(k), run_1a.history.column(k), k)
    np.testing.assert_array_equal(again.final_u, run_1a.final_u)
    np.testing.assert_array_equal(again.final_kappa, run_1a.final_kappa)


def test_1a_other_seed_differs(run_1a) -> None:
    other = partfrac.run(partfrac.direct_tension("1A", seed=1))
    check_run(other)
    # a different packing gives a different peak (not merely round-off apart)
    assert abs(other.peak_load - run_1a.peak_load) > 1e-6 * run_1a.peak_load


def test_2a_seed0() -> None:
    result = partfrac.run(partfrac.direct_tension("2A", seed=0))
    check_run(result)


def test_1a_small_fracture_energy_completes() -> None:
    result = partfrac.run(partfrac.direct_tension("1A", seed=0, G_f=0.002))
    assert result.status == "completed", result.message
    # the path goes through snapbacks (recorded with snapping = 1); the balance is on the path
    summary = result.summary()
    assert result.history.column("snapping").max() == 1.0
    assert summary["max_energy_balance_error"] <= 1e-10
    assert summary["snap_energy"] > 0.0

"""The drivers on one notched beam: load-point displacement, path following and CMOD
control agree where the load-point controlled path exists; the path-following ones go on past
the snapback.

The beam: d = 36 mm, property set 1, seed 2 — its path turns back (a snapback) a few steps
after the peak (found by running seeds 0–4: seeds 2 and 4 snap back). Every driver solves
the same linear pieces exactly, so up to the snapback their curves agree to round-off
(1e-12 of the largest value; the corrections stop at a residual of 1e-10 of the load but the
pieces are the same, so the points coincide far closer). The energy balance holds to 1e-12
relative on every driver (exact trapezoids on linear pieces).
"""

from __future__ import annotations

import numpy as np
import pytest

from partfrac.results.run import solve
from partfrac.solvers.events import SolverOptions
from partfrac.specimens.bending import three_point_bend


@pytest.fixture(scope="module")
def runs():
    problem = three_point_bend(36.0, props=1, seed=2).problem
    return {c: solve(problem, SolverOptions(control=c)) for c in ("displacement", "path", "cmod")}


def test_displacement_control_stops_at_the_snapback(runs) -> None:
    r = runs["displacement"]
    assert r.status == "snapback", r.message
    assert not r.history.column("snapping").any()


def test_drivers_agree_up_to_the_snapback(runs) -> None:
    ref = runs["displacement"].history
    n = ref.n_steps
    for control in ("path", "cmod"):
        h = runs[control].history
        assert runs[control].status == "completed", runs[control].message
        assert h.n_steps > n  # they go on past the snapback
        for col in ("u", "cmod", "P"):
            a = ref.column(col)
            np.testing.assert_allclose(
                h.column(col)[:n], a, rtol=0, atol=1e-12 * float(np.abs(a).max())
            )


def test_path_followers_trace_the_snapback(runs) -> None:
    for control in ("path", "cmod"):
        h = runs[control].history
        u, P = h.column("u"), h.column("P")
        back = np.flatnonzero(np.diff(u) < 0)
        assert back.size > 0  # the load-point displacement does go back
        assert np.all(h.column("snapping")[back + 1] == 1.0)
        assert np.abs(h.column("energy_balance_error")).max() <= 1e-12
        # past the snapback, the run ends at the stop rule (10 % of the peak)
        assert P[-1] <= 0.1 * P.max() * (1 + 1e-9)
    # under CMOD control the crack mouth opens at every step
    assert np.all(np.diff(runs["cmod"].history.column("cmod")) > 0)
    # both follow the same path: the same points, in the same order
    a, b = runs["path"].history, runs["cmod"].history
    assert a.n_steps == b.n_steps
    for col in ("u", "P"):
        x = a.column(col)
        np.testing.assert_allclose(b.column(col), x, rtol=0, atol=1e-9 * float(np.abs(x).max()))

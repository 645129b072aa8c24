"""The fast solver paths against the slow, obvious one: same curve, to round-off.

``linear="direct"`` assembles and factors the base tangent at every event (the reference);
``linear="lowrank"`` factors once and applies every change of the tangent through Woodbury
updates; ``factorization`` picks SuperLU, CHOLMOD or AMG-preconditioned CG. All are exact
for the piecewise-linear law, so they must give the same events in the same order and the
same curve. The tolerance 1e-9 (relative to the peak) leaves three to four orders of
magnitude above the observed differences (≈1e-13): round-off of different algebra,
amplified by the conditioning of the stiffness (≈1e4 here).
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
import scipy.sparse as sp

from partfrac.solvers.assembly import Assembler
from partfrac.solvers.events import EventDriver, SolverOptions
from partfrac.solvers.linear import cholmod_available
from partfrac.specimens import direct_tension

TOL = 1e-9


def _curve(name: str, **options: object) -> tuple[np.ndarray, np.ndarray, int]:
    problem = direct_tension(name, seed=0).problem
    out = EventDriver(problem, SolverOptions(**options)).run()  # type: ignore[arg-type]
    assert out.status == "completed", out.message
    return out.history.column("u"), out.history.column("P"), out.n_factorizations


@pytest.mark.parametrize("name", ["1A", "2A"])
def test_lowrank_equals_direct(name: str) -> None:
    u_ref, P_ref, n_ref = _curve(name, linear="direct", factorization="superlu")
    u, P, n_fact = _curve(name, linear="lowrank", factorization="superlu")
    assert u.shape == u_ref.shape
    assert np.max(np.abs(P - P_ref)) <= TOL * P_ref.max()
    assert np.max(np.abs(u - u_ref)) <= TOL * u_ref.max()
    # the point of the fast path: one factorization instead of one per event
    assert n_fact < n_ref


def test_amg_iterative_path_equals_direct() -> None:
    u_ref, P_ref, _ = _curve("1A", linear="direct", factorization="superlu")
    u, P, _ = _curve("1A", linear="lowrank", factorization="amg")
    assert u.shape == u_ref.shape
    assert np.max(np.abs(P - P_ref)) <= TOL * P_ref.max()


@pytest.mark.skipif(not cholmod_available(), reason="scikit-sparse (CHOLMOD) not installed")
def test_cholmod_equals_superlu() -> None:
    u_ref, P_ref, _ = _curve("2A", linear="lowrank", factorization="superlu")
    u, P, _ = _curve("2A", linear="lowrank", factorization="cholmod")
    assert u.shape == u_ref.shape
    assert np.max(np.abs(P - P_ref)) <= TOL * P_ref.max()


def test_resume_is_bit_for_bit() -> None:
    problem = direct_tension("2A", seed=0).problem
    full = EventDriver(problem).run().history.table()
    saved = {}

    def keep(state: object) -> None:
        if "state" not in saved and state.history.n_steps - 1 == 20:  # type: ignore[attr-defined]
            saved["state"] = copy.deepcopy(state)

    EventDriver(problem).run(checkpoint=keep, checkpoint_every=1)
    resumed = EventDriver(problem).run(resume=saved["state"]).history.table()
    for key in ("u", "P", "external_work", "dissipated_energy", "n_open"):
        assert np.array_equal(full[key], resumed[key]), key


def test_assembler_matches_sparse_product() -> None:
    problem = direct_tension("1A", seed=0).problem
    B = problem.network.B.tocsr()[:, problem.free].tocsr()
    k = np.random.default_rng(3).uniform(-1.0, 2.0, B.shape[0])
    diag = np.random.default_rng(4).uniform(0.0, 1e-3, B.shape[1])
    K = Assembler(B).assemble(k, diag)
    ref = (B.T @ sp.diags(k) @ B + sp.diags(diag)).tocsc()
    # entries are sums of at most a dozen products of O(1) numbers: round-off ≈ 1e-15
    assert abs(K - ref).max() <= 1e-13 * abs(ref).max()

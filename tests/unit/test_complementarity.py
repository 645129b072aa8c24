"""The kink LCP of an increment: ``solve_stable`` and ``solve`` against the every-subset oracle
``enumerate_all`` on seeded random symmetric problems.

Find z ≥ 0 with y = M z + q ≥ 0 and zᵀy = 0; a solution is *stable* if M_AA (A: z > 0) is
positive definite. Tolerances: the problems are O(1) and small (n ≤ 8); checks are at 1e-9
of max |q| (the solvers' own tolerance is 1e-12 to 1e-10 relative, plus the round-off of
solving an M_AA with condition number ≲ 1e4 that the generator ensures).
"""

from __future__ import annotations

import numpy as np
import pytest

from partfrac.solvers import lcp_descent, lcp_stable
from partfrac.solvers.complementarity import solve
from partfrac.solvers.lcp_descent import solve_descent
from partfrac.solvers.lcp_stable import enumerate_all, solve_stable
from partfrac.solvers.options import Tuning

TOL = 1e-9


def random_problem(rng: np.random.Generator, n: int, n_negative: int):
    """Symmetric M = Q diag(λ) Qᵀ with ``n_negative`` negative eigenvalues, |λ| in [0.1, 10],
    and random q. Also the shape of the driver's M = C⁻¹ − Σ G Σ: a positive diagonal minus a
    PSD matrix is made when n_negative == -1."""
    if n_negative == -1:
        X = rng.normal(size=(n, n))
        G = X @ X.T / n
        M = np.diag(rng.uniform(0.5, 3.0, n)) - G
        return 0.5 * (M + M.T), rng.normal(size=n)
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    lam = rng.uniform(0.1, 10.0, n)
    lam[:n_negative] *= -1
    M = Q @ np.diag(lam) @ Q.T
    return 0.5 * (M + M.T), rng.normal(size=n)


def check_solution(M: np.ndarray, q: np.ndarray, z: np.ndarray, active: np.ndarray) -> None:
    """z is an LCP solution whose active block is positive definite."""
    scale = max(float(np.abs(q).max()), 1.0)
    y = M @ z + q
    assert np.all(z >= -TOL * scale)
    assert np.all(y >= -TOL * scale)
    assert abs(float(z @ y)) <= TOL * scale * max(1.0, float(np.abs(z).sum()))
    A = np.flatnonzero(z > TOL * scale)
    assert np.all(active[A])  # every positive component is declared active
    if A.size:
        assert np.linalg.eigvalsh(M[np.ix_(A, A)]).min() > 0


# (size, number of negative eigenvalues; −1: the driver's shape, diagonal minus PSD)
CASES = [(n, k) for n in (1, 2, 3, 5, 7) for k in (-1, 0, 1, 2) if k < n]
N_PROBLEMS = 15  # per case; solve's descent fallback costs ~0.1 s on a problem with no solution


@pytest.mark.parametrize(("n", "n_negative"), CASES)
def test_against_the_oracle(n: int, n_negative: int) -> None:
    rng = np.random.default_rng(1000 * n + n_negative + 7)
    counts = {"ok": 0, "stable_exists": 0, "no_stable": 0}
    for _ in range(N_PROBLEMS):
        M, q = random_problem(rng, n, n_negative)
        oracle = enumerate_all(M, q)
        stable = [z for z, st in oracle if st]
        full = solve(M, q)
        for sol in (solve_stable(M, q), full):
            assert sol.status in ("ok", "unstable", "max_iter")
            if sol.status == "ok":
                check_solution(M, q, sol.z, sol.active)
                counts["ok"] += 1
                # and it is one of the oracle's stable solutions
                assert min(np.abs(sol.z - z).max() for z in stable) <= 1e-8
        if stable:
            counts["stable_exists"] += 1
            # solve finds a stable solution whenever one exists
            assert full.status == "ok"
        else:
            counts["no_stable"] += 1
            # and reports the problem as unstable when none does
            assert full.status != "ok"
        if n_negative == 0:
            # M positive definite: the LCP has exactly one solution, stable, and the
            # greedy active-set method alone finds it
            assert len(oracle) == 1 and oracle[0][1]
            sol = solve_stable(M, q)
            assert sol.status == "ok"
            np.testing.assert_allclose(sol.z, oracle[0][0], rtol=0, atol=1e-10)
    assert counts["stable_exists"] + counts["no_stable"] == N_PROBLEMS
    if n_negative == -1 or n_negative >= 1:
        # indefinite cases do exercise both outcomes over the seeds (not a vacuous test)
        assert counts["stable_exists"] > 0


def test_trivial_cases() -> None:
    # empty problem, and q ≥ 0 (z = 0 solves it, nothing loads onto the soft side)
    sol = solve_stable(np.zeros((0, 0)), np.zeros(0))
    assert sol.status == "ok" and sol.z.size == 0
    M = np.array([[2.0, -1.0], [-1.0, 2.0]])
    sol = solve(M, np.array([0.5, 1.0]))
    assert sol.status == "ok" and np.all(sol.z == 0.0) and not sol.active.any()
    # a 1×1 problem: z = max(0, −q/m)
    sol = solve_stable(np.array([[4.0]]), np.array([-2.0]))
    assert sol.status == "ok" and sol.z[0] == pytest.approx(0.5, rel=1e-15)


def test_unstable_when_only_a_negative_face_solves() -> None:
    # M = [[−1]], q = −1: z = 0 violates y ≥ 0, and z = −q/M = −1 < 0: no solution at all;
    # M = [[−1]], q = 1: z = 0 solves it (stable, empty face) and z = 1 is an unstable one
    assert solve(np.array([[-1.0]]), np.array([-1.0])).status != "ok"
    sol = solve(np.array([[-1.0]]), np.array([1.0]))
    assert sol.status == "ok" and sol.z[0] == 0.0
    sols = enumerate_all(np.array([[-1.0]]), np.array([1.0]))
    assert sorted((float(z[0]), st) for z, st in sols) == [(0.0, True), (1.0, False)]


def test_an_indefinite_face_is_left_along_its_negative_curvature() -> None:
    """Warm-started on the face {0}, the most negative gradient frees index 1 and the face
    {0, 1} is indefinite (eigenvalues 3 and −1). Along its negative curvature z₀ falls to
    zero at t = 1/2 and leaves; the face {1} is positive definite and solves the problem:
    z = (0, 3), y₀ = 5, the one stable solution (the oracle's). Without the step along
    negative curvature this warm start gives up ("unstable") and only a restart from z = 0
    finds it."""
    M = np.array([[1.0, 2.0], [2.0, 1.0]])
    q = np.array([-1.0, -3.0])
    sol = solve_stable(M, q, initial=np.array([True, False]))
    assert sol.status == "ok"
    assert sol.active.tolist() == [False, True]
    assert sol.z[0] == 0.0 and sol.z[1] == pytest.approx(3.0, rel=1e-15)
    stable = [z for z, st in enumerate_all(M, q) if st]
    assert len(stable) == 1 and np.abs(stable[0] - sol.z).max() <= 1e-14


def test_warm_started_solutions_against_the_oracle(monkeypatch) -> None:  # noqa: ANN001
    """From random warm faces, every solution solve_stable returns is a stable LCP solution
    the oracle lists; where the method without the negative-curvature step (which gave up at
    the first indefinite face) solves a problem, the method with it gives the same solution
    bit for bit (the step is only taken where the other stops), and it solves some more."""

    def never(M, z, active, j, faces):  # noqa: ANN001, ANN202
        return lcp_stable._CurvatureStep(False, z, None)

    gained = 0
    for n_negative in (-1, 1, 2):
        rng = np.random.default_rng(50 + n_negative)
        for _ in range(200):
            n = int(rng.integers(3, 8))
            M, q = random_problem(rng, n, n_negative)
            initial = rng.random(n) < 0.5
            sol = solve_stable(M, q, initial=initial)
            with monkeypatch.context() as mp:
                mp.setattr(lcp_stable, "_negative_curvature_step", never)
                old = solve_stable(M, q, initial=initial)
            if old.status == "ok":
                assert sol.status == "ok" and np.array_equal(sol.z, old.z)
            if sol.status != "ok":
                continue
            check_solution(M, q, sol.z, sol.active)
            stable = [z for z, st in enumerate_all(M, q) if st]
            assert min(np.abs(sol.z - z).max() for z in stable) <= 1e-8
            gained += old.status != "ok"
    assert gained >= 1  # measured 1 of 600 on these seeds: the step is rare on random M


def test_neighbour_violations_by_updates_equal_the_direct_ones() -> None:
    """``_best_first`` ranks the sets one flip away from a popped one by their violation;
    ``_neighbour_violations`` gets all of them from one inverse (bordering, deletion)
    instead of one dense solve each. Oracle: ``_violation`` of each neighbour. Symmetric
    and non-symmetric problems of the generator's conditioning (≲ 10⁴): the two agree to
    1e-9 relative (the observed difference is ≈ 1e-12), infinities (singular blocks, zero
    totals) in the same places."""
    from partfrac.solvers.lcp_indirect import _neighbour_violations, _violation

    rng = np.random.default_rng(11)
    checked = 0
    for trial in range(150):
        n = int(rng.integers(2, 25))
        M, b = random_problem(rng, n, int(rng.integers(-1, 3)) if n > 2 else 0)
        if trial % 3 == 0:
            M = M + 0.2 * rng.normal(size=(n, n))
        A = rng.random(n) < 0.5
        A[int(rng.integers(n))] = True
        near = _neighbour_violations(M, b, A)
        assert near is not None
        for j in range(n):
            B = A.copy()
            B[j] = not B[j]
            if not B.any():
                continue
            v = _violation(M, b, B)
            assert np.isinf(v) == np.isinf(near[j])
            if np.isfinite(v):
                assert abs(near[j] - v) <= 1e-9 * max(1.0, v)
                checked += 1
    assert checked > 1000


def test_best_first_search_is_unchanged_by_the_updates(monkeypatch) -> None:  # noqa: ANN001
    """``solve_indirect``'s best-first search (forced: ``enumerate_up_to=0``) with the
    updated neighbour violations against the same search evaluating each neighbour by its
    own solve (``_neighbour_violations`` returning None, the plain way): on 200 seeded random
    problems of the driver's shapes the same increments (z to 1e-9 of its size, the same
    control sign), or none in both."""
    import partfrac.solvers.lcp_indirect as cp

    rng = np.random.default_rng(5)
    problems = []
    for _ in range(200):
        n = int(rng.integers(3, 12))
        M, b = random_problem(rng, n, int(rng.integers(-1, 3)))
        prefer = rng.random(n) < 0.6
        problems.append((M, b, prefer))
    fast = [cp.solve_indirect(M, -b, p, enumerate_up_to=0) for M, b, p in problems]
    monkeypatch.setattr(cp, "_neighbour_violations", lambda M, b, A: None)
    slow = [cp.solve_indirect(M, -b, p, enumerate_up_to=0) for M, b, p in problems]
    found = 0
    for f, s in zip(fast, slow, strict=True):
        assert (f is None) == (s is None)
        if f is not None and s is not None:
            found += 1
            assert f.sign == s.sign
            assert float(np.abs(f.z - s.z).max()) <= 1e-9 * max(1.0, float(np.abs(s.z).max()))
    assert found > 50


def test_an_unbounded_descent_stops_at_the_floor() -> None:
    """No stable solution (``M`` with a negative diagonal direction along which ``q`` pulls):
    the descent is unbounded and stops once its value passes ``−unbounded_qp · |q|²``: 36
    evaluations here, against 554 before the stop (to overflow and L-BFGS-B's own stop;
    28 000, 5.7 s, on the 847-kink problem this was measured on). A problem with a stable
    solution is still solved exactly."""
    from scipy.optimize import minimize

    rng = np.random.default_rng(7)
    n = 60
    A = rng.standard_normal((n, n))
    M = A @ A.T / n + np.eye(n)
    M[0, 0] = -1.0  # z₀ alone: ½ M₀₀ z₀² + q₀ z₀ → −∞
    M[0, 1:] = M[1:, 0] = 0.0
    q = rng.standard_normal(n)
    q[0] = -1.0
    calls = [0]

    def counting(fun, *args, **kwargs):  # noqa: ANN001, ANN002, ANN003, ANN202
        def f(z):  # noqa: ANN001, ANN202
            calls[0] += 1
            return fun(z)

        return minimize(f, *args, **kwargs)

    unbounded = Tuning().unbounded_qp
    z = lcp_descent._minimize_qp(counting, M, q, n, unbounded)
    assert 0.5 * z @ M @ z + q @ z < -unbounded * float(q @ q)
    assert calls[0] <= 100
    assert solve_descent(M, q).status == "unstable"
    Mp = M.copy()
    Mp[0, 0] = 1.0  # now positive definite: the unique solution, checked by its conditions
    sol = solve_descent(Mp, q)
    assert sol.status == "ok"
    w = Mp @ sol.z + q
    scale = float(np.abs(q).max())
    assert np.all(sol.z >= 0.0) and np.all(w >= -1e-10 * scale)
    assert abs(float(sol.z @ w)) <= 1e-10 * scale * float(np.abs(sol.z).max())

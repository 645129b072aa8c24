"""The parts of a finite step that minimises the step's potential, each against a slow,
obvious oracle: the step law against the strut law itself, its potential against the force by
differences, the exact line search against the potential on a fine grid, the live factor
against a fresh sparse solve, and a step's minimum against equilibrium by the strut law."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse.linalg as spl

import partfrac
from partfrac.solvers.assembly import Assembler
from partfrac.solvers.base_tangent import ghost_stiffness
from partfrac.solvers.linear import cholmod_available
from partfrac.solvers.live_factor import LiveFactor
from partfrac.solvers.potential_step import minimise_step
from partfrac.solvers.step_law import StepLaw
from partfrac.solvers.system import DriveSystem


def _problem(unloading: str = "parallel"):  # noqa: ANN202 - partfrac Problem
    return partfrac.direct_tension("1A", seed=0, unloading=unloading).problem


def _histories(law, rng: np.random.Generator) -> np.ndarray:  # noqa: ANN001
    """Virgin, softening and broken struts in about equal numbers, mm."""
    n = law.n_struts
    kind = rng.integers(0, 3, n)
    soft = law.d_p + rng.uniform(0.0, 1.0, n) * (law.d_f - law.d_p)
    broken = law.d_f * (1.0 + rng.uniform(0.0, 0.5, n))
    return np.where(kind == 0, law.d_p, np.where(kind == 1, soft, broken))


@pytest.mark.parametrize("unloading", ["parallel", "secant"])
def test_step_force_is_the_law_with_backward_euler(unloading: str) -> None:
    law = _problem(unloading).law
    rng = np.random.default_rng(1)
    kappa_n = _histories(law, rng)
    step = StepLaw(law, kappa_n)
    for _ in range(20):
        d = rng.uniform(-0.5, 1.6, law.n_struts) * law.d_f
        expected = law.force(d, law.update_kappa(d, kappa_n))
        # the same value by another order of operations: a few ulps of the strength
        assert np.max(np.abs(step.force(d) - expected)) <= 1e-12 * float(law.P_t.max())
    # at the knots themselves, where the pieces meet
    for a in step.knots:
        expected = law.force(a, law.update_kappa(a, kappa_n))
        assert np.max(np.abs(step.force(a) - expected)) <= 1e-12 * float(law.P_t.max())


@pytest.mark.parametrize("unloading", ["parallel", "secant"])
def test_step_slope_and_potential_by_differences(unloading: str) -> None:
    law = _problem(unloading).law
    rng = np.random.default_rng(2)
    step = StepLaw(law, _histories(law, rng))
    bounds = [step.knots[0] - law.d_f, *step.knots, step.knots[3] + law.d_f]
    for j in range(5):  # the middle of each interval that is not empty
        lo, hi = bounds[j], bounds[j + 1]
        ok = hi - lo > 1e-6 * law.d_f
        mid = 0.5 * (lo + hi)
        h = np.where(ok, 1e-3 * (hi - lo), 1.0)  # empty intervals are not checked
        slope_fd = (step.force(mid + h) - step.force(mid - h)) / (2 * h)
        # the force is linear within a piece: the difference is exact but for the round-off
        # of forces of the order of the strength over a step h
        err = np.abs(slope_fd - step.slope(mid))[ok]
        assert np.all(err <= 1e-8 * law.P_t[ok] / h[ok]), j
        assert np.all(step.slopes[ok, j] == step.slope(mid)[ok])
        dpsi = (step.potential(mid + h) - step.potential(mid - h)) / (2 * h)
        # the potential is quadratic within a piece: its central difference is the force
        tol = 1e-8 * law.P_t[ok] * law.d_f[ok] / h[ok]
        assert np.all(np.abs(dpsi - step.force(mid))[ok] <= tol)


def _state(unloading: str = "parallel", seed: int = 3):  # noqa: ANN202
    """A problem, its operators and a state at 1.2 times the first strength's displacement."""
    problem = _problem(unloading)
    sys = DriveSystem(problem, False)
    law = problem.law
    K = Assembler(sys.Bf).assemble(law.S, np.zeros(sys.Bf.shape[1]))
    x = -spl.spsolve(K.tocsc(), sys.BfT @ (law.S * sys.bc))
    rate = sys.Bf @ x + sys.bc
    lam1 = float(np.min(law.d_p[rate > 0] / rate[rate > 0]))
    return problem, sys, 1.2 * lam1 * x, 1.2 * lam1


def test_line_search_finds_the_first_minimum_along_the_line() -> None:
    problem, sys, q, lam = _state()
    law = problem.law
    rng = np.random.default_rng(4)
    step = StepLaw(law, _histories(law, rng))
    for trial in range(10):
        d = sys.Bf @ q + sys.bc * lam
        P = step.force(d)
        g = sys.BfT @ P
        p = -g + 0.3 * np.linalg.norm(g) * rng.standard_normal(g.size) / np.sqrt(g.size)
        p *= rng.uniform(0.1, 10.0) * float(law.d_f.mean()) / float(np.abs(sys.Bf @ p).max())
        g0 = float(g @ p)
        if g0 >= 0:
            p, g0 = -p, -g0
        dd = sys.Bf @ p
        line = step.line_search(d, dd, P, g0)
        assert np.isfinite(line.t) and line.t > 0, trial
        # the oracle: the potential on a fine grid falls up to t and rises just after it
        ts = np.linspace(0.0, line.t, 401)
        pi = np.array([step.potential(d + t * dd).sum() for t in ts])
        scale = float(np.abs(P).sum() * np.abs(dd).max()) * line.t
        # falls (to round-off of the sums: 1e-12 of the work along the line)
        assert np.all(np.diff(pi) <= 1e-12 * scale), trial
        after = step.potential(d + line.t * 1.001 * dd).sum()
        assert after >= pi[-1] - 1e-12 * scale, trial
        # the derivative is zero there, to round-off
        g_t = float(step.force(d + line.t * dd) @ dd)
        assert abs(g_t) <= 1e-9 * abs(g0) + 1e-12 * float(np.abs(step.force(d) * dd).sum())


@pytest.mark.parametrize(
    "method",
    [
        "superlu",
        pytest.param(
            "cholmod",
            marks=pytest.mark.skipif(
                not cholmod_available(), reason="scikit-sparse (CHOLMOD) is not installed"
            ),
        ),
    ],
)
@pytest.mark.parametrize("max_rank", [3, 400])
def test_live_factor_solves_like_a_fresh_factor(method: str, max_rank: int) -> None:
    problem, sys, _, _ = _state()
    S = problem.law.S
    F = LiveFactor(sys.Bf, S, method=method, max_rank=max_rank)
    asm = Assembler(sys.Bf)
    BfT = sys.Bf.T.tocsr()
    ghost = ghost_stiffness(BfT, S)
    rng = np.random.default_rng(5)
    k = S.copy()
    b = rng.standard_normal(sys.Bf.shape[1])
    for _ in range(12):
        idx = rng.choice(S.size, size=int(rng.integers(1, 12)), replace=False)
        k = k.copy()
        # elastic, open (0), softening (negative: carried as 0) or a secant in between
        k[idx] = S[idx] * rng.choice([1.0, 0.0, -0.4, 0.5], size=idx.size)
        F.set(k)
        assert np.array_equal(F.k, np.maximum(k, 0.0))
        K = asm.assemble(np.maximum(k, 0.0), ghost)
        x = F.solve(b)
        # a factor updated a dozen times solves its matrix: the backward error (residual
        # over ‖K‖‖x‖), which does not depend on the conditioning (a node left with no
        # stiffness but the ghost has 1e12), at a hundred times a fresh LU's round-off
        x_ref = spl.spsolve(K.tocsc(), b)
        norm_K = float(abs(K).sum(axis=0).max())
        backward = np.linalg.norm(K @ x - b) / (norm_K * np.linalg.norm(x) + np.linalg.norm(b))
        backward_ref = np.linalg.norm(K @ x_ref - b) / (
            norm_K * np.linalg.norm(x_ref) + np.linalg.norm(b)
        )
        assert backward <= max(100 * backward_ref, 1e-14)
    if method == "cholmod" and max_rank == 400:
        assert F.n_updates > 0 and F.n_factorizations == 1
    if max_rank == 3:
        assert F.n_factorizations > 1


@pytest.mark.parametrize("unloading", ["parallel", "secant"])
def test_a_step_minimum_is_an_equilibrium_of_the_law(unloading: str) -> None:
    problem, sys, q1, lam1 = _state(unloading)
    law = problem.law
    kappa_n = law.initial_kappa()
    step = StepLaw(law, kappa_n)
    F = LiveFactor(sys.Bf, law.S)
    lam = 2.0 * lam1  # well past the first strength: many struts soften in this one step
    out = minimise_step(
        step,
        sys.Bf,
        sys.BfT,
        sys.bc,
        q1 * 2.0,
        lam,
        F,
        tol=1e-9,
        max_iterations=500,
        force_scale=float(law.P_t.max()),
    )
    assert out.converged
    d = sys.Bf @ out.q + sys.bc * lam
    kappa = law.update_kappa(d, kappa_n)
    P = law.force(d, kappa)
    scale = max(abs(float(sys.bc @ P)), float(law.P_t.max()))
    # equilibrium of the strut law itself, to the tolerance asked
    assert float(np.linalg.norm(sys.BfT @ P)) <= 1e-9 * scale * (1 + 1e-6)
    assert int(np.count_nonzero(kappa > law.d_p)) >= 3  # several struts softened in one step
    # and a minimum: the potential is lower than at the elastic start, and no small random
    # change of the free displacements lowers it (to round-off of the sum)
    d0 = sys.Bf @ (q1 * 2.0) + sys.bc * lam
    pi = step.potential(d).sum()
    assert pi < step.potential(d0).sum()
    rng = np.random.default_rng(6)
    for _ in range(20):
        v = rng.standard_normal(out.q.size)
        v *= 1e-4 * float(law.d_f.mean()) / float(np.abs(sys.Bf @ v).max())
        assert step.potential(d + sys.Bf @ v).sum() >= pi - 1e-10 * abs(pi)


@pytest.mark.skipif(not cholmod_available(), reason="scikit-sparse (CHOLMOD) is not installed")
def test_live_factor_restored_from_its_state_solves_with_the_same_bits() -> None:
    problem, sys, _, _ = _state()
    S = problem.law.S
    rng = np.random.default_rng(7)
    b = rng.standard_normal(sys.Bf.shape[1])
    F = LiveFactor(sys.Bf, S, max_rank=50)
    k = S.copy()
    for _ in range(8):
        k = k.copy()
        idx = rng.choice(S.size, size=int(rng.integers(1, 10)), replace=False)
        k[idx] = S[idx] * rng.choice([1.0, 0.25, 0.5], size=idx.size)  # no node left loose
        F.set(k)
    state = F.state()
    assert state.offsets.size > 1  # updates were logged
    G = LiveFactor(sys.Bf, S, max_rank=50)
    G.restore(state)
    assert np.array_equal(G.k, F.k)
    # the same bits: a solve, and the solves after one more update on both
    assert np.array_equal(G.solve(b), F.solve(b))
    k[:5] = 0.5 * S[:5]
    F.set(k)
    G.set(k)
    assert np.array_equal(G.solve(b), F.solve(b))
    # a factor made afresh from the same slopes solves to round-off but not to the bit:
    # what the replay is for (were they equal, the replay would be untested)
    H = LiveFactor(sys.Bf, S, max_rank=0)  # every change refactors
    H.set(k)
    assert np.array_equal(H.k, F.k)
    x_f, x_h = F.solve(b), H.solve(b)
    assert not np.array_equal(x_f, x_h)
    assert np.linalg.norm(x_f - x_h) <= 1e-10 * np.linalg.norm(x_h)  # well conditioned

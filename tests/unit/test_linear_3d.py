"""The linear-solver layer on a 3D strut network: the memory model behind ``auto``, and the
iterative path (smoothed-aggregation AMG with rigid-body modes, CG) against the factor."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from partfrac.geometry import Box, Gradation, pack_random
from partfrac.material.law import Matrix, StrutLaw
from partfrac.network.connectivity import prune
from partfrac.network.struts import build_network
from partfrac.solvers import linear


@pytest.fixture(scope="module")
def stiffness_3d() -> tuple[sp.csc_matrix, np.ndarray]:
    """Free stiffness of a 3D network of ~1000 spheres, both ends clamped (N/mm), and the
    rigid-body modes of its free DOFs."""
    box = Box((48.0, 18.0, 18.0))
    g = Gradation.from_fractions([6.0, 4.0, 2.5, 1.5], [0.07, 0.2, 0.08, 0.1], box)
    p = pack_random(box, g, 0)
    net = build_network(p)
    x = p.centres[:, 0]

    def held(nt):  # noqa: ANN001, ANN202
        xx = nt.particles.centres[:, 0]
        return np.repeat(((xx <= 5.0) | (xx >= 43.0))[:, None], 3, axis=1)

    net = net.subset_nodes(prune(net, held(net)))
    del x
    law = StrutLaw.from_segments(net.L_i, net.L_j, net.L_m, net.area, Matrix())
    free = np.flatnonzero(~held(net).ravel())
    Bf = net.B.tocsr()[:, free]
    K = (Bf.T @ sp.diags(law.S) @ Bf).tocsc()
    return K, linear.rigid_body_modes(net.particles.centres, free)


def test_auto_chooses_by_the_memory_model() -> None:
    n = 100_000
    need = linear.predicted_factor_bytes(n)
    assert linear.choose_method(n, "auto", budget=2 * need) in ("cholmod", "superlu")
    assert linear.choose_method(n, "auto", budget=0.5 * need) == "amg"
    assert linear.choose_method(n, "superlu", budget=0.0) == "superlu"  # explicit wins
    # the model: 3 n^(4/3) + 25 n entries of 11.2 bytes; 13.4 GB for 10⁶ particles
    assert linear.predicted_factor_bytes(2_700_000) == pytest.approx(13.4e9, rel=0.01)
    assert linear.memory_budget() > 0


@pytest.mark.skipif(not linear.cholmod_available(), reason="needs CHOLMOD (scikit-sparse)")
def test_fill_model_bounds_the_measured_factor(stiffness_3d) -> None:  # noqa: ANN001
    K, _ = stiffness_3d
    from sksparse.cholmod import cholesky

    nnz_L = cholesky(K).L().nnz
    entries = linear.predicted_factor_bytes(K.shape[0]) / linear.BYTES_PER_ENTRY
    # an upper bound, not far above: within a factor 2 (measured 0.9 at n = 2.7·10³)
    assert 0.5 * entries < nnz_L <= entries


def test_amg_path_matches_the_factor(stiffness_3d) -> None:  # noqa: ANN001
    K, modes = stiffness_3d
    b = np.random.default_rng(1).standard_normal(K.shape[0])
    x_direct = linear.factorize(K, "superlu").solve(b)
    amg = linear.Factorizer("amg", near_nullspace=modes).factor(K)
    x = amg.solve(b)
    # CG stops at a relative residual of 1e-13; the error is then at most cond(K)·1e-13.
    # These networks have cond(K) ~ 1e6 (struts from 0.5 to 6 mm particles, E_a = 6 E_m),
    # so 1e-6 relative to the solution keeps an order of magnitude of margin.
    assert np.linalg.norm(K @ x - b) <= 1e-12 * np.linalg.norm(b)
    assert np.linalg.norm(x - x_direct) <= 1e-6 * np.linalg.norm(x_direct)
    # the rigid-body modes make the multigrid work: far fewer iterations than without
    plain = linear.Factorizer("amg").factor(K)
    plain.solve(b)
    assert amg._solve.iterations < plain._solve.iterations


def test_near_nullspace_must_match_the_matrix(stiffness_3d) -> None:  # noqa: ANN001
    K, modes = stiffness_3d
    with pytest.raises(ValueError, match=r"near_nullspace: expected \d+ rows"):
        linear.Factorizer("amg", near_nullspace=modes[:-3]).factor(K)


@pytest.mark.skipif(not linear.cholmod_available(), reason="needs CHOLMOD (scikit-sparse)")
def test_whitening_maps_the_stiffness_to_the_identity(stiffness_3d) -> None:  # noqa: ANN001
    """``x = Pᵀ L⁻ᵀ y`` of ``K = Pᵀ L Lᵀ P``: ``xᵀ K x = yᵀ y``, ``to_y`` inverts ``to_x``,
    and ``gradient`` is the chain rule ``∂f/∂y = L⁻¹ P ∂f/∂x`` (checked on ``f = bᵀ x``
    by the directional derivative). The tolerances are multiples of the round-off of one
    triangular solve on a matrix of condition ≈ 10⁴ (N/mm over a 1 000-sphere network)."""
    K, _ = stiffness_3d
    w = linear.whitening(K)
    assert w is not None
    rng = np.random.default_rng(3)
    x = rng.standard_normal(K.shape[0])
    y = w.to_y(x)
    assert abs(float(y @ y) - float(x @ (K @ x))) <= 1e-12 * float(x @ (K @ x))
    assert float(np.abs(w.to_x(y) - x).max()) <= 1e-9 * float(np.abs(x).max())
    b = rng.standard_normal(K.shape[0])
    v = rng.standard_normal(K.shape[0])
    # f(y) = bᵀ to_x(y) is linear in y, so its derivative along v is exactly bᵀ to_x(v)
    assert abs(float(w.gradient(b) @ v) - float(b @ w.to_x(v))) <= 1e-10 * float(
        np.abs(w.gradient(b)).sum() * np.abs(v).max()
    )
    # a quadratic ½ xᵀ K x − bᵀ x is ½ |y|² − (L⁻¹ P b)ᵀ y in y: its minimiser is K⁻¹ b
    x_star = w.to_x(w.gradient(b))
    assert float(np.abs(K @ x_star - b).max()) <= 1e-9 * float(np.abs(b).max())


def test_whitening_needs_a_positive_definite_matrix() -> None:
    K = sp.csc_matrix(np.diag([2.0, -1.0, 3.0]))
    assert linear.whitening(K) is None  # indefinite (or no CHOLMOD): None, the caller's cue


@pytest.mark.skipif(not linear.cholmod_available(), reason="needs CHOLMOD (scikit-sparse)")
def test_many_columns_are_solved_in_blocks(stiffness_3d, monkeypatch: pytest.MonkeyPatch) -> None:  # noqa: ANN001
    """A multi-column CHOLMOD solve is split into blocks of ``block_bytes``
    (``Tuning.solve_block_bytes``; blocks that divide the columns and blocks that do not; a
    block at least as wide as the columns is one solve), for the Cholesky and the LDLᵀ
    factor, and gives the unsplit solve's values to round-off: CHOLMOD sums in an order that
    depends on how many columns it solves at once (blocks of 4 in the simplicial solve,
    BLAS-3 in the supernodal one), so both are backward-stable solves with one factor and
    differ by at most ≈ 2 cond(K) ε of the solution (cond ≈ 10⁴ here, see the whitening
    test: 4.4e-12; 10× margin)."""
    K, _ = stiffness_3d
    n = K.shape[0]
    B = np.random.default_rng(4).standard_normal((n, 23))
    calls: list[int] = []

    def counted(inner):  # noqa: ANN001, ANN202 - a solve; the same, counting its columns
        return lambda b: calls.append(b.shape[1] if b.ndim == 2 else 1) or inner(b)

    for F in (linear.factorize(K, "cholmod"), linear.factorize_indefinite(K)):
        whole = F.solve(B)
        monkeypatch.setattr(F, "_solve", counted(F._solve))
        for cols, sizes in ((5, [5, 5, 5, 5, 3]), (23, [23]), (100, [23])):
            calls.clear()
            out = F.solve(B, block_bytes=8 * n * cols)
            assert calls == sizes
            assert out.shape == B.shape
            assert np.abs(out - whole).max() <= 4.4e-11 * np.abs(whole).max()
        calls.clear()
        F.solve(B[:, 0])  # one vector: one solve
        assert calls == [1]

"""A factor accepted on round-off is checked by its solves (``linear.solves_accurately``).

The face tangent falls back to the simplicial LDLᵀ where the supernodal Cholesky breaks down.
Without a check it accepts, on 3D 2A with a loose pin, LDLᵀ factors of a singular stiffness
whose pivots are all positive by round-off and whose solves leave 24 % of a random
right-hand side. Such a factor is refused: the check is one solve of a fixed random
right-hand side against the matrix itself.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from partfrac.solvers import linear
from partfrac.solvers.base_tangent import Counters
from partfrac.solvers.face_tangent import FaceTangent
from partfrac.solvers.linear import (
    SOLVE_RESIDUAL_MAX,
    factorize,
    factorize_indefinite,
    solves_accurately,
)


@pytest.fixture(scope="module")
def prism() -> tuple[sp.csr_matrix, np.ndarray]:
    """The free columns of B and the elastic stiffnesses of a small 3D prism."""
    import partfrac
    from partfrac.geometry import Box, Gradation, pack_random

    box = Box(np.array([30.0, 14.0, 14.0]))
    grad = Gradation.from_fractions([6.0, 3.0], [0.2, 0.15], box)
    prob = partfrac.direct_tension(None, particles=pack_random(box, grad, 1)).problem
    B = prob.network.B.tocsr()
    return B[:, prob.free].tocsc().tocsr(), prob.law.S


def _path_laplacian(n: int, shift: float) -> sp.csc_matrix:
    """The stiffness of a chain of n unit springs with free ends, plus ``shift`` on the
    diagonal: singular at 0 (the rigid translation), of condition ≈ 4 n² / (π² shift)."""
    main = np.full(n, 2.0)
    main[[0, -1]] = 1.0
    K = sp.diags([main + shift, -np.ones(n - 1), -np.ones(n - 1)], [0, 1, -1])
    return sp.csc_matrix(K)


@pytest.mark.parametrize("make", [factorize_indefinite, lambda K: factorize(K, "superlu")])
def test_a_well_conditioned_factor_passes_and_a_near_singular_one_fails(make) -> None:  # noqa: ANN001
    good = _path_laplacian(300, 1.0)  # condition ≈ 5
    assert solves_accurately(make(good), good)
    # shift 1e-15: positive definite in exact arithmetic, condition ≈ 4e19; a solve's
    # residual is about 1e-16 ‖K‖ ‖x‖ with ‖x‖ ≈ ‖b‖ / 1e-15, far above 1e-6 ‖b‖
    # (both factor it with positive pivots, the smallest 2.7e-13 by round-off, and solve it
    # to a residual of 1.5 % of b: the failure the check is for)
    bad = _path_laplacian(300, 1e-15)
    F = make(bad)
    assert F.n_negative == 0 and F.min_abs_pivot > 0.0
    assert not solves_accurately(F, bad)


def test_a_factor_of_another_matrix_fails_the_check() -> None:
    K = _path_laplacian(50, 0.5)
    other = _path_laplacian(50, 0.6)  # 0.1 on the diagonal apart: residuals of order 0.1
    assert solves_accurately(factorize_indefinite(K), K)
    assert not solves_accurately(factorize_indefinite(other), K)
    assert SOLVE_RESIDUAL_MAX < 1e-3  # the margin the second line relies on


def test_the_face_tangent_refuses_an_ldlt_fallback_that_does_not_solve(  # noqa: ANN001
    prism, monkeypatch
) -> None:
    """Cholesky broken down, LDLᵀ with positive pivots but wrong solves (here: the factor
    of another matrix): the reference is refused and the tangent unavailable, counted."""
    from partfrac.solvers.linear import Factorizer, SingularStiffnessError

    def refuse(self, K):  # noqa: ANN001, ANN202
        raise SingularStiffnessError("stiffness matrix is not positive definite (test)")

    def off(K):  # noqa: ANN001, ANN202
        return factorize_indefinite(sp.csc_matrix(K) + 1e3 * sp.identity(K.shape[0]))

    monkeypatch.setattr(Factorizer, "factor", refuse)
    Bf, S = prism
    ft = FaceTangent(Bf, S, Counters(), max_rank=10)
    assert ft.prepare(S) == 0 and ft.n_refused == 0  # the true LDLᵀ: accepted
    monkeypatch.setattr(linear, "factorize_indefinite", off)
    ft2 = FaceTangent(Bf, S, Counters(), max_rank=10)
    assert ft2.prepare(S) is None and ft2.F is None and ft2.n_refused == 1

"""``StrutRows``: products with a few rows of the compatibility matrix, by gathers.

Oracle: scipy's sparse row slice and product, ``B[rows] @ Y``. The sums are the same terms
(at most 2·dim per row) in the same order, so they agree to a few units in the last place
of the terms' magnitudes: the tolerance is 4 ulp of ``|B[rows]| @ |Y|``, which a missing or
wrong entry (an error of order one term) exceeds by many orders.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

import partfrac
from partfrac.geometry import Box, Gradation, pack_random
from partfrac.solvers.assembly import StrutRows


def test_rows_of_a_3d_network_against_the_sparse_slice() -> None:
    box = Box(np.array([40.0, 16.0, 16.0]))
    grad = Gradation.from_fractions([8.0, 5.0, 3.0], [0.25, 0.1, 0.08], box)
    prob = partfrac.direct_tension(None, particles=pack_random(box, grad, 0)).problem
    B = prob.network.B.tocsr()
    Bf = B[:, prob.free].tocsc().tocsr()  # grip struts have fewer free entries: padded rows
    assert len(set(np.diff(Bf.indptr).tolist())) > 1
    R = StrutRows(Bf)
    rng = np.random.default_rng(0)
    for rows in (rng.choice(Bf.shape[0], 30, replace=False), np.array([3, 3, 0]), np.arange(0)):
        for Y in (rng.standard_normal(Bf.shape[1]), rng.standard_normal((Bf.shape[1], 5))):
            got = R.dot(rows, Y)
            want = np.asarray(Bf[rows] @ Y)
            bound = np.asarray(abs(Bf[rows]) @ np.abs(Y))
            assert got.shape == want.shape
            assert np.all(np.abs(got - want) <= 4 * np.finfo(float).eps * bound)
    # an F-ordered block of columns, as the face tangent holds them
    Yf = np.asfortranarray(rng.standard_normal((Bf.shape[1], 8)))[:, 2:6]
    rows = rng.choice(Bf.shape[0], 12, replace=False)
    bound = np.asarray(abs(Bf[rows]) @ np.abs(Yf))
    assert np.all(np.abs(R.dot(rows, Yf) - Bf[rows] @ Yf) <= 4 * np.finfo(float).eps * bound)


def test_an_empty_matrix_has_empty_rows() -> None:
    R = StrutRows(sp.csr_matrix((0, 4)))
    assert R.dot(np.arange(0), np.zeros(4)).shape == (0,)

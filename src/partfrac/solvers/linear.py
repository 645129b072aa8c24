"""Linear solvers behind one small interface: ``factorize(K) -> Factor`` with ``solve`` and inertia.

The event-driven drivers need, for each linear piece of the response, a solve with the
symmetric tangent stiffness and its inertia (how many negative eigenvalues it has: a stable
equilibrium under the current control has none). The default factors with SuperLU in
symmetric mode without pivoting (``diag_pivot_thresh=0``), so the factor is ``LDLᵀ`` up to
scaling and the signs of ``U``'s diagonal give the inertia (Sylvester's law).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray


class SingularStiffnessError(RuntimeError):
    """The stiffness matrix has a zero pivot: a mechanism the model did not remove."""


@dataclass
class Factor:
    """A factorization of a symmetric sparse matrix."""

    _lu: object
    n_negative: int
    min_abs_pivot: float
    max_abs_pivot: float

    def solve(self, b: NDArray[np.float64]) -> NDArray[np.float64]:
        return self._lu.solve(b)  # type: ignore[attr-defined, no-any-return]


def factorize(K: sp.spmatrix) -> Factor:
    """Factor a symmetric sparse matrix ``K`` (any format); raise on an exact zero pivot."""
    from scipy.sparse.linalg import splu

    Kc = sp.csc_matrix(K)
    try:
        lu = splu(
            Kc,
            permc_spec="MMD_AT_PLUS_A",
            diag_pivot_thresh=0.0,
            options={"SymmetricMode": True},
        )
    except RuntimeError as exc:  # "Factor is exactly singular"
        raise SingularStiffnessError(f"stiffness matrix is singular: {exc}") from exc
    piv = lu.U.diagonal()
    apiv = np.abs(piv)
    return Factor(
        _lu=lu,
        n_negative=int(np.count_nonzero(piv < 0)),
        min_abs_pivot=float(apiv.min()) if apiv.size else 1.0,
        max_abs_pivot=float(apiv.max()) if apiv.size else 1.0,
    )

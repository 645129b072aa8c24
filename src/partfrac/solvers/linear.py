"""Linear solvers behind one small interface: ``factorize(K, method) -> Factor`` with ``solve``.

The event-driven driver only ever factors symmetric positive (semi)definite matrices (the base
tangents: every kink strut on its stiff side, plus a ghost or residual stiffness), and solves
with them many times; stability and the loading/unloading choice are settled in the small
complementarity problem, not by the factor's inertia.

Methods
-------
``cholmod``
    Sparse Cholesky (supernodal, METIS/AMD ordering) from SuiteSparse through scikit-sparse.
    The fastest here (see ``BENCHMARKS.md`` and ``../shared/notes/linear-solvers.md``); needs
    Debian's ``libsuitesparse-dev`` and ``pip install "scikit-sparse<0.5"`` (the ``fast``
    extra).
``superlu``
    scipy's SuperLU in symmetric mode without pivoting (``diag_pivot_thresh=0``): always
    available; the factor is then ``LDLᵀ`` up to scaling, and the signs of ``U``'s diagonal
    give the inertia (Sylvester), reported as ``n_negative``.
``amg``
    No factor: conjugate gradients preconditioned by smoothed-aggregation algebraic multigrid
    (pyamg), each solve to a relative residual of 1e-13. For systems whose factor does not
    fit in memory (large 3D networks); slower per solve than a factor where one fits.
``auto``
    ``cholmod`` when importable, else ``superlu``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

METHODS = ("auto", "cholmod", "superlu", "amg")


class SingularStiffnessError(RuntimeError):
    """The stiffness matrix has a zero pivot: a mechanism the model did not remove."""


@lru_cache(maxsize=1)
def cholmod_available() -> bool:
    try:
        import sksparse.cholmod  # noqa: F401
    except ImportError:
        return False
    return True


@dataclass
class Factor:
    """A factorization of a symmetric sparse matrix.

    ``n_negative`` is the number of negative pivots (SuperLU; 0 for Cholesky, which fails on
    an indefinite matrix instead).
    """

    _solve: Any
    method: str
    n_negative: int
    min_abs_pivot: float
    max_abs_pivot: float

    def solve(self, b: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.asarray(self._solve(b))


def _cholmod(make: Any, Kc: sp.csc_matrix) -> Any:
    """Run a CHOLMOD step (``analyze`` or a factorization); a failure is a singular matrix."""
    from sksparse.cholmod import CholmodError
    from sksparse.cholmod import Factor as CholmodFactor

    try:
        out = make(Kc)
    except CholmodError as exc:
        raise SingularStiffnessError(f"stiffness matrix is not positive definite: {exc}") from exc
    if make.__name__ == "analyze":
        return out
    if not isinstance(out, CholmodFactor):  # pragma: no cover - defensive
        raise SingularStiffnessError("CHOLMOD returned no factor")
    d = out.D()
    return Factor(out, "cholmod", 0, float(np.abs(d).min()), float(np.abs(d).max()))


class Factorizer:
    """Factors matrices of one fixed sparsity pattern, reusing the symbolic analysis (the fill
    reducing ordering and the elimination tree) after the first (CHOLMOD); SuperLU and the
    iterative method redo theirs each time."""

    def __init__(self, method: str = "auto") -> None:
        self.method = resolve_method(method)
        self._symbolic: Any = None

    def factor(self, K: sp.spmatrix) -> Factor:
        if self.method != "cholmod":
            return factorize(K, self.method)
        from sksparse.cholmod import analyze

        Kc = sp.csc_matrix(K)
        if self._symbolic is None:
            self._symbolic = _cholmod(analyze, Kc)
        return _cholmod(self._symbolic.cholesky, Kc)


@dataclass
class _AMGSolve:
    K: sp.csr_matrix
    ml: Any
    rtol: float = 1e-13
    maxiter: int = 1000
    iterations: int = 0

    def _one(self, b: NDArray[np.float64]) -> NDArray[np.float64]:
        from scipy.sparse.linalg import cg

        nb = float(np.linalg.norm(b))
        if nb == 0.0:
            return np.zeros_like(b)
        count = [0]

        def cb(_: object) -> None:
            count[0] += 1

        x, info = cg(
            self.K,
            b,
            rtol=self.rtol,
            atol=0.0,
            maxiter=self.maxiter,
            M=self.ml.aspreconditioner(cycle="V"),
            callback=cb,
        )
        self.iterations += count[0]
        if info != 0:
            raise SingularStiffnessError(
                f"AMG-preconditioned CG did not reach rtol={self.rtol:g} in {self.maxiter} "
                "iterations (singular or badly conditioned stiffness)"
            )
        return np.asarray(x)

    def __call__(self, b: NDArray[np.float64]) -> NDArray[np.float64]:
        if b.ndim == 1:
            return self._one(b)
        return np.column_stack([self._one(b[:, j]) for j in range(b.shape[1])])


def _amg_factor(K: sp.spmatrix) -> Factor:
    try:
        import pyamg
    except ImportError as exc:  # pragma: no cover - pyamg is a dependency of the iterative path
        raise ValueError("method: 'amg' needs pyamg (pip install pyamg)") from exc
    Kr = sp.csr_matrix(K)
    ml = pyamg.smoothed_aggregation_solver(Kr, symmetry="hermitian", max_coarse=200)
    d = Kr.diagonal()
    return Factor(_AMGSolve(Kr, ml), "amg", 0, float(np.abs(d).min()), float(np.abs(d).max()))


def resolve_method(method: str) -> str:
    if method not in METHODS:
        raise ValueError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
    if method == "auto":
        return "cholmod" if cholmod_available() else "superlu"
    if method == "cholmod" and not cholmod_available():
        raise ValueError(
            "method: 'cholmod' needs scikit-sparse (apt-get install libsuitesparse-dev; "
            "pip install 'scikit-sparse<0.5'), which is not installed"
        )
    return method


def factorize(K: sp.spmatrix, method: str = "superlu") -> Factor:
    """Factor a symmetric sparse matrix ``K`` (any format); raise on a zero pivot.

    ``method`` is ``superlu`` (default: gives the inertia), ``cholmod`` or ``auto`` (positive
    definite matrices only).
    """
    method = resolve_method(method)
    if method == "amg":
        return _amg_factor(K)
    Kc = sp.csc_matrix(K)
    if method == "cholmod":
        from sksparse.cholmod import cholesky

        return _cholmod(cholesky, Kc)
    from scipy.sparse.linalg import splu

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
        _solve=lu.solve,
        method="superlu",
        n_negative=int(np.count_nonzero(piv < 0)),
        min_abs_pivot=float(apiv.min()) if apiv.size else 1.0,
        max_abs_pivot=float(apiv.max()) if apiv.size else 1.0,
    )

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
    extra), and an optimised BLAS for CHOLMOD to call (``libopenblas0-pthread``: with the
    reference BLAS a large 3D run takes 1.4× the time, see :func:`cholmod_blas`).
``superlu``
    scipy's SuperLU in symmetric mode without pivoting (``diag_pivot_thresh=0``): always
    available; the factor is then ``LDLᵀ`` up to scaling, and the signs of ``U``'s diagonal
    give the inertia (Sylvester), reported as ``n_negative``.
``amg``
    No factor: conjugate gradients preconditioned by smoothed-aggregation algebraic multigrid
    (pyamg), each solve to a relative residual of 1e-13. For systems whose factor does not
    fit in memory (large 3D networks); slower per solve than a factor where one fits.
``auto``
    A sparse factor where it fits in memory, the iterative method where it does not: the
    factor's size is predicted from the matrix order (:func:`predicted_factor_bytes`) and
    compared with a share of the memory available (:func:`memory_budget`); if it fits,
    ``cholmod`` when importable, else ``superlu``; if not, ``amg``. The choice is made per
    matrix, when it is first factored (:class:`Factorizer`), and reported as
    ``Factor.method``.

Memory model of the factor. With a nested-dissection ordering (METIS) the fill of the
Cholesky factor of a 3D network grows like ``n^(4/3)``; for partfrac's 3D strut networks
(the paper's gradation, ≈ 10 struts per particle) nnz(L) was 4.6, 2.85, 2.98 n^(4/3) at
n = 2.7·10³, 2.4·10⁴, 7.5·10⁴ free DOF, and the resident memory of the factor of
n = 2.6·10⁵ was 554 MB; the model (:func:`predicted_factor_bytes`, 11.2 bytes per entry
and a linear term for small systems) gives 634 MB there, 3.6 GB at 10⁶ free DOF
(≈ 3.6·10⁵ particles) and 13.4 GB at 2.7·10⁶ (10⁶ particles); see ``BENCHMARKS.md``. 2D
networks fill like ``n log n``, far less, so the 3D model is a safe bound for both.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from partfrac.errors import PartfracError
from partfrac.solvers.tuning import DEFAULT_TUNING

FloatArray = NDArray[np.float64]

METHODS = ("auto", "cholmod", "superlu", "amg")

#: nnz(L) ≈ FILL_COEFFICIENT · n^(4/3) + FILL_LINEAR · n for the factor of an n × n
#: strut-network stiffness (3D, METIS; see the module docstring): the first term is the
#: asymptotic fill (measured 2.85–2.98 n^(4/3)), the second the dense blocks of small
#: systems (4.6 n^(4/3) = 3 n^(4/3) + 22 n was measured at n = 2.7·10³).
FILL_COEFFICIENT = 3.0
FILL_LINEAR = 25.0
#: Resident bytes of a supernodal factor per stored value (8 bytes and the index and
#: supernode overhead: 1.38 measured at n = 2.6·10⁵).
BYTES_PER_ENTRY = 8.0 * 1.4
#: Share of the available memory that ``auto`` lets a factor take (the rest is left for the
#: low-rank columns, the driver's arrays and the other processes of the machine).
MEMORY_SHARE = 0.5


def predicted_factor_bytes(n: int) -> float:
    """Predicted resident size in bytes of the sparse Cholesky factor of an ``n × n`` (free
    DOF) strut-network stiffness: ``BYTES_PER_ENTRY · (FILL_COEFFICIENT · n^(4/3) +
    FILL_LINEAR · n)``."""
    order = float(n)
    return BYTES_PER_ENTRY * (FILL_COEFFICIENT * order ** (4.0 / 3.0) + FILL_LINEAR * order)


def memory_budget() -> float:
    """Bytes a factor may take under ``auto``: :data:`MEMORY_SHARE` of the memory available
    now (``MemAvailable`` of ``/proc/meminfo``; elsewhere the free physical pages)."""
    available = None
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    available = float(line.split()[1]) * 1024.0
                    break
    except OSError:  # pragma: no cover - not Linux
        pass
    if available is None:  # pragma: no cover - not Linux
        import os

        available = float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    return MEMORY_SHARE * available


def choose_method(n: int, method: str = "auto", budget: float | None = None) -> str:
    """The method ``factorize`` uses for an ``n × n`` matrix: ``method`` itself unless it is
    ``auto``, which picks a direct factor (``cholmod``, else ``superlu``) when
    :func:`predicted_factor_bytes` is within ``budget`` (default :func:`memory_budget`), and
    ``amg`` otherwise."""
    method = resolve_method(method) if method != "auto" else "auto"
    if method != "auto":
        return method
    limit = memory_budget() if budget is None else float(budget)
    if predicted_factor_bytes(n) > limit:
        return "amg"
    return "cholmod" if cholmod_available() else "superlu"


class SingularStiffnessError(PartfracError, RuntimeError):
    """The stiffness matrix has a zero pivot: a mechanism the model did not remove."""


@lru_cache(maxsize=1)
def cholmod_available() -> bool:
    try:
        import sksparse.cholmod  # noqa: F401
    except ImportError:
        return False
    return True


#: Shared-object name prefixes of optimised BLAS libraries, and of the reference BLAS
#: (netlib), as the dynamic loader maps them (``/proc/self/maps``)
OPTIMISED_BLAS = ("libopenblas", "libmkl", "libblis", "libatlas", "libsatlas", "libtatlas")
REFERENCE_BLAS = ("libblas",)


@dataclass(frozen=True)
class BlasInfo:
    """Which BLAS the sparse Cholesky (CHOLMOD) calls: ``kind`` is ``optimised`` (OpenBLAS,
    MKL, BLIS or ATLAS mapped into the process), ``reference`` (only netlib's ``libblas``)
    or ``unknown`` (no CHOLMOD, or not on Linux); ``files`` are the mapped libraries.

    CHOLMOD's supernodal factorization and its multi-column solves are dense BLAS-3 work:
    on the 8 000 count-matched spheres of ``benchmarks/tension_3d.py`` a whole 3D run took
    1.32–1.40× the CPU time with the reference BLAS that Debian's ``libsuitesparse-dev``
    installs by itself as with OpenBLAS (``libopenblas0-pthread``), side by side
    (``benchmarks/cholmod_blas.py``, BENCHMARKS.md). numpy's and scipy's own bundled
    OpenBLAS (``libscipy_openblas``) is not the one CHOLMOD links, and is not counted.
    """

    kind: str
    files: tuple[str, ...]


#: From this many unknowns on, a factorization with the reference BLAS warns
#: (:class:`SlowBlasWarning`): 3D 1A (7 252 free DOF) took 1.10–1.12× the CPU time with it,
#: the 8 000 spheres (20 634) 1.32–1.40×, 3D 2A (62 290) 1.69× (BENCHMARKS.md)
BLAS_WARN_MIN_DOF = 10_000


class SlowBlasWarning(UserWarning):
    """CHOLMOD calls the reference BLAS, which makes large factorizations slow."""


def cholmod_blas(maps: str | None = None) -> BlasInfo:
    """The BLAS that CHOLMOD calls in this process (imports scikit-sparse first, so that its
    libraries are loaded). ``maps`` is the text of ``/proc/self/maps`` (read where None)."""
    if not cholmod_available():
        return BlasInfo("unknown", ())
    if maps is None:
        try:
            with open("/proc/self/maps", encoding="utf-8", errors="replace") as fh:
                maps = fh.read()
        except OSError:
            return BlasInfo("unknown", ())
    files = sorted(
        {
            path
            for path in (line.split()[-1] for line in maps.splitlines() if "/" in line)
            if path.rsplit("/", 1)[-1].startswith(OPTIMISED_BLAS + REFERENCE_BLAS)
        }
    )
    names = [f.rsplit("/", 1)[-1] for f in files]
    if any(n.startswith(OPTIMISED_BLAS) for n in names):
        kind = "optimised"
    elif any(n.startswith(REFERENCE_BLAS) for n in names):
        kind = "reference"
    else:
        kind = "unknown"
    return BlasInfo(kind, tuple(files))


@lru_cache(maxsize=1)
def warn_reference_blas() -> None:
    """Warn once per process where CHOLMOD calls the reference BLAS (:func:`cholmod_blas`)."""
    import warnings

    info = cholmod_blas()
    if info.kind == "reference":
        warnings.warn(
            f"CHOLMOD calls the reference BLAS ({', '.join(info.files)}): its "
            "factorizations run 2-3x slower than with an optimised BLAS, whole 3D runs "
            "1.3-1.4x at 20 000 unknowns and 1.7x at 62 000; on Debian or Ubuntu install "
            "one with `apt-get install libopenblas0-pthread`",
            SlowBlasWarning,
            stacklevel=3,
        )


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

    def solve(
        self,
        b: NDArray[np.float64],
        block_bytes: int = DEFAULT_TUNING.solve_block_bytes,
    ) -> NDArray[np.float64]:
        """``K⁻¹ b`` (``b`` one vector or one column per right-hand side). CHOLMOD's solves
        of many columns go in blocks of ``block_bytes`` (``Tuning.solve_block_bytes``: about
        the size of the last-level cache, where the per-column cost is lowest; the same
        values to round-off: CHOLMOD's sums, and so a column's last bits, depend on how many
        columns it solves at once)."""
        if b.ndim == 2 and self.method.startswith("cholmod"):
            k = max(1, int(block_bytes // (8 * max(b.shape[0], 1))))
            if b.shape[1] > k:
                out = np.empty(b.shape, order="F")
                for s in range(0, b.shape[1], k):
                    out[:, s : s + k] = np.asarray(self._solve(b[:, s : s + k]))
                return out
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
    iterative method redo theirs each time. ``auto`` is settled by :func:`choose_method` at
    the first matrix and kept for the later ones (same order). ``near_nullspace`` (n × k,
    e.g. the rigid-body modes of the free DOFs) is handed to the iterative method."""

    def __init__(self, method: str = "auto", near_nullspace: FloatArray | None = None) -> None:
        self.requested = method
        self.method = method if method == "auto" else resolve_method(method)
        self.near_nullspace = near_nullspace
        self._symbolic: Any = None

    def factor(self, K: sp.spmatrix) -> Factor:
        if self.method == "auto":
            self.method = choose_method(int(K.shape[0]))
        if self.method == "amg":
            return _amg_factor(K, self.near_nullspace)
        if self.method != "cholmod":
            return factorize(K, self.method)
        from sksparse.cholmod import analyze

        Kc = sp.csc_matrix(K)
        if self._symbolic is None:
            if Kc.shape[0] >= BLAS_WARN_MIN_DOF:
                warn_reference_blas()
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


def rigid_body_modes(centres: FloatArray, dofs: NDArray[np.int64] | None = None) -> FloatArray:
    """``(n_dof, 3)`` (2D) or ``(n_dof, 6)`` (3D) rigid-body modes of nodes at ``centres``
    (``(n, dim)``, mm; DOF ``dim·node + axis``), restricted to ``dofs`` if given: the
    near-nullspace that smoothed aggregation needs for an elastic network (translations and
    infinitesimal rotations about the centroid)."""
    x = np.asarray(centres, dtype=np.float64)
    n, d = x.shape
    x = x - x.mean(axis=0)
    modes = []
    for a in range(d):
        t = np.zeros((n, d))
        t[:, a] = 1.0
        modes.append(t.ravel())
    for a, b in [(0, 1)] if d == 2 else [(0, 1), (1, 2), (2, 0)]:
        r = np.zeros((n, d))
        r[:, a], r[:, b] = -x[:, b], x[:, a]
        modes.append(r.ravel())
    out = np.stack(modes, axis=1)
    return out if dofs is None else out[dofs]


def _amg_factor(K: sp.spmatrix, near_nullspace: FloatArray | None = None) -> Factor:
    try:
        import pyamg
    except ImportError as exc:  # pragma: no cover - pyamg is a dependency of the iterative path
        raise ValueError("method: 'amg' needs pyamg (pip install pyamg)") from exc
    Kr = sp.csr_matrix(K)
    B = None if near_nullspace is None else np.asarray(near_nullspace, dtype=np.float64)
    if B is not None and B.shape[0] != Kr.shape[0]:
        raise ValueError(
            f"near_nullspace: expected {Kr.shape[0]} rows (one per DOF), got {B.shape[0]}"
        )
    ml = pyamg.smoothed_aggregation_solver(Kr, B=B, symmetry="hermitian", max_coarse=500)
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


@dataclass(frozen=True)
class Whitening:
    """The change of variables ``x = Pᵀ L⁻ᵀ y`` of a positive definite ``K = Pᵀ L Lᵀ P``
    (CHOLMOD's supernodal Cholesky with its fill-reducing permutation ``P``), in which
    ``xᵀ K x = yᵀ y``: a minimiser whose Hessian is near ``K`` sees one near the identity.
    Each map costs one triangular solve."""

    _f: Any
    _K: sp.csc_matrix

    def to_x(self, y: NDArray[np.float64]) -> NDArray[np.float64]:
        """``x = Pᵀ L⁻ᵀ y``."""
        return np.asarray(self._f.apply_Pt(self._f.solve_Lt(y, use_LDLt_decomposition=False)))

    def to_y(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """``y = Lᵀ P x``, computed as ``L⁻¹ P K x`` (no explicit ``L``)."""
        return self.gradient(np.asarray(self._K @ x))

    def gradient(self, g: NDArray[np.float64]) -> NDArray[np.float64]:
        """The gradient in ``y`` of a function whose gradient in ``x`` is ``g``: ``L⁻¹ P g``."""
        return np.asarray(self._f.solve_L(self._f.apply_P(g), use_LDLt_decomposition=False))


def whitening(K: sp.spmatrix) -> Whitening | None:
    """:class:`Whitening` of the positive definite ``K``, or None where CHOLMOD is not
    installed or ``K`` is not positive definite."""
    if not cholmod_available():
        return None
    from sksparse.cholmod import CholmodError, cholesky

    Kc = sp.csc_matrix(K)
    try:  # supernodal: an LLᵀ that fails on a matrix that is not positive definite
        f = cholesky(Kc, mode="supernodal")
    except CholmodError:
        return None
    return Whitening(f, Kc) if bool(np.all(f.D() > 0)) else None


#: :func:`solves_accurately`: the largest residual accepted, relative to the right-hand side
#: (∞-norms). A backward-stable solve leaves about 10⁻¹⁶ cond(K) of a random right-hand side,
#: so this accepts conditions up to about 10⁹–10¹⁰; the supernodal Cholesky breaks down only
#: near 10¹⁶, where the LDLᵀ fallback is asked. A factor of 3D 2A's singular stiffness (a
#: transverse pin on a node its struts do not tie to the body: pivots 10⁻¹¹ of the largest,
#: positive by round-off) left 24 % of a random right-hand side.
SOLVE_RESIDUAL_MAX = 1e-6


def solves_accurately(F: Factor, K: sp.spmatrix, tol: float = SOLVE_RESIDUAL_MAX) -> bool:
    """Whether the factor ``F`` of ``K`` solves ``K x = b`` for a fixed random ``b`` (seed 0)
    to a residual of at most ``tol ‖b‖_∞`` (∞-norm): one solve and one product, the check of
    a factor accepted on round-off (a pivot that is positive by the last bits only)."""
    n = int(K.shape[0])
    b = np.random.default_rng(0).standard_normal(n)
    with np.errstate(all="ignore"):
        x = F.solve(b)
        r = np.asarray(K @ x).ravel() - b
    res = float(np.abs(r).max(initial=0.0))
    return bool(np.isfinite(res) and res <= tol * float(np.abs(b).max(initial=0.0)))


def factorize_indefinite(K: sp.spmatrix) -> Factor:
    """A factorization of the symmetric (possibly indefinite) ``K`` with its number of negative
    pivots: CHOLMOD's simplicial LDLᵀ (fill-reducing order, no pivoting) where installed, else
    SuperLU in symmetric mode (:func:`factorize`). Also the fallback for a positive definite
    matrix so ill-conditioned that the supernodal Cholesky breaks down on it."""
    if cholmod_available():
        from sksparse.cholmod import CholmodError, cholesky

        try:
            f = cholesky(sp.csc_matrix(K), mode="simplicial")
            d = f.D()
            if np.all(np.isfinite(d)) and np.all(d != 0):
                ad = np.abs(d)
                return Factor(f, "cholmod-ldl", int(np.count_nonzero(d < 0)), ad.min(), ad.max())
        except CholmodError:
            pass
    return factorize(K, "superlu")

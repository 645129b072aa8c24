"""One BLAS thread while a driver runs, so that a result does not depend on the thread count.

numpy's OpenBLAS splits long dot products (``a @ b`` of vectors of ≳ 3·10⁴ entries) and
dense factorizations between its threads, and so sums in an order that depends on how many
threads it has: the same run gave energies that differed in the last digits with one thread
(as in a Dask worker, which sets ``OPENBLAS_NUM_THREADS=1``) and with two. The drivers'
dense algebra is small (vectors of the DOF, matrices of the active struts), so one thread
costs little, and it makes a result the same bit for bit whatever the number of threads or
workers. The sparse factorizations (CHOLMOD, SuperLU) are limited as well where they use a
threaded BLAS.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def single_blas_thread() -> Iterator[None]:
    """Run the block with every BLAS library loaded in the process limited to one thread.

    The libraries are those loaded when the block starts; the optional sparse Cholesky
    (scikit-sparse) is imported first, so that its BLAS is among them.
    """
    from threadpoolctl import threadpool_limits

    from partfrac.solvers.linear import cholmod_available

    cholmod_available()  # loads libcholmod and the BLAS it links, if installed
    with threadpool_limits(limits=1, user_api="blas"):
        yield

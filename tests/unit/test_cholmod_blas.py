"""Which BLAS CHOLMOD calls (``linear.cholmod_blas``), and the warning where it is the
reference BLAS: read from the loader's map of the process, given here as text."""

from __future__ import annotations

import warnings

import pytest
import scipy.sparse as sp

from partfrac.solvers import linear

needs_cholmod = pytest.mark.skipif(not linear.cholmod_available(), reason="no scikit-sparse")

# lines of /proc/self/maps as Debian 12 maps them (address, perms, offset, dev, inode, path)
NUMPY_OWN = (
    "7f0000000000-7f0000100000 r-xp 00000000 08:01 1 "
    "/site-packages/numpy.libs/libscipy_openblas64_-32a4b2a6.so\n"
)
NETLIB = (
    "7f1000000000-7f1000100000 r-xp 00000000 08:01 2 "
    "/usr/lib/x86_64-linux-gnu/blas/libblas.so.3.11.0\n"
)
OPENBLAS = (
    "7f2000000000-7f2000100000 r-xp 00000000 08:01 3 "
    "/usr/lib/x86_64-linux-gnu/openblas-pthread/libblas.so.3\n"
    "7f3000000000-7f3000100000 r-xp 00000000 08:01 4 "
    "/usr/lib/x86_64-linux-gnu/openblas-pthread/libopenblasp-r0.3.21.so\n"
)
ANON = (
    "7f4000000000-7f4000100000 rw-p 00000000 00:00 0\n"
    "7f5000000000-7f5000001000 r--p 00000000 00:00 0 [vdso]\n"
)


@needs_cholmod
def test_reference_blas_is_told_from_openblas() -> None:
    ref = linear.cholmod_blas(NUMPY_OWN + NETLIB + ANON)
    assert ref.kind == "reference"
    assert ref.files == ("/usr/lib/x86_64-linux-gnu/blas/libblas.so.3.11.0",)
    opt = linear.cholmod_blas(NUMPY_OWN + OPENBLAS + ANON)
    assert opt.kind == "optimised"
    assert len(opt.files) == 2  # the alternative's libblas.so.3 and the library behind it
    # numpy's bundled OpenBLAS is not CHOLMOD's: with nothing else mapped, unknown
    assert linear.cholmod_blas(NUMPY_OWN + ANON) == linear.BlasInfo("unknown", ())


@needs_cholmod
def test_this_process_names_a_mapped_library() -> None:
    """On Linux CHOLMOD's BLAS is mapped once scikit-sparse is imported."""
    info = linear.cholmod_blas()
    if info.kind == "unknown":
        pytest.skip("no /proc/self/maps or no BLAS library by a known name")
    assert info.files and all(f.startswith("/") for f in info.files)


@needs_cholmod
def test_large_factorization_with_reference_blas_warns_once(monkeypatch) -> None:  # noqa: ANN001
    monkeypatch.setattr(linear, "cholmod_blas", lambda: linear.BlasInfo("reference", ("/x",)))
    linear.warn_reference_blas.cache_clear()
    n = linear.BLAS_WARN_MIN_DOF
    K = sp.identity(n, format="csc") * 2.0
    with pytest.warns(linear.SlowBlasWarning, match="libopenblas0-pthread"):
        linear.Factorizer("cholmod").factor(K)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        linear.Factorizer("cholmod").factor(K)  # once per process
    linear.warn_reference_blas.cache_clear()


@needs_cholmod
def test_small_or_optimised_factorizations_do_not_warn(monkeypatch) -> None:  # noqa: ANN001
    linear.warn_reference_blas.cache_clear()
    monkeypatch.setattr(linear, "cholmod_blas", lambda: linear.BlasInfo("reference", ("/x",)))
    small = sp.identity(linear.BLAS_WARN_MIN_DOF - 1, format="csc") * 2.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        linear.Factorizer("cholmod").factor(small)
    monkeypatch.setattr(linear, "cholmod_blas", lambda: linear.BlasInfo("optimised", ("/y",)))
    big = sp.identity(linear.BLAS_WARN_MIN_DOF, format="csc") * 2.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        linear.Factorizer("cholmod").factor(big)
    linear.warn_reference_blas.cache_clear()

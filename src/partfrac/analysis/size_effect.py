"""Bažant's size effect law fitted to nominal strengths (SPEC §6, the paper's Eq. 10, Fig. 4).

The law is σ_N = B f_u / √(1 + d/d₀) with d₀ = λ₀ d_a. Squaring its inverse gives a line,

    Y = A X + C,   X = d / d_a,   Y = (f_u / σ_N)²,   C = 1 / B²,   A = C / λ₀,

(the paper prints ``Y = (f_u σ_N)²``, a typo) which :func:`fit_size_effect` fits by ordinary
least squares. The standard errors of A and C come from the OLS covariance
``s² (DᵀD)⁻¹`` (D = [X 1]) with ``s² = RSS / (n − 2)``; those of B = C^(−1/2), λ₀ = C / A and
d₀ = λ₀ d_a by first-order (delta-method) propagation, including the A–C covariance.
:attr:`SizeEffectFit.cov` gives the 2 × 2 covariance of (A, C) that
:mod:`partfrac.analysis.fracture` propagates to the fracture energy and process-zone length.
"""

from __future__ import annotations

import csv
import io
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from partfrac.errors import PartfracError

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

__all__ = [
    "SizeEffectFit",
    "SizeEffectFitError",
    "SizeTableError",
    "TABLE_MAX_BYTES",
    "fit_size_effect",
    "read_size_table",
    "size_effect_law",
]


class SizeEffectFitError(PartfracError, ValueError):
    """The data do not follow the size effect law with positive A and C."""


class SizeTableError(PartfracError, ValueError):
    """A size table (CSV of ``d``, ``sigma_N``) that cannot be read; the message names the
    file and, where it applies, the line and the column, never the file's text."""


#: Largest size table read, bytes (16 MiB): hundreds of thousands of (d, sigma_N) rows,
#: far more than any study; the bound refuses ``/dev/zero``-like or runaway inputs.
TABLE_MAX_BYTES = 16 * 1024 * 1024


@dataclass(frozen=True)
class SizeEffectFit:
    """The fitted size effect law and its data.

    Attributes
    ----------
    A, C
        Slope and intercept of ``Y = A X + C`` (dimensionless).
    B
        ``1/√C``: σ_N / f_u of vanishingly small specimens (dimensionless).
    lambda0
        ``C / A``: the transitional size in units of d_a (dimensionless).
    d0
        ``λ₀ d_a``, mm.
    A_stderr, C_stderr, B_stderr, lambda0_stderr, d0_stderr
        Standard errors (NaN when n = 2: no residual degrees of freedom).
    cov_AC
        Covariance of A and C.
    r2
        Coefficient of determination of the linear regression.
    n
        Number of (d, σ_N) points.
    d_a, f_u
        Reference size (mm) and strength (MPa) used.
    d, sigma_N
        The data (mm, MPa); ``X``, ``Y`` the regression variables.
    sizes, count, mean_sigma_N, std_sigma_N
        Per distinct size: the depth (mm), number of points, mean σ_N and its sample
        standard deviation (ddof = 1; NaN for a single point), MPa.
    """

    A: float
    C: float
    B: float
    lambda0: float
    d0: float
    A_stderr: float
    C_stderr: float
    B_stderr: float
    lambda0_stderr: float
    d0_stderr: float
    cov_AC: float
    r2: float
    n: int
    d_a: float
    f_u: float
    d: FloatArray
    sigma_N: FloatArray
    X: FloatArray
    Y: FloatArray
    sizes: FloatArray
    count: IntArray
    mean_sigma_N: FloatArray
    std_sigma_N: FloatArray

    @property
    def cov(self) -> FloatArray:
        """The OLS covariance matrix of ``(A, C)``, 2 × 2 (dimensionless):
        ``[[A_stderr², cov_AC], [cov_AC, C_stderr²]]`` (NaN when n = 2). A new array each call;
        what :func:`partfrac.analysis.fracture.fracture_parameters` propagates to G_f and c_f."""
        return np.array(
            [[self.A_stderr**2, self.cov_AC], [self.cov_AC, self.C_stderr**2]], dtype=np.float64
        )

    def predict(self, d: ArrayLike) -> FloatArray:
        """σ_N (MPa) of the fitted law at depths ``d`` (mm)."""
        return size_effect_law(d, self.B, self.d0, self.f_u)

    def by_size(self) -> dict[float, dict[str, float]]:
        """``{d: {"n", "mean", "std"}}`` of σ_N (MPa) per distinct depth d (mm)."""
        return {
            float(s): {"n": int(k), "mean": float(m), "std": float(sd)}
            for s, k, m, sd in zip(
                self.sizes, self.count, self.mean_sigma_N, self.std_sigma_N, strict=True
            )
        }

    def as_dict(self) -> dict[str, object]:
        """Plain numbers and lists (for JSON)."""
        keys = (
            "A C B lambda0 d0 A_stderr C_stderr B_stderr lambda0_stderr d0_stderr cov_AC r2 "
            "n d_a f_u"
        ).split()
        out: dict[str, object] = {k: getattr(self, k) for k in keys}
        out["n"] = int(self.n)
        for k in ("d", "sigma_N", "X", "Y", "sizes", "mean_sigma_N", "std_sigma_N"):
            out[k] = np.asarray(getattr(self, k)).tolist()
        out["count"] = self.count.tolist()
        out["by_size"] = {f"{s:g}": v for s, v in self.by_size().items()}
        return out


def _positive_array(name: str, value: ArrayLike, unit: str) -> FloatArray:
    try:
        arr = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected positive numbers in {unit}, got {value!r}") from exc
    bad = np.flatnonzero(~np.isfinite(arr) | (arr <= 0))
    if bad.size:
        raise ValueError(
            f"{name}: expected positive finite values in {unit}, got {arr[bad[:10]].tolist()} "
            f"at indices {bad[:10].tolist()}"
        )
    return arr


def _positive_scalar(name: str, value: float, unit: str) -> float:
    if not (isinstance(value, int | float | np.floating) and np.isfinite(value) and value > 0):
        raise ValueError(f"{name}: expected a positive finite number in {unit}, got {value!r}")
    return float(value)


def size_effect_law(d: ArrayLike, B: float, d0: float, f_u: float = 3.0) -> FloatArray:
    """σ_N = B f_u / √(1 + d/d₀), MPa (Eq. 10).

    Parameters
    ----------
    d
        Depths, mm.
    B
        Dimensionless strength parameter.
    d0
        Transitional size λ₀ d_a, mm.
    f_u
        Reference strength, MPa (the paper: f_u = f_t = 3 MPa).
    """
    dd = _positive_array("d", d, "mm")
    B = _positive_scalar("B", B, "(dimensionless)")
    d0 = _positive_scalar("d0", d0, "mm")
    f_u = _positive_scalar("f_u", f_u, "MPa")
    return B * f_u / np.sqrt(1.0 + dd / d0)


def fit_size_effect(
    d: ArrayLike, sigma_N: ArrayLike, *, d_a: float = 12.0, f_u: float = 3.0
) -> SizeEffectFit:
    """Fit the size effect law to nominal strengths by the linear regression Y = A X + C.

    Parameters
    ----------
    d
        Depth of each specimen, mm (repeat a depth for several random specimens of one size).
    sigma_N
        Nominal strength P_u / (b d) of each specimen, MPa.
    d_a
        Maximum aggregate size, mm (paper: 12 mm).
    f_u
        Reference strength, MPa (paper: f_u = f_t = 3 MPa).

    Raises
    ------
    ValueError
        If lengths differ, a value is not positive, or there are fewer than 2 distinct sizes.
    SizeEffectFitError
        (a ``ValueError``) if the fitted A ≤ 0 (σ_N does not fall with size: no size effect,
        or an inverse one) or C ≤ 0 (σ_N falls faster than the LEFM limit d^(−1/2), so no
        finite B exists).
    """
    dd = _positive_array("d", d, "mm")
    s = _positive_array("sigma_N", sigma_N, "MPa")
    if dd.size != s.size:
        raise ValueError(f"sigma_N: expected {dd.size} values (one per depth d), got {s.size}")
    d_a = _positive_scalar("d_a", d_a, "mm")
    f_u = _positive_scalar("f_u", f_u, "MPa")
    sizes, inverse, count = np.unique(dd, return_inverse=True, return_counts=True)
    if sizes.size < 2:
        raise ValueError(
            f"d: expected at least 2 distinct sizes to fit the size effect law, got "
            f"{sizes.size} ({sizes.tolist()} mm)"
        )
    X = dd / d_a
    Y = (f_u / s) ** 2
    n = int(X.size)
    # centred sums (better conditioned than the normal equations); A = 0 exactly for constant Y
    xm, ym = float(X.mean()), float(Y.mean())
    sxx = float(((X - xm) ** 2).sum())
    if np.all(Y == Y[0]):
        A, C, ym = 0.0, float(Y[0]), float(Y[0])
    else:
        A = float(((X - xm) * (Y - ym)).sum() / sxx)
        C = ym - A * xm
    resid = Y - (A * X + C)
    rss = float(resid @ resid)
    tss = float(((Y - ym) ** 2).sum())
    r2 = 1.0 - rss / tss if tss > 0 else 1.0
    s2 = rss / (n - 2) if n > 2 else float("nan")
    cov = s2 * np.array([[1.0 / sxx, -xm / sxx], [-xm / sxx, 1.0 / n + xm**2 / sxx]])
    var_A, var_C, cov_AC = float(cov[0, 0]), float(cov[1, 1]), float(cov[0, 1])
    if not A > 0:
        meaning = (
            "no size effect (σ_N independent of d; λ₀ = C/A infinite)"
            if A == 0
            else "an inverse size effect (σ_N grows with d; λ₀ = C/A negative)"
        )
        raise SizeEffectFitError(
            f"sigma_N: the fitted slope A = {A:.4g} is not positive: (f_u/σ_N)² does not grow "
            f"with d, which means {meaning}"
        )
    if not C > 0:
        raise SizeEffectFitError(
            f"sigma_N: the fitted intercept C = {C:.4g} is not positive: σ_N falls faster "
            "than the LEFM limit d^(-1/2), so no finite B = 1/√C exists"
        )
    B = C**-0.5
    lam = C / A
    # first-order propagation
    B_se = 0.5 * C**-1.5 * np.sqrt(var_C)
    g = np.array([-C / A**2, 1.0 / A])  # d(λ)/dA, d(λ)/dC
    var_lam = float(g @ cov @ g)
    lam_se = float(np.sqrt(var_lam)) if np.isfinite(var_lam) else float("nan")
    mean = np.bincount(inverse, weights=s) / count
    dev2 = np.bincount(inverse, weights=(s - mean[inverse]) ** 2)
    with np.errstate(invalid="ignore", divide="ignore"):
        std = np.where(count > 1, np.sqrt(dev2 / np.maximum(count - 1, 1)), np.nan)
    return SizeEffectFit(
        A=A,
        C=C,
        B=float(B),
        lambda0=float(lam),
        d0=float(lam * d_a),
        A_stderr=float(np.sqrt(var_A)),
        C_stderr=float(np.sqrt(var_C)),
        B_stderr=float(B_se),
        lambda0_stderr=lam_se,
        d0_stderr=lam_se * d_a,
        cov_AC=cov_AC,
        r2=float(r2),
        n=n,
        d_a=d_a,
        f_u=f_u,
        d=dd,
        sigma_N=s,
        X=X,
        Y=Y,
        sizes=sizes,
        count=count.astype(np.int64),
        mean_sigma_N=mean,
        std_sigma_N=std,
    )


def read_size_table(path: str | os.PathLike[str]) -> tuple[FloatArray, FloatArray]:
    """Read ``(d, sigma_N)`` from a CSV file with a header naming columns ``d`` and ``sigma_N``.

    Other columns are ignored; blank lines and lines starting with ``#`` are skipped.
    ``d`` in mm, ``sigma_N`` in MPa, both positive.

    Only a regular file of at most :data:`TABLE_MAX_BYTES` (16 MiB) is read
    (:func:`partfrac.io.files.read_bytes`); a UTF-8 byte order mark is skipped.

    Raises
    ------
    SizeTableError
        (a ``ValueError``) naming the file, and the column or row (1-based line number) at
        fault, never quoting its text: a missing file or one that is not a regular file or
        too large, not CSV, a missing column, a non-numeric or non-positive value, or no
        data rows.
    """
    from partfrac.errors import InputFileError
    from partfrac.io.files import read_bytes

    p = Path(path)
    try:
        text = read_bytes(p, max_bytes=TABLE_MAX_BYTES, what="size table").decode("utf-8-sig")
    except FileNotFoundError:
        raise SizeTableError(f"{p}: no such file (the size table)") from None
    except InputFileError as exc:  # not a regular file, or too large
        raise SizeTableError(str(exc)) from None
    except OSError as exc:
        raise SizeTableError(f"{p}: the size table cannot be read ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise SizeTableError(f"{p}: expected a UTF-8 text CSV file ({exc.reason})") from None
    lines = [
        (i, line)
        for i, line in enumerate(io.StringIO(text, newline=""), start=1)
        if line.strip() and not line.lstrip().startswith("#")
    ]
    try:
        return _size_rows(p, lines)
    except csv.Error as exc:  # e.g. a field over csv.field_size_limit() (131 072 characters)
        raise SizeTableError(
            f"{p}: not readable as CSV ({exc}); expected rows of numbers d,sigma_N"
        ) from None


def _size_rows(p: Path, lines: list[tuple[int, str]]) -> tuple[FloatArray, FloatArray]:
    """``(d, sigma_N)`` of the numbered non-blank lines of the size table ``p``."""
    if not lines:
        raise SizeTableError(f"{p}: empty file; expected a header with columns d,sigma_N")
    rows = list(csv.reader(line for _, line in lines))
    header = [h.strip() for h in rows[0]]
    cols = {}
    for name in ("d", "sigma_N"):
        if name not in header:
            raise SizeTableError(
                f"{p}: the header (line {lines[0][0]}) has no column {name!r}; expected d,sigma_N"
            )
        cols[name] = header.index(name)
    if len(rows) < 2:
        raise SizeTableError(f"{p}: no data rows after the header")
    out: dict[str, list[float]] = {"d": [], "sigma_N": []}
    unit = {"d": "mm", "sigma_N": "MPa"}
    for (lineno, _), row in zip(lines[1:], rows[1:], strict=True):
        for name, j in cols.items():
            if j >= len(row):
                raise SizeTableError(f"{p}: line {lineno} has no value in column {name!r}")
            text = row[j].strip()
            try:
                value = float(text)
            except ValueError:
                raise SizeTableError(
                    f"{p}: line {lineno}, column {name!r}: expected a number in {unit[name]}, "
                    f"got {len(text)} character(s) that are not one"
                ) from None
            if not (np.isfinite(value) and value > 0):
                raise SizeTableError(
                    f"{p}: line {lineno}, column {name!r}: expected a positive value in "
                    f"{unit[name]}, got {value!r}"
                )
            out[name].append(value)
    return np.asarray(out["d"]), np.asarray(out["sigma_N"])

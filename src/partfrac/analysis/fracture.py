"""Fracture energy and process-zone length from the notched size effect (SPEC §6, Eqs. 11–12).

The size effect fit of :mod:`partfrac.analysis.size_effect` on the peak loads of geometrically
similar notched beams gives the line ``Y = A X + C`` (``X = d/d_a``, ``Y = (f_u/σ_N)²``,
``σ_N = P_u/(b d)``). Its large-size (LEFM) asymptote ``σ_N² → f_u² d_a / (A d)`` compared
with LEFM, ``σ_N² = E G_f / (g(α₀) d)``, gives the paper's Eq. 11, and the size at which the
two asymptotes meet gives Eq. 12 (Bažant & Kazemi 1988):

    G_f = g(α₀) f_u² d_a / (A E)            [N/mm]   (Eq. 11)
    c_f = g(α₀) / g′(α₀) · λ₀ d_a            [mm]     (Eq. 12),   λ₀ = C / A.

Both are invariant to the reference values used in the regression: ``f_u² d_a / A`` and
``λ₀ d_a = d₀`` do not depend on the choice of d_a and f_u, *provided* the same d_a and f_u are
used here as in the fit (:func:`fracture_parameters` takes them from the fit).

Standard errors: first-order (delta-method) propagation of the fit's OLS covariance of
``(A, C)`` (:attr:`~partfrac.analysis.size_effect.SizeEffectFit.cov`):
``∂G_f/∂A = −G_f/A``, ``∂G_f/∂C = 0``, ``∂c_f/∂A = −c_f/A``, ``∂c_f/∂C = c_f/C``. E, g and g′
are treated as exact. For a bootstrap over realisations, :func:`fracture_energy_and_length`
maps arrays of (A, C) to arrays of (G_f, c_f) in one vectorised call.

The elastic modulus E (decision). Eq. 11 needs the *macroscopic* Young's modulus of the
material the beams are made of (the paper: "E = Young's modulus (macroscopic)"), not the
matrix E_m. The functions here just take E in MPa; the intended value for particle-model beams
is the modulus measured on the model's own elastic response (``partfrac elastic``, SPEC §4:
the paper got 33.8 GPa, partfrac's 2D networks give ≈ 27.6 GPa for 3A), because G_f is then
the fracture energy of the idealised material the beams really are. The particle model is 2D
per unit thickness (plane stress), so ``G = K²/E`` with that E; for a plane-strain continuum
pass ``E/(1 − ν²)``.

The geometry factor. ``K_I = σ_N √d k(α)`` with ``σ_N = P/(b d)``, so the LEFM energy release
rate is ``G = P² g(α)/(E b² d)`` with ``g(α) = k(α)²``. :func:`geometry_factor` computes g and
g′ for a three-point-bend beam of any span-to-depth ratio β = S/d from the crack compliance of
Guinea, Pastor, Planas & Elices (1998) (see there). The paper quotes g(1/6) = 6.07 and
g′(1/6) = 35.2 for its beams (S = 8d/3); the LEFM formula gives 7.47 and 45.5 for that geometry
(+23 % and +29 %; their ratio g/g′, which is all c_f depends on, differs by −4.7 %). We do not
know which formula or geometry the paper's numbers come from; they are nearer to, but still not,
this formula at S/d = 2.5 (6.47 and 39.3: +6.6 %, +11.6 %), which we believe to be the
proportions of the Bažant & Pfeiffer (1987) beams whose Eq. 11 the paper cites. Either choice is
available: pass ``g=PAPER_G, g_prime=PAPER_G_PRIME`` (``source = "given"``) to reproduce the
paper's Table 2 arithmetic, or ``alpha0``/``span_to_depth`` (``source = "computed"``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.polynomial import Polynomial
from numpy.typing import ArrayLike, NDArray

from partfrac.analysis.size_effect import SizeEffectFit
from partfrac.paper import G_FACTOR, G_PRIME_FACTOR, NOTCH_RATIO, SPAN_TO_DEPTH

FloatArray = NDArray[np.float64]

__all__ = [
    "PAPER_ALPHA0",
    "PAPER_G",
    "PAPER_G_PRIME",
    "PAPER_SPAN_TO_DEPTH",
    "FractureParameters",
    "crack_compliance",
    "fracture_energy_and_length",
    "fracture_parameters",
    "geometry_factor",
]

#: The paper's notch depth a₀/d and span-to-depth ratio S/d of its three-point-bend beams.
#: g(α₀) and g′(α₀) as printed in the paper for those beams (dimensionless). All four are
#: those of :mod:`partfrac.paper`.
PAPER_ALPHA0 = NOTCH_RATIO
PAPER_SPAN_TO_DEPTH = SPAN_TO_DEPTH
PAPER_G = G_FACTOR
PAPER_G_PRIME = G_PRIME_FACTOR

GeometrySource = Literal["given", "computed"]


# --- the geometry factor -------------------------------------------------------------------
#
# Guinea, G.V., Pastor, J.Y., Planas, J. & Elices, M. (1998), "Stress intensity factor,
# compliance and CMOD for a general three-point-bend beam", International Journal of Fracture
# 89, 103–116, Eqs. 20–23: the crack contribution to the load-point compliance is
#
#     C_crack = λ(α, β) / (E′ b),    λ = c₁(α) + β c₂(α) + β² c₃(α),
#     c_i(α) = a_i α³ ln(1 − α) + α² N_i(α) / D_i(α),
#
# with the coefficients below (E′ = E in plane stress). Each term is (a_i, N_i, D_i), the
# polynomials in ascending powers of α.
_TERMS: tuple[tuple[float, Polynomial, Polynomial], ...] = (
    (
        -0.378,
        Polynomial([0.29, 1.39, -1.6]),
        Polynomial([1.0, 0.54, -0.84]),
    ),
    (
        1.1,
        Polynomial([-3.22, -16.4, 28.1, -11.4]),
        Polynomial([1.0, -1.0]) * Polynomial([1.0, 4.7, -4.0]),
    ),
    (
        -0.176,
        Polynomial([8.91, -4.88, -0.435, 0.26]),
        Polynomial([1.0, -1.0]) ** 2 * Polynomial([1.0, 2.9]),
    ),
)
_ALPHA2 = Polynomial([0.0, 0.0, 1.0])


def _term_derivatives(alpha: float) -> FloatArray:
    """``[[c_i, c_i′, c_i″] for i = 1, 2, 3]`` at α, analytically (3 × 3)."""
    a = alpha
    ln = np.log1p(-a)
    # h = α³ ln(1 − α) and its first two derivatives
    h = a**3 * ln
    h1 = 3.0 * a**2 * ln - a**3 / (1.0 - a)
    h2 = 6.0 * a * ln - 6.0 * a**2 / (1.0 - a) - a**3 / (1.0 - a) ** 2
    out = np.empty((3, 3))
    for i, (coef, num, den) in enumerate(_TERMS):
        p = _ALPHA2 * num  # the rational part r = p / q
        q = den
        pv, p1, p2 = p(a), p.deriv(1)(a), p.deriv(2)(a)
        qv, q1, q2 = q(a), q.deriv(1)(a), q.deriv(2)(a)
        r = pv / qv
        w = p1 * qv - pv * q1
        r1 = w / qv**2
        r2 = (p2 * qv - pv * q2) / qv**2 - 2.0 * q1 * w / qv**3
        out[i] = (coef * h + r, coef * h1 + r1, coef * h2 + r2)
    return out


def _check_geometry(alpha: float, span_to_depth: float) -> tuple[float, float]:
    if not (
        isinstance(alpha, int | float | np.integer | np.floating)
        and not isinstance(alpha, bool)
        and np.isfinite(alpha)
        and 0.0 < alpha < 1.0
    ):
        raise ValueError(
            "alpha: expected the relative notch depth a0/d as a number in the open interval "
            f"(0, 1) (dimensionless), got {alpha!r}"
        )
    if not (
        isinstance(span_to_depth, int | float | np.integer | np.floating)
        and not isinstance(span_to_depth, bool)
        and np.isfinite(span_to_depth)
        and span_to_depth > 0.0
    ):
        raise ValueError(
            "span_to_depth: expected the span-to-depth ratio S/d as a positive finite number "
            f"(dimensionless), got {span_to_depth!r}"
        )
    return float(alpha), float(span_to_depth)


def crack_compliance(alpha: float, span_to_depth: float) -> float:
    """Dimensionless crack compliance λ(α, β) of a three-point-bend beam.

    The notch's contribution to the load-point compliance is ``λ / (E b)`` (mm/N with E in MPa
    and the thickness b in mm; plane stress, use ``E/(1 − ν²)`` for plane strain), after
    Guinea, Pastor, Planas & Elices (1998), Int. J. Fract. 89, 103–116, Eqs. 20–23.
    ``g(α) = ½ ∂λ/∂α`` (:func:`geometry_factor`).

    Parameters
    ----------
    alpha
        Relative crack (notch) depth a/d in (0, 1), dimensionless.
    span_to_depth
        Span over depth S/d > 0, dimensionless.
    """
    a, beta = _check_geometry(alpha, span_to_depth)
    c = _term_derivatives(a)[:, 0]
    return float(c[0] + beta * c[1] + beta**2 * c[2])


def geometry_factor(alpha: float, span_to_depth: float) -> tuple[float, float]:
    """``(g(α), g′(α))`` of a notched three-point-bend beam of span-to-depth ratio β = S/d.

    ``g = k²`` with ``K_I = σ_N √d k(α)`` and ``σ_N = P/(b d)``, so that the energy release
    rate is ``G = P² g(α) / (E b² d)`` (dimensionless g and g′ = dg/dα).

    Source: the crack compliance of G.V. Guinea, J.Y. Pastor, J. Planas & M. Elices (1998),
    "Stress intensity factor, compliance and CMOD for a general three-point-bend beam",
    International Journal of Fracture 89, 103–116, Eqs. 20–23 (a fit to numerical solutions
    for beams of any span-to-depth ratio; see :func:`crack_compliance`). By the Irwin–Kies
    relation ``G = (P²/2b) ∂C/∂a``, ``g = ½ ∂λ/∂α`` and ``g′ = ½ ∂²λ/∂α²``, both differentiated
    analytically (no step size). Checked against Srawley's (1976) formula for S/d = 4
    (tests/verification/test_geometry_factor.py: within 1 % in g for 0.2 ≤ α ≤ 0.7; the two
    fits part for shallow notches, −1.9 % at α = 0.15, −3.7 % at 0.1). For the paper's beams
    (α = 1/6, S/d = 8/3): g = 7.47, g′ = 45.5, against the printed 6.07 and 35.2 (see the
    module docstring).

    Parameters
    ----------
    alpha
        Relative notch depth a₀/d in (0, 1), dimensionless.
    span_to_depth
        Span over depth S/d > 0, dimensionless. The source fits beams of usual proportions;
        the tests check it at S/d = 4 and S/d → ∞ only, so very short beams (S/d well below
        2.5) are an extrapolation we have not checked.

    Raises
    ------
    ValueError
        Naming ``alpha`` or ``span_to_depth``, with the expected range and the value received.
    """
    a, beta = _check_geometry(alpha, span_to_depth)
    c = _term_derivatives(a)
    weights = np.array([1.0, beta, beta**2])
    lam1 = float(weights @ c[:, 1])
    lam2 = float(weights @ c[:, 2])
    return 0.5 * lam1, 0.5 * lam2


# --- G_f and c_f from the size effect fit ---------------------------------------------------


def _positive(name: str, value: float, unit: str) -> float:
    if not (
        isinstance(value, int | float | np.integer | np.floating)
        and not isinstance(value, bool)
        and np.isfinite(value)
        and value > 0
    ):
        raise ValueError(f"{name}: expected a positive finite number in {unit}, got {value!r}")
    return float(value)


def fracture_energy_and_length(
    A: ArrayLike,
    C: ArrayLike,
    *,
    E: float,
    d_a: float,
    f_u: float,
    g: float,
    g_prime: float,
) -> tuple[FloatArray, FloatArray]:
    """``(G_f, c_f)`` from the slope A and intercept C of ``Y = A X + C`` (Eqs. 11–12).

    Vectorised for bootstraps: A and C broadcast against each other and the result has their
    broadcast shape (0-d arrays for scalars; ``float(...)`` them). Where ``A ≤ 0`` or
    ``C ≤ 0`` (no size effect, an inverse one, or a decline faster than LEFM: no finite
    B, λ₀) both results are NaN, so a bootstrap can count such resamples with ``np.isnan``.

    Parameters
    ----------
    A, C
        Slope and intercept of the regression (dimensionless), made with these d_a and f_u.
    E
        Macroscopic elastic modulus of the material, MPa (see the module docstring).
    d_a
        Reference size of the regression's ``X = d/d_a``, mm.
    f_u
        Reference strength of the regression's ``Y = (f_u/σ_N)²``, MPa.
    g, g_prime
        Geometry factor g(α₀) and its derivative g′(α₀) (dimensionless).

    Returns
    -------
    G_f
        Fracture energy ``g f_u² d_a / (A E)``, N/mm.
    c_f
        Effective process-zone length ``(g/g′) (C/A) d_a``, mm.
    """
    E = _positive("E", E, "MPa")
    d_a = _positive("d_a", d_a, "mm")
    f_u = _positive("f_u", f_u, "MPa")
    g = _positive("g", g, "(dimensionless)")
    g_prime = _positive("g_prime", g_prime, "(dimensionless)")
    a, c = np.broadcast_arrays(np.asarray(A, dtype=np.float64), np.asarray(C, dtype=np.float64))
    ok = (a > 0) & (c > 0)
    safe_a = np.where(ok, a, 1.0)
    G_f = np.where(ok, g * f_u**2 * d_a / (safe_a * E), np.nan)
    c_f = np.where(ok, (g / g_prime) * (c / safe_a) * d_a, np.nan)
    return np.asarray(G_f, dtype=np.float64), np.asarray(c_f, dtype=np.float64)


@dataclass(frozen=True)
class FractureParameters:
    """G_f and c_f of the notched size effect, with first-order standard errors.

    Attributes
    ----------
    G_f, G_f_stderr
        Fracture energy (Eq. 11) and its standard error, N/mm.
    c_f, c_f_stderr
        Effective process-zone length (Eq. 12) and its standard error, mm.
    cov_G_f_c_f
        Covariance of G_f and c_f, N (N/mm × mm).
    B, B_stderr, lambda0, lambda0_stderr
        The size effect law's parameters from the fit (dimensionless).
    A, C
        The fit's slope and intercept (dimensionless).
    g, g_prime
        g(α₀) and g′(α₀) used (dimensionless).
    source
        ``"given"`` (the caller passed g, g′) or ``"computed"`` (:func:`geometry_factor`).
    alpha0, span_to_depth
        The geometry g, g′ were computed for (dimensionless); None when given.
    E
        Elastic modulus used, MPa.
    d_a, f_u
        The fit's reference size (mm) and strength (MPa).
    n
        Number of (d, σ_N) points of the fit.
    """

    G_f: float
    G_f_stderr: float
    c_f: float
    c_f_stderr: float
    cov_G_f_c_f: float
    B: float
    B_stderr: float
    lambda0: float
    lambda0_stderr: float
    A: float
    C: float
    g: float
    g_prime: float
    source: GeometrySource
    alpha0: float | None
    span_to_depth: float | None
    E: float
    d_a: float
    f_u: float
    n: int

    def as_dict(self) -> dict[str, object]:
        """Plain numbers (for JSON): ``B``, ``lambda0``, ``G_f`` [N/mm], ``c_f`` [mm], each
        with ``*_stderr``, and ``cov_G_f_c_f``, ``A``, ``C``, ``g``, ``g_prime``, ``source``,
        ``alpha0``, ``span_to_depth`` (null when given), ``E`` [MPa], ``d_a`` [mm],
        ``f_u`` [MPa], ``n`` and ``units``."""
        keys = (
            "B B_stderr lambda0 lambda0_stderr G_f G_f_stderr c_f c_f_stderr cov_G_f_c_f "
            "A C g g_prime source alpha0 span_to_depth E d_a f_u n"
        ).split()
        out: dict[str, object] = {k: getattr(self, k) for k in keys}
        out["units"] = {"G_f": "N/mm", "c_f": "mm", "E": "MPa", "d_a": "mm", "f_u": "MPa"}
        return out


def fracture_parameters(
    fit: SizeEffectFit,
    *,
    E: float,
    g: float | None = None,
    g_prime: float | None = None,
    alpha0: float | None = None,
    span_to_depth: float | None = None,
    d_a: float | None = None,
    f_u: float | None = None,
) -> FractureParameters:
    """G_f (Eq. 11) and c_f (Eq. 12) with delta-method standard errors from a size effect fit.

    Give either ``g`` and ``g_prime`` (``source = "given"``; for the paper's beams
    ``PAPER_G``, ``PAPER_G_PRIME``) or ``alpha0`` and ``span_to_depth`` (``source =
    "computed"`` by :func:`geometry_factor`), not both.

    Parameters
    ----------
    fit
        Size effect fit on the notched beams' peak loads (:func:`fit_size_effect`).
    E
        Macroscopic elastic modulus of the material, MPa (see the module docstring).
    g, g_prime
        g(α₀) and g′(α₀), dimensionless, positive.
    alpha0
        Relative notch depth a₀/d in (0, 1), dimensionless.
    span_to_depth
        Span-to-depth ratio S/d > 0, dimensionless.
    d_a, f_u
        Optional: the reference size (mm) and strength (MPa); taken from ``fit``, and if given
        they must equal the fit's (G_f and c_f are only meaningful with the regression's own).

    Raises
    ------
    ValueError
        For a non-positive E, an incomplete or doubled choice of g/g′ vs geometry, a geometry
        out of range, or d_a/f_u different from the fit's.
    """
    E = _positive("E", E, "MPa")
    for name, value, own, unit in (("d_a", d_a, fit.d_a, "mm"), ("f_u", f_u, fit.f_u, "MPa")):
        if value is not None and not np.isclose(
            _positive(name, value, unit), own, rtol=1e-12, atol=0.0
        ):
            raise ValueError(
                f"{name}: expected the fit's own value {own:g} {unit} (the regression's "
                f"reference; G_f and c_f need the same), got {value!r}"
            )
    given = g is not None or g_prime is not None
    geometry = alpha0 is not None or span_to_depth is not None
    source: GeometrySource
    where: tuple[float, float] | None = None
    if given and geometry:
        raise ValueError(
            "g: expected either g and g_prime (given) or alpha0 and span_to_depth (computed), "
            f"got g={g!r}, g_prime={g_prime!r}, alpha0={alpha0!r}, "
            f"span_to_depth={span_to_depth!r}"
        )
    if given:
        if g is None or g_prime is None:
            missing = "g_prime" if g_prime is None else "g"
            raise ValueError(
                f"{missing}: expected g and g_prime together (dimensionless), got g={g!r}, "
                f"g_prime={g_prime!r}"
            )
        gv = _positive("g", g, "(dimensionless)")
        gp = _positive("g_prime", g_prime, "(dimensionless)")
        source = "given"
    elif geometry:
        if alpha0 is None or span_to_depth is None:
            missing = "span_to_depth" if span_to_depth is None else "alpha0"
            raise ValueError(
                f"{missing}: expected alpha0 and span_to_depth together (dimensionless), got "
                f"alpha0={alpha0!r}, span_to_depth={span_to_depth!r}"
            )
        try:
            where = _check_geometry(alpha0, span_to_depth)
        except ValueError as exc:
            raise ValueError(str(exc).replace("alpha:", "alpha0:", 1)) from None
        gv, gp = geometry_factor(*where)
        if not (gv > 0 and gp > 0):
            raise ValueError(
                f"span_to_depth: the geometry (alpha0={alpha0!r}, span_to_depth="
                f"{span_to_depth!r}) gives g = {gv:.4g}, g' = {gp:.4g}; expected both positive"
            )
        source = "computed"
    else:
        raise ValueError(
            "g: expected either g and g_prime (given) or alpha0 and span_to_depth (computed), "
            "got none of them"
        )
    G_f, c_f = (
        float(v)
        for v in fracture_energy_and_length(
            fit.A, fit.C, E=E, d_a=fit.d_a, f_u=fit.f_u, g=gv, g_prime=gp
        )
    )
    # delta method: rows d(G_f)/d(A, C) and d(c_f)/d(A, C)
    jac = np.array([[-G_f / fit.A, 0.0], [-c_f / fit.A, c_f / fit.C]])
    cov = jac @ fit.cov @ jac.T
    return FractureParameters(
        G_f=G_f,
        G_f_stderr=float(np.sqrt(cov[0, 0])),
        c_f=c_f,
        c_f_stderr=float(np.sqrt(cov[1, 1])),
        cov_G_f_c_f=float(cov[0, 1]),
        B=fit.B,
        B_stderr=fit.B_stderr,
        lambda0=fit.lambda0,
        lambda0_stderr=fit.lambda0_stderr,
        A=fit.A,
        C=fit.C,
        g=gv,
        g_prime=gp,
        source=source,
        alpha0=None if where is None else where[0],
        span_to_depth=None if where is None else where[1],
        E=E,
        d_a=fit.d_a,
        f_u=fit.f_u,
        n=fit.n,
    )

"""One strut against its closed forms (SPEC §2–§3): Eqs. 1–3, the triangular envelope, the
paper's unloading rule and the secant option, energies along any path, Eqs. 5–9, snapback.

Tolerances. Every quantity below is a closed form evaluated in a few floating-point
operations, both by the law and by the test (in another order), so they agree to a few ulp:
``REL = 1e-13`` relative (about 500 ulp) is far above round-off and far below any modelling
error (a wrong slope, a missed segment or a wrong sign changes results by O(1)).
Forces are compared relative to the strut's strength P_t, elongations relative to Δ_f.
"""

from __future__ import annotations

import dataclasses
from fractions import Fraction

import numpy as np
import pytest

from partfrac.material.law import Branch, Matrix, StrutLaw, series_stiffness

REL = 1e-13
PAPER = Matrix()  # G_f = 0.024 N/mm, f_t = 3 MPa, E_m = 30 000 MPa, E_a = 180 000 MPa


def random_struts(seed: int, n: int = 500, thickness: float = 1.0):
    """Random 2D strut geometries of the paper's model: radii 0.5–6 mm, L between the contact
    r_i + r_j and the influence limit β (r_i + r_j), γ = 0.9, A = 2 min(r) b."""
    rng = np.random.default_rng(seed)
    r_i = rng.uniform(0.5, 6.0, n)
    r_j = rng.uniform(0.5, 6.0, n)
    L = (r_i + r_j) * rng.uniform(1.0, 1.65, n)
    L_i, L_j = 0.9 * r_i, 0.9 * r_j
    L_m = L - L_i - L_j
    A = 2.0 * np.minimum(r_i, r_j) * thickness
    return L_i, L_j, L_m, A


def law_of(material: Matrix = PAPER, seed: int = 0, n: int = 500) -> StrutLaw:
    return StrutLaw.from_segments(*random_struts(seed, n), material)


def virgin_path(law: StrutLaw, delta: np.ndarray) -> np.ndarray:
    """Forces of struts pulled monotonically to ``delta`` (one elongation per strut)."""
    kappa = law.update_kappa(delta, law.initial_kappa())
    return law.force(delta, kappa)


def assert_within(actual, expected, atol) -> None:
    """``|actual − expected| ≤ atol`` elementwise (``atol`` may be an array: per-strut scales)."""
    err = np.abs(np.asarray(actual) - np.asarray(expected))
    bad = np.flatnonzero(~(err <= atol))
    assert bad.size == 0, f"{bad.size} entries off, worst {err.max():.3e} (atol {np.max(atol):.3e})"


# ---------------------------------------------------------------- Eqs. 1–3 by hand
def test_series_stiffness_by_hand() -> None:
    # r_i = 6, r_j = 4, L = 14 mm, b = 1: L_i = 5.4, L_j = 3.6, L_m = 5 mm, A = 8 mm².
    # S_i = E_a A / L_i = 800000/3, S_j = 400000, S_m = E_m A / L_m = 48000 N/mm, and
    # 1/S = (3 + 2 + 50/3) / 800000 = 13 / 480000, so S = 480000/13 N/mm; S_a = 160000 N/mm.
    S, S_a = series_stiffness(
        np.array([5.4]), np.array([3.6]), np.array([5.0]), np.array([8.0]), 180000.0, 30000.0
    )
    S_exact = Fraction(480000, 13)
    assert S[0] == pytest.approx(float(S_exact), rel=REL)
    assert S_a[0] == pytest.approx(160000.0, rel=REL)
    law = StrutLaw.from_segments([5.4], [3.6], [5.0], [8.0], PAPER)
    assert law.S[0] == pytest.approx(float(S_exact), rel=REL)
    assert law.P_t[0] == pytest.approx(8.0 * 3.0, rel=REL)  # A f_t, N
    assert law.d_p[0] == pytest.approx(float(24 / S_exact), rel=REL)  # A f_t / S, mm
    assert law.d_f[0] == pytest.approx(2 * 0.024 / 3.0, rel=REL)  # 2 G_f / f_t, mm


def test_series_stiffness_random_geometries() -> None:
    L_i, L_j, L_m, A = random_struts(1)
    law = StrutLaw.from_segments(L_i, L_j, L_m, A, PAPER)
    S_i, S_j, S_m = PAPER.E_a * A / L_i, PAPER.E_a * A / L_j, PAPER.E_m * A / L_m
    np.testing.assert_allclose(law.S, 1.0 / (1.0 / S_i + 1.0 / S_m + 1.0 / S_j), rtol=REL)
    np.testing.assert_allclose(law.S_a, 1.0 / (1.0 / S_i + 1.0 / S_j), rtol=REL)


# ---------------------------------------------------------------- the envelope
def test_virgin_path_is_the_triangle() -> None:
    law = law_of()
    assert not law.snapback.any()  # paper properties, realistic struts: none snaps back
    d_p = law.A * PAPER.f_t / law.S
    d_f = 2.0 * PAPER.G_f / PAPER.f_t
    np.testing.assert_allclose(law.d_p, d_p, rtol=REL)
    np.testing.assert_allclose(law.d_f, d_f, rtol=REL)
    P_t = law.A * PAPER.f_t
    for t in np.linspace(-1.0, 1.0, 9):  # compression and the rising branch
        assert_within(virgin_path(law, t * d_p), law.S * t * d_p, REL * P_t.max())
    for t in np.linspace(0.0, 1.0, 11):  # the softening branch, linear from (Δ_p, P_t) to Δ_f
        delta = d_p + t * (d_f - d_p)
        assert_within(virgin_path(law, delta), (1.0 - t) * P_t, REL * P_t)
    for t in (1.0, 1.5, 10.0):  # a fully formed crack carries nothing
        assert np.all(virgin_path(law, t * d_f * np.ones(law.n_struts)) == 0.0)
    # the softening slope k_s = −P_t / (Δ_f − Δ_p) and the envelope agree
    np.testing.assert_allclose(law.k_s, -P_t / (d_f - d_p), rtol=REL)
    np.testing.assert_allclose(law.envelope(law.d_p), P_t, rtol=REL)
    # the branches: elastic up to Δ_p, softening beyond
    kappa0 = law.initial_kappa()
    assert np.all(law.branch(0.5 * d_p, kappa0) == Branch.ELASTIC)
    assert np.all(law.branch(d_p, kappa0, side=1) == Branch.SOFTENING)
    assert np.all(law.branch(d_p, kappa0, side=-1) == Branch.ELASTIC)


def test_fully_broken_strut_dissipates_G_f_A() -> None:
    # ½ P_t Δ_f = ½ A f_t · 2 G_f / f_t = G_f A: closed forms, to a few ulp.
    for seed, material in enumerate(
        [PAPER, Matrix(f_t=1.5), Matrix(G_f=0.24), Matrix(unloading="secant")]
    ):
        L_i, L_j, L_m, A = random_struts(10 + seed, thickness=2.5)
        law = StrutLaw.from_segments(L_i, L_j, L_m, A, material)
        assert not law.snapback.any()
        G_f_A = material.G_f * A
        for kappa in (law.d_f, 1.7 * law.d_f):
            k = law.update_kappa(kappa, law.initial_kappa())
            np.testing.assert_allclose(law.dissipated_energy(k), G_f_A, rtol=1e-14)
            assert np.all(law.stored_energy(kappa, k) == 0.0)
        np.testing.assert_allclose(law.fracture_energy, G_f_A, rtol=1e-14)


# ---------------------------------------------------------------- unloading and reloading
@pytest.mark.parametrize("t", [0.0, 0.1, 0.5, 0.9, 0.999])
def test_parallel_unloading_rule(t: float) -> None:
    law = law_of(seed=2)
    kappa = law.d_p + t * (law.d_f - law.d_p)  # damaged (for t > 0), on the envelope
    kappa = law.update_kappa(kappa, law.initial_kappa())
    P_k = law.P_t * (1.0 - t)
    atol = REL * law.P_t
    d_pl = kappa - P_k / law.S
    assert_within(law.delta_pl(kappa), np.where(t > 0, d_pl, 0.0), REL * law.d_f)
    if t == 0.0:
        return  # at the peak the strut is still virgin: nothing to unload
    # the unloading line: slope S, zero force at Δ_pl
    for s in np.linspace(0.0, 1.0, 7):
        delta = d_pl + s * (kappa - d_pl)
        assert_within(law.force(delta, kappa), law.S * (delta - d_pl), atol)
    # the open crack between 0 and Δ_pl carries nothing
    for s in np.linspace(0.0, 1.0, 5):
        assert np.all(np.abs(law.force(s * d_pl, kappa)) <= atol)
    # compression: linear, S, unaffected by the damage
    for s in (-1e-6, -0.3, -3.0):
        delta = s * law.d_p
        np.testing.assert_allclose(law.force(delta, kappa), law.S * delta, rtol=REL)
    # reloading retraces the line up to κ and then follows the envelope (κ grows)
    for delta in np.linspace(-0.5 * law.d_p, kappa + 0.5 * (law.d_f - kappa), 23):
        k_new = law.update_kappa(delta, kappa)
        expected = np.where(
            delta <= 0,
            law.S * delta,
            np.where(
                delta <= kappa,
                np.maximum(law.S * (delta - d_pl), 0.0),
                law.P_t + law.k_s * (delta - law.d_p),
            ),
        )
        assert_within(law.force(delta, k_new), expected, atol)
    # the branch names and their tangents
    mid = 0.5 * (d_pl + kappa)
    assert np.all(law.branch(mid, kappa) == Branch.UNLOADING)
    assert np.all(law.branch(0.5 * d_pl, kappa) == Branch.OPEN)
    assert np.all(law.branch(-law.d_p, kappa) == Branch.CLOSED)
    assert np.all(law.branch(kappa, kappa, side=1) == Branch.SOFTENING)
    assert np.all(law.branch(kappa, kappa, side=-1) == Branch.UNLOADING)
    k_tan = law.tangent(np.full(law.n_struts, Branch.UNLOADING, dtype=np.int8), kappa)
    np.testing.assert_array_equal(k_tan, law.S)


def test_secant_unloading_goes_back_to_the_origin() -> None:
    law = law_of(Matrix(unloading="secant"), seed=3)
    assert law.secant
    t = 0.4
    kappa = law.d_p + t * (law.d_f - law.d_p)
    P_k = law.P_t * (1.0 - t)
    assert np.all(law.delta_pl(kappa) == 0.0)
    for s in np.linspace(0.0, 1.0, 9):
        delta = s * kappa
        assert_within(law.force(delta, kappa), P_k / kappa * delta, REL * law.P_t)
    for s in (-0.01, -1.0):  # compression is still the initial tangent
        np.testing.assert_allclose(law.force(s * law.d_p, kappa), law.S * s * law.d_p, rtol=REL)
    k_tan = law.tangent(np.full(law.n_struts, Branch.UNLOADING, dtype=np.int8), kappa)
    np.testing.assert_allclose(k_tan, P_k / kappa, rtol=REL)


# ---------------------------------------------------------------- energies along a path
def integrate_path(law: StrutLaw, turns: list[np.ndarray], h: float):
    """Walk every strut through the turning points ``turns`` (arrays, mm) in steps of at most
    ``h`` (mm), each leg ending exactly on its turning point. Returns the trapezoidal work
    ``∫ P dΔ`` and stored + dissipated energy at every step, and the largest step taken."""
    delta = np.zeros(law.n_struts)
    kappa = law.initial_kappa()
    P = law.force(delta, kappa)
    W = np.zeros(law.n_struts)
    W_hist, E_hist, h_max = [], [], 0.0
    for target in turns:
        n = int(np.ceil(np.abs(target - delta).max() / h))
        start = delta
        for s in np.linspace(0.0, 1.0, n + 1)[1:]:
            new = start + s * (target - start)
            kappa = law.update_kappa(new, kappa)
            P_new = law.force(new, kappa)
            W = W + 0.5 * (P + P_new) * (new - delta)
            h_max = max(h_max, float(np.abs(new - delta).max()))
            delta, P = new, P_new
            W_hist.append(W.copy())
            E_hist.append(law.stored_energy(delta, kappa) + law.dissipated_energy(kappa))
    return np.array(W_hist), np.array(E_hist), h_max


@pytest.mark.parametrize("unloading", ["parallel", "secant"])
def test_stored_plus_dissipated_equals_work_along_any_path(unloading: str) -> None:
    law = law_of(Matrix(unloading=unloading), seed=4, n=50)
    d_p, d_f = law.d_p, law.d_f
    turns = [  # load into softening, unload into the open range, compress, reload past κ, ...
        d_p + 0.3 * (d_f - d_p),
        0.2 * d_p,
        -0.8 * d_p,
        d_p + 0.6 * (d_f - d_p),
        d_p + 0.5 * (d_f - d_p),
        -0.1 * d_p,
        1.3 * d_f,
        0.5 * d_f,
    ]
    errors = []
    for h in (d_f.max() / 200, d_f.max() / 800):
        W, E, h_max = integrate_path(law, turns, h)
        err = np.abs(W - E).max(axis=0)
        # The force is continuous and piecewise linear in Δ along each monotone leg, so the
        # trapezoid is exact except on the steps that contain a kink, each off by at most
        # |jump of slope| h²/8 ≤ (S + |k_s|) h²/8; a leg crosses at most 4 kinks (0, Δ_pl, κ,
        # Δ_f). Plus round-off of the sums (1e-13 of the energy scale P_t Δ_f).
        bound = len(turns) * 4 * (law.S + np.abs(law.k_s)) * h_max**2 / 8
        assert np.all(err <= bound + 1e-13 * law.P_t * d_f)
        errors.append(err.max())
    # and the error does shrink with the step, quadratically (×16 for a ×4 smaller step)
    assert errors[1] <= errors[0] / 8
    # at the end every strut is fully broken: everything was dissipated, exactly G_f A
    np.testing.assert_allclose(E[-1], law.G_f * law.A, rtol=1e-14)


# ---------------------------------------------------------------- Eqs. 5–9: the matrix layer
def test_matrix_strain_is_the_series_decomposition() -> None:
    m = PAPER
    L_i, L_j, L_m, A = random_struts(5)
    law = StrutLaw.from_segments(L_i, L_j, L_m, A, m)
    S_i, S_j = m.E_a * A / L_i, m.E_a * A / L_j
    eps_p = m.f_t / m.E_m
    eps_f = 2.0 * m.G_f / (L_m * m.f_t)  # Eq. 5
    E_s = -m.f_t / (eps_f - eps_p)  # Eq. 6
    # the matrix strain (Eq. 7) with the particle segments in series (Eqs. 8–9, sign of
    # Eq. 8): Δ = P/S_i + P/S_j + L_m ε
    for t in (-1.0, 0.3, 1.0):  # elastic, incl. compression: σ = E_m ε
        delta = t * law.d_p
        kappa = law.update_kappa(delta, law.initial_kappa())
        P = law.force(delta, kappa)
        eps = law.matrix_strain(delta, kappa)
        np.testing.assert_allclose(delta, P / S_i + P / S_j + L_m * eps, rtol=REL)
        np.testing.assert_allclose(P / A, m.E_m * eps, rtol=REL)
        # the paper's printed Eq. 9 (+P/S_j) would give a different strain
        assert np.all(np.abs((delta - P / S_i + P / S_j) / L_m - eps) > 1e-3 * abs(eps))
    for t in (0.0, 0.25, 0.75, 1.0):  # on the softening envelope: σ = f_t + E_s (ε − ε_p)
        delta = law.d_p + t * (law.d_f - law.d_p)
        kappa = law.update_kappa(delta, law.initial_kappa())
        P = law.force(delta, kappa)
        eps = law.matrix_strain(delta, kappa)
        np.testing.assert_allclose(delta, P / S_i + P / S_j + L_m * eps, rtol=REL)
        assert_within(P / A, m.f_t + E_s * (eps - eps_p), REL * m.f_t * 10)
    np.testing.assert_allclose(law.matrix_strain(law.d_f, law.d_f), eps_f, rtol=REL)
    np.testing.assert_allclose(law.matrix_strain(law.d_p, law.d_p), eps_p, rtol=REL)
    # unloading, in matrix terms: slope E_m, zero stress at ε_pl = κ_m − σ(κ_m)/E_m
    kappa = law.d_p + 0.4 * (law.d_f - law.d_p)
    eps_k = law.matrix_strain(kappa, kappa)
    sig_k = law.force(kappa, kappa) / A
    eps_pl = eps_k - sig_k / m.E_m
    np.testing.assert_allclose(law.matrix_strain(law.delta_pl(kappa), kappa), eps_pl, rtol=REL)
    delta = 0.5 * (law.delta_pl(kappa) + kappa)
    assert_within(
        law.force(delta, kappa) / A,
        m.E_m * (law.matrix_strain(delta, kappa) - eps_pl),
        REL * m.f_t * 10,
    )


# ---------------------------------------------------------------- snapback struts
def test_snapback_struts_are_detected() -> None:
    L_i, L_j, L_m, A = random_struts(6, n=200)
    # (a) tiny G_f: ε_f < ε_p for every strut (Δ_f = 2 G_f/f_t = 6.7e-7 mm, far below Δ_p)
    law = StrutLaw.from_segments(L_i, L_j, L_m, A, Matrix(G_f=1e-6))
    assert law.snapback.all() and law.n_snapback == 200
    np.testing.assert_array_equal(law.d_f, law.d_p)
    np.testing.assert_array_equal(law.k_s, 0.0)
    # they are brittle: the envelope drops from P_t to 0 at Δ_p; never a softening branch
    np.testing.assert_allclose(law.envelope(law.d_p * (1 - 1e-12)), law.P_t, rtol=REL)
    assert np.all(law.envelope(law.d_p) == 0.0)
    assert not np.any(law.branch(law.d_p, law.initial_kappa(), side=1) == Branch.SOFTENING)
    np.testing.assert_allclose(law.fracture_energy, 0.5 * law.P_t * law.d_p, rtol=REL)
    # (b) long matrix layers with the paper's G_f: Δ_p ≈ L_m f_t/E_m exceeds Δ_f = 0.016 mm
    # once L_m > 160 mm; mix long and short struts
    long = np.arange(200) % 3 == 0
    L_m_long = np.where(long, 200.0, L_m)
    law = StrutLaw.from_segments(L_i, L_j, L_m_long, A, PAPER)
    np.testing.assert_array_equal(law.snapback, long)
    assert law.n_snapback == int(long.sum())
    np.testing.assert_array_equal(law.d_f[long], law.d_p[long])
    np.testing.assert_allclose(law.d_f[~long], 2 * PAPER.G_f / PAPER.f_t, rtol=REL)
    assert np.all(law.k_s[~long] < 0)
    # (c) the strut-level condition Δ_f ≤ Δ_p (not only ε_f ≤ ε_p): here the matrix itself
    # softens (ε_f = 1.2 ε_p) but the stiff-particle compliance P_t/S_a exceeds the matrix's
    # softening extension L_m (ε_f − ε_p), so the strut snaps back
    m = PAPER
    Lm1, A1 = 1.0, 2.0
    S_a = 1.0 / (2 * 0.9 / (m.E_a * A1))  # L_i = L_j = 0.9 mm
    G_f = 1.2 * m.eps_p * Lm1 * m.f_t / 2.0  # Eq. 5 solved for G_f
    law = StrutLaw.from_segments([0.9], [0.9], [Lm1], [A1], Matrix(G_f=G_f))
    assert A1 * m.f_t / S_a > Lm1 * 0.2 * m.eps_p  # the condition, by hand: 3e-5 > 2e-5 mm
    assert law.snapback[0] and law.n_snapback == 1
    # three times that G_f (ε_f = 3.6 ε_p): Δ_f > Δ_p, a (steep) softening branch
    law = StrutLaw.from_segments([0.9], [0.9], [Lm1], [A1], Matrix(G_f=G_f * 3))
    assert not law.snapback[0] and law.k_s[0] < 0


def test_material_validation_names_the_argument() -> None:
    with pytest.raises(ValueError, match="G_f"):
        Matrix(G_f=-1.0)
    with pytest.raises(ValueError, match="unloading"):
        Matrix(unloading="elastic")
    with pytest.raises(ValueError, match="L_m"):
        StrutLaw.from_segments([1.0], [1.0], [0.0], [1.0], PAPER)


def test_law_arrays_are_independent_of_strut_order() -> None:
    # vectorised over struts: the law of a permuted set is the permuted law
    L_i, L_j, L_m, A = random_struts(7, n=64)
    perm = np.random.default_rng(7).permutation(64)
    a = StrutLaw.from_segments(L_i, L_j, L_m, A, PAPER)
    b = StrutLaw.from_segments(L_i[perm], L_j[perm], L_m[perm], A[perm], PAPER)
    for f in dataclasses.fields(StrutLaw):
        va = getattr(a, f.name)
        if isinstance(va, np.ndarray):
            np.testing.assert_array_equal(va[perm], getattr(b, f.name))


# ---------------------------------------------------------------- the vectorised selections
def _reference_branch(law: StrutLaw, delta, kappa, side):  # type: ignore[no-untyped-def]
    """The branch rules written one strut at a time, in the order SPEC §3 states them."""
    out = np.zeros(delta.shape[0], dtype=np.int8)
    d_pl = law.delta_pl(kappa)
    for e in range(delta.shape[0]):
        right = side[e] > 0
        d, k = delta[e], kappa[e]
        damaged, broken = k > law.d_p[e], k >= law.d_f[e]
        past = d >= k if right else d > k
        if not damaged:
            out[e] = Branch.SOFTENING if past and not law.snapback[e] else Branch.ELASTIC
            continue
        if (d < 0.0) if right else (d <= 0.0):
            out[e] = Branch.CLOSED
        elif past and not broken and not law.snapback[e]:
            out[e] = Branch.SOFTENING
        elif broken or (not law.secant and ((d < d_pl[e]) if right else (d <= d_pl[e]))):
            out[e] = Branch.OPEN
        else:
            out[e] = Branch.UNLOADING
    return out


def _reference_bounds(law: StrutLaw, branch, kappa):  # type: ignore[no-untyped-def]
    d_pl = law.delta_pl(kappa)
    lo, hi = np.full(branch.size, -np.inf), np.full(branch.size, np.inf)
    for e, b in enumerate(branch):
        if b == Branch.ELASTIC:
            hi[e] = kappa[e]
        elif b == Branch.SOFTENING:
            lo[e], hi[e] = kappa[e], law.d_f[e]
        elif b == Branch.UNLOADING:
            lo[e], hi[e] = (0.0 if law.secant else d_pl[e]), kappa[e]
        elif b == Branch.OPEN:
            lo[e], hi[e] = 0.0, (np.inf if kappa[e] >= law.d_f[e] else d_pl[e])
        else:
            hi[e] = 0.0
    return lo, hi


@pytest.mark.parametrize("unloading", ["parallel", "secant"])
def test_branch_tangent_and_bounds_against_a_strut_by_strut_reference(unloading: str) -> None:
    """``branch``, ``tangent`` and ``bounds`` select by nested ``np.where`` (the hot path of
    every event); oracle: the rules applied one strut at a time. Elongations at and beside
    every kink (0, Δ_pl, κ, Δ_f) on both sides, virgin, damaged, broken and snapback
    struts: the same branches and bit-for-bit the same numbers (pure selections)."""
    rng = np.random.default_rng(4)
    m = 3000
    L_i, L_j, L_m = rng.uniform(1, 5, m), rng.uniform(1, 5, m), rng.uniform(0.05, 2, m)
    A = rng.uniform(1, 20, m)
    # a small G_f (Δ_f ≈ 2e-4 mm, within the struts' range of Δ_p) makes some snap back
    law = StrutLaw.from_segments(L_i, L_j, L_m, A, Matrix(G_f=3e-4, unloading=unloading))
    kappa = law.d_p * rng.choice([1.0, 1.5, 3.0], m)
    kappa = np.where(rng.random(m) < 0.2, law.d_f, kappa)
    d_pl = law.delta_pl(kappa)
    at = np.choose(rng.integers(0, 5, m), [kappa, d_pl, np.zeros(m), law.d_f, law.d_p])
    delta = at + law.d_p * rng.choice([0.0, 0.0, 1e-3, -1e-3, 2.0, -2.0], m)
    assert law.n_snapback > 0 and np.any(kappa >= law.d_f)  # every kind of strut is present
    for side in (np.ones(m, dtype=np.int8), -np.ones(m, dtype=np.int8)):
        br = law.branch(delta, kappa, side)
        assert np.array_equal(br, _reference_branch(law, delta, kappa, side))
        assert set(np.unique(br)) == set(Branch)  # every branch is exercised
        k = law.tangent(br, kappa)
        env = law.envelope(kappa)
        for e in range(m):
            expect = {
                Branch.SOFTENING: law.k_s[e],
                Branch.OPEN: 0.0,
                Branch.UNLOADING: env[e] / kappa[e] if law.secant else law.S[e],
            }.get(Branch(br[e]), law.S[e])
            assert k[e] == expect
        lo, hi = law.bounds(br, kappa)
        rlo, rhi = _reference_bounds(law, br, kappa)
        assert np.array_equal(lo, rlo) and np.array_equal(hi, rhi)
        # the law of a subset (the driver evaluates the kinks' sides on them only): the
        # same selections, so the same bits as the whole law's at those struts
        idx = rng.choice(m, 700, replace=False)
        sub = law.subset(idx)
        assert sub.n_struts == idx.size
        br_s = sub.branch(delta[idx], kappa[idx], side[idx])
        assert np.array_equal(br_s, br[idx])
        assert np.array_equal(sub.tangent(br_s, kappa[idx]), k[idx])
        assert np.array_equal(sub.force(delta[idx], kappa[idx]), law.force(delta, kappa)[idx])

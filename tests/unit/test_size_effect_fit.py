"""The size effect fit (SPEC §6): exact recovery, honest standard errors, the user table."""

from __future__ import annotations

import numpy as np
import pytest

from partfrac.analysis.size_effect import (
    SizeEffectFitError,
    fit_size_effect,
    size_effect_law,
)
from partfrac.io.size_table import read_size_table

B_TRUE, LAM_TRUE, D_A, F_U = 0.55, 2.5, 12.0, 3.0
DEPTHS = np.repeat([36.0, 72.0, 144.0], 4)


def test_law_values() -> None:
    d0 = LAM_TRUE * D_A
    s = size_effect_law([d0, 3 * d0], B_TRUE, d0, F_U)
    # σ_N = B f_u / √(1 + d/d0): √2 and 2 in the denominators, to round-off
    assert abs(s[0] - B_TRUE * F_U / np.sqrt(2.0)) <= 1e-15 * s[0]
    assert abs(s[1] - B_TRUE * F_U / 2.0) <= 1e-15 * s[1]


def test_exact_data_recovered() -> None:
    sigma = size_effect_law(DEPTHS, B_TRUE, LAM_TRUE * D_A, F_U)
    fit = fit_size_effect(DEPTHS, sigma, d_a=D_A, f_u=F_U)
    C = 1.0 / B_TRUE**2
    # data drawn exactly from the law: only round-off separates the fit from the truth
    for got, want in (
        (fit.B, B_TRUE),
        (fit.lambda0, LAM_TRUE),
        (fit.d0, LAM_TRUE * D_A),
        (fit.C, C),
        (fit.A, C / LAM_TRUE),
    ):
        assert abs(got - want) <= 1e-10 * want
    assert abs(fit.r2 - 1.0) <= 1e-12
    assert fit.n == DEPTHS.size
    assert fit.A_stderr <= 1e-10 * fit.A and fit.lambda0_stderr <= 1e-10 * fit.lambda0
    # per-size summary: 4 points each, identical values → std 0
    assert fit.sizes.tolist() == [36.0, 72.0, 144.0]
    assert fit.count.tolist() == [4, 4, 4]
    assert np.all(fit.std_sigma_N <= 1e-15)
    assert set(fit.by_size()) == {36.0, 72.0, 144.0}
    pred = fit.predict(DEPTHS)
    assert np.max(np.abs(pred - sigma) / sigma) <= 1e-10


def test_standard_errors_cover() -> None:
    """Gaussian noise on Y (the OLS model): the ±t·se intervals of A, C and λ₀ cover the truth
    at close to their nominal 95 %. 600 replicates give a binomial sd of 0.9 %; the band
    [0.92, 0.98] is about ±3 sd (λ₀ is a ratio, propagated to first order: a wider band)."""
    rng = np.random.default_rng(12345)
    C = 1.0 / B_TRUE**2
    A = C / LAM_TRUE
    X = DEPTHS / D_A
    t975 = 2.228  # Student t, 10 degrees of freedom (12 points − 2)
    hits = np.zeros(3)
    n_rep = 600
    for _ in range(n_rep):
        Y = A * X + C + rng.normal(0.0, 0.15, X.size)
        fit = fit_size_effect(DEPTHS, F_U / np.sqrt(Y), d_a=D_A, f_u=F_U)
        hits += [
            abs(fit.A - A) <= t975 * fit.A_stderr,
            abs(fit.C - C) <= t975 * fit.C_stderr,
            abs(fit.lambda0 - LAM_TRUE) <= t975 * fit.lambda0_stderr,
        ]
    cover = hits / n_rep
    assert 0.92 <= cover[0] <= 0.98, cover
    assert 0.92 <= cover[1] <= 0.98, cover
    assert 0.88 <= cover[2] <= 0.99, cover


def test_two_points_have_no_stderr() -> None:
    fit = fit_size_effect([36.0, 72.0], [1.0, 0.8])
    assert np.isnan(fit.A_stderr) and np.isnan(fit.lambda0_stderr)
    assert fit.A > 0 and fit.C > 0


def test_errors() -> None:
    with pytest.raises(ValueError, match="at least 2 distinct sizes"):
        fit_size_effect([36.0, 36.0], [1.0, 1.1])
    with pytest.raises(ValueError, match="sigma_N: expected positive"):
        fit_size_effect([36.0, 72.0], [1.0, -0.1])
    with pytest.raises(ValueError, match="d: expected positive"):
        fit_size_effect([0.0, 72.0], [1.0, 0.9])
    with pytest.raises(ValueError, match="sigma_N: expected 2 values"):
        fit_size_effect([36.0, 72.0], [1.0, 0.9, 0.8])
    with pytest.raises(SizeEffectFitError, match="no size effect"):
        fit_size_effect([36.0, 72.0, 144.0], [1.0, 1.0, 1.0])
    with pytest.raises(SizeEffectFitError, match="inverse size effect"):
        fit_size_effect([36.0, 72.0, 144.0], [0.8, 0.9, 1.0])
    # σ_N ∝ 1/d falls faster than LEFM: Y ∝ X², whose line has a negative intercept
    with pytest.raises(SizeEffectFitError, match="LEFM"):
        fit_size_effect([36.0, 72.0, 144.0], [1.0, 0.5, 0.25])
    with pytest.raises(ValueError, match="d0: expected a positive"):
        size_effect_law([36.0], 0.5, 0.0)


def test_read_size_table(tmp_path) -> None:
    p = tmp_path / "sizes.csv"
    p.write_text("# my runs\nseed,d,sigma_N\n0,36,1.2\n1,36,1.0\n\n0,72,0.9\n")
    d, s = read_size_table(p)
    assert d.tolist() == [36.0, 36.0, 72.0]
    assert s.tolist() == [1.2, 1.0, 0.9]
    fit = fit_size_effect(d, s)
    assert fit.n == 3


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("d,sigma\n36,1.0\n", "has no column 'sigma_N'"),
        ("d,sigma_N\n36,1.0\n72,abc\n", r"line 3, column 'sigma_N': expected a number"),
        ("d,sigma_N\n36,1.0\n-72,0.9\n", r"line 3, column 'd': expected a positive"),
        ("d,sigma_N\n36\n", "line 2 has no value in column 'sigma_N'"),
        ("d,sigma_N\n", "no data rows"),
        ("", "empty file"),
    ],
)
def test_read_size_table_errors(tmp_path, text: str, match: str) -> None:
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(ValueError, match=match) as info:
        read_size_table(p)
    assert "bad.csv" in str(info.value)


def test_read_size_table_missing_file(tmp_path) -> None:
    with pytest.raises(ValueError, match="no such file"):
        read_size_table(tmp_path / "nope.csv")

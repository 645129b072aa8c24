"""The statistics of the studies (moments per depth), the size effect record of fit.json and
the bootstrap's resampling, each written once in partfrac.analysis."""

from __future__ import annotations

import math

import numpy as np
import pytest

from partfrac.analysis.bootstrap import resample_indices
from partfrac.analysis.size_effect import fit_size_effect, size_effect_record
from partfrac.analysis.statistics import MOMENT_KEYS, by_depth, moments


def test_moments_are_numpys_in_numpys_order() -> None:
    values = [2.1, 1.9, 2.4, 2.05]
    m = moments(values)
    arr = np.array(values)
    # the same numpy reductions over the same order: equal to the last bit
    assert (m.n, m.mean, m.std) == (4, float(arr.mean()), float(arr.std(ddof=1)))
    assert m.cv == m.std / m.mean and (m.min, m.max) == (1.9, 2.4)
    assert list(m.as_dict()) == list(MOMENT_KEYS)
    assert m.as_dict(("n", "mean")) == {"n": 4, "mean": m.mean}


def test_moments_of_one_and_of_no_value() -> None:
    one = moments([3.0])
    assert (one.n, one.mean, one.min, one.max) == (1, 3.0, 3.0, 3.0)
    assert math.isnan(one.std) and math.isnan(one.cv)
    none = moments([])
    assert none.n == 0 and all(math.isnan(v) for k, v in none.as_dict().items() if k != "n")
    assert none.as_dict(empty=None) == {"n": 0, **{k: None for k in MOMENT_KEYS[1:]}}
    assert math.isnan(moments([0.0, 0.0]).cv)  # zero mean: no coefficient of variation
    with pytest.raises(ValueError, match=r"keys: expected names among n, mean, .*, got \['var'\]"):
        one.as_dict(("n", "var"))


def test_by_depth_groups_in_increasing_depth_and_record_order() -> None:
    records = [
        {"depth": 72.0, "s": 1.5},
        {"depth": 36.0, "s": 2.0},
        {"depth": 72.5, "s": None},
        {"depth": 36.0, "s": float("nan")},
        {"depth": 36.0, "s": 2.2},
        {"depth": 72.0},
    ]
    kept = by_depth(records, "s")
    assert list(kept) == ["36", "72", "72.5"]
    assert kept["36"].n == 3 and math.isnan(kept["36"].mean)  # NaN kept by default
    assert (kept["72"].n, kept["72"].mean) == (1, 1.5)
    assert kept["72.5"].n == 0  # None and missing values are left out
    finite = by_depth(records, "s", finite_only=True)
    assert finite["36"] == moments([2.0, 2.2])


def test_size_effect_record_keeps_the_fit_or_the_refusal() -> None:
    d = np.array([36.0, 36.0, 72.0, 144.0])
    s = np.array([2.1, 2.0, 1.8, 1.5])
    rec = size_effect_record(d, s, d_a=12.0, f_u=3.0)
    fit = fit_size_effect(d, s, d_a=12.0, f_u=3.0)
    out = rec.as_dict()
    head = ["A", "C", "B", "lambda0", "d0"]
    assert list(out) == head + [f"{k}_stderr" for k in head] + ["r2", "n", "d_a", "f_u", "error"]
    assert rec.error is None and out["error"] is None and out["n"] == 4
    assert [out[k] for k in head] == [getattr(fit, k) for k in head]
    bad = size_effect_record(d[:2], s[:2], d_a=12.0, f_u=3.0)  # one size only
    assert bad.fit is None and "2" in str(bad.error)
    with pytest.raises(ValueError) as refused:
        fit_size_effect(d[:2], s[:2], d_a=12.0, f_u=3.0)
    assert bad.as_dict()["error"] == str(refused.value)
    assert all(bad.as_dict()[k] is None for k in head + ["r2"])


def test_resample_indices_stay_within_each_size() -> None:
    d = np.array([72.0, 36.0, 36.0, 144.0, 72.0, 36.0])
    idx = resample_indices(d, 50, np.random.default_rng(3))
    assert idx.shape == (50, 6) and idx.dtype == np.int64
    # columns: the three 36 mm, then the two 72 mm, then the 144 mm realisations
    assert np.all(d[idx] == np.array([36.0, 36.0, 36.0, 72.0, 72.0, 144.0]))

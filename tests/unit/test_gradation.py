"""Gradations: the paper's Table 1 presets, fractions to counts, validation."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from partfrac.geometry import (
    PAPER_DIAMETERS,
    PAPER_SPECIMENS,
    Box,
    Gradation,
    paper_box,
    paper_gradation,
)

TABLE_1 = {
    "1A": (36.0, 96.0, (2, 16, 14, 68, 35)),
    "1B": (36.0, 96.0, (2, 16, 14, 68, 35)),
    "1C": (36.0, 96.0, (2, 16, 14, 68, 35)),
    "1D": (36.0, 96.0, (2, 16, 14, 68, 35)),
    "2A": (72.0, 192.0, (9, 66, 58, 273, 140)),
    "2B": (72.0, 192.0, (9, 66, 58, 273, 140)),
    "3A": (144.0, 384.0, (39, 264, 235, 1095, 563)),
}


def test_paper_specimen_names() -> None:
    assert PAPER_SPECIMENS == ("1A", "1B", "1C", "1D", "2A", "2B", "3A")
    assert PAPER_DIAMETERS == (12.0, 8.0, 5.0, 3.0, 1.0)


@pytest.mark.parametrize("name", sorted(TABLE_1))
def test_paper_gradation_matches_table_1(name: str) -> None:
    depth, length, counts = TABLE_1[name]
    g = paper_gradation(name)
    assert g.diameters.tolist() == [12.0, 8.0, 5.0, 3.0, 1.0]
    assert g.counts.tolist() == list(counts)
    assert g.counts.dtype == np.int64
    assert g.diameters.dtype == np.float64
    assert g.n_particles == sum(counts)
    box = paper_box(name)
    # 8d/3 is exact in binary floating point for d = 36, 72, 144.
    assert box.lengths.tolist() == [length, depth]


@pytest.mark.parametrize("name", ["1a", " 2b ", "3a", "1D"])
def test_paper_names_are_case_insensitive(name: str) -> None:
    key = name.strip().upper()
    assert np.array_equal(paper_gradation(name).counts, paper_gradation(key).counts)
    assert np.array_equal(paper_box(name).lengths, paper_box(key).lengths)


@pytest.mark.parametrize("fn", [paper_gradation, paper_box])
def test_unknown_paper_name_lists_valid_names(fn: Callable[[str], object]) -> None:
    with pytest.raises(ValueError, match=r"name: expected one of 1A, 1B, 1C, 1D, 2A, 2B, 3A.*'4A'"):
        fn("4A")


def test_radii_in_placement_order() -> None:
    g = Gradation(np.array([3.0, 12.0, 5.0]), np.array([2, 1, 0]))
    assert g.diameters.tolist() == [12.0, 5.0, 3.0]
    assert g.counts.tolist() == [1, 0, 2]
    assert g.radii().tolist() == [6.0, 1.5, 1.5]
    assert g.n_particles == 3
    assert g.n_classes == 3


def test_unsorted_input_sorts_counts_with_diameters() -> None:
    g = Gradation([1.0, 8.0, 3.0, 12.0, 5.0], [35, 16, 68, 2, 14])
    ref = paper_gradation("1A")
    assert np.array_equal(g.diameters, ref.diameters)
    assert np.array_equal(g.counts, ref.counts)


def test_arrays_are_read_only() -> None:
    g = paper_gradation("1A")
    with pytest.raises(ValueError, match="read-only"):
        g.counts[0] = 5


def test_integral_float_counts_accepted() -> None:
    g = Gradation([2.0], [3.0])
    assert g.counts.dtype == np.int64
    assert g.counts.tolist() == [3]


def test_from_fractions_rounds_to_nearest_2d() -> None:
    box = Box((100.0, 50.0))  # 5000 mm²
    d = np.array([10.0, 2.0])
    # Exact counts: 0.3*5000/(π 25) = 19.099 -> 19; 0.1*5000/π = 159.15 -> 159.
    g = Gradation.from_fractions(d, [0.3, 0.1], box)
    assert g.counts.tolist() == [19, 159]
    # Fractions of the rounded counts are within half a particle of the request.
    half_particle = 0.5 * np.pi * d**2 / 4 / box.volume
    assert np.all(np.abs(g.fractions(box) - [0.3, 0.1]) <= half_particle)


def test_from_fractions_halves_round_up() -> None:
    # One particle of d = 2 has area π mm²; a box of area 10π and fraction 0.25 asks for
    # 2.5 particles, which is exactly 2.5 in floating point too (guarded below): halves
    # round up, not to even.
    box = Box((10.0 * math.pi, 1.0))
    assert 0.25 * box.volume / (np.pi * 2.0**2 / 4.0) == 2.5
    g = Gradation.from_fractions([2.0], [0.25], box)
    assert g.counts.tolist() == [3]


def test_from_fractions_3d_uses_volumes() -> None:
    box = Box((60.0, 30.0, 30.0))  # 54000 mm³
    g = Gradation.from_fractions([6.0], [0.2], box)
    # 0.2 * 54000 / (π 216 / 6) = 95.49 -> 95
    assert g.counts.tolist() == [95]


def test_paper_fractions_are_about_one_half() -> None:
    # The Table 1 gradation covers 52-56 % of each specimen's area.
    for name in ("1A", "2A", "3A"):
        total = paper_gradation(name).fractions(paper_box(name)).sum()
        assert 0.52 < total < 0.56


@pytest.mark.parametrize(
    ("diameters", "counts", "match"),
    [
        (
            [12.0, -1.0],
            [1, 1],
            r"diameters: expected positive finite diameters in mm, got \[-1.0\]",
        ),
        ([12.0, np.nan], [1, 1], r"diameters: expected positive finite.*at classes \[1\]"),
        ([0.0], [1], r"diameters: expected positive finite"),
        ([], [], r"diameters: expected at least one size class"),
        ([12.0, 8.0], [1, -2], r"counts: expected non-negative integers, got \[-2\]"),
        ([12.0], [1.5], r"counts: expected non-negative integers, got \[1.5\]"),
        ([12.0], [True], r"counts: expected non-negative integers, got an array of dtype bool"),
        ([12.0, 8.0], [1], r"counts: expected 2 counts \(one per diameter\), got 1"),
        ([12.0, 8.0, 12.0], [1, 2, 3], r"diameters: expected distinct diameters, got \[12.0\]"),
        (["a"], [1], r"diameters: expected positive finite numbers in mm"),
    ],
)
def test_gradation_validation(diameters: Any, counts: Any, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        Gradation(diameters, counts)


@pytest.mark.parametrize(
    ("fractions", "match"),
    [
        (
            [0.5, 1.0],
            r"fractions: expected each fraction in \[0, 1\), got \[1.0\] at classes \[1\]",
        ),
        ([-0.1, 0.2], r"fractions: expected each fraction in \[0, 1\), got \[-0.1\]"),
        ([0.6, 0.5], r"fractions: expected a sum below 1, got 1.1"),
        ([0.2], r"fractions: expected 2 fractions \(one per diameter\), got 1"),
        ([np.inf, 0.1], r"fractions: expected each fraction in \[0, 1\)"),
    ],
)
def test_from_fractions_validation(fractions: list[float], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        Gradation.from_fractions([12.0, 8.0], fractions, Box((96.0, 36.0)))

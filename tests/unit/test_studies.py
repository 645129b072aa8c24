"""The study drivers write what they promise (small sets only: the paper study is slow)."""

from __future__ import annotations

import json

import pytest

from partfrac.studies import elastic_study, paper_tension_study, tension_size_effect

FIT_KEYS = ("A", "C", "B", "lambda0", "d0")


def _png_ok(path) -> bool:
    return path.is_file() and path.stat().st_size > 1000 and path.read_bytes()[:4] == b"\x89PNG"


def test_tension_size_effect(tmp_path) -> None:
    data = tension_size_effect(["1A", "2A"], [0, 1], tmp_path)
    fit = json.loads((tmp_path / "fit.json").read_text())
    for k in FIT_KEYS:
        assert k in fit and f"{k}_stderr" in fit
    assert set(fit) == set(data)
    assert fit["n"] == 4 and len(fit["runs"]) == 4
    assert set(fit["sigma_N_by_size"]) == {"36", "72"}
    assert all(v["n"] == 2 for v in fit["sigma_N_by_size"].values())
    for r in fit["runs"]:
        assert (tmp_path / r["dir"] / "summary.json").is_file()
        assert (tmp_path / r["dir"] / "curve.csv").is_file()
    assert _png_ok(tmp_path / "normalized_curves.png")
    if fit["error"] is None:  # A, C > 0: the law could be fitted
        assert fit["B"] > 0 and fit["lambda0"] > 0
        assert _png_ok(tmp_path / "regression.png") and _png_ok(tmp_path / "size_effect.png")


def test_elastic_study(tmp_path) -> None:
    s = elastic_study("2A", 0, tmp_path)
    saved = json.loads((tmp_path / "summary.json").read_text())
    for k in ("E", "nu", "E_all", "nu_all", "eps_x", "eps_y", "sigma_x", "r2_x", "r2_y"):
        assert saved[k] == pytest.approx(s[k], rel=1e-15)
    assert saved["max_displacement"] == pytest.approx(0.004 * 192.0 / 384.0, rel=1e-15)
    assert saved["n_nonelastic"] == 0
    assert _png_ok(tmp_path / "elastic_regression.png")


def test_paper_study_tiny(tmp_path) -> None:
    """One size only (1A, 1B): the size effect cannot be fitted, which must be reported, not
    raised; everything else is produced."""
    study = paper_tension_study(tmp_path, _runs=[("1A", 0), ("1B", 1)], _elastic=("2A", 0))
    report = (tmp_path / "report.md").read_text()
    assert "at least 2 distinct sizes" in report
    assert study["fit"]["A"] is None and "distinct sizes" in study["fit"]["error"]
    for section in ("Table 1", "Elastic constants", "Gauges", "Sections", "Wall effect"):
        assert section in report
    for name in ("fig7_gauges_1A.png", "sections_1A_x60.png", "fig10_eccentricity.png"):
        assert _png_ok(tmp_path / "figures" / name)
    assert (tmp_path / "runs" / "1B" / "summary.json").is_file()
    assert json.loads((tmp_path / "study.json").read_text())["runs"][0]["name"] == "1A"

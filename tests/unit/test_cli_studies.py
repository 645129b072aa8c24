"""The study commands end to end: ``partfrac elastic``, ``size-effect`` (runs and --table) and
``paper`` (bad input only: the study itself is too slow for the unit tests)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from helpers import one_error_line

from partfrac.cli import main

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def png_ok(path: Path) -> bool:
    return path.is_file() and path.read_bytes()[:8] == PNG_MAGIC


def test_elastic_on_1A(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "el"
    assert main(["elastic", "--specimen", "1A", "--seed", "1", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    for key in ("E", "nu", "E_all", "nu_all", "eps_x", "eps_y", "sigma_x", "r2_x", "r2_y"):
        assert key in summary, key
    # the paper's strain 0.004 mm / 384 mm, scaled to L = 96 mm: not 0.004 mm
    assert summary["max_displacement"] == pytest.approx(0.004 * 96.0 / 384.0, rel=1e-15)
    assert summary["n_nonelastic"] == 0
    assert summary["E_all"] > 0
    assert png_ok(out / "elastic_regression.png")
    printed = capsys.readouterr().out
    assert re.search(r"E\s+[0-9.e+]+ MPa", printed), printed
    assert re.search(r"nu\s+-?[0-9.]+", printed), printed


def test_elastic_on_1A_seed_0_is_too_small_for_the_regression(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Only one particle of the largest class lies in the central region of 1A seed 0: the
    paper's regression cannot be made; one clear line, not a traceback."""
    assert main(["elastic", "--specimen", "1A", "--seed", "0", "--out", str(tmp_path)]) == 2
    line = one_error_line(capsys)
    assert "--specimen: the paper's elastic regression cannot be made on 1A (seed 0)" in line
    assert "use a larger specimen" in line


def test_elastic_from_a_particle_file(tmp_path: Path) -> None:
    csv = tmp_path / "p.csv"
    assert main(["generate", "--specimen", "1B", "--seed", "1", "--out", str(csv), "--quiet"]) == 0
    out = tmp_path / "el"
    argv = ["elastic", "--particles", str(csv), "--depth", "36", "--length", "96"]
    assert main([*argv, "--seed", "1", "--out", str(out), "--quiet"]) == 0
    ref = tmp_path / "ref"
    assert main(["elastic", "--specimen", "1B", "--seed", "1", "--out", str(ref), "--quiet"]) == 0
    a = json.loads((out / "summary.json").read_text())
    b = json.loads((ref / "summary.json").read_text())
    assert a["E"] == b["E"] and a["nu"] == b["nu"]


def test_size_effect_runs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "se"
    argv = ["size-effect", "--test", "tension", "--sizes", "1A", "2A", "--seeds", "0", "1"]
    code = main([*argv, "--out", str(out)])
    fit = json.loads((out / "fit.json").read_text())
    assert code == (0 if fit["error"] is None else 1)
    assert fit["n"] == 4 and len(fit["runs"]) == 4
    assert set(fit["sigma_N_by_size"]) == {"36", "72"}
    for run in fit["runs"]:
        assert (out / run["dir"] / "curve.csv").is_file()
        assert (out / run["dir"] / "history.h5").is_file()
    assert png_ok(out / "normalized_curves.png")
    printed = capsys.readouterr().out
    assert "4 runs" in printed
    if fit["error"] is None:
        assert png_ok(out / "regression.png") and png_ok(out / "size_effect.png")
        assert "d0" in printed


def test_size_effect_records_material_flags(tmp_path: Path) -> None:
    out = tmp_path / "se"
    argv = ["size-effect", "--sizes", "1A", "2A", "--seeds", "0", "--g-f", "0.03", "--f-t", "2.5"]
    assert main([*argv, "--out", str(out), "--quiet"]) in (0, 1)
    fit = json.loads((out / "fit.json").read_text())
    assert fit["f_u"] == 2.5  # defaults to f_t
    summary = json.loads((out / "1A_seed0" / "summary.json").read_text())
    assert summary["parameters"]["G_f"] == 0.03 and summary["parameters"]["f_t"] == 2.5


def write_table(path: Path, B: float = 0.9, d0: float = 60.0, f_u: float = 3.0) -> Path:
    """A synthetic (d, sigma_N) table on the law itself, with comments and an extra column."""
    rows = ["# synthetic strengths on the size effect law", "name,d,sigma_N"]
    for i, d in enumerate((36.0, 36.0, 72.0, 72.0, 144.0)):
        s = B * f_u / (1.0 + d / d0) ** 0.5 * (1.0 + 0.01 * (-1) ** i)
        rows.append(f"s{i},{d!r},{s!r}")
    path.write_text("\n".join(rows) + "\n")
    return path


def test_size_effect_fits_a_table(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    table = write_table(tmp_path / "strengths.csv")
    out = tmp_path / "fit"
    assert main(["size-effect", "--table", str(table), "--out", str(out)]) == 0
    fit = json.loads((out / "fit.json").read_text())
    assert fit["n"] == 5 and fit["error"] is None
    assert fit["B"] == pytest.approx(0.9, rel=0.05)
    assert fit["d0"] == pytest.approx(60.0, rel=0.2)
    assert fit["d_a"] == 12.0 and fit["f_u"] == 3.0
    assert png_ok(out / "regression.png") and png_ok(out / "size_effect.png")
    assert "B " in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (
            ["size-effect", "--test", "bend", "--sizes", "36", "4A"],
            r"--sizes: expected beam depths in mm with --test bend, got '4A'",
        ),
        (["size-effect", "--sizes", "1A", "4A"], r"--sizes: expected a non-empty list of paper"),
        (
            ["size-effect", "--seeds", "-1"],
            r"^partfrac: error: --seeds: expected seeds like '0 1 2', '0-9' or '0-9,20-29', "
            r"got '-1'; a seed is ASCII digits 0-9",
        ),
        (["size-effect", "--g-f", "0"], r"--g-f: expected a positive finite number in N/mm"),
        (["size-effect", "--stop-fraction", "0"], r"--stop-fraction: expected a fraction"),
        (["size-effect", "--table", "{tmp}/none.csv"], r"no such file"),
        (["size-effect", "--table", "{bad}"], r"has no column 'sigma_N'"),
        (["size-effect", "--table", "{flat}"], r"slope A = 0 is not positive"),
        (["size-effect", "--table", "{flat}", "--sizes", "1A"], r"--table: .*no --sizes"),
        (["size-effect", "--d-a", "-3", "--table", "{flat}"], r"--d-a: expected a positive"),
        (["elastic", "--specimen", "9Z"], r"--specimen: expected one of 1A"),
        (["elastic", "--depth", "30"], r"--depth/--length: only with --particles"),
        (["elastic", "--max-displacement", "-1"], r"--max-displacement: expected a positive"),
        (["paper", "--out", "{file}"], r"--out: expected a directory .* existing file"),
        (["elastic", "--out", "{file}"], r"--out: expected a directory .* existing file"),
        (["size-effect", "--out", "{file}"], r"--out: expected a directory .* existing file"),
    ],
)
def test_bad_input_exits_2_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], match: str
) -> None:
    taken = tmp_path / "taken.txt"
    taken.write_text("keep me")
    bad = tmp_path / "bad.csv"
    bad.write_text("d,strength\n36,1.0\n72,0.9\n")
    flat = tmp_path / "flat.csv"
    flat.write_text("d,sigma_N\n36,1.0\n72,1.0\n144,1.0\n")
    subs = {"{tmp}": str(tmp_path), "{bad}": str(bad), "{flat}": str(flat), "{file}": str(taken)}
    args = []
    for a in argv:
        for key, value in subs.items():
            a = a.replace(key, value)
        args.append(a)
    if "--out" not in args:
        args += ["--out", str(tmp_path / "out")]
    assert main(args) == 2
    line = one_error_line(capsys)
    assert re.search(match, line), line
    assert not (tmp_path / "out").exists()
    assert taken.read_text() == "keep me"

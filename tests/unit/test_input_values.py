"""The range of single input values: seeds in [0, 2**64), seed lists (ASCII digits, no empty
items, each seed once), flags written in full, and physical numbers the arithmetic can carry.

Every bad value is bad input: one line ``partfrac: error: ...`` naming the flag (or the
run-file key), exit code 2, before anything is run or written.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from helpers import one_error_line

import partfrac
from partfrac.cli import main
from partfrac.config import (
    ConfigError,
    EnsembleCase,
    EnsembleCaseError,
    config_from_dict,
    parse_seeds,
)
from partfrac.material.law import Matrix
from partfrac.specimens.bending import three_point_bend
from partfrac.studies import bend_size_effect, tension_size_effect

CASE = """
[ensemble]
test = "tension"
sizes = ["1A"]
root_seed = 7
"""

TOO_BIG = str(2**64)


def _bad(argv: list[str], capsys: pytest.CaptureFixture[str], *words: str) -> str:
    """Run ``argv``: exit 2, one error line holding every word; return the line."""
    assert main(argv) == 2
    line = one_error_line(capsys)
    for word in words:
        assert word in line, (word, line)
    return line


# ---------------------------------------------------------------------------- seeds
@pytest.mark.parametrize(
    "argv",
    [
        ["tension", "--specimen", "1A"],
        ["elastic", "--specimen", "1A"],
        ["bend"],
        ["generate"],
    ],
)
def test_seed_of_2_64_is_bad_input(
    tmp_path: Path, argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    target = str(out / "p.csv") if argv[0] == "generate" else str(out)
    _bad([*argv, "--seed", TOO_BIG, "--out", target], capsys, "--seed", "2**64", TOO_BIG)
    assert not out.exists()


def test_size_effect_seed_of_2_64_is_bad_input(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["size-effect", "--sizes", "1A", "--seeds", "0", TOO_BIG, "--out", str(tmp_path / "o")]
    _bad(argv, capsys, "--seeds", TOO_BIG)
    argv = ["size-effect", "--test", "bend", "--seeds", TOO_BIG, "--out", str(tmp_path / "o")]
    _bad(argv, capsys, "--seeds", TOO_BIG)
    assert not (tmp_path / "o").exists()


def test_ensemble_seed_of_2_64_is_bad_input(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    case = tmp_path / "case.toml"
    case.write_text(CASE)
    out = tmp_path / "ens"
    for seeds in (TOO_BIG, f"0-{TOO_BIG}", f"{2**64 - 1},{TOO_BIG}"):
        _bad(["ensemble", str(case), "--seeds", seeds, "--out", str(out)], capsys, "--seeds")
    assert not out.exists()


def test_largest_seed_is_accepted() -> None:
    top = 2**64 - 1
    assert parse_seeds(str(top)) == (top,)
    cfg = config_from_dict({"specimen": {"seed": top}})
    assert cfg["specimen"]["seed"] == top


@pytest.mark.parametrize(
    ("section", "key", "data"),
    [
        ("specimen", "seed", {"specimen": {"seed": 2**64}}),
        ("specimen", "seed", {"specimen": {"seed": -1}}),
        (
            "size_effect",
            "seeds",
            {"run": {"command": "size-effect"}, "size_effect": {"seeds": [0, 2**64]}},
        ),
    ],
)
def test_run_file_seed_out_of_range(section: str, key: str, data: dict) -> None:
    with pytest.raises(ConfigError) as err:
        config_from_dict(data)
    assert err.value.key == f"{section}.{key}"
    assert "2**64" in str(err.value)


@pytest.mark.parametrize("key", ["root_seed", "bootstrap_seed"])
def test_ensemble_case_seed_out_of_range(key: str) -> None:
    with pytest.raises(EnsembleCaseError, match=r"2\*\*64"):
        EnsembleCase(sizes=("1A",), **{key: 2**64})


def test_api_seed_out_of_range() -> None:
    with pytest.raises(ValueError, match=r"seed: expected an integer in \[0, 2\*\*64\)"):
        partfrac.direct_tension("1A", seed=2**64)
    with pytest.raises(ValueError, match=r"seed: expected an integer in \[0, 2\*\*64\)"):
        three_point_bend(36.0, seed=-1)


# ---------------------------------------------------------------------------- seed lists
@pytest.mark.parametrize("seeds", ["1,,2", ",1", "1,", "1 ,, 2"])
def test_ensemble_seeds_with_an_empty_item(
    tmp_path: Path, seeds: str, capsys: pytest.CaptureFixture[str]
) -> None:
    case = tmp_path / "case.toml"
    case.write_text(CASE)
    argv = ["ensemble", str(case), "--seeds", seeds, "--out", str(tmp_path / "ens")]
    _bad(argv, capsys, "--seeds", "empty seed between commas")


def test_seed_lists_keep_their_forms() -> None:
    assert parse_seeds("0-2,5 7 , 9") == (0, 1, 2, 5, 7, 9)
    assert parse_seeds(["3", 1, "4-5"]) == (1, 3, 4, 5)


@pytest.mark.parametrize("text", ["١٢", "１２", "1_0", "+1", "-1", "1\u00a02"])
def test_seeds_are_ascii_digits(
    tmp_path: Path, text: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(EnsembleCaseError, match="ASCII"):
        parse_seeds(text)
    _bad(["tension", "--seed", text, "--out", str(tmp_path / "o")], capsys, "--seed")
    argv = ["size-effect", "--seeds", text, "--out", str(tmp_path / "o")]
    _bad(argv, capsys, "--seeds")
    case = tmp_path / "case.toml"
    case.write_text(CASE)
    argv = ["ensemble", str(case), "--seeds", text, "--out", str(tmp_path / "ens")]
    _bad(argv, capsys, "--seeds")


@pytest.mark.parametrize(
    "argv",
    [
        ["tension", "--dim", "٢"],
        ["tension", "--f-t", "٣"],
        ["tension", "--vtk-steps", "٢"],
        ["bend", "--depth", "٣٦"],
        ["size-effect", "--workers", "٢"],
    ],
)
def test_numbers_are_ascii(
    tmp_path: Path, argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    _bad([*argv, "--out", str(tmp_path / "o")], capsys, argv[1], "ASCII")


# ---------------------------------------------------------------------------- duplicated seeds
def test_size_effect_refuses_duplicated_seeds(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "o"
    for test in ("tension", "bend"):
        argv = ["size-effect", "--test", test, "--seeds", "0", "3", "0", "--out", str(out)]
        _bad(argv, capsys, "--seeds", "each seed once", "repeated: 0")
    assert not out.exists()


def test_run_file_refuses_duplicated_seeds() -> None:
    data = {"run": {"command": "size-effect"}, "size_effect": {"seeds": [1, 2, 1, 2]}}
    with pytest.raises(ConfigError, match="repeated: 1, 2") as err:
        config_from_dict(data)
    assert err.value.key == "size_effect.seeds"


def test_study_api_refuses_duplicated_seeds(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="seeds: expected each seed once"):
        tension_size_effect(["1A"], [0, 0], tmp_path / "t")
    with pytest.raises(ValueError, match="seeds: expected each seed once"):
        bend_size_effect([36.0], [4, 4], tmp_path / "b", E=30000.0)
    assert not (tmp_path / "t").exists() and not (tmp_path / "b").exists()


def test_ensemble_refuses_duplicated_seeds() -> None:
    with pytest.raises(EnsembleCaseError, match="each seed once"):
        parse_seeds("0-3 2")


# ---------------------------------------------------------------------------- abbreviations
@pytest.mark.parametrize(
    "argv",
    [
        ["tension", "--thick", "2"],
        ["tension", "--spec", "1A"],
        ["bend", "--notch", "3"],
        ["size-effect", "--seed", "0"],
        ["run", "--dump"],
    ],
)
def test_flags_are_not_abbreviated(
    tmp_path: Path, argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    _bad([*argv, "--out", str(tmp_path / "o")], capsys, "unrecognized arguments", argv[1])
    assert not (tmp_path / "o").exists()


def test_ensemble_flags_are_not_abbreviated(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    case = tmp_path / "case.toml"
    case.write_text(CASE)
    argv = ["ensemble", str(case), "--seed", "0", "--out", str(tmp_path / "ens")]
    _bad(argv, capsys, "unrecognized arguments", "--seed")


# ---------------------------------------------------------------------------- extreme floats
@pytest.mark.parametrize(
    ("flag", "value"),
    [
        ("--f-t", "1e308"),
        ("--f-t", "1e-320"),
        ("--g-f", "1e308"),
        ("--g-f", "1e-320"),
        ("--e-m", "1e308"),
        ("--e-m", "1e-310"),
        ("--e-a", "1e308"),
        ("--gamma", "1e-320"),
        ("--beta", "1e308"),
        ("--thickness", "1e308"),
        ("--thickness", "5e-324"),
        ("--grip-width", "1e-320"),
        ("--max-displacement", "1e-320"),
        ("--max-step", "1e308"),
        ("--tol", "1e-320"),
    ],
)
def test_extreme_floats_name_their_flag(
    tmp_path: Path, flag: str, value: str, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "o"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an overflow warning would fail the test
        _bad(["tension", "--specimen", "1A", flag, value, "--out", str(out)], capsys, f"{flag}:")
    assert not out.exists()


@pytest.mark.parametrize(
    ("flag", "value"),
    [("--depth", "1e-320"), ("--span", "1e308"), ("--e-m", "1e308"), ("--f-t", "1e-320")],
)
def test_extreme_floats_of_a_beam(
    tmp_path: Path, flag: str, value: str, capsys: pytest.CaptureFixture[str]
) -> None:
    _bad(["bend", flag, value, "--out", str(tmp_path / "o")], capsys, f"{flag}:")


def test_default_E_a_beyond_the_bound_names_E_m(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # E_m = 1e30 is carried, but the default E_a = 6 E_m is not: the user typed --e-m
    _bad(["tension", "--e-m", "1e30", "--out", str(tmp_path / "o")], capsys, "--e-m:", "6 E_m")


def test_api_refuses_extreme_material() -> None:
    with pytest.raises(ValueError, match="f_t: .*magnitude in"):
        Matrix(f_t=1e308)
    with pytest.raises(ValueError, match="G_f: .*magnitude in"):
        Matrix(G_f=1e-320)
    with pytest.raises(ValueError, match="gamma:"):
        partfrac.direct_tension("1A", gamma=1e-320)
    with pytest.raises(ValueError, match="thickness:"):
        partfrac.direct_tension("1A", thickness=1e308)


def test_other_materials_are_in_range() -> None:
    # a granite (E ~ 50 GPa, f_t ~ 10 MPa, G_f ~ 0.1 N/mm), an alumina ceramic (E ~ 380 GPa,
    # f_t ~ 300 MPa, G_f ~ 0.03 N/mm), a steel-like matrix (E 210 GPa, f_t 500 MPa, 10 N/mm)
    for G_f, f_t, E_m in ((0.1, 10.0, 5e4), (0.03, 300.0, 3.8e5), (10.0, 500.0, 2.1e5)):
        data = {"material": {"G_f": G_f, "f_t": f_t, "E_m": E_m, "E_a": 6 * E_m}}
        assert config_from_dict(data)["material"]["E_m"] == E_m
        Matrix(G_f=G_f, f_t=f_t, E_m=E_m, E_a=6 * E_m)


def test_extreme_bounds_are_inclusive() -> None:
    cfg = config_from_dict({"material": {"G_f": 1e-30, "f_t": 1e30, "E_m": 1e30, "E_a": 1e30}})
    assert cfg["material"]["f_t"] == 1e30
    assert np.isfinite(Matrix(G_f=1e-30, f_t=1e30, E_m=1e30, E_a=1e30).eps_p)


def test_largest_seed_runs_and_writes_every_file(tmp_path: Path) -> None:
    out = tmp_path / "o"
    assert main(["tension", "--seed", str(2**64 - 1), "--out", str(out), "--quiet"]) == 0
    for name in ("history.h5", "curve.csv", "summary.json", "curve.png", "cracks.png"):
        assert (out / name).is_file(), name
    assert any((out / "vtk").iterdir())


@pytest.mark.parametrize(
    ("props", "key"),
    [
        ("{G_f = 1e308}", "props[0].G_f"),
        ("{f_t = 1e-320}", "props[0].f_t"),
        ("{E_m = 1e30}", "props[0].E_m"),  # the default E_a = 6 E_m is beyond the bound
        ("{thickness = 5e-324}", "props[0].thickness"),
    ],
)
def test_ensemble_extreme_props(
    tmp_path: Path, props: str, key: str, capsys: pytest.CaptureFixture[str]
) -> None:
    case = tmp_path / "case.toml"
    case.write_text(CASE + f"props = [{props}]\n")
    argv = ["ensemble", str(case), "--seeds", "0", "--out", str(tmp_path / "ens")]
    _bad(argv, capsys, f"ensemble.{key}:", "magnitude in [1e-30, 1e30]")
    assert not (tmp_path / "ens").exists()

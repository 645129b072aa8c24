"""One syntax for every list of seeds: ``0 1 2``, ``0-9``, ``0-9,20-29`` and ``0-9 20-29``, in
``partfrac size-effect --seeds``, ``partfrac ensemble --seeds``, a run file's
``size_effect.seeds`` and an ensemble case's ``ensemble.seeds``; one error form naming the
argument, the expected form and the part received."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from partfrac.cli import main
from partfrac.cli.parser import build_parser, config_from_flags
from partfrac.config import (
    SEEDS_EXPECTED,
    ConfigError,
    EnsembleCase,
    EnsembleCaseError,
    config_from_dict,
    load_case,
    loads_config,
    parse_seeds,
    read_seeds,
    seed_items,
)
from partfrac.config.values import BadValue

#: Seed lists as typed, with the seeds they stand for, in the order written.
FORMS = [
    ("0 1 2", (0, 1, 2)),
    ("0-3", (0, 1, 2, 3)),
    ("0-2,20-21", (0, 1, 2, 20, 21)),
    ("0-2 20-21", (0, 1, 2, 20, 21)),
    ("0-2, 20-21", (0, 1, 2, 20, 21)),
    ("5 0-1", (5, 0, 1)),
    ("7", (7,)),
]

FORM = "expected seeds like '0 1 2', '0-9' or '0-9,20-29', got "


@pytest.mark.parametrize(("text", "seeds"), FORMS)
def test_every_form_in_the_order_written(text: str, seeds: tuple[int, ...]) -> None:
    assert seed_items(text) == seeds
    assert read_seeds(text) == seeds
    assert parse_seeds(text) == tuple(sorted(seeds))
    assert seed_items(text.split()) == seeds  # as argparse hands the words over
    assert seed_items([*seeds]) == seeds  # a TOML list of integers


def test_a_list_mixes_integers_and_ranges() -> None:
    assert seed_items([3, "0-1", "9,10"]) == (3, 0, 1, 9, 10)
    assert seed_items(4) == (4,)


@pytest.mark.parametrize(
    ("value", "got", "hint"),
    [
        ("3-1", "'3-1'", "a range runs upwards, as '1-3'"),
        ("0-9,3-1", "'3-1'", "a range runs upwards, as '1-3'"),
        ("0 x", "'x'", "a seed is ASCII digits 0-9, a range two seeds joined by '-'"),
        ("1,,2", "an empty seed between commas", "no empty seed"),
        ("", "''", "at least one seed"),
        ("0-2 1", "'0-2 1'", "each seed once"),
        (str(2**64), f"'{2**64}'", "each seed an integer in [0, 2**64)"),
        ([1, True], "True", "each seed an integer in [0, 2**64)"),
        ([1, None], "None", "each seed an integer in [0, 2**64)"),
        ([np.int64(-1)], "-1", "each seed an integer in [0, 2**64)"),
        ({"a": 1}, None, "a string or a list of seeds"),
    ],
)
def test_errors_name_the_part_received(value: object, got: str | None, hint: str) -> None:
    with pytest.raises(BadValue) as bad:
        seed_items(value)
    assert bad.value.expected == SEEDS_EXPECTED
    assert hint in bad.value.hint
    assert (bad.value.part is None) == (got is None)
    if got is not None:
        assert bad.value.part == got
        with pytest.raises(EnsembleCaseError) as err:
            read_seeds(value, key="--seeds")
        assert str(err.value).startswith(f"--seeds: {FORM}{got} (")


def _size_effect_seeds(tmp_path: Path, words: list[str]) -> tuple[int, ...]:
    argv = ["size-effect", "--seeds", *words, "--out", str(tmp_path / "o")]
    cfg = config_from_flags(build_parser().parse_args(argv), "size-effect")
    return tuple(cfg["size_effect"]["seeds"])


@pytest.mark.parametrize(("text", "seeds"), FORMS)
def test_size_effect_flag_and_key_take_every_form(
    tmp_path: Path, text: str, seeds: tuple[int, ...]
) -> None:
    assert _size_effect_seeds(tmp_path, text.split()) == seeds
    toml = f'[run]\ncommand = "size-effect"\n[size_effect]\nseeds = "{text}"\n'
    assert tuple(loads_config(toml, base_dir=tmp_path)["size_effect"]["seeds"]) == seeds


def test_size_effect_keeps_a_list_of_integers(tmp_path: Path) -> None:
    data = {"run": {"command": "size-effect"}, "size_effect": {"seeds": [3, 1, 2]}}
    assert config_from_dict(data)["size_effect"]["seeds"] == (3, 1, 2)
    assert _size_effect_seeds(tmp_path, ["3", "1", "2"]) == (3, 1, 2)  # as before: in order


def test_ensemble_flag_and_key_take_every_form(tmp_path: Path) -> None:
    for text, seeds in FORMS:
        case = tmp_path / "case.toml"
        case.write_text(f'[ensemble]\nsizes = ["1A"]\nseeds = "{text}"\n')
        assert load_case(case).seeds == tuple(sorted(seeds))
        assert EnsembleCase(seeds=text).seeds == tuple(sorted(seeds))  # type: ignore[arg-type]


@pytest.mark.parametrize("command", ["size-effect", "ensemble"])
def test_the_commands_report_one_form(
    tmp_path: Path, command: str, capsys: pytest.CaptureFixture[str]
) -> None:
    case = tmp_path / "case.toml"
    case.write_text('[ensemble]\nsizes = ["1A"]\n')
    head = [command] if command == "size-effect" else [command, str(case)]
    assert main([*head, "--seeds", "0-9,3-1", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"partfrac: error: --seeds: {FORM}'3-1'")
    assert "a range runs upwards, as '1-3'" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_run_file_errors_name_the_key(tmp_path: Path) -> None:
    toml = '[run]\ncommand = "size-effect"\n[size_effect]\nseeds = "0-9 12-10"\n'
    with pytest.raises(ConfigError) as err:
        loads_config(toml, base_dir=tmp_path)
    assert err.value.key == "size_effect.seeds"
    assert f"size_effect.seeds: {FORM}'12-10'; a range runs upwards, as '10-12'" in str(err.value)
    case = tmp_path / "case.toml"
    case.write_text('[ensemble]\nsizes = ["1A"]\nseeds = "12-10"\n')
    with pytest.raises(EnsembleCaseError, match=f"ensemble.seeds: {FORM}'12-10'"):
        load_case(case)

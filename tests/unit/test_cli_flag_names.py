"""Flags named after their keys (``--g-f`` sets ``material.G_f``), the former names still
accepted with one visible deprecation line, and no flag taken for another by its prefix."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

from partfrac.cli import main
from partfrac.cli.parser import build_parser, config_from_flags, flag_values
from partfrac.config import ConfigDeprecationWarning

#: Each former spelling, the flag that replaced it, a command taking it and a value.
RENAMED = [
    ("--Gf", "--g-f", "tension", "0.03"),
    ("--ft", "--f-t", "tension", "2.5"),
    ("--Em", "--e-m", "bend", "25000"),
    ("--Ea", "--e-a", "tension", "70000"),
    ("--E", "--e", "size-effect", "30000"),
]


def _parse(argv: list[str]) -> argparse.Namespace:
    return build_parser().parse_args(argv)


def _with_test(command: str) -> list[str]:
    """The flags that make ``command`` take a bend-only flag (``--e``)."""
    return ["--test", "bend"] if command == "size-effect" else []


@pytest.mark.parametrize(("old", "new", "command", "value"), RENAMED)
def test_a_former_name_sets_the_same_key(
    tmp_path: Path, old: str, new: str, command: str, value: str
) -> None:
    base = [command, *_with_test(command), "--out", str(tmp_path / "o")]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the new name warns of nothing
        args_new = _parse([*base, new, value])
    with pytest.warns(ConfigDeprecationWarning, match=f"^{old} is deprecated, use {new}$"):
        args_old = _parse([*base, old, value])
    assert isinstance(ConfigDeprecationWarning("x"), DeprecationWarning)
    assert flag_values(args_old) == flag_values(args_new)
    assert config_from_flags(args_old, command) == config_from_flags(args_new, command)
    default = flag_values(_parse(base))
    assert flag_values(args_new) != default  # the flag did set something


@pytest.mark.parametrize(("old", "new", "command", "value"), RENAMED)
def test_help_shows_the_new_names_only(
    old: str, new: str, command: str, value: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main([command, "--help"]) == 0
    text = capsys.readouterr().out
    assert f"  {new} " in text
    assert f"{old} " not in text and f"{old}\n" not in text


def test_the_former_name_prints_one_line_and_runs_the_same(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--Gf`` twice: one deprecation line; the run is that of ``--g-f``, curve for curve;
    an error about its value names the new flag."""
    old, new = tmp_path / "old", tmp_path / "new"
    argv = ["tension", "--specimen", "1A", "--no-vtk", "--quiet"]
    assert main([*argv, "--Gf", "0.5", "--Gf", "0.03", "--out", str(old)]) == 0
    assert capsys.readouterr().err == "partfrac: --Gf is deprecated, use --g-f\n"
    assert main([*argv, "--g-f", "0.03", "--out", str(new)]) == 0
    assert capsys.readouterr().err == ""
    assert (old / "curve.csv").read_bytes() == (new / "curve.csv").read_bytes()
    assert main(["tension", "--Gf", "-1", "--out", str(tmp_path / "bad")]) == 2
    assert capsys.readouterr().err.splitlines() == [
        "partfrac: --Gf is deprecated, use --g-f",
        "partfrac: error: --g-f: expected a positive finite number in N/mm, got -1.0",
    ]


@pytest.mark.parametrize("filters", [[], ["-W", "error::DeprecationWarning"]])
def test_the_deprecation_is_shown_by_the_command(tmp_path: Path, filters: list[str]) -> None:
    """Python hides a DeprecationWarning outside ``__main__``, or turns it into an error with
    ``-W error``: the command shows it as one line either way."""
    src = Path(__file__).resolve().parents[2] / "src"
    env = {**os.environ, "PYTHONPATH": f"{src}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    env.pop("PYTHONWARNINGS", None)
    argv = ["size-effect", "--test", "bend", "--E", "30000", "--e-a", "x", "--out", "o"]
    code = "import sys; from partfrac.cli import main; sys.exit(main(sys.argv[1:]))"
    done = subprocess.run(
        [sys.executable, *filters, "-c", code, *argv],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=env,
        timeout=120,
    )
    assert done.returncode == 2, done.stderr
    assert done.stderr.splitlines()[0] == "partfrac: --E is deprecated, use --e"
    assert done.stderr.splitlines()[1].startswith("partfrac: error: argument --e-a: ")
    assert len(done.stderr.splitlines()) == 2, done.stderr


def test_no_flag_is_taken_for_another_by_its_prefix(tmp_path: Path) -> None:
    """``--e`` (size_effect.E) and ``--e-a`` (material.E_a) are two flags; neither is read
    as the other, and no prefix of a flag is accepted for it."""
    out = ["--out", str(tmp_path / "o")]
    args = _parse(["size-effect", "--test", "bend", "--e-a", "70000", "--e", "30000", *out])
    values = flag_values(args)
    assert values["material"]["E_a"] == 70000.0 and values["size_effect"]["E"] == 30000.0
    args = _parse(["size-effect", "--test", "bend", "--e", "30000", *out])
    values = flag_values(args)
    assert values["material"]["E_a"] is None and values["material"]["E_m"] == 30000.0
    args = _parse(["tension", "--e-a", "70000", "--e-m", "20000", *out])
    assert flag_values(args)["material"]["E_a"] == 70000.0
    assert flag_values(args)["material"]["E_m"] == 20000.0
    for argv in (
        ["tension", "--e", "3"],  # tension has no --e: not a prefix of --e-a or --e-m
        ["tension", "--e-", "3"],
        ["size-effect", "--test", "bend", "--e-", "3"],
        ["tension", "--g", "0.03"],  # not --g-f
    ):
        assert main([*argv, *out]) == 2, argv


def test_errors_name_the_new_flags(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = ["--out", str(tmp_path / "o")]
    assert main(["size-effect", "--e", "30000", *out]) == 2
    assert capsys.readouterr().err == "partfrac: error: --e: only with --test bend\n"
    assert main(["tension", "--e-m", "1e30", *out]) == 2
    assert capsys.readouterr().err.startswith("partfrac: error: --e-m: ")
    assert main(["bend", "--f-t", "0", *out]) == 2
    assert capsys.readouterr().err.startswith("partfrac: error: --f-t: expected a positive")

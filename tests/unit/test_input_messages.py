"""Edge values of the commands: each is bad input reported as one line that names the flag
(or run-file key) the user gave, what was expected and what came; never an internal numpy
message, a traceback, or a flag the user did not type."""

from __future__ import annotations

from pathlib import Path

import pytest
from helpers import one_error_line

from partfrac.cli import main


def _bad(argv: list[str], capsys: pytest.CaptureFixture[str], *words: str) -> str:
    assert main(argv) == 2
    line = one_error_line(capsys)
    for word in words:
        assert word in line, (word, line)
    assert "zero-size array" not in line
    return line


def _csv(tmp_path: Path, rows: str) -> Path:
    path = tmp_path / "p.csv"
    path.write_text("x,y,r\n" + rows)
    return path


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["bend", "--depth", "1"], ["--depth:", "at least 2 particles", "d = 1 mm", "holds 0"]),
        (["bend", "--depth", "3"], ["--depth:", "at least 2 particles", "holds 1"]),
        (["bend", "--depth", "6"], ["--depth:", "default pad width", "too shallow"]),
        (["bend", "--depth", "9"], ["--depth:", "default pad width", "default span"]),
        (["bend", "--region-width", "1"], ["--region-width:", "at least 2 particles", "1 mm"]),
        (["bend", "--span", "1"], ["--span:", "particles fit in", "7 x 36 mm"]),
        (["bend", "--beta", "20"], ["--beta:", "default pad width", "120 mm"]),
        (["tension", "--beta", "20"], ["--beta:", "default grip width", "120 mm"]),
        (["tension", "--e-m", "1e308"], ["--e-m:", "1e+308"]),
    ],
)
def test_edge_values_name_the_flag_given(
    tmp_path: Path, argv: list[str], words: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    line = _bad([*argv, "--out", str(tmp_path / "o")], capsys, *words)
    assert "--pad-width" not in line and "--grip-width" not in line and "--e-a" not in line
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--test", "bend", "--sizes", "1", "2"], ["--sizes:", "depth 1 mm", "at least 2"]),
        (["--test", "bend", "--span-to-depth", "0.001"], ["--span-to-depth:", "particles fit"]),
    ],
)
def test_size_effect_edge_values_before_any_run(
    tmp_path: Path, argv: list[str], words: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    _bad(["size-effect", *argv, "--seeds", "0", "--out", str(tmp_path / "o")], capsys, *words)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("command", ["tension", "bend"])
def test_one_particle(tmp_path: Path, command: str, capsys: pytest.CaptureFixture[str]) -> None:
    path = _csv(tmp_path, "10,10,2\n")
    extra = ["--depth", "20"] if command == "bend" else []
    argv = [command, "--particles", str(path), *extra, "--out", str(tmp_path / "o")]
    _bad(argv, capsys, "--particles:", "at least 2 particles", "got 1")


@pytest.mark.parametrize("command", ["tension", "bend"])
def test_particles_far_from_the_ends(
    tmp_path: Path, command: str, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _csv(tmp_path, "20,10,2\n24,10,2\n")
    extra = ["--depth", "36"] if command == "bend" else ["--length", "96", "--depth", "20"]
    argv = [command, "--particles", str(path), *extra, "--out", str(tmp_path / "o")]
    line = _bad(argv, capsys, "--particles:", "default", "got none")
    assert "--grip-width:" not in line and "--pad-width:" not in line


def test_elastic_on_a_particle_file_names_the_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _csv(tmp_path, "10,10,2\n")
    line = _bad(["elastic", "--particles", str(path), "--out", str(tmp_path / "o")], capsys)
    assert line.startswith("partfrac: error: --particles:") and "seed" not in line


@pytest.mark.parametrize(
    ("gradation", "words"),
    [
        ("counts = [0]\ndepth = 36.0", ["specimen.diameters", "at least 2 particles", "got 0"]),
        ("fractions = [0.3]\ndepth = 1.0", ["specimen.diameters", "fits the 96 x 1 mm"]),
    ],
)
@pytest.mark.parametrize("command", ["generate", "tension"])
def test_run_file_gradation_that_packs_nothing(
    tmp_path: Path,
    gradation: str,
    words: list[str],
    command: str,
    capsys: pytest.CaptureFixture[str],
) -> None:
    case = tmp_path / "g.toml"
    case.write_text(
        f'[run]\ncommand = "{command}"\n[specimen]\ndiameters = [8.0]\n{gradation}\nlength = 96.0\n'
    )
    _bad(["run", str(case)], capsys, "g.toml", *words)
    assert not (tmp_path / "runs").exists()

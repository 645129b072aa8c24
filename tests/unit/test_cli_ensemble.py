"""``partfrac ensemble`` and ``partfrac size-effect --workers`` through the command line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from partfrac.cli import main

CASE = """
[ensemble]
test = "tension"
sizes = ["1A"]
root_seed = 7
"""


def test_ensemble_command(tmp_path: Path) -> None:
    case = tmp_path / "case.toml"
    case.write_text(CASE)
    out = tmp_path / "ens"
    argv = ["ensemble", str(case), "--seeds", "0-2", "--workers", "1", "--out", str(out), "--quiet"]
    assert main(argv) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_completed"] == 3 and summary["n_failed"] == 0
    # a rerun skips the complete realisations and changes nothing
    assert main(argv) == 0
    again = json.loads((out / "summary.json").read_text())
    assert again["n_skipped"] == 3


def test_size_effect_workers_equal_serial(tmp_path: Path) -> None:
    base = ["size-effect", "--sizes", "1A", "2A", "--seeds", "0", "1", "--quiet"]
    assert main([*base, "--out", str(tmp_path / "serial")]) == 0
    assert main([*base, "--workers", "2", "--out", str(tmp_path / "pool")]) == 0
    a = json.loads((tmp_path / "serial" / "fit.json").read_text())
    b = json.loads((tmp_path / "pool" / "fit.json").read_text())
    for key in ("A", "C", "B", "lambda0"):
        assert a[key] == b[key], key  # same packings, same solver: bit for bit


@pytest.mark.parametrize("flag", [["--workers", "0"], ["--scheduler", "http://x"]])
def test_bad_engine_flags(
    tmp_path: Path, flag: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["size-effect", "--sizes", "1A", "--seeds", "0", "--out", str(tmp_path), *flag])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("partfrac: error:")

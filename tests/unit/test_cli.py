"""The ``partfrac`` command end to end on specimen 1A: files, summary, flags, and bad input."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import one_error_line

from partfrac.cli import main
from partfrac.runs.writer import RUN_FILES

SUMMARY_KEYS = (
    "status",
    "n_particles",
    "n_struts",
    "n_removed",
    "peak_load",
    "u_at_peak",
    "sigma_N",
    "external_work",
    "elastic_energy",
    "dissipated_energy",
    "energy_balance_error",
    "seed",
    "parameters",
)


def check_run_dir(out: Path) -> dict:
    for name in RUN_FILES.values():
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    assert (out / "curve.csv").read_text().startswith("u,P,")
    summary = json.loads((out / "summary.json").read_text())
    for key in SUMMARY_KEYS:
        assert key in summary, key
    assert abs(summary["energy_balance_error"]) <= 1e-6
    return summary


def test_tension_paper_specimen(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "1A"
    assert main(["tension", "--specimen", "1A", "--seed", "0", "--out", str(out)]) == 0
    summary = check_run_dir(out)
    assert summary["status"] == "completed"
    assert summary["parameters"]["specimen"] == "1A"
    assert summary["seed"] == 0
    assert summary["n_particles"] == 135
    printed = capsys.readouterr().out
    for word in ("peak load", " N", "sigma_N", "MPa", "steps", "energy balance", str(out)):
        assert word in printed, word


def test_generate_then_tension_from_the_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    csv = tmp_path / "particles.csv"
    assert main(["generate", "--specimen", "1A", "--seed", "0", "--out", str(csv)]) == 0
    assert csv.read_text().startswith("x,y,r\n")
    assert len(csv.read_text().splitlines()) == 1 + 135
    out = tmp_path / "from_file"
    argv = ["tension", "--particles", str(csv), "--depth", "36", "--length", "96"]
    capsys.readouterr()
    assert main([*argv, "--out", str(out), "--quiet"]) == 0
    assert capsys.readouterr().out == ""
    summary = check_run_dir(out)
    assert summary["parameters"]["depth"] == 36.0
    assert summary["parameters"]["length"] == 96.0
    assert summary["parameters"]["particles_file"] == str(csv)
    # The same particles as the generated specimen: the same run.
    ref = tmp_path / "ref"
    assert main(["tension", "--specimen", "1A", "--seed", "0", "--out", str(ref), "--quiet"]) == 0
    assert summary["peak_load"] == json.loads((ref / "summary.json").read_text())["peak_load"]
    assert (out / "particles.csv").read_text() == csv.read_text()


def test_flags_are_recorded_in_the_summary(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "flags"
    argv = [
        "tension",
        "--specimen",
        "1a",
        "--seed",
        "3",
        "--g-f",
        "0.03",
        "--f-t",
        "2.5",
        "--e-m",
        "25000",
        "--beta",
        "1.6",
        "--gamma",
        "0.85",
        "--thickness",
        "2",
        "--grip-width",
        "8",
        "--unloading",
        "parallel",
        "--stop-fraction",
        "0.2",
        "--max-step",
        "0.002",
        "--tol",
        "1e-9",
        "--out",
        str(out),
        "--quiet",
    ]
    code = main(argv)
    # 0 if the run reached its stop rule, 1 if it stopped early; the files are written anyway.
    assert code in (0, 1)
    summary = check_run_dir(out)
    p = summary["parameters"]
    assert (p["G_f"], p["f_t"], p["E_m"], p["E_a"]) == (0.03, 2.5, 25000.0, 6 * 25000.0)
    assert (p["beta"], p["gamma"], p["thickness"], p["grip_width"]) == (1.6, 0.85, 2.0, 8.0)
    assert (p["unloading"], p["stop_fraction"], p["max_step"], p["tol"]) == (
        "parallel",
        0.2,
        0.002,
        1e-9,
    )
    assert p["specimen"] == "1A" and summary["seed"] == 3
    err = capsys.readouterr().err
    assert (code == 0) == (summary["status"] == "completed")
    if code == 0:
        assert err == ""
    else:
        assert err.startswith("partfrac: run stopped early: ")


def test_secant_unloading_runs(tmp_path: Path) -> None:
    out = tmp_path / "secant"
    assert main(["tension", "--unloading", "secant", "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["parameters"]["unloading"] == "secant"
    # secant unloading stores ½PΔ: the balance is exact on linear pieces as for the paper's rule
    assert abs(summary["max_energy_balance_error"]) <= 1e-10


def test_explicit_Ea(tmp_path: Path) -> None:
    out = tmp_path / "ea"
    assert main(["tension", "--e-a", "90000", "--out", str(out), "--quiet"]) in (0, 1)
    assert json.loads((out / "summary.json").read_text())["parameters"]["E_a"] == 90000.0


def bad_csv(tmp_path: Path) -> Path:
    path = tmp_path / "bad.csv"
    path.write_text("x,y\n10,10\n20,10\n")
    return path


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["tension", "--particles", "{tmp}/missing.csv"], "missing.csv: particle file not found"),
        (["tension", "--particles", "{bad}"], r"has no column\(s\) \['r'\]"),
        (
            ["tension", "--stop-fraction", "1.5"],
            r"--stop-fraction: expected a fraction in \(0, 1\)",
        ),
        (["tension", "--g-f", "-1"], "--g-f: expected a positive finite number in N/mm, got -1.0"),
        (["tension", "--specimen", "4A"], "--specimen: expected one of 1A"),
        (["tension", "--out", "{file}"], "--out: expected a directory .* existing file"),
        (["tension", "--g-f", "abc"], "argument --g-f: expected a number, got 'abc'"),
        (["tension", "--seed", "-1"], r"argument --seed: expected an integer in \[0, 2\*\*64\)"),
        (["tension", "--depth", "30"], "--depth/--length: only with --particles"),
        (["generate", "--specimen", "4A", "--out", "{tmp}/p.csv"], "--specimen: expected one of"),
        (["generate", "--out", "{tmp}"], "--out: expected a CSV file name"),
        (["nonsense"], "invalid choice: 'nonsense'"),
    ],
)
def test_bad_input_exits_2_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], match: str
) -> None:
    taken = tmp_path / "taken.txt"
    taken.write_text("keep me")
    subs = {"{tmp}": str(tmp_path), "{bad}": str(bad_csv(tmp_path)), "{file}": str(taken)}
    args = []
    for a in argv:
        for key, value in subs.items():
            a = a.replace(key, value)
        args.append(a)
    if args[0] == "tension" and "--out" not in args:
        args += ["--out", str(tmp_path / "out")]
    assert main(args) == 2
    line = one_error_line(capsys)
    assert re.search(match, line), line
    assert not (tmp_path / "out").exists()
    assert taken.read_text() == "keep me"


def test_help_states_units(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["tension", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    for flag, unit in [
        ("--g-f", "N/mm"),
        ("--f-t", "MPa"),
        ("--e-m", "MPa"),
        ("--e-a", "MPa"),
        ("--thickness", "mm"),
        ("--grip-width", "mm"),
        ("--max-displacement", "mm"),
        ("--depth", "mm"),
    ]:
        assert flag in text and unit in text, flag


def test_python_dash_m_runs_the_cli(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "partfrac", "tension", "--specimen", "4A", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.splitlines() == [proc.stderr.strip()]
    assert proc.stderr.startswith("partfrac: error: --specimen: expected one of")
    assert "Traceback" not in proc.stderr

"""The finite-step driver refuses, before the run, what it cannot solve: a gauge control
(``opening``, ``cmod``) before the specimen is even packed, brittle struts (a law that snaps
back) once the network is built and before any step. The command line reports either as one
line ``partfrac: error: --driver: ...`` with exit code 2, and writes nothing."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from helpers import one_error_line

import partfrac
import partfrac.runs.specimens
from partfrac.cli import main
from partfrac.errors import PartfracError
from partfrac.solvers.driver_check import DriverChoiceError
from partfrac.solvers.events import SolverOptions


@pytest.mark.parametrize("control", ["opening", "cmod"])
def test_options_refuse_a_gauge_control_of_the_step_driver(control: str) -> None:
    with pytest.raises(DriverChoiceError, match=f"^driver: 'steps' .*got control '{control}'"):
        SolverOptions(driver="steps", control=control)
    assert issubclass(DriverChoiceError, PartfracError)
    assert issubclass(DriverChoiceError, ValueError)
    SolverOptions(driver="events", control=control)  # the event driver has it


def test_api_refuses_brittle_struts_before_the_first_step() -> None:
    spec = partfrac.direct_tension("1A", seed=0, G_f=1e-6)
    steps: list[int] = []
    with pytest.raises(DriverChoiceError, match=r"^driver: 'steps' cannot release the 307 of"):
        partfrac.run(spec, driver="steps", on_step=lambda st: steps.append(st.history.n_steps))
    assert steps == []


@pytest.mark.parametrize(
    "argv",
    [
        ["tension", "--specimen", "1A", "--driver", "steps", "--control", "opening"],
        ["bend", "--depth", "36", "--driver", "steps", "--control", "cmod"],
    ],
)
def test_cli_refuses_a_gauge_control_before_packing(
    argv: list[str],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    def no_packing(*args: object) -> None:
        raise AssertionError("the specimen was built before the options were checked")

    monkeypatch.setattr(partfrac.runs.specimens, "tension_specimen", no_packing)
    monkeypatch.setattr(partfrac.runs.specimens, "beam_specimen", no_packing)
    out = tmp_path / "run"
    assert main([*argv, "--out", str(out)]) == 2
    line = one_error_line(capsys)
    assert line.startswith("partfrac: error: --driver: 'steps' controls the load-point")
    assert not out.exists()


@pytest.mark.parametrize(
    "argv",
    [
        ["tension", "--specimen", "1A", "--driver", "steps", "--g-f", "0.000001"],
        ["tension", "--specimen", "1A", "--driver", "steps", "--e-a", "100"],
        ["bend", "--depth", "36", "--driver", "steps", "--g-f", "0.000001"],
    ],
)
def test_cli_refuses_brittle_struts_of_the_step_driver(argv: list[str], tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "partfrac", *argv, "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stderr.splitlines() == [proc.stderr.strip()]
    assert proc.stderr.startswith("partfrac: error: --driver: 'steps' cannot release the ")
    assert not out.exists()  # refused before the run: no file written


def test_a_run_file_refusal_names_the_key_and_the_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from partfrac.cli import main

    case = tmp_path / "case.toml"
    case.write_text(
        '[run]\ncommand = "tension"\n[control]\ndriver = "steps"\ncontrol = "opening"\n'
        "[loading]\ngauge = [10.0, 20.0]\n",
        encoding="utf-8",
    )
    assert main(["run", str(case), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"partfrac: error: {case}: control.driver: "), err
    assert not (tmp_path / "o").exists()

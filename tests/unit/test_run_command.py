"""``partfrac run``: run files for every command, the example files, --dump-config, --no-vtk,
--resume errors, the progress display, and every kind of bad input as one line, exit 2."""

from __future__ import annotations

import io
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from helpers import one_error_line

import partfrac
from partfrac.cli import main
from partfrac.config import loads_config
from partfrac.io.history_h5 import read_history
from partfrac.io.progress import Progress

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def test_the_tension_example(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    assert main(["run", str(EXAMPLES / "tension_1A.toml"), "--out", str(out)]) == 0
    for name in ("curve.csv", "summary.json", "particles.csv", "history.h5", "config.toml"):
        assert (out / name).is_file(), name
    assert (out / "vtk" / "run.pvd").is_file() and list((out / "vtk").glob("step_*.vtu"))
    assert not (out / "checkpoint.npz").exists()
    assert not (out / "checkpoint.snapshots").exists()  # nor its folder of snapshots
    captured = capsys.readouterr()
    assert "peak load" in captured.out
    assert captured.err == ""  # no progress display when stderr is not a terminal
    saved = read_history(out / "history.h5")
    assert saved.config is not None and saved.config["specimen"]["name"] == "1A"
    assert saved.config["output"]["dir"] == str(out.absolute())
    # the written config reloads to the same configuration
    again = loads_config((out / "config.toml").read_text(), base_dir=out, out=out)
    assert again.to_dict() == saved.config


def test_the_size_effect_example(tmp_path: Path) -> None:
    out = tmp_path / "se"
    code = main(["run", str(EXAMPLES / "size_effect.toml"), "--out", str(out), "--quiet"])
    fit = json.loads((out / "fit.json").read_text())
    assert code == (0 if fit["error"] is None else 1)
    assert fit["n"] == 4


def test_run_file_equals_the_flags(tmp_path: Path) -> None:
    case = tmp_path / "case.toml"
    case.write_text(
        "[specimen]\nname = '1b'\nseed = 2\n[material]\nG_f = 0.03\nunloading = 'secant'\n"
        "[control]\nmax_step = 0.002\n[output]\ndir = 'a'\nvtk = false\nhistory = false\n"
    )
    assert main(["run", str(case), "--quiet"]) == 0
    assert not (tmp_path / "a" / "vtk").exists() and not (tmp_path / "a" / "history.h5").exists()
    flags = ["--specimen", "1B", "--seed", "2", "--g-f", "0.03", "--unloading", "secant"]
    out_b = tmp_path / "b"
    assert main(["tension", *flags, "--max-step", "0.002", "--out", str(out_b), "--quiet"]) == 0
    a = np.loadtxt(tmp_path / "a" / "curve.csv", delimiter=",", skiprows=1)
    b = np.loadtxt(out_b / "curve.csv", delimiter=",", skiprows=1)
    assert np.array_equal(a[:, :9], b[:, :9])  # u, P, energies, residual, events


def test_other_commands_from_run_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    gen = tmp_path / "gen.toml"
    gen.write_text(
        "[run]\ncommand = 'generate'\n[specimen]\ndiameters = [8.0, 3.0]\n"
        "fractions = [0.2, 0.15]\ndepth = 36\nlength = 96\nseed = 4\n[output]\ndir = 'g'\n"
    )
    assert main(["run", str(gen), "--quiet"]) == 0
    csv = tmp_path / "g" / "particles.csv"
    assert csv.read_text().startswith("x,y,r\n")
    ela = tmp_path / "ela.toml"
    ela.write_text(
        f"[run]\ncommand = 'elastic'\n[specimen]\nparticles = '{csv.name}'\ndepth = 36\n"
        "length = 96\n[output]\ndir = 'e'\n"
    )
    shutil.copy(csv, tmp_path / csv.name)
    code = main(["run", str(ela), "--quiet"])
    if code == 0:
        assert "E" in json.loads((tmp_path / "e" / "summary.json").read_text())
    else:  # too few particles of the largest class in the interior: reported, not raised
        assert code == 2 and "elastic regression" in one_error_line(capsys)
    pap = tmp_path / "pap.toml"
    pap.write_text("[run]\ncommand = 'paper'\n[paper]\nquick = true\n[output]\ndir = 'taken'\n")
    (tmp_path / "taken").write_text("a file")
    assert main(["run", str(pap)]) == 2
    assert re.search(r"pap\.toml: output\.dir: expected a directory", one_error_line(capsys))


def test_dump_config(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--dump-config"]) == 0
    text = capsys.readouterr().out
    cfg = loads_config(text, base_dir=tmp_path, out=tmp_path / "o")
    assert cfg.command == "tension" and cfg["material"]["G_f"] == 0.024
    assert "# E_a = ..." in text
    case = tmp_path / "c.toml"
    case.write_text("[run]\ncommand = 'size-effect'\n[size_effect]\nseeds = [5]\n")
    assert main(["run", "--dump-config", str(case)]) == 0
    text = capsys.readouterr().out
    assert "seeds = [5]" in text and 'sizes = ["1A", "2A", "3A"]' in text
    assert not (tmp_path / "runs").exists()  # dumping runs nothing


def test_resume_refuses_what_it_cannot_resume(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "done"
    assert main(["tension", "--out", str(out), "--quiet", "--no-vtk"]) == 0
    assert main(["run", "--resume", str(out)]) == 2
    assert "has no checkpoint.npz: nothing to resume" in one_error_line(capsys)
    # keep the final checkpoint, then change the configuration: refused, naming the key
    case = tmp_path / "case.toml"
    case.write_text("[output]\ndir = 'kept'\nvtk = false\nkeep_checkpoint = true\n")
    assert main(["run", str(case), "--quiet"]) == 0
    kept = tmp_path / "kept"
    assert (kept / "checkpoint.npz").is_file()
    assert list((kept / "checkpoint.snapshots").glob("step_*.npz"))  # kept with it
    assert main(["run", "--resume", str(kept), "--quiet"]) == 0  # finished: files rewritten
    text = (kept / "config.toml").read_text().replace("G_f = 0.024", "G_f = 0.03")
    (kept / "config.toml").write_text(text)
    assert main(["run", "--resume", str(kept)]) == 2
    assert "differs from the configuration of the checkpoint at material.G_f" in one_error_line(
        capsys
    )
    (kept / "checkpoint.npz").write_bytes(b"garbage")
    (kept / "config.toml").write_text(text.replace("G_f = 0.03", "G_f = 0.024"))
    assert main(["run", "--resume", str(kept)]) == 2
    assert "not a readable checkpoint" in one_error_line(capsys)
    assert main(["run", "--resume", str(tmp_path / "nowhere")]) == 2
    assert "expected a run directory" in one_error_line(capsys)
    assert main(["run", str(case), "--resume", str(kept)]) == 2
    assert "--resume: takes the run's directory only" in one_error_line(capsys)


def test_progress_display() -> None:
    stream = io.StringIO()
    specimen = partfrac.direct_tension("1A", seed=0)
    with Progress("1A", enabled=True, file=stream, mininterval=0.0) as progress:
        result = partfrac.run(specimen, on_step=progress)
    assert progress.n_calls == result.history.n_steps - 1
    text = stream.getvalue()
    for word in ("1A", "u=", "P=", "peak=", "soft/unl/open="):
        assert word in text, word
    off = Progress(enabled=False)
    off(None)  # type: ignore[arg-type]
    assert off.n_calls == 1


def write(path: Path, text: str) -> str:
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize(
    ("kind", "match"),
    [
        ("zero depth", r"case\.toml: specimen\.depth: expected a positive finite number in mm"),
        ("negative length flag", r"--length: expected a positive finite number in mm, got -5.0"),
        ("gradation that cannot be packed", r"could not place class d=5 mm"),
        ("NaN in a particle file", r"line 3, column y: expected a finite number in mm"),
        ("missing columns", r"has no column\(s\) \['r'\]"),
        ("stop fraction above 1", r"case\.toml: control\.stop_fraction: expected a fraction"),
        ("stop fraction flag", r"--stop-fraction: expected a fraction in \(0, 1\)"),
        ("wrong type", r"case\.toml: material\.E_m: expected a positive finite number in MPa"),
        ("unknown key", r"case\.toml: control\.stop_fractoin: .*did you mean 'stop_fraction'"),
        ("unknown section", r"case\.toml: contol: expected a known section"),
        ("escaping output", r"case\.toml: output\.dir: expected a directory inside"),
        ("not TOML", r"case\.toml: invalid TOML"),
        ("bend", r"case\.toml: size_effect\.sizes: expected beam depths in mm for test = 'bend'"),
        ("overlapping particles", r"overlapping particles"),
    ],
)
def test_bad_input_never_crashes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], kind: str, match: str
) -> None:
    case = tmp_path / "case.toml"
    out = str(tmp_path / "out")
    nan_csv = write(tmp_path / "nan.csv", "x,y,r\n10,10,1\n20,nan,1\n")
    short_csv = write(tmp_path / "short.csv", "x,y\n10,10\n")
    overlap = write(tmp_path / "overlap.csv", "x,y,r\n10,10,2\n11,10,2\n30,10,2\n")
    cases = {
        "zero depth": lambda: ["run", write(case, f"[specimen]\nparticles='{nan_csv}'\ndepth=0\n")],
        "negative length flag": lambda: [
            "tension",
            *("--particles", short_csv, "--depth", "36", "--length", "-5", "--out", out),
        ],
        "gradation that cannot be packed": lambda: [
            "run",
            write(
                case,
                "[specimen]\ndiameters=[12.0, 5.0]\nfractions=[0.5, 0.3]\ndepth=36\nlength=96\n",
            ),
        ],
        "NaN in a particle file": lambda: ["tension", "--particles", nan_csv, "--out", out],
        "missing columns": lambda: ["run", write(case, f"[specimen]\nparticles = '{short_csv}'\n")],
        "stop fraction above 1": lambda: ["run", write(case, "[control]\nstop_fraction = 1.5\n")],
        "stop fraction flag": lambda: ["tension", "--stop-fraction", "-0.1", "--out", out],
        "wrong type": lambda: ["run", write(case, "[material]\nE_m = '30 GPa'\n")],
        "unknown key": lambda: ["run", write(case, "[control]\nstop_fractoin = 0.2\n")],
        "unknown section": lambda: ["run", write(case, "[contol]\nstop_fraction = 0.2\n")],
        "escaping output": lambda: ["run", write(case, "[output]\ndir = '../../x'\n")],
        "not TOML": lambda: ["run", write(case, "[material\n")],
        "bend": lambda: [
            "run",
            write(
                case,
                "[run]\ncommand = 'size-effect'\n[size_effect]\ntest = 'bend'\nsizes = ['1A']\n",
            ),
        ],
        "overlapping particles": lambda: ["tension", "--particles", overlap, "--out", out],
    }
    argv = cases[kind]()
    assert main(argv) == 2
    line = one_error_line(capsys)
    assert re.search(match, line), line
    assert not (tmp_path / "out").exists() and not (tmp_path / "runs").exists()

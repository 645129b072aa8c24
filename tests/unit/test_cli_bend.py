"""Notched beams from the command line: ``partfrac bend`` end to end, its run files and run
file, ``size-effect --test bend`` (the fit, G_f and c_f of Eqs. 11–12), and bad input as one
line (exit 2)."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from helpers import one_error_line

from partfrac.cli import main
from partfrac.config import BEAM_PROPERTY_SETS, loads_config

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

SUMMARY_KEYS = (
    "status",
    "peak_load",
    "u_at_peak",
    "cmod_at_peak",
    "final_cmod",
    "sigma_N",
    "external_work",
    "elastic_energy",
    "dissipated_energy",
    "energy_balance_error",
    "n_severed",
    "n_removed",
    "n_removed_near_notch",
    "hybrid",
    "seed",
    "parameters",
)


def png_ok(path: Path) -> bool:
    return path.is_file() and path.read_bytes()[:8] == PNG_MAGIC


def read_curve(path: Path) -> tuple[list[str], np.ndarray]:
    with path.open(encoding="utf-8") as fh:
        names = fh.readline().strip().split(",")
        return names, np.loadtxt(fh, delimiter=",", ndmin=2)


@pytest.fixture(scope="module")
def beam_36(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """``partfrac bend --depth 36 --props 1 --seed 0`` once for the tests that read it."""
    out = tmp_path_factory.mktemp("bend") / "b36"
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["bend", "--depth", "36", "--props", "1", "--seed", "0", "--out", str(out)])
    assert code == 0
    return out, buf.getvalue()


def test_bend_writes_every_file(beam_36: tuple[Path, str]) -> None:
    out, printed = beam_36
    for name in ("curve.csv", "summary.json", "particles.csv", "history.h5", "config.toml"):
        assert (out / name).is_file(), name
    assert png_ok(out / "curve.png") and png_ok(out / "cracks.png")
    assert (out / "vtk" / "run.pvd").is_file() and list((out / "vtk").glob("step_*.vtu"))
    assert re.search(r"peak load\s+[0-9.]+ N at u = [0-9.e-]+ mm, CMOD = [0-9.e-]+ mm", printed)
    assert "struts severed" in printed


def test_curve_columns_and_summary(beam_36: tuple[Path, str]) -> None:
    out, _ = beam_36
    names, table = read_curve(out / "curve.csv")
    assert names[:3] == ["u", "cmod", "P"]
    assert {"external_work", "dissipated_energy", "energy_balance_error", "snapping"} <= set(names)
    u, cmod, P = (table[:, names.index(k)] for k in ("u", "cmod", "P"))
    assert table.shape[0] > 5 and np.all(np.isfinite(table))
    s = json.loads((out / "summary.json").read_text())
    for key in SUMMARY_KEYS:
        assert key in s, key
    k = int(np.argmax(P))
    assert s["peak_load"] == P[k] and s["u_at_peak"] == u[k] and s["cmod_at_peak"] == cmod[k]
    assert s["final_cmod"] == cmod[-1]
    assert s["cmod_at_peak"] > 0  # the notch mouth opens under the load
    assert s["sigma_N"] == pytest.approx(s["peak_load"] / (1.0 * 36.0), rel=1e-14)
    assert s["status"] == "completed" and P[-1] <= 0.1 * P[k] * (1 + 1e-9)
    assert abs(s["energy_balance_error"]) < 1e-9
    assert s["n_severed"] >= 1 and s["hybrid"] is False and s["seed"] == 0
    p = s["parameters"]
    assert (p["test"], p["depth"], p["span"], p["notch_depth"]) == ("bend", 36.0, 96.0, 6.0)
    assert (p["props"], p["G_f"], p["f_t"], p["control"]) == (1, 0.024, 3.0, "path")
    assert p["overhang"] == 3.0 and p["length"] == 102.0


def test_the_run_file_and_the_particle_file_give_the_same_beam(
    beam_36: tuple[Path, str], tmp_path: Path
) -> None:
    """examples/bend_36.toml is the same beam as the flags; its particles fed back with
    --particles give the same curve, bit for bit."""
    out, _ = beam_36
    ref = (out / "curve.csv").read_text()
    from_file = tmp_path / "toml"
    argv = ["run", str(EXAMPLES / "bend_36.toml"), "--out", str(from_file), "--no-vtk"]
    assert main([*argv, "--quiet"]) == 0
    assert (from_file / "curve.csv").read_text() == ref
    again = tmp_path / "again"  # the resolved config.toml reads back to the same run
    assert main(["run", str(from_file / "config.toml"), "--out", str(again), "--quiet"]) == 0
    assert (again / "curve.csv").read_text() == ref
    mine = tmp_path / "mine"
    argv = ["bend", "--particles", str(out / "particles.csv"), "--out", str(mine)]
    assert main([*argv, "--no-vtk", "--quiet"]) == 0
    assert (mine / "curve.csv").read_text() == ref
    s = json.loads((mine / "summary.json").read_text())
    assert s["parameters"]["particles_file"].endswith("particles.csv")


def test_props_and_material_flags(tmp_path: Path) -> None:
    out = tmp_path / "p2"
    argv = ["bend", "--props", "2", "--max-displacement", "0.002", "--no-vtk", "--quiet"]
    assert main([*argv, "--out", str(out)]) == 0  # completed: the displacement was reached
    p = json.loads((out / "summary.json").read_text())["parameters"]
    assert (p["G_f"], p["f_t"]) == BEAM_PROPERTY_SETS[2] == (0.024, 1.5)
    assert p["max_displacement"] == 0.002
    out = tmp_path / "own"
    argv = ["bend", "--props", "3", "--f-t", "2.5", "--e-m", "25000", "--unloading", "secant"]
    argv += ["--max-displacement", "0.002", "--no-vtk", "--quiet", "--out", str(out)]
    assert main(argv) == 0
    p = json.loads((out / "summary.json").read_text())["parameters"]
    assert (p["G_f"], p["f_t"], p["E_m"], p["E_a"]) == (0.24, 2.5, 25000.0, 150000.0)
    assert p["unloading"] == "secant"


def test_hybrid_beam_under_cmod_control(tmp_path: Path) -> None:
    """d = 72 is hybrid by default (its span exceeds the 96 mm random region); its ParaView
    files carry the truss nodes too; CMOD control runs it."""
    out = tmp_path / "b72"
    argv = ["bend", "--depth", "72", "--control", "cmod", "--vtk-steps", "2", "--quiet"]
    assert main([*argv, "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["hybrid"] is True and s["parameters"]["control"] == "cmod"
    names, table = read_curve(out / "curve.csv")
    assert np.all(np.diff(table[:, names.index("cmod")]) >= 0)  # the control only grows
    import meshio

    mesh = meshio.read(next((out / "vtk").glob("step_*.vtu")))
    n_nodes = s["n_active_particles"]  # the active particles and the truss nodes
    n_truss = n_nodes - (s["n_particles"] - s["n_removed"])
    assert n_truss > 0 and int(mesh.point_data["active"].sum()) == n_nodes
    assert mesh.points.shape[0] == s["n_particles"] + n_truss


def test_size_effect_bend(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Two depths × three seeds: the fit, G_f and c_f by Eqs. 11–12 with the paper's g, g' and
    the measured E, the peak-load scatter per depth, the figures. This tests the plumbing and
    the arithmetic, not the science: with six beams the regression's sign depends on the
    seeds (seeds 0, 1 or 0, 1, 2 give C < 0: no fit, which the command reports), so seeds
    0, 2, 3 are used, for which A and C are positive.)"""
    out = tmp_path / "se"
    argv = ["size-effect", "--test", "bend", "--props", "1", "--sizes", "36", "72"]
    assert main([*argv, "--seeds", "0", "2", "3", "--out", str(out)]) == 0
    fit = json.loads((out / "fit.json").read_text())
    for key in ("B", "lambda0", "G_f", "c_f", "A", "C", "E"):
        assert math.isfinite(fit[key]) and fit[key] > 0, key
        if key != "E":
            assert math.isfinite(fit[f"{key}_stderr"]), key
    assert fit["n"] == 6 and fit["error"] is None and fit["test"] == "bend"
    assert (fit["g"], fit["g_prime"], fit["g_source"]) == (6.07, 35.2, "paper")
    assert fit["computed_geometry"]["g"] == pytest.approx(7.47, abs=0.01)
    assert "3A" in fit["E_source"] and 20000 < fit["E"] < 40000
    assert fit["f_u"] == 3.0 and fit["d_a"] == 12.0
    # Eq. 11 and Eq. 12 by hand from the regression's A and C
    assert fit["G_f"] == pytest.approx(6.07 * 3.0**2 * 12.0 / (fit["A"] * fit["E"]), rel=1e-12)
    assert fit["c_f"] == pytest.approx(6.07 / 35.2 * fit["C"] / fit["A"] * 12.0, rel=1e-12)
    peaks = {}
    for run in fit["runs"]:
        s = json.loads((out / run["dir"] / "summary.json").read_text())
        assert s["peak_load"] == run["peak_load"]
        peaks.setdefault(f"{run['depth']:g}", []).append(run["peak_load"])
    for d, values in peaks.items():
        v = fit["peak_load_by_size"][d]
        assert v["n"] == 3 and v["mean"] == pytest.approx(np.mean(values), rel=1e-14)
        assert v["std"] == pytest.approx(np.std(values, ddof=1), rel=1e-12)
        assert (v["min"], v["max"]) == (min(values), max(values))
    assert set(fit["notch_sensitivity"]["by_depth"]) == {"36", "72"}
    for name in ("regression.png", "size_effect.png", "peak_loads.png", "normalized_curves.png"):
        assert png_ok(out / name), name
    printed = capsys.readouterr().out
    assert re.search(r"G_f\s+[0-9.e-]+ N/mm", printed) and "c_f" in printed


def test_size_effect_bend_from_a_run_file(tmp_path: Path) -> None:
    """test = "bend" in a run file, the modulus given: no measurement; one seed per depth."""
    case = tmp_path / "case.toml"
    case.write_text(
        "[run]\ncommand = 'size-effect'\n[size_effect]\ntest = 'bend'\nsizes = [36, 72]\n"
        "seeds = [0]\nE = 30000.0\nprops = 2\n[output]\ndir = 'se'\n"
    )
    assert main(["run", str(case), "--quiet"]) == 0
    fit = json.loads((tmp_path / "se" / "fit.json").read_text())
    assert fit["E"] == 30000.0 and fit["E_source"] == "given by the user"
    assert fit["props"] == 2 and fit["f_u"] == 1.5 and fit["f_t_matrix"] == 1.5
    assert fit["n"] == 2 and math.isfinite(fit["G_f"]) and math.isfinite(fit["c_f"])
    assert fit["peak_load_by_size"]["36"]["n"] == 1


def test_fracture_of_another_geometry_is_computed() -> None:
    """Not the paper's geometry: g, g' from the LEFM formula; given: as given."""
    from partfrac.analysis.fracture import geometry_factor
    from partfrac.analysis.size_effect import fit_size_effect
    from partfrac.studies import fracture_from_fit

    fit = fit_size_effect([36, 72, 144, 36], [1.0, 0.8, 0.6, 1.05], d_a=12.0, f_u=3.0)
    other = fracture_from_fit(fit, E=30000.0, span_to_depth=4.0, notch_ratio=0.3)
    g, gp = geometry_factor(0.3, 4.0)
    assert other["g_source"] == "computed" and (other["g"], other["g_prime"]) == (g, gp)
    assert other["G_f"] == pytest.approx(g * 9.0 * 12.0 / (fit.A * 30000.0), rel=1e-12)
    given = fracture_from_fit(fit, E=30000.0, g=5.0, g_prime=30.0)
    assert (given["g"], given["g_prime"], given["g_source"]) == (5.0, 30.0, "given")
    assert given["computed_geometry"]["g"] == pytest.approx(7.47, abs=0.01)


def test_workers_do_not_change_the_numbers(tmp_path: Path) -> None:
    from partfrac.studies import BeamTask, run_beams

    def tasks(where: str) -> list[BeamTask]:
        return [
            BeamTask(36.0, s, 1, str(tmp_path / where / f"s{s}"), history=False, figures=False)
            for s in (0, 1)
        ]

    serial = run_beams(tasks("one"), workers=1)
    pooled = run_beams(tasks("two"), workers=2)
    assert [r["peak_load"] for r in serial] == [r["peak_load"] for r in pooled]
    assert serial[0]["peak_load"] != serial[1]["peak_load"]  # different packings
    a = (tmp_path / "one" / "s1" / "curve.csv").read_text()
    assert a == (tmp_path / "two" / "s1" / "curve.csv").read_text()


def test_bend_config_round_trip() -> None:
    cfg = loads_config("[run]\ncommand = 'bend'\n[beam]\nprops = 3\ndepth = 72\n")
    assert (cfg["material"]["G_f"], cfg["material"]["f_t"]) == (0.24, 3.0)
    assert cfg["beam"]["hybrid"] is None and cfg["control"]["control"] == "path"
    again = loads_config(cfg.to_toml())
    assert again.to_dict() == cfg.to_dict()
    own = loads_config("[run]\ncommand = 'bend'\n[beam]\nprops = 3\n[material]\nf_t = 2.0\n")
    assert (own["material"]["G_f"], own["material"]["f_t"]) == (0.24, 2.0)
    se = loads_config("[run]\ncommand = 'size-effect'\n[size_effect]\ntest = 'bend'\n")
    assert se["size_effect"]["sizes"] == (36.0, 72.0, 144.0)
    assert loads_config("[run]\ncommand = 'size-effect'\n")["size_effect"]["sizes"] == (
        "1A",
        "2A",
        "3A",
    )


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["bend", "--notch-depth", "40"], r"--notch-depth: expected a depth in \[0, d = 36\)"),
        (["bend", "--depth", "-1"], r"--depth: expected a positive finite number in mm"),
        (["bend", "--props", "4"], r"argument --props: invalid choice: 4"),
        (["bend", "--pad-width", "40"], r"--pad-width: expected a radius in \(0, S/4 = 24\)"),
        (["bend", "--g-f", "-1"], r"--g-f: expected a positive finite number in N/mm"),
        (["bend", "--overhang", "-2"], r"--overhang: expected a finite number >= 0 in mm"),
        (["bend", "--control", "arc"], r"argument --control: invalid choice: 'arc'"),
        (["bend", "--stop-fraction", "2"], r"--stop-fraction: expected a fraction in \(0, 1\)"),
        (["bend", "--out", "{file}"], r"--out: expected a directory .* existing file"),
        (["size-effect", "--test", "bend", "--sizes", "0"], r"--sizes: expected beam depths"),
        (["size-effect", "--props", "2"], r"--props: only with --test bend"),
        (["size-effect", "--test", "bend", "--g", "6"], r"--g-prime: expected g and g_prime"),
        (["size-effect", "--test", "bend", "--notch-ratio", "1.5"], r"--notch-ratio: expected"),
        (["size-effect", "--test", "bend", "--e", "-3"], r"argument --e: expected a positive"),
        (["size-effect", "--control", "cmod"], r"--control: cmod needs a notched beam"),
        (
            ["size-effect", "--test", "bend", "--scheduler", "tcp://h:1", "--workers", "2"],
            r"workers: expected no --workers with --scheduler",
        ),
        (["run", "{case}notch_depth = 40\n"], r"case\.toml: beam\.notch_depth: expected a depth"),
        (["run", "{case}props = 0\n"], r"case\.toml: beam\.props: expected 1, 2 or 3"),
        (["run", "{case}hybrid = 'yes'\n"], r"case\.toml: beam\.hybrid: expected true or false"),
        (
            ["run", "[run]\ncommand = 'bend'\n[specimen]\nname = '1A'\n"],
            r"case\.toml: specimen\.name: expected a key that command 'bend' uses",
        ),
        (
            ["run", "[run]\ncommand = 'bend'\n[loading]\ngrip_width = 3.0\n"],
            r"case\.toml: loading: expected a section that command 'bend' uses",
        ),
        (
            ["run", "[run]\ncommand = 'size-effect'\n[size_effect]\nprops = 2\n"],
            r"case\.toml: size_effect\.props: expected a key of test = 'bend' only",
        ),
    ],
)
def test_bad_input_exits_2_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], match: str
) -> None:
    taken = tmp_path / "taken.txt"
    taken.write_text("keep me")
    args = [a.replace("{file}", str(taken)) for a in argv]
    if args[0] == "run":
        case = tmp_path / "case.toml"
        case.write_text(args[1].replace("{case}", "[run]\ncommand = 'bend'\n[beam]\n"))
        args = ["run", str(case)]
    elif "--out" not in args:
        args += ["--out", str(tmp_path / "out")]
    assert main(args) == 2
    line = one_error_line(capsys)
    assert re.search(match, line), line
    assert not (tmp_path / "out").exists() and not (tmp_path / "runs").exists()
    assert taken.read_text() == "keep me"

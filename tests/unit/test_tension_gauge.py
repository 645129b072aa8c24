"""The tension gauge ``opening`` and its control (a control that follows snapback,
selectable for tension runs too)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from helpers import one_error_line

from partfrac.cli import main
from partfrac.results.run import solve
from partfrac.solvers.events import SolverOptions
from partfrac.specimens.tension import direct_tension


def test_gauge_is_the_mean_elongation_between_its_planes() -> None:
    spec = direct_tension("1A", seed=0, gauge="middle")
    prob = spec.problem
    h = prob.gauges["opening"]
    # a uniform stretch u_x = ε x gives ε (x_b − x_a) up to the spread of the bands' nodes
    x = prob.network.particles.centres[:, 0]
    u = np.zeros(prob.n_dof)
    u[0::2] = 1e-3 * x
    xa, xb = prob.description["gauge"]
    assert (xa, xb) == (30.0, 66.0)  # L/2 ∓ d/2 for 1A
    # each band averages nodes within r_max = 6 mm of its plane: within 2 r_max of 36 mm
    assert abs(float(h @ u) / 1e-3 - (xb - xa)) <= 12.0
    # a rigid translation does not open it (exactly: the weights of each band sum to ±1)
    t = np.zeros(prob.n_dof)
    t[0::2] = 1.0
    assert abs(float(h @ t)) <= 1e-12


@pytest.mark.parametrize("seed", [0, 2, 3])
def test_opening_control_agrees_with_path_control(seed: int) -> None:
    """For these seeds the crack forms between the planes: the same path, the gauge opening
    at every step (pieces identical, so to round-off: 1e-12 of the largest value)."""
    prob = direct_tension("1A", seed=seed, gauge="middle").problem
    a = solve(prob, SolverOptions(control="path"))
    b = solve(prob, SolverOptions(control="opening"))
    assert a.status == b.status == "completed"
    assert np.all(np.diff(b.history.column("opening")) > 0)
    for col in ("u", "P", "opening"):
        x = a.history.column(col)
        np.testing.assert_allclose(
            b.history.column(col), x, rtol=0, atol=1e-12 * float(np.abs(x).max())
        )
    assert np.abs(b.history.column("energy_balance_error")).max() <= 1e-12


def test_opening_control_stops_where_the_gauge_closes() -> None:
    """Seed 1 cracks outside the gauge: its opening cannot increase, the run says so."""
    prob = direct_tension("1A", seed=1, gauge="middle").problem
    r = solve(prob, SolverOptions(control="opening"))
    assert r.status == "no_increment"
    assert "gauge 'opening'" in r.message


def test_cli_tension_with_the_gauge(tmp_path: Path) -> None:
    out = tmp_path / "t"
    argv = ["tension", "--specimen", "1A", "--seed", "2", "--control", "opening"]
    assert main([*argv, "--out", str(out), "--quiet", "--no-vtk"]) == 0
    header = (out / "curve.csv").read_text().splitlines()[0].split(",")
    assert header[:3] == ["u", "opening", "P"]
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "completed"


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--gauge", "50", "40"], "--gauge: expected two positions x_a < x_b"),
        (["--gauge", "50", "400"], "--gauge: expected two positions 0 <= x_a < x_b <= L"),
        (["--control", "cmod"], "--control: invalid choice: 'cmod'"),
    ],
)
def test_cli_gauge_errors(tmp_path: Path, capsys, extra: list[str], message: str) -> None:
    argv = ["tension", "--specimen", "1A", "--out", str(tmp_path / "x"), *extra]
    if "--control" not in extra:
        argv += ["--control", "opening"]
    assert main(argv) == 2
    assert message in one_error_line(capsys)

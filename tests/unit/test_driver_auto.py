"""``driver="auto"`` (the default): the exact event driver for 2D and for 3D networks up to
:data:`~partfrac.results.run.AUTO_EXACT_MAX_PARTICLES` particles, the finite-step driver above
where it can run them; the summary says which driver ran and why."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from helpers import prism_36

import partfrac
from partfrac.results import run as run_module
from partfrac.solvers.options import SolverOptions


def _prism(gauge: str | None = None) -> partfrac.Specimen:
    return partfrac.direct_tension(None, particles=prism_36(), gauge=gauge)


def test_2d_runs_on_the_exact_driver_and_says_why() -> None:
    res = partfrac.run(partfrac.direct_tension("1A", seed=0))
    summary = res.summary()
    assert summary["driver"] == "events"
    assert summary["driver_reason"].startswith("auto: 2D")
    assert res.parameters["driver_asked"] == "auto"
    exact = partfrac.run(partfrac.direct_tension("1A", seed=0), driver="events")
    assert np.array_equal(res.history.column("P"), exact.history.column("P"))


def test_small_3d_runs_on_the_exact_driver() -> None:
    spec = _prism()
    assert spec.problem.network.n_nodes <= run_module.AUTO_EXACT_MAX_PARTICLES
    choice = run_module.choose_driver(spec.problem, SolverOptions())
    assert choice.name == "events" and "at most" in choice.reason


def test_large_3d_runs_on_finite_steps(monkeypatch: pytest.MonkeyPatch) -> None:
    spec = _prism()
    n = spec.problem.network.n_nodes
    monkeypatch.setattr(run_module, "AUTO_EXACT_MAX_PARTICLES", n - 1)  # this prism is "large"
    res = partfrac.run(spec)
    assert res.status == "completed"
    assert res.summary()["driver"] == "steps"
    assert res.summary()["driver_reason"] == (
        f"auto: 3D with {n} particles, more than {n - 1}: finite steps (their number does "
        "not grow with the size, the exact driver's events do)"
    )
    steps = partfrac.run(spec, driver="steps")
    assert np.array_equal(res.history.column("P"), steps.history.column("P"))
    assert steps.summary()["driver_reason"] == "asked for: driver 'steps'"


def test_auto_keeps_the_exact_driver_where_finite_steps_cannot_run(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    spec = _prism(gauge="middle")
    monkeypatch.setattr(run_module, "AUTO_EXACT_MAX_PARTICLES", 1)
    choice = run_module.choose_driver(spec.problem, SolverOptions(control="opening"))
    assert choice.name == "events"
    assert "cannot run control 'opening'" in choice.reason


def test_the_cli_writes_the_driver_and_its_reason(tmp_path: Path) -> None:
    from partfrac.cli.entry import main

    out = tmp_path / "run"
    assert (
        main(
            ["tension", "--specimen", "1A", "--seed", "0", "--out", str(out), "--quiet", "--no-vtk"]
        )
        == 0
    )
    summary = json.loads((out / "summary.json").read_text())
    assert summary["driver"] == "events"
    assert summary["driver_reason"].startswith("auto: 2D")

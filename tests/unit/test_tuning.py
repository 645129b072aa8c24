"""The solver's tuning (:class:`~partfrac.solvers.options.Tuning`): validated, recorded with
every result (``summary.json`` and ``history.h5``), and read from the options a run is given
(a changed tuning changes the path, the default one reproduces partfrac's results)."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

import partfrac
from partfrac.io.history_h5 import read_history, write_history
from partfrac.io.run_files import write_summary_json
from partfrac.solvers import (
    base_tangent,
    complementarity,
    events,
    face_factors,
    face_tangent,
    fused,
    lcp_descent,
    linear,
    low_rank_base,
    low_rank_tangent,
    steps,
)
from partfrac.solvers.options import DEFAULT_TUNING, SolverOptions, Tuning, TuningError

#: A tuning with every field away from its default (and the path still a valid one).
CHANGED = Tuning(
    **{
        f.name: (
            not f.default
            if isinstance(f.default, bool)
            else f.default * 2 + 1
            if isinstance(f.default, int)
            else f.default * 2.0
        )
        for f in dataclasses.fields(Tuning)
    }
)


def _recorded_h5(path: Path) -> tuple[dict, dict]:
    """``(tuning, parameters)`` from the root attributes of a history file."""
    with h5py.File(path, "r") as f:
        return json.loads(f.attrs["tuning"]), json.loads(f.attrs["parameters"])


def test_every_field_differs_in_the_changed_tuning() -> None:
    # the check below is only as strong as this: no field left at its default
    for f in dataclasses.fields(Tuning):
        assert getattr(CHANGED, f.name) != f.default, f.name


def test_the_cli_records_the_default_tuning_and_the_driver(tmp_path: Path) -> None:
    """A run from the command line records every field of its tuning and the driver that ran
    in ``summary.json`` (``parameters``) and in ``history.h5`` (root attribute ``tuning``,
    and in ``parameters``), the values the defaults have."""
    out = tmp_path / "run"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    cmd = [sys.executable, "-m", "partfrac", "tension", "--specimen", "1A", "--seed", "0"]
    done = subprocess.run(
        [*cmd, "--out", str(out), "--no-vtk", "--quiet"],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    params = json.loads((out / "summary.json").read_text())["parameters"]
    assert params["tuning"] == DEFAULT_TUNING.as_dict()
    assert set(params["tuning"]) == {f.name for f in dataclasses.fields(Tuning)}
    assert params["driver"] == "events" and params["solver"] == "event-driven"
    h5_tuning, h5_params = _recorded_h5(out / "history.h5")
    assert h5_tuning == DEFAULT_TUNING.as_dict() == h5_params["tuning"]
    assert h5_params["driver"] == "events"


def test_a_changed_tuning_is_recorded_field_by_field(tmp_path: Path) -> None:
    """Every field of a non-default tuning, as given, in summary.json and history.h5 (the
    run itself is a short one: the first steps of 1A)."""
    spec = partfrac.direct_tension("1A", seed=0)
    result = partfrac.run(spec, max_steps=5, tuning=CHANGED)
    write_summary_json(tmp_path / "summary.json", result)
    write_history(tmp_path / "history.h5", result, particles=spec.particles)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["parameters"]["tuning"] == CHANGED.as_dict()
    h5_tuning, h5_params = _recorded_h5(tmp_path / "history.h5")
    assert h5_tuning == CHANGED.as_dict() == h5_params["tuning"]
    saved = read_history(tmp_path / "history.h5")  # the digests cover the new attribute
    assert Tuning(**saved.parameters["tuning"]) == CHANGED


def test_the_steps_driver_records_itself() -> None:
    """``driver="steps"`` records ``driver: steps`` and the method it follows,
    ``solver: finite-step`` (not the event driver's name)."""
    spec = partfrac.direct_tension("1A", seed=0)
    result = partfrac.run(spec, driver="steps", max_steps=5)
    assert result.parameters["driver"] == "steps"
    assert result.parameters["solver"] == "finite-step"


def test_refine_skip_from_the_options_changes_the_solves() -> None:
    """``refine_skip = 0`` refines every increment: more solves, the same steps, and the
    curve to round-off (as in tests/verification/test_refine_skip.py: 1e-9 of the peak is
    ~10⁴ times the round-off the skipped corrections are)."""
    spec = partfrac.direct_tension("1A", seed=0)
    base = partfrac.run(spec)
    always = partfrac.run(spec, tuning=Tuning(refine_skip=0.0))
    assert always.counters["n_solves"] > base.counters["n_solves"]
    assert always.history.n_steps == base.history.n_steps
    assert np.max(np.abs(always.P - base.P)) <= 1e-9 * base.peak_load
    assert base.parameters["tuning"]["refine_skip"] == DEFAULT_TUNING.refine_skip
    assert always.parameters["tuning"]["refine_skip"] == 0.0


def test_the_default_tuning_passed_explicitly_gives_the_same_bits() -> None:
    spec = partfrac.direct_tension("1A", seed=0)
    a = partfrac.run(spec)
    b = partfrac.run(spec, tuning=Tuning())
    assert np.array_equal(a.P, b.P) and np.array_equal(a.u, b.u)


def test_the_steps_drivers_budgets_come_from_the_options() -> None:
    spec = partfrac.direct_tension("1A", seed=0)
    base = partfrac.run(spec, driver="steps")
    # a looser tolerance of the minimisations: fewer solves, the residuals up to it
    loose = partfrac.run(spec, driver="steps", tuning=Tuning(step_tol=1e-2))
    assert base.status == loose.status == "completed"
    assert loose.counters["n_solves"] < base.counters["n_solves"]
    assert float(np.max(base.history.column("residual"))) <= 1e-4
    assert float(np.max(loose.history.column("residual"))) > 1e-4
    assert loose.parameters["tuning"]["step_tol"] == 1e-2


def test_the_driver_hands_its_tuning_to_every_part() -> None:
    """The tangent, the face tangent, the LCP face factors and the step driver's solver all
    hold the options' tuning (the same object: one source of each value)."""
    t = Tuning(face_prefetch=3, solve_columns_min_dof=0, grow_max=2)
    problem = partfrac.direct_tension("1A", seed=0).problem
    drv = events.EventDriver(problem, SolverOptions(tuning=t, face_guess="on"))
    assert drv.tuning is t and drv.tangent.tuning is t and drv.faces.tuning is t
    assert drv.face is not None and drv.face.tuning is t and drv.face.prefetch == 3
    assert isinstance(drv.tangent, low_rank_tangent.LowRankTangent) and not drv.tangent.dense
    sd = steps.StepDriver(problem, SolverOptions(driver="steps", tuning=t))
    assert sd.solver.tuning is t


def test_no_module_switch_is_left_to_patch() -> None:
    """The switches are fields, not module globals: a test or benchmark that patched one
    would change nothing (``monkeypatch.setattr`` on a missing name fails instead)."""
    gone = {
        events: ("REFINE_SKIP", "CHATTER_JUMP", "FACE_PIVOTS", "FACE_BACKOFF_MAX"),
        linear: ("SOLVE_BLOCK_BYTES",),
        fused: ("FUSED_MIN_STRUTS",),
        steps: ("MAX_NEWTON", "STAGNATION", "MAX_HALVINGS", "BURST_EVENTS", "REUSE_RANK"),
    }
    tangent_switches = (
        "REBASE",
        "MEMBER_G",
        "DENSE_KINKS",
        "SOLVE_COLUMNS_MIN_DOF",
        "FACE_PREFETCH",
    )
    for module in (base_tangent, low_rank_base, low_rank_tangent, face_tangent):
        gone[module] = tangent_switches
    lcp_switches = ("GROW_MAX", "DROP_MIN", "DROP_MAX", "UPDATE_MIN", "UNBOUNDED_QP")
    for module in (complementarity, face_factors, lcp_descent):
        gone[module] = lcp_switches
    for module, names in gone.items():
        for name in names:
            assert not hasattr(module, name), f"{module.__name__}.{name}"


def test_solver_options_moved_but_import_from_events_still_works() -> None:
    from partfrac.solvers import options

    assert events.SolverOptions is options.SolverOptions is SolverOptions
    assert SolverOptions().tuning == Tuning()


@pytest.mark.parametrize(
    ("given", "match"),
    [
        ({"rebase": 1}, r"^tuning\.rebase: expected true or false, got 1$"),
        ({"grow_max": -2}, r"^tuning\.grow_max: expected an integer >= -1, got -2$"),
        ({"face_prefetch": 1.5}, r"^tuning\.face_prefetch: expected an integer >= 0, got 1\.5$"),
        ({"max_newton": 0}, r"^tuning\.max_newton: expected an integer >= 1, got 0$"),
        ({"refine_skip": -1e-3}, r"^tuning\.refine_skip: expected a number >= 0, got -0\.001$"),
        (
            {"unbounded_qp": float("nan")},
            r"^tuning\.unbounded_qp: expected a number >= 1, got nan$",
        ),
        ({"face_max_cond": True}, r"^tuning\.face_max_cond: expected a number >= 1, got True$"),
    ],
)
def test_bad_fields_are_refused_by_name(given: dict, match: str) -> None:
    with pytest.raises(TuningError, match=match):
        Tuning(**given)


def test_options_refuse_a_tuning_of_another_type() -> None:
    with pytest.raises(
        ValueError, match=r"^tuning: expected a partfrac\.solvers\.options\.Tuning, got dict"
    ):
        SolverOptions(tuning={"rebase": True})  # type: ignore[arg-type]
    with pytest.raises(TuningError, match=r"^tuning\.dense_kinks: expected an integer"):
        partfrac.run(partfrac.direct_tension("1A", seed=0), tuning=Tuning(dense_kinks=-1))


def test_tuning_is_frozen_and_accepts_infinity_where_a_stop_can_be_off() -> None:
    t = Tuning(unbounded_qp=float("inf"))
    with pytest.raises(dataclasses.FrozenInstanceError):
        t.rebase = True  # type: ignore[misc]
    assert t.as_dict()["unbounded_qp"] == float("inf")

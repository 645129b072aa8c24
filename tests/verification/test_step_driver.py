"""The finite-step driver (``driver="steps"``) against the exact event driver.

The step driver ends every step at a minimum of the step's potential (an equilibrium of the
law with backward-Euler history) to the relative tolerance ``tuning.step_tol``; between step
ends it sees chords, so its peak and its energy balance carry a discretisation error that must
fall as the steps shrink. The event driver is the oracle (exact for the piecewise-linear law,
balance ≈ 1e-13).

Tolerances, from the runs measured when this test was written (2D 1A and 2A, seed 0):
- peak load at the default step size: 6.7e-4 (1A) and 1.2e-4 (2A) below the exact one (the
  maximum of a sampled curve is below the true maximum); 1e-3 leaves a factor 1.5 on 1A;
- with steps 16× smaller it fell to 2.5e-5 and 1.5e-6; the test asks that it at least halves
  (where the samples fall decides the rest);
- energy balance at the default size 5.1e-4 / 4.1e-4, then 4.2e-5 / 6.1e-5, then 2.8e-6 /
  1.6e-5: each 4× refinement must at least halve it (a first-order scheme would give 4×);
- final dissipated energy within 1e-2 of the exact one (measured ≤ 3.9e-3; the target of the
  finite-step driver is 3 %).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from helpers import prism_36

import partfrac
from partfrac.io.checkpoint import CheckpointWriter, problem_fingerprint, read_checkpoint
from partfrac.solvers.events import EventDriver, SolverOptions
from partfrac.solvers.steps import StepDriver
from partfrac.solvers.tuning import Tuning
from partfrac.specimens import direct_tension


def _max_balance(result: partfrac.Result) -> float:
    return float(np.abs(result.history.column("energy_balance_error")).max())


@pytest.mark.parametrize("name", ["1A", "2A"])
def test_step_driver_converges_to_the_event_driver(name: str) -> None:
    spec = direct_tension(name, seed=0)
    exact = partfrac.run(spec)
    assert exact.status == "completed"
    u_first = None
    peaks, balances = [], []
    for refine in (1, 4, 16):
        kw: dict[str, object] = {"steps_per_crack": 50.0 * refine}
        if u_first is not None:
            kw["max_step"] = 0.1 * u_first / refine
        res = partfrac.run(spec, driver="steps", **kw)
        assert res.status == "completed", res.message
        hist = res.history
        if u_first is None:
            u_first = float(hist.column("u")[1])  # the first step ends at the first strength
        # every step end is an equilibrium to the requested tolerance
        assert float(hist.column("residual").max()) <= Tuning().step_tol
        peaks.append(abs(res.peak_load - exact.peak_load) / exact.peak_load)
        balances.append(_max_balance(res))
        D = float(hist.column("dissipated_energy")[-1])
        D_exact = float(exact.history.column("dissipated_energy")[-1])
        assert abs(D - D_exact) <= 1e-2 * D_exact
        assert hist.column("P")[-1] <= 0.1 * res.peak_load * (1 + 1e-9)  # the stop rule's
    assert peaks[0] <= 1e-3
    assert peaks[2] <= 0.5 * peaks[0]
    assert balances[1] <= 0.5 * balances[0]
    assert balances[2] <= 0.5 * balances[1]
    # the exact driver's balance is round-off; the step driver's is the step error
    assert _max_balance(exact) <= 1e-11 < balances[2]


def test_step_driver_forces_follow_the_law_at_every_snapshot() -> None:
    spec = direct_tension("1A", seed=0)
    res = partfrac.run(spec, driver="steps")
    law = spec.problem.law
    assert len(res.history.snapshots) > 2
    for snap in res.history.snapshots:
        P = law.force(snap.delta, snap.kappa)
        np.testing.assert_allclose(snap.force, P, rtol=0, atol=1e-12 * law.P_t.max())
        # the history never decreases below the initial one, and elongations reach it
        assert np.all(snap.kappa >= law.d_p)


def test_step_driver_elastic_run_equals_the_event_driver() -> None:
    # below the first strength both drivers take one linear step: the same to round-off
    problem = direct_tension("1A", seed=0).problem
    a = EventDriver(problem, SolverOptions(max_displacement=1e-3)).run()
    b = StepDriver(problem, SolverOptions(max_displacement=1e-3, driver="steps")).run()
    assert b.status == a.status == "completed"
    Pa, Pb = a.history.column("P")[-1], b.history.column("P")[-1]
    assert abs(Pa - Pb) <= 1e-12 * abs(Pa)
    assert float(np.abs(a.u - b.u).max()) <= 1e-12 * float(np.abs(a.u).max())


def test_displacement_control_stops_at_a_snapback_or_completes() -> None:
    res = partfrac.run(direct_tension("1A", seed=0), driver="steps", control="displacement")
    assert res.status in ("completed", "snapback")
    if res.status == "snapback":
        assert "turns back" in res.message


def test_step_driver_refuses_what_it_cannot_do() -> None:
    problem = direct_tension("1A", seed=0, gauge="middle").problem
    with pytest.raises(ValueError, match="driver: 'steps' controls"):
        StepDriver(problem, SolverOptions(driver="steps", control="opening"))
    brittle = direct_tension("1A", seed=0, G_f=1e-6).problem
    assert brittle.law.n_snapback > 0
    with pytest.raises(ValueError, match="driver: 'steps' cannot release"):
        StepDriver(brittle, SolverOptions(driver="steps"))


@pytest.mark.parametrize(
    ("kw", "name"),
    [
        ({"step_energy": -1.0}, "step_energy"),
        ({"steps_per_crack": 0.5}, "steps_per_crack"),
    ],
)
def test_bad_step_options_name_the_argument(kw: dict[str, object], name: str) -> None:
    with pytest.raises(ValueError, match=f"^{name}: expected"):
        SolverOptions(**kw)  # type: ignore[arg-type]


def test_an_unknown_driver_is_refused_naming_the_drivers() -> None:
    """The names are the keys of ``partfrac.results.run.DRIVERS``, checked when a run
    starts (a driver registered there is known without any other change)."""
    with pytest.raises(
        ValueError, match="^driver: expected one of 'events', 'steps', got 'exact'$"
    ):
        partfrac.run(direct_tension("1A", seed=0), driver="exact")
    with pytest.raises(ValueError, match="^driver: expected a driver's name, got ''$"):
        SolverOptions(driver="")


def test_step_driver_resumes_from_a_checkpoint_bit_for_bit(tmp_path: Path) -> None:
    spec = direct_tension("2A", seed=0)
    ref = partfrac.run(spec, driver="steps")
    path = tmp_path / "checkpoint.npz"
    writer = CheckpointWriter(path, {"fingerprint": problem_fingerprint(spec.problem)})

    class Stop(Exception):
        pass

    def hook(state: object) -> None:
        writer(state)  # type: ignore[arg-type]
        if state.history.n_steps - 1 >= 20:  # type: ignore[attr-defined]
            raise Stop

    with pytest.raises(Stop):
        partfrac.run(spec, driver="steps", checkpoint=hook, checkpoint_every=5)
    ck = read_checkpoint(path, spec.problem)
    assert ck.step == 20 and ck.state.dissipation_control in (True, False)
    out = partfrac.run(direct_tension("2A", seed=0), driver="steps", resume=ck.state)
    for col in ("u", "P", "dissipated_energy", "energy_balance_error"):
        assert np.array_equal(out.history.column(col), ref.history.column(col)), col
    assert np.array_equal(out.final_u, ref.final_u)
    assert out.status == ref.status


def _small_prism() -> partfrac.Specimen:
    return partfrac.direct_tension(None, particles=prism_36())


@pytest.mark.parametrize(
    "make",
    [
        pytest.param(lambda: direct_tension("1A", seed=0), id="2D-1A-seed0"),
        pytest.param(lambda: direct_tension("1A", seed=1), id="2D-1A-seed1"),
        pytest.param(lambda: direct_tension("1A", seed=2), id="2D-1A-seed2"),
        pytest.param(_small_prism, id="3D-prism"),
    ],
)
def test_step_driver_meets_the_accuracy_targets(make: object) -> None:
    """The finite-step driver's targets against the exact driver: peak load within 1 %, the
    displacement at the peak within 3 %, the dissipated energy at the stop within 3 %, the
    curve within 2 % of the peak over the pre-peak branch, and an energy balance error of at
    most 1e-3 at every step (measured: at most 0.30 %, 1.3 %, 0.2 %, 0.49 % and 5.1e-4 on
    the 2D cases)."""
    spec = make()  # type: ignore[operator]
    exact = partfrac.run(spec)
    res = partfrac.run(spec, driver="steps")
    assert res.status == exact.status == "completed"
    u, P = res.history.column("u"), res.history.column("P")
    ue, Pe = exact.history.column("u"), exact.history.column("P")
    i, ie = int(np.argmax(P)), int(np.argmax(Pe))
    assert abs(P[i] - Pe[ie]) <= 0.01 * Pe[ie]
    assert abs(u[i] - ue[ie]) <= 0.03 * ue[ie]
    D = float(res.history.column("dissipated_energy")[-1])
    D_exact = float(exact.history.column("dissipated_energy")[-1])
    assert abs(D - D_exact) <= 0.03 * D_exact
    pre = np.interp(ue[: ie + 1], u[: i + 1], P[: i + 1]) - Pe[: ie + 1]
    assert float(np.abs(pre).max()) <= 0.02 * Pe[ie]
    assert _max_balance(res) <= 1e-3

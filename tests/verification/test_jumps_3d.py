"""Where the path ends in 3D: a jump with the control advanced, and the run completes.

A 3D prism of 800 spheres (the paper's 1A gradation as in ``benchmarks/tension_3d.py --yade``,
seed 2) reaches, after its peak, a state where no quasi-static increment of either sign
exists (the complementarity problem of its kink struts has no stable face) and the state is
still stable at fixed control: no lower equilibrium there, so a jump at fixed control finds
nothing. A driver that only jumps at fixed control stops there (status ``no_increment``
after 630 steps; so does 3D 1A seed 0, at 25 % of its peak, and 800-sphere seeds 7 and 15).
The driver advances the control by 1e-6 of it (as a displacement-controlled machine moves on) and
minimises the energy at the new control: the structure snaps to an equilibrium there, the
energy released is recorded in ``jump_energy`` and the run completes.

The balance W = E + D + jump_energy holds to round-off: the machine's work over the small
advance is counted at the load the jump started from, and the release is that work plus
the potential drop between the two equilibria (1e-10 leaves three orders above the
observed 1e-13).
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers import prism_800 as _prism_800

import partfrac
from partfrac.solvers.options import Tuning
from partfrac.specimens import direct_tension


@pytest.fixture(scope="module")
def result() -> partfrac.Result:
    particles = _prism_800()
    return partfrac.run(direct_tension(particles=particles, dim=3))


def test_the_3d_run_completes_through_the_end_of_its_path(result: partfrac.Result) -> None:
    h = result.history
    assert result.status == "completed", result.message
    assert h.column("P")[-1] <= 0.1 * result.peak_load * (1 + 1e-9)
    J = h.column("jump_energy")
    jumps = np.flatnonzero(np.diff(J) > 0) + 1
    assert jumps.size >= 1
    u = h.column("u")
    # at least one jump moved the control forward (the path had ended at fixed control)
    advanced = [i for i in jumps if u[i] > u[i - 1]]
    assert advanced, "expected a jump with the control advanced"
    for i in advanced:
        assert h.column("snapping")[i] == 1.0
        assert u[i] - u[i - 1] <= 1e-3 * u[i - 1]  # a small advance, not a load step
    assert float(np.abs(h.column("energy_balance_error")).max()) <= 1e-10
    assert float(h.column("residual").max()) <= 1e-10


def test_a_chatter_jump_that_finds_nothing_leaves_the_path_unchanged(
    result: partfrac.Result, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Where kinks chatter (pieces that move nothing, ``Tuning.chatter_jump`` in a row) the
    driver looks for a jump before it would stop as ``stalled``. With ``chatter_jump = 1`` it looks
    at the first empty piece of this run; no lower equilibrium exists there, so the run
    must go on exactly as without the look (the case that needed it, 3D 1A seed 0 with the
    carried H, takes minutes: BENCHMARKS.md)."""
    import partfrac.solvers.events as events

    seen: list[int] = []
    orig = events.EventDriver.finish

    def spy(self, st, checkpoint):  # type: ignore[no-untyped-def]
        out = orig(self, st, checkpoint)
        seen.append(int(out.stats["chatter_jump_looks"]))
        return out

    monkeypatch.setattr(events.EventDriver, "finish", spy)
    particles = _prism_800()
    again = partfrac.run(direct_tension(particles=particles, dim=3), tuning=Tuning(chatter_jump=1))
    assert seen and seen[0] >= 1  # the chatter look happened
    assert np.array_equal(again.P, result.P) and np.array_equal(again.u, result.u)


def test_the_jump_eigensolve_starts_from_a_fixed_vector(monkeypatch: pytest.MonkeyPatch) -> None:
    """ARPACK's default start vector comes from a generator that lives in the process, so a
    jump (and the run after it) depended on the eigensolves done before it in the same
    process: 3D 1A seed 0 completed alone and stalled after another run (BENCHMARKS.md). The
    driver passes a fixed ``v0``; every eigensolve of the jump must get the same one."""
    import scipy.sparse.linalg as spla

    starts: list[np.ndarray] = []
    orig = spla.eigsh

    def spy(*args, **kwargs):  # type: ignore[no-untyped-def]
        starts.append(np.array(kwargs.get("v0")))
        return orig(*args, **kwargs)

    monkeypatch.setattr(spla, "eigsh", spy)
    particles = _prism_800()
    partfrac.run(direct_tension(particles=particles, dim=3))
    assert starts, "the run made no jump"
    assert all(s.shape == starts[0].shape and np.array_equal(s, starts[0]) for s in starts)
    assert starts[0].ndim == 1 and np.isfinite(starts[0]).all()


def test_the_jump_by_superlu_lands_on_the_same_equilibria(
    result: partfrac.Result, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The jump's shift-invert eigensolve and its Newton polish factor by CHOLMOD's LDLᵀ
    (SuperLU, scipy's default, fills in badly on 3D networks: 4 s per jump on 3D 1A,
    minutes on 2A). SuperLU, the fallback where CHOLMOD is absent, forced here on the
    800-sphere prism: the same directions to round-off, so the run takes the same jumps and
    releases the same energy (1e-9 relative: the minimisations start from directions equal
    to ~1e-15 and stop on a gradient test of 1e-9 of the loads)."""
    import partfrac.solvers.jumps as jumps
    from partfrac.solvers import linear

    monkeypatch.setattr(jumps, "factorize_indefinite", lambda K: linear.factorize(K, "superlu"))
    again = partfrac.run(direct_tension(particles=_prism_800(), dim=3))
    assert again.status == result.status == "completed"
    assert again.history.n_steps == result.history.n_steps
    J, J0 = again.history.column("jump_energy"), result.history.column("jump_energy")
    assert J0[-1] > 0 and abs(J[-1] - J0[-1]) <= 1e-9 * J0[-1]
    assert float(np.abs(again.P - result.P).max()) <= 1e-9 * result.peak_load


def test_the_jump_without_whitening_still_completes(
    result: partfrac.Result, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The jump's L-BFGS runs in whitened variables (``linear.whitening`` of the tangent
    with the soft struts made elastic) where CHOLMOD is installed, and on the displacements
    themselves where not. Both must complete with the balance to round-off; a jump may land
    on another local minimum, so the two paths are compared by their invariants, and the
    peak (before any jump) must agree to the solver's round-off."""
    import partfrac.solvers.jumps as jumps

    monkeypatch.setattr(jumps, "whitening", lambda K: None)
    plain = partfrac.run(direct_tension(particles=_prism_800(), dim=3))
    assert plain.status == result.status == "completed"
    assert float(np.abs(plain.history.column("energy_balance_error")).max()) <= 1e-10
    assert float(plain.history.column("residual").max()) <= 1e-10
    assert plain.history.column("jump_energy")[-1] > 0
    assert abs(plain.peak_load - result.peak_load) <= 1e-12 * result.peak_load

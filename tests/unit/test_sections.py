"""Section forces (SPEC §6, Figs. 8–10): equilibrium, symmetry, and no shear."""

from __future__ import annotations

import numpy as np
import pytest

import partfrac
from partfrac.analysis.sections import (
    crossing_struts,
    eccentricity_history,
    section_forces,
)
from partfrac.geometry import Box, Gradation, Particles, pack_random

SECTIONS = (12.0, 30.3, 48.0, 60.0, 83.5)  # between the 9.9 mm grip bands of 1A (L = 96 mm)


@pytest.fixture(scope="module")
def run_1a():
    return partfrac.run(partfrac.direct_tension("1A", seed=0))


def test_resultant_equals_load(run_1a) -> None:
    """Equilibrium of the part x ≥ x₀: Σ P |n_x| over the crossing struts is the load P at
    every snapshot. The run's residual tolerance is 1e-10 relative; we allow 1e-9 of P_max."""
    P_max = run_1a.peak_load
    for x0 in SECTIONS:
        h = eccentricity_history(run_1a, x0)
        assert h.step.size == len(run_1a.history.snapshots)
        assert np.max(np.abs(h.R - h.P)) <= 1e-9 * P_max, x0
        for step in (0, run_1a.peak_index, -1):
            s = section_forces(run_1a, x0, step)
            assert abs(s.R - s.P) <= 1e-9 * P_max
            assert s.y.size == s.force_x.size == s.struts.size == s.state.size
            assert np.all((s.y >= 0) & (s.y <= 36.0))


def test_eccentricity_is_the_same_at_every_section(run_1a) -> None:
    """The ends slide freely transversely, so no section carries shear and the bending moment
    Σ F_x (y − d/2) is the same everywhere between the grips (to 1e-9 P_max · d)."""
    moments = np.stack(
        [
            eccentricity_history(run_1a, x0).R * np.nan_to_num(eccentricity_history(run_1a, x0).e)
            for x0 in SECTIONS
        ]
    )
    assert np.max(np.abs(moments - moments[0])) <= 1e-9 * run_1a.peak_load * 36.0
    assert np.isnan(eccentricity_history(run_1a, 48.0).e[0])  # R = 0 at u = 0


def test_section_inside_each_step_matches_manual_sum(run_1a) -> None:
    net = run_1a.problem.network
    s = section_forces(run_1a, 60.0, run_1a.peak_index)
    snap = next(sn for sn in run_1a.history.snapshots if sn.step == run_1a.peak_index)
    x = net.particles.centres[:, 0]
    a, b = net.pairs[:, 0], net.pairs[:, 1]
    crossing = np.flatnonzero((x[a] < 60.0) != (x[b] < 60.0))
    assert s.struts.tolist() == crossing.tolist()
    fx = snap.force[crossing] * np.abs(net.direction[crossing, 0])
    assert np.max(np.abs(s.force_x - fx)) == 0.0


def _mirrored(seed: int) -> Particles:
    """A random half specimen (96 × 18 mm) and its mirror image about y = 18 mm."""
    grad = Gradation(np.array([12.0, 8.0, 5.0, 3.0, 1.0]), np.array([1, 8, 7, 34, 18]))
    half = pack_random(Box(np.array([96.0, 18.0])), grad, seed)
    c = half.centres
    centres = np.concatenate([c, np.column_stack([c[:, 0], 36.0 - c[:, 1]])])
    radii = np.concatenate([half.radii, half.radii])
    return Particles(centres, radii, Box(np.array([96.0, 36.0])))


def test_symmetric_specimen_has_no_eccentricity() -> None:
    """A specimen symmetric about its centre line under uniform extension: while every strut
    is elastic the response is symmetric, so e = 0 up to round-off (1e-10 mm)."""
    spec = partfrac.direct_tension(particles=_mirrored(0), specimen="mirrored")
    r = partfrac.run(spec)
    d_p = spec.problem.law.d_p
    # snapshots up to the first strut reaching its strength (κ = Δ_p to round-off)
    elastic = np.array([np.all(sn.kappa <= d_p * (1 + 1e-9)) for sn in r.history.snapshots])
    for x0 in (20.0, 48.0, 70.0):
        h = eccentricity_history(r, x0)
        sel = elastic & (h.R > 0)
        assert sel.sum() >= 1  # step 1 ends when the first strut reaches its strength
        assert np.max(np.abs(h.e[sel])) <= 1e-10
        assert np.max(np.abs(h.R - h.P)) <= 1e-9 * r.peak_load


def test_errors(run_1a) -> None:
    with pytest.raises(ValueError, match=r"x0: expected a section position in \(0, L = 96\)"):
        section_forces(run_1a, 96.0)
    with pytest.raises(ValueError, match="x0"):
        crossing_struts(run_1a.problem.network, -1.0)
    with pytest.raises(ValueError, match="step: expected a step in"):
        section_forces(run_1a, 48.0, 10_000)

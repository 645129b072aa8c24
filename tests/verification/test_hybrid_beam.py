"""Hybrid beams (SPEC §4): random particles only in the central 96 mm, a
regular elastic truss elsewhere, against an all-random beam (``hybrid=False``) on the same
particles (the hybrid keeps those wholly inside the region): d = 72 mm, property set 1,
seeds 0–7.

Runs stop once the load has fallen to 80 % of the peak (``stop_fraction=0.8``): the test needs
the peak, not the whole softening branch, and both variants stop by the same rule.

Measured (P_hybrid / P_random − 1), seeds 0–7: +2.3, +1.2, +7.0, +0.7, +37.3, −21.4, +4.5,
+40.9 %. FINDING: the peak is insensitive to the hybrid ends for most realisations (six of
eight within 7.5 %, median 3.4 %) but not for all: seeds 4, 5 and 7 differ by +37, −21 and
+41 %. The difference is not explained by where the all-random beam cracks at its peak (seed
7 cracks within 25 mm of mid-span, seed 0 also near a support), so the paper's claim
(negligible effect when cracking stays away from the truss) is reproduced only in the
median. The hybrid is also systematically stiffer (13–15 %): its truss modulus is measured on
the random region in tension (34–43 GPa), above the all-random beam's effective bending
modulus (21–32 GPa), and the support pads, which lie on the truss, hold more nodes.

Tolerances, stated from these numbers: the median |difference| within 10 %; at least 5 of the
8 seeds within 10 % each; the elastic stiffness within 25 % per seed (largest measured 21.5 %).
A removal of under-connected particles by SuperLU pivots (pivot → node) takes a
well-connected particle at the notch tip of seed 3's hybrid and makes it 16 % weaker; the
zero-energy modes are located by their null vectors (``zero_energy_nodes``) instead.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from partfrac.results.run import solve
from partfrac.solvers.events import SolverOptions
from partfrac.specimens.bending import three_point_bend

DEPTH = 72.0
SEEDS = tuple(range(8))
OPTIONS = SolverOptions(stop_fraction=0.8)


@cache
def pair(seed: int):
    """(all-random specimen, hybrid specimen, their results)."""
    full = three_point_bend(DEPTH, props=1, seed=seed, hybrid=False)
    hyb = three_point_bend(DEPTH, props=1, particles=full.particles, hybrid=True)
    return full, hyb, solve(full.problem, OPTIONS), solve(hyb.problem, OPTIONS)


def peak_difference(seed: int) -> float:
    _, _, rf, rh = pair(seed)
    return rh.peak_load / rf.peak_load - 1.0


def elastic_stiffness(result) -> float:
    """P per unit u of the first step (N/mm): it ends at the first event, so it is elastic."""
    h = result.history
    u, P = h.column("u"), h.column("P")
    assert u[0] == 0.0 and P[0] == 0.0
    assert h.column("n_softening")[1] == 0 and h.column("n_open")[1] == 0
    return float(P[1] / u[1])


@pytest.mark.parametrize("seed", SEEDS)
def test_both_variants_pass_their_peak(seed: int) -> None:
    full, hyb, rf, rh = pair(seed)
    assert hyb.parameters["hybrid"] and not full.parameters["hybrid"]
    assert rf.status == "completed" and rh.status == "completed"
    # both runs passed their peak (the load fell to 80 % of it)
    assert rf.P[-1] <= 0.8 * rf.peak_load + 1e-9 and rh.P[-1] <= 0.8 * rh.peak_load + 1e-9


def test_peak_load_is_insensitive_in_most_realisations() -> None:
    diffs = np.abs([peak_difference(s) for s in SEEDS])
    assert np.count_nonzero(diffs <= 0.10) >= 5, diffs


def test_median_peak_difference() -> None:
    diffs = np.array([peak_difference(s) for s in SEEDS])
    assert np.median(np.abs(diffs)) <= 0.10, diffs


@pytest.mark.parametrize("seed", SEEDS)
def test_elastic_stiffness_of_the_hybrid(seed: int) -> None:
    _, _, rf, rh = pair(seed)
    ratio = elastic_stiffness(rh) / elastic_stiffness(rf)
    assert abs(ratio - 1.0) <= 0.25, ratio


@pytest.mark.parametrize("seed", SEEDS)
def test_truss_stays_linear_elastic(seed: int) -> None:
    """No strut with a truss node (truss or interface) ever leaves the elastic branch:
    κ stays at its initial value Δ_p (κ only grows, so the last step tells)."""
    _, hyb, _, rh = pair(seed)
    prob = hyb.problem
    truss = np.zeros(prob.network.n_nodes, dtype=bool)
    truss[prob.node_sets["truss"]] = True
    touches = truss[prob.network.pairs].any(axis=1)
    assert touches.sum() > 1000  # the truss and its interface are there (measured ≈ 3000)
    assert np.all(rh.final_kappa[touches] <= prob.law.d_p[touches])
    # while the random region did crack (the run went past its peak)
    assert np.any(rh.final_kappa[~touches] > prob.law.d_p[~touches])


@pytest.mark.parametrize("seed", SEEDS)
def test_truss_lies_outside_the_random_region(seed: int) -> None:
    _, hyb, _, _ = pair(seed)
    prob = hyb.problem
    x1, x2 = prob.description["region"]
    assert x2 - x1 == pytest.approx(96.0, rel=1e-12)  # 8 d_a
    x = prob.network.particles.centres[:, 0]
    truss = np.zeros(prob.network.n_nodes, dtype=bool)
    truss[prob.node_sets["truss"]] = True
    assert truss.sum() == prob.description["n_truss_nodes"] > 0
    assert np.all((x[truss] < x1) | (x[truss] > x2))
    assert np.all((x[~truss] >= x1) & (x[~truss] <= x2))
    # both ends are truss, symmetric about mid-span
    L = float(prob.description["length"])
    assert np.sum(x[truss] < x1) == np.sum(x[truss] > x2)
    # truss struts have the stiffness of a triangular truss of the stated modulus:
    # E = 2 S / (√3 b)  ⇔  S = √3 E b / 2
    both = truss[prob.network.pairs].all(axis=1)
    E = float(prob.description["truss_modulus"])
    b = prob.network.thickness
    np.testing.assert_allclose(prob.law.S[both], 0.5 * np.sqrt(3.0) * E * b, rtol=1e-12)
    assert 0 < x1 < 0.5 * L < x2 < L


@pytest.mark.parametrize("seed", SEEDS)
def test_energy_balance_of_hybrid_and_random_beams(seed: int) -> None:
    """Measured max |error| ≤ 1.1e-13 over the 8 runs; bound 1e-9 relative."""
    _, _, rf, rh = pair(seed)
    for r in (rf, rh):
        assert np.abs(r.history.column("energy_balance_error")).max() <= 1e-9

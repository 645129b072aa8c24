"""Three of the event driver's per-event selections, each against the obvious form of the
same selection:

* ``increment_base.branches``: the side, branch and tangent of every strut for an increment.
  The oracle is the formula over every strut (``np.where`` on full masks); the fast one
  writes the kinks' sides and gathers the left branch on the flagged struts only. The
  values must be equal bit for bit (pure selections).
* ``increment_base.refined_enough``: the skip test of an increment's refinement compares
  the residual with the largest single force term, ``max_e |B_e|_∞ |f_e|`` and ``|μ f|``,
  instead of the sums ``|Bᵀ| |f| + |μ f|`` at the worst DOF. That term is one of the
  summands of the worst DOF's sum, so it is a lower bound of it, and the single-term test
  skips only where the sums' test does. Checked on a real network's ``Bf`` (2D 1A) with random
  forces and residuals spread around the threshold, so that both outcomes of both tests occur.
* ``strut_passes.event_times``: each strut's parameter to its next event, with the bound
  chosen before one division instead of two divisions and a nested selection; equal bit for
  bit, also at rest, at ``ztol = 0``, towards infinite bounds and for NaN rates.
"""

from __future__ import annotations

import numpy as np
import pytest

import partfrac
from partfrac.solvers.events import EventDriver
from partfrac.solvers.increment_base import branches, refined_enough
from partfrac.solvers.strut_passes import event_times


def _branches_reference(r, kinks, act, sides):  # type: ignore[no-untyped-def]
    flag, br_p, br_m, k_p, k_m, soft_side = sides
    side = np.where(r >= 0, 1, -1).astype(np.int8)
    active = np.zeros(r.size, dtype=bool)
    active[kinks] = act
    on_kink = np.zeros(r.size, dtype=bool)
    on_kink[kinks] = True
    side = np.where(active, soft_side, np.where(on_kink, -soft_side, side)).astype(np.int8)
    left = flag & (side < 0)
    return side, np.where(left, br_m, br_p).astype(np.int8), np.where(left, k_m, k_p)


@pytest.fixture(scope="module")
def driver() -> EventDriver:
    return EventDriver(partfrac.direct_tension("1A", seed=0).problem)


def test_branches_equal_the_formula_over_every_strut(driver: EventDriver) -> None:
    rng = np.random.default_rng(11)
    m = driver.law.n_struts
    for trial in range(20):
        flag = rng.random(m) < (0.0 if trial == 0 else 0.05)
        br_p = rng.integers(0, 5, m).astype(np.int8)
        k_p = rng.uniform(-1.0, 1.0, m)
        br_m, k_m = br_p.copy(), k_p.copy()
        br_m[flag] = rng.integers(0, 5, int(flag.sum())).astype(np.int8)
        k_m[flag] = rng.uniform(-1.0, 1.0, int(flag.sum()))
        soft_side = rng.choice(np.array([-1, 1], dtype=np.int8), m)
        kinks = np.flatnonzero(flag & (rng.random(m) < 0.8))
        act = rng.random(kinks.size) < 0.5
        r = rng.normal(size=m)
        r[rng.random(m) < 0.1] = 0.0  # at rest: the right side, as r ≥ 0
        sides = (flag, br_p, br_m, k_p, k_m, soft_side)
        got = branches(r, kinks, act, sides)
        want = _branches_reference(r, kinks, act, sides)
        for g, w in zip(got, want, strict=True):
            assert g.dtype == w.dtype and np.array_equal(g, w)


def test_refinement_skip_never_looser_than_against_the_sums(driver: EventDriver) -> None:
    rng = np.random.default_rng(5)
    Bf, BfT = driver.system.Bf, driver.system.BfT
    absBfT = abs(BfT)
    m, n = Bf.shape
    bc = driver.system.bc
    absmax, skip = driver.system.row_absmax, driver.tuning.refine_skip
    outcomes = set()
    for trial in range(400):
        k_t = driver.law.S * rng.uniform(-0.2, 1.0, m)
        Bv = rng.normal(size=m) * rng.uniform(0.0, 1.0, m) ** 4
        mu = float(rng.choice([1.0, -1.0, 0.5]))
        f_drive = rng.normal(size=n) * (0.0 if trial % 2 else float(rng.uniform(0.0, 50.0)))
        terms = absBfT @ np.abs(k_t * (Bv + mu * bc)) + abs(mu) * np.abs(f_drive)
        force = np.abs(k_t * (Bv + mu * bc))
        # the bound: the largest single term is below the worst DOF's sum
        lower = max(float(np.max(absmax * force)), abs(mu) * float(np.abs(f_drive).max()))
        assert lower <= float(terms.max())
        # residuals spread over four decades around the sums' threshold
        res = rng.normal(size=n)
        res *= driver.tuning.refine_skip * float(terms.max()) * 10.0 ** rng.uniform(-2.0, 2.0)
        new = refined_enough(True, res, mu, k_t, Bv, bc, f_drive, absmax, skip)
        old = bool(np.abs(res).max() <= driver.tuning.refine_skip * float(terms.max()))
        assert not (new and not old)
        outcomes.add((new, old))
        assert refined_enough(False, res, mu, k_t, Bv, bc, f_drive, absmax, skip) is False
    assert outcomes == {(True, True), (False, True), (False, False)}


def _event_times_reference(r, ztol, lo, hi, d_ref):  # type: ignore[no-untyped-def]
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = np.where(r > ztol, (hi - d_ref) / r, np.where(r < -ztol, (lo - d_ref) / r, np.inf))
    return np.maximum(tau, 0.0)


def test_event_times_equal_the_nested_selection() -> None:
    rng = np.random.default_rng(2)
    m = 5000
    for ztol_scale in (0.0, 1e-10, 1e-3):
        d_ref = rng.normal(size=m)
        lo = np.where(rng.random(m) < 0.3, -np.inf, d_ref - rng.uniform(0.0, 2.0, m))
        hi = np.where(rng.random(m) < 0.1, np.inf, d_ref + rng.uniform(0.0, 2.0, m))
        hi[rng.random(m) < 0.05] = d_ref[0]  # behind some struts: clipped to 0
        r = rng.normal(size=m) * 10.0 ** rng.uniform(-14, 0, m)
        r[rng.random(m) < 0.05] = 0.0
        r[:3] = (np.nan, -0.0, np.inf)
        ztol = ztol_scale * float(np.nanmax(np.abs(r[np.isfinite(r)])))
        got = event_times(r, ztol, lo, hi, d_ref)
        want = _event_times_reference(r, ztol, lo, hi, d_ref)
        assert np.array_equal(got, want, equal_nan=True)
        assert np.isinf(got[r == 0.0]).all() and got[0] == np.inf  # at rest, NaN rate
        assert (got[~np.isnan(got)] >= 0).all()  # NaN only from an infinite rate and bound

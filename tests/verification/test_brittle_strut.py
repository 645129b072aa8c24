"""A strut whose own law snaps back (Δ_f ≤ Δ_p: a tiny G_f) is made brittle (SPEC §3): the
driver releases its force at fixed control and counts the work done on it as dissipation.

Analytic check (a bar in series). The brittle strut is the weakest: at u_p = P_w Σ 1/S it
breaks; with u held, its force is released to zero while the other struts unload. Everything
stored at the peak, ½ P_w u_p, ends up dissipated in it: ½ P_w Δ_p by its own law plus the
released work ½ P_w² Σ_others 1/S. Closed forms and exact trapezoids: 1e-12 relative.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

import partfrac
from partfrac.material.law import Matrix
from partfrac.solvers.events import EventDriver, SolverOptions

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from helpers import (  # noqa: E402
    chain_law,
    chain_network,
    chain_problem,
    make_brittle,
    weaken,
)

WEAK = 2


# The driver crashes on the first release of a brittle strut in any problem with more than
# one strut (reproducer in the reason). Bound to that exception: any other failure reports.
def brittle_bar(n_nodes: int = 6):
    net = chain_network(n_nodes)
    law = make_brittle(weaken(chain_law(net), WEAK, 0.9), WEAK)
    assert law.snapback[WEAK] and law.n_snapback == 1
    return chain_problem(net, law)


def test_brittle_law_of_the_bar() -> None:
    law = brittle_bar().law
    assert law.d_f[WEAK] == law.d_p[WEAK] and law.k_s[WEAK] == 0.0
    # a tiny G_f gives exactly this from the law's own constructor
    net = chain_network(6)
    tiny = chain_law(net, Matrix(G_f=1e-7))
    assert tiny.snapback.all()
    np.testing.assert_array_equal(tiny.d_f, tiny.d_p)
    np.testing.assert_array_equal(tiny.k_s, 0.0)


def test_brittle_strut_in_a_bar() -> None:
    prob = brittle_bar()
    law = prob.law
    P_w = float(law.P_t[WEAK])
    others = np.arange(law.n_struts) != WEAK
    u_p = P_w * float(np.sum(1.0 / law.S))
    # stop by displacement: the release happens at fixed u = u_p; a max_displacement keeps
    # the run short
    out = EventDriver(prob, SolverOptions(max_displacement=1.2 * u_p)).run()
    h = out.history
    assert out.status == "completed", out.message
    assert out.n_releases == 1
    assert h.column("P").max() == pytest.approx(P_w, rel=1e-12)
    assert np.abs(h.column("P")[np.argmax(h.column("P")) + 1 :]).max() <= 1e-9 * P_w
    # the released strut is broken for good; the others are virgin
    assert np.isinf(out.kappa[WEAK])
    np.testing.assert_array_equal(out.kappa[others], law.d_p[others])
    # its dissipation: ½ P_t Δ_p by its law, plus the work of the release
    D_law = float(law.dissipated_energy(out.kappa)[WEAK])
    assert D_law == pytest.approx(0.5 * P_w * law.d_p[WEAK], rel=1e-12)
    extra = float(out.extra_dissipation[WEAK])
    assert extra == pytest.approx(0.5 * P_w**2 * np.sum(1.0 / law.S[others]), rel=1e-12)
    assert D_law + extra >= 0.5 * P_w * law.d_p[WEAK]
    assert D_law + extra == pytest.approx(0.5 * P_w * u_p, rel=1e-12)
    assert np.all(out.extra_dissipation[others] == 0.0)
    assert h.column("dissipated_energy")[-1] == pytest.approx(0.5 * P_w * u_p, rel=1e-12)
    assert np.abs(h.column("energy_balance_error")).max() <= 1e-12


def test_brittle_strut_in_a_random_specimen() -> None:
    # 1A seed 0 with the paper's properties, and the first strut to crack there made brittle
    spec = partfrac.direct_tension("1A", seed=0)
    prob = spec.problem
    first = EventDriver(prob).run()
    e = int(first.history.state_changes[0, 1])
    law = make_brittle(prob.law, e)
    assert law.n_snapback == 1
    out = EventDriver(dataclasses.replace(prob, law=law)).run()
    h = out.history
    assert out.status == "completed", out.message
    assert out.n_releases >= 1
    assert np.isinf(out.kappa[e])
    D_e = float(law.dissipated_energy(out.kappa)[e] + out.extra_dissipation[e])
    assert D_e >= 0.5 * law.P_t[e] * law.d_p[e]
    # the release drives the others: its dissipation exceeds the elastic energy at its peak
    assert out.extra_dissipation[e] > 0
    # the global balance, to round-off of exact trapezoids (the plain run gets ~1e-14)
    assert np.abs(h.column("energy_balance_error")).max() <= 1e-10
    # losing one strut at its peak cannot make the specimen stronger
    assert h.column("P").max() <= first.history.column("P").max() * (1 + 1e-12)

"""A run whose every strut is brittle (a law that snaps back: Δ_f ≤ Δ_p, from a tiny G_f or
a very compliant aggregate) is completed only by a real crack: brittle struts released,
energy dissipated, the load fallen to the stop fraction after its peak.

A brittle strut's law has Δ_f = Δ_p, which is also its history κ while it is virgin; it is
broken once its force has been released (κ = ∞). The stop rule "every strut is broken" must
not take the virgin ones for broken.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import chain_law, chain_network, chain_problem, make_brittle, weaken

from partfrac.solvers.events import EventDriver

WEAK = 2


def test_a_bar_of_brittle_struts_breaks_before_it_completes() -> None:
    # 5 struts in series, all brittle, strut WEAK 10 % weaker: at u_p = P_w Σ 1/S
    # it reaches its strength and its force is released at fixed u; the others unload to 0
    net = chain_network(6)
    law = weaken(chain_law(net), WEAK, 0.9)
    for e in range(law.n_struts):
        law = make_brittle(law, e)  # as StrutLaw.from_segments makes a strut of tiny G_f
    out = EventDriver(chain_problem(net, law)).run()
    h = out.history
    P_w = float(law.P_t[WEAK])
    u_p = P_w * float(np.sum(1.0 / law.S))
    assert out.status == "completed"
    assert out.message == "load fell to 0.1 of the peak"
    assert out.n_releases == 1 and np.isinf(out.kappa[WEAK])
    # closed forms and exact trapezoids: 1e-12 relative (round-off of a few sums)
    assert h.column("P").max() == pytest.approx(P_w, rel=1e-12)
    assert h.column("P")[-1] <= 0.1 * P_w
    # everything stored at the peak is dissipated in the released strut
    assert h.column("dissipated_energy")[-1] == pytest.approx(0.5 * P_w * u_p, rel=1e-12)


@pytest.mark.parametrize("flags", [["--g-f", "0.000001"], ["--e-a", "100"]])
def test_every_strut_brittle_completes_only_on_a_crack(tmp_path: Path, flags: list[str]) -> None:
    # --g-f 1e-6: Δ_f = 2 G_f / f_t ≈ 7e-7 mm, far below every strut's Δ_p (≈ 1e-4 mm);
    # --e-a 100: aggregate 300 times more compliant than the matrix, Δ_p ≈ 1 mm > Δ_f = 0.016 mm
    out = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "partfrac", "tension", "--specimen", "1A", *flags]
        + ["--out", str(out), "--quiet", "--no-vtk"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["n_snapback_struts"] == s["n_struts"]  # the case: every strut brittle
    assert s["status"] == "completed"
    assert s["message"] == "load fell to 0.1 of the peak"
    assert s["n_released_struts"] > 0 and s["n_open_struts"] > 0
    assert s["dissipated_energy"] > 0.0
    assert s["final_load"] <= 0.1 * s["peak_load"] * (1 + 1e-9)  # the stop rule's own slack
    assert s["final_u"] >= s["u_at_peak"]
    # the energy balance of exact pieces: round-off, far below the 1e-9 of the 3D checks
    assert s["max_energy_balance_error"] <= 1e-9

"""E and ν by regression of nodal displacements (SPEC §4, Fig. 11)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import partfrac
from partfrac.analysis.elastic import elastic_constants, elastic_summary, fit_line
from partfrac.geometry import Box, Particles


@pytest.fixture(scope="module")
def run_2a():
    # an elastic run of 2A: 9 particles of the largest class, 7 of them in the interior
    return partfrac.run(partfrac.direct_tension("2A", seed=0), max_displacement=0.002)


def _with_affine(result, eps: float, nu: float, shift=(0.003, -0.002)):
    c = result.problem.network.particles.centres
    u = np.column_stack([eps * c[:, 0] + shift[0], -nu * eps * c[:, 1] + shift[1]])
    return dataclasses.replace(result, final_u=u)


@pytest.mark.parametrize("largest_only", [True, False])
def test_affine_field_exact(run_2a, largest_only: bool) -> None:
    eps, nu = 2.5e-5, 0.3
    r = _with_affine(run_2a, eps, nu)
    ec = elastic_constants(r, largest_only=largest_only)
    sigma = run_2a.P[-1] / (1.0 * 72.0)  # P / (b d), b = 1 mm, d = 72 mm
    # an exact affine field: the regressions are exact up to round-off of ~1e-3 mm values
    assert abs(ec.sigma_x - sigma) <= 1e-14 * sigma
    assert abs(ec.eps_x - eps) <= 1e-9 * eps
    assert abs(ec.eps_y + nu * eps) <= 1e-9 * nu * eps
    assert abs(ec.E - sigma / eps) <= 1e-9 * ec.E
    assert abs(ec.nu - nu) <= 1e-9
    assert abs(ec.r2_x - 1.0) <= 1e-12 and abs(ec.r2_y - 1.0) <= 1e-12
    assert ec.E_stderr <= 1e-6 * ec.E and ec.nu_stderr <= 1e-6
    assert ec.x.size == ec.n_nodes == ec.ux.size == ec.y.size == ec.uy.size
    assert ec.n_nonelastic == 0


def test_node_selection(run_2a) -> None:
    net = run_2a.problem.network
    c, rad = net.particles.centres, net.particles.radii
    inside = (c[:, 0] >= 19.2) & (c[:, 0] <= 172.8) & (c[:, 1] >= 7.2) & (c[:, 1] <= 64.8)
    big = elastic_constants(run_2a, largest_only=True)
    every = elastic_constants(run_2a, largest_only=False)
    assert every.n_nodes == int(inside.sum())
    assert big.n_nodes == int((inside & (rad == 6.0)).sum())
    assert np.all(np.isin(big.x, c[inside & (rad == 6.0), 0]))


def test_summary_keys(run_2a) -> None:
    s = elastic_summary(run_2a)
    for k in ("E", "nu", "E_all", "nu_all", "eps_x", "eps_y", "sigma_x", "r2_x", "r2_y"):
        assert np.isfinite(s[k])
    assert s["n_nodes"] < s["n_nodes_all"]
    assert s["E"] > 0 and s["E_all"] > 0


def test_regular_lattice_poisson_one_third() -> None:
    """Verification: a regular triangular lattice of equal particles (rows along x; β = 1.65
    joins nearest neighbours only) has ν = 1/3 and E = 2 S / (√3 b) per row area. The grips
    and free edges perturb the field slightly: ν within 0.005, E (per the depth the rows
    occupy) within 1 %."""
    r0, s = 1.0, 2.2
    L, d = 150.0, 60.0
    h = s * np.sqrt(3.0) / 2.0
    ny = int((d - 2 * r0) / h) + 1
    pts = []
    for j in range(ny):
        xs = np.arange(r0 + (s / 2 if j % 2 else 0.0), L - r0 + 1e-9, s)
        pts.append(np.column_stack([xs, np.full(xs.size, r0 + j * h)]))
    c = np.concatenate(pts)
    p = Particles(c, np.full(c.shape[0], r0), Box(np.array([L, d])))
    r = partfrac.run(
        partfrac.direct_tension(particles=p, specimen="lattice"), max_displacement=0.003
    )
    ec = elastic_constants(r, largest_only=False)
    assert abs(ec.nu - 1.0 / 3.0) <= 0.005
    S = float(r.problem.law.S[0])
    E_lattice = 2.0 * S / np.sqrt(3.0)  # MPa·mm per mm of depth, b = 1 mm
    E_rows = ec.E * d / (ny * h)  # σ_x referred to the depth the rows occupy
    assert abs(E_rows - E_lattice) <= 0.01 * E_lattice


def test_fit_line_and_errors(run_2a) -> None:
    f = fit_line(np.array([0.0, 1.0, 2.0]), np.array([1.0, 3.0, 5.0]))
    assert (f.slope, f.intercept, f.r2, f.slope_stderr) == (2.0, 1.0, 1.0, 0.0)
    with pytest.raises(ValueError, match="distinct abscissae"):
        fit_line(np.array([1.0, 1.0]), np.array([0.0, 1.0]))
    with pytest.raises(ValueError, match="interior: expected a fraction"):
        elastic_constants(run_2a, interior=1.5)
    with pytest.raises(ValueError, match="interior: only"):
        elastic_constants(run_2a, interior=0.05)
    backwards = _with_affine(run_2a, -1e-5, 0.3)
    with pytest.raises(ValueError, match="positive longitudinal strain"):
        elastic_constants(backwards)

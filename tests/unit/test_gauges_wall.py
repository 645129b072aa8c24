"""Gauges (Fig. 7) and the wall effect (boundary layer)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import partfrac
from partfrac.analysis.gauges import gauge_strain
from partfrac.analysis.wall import circle_strip_area, wall_effect
from partfrac.results.history import History


@pytest.fixture(scope="module")
def run_1a():
    return partfrac.run(partfrac.direct_tension("1A", seed=0))


def _affine_history(result, G: np.ndarray):
    """The run with every snapshot's displacements replaced by (step + 1) · G X."""
    X = result.problem.network.particles.centres
    h = result.history
    snaps = [dataclasses.replace(s, u=(s.step + 1.0) * X @ G.T) for s in h.snapshots]
    new = History(n_struts=h.n_struts, rows=h.rows, _changes=h._changes, snapshots=snaps)
    return dataclasses.replace(result, history=new)


def test_affine_field_gives_exact_strain(run_1a) -> None:
    G = np.array([[3e-5, 1e-5], [-2e-5, -1e-5]])  # a general displacement gradient
    r = _affine_history(run_1a, G)
    a = np.array([[20.0, 10.0], [30.0, 30.0], [50.0, 5.0]])
    b = np.array([[70.0, 12.0], [35.0, 4.0], [52.0, 31.0]])
    g = gauge_strain(r, a, b)
    assert g.strain.shape == (len(r.history.snapshots), 3)
    t = (g.x_b - g.x_a) / g.length[:, None]
    exact = np.einsum("gi,ij,gj->g", t, G, t)  # tᵀ G t along each node-to-node line
    factor = (g.step + 1.0)[:, None]
    # the strain is a difference of O(1e-3 mm) values over O(10 mm): round-off ~1e-15 relative
    assert np.max(np.abs(g.strain - factor * exact[None, :])) <= 1e-12 * np.abs(G).max()
    assert np.array_equal(g.P, run_1a.P[g.step])
    # ends are the nearest nodes
    c = r.problem.network.particles.centres
    d_near = np.min(np.linalg.norm(c[None, :, :] - a[:, None, :], axis=2), axis=1)
    assert np.max(np.abs(np.linalg.norm(g.x_a - a, axis=1) - d_near)) <= 1e-12


def test_single_gauge_shape(run_1a) -> None:
    g = gauge_strain(run_1a, [20.0, 18.0], [70.0, 18.0])
    assert g.n_gauges == 1 and g.strain.shape == (len(run_1a.history.snapshots), 1)
    assert g.strain[0, 0] == 0.0  # nothing moves at u = 0


def test_gauge_errors(run_1a) -> None:
    with pytest.raises(ValueError, match="same node"):
        gauge_strain(run_1a, [20.0, 18.0], [20.01, 18.0])
    with pytest.raises(ValueError, match="b: expected 2 end points"):
        gauge_strain(run_1a, [[20.0, 18.0], [30.0, 5.0]], [[70.0, 18.0]])
    with pytest.raises(ValueError, match=r"a: expected a point \(2,\)"):
        gauge_strain(run_1a, [20.0, 18.0, 1.0], [70.0, 18.0, 1.0])


def test_circle_strip_area() -> None:
    r = np.array([[2.0], [1.0]])
    yc = np.array([[5.0], [0.0]])
    edges = np.linspace(-10.0, 10.0, 9)
    strips = circle_strip_area(yc, r, edges[None, :-1], edges[None, 1:])
    # a partition of the line: the strips add up to the whole circle, π r²
    assert np.max(np.abs(strips.sum(axis=1) - np.pi * r[:, 0] ** 2)) <= 1e-13
    # unit circle between y = 0 and y = 1/2: s √(1 − s²) + arcsin s with s = 1/2
    part = circle_strip_area(np.array(0.0), np.array(1.0), np.array(0.0), np.array(0.5))
    assert abs(part - (0.25 * np.sqrt(3.0) + np.pi / 6.0)) <= 1e-15


def test_wall_effect(run_1a) -> None:
    w = wall_effect(run_1a, n_bins=6)
    assert w.edges.shape == (7,) and w.edges[-1] == 18.0
    for arr in (w.area_fraction, w.mean_force, w.n_struts, w.force_per_depth, w.n_centres):
        assert arr.shape == (6,)
    assert np.all((w.area_fraction >= 0) & (w.area_fraction <= 1))
    assert w.step == run_1a.peak_index
    # the area of the active particles, recovered from the bins
    net = run_1a.problem.network
    total = float((w.area_fraction * 2.0 * np.diff(w.edges) * 96.0).sum())
    assert abs(total - float(np.pi * (net.particles.radii**2).sum())) <= 1e-9 * total
    assert w.n_centres.sum() == net.n_nodes
    # the statement follows the numbers
    less = w.boundary_mean_force < w.interior_mean_force
    less = less and w.boundary_force_per_depth < w.interior_force_per_depth
    fewer = w.boundary_area_fraction < w.interior_area_fraction
    assert isinstance(w.statement, str) and "boundary layer" in w.statement
    assert ("carries less force" in w.statement) == less
    assert ("holds fewer particles" in w.statement) == fewer
    # random sequential addition keeps centres at least r from the walls: fewer particles
    assert fewer


def test_wall_effect_options_and_errors(run_1a) -> None:
    w = wall_effect(run_1a, n_bins=3, step=-1, x_range=(20.0, 76.0), n_sections=3)
    assert w.step == run_1a.history.n_steps - 1 and w.x_range == (20.0, 76.0)
    with pytest.raises(ValueError, match="n_bins"):
        wall_effect(run_1a, n_bins=1)
    with pytest.raises(ValueError, match="x_range"):
        wall_effect(run_1a, x_range=(50.0, 40.0))

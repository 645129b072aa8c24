"""Invariants of the strut network (SPEC §2) on seeded paper packings: which pairs are joined,
the strut geometry, the compatibility matrix B under rigid motions, the stiffness
K = Bᵀ diag(S) B, and the removal of under-connected particles by ``direct_tension``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.spatial.distance import pdist, squareform

import partfrac
from partfrac.geometry import pack_random, paper_box, paper_gradation
from partfrac.geometry.particles import Particles
from partfrac.material.law import Matrix, StrutLaw
from partfrac.network.struts import build_network
from partfrac.solvers.linear import factorize

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from helpers import triangular_lattice  # noqa: E402

BETA, GAMMA = 1.65, 0.9


@pytest.fixture(scope="module")
def packing_1a() -> Particles:
    return pack_random(paper_box("1A"), paper_gradation("1A"), np.random.default_rng(0))


def all_pairs_oracle(p: Particles, beta: float) -> set[tuple[int, int]]:
    """The slow, obvious rule: every pair i < j with L < β (r_i + r_j)."""
    D = squareform(pdist(p.centres))
    R = p.radii[:, None] + p.radii[None, :]
    i, j = np.nonzero(np.triu(D < beta * R, k=1))
    return set(zip(i.tolist(), j.tolist(), strict=True))


# ---------------------------------------------------------------- which struts, and their geometry
@pytest.mark.parametrize("beta", [1.2, 1.65, 2.0])
def test_strut_criterion_matches_all_pairs(packing_1a: Particles, beta: float) -> None:
    net = build_network(packing_1a, beta=beta)
    # pdist and the kernel compute distances in different orders: no pair may lie within
    # round-off (1e-12 relative) of the threshold, or "exactly" would not be decidable
    D = squareform(pdist(packing_1a.centres))
    R = packing_1a.radii[:, None] + packing_1a.radii[None, :]
    margin = np.abs(D - beta * R) / (beta * R)
    np.fill_diagonal(margin, 1.0)
    assert margin.min() > 1e-12
    got = set(map(tuple, net.pairs.tolist()))
    assert len(got) == net.n_struts  # no duplicates
    assert all(i < j for i, j in got)
    assert got == all_pairs_oracle(packing_1a, beta)


def test_strut_geometry(packing_1a: Particles) -> None:
    b = 2.5  # thickness, mm
    net = build_network(packing_1a, thickness=b)
    x, r = packing_1a.centres, packing_1a.radii
    i, j = net.pairs.T
    L = np.hypot(*(x[j] - x[i]).T)
    # lengths and directions to round-off (~1e-16 relative; 1e-14 is safe and still tight)
    np.testing.assert_allclose(net.length, L, rtol=1e-14)
    np.testing.assert_allclose(net.direction * L[:, None], x[j] - x[i], rtol=0, atol=1e-12)
    np.testing.assert_allclose(net.L_i, GAMMA * r[i], rtol=1e-15)
    np.testing.assert_allclose(net.L_j, GAMMA * r[j], rtol=1e-15)
    np.testing.assert_allclose(net.L_m, L - GAMMA * (r[i] + r[j]), rtol=1e-12)
    # particles never overlap, so L_m ≥ (1 − γ)(r_i + r_j) > 0 (up to round-off of L)
    assert np.all(net.L_m > 0)
    assert np.all(net.L_m >= (1 - GAMMA) * (r[i] + r[j]) - 1e-12)
    # Eq. 4a, 2D: A = 2 min(r_i, r_j) b
    np.testing.assert_allclose(net.area, 2.0 * np.minimum(r[i], r[j]) * b, rtol=1e-15)
    assert np.all(net.degree == np.bincount(net.pairs.ravel(), minlength=net.n_nodes))


# ---------------------------------------------------------------- B: compatibility
def test_B_is_the_elongation(packing_1a: Particles) -> None:
    net = build_network(packing_1a)
    u = np.random.default_rng(1).normal(size=(net.n_nodes, 2))
    i, j = net.pairs.T
    direct = np.einsum("ij,ij->i", u[j] - u[i], net.direction)  # (u_j − u_i)·n
    # sums of a few products of O(1) numbers: 1e-14 absolute is round-off
    np.testing.assert_allclose(net.B @ u.ravel(), direct, rtol=0, atol=1e-14)


def test_rigid_motions_give_no_elongation_and_no_force(packing_1a: Particles) -> None:
    net = build_network(packing_1a)
    law = StrutLaw.from_segments(net.L_i, net.L_j, net.L_m, net.area, Matrix())
    x = net.particles.centres
    kappa0 = law.initial_kappa()
    # zero displacement: exactly zero elongations and forces
    assert np.all(net.B @ np.zeros(net.n_dof) == 0.0)
    assert np.all(law.force(np.zeros(net.n_struts), kappa0) == 0.0)
    omega = 1e-3  # rad: an infinitesimal rotation about the box centre, u = ω ẑ × (x − c)
    c = x.mean(axis=0)
    modes = {
        "translation x": np.tile([0.37, 0.0], (net.n_nodes, 1)),
        "translation y": np.tile([0.0, -1.3], (net.n_nodes, 1)),
        "translation xy": np.tile([2.1, 0.4], (net.n_nodes, 1)),
        "rotation": omega * np.column_stack([-(x[:, 1] - c[1]), x[:, 0] - c[0]]),
    }
    for name, u in modes.items():
        delta = net.B @ u.ravel()
        # n·(u_j − u_i) cancels to round-off relative to |u| (a few ulp of the largest u)
        scale = float(np.abs(u).max())
        assert np.abs(delta).max() <= 1e-14 * scale, name
        P = law.force(delta, law.update_kappa(delta, kappa0))
        # the forces are S × round-off: negligible against the strength P_t
        assert np.abs(P).max() <= 1e-14 * scale * law.S.max(), name
        assert np.abs(P).max() <= 1e-9 * law.P_t.min(), name


# ---------------------------------------------------------------- K = Bᵀ diag(S) B
def stiffness(net, law) -> np.ndarray:
    return (net.B.T @ sp.diags(law.S) @ net.B).toarray()


def test_stiffness_symmetric_psd(packing_1a: Particles) -> None:
    net = build_network(packing_1a)
    law = StrutLaw.from_segments(net.L_i, net.L_j, net.L_m, net.area, Matrix())
    K = stiffness(net, law)
    # symmetric up to the summation order of the sparse products: round-off of max |K|
    assert np.abs(K - K.T).max() <= 1e-14 * np.abs(K).max()
    ev = np.linalg.eigvalsh(K)
    assert ev.min() >= -1e-13 * ev.max()  # PSD to round-off
    # the energy of any displacement is the sum of strut energies ½ S Δ² ≥ 0
    u = np.random.default_rng(2).normal(size=net.n_dof)
    delta = net.B @ u
    assert u @ K @ u == pytest.approx(np.sum(law.S * delta**2), rel=1e-12)


@pytest.mark.parametrize("jitter", [0.0, 0.15])
def test_unsupported_rigid_network_has_exactly_three_zero_modes(jitter: float) -> None:
    # A (jittered) triangular patch: nearest neighbours only, generically rigid, so in 2D its
    # only zero-energy modes are the two translations and the rotation.
    regular = triangular_lattice(5, 6, spacing=2.5, radius=1.0)
    rng = np.random.default_rng(3)
    shift = jitter * rng.uniform(-1, 1, regular.centres.shape)  # |shift| ≤ 0.21 mm
    p = Particles(regular.centres + shift, regular.radii, regular.box)
    net = build_network(p)
    # nearest neighbours (2.5 ± 0.42 mm) join, next-nearest (4.33 − 0.42 mm) do not, as
    # β 2r = 3.3 mm: the jittered patch keeps the regular patch's struts
    np.testing.assert_array_equal(net.pairs, build_network(regular).pairs)
    # rows of 5 (4 struts each, 6 rows) and 2·5 − 1 struts between each pair of rows (5 pairs)
    assert net.n_struts == 6 * 4 + 5 * 9
    law = StrutLaw.from_segments(net.L_i, net.L_j, net.L_m, net.area, Matrix())
    ev = np.linalg.eigvalsh(stiffness(net, law))
    rel = np.abs(ev) / ev.max()
    # zero modes sit at round-off (~1e-16); the softest real mode of this patch is ≳ 1e-3:
    # a gap of many orders of magnitude makes the count unambiguous
    assert np.count_nonzero(rel < 1e-10) == 3
    assert np.sort(rel)[3] > 1e-4


# ---------------------------------------------------------------- removal of weak particles
# 3A seed 0 once kept a zero-energy mode spread over many DOFs (pivot 2e-15 of the largest),
# which a shifted factorization in the removal had hidden
@pytest.mark.parametrize("name", ["1A", "2A", "3A"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_direct_tension_free_stiffness_is_nonsingular(name: str, seed: int) -> None:
    spec = partfrac.direct_tension(name, seed=seed)
    prob = spec.problem
    net, law = prob.network, prob.law
    assert prob.n_particles_total == spec.particles.n_particles
    assert prob.n_removed == prob.n_particles_total - net.n_nodes
    assert prob.n_removed == prob.removed_ids.size
    assert not np.isin(prob.removed_ids, net.node_ids).any()
    fraction = prob.n_removed / prob.n_particles_total
    # SPEC §2 expects 5–20 % of the paper's particles to go; allow 1–30 %
    assert 0.01 <= fraction <= 0.30, f"{name} seed {seed}: removed {fraction:.1%}"
    K = (net.B.T @ sp.diags(law.S) @ net.B).tocsc()
    Kff = K[prob.free][:, prob.free]
    F = factorize(Kff)
    # symmetric LDLᵀ without pivoting: all pivots positive ⇔ positive definite (Sylvester);
    # a zero-energy mode left in would show as a pivot at round-off (≲ 1e-12 of the largest)
    assert F.n_negative == 0
    assert F.min_abs_pivot > 1e-9 * F.max_abs_pivot
    if name == "1A":  # small enough for a dense check of the same fact
        ev = np.linalg.eigvalsh(Kff.toarray())
        assert ev.min() > 1e-9 * ev.max()

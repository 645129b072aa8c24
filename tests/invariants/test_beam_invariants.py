"""Invariants of the notched three-point-bend problem (SPEC §4) on the paper's beams: the rigid
pads, the load P as the work conjugate of the load-point displacement λ, the reduced
stiffness, the CMOD gauge, the energy balance of runs, and the removal of under-connected
particles (never a particle the network does not need to lose).

Everything is linear here (u = T q + λ g, K = Bᵀ diag(S) B): tolerances are round-off of
sums over a few hundred terms (1e-12 relative), unless stated.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.linalg import eigsh

from partfrac.geometry.particles import Particles
from partfrac.material.law import Matrix, StrutLaw
from partfrac.network.notch import crossing_struts
from partfrac.network.struts import Network
from partfrac.results.run import solve
from partfrac.specimens.bending import three_point_bend

PADS = ("load_pad", "left_support", "right_support")
SEEDS = range(4)
RTOL = 1e-12


@pytest.fixture(scope="module")
def beams() -> dict[int, object]:
    """The paper's d = 36 beams (props 1, all random), seeds 0–3."""
    return {s: three_point_bend(36, seed=s) for s in SEEDS}


def stiffness(prob) -> sp.csr_matrix:
    B = prob.network.B.tocsr()
    return (B.T @ sp.diags(prob.law.S) @ B).tocsr()


def equilibrium(prob, lam: float = 1.0) -> np.ndarray:
    """Full displacements (mm) of the linear problem at load-point displacement λ (mm)."""
    K, T, g = stiffness(prob), prob.T, prob.g
    A = (T.T @ K @ T).toarray()
    q = np.linalg.solve(A, -lam * (T.T @ (K @ g)))
    return T @ q + lam * g


def pad_points(prob) -> dict[str, np.ndarray]:
    d = prob.description
    L, depth, S = float(d["length"]), float(d["depth"]), float(d["span"])
    xs = 0.5 * (L - S)
    return {
        "load_pad": np.array([0.5 * L, depth]),
        "left_support": np.array([xs, 0.0]),
        "right_support": np.array([L - xs, 0.0]),
    }


# ---------------------------------------------------------------- zero and rigid motions
@pytest.mark.parametrize("seed", SEEDS)
def test_zero_displacement_gives_zero_force(beams, seed: int) -> None:
    prob = beams[seed].problem
    law = prob.law
    kappa = law.initial_kappa()
    # the linear problem at λ = 0 has the solution u = 0 exactly
    u = equilibrium(prob, 0.0)
    assert not u.any()
    f = prob.network.B.T @ law.force(prob.network.B @ u, kappa)
    assert not f.any()
    assert prob.load(f) == 0.0
    assert all(v == 0.0 for v in prob.gauge_values(u).values())


@pytest.mark.parametrize("seed", SEEDS)
def test_rigid_motion_stretches_no_strut(beams, seed: int) -> None:
    prob = beams[seed].problem
    x = prob.network.particles.centres
    a, b, theta = 0.3, -0.2, 1e-3  # mm, mm, rad: u = (a − θ y, b + θ x)
    u = np.column_stack([a - theta * x[:, 1], b + theta * x[:, 0]]).ravel()
    delta = prob.network.B @ u
    assert np.abs(delta).max() <= RTOL * np.abs(u).max()
    # the CMOD gauge does not see a rigid translation (its weights sum to zero on each side)
    shift = np.tile([0.7, -0.4], prob.network.n_nodes)
    assert abs(prob.gauge_values(shift)["cmod"]) <= RTOL


# ---------------------------------------------------------------- the pads
@pytest.mark.parametrize("seed", SEEDS)
def test_pad_nodes_move_rigidly_about_the_pad_point(beams, seed: int) -> None:
    prob = beams[seed].problem
    c = prob.network.particles.centres
    T, g = prob.T, prob.g
    w = float(prob.description["pad_width"])
    points = pad_points(prob)
    on_pad = np.zeros(prob.network.n_nodes, dtype=bool)
    for name in PADS:
        nodes = prob.node_sets[name]
        assert nodes.size >= 2
        assert not on_pad[nodes].any()  # pads are disjoint
        on_pad[nodes] = True
        # every node within w of the pad point is on the pad (a pad may grow beyond w)
        near = np.flatnonzero(np.linalg.norm(c - points[name], axis=1) <= w)
        assert set(near.tolist()) <= set(nodes.tolist())
    rng = np.random.default_rng(seed)
    for _ in range(3):
        q = rng.standard_normal(prob.n_q)
        lam = float(rng.uniform(0.1, 2.0))
        u = (T @ q + lam * g).reshape(-1, 2)
        fit = {}
        for name in PADS:
            nodes = prob.node_sets[name]
            dx, dy = (c[nodes] - points[name]).T
            # u_k = (a − θ dy_k, b + θ dx_k): least squares for (a, b, θ)
            M = np.zeros((2 * nodes.size, 3))
            M[0::2, 0], M[1::2, 1] = 1.0, 1.0
            M[0::2, 2], M[1::2, 2] = -dy, dx
            rhs = u[nodes].ravel()
            sol, *_ = np.linalg.lstsq(M, rhs, rcond=None)
            assert np.abs(M @ sol - rhs).max() <= 1e-10 * np.abs(rhs).max(), name
            fit[name] = sol
        scale = float(np.abs(q).max())
        # supports: the pad point does not move down (left: not sideways either)
        assert abs(fit["left_support"][0]) <= 1e-10 * scale
        assert abs(fit["left_support"][1]) <= 1e-10 * scale
        assert abs(fit["right_support"][1]) <= 1e-10 * scale
        # load pad: its point moves down by λ (λ > 0 pushes down)
        assert fit["load_pad"][1] == pytest.approx(-lam, abs=1e-10 * scale)
    # every node off the pads moves on its own: each of its DOFs is one column of T, and g
    # (the control) moves only the load pad
    Tfree = T[np.repeat(~on_pad, 2)]
    assert np.all(np.diff(Tfree.indptr) == 1) and np.all(Tfree.data == 1.0)
    assert np.unique(Tfree.indices).size == Tfree.shape[0]
    assert not g.reshape(-1, 2)[~on_pad].any()
    assert set(np.flatnonzero(g.reshape(-1, 2).any(axis=1)).tolist()) == set(
        prob.node_sets["load_pad"].tolist()
    )


@pytest.mark.parametrize("seed", SEEDS)
def test_load_is_work_conjugate_to_the_control(beams, seed: int) -> None:
    """P = gᵀ f is dΠ/dλ for Π = ½ uᵀ K u: at fixed q (any q), and along the equilibrium path
    (where Tᵀ K u = 0). Π is quadratic in λ, so a central difference is exact but for round-off
    (~1e-15 Π / h with h = 0.1): 1e-10 relative."""
    prob = beams[seed].problem
    K, T, g = stiffness(prob), prob.T, prob.g

    def energy(u: np.ndarray) -> float:
        return 0.5 * float(u @ (K @ u))

    h = 0.1
    q = np.random.default_rng(seed).standard_normal(prob.n_q) * 1e-3
    lam = 0.02
    fd = (energy(T @ q + (lam + h) * g) - energy(T @ q + (lam - h) * g)) / (2 * h)
    P = prob.load(K @ (T @ q + lam * g))
    assert fd == pytest.approx(P, rel=1e-10)
    # along the path: Π(λ) = ½ k λ², P(λ) = k λ with k > 0 (the beam resists the push)
    u1 = equilibrium(prob, 1.0)
    P1 = prob.load(K @ u1)
    assert P1 > 0
    fd = (energy((1 + h) * u1) - energy((1 - h) * u1)) / (2 * h)
    assert fd == pytest.approx(P1, rel=1e-10)
    assert 2 * energy(u1) == pytest.approx(P1, rel=1e-10)  # Clapeyron: ½ P λ = Π


@pytest.mark.parametrize("seed", SEEDS)
def test_reduced_stiffness_is_symmetric_positive_definite(beams, seed: int) -> None:
    """Measured λ_min/λ_max of Tᵀ K T: 5.3e-6, 2.5e-6, 5.8e-6, 2.9e-6 (seeds 0–3); a
    zero-energy mode would be ~1e-17. Bound 1e-9."""
    prob = beams[seed].problem
    A = (prob.T.T @ stiffness(prob) @ prob.T).toarray()
    assert np.abs(A - A.T).max() <= RTOL * np.abs(A).max()
    np.linalg.cholesky(A)  # raises if not positive definite
    ev = np.linalg.eigvalsh(A)
    assert ev[0] / ev[-1] >= 1e-9


@pytest.mark.parametrize("seed", SEEDS)
def test_cmod_opens_under_the_load(beams, seed: int) -> None:
    """Bending opens the mouth: CMOD > 0 for λ > 0, linear in λ. Measured CMOD/λ: 0.40, 0.37,
    0.29, 0.15 (seed 3: its notch meets no strut, see test_notch.py)."""
    prob = beams[seed].problem
    u1 = equilibrium(prob, 1.0)
    cmod = prob.gauge_values(u1)["cmod"]
    assert cmod >= 0.1
    assert prob.gauge_values(equilibrium(prob, 0.5))["cmod"] == pytest.approx(0.5 * cmod, rel=1e-9)


# ---------------------------------------------------------------- runs
@pytest.mark.parametrize("seed", SEEDS)
def test_energy_balance_of_beam_runs(beams, seed: int) -> None:
    """W = E + D (+ snap energy) at every step. Measured max |error|: 5e-14, 2e-14, 2e-14,
    6e-15 (seeds 0–3); bound 1e-9 relative (the issue's requirement, with a wide margin)."""
    result = solve(beams[seed].problem)
    h = result.history
    assert result.status == "completed"
    assert h.n_steps >= 10 and result.peak_load > 0
    assert np.abs(h.column("energy_balance_error")).max() <= 1e-9
    # the load does the work: W = ∫ P du (trapezoidal rule is exact on linear pieces)
    W = np.concatenate(
        [[0.0], np.cumsum(0.5 * (h.column("P")[1:] + h.column("P")[:-1]) * np.diff(h.column("u")))]
    )
    np.testing.assert_allclose(h.column("external_work"), W, rtol=0, atol=1e-9 * W.max())


# ---------------------------------------------------------------- removal of particles
def needlessly_removed(spec) -> list[str]:
    """The slow, obvious oracle of the builder's removal: put each removed particle back,
    alone, into the final network (with its influence-zone struts to the kept nodes, less those
    the notch severs) and ask whether it is then held: at least 2 struts in non-collinear
    directions (the pruning rule, λ_min/λ_max ≥ 1e-3 of its own block) and no zero-energy mode
    of the free stiffness with the pad nodes held (the builder's own check), from the smallest
    eigenvalue (a mode: ~1e-17 of the largest diagonal entry; bound 1e-10). A removal is
    needed if the particle is then weak or completes a zero-energy mode; one that is held was
    removed needlessly. Interface struts of hybrid beams are not re-created: fewer struts can
    only make the particle look weaker, so the oracle never reports a needed removal."""
    prob = spec.problem
    net = prob.network
    d = prob.description
    x0, a0 = 0.5 * float(d["length"]), float(d["notch_depth"])
    c, r = net.particles.centres, net.particles.radii
    n, m = net.n_nodes, net.n_struts
    points = pad_points(prob)
    reach = {p: np.linalg.norm(c[prob.node_sets[p]] - points[p], axis=1).max() for p in PADS}
    held = np.zeros(n + 1, dtype=bool)
    for p in PADS:
        held[prob.node_sets[p]] = True
    out = []
    for k in prob.removed_ids:
        ck, rk = spec.particles.centres[k], spec.particles.radii[k]

        def with_struts(pairs: np.ndarray, k=k, ck=ck, rk=rk) -> Network:
            particles = Particles(np.vstack([c, ck]), np.append(r, rk), net.particles.box)
            return Network(
                particles,
                np.append(net.node_ids, k),
                np.vstack([net.pairs, pairs]).astype(np.int64),
                net.beta,
                net.gamma,
                net.thickness,
            )

        nbr = np.flatnonzero(np.linalg.norm(c - ck, axis=1) < net.beta * (r + rk))
        pairs = np.column_stack([nbr, np.full(nbr.size, n)])
        pairs = pairs[~crossing_struts(with_struts(pairs), x0, a0)[m:]]
        if pairs.shape[0] < 2:
            continue
        ext = with_struts(pairs)
        dirs = ext.direction[m:]
        ev = np.linalg.eigvalsh(dirs.T @ dirs)
        if ev[0] < 1e-3 * ev[1]:
            continue
        S_new = StrutLaw.from_segments(ext.L_i, ext.L_j, ext.L_m, ext.area, Matrix()).S[m:]
        K = (ext.B.T @ sp.diags(np.concatenate([prob.law.S, S_new])) @ ext.B).tocsc()
        h = held.copy()
        h[n] = any(np.linalg.norm(ck - points[p]) <= reach[p] for p in PADS)
        free = np.flatnonzero(~np.repeat(h, 2))
        Kff = K[free][:, free].tocsc()
        top = float(Kff.diagonal().max())
        lam = eigsh(Kff, k=1, sigma=-1e-3 * top, which="LM", return_eigenvectors=False)[0]
        if lam > 1e-10 * top:
            out.append(
                f"particle {k} at {np.round(ck, 2).tolist()} (r = {rk:g} mm, "
                f"{pairs.shape[0]} struts; λ_min/K_max = {lam / top:.1e})"
            )
    return out


@pytest.mark.parametrize(
    ("depth", "seed", "hybrid"),
    [
        *[(36.0, s, False) for s in SEEDS],
        (72.0, 0, False),
        (72.0, 1, False),
        (72.0, 2, False),
        (72.0, 3, False),
        (72.0, 0, True),
        (72.0, 1, True),
        (72.0, 2, True),
        (72.0, 3, True),
    ],
)
def test_no_particle_is_removed_needlessly(depth: float, seed: int, hybrid: bool) -> None:
    """Each removed particle, put back alone, would not be held. What a pivot rule gets wrong
    (``mechanism_nodes``: a near-zero SuperLU pivot names a node only without row
    pivoting): d = 72 all-random seed 2 loses a 4 mm-radius particle at (132.8, 54.7) that 9
    struts would hold, seed 3 one at (147.2, 41.9) with 11, and the hybrid seed 3 the 6 mm
    particle at the notch tip (98.0, 15.6), which makes that beam 37 % softer and 16 % weaker.
    The beam builder locates the modes by their null vectors (``zero_energy_nodes``)."""
    if hybrid:
        full = three_point_bend(depth, seed=seed, hybrid=False)
        spec = three_point_bend(depth, particles=full.particles, hybrid=True)
    else:
        spec = three_point_bend(depth, seed=seed, hybrid=False)
    assert needlessly_removed(spec) == []

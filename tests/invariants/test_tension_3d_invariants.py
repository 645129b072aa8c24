"""Invariants of the 3D model (SPEC §2, §4): rigid motions stretch no strut, zero
displacement gives zero force, the free 3D network has exactly six zero-energy modes, and the
direct-tension supports remove exactly those (statically determinate pins: no reaction).

Tolerances: rigid translations are exact up to the round-off of ``B u`` (~1e-16 |u|);
infinitesimal rotations u = ω × x likewise (B is linear, nᵀ(ω × Δx) = 0 exactly in real
arithmetic); 1e-12 relative to |u| leaves a margin and catches any O(1) error in B's
layout (DOF 3·node + axis, signs at the two ends).
"""

from __future__ import annotations

import numpy as np
import pytest

from partfrac.geometry import Box, Gradation, Particles, pack_random
from partfrac.loading import tension
from partfrac.loading.tension import direct_tension
from partfrac.material.law import Matrix, StrutLaw
from partfrac.network.struts import build_network
from partfrac.solvers.events import EventDriver, SolverOptions


@pytest.fixture(scope="module")
def prism() -> Particles:
    box = Box(np.array([40.0, 16.0, 16.0]))
    grad = Gradation.from_fractions([8.0, 5.0, 3.0], [0.25, 0.1, 0.08], box)
    return pack_random(box, grad, 0)


def rigid_modes(x: np.ndarray) -> np.ndarray:
    """(3n, 6) the three translations and the three infinitesimal rotations ω × (x − x̄)."""
    n = x.shape[0]
    modes = np.zeros((n, 3, 6))
    for a in range(3):
        modes[:, a, a] = 1.0
        omega = np.zeros(3)
        omega[a] = 1.0
        modes[:, :, 3 + a] = np.cross(omega, x - x.mean(axis=0))
    return modes.reshape(3 * n, 6)


def test_rigid_motion_and_zero_displacement(prism: Particles) -> None:
    net = build_network(prism)
    assert net.dim == 3 and net.n_dof == 3 * net.n_nodes
    # Eq. 4b: A = π min(r_i, r_j)²
    np.testing.assert_allclose(net.area, np.pi * np.minimum(net.r_i, net.r_j) ** 2, rtol=1e-15)
    law = StrutLaw.from_segments(net.L_i, net.L_j, net.L_m, net.area, Matrix())
    R = rigid_modes(prism.centres)
    elong = net.B @ R
    assert np.abs(elong).max() <= 1e-12 * np.abs(R).max()
    for mode in R.T * 1e-3:  # a rigid motion of 1 µm: no strut force, no energy
        delta = net.B @ mode
        P = law.force(delta, law.update_kappa(delta, law.initial_kappa()))
        assert np.abs(P).max() <= 1e-12 * float(law.P_t.min())
    zero = np.zeros(net.n_struts)
    assert np.all(law.force(zero, law.initial_kappa()) == 0.0)


def test_free_network_has_six_rigid_modes_and_the_supports_remove_them(
    prism: Particles,
) -> None:
    prob = direct_tension(prism)
    net = prob.network
    B = net.B.toarray()
    K = B.T @ (prob.law.S[:, None] * B)
    scale = K.diagonal().max()
    # the six rigid modes have no energy (a grip node may have a further zero-energy mode
    # along x without its support: pruning counts grip nodes as held in x)
    R = rigid_modes(net.particles.centres)
    assert np.abs(K @ R).max() <= 1e-12 * scale * np.abs(R).max()
    assert np.count_nonzero(np.linalg.eigvalsh(K) < 1e-10 * scale) >= 6
    free = prob.free
    ev_f = np.linalg.eigvalsh(K[np.ix_(free, free)])
    assert ev_f[0] > 1e-7 * scale  # the grips and pins leave no zero-energy mode
    # pins: node A (nearest the face centre) in y and z, node B in one transverse direction
    pins = prob.node_sets["pin"]
    assert pins.size == 2
    pinned = prob.prescribed[prob.prescribed % 3 != 0]
    assert pinned.size == 3 and set(pinned // 3) == set(pins.tolist())
    left = prob.node_sets["left_grip"]
    assert set(pins.tolist()) <= set(left.tolist())
    c = net.particles.centres
    a = pins[np.argmin(np.linalg.norm(c[pins, 1:] - 8.0, axis=1))]
    tied = left[tension._anchored(net)[left]]  # the grip nodes a pin may take
    assert tied.size and set(pins.tolist()) <= set(tied.tolist())
    dist = np.linalg.norm(c[tied, 1:] - 8.0, axis=1)
    assert np.linalg.norm(c[a, 1:] - 8.0) == dist.min()
    assert {3 * a + 1, 3 * a + 2} <= set(pinned.tolist())


def test_pins_carry_no_reaction(prism: Particles) -> None:
    """The supports are statically determinate: the transverse reactions at the pins are zero
    (to the solver's residual) at every load level, elastic or cracked."""
    prob = direct_tension(prism)
    out = EventDriver(prob, SolverOptions(max_steps=40)).run()
    f = prob.network.B.T @ prob.law.force(prob.network.B @ out.u, out.kappa)
    pinned = prob.prescribed[prob.prescribed % 3 != 0]
    P = float(out.history.column("P")[-1])
    assert P > 0 and out.history.n_steps > 20
    assert np.abs(f[pinned]).max() <= 1e-9 * P

"""The transverse pins of direct tension sit on nodes that their struts tie to the body
(``loading.tension._anchored``).

The rule this guards against puts the pin against the rotation about x on the grip node with
the largest lever arm, whatever its struts. In 3D 2A seed 0 that is a corner node with two
struts, one of them to a node with two struts: the node slides transversely and the whole
specimen turns about x with no strut stretched, a zero eigenvalue (10⁻¹⁹ of the largest
diagonal entry) in the free stiffness. The solver's factorizations then break down on
round-off (37 of 59 face references in the first 300 s fall back to a slower LDLᵀ). The
removal of zero-energy modes cannot see such a mode: it spreads over every node.

* ``_anchored`` against a node-by-node loop (the obvious form), in 3D and 2D;
* a small prism where the largest-lever-arm rule leaves that mode: its free stiffness is
  singular with that rule (the null vector a rigid rotation about x) and positive definite
  with ``_anchored``'s, whose pins are all anchored. Eigenvalues relative to the largest
  diagonal entry: a zero one is round-off, ~1e-16 (below 1e-12 here); the smallest non-zero
  one of these small networks is ≥ 1e-5 (the margin 1e-7 is the invariants test's).
"""

from __future__ import annotations

import numpy as np
import pytest

import partfrac
from partfrac.geometry import Box, Gradation, pack_random
from partfrac.loading import tension
from partfrac.network.struts import build_network


def _anchored_reference(net) -> np.ndarray:  # type: ignore[no-untyped-def]
    d = net.dim
    out = np.zeros(net.n_nodes, dtype=bool)
    for node in range(net.n_nodes):
        gram = np.zeros((d - 1, d - 1))
        count = 0
        for e in range(net.n_struts):
            i, j = net.pairs[e]
            if node not in (i, j):
                continue
            other = j if i == node else i
            if net.degree[other] >= d:
                t = net.direction[e, 1:]
                gram += np.outer(t, t)
                count += 1
        out[node] = count >= d - 1 and np.linalg.eigvalsh(gram)[0] >= tension.PIN_SPAN_MIN
    return out


def _weak_pin_prism():  # type: ignore[no-untyped-def]
    box = Box(np.array([30.0, 14.0, 14.0]))
    grad = Gradation.from_fractions([6.0, 3.0, 1.5], [0.2, 0.15, 0.03], box)
    return pack_random(box, grad, 2)


def _free_spectrum(prob) -> tuple[np.ndarray, np.ndarray, float]:  # type: ignore[no-untyped-def]
    B = prob.network.B.toarray()
    K = B.T @ (prob.law.S[:, None] * B)
    Kf = K[np.ix_(prob.free, prob.free)]
    ev, V = np.linalg.eigh(Kf)
    return ev, V, float(Kf.diagonal().max())


@pytest.mark.parametrize("dim", [3, 2])
def test_anchored_equals_the_node_by_node_rule(dim: int) -> None:
    if dim == 3:
        net = build_network(_weak_pin_prism())
    else:
        net = partfrac.direct_tension("1A", seed=0).problem.network
    got = tension._anchored(net)
    want = _anchored_reference(net)
    assert np.array_equal(got, want)
    assert 0 < got.sum() < net.n_nodes  # both kinds occur


def test_a_pin_on_a_loose_node_leaves_the_rotation_about_x(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    particles = _weak_pin_prism()
    new = tension.direct_tension(particles)
    with monkeypatch.context() as m:  # the rule before: every grip node may take a pin
        m.setattr(tension, "_anchored", lambda net: np.ones(net.n_nodes, dtype=bool))
        old = tension.direct_tension(particles)

    ev, V, scale = _free_spectrum(old)
    assert abs(ev[0]) < 1e-12 * scale and ev[1] > 1e-7 * scale  # one zero-energy mode
    net = old.network
    pins = old.prescribed[old.prescribed % 3 != 0] // 3
    loose = pins[~tension._anchored(net)[pins]]
    assert loose.size == 1  # the pin against the rotation, on a node not tied to the body
    # ... and its neighbours with fewer struts than DOFs, which follow it
    at = np.flatnonzero((net.pairs == loose[0]).any(axis=1))
    nb = net.pairs[at][net.pairs[at] != loose[0]]
    body = np.ones(net.n_nodes, dtype=bool)
    body[loose] = False
    body[nb[net.degree[nb] < 3]] = False
    assert body.sum() == net.n_nodes - 2
    u = np.zeros(net.n_dof)
    u[old.free] = V[:, 0]
    U = u.reshape(-1, 3)[body]
    c = net.particles.centres[body]
    # the rest turns rigidly about an axis along x: u_x = 0, (u_y, u_z) = θ (−(z − z0), y − y0)
    # (exact but for round-off: every strut between them keeps its length)
    n = c.shape[0]
    M = np.zeros((2 * n, 3))
    M[:n, 0], M[:n, 1] = -c[:, 2], 1.0
    M[n:, 0], M[n:, 2] = c[:, 1], 1.0
    rhs = np.concatenate([U[:, 1], U[:, 2]])
    fit = np.linalg.lstsq(M, rhs, rcond=None)[0]
    assert np.abs(U[:, 0]).max() < 1e-12
    assert abs(fit[0]) > 1e-3  # it turns (a unit mode)
    assert np.linalg.norm(M @ fit - rhs) < 1e-10 * np.linalg.norm(rhs)

    ev, _, scale = _free_spectrum(new)
    assert ev[0] > 1e-7 * scale
    pins = new.prescribed[new.prescribed % 3 != 0] // 3
    assert tension._anchored(new.network)[pins].all()

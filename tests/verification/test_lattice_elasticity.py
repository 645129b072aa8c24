"""A regular triangular lattice under affine boundary displacements: the interior follows the
affine field exactly, and the strut forces give the analytic elastic constants (SPEC §4:
a regular 2D truss has ν = 1/3).

Derivation. Equal particles at spacing s, only nearest neighbours joined (s < β 2r < s√3),
every strut of axial stiffness k (N/mm, the whole thickness b). Under a uniform strain ε a
strut of direction n stretches by Δ = s nᵀεn and carries P = k s nᵀεn. Each node owns three
struts (directions 0°, 60°, 120°) and an area A_c = (√3/2) s², so the stored energy density is
w = (1/(A_c b)) Σ₃ ½ k s² (nᵀεn)². With Σ₃ n_i n_j n_k n_l = (3/8)(δ_ij δ_kl + δ_ik δ_jl +
δ_il δ_jk), C_ijkl = (√3 k/(4 b)) (δ_ij δ_kl + δ_ik δ_jl + δ_il δ_jk): Lamé λ = μ = √3k/(4b),
so in plane stress E = 4μ(λ+μ)/(λ+2μ) = 8μ/3 = 2k/(√3 b) and ν = λ/(λ+2μ) = 1/3.
The stress at a node is σ = (1/(2 A_c b)) Σ_{6 struts} P L n⊗n (each strut shared by two).

Tolerances: the problem is linear and the affine field is its exact solution, so everything
agrees to the round-off of a sparse solve with condition number ~ n_nodes (here ≲ 1e-13);
1e-10 relative leaves a wide margin and would still catch a wrong factor (√3, ½, b) at O(1).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve

from partfrac.loading.problem import Problem
from partfrac.material.law import Matrix, StrutLaw
from partfrac.network.struts import build_network
from partfrac.solvers.events import EventDriver, SolverOptions

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from helpers import triangular_lattice  # noqa: E402

S_SPACING, RADIUS, B = 2.5, 1.0, 2.0  # mm; β 2r = 3.3 lies between s = 2.5 and s√3 = 4.33
EPS = 1e-5  # strut elongations ≤ s·ε = 2.5e-5 mm, below Δ_p = 1e-4 mm: elastic throughout
RTOL = 1e-10


def lattice(angle: float):
    p = triangular_lattice(11, 12, S_SPACING, RADIUS, angle=angle)
    net = build_network(p, thickness=B)
    law = StrutLaw.from_segments(net.L_i, net.L_j, net.L_m, net.area, Matrix())
    return net, law


def solve_affine(net, law, eps: np.ndarray):
    """Boundary nodes (fewer than 6 struts) to u = ε x; the rest solved two ways: the
    event-driven driver on a Problem with pattern u = ε x (λ = 1), and a direct sparse solve."""
    x = net.particles.centres
    u_aff = x @ eps.T  # u = ε x for each node
    boundary = np.flatnonzero(net.degree < 6)
    prescribed = np.sort(np.concatenate([2 * boundary, 2 * boundary + 1]))
    pattern = u_aff.ravel()[prescribed]
    prob = Problem(net, law, prescribed, pattern)
    out = EventDriver(prob, SolverOptions(max_displacement=1.0)).run()
    assert out.status == "completed" and out.history.n_steps == 2  # one linear piece
    # the oracle: K_ff u_f = −K_fp u_p
    K = (net.B.T @ sp.diags(law.S) @ net.B).tocsr()
    free = prob.free
    u = np.zeros(net.n_dof)
    u[prescribed] = pattern
    u[free] = spsolve(K[free][:, free].tocsc(), -K[free][:, prescribed] @ pattern)
    np.testing.assert_allclose(out.u, u, rtol=0, atol=RTOL * np.abs(u).max())
    return prob, out, u, u_aff


def node_stress(net, P: np.ndarray) -> np.ndarray:
    """(n, 2, 2) stress (MPa) at each node: (1/(2 A_c b)) Σ_{struts at node} P L n⊗n."""
    A_c = np.sqrt(3.0) / 2.0 * S_SPACING**2
    t = (P * net.length)[:, None, None] * net.direction[:, :, None] * net.direction[:, None, :]
    sig = np.zeros((net.n_nodes, 2, 2))
    for end in range(2):
        np.add.at(sig, net.pairs[:, end], t)
    return sig / (2.0 * A_c * B)


@pytest.mark.parametrize("angle", [0.0, 0.3])
def test_triangular_lattice_constants(angle: float) -> None:
    net, law = lattice(angle)
    # only nearest neighbours are joined, all struts equal
    np.testing.assert_allclose(net.length, S_SPACING, rtol=1e-13)
    assert np.ptp(law.S) <= 1e-13 * law.S[0]
    k = float(law.S[0])
    interior = net.degree == 6
    assert interior.sum() >= 60

    def stress(eps: np.ndarray) -> np.ndarray:
        prob, out, u, u_aff = solve_affine(net, law, eps)
        # the interior follows the affine field (to round-off relative to |u|)
        assert np.abs(u.reshape(-1, 2) - u_aff).max() <= RTOL * np.abs(u_aff).max()
        delta = net.B @ out.u
        P = law.force(delta, law.update_kappa(delta, law.initial_kappa()))
        # every strut carries k s nᵀεn
        n = net.direction
        np.testing.assert_allclose(
            P, k * S_SPACING * np.einsum("ei,ij,ej->e", n, eps, n), rtol=0, atol=RTOL * k * EPS
        )
        # the load of this pattern is Σ f·u = uᵀKu = 2 × the stored energy
        h = out.history
        assert h.column("P")[-1] == pytest.approx(2 * h.column("elastic_energy")[-1], rel=1e-12)
        sig = node_stress(net, P)[interior]
        # the same stress at every interior node
        assert np.abs(sig - sig[0]).max() <= RTOL * np.abs(sig[0]).max()
        return sig[0]

    s_xx = stress(np.array([[EPS, 0.0], [0.0, 0.0]]))  # uniaxial strain along x
    s_yy = stress(np.array([[0.0, 0.0], [0.0, EPS]]))  # uniaxial strain along y
    s_xy = stress(np.array([[0.0, EPS], [EPS, 0.0]]))  # pure shear, ε_xy = EPS
    C11, C12 = s_xx[0, 0] / EPS, s_xx[1, 1] / EPS
    C22, C21 = s_yy[1, 1] / EPS, s_yy[0, 0] / EPS
    mu = s_xy[0, 1] / (2 * EPS)
    nu = C12 / C11
    E = C11 * (1 - nu**2)
    E_exact = 2 * k / (np.sqrt(3.0) * B)  # MPa
    assert nu == pytest.approx(1 / 3, rel=RTOL)
    assert E == pytest.approx(E_exact, rel=RTOL)
    # isotropic (any lattice orientation): C22 = C11, C21 = C12, μ = E / (2 (1 + ν)), Lamé λ = μ
    assert C22 == pytest.approx(C11, rel=RTOL)
    assert C21 == pytest.approx(C12, rel=RTOL)
    assert mu == pytest.approx(E / (2 * (1 + nu)), rel=RTOL)
    assert C12 == pytest.approx(mu, rel=RTOL)
    assert abs(s_xx[0, 1]) <= RTOL * abs(s_xx[0, 0])  # no shear from a normal strain
    # uniaxial stress: ε = diag(ε, −ν ε) with ν = 1/3 leaves σ_yy = 0 and σ_xx = E ε
    s_u = stress(np.array([[EPS, 0.0], [0.0, -EPS / 3]]))
    assert abs(s_u[1, 1]) <= RTOL * abs(s_u[0, 0])
    assert s_u[0, 0] == pytest.approx(E_exact * EPS, rel=RTOL)

"""Hand-made problems for the verification tests: bars of struts in series, weakened and
brittle struts, regular triangular lattices.

Everything here builds the low-level objects directly (``Network``, ``StrutLaw``, ``Problem``)
so that the analytic answer of each problem is known in closed form.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.sparse as sp

from partfrac.geometry.particles import Box, Particles
from partfrac.loading.problem import Problem
from partfrac.material.law import Matrix, StrutLaw
from partfrac.network.struts import Network

BETA, GAMMA = 1.65, 0.9


def chain_network(n_nodes: int, radius: float = 1.0, gap: float = 0.4) -> Network:
    """``n_nodes`` equal particles on the line y = 2 r, joined only to their neighbours.

    Centre spacing ``2 r + gap`` (mm); every strut has L_m = 2 r + gap − 2 γ r.
    """
    x = np.arange(n_nodes) * (2.0 * radius + gap) + radius
    centres = np.column_stack([x, np.full(n_nodes, 2.0 * radius)])
    box = Box(np.array([x[-1] + radius, 4.0 * radius]))
    particles = Particles(centres, np.full(n_nodes, radius), box)
    pairs = np.column_stack([np.arange(n_nodes - 1), np.arange(1, n_nodes)]).astype(np.int64)
    return Network(particles, np.arange(n_nodes, dtype=np.int64), pairs, BETA, GAMMA, 1.0)


def weaken(law: StrutLaw, strut: int, factor: float) -> StrutLaw:
    """``law`` with strut ``strut``'s tensile strength scaled by ``factor`` at the same G_f
    (a weaker matrix layer, f_t → factor·f_t), consistently: the same stiffness S,
    P_t → factor·P_t, Δ_p = P_t/S, Δ_f = 2 G_f A / P_t (= 2 G_f / f_t), so ½ P_t Δ_f = G_f A
    still, and k_s = −P_t/(Δ_f − Δ_p)."""
    P_t = law.P_t.copy()
    P_t[strut] *= factor
    d_f = law.d_f.copy()
    d_f[strut] = 2.0 * law.G_f * law.A[strut] / P_t[strut]
    d_p = P_t / law.S
    k_s = -P_t / (d_f - d_p)
    return dataclasses.replace(law, P_t=P_t, d_p=d_p, d_f=d_f, k_s=k_s)


def make_brittle(law: StrutLaw, strut: int) -> StrutLaw:
    """``law`` with strut ``strut`` given a law that snaps back (as if its G_f were tiny):
    exactly what ``StrutLaw.from_segments`` makes of such a strut (Δ_f = Δ_p, k_s = 0)."""
    d_f = law.d_f.copy()
    d_f[strut] = law.d_p[strut]
    k_s = law.k_s.copy()
    k_s[strut] = 0.0
    snapback = law.snapback.copy()
    snapback[strut] = True
    return dataclasses.replace(law, d_f=d_f, k_s=k_s, snapback=snapback)


def chain_problem(net: Network, law: StrutLaw) -> Problem:
    """A chain pulled at its right end: x of node 0 held, x of the last node driven
    (pattern 1), every y held (pattern 0), so only the axial DOFs of the inner nodes are free."""
    n = net.n_nodes
    prescribed = np.sort(np.array([0, 2 * (n - 1)] + [2 * i + 1 for i in range(n)]))
    pattern = np.where(prescribed == 2 * (n - 1), 1.0, 0.0)
    return Problem(net, law, prescribed.astype(np.int64), pattern)


def chain_law(net: Network, material: Matrix | None = None) -> StrutLaw:
    material = Matrix() if material is None else material
    return StrutLaw.from_segments(net.L_i, net.L_j, net.L_m, net.area, material)


def triangular_lattice(
    n_x: int, n_y: int, spacing: float, radius: float, angle: float = 0.0
) -> Particles:
    """A regular triangular lattice of ``n_x × n_y`` equal particles (rows offset by half a
    spacing), rotated by ``angle`` (rad) about the origin and shifted into a box."""
    i, j = np.meshgrid(np.arange(n_x), np.arange(n_y), indexing="xy")
    x = spacing * (i + 0.5 * (j % 2))
    y = spacing * np.sqrt(3.0) / 2.0 * j
    pts = np.column_stack([x.ravel(), y.ravel()])
    c, s = np.cos(angle), np.sin(angle)
    pts = pts @ np.array([[c, s], [-s, c]])
    pts = pts - pts.min(axis=0) + 2.0 * radius
    box = Box(pts.max(axis=0) + 2.0 * radius)
    return Particles(pts, np.full(pts.shape[0], radius), box)


def one_error_line(capsys: pytest.CaptureFixture[str]) -> str:
    """The single ``partfrac: error: ...`` line a command printed to stderr (no traceback)."""
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("partfrac: error: ")
    assert "Traceback" not in err
    return lines[0]


#: The weakened strut of :func:`bar`.
WEAK = 2


def bar(n_nodes: int, material: Matrix) -> Problem:
    """A chain of ``n_nodes`` pulled at its right end, strut :data:`WEAK` 10 % weaker."""
    net = chain_network(n_nodes)
    law = weaken(chain_law(net, material), WEAK, 0.9)
    return chain_problem(net, law)


def snapback_bar() -> Problem:
    """50 struts in series, one weak, G_f = 0.004 N/mm: the bar snaps back after its peak
    (c = 1/k_s + Σ_others 1/S ≈ 2e-4 mm/N > 0)."""
    return bar(51, Matrix(G_f=0.004))


def bar_constants(law: StrutLaw) -> tuple[float, float, float, float]:
    """``(P_w, u_p, Σ 1/S, c)`` of a bar: the weak strength (N), the displacement at the peak
    (mm), the series flexibility (mm/N) and the post-peak ``du/dP`` (mm/N)."""
    others = np.arange(law.n_struts) != WEAK
    P_w = float(law.P_t[WEAK])
    flex_all = float(np.sum(1.0 / law.S))
    c = 1.0 / float(law.k_s[WEAK]) + float(np.sum(1.0 / law.S[others]))
    return P_w, P_w * flex_all, flex_all, c


def free_system(name: str = "2A", seed: int = 0) -> tuple[sp.csr_matrix, np.ndarray]:
    """A 2D paper specimen's compatibility matrix on its free DOFs (CSR) and its elastic strut
    stiffnesses, N/mm: the input of a low-rank tangent."""
    import partfrac

    prob = partfrac.direct_tension(name, seed=seed).problem
    B = prob.network.B.tocsr()
    return B[:, prob.free].tocsc().tocsr(), prob.law.S


def prism_84(seed: int = 0) -> Particles:
    """A 40 × 16 × 16 mm prism of spheres of 8, 5 and 3 mm (84 at seed 0): the small 3D
    specimen of the unit tests."""
    from partfrac.geometry import Gradation, pack_random

    box = Box(np.array([40.0, 16.0, 16.0]))
    grad = Gradation.from_fractions([8.0, 5.0, 3.0], [0.25, 0.1, 0.08], box)
    return pack_random(box, grad, seed)


def prism_36(seed: int = 0) -> Particles:
    """A 36 × 16 × 16 mm prism of spheres of 6, 4 and 3 mm (467 struts at seed 0): the 3D
    specimen of the kept checkpoints and of the drivers' small 3D comparisons."""
    from partfrac.geometry import Gradation, pack_random

    box = Box(np.array([36.0, 16.0, 16.0]))
    grad = Gradation.from_fractions([6.0, 4.0, 3.0], [0.25, 0.1, 0.08], box)
    return pack_random(box, grad, seed)


def prism_800() -> Particles:
    """800 spheres of the 1A gradation in a box of the 1A proportions, seed 2."""
    from partfrac.geometry import Gradation, pack_random
    from partfrac.geometry.gradation import PAPER_3D_FRACTION_SCALE, paper_area_fractions

    fractions = PAPER_3D_FRACTION_SCALE * paper_area_fractions("1A")
    diameters = np.array([12.0, 8.0, 5.0, 3.0, 1.0])
    box1 = Box(np.array([96.0, 36.0, 36.0]))
    n1 = Gradation.from_fractions(diameters, fractions, box1).n_particles
    box = Box(box1.lengths * (800 / n1) ** (1.0 / 3.0))
    return pack_random(box, Gradation.from_fractions(diameters, fractions, box), 2)


def random_law(unloading: str, rng: np.random.Generator, m: int = 400) -> StrutLaw:
    """``m`` struts of random segments (mm) and sections (mm²) under the paper's matrix with
    the ``unloading`` rule, one in ten with a layer so long that it is brittle."""
    L_i, L_j = rng.uniform(0.5, 6.0, m), rng.uniform(0.5, 6.0, m)
    L_m = rng.uniform(0.05, 2.0, m)
    L_m[rng.random(m) < 0.1] = 400.0  # long layers: Δ_f ≤ Δ_p, brittle struts
    A = rng.uniform(1.0, 100.0, m)
    return StrutLaw.from_segments(L_i, L_j, L_m, A, Matrix(unloading=unloading))


def random_states(law: StrutLaw, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Elongations and histories (mm) of the struts of ``law`` on every branch: virgin,
    damaged, fully open and released brittle struts, each at or near one of its kinks
    (``κ``, ``Δ_pl``, 0, ``Δ_p``) or far from them."""
    m = law.n_struts
    kappa = law.initial_kappa()
    dmg = rng.random(m) < 0.3
    kappa = np.where(dmg, law.d_p + rng.uniform(0.0, 1.0, m) * (law.d_f - law.d_p), kappa)
    kappa = np.where(dmg & (rng.random(m) < 0.2), law.d_f, kappa)
    kappa = np.where(law.snapback & (rng.random(m) < 0.3), np.inf, kappa)  # released
    d_pl = np.where(np.isfinite(kappa), law.delta_pl(kappa), 0.0)
    finite = np.where(np.isfinite(kappa), kappa, law.d_p)
    at = np.choose(rng.integers(0, 4, m), [finite, d_pl, np.zeros(m), law.d_p])
    delta = at + law.d_p * rng.choice([0.0, 1e-3, -1e-3, 0.5, -0.5, 2.0], m)
    return delta, kappa

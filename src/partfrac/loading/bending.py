"""Notched three-point bending through short rigid pads (SPEC §4), with optional hybrid ends.

The beam lies in ``0 ≤ x ≤ L, 0 ≤ y ≤ d``; supports at ``x = (L − S)/2`` and ``x = (L + S)/2``
on the bottom face, the load at ``x = L/2`` on the top face, the notch ``x = L/2,
0 ≤ y ≤ a₀`` a line that severs the struts crossing it (:mod:`partfrac.network.notch`).

Pads. The nodes whose centres lie within ``w`` of a pad's point act as one rigid body free to
rotate about that point: ``u_k = (a − θ (y_k − y_p), b + θ (x_k − x_p))``. The load pad's
vertical displacement is the control, ``b = −λ`` (λ > 0 pushes down), its ``a`` and ``θ``
free; the left support has ``a = b = 0``, the right support ``b = 0`` (a roller); both rotate
freely. These are the columns of ``T`` in ``u = T q + λ g`` (:class:`Problem`); the load
``P = gᵀ f`` is the force the pad applies (N), ``∫ P dλ`` the work it does.

Hybrid ends (SPEC §4). Outside a central region (default 8 d_a = 96 mm) the beam can be a
regular, linear elastic triangular truss whose Young's modulus matches the random region's
(measured on the region itself by one elastic solve). Truss nodes are pseudo-particles of
radius ``ρ`` joined to each other at the lattice spacing and to the random particles near the
interface by elastic struts; neither kind ever softens (their strength is set far beyond
reach, and the run reports any that did leave the elastic branch).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from partfrac.geometry.lattice import row_spacing_for, triangular_points
from partfrac.geometry.particles import Box, Particles
from partfrac.loading.problem import Problem
from partfrac.material.law import Matrix, StrutLaw
from partfrac.network.connectivity import prune, zero_energy_nodes
from partfrac.network.notch import crossing_struts
from partfrac.network.struts import Network, build_network
from partfrac.paper import BETA, GAMMA

BoolArray = NDArray[np.bool_]
FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Pseudo-particle radius of a truss node per unit lattice spacing: with β = 1.65 the
#: influence zones of nearest neighbours (distance h) overlap, those at √3 h do not.
TRUSS_RADIUS = 0.6 / BETA
#: Default truss spacing, mm.
TRUSS_SPACING = 3.0
#: Pivot ratio below which the beam with its pads is singular.
PIVOT_RTOL = 1e-10
#: Strength of the elastic (truss and interface) struts relative to the strongest random one.
ELASTIC_STRENGTH = 1e8


@dataclasses.dataclass(frozen=True)
class _Pad:
    name: str
    point: tuple[float, float]
    fix_x: bool
    fix_y: bool
    driven: bool


def _pads(L: float, d: float, span: float) -> list[_Pad]:
    xs = 0.5 * (L - span)
    return [
        _Pad("load_pad", (0.5 * L, d), fix_x=False, fix_y=False, driven=True),
        _Pad("left_support", (xs, 0.0), fix_x=True, fix_y=True, driven=False),
        _Pad("right_support", (L - xs, 0.0), fix_x=False, fix_y=True, driven=False),
    ]


def _pad_members(centres: FloatArray, pads: list[_Pad], width: list[float]) -> list[IntArray]:
    return [
        np.flatnonzero(np.linalg.norm(centres - np.asarray(p.point), axis=1) <= w)
        for p, w in zip(pads, width, strict=True)
    ]


def _held(n: int, members: list[IntArray]) -> BoolArray:
    held = np.zeros((n, 2), dtype=bool)
    for nodes in members:
        held[nodes] = True
    return held


def pad_transform(
    centres: FloatArray, pads: list[_Pad], members: list[IntArray]
) -> tuple[sp.csr_matrix, FloatArray, IntArray]:
    """``T`` and ``g`` of the rigid pads (module doc) and the pad DOFs (sorted)."""
    n = centres.shape[0]
    n_dof = 2 * n
    on_pad = np.zeros(n_dof, dtype=bool)
    for nodes in members:
        on_pad[2 * nodes] = True
        on_pad[2 * nodes + 1] = True
    free = np.flatnonzero(~on_pad)
    rows = [free]
    cols = [np.arange(free.size)]
    vals = [np.ones(free.size)]
    g = np.zeros(n_dof)
    col = free.size
    for pad, nodes in zip(pads, members, strict=True):
        xp, yp = pad.point
        dx, dy = centres[nodes, 0] - xp, centres[nodes, 1] - yp
        if not pad.fix_x:  # horizontal translation a
            rows.append(2 * nodes)
            cols.append(np.full(nodes.size, col))
            vals.append(np.ones(nodes.size))
            col += 1
        if not pad.fix_y and not pad.driven:  # vertical translation b (unused by the defaults)
            rows.append(2 * nodes + 1)
            cols.append(np.full(nodes.size, col))
            vals.append(np.ones(nodes.size))
            col += 1
        if nodes.size > 1:  # rotation θ about the pad's point
            rows += [2 * nodes, 2 * nodes + 1]
            cols += [np.full(nodes.size, col), np.full(nodes.size, col)]
            vals += [-dy, dx]
            col += 1
        if pad.driven:
            g[2 * nodes + 1] = -1.0
    T = sp.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n_dof, col)
    )
    return T, g, np.flatnonzero(on_pad).astype(np.int64)


def _with_interface(
    net: Network, is_truss: BoolArray, h: float, region: tuple[float, float]
) -> Network:
    """``net`` with interface struts between the truss and the random region, whatever the
    gaps along the region's edges: each truss node within ``2 h`` of an edge is joined to its
    3 nearest random particles, and each random particle within ``2 h + r`` of an edge to its
    2 nearest truss nodes (influence zones alone join too few where a large particle left a
    gap)."""
    from scipy.spatial import cKDTree

    c, r = net.particles.centres, net.particles.radii
    tn, pn = np.flatnonzero(is_truss), np.flatnonzero(~is_truss)
    edge_dist = np.minimum(np.abs(c[:, 0] - region[0]), np.abs(c[:, 0] - region[1]))
    near_t = tn[edge_dist[tn] <= 2.0 * h]
    near_p = pn[edge_dist[pn] <= 2.0 * h + r[pn]]
    pairs = [net.pairs]
    if near_t.size and pn.size:
        k = min(3, pn.size)
        _, idx = cKDTree(c[pn]).query(c[near_t], k=k)
        pairs.append(np.column_stack([np.repeat(near_t, k), pn[np.asarray(idx).reshape(-1)]]))
    if near_p.size and tn.size:
        k = min(2, tn.size)
        _, idx = cKDTree(c[tn]).query(c[near_p], k=k)
        pairs.append(np.column_stack([np.repeat(near_p, k), tn[np.asarray(idx).reshape(-1)]]))
    allp = np.sort(np.concatenate(pairs), axis=1)
    return dataclasses.replace(net, pairs=np.unique(allp, axis=0))


def _truss_nodes(L: float, d: float, region: tuple[float, float], spacing: float) -> FloatArray:
    """Truss nodes right of the region (from its edge outward) and their mirror image."""
    x1, x2 = region
    parts = []
    if L - x2 > 0.5 * spacing:
        right = triangular_points(x2, L, d, spacing)
        parts.append(right)
        # mirror about the beam's centre: the left end is the right end's image
        parts.append(np.column_stack([L - right[:, 0], right[:, 1]]))
    return np.concatenate(parts) if parts else np.zeros((0, 2))


def three_point_bend(
    particles: Particles,
    material: Matrix | None = None,
    *,
    span: float | None = None,
    notch_depth: float | None = None,
    pad_width: float | None = None,
    region: tuple[float, float] | None = None,
    truss_spacing: float | None = None,
    truss_modulus: float | None = None,
    beta: float = BETA,
    gamma: float = GAMMA,
    thickness: float = 1.0,
) -> Problem:
    """A notched three-point-bend beam (module doc).

    Parameters
    ----------
    particles
        Random particles (mm) in the beam's box ``L × d``, or in the random region only
        (hybrid beams: their centres must lie within ``region``).
    material
        Matrix and particle properties (default: the paper's).
    span
        Support span S, mm (default ``8 d / 3``).
    notch_depth
        Notch depth a₀ from the bottom face at mid-span, mm (default ``d / 6``; 0: unnotched).
    pad_width
        Radius w around each pad's point within which nodes belong to the pad, mm
        (default β · r_max).
    region
        ``(x1, x2)`` of the random region in mm for a hybrid beam: outside it a regular
        elastic truss (default None: random particles everywhere).
    truss_spacing
        Truss spacing h in mm (default 3 mm: d_a / 4 for the paper's gradation).
    truss_modulus
        Young's modulus of the truss, MPa (default: measured on the random region).
    beta, gamma, thickness
        Influence-zone factor, particle-segment factor (dimensionless) and thickness b (mm).
    """
    material = Matrix() if material is None else material
    if particles.dim != 2:
        raise ValueError(f"particles: expected a 2D particle system, got dim={particles.dim}")
    L, d = particles.box.length, particles.box.depth
    S = 8.0 * d / 3.0 if span is None else float(span)
    if not (np.isfinite(S) and 0 < S <= L):
        raise ValueError(f"span: expected a span in (0, L = {L:g}] mm, got {span!r}")
    a0 = d / 6.0 if notch_depth is None else float(notch_depth)
    if not (np.isfinite(a0) and 0 <= a0 < d):
        raise ValueError(
            f"notch_depth: expected a depth in [0, d = {d:g}) mm (shallower than the beam), "
            f"got {notch_depth!r}"
        )
    if particles.n_particles < 2:
        raise ValueError(
            f"particles: expected at least 2 particles in the beam (a strut joins two), got "
            f"{particles.n_particles}"
        )
    r_max = float(particles.radii.max())
    w = beta * r_max if pad_width is None else float(pad_width)
    if not (np.isfinite(w) and 0 < w < 0.25 * S):
        if pad_width is None:  # the default: the user gave beta (or a short span)
            head = "span" if beta == BETA else "beta"  # the one the caller changed
            raise ValueError(
                f"{head}: the default pad width beta r_max = {beta!r} x {r_max:g} mm = {w:g} mm "
                f"is not below S/4 = {0.25 * S:g} mm; expected a longer span, a smaller beta "
                "or a pad width"
            )
        raise ValueError(f"pad_width: expected a radius in (0, S/4 = {0.25 * S:g}) mm, got {w!r}")

    pts = particles
    is_truss = np.zeros(particles.n_particles, dtype=bool)
    h = 0.0
    if region is not None:
        x1, x2 = (float(region[0]), float(region[1]))
        if not (0 <= x1 < x2 <= L):
            raise ValueError(f"region: expected 0 <= x1 < x2 <= L = {L:g} mm, got {region!r}")
        c = particles.centres
        outside = np.flatnonzero((c[:, 0] < x1) | (c[:, 0] > x2))
        if outside.size:
            raise ValueError(
                f"particles: expected every centre within the random region {region!r} mm, "
                f"got {outside.size} outside (first at row {outside[0]})"
            )
        spacing = TRUSS_SPACING if truss_spacing is None else float(truss_spacing)
        h, _ = row_spacing_for(d, spacing)
        nodes = _truss_nodes(L, d, (x1, x2), spacing)
        if nodes.shape[0]:
            rho = TRUSS_RADIUS * h
            pts = Particles(
                np.concatenate([particles.centres, nodes]),
                np.concatenate([particles.radii, np.full(nodes.shape[0], rho)]),
                Box(np.array([L, d])),
            )
            is_truss = np.concatenate(
                [np.zeros(particles.n_particles, dtype=bool), np.ones(nodes.shape[0], dtype=bool)]
            )
    pads = _pads(L, d, S)
    full = build_network(pts, beta=beta, gamma=gamma, thickness=thickness)
    if is_truss.any():
        full = _with_interface(full, is_truss, h, (x1, x2))
    cut = crossing_struts(full, 0.5 * L, a0)
    n_severed = int(cut.sum())
    net = full.subset_struts(~cut)
    truss_of = is_truss  # per node of ``net`` (original numbering for now)

    E_truss = truss_modulus
    if region is not None and truss_of.any() and E_truss is None:
        E_truss = _measured_modulus(particles, material, beta, gamma, thickness)

    radii = [w] * len(pads)
    n_grown = 0
    for _ in range(2 * full.n_nodes + 2):
        members = _pad_members(net.particles.centres, pads, radii)
        keep = prune(net, _held(net.n_nodes, members))
        net = net.subset_nodes(keep)
        truss_of = truss_of[keep]
        members = _pad_members(net.particles.centres, pads, radii)
        empty = [p.name for p, m in zip(pads, members, strict=True) if m.size == 0]
        if empty:
            if pad_width is None:  # the default width: the particles are what was given
                raise ValueError(
                    f"particles: expected particles joined to the others within the default "
                    f"pad width beta r_max = {w:g} mm of the {empty[0]}, got none; give a "
                    "wider pad width or particles reaching the load and support points"
                )
            raise ValueError(
                f"pad_width: no connected node lies within {w:g} mm of the {empty[0]}; "
                "widen the pads"
            )
        law = _law(net, material, truss_of, h, thickness, E_truss)
        mech = zero_energy_nodes(net, _held(net.n_nodes, members), law.S)
        if mech.any():
            net = net.subset_nodes(~mech)
            truss_of = truss_of[~mech]
            continue
        # a zero-energy mode through the pads' own motion (a pad whose few nodes let it
        # rotate or slide against the beam): a pad takes in its next nearest node, the one
        # whose growth helps most
        T, g, pad_dofs = pad_transform(net.particles.centres, pads, members)
        if _pivot_ratio(net, law, T, g) >= PIVOT_RTOL:
            break
        trials = []
        for k, pad in enumerate(pads):
            dist = np.linalg.norm(net.particles.centres - np.asarray(pad.point), axis=1)
            grown = list(radii)
            grown[k] = float(np.min(dist[dist > radii[k]])) * (1 + 1e-12)
            Tk, gk, _ = pad_transform(
                net.particles.centres, pads, _pad_members(net.particles.centres, pads, grown)
            )
            trials.append((_pivot_ratio(net, law, Tk, gk), grown))
        radii = max(trials, key=lambda t: t[0])[1]
        n_grown += 1
    else:  # pragma: no cover - each pass removes a node or grows a pad
        raise RuntimeError("particles: could not remove the zero-energy modes of the network")
    c = net.particles.centres
    removed = np.setdiff1d(np.arange(pts.n_particles), net.node_ids)
    removed_real = removed[removed < particles.n_particles]
    near = np.abs(particles.centres[removed_real, 0] - 0.5 * L) <= beta * 2 * r_max
    gauges = {"cmod": _cmod_gauge(c, 0.5 * L, max(a0, 0.5 * d / 6.0), truss_of)}
    node_sets = {p.name: m.astype(np.int64) for p, m in zip(pads, members, strict=True)}
    node_sets["truss"] = np.flatnonzero(truss_of).astype(np.int64)
    return Problem(
        network=net,
        law=law,
        prescribed=pad_dofs,
        pattern=g[pad_dofs],
        node_sets=node_sets,
        n_removed=int(removed_real.size),
        removed_ids=removed_real.astype(np.int64),
        n_particles_total=particles.n_particles,
        description={
            "test": "bend",
            "depth": d,
            "length": L,
            "span": S,
            "notch_depth": a0,
            "overhang": 0.5 * (L - S),
            "pad_width": w,
            "beta": beta,
            "gamma": gamma,
            "thickness": thickness,
            "n_severed": n_severed,
            "n_removed_near_notch": int(near.sum()),
            "n_pad_nodes_added": n_grown,
            "hybrid": bool(truss_of.any()),
            "region": list(region) if region is not None else [0.0, L],
            "truss_spacing": h if truss_of.any() else None,
            "truss_modulus": E_truss if truss_of.any() else None,
            "n_truss_nodes": int(truss_of.sum()),
        },
        transform=T,
        drive=g,
        gauges=gauges,
    )


def _law(
    net: Network,
    material: Matrix,
    truss_of: BoolArray,
    h: float,
    thickness: float,
    E_truss: float | None,
) -> StrutLaw:
    law = StrutLaw.from_segments(net.L_i, net.L_j, net.L_m, net.area, material)
    ends = truss_of[net.pairs]
    elastic = ends.any(axis=1)
    if not elastic.any():
        return law
    both = ends.all(axis=1)
    S = law.S.copy()
    if E_truss is not None:
        # triangular truss (any spacing): E = 2 k / (√3 b)  ⇒  k = √3 E b / 2
        S[both] = 0.5 * np.sqrt(3.0) * E_truss * thickness
    P_big = ELASTIC_STRENGTH * float(law.P_t[~elastic].max() if (~elastic).any() else 1.0)
    P_t = np.where(elastic, P_big, law.P_t)
    d_p = P_t / S
    d_f = np.where(elastic, 2.0 * d_p, law.d_f)
    k_s = np.where(elastic, -P_t / (d_f - d_p), law.k_s)
    return dataclasses.replace(
        law,
        S=S,
        P_t=P_t,
        d_p=d_p,
        d_f=d_f,
        k_s=k_s,
        snapback=np.where(elastic, False, law.snapback),
        elastic=np.asarray(elastic, dtype=bool),
    )


def _measured_modulus(
    particles: Particles, material: Matrix, beta: float, gamma: float, thickness: float
) -> float:
    """Young's modulus of the random region (MPa): one elastic solve of it in direct tension
    between rigid grips (its own box: the region's width × d)."""
    from partfrac.loading.tension import direct_tension

    c = particles.centres
    x1 = float(c[:, 0].min() - particles.radii[np.argmin(c[:, 0])])
    x2 = float(c[:, 0].max() + particles.radii[np.argmax(c[:, 0])])
    d = particles.box.depth
    moved = Particles(c - np.array([x1, 0.0]), particles.radii, Box(np.array([x2 - x1, d])))
    prob = direct_tension(moved, material, beta=beta, gamma=gamma, thickness=thickness)
    return _tension_modulus(prob, x2 - x1, d, thickness)


def _tension_modulus(prob: Problem, length: float, depth: float, thickness: float) -> float:
    from scipy.sparse.linalg import spsolve

    B = prob.network.B.tocsr()
    K = (B.T @ sp.diags(prob.law.S) @ B).tocsr()
    T, g = prob.T, prob.g
    Kqq = (T.T @ K @ T).tocsc()
    q = spsolve(Kqq, -(T.T @ (K @ g)))
    u = T @ q + g
    P = prob.load(K @ u)
    # ε_x from the slope of u_x over the nodes of the middle half (away from the grips, which
    # stiffen a short block), σ = P / (b d)
    x = prob.network.particles.centres[:, 0]
    mid = (x >= 0.25 * length) & (x <= 0.75 * length)
    ux = u.reshape(-1, prob.network.dim)[:, 0]
    eps = float(np.polyfit(x[mid], ux[mid], 1)[0])
    return float(P / (thickness * depth) / eps)


def _cmod_gauge(c: FloatArray, x0: float, size: float, truss_of: BoolArray) -> FloatArray:
    """``h`` with ``hᵀ u`` = the crack-mouth opening: mean u_x of the nodes within ``size`` of
    the mouth on the right of the notch minus that on the left (the nearest node on a side
    with none in range)."""
    n = c.shape[0]
    h = np.zeros(2 * n)
    dist = np.hypot(c[:, 0] - x0, c[:, 1])
    for side in (-1.0, 1.0):
        on_side = (np.sign(c[:, 0] - x0) == side) & ~truss_of
        sel = np.flatnonzero(on_side & (dist <= size))
        if sel.size == 0:
            cand = np.flatnonzero(on_side)
            sel = cand[[int(np.argmin(dist[cand]))]]
        h[2 * sel] = side / sel.size
    return h


def _pivot_ratio(net: Network, law: StrutLaw, T: sp.csr_matrix, g: FloatArray) -> float:
    """Smallest over largest pivot of ``[T g]ᵀ K [T g]``: the beam with the load pad free too
    (0 when the load would meet no resistance: a zero-energy mode through the pads)."""
    from scipy.sparse.linalg import splu

    B = net.B.tocsr()
    Tg = sp.hstack([T, sp.csr_matrix(g[:, None])]).tocsr()
    Kx = (Tg.T @ (B.T @ sp.diags(law.S) @ B) @ Tg).tocsc()
    try:
        lu = splu(
            Kx, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True}
        )
    except RuntimeError:  # an exactly zero pivot
        return 0.0
    piv = np.abs(lu.U.diagonal())
    return float(piv.min() / piv.max())

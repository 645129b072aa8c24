"""Direct tension between rigid grips (SPEC §4)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from partfrac.geometry.particles import Particles
from partfrac.loading.problem import Problem
from partfrac.material.law import Matrix, StrutLaw
from partfrac.network.connectivity import prune, zero_energy_nodes
from partfrac.network.struts import Network, build_network
from partfrac.paper import BETA, GAMMA

BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]


def _grip_sets(net: Network, width: float) -> tuple[BoolArray, BoolArray]:
    x = net.particles.centres[:, 0]
    L = net.particles.box.length
    return x <= width, x >= L - width


#: A pin's node must be tied to the body in its transverse directions (:func:`_anchored`):
#: the smallest eigenvalue of ``Σ t tᵀ`` over its struts to well-connected neighbours (``t``
#: the transverse components of the struts' unit directions) at least this.
PIN_SPAN_MIN = 0.05


def _anchored(net: Network) -> BoolArray:
    """The nodes whose transverse displacements their struts tie to the body: at least
    ``dim − 1`` struts (a grip node's longitudinal DOF is held, ``dim − 1`` are left) to
    neighbours with at least ``dim`` struts each, whose transverse direction components span
    the transverse plane (3D) or line (2D): ``λ_min(Σ t tᵀ) ≥`` :data:`PIN_SPAN_MIN`.

    A pin on a node that is not tied so does not hold the rigid mode it is meant to hold:
    in 3D 2A seed 0 the pin against the rotation about x sat on a corner node with two
    struts, one of them to a node with two struts, and the node slid transversely while the
    whole specimen turned (a zero eigenvalue, 10⁻¹⁹ of the largest diagonal entry, in the
    free stiffness). A neighbour with fewer struts than DOFs can follow the pin
    node; one with ``dim`` or more is taken as part of the body."""
    d = net.dim
    deg = net.degree
    t = net.direction[:, 1:]
    outer = t[:, :, None] * t[:, None, :]
    gram = np.zeros((net.n_nodes, d - 1, d - 1))
    count = np.zeros(net.n_nodes, dtype=np.int64)
    for end, other in ((net.pairs[:, 0], net.pairs[:, 1]), (net.pairs[:, 1], net.pairs[:, 0])):
        good = deg[other] >= d
        np.add.at(gram, end[good], outer[good])
        count += np.bincount(end[good], minlength=net.n_nodes)
    span = np.linalg.eigvalsh(gram)[:, 0]
    return (count >= d - 1) & (span >= PIN_SPAN_MIN)


def _pins(net: Network, left: BoolArray, right: BoolArray) -> tuple[IntArray, IntArray]:
    """Nodes and axes of the transverse pins that remove the rigid modes the grips leave.

    The grips hold every grip node longitudinally, which removes the translation along x and
    the rotations about the transverse axes. Left are the transverse translations and, in 3D,
    the rotation about x:

    * 2D: the left-grip node nearest mid-depth, held in y;
    * 3D: the left-grip node A nearest the centre of the face, held in y and z, and a second
      grip node B (left grip; the right grip if A is alone) with the largest transverse lever
      arm ``max(|Δy|, |Δz|)`` from A, held in z if ``|Δy| ≥ |Δz|``, else in y: the rotation
      about x moves B by ``θ (−Δz, Δy)``, so the held component is the one the rotation moves
      most.

    Both are chosen among the grip nodes whose struts tie them to the body
    (:func:`_anchored`), and among all grip nodes only where none is.

    Three (3D) or one (2D) constraints for as many rigid modes: the supports are statically
    determinate, and since the grip reactions are longitudinal their reactions are zero.

    Returns
    -------
    nodes, axes
        ``(k,)`` node indices and ``(k,)`` axes (1 = y, 2 = z) of the held DOFs.
    """
    c = net.particles.centres
    box = net.particles.box
    anchored = _anchored(net)

    def tied(nodes: BoolArray) -> IntArray:
        out = np.flatnonzero(nodes & anchored)
        return out if out.size else np.flatnonzero(nodes)

    cand = tied(left)
    mid = 0.5 * box.lengths[1:]
    a = int(cand[np.argmin(np.sum((c[cand, 1:] - mid) ** 2, axis=1))])
    if net.dim == 2:
        return np.array([a], dtype=np.int64), np.array([1], dtype=np.int64)
    others = cand[cand != a]
    if others.size == 0:
        others = tied(right)
    arm = np.abs(c[others, 1:] - c[a, 1:])
    b = int(others[np.argmax(arm.max(axis=1))])
    dy, dz = np.abs(c[b, 1:] - c[a, 1:])
    axis_b = 2 if dy >= dz else 1
    return np.array([a, a, b], dtype=np.int64), np.array([1, 2, axis_b], dtype=np.int64)


def _held(net: Network, width: float, pins: tuple[IntArray, IntArray] | None) -> BoolArray:
    left, right = _grip_sets(net, width)
    held = np.zeros((net.n_nodes, net.dim), dtype=bool)
    held[left | right, 0] = True
    if pins is not None:
        held[pins[0], pins[1]] = True
    return held


# Zero-energy modes left after pruning are located by their null vectors, the node that
# moves most in each (``zero_energy_nodes``), in 2D and 3D. The earlier 2D rule (the node of
# each near-zero SuperLU pivot) named a well-connected particle wherever SuperLU had pivoted
# rows (1A and 2A seed 2 each lost one with 8 struts); in 3D it removed 2137 particles in 180
# passes on 2A against 1477 in 3.


def direct_tension(
    particles: Particles,
    material: Matrix | None = None,
    *,
    beta: float = BETA,
    gamma: float = GAMMA,
    thickness: float = 1.0,
    grip_width: float | None = None,
    gauge: tuple[float, float] | None = None,
) -> Problem:
    """An unnotched direct-tension specimen between rigid grips, 2D or 3D.

    Every particle whose centre lies within ``grip_width`` of the face x = 0 has its
    longitudinal displacement held at 0; within ``grip_width`` of x = L it is driven to u.
    Transverse displacements are free but for the pins against rigid motion: in 2D one
    left-grip node near mid-depth held in y; in 3D one left-grip node near the centre of the
    face held in y and z and a second grip node far from it held in one transverse direction
    (against the rotation about x; see :func:`_pins`). The load P is the sum of the
    longitudinal reactions at x = L.

    Parameters
    ----------
    particles
        The particle system (mm): circles in an L × d box (2D) or spheres in an L × d × d
        box (3D); x is the loaded direction.
    material
        Matrix and particle properties (defaults: the paper's).
    beta, gamma
        Influence-zone and particle-segment factors (dimensionless).
    thickness
        Specimen thickness b, mm (2D cross-sections; unused in 3D).
    grip_width
        Width w of each grip band, mm; default β · r_max (9.9 mm for the paper's gradation).
    gauge
        ``(x_a, x_b)`` in mm: adds a gauge ``opening`` (mm), the mean longitudinal
        displacement of the nodes within r_max of the plane x = x_b minus that of the nodes
        within r_max of x = x_a (the nearest node where none is that close): the elongation
        of the segment, usable as the control (``control="opening"``: it follows the path
        through snapbacks as long as the crack forms between the two planes). Default: none.
    """
    material = Matrix() if material is None else material
    if particles.n_particles < 2:
        raise ValueError(
            f"particles: expected at least 2 particles (a strut joins two), got "
            f"{particles.n_particles}"
        )
    r_max = float(particles.radii.max())
    width = beta * r_max if grip_width is None else float(grip_width)
    L = particles.box.length
    if not (np.isfinite(width) and 0.0 < width < 0.5 * L):
        if grip_width is None:  # the default: the user gave beta (or the particles)
            head = "length" if beta == BETA else "beta"  # the one the caller changed
            raise ValueError(
                f"{head}: the default grip width beta r_max = {beta!r} x {r_max:g} mm = "
                f"{width:g} mm is not below L/2 = {0.5 * L:g} mm; expected a longer specimen, "
                "a smaller beta or a grip width"
            )
        raise ValueError(
            f"grip_width: expected a width in (0, L/2 = {0.5 * L:g}) mm, got {width!r}"
        )
    if gauge is not None:
        xa, xb = (float(gauge[0]), float(gauge[1]))
        if not (np.isfinite(xa) and np.isfinite(xb) and 0.0 <= xa < xb <= L):
            raise ValueError(
                f"gauge: expected two positions 0 <= x_a < x_b <= L = {L:g} mm, got {gauge!r}"
            )

    full = build_network(particles, beta=beta, gamma=gamma, thickness=thickness)
    net = full
    for _ in range(full.n_nodes + 1):
        keep = prune(net, _held(net, width, None))
        net = net.subset_nodes(keep)
        left, right = _grip_sets(net, width)
        if not left.any() or not right.any():
            end = "x = 0" if not left.any() else "x = L"
            if grip_width is None:  # the default width: the particles are what was given
                raise ValueError(
                    f"particles: expected particles joined to the others within the default "
                    f"grip width beta r_max = {width:g} mm of both ends, got none at {end}; "
                    "give a wider grip width or particles reaching the ends"
                )
            raise ValueError(
                f"grip_width: no connected particle lies within {width:g} mm of {end}; "
                "widen the grips"
            )
        pins = _pins(net, left, right)
        law = StrutLaw.from_segments(net.L_i, net.L_j, net.L_m, net.area, material)
        mech = zero_energy_nodes(net, _held(net, width, pins), law.S)
        if not mech.any():
            break
        net = net.subset_nodes(~mech)
    else:  # pragma: no cover - the loop always removes at least one node per pass
        raise RuntimeError("particles: could not remove the zero-energy modes of the network")

    left, right = _grip_sets(net, width)
    pin_nodes, pin_axes = _pins(net, left, right)
    d = net.dim
    left_idx, right_idx = np.flatnonzero(left), np.flatnonzero(right)
    prescribed = np.concatenate([d * left_idx, d * right_idx, d * pin_nodes + pin_axes])
    prescribed = prescribed.astype(np.int64)
    pattern = np.concatenate(
        [np.zeros(left_idx.size), np.ones(right_idx.size), np.zeros(pin_nodes.size)]
    )
    order = np.argsort(prescribed)
    removed = np.setdiff1d(np.arange(particles.n_particles), net.node_ids)
    gauges = {} if gauge is None else {"opening": _gauge_vector(net, gauge, r_max)}
    return Problem(
        network=net,
        law=law,
        prescribed=prescribed[order],
        pattern=pattern[order],
        node_sets={
            "left_grip": left_idx,
            "right_grip": right_idx,
            "pin": np.unique(pin_nodes),
        },
        n_removed=int(removed.size),
        removed_ids=removed.astype(np.int64),
        n_particles_total=particles.n_particles,
        description={
            "test": "tension",
            "grip_width": width,
            "beta": beta,
            "gamma": gamma,
            "thickness": thickness,
            "length": L,
            "depth": particles.box.depth,
            "gauge": None if gauge is None else [float(gauge[0]), float(gauge[1])],
        },
        gauges=gauges,
    )


def _gauge_vector(net: Network, gauge: tuple[float, float], band: float) -> NDArray[np.float64]:
    """``h`` of the gauge ``opening`` (see :func:`direct_tension`)."""
    x = net.particles.centres[:, 0]
    h = np.zeros(net.n_dof)
    for plane, sign in ((float(gauge[0]), -1.0), (float(gauge[1]), 1.0)):
        dist = np.abs(x - plane)
        sel = np.flatnonzero(dist <= band)
        if sel.size == 0:
            sel = np.array([int(np.argmin(dist))])
        h[net.dim * sel] += sign / sel.size
    return h

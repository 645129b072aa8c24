"""Direct tension between rigid grips (SPEC §4)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from partfrac.geometry.particles import Particles
from partfrac.loading.problem import Problem
from partfrac.material.law import Matrix, StrutLaw
from partfrac.network.connectivity import mechanism_nodes, prune
from partfrac.network.struts import Network, build_network

BoolArray = NDArray[np.bool_]


def _grip_sets(net: Network, width: float) -> tuple[BoolArray, BoolArray]:
    x = net.particles.centres[:, 0]
    L = net.particles.box.length
    return x <= width, x >= L - width


def _pin_node(net: Network, left: BoolArray) -> int:
    """The left-grip node nearest mid-depth, held transversely against rigid motion."""
    y = net.particles.centres[:, 1]
    cand = np.flatnonzero(left)
    mid = 0.5 * net.particles.box.depth
    return int(cand[np.argmin(np.abs(y[cand] - mid))])


def _held(net: Network, width: float, pin: int | None) -> BoolArray:
    left, right = _grip_sets(net, width)
    held = np.zeros((net.n_nodes, net.dim), dtype=bool)
    held[left | right, 0] = True
    if pin is not None:
        held[pin, 1:] = True
    return held


def direct_tension(
    particles: Particles,
    material: Matrix | None = None,
    *,
    beta: float = 1.65,
    gamma: float = 0.9,
    thickness: float = 1.0,
    grip_width: float | None = None,
) -> Problem:
    """An unnotched direct-tension specimen between rigid grips.

    Every particle whose centre lies within ``grip_width`` of the face x = 0 has its
    longitudinal displacement held at 0; within ``grip_width`` of x = L it is driven to u.
    Transverse displacements are free but for one left-grip node near mid-depth (against
    rigid motion). The load P is the sum of the longitudinal reactions at x = L.

    Parameters
    ----------
    particles
        The particle system (mm).
    material
        Matrix and particle properties (defaults: the paper's).
    beta, gamma
        Influence-zone and particle-segment factors (dimensionless).
    thickness
        Specimen thickness b, mm.
    grip_width
        Width w of each grip band, mm; default β · r_max (9.9 mm for the paper's gradation).
    """
    material = Matrix() if material is None else material
    if particles.dim != 2:
        raise ValueError(f"particles: expected a 2D particle system, got dim={particles.dim}")
    r_max = float(particles.radii.max())
    width = beta * r_max if grip_width is None else float(grip_width)
    L = particles.box.length
    if not (np.isfinite(width) and 0.0 < width < 0.5 * L):
        raise ValueError(
            f"grip_width: expected a width in (0, L/2 = {0.5 * L:g}) mm, got {width!r}"
        )

    full = build_network(particles, beta=beta, gamma=gamma, thickness=thickness)
    net = full
    for _ in range(full.n_nodes + 1):
        keep = prune(net, _held(net, width, None))
        net = net.subset_nodes(keep)
        left, right = _grip_sets(net, width)
        if not left.any() or not right.any():
            raise ValueError(
                f"grip_width: no connected particle lies within {width:g} mm of "
                f"{'x = 0' if not left.any() else 'x = L'}; widen the grips"
            )
        pin = _pin_node(net, left)
        law = StrutLaw.from_segments(net.L_i, net.L_j, net.L_m, net.area, material)
        mech = mechanism_nodes(net, _held(net, width, pin), law.S)
        if not mech.any():
            break
        net = net.subset_nodes(~mech)
    else:  # pragma: no cover - the loop always removes at least one node per pass
        raise RuntimeError("particles: could not remove the zero-energy modes of the network")

    left, right = _grip_sets(net, width)
    pin = _pin_node(net, left)
    d = net.dim
    left_idx, right_idx = np.flatnonzero(left), np.flatnonzero(right)
    prescribed = np.concatenate([d * left_idx, d * right_idx, [d * pin + 1]]).astype(np.int64)
    pattern = np.concatenate([np.zeros(left_idx.size), np.ones(right_idx.size), [0.0]])
    order = np.argsort(prescribed)
    removed = np.setdiff1d(np.arange(particles.n_particles), net.node_ids)
    return Problem(
        network=net,
        law=law,
        prescribed=prescribed[order],
        pattern=pattern[order],
        node_sets={
            "left_grip": left_idx,
            "right_grip": right_idx,
            "pin": np.array([pin], dtype=np.int64),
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
        },
    )

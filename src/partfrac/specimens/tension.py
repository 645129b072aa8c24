"""Ready-made direct-tension specimens: the paper's 1A–3A, or your own particles."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from partfrac.geometry import Box, Particles, pack_random, paper_box, paper_gradation
from partfrac.loading.problem import Problem
from partfrac.loading.tension import direct_tension as _direct_tension
from partfrac.material.law import Matrix


@dataclass(frozen=True)
class Specimen:
    """A specimen ready to run: its particles, the loaded problem, and how it was made."""

    name: str
    particles: Particles
    problem: Problem
    parameters: dict[str, Any] = field(default_factory=dict)


def direct_tension(
    specimen: str | None = "1A",
    *,
    seed: int | np.random.Generator | None = 0,
    particles: Particles | None = None,
    depth: float | None = None,
    length: float | None = None,
    G_f: float = 0.024,
    f_t: float = 3.0,
    E_m: float = 30000.0,
    E_a: float | None = None,
    unloading: str = "parallel",
    beta: float = 1.65,
    gamma: float = 0.9,
    thickness: float = 1.0,
    grip_width: float | None = None,
) -> Specimen:
    """A direct-tension specimen (SPEC §4).

    Parameters
    ----------
    specimen
        A paper specimen name (``1A``–``1D``, ``2A``, ``2B``, ``3A``: Table 1 gradation, depth d
        and L = 8d/3), used when ``particles`` is None.
    seed
        Seed (or Generator) of the random packing.
    particles
        Your own particles (mm) instead of a generated paper specimen.
    depth, length
        Specimen depth d and length L in mm for ``particles`` (default: their box).
    G_f
        Fracture energy of the matrix layer, N/mm.
    f_t
        Tensile strength of the matrix, MPa.
    E_m
        Young's modulus of the matrix, MPa.
    E_a
        Young's modulus of the particles, MPa (default 6 E_m).
    unloading
        ``parallel`` (paper) or ``secant``.
    beta, gamma
        Influence-zone and particle-segment factors.
    thickness
        Thickness b, mm.
    grip_width
        Grip band width w, mm (default β · r_max).
    """
    E_a = 6.0 * E_m if E_a is None else E_a
    material = Matrix(G_f=G_f, f_t=f_t, E_m=E_m, E_a=E_a, unloading=unloading)
    if particles is None:
        if specimen is None:
            raise ValueError("specimen: expected a paper specimen name or particles, got neither")
        box = paper_box(specimen)
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        particles = pack_random(box, paper_gradation(specimen), rng)
        name = specimen.upper()
    else:
        name = specimen or "custom"
        if depth is not None or length is not None:
            L = particles.box.length if length is None else float(length)
            d = particles.box.depth if depth is None else float(depth)
            particles = Particles(particles.centres, particles.radii, Box(np.array([L, d])))
            outside = np.flatnonzero(
                (particles.centres - particles.radii[:, None] < -1e-9).any(axis=1)
                | (particles.centres + particles.radii[:, None] > np.array([L, d]) + 1e-9).any(
                    axis=1
                )
            )
            if outside.size:
                raise ValueError(
                    f"depth/length: particles {outside[:10].tolist()} lie outside the "
                    f"{L:g} × {d:g} mm specimen"
                )
    problem = _direct_tension(
        particles, material, beta=beta, gamma=gamma, thickness=thickness, grip_width=grip_width
    )
    params: dict[str, Any] = {
        "test": "tension",
        "specimen": name,
        "seed": seed if isinstance(seed, int | None) else "generator",
        "depth": particles.box.depth,
        "length": particles.box.length,
        "G_f": G_f,
        "f_t": f_t,
        "E_m": E_m,
        "E_a": E_a,
        "unloading": unloading,
        "beta": beta,
        "gamma": gamma,
        "thickness": thickness,
        "grip_width": problem.description["grip_width"],
    }
    return Specimen(name=name, particles=particles, problem=problem, parameters=params)

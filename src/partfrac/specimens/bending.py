"""Ready-made notched three-point-bend beams: the paper's d = 36, 72, 144 mm and property sets.

Decisions where the paper is silent (documented defaults, all configurable):

* gradation: the paper's five classes (12, 8, 5, 3, 1 mm) at the area fractions of its
  largest tension specimen 3A (7.98, 24.0, 8.34, 14.0, 0.80 %), counts rounded from the area
  of the beam; the whole beam is packed, and a hybrid keeps the particles lying wholly inside
  its random region (a region packed in its own box would be denser inside, see below);
* overhang beyond each support: ``d / 12`` (3 mm for d = 36), so that the beam length is
  ``L = S + d / 6`` and the geometry stays similar across sizes;
* hybrid: random particles only in a central region of width 8 d_a = 96 mm, the rest a regular
  elastic truss (SPEC §4), on when the span exceeds the region (d = 72, 144); for d = 36 the
  region covers the span, as in the paper, and the whole beam is random.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from partfrac.geometry import Box, Particles, pack_random, paper_box, paper_gradation
from partfrac.geometry.gradation import Gradation
from partfrac.geometry.packing import PackingError
from partfrac.loading.bending import three_point_bend as _three_point_bend
from partfrac.material.law import Matrix
from partfrac.paper import AGGREGATE_TO_MATRIX, BETA, E_M, F_T, G_F, GAMMA, PROPERTY_SETS
from partfrac.specimens.tension import Specimen
from partfrac.validation import check_seed_argument

# PROPERTY_SETS (G_f N/mm, f_t MPa) is that of :mod:`partfrac.paper`.
#: Width of the random region of hybrid beams, mm (8 d_a).
REGION_WIDTH = 96.0


def beam_gradation(box: Box) -> Gradation:
    """The paper's classes at specimen 3A's area fractions, counted for ``box``."""
    ref = paper_gradation("3A")
    return Gradation.from_fractions(ref.diameters, ref.fractions(paper_box("3A")), box)


def beam_counts(
    depth: float = 36.0,
    *,
    span: float | None = None,
    overhang: float | None = None,
    hybrid: bool | None = None,
    region_width: float = REGION_WIDTH,
    truss_spacing: float | None = None,
    n_particles: int | None = None,
) -> tuple[float, float, float]:
    """How large the beam of :func:`three_point_bend` with these arguments is, counted
    without packing anything (for :func:`partfrac.geometry.work_estimate.estimate_work`).

    Parameters
    ----------
    depth, span, overhang, hybrid, region_width, truss_spacing
        As for :func:`three_point_bend` (mm); invalid values give rough counts (the builder
        reports them).
    n_particles
        Particles of a particle file instead of the packing of the whole beam.

    Returns
    -------
    tuple
        ``(packed, kept, truss)``: particles packed (the whole beam), particles kept (those
        of the random region, in proportion to its width) and truss nodes.
    """
    from partfrac.geometry.lattice import triangular_count
    from partfrac.loading.bending import TRUSS_SPACING

    d = float(depth)
    S = 8.0 * d / 3.0 if span is None else float(span)
    o = d / 12.0 if overhang is None else float(overhang)
    L = S + 2.0 * o
    if not all(np.isfinite(v) and v > 0 for v in (d, L)):
        return 0.0, 0.0, 0.0
    if n_particles is None:
        packed = float(beam_gradation(Box(np.array([L, d]))).n_particles)
    else:
        packed = float(n_particles)
    use_hybrid = (S > region_width) if hybrid is None else bool(hybrid)
    if not use_hybrid:
        return packed, packed, 0.0
    width = min(float(region_width), L)
    x2 = 0.5 * (L + width)
    spacing = TRUSS_SPACING if truss_spacing is None else float(truss_spacing)
    truss = 0.0
    if L - x2 > 0.5 * spacing:
        truss = 2.0 * triangular_count(x2, L, d, spacing)
    kept = packed if n_particles is not None else packed * width / L
    return packed, kept, truss


def three_point_bend(
    depth: float = 36.0,
    *,
    props: int | None = 1,
    seed: int | np.random.Generator | None = 0,
    particles: Particles | None = None,
    span: float | None = None,
    overhang: float | None = None,
    notch_depth: float | None = None,
    pad_width: float | None = None,
    hybrid: bool | None = None,
    region_width: float = REGION_WIDTH,
    truss_spacing: float | None = None,
    G_f: float | None = None,
    f_t: float | None = None,
    E_m: float = E_M,
    E_a: float | None = None,
    unloading: str = "parallel",
    beta: float = BETA,
    gamma: float = GAMMA,
    thickness: float = 1.0,
) -> Specimen:
    """A notched three-point-bend beam (SPEC §4; defaults in the module doc).

    Parameters
    ----------
    depth
        Beam depth d, mm (the paper: 36, 72, 144).
    props
        The paper's matrix property set 1, 2 or 3 (G_f, f_t); ``G_f``/``f_t`` override it.
    seed
        Seed (or Generator) of the random packing.
    particles
        Your own particles (mm) instead of a generated packing; their box is the beam (or,
        with ``hybrid``, their centres must lie in the central region).
    span
        Support span S, mm (default 8 d / 3).
    overhang
        Length beyond each support, mm (default d / 12).
    notch_depth
        Notch depth a₀, mm (default d / 6).
    pad_width
        Radius of the load and support pads, mm (default β · r_max).
    hybrid
        Random particles only in the central ``region_width`` (default: when the span exceeds
        it).
    region_width
        Width of the random region of a hybrid beam, mm (default 8 d_a = 96 mm).
    truss_spacing
        Spacing of the elastic truss, mm (default 3 mm).
    G_f
        Fracture energy of the matrix layer, N/mm (default: from ``props``).
    f_t
        Tensile strength of the matrix, MPa (default: from ``props``).
    E_m, E_a
        Young's moduli of matrix and particles, MPa (E_a default 6 E_m).
    unloading
        ``parallel`` (paper) or ``secant``.
    beta, gamma, thickness
        Influence-zone and particle-segment factors, thickness b (mm).
    """
    check_seed_argument(seed)
    d = float(depth)
    if not (np.isfinite(d) and d > 0):
        raise ValueError(f"depth: expected a positive beam depth in mm, got {depth!r}")
    if props is not None and props not in PROPERTY_SETS:
        raise ValueError(f"props: expected one of 1, 2, 3 (the paper's sets), got {props!r}")
    base = PROPERTY_SETS[props] if props is not None else (G_F, F_T)
    G_f = base[0] if G_f is None else float(G_f)
    f_t = base[1] if f_t is None else float(f_t)
    E_a = AGGREGATE_TO_MATRIX * E_m if E_a is None else E_a
    material = Matrix(G_f=G_f, f_t=f_t, E_m=E_m, E_a=E_a, unloading=unloading)
    S = 8.0 * d / 3.0 if span is None else float(span)
    o = d / 12.0 if overhang is None else float(overhang)
    if not (np.isfinite(o) and o >= 0):
        raise ValueError(f"overhang: expected a length >= 0 in mm, got {overhang!r}")
    if not (np.isfinite(S) and S > 0):
        raise ValueError(f"span: expected a positive span in mm, got {span!r}")
    L = S + 2.0 * o
    if not (np.isfinite(region_width) and region_width > 0):
        raise ValueError(f"region_width: expected a positive width in mm, got {region_width!r}")
    use_hybrid = (S > region_width) if hybrid is None else bool(hybrid)
    width = min(region_width, L) if use_hybrid else L
    x1 = 0.5 * (L - width)
    if particles is None:
        # the whole beam is packed (also for a hybrid, which keeps the particles wholly inside
        # its region): a region packed in a box of its own would have two more walls, whose
        # exclusion layers push the particles inwards (interior area fraction 0.566 instead
        # of 0.551 for d = 144, coordination 5.43 instead of 5.09) and make it stiffer
        # (truss modulus 40.6 instead of 29.4 GPa) and about 50 % stronger at d = 144
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        box = Box(np.array([L, d]))
        try:
            particles = pack_random(box, beam_gradation(box), rng)
        except PackingError as exc:
            head = "depth" if span is None and overhang is None else "span"
            raise ValueError(
                f"{head}: expected a beam its particles fit in, got {L:g} x {d:g} mm "
                f"(S + 2 overhang x d), where {exc}"
            ) from None
        if particles.n_particles < 2:
            raise ValueError(
                f"depth: expected a beam deep enough for at least 2 particles of the "
                f"gradation, got d = {d:g} mm ({L:g} x {d:g} mm holds "
                f"{particles.n_particles}; the paper's beams are 36, 72 and 144 mm deep)"
            )
        packed = True
    else:
        packed = False
    if particles.box.depth != d:
        raise ValueError(
            f"particles: expected a box of depth {d:g} mm, got {particles.box.depth:g} mm"
        )
    if use_hybrid:
        # the particles lying wholly inside the random region (the rest becomes truss)
        c, r = particles.centres, particles.radii
        inside = (c[:, 0] - r >= x1) & (c[:, 0] + r <= x1 + width)
        if np.count_nonzero(inside) < 2:
            raise ValueError(
                f"region_width: expected a random region holding at least 2 particles, got "
                f"{width:g} mm holding {np.count_nonzero(inside)}"
            )
        particles = Particles(c[inside], r[inside], Box(np.array([L, d])))
    try:
        problem = _three_point_bend(
            particles,
            material,
            span=S,
            notch_depth=notch_depth,
            pad_width=pad_width,
            region=(x1, x1 + width) if use_hybrid else None,
            truss_spacing=truss_spacing,
            beta=beta,
            gamma=gamma,
            thickness=thickness,
        )
    except ValueError as exc:
        raise _named(exc, span=span, packed=packed, depth=d) from None
    desc = problem.description
    name = f"TPB-{d:g}" + (f"-P{props}" if props is not None else "")
    params: dict[str, Any] = {
        "test": "bend",
        "specimen": name,
        "seed": seed if isinstance(seed, int | None) else "generator",
        "depth": d,
        "length": L,
        "span": S,
        "overhang": o,
        "notch_depth": desc["notch_depth"],
        "pad_width": desc["pad_width"],
        "props": props,
        "hybrid": bool(desc["hybrid"]),
        "region_width": width,
        "G_f": G_f,
        "f_t": f_t,
        "E_m": E_m,
        "E_a": E_a,
        "unloading": unloading,
        "beta": beta,
        "gamma": gamma,
        "thickness": thickness,
        "n_severed": desc["n_severed"],
        "n_removed_near_notch": desc["n_removed_near_notch"],
        "truss_spacing": desc["truss_spacing"],
        "truss_modulus": desc["truss_modulus"],
    }
    return Specimen(name=name, particles=particles, problem=problem, parameters=params)


def _named(exc: ValueError, *, span: Any, packed: bool, depth: float) -> ValueError:
    """``exc`` of the beam builder, its head naming the argument the caller gave: for a
    packed beam the span, the pad width and the particles all follow from the depth."""
    head, sep, rest = str(exc).partition(": ")
    if not (sep and packed):
        return exc
    if head == "span" and span is None and rest.startswith("the default pad width"):
        return ValueError(f"depth: {rest} (the default span is 8 d / 3 = {8 * depth / 3:g} mm)")
    if head == "particles":
        return ValueError(f"depth: {rest} (d = {depth:g} mm is too shallow for its particles)")
    return exc

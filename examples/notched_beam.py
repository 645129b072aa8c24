"""A notched three-point-bend beam: pack, load through rigid pads to 10 % of the peak, write
the run files (curve.csv with u, cmod, P; summary.json; particles.csv; curve.png; cracks.png).

    python examples/notched_beam.py                          # d = 36 mm, property set 1, ≈ 1 s
    python examples/notched_beam.py --depth 144 --props 3 --out runs/beam_144_p3   # paper size

Units: mm, N, MPa.
"""

from __future__ import annotations

import argparse

import partfrac
from partfrac.specimens.bending import three_point_bend


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--depth", type=float, default=36.0, help="beam depth d, mm (36, 72, 144)")
    parser.add_argument("--props", type=int, default=1, help="the paper's property set 1, 2, 3")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random packing")
    parser.add_argument("--control", default="path", help="path, displacement or cmod")
    parser.add_argument("--out", default="runs/example_beam", help="output directory")
    args = parser.parse_args()

    beam = three_point_bend(args.depth, props=args.props, seed=args.seed)
    result = partfrac.run(beam, stop_fraction=0.1, control=args.control)
    partfrac.write_run_files(args.out, result, beam.particles)

    s = result.summary()
    print(
        f"{beam.name}: {s['n_particles']} particles, {s['n_struts']} struts, "
        f"{s['n_severed']} severed by the notch, hybrid {s['hybrid']}, {s['status']}"
    )
    print(
        f"peak load {result.peak_load:.4g} N at u = {result.u_at_peak:.4g} mm, "
        f"CMOD = {s['cmod_at_peak']:.4g} mm; sigma_N = {result.sigma_N:.4g} MPa"
    )
    print(
        f"energy: work {s['external_work']:.6g} N·mm = elastic {s['elastic_energy']:.6g} "
        f"+ dissipated {s['dissipated_energy']:.6g}; relative error "
        f"{s['energy_balance_error']:.2g}"
    )
    print(f"files in {args.out}")


if __name__ == "__main__":
    main()

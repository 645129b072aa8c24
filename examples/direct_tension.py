"""Direct tension of a paper specimen: pack, load to 10 % of the peak, write the run files.

    python examples/direct_tension.py                      # specimen 1A, seed 0, ≈ 1 s
    python examples/direct_tension.py --specimen 3A --out runs/example_3A   # paper size

Writes curve.csv, summary.json, particles.csv, curve.png and cracks.png into ``--out``.
Units: mm, N, MPa.
"""

from __future__ import annotations

import argparse

import partfrac


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--specimen", default="1A", help="paper specimen 1A-1D, 2A-2B, 3A")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random packing")
    parser.add_argument("--out", default="runs/example_1A", help="output directory")
    args = parser.parse_args()

    specimen = partfrac.direct_tension(args.specimen, seed=args.seed)
    result = partfrac.run(specimen, stop_fraction=0.1)
    partfrac.write_run_files(args.out, result, specimen.particles)

    s = result.summary()
    print(f"{specimen.name}: {s['n_particles']} particles, {s['n_struts']} struts, {s['status']}")
    print(f"peak load {result.peak_load:.4g} N, sigma_N = {result.sigma_N:.4g} MPa")
    print(
        f"energy: work {s['external_work']:.6g} N·mm = elastic {s['elastic_energy']:.6g} "
        f"+ dissipated {s['dissipated_energy']:.6g} (+ snap {s['snap_energy']:.3g}); "
        f"relative error {s['energy_balance_error']:.2g}"
    )
    print(f"files in {args.out}")


if __name__ == "__main__":
    main()

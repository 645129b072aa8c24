"""Baseline cost of direct-tension runs of the paper's specimens 1A, 2A and 3A.

    python benchmarks/tension_baseline.py                 # 1A, 2A, 3A (3A takes tens of s)
    python benchmarks/tension_baseline.py --sizes 1A 2A --seed 1

Prints a Markdown table: particles (generated), active particles (after removal of the
under-connected ones), struts, load steps, factorizations and linear solves of the solver,
wall time of ``partfrac.run`` in s (packing and network building excluded; they are listed
under the table), peak load in N and the relative energy-balance error at the last step.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

import partfrac

COLUMNS = (
    "specimen",
    "particles",
    "active particles",
    "struts",
    "steps",
    "factorizations",
    "linear solves",
    "wall time [s]",
    "peak load [N]",
    "energy balance error",
)


def measure(name: str, seed: int) -> tuple[list[str], float]:
    """One run: the table row, and the set-up time (packing + network) in s."""
    t0 = time.perf_counter()
    specimen = partfrac.direct_tension(name, seed=seed)
    setup = time.perf_counter() - t0
    t0 = time.perf_counter()
    result = partfrac.run(specimen)
    wall = time.perf_counter() - t0
    s = result.summary()
    row = [
        name,
        str(s["n_particles"]),
        str(s["n_active_particles"]),
        str(s["n_struts"]),
        str(s["n_steps"]),
        str(s["n_factorizations"]),
        str(s["n_solves"]),
        f"{wall:.3g}",
        f"{s['peak_load']:.5g}",
        f"{s['energy_balance_error']:.2g}",
    ]
    if s["status"] != "completed":
        row[0] += f" ({s['status']})"
    return row, setup


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--sizes",
        nargs="+",
        default=["1A", "2A", "3A"],
        help="paper specimens to run (default: 1A 2A 3A)",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the packings (default 0)")
    args = parser.parse_args()

    rows, setups = [], []
    for name in args.sizes:
        row, setup = measure(name, args.seed)
        rows.append(row)
        setups.append(f"{name} {setup:.3g} s")
    widths = [max(len(c), *(len(r[i]) for r in rows)) for i, c in enumerate(COLUMNS)]
    print("| " + " | ".join(c.ljust(w) for c, w in zip(COLUMNS, widths, strict=True)) + " |")
    print("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    for r in rows:
        print("| " + " | ".join(v.ljust(w) for v, w in zip(r, widths, strict=True)) + " |")
    print()
    print(f"seed {args.seed}; set-up (packing + network + removal): {', '.join(setups)}")
    print(f"Python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}")


if __name__ == "__main__":
    main()

"""The same 3D tension run with CHOLMOD on the reference BLAS and on an optimised one, at once.

Debian's ``libsuitesparse-dev`` depends on ``libblas3 | libblas.so.3`` and so, on a machine
with no other BLAS, installs netlib's reference BLAS, which CHOLMOD then calls for the dense
blocks of its supernodal factorization and of its multi-column solves. With an optimised BLAS
installed (``libopenblas0-pthread``; the README's install line has it), Debian's alternatives
point ``libblas.so.3`` at it. This benchmark runs the same case (``side_by_side.py --one``, the
working tree's code) twice at the same time, each in its own process with
``OPENBLAS_NUM_THREADS=1``: once as installed, once with ``LD_LIBRARY_PATH`` set to the
reference BLAS and LAPACK folders (``--reference``), so that the loader maps those instead.
Each process reports the BLAS it mapped (``partfrac.solvers.linear.cholmod_blas``). It prints
one row per BLAS and the reference's CPU time over the optimised one's. Where the reference
folders do not exist, or both processes mapped the same kind, it says so and compares nothing.

The results differ by round-off between the two (another BLAS sums in another order); the
table shows both final loads.

Run::

    OPENBLAS_NUM_THREADS=1 python benchmarks/cholmod_blas.py                    # 3D 1A
    OPENBLAS_NUM_THREADS=1 python benchmarks/cholmod_blas.py --csv spheres_7996.csv \\
        --box 135.01176085317442 50.62941031994041 50.62941031994041 --stop 0.2
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

from columns_ahead_3d import add_specimen_arguments  # sibling scripts
from side_by_side import one_args, run_at_once, warm

HERE = Path(__file__).resolve()
REPO = HERE.parent.parent
REFERENCE = "/usr/lib/x86_64-linux-gnu/blas:/usr/lib/x86_64-linux-gnu/lapack"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    add_specimen_arguments(ap)
    ap.add_argument(
        "--reference",
        default=REFERENCE,
        help=f"LD_LIBRARY_PATH of the reference BLAS and LAPACK (default {REFERENCE})",
    )
    ap.add_argument("--max-wall", type=float, default=None, help="stop each run after S s")
    a = ap.parse_args(argv)
    missing = [d for d in a.reference.split(":") if not Path(d).is_dir()]
    if missing:
        print(f"no reference BLAS here ({', '.join(missing)} missing): nothing to compare")
        return
    env = dict(os.environ, PYTHONPATH=str(REPO / "src"), OPENBLAS_NUM_THREADS="1")
    ref_path = ":".join(p for p in (a.reference, os.environ.get("LD_LIBRARY_PATH", "")) if p)
    with tempfile.TemporaryDirectory(prefix="partfrac_blas_") as tmp:
        runs = {
            "installed": (env, Path(tmp) / "installed.npz"),
            "reference": (dict(env, LD_LIBRARY_PATH=ref_path), Path(tmp) / "reference.npz"),
        }
        warm(env)  # numba's cache (one tree for both runs: once)
        rows = run_at_once(runs, one_args(a))
    case = Path(a.csv).name if a.csv else f"3D {a.size} seed {a.seed}"
    print(
        f"# {case}, stop {a.stop:g} of the peak, max wall {a.max_wall}; machine load "
        f"{os.getloadavg()[0]:.1f} at the end"
    )
    print("| run | CHOLMOD's BLAS | steps | status | CPU [s] | wall [s] | final load [N] | files |")
    print("|---|---|---|---|---|---|---|---|")
    for name, r in rows.items():
        print(
            f"| {name} | {r['blas']} | {r['steps']} | {r['status']} | {r['cpu_s']:.1f} | "
            f"{r['wall_s']:.1f} | {r['final_N']:.10g} | {', '.join(r['blas_files'])} |"
        )
    kinds = rows["installed"]["blas"], rows["reference"]["blas"]
    if kinds != ("optimised", "reference"):
        print(f"the two runs mapped {kinds[0]} and {kinds[1]} BLAS: no ratio")
        return
    if all(r["status"] == "wall_limit" for r in rows.values()):
        # both stopped by the wall limit: their CPU times are the limit, not a measure
        steps = rows["installed"]["steps"] / rows["reference"]["steps"]
        print(f"optimised / reference steps in the same wall time: {steps:.3f}")
        return
    ratio = rows["reference"]["cpu_s"] / rows["installed"]["cpu_s"]
    print(f"reference / optimised CPU: {ratio:.3f}")


if __name__ == "__main__":
    main()

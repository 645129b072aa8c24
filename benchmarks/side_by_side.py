"""Two versions of partfrac on the same 3D tension run, started together, one core each.

The machine's speed drifts by up to 2× within an hour and between days (BENCHMARKS.md),
so two runs one after the other can see two different machines. This
benchmark checks out ``--base`` (a git revision of this repository) in a temporary worktree
and runs it and the working tree's code at the same time, each in its own process with
``OPENBLAS_NUM_THREADS=1``, on the same specimen: 3D 1A seed 0 to 10 % of the peak by default,
or the count-matched spheres of ``tension_3d.py --yade`` (``--csv FILE --box L d d --stop
0.2``). It prints one row per version (steps, status, CPU and wall time, the final load, the
file the code was imported from) and whether the two runs' recorded columns and final state
are the same bits, then the base's CPU time over the new one's. Before the timed pair each
version runs a small prism, one after the other, to fill numba's cache of its compiled passes
(:func:`warm_up`; without it the fresh worktree's base compiles inside its timed run, a
bias of ≈ 3 % in the new code's favour on the 8 000 spheres).

``--max-wall S`` stops both runs after S s of wall time each. Both rows then show how far each
got in the same time, and the bits are compared on the steps both recorded.

Run::

    OPENBLAS_NUM_THREADS=1 python benchmarks/side_by_side.py --base HEAD~1
    OPENBLAS_NUM_THREADS=1 python benchmarks/side_by_side.py --base main \\
        --csv spheres_7996.csv --box 135.01176085317442 50.62941031994041 50.62941031994041 \\
        --stop 0.2
    OPENBLAS_NUM_THREADS=1 python benchmarks/side_by_side.py --base main --size 2A \\
        --max-wall 480
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from columns_ahead_3d import add_specimen_arguments, spec_of  # a sibling script

HERE = Path(__file__).resolve()
REPO = HERE.parent.parent


def run_one(args: argparse.Namespace) -> dict[str, Any]:
    """Run the case in this process (the code on ``sys.path``) and save its record."""
    import numpy as np

    import partfrac
    from partfrac.solvers.records import STEP_COLUMNS

    try:  # which BLAS CHOLMOD calls (older bases cannot tell)
        from partfrac.solvers.linear import cholmod_blas

        blas = cholmod_blas()
        blas_kind, blas_files = blas.kind, list(blas.files)
    except ImportError:
        blas_kind, blas_files = "not told (older code)", []

    spec = spec_of(args)
    seen: dict[str, Any] = {}

    class _Stop(Exception):
        pass

    t0, c0 = time.perf_counter(), time.process_time()

    def on_step(st: Any) -> None:
        seen["u"], seen["kappa"], seen["h"] = st.u.copy(), st.kappa.copy(), st.history
        if args.max_wall is not None and time.perf_counter() - t0 > args.max_wall:
            raise _Stop

    try:
        status = partfrac.run(
            spec, driver="events", stop_fraction=args.stop, on_step=on_step
        ).status
    except _Stop:
        status = "wall_limit"
    cpu, wall = time.process_time() - c0, time.perf_counter() - t0
    h = seen["h"]
    cols = {c: np.asarray(h.column(c)).copy() for c in STEP_COLUMNS}
    np.savez(args.out, final_u=seen["u"], final_kappa=seen["kappa"], **cols)
    return {
        "file": partfrac.__file__,
        "steps": h.n_steps,
        "status": status,
        "cpu_s": cpu,
        "wall_s": wall,
        "final_N": float(cols["P"][-1]),
        "blas": blas_kind,
        "blas_files": blas_files,
    }


def warm_up() -> None:
    """Fill numba's on-disk cache of the code on ``sys.path`` (the compiled passes, where
    the base has them): a 40 × 16 × 16 mm prism run to its end with them forced on. Run for
    each version, one after the other, before the timed pair: else a fresh worktree's base
    compiles its kernels inside its timed run (≈ 4 s, 3 % of the 8 000-sphere run) and the
    new code, whose cache is warm, gains that much for nothing (measured); then the kernels
    the prism does not reach (the LCP face factor's drop). Nothing to do for a base without the
    compiled passes or without numba."""
    import numpy as np

    import partfrac
    from partfrac.geometry import Box, Gradation, pack_random

    try:
        from partfrac.solvers.fused import available
    except ImportError:  # a base without the compiled passes
        return
    if not available():  # no numba: the numpy forms, nothing compiled
        return
    box = Box(np.array([40.0, 16.0, 16.0]))
    grad = Gradation.from_fractions([8.0, 5.0, 3.0], [0.25, 0.1, 0.08], box)
    partfrac.run(partfrac.direct_tension(None, particles=pack_random(box, grad, 0)), compiled="on")
    # kernels the prism does not reach: the LCP face factor's compiled drop works on
    # faces of ≥ 500 rows, which only a snapback of a large run has
    try:
        from partfrac.solvers.fused import packed_drop
    except ImportError:  # a base without the compiled drop
        return
    drop = packed_drop()
    if drop is not None:
        drop(np.array([1.0, 0.5, 1.0]), 2, 0)


def warm(env: dict[str, str] | None = None) -> None:
    """:func:`warm_up` in a subprocess with ``env`` (the code its ``PYTHONPATH`` names)."""
    subprocess.run([sys.executable, str(HERE), "--warm"], env=env, check=True)


def _same_bits(a: Path, b: Path) -> bool:
    """The recorded columns on the steps both have, and the final state if both ran the
    same number of steps."""
    import numpy as np

    x, y = np.load(a), np.load(b)
    n = min(x["P"].size, y["P"].size)
    for k in x.files:
        if k.startswith("final_"):
            if x["P"].size == y["P"].size and not np.array_equal(x[k], y[k]):
                return False
        elif not np.array_equal(x[k][:n], y[k][:n]):
            return False
    return True


def one_args(a: argparse.Namespace) -> list[str]:
    """The arguments of ``--one`` that name the case of ``a`` (add_specimen_arguments, and
    ``--max-wall``)."""
    extra = [f"--size={a.size}", f"--seed={a.seed}", f"--stop={a.stop}"]
    if a.csv:
        extra += ["--csv", str(Path(a.csv).resolve())]
    if a.box:
        extra += ["--box", *map(str, a.box)]
    if a.max_wall is not None:
        extra += ["--max-wall", str(a.max_wall)]
    return extra


def run_at_once(runs: dict[str, tuple[dict[str, str], Path]], extra: list[str]) -> dict:
    """Start ``HERE --one`` once per ``name: (environment, record file)``, all at the same
    time, and return each run's row; if one fails, the others are stopped and it raises."""
    procs = {}
    for name, (env, out) in runs.items():
        cmd = [sys.executable, str(HERE), "--one", "--out", str(out), *extra]
        procs[name] = subprocess.Popen(
            cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
    rows = {}
    try:
        for name, p in procs.items():
            text, err = p.communicate()
            lines = [s for s in text.splitlines() if s.startswith("{")]
            if p.returncode != 0 or not lines:
                raise RuntimeError(f"{name} run failed:\n{text}\n{err}")
            rows[name] = json.loads(lines[-1])
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait()
    return rows


def _git(*args: str, check: bool = True) -> str:
    """The output of ``git -C REPO args`` (stripped)."""
    out = subprocess.run(
        ["git", "-C", str(REPO), *args], capture_output=True, text=True, check=check
    )
    return out.stdout.strip()


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--base", default="HEAD", help="git revision to compare with (default HEAD)")
    add_specimen_arguments(ap)
    ap.add_argument("--max-wall", type=float, default=None, help="stop each run after S s")
    ap.add_argument("--one", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--warm", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--out", default=None, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.one:
        print(json.dumps(run_one(a)), flush=True)
        return
    if a.warm:
        warm_up()
        return
    rev = _git("rev-parse", "--short", a.base)
    head = _git("rev-parse", "--short", "HEAD")
    dirty = _git("status", "--porcelain", "src")
    with tempfile.TemporaryDirectory(prefix="partfrac_sbs_") as tmp:
        work = Path(tmp)
        tree = work / "base"
        _git("worktree", "add", "--detach", "-q", str(tree), rev)
        try:
            env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
            runs = {
                name: (dict(env, PYTHONPATH=str(src)), work / f"{name}.npz")
                for name, src in (("base", tree / "src"), ("new", REPO / "src"))
            }
            for env_run, _ in runs.values():  # one after the other, untimed
                warm(env_run)
            rows = run_at_once(runs, one_args(a))
            same = _same_bits(work / "base.npz", work / "new.npz")
        finally:
            _git("worktree", "remove", "--force", str(tree), check=False)
            _git("worktree", "prune", check=False)
    case = Path(a.csv).name if a.csv else f"3D {a.size} seed {a.seed}"
    print(
        f"# {case}, stop {a.stop:g} of the peak, max wall {a.max_wall}; machine load "
        f"{os.getloadavg()[0]:.1f} at the end"
    )
    print(
        "| code | steps | status | CPU [s] | wall [s] | final load [N] | CHOLMOD's BLAS "
        "| imported from |"
    )
    print("|---|---|---|---|---|---|---|---|")
    labels = {"base": f"base {rev}", "new": f"new {head}" + (" + working tree" if dirty else "")}
    for name, r in rows.items():
        print(
            f"| {labels[name]} | {r['steps']} | {r['status']} | {r['cpu_s']:.1f} | "
            f"{r['wall_s']:.1f} | {r['final_N']:.10g} | {r['blas']} | {r['file']} |"
        )
    print(f"same bits (on the steps both recorded): {'yes' if same else 'NO'}")
    print(f"base / new CPU: {rows['base']['cpu_s'] / rows['new']['cpu_s']:.3f}")
    if a.max_wall is not None:
        print(
            f"new / base steps in the same wall time: "
            f"{rows['new']['steps'] / rows['base']['steps']:.3f}"
        )


if __name__ == "__main__":
    main()

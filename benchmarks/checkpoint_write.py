"""What a checkpoint costs when the kept field snapshots are large: written inside the one
file each time (``write_checkpoint`` without a store: the baseline) against
:class:`~partfrac.io.checkpoint.CheckpointWriter`, which writes each kept snapshot once to its
own file beside the checkpoint.

A driver state is taken from a short 2D run (its arrays are small); its snapshot keeper is
then filled with ``--kept`` synthetic snapshots of the sizes of 3D 2A (``--struts`` struts,
``--nodes`` nodes in 3D: 126 snapshots of 113 512 struts were 420 of a 460 MB checkpoint at
step 4 000 of that run), and ``--checkpoints`` checkpoints are written one after the other,
one new snapshot kept before each (as a run keeps one now and then). Both ways write to the
same disk and flush each file to it (``fsync``), as the run does. The table gives seconds and
MB written per checkpoint, and the ratio.

Run::

    OPENBLAS_NUM_THREADS=1 python benchmarks/checkpoint_write.py
    OPENBLAS_NUM_THREADS=1 python benchmarks/checkpoint_write.py --kept 20 --dir /tmp
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np


class _Stop(Exception):
    pass


def small_state() -> Any:
    """A driver state after a few steps of 2D 1A (seed 0)."""
    import partfrac

    got: dict[str, Any] = {}

    def hook(state: Any) -> None:
        got["state"] = state
        raise _Stop

    try:
        partfrac.run(partfrac.direct_tension("1A", seed=0), checkpoint=hook, checkpoint_every=5)
    except _Stop:
        pass
    return got["state"]


def snapshot(step: int, m: int, nodes: int, rng: np.random.Generator) -> Any:
    from partfrac.results.history import Snapshot

    return Snapshot(
        step=step,
        u=rng.standard_normal((nodes, 3)),
        delta=rng.standard_normal(m),
        kappa=rng.standard_normal(m),
        force=rng.standard_normal(m),
        state=rng.integers(0, 4, m).astype(np.int8),
    )


def _size_mb(path: Path) -> float:
    files = [path] if path.is_file() else list(path.rglob("*"))
    return sum(f.stat().st_size for f in files if f.is_file()) / 1e6


def main(argv: list[str] | None = None) -> None:
    from partfrac.io.checkpoint import CheckpointWriter, snapshot_folder, write_checkpoint

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--kept", type=int, default=126, help="snapshots kept at the start")
    ap.add_argument("--checkpoints", type=int, default=10, help="checkpoints written")
    ap.add_argument("--struts", type=int, default=113_512, help="struts per snapshot")
    ap.add_argument("--nodes", type=int, default=23_097, help="nodes per snapshot (3 DOF each)")
    ap.add_argument("--dir", default=None, help="where to write (default: a temporary folder)")
    a = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    state = small_state()
    keeper = state.snapshots
    keeper.peak = keeper.last = None
    with tempfile.TemporaryDirectory(dir=a.dir) as tmp:
        inline, stored = Path(tmp) / "inline.npz", Path(tmp) / "checkpoint.npz"
        writer = CheckpointWriter(stored)
        keeper.kept = {100 * i: snapshot(100 * i, a.struts, a.nodes, rng) for i in range(a.kept)}
        times: dict[str, list[float]] = {"inline": [], "stored": []}
        written: dict[str, list[float]] = {"inline": [], "stored": []}
        for c in range(a.checkpoints):
            step = 100 * (a.kept + c)
            keeper.kept[step] = snapshot(step, a.struts, a.nodes, rng)
            t0 = time.perf_counter()
            write_checkpoint(inline, state)
            times["inline"].append(time.perf_counter() - t0)
            written["inline"].append(_size_mb(inline))
            before = {f.name for f in snapshot_folder(stored).glob("*.npz")}
            t0 = time.perf_counter()
            writer(state)
            times["stored"].append(time.perf_counter() - t0)
            new = [f for f in snapshot_folder(stored).glob("*.npz") if f.name not in before]
            written["stored"].append(_size_mb(stored) + sum(_size_mb(f) for f in new))
        total = _size_mb(stored) + _size_mb(snapshot_folder(stored))
    print(
        f"# {a.kept}–{a.kept + a.checkpoints - 1} kept snapshots of {a.struts} struts and "
        f"{a.nodes} nodes; {a.checkpoints} checkpoints; on disk at the end: inline "
        f"{written['inline'][-1]:.0f} MB, stored {total:.0f} MB"
    )
    print(
        "| checkpoint | inline [s] | stored [s] | inline / stored "
        "| inline [MB written] | stored [MB written] |"
    )
    print("|---|---|---|---|---|---|")
    for c in range(a.checkpoints):
        ti, ts = times["inline"][c], times["stored"][c]
        print(
            f"| {c + 1} | {ti:.3f} | {ts:.3f} | {ti / ts:.1f} | {written['inline'][c]:.0f} "
            f"| {written['stored'][c]:.0f} |"
        )
    ti, ts = np.median(times["inline"][1:]), np.median(times["stored"][1:])
    print(
        f"\nmedian of checkpoints 2–{a.checkpoints}: inline {ti:.3f} s, stored {ts:.3f} s: "
        f"{ti / ts:.1f}×"
    )


if __name__ == "__main__":
    main()

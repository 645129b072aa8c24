"""The driver's snapshot keeper: evenly spaced snapshots within a limit, the peak and the last
kept besides, and a keeper rebuilt from its saved state goes on as the one it was saved from."""

from __future__ import annotations

import numpy as np

from partfrac.solvers.records import Snapshot
from partfrac.solvers.snapshots import SnapshotKeeper


def _snap(step: int) -> Snapshot:
    z = np.full(2, float(step))
    return Snapshot(step=step, u=z, delta=z, kappa=z, force=z, state=np.zeros(2, dtype=np.int8))


def test_the_stride_doubles_when_the_limit_is_passed() -> None:
    keeper = SnapshotKeeper(3)
    for step in range(9):
        keeper.offer(step, lambda s=step: _snap(s))
    assert keeper.stride == 4 and sorted(keeper.kept) == [0, 4, 8]
    keeper.set_peak(_snap(5))
    keeper.set_last(_snap(9))
    assert [s.step for s in keeper.collect()] == [0, 4, 5, 8, 9]


def test_a_keeper_from_its_state_goes_on_as_the_original() -> None:
    original = SnapshotKeeper(3)
    for step in range(7):
        original.offer(step, lambda s=step: _snap(s))
    original.set_peak(_snap(3))
    rebuilt = SnapshotKeeper.from_state(
        limit=original.limit,
        stride=original.stride,
        kept=original.kept,
        peak=original.peak,
        last=original.last,
    )
    for keeper in (original, rebuilt):
        for step in range(7, 17):
            keeper.offer(step, lambda s=step: _snap(s))
        keeper.set_last(_snap(16))
    assert rebuilt.stride == original.stride
    assert [s.step for s in rebuilt.collect()] == [s.step for s in original.collect()]

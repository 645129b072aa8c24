"""Which field snapshots a driver keeps: at most ``limit`` evenly spaced ones (the stride
doubling when the store is full), plus the peak and the last step."""

from __future__ import annotations

from collections.abc import Callable, Mapping

from partfrac.solvers.records import Snapshot

__all__ = ["SnapshotKeeper"]


class SnapshotKeeper:
    """Keeps at most ``limit`` evenly spaced snapshots (doubling the stride when full), plus the
    peak and the last step. Snapshots are built lazily, only when kept.

    Parameters
    ----------
    limit
        Most evenly spaced snapshots kept (at least 2).
    """

    def __init__(self, limit: int) -> None:
        self.limit = max(int(limit), 2)
        self.stride = 1
        self.kept: dict[int, Snapshot] = {}
        self.peak: Snapshot | None = None
        self.last: Snapshot | None = None

    @classmethod
    def from_state(
        cls,
        limit: int,
        stride: int,
        kept: Mapping[int, Snapshot],
        peak: Snapshot | None,
        last: Snapshot | None,
    ) -> SnapshotKeeper:
        """The keeper in a saved state (as a checkpoint stores it).

        Parameters
        ----------
        limit
            Most evenly spaced snapshots kept.
        stride
            Steps between two kept snapshots at the time of saving.
        kept
            The evenly spaced snapshots kept, by step.
        peak, last
            The snapshots of the peak and of the last step, if any.
        """
        keeper = cls(limit)
        keeper.stride = int(stride)
        keeper.kept = dict(kept)
        keeper.peak = peak
        keeper.last = last
        return keeper

    def offer(self, step: int, make: Callable[..., Snapshot]) -> None:
        """Keep the snapshot of ``step`` (built by ``make()``) if it falls on the stride."""
        if step % self.stride:
            return
        self.kept[step] = make()
        if len(self.kept) > self.limit:
            self.stride *= 2
            self.kept = {s: v for s, v in self.kept.items() if s % self.stride == 0}

    def set_peak(self, snap: Snapshot) -> None:
        """Keep ``snap`` as the snapshot of the peak."""
        self.peak = snap

    def set_last(self, snap: Snapshot) -> None:
        """Keep ``snap`` as the snapshot of the last step."""
        self.last = snap

    def collect(self) -> list[Snapshot]:
        """Every snapshot kept, the peak and the last included, in step order."""
        out = dict(self.kept)
        for extra in (self.peak, self.last):
            if extra is not None:
                out[extra.step] = extra
        return [out[s] for s in sorted(out)]

"""Checkpoints of a running driver: ``checkpoint.npz``, to resume a run that was stopped.

A checkpoint holds the whole :class:`~partfrac.solvers.state.DriverState` after a step,
its parts flattened into the field names of the flat
:class:`~partfrac.solvers.working_state.WorkingState` (the keys of earlier versions): its
arrays (displacements, strut histories, released forces, the factored reference ``s_ref`` of
the low-rank solver, ...), the step table and strut-state changes recorded so far, and
the field snapshots kept so far, flattened into plain numeric arrays; the scalars (control,
load, work, peak, counters, status, ...), a description of the run (format version, the
resolved configuration, a fingerprint of the problem) and the list of the arrays with their
dtypes, shapes and SHA-256 digests go into one JSON text, itself sealed by its SHA-256. It is
one ``.npz`` file written with ``allow_pickle=False``; :mod:`partfrac.io.checkpoint_read`
reads it back, refusing whatever is missing, altered or unsafe.

Writing is atomic: the file is written to a temporary name in the same directory, flushed to
disk, then moved over the previous checkpoint with :func:`os.replace`, so a run killed in
the middle of a write leaves the previous checkpoint intact.

The kept field snapshots do not change once taken, and in a large run they are most of the
state (on 3D 2A, 126 snapshots of 113 512 struts: 420 of 460 MB). :class:`CheckpointWriter`
therefore writes each of them once, to its own file in a folder beside the checkpoint
(``checkpoint.snapshots/step_<step>_<digest>.npz``, atomic like the checkpoint, the digest of
its arrays in the name), and the checkpoint names the files it needs with their digests;
files no checkpoint needs any more are removed after the checkpoint has been replaced. A
reader checks every file against its digest. :func:`write_checkpoint` without a store writes
one self-contained file, the snapshots inside.

The writer writes and deletes only inside the run's directory: the folder of snapshots must
be a real folder there (a symbolic link is refused, :func:`check_checkpoint_location`), and
only regular files are replaced or deleted (:mod:`partfrac.io.files`).

The driver is exactly resumable: :meth:`partfrac.solvers.events.EventDriver.run` with
``resume=read_checkpoint(...).state`` continues to the same result, bit for bit, as the run
that was never interrupted (``tests/unit/test_resume.py`` checks it across processes).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import stat
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from partfrac.errors import OutputPathError
from partfrac.io.checkpoint_read import (
    CHECKPOINT_FORMAT,
    CHECKPOINT_VERSION,
    RECORDS,
    SNAPSHOT_FIELDS,
    Checkpoint,
    CheckpointError,
    meta_digest,
    problem_fingerprint,
    read_checkpoint,
    snapshot_digest,
    snapshot_folder,
)
from partfrac.io.files import atomic_path, check_replaceable, describe_mode, inside, remove_file
from partfrac.io.safe_npz import array_digest
from partfrac.results.history import Snapshot
from partfrac.solvers.state import DriverState
from partfrac.solvers.working_state import OPTIONAL_ARRAYS, WorkingState

__all__ = [
    "CHECKPOINT_FORMAT",
    "CHECKPOINT_VERSION",
    "Checkpoint",
    "CheckpointError",
    "CheckpointWriter",
    "check_checkpoint_location",
    "problem_fingerprint",
    "read_checkpoint",
    "remove_checkpoint",
    "snapshot_folder",
    "write_checkpoint",
]


def _scalar(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    return value


def _snapshot_arrays(prefix: str, snaps: list[Snapshot], out: dict[str, np.ndarray]) -> None:
    """Stack snapshots field by field: ``<prefix>.step`` (k,), ``<prefix>.u`` (k, n, dim), ..."""
    for name in SNAPSHOT_FIELDS:
        values = [np.asarray(getattr(s, name)) for s in snaps]
        if values:
            out[f"{prefix}.{name}"] = np.stack(values)


def check_checkpoint_location(path: str | os.PathLike[str]) -> Path:
    """Check that the checkpoint ``path`` and its folder of snapshots may be written: the
    checkpoint absent or a regular file, the folder absent or a real folder (not a symbolic
    link), both inside the checkpoint's directory once links are resolved; returns the folder.

    Raises
    ------
    OutputPathError
        Naming the entry and what it is.
    """
    p = Path(path)
    check_replaceable(p)
    folder = snapshot_folder(p)
    try:
        mode = os.lstat(folder).st_mode
    except FileNotFoundError:
        mode = stat.S_IFDIR
    if not stat.S_ISDIR(mode):
        raise OutputPathError(
            f"out: {folder} is {describe_mode(mode)}; partfrac keeps the checkpoint's "
            "snapshots only in a real folder inside the output directory: remove it or "
            "choose another output"
        )
    return inside(p.parent, folder.name)


def remove_checkpoint(path: str | os.PathLike[str]) -> None:
    """Remove the checkpoint ``path`` and its folder of snapshots, where they exist: regular
    files inside the checkpoint's directory only (see :func:`check_checkpoint_location`).

    Raises
    ------
    OutputPathError
        If the checkpoint or its folder is something else (nothing is removed then).
    """
    p = Path(path)
    folder = check_checkpoint_location(p)
    remove_file(p.parent, p.name)
    if not folder.is_dir():
        return
    for f in sorted(folder.iterdir()):
        if f.suffix == ".npz" and stat.S_ISREG(os.lstat(f).st_mode):
            remove_file(folder, f.name)
    with contextlib.suppress(OSError):  # not empty: entries that are not ours stay
        folder.rmdir()


def _snapshot_file(snap: Snapshot, digest: str) -> str:
    return f"step_{snap.step}_{digest[:16]}.npz"


def _write_npz(path: Path, arrays: Mapping[str, np.ndarray]) -> None:
    """``arrays`` to ``path`` atomically: a temporary file, flushed to disk, moved over."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, allow_pickle=False, **arrays)  # type: ignore[arg-type]
            fh.flush()
            os.fsync(fh.fileno())


class _SnapshotStore:
    """The kept snapshots of one writer, one file each in :func:`snapshot_folder`: each
    snapshot is written the first time a checkpoint needs it (its digest computed once).
    ``path`` is the checkpoint's file."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.folder = snapshot_folder(path)
        self._known: dict[int, tuple[Snapshot, str]] = {}  # step → (snapshot, its digest)
        self.files: dict[str, str] = {}  # the last save's file names → digests

    def save(self, snaps: list[Snapshot]) -> dict[str, str]:
        """Write the files of ``snaps`` not written yet; their names → digests."""
        check_checkpoint_location(self.path)
        self.folder.mkdir(exist_ok=True)
        known: dict[int, tuple[Snapshot, str]] = {}
        files: dict[str, str] = {}
        for snap in snaps:
            old = self._known.get(snap.step)
            if old is not None and old[0] is snap:  # written by this store already
                digest = old[1]
                name = _snapshot_file(snap, digest)
            else:
                digest = snapshot_digest(snap)
                name = _snapshot_file(snap, digest)
                path = inside(self.folder, name)
                if not _is_regular(path):  # a regular file of this name holds these arrays
                    fields = {k: np.asarray(getattr(snap, k)) for k in SNAPSHOT_FIELDS}
                    _write_npz(path, fields)
            known[snap.step] = (snap, digest)
            files[name] = digest
        self._known = known  # the dropped ones are forgotten (and their files removed)
        self.files = files
        return files

    def prune(self) -> None:
        """Remove the snapshot files that the last :meth:`save` did not name (once the
        checkpoint naming them has replaced the previous one); regular files only."""
        check_checkpoint_location(self.path)
        for f in self.folder.glob("step_*.npz"):
            if f.name not in self.files and _is_regular(f):
                remove_file(self.folder, f.name)


def _is_regular(path: Path) -> bool:
    try:
        return stat.S_ISREG(os.lstat(path).st_mode)
    except FileNotFoundError:
        return False


def _state_arrays(
    state: DriverState, meta: Mapping[str, Any], store: _SnapshotStore | None = None
) -> dict[str, np.ndarray]:
    arrays: dict[str, np.ndarray] = {}
    scalars: dict[str, Any] = {}
    flat = WorkingState.of(state)  # the parts flattened into the on-disk keys
    for f in dataclasses.fields(WorkingState):
        if f.name in RECORDS:
            continue
        value = getattr(flat, f.name)
        if isinstance(value, np.ndarray):
            if f.name in OPTIONAL_ARRAYS and value.size == 0:
                continue
            arrays[f"state.{f.name}"] = value
        else:
            scalars[f.name] = _scalar(value)
    hist = state.history
    for col, values in hist.rows.items():
        arrays[f"history.{col}"] = np.asarray(values, dtype=np.float64)
    arrays["history.state_changes"] = hist.state_changes
    keeper = state.snapshots
    steps = sorted(keeper.kept)
    stored: dict[str, Any] = {}
    if store is None:
        _snapshot_arrays("kept", [keeper.kept[s] for s in steps], arrays)
    else:
        stored = {"folder": store.folder.name, "files": store.save([keeper.kept[s] for s in steps])}
    if keeper.peak is not None:
        _snapshot_arrays("peak", [keeper.peak], arrays)
    if keeper.last is not None:
        _snapshot_arrays("last", [keeper.last], arrays)
    info = {
        **meta,
        "format": CHECKPOINT_FORMAT,
        "version": CHECKPOINT_VERSION,
        "step": hist.n_steps - 1,
        "scalars": scalars,
        "history": {
            "n_struts": hist.n_struts,
            "columns": hist.columns,
            "has_snapshots": bool(hist.snapshots),
        },
        "snapshots": {
            "limit": keeper.limit,
            "stride": keeper.stride,
            "kept": len(steps),
            "peak": keeper.peak is not None,
            "last": keeper.last is not None,
            **stored,
        },
        "arrays": {k: [a.dtype.str, list(a.shape), array_digest(a)] for k, a in arrays.items()},
    }
    text = json.dumps(info, allow_nan=True)
    arrays["meta"] = np.array(text)
    arrays["digest"] = np.array(meta_digest(text))
    return arrays


def write_checkpoint(
    path: str | os.PathLike[str],
    state: DriverState,
    *,
    meta: Mapping[str, Any] | None = None,
    store: _SnapshotStore | None = None,
) -> Path:
    """Write ``state`` to ``path`` (``.npz``) atomically.

    Parameters
    ----------
    path
        The checkpoint file (replaced atomically if it exists).
    state
        The driver's state, as passed to a ``checkpoint`` hook.
    meta
        JSON-ready description stored with it (e.g. ``config`` and ``fingerprint``).
    store
        Where the kept snapshots go (:class:`CheckpointWriter` passes its own, in
        :func:`snapshot_folder`); without one they are written inside the file.
    """
    from partfrac.version import __version__

    path = Path(path)
    info = {"partfrac_version": __version__, **dict(meta or {})}
    arrays = _state_arrays(state, info, store)
    _write_npz(path, arrays)
    if store is not None:
        store.prune()
    return path


class CheckpointWriter:
    """A ``checkpoint`` hook for the driver: writes ``path`` each time it is called.

    Parameters
    ----------
    path
        The checkpoint file, e.g. ``out/checkpoint.npz``.
    meta
        Stored with every checkpoint (see :func:`write_checkpoint`).
    """

    def __init__(self, path: str | os.PathLike[str], meta: Mapping[str, Any] | None = None):
        self.path = Path(path)
        self.meta = dict(meta or {})
        self.n_written = 0
        self.last_step = -1
        self.store = _SnapshotStore(self.path)

    def __call__(self, state: DriverState) -> None:
        write_checkpoint(self.path, state, meta=self.meta, store=self.store)
        self.n_written += 1
        self.last_step = state.history.n_steps - 1

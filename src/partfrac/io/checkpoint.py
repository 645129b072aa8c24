"""Checkpoints of a running driver: ``checkpoint.npz``, to resume a run that was stopped.

A checkpoint holds the whole :class:`~partfrac.solvers.events.DriverState` after a step:
its arrays (displacements, strut histories, released forces, the factored reference ``s_ref``
of the low-rank solver, ...), the step table and strut-state changes recorded so far, and
the field snapshots kept so far, flattened into plain numeric arrays; the scalars (control,
load, work, peak, counters, status, ...) and a description of the run (format version, the
resolved configuration, a fingerprint of the problem) go into one JSON string. It is one
``.npz`` file written with ``allow_pickle=False`` and read with ``allow_pickle=False``: a
checkpoint never executes or unpickles anything, and one holding an object array is refused.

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
one self-contained file, the snapshots inside, as before.

The driver is exactly resumable: :meth:`partfrac.solvers.events.EventDriver.run` with
``resume=read_checkpoint(...).state`` continues to the same result, bit for bit, as the run
that was never interrupted (``tests/unit/test_resume.py`` checks it across processes).
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import os
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from partfrac.errors import PartfracError
from partfrac.io.files import atomic_path
from partfrac.loading.problem import Problem
from partfrac.results.history import STEP_COLUMNS, History, Snapshot
from partfrac.solvers.events import DriverState

__all__ = [
    "CHECKPOINT_FORMAT",
    "CHECKPOINT_VERSION",
    "Checkpoint",
    "CheckpointError",
    "CheckpointWriter",
    "problem_fingerprint",
    "read_checkpoint",
    "remove_checkpoint",
    "snapshot_folder",
    "write_checkpoint",
]

CHECKPOINT_FORMAT = "partfrac-checkpoint"
CHECKPOINT_VERSION = 1

#: Fields of DriverState that are not plain arrays or scalars.
_RECORDS = ("history", "snapshots")
#: Array dtype kinds a checkpoint may hold (bool, integers, floats, fixed-width text).
_PLAIN_KINDS = frozenset("biufU")
_SNAPSHOT_FIELDS = tuple(f.name for f in dataclasses.fields(Snapshot))


class CheckpointError(PartfracError, ValueError):
    """A checkpoint file that cannot be used (missing, corrupt, foreign, or not this run's)."""


@dataclass(frozen=True)
class Checkpoint:
    """A checkpoint read back: the driver state and the run's description.

    Attributes
    ----------
    state
        The :class:`~partfrac.solvers.events.DriverState` to pass as ``resume``.
    meta
        ``format``, ``version``, ``partfrac_version``, ``step`` (last recorded step),
        ``fingerprint`` (of the problem), ``config`` (the resolved run configuration, or
        None), and whatever else the writer was given.
    """

    state: DriverState
    meta: Mapping[str, Any]
    path: Path | None = None

    @property
    def step(self) -> int:
        return int(self.meta["step"])

    @property
    def config(self) -> Mapping[str, Any] | None:
        return self.meta.get("config")  # type: ignore[no-any-return]

    def check(self, problem: Problem, path: str | os.PathLike[str] = "checkpoint") -> None:
        """Check that the checkpoint belongs to ``problem``: the same fingerprint (see
        :func:`problem_fingerprint`) and arrays of its sizes.

        Raises
        ------
        CheckpointError
            If it does not.
        """
        p = Path(path) if self.path is None else self.path
        if self.meta.get("fingerprint") not in (None, problem_fingerprint(problem)):
            raise CheckpointError(
                f"{p}: the checkpoint belongs to another problem: the specimen rebuilt from "
                "the configuration differs from the one that was run (was the particle file "
                "changed?)"
            )
        _check_sizes(p, self.state, problem)


def problem_fingerprint(problem: Problem) -> str:
    """SHA-256 of the arrays that define ``problem`` (geometry, struts, supports, law): equal
    for the same specimen rebuilt from the same configuration and seed."""
    net, law = problem.network, problem.law
    h = hashlib.sha256()
    parts = [
        net.particles.centres,
        net.particles.radii,
        net.node_ids,
        net.pairs,
        problem.prescribed,
        problem.pattern,
        problem.removed_ids,
    ]
    parts += [getattr(law, name) for name in ("S", "P_t", "d_p", "d_f", "k_s", "snapback")]
    if problem.transform is not None:
        T = problem.T
        parts += [problem.g, T.data, T.indices, T.indptr]
    parts += [problem.gauges[k] for k in sorted(problem.gauges)]
    for arr in parts:
        a = np.ascontiguousarray(arr)
        h.update(str((a.dtype.str, a.shape)).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _scalar(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    return value


def _snapshot_arrays(prefix: str, snaps: list[Snapshot], out: dict[str, np.ndarray]) -> None:
    """Stack snapshots field by field: ``<prefix>.step`` (k,), ``<prefix>.u`` (k, n, dim), ..."""
    for name in _SNAPSHOT_FIELDS:
        values = [np.asarray(getattr(s, name)) for s in snaps]
        if values:
            out[f"{prefix}.{name}"] = np.stack(values)


def snapshot_folder(path: str | os.PathLike[str]) -> Path:
    """The folder of the kept snapshots beside the checkpoint ``path``
    (``checkpoint.npz`` → ``checkpoint.snapshots``)."""
    p = Path(path)
    return p.with_name(f"{p.stem}.snapshots")


def remove_checkpoint(path: str | os.PathLike[str]) -> None:
    """Remove the checkpoint ``path`` and its folder of snapshots, where they exist."""
    Path(path).unlink(missing_ok=True)
    folder = snapshot_folder(path)
    if folder.is_dir():
        for f in folder.glob("*.npz"):
            f.unlink(missing_ok=True)
        with contextlib.suppress(OSError):  # not empty: files that are not ours stay
            folder.rmdir()


def _snapshot_digest(snap: Snapshot) -> str:
    """SHA-256 of a snapshot's arrays (names, dtypes, shapes and bytes)."""
    h = hashlib.sha256()
    for name in _SNAPSHOT_FIELDS:
        a = np.ascontiguousarray(getattr(snap, name))
        h.update(str((name, a.dtype.str, a.shape)).encode())
        h.update(a.tobytes())
    return h.hexdigest()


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
    snapshot is written the first time a checkpoint needs it (its digest computed once)."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self._known: dict[int, tuple[Snapshot, str]] = {}  # step → (snapshot, its digest)
        self.files: dict[str, str] = {}  # the last save's file names → digests

    def save(self, snaps: list[Snapshot]) -> dict[str, str]:
        """Write the files of ``snaps`` not written yet; their names → digests."""
        self.folder.mkdir(parents=True, exist_ok=True)
        known: dict[int, tuple[Snapshot, str]] = {}
        files: dict[str, str] = {}
        for snap in snaps:
            old = self._known.get(snap.step)
            if old is not None and old[0] is snap:  # written by this store already
                digest = old[1]
                name = _snapshot_file(snap, digest)
            else:
                digest = _snapshot_digest(snap)
                name = _snapshot_file(snap, digest)
                path = self.folder / name
                if not path.exists():  # the same name holds the same arrays
                    fields = {k: np.asarray(getattr(snap, k)) for k in _SNAPSHOT_FIELDS}
                    _write_npz(path, fields)
            known[snap.step] = (snap, digest)
            files[name] = digest
        self._known = known  # the dropped ones are forgotten (and their files removed)
        self.files = files
        return files

    def prune(self) -> None:
        """Remove the snapshot files that the last :meth:`save` did not name (once the
        checkpoint naming them has replaced the previous one)."""
        for f in self.folder.glob("step_*.npz"):
            if f.name not in self.files:
                f.unlink(missing_ok=True)


def _state_arrays(
    state: DriverState, meta: Mapping[str, Any], store: _SnapshotStore | None = None
) -> dict[str, np.ndarray]:
    arrays: dict[str, np.ndarray] = {}
    scalars: dict[str, Any] = {}
    for f in dataclasses.fields(DriverState):
        if f.name in _RECORDS:
            continue
        value = getattr(state, f.name)
        if isinstance(value, np.ndarray):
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
    }
    arrays["meta"] = np.array(json.dumps(info, allow_nan=True))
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
    from partfrac import __version__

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
        self.store = _SnapshotStore(snapshot_folder(self.path))

    def __call__(self, state: DriverState) -> None:
        write_checkpoint(self.path, state, meta=self.meta, store=self.store)
        self.n_written += 1
        self.last_step = state.history.n_steps - 1


def _load_all(p: Path) -> dict[str, np.ndarray]:
    try:
        npz = np.load(p, allow_pickle=False)
    except FileNotFoundError:
        raise CheckpointError(f"{p}: no checkpoint file") from None
    except IsADirectoryError:
        raise CheckpointError(f"{p}: expected a checkpoint file, got a directory") from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise CheckpointError(f"{p}: not a readable checkpoint ({exc})") from None
    if not isinstance(npz, np.lib.npyio.NpzFile):
        raise CheckpointError(f"{p}: expected an .npz checkpoint, got a single array")
    out: dict[str, np.ndarray] = {}
    with npz:
        for key in npz.files:
            try:
                arr = npz[key]
            except ValueError as exc:  # an object array: it would need unpickling
                raise CheckpointError(
                    f"{p}: entry {key!r} cannot be read without unpickling ({exc}); refused: "
                    "a checkpoint holds plain numeric arrays only"
                ) from None
            except (OSError, EOFError, zipfile.BadZipFile, KeyError) as exc:
                raise CheckpointError(f"{p}: entry {key!r} is corrupt ({exc})") from None
            if arr.dtype.kind not in _PLAIN_KINDS or arr.dtype.hasobject:
                raise CheckpointError(
                    f"{p}: entry {key!r} has dtype {arr.dtype}; refused: a checkpoint holds "
                    "plain numeric arrays only"
                )
            out[key] = arr
    return out


def _snapshots(
    p: Path, arrays: Mapping[str, np.ndarray], prefix: str, count: int
) -> list[Snapshot]:
    if count == 0:
        return []
    try:
        fields = {name: arrays[f"{prefix}.{name}"] for name in _SNAPSHOT_FIELDS}
    except KeyError as exc:
        raise CheckpointError(f"{p}: snapshot entry {exc.args[0]!r} is missing") from None
    if any(a.ndim < 1 or a.shape[0] != count for a in fields.values()):
        raise CheckpointError(f"{p}: the {prefix} snapshots do not have {count} rows each")
    steps = fields["step"]
    return [
        Snapshot(
            step=int(steps[i]),
            **{name: np.array(fields[name][i]) for name in _SNAPSHOT_FIELDS if name != "step"},
        )
        for i in range(count)
    ]


def _stored_snapshots(p: Path, sinfo: Mapping[str, Any]) -> list[Snapshot]:
    """The kept snapshots a checkpoint names in its folder, each checked against its digest."""
    try:
        folder = p.parent / str(sinfo["folder"])
        files = {str(k): str(v) for k, v in dict(sinfo["files"]).items()}
        count = int(sinfo["kept"])
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(f"{p}: incomplete checkpoint ({exc!r})") from None
    if Path(folder.name).name != str(sinfo["folder"]):  # a name beside the checkpoint only
        raise CheckpointError(f"{p}: the snapshot folder {sinfo['folder']!r} is not beside it")
    if len(files) != count or any(Path(name).name != name for name in files):
        raise CheckpointError(f"{p}: the list of snapshot files does not match its count")
    snaps = []
    for name, digest in files.items():
        f = folder / name
        if not f.is_file():
            raise CheckpointError(f"{p}: the snapshot file {f} is missing")
        arrays = _load_all(f)
        try:
            snap = Snapshot(
                step=int(arrays["step"]),
                **{k: np.array(arrays[k]) for k in _SNAPSHOT_FIELDS if k != "step"},
            )
        except KeyError as exc:
            raise CheckpointError(f"{f}: snapshot entry {exc.args[0]!r} is missing") from None
        except (TypeError, ValueError) as exc:
            raise CheckpointError(f"{f}: not a snapshot file ({exc})") from None
        if _snapshot_digest(snap) != digest:
            raise CheckpointError(
                f"{f}: the snapshot file does not match the checkpoint (its digest differs)"
            )
        snaps.append(snap)
    return sorted(snaps, key=lambda s: s.step)


def read_checkpoint(path: str | os.PathLike[str], problem: Problem | None = None) -> Checkpoint:
    """Read a checkpoint written by :func:`write_checkpoint`.

    Parameters
    ----------
    path
        The ``.npz`` file.
    problem
        If given, the checkpoint must belong to it: same fingerprint (see
        :func:`problem_fingerprint`), and arrays of its sizes.

    Raises
    ------
    CheckpointError
        (a ``ValueError``) if the file is missing or corrupt, holds an object array (refused:
        nothing is unpickled), is not a partfrac checkpoint or of an unknown version, lacks a
        field of the driver state, or belongs to another problem.
    """
    p = Path(path)
    arrays = _load_all(p)
    if "meta" not in arrays or arrays["meta"].dtype.kind != "U" or arrays["meta"].ndim != 0:
        raise CheckpointError(f"{p}: not a partfrac checkpoint (no meta entry)")
    try:
        meta = json.loads(str(arrays["meta"]))
    except ValueError as exc:
        raise CheckpointError(f"{p}: the meta entry is not JSON ({exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(f"{p}: not a partfrac checkpoint (format {meta.get('format')!r})")
    if meta.get("version") != CHECKPOINT_VERSION:
        raise CheckpointError(
            f"{p}: checkpoint version {meta.get('version')!r}; this partfrac reads version "
            f"{CHECKPOINT_VERSION} only"
        )
    try:
        scalars = dict(meta["scalars"])
        hinfo, sinfo = dict(meta["history"]), dict(meta["snapshots"])
        columns = list(hinfo["columns"])
        gauges = tuple(columns[len(STEP_COLUMNS) :])
        if columns[: len(STEP_COLUMNS)] != list(STEP_COLUMNS):
            raise CheckpointError(
                f"{p}: step columns {columns} differ from this partfrac's {list(STEP_COLUMNS)}"
            )
        rows = {c: arrays[f"history.{c}"].astype(np.float64).tolist() for c in columns}
        changes = arrays["history.state_changes"].astype(np.int64)
        kwargs: dict[str, Any] = {}
        for f in dataclasses.fields(DriverState):
            if f.name in _RECORDS:
                continue
            key = f"state.{f.name}"
            if key in arrays:
                kwargs[f.name] = np.array(arrays[key])
            elif f.name in scalars:
                kwargs[f.name] = scalars[f.name]
            elif (
                f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING
            ):
                continue  # a field newer than the checkpoint: its default
            else:
                raise CheckpointError(f"{p}: the driver state field {f.name!r} is missing")
        history = History(
            n_struts=int(hinfo["n_struts"]),
            rows=rows,
            _changes=[changes.reshape(-1, 3)] if changes.size else [],
            gauges=gauges,
        )
        keeper = _keeper(int(sinfo["limit"]))
        keeper.stride = int(sinfo["stride"])
    except CheckpointError:
        raise
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(f"{p}: incomplete checkpoint ({exc!r})") from None
    if "files" in sinfo:
        kept = _stored_snapshots(p, sinfo)
    else:
        kept = _snapshots(p, arrays, "kept", int(sinfo["kept"]))
    keeper.kept = {s.step: s for s in kept}
    peak = _snapshots(p, arrays, "peak", 1 if sinfo["peak"] else 0)
    last = _snapshots(p, arrays, "last", 1 if sinfo["last"] else 0)
    keeper.peak = peak[0] if peak else None
    keeper.last = last[0] if last else None
    if hinfo.get("has_snapshots"):
        history.snapshots = keeper.collect()
    state = DriverState(history=history, snapshots=keeper, **kwargs)
    _check_sizes(p, state, None)
    ck = Checkpoint(state=state, meta=meta, path=p)
    if problem is not None:
        ck.check(problem)
    return ck


def _keeper(limit: int) -> Any:
    """An empty snapshot keeper of the driver (the class is private to the driver module)."""
    from partfrac.solvers import events

    return events._SnapshotKeeper(limit)


def _check_sizes(p: Path, state: DriverState, problem: Problem | None) -> None:
    m = state.history.n_struts
    n_steps = state.history.n_steps
    if any(len(v) != n_steps for v in state.history.rows.values()):
        raise CheckpointError(f"{p}: the step columns have different lengths")
    per_strut = ("kappa", "extra", "F_ext", "rate_sign", "prev_active", "last_soft", "states")
    bad = [n for n in per_strut if np.shape(getattr(state, n)) != (m,)]
    if bad:
        raise CheckpointError(f"{p}: the arrays {bad} do not have one value per strut ({m})")
    if problem is None:
        return
    if m != problem.network.n_struts or state.u.shape != (problem.n_dof,):
        raise CheckpointError(
            f"{p}: the checkpoint has {m} struts and {state.u.size} DOFs, the problem "
            f"{problem.network.n_struts} and {problem.n_dof}"
        )

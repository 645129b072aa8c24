"""Reading a checkpoint back, and everything it is checked against before a run resumes.

A checkpoint (see :mod:`partfrac.io.checkpoint` for the writer) is one ``.npz`` file:

- plain numeric arrays: ``state.<field>`` for every array field of the flat
  :class:`~partfrac.solvers.working_state.WorkingState` (the parts of a
  :class:`~partfrac.solvers.state.DriverState` flattened), ``history.<column>`` and
  ``history.state_changes``, and ``kept.*``, ``peak.*``, ``last.*`` (the snapshots, field by
  field, stacked);
- ``meta``: one JSON text holding the scalars of the state, the description of the run, and
  ``arrays``, the list of every array entry with its dtype, shape and SHA-256;
- ``digest``: the SHA-256 of the ``meta`` text.

:func:`read_checkpoint` reads the file with :func:`partfrac.io.safe_npz.load_npz` (no pickles,
sizes bounded before anything is allocated), checks the digest of ``meta``, then every array
against its listed dtype, shape and digest, then the whole against what a driver state is: every
field present (none defaulted), none extra, of its kind of dtype and its number of dimensions,
the scalars of their types, the counts consistent. The kept snapshots in the folder beside the
checkpoint are checked against the digests the checkpoint lists for them. Whatever is missing,
inconsistent or altered is refused with one :class:`CheckpointError` naming the file and what is
wrong; nothing else escapes.

The SHA-256 digests detect damage and edits; they are not a signature (anyone who can write the
file can also recompute them).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import os
import re
import stat
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from partfrac.errors import PartfracError
from partfrac.io.safe_npz import NpzError, array_digest, load_npz
from partfrac.loading.problem import Problem
from partfrac.results.history import STEP_COLUMNS, History, Snapshot
from partfrac.solvers.snapshots import SnapshotKeeper
from partfrac.solvers.state import DriverState
from partfrac.solvers.working_state import OPTIONAL_ARRAYS, WorkingState

__all__ = [
    "CHECKPOINT_FORMAT",
    "CHECKPOINT_VERSION",
    "Checkpoint",
    "CheckpointError",
    "meta_digest",
    "problem_fingerprint",
    "read_checkpoint",
    "snapshot_digest",
    "snapshot_folder",
]

CHECKPOINT_FORMAT = "partfrac-checkpoint"
#: 2: every array listed with its SHA-256 in ``meta``, and ``meta`` sealed by ``digest``.
CHECKPOINT_VERSION = 2
#: Fields of the flat state that are not plain arrays or scalars.
RECORDS = ("history", "snapshots")
#: The 0-d text entries of a checkpoint.
TEXT_ENTRIES = ("meta", "digest")
SNAPSHOT_FIELDS = tuple(f.name for f in dataclasses.fields(Snapshot))
_SNAPSHOT_NAME = re.compile(r"step_[0-9]+_[0-9a-f]{16}\.npz")
_HEX64 = re.compile(r"[0-9a-f]{64}")


class CheckpointError(PartfracError, ValueError):
    """A checkpoint file that cannot be used (missing, corrupt, altered, foreign, or not this
    run's)."""


@dataclass(frozen=True)
class Checkpoint:
    """A checkpoint read back: the driver state and the run's description.

    Attributes
    ----------
    state
        The :class:`~partfrac.solvers.state.DriverState` to pass as ``resume``.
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


def snapshot_folder(path: str | os.PathLike[str]) -> Path:
    """The folder of the kept snapshots beside the checkpoint ``path``
    (``checkpoint.npz`` → ``checkpoint.snapshots``)."""
    p = Path(path)
    return p.with_name(f"{p.stem}.snapshots")


def snapshot_digest(snap: Snapshot) -> str:
    """SHA-256 of a snapshot's arrays (names, dtypes, shapes and bytes)."""
    h = hashlib.sha256()
    for name in SNAPSHOT_FIELDS:
        a = np.ascontiguousarray(getattr(snap, name))
        h.update(str((name, a.dtype.str, a.shape)).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def meta_digest(text: str) -> str:
    """SHA-256 (hex) of the ``meta`` text of a checkpoint (UTF-8)."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _dtype_kind(hint: Any) -> str:
    """The dtype kind of an ``NDArray[...]`` annotation (``f``, ``i``, ``u``, ``b``)."""
    scalar = typing.get_args(typing.get_args(hint)[1])[0]
    return str(np.dtype(scalar).kind)


@functools.cache
def _schema() -> tuple[dict[str, tuple[str, int]], dict[str, type], dict[str, str]]:
    """What a driver state is made of: array fields → (dtype kind, dimensions), scalar fields
    → Python type, snapshot fields → dtype kind; ``s_ref`` (an array or None) is an array."""
    hints = typing.get_type_hints(WorkingState)
    arrays: dict[str, tuple[str, int]] = {}
    scalars: dict[str, type] = {}
    for f in dataclasses.fields(WorkingState):
        if f.name in RECORDS:
            continue
        hint = hints[f.name]
        if typing.get_origin(hint) is np.ndarray:
            default = f.default_factory() if f.default_factory is not dataclasses.MISSING else None
            arrays[f.name] = (_dtype_kind(hint), 1 if default is None else np.ndim(default))
        elif typing.get_origin(hint) is not None:  # FloatArray | None
            arrays[f.name] = (_dtype_kind(typing.get_args(hint)[0]), 1)
        else:
            scalars[f.name] = hint
    snap_hints = typing.get_type_hints(Snapshot)
    snaps = {
        k: ("i" if snap_hints[k] is int else _dtype_kind(snap_hints[k])) for k in SNAPSHOT_FIELDS
    }
    return arrays, scalars, snaps


def _typed(value: Any, kind: type) -> bool:
    if kind is float:
        return isinstance(value, int | float) and not isinstance(value, bool)
    if kind is int:
        return isinstance(value, int) and not isinstance(value, bool)
    return isinstance(value, kind)


def _get(p: Path, d: Mapping[str, Any], key: str, kind: type, where: str) -> Any:
    if key not in d:
        raise CheckpointError(f"{p}: the {where} has no {key!r}")
    value = d[key]
    if not _typed(value, kind):
        raise CheckpointError(
            f"{p}: the {where}'s {key!r} is {value!r}, expected a {kind.__name__}"
        )
    return value


def _load(p: Path, text: tuple[str, ...]) -> dict[str, np.ndarray]:
    try:
        return load_npz(p, text=text)
    except NpzError as exc:
        message = str(exc).removeprefix(f"{p}: ")
        if message == "no such file":
            message = "no checkpoint file"
        elif message.startswith("not a readable .npz file"):
            message = "not a readable checkpoint" + message.removeprefix("not a readable .npz file")
        raise CheckpointError(f"{p}: {message}") from None


def _entry(name: str) -> str:
    """How a message names an array entry."""
    if name.startswith("state."):
        return f"the driver state field {name.removeprefix('state.')!r}"
    return f"the array {name!r}"


def _meta(p: Path, arrays: Mapping[str, np.ndarray]) -> dict[str, Any]:
    """The ``meta`` entry, checked against ``digest`` and the arrays against its list."""
    entry = arrays.get("meta")
    if entry is None or entry.dtype.kind != "U":
        raise CheckpointError(f"{p}: not a partfrac checkpoint (no meta entry)")
    text = str(entry)
    try:
        meta = json.loads(text)
    except (ValueError, RecursionError) as exc:
        raise CheckpointError(f"{p}: the meta entry is not JSON ({exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != CHECKPOINT_FORMAT:
        got = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
        raise CheckpointError(f"{p}: not a partfrac checkpoint (format {got!r})")
    if meta.get("version") == 1:
        raise CheckpointError(
            f"{p}: a checkpoint of format version 1 (partfrac "
            f"{meta.get('partfrac_version', '?')}), written without digests, so its damage "
            f"cannot be detected; this partfrac resumes version {CHECKPOINT_VERSION} only: "
            "run it again from the start"
        )
    if meta.get("version") != CHECKPOINT_VERSION:
        raise CheckpointError(
            f"{p}: checkpoint version {meta.get('version')!r}; this partfrac reads version "
            f"{CHECKPOINT_VERSION} only"
        )
    digest = arrays.get("digest")
    if digest is None or digest.dtype.kind != "U":
        raise CheckpointError(f"{p}: the checkpoint has no digest entry")
    if str(digest) != meta_digest(text):
        raise CheckpointError(
            f"{p}: the meta entry does not match the checkpoint's digest: altered or damaged"
        )
    listed = meta.get("arrays")
    if not isinstance(listed, dict):
        raise CheckpointError(f"{p}: the meta entry lists no arrays")
    names = set(arrays) - set(TEXT_ENTRIES)
    for name in sorted(set(listed) - names):
        raise CheckpointError(f"{p}: {_entry(name)} is missing")
    for name in sorted(names - set(listed)):
        raise CheckpointError(f"{p}: the array {name!r} is not in the checkpoint's list")
    for name in sorted(names):
        a, entry_ = arrays[name], listed[name]
        if not (isinstance(entry_, list) and len(entry_) == 3):
            raise CheckpointError(f"{p}: the list entry of the array {name!r} is {entry_!r}")
        dtype, shape, digest_ = entry_
        if dtype != a.dtype.str:
            raise CheckpointError(
                f"{p}: the array {name!r} has dtype {a.dtype.str}, its list says {dtype!r}"
            )
        if shape != list(a.shape):
            raise CheckpointError(
                f"{p}: the array {name!r} has shape {list(a.shape)}, its list says {shape!r}"
            )
        if digest_ != array_digest(a):
            raise CheckpointError(f"{p}: the array {name!r} does not match its digest: altered")
    return meta


def _expected_arrays(
    p: Path, meta: Mapping[str, Any], scalars: Mapping[str, Any]
) -> dict[str, tuple[str, int]]:
    """Every array entry the checkpoint must hold → (dtype kind, dimensions)."""
    fields, _, snap_kinds = _schema()
    out: dict[str, tuple[str, int]] = {}
    for name, kd in fields.items():
        if name == "s_ref" and scalars.get("s_ref", 0) is None:
            continue  # no factored reference: stored as a null scalar
        if name in OPTIONAL_ARRAYS and f"state.{name}" not in meta.get("arrays", {}):
            continue  # written only when not empty
        out[f"state.{name}"] = kd
    for col in meta["history"]["columns"]:
        out[f"history.{col}"] = ("f", 1)
    out["history.state_changes"] = ("i", 2)
    sinfo = meta["snapshots"]
    counts = {"kept": 0 if "files" in sinfo else sinfo["kept"]}
    counts.update(peak=int(sinfo["peak"]), last=int(sinfo["last"]))
    for prefix, count in counts.items():
        if count:
            for k, kind in snap_kinds.items():
                out[f"{prefix}.{k}"] = (kind, {"step": 1, "u": 3}.get(k, 2))
    return out


def _check_meta(p: Path, meta: Mapping[str, Any]) -> dict[str, Any]:
    """The structure of ``meta`` (types and counts); returns the scalars of the state."""
    _, scalar_types, _ = _schema()
    scalars = _get(p, meta, "scalars", dict, "meta entry")
    for name in sorted(set(scalar_types) - set(scalars)):
        raise CheckpointError(f"{p}: the driver state scalar {name!r} is missing")
    for name in sorted(set(scalars) - set(scalar_types) - {"s_ref"}):
        raise CheckpointError(f"{p}: the driver state has no scalar {name!r}")
    for name, kind in scalar_types.items():
        _get(p, scalars, name, kind, "driver state")
    if scalars.get("s_ref", None) is not None:
        raise CheckpointError(f"{p}: the driver state's 's_ref' is {scalars['s_ref']!r}")
    hinfo = _get(p, meta, "history", dict, "meta entry")
    sinfo = _get(p, meta, "snapshots", dict, "meta entry")
    if _get(p, hinfo, "n_struts", int, "history") < 0:
        raise CheckpointError(f"{p}: the history has {hinfo['n_struts']} struts")
    columns = _get(p, hinfo, "columns", list, "history")
    if columns[: len(STEP_COLUMNS)] != list(STEP_COLUMNS):
        raise CheckpointError(
            f"{p}: step columns {columns} differ from this partfrac's {list(STEP_COLUMNS)}"
        )
    if not all(isinstance(c, str) for c in columns) or len(set(columns)) != len(columns):
        raise CheckpointError(f"{p}: the history columns {columns!r} are not distinct names")
    _get(p, hinfo, "has_snapshots", bool, "history")
    if _get(p, sinfo, "limit", int, "snapshots entry") < 2:
        raise CheckpointError(f"{p}: the snapshots entry's limit is {sinfo['limit']}, not >= 2")
    if _get(p, sinfo, "stride", int, "snapshots entry") < 1:
        raise CheckpointError(f"{p}: the snapshots entry's stride is {sinfo['stride']}, not >= 1")
    if _get(p, sinfo, "kept", int, "snapshots entry") < 0:
        raise CheckpointError(f"{p}: the snapshots entry's kept is {sinfo['kept']}")
    _get(p, sinfo, "peak", bool, "snapshots entry")
    _get(p, sinfo, "last", bool, "snapshots entry")
    if "files" in sinfo:
        folder = _get(p, sinfo, "folder", str, "snapshots entry")
        if folder != snapshot_folder(p).name:
            raise CheckpointError(f"{p}: the snapshot folder {folder!r} is not beside it")
        files = _get(p, sinfo, "files", dict, "snapshots entry")
        if len(files) != sinfo["kept"]:
            raise CheckpointError(f"{p}: the list of snapshot files does not match its count")
        for name, digest in files.items():
            if not (_SNAPSHOT_NAME.fullmatch(name) and isinstance(digest, str)):
                raise CheckpointError(f"{p}: {name!r} is not the name of a snapshot file")
            if not (_HEX64.fullmatch(digest) and name.endswith(f"_{digest[:16]}.npz")):
                raise CheckpointError(f"{p}: the digest of {name!r} is {digest!r}")
    _get(p, meta, "step", int, "meta entry")
    if meta.get("config") is not None and not isinstance(meta["config"], dict):
        raise CheckpointError(f"{p}: the meta entry's config is not a table")
    if meta.get("fingerprint") is not None and not isinstance(meta["fingerprint"], str):
        raise CheckpointError(f"{p}: the meta entry's fingerprint is not a text")
    return dict(scalars)


def _check_arrays(p: Path, arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any]) -> None:
    expected = _expected_arrays(p, meta, meta["scalars"])
    names = set(arrays) - set(TEXT_ENTRIES)
    for name in sorted(set(expected) - names):
        raise CheckpointError(f"{p}: {_entry(name)} is missing")
    for name in sorted(names - set(expected)):
        raise CheckpointError(f"{p}: the array {name!r} does not belong in a checkpoint")
    for name, (kind, ndim) in expected.items():
        a = arrays[name]
        if a.dtype.kind != kind:
            raise CheckpointError(
                f"{p}: the array {name!r} has dtype {a.dtype}, expected dtype kind {kind!r}"
            )
        if a.ndim != ndim:
            raise CheckpointError(
                f"{p}: the array {name!r} has shape {a.shape}, expected {ndim} dimensions"
            )
    if arrays["history.state_changes"].shape[1] != 3:
        raise CheckpointError(f"{p}: the state changes are not rows of 3")


def _snapshots(
    p: Path, arrays: Mapping[str, np.ndarray], prefix: str, count: int
) -> list[Snapshot]:
    if count == 0:
        return []
    fields = {name: arrays[f"{prefix}.{name}"] for name in SNAPSHOT_FIELDS}
    if any(a.shape[0] != count for a in fields.values()):
        raise CheckpointError(f"{p}: the {prefix} snapshots do not have {count} rows each")
    steps = fields["step"]
    return [
        Snapshot(
            step=int(steps[i]),
            **{name: np.array(fields[name][i]) for name in SNAPSHOT_FIELDS if name != "step"},
        )
        for i in range(count)
    ]


def _stored_snapshots(p: Path, files: Mapping[str, str]) -> list[Snapshot]:
    """The kept snapshots a checkpoint names in its folder, each checked against its digest."""
    folder = snapshot_folder(p)
    _, _, kinds = _schema()
    try:
        mode = os.lstat(folder).st_mode
    except FileNotFoundError:
        mode = 0
    if files and not stat.S_ISDIR(mode):
        what = "missing" if mode == 0 else "not a folder (a symbolic link is refused)"
        raise CheckpointError(f"{p}: the snapshot folder {folder} is {what}")
    snaps = []
    for name, digest in files.items():
        f = folder / name
        try:
            is_file = stat.S_ISREG(os.lstat(f).st_mode)
        except FileNotFoundError:
            raise CheckpointError(f"{p}: the snapshot file {f} is missing") from None
        if not is_file:
            raise CheckpointError(f"{p}: the snapshot file {f} is not a regular file")
        arrays = _load(f, ())
        if set(arrays) != set(SNAPSHOT_FIELDS):
            raise CheckpointError(f"{f}: holds {sorted(arrays)}, not the fields of a snapshot")
        bad = [k for k, kind in kinds.items() if arrays[k].dtype.kind != kind]
        if bad or arrays["step"].ndim != 0:
            raise CheckpointError(f"{f}: the snapshot entries {bad or ['step']} are malformed")
        snap = Snapshot(
            step=int(arrays["step"]),
            **{k: np.array(arrays[k]) for k in SNAPSHOT_FIELDS if k != "step"},
        )
        if snapshot_digest(snap) != digest:
            raise CheckpointError(
                f"{f}: the snapshot file does not match the checkpoint (its digest differs)"
            )
        snaps.append(snap)
    return sorted(snaps, key=lambda s: s.step)


def read_checkpoint(path: str | os.PathLike[str], problem: Problem | None = None) -> Checkpoint:
    """Read a checkpoint written by :func:`partfrac.io.checkpoint.write_checkpoint`.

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
        (a ``ValueError``) if the file is missing or corrupt, holds an object, text or
        oversized array, is not a partfrac checkpoint or of another version, does not match
        its digests, lacks a field of the driver state or holds one too many, holds a field
        of the wrong type, dtype or shape, or belongs to another problem.
    """
    p = Path(path)
    arrays = _load(p, TEXT_ENTRIES)
    meta = _meta(p, arrays)
    scalars = _check_meta(p, meta)
    _check_arrays(p, arrays, meta)
    hinfo, sinfo = meta["history"], meta["snapshots"]
    columns = hinfo["columns"]
    rows = {c: arrays[f"history.{c}"].astype(np.float64).tolist() for c in columns}
    changes = arrays["history.state_changes"].astype(np.int64)
    fields, _, _ = _schema()
    kwargs: dict[str, Any] = dict(scalars)
    for name in fields:
        if f"state.{name}" in arrays:
            kwargs[name] = np.array(arrays[f"state.{name}"])
    history = History(
        n_struts=hinfo["n_struts"],
        rows=rows,
        _changes=[changes] if changes.size else [],
        gauges=tuple(columns[len(STEP_COLUMNS) :]),
    )
    if "files" in sinfo:
        kept = _stored_snapshots(p, sinfo["files"])
    else:
        kept = _snapshots(p, arrays, "kept", sinfo["kept"])
    by_step = {s.step: s for s in kept}
    if len(by_step) != sinfo["kept"]:
        raise CheckpointError(f"{p}: two kept snapshots are of the same step")
    peak = _snapshots(p, arrays, "peak", int(sinfo["peak"]))
    last = _snapshots(p, arrays, "last", int(sinfo["last"]))
    keeper = SnapshotKeeper.from_state(
        limit=sinfo["limit"],
        stride=sinfo["stride"],
        kept=by_step,
        peak=peak[0] if peak else None,
        last=last[0] if last else None,
    )
    if hinfo["has_snapshots"]:
        history.snapshots = keeper.collect()
    try:
        state = WorkingState(history=history, snapshots=keeper, **kwargs).freeze()
    except ValueError as exc:
        raise CheckpointError(f"{p}: {exc}") from None
    if meta["step"] != history.n_steps - 1:
        raise CheckpointError(
            f"{p}: the meta entry's step {meta['step']} is not the last of {history.n_steps}"
        )
    _check_sizes(p, state, None)
    ck = Checkpoint(state=state, meta=meta, path=p)
    if problem is not None:
        ck.check(problem)
    return ck


def _check_sizes(p: Path, state: DriverState, problem: Problem | None) -> None:
    m = state.history.n_struts
    n_steps = state.history.n_steps
    if any(len(v) != n_steps for v in state.history.rows.values()):
        raise CheckpointError(f"{p}: the step columns have different lengths")
    per_strut: tuple[str, ...] = (
        "kappa",
        "extra",
        "F_ext",
        "rate_sign",
        "prev_active",
        "last_soft",
        "states",
    )
    if state.s_ref is not None:
        per_strut += ("s_ref",)
    bad = [n for n in per_strut if np.shape(getattr(state, n)) != (m,)]
    if bad:
        raise CheckpointError(f"{p}: the arrays {bad} do not have one value per strut ({m})")
    snaps = [*state.snapshots.kept.values(), state.snapshots.peak, state.snapshots.last]
    for s in snaps:
        if s is None:
            continue
        if any(np.shape(getattr(s, k)) != (m,) for k in ("delta", "kappa", "force", "state")):
            raise CheckpointError(f"{p}: the snapshot of step {s.step} is not of {m} struts")
        if s.u.ndim != 2:
            raise CheckpointError(f"{p}: the snapshot of step {s.step} has u of {s.u.shape}")
    if problem is None:
        return
    if m != problem.network.n_struts or state.u.shape != (problem.n_dof,):
        raise CheckpointError(
            f"{p}: the checkpoint has {m} struts and {state.u.size} DOFs, the problem "
            f"{problem.network.n_struts} and {problem.n_dof}"
        )

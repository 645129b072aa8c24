"""The numbers of a run, gathered by meaning and compared bit for bit.

Shared by ``tests/regression/test_golden.py`` (a run against the golden files of the linear
solver in use) and ``benchmarks/byte_identity.py`` (the same runs on two git revisions).

A run writes three files whose numbers are compared:

``curve.csv``
    byte for byte.
``summary.json``
    every value (nested keys flattened to ``a.b``), except the keys of
    :data:`SUMMARY_IGNORED` (wall times, versions, paths, timestamps: not computed results).
    Numbers compare by value and bits (``14`` equals ``14.0``, ``0.0`` does not equal
    ``-0.0``), everything else by equality.
``history.h5``
    two ways, both surviving a change of the file's layout (group names, integer or float
    storage of counts, added datasets such as checksums):

    * through :func:`partfrac.io.history_h5.read_history`, by meaning
      (:func:`history_arrays`): the step columns ``steps/<column>``, the state changes
      ``state_changes/{step,strut,state}``, each snapshot ``snapshots/<step>/<field>``
      (``u``, ``delta``, ``kappa``, ``force``, ``state``, ``damage``), the particles and the
      strut network. Every key of the reference must be there in the other run;
    * through h5py (:func:`h5_arrays`): every numeric dataset ``h5/<path>`` and numeric
      attribute ``h5/<path>@<name>`` that both files have (except :data:`H5_IGNORED`).

Arrays compare on their values as float64 bit patterns (:func:`canonical`), so a count
stored as an integer in one file and as a float in the other is the same number; two integer
arrays compare as integers. Where a golden file keeps only an array's digest (the snapshots:
too large to keep whole), the digest of the canonical form is compared.

Run as a script, ``python golden_data.py dump HISTORY.h5 OUT.npz`` writes both sets of
arrays of one history file to ``OUT.npz`` (keys ``read/...`` and ``h5/...``), reading it
with the partfrac found on ``PYTHONPATH``: ``benchmarks/byte_identity.py`` reads each
revision's files with that revision's own reader.
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

#: Keys of ``summary.json`` (at any depth: the last component of the dotted key) that are
#: not computed results: wall times, versions, file paths and timestamps.
SUMMARY_IGNORED = frozenset(
    {
        "wall_time_s",
        "attempt_wall_time_s",
        "runs_wall_time_s",
        "cpu_time_s",
        "partfrac_version",
        "version",
        "particles_file",
        "out",
        "dir",
        "output_dir",
        "path",
        "timestamp",
        "started_at",
        "finished_at",
        "date",
        "host",
        "hostname",
    }
)

#: Attributes of ``history.h5`` that are not results: the layout's version and strings.
H5_IGNORED = frozenset({"schema_version", "partfrac_version"})

#: The fields of a snapshot, as read by ``read_history``.
SNAPSHOT_FIELDS = ("u", "delta", "kappa", "force", "state", "damage")


# --------------------------------------------------------------------------- summary.json


def summary_leaves(summary: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """``summary`` flattened to ``{"a.b": value}``, without the keys of
    :data:`SUMMARY_IGNORED`; lists stay whole values."""
    out: dict[str, Any] = {}
    for key, value in summary.items():
        if key in SUMMARY_IGNORED:
            continue
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(summary_leaves(value, f"{name}."))
        else:
            out[name] = value
    return out


def compared_summary(summary: Mapping[str, Any]) -> dict[str, Any]:
    """``summary`` without the keys of :data:`SUMMARY_IGNORED`, nested as it was (the content
    of a golden ``summary.json``)."""
    out: dict[str, Any] = {}
    for key, value in summary.items():
        if key in SUMMARY_IGNORED:
            continue
        out[key] = compared_summary(value) if isinstance(value, Mapping) else value
    return out


def same_value(a: Any, b: Any) -> bool:
    """Whether two JSON values are the same: numbers by value and sign bit (an int equals the
    float of the same value; NaN equals NaN), booleans only booleans, lists item by item."""
    if isinstance(a, bool) or isinstance(b, bool):
        return type(a) is type(b) and a == b
    if isinstance(a, int | float) and isinstance(b, int | float):
        fa, fb = float(a), float(b)
        if math.isnan(fa) or math.isnan(fb):
            return math.isnan(fa) and math.isnan(fb)
        return fa == fb and math.copysign(1.0, fa) == math.copysign(1.0, fb)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same_value(x, y) for x, y in zip(a, b, strict=True))
    return type(a) is type(b) and a == b


def summary_differences(reference: Mapping[str, Any], other: Mapping[str, Any]) -> list[str]:
    """The differences of ``other`` from ``reference`` (both ``summary.json`` contents): every
    compared key of the reference must be in ``other`` with the same value; keys that only
    ``other`` has (added since) are not differences."""
    ref, new = summary_leaves(reference), summary_leaves(other)
    out = [f"summary {k}: missing (was {ref[k]!r})" for k in ref if k not in new]
    out += [
        f"summary {k}: {ref[k]!r} -> {new[k]!r}"
        for k in ref
        if k in new and not same_value(ref[k], new[k])
    ]
    return out


# --------------------------------------------------------------------------- curve.csv


def bytes_difference(reference: bytes, other: bytes, what: str = "curve.csv") -> str:
    """Where two files first differ, as one line ("" when they are equal)."""
    if reference == other:
        return ""
    ra, rb = reference.splitlines(), other.splitlines()
    for i, (x, y) in enumerate(zip(ra, rb, strict=False)):
        if x != y:
            return f"{what} line {i + 1}: {x.decode()[:60]!r} -> {y.decode()[:60]!r}"
    return f"{what}: {len(ra)} lines -> {len(rb)} lines"


# --------------------------------------------------------------------------- arrays


def canonical(a: Any) -> np.ndarray:
    """The values of ``a`` as a C-ordered float64 array (integers and booleans exactly, up to
    2⁵³): the form in which arrays of two layouts are compared and digested."""
    return np.ascontiguousarray(np.asarray(a), dtype=np.float64)


#: Hexadecimal digits kept of a digest: 64 bits, so that a changed array goes unnoticed
#: with a chance of 2⁻⁶⁴.
DIGEST_CHARS = 16


def digest(a: Any) -> str:
    """SHA-256 of the shape and the canonical float64 bytes (little-endian) of ``a``, its
    first :data:`DIGEST_CHARS` hexadecimal digits."""
    c = canonical(a).astype("<f8", copy=False)
    h = hashlib.sha256(repr(tuple(c.shape)).encode())
    h.update(c.tobytes())
    return h.hexdigest()[:DIGEST_CHARS]


def array_difference(key: str, reference: np.ndarray, other: np.ndarray) -> str:
    """Where two arrays first differ, as one line ("" when they are the same numbers)."""
    a, b = np.asarray(reference), np.asarray(other)
    if a.shape != b.shape:
        return f"{key}: shape {a.shape} -> {b.shape}"
    if a.dtype.kind in "biu" and b.dtype.kind in "biu":
        diff = a.astype(np.int64) != b.astype(np.int64)
    else:
        ca, cb = canonical(a), canonical(b)
        diff = ca.view(np.uint64) != cb.view(np.uint64)
    if not diff.any():
        return ""
    where = np.unravel_index(int(np.flatnonzero(diff.ravel())[0]), a.shape)
    index = ",".join(str(int(i)) for i in where)
    return (
        f"{key}[{index}]: {a[where].item()!r} -> {b[where].item()!r} "
        f"({int(diff.sum())} of {a.size} differ)"
    )


def history_arrays(path: str | Path) -> dict[str, np.ndarray]:
    """The numbers of ``history.h5`` by meaning, read through ``read_history``: keys
    ``steps/<column>``, ``state_changes/{step,strut,state}``, ``snapshots/<step>/<field>``,
    ``particles/{centres,radii,box,removed_ids}``,
    ``network/{pairs,node_ids,L_i,L_j,L_m,area}``, ``seed``."""
    from partfrac.io.history_h5 import read_history

    saved = read_history(path)
    h = saved.history
    out: dict[str, np.ndarray] = {}
    columns = h.columns() if callable(h.columns) else h.columns
    for col in columns:
        out[f"steps/{col}"] = np.asarray(h.column(col))
    changes = h.state_changes() if callable(h.state_changes) else h.state_changes
    changes = np.asarray(changes).reshape(-1, 3)
    for i, name in enumerate(("step", "strut", "state")):
        out[f"state_changes/{name}"] = changes[:, i]
    for snap in h.snapshots:
        for name in SNAPSHOT_FIELDS[:-1]:
            out[f"snapshots/{snap.step}/{name}"] = np.asarray(getattr(snap, name))
        out[f"snapshots/{snap.step}/damage"] = np.asarray(saved.damage[snap.step])
    p = saved.particles
    out["particles/centres"] = np.asarray(p.centres)
    out["particles/radii"] = np.asarray(p.radii)
    out["particles/box"] = np.asarray(p.box.lengths)
    out["particles/removed_ids"] = np.asarray(saved.removed_ids)
    for name in ("pairs", "node_ids", "L_i", "L_j", "L_m", "area"):
        out[f"network/{name}"] = np.asarray(getattr(saved, name))
    out["seed"] = np.asarray(saved.seed)
    return out


def history_summary(path: str | Path) -> dict[str, Any]:
    """The summary stored in ``history.h5`` (``read_history(path).summary()``)."""
    from partfrac.io.history_h5 import read_history

    return dict(read_history(path).summary())


def h5_arrays(path: str | Path) -> dict[str, np.ndarray]:
    """Every numeric dataset (``<path>``) and numeric attribute (``<path>@<name>``) of an HDF5
    file, by its place in the file, except the attributes of :data:`H5_IGNORED`."""
    import h5py

    out: dict[str, np.ndarray] = {}

    def attrs(name: str, obj: Any) -> None:
        for key, value in obj.attrs.items():
            v = np.asarray(value)
            if key not in H5_IGNORED and v.dtype.kind in "biuf":
                out[f"{name}@{key}"] = v

    def visit(name: str, obj: Any) -> None:
        attrs(name, obj)
        if isinstance(obj, h5py.Dataset) and obj.dtype.kind in "biuf":
            out[name] = np.asarray(obj[()])

    with h5py.File(path, "r") as f:
        attrs("", f)
        f.visititems(visit)
    return out


def all_history_arrays(path: str | Path) -> dict[str, np.ndarray]:
    """:func:`history_arrays` under ``read/`` and :func:`h5_arrays` under ``h5/``."""
    out = {f"read/{k}": v for k, v in history_arrays(path).items()}
    out.update({f"h5/{k}": v for k, v in h5_arrays(path).items()})
    return out


def history_differences(
    reference: Mapping[str, np.ndarray],
    other: Mapping[str, np.ndarray],
    digests: Mapping[str, str] | None = None,
) -> list[str]:
    """The differences of ``other`` from ``reference`` (both :func:`all_history_arrays`).

    Every ``read/`` key of the reference (or of ``digests``) must be in ``other``; ``h5/``
    keys are compared where both have them (a layout may rename or add datasets).
    ``digests`` are the :func:`digest` of reference arrays not kept whole."""
    out: list[str] = []
    keys = dict.fromkeys([*reference, *(digests or {})])
    for key in keys:
        if key not in other:
            if key.startswith("read/"):
                out.append(f"{key}: missing")
            continue
        if key in reference:
            d = array_difference(key, reference[key], other[key])
        else:
            assert digests is not None
            d = "" if digest(other[key]) == digests[key] else f"{key}: digest differs"
        if d:
            out.append(d)
    return out


def first(differences: Iterable[str]) -> str:
    """The first of ``differences`` ("" if none), then how many more."""
    items = list(differences)
    if not items:
        return ""
    more = f" (+{len(items) - 1} more)" if len(items) > 1 else ""
    return items[0] + more


def _dump(history: str, out: str) -> None:
    arrays = all_history_arrays(history)
    summary = history_summary(history)
    np.savez(out, __summary__=text_array(json.dumps(summary)), **arrays)  # type: ignore[arg-type]


def text_array(text: str) -> np.ndarray:
    """``text`` as UTF-8 bytes in a uint8 array (to keep in an ``.npz`` without pickling)."""
    return np.frombuffer(text.encode("utf-8"), dtype=np.uint8)


def array_text(a: np.ndarray) -> str:
    """The text kept by :func:`text_array`."""
    return np.asarray(a, dtype=np.uint8).tobytes().decode("utf-8")


def load_dump(path: str | Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The arrays and the stored summary written by ``golden_data.py dump``."""
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files if k != "__summary__"}
        summary = json.loads(array_text(z["__summary__"]))
    return arrays, summary


if __name__ == "__main__":
    if len(sys.argv) != 4 or sys.argv[1] != "dump":
        sys.exit("usage: python golden_data.py dump HISTORY.h5 OUT.npz")
    _dump(sys.argv[2], sys.argv[3])

"""Reading ``history.h5`` back (:func:`partfrac.io.history_h5.read_history`): every name,
dtype, shape, range and length of the layout described in :mod:`partfrac.io.history_h5` is
checked after the file's links, storage and digests (:mod:`partfrac.io.history_checks`).

Any failure, including one raised by h5py or numpy on a damaged file, becomes one
:class:`~partfrac.io.history_checks.HistoryFileError` naming the file and the object being
read.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from partfrac.geometry.particles import Box, Particles
from partfrac.io.history_checks import HistoryFileError, one_line, open_regular, verify, walk
from partfrac.io.history_schema import (
    COUNT_COLUMNS,
    LAW_FLOATS,
    SCHEMA_VERSION,
    STRUT_GEOMETRY,
    SavedRun,
    snapshot_name,
)
from partfrac.material.law import StrutLaw
from partfrac.network.struts import Network
from partfrac.results.history import STEP_COLUMNS, History, Snapshot, StrutState

__all__ = ["read_file"]

_KINDS: dict[str, tuple[str, int, str]] = {
    "f8": ("f", 8, "64-bit floats"),
    "i8": ("i", 8, "64-bit integers"),
    "i1": ("i", 1, "8-bit integers"),
}
_N_STATES = len(StrutState)
#: Most digits of a snapshot group's step number.
MAX_NAME_DIGITS = 20


class _Reader:
    """Typed access to the objects :func:`walk` found; remembers what was read, so that
    members the layout does not have are refused."""

    def __init__(
        self,
        path: Path,
        objects: dict[str, Any],
        contents: tuple[dict[str, NDArray[Any]], dict[str, dict[str, Any]]],
    ) -> None:
        self.path = path
        self.objects = objects
        self.contents, self.attrs = contents
        self.used: set[str] = {"/"}
        self.where = "/"

    def fail(self, what: str) -> HistoryFileError:
        return HistoryFileError(f"{self.path}: {self.where}: {what}")

    def group(self, where: str) -> Any:
        import h5py

        self.where = where
        obj = self.objects.get(where)
        if obj is None:
            raise self.fail("missing group")
        if not isinstance(obj, h5py.Group):
            raise self.fail("expected a group, got a dataset")
        self.used.add(where)
        return obj

    def members(self, where: str) -> list[str]:
        return sorted(self.group(where))

    def has(self, where: str) -> bool:
        return where in self.objects

    def array(
        self, where: str, kind: str, shape: tuple[int | None, ...], unit: str | None = None
    ) -> NDArray[Any]:
        """The dataset ``where`` as an array of ``kind`` (``f8``, ``i8``, ``i1``) and
        ``shape`` (None: any length there), in native byte order; with ``unit``, its
        attribute ``unit`` must be that."""
        import h5py

        self.where = where
        obj = self.objects.get(where)
        if obj is None:
            raise self.fail("missing dataset")
        if not isinstance(obj, h5py.Dataset):
            raise self.fail("expected a dataset, got a group")
        self.used.add(where)
        letter, size, name = _KINDS[kind]
        dt = obj.dtype
        if dt.kind != letter or dt.itemsize != size:
            raise self.fail(f"expected {name}, got {dt}")
        got = tuple(int(n) for n in obj.shape)
        fits = len(got) == len(shape) and all(
            s is None or s == g for s, g in zip(shape, got, strict=True)
        )
        if not fits:
            want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
            raise self.fail(f"expected shape {want}, got {got}")
        if unit is not None:
            self.text_attr(obj, "unit", unit)
        data = np.asarray(self.contents[where])
        return data.astype(data.dtype.newbyteorder("="), copy=False)

    def floats(self, where: str, shape: tuple[int | None, ...], unit: str | None = None) -> Any:
        return np.ascontiguousarray(self.array(where, "f8", shape, unit), dtype=np.float64)

    def ints(
        self, where: str, shape: tuple[int | None, ...], low: int = 0, high: int | None = None
    ) -> NDArray[np.int64]:
        """An int64 dataset whose values lie in ``[low, high)``."""
        data = np.ascontiguousarray(self.array(where, "i8", shape), dtype=np.int64)
        self.in_range(data, low, high)
        return data

    def in_range(self, data: NDArray[Any], low: int, high: int | None) -> None:
        if data.size and (data.min() < low or (high is not None and data.max() >= high)):
            top = "" if high is None else f", {high}"
            raise self.fail(f"expected values in [{low}{top}), got {data.min()} to {data.max()}")

    def flags(self, where: str, n: int) -> NDArray[np.bool_]:
        data = self.array(where, "i1", (n,))
        self.in_range(data, 0, 2)
        return data.astype(bool)

    def length(self, where: str) -> int:
        """Rows of the dataset ``where`` (0 if it is missing or a scalar: reading it says so)."""
        obj = self.objects.get(where)
        shape: tuple[int, ...] = getattr(obj, "shape", None) or ()
        return int(shape[0]) if shape else 0

    def same_length(self, where: str, n: int, what: str) -> None:
        """Refuse the dataset ``where`` if it has rows but not ``n`` of them (``what``'s)."""
        self.where = where
        got = self.length(where)
        if getattr(self.objects.get(where), "shape", None) and got != n:
            raise self.fail(f"{got} rows, but {what} has {n}: columns of unequal length")

    def attr(self, obj: Any, name: str) -> Any:
        self.where = obj.name
        attrs = self.attrs[obj.name]
        if name not in attrs:
            raise self.fail(f"the attribute {name!r} is missing")
        return attrs[name]

    def int_attr(self, obj: Any, name: str, low: int | None = None) -> int:
        value = self.attr(obj, name)
        if not isinstance(value, int | np.integer) or isinstance(value, bool | np.bool_):
            raise self.fail(f"the attribute {name!r}: expected an integer, got {value!r}")
        if low is not None and value < low:
            raise self.fail(f"the attribute {name!r}: expected at least {low}, got {value}")
        return int(value)

    def float_attr(self, obj: Any, name: str) -> float:
        value = self.attr(obj, name)
        if not isinstance(value, float | np.floating):
            raise self.fail(f"the attribute {name!r}: expected a number, got {value!r}")
        return float(value)

    def text_attr(self, obj: Any, name: str, expected: str | None = None) -> str:
        value = self.attr(obj, name)
        if not isinstance(value, str):
            raise self.fail(f"the attribute {name!r}: expected a string, got {value!r}")
        if expected is not None and value != expected:
            raise self.fail(f"the attribute {name!r}: expected {expected!r}, got {value!r}")
        return value

    def json_attr(self, obj: Any, name: str, kind: type | tuple[type, ...]) -> Any:
        text = self.text_attr(obj, name)
        try:
            value = json.loads(text)
        except ValueError as exc:
            raise self.fail(f"the attribute {name!r} is not JSON ({exc})") from None
        if not isinstance(value, kind):
            raise self.fail(f"the attribute {name!r}: expected a JSON {kind}, got {value!r}")
        return value

    def finish(self) -> None:
        extra = sorted(set(self.objects) - self.used)
        if extra:
            self.where = extra[0]
            raise self.fail("not part of a partfrac history (an unexpected member)")


def read_file(path: Path, max_bytes: int) -> SavedRun:
    """:func:`partfrac.io.history_h5.read_history` (see there)."""
    import h5py

    stream = open_regular(path, max_bytes)
    where = "/"
    try:
        with stream:
            try:
                f = h5py.File(stream, "r")
            except Exception as exc:  # h5py raises OSError; anything else is as bad
                raise HistoryFileError(f"{path}: not an HDF5 file ({one_line(exc)})") from None
            with f:
                version = _version(path, f)
                objects = walk(path, f)
                reader = _Reader(path, objects, verify(path, objects))
                try:
                    saved = _read(reader, version)
                finally:
                    where = reader.where
                reader.finish()
                return saved
    except HistoryFileError:
        raise
    except Exception as exc:  # a damaged file: whatever h5py or numpy raised on it
        raise HistoryFileError(f"{path}: {where}: unreadable ({one_line(exc)})") from None


def _version(path: Path, f: Any) -> int:
    if "schema_version" not in f.attrs:
        raise HistoryFileError(f"{path}: not a partfrac history file (no schema_version)")
    version = f.attrs["schema_version"]
    if not isinstance(version, int | np.integer) or isinstance(version, bool | np.bool_):
        raise HistoryFileError(f"{path}: unknown schema_version {version!r}")
    version = int(version)
    if version > SCHEMA_VERSION:
        raise HistoryFileError(
            f"{path}: written with schema version {version} (partfrac "
            f"{f.attrs.get('partfrac_version', '?')}); this partfrac reads version "
            f"{SCHEMA_VERSION}: upgrade partfrac to read it"
        )
    if version == 1:
        raise HistoryFileError(
            f"{path}: written with schema version 1 (partfrac "
            f"{f.attrs.get('partfrac_version', '?')}), which has no checksums and lacks the "
            f"truss nodes of hybrid beams; this partfrac reads version {SCHEMA_VERSION}: "
            "run the specimen again"
        )
    if version != SCHEMA_VERSION:
        raise HistoryFileError(f"{path}: unknown schema_version {version}")
    return version


def _read(r: _Reader, version: int) -> SavedRun:
    root = r.group("/")
    # the particles: their dimension fixes every other shape
    r.group("/particles")
    lengths = r.floats("/particles/box", (None,), "mm")
    dim = lengths.size
    if dim not in (2, 3):
        raise r.fail(f"expected 2 or 3 extents, got {dim}")
    box = Box(lengths)
    centres = r.floats("/particles/centres", (None, dim), "mm")
    n = centres.shape[0]
    particles = Particles(centres, r.floats("/particles/radii", (n,), "mm"), box)
    removed_ids = r.ints("/particles/removed_ids", (None,), 0, n)

    g = r.group("/network")
    node_box = Box(r.floats("/network/box", (dim,), "mm"))
    node_centres = r.floats("/network/centres", (None, dim), "mm")
    n_nodes = node_centres.shape[0]
    nodes = Particles(node_centres, r.floats("/network/radii", (n_nodes,), "mm"), node_box)
    is_truss = r.flags("/network/truss", n_nodes)
    node_ids = r.ints("/network/node_ids", (n_nodes,), 0)
    pairs = r.ints("/network/pairs", (None, 2), 0, n_nodes)
    m = pairs.shape[0]
    network = Network(
        particles=nodes,
        node_ids=node_ids,
        pairs=pairs,
        beta=r.float_attr(g, "beta"),
        gamma=r.float_attr(g, "gamma"),
        thickness=r.float_attr(g, "thickness"),
    )
    geometry = {
        name: r.floats(f"/network/{name}", (m,), unit) for name, unit in STRUT_GEOMETRY.items()
    }

    g = r.group("/law")
    law_arrays = {name: r.floats(f"/law/{name}", (m,), unit) for name, unit in LAW_FLOATS.items()}
    secant = r.int_attr(g, "secant", 0)
    if secant > 1:
        raise r.fail(f"the attribute 'secant': expected 0 or 1, got {secant}")
    law = StrutLaw(
        **law_arrays,
        snapback=r.flags("/law/snapback", m),
        G_f=r.float_attr(g, "G_f"),
        secant=bool(secant),
        elastic=r.flags("/law/elastic", m) if r.has("/law/elastic") else None,
    )

    g = r.group("/problem")
    n_total = r.int_attr(g, "n_particles_total", 0)
    n_removed = r.int_attr(g, "n_removed", 0)
    description = r.json_attr(g, "description", dict)
    prescribed = r.ints("/problem/prescribed", (None,), 0, n_nodes * dim)
    pattern = r.floats("/problem/pattern", (prescribed.size,))
    node_sets = {
        name: r.ints(f"/problem/node_sets/{name}", (None,), 0, n_nodes)
        for name in r.members("/problem/node_sets")
    }

    g = r.group("/steps")
    gauges = r.json_attr(g, "gauges", list)
    if not all(isinstance(x, str) and x not in STEP_COLUMNS for x in gauges):
        raise r.fail(f"the attribute 'gauges': expected names of gauges, got {gauges!r}")
    columns = [*STEP_COLUMNS, *gauges]
    n_steps = r.length("/steps/u")
    rows: dict[str, list[float]] = {}
    for col in columns:
        where = f"/steps/{col}"
        unit = STEP_COLUMNS.get(col, "mm")
        r.same_length(where, n_steps, "/steps/u")
        if col in COUNT_COLUMNS:
            values = r.ints(where, (n_steps,), 0, 2 if col == "snapping" else None)
            r.text_attr(r.objects[where], "unit", unit)
            rows[col] = values.astype(np.float64).tolist()
        else:
            rows[col] = r.floats(where, (n_steps,), unit).tolist()

    r.group("/state_changes")
    step = r.ints("/state_changes/step", (None,), 0, n_steps)
    k = step.size
    r.same_length("/state_changes/strut", k, "/state_changes/step")
    strut = r.ints("/state_changes/strut", (k,), 0, m)
    r.same_length("/state_changes/state", k, "/state_changes/step")
    state = r.array("/state_changes/state", "i1", (k,))
    r.in_range(state, 0, _N_STATES)
    if np.any(np.diff(step) < 0):
        r.where = "/state_changes/step"
        raise r.fail("expected the changes in step order")
    ch = np.column_stack([step, strut, state.astype(np.int64)])
    history = History(n_struts=m, rows=rows, _changes=[ch] if k else [], gauges=tuple(gauges))

    r.group("/final")
    final_u = r.floats("/final/u", (n_nodes, dim), "mm")
    final_kappa = r.floats("/final/kappa", (m,), "mm")

    g = r.group("/snapshots")
    digits = r.int_attr(g, "name_digits", 1)
    if digits > MAX_NAME_DIGITS:
        raise r.fail(
            f"the attribute 'name_digits': expected at most {MAX_NAME_DIGITS}, got {digits}"
        )
    snaps: list[Snapshot] = []
    damage: dict[int, NDArray[np.float64]] = {}
    found: list[tuple[int, str]] = []
    for name in r.members("/snapshots"):
        s = r.group(f"/snapshots/{name}")
        at = r.int_attr(s, "step", 0)
        if at >= n_steps:
            raise r.fail(f"the attribute 'step': expected a step below {n_steps}, got {at}")
        if name != snapshot_name(at, digits):
            raise r.fail(f"the group of step {at} must be named {snapshot_name(at, digits)!r}")
        found.append((at, name))
    for at, name in sorted(found):
        base = f"/snapshots/{name}"
        s = r.group(base)
        r.float_attr(s, "u_control")
        r.float_attr(s, "P")
        snap_state = r.array(f"{base}/state", "i1", (m,), "StrutState")
        r.in_range(snap_state, 0, _N_STATES)
        snaps.append(
            Snapshot(
                step=at,
                u=r.floats(f"{base}/u", (n_nodes, dim), "mm"),
                delta=r.floats(f"{base}/delta", (m,), "mm"),
                kappa=r.floats(f"{base}/kappa", (m,), "mm"),
                force=r.floats(f"{base}/force", (m,), "N"),
                state=np.ascontiguousarray(snap_state, dtype=np.int8),
            )
        )
        damage[at] = r.floats(f"{base}/damage", (m,), "1")
    history.snapshots = snaps

    r.where = "/"
    seed = r.int_attr(root, "seed", -1)
    return SavedRun(
        history=history,
        status=r.text_attr(root, "status"),
        message=r.text_attr(root, "message"),
        parameters=r.json_attr(root, "parameters", dict),
        config=r.json_attr(root, "config", (dict, type(None))),
        counters=r.json_attr(root, "counters", dict),
        particles=particles,
        removed_ids=removed_ids,
        network=network,
        is_truss=is_truss,
        law=law,
        node_sets=node_sets,
        prescribed=prescribed,
        pattern=pattern,
        n_particles_total=n_total,
        n_removed=n_removed,
        description=description,
        final_u=final_u,
        final_kappa=final_kappa,
        **geometry,
        schema_version=version,
        partfrac_version=r.text_attr(root, "partfrac_version"),
        seed=seed,
        damage=damage,
        _summary=r.json_attr(root, "summary", dict),
    )

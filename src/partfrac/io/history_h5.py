"""The history of a run as one HDF5 file, ``history.h5``, and :func:`read_history`.

Why HDF5 (h5py): the file is self-describing (every array carries its name, shape, dtype
and unit attribute, the run its configuration and summary), chunked (the step table and the
state changes are resizable, so the file can be appended to; the sparse snapshot fields are
compressed), a single file per run, and read everywhere: ParaView, HDFView, h5dump, MATLAB,
Julia, and Python through h5py. NetCDF-4 (the same HDF5 underneath) through xarray would
pull pandas and xarray into the dependencies for no gain in what is stored.

The file is complete: every figure of the run and its ParaView files can be made again from
it alone (:mod:`partfrac.io.saved_run`), the truss nodes of a hybrid beam included.

Layout (schema version :data:`SCHEMA_VERSION`)::

    /                       attrs: schema_version, partfrac_version, seed (-1: none),
                                   config, summary, parameters, tuning (the solver's
                                   Tuning, also in parameters), counters (JSON strings),
                                   status, message
    /particles              centres (n, dim) mm, radii (n,) mm, box (dim,) mm,
                            removed_ids (k,): generated particles not in the mechanical system
    /network                centres (n_nodes, dim) mm, radii (n_nodes,) mm, box (dim,) mm:
                            every node (particles and truss nodes, whose radius is a
                            pseudo-radius); truss (n_nodes,) 1 for a truss node of a hybrid
                            beam, 0 for a particle; node_ids (n_nodes,) index of each node in
                            the particles followed by the truss nodes; pairs (m, 2) node
                            indices; L_i, L_j, L_m (m,) mm, area (m,) mm²;
                            attrs beta, gamma, thickness (mm)
    /law                    S, S_a (N/mm), L_m (mm), A (mm²), P_t (N), d_p, d_f (mm),
                            k_s (N/mm), snapback (m,) 0/1, elastic (m,) 0/1 (if the law has
                            struts that never soften); attrs G_f (N/mm), secant (0/1)
    /problem                prescribed (k,) DOF indices, pattern (k,) mm/mm,
                            node_sets/<name> node indices; attrs n_particles_total,
                            n_removed, description (JSON)
    /steps/<column>         one (n_steps,) dataset per column of
                            :data:`partfrac.results.history.STEP_COLUMNS` and per gauge, attr
                            ``unit``; counts (:data:`COUNT_COLUMNS`) as int64, others float64;
                            attr gauges (JSON)
    /state_changes          step, strut, state (k,): every change of a strut's state
    /final                  u (n_nodes, dim) mm, kappa (m,) mm: the fields at the last step
    /snapshots/step_<step>  step zero-padded to :attr:`name_digits` (attr of /snapshots), so
                            that the groups list in step order; u (n_nodes, dim) mm,
                            delta (m,) mm, kappa (m,) mm, force (m,) N, state (m,),
                            damage (m,) = dissipated energy / (G_f A);
                            attrs step (int), u_control (mm), P (N)

Every object also carries ``sha256``, the digest of its content
(:mod:`partfrac.io.history_checks`).

:func:`read_history` reads only a regular file, refuses links and storage leading outside it,
checks every digest, then every name, dtype, shape, range and length against this layout,
and returns a :class:`SavedRun`, which reads like a :class:`~partfrac.results.result.Result`:
``history`` (columns, ``states_at``, ``snapshots``), ``u``, ``P``, ``peak_load``,
``summary()``, ``network``, ``law``. Every failure is a :class:`HistoryFileError` naming the
file and the object. Files of schema version 1 (without digests and truss coordinates) are
refused with a message saying so.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from partfrac.geometry.particles import Particles
from partfrac.io.files import atomic_path, jsonable
from partfrac.io.history_checks import (
    MAX_HISTORY_BYTES,
    HistoryFileError,
    seal_dataset,
    seal_groups,
)
from partfrac.io.history_schema import (
    COUNT_COLUMNS,
    LAW_FLOATS,
    SCHEMA_VERSION,
    SNAPSHOT_DIGITS,
    STRUT_GEOMETRY,
    SavedRun,
    snapshot_name,
)

if TYPE_CHECKING:
    from partfrac.results.result import Result

__all__ = [
    "COUNT_COLUMNS",
    "SCHEMA_VERSION",
    "HistoryFileError",
    "SavedRun",
    "read_history",
    "snapshot_name",
    "write_history",
]

_NODE_SET_NAME = re.compile(r"[A-Za-z0-9_.\-]+")

FloatArray = NDArray[np.float64]


def _json(value: Any) -> str:
    return json.dumps(jsonable(value), allow_nan=False)


def _dataset(group: Any, name: str, data: Any, unit: str | None = None, **kw: Any) -> None:
    """The dataset ``name`` of ``group`` holding ``data`` (with its ``unit`` attribute if
    given; ``kw``: h5py's storage options), sealed by its digest computed from the array
    written, not read back."""
    arr = np.asarray(data)
    ds = group.create_dataset(name, data=arr, **kw)
    seal_dataset(ds, arr, {} if unit is None else {"unit": unit})


def _resizable(group: Any, name: str, data: np.ndarray, unit: str | None = None) -> None:
    """A chunked dataset that can grow along its first axis (appendable)."""
    data = np.asarray(data)
    chunk_rows = max(1, min(int(data.shape[0]) if data.ndim else 1, 4096))
    _dataset(
        group,
        name,
        data,
        unit,
        maxshape=(None, *data.shape[1:]),
        chunks=(chunk_rows, *data.shape[1:]),
    )


def _field(group: Any, name: str, data: np.ndarray, unit: str, compress: bool = False) -> None:
    """A snapshot field; the sparse ones (state, damage: mostly 0) gzip-compressed. The
    float fields are stored plain: their bits do not compress (gzip saves ~15 % of them at
    five times the writing time)."""
    kw: dict[str, Any] = {"compression": "gzip", "shuffle": True} if compress else {}
    _dataset(group, name, data, unit, **kw)


def _counts(name: str, values: FloatArray) -> NDArray[np.int64]:
    ints = values.astype(np.int64)
    if not np.array_equal(ints, values):
        raise ValueError(f"result: the step column {name!r} holds counts that are not integers")
    return ints


def _flag(values: NDArray[np.bool_]) -> NDArray[np.int8]:
    return np.asarray(values, dtype=bool).astype(np.int8)


def write_history(
    path: str | os.PathLike[str],
    result: Result,
    *,
    particles: Particles | None = None,
    config: Mapping[str, Any] | None = None,
) -> Path:
    """Write ``result`` to ``path`` as an HDF5 history file (layout in the module doc).

    Parameters
    ----------
    path
        The file (replaced atomically if it exists).
    result
        A finished run.
    particles
        The full generated configuration (mm), removed particles included; default the
        particles of the mechanical system.
    config
        The resolved run configuration (stored as JSON in the ``config`` attribute).

    Returns
    -------
    Path
        The file written.
    """
    import h5py

    from partfrac.version import __version__

    path = Path(path)
    problem = result.problem
    net, law = problem.network, problem.law
    parts = net.particles if particles is None else particles
    truss = problem.node_sets.get("truss")
    is_truss = np.zeros(net.n_nodes, dtype=np.int8)
    if truss is not None:
        is_truss[np.asarray(truss, dtype=np.int64)] = 1
    for name in problem.node_sets:
        if not _NODE_SET_NAME.fullmatch(name) or name in (".", ".."):
            raise ValueError(f"problem.node_sets: the name {name!r} cannot name an HDF5 dataset")
    seed = result.parameters.get("seed")
    hist = result.history
    u_col, P_col = hist.column("u"), hist.column("P")
    digits = max(SNAPSHOT_DIGITS, len(str(max(hist.n_steps - 1, 0))))
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w", libver=("v108", "v108")) as f:
            f.attrs["schema_version"] = SCHEMA_VERSION
            f.attrs["partfrac_version"] = __version__
            f.attrs["seed"] = int(seed) if isinstance(seed, int) else -1
            f.attrs["config"] = _json(dict(config) if config is not None else None)
            f.attrs["summary"] = _json(result.summary())
            f.attrs["parameters"] = _json(result.parameters)
            f.attrs["tuning"] = _json(result.parameters.get("tuning"))
            f.attrs["counters"] = _json(result.counters)
            f.attrs["status"] = result.status
            f.attrs["message"] = result.message
            g = f.create_group("particles")
            _dataset(g, "centres", parts.centres, "mm")
            _dataset(g, "radii", parts.radii, "mm")
            _dataset(g, "box", parts.box.lengths, "mm")
            _dataset(g, "removed_ids", np.asarray(problem.removed_ids, dtype=np.int64))
            g = f.create_group("network")
            g.attrs.update({"beta": net.beta, "gamma": net.gamma, "thickness": net.thickness})
            _dataset(g, "centres", net.particles.centres, "mm")
            _dataset(g, "radii", net.particles.radii, "mm")
            _dataset(g, "box", net.particles.box.lengths, "mm")
            _dataset(g, "truss", is_truss)
            _dataset(g, "pairs", np.asarray(net.pairs, dtype=np.int64))
            _dataset(g, "node_ids", np.asarray(net.node_ids, dtype=np.int64))
            for name, unit in STRUT_GEOMETRY.items():
                _dataset(g, name, getattr(net, name), unit)
            g = f.create_group("law")
            g.attrs["G_f"] = float(law.G_f)
            g.attrs["secant"] = int(bool(law.secant))
            for name, unit in LAW_FLOATS.items():
                data = np.asarray(getattr(law, name), dtype=np.float64)
                _dataset(g, name, data, unit)
            _dataset(g, "snapback", _flag(law.snapback))
            if law.elastic is not None:
                _dataset(g, "elastic", _flag(law.elastic))
            g = f.create_group("problem")
            g.attrs["n_particles_total"] = int(problem.n_particles_total)
            g.attrs["n_removed"] = int(problem.n_removed)
            g.attrs["description"] = _json(problem.description)
            _dataset(g, "prescribed", np.asarray(problem.prescribed, dtype=np.int64))
            _dataset(g, "pattern", np.asarray(problem.pattern, dtype=np.float64))
            sets = g.create_group("node_sets")
            for name, members in problem.node_sets.items():
                _dataset(sets, name, np.asarray(members, dtype=np.int64))
            g = f.create_group("steps")
            g.attrs["gauges"] = json.dumps(list(hist.gauges))
            for col in hist.columns:
                values = hist.column(col)
                column: np.ndarray = _counts(col, values) if col in COUNT_COLUMNS else values
                _resizable(g, col, column, hist.unit(col))
            ch = hist.state_changes
            g = f.create_group("state_changes")
            _resizable(g, "step", ch[:, 0].astype(np.int64))
            _resizable(g, "strut", ch[:, 1].astype(np.int64))
            _resizable(g, "state", ch[:, 2].astype(np.int8))
            g = f.create_group("final")
            _field(g, "u", np.asarray(result.final_u, dtype=np.float64), "mm")
            _field(g, "kappa", np.asarray(result.final_kappa, dtype=np.float64), "mm")
            g = f.create_group("snapshots")
            g.attrs["name_digits"] = digits
            energy = np.asarray(law.G_f * law.A, dtype=np.float64)
            for snap in hist.snapshots:
                s = g.create_group(snapshot_name(snap.step, digits))
                s.attrs["step"] = int(snap.step)
                s.attrs["u_control"] = float(u_col[snap.step])
                s.attrs["P"] = float(P_col[snap.step])
                _field(s, "u", snap.u, "mm")
                _field(s, "delta", snap.delta, "mm")
                _field(s, "kappa", snap.kappa, "mm")
                _field(s, "force", snap.force, "N")
                _field(s, "state", snap.state, "StrutState", compress=True)
                damage = law.dissipated_energy(snap.kappa) / energy
                _field(s, "damage", damage, "1", compress=True)
            seal_groups(f)
    return path


def read_history(path: str | os.PathLike[str], *, max_bytes: int = MAX_HISTORY_BYTES) -> SavedRun:
    """Read a ``history.h5`` written by :func:`write_history`, checking all of it.

    Parameters
    ----------
    path
        The file; it must be a regular file (a FIFO or a device is refused unopened).
    max_bytes
        Largest file accepted, bytes (default 64 GiB).

    Raises
    ------
    HistoryFileError
        (a ``ValueError``), one line naming the file and the object, if the file is missing,
        not a regular file, too large, not HDF5, not a partfrac history, of another schema
        version, holds a link or storage leading outside it, was altered (a digest differs),
        or anything is missing, of the wrong type or shape, or inconsistent.
    """
    from partfrac.io.history_reader import read_file

    return read_file(Path(path), max_bytes)

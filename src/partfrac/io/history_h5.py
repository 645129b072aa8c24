"""The history of a run as one HDF5 file, ``history.h5``, and :func:`read_history`.

Why HDF5 (h5py): the file is self-describing (every array carries its name, shape, dtype
and unit attribute, the run its configuration and summary), chunked (the step table and the
state changes are resizable, so the file can be appended to; the sparse snapshot fields are
compressed), a single file per run, and read everywhere: ParaView, HDFView, h5dump, MATLAB,
Julia, and Python through h5py. NetCDF-4 (the same HDF5 underneath) through xarray would
pull pandas and xarray into the dependencies for no gain in what is stored.

Layout (schema version :data:`SCHEMA_VERSION`)::

    /                       attrs: schema_version, partfrac_version, seed (-1: none),
                                   config, summary, parameters (JSON strings), status, message
    /particles              centres (n, 2) mm, radii (n,) mm, box (2,) mm,
                            removed_ids (k,): particles not in the mechanical system
    /network                pairs (m, 2) node indices, node_ids (n_nodes,) particle of each
                            node, L_i, L_j, L_m (m,) mm, area (m,) mm²;
                            attrs beta, gamma, thickness
    /law                    S, P_t, d_p, d_f (m,): stiffness N/mm, strength N, elongations mm
    /steps/<column>         one (n_steps,) dataset per column of
                            :data:`partfrac.results.history.STEP_COLUMNS`, attr ``unit``
    /state_changes          step, strut, state (k,): every change of a strut's state
    /snapshots/<step>       u (n_nodes, 2) mm, delta (m,) mm, kappa (m,) mm, force (m,) N,
                            state (m,), damage (m,) = dissipated energy / (G_f A);
                            attrs step, u_control (mm), P (N)

:func:`read_history` checks ``schema_version`` (a file from a newer partfrac, or not a
partfrac history, is refused with a clear message) and returns a :class:`SavedRun`, which
reads like a :class:`~partfrac.results.result.Result`: ``history`` (columns,
``states_at``, ``snapshots``), ``u``, ``P``, ``peak_load``, ``summary()``.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from partfrac.errors import PartfracError
from partfrac.geometry.particles import Box, Particles
from partfrac.io.files import atomic_path, jsonable
from partfrac.results.history import STEP_COLUMNS, History, Snapshot
from partfrac.results.result import CurveView

if TYPE_CHECKING:
    from partfrac.results.result import Result

__all__ = ["SCHEMA_VERSION", "HistoryFileError", "SavedRun", "read_history", "write_history"]

#: Version of the layout above; a reader refuses files with a larger one.
SCHEMA_VERSION = 1

FloatArray = NDArray[np.float64]


class HistoryFileError(PartfracError, ValueError):
    """A file that is not a readable partfrac history (or of a newer schema)."""


def _json(value: Any) -> str:
    return json.dumps(jsonable(value), allow_nan=False)


def _resizable(group: Any, name: str, data: np.ndarray, unit: str | None = None) -> None:
    """A chunked dataset that can grow along its first axis (appendable)."""
    data = np.asarray(data)
    chunk_rows = max(1, min(int(data.shape[0]) if data.ndim else 1, 4096))
    ds = group.create_dataset(
        name,
        data=data,
        maxshape=(None, *data.shape[1:]),
        chunks=(chunk_rows, *data.shape[1:]),
    )
    if unit is not None:
        ds.attrs["unit"] = unit


def _field(group: Any, name: str, data: np.ndarray, unit: str, compress: bool = False) -> None:
    """A snapshot field; the sparse ones (state, damage: mostly 0) gzip-compressed. The
    float fields are stored plain: their bits do not compress (gzip saves ~15 % of them at
    five times the writing time)."""
    kw: dict[str, Any] = {"compression": "gzip", "shuffle": True} if compress else {}
    ds = group.create_dataset(name, data=np.asarray(data), **kw)
    ds.attrs["unit"] = unit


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

    from partfrac import __version__

    path = Path(path)
    problem = result.problem
    net, law = problem.network, problem.law
    parts = net.particles if particles is None else particles
    seed = result.parameters.get("seed")
    hist = result.history
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs["schema_version"] = SCHEMA_VERSION
            f.attrs["partfrac_version"] = __version__
            f.attrs["seed"] = int(seed) if isinstance(seed, int) else -1
            f.attrs["config"] = _json(dict(config) if config is not None else None)
            f.attrs["summary"] = _json(result.summary())
            f.attrs["parameters"] = _json(result.parameters)
            f.attrs["status"] = result.status
            f.attrs["message"] = result.message
            g = f.create_group("particles")
            g.create_dataset("centres", data=parts.centres).attrs["unit"] = "mm"
            g.create_dataset("radii", data=parts.radii).attrs["unit"] = "mm"
            g.create_dataset("box", data=parts.box.lengths).attrs["unit"] = "mm"
            g.create_dataset("removed_ids", data=np.asarray(problem.removed_ids, dtype=np.int64))
            g = f.create_group("network")
            g.attrs.update({"beta": net.beta, "gamma": net.gamma, "thickness": net.thickness})
            g.create_dataset("pairs", data=net.pairs)
            g.create_dataset("node_ids", data=net.node_ids)
            for name, unit in (("L_i", "mm"), ("L_j", "mm"), ("L_m", "mm"), ("area", "mm^2")):
                g.create_dataset(name, data=getattr(net, name)).attrs["unit"] = unit
            g = f.create_group("law")
            g.attrs["G_f"] = float(law.G_f)
            for name, unit in (("S", "N/mm"), ("P_t", "N"), ("d_p", "mm"), ("d_f", "mm")):
                g.create_dataset(name, data=getattr(law, name)).attrs["unit"] = unit
            g = f.create_group("steps")
            g.attrs["gauges"] = json.dumps(list(hist.gauges))
            for col in hist.columns:
                _resizable(g, col, hist.column(col), hist.unit(col))
            ch = hist.state_changes
            g = f.create_group("state_changes")
            _resizable(g, "step", ch[:, 0])
            _resizable(g, "strut", ch[:, 1])
            _resizable(g, "state", ch[:, 2].astype(np.int8))
            g = f.create_group("snapshots")
            energy = np.asarray(law.G_f * law.A, dtype=np.float64)
            u_col, P_col = hist.column("u"), hist.column("P")
            for snap in hist.snapshots:
                s = g.create_group(str(snap.step))
                s.attrs["step"] = snap.step
                s.attrs["u_control"] = float(u_col[snap.step])
                s.attrs["P"] = float(P_col[snap.step])
                _field(s, "u", snap.u, "mm")
                _field(s, "delta", snap.delta, "mm")
                _field(s, "kappa", snap.kappa, "mm")
                _field(s, "force", snap.force, "N")
                _field(s, "state", snap.state, "StrutState", compress=True)
                damage = law.dissipated_energy(snap.kappa) / energy
                _field(s, "damage", damage, "1", compress=True)
    return path


@dataclass
class SavedRun(CurveView):
    """A run read back from ``history.h5``; it reads like a
    :class:`~partfrac.results.result.Result` (without the solver objects).

    Attributes
    ----------
    history
        Step table (``column``, ``table``), ``state_changes``, ``states_at(step)`` and
        ``snapshots`` (with their ``damage`` in :attr:`damage`).
    status, message, parameters, config
        How the run ended, its parameters and its resolved configuration (None if none).
    particles
        The full configuration (mm); ``removed_ids`` those not in the mechanical system.
    pairs, node_ids, L_i, L_j, L_m, area
        The strut network (node indices, particle of each node, lengths mm, areas mm²).
    damage
        Per snapshot step: dissipated energy / (G_f A) of each strut.
    schema_version, partfrac_version, seed
        Of the file (seed -1: no seed, own particles).
    """

    history: History
    status: str
    message: str
    parameters: dict[str, Any]
    config: dict[str, Any] | None
    particles: Particles
    removed_ids: NDArray[np.int64]
    pairs: NDArray[np.int64]
    node_ids: NDArray[np.int64]
    L_i: FloatArray
    L_j: FloatArray
    L_m: FloatArray
    area: FloatArray
    schema_version: int
    partfrac_version: str
    seed: int
    damage: dict[int, FloatArray] = field(default_factory=dict)
    _summary: dict[str, Any] = field(default_factory=dict, repr=False)

    def summary(self) -> dict[str, Any]:
        """The run's summary as written (the content of ``summary.json``)."""
        return dict(self._summary)


def _attr_json(p: Path, attrs: Any, name: str) -> Any:
    try:
        return json.loads(attrs[name])
    except KeyError:
        raise HistoryFileError(f"{p}: the attribute {name!r} is missing") from None
    except (TypeError, ValueError) as exc:
        raise HistoryFileError(f"{p}: the attribute {name!r} is not JSON ({exc})") from None


def read_history(path: str | os.PathLike[str]) -> SavedRun:
    """Read a ``history.h5`` written by :func:`write_history`.

    Raises
    ------
    HistoryFileError
        (a ``ValueError``) if the file is missing, not HDF5, not a partfrac history, of a
        newer or unknown schema version, or incomplete.
    """
    import h5py

    p = Path(path)
    if not p.is_file():
        raise HistoryFileError(f"{p}: no such history file")
    try:
        f = h5py.File(p, "r")
    except OSError as exc:
        raise HistoryFileError(f"{p}: not an HDF5 file ({exc})") from None
    with f:
        if "schema_version" not in f.attrs:
            raise HistoryFileError(f"{p}: not a partfrac history file (no schema_version)")
        version = f.attrs["schema_version"]
        if not isinstance(version, int | np.integer) or isinstance(version, bool | np.bool_):
            raise HistoryFileError(f"{p}: unknown schema_version {version!r}")
        version = int(version)
        if version > SCHEMA_VERSION:
            raise HistoryFileError(
                f"{p}: written with schema version {version} (partfrac "
                f"{f.attrs.get('partfrac_version', '?')}); this partfrac reads versions up to "
                f"{SCHEMA_VERSION}: upgrade partfrac to read it"
            )
        if version < 1:
            raise HistoryFileError(f"{p}: unknown schema_version {version}")
        try:
            return _read_v1(p, f, version)
        except KeyError as exc:
            raise HistoryFileError(f"{p}: incomplete history file ({exc})") from None


def _read_v1(p: Path, f: Any, version: int) -> SavedRun:
    steps = f["steps"]
    gauges = tuple(json.loads(steps.attrs.get("gauges", "[]")))
    columns = [*STEP_COLUMNS, *gauges]
    rows = {col: np.asarray(steps[col][()], dtype=np.float64).tolist() for col in columns}
    n_struts = int(f["network/pairs"].shape[0])
    g = f["state_changes"]
    ch = np.column_stack([np.asarray(g[k][()], dtype=np.int64) for k in ("step", "strut", "state")])
    history = History(n_struts=n_struts, rows=rows, _changes=[ch] if ch.size else [], gauges=gauges)
    damage: dict[int, FloatArray] = {}
    snaps = []
    for name in sorted(f["snapshots"], key=int):
        s = f["snapshots"][name]
        step = int(s.attrs["step"])
        snaps.append(
            Snapshot(
                step=step,
                u=np.asarray(s["u"][()], dtype=np.float64),
                delta=np.asarray(s["delta"][()], dtype=np.float64),
                kappa=np.asarray(s["kappa"][()], dtype=np.float64),
                force=np.asarray(s["force"][()], dtype=np.float64),
                state=np.asarray(s["state"][()], dtype=np.int8),
            )
        )
        damage[step] = np.asarray(s["damage"][()], dtype=np.float64)
    history.snapshots = snaps
    part = f["particles"]
    particles = Particles(
        np.asarray(part["centres"][()], dtype=np.float64),
        np.asarray(part["radii"][()], dtype=np.float64),
        Box(np.asarray(part["box"][()], dtype=np.float64)),
    )
    net = f["network"]

    def arr(name: str, dtype: type) -> Any:
        return np.asarray(net[name][()], dtype=dtype)

    config = _attr_json(p, f.attrs, "config")
    return SavedRun(
        history=history,
        status=str(f.attrs["status"]),
        message=str(f.attrs["message"]),
        parameters=_attr_json(p, f.attrs, "parameters"),
        config=config,
        particles=particles,
        removed_ids=np.asarray(part["removed_ids"][()], dtype=np.int64),
        pairs=arr("pairs", np.int64),
        node_ids=arr("node_ids", np.int64),
        L_i=arr("L_i", np.float64),
        L_j=arr("L_j", np.float64),
        L_m=arr("L_m", np.float64),
        area=arr("area", np.float64),
        schema_version=version,
        partfrac_version=str(f.attrs.get("partfrac_version", "")),
        seed=int(f.attrs["seed"]),
        damage=damage,
        _summary=_attr_json(p, f.attrs, "summary"),
    )

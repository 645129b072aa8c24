"""ParaView files of a run: ``vtk/run.pvd`` and one ``vtk/step_XXXXX.vtu`` per written step.

Each ``.vtu`` (VTK XML unstructured grid, written with meshio, binary and zlib-compressed) has

* points: the particle centres (z = 0), mm; with point data ``radius`` (mm),
  ``displacement`` (3 components, mm; z = 0) and ``active`` (1 for particles of the
  mechanical system, 0 for removed ones, which do not move);
* cells: the struts as lines between the centres, with cell data ``force`` (N), ``strain``
  (the mean matrix-layer strain, :meth:`partfrac.material.law.StrutLaw.matrix_strain`),
  ``state`` (:class:`partfrac.results.history.StrutState`: 0 elastic, 1 softening,
  2 unloading, 3 open) and ``dissipated_energy`` (N·mm).

The steps written are the peak, the last, and ``n_steps`` evenly spaced ones among the
snapshots the run kept (:func:`vtk_steps`). ``run.pvd`` is a small XML collection that lists
them with ``timestep`` = the step number, so ParaView plays the run as a time series (open
``run.pvd``); the load-point displacement and the load of each step are in ``curve.csv``
and ``history.h5`` (meshio writes no field data to ``.vtu``). Old ``step_*.vtu`` files not
in the new set are removed, so the folder always matches its ``run.pvd``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING
from xml.sax.saxutils import quoteattr

import numpy as np

from partfrac.geometry.particles import Particles
from partfrac.io.files import atomic_path, inside

if TYPE_CHECKING:
    from partfrac.results.result import Result

__all__ = ["vtk_steps", "write_vtk"]

PVD_NAME = "run.pvd"


def vtk_steps(available: Sequence[int], peak: int, last: int, n_steps: int = 20) -> list[int]:
    """The snapshot steps to write: ``n_steps`` evenly spaced among ``available`` (first and
    last included), plus ``peak`` and ``last`` if available; sorted, without repeats."""
    if isinstance(n_steps, bool) or not isinstance(n_steps, int | np.integer) or n_steps < 1:
        raise ValueError(f"n_steps: expected a positive integer, got {n_steps!r}")
    steps = np.unique(np.asarray(list(available), dtype=np.int64))
    if steps.size == 0:
        return []
    k = min(int(n_steps), steps.size)
    idx = np.unique(np.round(np.linspace(0, steps.size - 1, k)).astype(np.int64))
    chosen = set(steps[idx].tolist())
    chosen |= {s for s in (int(peak), int(last)) if s in set(steps.tolist())}
    return sorted(chosen)


def _pvd(entries: Sequence[tuple[int, str]]) -> str:
    lines = [
        '<?xml version="1.0"?>',
        '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
        "  <Collection>",
    ]
    for step, name in entries:
        lines.append(f'    <DataSet timestep="{step}" group="" part="0" file={quoteattr(name)}/>')
    lines += ["  </Collection>", "</VTKFile>"]
    return "\n".join(lines) + "\n"


def write_vtk(
    out_dir: str | os.PathLike[str],
    result: Result,
    *,
    particles: Particles | None = None,
    n_steps: int = 20,
) -> dict[str, Path]:
    """Write ``<out_dir>/vtk/run.pvd`` and its ``step_XXXXX.vtu`` files.

    Parameters
    ----------
    out_dir
        The run's directory; the files go into its ``vtk`` sub-directory (created).
    result
        A finished run with field snapshots.
    particles
        The full generated configuration (mm): every particle becomes a point, removed ones
        with ``active = 0``; nodes that are no generated particle (the elastic truss of a
        hybrid beam) are points after them. Default: the particles of the mechanical system
        only.
    n_steps
        Evenly spaced snapshot steps written, besides the peak and the last.

    Returns
    -------
    dict
        ``pvd`` (the collection) and ``step_XXXXX`` (each ``.vtu``) paths.
    """
    import meshio

    steps = vtk_steps(
        [s.step for s in result.history.snapshots],
        result.peak_index,
        result.history.n_steps - 1,
        n_steps,
    )
    out = Path(out_dir)
    vtk_dir = inside(out, "vtk")
    vtk_dir.mkdir(parents=True, exist_ok=True)
    net = result.problem.network
    law = result.problem.law
    parts = net.particles if particles is None else particles
    centres, radii = parts.centres, parts.radii
    if particles is None:
        node_point = np.arange(net.n_nodes, dtype=np.int64)
    else:
        node_point = np.asarray(net.node_ids, dtype=np.int64).copy()
        n_real = int(result.problem.n_particles_total)
        if parts.n_particles < n_real:
            raise ValueError(
                f"particles: expected the run's full configuration ({n_real} or more "
                f"particles), got {parts.n_particles}"
            )
        # nodes that are not generated particles (the elastic truss of a hybrid beam): extra
        # points after the configuration's
        extra = np.flatnonzero(node_point >= parts.n_particles)
        if extra.size:
            node_point[extra] = parts.n_particles + np.arange(extra.size)
            centres = np.concatenate([centres, net.particles.centres[extra]])
            radii = np.concatenate([radii, net.particles.radii[extra]])
    n_points = centres.shape[0]
    points = np.zeros((n_points, 3))
    points[:, : parts.dim] = centres
    active = np.zeros(n_points, dtype=np.int8)
    active[node_point] = 1
    cells = [("line", node_point[net.pairs])]
    snaps = {s.step: s for s in result.history.snapshots}
    paths: dict[str, Path] = {}
    entries = []
    for step in steps:
        snap = snaps[step]
        disp = np.zeros((n_points, 3))
        disp[node_point, : snap.u.shape[1]] = snap.u
        mesh = meshio.Mesh(
            points,
            cells,
            point_data={"radius": radii, "displacement": disp, "active": active},
            cell_data={
                "force": [np.asarray(snap.force, dtype=np.float64)],
                "strain": [law.matrix_strain(snap.delta, snap.kappa)],
                "state": [np.asarray(snap.state, dtype=np.int8)],
                "dissipated_energy": [law.dissipated_energy(snap.kappa)],
            },
        )
        name = f"step_{step:05d}.vtu"
        target = inside(vtk_dir, name)
        with atomic_path(target) as tmp:
            meshio.write(tmp, mesh, file_format="vtu")
        paths[Path(name).stem] = target
        entries.append((step, name))
    keep = {name for _, name in entries}
    for old in vtk_dir.glob("step_*.vtu"):
        if old.name not in keep and old.is_file():
            old.unlink()
    pvd = inside(vtk_dir, PVD_NAME)
    with atomic_path(pvd) as tmp:
        tmp.write_text(_pvd(entries), encoding="utf-8")
    paths["pvd"] = pvd
    return paths

"""history.h5 round trips and refuses foreign or newer files; the ParaView files read back
with meshio with the right arrays and sizes; output paths stay inside the run directory."""

from __future__ import annotations

import json
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import meshio
import numpy as np
import pytest

import partfrac
from partfrac.io.history_h5 import (
    SCHEMA_VERSION,
    HistoryFileError,
    read_history,
    write_history,
)
from partfrac.io.run_files import inside, write_run_data
from partfrac.io.vtk import vtk_steps, write_vtk
from partfrac.results.history import STEP_COLUMNS
from partfrac.specimens.tension import Specimen


@pytest.fixture(scope="module")
def run_1a() -> tuple[Specimen, partfrac.Result]:
    specimen = partfrac.direct_tension("1A", seed=0)
    return specimen, partfrac.run(specimen)


def test_history_round_trips(tmp_path: Path, run_1a) -> None:
    specimen, result = run_1a
    config = {"run": {"command": "tension"}, "material": {"G_f": 0.024}}
    path = write_history(
        tmp_path / "history.h5", result, particles=specimen.particles, config=config
    )
    saved = read_history(path)
    assert saved.schema_version == SCHEMA_VERSION
    assert saved.partfrac_version == partfrac.__version__
    assert saved.seed == 0
    assert saved.config == config
    assert saved.status == result.status and saved.message == result.message
    table = result.history.table()
    for col in STEP_COLUMNS:
        assert np.array_equal(saved.history.column(col), table[col]), col
    assert np.array_equal(saved.u, result.u) and saved.peak_load == result.peak_load
    assert np.array_equal(saved.history.state_changes, result.history.state_changes)
    for step in (0, result.peak_index, -1):
        assert np.array_equal(saved.history.states_at(step), result.history.states_at(step))
    assert [s.step for s in saved.history.snapshots] == [s.step for s in result.history.snapshots]
    law = result.problem.law
    for a, b in zip(saved.history.snapshots, result.history.snapshots, strict=True):
        for name in ("u", "delta", "kappa", "force", "state"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
        damage = saved.damage[a.step]
        assert np.array_equal(damage, law.dissipated_energy(b.kappa) / (law.G_f * law.A))
    assert 0.0 <= saved.damage[result.history.n_steps - 1].min()
    assert saved.damage[result.history.n_steps - 1].max() == pytest.approx(1.0, rel=1e-9)
    assert np.array_equal(saved.particles.centres, specimen.particles.centres)
    assert np.array_equal(saved.removed_ids, result.problem.removed_ids)
    net = result.problem.network
    assert np.array_equal(saved.pairs, net.pairs) and np.array_equal(saved.node_ids, net.node_ids)
    for name in ("L_i", "L_j", "L_m", "area"):
        assert np.array_equal(getattr(saved, name), getattr(net, name)), name
    summary = saved.summary()
    assert summary["peak_load"] == result.peak_load
    assert summary["n_steps"] == result.history.n_steps


def test_history_is_self_describing(tmp_path: Path, run_1a) -> None:
    specimen, result = run_1a
    path = write_history(tmp_path / "h.h5", result, particles=specimen.particles)
    with h5py.File(path, "r") as f:
        assert set(f) == {
            "particles",
            "network",
            "law",
            "problem",
            "steps",
            "state_changes",
            "final",
            "snapshots",
        }
        for key in ("schema_version", "partfrac_version", "seed", "config", "summary"):
            assert key in f.attrs, key
        assert f["steps/u"].attrs["unit"] == "mm" and f["steps/P"].attrs["unit"] == "N"
        assert f["steps/u"].maxshape == (None,)  # appendable
        snap = f[f"snapshots/step_{result.peak_index:06d}"]
        assert set(snap) == {"u", "delta", "kappa", "force", "state", "damage"}
        assert snap.attrs["step"] == result.peak_index
        assert snap.attrs["P"] == result.peak_load
        json.loads(f.attrs["summary"])


def test_history_refuses_newer_and_foreign_files(tmp_path: Path, run_1a) -> None:
    specimen, result = run_1a
    path = write_history(tmp_path / "h.h5", result)
    with h5py.File(path, "r+") as f:
        f.attrs["schema_version"] = SCHEMA_VERSION + 1
    newer = rf"schema version {SCHEMA_VERSION + 1} .*upgrade partfrac"
    with pytest.raises(HistoryFileError, match=newer):
        read_history(path)
    with h5py.File(path, "r+") as f:
        f.attrs["schema_version"] = "one"
    with pytest.raises(HistoryFileError, match="unknown schema_version"):
        read_history(path)
    with h5py.File(tmp_path / "other.h5", "w") as f:
        f["x"] = np.arange(3)
    with pytest.raises(HistoryFileError, match="not a partfrac history file"):
        read_history(tmp_path / "other.h5")
    (tmp_path / "text.h5").write_text("not hdf5")
    with pytest.raises(HistoryFileError, match="not an HDF5 file"):
        read_history(tmp_path / "text.h5")
    with pytest.raises(HistoryFileError, match="no such history file"):
        read_history(tmp_path / "none.h5")


def test_vtk_steps_selection() -> None:
    steps = list(range(0, 100, 2))
    chosen = vtk_steps(steps, peak=31 * 2, last=98, n_steps=5)
    assert chosen[0] == 0 and chosen[-1] == 98 and 62 in chosen
    assert len(chosen) == 6 and chosen == sorted(set(chosen))
    assert vtk_steps(steps, peak=10, last=98, n_steps=1000) == steps
    assert vtk_steps([], 0, 0) == []
    with pytest.raises(ValueError, match="n_steps: expected a positive integer"):
        vtk_steps(steps, 0, 98, 0)


def test_vtk_files_read_back_with_meshio(tmp_path: Path, run_1a) -> None:
    specimen, result = run_1a
    paths = write_vtk(tmp_path, result, particles=specimen.particles, n_steps=5)
    pvd = paths["pvd"]
    assert pvd == tmp_path.resolve() / "vtk" / "run.pvd"
    entries = ET.parse(pvd).getroot().findall("./Collection/DataSet")
    steps = [int(e.get("timestep")) for e in entries]
    last = result.history.n_steps - 1
    assert result.peak_index in steps and last in steps and steps == sorted(steps)
    assert len(steps) >= 5
    net, law = result.problem.network, result.problem.law
    n_points, m = specimen.particles.n_particles, net.n_struts
    snaps = {s.step: s for s in result.history.snapshots}
    for entry in entries:
        step = int(entry.get("timestep"))
        mesh = meshio.read(pvd.parent / entry.get("file"))
        assert mesh.points.shape == (n_points, 3)
        assert np.array_equal(mesh.points[:, :2], specimen.particles.centres)
        assert np.all(mesh.points[:, 2] == 0.0)
        assert len(mesh.cells) == 1 and mesh.cells[0].type == "line"
        assert np.array_equal(mesh.cells[0].data, net.node_ids[net.pairs])
        assert mesh.point_data["radius"].shape == (n_points,)
        disp = mesh.point_data["displacement"]
        assert disp.shape == (n_points, 3)
        snap = snaps[step]
        assert np.array_equal(disp[net.node_ids, :2], snap.u)
        removed = np.setdiff1d(np.arange(n_points), net.node_ids)
        assert np.all(disp[removed] == 0.0) and np.all(mesh.point_data["active"][removed] == 0)
        for name in ("force", "strain", "state", "dissipated_energy"):
            assert mesh.cell_data[name][0].shape == (m,), name
        assert np.array_equal(mesh.cell_data["force"][0], snap.force)
        assert np.array_equal(mesh.cell_data["state"][0], snap.state)
        assert np.array_equal(
            mesh.cell_data["strain"][0], law.matrix_strain(snap.delta, snap.kappa)
        )
    # a second write with fewer steps removes the files no longer listed
    write_vtk(tmp_path, result, particles=specimen.particles, n_steps=1)
    names = sorted(p.name for p in (tmp_path / "vtk").glob("step_*.vtu"))
    listed = [e.get("file") for e in ET.parse(pvd).getroot().findall("./Collection/DataSet")]
    assert names == sorted(listed)


def test_write_run_data_writes_history_and_optionally_vtk(tmp_path: Path, run_1a) -> None:
    specimen, result = run_1a
    paths = write_run_data(tmp_path / "a", result, specimen.particles, vtk=True, vtk_steps=3)
    assert paths["history"].is_file() and paths["vtk"].name == "run.pvd"
    paths = write_run_data(tmp_path / "b", result, specimen.particles, history=False)
    assert "history" not in paths and not (tmp_path / "b" / "history.h5").exists()
    assert not (tmp_path / "b" / "vtk").exists()


def test_output_names_cannot_leave_the_directory(tmp_path: Path) -> None:
    assert inside(tmp_path, "vtk") == tmp_path.resolve() / "vtk"
    for name in ("../x", "/etc/passwd", "a/../../x", ""):
        with pytest.raises(ValueError, match=re.escape("leads outside the output directory")):
            inside(tmp_path, name)

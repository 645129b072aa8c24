"""history.h5's digests are computed by the writer from the arrays it writes, not by reading
the file back, and they are the digests computed from the file as stored: for every object of
a tension run and of a hybrid beam, and for every kind of array the writer stores (flags,
int8 states, big-endian or strided arrays, compressed, resizable and empty datasets)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest

import partfrac
from partfrac.io.history_checks import (
    DIGEST_ATTR,
    object_digest,
    seal_dataset,
    seal_groups,
    walk,
)
from partfrac.io.history_h5 import read_history, write_history
from partfrac.specimens.bending import three_point_bend


def _written(path: Path, kind: str) -> Path:
    if kind == "tension1A":
        specimen = partfrac.direct_tension("1A", seed=0)
        result = partfrac.run(specimen)
    else:  # the smallest beam that is a hybrid (particles and truss nodes), to 80 % of its peak
        specimen = three_point_bend(72.0, props=1, seed=0)
        result = partfrac.run(specimen, stop_fraction=0.8)
    return write_history(path / "history.h5", result, particles=specimen.particles)


@pytest.fixture(scope="module", params=["tension1A", "beam72"])
def written(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _written(tmp_path_factory.mktemp(request.param), request.param)


def test_every_digest_written_is_the_digest_of_the_object_as_stored(written: Path) -> None:
    with h5py.File(written, "r") as f:
        objects = walk(written, f)
        assert any(isinstance(o, h5py.Dataset) and o.chunks for o in objects.values())
        for where, obj in objects.items():
            stored = obj.attrs[DIGEST_ATTR]
            assert stored == object_digest(obj), where  # recomputed from the file's bytes
    saved = read_history(written)
    assert saved.history.n_steps > 1


def test_the_writer_reads_no_dataset_back(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    specimen = partfrac.direct_tension("1A", seed=0)
    result = partfrac.run(specimen, snapshot_limit=2)

    def refuse(self: Any, *args: Any, **kw: Any) -> Any:
        raise AssertionError(f"{self.name} read back while writing")

    with monkeypatch.context() as m:
        m.setattr(h5py.Dataset, "__getitem__", refuse)
        m.setattr(h5py.Dataset, "read_direct", refuse)
        path = write_history(tmp_path / "history.h5", result, particles=specimen.particles)
    assert read_history(path).history.n_steps > 1


#: Every kind of array a history holds, and some it could be given (name, array, options).
ARRAYS: list[tuple[str, np.ndarray, dict[str, Any]]] = [
    ("flags", np.array([True, False, True]), {}),
    ("int8_states", np.array([0, 1, 2, 3, -1], dtype=np.int8), {}),
    ("big_endian", np.arange(6, dtype=">f8").reshape(3, 2) / 7.0, {}),
    ("strided", (np.arange(20, dtype=np.int64) * 3)[::3], {}),
    ("nan_payload", np.array([np.nan, -0.0, np.inf, 1e-310]), {}),
    (
        "gzip",
        np.repeat(np.arange(4, dtype=np.int8), 1000),
        {"compression": "gzip", "shuffle": True},
    ),
    (
        "resizable",
        np.arange(10, dtype=np.float64).reshape(5, 2),
        {"maxshape": (None, 2), "chunks": (5, 2)},
    ),
    ("resizable_empty", np.zeros(0, dtype=np.int64), {"maxshape": (None,), "chunks": (1,)}),
    ("scalar_rows", np.zeros((0, 3)), {}),
]


@pytest.mark.parametrize(("name", "data", "options"), ARRAYS, ids=[a[0] for a in ARRAYS])
def test_a_dataset_digest_from_its_array_is_its_digest_as_stored(
    tmp_path: Path, name: str, data: np.ndarray, options: dict[str, Any]
) -> None:
    path = tmp_path / "f.h5"
    with h5py.File(path, "w", libver=("v108", "v108")) as f:
        g = f.create_group("g")
        g.attrs["n"] = 3
        seal_dataset(g.create_dataset(name, data=data, **options), data, {"unit": "mm"})
        seal_groups(f)
    with h5py.File(path, "r") as f:
        for obj in (f, f["g"], f["g"][name]):
            assert obj.attrs[DIGEST_ATTR] == object_digest(obj), obj.name


def test_a_dataset_stored_as_another_dtype_is_not_sealed(tmp_path: Path) -> None:
    data = np.arange(3, dtype=np.float64)
    with h5py.File(tmp_path / "f.h5", "w") as f:
        ds = f.create_dataset("x", data=data, dtype=np.float32)
        with pytest.raises(ValueError, match="stored as float32"):
            seal_dataset(ds, data)
        assert DIGEST_ATTR not in ds.attrs

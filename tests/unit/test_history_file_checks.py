"""read_history takes history.h5 as untrusted input: it reads only a regular file, follows no
link and no outside storage, detects a flipped byte by the digests, checks every name, dtype,
shape and length, and fails only with HistoryFileError (one line naming the file and the
object)."""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

import partfrac
from partfrac.io.history_h5 import HistoryFileError, read_history, write_history
from partfrac.results.history import STEP_COLUMNS


@pytest.fixture(scope="module")
def saved_1a(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A history file of specimen 1A (2D), kept few snapshots (a small file)."""
    specimen = partfrac.direct_tension("1A", seed=0)
    result = partfrac.run(specimen, snapshot_limit=2)
    path = tmp_path_factory.mktemp("h") / "history.h5"
    return write_history(path, result, particles=specimen.particles)


@pytest.fixture
def copy(tmp_path: Path, saved_1a: Path) -> Path:
    """A fresh copy of the 1A history file to edit."""
    return Path(shutil.copy(saved_1a, tmp_path / "history.h5"))


def reseal(path: Path) -> None:
    """Recompute the digests after an edit, so that the check behind them is what is tested."""
    from partfrac.io.history_checks import seal

    with h5py.File(path, "r+") as f:
        seal(f)


def raw_offset(path: Path, name: str) -> int:
    """Byte offset of the first stored byte of the dataset ``name`` (contiguous or chunked)."""
    with h5py.File(path, "r") as f:
        ds = f[name]
        offset = ds.id.get_offset()
        return int(offset) if offset is not None else int(ds.id.get_chunk_info(0).byte_offset)


def flip(path: Path, offset: int) -> None:
    with open(path, "r+b") as fh:
        fh.seek(offset)
        byte = fh.read(1)
        fh.seek(offset)
        fh.write(bytes([byte[0] ^ 0x10]))


def refused(path: Path, match: str) -> str:
    """The one-line message of the HistoryFileError read_history raises on ``path``."""
    with pytest.raises(HistoryFileError, match=match) as info:
        read_history(path)
    message = str(info.value)
    assert "\n" not in message and str(path) in message
    return message


@pytest.mark.parametrize("name", ["/steps/P", "/particles/radii", "/snapshots/step_000000/u"])
def test_a_flipped_byte_in_a_dataset_is_refused(copy: Path, name: str) -> None:
    flip(copy, raw_offset(copy, name) + 3)
    refused(copy, f"{name} was altered")


def test_a_flipped_byte_in_an_attribute_is_refused(copy: Path) -> None:
    with open(copy, "rb") as fh:
        data = fh.read()
    at = data.find(b'"peak_load": ')  # inside the summary attribute of the root
    assert at > 0
    flip(copy, at + len(b'"peak_load": ') + 2)
    refused(copy, "altered|unreadable|checksum")


def test_every_flipped_byte_is_refused_or_harmless(tmp_path: Path, saved_1a: Path) -> None:
    """A byte flipped anywhere: HistoryFileError, or (a byte HDF5 does not use) the same run.
    96 positions drawn at random over the file, the first 64 bytes (superblock) always."""
    original = read_history(saved_1a)
    size = saved_1a.stat().st_size
    rng = np.random.default_rng(0)
    positions = sorted({*range(64), *rng.integers(64, size, 96).tolist()})
    n_refused = 0
    for pos in positions:
        path = Path(shutil.copy(saved_1a, tmp_path / "f.h5"))
        flip(path, pos)
        try:
            back = read_history(path)
        except HistoryFileError as exc:
            assert "\n" not in str(exc)
            n_refused += 1
            continue
        for col in STEP_COLUMNS:
            assert np.array_equal(back.history.column(col), original.history.column(col)), pos
        assert np.array_equal(back.network.particles.centres, original.network.particles.centres)
        assert back.summary() == original.summary() and back.config == original.config
    # the rest fell in bytes HDF5 leaves unused (the empty entries of B-tree nodes, free
    # space): 161 of these 224 positions are refused
    assert n_refused >= len(positions) // 2


def test_columns_of_unequal_length_are_refused(copy: Path) -> None:
    with h5py.File(copy, "r+") as f:
        f["steps/P"].resize((f["steps/P"].shape[0] - 1,))
    reseal(copy)
    refused(copy, "/steps/P: .* rows, but /steps/u has .*unequal length")


def test_state_changes_of_unequal_length_are_refused(copy: Path) -> None:
    with h5py.File(copy, "r+") as f:
        ds = f["state_changes/strut"]
        ds.resize((ds.shape[0] + 1,))
    reseal(copy)
    refused(copy, "/state_changes/strut: .*unequal length")


def test_an_external_link_is_not_followed(tmp_path: Path, copy: Path) -> None:
    other = tmp_path / "outside" / "other.h5"
    other.parent.mkdir()
    with h5py.File(copy, "r") as f:
        P = f["steps/P"][()]
    with h5py.File(other, "w") as g:
        g["P"] = P * 2.0
    with h5py.File(copy, "r+") as f:
        del f["steps/P"]
        f["steps/P"] = h5py.ExternalLink(os.fspath(other), "/P")
    refused(copy, r"/steps/P is an external link to .*other.h5:/P")


def test_a_soft_link_is_not_followed(copy: Path) -> None:
    with h5py.File(copy, "r+") as f:
        del f["steps/P"]
        f["steps/P"] = h5py.SoftLink("/steps/u")
    refused(copy, "/steps/P is a soft link to /steps/u")


def test_external_raw_storage_is_refused(tmp_path: Path, copy: Path) -> None:
    """A dataset whose bytes are those of a file outside (h5py's ``external=``)."""
    outside = tmp_path / "outside.bin"
    with h5py.File(copy, "r") as f:
        radii = f["particles/radii"][()]
    outside.write_bytes((radii * 3.0).tobytes())
    with h5py.File(copy, "r+") as f:
        del f["particles/radii"]
        f["particles"].create_dataset(
            "radii",
            shape=radii.shape,
            dtype=radii.dtype,
            external=[(os.fspath(outside), 0, radii.nbytes)],
        )
    reseal(copy)
    refused(copy, r"/particles/radii keeps its bytes in another file .*outside.bin")


def test_a_virtual_dataset_is_refused(copy: Path) -> None:
    with h5py.File(copy, "r+") as f:
        n = f["steps/u"].shape[0]
        layout = h5py.VirtualLayout(shape=(n,), dtype="f8")
        layout[:] = h5py.VirtualSource(f["steps/u"])
        del f["steps/P"]
        f["steps"].create_virtual_dataset("P", layout)
    refused(copy, "/steps/P is a virtual dataset")


def test_a_string_where_a_number_is_expected_is_refused(copy: Path) -> None:
    with h5py.File(copy, "r+") as f:
        n = f["steps/P"].shape[0]
        del f["steps/P"]
        f["steps/P"] = np.array(["1.5"] * n, dtype=h5py.string_dtype())
    refused(copy, "/steps/P holds strings or objects, expected numbers")


def test_a_string_attribute_where_a_number_is_expected_is_refused(copy: Path) -> None:
    with h5py.File(copy, "r+") as f:
        f["snapshots/step_000000"].attrs["step"] = "0"
    reseal(copy)
    refused(copy, r"/snapshots/step_000000: the attribute 'step': expected an integer, got '0'")


def test_counts_that_are_not_integers_are_refused(copy: Path) -> None:
    with h5py.File(copy, "r+") as f:
        values = f["steps/n_open"][()].astype(np.float64) + 0.5
        del f["steps/n_open"]
        f["steps/n_open"] = values
        f["steps/n_open"].attrs["unit"] = "1"
    reseal(copy)
    refused(copy, "/steps/n_open: expected 64-bit integers, got float64")


def test_an_index_out_of_range_is_refused(copy: Path) -> None:
    with h5py.File(copy, "r+") as f:
        pairs = f["network/pairs"][()]
        pairs[0, 1] = f["network/centres"].shape[0]
        f["network/pairs"][...] = pairs
    reseal(copy)
    refused(copy, r"/network/pairs: expected values in \[0, ")


def test_every_missing_dataset_is_refused(tmp_path: Path, saved_1a: Path) -> None:
    with h5py.File(saved_1a, "r") as f:
        names: list[str] = []
        f.visititems(lambda n, o: names.append("/" + n) if isinstance(o, h5py.Dataset) else None)
    # one snapshot's fields stand for all; node sets are as many as the problem has
    names = [n for n in names if not n.startswith("/snapshots/") or "/step_000000/" in n]
    names = [n for n in names if not n.startswith("/problem/node_sets/")]
    for name in names:
        path = Path(shutil.copy(saved_1a, tmp_path / "f.h5"))
        with h5py.File(path, "r+") as f:
            del f[name]
        reseal(path)
        refused(path, f"{name}: missing dataset")


def test_an_unexpected_member_is_refused(copy: Path) -> None:
    with h5py.File(copy, "r+") as f:
        f["steps/extra"] = np.zeros(3)
    reseal(copy)
    refused(copy, "/steps/extra: not part of a partfrac history")


def test_a_truncated_file_is_refused(copy: Path) -> None:
    size = copy.stat().st_size
    for keep in (size // 2, size - 1, 100, 0):
        with open(copy, "r+b") as fh:
            fh.truncate(keep)
        refused(copy, "not an HDF5 file|unreadable|altered|missing")


@pytest.mark.parametrize(
    "content", [b"", b"not hdf5\n", b"\x89PNG\r\n\x1a\n" + bytes(200), b"\x89HDF\r\n\x1a\n"]
)
def test_a_file_that_is_not_hdf5_is_refused(tmp_path: Path, content: bytes) -> None:
    path = tmp_path / "history.h5"
    path.write_bytes(content)
    refused(path, "not an HDF5 file")


def test_a_fifo_a_device_and_a_folder_are_refused_without_blocking(tmp_path: Path) -> None:
    """Each read runs in a subprocess with a time limit: a reader opening the FIFO would wait
    for a writer for ever."""
    fifo, dev, folder = tmp_path / "fifo.h5", tmp_path / "null.h5", tmp_path / "dir.h5"
    os.mkfifo(fifo)
    os.mknod(dev, stat.S_IFCHR | 0o600, os.makedev(1, 3))
    folder.mkdir()
    code = (
        "import sys\nfrom partfrac.io.history_h5 import HistoryFileError, read_history\n"
        "try:\n    read_history(sys.argv[1])\nexcept HistoryFileError as exc:\n"
        "    print(exc)\n    sys.exit(3)\n"
    )
    for path, kind in (
        (fifo, "a FIFO (named pipe)"),
        (dev, "a character device"),
        (folder, "a folder"),
    ):
        proc = subprocess.run(
            [sys.executable, "-c", code, os.fspath(path)],
            capture_output=True,
            text=True,
            timeout=60,
            env=os.environ.copy(),
        )
        assert proc.returncode == 3, proc.stderr
        assert f"{path}: the history file is {kind}, expected a regular file" in proc.stdout


def test_a_file_larger_than_the_bound_is_refused(saved_1a: Path) -> None:
    with pytest.raises(HistoryFileError, match=r"bytes, more than the 1000 accepted"):
        read_history(saved_1a, max_bytes=1000)


def test_a_file_of_schema_version_1_is_refused_with_a_reason(copy: Path) -> None:
    with h5py.File(copy, "r+") as f:
        f.attrs["schema_version"] = 1
    refused(copy, "schema version 1 .*no checksums .*run the specimen again")


def test_counts_are_integers_and_snapshots_list_in_step_order(saved_1a: Path) -> None:
    from partfrac.io.history_h5 import COUNT_COLUMNS

    with h5py.File(saved_1a, "r") as f:
        for col in COUNT_COLUMNS:
            assert f[f"steps/{col}"].dtype == np.int64, col
        for col in set(STEP_COLUMNS) - set(COUNT_COLUMNS):
            assert f[f"steps/{col}"].dtype == np.float64, col
        steps = [int(f["snapshots"][name].attrs["step"]) for name in f["snapshots"]]
    assert len(steps) >= 3 and steps == sorted(steps) and steps[-1] >= 10

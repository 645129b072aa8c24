"""Checkpoints: a state written and read back resumes to the uninterrupted result bit for bit;
files that would need unpickling, corrupt or foreign files are refused; writes are atomic."""

from __future__ import annotations

import json
import os
import pickle
from pathlib import Path

import numpy as np
import pytest

import partfrac
from partfrac.io import checkpoint as ckpt
from partfrac.io.checkpoint import (
    CheckpointError,
    CheckpointWriter,
    problem_fingerprint,
    read_checkpoint,
    write_checkpoint,
)
from partfrac.results.history import STEP_COLUMNS
from partfrac.specimens.tension import Specimen


class _Stop(Exception):
    pass


def same_result(a: partfrac.Result, b: partfrac.Result) -> None:
    ta, tb = a.history.table(), b.history.table()
    for col in STEP_COLUMNS:
        assert np.array_equal(ta[col], tb[col]), col
    assert np.array_equal(a.history.state_changes, b.history.state_changes)
    assert [s.step for s in a.history.snapshots] == [s.step for s in b.history.snapshots]
    for x, y in zip(a.history.snapshots, b.history.snapshots, strict=True):
        for name in ("u", "delta", "kappa", "force", "state"):
            assert np.array_equal(getattr(x, name), getattr(y, name)), (x.step, name)
    assert np.array_equal(a.final_u, b.final_u) and np.array_equal(a.final_kappa, b.final_kappa)
    assert a.status == b.status and a.message == b.message


@pytest.fixture(scope="module")
def spec_2a() -> Specimen:
    return partfrac.direct_tension("2A", seed=0)


@pytest.fixture(scope="module")
def ref_2a(spec_2a: Specimen) -> partfrac.Result:
    return partfrac.run(spec_2a)


def interrupted(spec: Specimen, path: Path, at_step: int, every: int = 5) -> None:
    """Run ``spec`` with checkpoints to ``path``, stopping (as by a kill) after ``at_step``."""
    writer = CheckpointWriter(path, {"fingerprint": problem_fingerprint(spec.problem)})

    def hook(state) -> None:
        writer(state)
        if state.history.n_steps - 1 >= at_step:
            raise _Stop

    with pytest.raises(_Stop):
        partfrac.run(spec, checkpoint=hook, checkpoint_every=every)


def test_resume_from_a_file_equals_the_uninterrupted_run(
    tmp_path: Path, spec_2a: Specimen, ref_2a: partfrac.Result
) -> None:
    path = tmp_path / "checkpoint.npz"
    interrupted(spec_2a, path, at_step=20)
    ck = read_checkpoint(path, spec_2a.problem)
    assert ck.step == 20 and ck.state.status == "running"
    assert ck.meta["fingerprint"] == problem_fingerprint(spec_2a.problem)
    rebuilt = partfrac.direct_tension("2A", seed=0)  # as a new process would
    same_result(partfrac.run(rebuilt, resume=ck.state), ref_2a)


def test_the_final_checkpoint_gives_the_result_directly(
    tmp_path: Path, spec_2a: Specimen, ref_2a: partfrac.Result
) -> None:
    path = tmp_path / "checkpoint.npz"
    writer = CheckpointWriter(path)
    partfrac.run(spec_2a, checkpoint=writer, checkpoint_every=10)
    assert writer.last_step == ref_2a.history.n_steps - 1
    ck = read_checkpoint(path, spec_2a.problem)
    assert ck.state.status == "completed"
    same_result(partfrac.run(spec_2a, resume=ck.state), ref_2a)


def test_checkpoint_holds_plain_arrays_only(tmp_path: Path, spec_2a: Specimen) -> None:
    path = tmp_path / "c.npz"
    interrupted(spec_2a, path, at_step=10)
    with np.load(path, allow_pickle=False) as npz:
        for key in npz.files:
            if key in ("meta", "digest"):  # the JSON description and its SHA-256
                assert npz[key].dtype.kind == "U" and npz[key].ndim == 0, key
            else:
                assert npz[key].dtype.kind in "biuf", key


class _Payload:
    """Unpickling this would create a file: the loader must never do it."""

    def __init__(self, target: Path) -> None:
        self.target = target

    def __reduce__(self):
        return (Path.touch, (self.target,))


def test_an_object_array_is_refused_and_never_unpickled(tmp_path: Path, spec_2a: Specimen) -> None:
    good = tmp_path / "good.npz"
    interrupted(spec_2a, good, at_step=10)
    with np.load(good, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    marker = tmp_path / "pwned"
    evil = np.empty(1, dtype=object)
    evil[0] = _Payload(marker)
    arrays["state.u"] = evil
    bad = tmp_path / "bad.npz"
    np.savez(bad, allow_pickle=True, **arrays)
    pickle.dumps(evil)  # the payload is a real pickle
    with pytest.raises(CheckpointError, match="refused"):
        read_checkpoint(bad, spec_2a.problem)
    assert not marker.exists()


def test_a_pickle_file_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "c.npz"
    marker = tmp_path / "pwned"
    path.write_bytes(pickle.dumps(_Payload(marker)))
    with pytest.raises(CheckpointError, match="not a readable checkpoint"):
        read_checkpoint(path)
    assert not marker.exists()


def test_foreign_corrupt_and_mismatched_files(tmp_path: Path, spec_2a: Specimen) -> None:
    with pytest.raises(CheckpointError, match="no checkpoint file"):
        read_checkpoint(tmp_path / "none.npz")
    other = tmp_path / "other.npz"
    np.savez(other, x=np.arange(3))
    with pytest.raises(CheckpointError, match="not a partfrac checkpoint"):
        read_checkpoint(other)
    good = tmp_path / "good.npz"
    interrupted(spec_2a, good, at_step=10)
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(CheckpointError, match="checkpoint"):
        read_checkpoint(truncated)
    with np.load(good, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    del arrays["state.kappa"]
    missing = tmp_path / "missing.npz"
    np.savez(missing, **arrays)
    with pytest.raises(CheckpointError, match="field 'kappa' is missing"):
        read_checkpoint(missing)
    other_spec = partfrac.direct_tension("2A", seed=1)
    with pytest.raises(CheckpointError, match="belongs to another problem"):
        read_checkpoint(good, other_spec.problem)


def test_a_failed_write_leaves_the_previous_checkpoint(
    tmp_path: Path, spec_2a: Specimen, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "checkpoint.npz"
    interrupted(spec_2a, path, at_step=10)
    before = path.read_bytes()
    state = read_checkpoint(path).state

    def half_then_die(fh, **arrays) -> None:
        fh.write(b"PK\x03\x04 half a zip file")
        raise KeyboardInterrupt  # as if killed in the middle of the write

    monkeypatch.setattr(ckpt.np, "savez", half_then_die)
    with pytest.raises(KeyboardInterrupt):
        write_checkpoint(path, state)
    assert path.read_bytes() == before
    # no temp files: the checkpoint and the writer's folder of snapshots only
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint.npz", "checkpoint.snapshots"]
    assert all(p.name.startswith("step_") for p in (tmp_path / "checkpoint.snapshots").iterdir())
    assert read_checkpoint(path).step == 10
    assert os.access(path, os.R_OK)


def test_a_checkpoint_without_a_field_is_refused_not_defaulted(
    tmp_path: Path, spec_2a: Specimen
) -> None:
    """A checkpoint lacking a state field that has a default (e.g. ``face_ap``, ``tangent_H``)
    is refused: resuming with the default would continue to a different curve."""
    good = tmp_path / "good.npz"
    interrupted(spec_2a, good, at_step=10)
    with np.load(good, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    for name in ("face_ap", "tangent_H"):
        old = tmp_path / f"without_{name}.npz"
        np.savez(old, **{k: v for k, v in arrays.items() if k != f"state.{name}"})
        with pytest.raises(CheckpointError, match=f"field '{name}' is missing"):
            read_checkpoint(old, spec_2a.problem)


def test_the_writer_writes_each_kept_snapshot_once(tmp_path: Path, spec_2a: Specimen) -> None:
    """The kept snapshots go to files of their own beside the checkpoint, each written once
    (the same inode and time while it stays kept), the checkpoint naming exactly the files
    of the snapshots kept; those dropped when the keeper doubles its stride are removed; the
    run read back from the last checkpoint equals the uninterrupted one."""
    path = tmp_path / "checkpoint.npz"
    folder = ckpt.snapshot_folder(path)
    writer = CheckpointWriter(path, {"fingerprint": problem_fingerprint(spec_2a.problem)})
    seen: dict[str, tuple[int, int]] = {}  # file → (inode, mtime) when first seen
    rewritten: list[str] = []
    named: list[list[str]] = []

    def hook(state) -> None:
        writer(state)
        with np.load(path, allow_pickle=False) as npz:
            assert not [k for k in npz.files if k.startswith("kept.")]
            files = json.loads(str(npz["meta"]))["snapshots"]["files"]
        named.append(sorted(files))
        assert sorted(p.name for p in folder.iterdir()) == sorted(files)
        assert len(files) == len(state.snapshots.kept)
        for f in files:
            st = (folder / f).stat()
            key = (st.st_ino, st.st_mtime_ns)
            if seen.setdefault(f, key) != key:
                rewritten.append(f)

    full = partfrac.run(spec_2a, checkpoint=hook, checkpoint_every=3, snapshot_limit=6)
    assert len(named) >= 10 and not rewritten
    dropped = set(named[0]) - set(named[-1])
    assert dropped and not any((folder / f).exists() for f in dropped)  # the stride doubled
    # a new writer (as after a resume) finds the files there and leaves them as they are
    before = {p.name: p.stat().st_ino for p in folder.iterdir()}
    CheckpointWriter(path)(read_checkpoint(path).state)
    assert {p.name: p.stat().st_ino for p in folder.iterdir()} == before
    resumed = partfrac.run(spec_2a, resume=read_checkpoint(path, spec_2a.problem).state)
    assert [s.step for s in resumed.history.snapshots] == [s.step for s in full.history.snapshots]
    same_result(resumed, full)


def test_a_missing_or_altered_snapshot_file_is_refused(tmp_path: Path, spec_2a: Specimen) -> None:
    path = tmp_path / "checkpoint.npz"
    interrupted(spec_2a, path, at_step=10)
    files = sorted(ckpt.snapshot_folder(path).glob("step_*.npz"))
    assert len(files) >= 2
    first, second = files[0], files[1]
    keep = first.read_bytes()
    first.write_bytes(second.read_bytes())  # another snapshot's arrays under its name
    with pytest.raises(CheckpointError, match=f"{first.name}: the snapshot file does not match"):
        read_checkpoint(path)
    first.unlink()
    with pytest.raises(CheckpointError, match=f"the snapshot file .*{first.name} is missing"):
        read_checkpoint(path)
    first.write_bytes(keep)
    assert read_checkpoint(path).step == 10
    ckpt.remove_checkpoint(path)
    assert not path.exists() and not ckpt.snapshot_folder(path).exists()

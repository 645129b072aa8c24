"""The checkpoint writer writes and deletes only inside the run's directory: a symbolic link in
place of the folder of snapshots (or of the checkpoint) is refused, before the run, and what it
points to is left exactly as it was."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

import partfrac
from partfrac.io.checkpoint import CheckpointWriter, read_checkpoint, remove_checkpoint


def tree(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` with its bytes."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


@pytest.fixture
def outside(tmp_path: Path) -> Path:
    """A folder outside the run directory holding a file that must survive."""
    v = tmp_path / "v"
    v.mkdir()
    (v / "keep.npz").write_bytes(b"not partfrac's")
    (v / "step_0_0123456789abcdef.npz").write_bytes(b"nor this")
    return v


def test_the_command_refuses_a_symlinked_snapshot_folder(tmp_path: Path, outside: Path) -> None:
    out = tmp_path / "o"
    out.mkdir()
    (out / "checkpoint.snapshots").symlink_to(outside)
    before = tree(outside)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    proc = subprocess.run(
        [sys.executable, "-m", "partfrac", "tension", "--specimen", "1A", "--out", str(out)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=env,
        timeout=300,
    )
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("partfrac: error: "), proc.stderr
    # the run directory's check of the output names or the checkpoint's own check refuses it
    assert "checkpoint.snapshots" in lines[0] and "symbolic link" in lines[0], lines[0]
    assert tree(outside) == before  # nothing deleted, nothing written there
    assert sorted(p.name for p in out.iterdir()) == ["checkpoint.snapshots"]  # no run


def test_the_command_refuses_a_symlinked_checkpoint(tmp_path: Path, outside: Path) -> None:
    out = tmp_path / "o"
    out.mkdir()
    (out / "checkpoint.npz").symlink_to(outside / "keep.npz")
    before = tree(outside)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    proc = subprocess.run(
        [sys.executable, "-m", "partfrac", "tension", "--specimen", "1A", "--out", str(out)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=env,
        timeout=300,
    )
    assert proc.returncode == 2, proc.stderr
    assert len(proc.stderr.splitlines()) == 1, proc.stderr
    assert "leads outside the output directory" in proc.stderr
    assert tree(outside) == before
    assert (out / "checkpoint.npz").is_symlink()


def test_remove_checkpoint_deletes_nothing_through_a_link(tmp_path: Path, outside: Path) -> None:
    out = tmp_path / "o"
    out.mkdir()
    (out / "checkpoint.npz").write_bytes(b"old")
    (out / "checkpoint.snapshots").symlink_to(outside)
    before = tree(outside)
    with pytest.raises(ValueError, match="is a symbolic link"):
        remove_checkpoint(out / "checkpoint.npz")
    assert tree(outside) == before
    assert (out / "checkpoint.npz").read_bytes() == b"old"  # refused as a whole


def test_the_writer_writes_nothing_through_a_link(tmp_path: Path, outside: Path) -> None:
    out = tmp_path / "o"
    out.mkdir()
    (out / "checkpoint.snapshots").symlink_to(outside)
    before = tree(outside)
    spec = partfrac.direct_tension("1A", seed=0)
    with pytest.raises(ValueError, match="is a symbolic link"):
        partfrac.run(spec, checkpoint=CheckpointWriter(out / "checkpoint.npz"), checkpoint_every=3)
    assert tree(outside) == before


def test_links_inside_the_folder_are_neither_followed_nor_deleted(
    tmp_path: Path, outside: Path
) -> None:
    """A symbolic link among the snapshot files is left in place by the pruning and by
    remove_checkpoint; a checkpoint naming a link as one of its snapshot files is refused."""
    out = tmp_path / "o"
    spec = partfrac.direct_tension("1A", seed=0)
    path = out / "checkpoint.npz"
    out.mkdir()
    writer = CheckpointWriter(path)
    partfrac.run(spec, checkpoint=writer, checkpoint_every=3)
    folder = out / "checkpoint.snapshots"
    stray = folder / "step_999_0123456789abcdef.npz"
    stray.symlink_to(outside / "step_0_0123456789abcdef.npz")
    writer(read_checkpoint(path).state)  # writes and prunes again
    assert stray.is_symlink()
    named = sorted(folder.glob("step_1_*.npz"))[0]
    named.unlink()
    named.symlink_to(outside / "keep.npz")
    with pytest.raises(ValueError, match="is not a regular file"):
        read_checkpoint(path)
    before = tree(outside)
    remove_checkpoint(path)
    assert tree(outside) == before
    assert sorted(p.name for p in folder.iterdir()) == sorted([stray.name, named.name])

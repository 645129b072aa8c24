"""A run killed with SIGKILL goes on with ``partfrac run --resume`` in a new process, and ends
exactly where the uninterrupted run ends: curve.csv, the snapshots and the summary are equal
bit for bit (wall time aside)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from partfrac.cli import main
from partfrac.io.history_h5 import read_history

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="SIGKILL")

CASE = """
[run]
command = "tension"

[specimen]
name = "3A"
seed = 0

[output]
dir = "killed"
vtk = false
checkpoint_every = 50
"""


def checkpoint_step(path: Path) -> int:
    """The step of the checkpoint at ``path`` (-1 if there is none yet)."""
    try:
        with np.load(path, allow_pickle=False) as npz:
            return int(json.loads(str(npz["meta"]))["step"])
    except (OSError, ValueError, KeyError):
        return -1


def test_killed_run_resumes_bit_for_bit(tmp_path: Path) -> None:
    case = tmp_path / "case.toml"
    case.write_text(CASE)
    killed = tmp_path / "killed"
    ck = killed / "checkpoint.npz"
    proc = subprocess.Popen(
        [sys.executable, "-m", "partfrac", "run", str(case), "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        cwd=tmp_path,
    )
    try:
        deadline = time.monotonic() + 120
        # 3A takes several hundred steps (827 with seed 0): kill it after the checkpoint of
        # step 250 or later, well before its end, when the kept snapshots have been thinned
        # (stride > 1) once
        while checkpoint_step(ck) < 250:
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "no checkpoint in time"
            time.sleep(0.005)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL
    step = checkpoint_step(ck)
    assert step >= 250
    assert not (killed / "curve.csv").exists()  # the run did not get to its end
    assert (killed / "config.toml").is_file()

    resumed = subprocess.run(
        [sys.executable, "-m", "partfrac", "run", "--resume", str(killed)],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert resumed.returncode == 0, resumed.stderr
    assert f"resumed from step {step}" in resumed.stdout
    assert "Traceback" not in resumed.stderr
    assert not ck.exists()  # removed once every file is written

    ref = tmp_path / "ref"
    assert main(["run", str(case), "--out", str(ref), "--quiet"]) == 0

    a = np.loadtxt(killed / "curve.csv", delimiter=",", skiprows=1)
    b = np.loadtxt(ref / "curve.csv", delimiter=",", skiprows=1)
    assert a.shape == b.shape and a.shape[0] > step + 100  # killed well before the end
    assert np.array_equal(a, b)
    assert (killed / "curve.csv").read_bytes() == (ref / "curve.csv").read_bytes()
    sa = json.loads((killed / "summary.json").read_text())
    sb = json.loads((ref / "summary.json").read_text())
    sa.pop("wall_time_s"), sb.pop("wall_time_s")
    assert sa == sb
    ha, hb = read_history(killed / "history.h5"), read_history(ref / "history.h5")
    assert [s.step for s in ha.history.snapshots] == [s.step for s in hb.history.snapshots]
    for x, y in zip(ha.history.snapshots, hb.history.snapshots, strict=True):
        for name in ("u", "delta", "kappa", "force", "state"):
            assert np.array_equal(getattr(x, name), getattr(y, name)), (x.step, name)
    assert np.array_equal(ha.history.state_changes, hb.history.state_changes)

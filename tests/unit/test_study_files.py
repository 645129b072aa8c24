"""The files a study reads back or rewrites in its own folder are regular files: a FIFO or a
symbolic link planted in their place is refused at once, never waited on or written through."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from partfrac.errors import InputFileError, OutputPathError
from partfrac.io.files import atomic_path
from partfrac.io.run_files import read_curve_csv


def test_read_curve_csv_reads_what_write_wrote(tmp_path: Path) -> None:
    path = tmp_path / "curve.csv"
    u = np.array([0.0, 1e-3, 2.5e-3])
    P = np.array([0.0, 12.5, 3.0])
    np.savetxt(path, np.column_stack([u, P]), fmt="%.17g", delimiter=",", header="u,P", comments="")
    columns = read_curve_csv(path)
    assert list(columns) == ["u", "P"]
    # %.17g round-trips float64 exactly: bit equality is the right tolerance
    assert np.array_equal(columns["u"], u) and np.array_equal(columns["P"], P)


def test_read_curve_csv_refuses_a_fifo_at_once(tmp_path: Path) -> None:
    path = tmp_path / "curve.csv"
    os.mkfifo(path)  # no writer: a plain open() would wait for ever
    with pytest.raises(InputFileError, match=r"curve\.csv: the curve file is a FIFO"):
        read_curve_csv(path)


def test_a_report_is_never_written_through_a_fifo_or_a_link(tmp_path: Path) -> None:
    os.mkfifo(tmp_path / "report.md")
    with pytest.raises(OutputPathError, match="FIFO"), atomic_path(tmp_path / "report.md"):
        pass
    target = tmp_path / "elsewhere.md"
    target.write_text("keep\n", encoding="utf-8")
    (tmp_path / "table2.md").symlink_to(target)
    with pytest.raises(OutputPathError, match="symbolic link"), atomic_path(tmp_path / "table2.md"):
        pass
    assert target.read_text(encoding="utf-8") == "keep\n"

"""Size tables: CSV files of measured or computed nominal strengths, ``d`` (mm) and
``sigma_N`` (MPa), as :func:`partfrac.analysis.size_effect.fit_size_effect` fits them."""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from partfrac.errors import PartfracError

FloatArray = NDArray[np.float64]

__all__ = ["TABLE_MAX_BYTES", "SizeTableError", "read_size_table"]


class SizeTableError(PartfracError, ValueError):
    """A size table (CSV of ``d``, ``sigma_N``) that cannot be read; the message names the
    file and, where it applies, the line and the column, never the file's text."""


#: Largest size table read, bytes (16 MiB): hundreds of thousands of (d, sigma_N) rows,
#: far more than any study; the bound refuses ``/dev/zero``-like or runaway inputs.
TABLE_MAX_BYTES = 16 * 1024 * 1024


def read_size_table(path: str | os.PathLike[str]) -> tuple[FloatArray, FloatArray]:
    """Read ``(d, sigma_N)`` from a CSV file with a header naming columns ``d`` and ``sigma_N``.

    Other columns are ignored; blank lines and lines starting with ``#`` are skipped.
    ``d`` in mm, ``sigma_N`` in MPa, both positive.

    Only a regular file of at most :data:`TABLE_MAX_BYTES` (16 MiB) is read
    (:func:`partfrac.io.files.read_bytes`); a UTF-8 byte order mark is skipped.

    Raises
    ------
    SizeTableError
        (a ``ValueError``) naming the file, and the column or row (1-based line number) at
        fault, never quoting its text: a missing file or one that is not a regular file or
        too large, not CSV, a missing column, a non-numeric or non-positive value, or no
        data rows.
    """
    from partfrac.errors import InputFileError
    from partfrac.io.files import read_bytes

    p = Path(path)
    try:
        text = read_bytes(p, max_bytes=TABLE_MAX_BYTES, what="size table").decode("utf-8-sig")
    except FileNotFoundError:
        raise SizeTableError(f"{p}: no such file (the size table)") from None
    except InputFileError as exc:  # not a regular file, or too large
        raise SizeTableError(str(exc)) from None
    except OSError as exc:
        raise SizeTableError(f"{p}: the size table cannot be read ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise SizeTableError(f"{p}: expected a UTF-8 text CSV file ({exc.reason})") from None
    lines = [
        (i, line)
        for i, line in enumerate(io.StringIO(text, newline=""), start=1)
        if line.strip() and not line.lstrip().startswith("#")
    ]
    try:
        return _size_rows(p, lines)
    except csv.Error as exc:  # e.g. a field over csv.field_size_limit() (131 072 characters)
        raise SizeTableError(
            f"{p}: not readable as CSV ({exc}); expected rows of numbers d,sigma_N"
        ) from None


def _size_rows(p: Path, lines: list[tuple[int, str]]) -> tuple[FloatArray, FloatArray]:
    """``(d, sigma_N)`` of the numbered non-blank lines of the size table ``p``."""
    if not lines:
        raise SizeTableError(f"{p}: empty file; expected a header with columns d,sigma_N")
    rows = list(csv.reader(line for _, line in lines))
    header = [h.strip() for h in rows[0]]
    cols = {}
    for name in ("d", "sigma_N"):
        if name not in header:
            raise SizeTableError(
                f"{p}: the header (line {lines[0][0]}) has no column {name!r}; expected d,sigma_N"
            )
        cols[name] = header.index(name)
    if len(rows) < 2:
        raise SizeTableError(f"{p}: no data rows after the header")
    out: dict[str, list[float]] = {"d": [], "sigma_N": []}
    unit = {"d": "mm", "sigma_N": "MPa"}
    for (lineno, _), row in zip(lines[1:], rows[1:], strict=True):
        for name, j in cols.items():
            if j >= len(row):
                raise SizeTableError(f"{p}: line {lineno} has no value in column {name!r}")
            text = row[j].strip()
            try:
                value = float(text)
            except ValueError:
                raise SizeTableError(
                    f"{p}: line {lineno}, column {name!r}: expected a number in {unit[name]}, "
                    f"got {len(text)} character(s) that are not one"
                ) from None
            if not (np.isfinite(value) and value > 0):
                raise SizeTableError(
                    f"{p}: line {lineno}, column {name!r}: expected a positive value in "
                    f"{unit[name]}, got {value!r}"
                )
            out[name].append(value)
    return np.asarray(out["d"]), np.asarray(out["sigma_N"])

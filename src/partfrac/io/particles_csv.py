"""Particle configurations as plain CSV files: header ``x,y,r`` (2D) or ``x,y,z,r`` (3D), mm.

The format lets configurations from other generators or from scans be used (SPEC §1).
Writing uses the shortest decimal representation that reads back to the same float
(``repr``), so a write/read round trip is bit for bit. The box is not stored: pass it to
:func:`read_particles_csv`, or let it be inferred as the bounding box of the particles.
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path
from typing import Any

import numpy as np

from partfrac.errors import InputFileError, PartfracError
from partfrac.geometry.particles import Box, Particles
from partfrac.io.files import read_bytes
from partfrac.validation import MAGNITUDE_TEXT, carried

__all__ = ["MAX_BYTES", "ParticleFileError", "read_particles_csv", "write_particles_csv"]

#: Largest particle file read, bytes (256 MiB): about 3 million rows of ``x,y,r`` at full
#: precision, far more particles than a network the solvers can handle; a bound so that
#: ``/dev/zero``-like or runaway inputs are refused instead of exhausting memory.
MAX_BYTES = 256 * 1024 * 1024


class ParticleFileError(PartfracError, ValueError):
    """A particle CSV file that cannot be used; the message names the file and, where it
    applies, the line and the column, never the file's text."""


#: Tolerance in mm for a particle touching a face of a given box.
BOX_TOLERANCE = 1e-9

_AXES = ("x", "y", "z")
_MAX_LISTED = 10


def write_particles_csv(path: str | os.PathLike[str], particles: Particles) -> None:
    """Write particles to a CSV file with header ``x,y,r`` (2D) or ``x,y,z,r`` (3D).

    Parameters
    ----------
    path
        File to write (overwritten if it exists).
    particles
        The configuration; centres and radii in mm, written at full precision so that
        :func:`read_particles_csv` returns bit-identical arrays. The box is not written.
    """
    if not isinstance(particles, Particles):
        raise TypeError(f"particles: expected partfrac.geometry.Particles, got {type(particles)!r}")
    header = [*_AXES[: particles.dim], "r"]
    table = np.column_stack([particles.centres, particles.radii]).tolist()
    lines = [",".join(header)]
    lines.extend(",".join(map(repr, row)) for row in table)
    with open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write("\n".join(lines) + "\n")


def _listed(lines: list[int]) -> str:
    """``line 3`` or ``lines [3, 8, ...]`` (at most _MAX_LISTED numbers, then the rest counted)."""
    if len(lines) == 1:
        return f"line {lines[0]}"
    shown = lines[:_MAX_LISTED]
    more = f" and {len(lines) - len(shown)} more" if len(lines) > len(shown) else ""
    return f"lines {shown}{more}"


def read_particles_csv(path: str | os.PathLike[str], box: Box | None = None) -> Particles:
    """Read particles from a CSV file written by :func:`write_particles_csv` or by hand.

    The first line is a header. Columns ``x, y, r`` (2D) or ``x, y, z, r`` (3D) are
    required, in any order (names are case-insensitive, surrounding spaces ignored); any
    other column is ignored. A file with a ``z`` column is 3D. Blank lines are skipped.
    Error messages give the file's own line numbers, counting from 1 (the header is
    line 1 unless blank lines precede it).

    Parameters
    ----------
    path
        CSV file; coordinates and radii in mm.
    box
        The specimen. If given, its dimension must match the file and every particle must
        lie inside it: each centre at least r from every face, up to ``BOX_TOLERANCE``
        (1e-9 mm). If None, the box is inferred as the bounding box ``[0, max(x + r)] ×
        [0, max(y + r)]`` (× ``[0, max(z + r)]``): the origin is kept at 0, so every particle
        must then satisfy ``x - r >= 0`` (and so on) up to the same tolerance.

    Returns
    -------
    Particles
        In the order of the file's rows.

    Only a regular file of at most :data:`MAX_BYTES` (256 MiB) is read
    (:func:`partfrac.io.files.read_bytes`): a FIFO, a device or a larger file is refused at
    once. A UTF-8 byte order mark is skipped.

    Raises
    ------
    ParticleFileError
        (a ``ValueError``) naming the file and what is wrong, never quoting its text:
        missing, not a regular file, too large, not UTF-8, not readable as CSV (e.g. a field
        longer than 131 072 characters), empty, no data rows, missing or duplicate columns,
        a short row, a non-numeric or non-finite cell (with its line), a non-positive
        radius, a number beyond the magnitudes partfrac carries, a particle outside the box
        (with the lines), or a file whose dimension does not match ``box``.
    """
    if box is not None and not isinstance(box, Box):
        raise TypeError(f"box: expected a partfrac.geometry.Box or None, got {type(box)!r}")
    p = Path(path)
    try:
        text = read_bytes(p, max_bytes=MAX_BYTES, what="particle file").decode("utf-8-sig")
    except FileNotFoundError:
        raise ParticleFileError(f"{p}: particle file not found") from None
    except IsADirectoryError:
        raise ParticleFileError(f"{p}: expected a particle CSV file, got a directory") from None
    except PermissionError:
        raise ParticleFileError(
            f"{p}: the particle file cannot be read (permission denied)"
        ) from None
    except InputFileError as exc:
        raise ParticleFileError(str(exc)) from None
    except UnicodeDecodeError as exc:
        raise ParticleFileError(f"{p}: expected a UTF-8 text CSV file ({exc.reason})") from None
    reader = csv.reader(io.StringIO(text, newline=""))
    try:
        return _parse(p, reader, box)
    except csv.Error as exc:  # e.g. a field over csv.field_size_limit() (131 072 characters)
        raise ParticleFileError(
            f"{p}: line {reader.line_num}: not readable as CSV ({exc}); expected rows of "
            "numbers such as x,y,r"
        ) from None


def _parse(p: Path, reader: Any, box: Box | None) -> Particles:
    """The particles of the CSV rows ``reader`` of file ``p`` (see :func:`read_particles_csv`)."""
    header: list[str] | None = None
    header_line = 0
    for row in reader:
        if any(cell.strip() for cell in row):
            header = [cell.strip().lower() for cell in row]
            header_line = reader.line_num
            break
    if header is None:
        raise ParticleFileError(f"{p}: empty file; expected a header x,y,r (2D) or x,y,z,r (3D)")

    dim = 3 if "z" in header else 2
    required = [*_AXES[:dim], "r"]
    if box is not None and box.dim != dim:
        raise ParticleFileError(
            f"{p}: expected a {box.dim}D file for the {box.dim}D box (columns "
            f"{','.join([*_AXES[: box.dim], 'r'])}), got a {dim}D header (line {header_line})"
        )
    missing = [c for c in required if c not in header]
    if missing:
        raise ParticleFileError(
            f"{p}: the header (line {header_line}) has no column(s) {missing}; required x,y,r "
            "(2D) or x,y,z,r (3D)"
        )
    bad_dup = [c for c in required if header.count(c) > 1]
    if bad_dup:
        raise ParticleFileError(
            f"{p}: column(s) {bad_dup} appear more than once in the header (line {header_line})"
        )
    cols = [header.index(c) for c in required]
    width = max(cols) + 1

    values: list[list[float]] = []
    lines: list[int] = []
    for row in reader:
        if not any(cell.strip() for cell in row):
            continue
        line = reader.line_num
        if len(row) < width:
            raise ParticleFileError(
                f"{p}: line {line} has {len(row)} field(s), expected at least {width} "
                f"for the columns {required}"
            )
        numbers: list[float] = []
        for name, col in zip(required, cols, strict=True):
            cell = row[col].strip()
            try:
                v = float(cell)
            except ValueError:
                raise ParticleFileError(
                    f"{p}: line {line}, column {name}: expected a number in mm, got "
                    f"{len(cell)} character(s) that are not one"
                ) from None
            if not carried(v):
                raise ParticleFileError(
                    f"{p}: line {line}, column {name}: expected a finite number in mm of "
                    f"{MAGNITUDE_TEXT} (or 0), got {v!r}"
                )
            numbers.append(v)
        values.append(numbers)
        lines.append(line)
    if not values:
        raise ParticleFileError(
            f"{p}: the header (line {header_line}) is followed by no particle rows"
        )

    table = np.array(values, dtype=np.float64)
    centres, radii = table[:, :dim], table[:, dim]
    line_of = np.array(lines)
    bad = np.flatnonzero(radii <= 0)
    if bad.size:
        raise ParticleFileError(
            f"{p}: column r: expected positive radii in mm, got {radii[bad[:_MAX_LISTED]].tolist()}"
            f" at {_listed(line_of[bad].tolist())}"
        )
    low = centres - radii[:, None]
    if box is None:
        lengths = (centres + radii[:, None]).max(axis=0)
        bad = np.flatnonzero((low < -BOX_TOLERANCE).any(axis=1))
        if bad.size:
            raise ParticleFileError(
                f"{p}: particles at {_listed(line_of[bad].tolist())} reach below 0 "
                f"(centre - r < 0); the inferred box is [0, max(centre + r)] along each axis. "
                "Shift the coordinates or pass box"
            )
        box = Box(lengths)
    else:
        high = centres + radii[:, None] - box.lengths
        bad = np.flatnonzero(((low < -BOX_TOLERANCE) | (high > BOX_TOLERANCE)).any(axis=1))
        if bad.size:
            raise ParticleFileError(
                f"{p}: particles at {_listed(line_of[bad].tolist())} are not inside the box "
                f"{box.lengths.tolist()} mm (centre closer than r to a face, tolerance "
                f"{BOX_TOLERANCE:g} mm)"
            )
    return Particles(np.ascontiguousarray(centres), np.ascontiguousarray(radii), box)

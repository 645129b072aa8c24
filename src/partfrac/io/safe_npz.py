"""Reading ``.npz`` files that partfrac wrote, without trusting them.

:func:`load_npz` reads every entry of an ``.npz`` archive as :func:`numpy.load` would, but

- only from a regular file (a FIFO or a device is refused at once, never waited on);
- never unpickling: an entry of object dtype is refused before its data is touched;
- only plain numeric entries (bool, integers, floats), or 0-d text entries named by the
  caller; structured, complex, date and text arrays are refused;
- with bounded sizes: the size an entry's header declares must be the size of the data the
  archive holds for it (stored, not compressed), and the entries together no larger than the
  file, checked before anything is allocated, so a header declaring an absurd shape (or an
  archive listing the same bytes many times) is refused instead of exhausting memory;
- with each entry's CRC-32 checked, and every failure raised as one :class:`NpzError`.

:func:`array_digest` is the SHA-256 of an array's bytes (C order), as the writers record it.

This module imports nothing of partfrac above :mod:`partfrac.io.files`.
"""

from __future__ import annotations

import hashlib
import math
import os
import stat
import zipfile
import zlib
from collections.abc import Collection
from pathlib import Path

import numpy as np

from partfrac.errors import PartfracError
from partfrac.io.files import describe_mode

__all__ = ["NUMERIC_KINDS", "NpzError", "array_digest", "load_npz"]

#: Array dtype kinds accepted: bool, signed and unsigned integers, floats.
NUMERIC_KINDS = frozenset("biuf")
#: More entries than this in one archive are refused (a checkpoint holds about a hundred).
MAX_ENTRIES = 100_000


class NpzError(PartfracError, ValueError):
    """An ``.npz`` file refused: missing, not a regular file, corrupt, or holding an entry
    that is not a plain numeric array of the size it declares. The message starts with the
    file's name."""


def array_digest(a: np.ndarray) -> str:
    """SHA-256 (hex) of the bytes of ``a`` in C order (its dtype and shape not included)."""
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()


def load_npz(path: str | os.PathLike[str], *, text: Collection[str] = ()) -> dict[str, np.ndarray]:
    """Every entry of the ``.npz`` file ``path``, checked as the module describes.

    Parameters
    ----------
    path
        The file (a symbolic link to a regular file is followed).
    text
        Names of the entries that may be 0-d text (e.g. a JSON description).

    Raises
    ------
    NpzError
        If the file is missing, not a regular file, not a zip archive, or an entry is
        compressed, corrupt, of a refused dtype, or declares another size than it holds.
    """
    p = Path(path)
    try:
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK)
    except FileNotFoundError:
        raise NpzError(f"{p}: no such file") from None
    except OSError as exc:
        raise NpzError(f"{p}: cannot be opened ({exc.strerror})") from None
    with os.fdopen(fd, "rb") as fh:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise NpzError(f"{p}: is {describe_mode(mode)}, expected a regular file")
        os.set_blocking(fd, True)
        size = os.fstat(fd).st_size
        try:
            with zipfile.ZipFile(fh) as zf:
                infos = zf.infolist()
                if len(infos) > MAX_ENTRIES:
                    raise NpzError(f"{p}: {len(infos)} entries, more than {MAX_ENTRIES}")
                for info in infos:
                    if info.compress_type != zipfile.ZIP_STORED:
                        raise NpzError(
                            f"{p}: entry {info.filename!r} is compressed; refused: partfrac "
                            "writes them stored"
                        )
                total = sum(info.file_size for info in infos)
                if total > size:  # stored entries cannot overlap: they fit in the file
                    raise NpzError(
                        f"{p}: its entries declare {total} bytes, more than the file's {size}"
                    )
                out: dict[str, np.ndarray] = {}
                for info in infos:
                    key = info.filename.removesuffix(".npy")
                    if key == info.filename or key in out:
                        raise NpzError(f"{p}: entry {info.filename!r} is not one .npy array")
                    out[key] = _read_entry(p, zf, info, size, key in text)
                return out
        except NpzError:
            raise
        except (zipfile.BadZipFile, zlib.error, OSError, EOFError, ValueError) as exc:
            text_ = " ".join(str(exc).split()) or type(exc).__name__
            raise NpzError(f"{p}: not a readable .npz file ({text_})") from None


def _read_entry(
    p: Path, zf: zipfile.ZipFile, info: zipfile.ZipInfo, size: int, may_be_text: bool
) -> np.ndarray:
    key = info.filename.removesuffix(".npy")
    if info.compress_type != zipfile.ZIP_STORED or info.compress_size != info.file_size:
        raise NpzError(f"{p}: entry {key!r} is compressed; refused: partfrac writes them stored")
    if info.file_size > size:
        raise NpzError(
            f"{p}: entry {key!r} declares {info.file_size} bytes, more than the file's {size}"
        )
    with zf.open(info) as member:
        version = np.lib.format.read_magic(member)  # type: ignore[no-untyped-call]
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(member)  # type: ignore[no-untyped-call]
        elif version == (2, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(member)  # type: ignore[no-untyped-call]
        else:
            raise NpzError(f"{p}: entry {key!r} has .npy format version {version}")
        if dtype.hasobject:
            raise NpzError(
                f"{p}: entry {key!r} has dtype {dtype}: it cannot be read without unpickling; "
                "refused: partfrac files hold plain numeric arrays only"
            )
        text_ok = may_be_text and dtype.kind == "U" and shape == ()
        if dtype.kind not in NUMERIC_KINDS and not text_ok:
            raise NpzError(
                f"{p}: entry {key!r} has dtype {dtype} and shape {shape}; refused: partfrac "
                "files hold plain numeric arrays only"
            )
        if dtype.fields is not None or dtype.subdtype is not None:
            raise NpzError(f"{p}: entry {key!r} has the structured dtype {dtype}; refused")
        if any(n < 0 for n in shape):
            raise NpzError(f"{p}: entry {key!r} declares the shape {shape}")
        nbytes = math.prod(shape) * dtype.itemsize
        held = info.file_size - member.tell()
        if nbytes != held:
            raise NpzError(
                f"{p}: entry {key!r} declares {nbytes} bytes (shape {shape}, dtype {dtype}) "
                f"but holds {held}: damaged or altered"
            )
        buf = bytearray(nbytes)
        got = member.readinto(buf)  # type: ignore[attr-defined]
        if got != nbytes or member.read(1):  # reading to the end checks the CRC-32
            raise NpzError(f"{p}: entry {key!r} is truncated")
    arr = np.frombuffer(buf, dtype=dtype)
    return arr.reshape(shape, order="F" if fortran else "C")

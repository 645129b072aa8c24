"""Safe file primitives shared by every writer and reader of :mod:`partfrac.io`.

partfrac writes only inside a run's output directory and replaces only regular files:

- :func:`inside` resolves a name against its base directory (links included) and refuses
  one that leads outside it;
- :func:`check_replaceable` refuses an existing entry that is not a regular file (a device
  node, a FIFO, a socket, a symbolic link, a folder), so a write never goes over
  ``/dev/null`` or a named pipe;
- :func:`atomic_path` writes to a fresh temporary file beside the target and renames it over
  the target only if the target may be replaced;
- :func:`write_error` turns an operating system's error met while writing into an
  :class:`~partfrac.errors.OutputWriteError` naming the file (e.g. ``could not write
  runs/1A/history.h5: No space left on device``); :func:`atomic_path` raises it;
- :func:`remove_file` deletes a regular file only, and only inside its base;
- :func:`read_bytes` reads an input only if it is a regular file no larger than a bound, so a
  FIFO or ``/dev/zero`` given as input is refused at once instead of hanging or exhausting
  memory.

This module imports nothing of partfrac above :mod:`partfrac.errors`.
"""

from __future__ import annotations

import contextlib
import math
import os
import secrets
import stat
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from partfrac.errors import InputFileError, OutputPathError, OutputWriteError

__all__ = [
    "TEMP_MARK",
    "atomic_path",
    "write_error",
    "check_replaceable",
    "describe_mode",
    "inside",
    "jsonable",
    "read_bytes",
    "remove_file",
]

#: Every temporary file partfrac writes has this mark in its name (``.<stem>.<hex>.tmp<ext>``),
#: so that the leftovers of a killed write can be recognised and removed.
TEMP_MARK = ".tmp"


def describe_mode(mode: int) -> str:
    """A few words naming the kind of a file system entry from its ``st_mode``."""
    kinds = [
        (stat.S_ISREG, "a regular file"),
        (stat.S_ISDIR, "a folder"),
        (stat.S_ISLNK, "a symbolic link"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISFIFO, "a FIFO (named pipe)"),
        (stat.S_ISSOCK, "a socket"),
    ]
    for test, name in kinds:
        if test(mode):
            return name
    return "a special file"  # pragma: no cover - every POSIX kind is listed above


def inside(base: str | os.PathLike[str], name: str | os.PathLike[str]) -> Path:
    """``base / name``, checked to stay inside ``base`` once both are resolved.

    Raises
    ------
    OutputPathError
        If ``name`` leads out of ``base`` (``..``, an absolute path, a symbolic link leading
        out, the base itself).
    """
    root = Path(base).resolve()
    target = (root / name).resolve()
    if not target.is_relative_to(root) or target == root:
        raise OutputPathError(
            f"out: the file name {os.fspath(name)!r} leads outside the output directory {root}"
        )
    return root / name


def check_replaceable(path: str | os.PathLike[str], *, folder: bool = False) -> None:
    """Refuse ``path`` if something other than a regular file (or, with ``folder``, a
    folder) is there. A missing entry passes. Symbolic links are not followed: a link is
    refused whatever it points to, since replacing it would write where it points or drop a
    name the user made.

    Raises
    ------
    OutputPathError
        Naming the path and the kind of entry found.
    """
    p = Path(path)
    try:
        mode = os.lstat(p).st_mode
    except FileNotFoundError:
        return
    if stat.S_ISREG(mode) or (folder and stat.S_ISDIR(mode)):
        return
    expected = "a regular file or a folder" if folder else "a regular file"
    raise OutputPathError(
        f"out: {p} is {describe_mode(mode)}; partfrac replaces only {expected}: "
        "remove it or choose another output"
    )


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A fresh temporary path next to ``path``, moved over ``path`` if the block succeeds.

    ``path`` must be absent or a regular file (:func:`check_replaceable`), checked before
    the block and again just before the rename. The temporary file is created with mode
    0o666 less the umask (like an ordinary file), and removed if the block fails.
    """
    path = Path(path)
    check_replaceable(path)
    for _ in range(100):
        tmp = path.with_name(f".{path.stem}.{secrets.token_hex(6)}{TEMP_MARK}{path.suffix}")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
        except OSError as exc:
            raise write_error(path, exc) from exc
        os.close(fd)
        break
    else:  # pragma: no cover - 100 collisions of 48 random bits
        raise FileExistsError(f"{path}: could not create a temporary file next to it")
    try:
        yield tmp
        check_replaceable(path)
        os.replace(tmp, path)
    except OSError as exc:
        raise write_error(path, exc) from exc
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def write_error(path: str | os.PathLike[str], exc: OSError) -> OutputWriteError:
    """``exc``, met while writing ``path``, as an :class:`~partfrac.errors.OutputWriteError`
    naming ``path`` (an error that already is one is returned as it is). The message is the
    operating system's (``strerror``), or the library's text on one line where it gave no
    ``strerror`` (h5py)."""
    if isinstance(exc, OutputWriteError):
        return exc
    text = exc.strerror or " ".join(str(exc).split()) or type(exc).__name__
    return OutputWriteError(exc.errno, text, os.fspath(path))


def remove_file(base: str | os.PathLike[str], name: str | os.PathLike[str]) -> bool:
    """Delete ``base / name`` if it is a regular file inside ``base``; return whether a file
    was removed. A missing file is not an error.

    Raises
    ------
    OutputPathError
        If the name leads outside ``base`` or names something other than a regular file.
    """
    path = inside(base, name)
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return False
    if not stat.S_ISREG(mode):
        raise OutputPathError(
            f"out: {path} is {describe_mode(mode)}; partfrac deletes only regular files"
        )
    with contextlib.suppress(FileNotFoundError):
        path.unlink()
        return True
    return False


def read_bytes(path: str | os.PathLike[str], *, max_bytes: int, what: str) -> bytes:
    """The bytes of the input file ``path``, read only if it is a regular file of at most
    ``max_bytes`` bytes.

    The file is opened without blocking (a FIFO would otherwise wait for a writer for ever)
    and checked on its open descriptor, so a name swapped between check and read is caught.

    Parameters
    ----------
    path
        The input file (a symbolic link to a regular file is followed).
    max_bytes
        Largest size accepted, bytes.
    what
        What the file is, for the message (e.g. ``"particle file"``).

    Raises
    ------
    InputFileError
        If the file is not a regular file or is larger than ``max_bytes``.
    FileNotFoundError, PermissionError
        As :func:`open` raises them.
    """
    p = Path(path)
    fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK)
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise InputFileError(
                f"{p}: the {what} is {describe_mode(st.st_mode)}, expected a regular file"
            )
        if st.st_size > max_bytes:
            raise InputFileError(
                f"{p}: the {what} is {st.st_size} bytes, more than the {max_bytes} accepted"
            )
        os.set_blocking(fd, True)
        with os.fdopen(fd, "rb", closefd=False) as f:
            data = f.read(max_bytes + 1)
    finally:
        os.close(fd)
    if len(data) > max_bytes:  # grew between the check and the read
        raise InputFileError(f"{p}: the {what} is more than the {max_bytes} bytes accepted")
    return data


def jsonable(value: Any) -> Any:
    """``value`` with numpy scalars and arrays as Python numbers and lists, NaN/inf as None."""
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.generic):
        return jsonable(value.item())
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if value is None or isinstance(value, bool | int | float | str):
        return value
    return str(value)

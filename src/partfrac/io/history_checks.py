"""Integrity of an HDF5 history file: opening only a regular file, refusing links and storage
that lead outside it, and the SHA-256 digests that detect an altered byte.

A history file is read as untrusted input. Before any value is used:

- the path must name a regular file no larger than a bound (:func:`open_regular`): a FIFO, a
  device or a folder is refused from its ``os.stat`` without being opened, and the file is
  then opened without blocking and checked again on its descriptor, so that a name swapped
  in between is caught; HDF5 reads that descriptor (h5py's file-object driver), not the
  name;
- every member of every group must be a hard link (:func:`walk`): an external link (to an
  object of another file), a soft link (a path name, which may lead anywhere) or a
  user-defined link is refused, not followed; nesting deeper than a history's is refused;
- every dataset must keep its bytes in the file: external raw storage
  (``dataset.external``, bytes of another file) and virtual datasets (views of other
  datasets or files) are refused, and so are filters other than deflate (gzip), shuffle and
  fletcher32 (an unknown filter would load a plugin);
- every dataset must hold numbers (no strings, references, compound or variable-length
  types);
- every object (the root, each group, each dataset) carries the attribute
  :data:`DIGEST_ATTR`, the SHA-256 of its content (:func:`object_digest`): for a dataset its
  dtype, shape and bytes, and for both groups and datasets the names and values of their
  other attributes and, for a group, the names of its members. A flipped byte anywhere in
  a dataset's data or an attribute, a dataset or member added, removed or renamed, changes
  a digest and the file is refused.

Why digests and not (only) HDF5's fletcher32 filter: fletcher32 needs chunked storage, so it
would not cover contiguous or compact datasets (the small ones), nor any attribute (the run's
configuration, summary and parameters are attributes), nor the list of members. The digests
cover all of it, whatever the storage layout; they detect corruption, not a deliberate forgery
(anyone able to write the file can recompute them). The file is also written in the HDF5 1.8
format (superblock 2, object headers 2), whose metadata carries HDF5's own checksums, so a
flipped byte in the file's structure is also refused by HDF5 itself as soon as it is read.
"""

from __future__ import annotations

import hashlib
import os
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

import numpy as np

from partfrac.errors import PartfracError
from partfrac.io.files import describe_mode

__all__ = [
    "DIGEST_ATTR",
    "MAX_HISTORY_BYTES",
    "HistoryFileError",
    "object_digest",
    "one_line",
    "open_regular",
    "seal",
    "seal_dataset",
    "seal_groups",
    "verify",
    "walk",
]

#: Name of the attribute holding the SHA-256 (hex) of each object's content.
DIGEST_ATTR = "sha256"
#: Default bound on the size of a history file read, bytes (64 GiB).
MAX_HISTORY_BYTES = 64 * 2**30
#: Deepest group nesting of a history file (``/snapshots/step_.../u`` is at depth 3).
MAX_DEPTH = 3
#: HDF5 filters a history file may use: deflate (gzip), shuffle, fletcher32.
ALLOWED_FILTERS = {1: "deflate", 2: "shuffle", 3: "fletcher32"}


class HistoryFileError(PartfracError, ValueError):
    """A file that is not a readable partfrac history: missing, not a regular file, not HDF5,
    of a newer or unknown schema, incomplete, inconsistent or altered. The message is one
    line (line breaks in what it quotes are replaced by spaces)."""

    def __init__(self, message: str) -> None:
        super().__init__(" ".join(str(message).splitlines()))


def one_line(exc: BaseException) -> str:
    """``exc`` as one line: its type and message, newlines replaced."""
    return " ".join(f"{type(exc).__name__}: {exc}".split())


def open_regular(path: Path, max_bytes: int) -> IO[bytes]:
    """``path`` opened for reading, if it is a regular file of at most ``max_bytes`` bytes.

    Raises
    ------
    HistoryFileError
        If it does not exist, cannot be opened, is not a regular file (checked before it is
        opened, so a FIFO is never waited on) or is too large.
    """

    def check(st: os.stat_result) -> None:
        if not stat.S_ISREG(st.st_mode):
            raise HistoryFileError(
                f"{path}: the history file is {describe_mode(st.st_mode)}, expected a regular file"
            )
        if st.st_size > max_bytes:
            raise HistoryFileError(
                f"{path}: the history file is {st.st_size} bytes, more than the {max_bytes} "
                "accepted"
            )

    try:
        check(os.stat(path))
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except FileNotFoundError:
        raise HistoryFileError(f"{path}: no such history file") from None
    except OSError as exc:
        raise HistoryFileError(f"{path}: cannot open the history file ({exc.strerror})") from None
    try:
        check(os.fstat(fd))
        os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def walk(path: Path, root: Any) -> dict[str, Any]:
    """Every object of the open file ``root`` by its path (``/``, ``/steps``, ``/steps/u``, ...),
    reached through hard links only; nothing is followed before it is checked.

    Raises
    ------
    HistoryFileError
        At the first link that is not a hard link, object that is neither a group nor a
        dataset, group nested deeper than :data:`MAX_DEPTH`, dataset stored outside the file
        (external raw storage, virtual) or with a filter outside :data:`ALLOWED_FILTERS`, or
        dataset that does not hold numbers.
    """
    import h5py

    objects: dict[str, Any] = {"/": root}
    stack: list[tuple[str, Any, int]] = [("", root, 0)]
    while stack:
        prefix, group, depth = stack.pop()
        try:
            names = list(group)
        except Exception as exc:  # a damaged link table
            raise HistoryFileError(
                f"{path}: {prefix or '/'}: unreadable ({one_line(exc)})"
            ) from None
        for name in names:
            where = f"{prefix}/{name}"
            try:
                obj = _member(path, group, name, where)
            except HistoryFileError:
                raise
            except Exception as exc:  # a damaged object header
                raise HistoryFileError(f"{path}: {where}: unreadable ({one_line(exc)})") from None
            if isinstance(obj, h5py.Group):
                if depth + 1 >= MAX_DEPTH:
                    raise HistoryFileError(f"{path}: {where}: a group nested too deep")
                stack.append((where, obj, depth + 1))
            objects[where] = obj
    return objects


def _member(path: Path, group: Any, name: str, where: str) -> Any:
    """The member ``name`` of ``group`` if it is a hard link to a group or a checked dataset."""
    import h5py

    link = group.get(name, getlink=True)
    if isinstance(link, h5py.ExternalLink):
        raise HistoryFileError(
            f"{path}: {where} is an external link to {link.filename}:{link.path}; a "
            "history file holds its data itself and links are not followed"
        )
    if isinstance(link, h5py.SoftLink):
        raise HistoryFileError(
            f"{path}: {where} is a soft link to {link.path}; a history file holds no "
            "links and links are not followed"
        )
    if not isinstance(link, h5py.HardLink):
        raise HistoryFileError(f"{path}: {where} is a user-defined link; refused")
    obj = group[name]
    if isinstance(obj, h5py.Dataset):
        _check_dataset(path, where, obj)
    elif not isinstance(obj, h5py.Group):
        raise HistoryFileError(f"{path}: {where} is neither a group nor a dataset")
    return obj


def _check_dataset(path: Path, where: str, ds: Any) -> None:
    if ds.is_virtual:
        raise HistoryFileError(
            f"{path}: {where} is a virtual dataset (a view of other data); refused"
        )
    external = ds.external
    if external:
        names = ", ".join(os.fsdecode(e[0]) for e in external)
        raise HistoryFileError(
            f"{path}: {where} keeps its bytes in another file ({names}: external raw "
            "storage); a history file holds its data itself"
        )
    plist = ds.id.get_create_plist()
    for k in range(plist.get_nfilters()):
        code = int(plist.get_filter(k)[0])
        if code not in ALLOWED_FILTERS:
            raise HistoryFileError(
                f"{path}: {where} uses the HDF5 filter {code}; a history file uses only "
                f"{', '.join(ALLOWED_FILTERS.values())}"
            )
    dt = ds.dtype
    if dt.kind not in "biuf" or dt.fields is not None or dt.subdtype is not None:
        raise HistoryFileError(f"{path}: {where} holds {_kind(dt)}, expected numbers")


def _kind(dt: np.dtype[Any]) -> str:
    if dt.kind in "SUO":
        return "strings or objects"
    if dt.fields is not None:
        return "records (a compound type)"
    return f"values of type {dt}"


def _frame(data: bytes) -> bytes:
    return len(data).to_bytes(8, "little") + data


def _canonical(value: Any) -> bytes:
    """An attribute value as bytes: tagged, so that a string never equals a number."""
    if isinstance(value, str):
        return b"s" + value.encode("utf-8", "surrogatepass")
    if isinstance(value, bytes):
        return b"b" + value
    arr = np.asarray(value)
    if arr.dtype.kind not in "biuf" or arr.dtype.fields is not None:
        raise TypeError(f"an attribute of type {arr.dtype} (expected a string or numbers)")
    arr = np.ascontiguousarray(arr, dtype=arr.dtype.newbyteorder("<"))
    return b"a" + _frame(arr.dtype.str.encode()) + _frame(repr(arr.shape).encode()) + arr.tobytes()


def object_digest(
    obj: Any, data: np.ndarray | None = None, attrs: dict[str, Any] | None = None
) -> str:
    """SHA-256 (hex) of an object's content: its kind, the names and values of its attributes
    other than :data:`DIGEST_ATTR`, a group's member names, a dataset's dtype, shape and
    bytes (little-endian, C order). ``data``, ``attrs``: the dataset's content and the
    object's attributes if already read."""
    import h5py

    h = hashlib.sha256()
    is_group = isinstance(obj, h5py.Group)
    h.update(b"group" if is_group else b"dataset")
    if attrs is None:
        attrs = {name: obj.attrs[name] for name in obj.attrs}
    for name in sorted(attrs):
        if name != DIGEST_ATTR:
            h.update(_frame(name.encode("utf-8", "surrogatepass")))
            h.update(_frame(_canonical(attrs[name])))
    if is_group:
        for name in sorted(obj):
            h.update(_frame(name.encode("utf-8", "surrogatepass")))
    else:
        arr = np.asarray(obj[()]) if data is None else data
        arr = np.ascontiguousarray(arr, dtype=arr.dtype.newbyteorder("<"))
        h.update(_frame(arr.dtype.str.encode()) + _frame(repr(arr.shape).encode()))
        h.update(arr.reshape(-1).data)
    return h.hexdigest()


def _objects(root: Any) -> Iterator[Any]:
    """Every group and dataset of ``root``, opened one at a time (a dataset kept open keeps
    its chunk cache: holding all of them at once took 80 MB on a 2D 3A run's 31 MB file)."""
    import h5py

    yield root
    names: list[str] = []
    root.visit(names.append)
    for name in names:
        obj = root[name]
        if isinstance(obj, h5py.Group | h5py.Dataset):
            yield obj
        del obj


def seal(root: Any) -> None:
    """Set :data:`DIGEST_ATTR` on every object of the file ``root`` (open for writing), from
    its content as stored. Call it once the file is complete."""
    for obj in _objects(root):
        obj.attrs[DIGEST_ATTR] = object_digest(obj)


def seal_dataset(ds: Any, data: np.ndarray, attrs: dict[str, str] | None = None) -> None:
    """Set the attributes ``attrs`` (strings), then :data:`DIGEST_ATTR`, on the dataset ``ds``
    just created from the array ``data`` and without attributes; the digest is computed from
    ``data`` and ``attrs`` themselves: nothing is read back from the file. It is the one
    :func:`object_digest` computes from the stored dataset, since h5py stores ``data``
    unconverted when its dtype and shape are kept, and a string attribute reads back as the
    same string.

    Raises
    ------
    ValueError
        If the dataset's dtype or shape is not ``data``'s (h5py converted it).
    """
    if ds.dtype != data.dtype or ds.shape != data.shape:
        raise ValueError(
            f"{ds.name}: stored as {ds.dtype} {ds.shape}, not as the array written "
            f"({data.dtype} {data.shape})"
        )
    attrs = {} if attrs is None else attrs
    for name, value in attrs.items():
        ds.attrs[name] = value
    ds.attrs[DIGEST_ATTR] = object_digest(ds, data, attrs)


def seal_groups(root: Any) -> None:
    """Set :data:`DIGEST_ATTR` on the file ``root`` (open for writing) and on every group in
    it, from their attributes and member names (no dataset is opened or read). Call it once
    the file is complete, its datasets sealed by :func:`seal_dataset`."""
    import h5py

    stack = [root]
    while stack:
        group = stack.pop()
        for name in group:
            if group.get(name, getclass=True) is h5py.Group:
                stack.append(group[name])
        group.attrs[DIGEST_ATTR] = object_digest(group)


def verify(
    path: Path, objects: dict[str, Any]
) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
    """Check the digest of every object of :func:`walk`'s ``objects``; return what was read
    for it (once): the content of each dataset and the attributes of each object, by path.

    Raises
    ------
    HistoryFileError
        Naming the first object whose digest is missing or differs from its content.
    """
    import h5py

    contents: dict[str, np.ndarray] = {}
    attributes: dict[str, dict[str, Any]] = {}
    for where, obj in objects.items():
        try:
            attrs = attributes[where] = {name: obj.attrs[name] for name in obj.attrs}
            stored = attrs.get(DIGEST_ATTR)
            if not isinstance(stored, str):
                raise HistoryFileError(f"{path}: {where} has no {DIGEST_ATTR} digest")
            data = None
            if isinstance(obj, h5py.Dataset):
                data = contents[where] = np.asarray(obj[()])
            actual = object_digest(obj, data, attrs)
        except HistoryFileError:
            raise
        except Exception as exc:  # an unreadable attribute or chunk
            raise HistoryFileError(f"{path}: {where}: unreadable ({one_line(exc)})") from None
        if actual != stored:
            raise HistoryFileError(
                f"{path}: {where} was altered: its content does not match its {DIGEST_ATTR} "
                "digest (a corrupted or edited file)"
            )
    return contents, attributes

"""Completion markers (``done.json``) that stand for the files of a finished folder.

A folder of result files (e.g. one realisation of an ensemble) is marked complete by
``done.json``, written last: its record (the numbers the statistics are computed from), the
names of the files, the SHA-256 of each of them (``digests``) and the SHA-256 of the record
itself (``record_digest``). :func:`check_done` says what is wrong with a marked folder, or
nothing: a folder counts as complete only if every file is there, a regular file, and has the
bytes the marker recorded, the record is the one that was written, and the record's numbers
are those of the folder's ``summary.json``. The digests detect damage and edits; they are not
a signature (whoever can write the folder can also recompute them).
"""

from __future__ import annotations

import hashlib
import json
import os
import stat
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from partfrac.errors import InputFileError
from partfrac.io.files import atomic_path, jsonable, read_bytes

__all__ = ["DONE_FILE", "MAX_DONE_BYTES", "check_done", "read_done", "write_done"]

DONE_FILE = "done.json"
#: A marker larger than this is refused (a record is a few kilobytes).
MAX_DONE_BYTES = 16 * 2**20
#: Record key → where the folder's ``summary.json`` holds the same value.
SUMMARY_KEYS: dict[str, tuple[str, ...]] = {
    "status": ("status",),
    "message": ("message",),
    "seed": ("seed",),
    "n_steps": ("n_steps",),
    "n_particles": ("n_particles",),
    "n_removed": ("n_removed",),
    "n_struts": ("n_struts",),
    "peak_load": ("peak_load",),
    "sigma_N": ("sigma_N",),
    "u_at_peak": ("u_at_peak",),
    "dissipated_energy": ("dissipated_energy",),
    "external_work": ("external_work",),
    "energy_balance_error": ("max_energy_balance_error",),
    "wall_time_s": ("wall_time_s",),
    "depth": ("parameters", "depth"),
    "length": ("parameters", "length"),
    "case": ("parameters", "realisation"),
}
_SEALS = ("digests", "record_digest")


def _file_digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _record_digest(record: Mapping[str, Any]) -> str:
    text = json.dumps(record, sort_keys=True, allow_nan=False, ensure_ascii=True)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


def write_done(folder: Path, record: Mapping[str, Any]) -> dict[str, Any]:
    """Write ``folder/done.json``: ``record`` (JSON-ready, with ``files`` naming the folder's
    files, ``done.json`` among them) sealed by the digests of those files and of itself.
    Returns the record as it reads back."""
    plain: dict[str, Any] = json.loads(json.dumps(jsonable(record), allow_nan=False))
    names = [n for n in plain["files"] if n != DONE_FILE]
    sealed = {
        **plain,
        "digests": {n: _file_digest(folder / n) for n in names},
        "record_digest": _record_digest(plain),
    }
    with atomic_path(folder / DONE_FILE) as tmp:
        tmp.write_text(json.dumps(sealed, indent=2, allow_nan=False) + "\n", "utf-8")
    return plain


def read_done(folder: Path) -> dict[str, Any] | str:
    """The sealed record of ``folder/done.json``, or a few words saying why there is none
    usable ("" if there is no marker at all)."""
    path = folder / DONE_FILE
    try:
        if not stat.S_ISDIR(os.lstat(folder).st_mode):
            return "it is not a folder (a symbolic link is not followed)"
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return ""
    if not stat.S_ISREG(mode):
        return f"its {DONE_FILE} is not a regular file"
    try:
        record = json.loads(read_bytes(path, max_bytes=MAX_DONE_BYTES, what="marker"))
    except (OSError, InputFileError, ValueError, RecursionError):
        return f"its {DONE_FILE} is unreadable"
    if not isinstance(record, dict):
        return f"its {DONE_FILE} is not a record"
    return record


#: What :func:`_lookup` finds where ``summary.json`` holds nothing.
_ABSENT = "nothing"


def _lookup(data: Any, where: tuple[str, ...]) -> Any:
    for key in where:
        if not isinstance(data, dict) or key not in data:
            return _ABSENT
        data = data[key]
    return data


def check_done(folder: Path, sealed: Mapping[str, Any]) -> str:
    """What is wrong with the folder marked complete by ``sealed`` (as :func:`read_done`
    returned it), in a few words; "" if its files are all there and agree with it."""
    files, digests = sealed.get("files"), sealed.get("digests")
    if not isinstance(digests, dict) or "record_digest" not in sealed:
        return f"its {DONE_FILE} records no digests of its files"
    record = {k: v for k, v in sealed.items() if k not in _SEALS}
    if sealed["record_digest"] != _record_digest(record):
        return f"its {DONE_FILE} was altered (its record does not match its digest)"
    if not isinstance(files, list) or set(files) - {DONE_FILE} != set(digests):
        return f"its {DONE_FILE} does not list the digest of each of its files"
    for name in sorted(digests):
        path = folder / str(name)
        if Path(str(name)).name != name:
            return f"its {DONE_FILE} names {name!r}, not a file of the folder"
        try:
            mode = os.lstat(path).st_mode
        except FileNotFoundError:
            return f"its {name} is missing"
        if not stat.S_ISREG(mode):
            return f"its {name} is not a regular file"
        if _file_digest(path) != digests[name]:
            return f"its {name} is not the one its {DONE_FILE} records (truncated or altered)"
    if "summary.json" in digests:
        try:
            summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
        except ValueError:
            return "its summary.json is unreadable"
        for key, where in SUMMARY_KEYS.items():
            found = _lookup(summary, where)
            if key in record and (found is _ABSENT or found != record[key]):
                return f"its {DONE_FILE} says {key} = {record[key]!r}, its summary.json {found!r}"
    return ""

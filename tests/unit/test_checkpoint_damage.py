"""A checkpoint that is damaged or altered in any way is refused with one line naming the file
and what is wrong (a CheckpointError, never another exception); an untouched one still reads.

The checkpoints are written by a real short run (2D 1A, a checkpoint every 3 steps). Each
damage is made two ways where it matters: written back as it is (the digests then disagree),
and "resealed", with the list of arrays and the digest recomputed as a faulty writer would
leave them, so that the structural checks behind the digests are exercised too.
"""

from __future__ import annotations

import hashlib
import io
import json
import re
import shutil
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import partfrac
from partfrac.io.checkpoint import (
    CheckpointError,
    CheckpointWriter,
    problem_fingerprint,
    read_checkpoint,
    write_checkpoint,
)
from partfrac.specimens.tension import Specimen

Arrays = dict[str, np.ndarray]


class _Stop(Exception):
    pass


@pytest.fixture(scope="module")
def spec() -> Specimen:
    return partfrac.direct_tension("1A", seed=0)


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory, spec: Specimen) -> Path:
    """A run directory holding ``checkpoint.npz`` (and its snapshots) of step 9, and
    ``whole.npz``, the same state written with its snapshots inside."""
    folder = tmp_path_factory.mktemp("ck")
    writer = CheckpointWriter(
        folder / "checkpoint.npz", {"fingerprint": problem_fingerprint(spec.problem)}
    )

    def hook(state: Any) -> None:
        writer(state)
        if state.history.n_steps - 1 >= 9:
            raise _Stop

    with pytest.raises(_Stop):
        partfrac.run(spec, checkpoint=hook, checkpoint_every=3)
    write_checkpoint(folder / "whole.npz", read_checkpoint(folder / "checkpoint.npz").state)
    return folder


@pytest.fixture
def run_dir(tmp_path: Path, written: Path) -> Path:
    out = tmp_path / "run"
    shutil.copytree(written, out)
    return out


def load(path: Path) -> Arrays:
    with np.load(path, allow_pickle=False) as npz:
        return {k: npz[k] for k in npz.files}


def meta_of(arrays: Arrays) -> dict[str, Any]:
    return json.loads(str(arrays["meta"]))  # type: ignore[no-any-return]


def reseal(arrays: Arrays, meta: dict[str, Any]) -> Arrays:
    """``arrays`` with ``meta`` listing them (dtype, shape, SHA-256) and its digest: what a
    writer would produce for this content."""
    out = {k: v for k, v in arrays.items() if k not in ("meta", "digest")}
    meta = {
        **meta,
        "arrays": {
            k: [
                a.dtype.str,
                list(a.shape),
                hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest(),
            ]
            for k, a in out.items()
        },
    }
    text = json.dumps(meta)
    out["meta"] = np.array(text)
    out["digest"] = np.array(hashlib.sha256(text.encode()).hexdigest())
    return out


def refused(path: Path, pattern: str, problem: Any = None) -> str:
    """The one-line refusal of reading ``path``, checked to name it and match ``pattern``."""
    with pytest.raises(CheckpointError) as info:
        read_checkpoint(path, problem)
    message = str(info.value)
    assert "\n" not in message and message.startswith(f"{path}: "), message
    assert re.search(pattern, message), message
    return message


def _drop_scalar(a: Arrays) -> tuple[Arrays, dict[str, Any]]:
    meta = meta_of(a)
    del meta["scalars"]["lam"]
    return a, meta


def _drop_array(a: Arrays) -> tuple[Arrays, dict[str, Any]]:
    a = dict(a)
    del a["state.face_ap"]  # a field with a default: it must not be defaulted silently
    return a, meta_of(a)


def _extra_array(a: Arrays) -> tuple[Arrays, dict[str, Any]]:
    return {**a, "state.bogus": np.zeros(3)}, meta_of(a)


def _reshape(a: Arrays) -> tuple[Arrays, dict[str, Any]]:
    return {**a, "state.kappa": a["state.kappa"][None, :]}, meta_of(a)


def _shorten(a: Arrays) -> tuple[Arrays, dict[str, Any]]:
    return {**a, "state.kappa": a["state.kappa"][:-1]}, meta_of(a)


def _int_to_float(a: Arrays) -> tuple[Arrays, dict[str, Any]]:
    return {**a, "state.states": a["state.states"].astype(np.float64)}, meta_of(a)


def _edit_lam(a: Arrays) -> tuple[Arrays, dict[str, Any]]:
    meta = meta_of(a)
    meta["scalars"]["lam"] *= 1.5
    return a, meta


def _stride_zero(a: Arrays) -> tuple[Arrays, dict[str, Any]]:
    meta = meta_of(a)
    meta["snapshots"]["stride"] = 0
    return a, meta


def _flip_u(a: Arrays) -> tuple[Arrays, dict[str, Any]]:
    u = a["state.u"].copy()
    u.view(np.uint8)[5] ^= 0x10
    return {**a, "state.u": u}, meta_of(a)


#: (damage, the refusal when written back as it is, the refusal when resealed)
DAMAGES: list[tuple[Callable[[Arrays], tuple[Arrays, dict[str, Any]]], str, str]] = [
    (_drop_scalar, "meta entry does not match the checkpoint's digest", "scalar 'lam' is missing"),
    (_drop_array, "field 'face_ap' is missing", "field 'face_ap' is missing"),
    (
        _extra_array,
        "'state.bogus' is not in the checkpoint's list",
        "'state.bogus' does not belong",
    ),
    (_reshape, r"'state.kappa' has shape \[1, \d+\], its list says \[\d+\]", "expected 1 dim"),
    (_shorten, r"'state.kappa' has shape", r"\['kappa'\] do not have one value per strut"),
    (_int_to_float, "'state.states' has dtype <f8, its list says '|i1'", "expected dtype kind 'i'"),
    (_edit_lam, "meta entry does not match the checkpoint's digest", "^$"),  # resealed: valid
    (_stride_zero, "meta entry does not match the checkpoint's digest", "stride is 0, not >= 1"),
    (_flip_u, "'state.u' does not match its digest", "^$"),  # resealed: valid
]


@pytest.mark.parametrize(
    ("damage", "as_is", "resealed"), DAMAGES, ids=lambda d: getattr(d, "__name__", "")
)
def test_a_damaged_checkpoint_is_refused(
    run_dir: Path, spec: Specimen, damage: Any, as_is: str, resealed: str
) -> None:
    bad = run_dir / "checkpoint.npz"
    arrays, meta = damage(load(bad))
    np.savez(bad, **{**arrays, "meta": np.array(json.dumps(meta))})
    refused(bad, as_is, spec.problem)
    np.savez(bad, **reseal(arrays, meta))
    if resealed == "^$":  # a consistent file: the digests cannot tell, and it reads
        read_checkpoint(bad, spec.problem)
    else:
        refused(bad, resealed, spec.problem)


def test_a_string_array_is_refused(run_dir: Path) -> None:
    path = run_dir / "checkpoint.npz"
    arrays = load(path)
    arrays["state.u"] = arrays["state.u"].astype(str)
    np.savez(path, **arrays)
    refused(path, r"'state.u' has dtype <U\d+ .*refused")
    np.savez(path, **reseal(arrays, meta_of(arrays)))
    refused(path, r"'state.u' has dtype <U\d+ .*refused")


def test_a_flipped_byte_in_the_file_is_refused(run_dir: Path) -> None:
    path = run_dir / "checkpoint.npz"
    data = bytearray(path.read_bytes())
    at = data.find(load(path)["state.u"].tobytes())
    assert at > 0
    data[at + 13] ^= 0x01
    path.write_bytes(bytes(data))
    refused(path, "not a readable checkpoint .*CRC")


def test_a_truncated_file_is_refused(run_dir: Path) -> None:
    path = run_dir / "checkpoint.npz"
    data = path.read_bytes()
    for k in range(1, 16):
        path.write_bytes(data[: len(data) * k // 16])
        refused(path, "not a readable checkpoint|no meta entry|is truncated")


def test_an_edited_meta_entry_is_refused(run_dir: Path) -> None:
    path = run_dir / "checkpoint.npz"
    arrays = load(path)
    text = str(arrays["meta"]).replace('"status": "running"', '"status": "completed"')
    assert text != str(arrays["meta"])
    arrays["meta"] = np.array(text)
    np.savez(path, **arrays)
    refused(path, "meta entry does not match the checkpoint's digest")


def test_an_absurd_declared_size_is_refused_before_allocating(run_dir: Path) -> None:
    """A header declaring 2**40 doubles (8 TiB) over the few bytes it holds."""
    path = run_dir / "checkpoint.npz"
    arrays = load(path)
    with zipfile.ZipFile(path, "w") as zf:
        for key, a in arrays.items():
            buf = io.BytesIO()
            if key == "state.u":
                header = {"descr": "<f8", "fortran_order": False, "shape": (2**40,)}
                np.lib.format.write_array_header_1_0(buf, header)
                buf.write(a.tobytes())
            else:
                np.lib.format.write_array(buf, a, allow_pickle=False)
            zf.writestr(f"{key}.npy", buf.getvalue())
    refused(path, r"'state.u' declares 8796093022208 bytes .* but holds")


def test_a_compressed_file_is_refused(run_dir: Path) -> None:
    path = run_dir / "checkpoint.npz"
    np.savez_compressed(path, **load(path))
    refused(path, "compressed; refused")


_DELETE = object()
WRONG = ["x", None, [], {}, [1, 2], {"a": 1}, -1, 0, 1.5, True, 10**30, float("nan"), _DELETE]


def test_malformed_fields_raise_only_checkpoint_errors(run_dir: Path, spec: Specimen) -> None:
    """Every scalar and every structural entry of meta removed or set to values of the wrong
    type or range, resealed: each is refused as a CheckpointError or, if still valid, reads;
    so is a meta entry that is not a JSON object."""
    bad = run_dir / "checkpoint.npz"
    arrays = load(bad)
    original = meta_of(arrays)
    places: list[tuple[str, ...]] = [("scalars", k) for k in original["scalars"]]
    places += [(k,) for k in ("scalars", "history", "snapshots", "step", "config", "arrays")]
    places += [("history", k) for k in original["history"]]
    places += [("snapshots", k) for k in original["snapshots"]]
    n_refused = 0
    for place in places:
        for value in WRONG:
            meta = json.loads(json.dumps(original))
            d = meta
            for k in place[:-1]:
                d = d[k]
            if value is _DELETE:
                d.pop(place[-1], None)
            else:
                d[place[-1]] = value
            np.savez(bad, **reseal(arrays, meta))
            if place == ("arrays",):  # reseal rewrites the list: damage it afterwards
                sealed = reseal(arrays, meta)
                m = meta_of(sealed)
                if value is _DELETE:
                    del m["arrays"]
                else:
                    m["arrays"] = value
                text = json.dumps(m)
                sealed["meta"] = np.array(text)
                sealed["digest"] = np.array(hashlib.sha256(text.encode()).hexdigest())
                np.savez(bad, **sealed)
            try:
                read_checkpoint(bad, spec.problem)
            except CheckpointError as exc:
                assert "\n" not in str(exc)
                n_refused += 1
    assert n_refused > len(places) * 5  # most of them are refused
    for text in ("[1, 2]", '"text"', "[" * 100_000 + "]" * 100_000):
        np.savez(
            bad, meta=np.array(text), digest=np.array(hashlib.sha256(text.encode()).hexdigest())
        )
        refused(bad, "not a partfrac checkpoint|is not JSON")


def test_a_checkpoint_of_the_first_format_is_refused(run_dir: Path) -> None:
    """Format version 1 had no digests: its damage could not be detected, so it is refused
    with a message saying so (rerun from the start)."""
    path = run_dir / "checkpoint.npz"
    arrays = load(path)
    meta = meta_of(arrays)
    meta["version"] = 1
    del meta["arrays"]
    arrays = {k: v for k, v in arrays.items() if k != "digest"}
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(path, **arrays)
    refused(path, "format version 1 .* without digests.* run it again from the start")


def test_an_untouched_checkpoint_reads_and_resumes_bit_for_bit(
    written: Path, spec: Specimen
) -> None:
    full = partfrac.run(spec)
    for name in ("checkpoint.npz", "whole.npz"):
        ck = read_checkpoint(written / name, spec.problem)
        assert ck.step == 9
        resumed = partfrac.run(spec, resume=ck.state)
        for col in ("u", "P", "dissipated_energy", "external_work"):
            assert np.array_equal(resumed.history.column(col), full.history.column(col)), col
        assert np.array_equal(resumed.final_u, full.final_u)

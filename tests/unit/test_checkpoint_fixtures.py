"""Checkpoints written earlier (``tests/unit/data/checkpoints``, see its README) still resume.

Each kept file is read back, resumed to the end, and the curve.csv of the resumed run must be
the uninterrupted run's byte for byte; written again by today's writer, it must hold the
same entries with the same arrays (dtype, shape and bytes) and the same scalars, so the
on-disk keys of a checkpoint are those of the flat state it was written from.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from helpers import prism_36

import partfrac
from partfrac.io.checkpoint import read_checkpoint, write_checkpoint
from partfrac.io.run_files import write_curve_csv
from partfrac.specimens.tension import Specimen

DATA = Path(__file__).parent / "data" / "checkpoints"


def _prism() -> Specimen:
    return partfrac.direct_tension(None, particles=prism_36())


def _tension_1a() -> Specimen:
    return partfrac.direct_tension("1A", seed=0)


CASES = {
    "prism_events_step10.npz": (_prism, {"face_guess": "on"}),
    "tension1a_events_step11.npz": (_tension_1a, {}),
    "tension1a_potential_steps_step40.npz": (_tension_1a, {"driver": "steps"}),
}
#: Kept checkpoints that this partfrac refuses to continue, and why (the message's start).
REFUSED = {
    # the finite-step driver took Newton steps; it now minimises each step's potential
    "tension1a_steps_step40.npz": (_tension_1a, {"driver": "steps"}, "resume: the checkpoint"),
}


def _curve(result: Any, path: Path) -> bytes:
    return write_curve_csv(path, result).read_bytes()


@pytest.mark.parametrize("name", sorted(CASES))
def test_a_kept_checkpoint_resumes_to_the_uninterrupted_curve(name: str, tmp_path: Path) -> None:
    make, options = CASES[name]
    spec = make()
    full = _curve(partfrac.run(spec, snapshot_limit=2, **options), tmp_path / "full.csv")
    ck = read_checkpoint(DATA / name, spec.problem)
    assert ck.step == int(name.removesuffix(".npz").rsplit("step", 1)[1])
    resumed = partfrac.run(spec, resume=ck.state, snapshot_limit=2, **options)
    assert _curve(resumed, tmp_path / "resumed.csv") == full


@pytest.mark.parametrize("name", sorted(REFUSED))
def test_a_kept_checkpoint_of_another_method_is_refused_with_a_reason(name: str) -> None:
    make, options, message = REFUSED[name]
    spec = make()
    ck = read_checkpoint(DATA / name, spec.problem)
    with pytest.raises(ValueError, match=f"^{message}"):
        partfrac.run(spec, resume=ck.state, snapshot_limit=2, **options)


@pytest.mark.parametrize("name", sorted(CASES | REFUSED))
def test_a_kept_checkpoint_is_written_back_to_the_same_entries(name: str, tmp_path: Path) -> None:
    ck = read_checkpoint(DATA / name)
    again = write_checkpoint(tmp_path / "again.npz", ck.state)
    with np.load(DATA / name) as old, np.load(again) as new:
        assert sorted(old.files) == sorted(new.files)
        for key in old.files:
            if key in ("meta", "digest"):
                continue
            a, b = old[key], new[key]
            assert (a.dtype.str, a.shape) == (b.dtype.str, b.shape), key
            assert a.tobytes() == b.tobytes(), key
        meta_old, meta_new = json.loads(str(old["meta"])), json.loads(str(new["meta"]))
    assert list(meta_old["scalars"].items()) == list(meta_new["scalars"].items())
    assert meta_old["arrays"] == meta_new["arrays"]

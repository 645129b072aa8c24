"""A run interrupted after a checkpoint and resumed from it writes the curve.csv of the
uninterrupted run byte for byte: every column, the counters ``n_factorizations`` and
``n_solves`` included, in 2D and 3D, with either driver.

The resumed run must rebuild what the interrupted one held besides the fields (the factored
references, the drive's solve at a reference, the finite-step driver's factor and the
tangent of its bursts of events), or it solves again what the uninterrupted run reused:
the counters drift, and where a factor differs the last bits of the path too.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

import partfrac
from partfrac.geometry import Box, Gradation, pack_random
from partfrac.io.checkpoint import read_checkpoint, write_checkpoint
from partfrac.io.run_files import write_curve_csv
from partfrac.specimens.tension import Specimen


class Killed(Exception):
    """Stands for the run being killed between two steps."""


@pytest.fixture(scope="module")
def prism() -> Specimen:
    """A 60 × 24 × 24 mm prism of 281 spheres (8, 5 and 3 mm), 1 380 struts."""
    box = Box(np.array([60.0, 24.0, 24.0]))
    grad = Gradation.from_fractions([8.0, 5.0, 3.0], [0.25, 0.1, 0.08], box)
    return partfrac.direct_tension(None, particles=pack_random(box, grad, 0))


@pytest.fixture(scope="module")
def paper_1a() -> Specimen:
    return partfrac.direct_tension("1A", seed=0)


def curve(result: Any, path: Path) -> bytes:
    return write_curve_csv(path, result).read_bytes()


def differing_columns(a: bytes, b: bytes) -> list[str]:
    """The curve.csv columns in which ``a`` and ``b`` differ (for the failure message)."""
    rows_a = [r.split(",") for r in a.decode().splitlines()]
    rows_b = [r.split(",") for r in b.decode().splitlines()]
    names = rows_a[0]
    if len(rows_a) != len(rows_b):
        return [f"{len(rows_a) - 1} rows vs {len(rows_b) - 1}"]
    return [
        f"{n} (from row {next(i for i in range(len(rows_a)) if rows_a[i][j] != rows_b[i][j])})"
        for j, n in enumerate(names)
        if any(ra[j] != rb[j] for ra, rb in zip(rows_a, rows_b, strict=True))
    ]


def check_resumes(spec: Specimen, at: list[int], tmp_path: Path, **options: Any) -> None:
    """Run ``spec`` whole; run it again with checkpoints at the steps ``at``, killed after the
    last of them; resume from each checkpoint (read back from its file): the same bytes."""
    full = curve(partfrac.run(spec, **options), tmp_path / "full.csv")
    assert len(full.splitlines()) - 1 > max(at) + 2  # the run goes on after the last one

    def save(state: Any) -> None:
        step = state.history.n_steps - 1
        if step in at:
            write_checkpoint(tmp_path / f"ck{step}.npz", state)

    def kill(state: Any) -> None:
        if state.history.n_steps - 1 > max(at):
            raise Killed

    with pytest.raises(Killed):
        partfrac.run(spec, on_step=kill, checkpoint=save, checkpoint_every=1, **options)
    for step in at:
        ck = read_checkpoint(tmp_path / f"ck{step}.npz", spec.problem)
        assert ck.state.history.n_steps - 1 == step
        resumed = curve(partfrac.run(spec, resume=ck.state, **options), tmp_path / f"r{step}.csv")
        assert resumed == full, f"resumed at step {step}: {differing_columns(full, resumed)}"


def test_3d_event_driver_resumes_to_the_same_bytes(prism: Specimen, tmp_path: Path) -> None:
    # the fast path of the face tangent, on by default where the low-rank tangent applies its
    # columns through the factor (every 3D paper specimen), asked for on this small prism;
    # steps before the peak, around it and in the softening (423 steps in all)
    check_resumes(prism, [8, 36, 148, 246], tmp_path, face_guess="on")


def test_3d_step_driver_resumes_to_the_same_bytes(prism: Specimen, tmp_path: Path) -> None:
    # step 4: the factor of the finite steps held; step 100: after the first burst of exact
    # events (at step 69) and before the second (at 113), whose tangent is held too
    check_resumes(prism, [4, 100], tmp_path, driver="steps")


def test_2d_event_driver_resumes_to_the_same_bytes(paper_1a: Specimen, tmp_path: Path) -> None:
    check_resumes(paper_1a, [2, 7, 11], tmp_path)


def test_2d_step_driver_resumes_to_the_same_bytes(paper_1a: Specimen, tmp_path: Path) -> None:
    check_resumes(paper_1a, [3, 40, 99], tmp_path, driver="steps")


def test_2d_direct_tangent_resumes_to_the_same_bytes(paper_1a: Specimen, tmp_path: Path) -> None:
    # the slow reference tangent (a factor per event) has no restore of its own
    check_resumes(paper_1a, [2, 9], tmp_path, linear="direct")

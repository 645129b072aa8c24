"""Property test of the particle-file loader: any text is read as valid Particles or refused
with a ValueError naming the file, never another exception."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from partfrac.geometry.particles import Particles
from partfrac.io.particles_csv import read_particles_csv

_cells = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(min_value=-5, max_value=200).map(str),
    st.sampled_from(["", " ", "nan", "inf", "-0", "1e400", "x", '"3"', "1,5", "\x00", "é"]),
)
_headers = st.one_of(
    st.just("x,y,r"),
    st.just("x,y,z,r"),
    st.just("r, X ,y"),
    st.just("x,y"),
    st.just("x,x,y,r"),
    st.just(""),
    st.text(max_size=12),
)


@st.composite
def csv_texts(draw: st.DrawFn) -> str:
    header = draw(_headers)
    rows = draw(st.lists(st.lists(_cells, min_size=0, max_size=5), max_size=6))
    lines = [header, *(",".join(r) for r in rows)]
    sep = draw(st.sampled_from(["\n", "\r\n", "\r"]))
    return sep.join(lines) + draw(st.sampled_from(["", sep]))


@settings(max_examples=400, deadline=None)
@given(st.one_of(csv_texts(), st.text(max_size=80), st.binary(max_size=60)))
def test_any_file_is_particles_or_a_value_error(content: str | bytes) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "p.csv"
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content, encoding="utf-8", newline="")
        try:
            particles = read_particles_csv(path)
        except ValueError as exc:
            assert str(path) in str(exc)
            return
    assert isinstance(particles, Particles)
    assert particles.n_particles >= 1
    assert np.isfinite(particles.centres).all() and (particles.radii > 0).all()

"""Particle CSV files: bit-for-bit round trips and a named error for each bad input."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from partfrac.geometry import Box, Gradation, Particles, pack_random, paper_box, paper_gradation
from partfrac.io.particles_csv import read_particles_csv, write_particles_csv


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def write(tmp_path: Path, text: str, name: str = "p.csv") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_round_trip_2d_bit_for_bit(tmp_path: Path) -> None:
    box = paper_box("1A")
    p = pack_random(box, paper_gradation("1A"), 0)
    path = tmp_path / "a.csv"
    write_particles_csv(path, p)
    assert path.read_text().splitlines()[0] == "x,y,r"
    q = read_particles_csv(path, box)
    assert same_bits(q.centres, p.centres)
    assert same_bits(q.radii, p.radii)
    assert np.array_equal(q.box.lengths, box.lengths)


def test_round_trip_3d_bit_for_bit(tmp_path: Path) -> None:
    box = Box((20.0, 10.0, 10.0))
    p = pack_random(box, Gradation([3.0, 2.0], [20, 30]), 1)
    path = tmp_path / "b.csv"
    write_particles_csv(str(path), p)
    assert path.read_text().splitlines()[0] == "x,y,z,r"
    q = read_particles_csv(str(path), box)
    assert q.dim == 3
    assert same_bits(q.centres, p.centres)
    assert same_bits(q.radii, p.radii)


def test_round_trip_awkward_floats(tmp_path: Path) -> None:
    # Values with no short decimal form, tiny and large magnitudes.
    centres = np.array([[0.1 + 0.2, 1.0 / 3.0], [1e3 + 1e-10, 2.0 / 7.0], [5.0, 5.0]])
    radii = np.array([np.nextafter(1e-30, 1.0), 0.1 + 0.2 - 0.3 + 0.1, np.nextafter(1.0, 2.0)])
    p = Particles(centres, radii, Box((1e4, 1e4)))
    path = tmp_path / "c.csv"
    write_particles_csv(path, p)
    q = read_particles_csv(path, p.box)
    assert same_bits(q.centres, p.centres)
    assert same_bits(q.radii, p.radii)


def test_columns_in_any_order_extra_ignored_box_inferred(tmp_path: Path) -> None:
    path = write(
        tmp_path,
        " R , id, Y ,x\n1.5,7,2.0,3.0\n\n0.5,8,4.5,1.0\n",
    )
    p = read_particles_csv(path)
    assert p.centres.tolist() == [[3.0, 2.0], [1.0, 4.5]]
    assert p.radii.tolist() == [1.5, 0.5]
    # Inferred box: [0, max(x + r)] x [0, max(y + r)] = [0, 4.5] x [0, 5.0].
    assert p.box.lengths.tolist() == [4.5, 5.0]


def test_touching_the_box_within_tolerance_is_inside(tmp_path: Path) -> None:
    # 1e-10 mm beyond the face is within the 1e-9 mm tolerance.
    path = write(tmp_path, "x,y,r\n1.0,1.0,1.0\n9.0000000001,5.0,1.0\n")
    p = read_particles_csv(path, Box((10.0, 10.0)))
    assert p.n_particles == 2


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nope.csv"
    with pytest.raises(ValueError, match=re.escape(f"{path}: particle file not found")):
        read_particles_csv(path)


@pytest.mark.parametrize("text", ["", "\n\n  \n"])
def test_empty_file(tmp_path: Path, text: str) -> None:
    path = write(tmp_path, text)
    with pytest.raises(ValueError, match=r"p\.csv: empty file; expected a header x,y,r"):
        read_particles_csv(path)


def test_header_without_rows(tmp_path: Path) -> None:
    path = write(tmp_path, "x,y,r\n")
    with pytest.raises(
        ValueError, match=r"p\.csv: the header \(line 1\) is followed by no particle"
    ):
        read_particles_csv(path)


def test_missing_columns_lists_required_not_the_header(tmp_path: Path) -> None:
    path = write(tmp_path, "x,y,radius\n1,1,1\n")
    with pytest.raises(
        ValueError,
        match=(
            r"p\.csv: the header \(line 1\) has no column\(s\) \['r'\]; required x,y,r "
            r"\(2D\) or x,y,z,r \(3D\)$"
        ),
    ):
        read_particles_csv(path)


def test_duplicate_column(tmp_path: Path) -> None:
    path = write(tmp_path, "x,y,r,x\n1,1,1,2\n")
    with pytest.raises(ValueError, match=r"column\(s\) \['x'\] appear more than once"):
        read_particles_csv(path)


def test_non_numeric_cell_names_line_and_column(tmp_path: Path) -> None:
    path = write(tmp_path, "x,y,r\n1,1,0.5\n2,abc,0.5\n")
    with pytest.raises(
        ValueError, match=r"p\.csv: line 3, column y: expected a number in mm, got 3 character"
    ):
        read_particles_csv(path)


@pytest.mark.parametrize("cell", ["nan", "inf", "-Infinity"])
def test_non_finite_cell(tmp_path: Path, cell: str) -> None:
    path = write(tmp_path, f"x,y,r\n1,1,0.5\n2,2,0.5\n4,{cell},0.5\n")
    with pytest.raises(ValueError, match=r"line 4, column y: expected a finite number in mm"):
        read_particles_csv(path)


def test_short_row(tmp_path: Path) -> None:
    path = write(tmp_path, "x,y,r\n1,1\n")
    with pytest.raises(ValueError, match=r"line 2 has 2 field\(s\), expected at least 3"):
        read_particles_csv(path)


@pytest.mark.parametrize("r", ["0", "-1.5"])
def test_non_positive_radius(tmp_path: Path, r: str) -> None:
    path = write(tmp_path, f"x,y,r\n3,3,1\n5,5,{r}\n")
    with pytest.raises(
        ValueError, match=rf"column r: expected positive radii in mm, got \[{float(r)}\] at line 3"
    ):
        read_particles_csv(path)


def test_outside_given_box_names_lines(tmp_path: Path) -> None:
    # Line 2 inside; line 3 crosses x = 10; line 4 crosses y = 0; line 5 inside.
    path = write(tmp_path, "x,y,r\n5,5,1\n9.5,5,1\n5,0.5,1\n2,2,1\n")
    with pytest.raises(
        ValueError, match=r"particles at lines \[3, 4\] are not inside the box \[10.0, 10.0\] mm"
    ):
        read_particles_csv(path, Box((10.0, 10.0)))


def test_below_origin_when_box_inferred(tmp_path: Path) -> None:
    path = write(tmp_path, "x,y,r\n5,5,1\n0.5,5,1\n")
    with pytest.raises(ValueError, match=r"particles at line 3 reach below 0.*pass box"):
        read_particles_csv(path)


def test_dimension_mismatch_with_box(tmp_path: Path) -> None:
    path = write(tmp_path, "x,y,z,r\n5,5,5,1\n")
    with pytest.raises(ValueError, match=r"expected a 2D file for the 2D box .* got a 3D header"):
        read_particles_csv(path, Box((10.0, 10.0)))
    path2 = write(tmp_path, "x,y,r\n5,5,1\n", name="q.csv")
    with pytest.raises(ValueError, match=r"q\.csv: expected a 3D file for the 3D box"):
        read_particles_csv(path2, Box((10.0, 10.0, 10.0)))


def test_many_bad_rows_are_counted(tmp_path: Path) -> None:
    rows = "".join(f"{i},5,-1\n" for i in range(2, 30))
    path = write(tmp_path, "x,y,r\n" + rows)
    with pytest.raises(
        ValueError, match=r"at lines \[2, 3, 4, 5, 6, 7, 8, 9, 10, 11\] and 18 more"
    ):
        read_particles_csv(path)


def test_directory_is_not_a_file(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"the particle file is a folder, expected a regular file"):
        read_particles_csv(tmp_path)

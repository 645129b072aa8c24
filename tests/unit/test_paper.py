"""The paper's constants: the values printed in Bažant et al. (1990), held once in
``partfrac.paper`` and used from there by the specimens, the studies, the run-file schema and
the command line."""

from __future__ import annotations

import math

from partfrac import paper


def test_table_1_sizes_and_counts() -> None:
    """Table 1: d = 36, 72, 144 mm; 135, 546 and 2196 particles in five classes of 12-1 mm."""
    from partfrac.geometry.gradation import paper_box, paper_gradation

    assert paper.PAPER_DIAMETERS == (12.0, 8.0, 5.0, 3.0, 1.0)
    assert paper.MAX_AGGREGATE == max(paper.PAPER_DIAMETERS)
    assert paper.PAPER_SPECIMENS == ("1A", "1B", "1C", "1D", "2A", "2B", "3A")
    assert [paper.TABLE_1[n][0] for n in paper.SIZE_EFFECT_SPECIMENS] == list(paper.PAPER_DEPTHS)
    totals = {name: sum(counts) for name, (_, counts) in paper.TABLE_1.items()}
    assert totals == {"1A": 135, "1B": 135, "1C": 135, "1D": 135, "2A": 546, "2B": 546,
                      "3A": 2196}  # fmt: skip
    for name, (depth, counts) in paper.TABLE_1.items():
        # the gradation and box built for a specimen are Table 1's, exactly
        assert paper_gradation(name).counts.tolist() == list(counts)
        assert paper_box(name).lengths.tolist() == [8.0 * depth / 3.0, depth]
    assert [paper_box(n).lengths[0] for n in ("1A", "2A", "3A")] == [96.0, 192.0, 384.0]


def test_material_and_beams() -> None:
    """Property sets 1-3, S/d = 8/3, a0/d = 1/6, g = 6.07 and g' = 35.2, Table 2."""
    assert dict(paper.PROPERTY_SETS) == {1: (0.024, 3.0), 2: (0.024, 1.5), 3: (0.24, 3.0)}
    assert (paper.G_F, paper.F_T) == paper.PROPERTY_SETS[1]
    assert (paper.E_M, paper.AGGREGATE_TO_MATRIX * paper.E_M) == (30000.0, 180000.0)
    assert (paper.BETA, paper.GAMMA) == (1.65, 0.9)
    assert paper.PAPER_DEPTHS == (36.0, 72.0, 144.0)
    assert paper.SPAN_TO_DEPTH == 8.0 / 3.0 and paper.NOTCH_RATIO == 1.0 / 6.0
    assert (paper.G_FACTOR, paper.G_PRIME_FACTOR) == (6.07, 35.2)
    assert {k: dict(v) for k, v in paper.TABLE_2.items()} == {
        1: {"G_f": 0.0165, "c_f": 3.5},
        2: {"G_f": 0.0068, "c_f": 4.2},
        3: {"G_f": 0.0312, "c_f": 5.9},
    }
    # the elastic measurement: u = 0.004 mm over the 384 mm of specimen 3A
    # (one rounding of a division and one of a product: 1 ulp)
    assert math.isclose(paper.ELASTIC_STRAIN * 384.0, 0.004, rel_tol=2**-52)


def test_everyone_takes_the_values_from_paper() -> None:
    """The modules that use the paper's values hold the paper's objects, not copies."""
    from partfrac import config, studies
    from partfrac.analysis import fracture
    from partfrac.geometry import gradation
    from partfrac.specimens import bending

    assert config.BEAM_PROPERTY_SETS is paper.PROPERTY_SETS
    assert bending.PROPERTY_SETS is paper.PROPERTY_SETS
    assert studies.PAPER_DEPTHS is paper.PAPER_DEPTHS
    assert studies.PAPER_TABLE2 is paper.TABLE_2
    assert studies.ELASTIC_STRAIN is paper.ELASTIC_STRAIN
    assert studies.PAPER is paper.TENSION_RESULTS
    assert gradation.PAPER_SPECIMENS is paper.PAPER_SPECIMENS
    from partfrac.material.law import Matrix

    assert (Matrix().G_f, Matrix().f_t, Matrix().E_m, Matrix().E_a) == (
        0.024,
        3.0,
        30000.0,
        180000.0,
    )
    assert fracture.PAPER_G is paper.G_FACTOR and fracture.PAPER_G_PRIME is paper.G_PRIME_FACTOR


def test_a_property_set_reaches_the_beam() -> None:
    """props=2 builds the beam with set 2's matrix: G_f = 0.024 N/mm, f_t = 1.5 MPa."""
    from partfrac.specimens.bending import three_point_bend

    spec = three_point_bend(36.0, seed=0, props=2)
    assert (spec.parameters["G_f"], spec.parameters["f_t"]) == (0.024, 1.5)

"""The constants of the paper (Bažant, Tabbara, Kazemi & Pijaudier-Cabot 1990), once.

Plain values only (tuples, floats, read-only mappings): this module imports nothing of
partfrac, and every other module takes the paper's numbers from here.

* Table 1: :data:`PAPER_DIAMETERS` (mm), :data:`TABLE_1` (depth in mm and particle count of
  each size class per specimen), :data:`PAPER_SPECIMENS` (the length of each is L = 8d/3).
* The strut model: :data:`BETA` (influence zone) and :data:`GAMMA` (particle segment).
* The matrix: :data:`G_F` (N/mm), :data:`F_T` and :data:`E_M` (MPa), the aggregate's
  modulus ratio :data:`AGGREGATE_TO_MATRIX` and the beams' :data:`PROPERTY_SETS`.
* The direct-tension study: :data:`TENSION_RESULTS` (its printed numbers),
  :data:`ELASTIC_STRAIN`, the run plans :data:`PAPER_RUNS` and :data:`QUICK_RUNS` and
  the sizes of a size effect study :data:`SIZE_EFFECT_SPECIMENS`.
* The notched beams: :data:`PAPER_DEPTHS` (mm), :data:`SPAN_TO_DEPTH` (S/d),
  :data:`NOTCH_RATIO` (a₀/d), :data:`G_FACTOR` and :data:`G_PRIME_FACTOR` (g and g′ as
  printed), :data:`TABLE_2` and :data:`EXPERIMENTS` (G_f in N/mm, c_f in mm), the seeds of the
  study :data:`PAPER_SEEDS` and :data:`QUICK_SEEDS`.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

__all__ = [
    "AGGREGATE_TO_MATRIX",
    "BETA",
    "ELASTIC_STRAIN",
    "EXPERIMENTS",
    "E_M",
    "F_T",
    "GAMMA",
    "G_F",
    "G_FACTOR",
    "G_PRIME_FACTOR",
    "MAX_AGGREGATE",
    "NOTCH_RATIO",
    "PAPER_DEPTHS",
    "PAPER_DIAMETERS",
    "PAPER_RUNS",
    "PAPER_SEEDS",
    "PAPER_SPECIMENS",
    "PROPERTY_SETS",
    "QUICK_RUNS",
    "QUICK_SEEDS",
    "SIZE_EFFECT_SPECIMENS",
    "SPAN_TO_DEPTH",
    "TABLE_1",
    "TABLE_2",
    "TENSION_RESULTS",
]

# --- Table 1: the direct-tension specimens -------------------------------------------------
#: Diameters in mm of the paper's five size classes, largest first.
PAPER_DIAMETERS: tuple[float, ...] = (12.0, 8.0, 5.0, 3.0, 1.0)
#: The maximum aggregate size d_a, mm (the largest class).
MAX_AGGREGATE = 12.0

_COUNTS_1 = (2, 16, 14, 68, 35)
_COUNTS_2 = (9, 66, 58, 273, 140)
_COUNTS_3 = (39, 264, 235, 1095, 563)

#: Table 1: specimen name -> (depth d in mm, particle count of each class of
#: :data:`PAPER_DIAMETERS`). Specimens with the same number share one gradation.
TABLE_1: Mapping[str, tuple[float, tuple[int, ...]]] = MappingProxyType(
    {
        "1A": (36.0, _COUNTS_1),
        "1B": (36.0, _COUNTS_1),
        "1C": (36.0, _COUNTS_1),
        "1D": (36.0, _COUNTS_1),
        "2A": (72.0, _COUNTS_2),
        "2B": (72.0, _COUNTS_2),
        "3A": (144.0, _COUNTS_3),
    }
)
#: Names of the paper's direct-tension specimens (Table 1): 1A–1D, 2A–2B, 3A.
PAPER_SPECIMENS: tuple[str, ...] = tuple(TABLE_1)

# --- the strut model --------------------------------------------------------------------
#: Influence-zone factor β: particles i, j are joined where L < β (r_i + r_j) (dimensionless).
BETA = 1.65
#: Particle-segment factor γ: the segment inside particle i is L_i = γ r_i (dimensionless).
GAMMA = 0.9

# --- the matrix -------------------------------------------------------------------------
#: Fracture energy of the matrix, N/mm (property sets 1 and 2; the direct-tension study).
G_F = 0.024
#: Tensile strength of the matrix, MPa (property sets 1 and 3; the direct-tension study).
F_T = 3.0
#: Young's modulus of the matrix, MPa, and that of the aggregate over it (E_a = 6 E_m).
E_M = 30000.0
AGGREGATE_TO_MATRIX = 6.0
#: The beams' matrix property sets 1, 2, 3: (G_f in N/mm, f_t in MPa).
PROPERTY_SETS: Mapping[int, tuple[float, float]] = MappingProxyType(
    {1: (0.024, 3.0), 2: (0.024, 1.5), 3: (0.24, 3.0)}
)

# --- the direct-tension study -----------------------------------------------------------
#: The paper's numbers of the direct-tension study: E (MPa), ν, the elastic measurement's
#: σ_x (MPa), ε_x and ε_y (dimensionless) and ν of a regular lattice (1/3).
TENSION_RESULTS: Mapping[str, float] = MappingProxyType(
    {
        "E": 33800.0,
        "nu": 0.37,
        "sigma_x": 0.39,
        "eps_x": 0.1154e-4,
        "eps_y": -0.4234e-5,
        "nu_lattice": 1.0 / 3.0,
    }
)
#: Strain of the paper's elastic measurement: u = 0.004 mm over L = 384 mm (specimen 3A).
ELASTIC_STRAIN = 0.004 / 384.0
#: Specimens of Table 1 with the seed used for each: the full study and the quick one.
PAPER_RUNS: tuple[tuple[str, int], ...] = (
    ("1A", 0),
    ("1B", 1),
    ("1C", 2),
    ("1D", 3),
    ("2A", 0),
    ("2B", 1),
    ("3A", 0),
)
QUICK_RUNS: tuple[tuple[str, int], ...] = (("1A", 0), ("1B", 1), ("2A", 0), ("3A", 0))
#: One specimen of each depth (36, 72, 144 mm): the sizes of a direct-tension size effect study.
SIZE_EFFECT_SPECIMENS: tuple[str, ...] = ("1A", "2A", "3A")

# --- the notched three-point-bend beams -------------------------------------------------
#: The beams' depths, mm.
PAPER_DEPTHS: tuple[float, ...] = (36.0, 72.0, 144.0)
#: Span over depth S/d and notch depth over depth a₀/d of every beam (dimensionless).
SPAN_TO_DEPTH = 8.0 / 3.0
NOTCH_RATIO = 1.0 / 6.0
#: g(a₀/d) and g′(a₀/d) of Eqs. 11-12 as printed for those beams (dimensionless).
G_FACTOR = 6.07
G_PRIME_FACTOR = 35.2
#: Table 2 for the property sets 1, 2, 3: G_f in N/mm, c_f in mm.
TABLE_2: Mapping[int, Mapping[str, float]] = MappingProxyType(
    {
        1: MappingProxyType({"G_f": 0.0165, "c_f": 3.5}),
        2: MappingProxyType({"G_f": 0.0068, "c_f": 4.2}),
        3: MappingProxyType({"G_f": 0.0312, "c_f": 5.9}),
    }
)
#: The experiments of Table 2 (Bažant & Kazemi 1988): G_f in N/mm, c_f in mm.
EXPERIMENTS: Mapping[str, Mapping[str, float]] = MappingProxyType(
    {
        "mortar": MappingProxyType({"G_f": 0.020, "c_f": 1.9}),
        "concrete": MappingProxyType({"G_f": 0.037, "c_f": 13.5}),
    }
)
#: Seeds of the bending study for each depth and property set, full and quick.
PAPER_SEEDS: tuple[int, ...] = (0, 1, 2, 3, 4)
QUICK_SEEDS: tuple[int, ...] = (0, 1)

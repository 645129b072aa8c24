"""The runs whose numbers must stay bit for bit the same, as command lines of ``partfrac``.

Each :class:`Case` is one ``partfrac`` command (``--out DIR --no-vtk --quiet`` added: the
ParaView files are output only, no number of ``curve.csv``, ``summary.json`` or
``history.h5`` depends on them). Inputs that a case reads (a run file, a fixed particle
file) are made in a folder ``files`` beforehand by :func:`write_run_files` and the case's
``prepare`` commands.

:data:`GOLDEN` are the small cases kept as golden files per linear-solver backend
(``tests/regression/test_golden.py``); :data:`ALL` adds the cases that only
``benchmarks/byte_identity.py`` runs, between two revisions.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

#: A 56 × 22 × 22 mm prism of 219 spheres of 8, 5 and 3 mm, packed with seed 0: the small
#: 3D tension case (1012 struts, 323 steps, about 3 s).
PRISM_RUN_FILE = """\
[run]
command = "tension"

[specimen]
dim = 3
seed = 0
depth = 22.0
length = 56.0
diameters = [8.0, 5.0, 3.0]
fractions = [0.25, 0.1, 0.08]
"""


@dataclass(frozen=True)
class Case:
    """One run: ``args`` of ``partfrac`` (``{files}`` stands for the inputs' folder).

    ``prepare`` are ``partfrac`` commands that make the case's inputs in ``{files}`` (run
    once, by one revision, so that both revisions read the same file); ``heavy`` cases take
    minutes."""

    name: str
    args: tuple[str, ...]
    prepare: tuple[tuple[str, ...], ...] = ()
    heavy: bool = False

    def argv(self, out: Path, files: Path) -> list[str]:
        """The command line of the run writing into ``out``."""
        args = [a.format(files=files) for a in self.args]
        return [*args, "--out", str(out), "--no-vtk", "--quiet"]

    def prepare_argv(self, files: Path) -> list[list[str]]:
        """The command lines that make the case's inputs."""
        return [[a.format(files=files) for a in cmd] for cmd in self.prepare]


def write_run_files(files: Path) -> None:
    """Write the run files the cases read into ``files``."""
    files.mkdir(parents=True, exist_ok=True)
    (files / "prism.toml").write_text(PRISM_RUN_FILE, encoding="utf-8")


def _tension(specimen: str, seed: int, heavy: bool = False) -> Case:
    args = ("tension", "--specimen", specimen, "--seed", str(seed))
    return Case(f"tension-{specimen}-s{seed}", args, heavy=heavy)


#: The golden cases: 2D 1A seed 0 in tension, the d = 36 mm beam (2D, property set 1), the
#: 3D prism of :data:`PRISM_RUN_FILE`.
GOLDEN = (
    _tension("1A", 0),
    Case("bend-d36", ("bend", "--depth", "36")),
    Case("prism3d", ("run", "{files}/prism.toml")),
)

#: Every case of the byte-identity check: the golden ones, 1A and 2A seeds 0-2, runs on
#: fixed particle files (2D: ``generate`` 1A seed 3; 3D: the prism's packing written by its
#: run), then the heavy ones: 3A seeds 0-2, the d = 72 mm beam, 3D 1A.
ALL = (
    *GOLDEN,
    _tension("1A", 1),
    _tension("1A", 2),
    _tension("2A", 0),
    _tension("2A", 1),
    _tension("2A", 2),
    Case(
        "particles-2d",
        ("tension", "--particles", "{files}/particles_1A_s3.csv"),
        prepare=(
            ("generate", "--specimen", "1A", "--seed", "3", "--out", "{files}/particles_1A_s3.csv"),
        ),
    ),
    Case(
        "particles-3d",
        ("tension", "--dim", "3", "--particles", "{files}/prism/particles.csv"),
        prepare=(("run", "{files}/prism.toml", "--out", "{files}/prism", "--no-vtk", "--quiet"),),
    ),
    _tension("3A", 0, heavy=True),
    _tension("3A", 1, heavy=True),
    _tension("3A", 2, heavy=True),
    Case("bend-d72", ("bend", "--depth", "72"), heavy=True),
    Case("tension3d-1A", ("tension", "--dim", "3", "--specimen", "1A"), heavy=True),
)

#: The cases of ``byte_identity.py --quick``: the golden ones and the fixed particle files.
QUICK = (*GOLDEN, *(c for c in ALL if c.name.startswith("particles-")))

#: Linear-solver backends: ``cholmod`` with the ``fast`` extra (scikit-sparse and numba),
#: ``superlu`` without it. They differ from each other in the last digits.
BACKENDS = ("cholmod", "superlu")

#: ``sitecustomize.py`` that makes a process run as without the ``fast`` extra: the modules
#: of scikit-sparse and numba are marked absent (``import`` raises ImportError,
#: ``importlib.util.find_spec`` answers None), so partfrac falls back to SuperLU and numpy.
WITHOUT_FAST = """\
import sys

sys.modules.update({"sksparse": None, "numba": None})
"""


def without_fast_dir(folder: Path) -> Path:
    """A folder holding the :data:`WITHOUT_FAST` ``sitecustomize.py``: put it on
    ``PYTHONPATH`` (after the source) to run a process on the SuperLU backend."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "sitecustomize.py").write_text(WITHOUT_FAST, encoding="utf-8")
    return folder

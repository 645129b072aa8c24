"""Byte identity of two revisions: the same runs give the same bits, per linear-solver backend.

Every computed number must be bit for bit what it was, for each backend (CHOLMOD with the
``fast`` extra, SuperLU without it: the two differ from each other in the last digits). This
script checks it between two git revisions of this repository (default ``HEAD~1`` and the
working tree): it checks each revision out in a temporary worktree
(``git worktree add --detach``; the working tree is used as it is), runs the cases of
``tests/regression/golden_cases.py`` in each with ``PYTHONPATH=<tree>/src python -m partfrac
...``, and compares, case by case and backend by backend (``tests/regression/golden_data.py``
says how, by meaning):

* ``curve.csv``: the bytes;
* ``summary.json``: every value of the first revision's, except the wall times, versions,
  paths and timestamps of ``golden_data.SUMMARY_IGNORED`` (keys new in the second revision
  are not differences; keys it lost are);
* ``history.h5``: the arrays read by each revision's own ``read_history`` (step columns,
  state changes, every snapshot, particles, network), every numeric dataset and attribute
  the two files have in common through h5py (values compared exactly; an integer count
  stored as a float in one file is the same number), and the summary stored in the file.

Backends. ``cholmod``: the environment as it is (scikit-sparse and numba installed; the
driver's ``factorization = "auto"`` then picks CHOLMOD). ``superlu``: the same interpreter
with a ``sitecustomize.py`` on ``PYTHONPATH`` that marks scikit-sparse and numba absent
(``golden_cases.WITHOUT_FAST``), so partfrac runs exactly as without the ``fast`` extra.
Before the runs a probe in each tree checks that partfrac is imported from that tree and
that each backend is the one asked for; where scikit-sparse is not installed the ``cholmod``
rows are skipped (and said so).

The cases (``golden_cases.ALL``): tension 1A, 2A and 3A seeds 0-2, the d = 36 and d = 72 mm
beams, a 3D prism of 219 spheres (a run file) and 3D 1A, and runs on fixed particle files
(a 2D file made once by ``partfrac generate`` and the prism's packing, both made by the first
revision and read by both). ``--quick`` runs only the small ones (1A seed 0, d = 36, the
prism, the two particle files: about a minute); 3A, d = 72 and 3D 1A are heavy (minutes each,
run by default, skipped by ``--no-heavy``). The runs go one after the other, with one BLAS
and OpenMP thread (the drivers use one anyway), so the script takes one core.

It prints one row per case and backend (curve bytes equal, summary equal, history equal, how
many summary values and history arrays were compared, the first difference) and exits 1 on
any difference or failed run, 0 when everything compared is the same.

Run::

    python benchmarks/byte_identity.py --quick                # HEAD~1 against the working tree
    python benchmarks/byte_identity.py main~1 main --quick
    python benchmarks/byte_identity.py HEAD --cases 'tension-2A-*' --backends superlu
    python benchmarks/byte_identity.py --keep /tmp/bytes     # keep every run's files

A change that alters results on purpose says so and why in its commit message, and
regenerates the golden files of ``tests/regression/test_golden.py`` in the same commit.
"""

from __future__ import annotations

import argparse
import fnmatch
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

HERE = Path(__file__).resolve()
REPO = HERE.parent.parent
REGRESSION = REPO / "tests" / "regression"
sys.path.insert(0, str(REGRESSION))

import golden_cases  # noqa: E402  (tests/regression, beside the golden test)
import golden_data  # noqa: E402

#: The keys of summary.json that are not compared (at any depth): wall times, versions, paths,
#: timestamps (``wall_time_s``, ``attempt_wall_time_s``, ``runs_wall_time_s``,
#: ``cpu_time_s``, ``partfrac_version``, ``version``, ``particles_file``, ``out``, ``dir``,
#: ``output_dir``, ``path``, ``timestamp``, ``started_at``, ``finished_at``, ``date``,
#: ``host``, ``hostname``), kept in one place for this script and the golden test.
SUMMARY_IGNORED = golden_data.SUMMARY_IGNORED

#: The name of the working tree among the revisions.
WORKTREE = "worktree"

PROBE = """\
import sys
import partfrac
try:
    import sksparse.cholmod  # noqa: F401
    backend = "cholmod"
except ImportError:
    backend = "superlu"
print(partfrac.__file__)
print(backend)
"""


@dataclass
class Tree:
    """One revision checked out: ``label`` (as given), ``commit``, its folder ``path``."""

    label: str
    commit: str
    path: Path
    temporary: bool


@dataclass
class Run:
    """One case run by one tree on one backend."""

    out: Path
    returncode: int = 0
    seconds: float = 0.0
    error: str = ""
    dump: Path | None = None


@dataclass
class Row:
    case: str
    backend: str
    curve: str = "-"
    summary: str = "-"
    history: str = "-"
    first: str = ""
    compared: str = ""
    seconds: tuple[float, float] = (0.0, 0.0)
    differences: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return (self.curve, self.summary, self.history) == ("same", "same", "same")


def _git(*args: str, check: bool = True) -> str:
    done = subprocess.run(
        ["git", "-C", str(REPO), *args], capture_output=True, text=True, check=False
    )
    if check and done.returncode != 0:
        raise SystemExit(f"byte_identity: git {' '.join(args)}: {done.stderr.strip()}")
    return done.stdout.strip()


def checkout(label: str, work: Path) -> Tree:
    """The revision ``label`` in a temporary worktree under ``work`` (``worktree``: this
    repository's working tree, as it is)."""
    if label == WORKTREE:
        head = _git("rev-parse", "--short", "HEAD")
        dirty = " + uncommitted changes" if _git("status", "--porcelain") else ""
        return Tree(label, f"{head}{dirty}", REPO, temporary=False)
    commit = _git("rev-parse", "--verify", "--quiet", f"{label}^{{commit}}")
    path = work / f"tree-{commit[:12]}"
    if not path.exists():
        _git("worktree", "add", "--detach", "-q", str(path), commit)
    return Tree(label, commit[:12], path, temporary=True)


def environment(tree: Tree, backend: str, no_fast: Path) -> dict[str, str]:
    """The environment of a run of ``tree`` on ``backend``."""
    env = dict(os.environ)
    paths = [str(tree.path / "src")]
    if backend == "superlu":
        paths.append(str(no_fast))
    env["PYTHONPATH"] = os.pathsep.join(paths)
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    env.setdefault("OMP_NUM_THREADS", "1")
    return env


def probe(tree: Tree, backend: str, no_fast: Path) -> str:
    """The backend a run of ``tree`` gets with the environment of ``backend``; exits if
    partfrac is not imported from ``tree``."""
    done = subprocess.run(
        [sys.executable, "-c", PROBE],
        env=environment(tree, backend, no_fast),
        capture_output=True,
        text=True,
        check=False,
        cwd=tree.path,
    )
    if done.returncode != 0:
        raise SystemExit(f"byte_identity: partfrac of {tree.label} does not import:\n{done.stderr}")
    where, got = done.stdout.split()
    if not Path(where).resolve().is_relative_to((tree.path / "src").resolve()):
        raise SystemExit(f"byte_identity: {tree.label}: partfrac imported from {where}")
    return got


def partfrac(tree: Tree, backend: str, no_fast: Path, argv: list[str], log: Path) -> Run:
    """Run ``python -m partfrac ARGV`` of ``tree`` on ``backend``, its output in ``log``."""
    log.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    with open(log, "w", encoding="utf-8") as fh:
        done = subprocess.run(
            [sys.executable, "-m", "partfrac", *argv],
            env=environment(tree, backend, no_fast),
            stdout=fh,
            stderr=subprocess.STDOUT,
            check=False,
            cwd=log.parent,
        )
    seconds = time.perf_counter() - t0
    text = log.read_text(encoding="utf-8", errors="replace").strip().splitlines()
    error = text[-1] if done.returncode != 0 and text else ""
    return Run(log.parent, done.returncode, seconds, error)


def dump_history(tree: Tree, run: Run) -> None:
    """Read the run's ``history.h5`` with the tree's own ``read_history`` (and h5py) into
    ``history_arrays.npz`` beside it."""
    out = run.out / "history_arrays.npz"
    done = subprocess.run(
        [
            sys.executable,
            str(REGRESSION / "golden_data.py"),
            "dump",
            str(run.out / "history.h5"),
            str(out),
        ],
        env={**os.environ, "PYTHONPATH": str(tree.path / "src")},
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0:
        lines = done.stderr.strip().splitlines()
        run.error = f"history.h5 unreadable: {lines[-1] if lines else done.returncode}"
    else:
        run.dump = out


def compare(case: str, backend: str, a: Run, b: Run) -> Row:
    """The row of one case and backend: ``b`` against the reference ``a``."""
    import json

    row = Row(case, backend, seconds=(a.seconds, b.seconds))
    if a.returncode or b.returncode:
        row.curve = row.summary = row.history = "FAIL"
        row.first = f"run failed: rc {a.returncode} / {b.returncode}: {a.error or b.error}"
        row.differences = [row.first]
        return row
    diffs: list[str] = []
    curve = golden_data.bytes_difference(
        (a.out / "curve.csv").read_bytes(), (b.out / "curve.csv").read_bytes()
    )
    row.curve = "DIFF" if curve else "same"
    diffs += [curve] if curve else []
    sa = json.loads((a.out / "summary.json").read_text(encoding="utf-8"))
    sb = json.loads((b.out / "summary.json").read_text(encoding="utf-8"))
    sd = golden_data.summary_differences(sa, sb)
    row.summary = "DIFF" if sd else "same"
    diffs += sd
    if a.dump is None or b.dump is None:
        row.history = "FAIL"
        diffs.append(a.error or b.error)
    else:
        arrays_a, stored_a = golden_data.load_dump(a.dump)
        arrays_b, stored_b = golden_data.load_dump(b.dump)
        hd = golden_data.history_differences(arrays_a, arrays_b)
        common = sum(k in arrays_b for k in arrays_a)
        hd += [f"history.h5 {d}" for d in golden_data.summary_differences(stored_a, stored_b)]
        row.history = "DIFF" if hd else "same"
        diffs += hd
        row.compared = f"{len(golden_data.summary_leaves(sa))} / {common}"
    row.differences = diffs
    row.first = golden_data.first(diffs)
    return row


def print_table(rows: list[Row], trees: tuple[Tree, Tree]) -> None:
    a, b = trees
    print(f"\nA = {a.label} ({a.commit})   B = {b.label} ({b.commit})")
    head = (
        "case",
        "backend",
        "curve bytes",
        "summary",
        "history",
        "values",
        "s (A / B)",
        "first difference",
    )
    widths = (16, 8, 11, 8, 8, 9, 13, 0)
    print("  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True)).rstrip())
    for r in rows:
        cells = (
            r.case,
            r.backend,
            r.curve,
            r.summary,
            r.history,
            r.compared,
            f"{r.seconds[0]:.1f} / {r.seconds[1]:.1f}",
            r.first if len(r.first) <= 120 else r.first[:117] + "...",
        )
        print("  ".join(c.ljust(w) for c, w in zip(cells, widths, strict=True)).rstrip())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "revisions",
        nargs="*",
        metavar="REV",
        help=f"the two revisions A B (default HEAD~1 {WORKTREE}; one: REV {WORKTREE}); "
        f"'{WORKTREE}' is this repository's working tree as it is",
    )
    ap.add_argument("--quick", action="store_true", help="only the small cases (about a minute)")
    ap.add_argument("--no-heavy", action="store_true", help="skip 3A, d = 72 and 3D 1A")
    ap.add_argument("--cases", nargs="+", metavar="GLOB", help="only the cases matching these")
    ap.add_argument(
        "--backends", nargs="+", choices=golden_cases.BACKENDS, default=list(golden_cases.BACKENDS)
    )
    ap.add_argument("--keep", type=Path, help="write the runs here and keep them")
    ap.add_argument("--list", action="store_true", help="list the cases and exit")
    args = ap.parse_args(argv)

    revs = list(args.revisions)
    if len(revs) > 2:
        ap.error(f"at most two revisions, got {len(revs)}")
    if len(revs) < 2:
        revs = [revs[0] if revs else "HEAD~1", WORKTREE]

    cases = list(golden_cases.QUICK if args.quick else golden_cases.ALL)
    if args.no_heavy:
        cases = [c for c in cases if not c.heavy]
    if args.cases:
        cases = [c for c in cases if any(fnmatch.fnmatch(c.name, g) for g in args.cases)]
    if args.list:
        for c in golden_cases.ALL:
            tags = [t for t, on in (("quick", c in golden_cases.QUICK), ("heavy", c.heavy)) if on]
            print(f"{c.name:16s} partfrac {' '.join(c.args)}  {' '.join(tags)}")
        print(f"summary.json keys not compared: {', '.join(sorted(SUMMARY_IGNORED))}")
        return 0
    if not cases:
        ap.error("no case selected")

    work_parent = args.keep or Path(tempfile.mkdtemp(prefix="byte_identity-"))
    work_parent.mkdir(parents=True, exist_ok=True)
    work = work_parent.resolve()
    trees: list[Tree] = []
    try:
        for r in revs:
            trees.append(checkout(r, work))
        a, b = trees
        no_fast = golden_cases.without_fast_dir(work / "without-fast")
        backends = []
        for backend in args.backends:
            got = {probe(t, backend, no_fast) for t in trees}
            if got == {backend}:
                backends.append(backend)
            else:
                print(
                    f"byte_identity: backend {backend} is not available here (runs get "
                    f"{', '.join(sorted(got))}): its rows are skipped"
                )
        files = work / "files"
        golden_cases.write_run_files(files)
        for case in cases:  # the inputs, made once by A (the packing needs no backend)
            for i, cmd in enumerate(case.prepare_argv(files)):
                made = partfrac(
                    a,
                    backends[0] if backends else "superlu",
                    no_fast,
                    cmd,
                    work / "prepare" / case.name / f"{i}.log",
                )
                if made.returncode:
                    raise SystemExit(f"byte_identity: preparing {case.name} failed: {made.error}")
        rows: list[Row] = []
        for backend in backends:
            for case in cases:
                runs = []
                for side, tree in (("A", a), ("B", b)):
                    out = work / "runs" / side / backend / case.name
                    if out.exists():
                        shutil.rmtree(out)
                    log = out.parent / f"{case.name}.log"
                    run = partfrac(tree, backend, no_fast, case.argv(out, files), log)
                    run.out = out
                    if run.returncode == 0:
                        dump_history(tree, run)
                    runs.append(run)
                row = compare(case.name, backend, *runs)
                rows.append(row)
                status = "same" if row.ok else row.first
                print(f"  {case.name:16s} {backend:8s} {status}", flush=True)
        print_table(rows, (a, b))
        bad = [r for r in rows if not r.ok]
        if bad:
            print(f"\n{len(bad)} of {len(rows)} rows differ; every difference of the first:")
            for d in bad[0].differences[:40]:
                print(f"  {d}")
            return 1
        if not rows:
            print("nothing was compared")
            return 1
        print(f"\nall {len(rows)} rows the same bits")
        return 0
    finally:
        for t in trees:
            if t.temporary:
                _git("worktree", "remove", "--force", str(t.path), check=False)
        _git("worktree", "prune", check=False)
        if args.keep is None:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())

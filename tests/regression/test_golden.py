"""Golden regression: the small cases give the same bits as the files kept, per backend.

Every computed number of partfrac is to stay bit for bit what it is: the bytes of
``curve.csv``, the numbers of ``summary.json`` and of ``history.h5``. Three small runs
(``golden_cases.GOLDEN``: 2D 1A seed 0 in tension, the d = 36 mm beam, a 3D prism of 219
spheres) are kept under ``golden/<backend>/<case>/``:

``curve.csv``
    the file as written, compared byte for byte;
``summary.json``
    the summary without wall times, versions, paths and timestamps
    (``golden_data.SUMMARY_IGNORED``), compared value by value (new keys may be added);
``history.npz``
    the numbers of ``history.h5`` by meaning (``golden_data``): the state changes and the
    last snapshot whole, and the SHA-256 digest of every other array (step columns, every
    snapshot, particles, network, and each numeric dataset and attribute of the file through
    h5py) in ``__digests__`` (JSON: each digest and the arrays that have it; 64 bits of
    SHA-256 of the values as float64). The arrays read by ``read_history`` must all be there; the
    h5py ones are compared where the file still has them, so a change of the file's layout
    alone (group names, integer or float storage of counts, added checksums) is no
    difference.

Beside them, ``golden/<backend>/environment.json`` records what the last bits may also depend
on (library versions, the BLAS libraries and the kernels OpenBLAS chose for the CPU); a
failing case names what differs from it here.

The two linear-solver backends differ from each other in the last digits, so each has its
own files: ``cholmod`` (the ``fast`` extra installed: scikit-sparse, numba) and ``superlu``
(without it). The backend in use is the one the code chooses
(``partfrac.solvers.linear.cholmod_available``); its cases run in this process through the
command line (``partfrac.cli.main``). Where CHOLMOD is in use the ``superlu`` cases run too,
in a subprocess in which scikit-sparse and numba are marked absent
(``golden_cases.WITHOUT_FAST``); where it is not installed the ``cholmod`` cases cannot run
and are skipped. The backend in use without golden files fails (the other one without them
is skipped).

Regenerate the files (both backends, where CHOLMOD is installed) with::

    PYTHONPATH=src python tests/regression/test_golden.py --regenerate

(``--backends superlu`` for one; it prints which files changed). A change that alters results
on purpose regenerates these files in the same commit and says why in its message. The same
runs between two revisions, with the heavy cases: ``benchmarks/byte_identity.py``.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

import golden_cases  # noqa: E402
import golden_data  # noqa: E402
from golden_cases import Case  # noqa: E402

GOLDEN = Path(__file__).resolve().parent / "golden"
REGENERATE = "PYTHONPATH=src python tests/regression/test_golden.py --regenerate"


def backend_in_use() -> str:
    """The backend the code runs on here: ``cholmod`` where scikit-sparse imports."""
    from partfrac.solvers.linear import cholmod_available

    return "cholmod" if cholmod_available() else "superlu"


def runnable(backend: str) -> bool:
    """Whether ``backend``'s cases can run here (SuperLU always can)."""
    return backend == "superlu" or backend_in_use() == "cholmod"


def _src() -> str:
    import partfrac

    return str(Path(partfrac.__file__).resolve().parent.parent)


def subprocess_env(backend: str, files: Path) -> dict[str, str]:
    """The environment of a subprocess on ``backend``: this partfrac's source first, and for
    ``superlu`` the folder that marks scikit-sparse and numba absent."""
    paths = [_src()]
    if backend == "superlu":
        paths.append(str(golden_cases.without_fast_dir(files / "without-fast")))
    paths += [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    return {**os.environ, "PYTHONPATH": os.pathsep.join(paths)}


def run_case(case: Case, backend: str, out: Path, files: Path) -> None:
    """Run ``case`` on ``backend`` into ``out``: in this process on the backend in use, in a
    subprocess without the ``fast`` extra for ``superlu`` where CHOLMOD is in use."""
    from partfrac.cli import main

    golden_cases.write_run_files(files)
    argv = case.argv(out, files)
    if backend == backend_in_use():
        code = main(argv)
        assert code == 0, f"partfrac {' '.join(argv)} exited {code}"
        return
    assert backend == "superlu", f"the {backend} backend cannot run here"
    done = subprocess.run(
        [sys.executable, "-m", "partfrac", *argv],
        env=subprocess_env(backend, files),
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, f"partfrac {' '.join(argv)}:\n{done.stdout}\n{done.stderr}"


#: Prints, as JSON, what the last bits of a run may depend on besides partfrac: the versions
#: of the numerical libraries and the BLAS libraries loaded (with the kernels OpenBLAS chose
#: for this CPU), once CHOLMOD (where installed) and SuperLU are loaded.
ENVIRONMENT_PROBE = """\
import json, platform
from importlib.metadata import PackageNotFoundError, version
from importlib.util import find_spec
import numpy, scipy.sparse.linalg
from threadpoolctl import threadpool_info
from partfrac.solvers.linear import cholmod_available
cholmod_available()
def v(name, module):
    try:
        return version(name) if find_spec(module) is not None else None
    except PackageNotFoundError:
        return None
cpu = ""
try:
    with open("/proc/cpuinfo") as fh:
        cpu = next((l.split(":", 1)[1].strip() for l in fh if l.startswith("model name")), "")
except OSError:
    pass
print(json.dumps({
    "python": platform.python_version(),
    "machine": platform.machine(),
    "cpu": cpu,
    "packages": {
        n: v(n, m)
        for n, m in (("numpy", "numpy"), ("scipy", "scipy"), ("h5py", "h5py"),
                     ("scikit-sparse", "sksparse"), ("numba", "numba"))
    },
    "cholmod": cholmod_available(),
    "blas": sorted(
        f"{i.get('internal_api')} {i.get('version')} {i.get('architecture')} {i.get('prefix')}"
        for i in threadpool_info() if i.get("user_api") == "blas"
    ),
}, indent=2, sort_keys=True))
"""


def environment(backend: str, files: Path) -> dict[str, object]:
    """:data:`ENVIRONMENT_PROBE` of a process on ``backend``."""
    done = subprocess.run(
        [sys.executable, "-c", ENVIRONMENT_PROBE],
        env=subprocess_env(backend, files),
        capture_output=True,
        text=True,
        check=True,
    )
    info: dict[str, object] = json.loads(done.stdout)
    return info


def environment_note(backend: str, files: Path, path: Path | None = None) -> str:
    """How this environment differs from the one the golden files of ``backend`` were
    written in (``path``, default their ``environment.json``; "" if the same or not
    recorded)."""
    path = GOLDEN / backend / "environment.json" if path is None else path
    if not path.is_file():
        return ""
    then = json.loads(path.read_text(encoding="utf-8"))
    now = environment(backend, files)
    changed = [f"{k}: {then.get(k)!r} -> {now.get(k)!r}" for k in then if then[k] != now.get(k)]
    if not changed:
        return ""
    return (
        "\nThe golden files were written in another environment (another BLAS, CPU or "
        "library version can change the last bits):\n  " + "\n  ".join(changed)
    )


def kept_whole(arrays: dict[str, np.ndarray]) -> set[str]:
    """The keys of a golden ``history.npz`` kept as arrays (the rest as digests): the state
    changes and every field of the last snapshot."""
    steps = {int(k.split("/")[2]) for k in arrays if k.startswith("read/snapshots/")}
    last = f"read/snapshots/{max(steps)}/" if steps else "-"
    return {k for k in arrays if k.startswith(("read/state_changes/", last))}


def write_golden(out: Path, folder: Path) -> None:
    """Write the golden files of the run in ``out`` into ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(out / "curve.csv", folder / "curve.csv")
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    text = json.dumps(golden_data.compared_summary(summary), indent=2) + "\n"
    (folder / "summary.json").write_text(text, encoding="utf-8")
    arrays = golden_data.all_history_arrays(out / "history.h5")
    whole = kept_whole(arrays)
    keys: dict[str, list[str]] = {}  # digest -> the arrays that have it (many are equal)
    for k in sorted(set(arrays) - whole):
        keys.setdefault(golden_data.digest(arrays[k]), []).append(k)
    kept = {k: arrays[k] for k in sorted(whole)}
    kept["__digests__"] = golden_data.text_array(json.dumps(keys, indent=0, sort_keys=True))
    np.savez_compressed(folder / "history.npz", **kept)  # type: ignore[arg-type]


@dataclass
class RunNumbers:
    """What a run's files hold that is compared: ``curve.csv``'s bytes, ``summary.json``,
    the arrays of ``history.h5`` (:func:`golden_data.all_history_arrays`) and the summary
    stored in it."""

    curve: bytes
    summary: dict[str, Any]
    arrays: dict[str, np.ndarray]
    stored_summary: dict[str, Any]


def run_numbers(out: Path) -> RunNumbers:
    """The :class:`RunNumbers` of the run written in ``out``."""
    history = out / "history.h5"
    return RunNumbers(
        curve=(out / "curve.csv").read_bytes(),
        summary=json.loads((out / "summary.json").read_text(encoding="utf-8")),
        arrays=golden_data.all_history_arrays(history),
        stored_summary=golden_data.history_summary(history),
    )


def golden_differences(folder: Path, run: RunNumbers) -> list[str]:
    """The differences of ``run`` from the golden files in ``folder``."""
    diffs = []
    curve = golden_data.bytes_difference((folder / "curve.csv").read_bytes(), run.curve)
    diffs += [curve] if curve else []
    golden = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    diffs += golden_data.summary_differences(golden, run.summary)
    with np.load(folder / "history.npz", allow_pickle=False) as z:
        keys = json.loads(golden_data.array_text(z["__digests__"]))
        digests = {k: d for d, ks in keys.items() for k in ks}
        whole = {k: z[k] for k in z.files if k != "__digests__"}
    diffs += golden_data.history_differences(whole, run.arrays, digests)
    stored = golden_data.summary_differences(golden, run.stored_summary)
    diffs += [f"history.h5 {d}" for d in stored]
    return diffs


@pytest.mark.parametrize("backend", golden_cases.BACKENDS)
@pytest.mark.parametrize("case", golden_cases.GOLDEN, ids=lambda c: c.name)
def test_golden(case: Case, backend: str, tmp_path: Path) -> None:
    if not runnable(backend):
        pytest.skip(f"scikit-sparse is not installed: the {backend} backend cannot run here")
    folder = GOLDEN / backend / case.name
    if not (folder / "history.npz").is_file():
        message = f"no golden files in {folder}: write them with {REGENERATE}"
        if backend != backend_in_use():  # only the backend the code runs on must have them
            pytest.skip(message)
        pytest.fail(message)
    out = tmp_path / "run"
    run_case(case, backend, out, tmp_path / "files")
    diffs = golden_differences(folder, run_numbers(out))
    assert not diffs, (
        f"{case.name} on {backend} differs from its golden files ({len(diffs)} differences; "
        f"if on purpose, regenerate them with {REGENERATE} and say why):\n"
        + "\n".join(diffs[:30])
        + environment_note(backend, tmp_path / "files")
    )


# --------------------------------------------------------------------------- the comparison


@pytest.fixture(scope="module")
def run_1a(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, RunNumbers]:
    """Golden files of 1A seed 0 written now, and the numbers of the run they were made of."""
    out = tmp_path_factory.mktemp("golden") / "run"
    tmp = out.parent
    run_case(golden_cases.GOLDEN[0], backend_in_use(), out, tmp / "files")
    write_golden(out, tmp / "golden")
    return tmp / "golden", run_numbers(out)


def _copy(run: RunNumbers) -> RunNumbers:
    return RunNumbers(
        run.curve,
        copy.deepcopy(run.summary),
        {k: v.copy() for k, v in run.arrays.items()},
        copy.deepcopy(run.stored_summary),
    )


def test_a_changed_last_bit_is_a_difference(run_1a: tuple[Path, RunNumbers]) -> None:
    """One ulp in a snapshot field (kept as a digest), in curve.csv or in the summary is
    found, and so is one in an array kept whole, with its place."""
    golden, run = run_1a
    assert golden_differences(golden, run) == []
    other = _copy(run)
    key = sorted(k for k in run.arrays if k.startswith("read/snapshots/") and "kappa" in k)[3]
    same = [
        k
        for k, v in run.arrays.items()
        if golden_data.digest(v) == golden_data.digest(run.arrays[key])
    ]
    for k in same:  # the field read through read_history and the dataset it was read from
        i = int(np.flatnonzero(other.arrays[k])[0])
        other.arrays[k].flat[i] = np.nextafter(other.arrays[k].flat[i], np.inf)
    diffs = golden_differences(golden, other)
    assert f"{key}: digest differs" in diffs, diffs
    assert any(k.startswith("h5/") and f"{k}: digest differs" in diffs for k in same), diffs

    other = _copy(run)
    other.summary["peak_load"] = float(np.nextafter(run.summary["peak_load"], 0.0))
    other.curve = run.curve[:-2] + bytes([run.curve[-2] ^ 1]) + run.curve[-1:]
    changes = other.arrays["read/state_changes/step"]
    changes[-1] += 1
    diffs = golden_differences(golden, other)
    assert diffs[0].startswith("curve.csv line"), diffs
    assert any(d.startswith("summary peak_load:") for d in diffs), diffs
    n = changes.size
    assert (
        f"read/state_changes/step[{n - 1}]: {changes[-1] - 1} -> {changes[-1]} (1 of {n} differ)"
        in diffs
    )


def test_a_new_layout_of_the_same_numbers_is_no_difference(
    run_1a: tuple[Path, RunNumbers],
) -> None:
    """Snapshot groups renamed, counts stored as integers (or floats), checksums and summary
    keys added, wall time changed: the same numbers, no difference."""
    golden, run = run_1a
    other = _copy(run)
    for key in [k for k in other.arrays if k.startswith("h5/snapshots/")]:
        parts = re.match(r"([^/@]*)(.*)", key.removeprefix("h5/snapshots/"))
        assert parts is not None
        name, rest = parts.groups()
        other.arrays[f"h5/snapshots/renamed-{name}{rest}"] = other.arrays.pop(key)
    counts = [k for k in other.arrays if k.startswith(("h5/steps/n_", "read/steps/n_"))]
    assert counts
    for key in counts:  # integers stored as floats, or floats as integers
        kind = other.arrays[key].dtype.kind
        other.arrays[key] = other.arrays[key].astype(np.float64 if kind in "iu" else np.int64)
    other.arrays["h5/checksums/steps"] = np.arange(3, dtype=np.uint64)
    other.summary["wall_time_s"] = run.summary["wall_time_s"] + 1.0
    other.summary["n_steps"] = float(run.summary["n_steps"])
    other.summary["new_number"] = 1.5
    assert golden_differences(golden, other) == []


def test_a_lost_number_is_a_difference(run_1a: tuple[Path, RunNumbers]) -> None:
    """A summary key or an array of read_history that is no longer written is a difference;
    a count that is no longer an integer is one too."""
    golden, run = run_1a
    other = _copy(run)
    del other.summary["dissipated_energy"]
    del other.arrays["read/steps/P"]
    other.arrays["read/steps/n_elastic"] = other.arrays["read/steps/n_elastic"] + 0.5
    diffs = golden_differences(golden, other)
    assert "summary dissipated_energy: missing" in diffs[0], diffs
    assert "read/steps/P: missing" in diffs, diffs
    assert "read/steps/n_elastic: digest differs" in diffs, diffs


def test_the_superlu_subprocess_runs_without_the_fast_extra(tmp_path: Path) -> None:
    """The ``superlu`` subprocess sees neither scikit-sparse nor numba."""
    code = (
        "from importlib.util import find_spec\n"
        "from partfrac.solvers.linear import cholmod_available\n"
        "from partfrac.solvers.fused import available\n"
        "print(cholmod_available(), available(), find_spec('sksparse'))\n"
    )
    env = subprocess_env("superlu", tmp_path)
    done = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    assert (tmp_path / "without-fast" / "sitecustomize.py").is_file()
    assert done.stdout.split() == ["False", "False", "None"], done.stdout


def test_a_failure_names_what_changed_in_the_environment(tmp_path: Path) -> None:
    """The failure message of a golden case says where the environment differs from the
    golden files' (a BLAS or CPU of its own can change the last bits); nothing where not."""
    backend = backend_in_use()
    info = environment(backend, tmp_path)
    path = tmp_path / "environment.json"
    path.write_text(json.dumps(info), encoding="utf-8")
    assert environment_note(backend, tmp_path, path) == ""
    path.write_text(json.dumps({**info, "cpu": "another CPU"}), encoding="utf-8")
    assert f"cpu: 'another CPU' -> {info['cpu']!r}" in environment_note(backend, tmp_path, path)


# --------------------------------------------------------------------------- regeneration


def regenerate(backends: list[str]) -> None:
    """Run the golden cases on ``backends`` and write their files, telling which changed."""
    for backend in backends:
        if not runnable(backend):
            print(f"{backend}: scikit-sparse is not installed here; its files are left as they are")
            continue
        for case in golden_cases.GOLDEN:
            folder = GOLDEN / backend / case.name
            with tempfile.TemporaryDirectory() as tmp:
                out = Path(tmp) / "run"
                run_case(case, backend, out, Path(tmp) / "files")
                before = (
                    golden_differences(folder, run_numbers(out)) if folder.is_dir() else ["new"]
                )
                if folder.is_dir():
                    shutil.rmtree(folder)
                write_golden(out, folder)
            state = golden_data.first(before) if before else "unchanged"
            print(f"{backend:8s} {case.name:16s} {state}")
        with tempfile.TemporaryDirectory() as tmp:
            info = environment(backend, Path(tmp))
        text = json.dumps(info, indent=2, sort_keys=True) + "\n"
        (GOLDEN / backend / "environment.json").write_text(text, encoding="utf-8")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description="write the golden files of the regression test")
    ap.add_argument("--regenerate", action="store_true", required=True)
    ap.add_argument(
        "--backends", nargs="+", choices=golden_cases.BACKENDS, default=list(golden_cases.BACKENDS)
    )
    regenerate(ap.parse_args().backends)

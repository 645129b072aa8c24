"""The output directory of a run: locked while a run writes it, special files and links
refused before the run, the files of another run moved into ``previous/``, inputs never
overwritten, temporary files of a killed write removed, and a write failure reported as
exit code 3 with a run that can still be written by ``partfrac run --resume``.

Everything here uses real things: device nodes and FIFOs (we run as root), symbolic links,
second ``partfrac`` processes, and a write failing with the operating system's ENOSPC.
"""

from __future__ import annotations

import errno
import json
import os
import signal
import socket
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import one_error_line

from partfrac.cli import main
from partfrac.runs.directory import LOCK_FILE, MANIFEST_FILE, RunDirectory, is_temporary

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX special files")

FAST = ["--specimen", "1A", "--quiet"]


def env() -> dict[str, str]:
    """The environment of a child ``partfrac``: this test's ``sys.path`` first, so the child
    imports the same partfrac."""
    e = dict(os.environ)
    e["PYTHONPATH"] = os.pathsep.join([p for p in sys.path if p] + [e.get("PYTHONPATH", "")])
    return e


def partfrac(*argv: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "partfrac", *argv],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=cwd,
        env=env(),
    )


def char_device(path: Path) -> None:
    """A real character device like /dev/null (1, 3)."""
    os.mknod(path, stat.S_IFCHR | 0o600, os.makedev(1, 3))


def no_packing(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make any packing or run fail loudly: the refusal must come before them."""

    def boom(*args: object, **kwargs: object) -> None:
        raise AssertionError("packed or ran before checking the output")

    import partfrac
    import partfrac.geometry
    import partfrac.specimens.bending
    import partfrac.specimens.tension
    import partfrac.studies  # imported first: their own names stay the real functions

    monkeypatch.setattr(partfrac.geometry, "pack_random", boom)
    monkeypatch.setattr(partfrac, "run", boom)
    monkeypatch.setattr(partfrac, "direct_tension", boom)


# ---------------------------------------------------------------------------- special files
@pytest.mark.parametrize("kind", ["device", "fifo"])
def test_generate_refuses_a_device_or_a_fifo_before_packing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, kind: str
) -> None:
    target = tmp_path / "n"
    if kind == "device":
        char_device(target)
    else:
        os.mkfifo(target)
    before = os.lstat(target)
    no_packing(monkeypatch)
    assert main(["generate", "--out", str(target)]) == 2
    line = one_error_line(capsys)
    assert line.startswith("partfrac: error: --out: ") and str(target) in line
    assert ("character device" if kind == "device" else "FIFO") in line
    after = os.lstat(target)
    assert (after.st_ino, after.st_mode, after.st_rdev) == (
        before.st_ino,
        before.st_mode,
        before.st_rdev,
    )


def _fifo(p: Path) -> None:
    os.mkfifo(p)


def _dangling_link(p: Path) -> None:
    p.symlink_to(p.parent / "nowhere")


def _link_out(p: Path) -> None:
    p.symlink_to("/etc/hostname")


def _dir_link(p: Path) -> None:
    (p.parent / "elsewhere").mkdir()
    p.symlink_to(p.parent / "elsewhere")


@pytest.mark.parametrize(
    ("name", "make", "said"),
    [
        ("curve.csv", _dangling_link, "symbolic link"),
        ("summary.json", char_device, "character device"),
        ("history.h5", _fifo, "FIFO"),
        ("vtk", _dir_link, "symbolic link"),
        ("particles.csv", _link_out, "outside the output directory"),
        ("vtk/step_00003.vtu", _fifo, "FIFO"),
        ("config.toml", _fifo, "FIFO"),
    ],
)
def test_tension_refuses_special_outputs_before_the_run(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    name: str,
    make: object,
    said: str,
) -> None:
    out = tmp_path / "run"
    out.mkdir()
    target = out / name
    target.parent.mkdir(exist_ok=True)
    make(target)  # type: ignore[operator]
    no_packing(monkeypatch)
    assert main(["tension", *FAST, "--out", str(out)]) == 2
    line = one_error_line(capsys)
    assert line.startswith("partfrac: error: --out: ") and said in line
    assert name.split("/")[0] in line
    assert os.path.lexists(target)
    assert not (out / LOCK_FILE).exists()


def test_a_special_output_is_refused_without_a_traceback_in_a_subprocess(tmp_path: Path) -> None:
    """A stale link named ``curve.csv`` in the output directory is refused with one line of
    error before the run, not a traceback after the whole run."""
    out = tmp_path / "run"
    out.mkdir()
    (out / "curve.csv").symlink_to(tmp_path / "gone.csv")
    r = partfrac("tension", *FAST, "--out", str(out), cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert "curve.csv" in r.stderr and "symbolic link" in r.stderr
    assert sorted(p.name for p in out.iterdir()) == ["curve.csv"]


# ---------------------------------------------------------------------------- the lock
HOLDER = """
import sys
from partfrac.runs.directory import RunDirectory
with RunDirectory(sys.argv[1], command="tension").hold():
    print("held", flush=True)
    sys.stdin.read()
"""


def test_a_second_run_is_refused_while_another_process_holds_the_directory(
    tmp_path: Path,
) -> None:
    out = tmp_path / "run"
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLDER, str(out)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        env=env(),
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline() == "held\n"
        r = partfrac("tension", *FAST, "--out", str(out), cwd=tmp_path)
        assert r.returncode == 2
        assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
        assert f"pid {holder.pid} on host {socket.gethostname()}" in r.stderr
        assert "in use by partfrac tension" in r.stderr
        assert not (out / "curve.csv").exists()
        assert holder.poll() is None
    finally:
        holder.communicate("", timeout=30)
    assert holder.returncode == 0
    assert not (out / LOCK_FILE).exists()  # released at the end
    assert partfrac("tension", *FAST, "--out", str(out), cwd=tmp_path).returncode == 0


def test_two_real_runs_into_one_directory(tmp_path: Path) -> None:
    """A 3A run (several seconds) holds its directory: a 1A run into it is refused at once
    and changes nothing; once the 3A run is killed, the next run takes its stale lock over
    and moves the killed run's files (another configuration) into previous/1."""
    out = tmp_path / "run"
    first = subprocess.Popen(
        [sys.executable, "-m", "partfrac", "tension", "--specimen", "3A", "--quiet"]
        + ["--no-vtk", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env(),
        cwd=tmp_path,
    )
    try:
        deadline = time.monotonic() + 60
        while not (out / "config.toml").is_file():
            assert first.poll() is None, first.communicate()
            assert time.monotonic() < deadline
            time.sleep(0.01)
        before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
        second = partfrac("tension", *FAST, "--out", str(out), cwd=tmp_path)
        assert first.poll() is None, "the 3A run ended before the second was refused"
        assert second.returncode == 2, second.stderr
        assert f"pid {first.pid}" in second.stderr and second.stderr.count("\n") == 1
        now = {p.name: p.stat().st_mtime_ns for p in out.iterdir() if p.name in before}
        assert now == before  # nothing of the first run touched
        first.send_signal(signal.SIGKILL)
        first.wait(timeout=30)
    finally:
        if first.poll() is None:
            first.kill()
            first.wait()
    assert json.loads((out / LOCK_FILE).read_text())["pid"] == first.pid  # left by the kill
    third = partfrac("tension", *FAST, "--out", str(out), cwd=tmp_path)
    assert third.returncode == 0, third.stderr
    assert "moved the files of another run" in third.stderr
    assert (out / "previous" / "1" / "config.toml").is_file()
    assert '"3A"' in (out / "previous" / "1" / "config.toml").read_text()
    assert '"1A"' in (out / "config.toml").read_text()
    assert not (out / LOCK_FILE).exists()


def test_a_lock_of_another_host_is_refused_and_a_dead_pid_is_taken_over(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    out.mkdir()
    lock = out / LOCK_FILE
    lock.write_text(json.dumps({"host": "far-away", "pid": 1, "command": "bend"}))
    assert main(["tension", *FAST, "--out", str(out)]) == 2
    line = one_error_line(capsys)
    assert "partfrac bend (pid 1 on host far-away" in line and str(lock) in line
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    lock.write_text(json.dumps({"host": socket.gethostname(), "pid": dead.pid}))
    assert main(["tension", *FAST, "--out", str(out)]) == 0
    assert not lock.exists()


# ---------------------------------------------------------------------------- stale outputs
def test_outputs_of_another_configuration_move_into_previous(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    assert main(["tension", *FAST, "--seed", "0", "--out", str(out)]) == 0
    seed0 = (out / "curve.csv").read_bytes()
    assert main(["tension", *FAST, "--seed", "1", "--out", str(out), "--no-vtk"]) == 0
    err = capsys.readouterr().err
    assert "moved the files of another run" in err and "previous/1" in err
    prev = out / "previous" / "1"
    assert (prev / "curve.csv").read_bytes() == seed0
    assert (prev / "vtk" / "run.pvd").is_file()  # the old vtk/ went with its run
    assert not (out / "vtk").exists()  # and is not beside the --no-vtk results
    assert json.loads((out / "summary.json").read_text())["seed"] == 1
    assert json.loads((prev / "summary.json").read_text())["seed"] == 0
    # the same configuration again, with vtk: nothing to move, the files are replaced
    assert main(["tension", *FAST, "--seed", "1", "--out", str(out)]) == 0
    assert "moved" not in capsys.readouterr().err
    assert sorted(p.name for p in (out / "previous").iterdir()) == ["1"]
    # the same configuration without vtk/: the old vtk/ must not stay beside the results
    assert main(["tension", *FAST, "--seed", "1", "--out", str(out), "--no-vtk"]) == 0
    err = capsys.readouterr().err
    assert "not written by this run (vtk/)" in err
    assert (out / "previous" / "2" / "vtk" / "run.pvd").is_file()
    assert sorted(p.name for p in (out / "previous" / "2").iterdir()) == ["vtk"]
    # an elastic run into a tension run's folder: the tension files are moved away
    assert main(["elastic", "--specimen", "2A", "--out", str(out), "--quiet"]) == 0
    left = sorted(p.name for p in out.iterdir())
    assert left == sorted(
        ["config.toml", "elastic_regression.png", "previous", "run.json", "summary.json"]
    )
    assert (out / "previous" / "3" / "curve.csv").is_file()


def test_history_off_moves_an_old_history_away(tmp_path: Path) -> None:
    case = tmp_path / "case.toml"
    text = '[run]\ncommand = "tension"\n[specimen]\nname = "1A"\n[output]\ndir = "r"\nvtk = false\n'
    case.write_text(text)
    assert main(["run", str(case), "--quiet"]) == 0
    assert (tmp_path / "r" / "history.h5").is_file()
    case.write_text(text + "history = false\n")
    assert main(["run", str(case), "--quiet"]) == 0
    assert not (tmp_path / "r" / "history.h5").exists()
    assert (tmp_path / "r" / "previous" / "1" / "history.h5").is_file()


def test_resume_keeps_its_own_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    case = tmp_path / "case.toml"
    case.write_text(
        '[run]\ncommand = "tension"\n[specimen]\nname = "1A"\n'
        '[output]\ndir = "r"\nvtk = false\nkeep_checkpoint = true\n'
    )
    assert main(["run", str(case), "--quiet"]) == 0
    out = tmp_path / "r"
    curve = (out / "curve.csv").read_bytes()
    assert (out / "checkpoint.npz").is_file()
    capsys.readouterr()
    leftover = out / ".history.0123456789ab.tmp.h5"  # of a write killed before the resume
    leftover.write_bytes(b"partial")
    assert main(["run", "--resume", str(out), "--quiet"]) == 0
    assert "moved" not in capsys.readouterr().err
    assert not (out / "previous").exists()
    assert (out / "curve.csv").read_bytes() == curve
    assert not leftover.exists()


# ---------------------------------------------------------------------------- inputs
def test_out_dot_never_overwrites_the_inputs(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["generate", "--out", "particles.csv", "--quiet"]) == 0
    mine = (tmp_path / "particles.csv").read_bytes()
    argv = ["tension", "--particles", "particles.csv", "--out", ".", "--quiet"]
    assert main(argv) == 2
    line = one_error_line(capsys)
    assert "particles.csv" in line and "--particles" in line and "inputs" in line
    assert (tmp_path / "particles.csv").read_bytes() == mine
    # a run file named like an output, in the output directory
    run_file = tmp_path / "config.toml"
    text = '[run]\ncommand = "tension"\n[specimen]\nname = "1A"\n[output]\ndir = "."\n'
    run_file.write_text(text)
    assert main(["run", str(run_file), "--quiet"]) == 2
    assert "run file" in one_error_line(capsys)
    assert run_file.read_text() == text
    # another name for either: the run goes ahead and leaves both as they were
    run_file.rename(tmp_path / "case.toml")
    (tmp_path / "particles.csv").rename(tmp_path / "mine.csv")
    case = tmp_path / "case.toml"
    case.write_text(text.replace('name = "1A"', 'particles = "mine.csv"'))
    before = case.read_bytes()
    assert main(["run", str(case), "--quiet"]) == 0
    assert case.read_bytes() == before and (tmp_path / "mine.csv").read_bytes() == mine
    assert (tmp_path / "curve.csv").is_file()


def test_output_dir_expands_the_home_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("HOME", str(tmp_path))
    case = tmp_path / "case.toml"
    case.write_text('[run]\ncommand = "tension"\n[specimen]\nname = "1A"\n[output]\ndir = "~/x"\n')
    assert main(["run", str(case), "--quiet", "--no-vtk"]) == 0
    assert (tmp_path / "x" / "curve.csv").is_file()
    assert not (tmp_path / "~").exists()


# ---------------------------------------------------------------------------- temporary files
def test_temporary_files_of_a_killed_write_are_removed(tmp_path: Path) -> None:
    out = tmp_path / "run"
    (out / "vtk").mkdir(parents=True)
    (out / "checkpoint.snapshots").mkdir()
    temps = [
        out / ".history.0123456789ab.tmp.h5",
        out / "vtk" / ".step_00004.abcdef012345.tmp.vtu",
        out / "checkpoint.snapshots" / ".step_40_0011223344556677.00aa11bb22cc.tmp.npz",
        out / ".checkpoint.ffffffffffff.tmp.npz",
    ]
    for t in temps:
        t.write_bytes(b"partial")
    kept = [out / ".notes.tmp", out / "my.0123456789ab.tmp.h5"]  # not partfrac's pattern
    for k in kept:
        k.write_text("mine")
    link = out / ".curve.0123456789ab.tmp.csv"
    link.symlink_to(tmp_path / "target")
    (tmp_path / "target").write_text("not a temp file of the run")
    assert all(is_temporary(t.name) for t in temps) and not any(is_temporary(k.name) for k in kept)
    assert main(["tension", *FAST, "--out", str(out)]) == 0
    assert not any(os.path.lexists(t) for t in temps)
    assert all(k.read_text() == "mine" for k in kept)
    assert link.is_symlink() and (tmp_path / "target").is_file()


# ---------------------------------------------------------------------------- write failures
def _enospc_on(monkeypatch: pytest.MonkeyPatch, module: str, name: str) -> None:
    import importlib

    mod = importlib.import_module(module)

    def full(*args: object, **kwargs: object) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(mod, name, full)


def test_disk_full_is_exit_3_naming_the_file_and_resume_writes_the_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    ref = tmp_path / "ref"
    assert main(["tension", *FAST, "--out", str(ref), "--no-vtk"]) == 0
    out = tmp_path / "full"
    with monkeypatch.context() as m:
        _enospc_on(m, "h5py", "File")
        assert main(["tension", *FAST, "--out", str(out), "--no-vtk"]) == 3
    line = one_error_line(capsys)
    assert line.startswith(
        f"partfrac: error: could not write {out / 'history.h5'}: No space left on device"
    )
    assert "partfrac run --resume" in line
    assert (out / "checkpoint.npz").is_file()  # the finished run, kept
    assert not any(is_temporary(p.name) for p in out.iterdir())

    # the resume writes the files from the checkpoint: no step is computed again
    def no_solving(*args: object, **kwargs: object) -> None:
        raise AssertionError("the finished run was computed again")

    from partfrac.solvers.events import EventDriver

    monkeypatch.setattr(EventDriver, "run", no_solving)
    assert main(["run", "--resume", str(out), "--quiet"]) == 0
    assert (out / "curve.csv").read_bytes() == (ref / "curve.csv").read_bytes()
    assert (out / "history.h5").is_file() and not (out / "checkpoint.npz").exists()


def test_a_failed_checkpoint_does_not_lose_the_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    ref = tmp_path / "ref"
    assert main(["tension", *FAST, "--out", str(ref), "--no-vtk"]) == 0
    _enospc_on(monkeypatch, "partfrac.io.checkpoint", "_write_npz")
    out = tmp_path / "run"
    assert main(["tension", *FAST, "--out", str(out), "--no-vtk"]) == 0
    err = capsys.readouterr().err
    assert err.count("warning: could not write") == 1 and "No space left on device" in err
    assert (out / "curve.csv").read_bytes() == (ref / "curve.csv").read_bytes()


def test_a_failing_write_of_generate_is_exit_3(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    _enospc_on(monkeypatch, "partfrac.io.particles_csv", "write_particles_csv")
    target = tmp_path / "p.csv"
    assert main(["generate", "--out", str(target), "--quiet"]) == 3
    assert one_error_line(capsys) == (
        f"partfrac: error: could not write {target}: No space left on device"
    )
    assert list(tmp_path.iterdir()) == []


def test_run_directory_refuses_a_file_as_directory(tmp_path: Path) -> None:
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(ValueError, match="expected a directory"):
        RunDirectory(f).preflight()
    assert MANIFEST_FILE == "run.json"


def test_a_home_output_dir_outside_the_run_files_folder_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    home = tmp_path / "home"
    home.mkdir()
    monkeypatch.setenv("HOME", str(home))
    (tmp_path / "cases").mkdir()
    case = tmp_path / "cases" / "case.toml"
    case.write_text('[run]\ncommand = "tension"\n[specimen]\nname = "1A"\n[output]\ndir = "~/x"\n')
    assert main(["run", str(case), "--quiet"]) == 2
    line = one_error_line(capsys)
    assert "output.dir" in line and '"~/x"' in line
    assert not (home / "x").exists() and not (tmp_path / "cases" / "~").exists()


def test_a_failing_write_of_elastic_is_exit_3_naming_the_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    _enospc_on(monkeypatch, "partfrac.plots.analysis_plots", "plot_elastic_regression")
    out = tmp_path / "el"
    assert main(["elastic", "--specimen", "2A", "--out", str(out), "--quiet"]) == 3
    line = one_error_line(capsys)
    assert line == (
        f"partfrac: error: could not write {out / 'elastic_regression.png'}: "
        "No space left on device"
    )
    assert not any(is_temporary(p.name) for p in out.iterdir())

"""Realisation seed N of an ensemble is the packing of ``partfrac tension --seed N`` (the
default ``seed_mode = "direct"``); children of the case's ``root_seed`` only on request
(``seed_mode = "spawn"``, ``--seed-mode spawn``); ``summary.json`` says which; the numbers
do not depend on the number of workers in either mode."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from partfrac.cli import main
from partfrac.config import (
    ConfigDeprecationWarning,
    EnsembleCase,
    EnsembleCaseError,
    load_case,
    realisations,
)
from partfrac.studies import run_ensemble

CASE = '[ensemble]\ntest = "tension"\nsizes = ["1A"]\nroot_seed = 7\n'
FILES = ("particles.csv", "curve.csv")


def _case(tmp_path: Path, text: str = CASE) -> Path:
    path = tmp_path / "case.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_realisation_n_is_the_packing_of_tension_seed_n(tmp_path: Path) -> None:
    """The same particles.csv and curve.csv bytes from ``tension --seed 2``, from
    ``ensemble --seeds 2`` and from ``run`` of the case."""
    case = _case(tmp_path, CASE + 'seeds = "2"\n')
    single, ens, ran = tmp_path / "tension", tmp_path / "ens", tmp_path / "run"
    assert main(["tension", "--seed", "2", "--out", str(single), "--no-vtk", "--quiet"]) == 0
    assert main(["ensemble", str(case), "--workers", "1", "--out", str(ens), "--quiet"]) == 0
    assert main(["run", str(case), "--out", str(ran), "--quiet"]) == 0
    for name in FILES:
        expected = (single / name).read_bytes()
        assert (ens / "1A_p0_seed2" / name).read_bytes() == expected, name
        assert (ran / "1A_p0_seed2" / name).read_bytes() == expected, name
    for folder in (ens, ran):
        summary = json.loads((folder / "summary.json").read_text())
        assert summary["seed_mode"] == "direct" and summary["case"]["seed_mode"] == "direct"


def test_spawned_children_only_on_request(tmp_path: Path) -> None:
    case = _case(tmp_path)
    argv = ["ensemble", str(case), "--seeds", "2", "--workers", "1", "--quiet"]
    assert main([*argv, "--out", str(tmp_path / "direct")]) == 0
    assert main([*argv, "--seed-mode", "spawn", "--out", str(tmp_path / "spawn")]) == 0
    summary = json.loads((tmp_path / "spawn" / "summary.json").read_text())
    assert summary["seed_mode"] == "spawn" and summary["case"]["seeding"] == "spawn"
    direct = (tmp_path / "direct" / "1A_p0_seed2" / "particles.csv").read_bytes()
    spawned = (tmp_path / "spawn" / "1A_p0_seed2" / "particles.csv").read_bytes()
    assert direct != spawned
    (r,) = realisations(load_case(case), "2")
    assert r.seed_mode == "direct" and r.seed_sequence.entropy == 2
    spawn = dataclasses.replace(r, seed_mode="spawn")
    child = np.random.SeedSequence(7).spawn(r.index + 1)[r.index]
    assert np.array_equal(spawn.rng().random(4), np.random.default_rng(child).random(4))
    done = json.loads((tmp_path / "spawn" / "1A_p0_seed2" / "done.json").read_text())
    assert done["case"]["seeding"] == "spawn" and done["case"]["spawn_key"] == [r.index]


def test_a_folder_of_the_other_mode_is_refused(tmp_path: Path) -> None:
    """The two modes pack differently: a rerun in the other mode is another case."""
    case = EnsembleCase(sizes=("1A",), root_seed=7, n_resamples=20)
    run_ensemble(case, "0", tmp_path, workers=1)
    with pytest.raises(EnsembleCaseError, match="made with seeding = 'direct'"):
        run_ensemble(dataclasses.replace(case, seed_mode="spawn"), "0", tmp_path, workers=1)


@pytest.mark.parametrize("mode", ["direct", "spawn"])
def test_one_and_two_workers_give_the_same_numbers(tmp_path: Path, mode: str) -> None:
    case = EnsembleCase(sizes=("1A",), root_seed=7, n_resamples=20, seed_mode=mode)
    one = run_ensemble(case, "0-1", tmp_path / "one", workers=1)
    two = run_ensemble(case, "0-1", tmp_path / "two", workers=2)
    assert one.engine["kind"] == "serial" and two.engine["kind"] == "local"
    for q in ("sigma_N", "u_at_peak", "dissipated_energy"):
        assert np.array_equal(one.column(q), two.column(q)), q  # bit for bit
    for r in one.records:
        for name in FILES:
            a = (one.out_dir / r["name"] / name).read_bytes()
            assert a == (two.out_dir / r["name"] / name).read_bytes(), (r["name"], name)


def test_the_former_key_seeding_still_reads(tmp_path: Path) -> None:
    case = _case(tmp_path, CASE + 'seeding = "spawn"\n')
    with pytest.warns(ConfigDeprecationWarning, match="ensemble.seeding is deprecated"):
        assert load_case(case).seed_mode == "spawn"
    with pytest.warns(ConfigDeprecationWarning, match="seeding.*is deprecated, use seed_mode"):
        old = EnsembleCase(sizes=("1A",), seeding="spawn")  # type: ignore[call-arg]
    assert old == EnsembleCase(sizes=("1A",), seed_mode="spawn")
    with pytest.warns(ConfigDeprecationWarning):
        assert old.seeding == "spawn"
    both = _case(tmp_path, CASE + 'seeding = "spawn"\nseed_mode = "spawn"\n')
    with pytest.raises(EnsembleCaseError, match="ensemble.seeding: expected ensemble.seed_mode"):
        load_case(both)


def test_the_command_shows_the_former_key_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    case = _case(tmp_path, CASE + 'seeding = "spawn"\n')
    argv = ["ensemble", str(case), "--seeds", "3-1", "--out", str(tmp_path / "o")]
    assert main(argv) == 2
    lines = capsys.readouterr().err.splitlines()
    assert lines[0] == f"partfrac: {case}: ensemble.seeding is deprecated, use ensemble.seed_mode"
    assert lines[1].startswith("partfrac: error: --seeds: ") and len(lines) == 2


def test_bad_seed_mode(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    case = _case(tmp_path, CASE + 'seed_mode = "random"\n')
    with pytest.raises(EnsembleCaseError, match="ensemble.seed_mode: expected 'direct' or 'spawn'"):
        load_case(case)
    argv = ["ensemble", str(_case(tmp_path)), "--seed-mode", "random", "--out", "o"]
    assert main(argv) == 2
    assert "--seed-mode: invalid choice: 'random'" in capsys.readouterr().err

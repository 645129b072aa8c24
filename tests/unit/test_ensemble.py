"""Ensembles on the local engines: the case file, seeds, bit-for-bit results whatever the
number of workers, reruns that skip complete realisations, killed workers, statistics and the
bootstrap of the size effect fit."""

from __future__ import annotations

import argparse
import dataclasses
import json

import numpy as np
import pytest
from fault_injection import Fault, injecting

import partfrac
from partfrac.analysis.bootstrap import bootstrap_size_effect, resample_indices
from partfrac.analysis.size_effect import fit_size_effect, size_effect_law
from partfrac.cli.ensemble_command import add_arguments, main_from_args
from partfrac.config import (
    EnsembleCase,
    EnsembleCaseError,
    load_case,
    parse_seeds,
    realisations,
)
from partfrac.studies import run_ensemble, run_size_effect
from partfrac.studies.ensemble import _group

QUANTITIES = ("sigma_N", "u_at_peak", "dissipated_energy")
CASE_1A = EnsembleCase(sizes=("1A",), root_seed=7, n_resamples=200)


def _write(path, text):
    path.write_text(text, encoding="utf-8")
    return path


def _columns(summary):
    return {q: summary.column(q) for q in QUANTITIES}


@pytest.fixture(scope="module")
def serial_1a(tmp_path_factory):
    """1A, seeds 0-3, run in this process: the reference of the other engines."""
    out = tmp_path_factory.mktemp("serial")
    return run_ensemble(CASE_1A, "0-3", out, workers=1)


# ---------------------------------------------------------------------------- seeds
def test_parse_seeds_forms() -> None:
    assert parse_seeds("0-3") == (0, 1, 2, 3)
    assert parse_seeds("0 1 2") == (0, 1, 2)
    assert parse_seeds("0-2,20-21") == (0, 1, 2, 20, 21)
    assert parse_seeds(["5", "0-1"]) == (0, 1, 5)
    assert parse_seeds([3, 1]) == (1, 3)


_FORM = r"seeds: expected seeds like '0 1 2', '0-9' or '0-9,20-29', got "


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("", _FORM + "'' .at least one seed."),
        ("0-x", _FORM + r"'0-x' .a seed is ASCII digits 0-9, a range two seeds joined by '-'."),
        ("-1", _FORM + "'-1' .a seed is ASCII digits"),
        ("9-3", _FORM + r"'9-3' .a range runs upwards, as '3-9'.$"),
        ("0-3,2", _FORM + r"'0-3,2' .each seed once .* repeated: 2.$"),
        ("0-2000000", _FORM + "'0-2000000' .at most 1000000 seeds."),
    ],
)
def test_parse_seeds_errors(text, match) -> None:
    with pytest.raises(EnsembleCaseError, match=match):
        parse_seeds(text)


def test_children_of_one_seed_sequence() -> None:
    """With seed_mode "spawn", realisation k packs with SeedSequence(root_seed).spawn(k + 1)[k];
    the index does not depend on which other seeds are run."""
    case = EnsembleCase(
        sizes=("1A", "2A"), props=({}, {"G_f": 0.048}), root_seed=11, seed_mode="spawn"
    )
    reals = realisations(case, "0-4")
    assert sorted(r.index for r in reals) == list(range(20))
    children = np.random.SeedSequence(11).spawn(20)
    for r in reals:
        assert r.index == r.seed * 4 + case.sizes.index(r.size) * 2 + r.props_index
        assert np.array_equal(
            r.seed_sequence.generate_state(8), children[r.index].generate_state(8)
        )
    again = {r.name: r.index for r in realisations(case, "3-4,9")}
    assert all(again[r.name] == r.index for r in reals if r.name in again)
    direct = realisations(dataclasses.replace(case, seed_mode="direct"), "3")[0]
    assert np.array_equal(direct.rng().random(4), np.random.default_rng(3).random(4))
    assert realisations(dataclasses.replace(case, seed_mode="direct"), "3")[0] == direct


# ---------------------------------------------------------------------------- the case
def test_load_case_defaults_and_values(tmp_path) -> None:
    path = _write(
        tmp_path / "case.toml",
        """
[ensemble]
test = "tension"
sizes = ["1a", "2A"]
root_seed = 3
seeds = "0-9,20-29"
props = [{G_f = 0.024, f_t = 3.0}, {G_f = 0.048, unloading = "secant"}]
d_a = 10
[ensemble.control]
stop_fraction = 0.2
max_step = 0.001
[ensemble.bootstrap]
n_resamples = 50
seed = 5
""",
    )
    case = load_case(path)
    assert case.sizes == ("1A", "2A") and case.root_seed == 3 and case.d_a == 10.0
    assert case.seeds == (*range(10), *range(20, 30))
    assert case.props[0]["G_f"] == 0.024 and case.props[0]["E_m"] == 30000.0
    assert case.props[1]["unloading"] == "secant" and case.props[1]["f_t"] == 3.0
    assert case.control["stop_fraction"] == 0.2 and case.control["max_step"] == 0.001
    assert case.control["tol"] == 1e-10 and case.n_resamples == 50 and case.bootstrap_seed == 5
    assert case.f_u_of(1) == 3.0
    default = EnsembleCase.from_mapping({"ensemble": {"sizes": ["3A"]}})
    assert default.props[0]["G_f"] == 0.024 and default.props[0]["f_t"] == 3.0


@pytest.mark.parametrize(
    ("body", "match"),
    [
        (
            'test = "bend"\nsizes = ["1A"]',
            "ensemble.test: expected 'tension', got 'bend' .*not implemented yet",
        ),
        ('test = "shear"', "ensemble.test: expected 'tension', got 'shear'"),
        ("sizes = []", "ensemble.sizes: expected a non-empty list of paper specimen names"),
        ('sizes = ["1A", "4A"]', r"ensemble.sizes\[1\]: expected one of 1A, .*, got '4A'"),
        ('sizes = ["1A", "1a"]', r"ensemble.sizes\[1\]: expected each size once"),
        ("root_seed = -1", r"ensemble.root_seed: expected an integer in \[0, 2\*\*64\), got -1"),
        ("root_seed = 1.5", r"ensemble.root_seed: expected an integer in \[0, 2\*\*64\), got 1.5"),
        (
            'sizes = ["1A"]\nprops = [{G_f = 0.024}, {G_f = -1}]',
            r"ensemble.props\[1\].G_f: expected a positive finite number in N/mm, got -1",
        ),
        ("props = [{Gf = 0.024}]", r"ensemble.props\[0\].Gf: expected one of the keys G_f, "),
        (
            'props = [{unloading = "elastic"}]',
            r"ensemble.props\[0\].unloading: expected 'parallel' or 'secant'",
        ),
        ("props = {G_f = 0.024}", "ensemble.props: expected a non-empty list of tables"),
        ('sizez = ["1A"]', "ensemble.sizez: expected one of the keys test, sizes"),
        ('seeds = "3-1"', r"ensemble.seeds: expected seeds like .*, got '3-1' .a range runs up"),
        ("d_a = 0", "ensemble.d_a: expected a positive number in mm, got 0"),
        ('figures = "yes"', "ensemble.figures: expected true or false"),
        ('seed_mode = "random"', "ensemble.seed_mode: expected 'direct' or 'spawn'"),
        (
            'seeding = "spawn"\nseed_mode = "spawn"',
            "ensemble.seeding: expected ensemble.seed_mode alone",
        ),
        (
            "[ensemble.control]\nstop_fraction = 1.5",
            r"ensemble.control.stop_fraction: expected a fraction in \(0, 1\), got 1.5",
        ),
        (
            "[ensemble.control]\nstop_frac = 0.5",
            "ensemble.control.stop_frac: expected one of the keys stop_fraction",
        ),
        (
            "[ensemble.bootstrap]\nn_resamples = 0",
            r"ensemble.bootstrap.n_resamples: expected an integer in \[1, 100000\], got 0",
        ),
    ],
)
def test_case_errors_name_the_key(tmp_path, body, match) -> None:
    path = _write(tmp_path / "case.toml", f"[ensemble]\n{body}\n")
    with pytest.raises(EnsembleCaseError, match=match) as info:
        load_case(path)
    assert isinstance(info.value, ValueError) and str(path) in str(info.value)


def test_case_file_errors(tmp_path) -> None:
    with pytest.raises(EnsembleCaseError, match="case: expected an existing TOML file"):
        load_case(tmp_path / "missing.toml")
    bad = _write(tmp_path / "bad.toml", "[ensemble\nsizes = 1")
    with pytest.raises(EnsembleCaseError, match="case: expected valid TOML"):
        load_case(bad)
    other = _write(tmp_path / "other.toml", '[run]\ncommand = "tension"\n')
    with pytest.raises(EnsembleCaseError, match="ensemble: expected an .ensemble. table"):
        load_case(other)


def test_engine_arguments_checked(tmp_path) -> None:
    with pytest.raises(EnsembleCaseError, match="workers: expected a positive integer, got 0"):
        run_ensemble(CASE_1A, "0", tmp_path, workers=0)
    with pytest.raises(EnsembleCaseError, match="retries: expected a non-negative integer"):
        run_ensemble(CASE_1A, "0", tmp_path, workers=1, retries=-1)
    with pytest.raises(EnsembleCaseError, match="workers: expected no --workers with"):
        run_ensemble(CASE_1A, "0", tmp_path, workers=2, scheduler="tcp://127.0.0.1:1")
    with pytest.raises(EnsembleCaseError, match="seeds: expected seeds like '0 1 2'"):
        run_ensemble(CASE_1A, None, tmp_path, workers=1)


# ---------------------------------------------------------------------------- results
def test_serial_run_writes_everything(serial_1a) -> None:
    s = serial_1a
    assert s.status == "completed" and s.engine["kind"] == "serial"
    counts = (s.n_realisations, s.n_completed, s.n_failed, s.n_retried, s.n_skipped)
    assert counts == (4, 4, 0, 0, 0)
    for rec in s.records:
        folder = s.out_dir / rec["name"]
        assert sorted(p.name for p in folder.iterdir()) == sorted(rec["files"])
        assert json.loads((folder / "done.json").read_text())["sigma_N"] == rec["sigma_N"]
        saved = json.loads((folder / "summary.json").read_text())
        assert saved["sigma_N"] == rec["sigma_N"] and saved["parameters"]["seed"] == rec["seed"]
    assert not [p for p in s.out_dir.iterdir() if p.name.startswith(".")]
    assert (s.out_dir / "ensemble.png").read_bytes()[:4] == b"\x89PNG"
    rows = (s.out_dir / "realisations.csv").read_text().splitlines()
    assert rows[0].startswith("name,size,props_index,seed") and len(rows) == 5
    data = json.loads((s.out_dir / "summary.json").read_text())
    assert data["n_completed"] == 4 and data["failed"] == [] and data["retried"] == []
    assert "percentile bootstrap over realisations" in data["ci_method"]
    st = data["groups"][0]["statistics"]["1A"]
    for q in QUANTITIES:
        v = s.column(q)
        assert st[q]["n"] == 4
        assert st[q]["mean"] == pytest.approx(v.mean(), rel=1e-15)
        assert st[q]["std"] == pytest.approx(v.std(ddof=1), rel=1e-14)
        assert st[q]["cv"] == pytest.approx(v.std(ddof=1) / v.mean(), rel=1e-14)
    assert "at least 2 distinct sizes" in data["groups"][0]["fit"]["error"]


def test_same_numbers_as_a_single_run(serial_1a) -> None:
    """A realisation is exactly `run(direct_tension(size, seed=default_rng(seed)))`."""
    r = realisations(CASE_1A, "2")[0]
    result = partfrac.run(partfrac.direct_tension("1A", seed=r.rng()))
    assert serial_1a.column("sigma_N")[2] == result.sigma_N


def test_local_pool_equals_serial_bit_for_bit(serial_1a, tmp_path) -> None:
    pool = run_ensemble(CASE_1A, "0-3", tmp_path, workers=2)
    assert pool.engine["kind"] == "local" and pool.n_completed == 4
    for q, ref in _columns(serial_1a).items():
        assert np.array_equal(pool.column(q), ref), q


def test_size_effect_study_on_the_pool_equals_the_serial_study(tmp_path) -> None:
    """run_size_effect (seeding "direct", 2 workers) reproduces tension_size_effect."""
    from partfrac.studies import tension_size_effect

    kw = {"specimen_kwargs": {"G_f": 0.03}, "stop_fraction": 0.2}
    par = run_size_effect(["1A", "2A"], [0, 1], tmp_path / "par", workers=2, **kw)
    ser = tension_size_effect(["1A", "2A"], [0, 1], tmp_path / "ser", **kw)
    assert set(par) == set(ser) | {"n_failed", "failed"} and par["n_failed"] == 0
    assert [r["sigma_N"] for r in par["runs"]] == [r["sigma_N"] for r in ser["runs"]]
    for key in ("A", "C", "B", "lambda0", "r2", "error", "sigma_N_by_size"):
        assert par[key] == ser[key], key
    saved = json.loads((tmp_path / "par" / "fit.json").read_text())
    assert saved["n"] == 4 and (tmp_path / "par" / "normalized_curves.png").is_file()
    assert (tmp_path / "par" / "summary.json").is_file()


def test_rerun_skips_complete_realisations(serial_1a, tmp_path) -> None:
    out = tmp_path / "ens"
    first = run_ensemble(CASE_1A, "0-2", out, workers=1)
    stamps = {r["name"]: (out / r["name"] / "done.json").stat().st_mtime_ns for r in first.records}
    (out / "1A_p0_seed1" / "done.json").unlink()  # incomplete: folder without its marker
    (out / "1A_p0_seed2" / "done.json").write_text("{not json")  # unreadable marker
    again = run_ensemble(CASE_1A, "0-3", out, workers=1)
    assert (again.n_skipped, again.n_completed, again.n_realisations) == (1, 4, 4)
    assert (out / "1A_p0_seed0" / "done.json").stat().st_mtime_ns == stamps["1A_p0_seed0"]
    assert np.array_equal(again.column("sigma_N"), serial_1a.column("sigma_N"))
    third = run_ensemble(CASE_1A, "0-3", out, workers=1)
    assert third.n_skipped == 4 and third.engine["kind"] == "none"


def test_rerun_refuses_another_case(tmp_path) -> None:
    run_ensemble(CASE_1A, "0", tmp_path, workers=1)
    other = dataclasses.replace(CASE_1A, root_seed=8)
    with pytest.raises(
        EnsembleCaseError,
        match="out_dir: expected realisations of this case "
        r"\(root_seed = 8\).* made with root_seed = 7",
    ):
        run_ensemble(other, "0", tmp_path, workers=1)


# ---------------------------------------------------------------------------- failures
def test_local_pool_survives_a_killed_worker(serial_1a, tmp_path) -> None:
    """Seed 1 SIGKILLs its own process the first time; seed 0 is sleeping in the other worker
    when the pool breaks, so it is torn down too and must be resubmitted without counting as
    a retry. The ensemble completes with the same numbers."""
    faults = [
        Fault("1A_p0_seed0", str(tmp_path), action="block", block_s=3.0),
        Fault("1A_p0_seed1", str(tmp_path), action="kill"),
    ]
    s = run_ensemble(
        CASE_1A, "0-3", tmp_path / "ens", workers=2, retries=1, wrap_run_one=injecting(*faults)
    )
    assert (s.n_completed, s.n_failed, s.n_retried) == (4, 0, 1)
    assert s.engine["restarts"] >= 1
    (retried,) = s.retried
    assert retried["name"] == "1A_p0_seed1" and retried["attempts"] == 2
    assert "died" in retried["errors"][0]
    assert [r["attempt"] for r in s.records] == [1, 2, 1, 1]
    for q, ref in _columns(serial_1a).items():
        assert np.array_equal(s.column(q), ref), q
    data = json.loads((s.out_dir / "summary.json").read_text())
    assert data["n_retried"] == 1 and data["retried"][0]["name"] == "1A_p0_seed1"
    assert not [p for p in s.out_dir.iterdir() if p.name.startswith(".")]


def test_local_pool_gives_up_after_retries(tmp_path) -> None:
    faults = [Fault("1A_p0_seed1", str(tmp_path), action="kill", times=5)]
    s = run_ensemble(
        CASE_1A, "0-2", tmp_path / "ens", workers=2, retries=1, wrap_run_one=injecting(*faults)
    )
    assert (s.status, s.n_completed, s.n_failed) == ("incomplete", 2, 1)
    (failed,) = s.failed
    assert failed["name"] == "1A_p0_seed1" and failed["attempts"] == 2
    assert "BrokenProcessPool" in failed["error"] and "died" in failed["error"]
    data = json.loads((s.out_dir / "summary.json").read_text())
    assert data["n_failed"] == 1 and data["failed"][0]["error"] == failed["error"]
    assert not (s.out_dir / "1A_p0_seed1").exists()


def test_raising_realisation_retried_then_failed(tmp_path) -> None:
    once = [Fault("1A_p0_seed0", str(tmp_path / "a"), action="raise")]
    (tmp_path / "a").mkdir()
    s = run_ensemble(
        CASE_1A, "0-1", tmp_path / "ok", workers=1, retries=1, wrap_run_one=injecting(*once)
    )
    assert (s.n_completed, s.n_retried) == (2, 1)
    assert "RuntimeError: test fault in 1A_p0_seed0" in s.retried[0]["errors"][0]
    always = [Fault("1A_p0_seed0", str(tmp_path / "b"), action="raise", times=9)]
    (tmp_path / "b").mkdir()
    s = run_ensemble(
        CASE_1A, "0-1", tmp_path / "bad", workers=1, retries=2, wrap_run_one=injecting(*always)
    )
    assert (s.n_completed, s.n_failed) == (1, 1)
    assert s.failed[0]["attempts"] == 3
    assert s.failed[0]["error"] == "RuntimeError: test fault in 1A_p0_seed0 (attempt 3)"


# ---------------------------------------------------------------------------- statistics
def _law_data(rng, n_per_size=6):
    d = np.repeat([36.0, 72.0, 144.0], n_per_size)
    s = size_effect_law(d, 0.4, 30.0, 3.0) * np.exp(0.05 * rng.standard_normal(d.size))
    return d, s


def test_bootstrap_equals_refitting_each_resample() -> None:
    """The vectorised refit equals fit_size_effect on every resample (the oracle)."""
    d, s = _law_data(np.random.default_rng(1))
    boot = bootstrap_size_effect(d, s, n_resamples=64, rng=np.random.default_rng(2))
    idx = resample_indices(d, 64, np.random.default_rng(2))
    B, lam = [], []
    for row in idx:
        assert np.array_equal(np.sort(d[row]), d)  # resampled within each size
        try:
            fit = fit_size_effect(d[row], s[row])
        except ValueError:
            continue
        B.append(fit.B)
        lam.append(fit.lambda0)
    assert boot.n_valid == len(B)
    np.testing.assert_allclose(boot.B, B, rtol=1e-12, atol=0)
    np.testing.assert_allclose(boot.lambda0, lam, rtol=1e-12, atol=0)


def test_bootstrap_interval_and_band() -> None:
    d, s = _law_data(np.random.default_rng(3), n_per_size=20)
    fit = fit_size_effect(d, s)
    boot = bootstrap_size_effect(d, s, n_resamples=500, rng=np.random.default_rng(4))
    again = bootstrap_size_effect(d, s, n_resamples=500, rng=np.random.default_rng(4))
    assert boot.B_ci == again.B_ci  # seeded
    lo, hi = boot.B_ci
    assert lo < fit.B < hi and hi - lo < 6 * fit.B_stderr
    lo, hi = boot.lambda0_ci
    assert lo < fit.lambda0 < hi
    assert boot.d0_ci == pytest.approx((lo * 12.0, hi * 12.0), rel=1e-15)
    band_lo, band_hi = boot.band([36.0, 144.0])
    assert np.all(band_lo < fit.predict([36.0, 144.0])) and np.all(fit.predict([36, 144]) < band_hi)
    with pytest.raises(ValueError, match="at least 2 distinct sizes"):
        bootstrap_size_effect(d[:5], s[:5], rng=np.random.default_rng(0))


def test_group_fit_with_bootstrap_intervals() -> None:
    d, s = _law_data(np.random.default_rng(5))
    size_of = {36.0: "1A", 72.0: "2A", 144.0: "3A"}
    records = [
        {
            "name": f"r{i}",
            "props_index": 0,
            "status": "completed",
            "size": size_of[di],
            "depth": di,
            "sigma_N": si,
            "u_at_peak": 0.01,
            "dissipated_energy": 1.0,
        }
        for i, (di, si) in enumerate(zip(d, s, strict=True))
    ]
    records.append({**records[0], "name": "stalled", "status": "stalled", "sigma_N": 9.0})
    case = EnsembleCase(sizes=("1A", "2A", "3A"), n_resamples=300)
    group, series = _group(case, 0, records)
    fit = group["fit"]
    ref = fit_size_effect(d, s)
    assert fit["error"] is None and fit["B"] == ref.B
    assert fit["lambda0_stderr"] == ref.lambda0_stderr
    assert fit["B_ci95"][0] < fit["B"] < fit["B_ci95"][1]
    assert fit["lambda0_ci95"][0] < fit["lambda0"] < fit["lambda0_ci95"][1]
    assert fit["bootstrap"]["n_resamples"] == 300 and fit["bootstrap"]["seed"] == [0, 0]
    assert group["excluded"] == [{"name": "stalled", "status": "stalled"}]
    assert group["statistics"]["2A"]["sigma_N"]["n"] == 6
    assert series.band_low is not None and series.d_law is not None


# ---------------------------------------------------------------------------- command line
def _parse(argv):
    parser = argparse.ArgumentParser(prog="partfrac ensemble")
    add_arguments(parser)
    return parser.parse_args(argv)


def test_command_line(tmp_path, capsys) -> None:
    case = _write(tmp_path / "case.toml", '[ensemble]\nsizes = ["1A"]\nroot_seed = 7\n')
    args = _parse([str(case), "--seeds", "0", "1", "--workers", "1", "--out", str(tmp_path / "o")])
    assert main_from_args(args) == 0
    out = capsys.readouterr().out
    assert "partfrac ensemble: completed: 2 of 2 realisations" in out
    assert "1A  n = 2" in out and "sigma_N" in out
    args = _parse([str(case), "--seeds", "0-1", "--out", str(tmp_path / "o"), "--quiet"])
    assert main_from_args(args) == 0 and capsys.readouterr().out == ""
    bad = _parse([str(case), "--seeds", "3-1", "--out", str(tmp_path / "o")])
    assert main_from_args(bad) == 2
    assert capsys.readouterr().err == (
        "partfrac: error: --seeds: expected seeds like '0 1 2', '0-9' or '0-9,20-29', got "
        "'3-1' (a range runs upwards, as '1-3')\n"
    )
    bend = _write(tmp_path / "bend.toml", '[ensemble]\ntest = "bend"\n')
    assert main_from_args(_parse([str(bend), "--seeds", "0", "--out", str(tmp_path / "b")])) == 2
    assert "not implemented yet" in capsys.readouterr().err
    args = _parse([str(case), "--seeds", "0", "--workers", "0", "--out", str(tmp_path / "o")])
    assert main_from_args(args) == 2
    assert "--workers: expected a positive integer" in capsys.readouterr().err

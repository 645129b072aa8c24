"""Ensembles on a real Dask cluster (LocalCluster, two worker processes on 127.0.0.1): the
same numbers as the local engines, reruns that skip, and a worker killed mid-run."""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from fault_injection import Fault, injecting

from partfrac.config import EnsembleCase, EnsembleCaseError
from partfrac.studies import run_ensemble

distributed = pytest.importorskip("distributed")

CASE = EnsembleCase(sizes=("1A", "2A"), root_seed=3, n_resamples=200)
QUANTITIES = ("sigma_N", "u_at_peak", "dissipated_energy")


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
    ) as cl:
        yield cl


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """1A and 2A with 2 seeds, run in this process."""
    return run_ensemble(CASE, "0-1", tmp_path_factory.mktemp("serial"), workers=1)


def _worker_pids(cluster) -> set[int]:
    with distributed.Client(cluster.scheduler_address, set_as_default=False) as client:
        return set(client.run(os.getpid).values())


def test_dask_equals_local_pool_and_serial(cluster, reference, tmp_path) -> None:
    dask = run_ensemble(CASE, "0-1", tmp_path / "dask", scheduler=cluster.scheduler_address)
    pool = run_ensemble(CASE, "0-1", tmp_path / "pool", workers=2)
    assert dask.engine["kind"] == "dask" and dask.engine["workers"] == 2
    assert dask.n_completed == pool.n_completed == reference.n_completed == 4
    for q in QUANTITIES:
        ref = reference.column(q)
        assert np.array_equal(dask.column(q), ref), q
        assert np.array_equal(pool.column(q), ref), q
    ran_on = {r["pid"] for r in dask.records}
    assert ran_on <= _worker_pids(cluster)  # computed by the workers, not here
    assert os.getpid() not in ran_on


def test_dask_rerun_skips(cluster, reference, tmp_path) -> None:
    out = tmp_path / "ens"
    run_ensemble(CASE, "0", out, scheduler=cluster.scheduler_address)
    again = run_ensemble(CASE, "0-1", out, scheduler=cluster.scheduler_address)
    assert (again.n_skipped, again.n_completed) == (2, 4)
    assert np.array_equal(again.column("sigma_N"), reference.column("sigma_N"))


def test_dask_worker_killed_mid_run(cluster, reference, tmp_path) -> None:
    """The worker running 1A seed 1 is killed (SIGKILL) while it runs; Dask reschedules the
    realisation, and the ensemble completes with the same numbers and one retry reported."""
    markers = tmp_path / "markers"
    markers.mkdir()
    fault = Fault("1A_p0_seed1", str(markers), action="block", block_s=30.0)
    killed: list[int] = []

    def kill_when_blocked() -> None:
        marker = markers / "1A_p0_seed1.block.0"
        deadline = time.monotonic() + 30.0
        while not marker.exists() and time.monotonic() < deadline:
            time.sleep(0.02)
        if marker.exists():
            pid = int(marker.read_text())
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    pids_before = _worker_pids(cluster)
    killer = threading.Thread(target=kill_when_blocked, daemon=True)
    killer.start()
    s = run_ensemble(
        CASE,
        "0-1",
        tmp_path / "ens",
        scheduler=cluster.scheduler_address,
        wrap_run_one=injecting(fault),
    )
    killer.join(timeout=5.0)
    assert killed and killed[0] in pids_before
    assert (s.n_completed, s.n_failed, s.n_retried) == (4, 0, 1)
    (retried,) = s.retried
    assert retried["name"] == "1A_p0_seed1" and retried["attempts"] == 2
    assert f"(pid {killed[0]}) died" in retried["errors"][0]
    for q in QUANTITIES:
        assert np.array_equal(s.column(q), reference.column(q)), q
    data = json.loads((Path(s.out_dir) / "summary.json").read_text())
    assert data["n_retried"] == 1 and data["engine"]["kind"] == "dask"
    assert not [p for p in Path(s.out_dir).iterdir() if p.name.startswith(".")]


def test_unreachable_scheduler(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr("partfrac.studies.campaign.DASK_CONNECT_TIMEOUT_S", 1.0)
    with pytest.raises(EnsembleCaseError, match="scheduler: expected the address of a running"):
        run_ensemble(
            EnsembleCase(sizes=("1A",)), "0", tmp_path, scheduler="tcp://127.0.0.1:9", retries=0
        )


# ---------------------------------------------------------------------------- the bend study
BEND = {"E": 30000.0, "history": False, "figures": "none"}
TIMES = ("wall_time_s", "attempt_wall_time_s")


def _numbers(records):
    return [{k: v for k, v in r.items() if k not in TIMES} for r in records]


def test_bend_size_effect_on_dask_equals_serial(cluster, tmp_path) -> None:
    from partfrac.studies import bend_size_effect

    serial = bend_size_effect([36.0], [0, 1], tmp_path / "one", workers=1, **BEND)
    dask = bend_size_effect(
        [36.0], [0, 1], tmp_path / "dask", scheduler=cluster.scheduler_address, **BEND
    )
    assert _numbers(dask["runs"]) == _numbers(serial["runs"])
    for name in ("d36_seed0", "d36_seed1"):
        one = (tmp_path / "one" / name / "curve.csv").read_bytes()
        assert one == (tmp_path / "dask" / name / "curve.csv").read_bytes()


def test_bend_dask_worker_killed_mid_run(cluster, tmp_path) -> None:
    """The worker running the beam of seed 1 is killed while it runs: Dask reschedules it,
    and the study completes with the serial numbers (through the command line)."""
    from partfrac.cli import main

    markers = tmp_path / "markers"
    markers.mkdir()
    killed: list[int] = []

    def kill_when_blocked() -> None:
        marker = markers / "d36_seed1.block.0"
        deadline = time.monotonic() + 60.0
        while not marker.exists() and time.monotonic() < deadline:
            time.sleep(0.02)
        if marker.exists():
            pid = int(marker.read_text())
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    from partfrac.studies import bend_size_effect

    killer = threading.Thread(target=kill_when_blocked, daemon=True)
    killer.start()
    fault = injecting(Fault("d36_seed1", str(markers), action="block", block_s=30.0))
    data = bend_size_effect(
        [36.0],
        [0, 1],
        tmp_path / "dask",
        scheduler=cluster.scheduler_address,
        wrap_run_one=fault,
        **BEND,
    )
    killer.join(timeout=5.0)
    assert killed
    out = tmp_path / "cli"
    argv = ["size-effect", "--test", "bend", "--sizes", "36", "--seeds", "0", "1", "--e", "30000"]
    code = main([*argv, "--scheduler", cluster.scheduler_address, "--quiet", "--out", str(out)])
    assert code == 1  # one depth: the runs are written, the law cannot be fitted
    cli = json.loads((out / "fit.json").read_text())
    assert cli["n"] == 2
    assert [r["peak_load"] for r in cli["runs"]] == [r["peak_load"] for r in data["runs"]]
    assert not [p for p in (tmp_path / "dask").iterdir() if p.name.startswith(".")]
